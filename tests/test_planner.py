"""Public planner entry points: argument validation and the solution's properties."""

import os
import subprocess
import sys

import numpy as np
import pytest

import jaxcalli as jc
from jaxcalli.planner import default_spans

TIMES = np.array([0.0, 1.0, 2.5, 4.0])
POINTS = np.array([[0.0, 0.0, 0.1], [0.2, 0.0, -0.005], [0.2, 0.3, -0.005], [0.4, 0.3, 0.1]])


def test_solve_returns_a_spline_through_the_ends():
    sol = jc.solve_min_jerk(POINTS, TIMES, w_g=1e-3)
    assert isinstance(sol, jc.MinJerkSolution)
    assert sol.spline.spans == default_spans(4, 4.0) == 8
    p = np.asarray(sol.spline(np.array([0.0, 4.0])))
    np.testing.assert_allclose(p, POINTS[[0, -1]], atol=1e-12)
    np.testing.assert_allclose(sol.value, 1e-3 * sol.jerk_cost + sol.fit_cost, rtol=1e-12)


def test_default_spans_follow_time_and_waypoint_count():
    assert default_spans(2, 0.1) == 4
    assert default_spans(11, 1.0) == 20
    assert default_spans(3, 30.0) == 60


def test_smaller_w_g_fits_closer():
    fits = [float(jc.solve_min_jerk(POINTS, TIMES, w_g=w, spans=12).fit_cost) for w in (1e-1, 1e-3, 1e-5)]
    assert fits[0] > fits[1] > fits[2]


BAD_CALLS = [
    (dict(waypoints=POINTS[:1], times=TIMES[:1]), "at least 2"),
    (dict(waypoints=POINTS[:, :2], times=TIMES), r"waypoints must have shape \(N, 3\)"),
    (dict(waypoints=POINTS, times=TIMES[:3]), r"times must have shape \(4,\)"),
    (dict(waypoints=POINTS, times=[0.0, 1.0, 1.0, 2.0]), "times must increase strictly"),
    (dict(waypoints=POINTS, times=[0.0, 2.0, 1.0, 3.0]), "times must increase strictly"),
    (dict(waypoints=POINTS, times=[1.0, 2.0, 3.0, 4.0]), "times must start at 0"),
    (dict(waypoints=POINTS, times=[0.0, -1.0, 2.0, 3.0]), "times must increase strictly"),
    (dict(waypoints=np.where(POINTS == 0.2, np.nan, POINTS), times=TIMES), "waypoints contains NaN"),
    (dict(waypoints=POINTS, times=[0.0, np.inf, 2.0, 3.0]), "times contains NaN or infinite"),
    (dict(waypoints=POINTS, times=TIMES, weights=[1.0, 1.0]), r"weights must have shape \(4,\)"),
    (dict(waypoints=POINTS, times=TIMES, weights=[1.0, -1.0, 1.0, 1.0]), "weights must be >= 0"),
    (dict(waypoints=POINTS, times=TIMES, w_g=0.0), "w_g must be a positive"),
    (dict(waypoints=POINTS, times=TIMES, w_g=-1.0), "w_g must be a positive"),
    (dict(waypoints=POINTS, times=TIMES, spans=0), "spans must be an integer >= 4"),
    (dict(waypoints=POINTS, times=TIMES, spans=3), "spans must be an integer >= 4"),
    (dict(waypoints=POINTS, times=TIMES, spans=5.5), "spans must be an integer >= 4"),
    (dict(waypoints="abc", times=TIMES), "waypoints must be an array of numbers"),
    (dict(waypoints=POINTS, times=TIMES, solver="lu"), "solver must be one of"),
]


@pytest.mark.parametrize("kwargs,message", BAD_CALLS)
def test_bad_calls_raise_one_input_error_naming_the_argument(kwargs, message):
    kwargs = dict(kwargs)
    args = (kwargs.pop("waypoints"), kwargs.pop("times"))
    with pytest.raises(jc.InputError, match=message):
        jc.solve_min_jerk(*args, **kwargs)
    with pytest.raises(jc.JaxcalliError):
        jc.plan_waypoints(*args, **kwargs)


def test_plan_waypoints_rejects_bad_pen_flags_and_strokes():
    with pytest.raises(jc.InputError, match="pen_down"):
        jc.plan_waypoints(POINTS, TIMES, pen_down=[2, 0, 1, 0])
    with pytest.raises(jc.InputError, match="pen_down"):
        jc.plan_waypoints(POINTS, TIMES, pen_down=[True, False])
    with pytest.raises(jc.InputError, match="pen_down"):
        jc.plan_waypoints(POINTS, TIMES, pen_down=[0.0, 1.0, 1.0, 0.0])
    flags = jc.plan_waypoints(POINTS, TIMES, pen_down=[0, 1, 1, 0]).problem["waypoints"]["pen_down"]
    assert flags == [False, True, True, False]
    with pytest.raises(jc.InputError, match=r"strokes\[1\]"):
        jc.plan_waypoints(POINTS, TIMES, strokes=[np.zeros((3, 2)), np.zeros((3, 3))])


