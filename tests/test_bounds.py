"""Bound specs (acceleration, velocity, thrust eq. 12-14), their dense check, and the planner with bounds."""

import math

import jax.numpy as jnp
import numpy as np
import pytest
import qpsolvers

import jaxcalli as jc
from jaxcalli.bounds import GRAVITY, BoundSpec, verify_bounds
from jaxcalli.errors import InfeasibleError, InputError
from jaxcalli.objective import qp_data
from jaxcalli.planner import make_problem, plan_waypoints, solve_min_jerk
from jaxcalli.spline import Spline, acceleration_map, evaluate, velocity_map
from jaxcalli.trajectory import read_trajectory, write_trajectory

SPANS = 10


def _waypoints(seed=1):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(size=(6, 3)) * 0.3, axis=0), np.linspace(0.0, 3.0, 6)


def test_acceleration_control_points_bound_exactly_and_velocity_ones_conservatively():
    rng = np.random.default_rng(0)
    spline = Spline(jnp.asarray(rng.normal(size=(SPANS + 3, 3))), jnp.asarray(2.0))
    t = jnp.linspace(0.0, 2.0, 64 * SPANS + 1)  # contains every knot
    acc_cp = np.asarray(acceleration_map(SPANS, 2.0) @ spline.control_points)
    sampled = np.asarray(evaluate(spline, t, 2))
    # a piecewise linear acceleration: its extremes are its control points, reached at the knots
    np.testing.assert_allclose(np.abs(sampled).max(axis=0), np.abs(acc_cp).max(axis=0), rtol=1e-12)
    np.testing.assert_allclose(sampled[::64], acc_cp, atol=1e-10)
    vel_cp = np.asarray(velocity_map(SPANS, 2.0) @ spline.control_points)
    speed = np.abs(np.asarray(evaluate(spline, t, 1))).max(axis=0)
    assert np.all(speed <= np.abs(vel_cp).max(axis=0) + 1e-12)  # sufficient (convex hull) ...
    assert np.any(speed < np.abs(vel_cp).max(axis=0) * (1 - 1e-3))  # ... but not tight


