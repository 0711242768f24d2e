"""Closed-loop flight as one ``lax.scan`` over the simulation steps, ``vmap``-ed over UAVs.

The core takes reference arrays sampled at the simulation rate, never a planner object:
:class:`Reference` holds the brush tip's planned position, velocity and acceleration (K, 3), the
plan's convention (bearing at rest; the brush touches where ``z <= board_z``). The UAV's reference
is the tip's plus the brush length along z. One step, in order:

1. motion capture: the true position enters a latency buffer; every ``mocap_every`` steps the
   delayed, noisy sample corrects an alpha-beta estimator (which predicts in between, optionally
   with the planned acceleration as a known input, and optionally brings its estimate to now);
2. ground-station RPT outer loop (eq. 8) on the estimate, eq. 1-2 to inner-loop references;
3. brush contact, friction and bearing from the true state (:mod:`jaxcalli.sim.brush`);
4. vehicle step (:mod:`jaxcalli.sim.vehicle`) with ground effect and gusts.

The flight starts in steady hover at the first reference point with the integrators at their
equilibrium (as after a long hover there). Noise and gusts come from ``jax.random`` keys, so a
flight is a deterministic function of (references, parameters, key).
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import brush as _brush
from .params import GRAVITY, SensingParams, SimParams
from .rpt import GC, inner_loop_references, rpt_command, rpt_gains
from .vehicle import VehicleState, ground_effect_ratio, thrust_direction, vehicle_step

__all__ = ["LATENCY_BUFFER", "Reference", "Flight", "simulate", "simulate_batch", "uav_reference"]

LATENCY_BUFFER = 16  # static size of the latency buffer: SensingParams.latency_steps < 16


class Reference(NamedTuple):
    """Brush-tip reference at the simulation rate: position (m), velocity (m/s), acceleration (m/s^2).

    Arrays are (K, 3) for one UAV or (U, K, 3) for :func:`simulate_batch`.
    """

    p: jax.Array
    v: jax.Array
    a: jax.Array


class Flight(NamedTuple):
    """What the simulation records at each step (K, ...) (or (U, K, ...) when batched).

    ``p``, ``v``: the UAV's true position and velocity in W; ``p_ref``, ``v_ref``: its reference
    (tip reference plus brush offset); ``att``: roll, pitch, yaw (rad); ``thr``: throttle (-);
    ``tip``: bristle tip position (on the board while in contact); ``descent``: how far the tip
    would be below the board with the bearing at rest (m); ``bearing``: bearing compression (m);
    ``normal``: board reaction (N); ``width``: ink footprint width (m, 0 off the board);
    ``fault``: bearing pressed past its travel; ``p_est``: the estimator's position.
    """

    p: jax.Array
    v: jax.Array
    p_ref: jax.Array
    v_ref: jax.Array
    att: jax.Array
    thr: jax.Array
    tip: jax.Array
    descent: jax.Array
    bearing: jax.Array
    normal: jax.Array
    width: jax.Array
    fault: jax.Array
    p_est: jax.Array


class _Carry(NamedTuple):
    veh: VehicleState
    integral: jax.Array
    p_est: jax.Array
    v_est: jax.Array
    buffer: jax.Array
    gust: jax.Array


def uav_reference(ref: Reference, params: SimParams) -> Reference:
    """The UAV's reference: the tip's plus the brush offset.

    The offset is the brush length along z (the paper; velocity and acceleration unchanged). With
    ``params.tilt_compensation = 1`` it is the brush length along the thrust axis the planned
    acceleration needs, ``L (a_r + g e_z) / |a_r + g e_z|``, so the *tip* follows the plan when the
    UAV tilts; the offset's velocity (a central difference of the sampled offset; it needs the
    plan's jerk, piecewise constant for a cubic B-spline) is added to ``v``. The offset's
    acceleration would need the plan's snap, which for a cubic B-spline is a train of impulses at
    the knots (a jerk step over one 5 ms sample gave 3 degree attitude kicks at touchdown), so it
    is left out of ``a``: the loop tracks the smooth offset without its second derivative.
    """
    length = params.brush.length
    up = jnp.array([0.0, 0.0, 1.0])
    f = ref.a + GRAVITY * up[None, :]
    axis = f / jnp.linalg.norm(f, axis=1, keepdims=True)
    offset = length * (params.tilt_compensation * axis + (1.0 - params.tilt_compensation) * up[None, :])
    d_off: jax.Array = jnp.gradient(offset, params.dt, axis=0)  # type: ignore[assignment]  # one axis: one array
    return Reference(p=ref.p + offset, v=ref.v + d_off, a=ref.a)


def _tip(p, att, length):
    return p - length * thrust_direction(att)


def _initial_carry(p0, params: SimParams) -> _Carry:
    veh_p = params.vehicle
    gains = rpt_gains(params.rpt)
    thr_hover_ctrl = GC[0, 2] * GRAVITY
    att0 = jnp.zeros(3)
    # steady hover at p0: throttle that balances gravity with the ground effect at that height,
    # and the z integrator value that makes the controller command exactly that throttle
    ratio = params.disturbance.ground_effect * (ground_effect_ratio(p0[2] - params.board_z, veh_p) - 1.0) + 1.0
    thr0 = veh_p.mass * GRAVITY / (veh_p.thrust_per_throttle * ratio)
    # less what the ground-effect feedforward adds to a_r at rest there
    u_z = (thr0 - thr_hover_ctrl) / GC[0, 2] + params.ground_effect_feedforward * (1.0 - 1.0 / ratio) * GRAVITY
    integral0 = jnp.array([0.0, 0.0, u_z / gains.k_int[2]])
    return _Carry(
        veh=VehicleState(p=p0, v=jnp.zeros(3), att=att0, thr=thr0),
        integral=integral0,
        p_est=p0,
        v_est=jnp.zeros(3),
        buffer=jnp.broadcast_to(p0, (LATENCY_BUFFER, 3)),
        gust=jnp.zeros(3),
    )


def _estimate(p_est, v_est, meas, sample, a_late, sp: SensingParams, dt):
    """One step of the alpha-beta estimator of the position ``latency`` ago, and its value brought to now.

    ``p_est``, ``v_est`` (3,): the estimate (m, m/s) of the state at the last step's sample time;
    ``meas`` (3,): the delayed, noisy position (m), used where ``sample``; ``a_late`` (3,): the
    planned acceleration (m/s^2) at that time. Returns ``(p_est, v_est, p_now, v_now)``.

    With ``sp.plan_acceleration = 1`` the prediction integrates ``a_late`` (a known input, as a
    Kalman filter's control input), and so does the latency prediction. Without it, under a
    sustained acceleration ``A`` the filter's velocity settles ``A T (alpha / beta - 1/2)`` behind
    (``T`` the sample period; 25 ms of ``A`` at the defaults) and ``v_est`` is that of ``latency``
    ago (another 10 ms): the outer loop takes the lagging estimate for tracking and the vehicle
    drifts by the lag (tablet.json's third stroke: 10 mm/s over a 0.6 s press).
    """
    u = sp.plan_acceleration * a_late
    p_pred = p_est + v_est * dt + 0.5 * u * dt**2
    v_pred = v_est + u * dt
    r = jnp.where(sample, meas - p_pred, 0.0)
    p_est = p_pred + sp.alpha * r
    v_est = v_pred + sp.beta * r / (dt * sp.mocap_every)
    lead = sp.latency_steps * dt
    p_now = p_est + sp.predict_latency * (v_est * lead + 0.5 * u * lead**2)
    v_now = v_est + sp.predict_latency * u * lead
    return p_est, v_est, p_now, v_now


def _step(params: SimParams, carry: _Carry, xs):
    k, p_r, v_r, a_r, a_late, tip_r, tip_v, noise, gust_noise = xs
    sp, dp, bp, vp = params.sensing, params.disturbance, params.brush, params.vehicle
    dt = params.dt
    veh = carry.veh

    # 1. motion capture and estimator
    buffer = jnp.concatenate([veh.p[None], carry.buffer[:-1]], axis=0)
    meas = buffer[sp.latency_steps] + sp.noise * noise
    p_est, v_est, p_now, v_now = _estimate(carry.p_est, carry.v_est, meas, (k % sp.mocap_every) == 0, a_late, sp, dt)
    p_c = sp.use_truth * veh.p + (1.0 - sp.use_truth) * p_now
    v_c = sp.use_truth * veh.v + (1.0 - sp.use_truth) * v_now

    # 2. outer loop (eq. 8) and eq. 1-2
    gains = rpt_gains(params.rpt)
    # optional (not in the paper): feed forward the board reaction the plan implies, i.e. the
    # brush model at the planned tip: the normal force (the brush weight the board takes plus the
    # bearing spring) and the bristles' Coulomb friction against the planned tip velocity
    n_plan = _brush.normal_force(params.board_z - tip_r[2], bp)
    f_plan = _brush.friction_force(n_plan, tip_v[:2], bp)
    a_r = a_r.at[2].add(-params.contact_feedforward * n_plan / vp.mass)
    a_r = a_r.at[:2].add(-params.friction_feedforward * f_plan / vp.mass)
    # optional (not in the paper): the thrust gain of the ground effect at the planned height
    # (vehicle.ground_effect_ratio), so that the commanded thrust, multiplied by it, gives a_r
    gain = dp.ground_effect * (ground_effect_ratio(p_r[2] - params.board_z, vp) - 1.0) + 1.0
    a_r = a_r.at[2].add(-params.ground_effect_feedforward * (1.0 - 1.0 / gain) * (GRAVITY + a_r[2]))
    a_c = rpt_command(gains, carry.integral, p_r, v_r, a_r, p_c, v_c)
    integral = carry.integral + (p_r - p_c) * dt
    thr_c, phi_c, theta_c = inner_loop_references(a_c, 0.0, GC[0, 2] * GRAVITY)
    att_c = jnp.stack([phi_c, theta_c, jnp.zeros_like(phi_c)])

    # 3. brush and board (true state)
    tip_free = _tip(veh.p, veh.att, bp.length)
    descent = params.board_z - tip_free[2]
    c = _brush.contact(descent, bp)
    friction = dp.brush_friction * _brush.friction_force(c.normal, veh.v[:2], bp)
    force = jnp.concatenate([friction, c.normal[None]])
    tip = jnp.concatenate([tip_free[:2], jnp.minimum(tip_free[2], params.board_z)[None]])

    # 4. disturbances and vehicle
    ratio = dp.ground_effect * (ground_effect_ratio(veh.p[2] - params.board_z, vp) - 1.0) + 1.0
    phi = jnp.exp(-dt / dp.gust_time_constant)
    gust = phi * carry.gust + dp.gust_std * jnp.sqrt(1.0 - phi**2) * gust_noise
    veh_next = vehicle_step(veh, thr_c, att_c, force, carry.gust + jnp.asarray(dp.steady_accel), ratio, vp, dt)

    out = Flight(
        p=veh.p,
        v=veh.v,
        p_ref=p_r,
        v_ref=v_r,
        att=veh.att,
        thr=veh.thr,
        tip=tip,
        descent=descent,
        bearing=c.bearing,
        normal=c.normal,
        width=c.width,
        fault=c.fault,
        p_est=p_c,
    )
    return _Carry(veh_next, integral, p_est, v_est, buffer, gust), out


def _simulate_one(ref: Reference, params: SimParams, key) -> Flight:
    uav = uav_reference(ref, params)
    n = uav.p.shape[0]
    k_noise, k_gust = jax.random.split(key)
    noise = jax.random.normal(k_noise, (n, 3), dtype=uav.p.dtype)
    gust_noise = jax.random.normal(k_gust, (n, 3), dtype=uav.p.dtype)
    carry = _initial_carry(uav.p[0], params)
    steps = jnp.arange(n)
    a_late = uav.a[jnp.maximum(steps - params.sensing.latency_steps, 0)]  # at the motion-capture sample's time
    xs = (steps, uav.p, uav.v, uav.a, a_late, ref.p, ref.v, noise, gust_noise)
    _, flight = jax.lax.scan(partial(_step, params), carry, xs)
    return flight


@jax.jit
def simulate(ref: Reference, params: SimParams, key) -> Flight:
    """Fly one UAV along the tip reference ``ref`` (K, 3); ``key`` a ``jax.random`` key."""
    return _simulate_one(ref, params, key)


@jax.jit
def simulate_batch(ref: Reference, params: SimParams, keys) -> Flight:
    """Fly U UAVs at once (``vmap``): ``ref`` arrays (U, K, 3), ``keys`` (U, ...) one key per UAV."""
    return jax.vmap(_simulate_one, in_axes=(0, None, 0))(ref, params, keys)
