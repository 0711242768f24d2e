"""RPT outer loop: closed-loop poles of eq. 9, eq. 1-2 signs, step and ramp responses, zero error."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import signal

from jaxcalli.sim.params import GRAVITY, RPT_XY, RPT_Z, AxisRPT, VehicleParams, default_sim_params
from jaxcalli.sim.rpt import closed_loop_matrix, error_poles, inner_loop_references, rpt_gains
from jaxcalli.sim.simulate import Reference, simulate
from jaxcalli.sim.vehicle import thrust_direction

K = 6000  # 30 s at 200 Hz: one compiled shape shared by the simulation tests in this file


def _sorted(z):
    z = np.asarray(z, dtype=complex)
    return z[np.lexsort((z.imag, z.real))]


@pytest.mark.parametrize("p", [RPT_XY, RPT_Z, AxisRPT(0.5, 1.772, 0.5, 0.2), AxisRPT(2.0, 3.0, 1.5, 0.7)])
def test_closed_loop_eigenvalues_are_eq9_poles(p):
    eig = np.linalg.eigvals(np.asarray(closed_loop_matrix(p)))
    expected = np.concatenate([np.asarray(error_poles(p)), np.zeros(3)])
    np.testing.assert_allclose(_sorted(eig), _sorted(expected), atol=1e-6)  # triple zero: ~eps^(1/3)
    # the error poles alone, from the polynomial the gains define, to rounding
    g = rpt_gains(p)
    roots = np.roots([1.0, float(g.k_d), float(g.k_p), float(g.k_int)])
    np.testing.assert_allclose(_sorted(roots), _sorted(error_poles(p)), rtol=1e-12, atol=1e-12)


def test_paper_poles_values():
    # x/y: (s + 0.2)(s^2 + 1.772 s + 3.1400); z: (s + 0.23)(s^2 + 2.7575 s + 4.3639)
    np.testing.assert_allclose(np.sort(np.asarray(error_poles(RPT_XY)).real), [-0.886, -0.886, -0.2], atol=1e-12)
    g = rpt_gains(RPT_Z)
    np.testing.assert_allclose(
        [g.k_d, g.k_p, g.k_int], [2 * 0.66 * 2.089 + 0.23, 2.089**2 + 2 * 0.66 * 2.089 * 0.23, 0.23 * 2.089**2], rtol=1e-14
    )


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_gc_conversion_gives_commanded_acceleration(axis):
    """Eq. 1-2 in the board frame: the attitude and throttle it commands produce the acceleration asked."""
    vp = VehicleParams()
    a_c = jnp.zeros(3).at[axis].set(0.3)
    thr, phi, theta = inner_loop_references(a_c, 0.0, 0.0334 * GRAVITY)
    att = jnp.stack([phi, theta, 0.0])
    a = vp.thrust_per_throttle * thr * thrust_direction(att) / vp.mass - jnp.array([0.0, 0.0, GRAVITY])
    # Gc is a small-angle gain: a tilt of 0.03 rad loses g (1 - cos) = 5e-3 m/s^2 of lift, no sign errors
    np.testing.assert_allclose(np.asarray(a), np.asarray(a_c), atol=5e-3)


def _quiet_params(**dist):
    p = default_sim_params()
    return p._replace(
        sensing=p.sensing._replace(use_truth=1.0, noise=0.0),
        disturbance=p.disturbance._replace(ground_effect=0.0, brush_friction=0.0, **dist),
        board_z=-10.0,  # far below: no contact
    )


def _step_ramp_reference():
    dt = 1.0 / 200.0
    t = np.arange(K) * dt
    on = (t >= 1.0).astype(float)
    p = np.stack([0.05 * on, 0.05 * (t - 1.0) * on, 1.0 + 0.05 * on], axis=1)
    v = np.stack([0 * t, 0.05 * on, 0 * t], axis=1)
    return t, Reference(jnp.asarray(p), jnp.asarray(v), jnp.zeros((K, 3)))


def test_step_and_ramp_match_linear_closed_loop():
    """x step (no v_r), y ramp (with v_r), z step: the full vehicle follows the linear RPT loop."""
    t, ref = _step_ramp_reference()
    params = _quiet_params()
    f = simulate(ref, params, jax.random.key(0))
    p = np.asarray(f.p)
    gains = rpt_gains(params.rpt)
    for axis, with_velocity in [(0, False), (1, True), (2, False)]:
        kd, kp, ki = (float(g[axis]) for g in (gains.k_d, gains.k_p, gains.k_int))
        num = [kd, kp, ki] if with_velocity else [kp, ki]
        r = np.asarray(f.p_ref[:, axis])  # the UAV's reference: tip plus brush length in z
        _, y, _ = signal.lsim((num, [1.0, kd, kp, ki]), r - r[0], t)
        dev = np.max(np.abs(p[:, axis] - r[0] - y))
        assert dev < 1.5e-3, (axis, dev)  # inner-loop and motor lags: about 1 mm on a 5 cm step
        err = r - p[:, axis]
        assert np.max(np.abs(err)) > 5e-3  # the response is not trivially the reference
        assert abs(err[-1]) < 5e-4 and np.max(np.abs(err[-200:])) < 5e-4  # zero steady-state error


def test_integral_action_removes_steady_wind():
    """A steady 0.2 m/s^2 wind in x and z: zero steady-state error (integral), not a P-D offset."""
    t, ref = _step_ramp_reference()
    hold = Reference(jnp.broadcast_to(ref.p[0], (K, 3)), jnp.zeros((K, 3)), jnp.zeros((K, 3)))
    f = simulate(hold, _quiet_params(steady_accel=(0.2, 0.0, -0.2)), jax.random.key(0))
    err = np.asarray(f.p_ref - f.p)
    kp = np.asarray(rpt_gains(default_sim_params().rpt).k_p)
    assert np.max(np.abs(err[:, 0])) > 0.5 * 0.2 / kp[0]  # the wind did displace the UAV
    np.testing.assert_allclose(err[-1], 0.0, atol=2e-4)
    np.testing.assert_allclose(err[:, 1], 0.0, atol=1e-9)  # y untouched