def test_thrust_split_follows_eq_13_14_and_validates():
    spec = BoundSpec(max_thrust=20.0, mass=1.0)
    a_xy, a_z = spec.thrust_split()
    np.testing.assert_allclose(2 * a_xy**2 + a_z**2, 20.0**2, rtol=1e-12)  # eq. 14 with equality
    np.testing.assert_allclose(a_xy, a_z - GRAVITY, rtol=1e-12)  # equal head room by default
    lo, hi, _, _ = spec.box()
    np.testing.assert_allclose(hi, [a_xy, a_xy, a_z - GRAVITY])
    np.testing.assert_allclose(lo, [-a_xy, -a_xy, 0.5 * GRAVITY - GRAVITY])  # min thrust = half hover
    # every corner of the box is inside the thrust ball of eq. 12
    corners = np.array([[sx, sy, z] for sx in lo[:1].tolist() + hi[:1].tolist() for sy in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    assert np.all(np.linalg.norm(corners + [0, 0, GRAVITY], axis=1) <= 20.0 + 1e-12)
    with_xy = BoundSpec(max_thrust=20.0, max_accel=0.5)
    assert with_xy.box()[1][0] == 0.5 and with_xy.box()[1][2] == pytest.approx(math.sqrt(400 - 0.5) - GRAVITY)
    with pytest.raises(InputError, match="hover thrust"):
        BoundSpec(max_thrust=9.0, mass=1.0)
    with pytest.raises(InputError, match="eq. 14"):
        BoundSpec(max_thrust=12.0, max_accel=6.0)
    with pytest.raises(InputError, match="max_accel"):
        BoundSpec(max_accel=-1.0)
    assert BoundSpec().is_empty and not BoundSpec(max_accel=1.0).is_empty


def test_planner_with_bounds_meets_them_and_records_a_reproducible_problem(tmp_path):
    wp, t = _waypoints()
    spec = BoundSpec(max_accel=0.5, max_thrust=12.0, mass=1.0)
    free = plan_waypoints(wp, t, spans=SPANS)
    traj = plan_waypoints(wp, t, spans=SPANS, bounds=spec, name="test")
    assert max(free.stats["peak_acceleration_m_per_s2"][:2]) > 0.5  # the bound is active
    samples = np.linspace(0.0, traj.duration, 2001)
    acc = traj.acceleration(samples)
    assert np.abs(acc[:, :2]).max() <= 0.5 * (1 + 1e-9)
    check = traj.stats["bounds"]
    assert check["bounds_met"] and check["peak_thrust_N"] <= 12.0 and check["active_rows"] > 0
    assert check["min_thrust_N"] >= 0.5 * GRAVITY - 1e-9
    assert (
        0 < check["max_tilt_deg"] < 10 and check["body_rate_pointwise_rad_per_s"] <= check["body_rate_bound_eq15_rad_per_s"] * 10
    )
    path = tmp_path / "t.json"
    write_trajectory(traj, path)
    back = read_trajectory(path)
    block = back.problem
    # re-solve the stated problem elsewhere: quadprog on the full QP from the file's numbers
    problem, spans = make_problem(
        block["waypoints"]["p"], block["waypoints"]["t"], block["waypoints"]["w"], w_g=block["w_g"], spans=block["spans"]
    )
    data = qp_data(problem, spans)
    alpha2 = (spans / float(problem.duration)) ** 2
    L = np.array(acceleration_map(spans, problem.duration)) / alpha2  # scaled rows (well conditioned)
    acc_box = block["bounds"]["acceleration"]
    for axis in range(3):
        lo, hi = acc_box["lower"][axis], acc_box["upper"][axis]
        G = np.vstack([L, -L])
        h = np.concatenate([np.full(L.shape[0], hi / alpha2), np.full(L.shape[0], -lo / alpha2)])
        P = np.array(data.P)
        ref = qpsolvers.solve_qp(
            P, np.array(data.q[:, axis]), G=G, h=h, A=np.array(data.A), b=np.array(data.b[:, axis]), solver="quadprog"
        )
        np.testing.assert_allclose(back.control_points[:, axis], ref, atol=1e-8)
    again = solve_min_jerk(wp, t, spans=SPANS, bounds=BoundSpec.from_dict(block["bounds"]))
    np.testing.assert_allclose(again.spline.control_points, traj.control_points, atol=1e-10)


def test_planner_infeasible_bound_is_a_one_line_error_with_the_shortest_time():
    wp, t = _waypoints()
    with pytest.raises(InfeasibleError) as info:
        plan_waypoints(wp, t, spans=SPANS, bounds=BoundSpec(max_accel=0.05, max_accel_z=0.05))
    message = str(info.value)
    assert "\n" not in message and "not even from rest to rest: that takes at least" in message
    shortest = info.value.min_duration
    assert shortest > 3.0
    ok = plan_waypoints(wp, t * shortest / 3.0, spans=SPANS, bounds=BoundSpec(max_accel=0.05, max_accel_z=0.05))
    assert ok.stats["bounds"]["bounds_met"]


def test_verify_bounds_reports_hover_figures_for_a_resting_spline():
    spline = Spline(jnp.zeros((SPANS + 3, 3)), jnp.asarray(1.0))
    out = verify_bounds(spline, BoundSpec(max_accel=1.0, mass=2.0))
    assert out["peak_thrust_N"] == pytest.approx(2.0 * GRAVITY) and out["max_tilt_deg"] == 0.0
    assert out["body_rate_bound_eq15_rad_per_s"] == 0.0 and out["bounds_met"]


def test_a_bound_that_wrecks_the_writing_warns_from_python():
    """plan_waypoints warns when bounds pull a pen-down waypoint more than 8 mm off; the unbounded
    plan of the same waypoints does not."""
    import warnings

    pts = np.array([[0.0, 0.0, 0.05], [0.0, 0.0, -0.005], [0.3, 0.0, -0.005], [0.3, 0.3, -0.005], [0.3, 0.3, 0.05]])
    t = np.array([0.0, 1.0, 3.0, 5.0, 6.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        jc.plan_waypoints(pts, t, pen_down=pts[:, 2] < 0)
    with pytest.warns(jc.BoundsFitWarning, match="mm off the trajectory"):
        traj = jc.plan_waypoints(pts, t, pen_down=pts[:, 2] < 0, bounds=jc.BoundSpec(max_accel=0.1))
    assert traj.stats["fit_max_pen_down_m"] > 0.008