def test_plan_waypoints_records_problem_pen_and_stats():
    pen = POINTS[:, 2] < 0
    traj = jc.plan_waypoints(POINTS, TIMES, pen_down=pen, name="L", spans=16)
    assert traj.name == "L" and traj.spans == 16 and traj.duration == 4.0
    assert traj.problem["waypoints"]["pen_down"] == pen.tolist()
    assert traj.problem["spans"] == 16 and traj.problem["boundary"] == "rest"
    # contact intervals: the tip is at or below the board exactly there
    assert len(traj.pen) >= 1
    for t_down, t_up in traj.pen:
        inside = np.linspace(t_down, t_up, 50)[1:-1]
        assert np.all(traj.position(inside)[:, 2] <= 1e-9)
    outside = np.linspace(0, traj.pen[0][0], 20)[:-1]
    assert np.all(traj.position(outside)[:, 2] > 0)
    stats = traj.stats
    t = np.linspace(0, 4.0, 2001)
    np.testing.assert_allclose(
        stats["peak_acceleration_m_per_s2"], np.abs(traj.acceleration(t)).max(axis=0), rtol=1e-9
    )  # acceleration is piecewise linear between knots, and both sample sets contain every knot
    residual = np.linalg.norm(traj.position(TIMES) - POINTS, axis=1)
    np.testing.assert_allclose(stats["fit_max_m"], residual.max(), rtol=1e-9)
    np.testing.assert_allclose(stats["fit_max_pen_down_m"], residual[pen].max(), rtol=1e-9)


def test_trajectory_evaluation_rejects_times_outside_the_domain():
    traj = jc.plan_waypoints(POINTS, TIMES)
    with pytest.raises(jc.InputError, match="within"):
        traj.position([5.0])
    with pytest.raises(jc.InputError, match="within"):
        traj.velocity([np.nan])


def test_float32_mode_raises_a_precision_error():
    code = (
        "import numpy as np, jaxcalli as jc\n"
        "try:\n"
        "    jc.solve_min_jerk(np.zeros((2, 3)), [0.0, 1.0])\n"
        "except jc.PrecisionError as e:\n"
        "    print('PRECISION', e)\n"
    )
    env = dict(os.environ, JAX_ENABLE_X64="0", JAX_PLATFORMS="cpu")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert "PRECISION" in out.stdout and "jax_enable_x64" in out.stdout, out.stderr


def test_banded_solver_equals_the_kkt_solve():
    a = jc.solve_min_jerk(POINTS, TIMES, spans=12, solver="kkt")
    b = jc.solve_min_jerk(POINTS, TIMES, spans=12, solver="banded")
    np.testing.assert_allclose(b.spline.control_points, a.spline.control_points, atol=1e-10)
    np.testing.assert_allclose(b.multipliers, a.multipliers, atol=1e-9)
    np.testing.assert_allclose(b.value, a.value, rtol=1e-10)


def test_every_plan_carries_the_segment_cost_and_its_gradient():
    traj = jc.plan_waypoints(POINTS, TIMES, spans=12)
    f = traj.stats["segment_cost"]
    grad = np.asarray(traj.stats["segment_cost_grad"])
    assert grad.shape == (3,)
    np.testing.assert_allclose(f, traj.stats["objective_m2"], rtol=1e-10)
    # central differences of the optimal value in each duration (an independent re-solve each)
    h = 1e-5
    for i in range(3):
        step = np.zeros(4)
        step[i + 1 :] = h
        up = float(jc.solve_min_jerk(POINTS, TIMES + step, spans=12).value)
        down = float(jc.solve_min_jerk(POINTS, TIMES - step, spans=12).value)
        np.testing.assert_allclose(grad[i], (up - down) / (2 * h), rtol=1e-6, atol=1e-12)


def test_resegmentation_keeps_the_total_time_and_lowers_the_cost():
    from jaxcalli.timing import TimingOptions

    times = np.array([0.0, 0.5, 3.0, 4.0])  # a badly timed middle segment
    before = jc.plan_waypoints(POINTS, times, spans=12)
    after = jc.plan_waypoints(POINTS, times, spans=12, resegment=TimingOptions(mode="fixed"))
    t_new = np.asarray(after.problem["waypoints"]["t"])
    assert t_new[0] == 0.0 and np.all(np.diff(t_new) > 0)
    np.testing.assert_allclose(t_new[-1], 4.0, rtol=1e-12)
    assert not np.allclose(t_new, times)
    assert after.stats["segment_cost"] < 0.9 * before.stats["segment_cost"]
    info = after.stats["resegment"]
    assert info["mode"] == "fixed" and info["iterations"] >= 1
    np.testing.assert_allclose(info["initial_segment_cost"], before.stats["segment_cost"], rtol=1e-9)
    free = jc.plan_waypoints(POINTS, times, spans=12, resegment=TimingOptions(mode="free", k_T=1e-3))
    assert free.duration != 4.0 and free.stats["resegment"]["k_T_m2_per_s"] == 1e-3
    with pytest.raises(jc.InputError, match="resegment"):
        jc.plan_waypoints(POINTS, times, resegment="fixed")
