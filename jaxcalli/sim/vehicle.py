"""Quadrotor translational dynamics driven by thrust and attitude, inner loops as closed-loop lags.

The roll/pitch inner loop (PX4FMU in the paper) is modelled by its closed-loop response, first order
with bandwidth ``VehicleParams.attitude_bandwidth`` (about 25 rad/s); the throttle reaches the rotors
through a first-order motor lag. Thrust points along the body's up axis; attitude angles are
Z-Y-X Euler angles in the paper's north-east-down style frame N (``N = P W``, ``P = diag(1,-1,-1)``).

Ground effect: Cheeseman, I. C. and Bennett, W. E. (1955), "The effect of the ground on a helicopter
rotor in forward flight", ARC R&M 3021. For a rotor of radius R at height h above the ground plane,
in hover, ``T_IGE / T_OGE = 1 / (1 - (R / (4 h))^2)`` at equal power, i.e. the same throttle gives
more thrust near the pad. The height is clipped below at ``ground_effect_min_height`` (the formula
diverges at h = R/4). Rotors of a quadrotor interact and the model is known to underestimate the
effect for multirotors close to the ground (h < 2R); here h is about 2.4 R while writing.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .params import GRAVITY, VehicleParams
from .rpt import FRAME_W_TO_N

__all__ = ["VehicleState", "rotation_n", "thrust_direction", "ground_effect_ratio", "vehicle_step"]


class VehicleState(NamedTuple):
    """Position (m) and velocity (m/s) in W, attitude (roll, pitch, yaw; rad) in N, throttle (-)."""

    p: jax.Array
    v: jax.Array
    att: jax.Array
    thr: jax.Array


def rotation_n(att) -> jax.Array:
    """Z-Y-X rotation ``Rz(psi) Ry(theta) Rx(phi)`` from body (forward-right-down) to N."""
    phi, theta, psi = att[0], att[1], att[2]
    cf, sf = jnp.cos(phi), jnp.sin(phi)
    ct, st = jnp.cos(theta), jnp.sin(theta)
    cp, sp = jnp.cos(psi), jnp.sin(psi)
    return jnp.array(
        [
            [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
            [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
            [-st, ct * sf, ct * cf],
        ]
    )


def thrust_direction(att) -> jax.Array:
    """Unit vector of the thrust (the body's up axis, ``-z_body``) in the board frame W."""
    return FRAME_W_TO_N @ (rotation_n(att) @ jnp.array([0.0, 0.0, -1.0]))


def ground_effect_ratio(height, params: VehicleParams):
    """Cheeseman & Bennett (1955): thrust gain ``1 / (1 - (R / 4h)^2)`` at rotor height ``height``."""
    h = jnp.maximum(height, params.ground_effect_min_height)
    return 1.0 / (1.0 - (params.rotor_radius / (4.0 * h)) ** 2)


def vehicle_step(s: VehicleState, thr_cmd, att_cmd, force, accel, thrust_gain, params: VehicleParams, dt) -> VehicleState:
    """Advance one step of ``dt`` seconds.

    ``thr_cmd`` (-) and ``att_cmd`` (roll, pitch, yaw; rad) are the inner-loop references;
    ``force`` (N, in W) is the external force (board contact), ``accel`` (m/s^2) an extra
    acceleration (gusts), ``thrust_gain`` the ground-effect ratio. Translation integrates the
    acceleration held over the step exactly; the first-order lags are discretised exactly.
    """
    thrust = params.thrust_per_throttle * s.thr * thrust_gain
    gravity = jnp.array([0.0, 0.0, -GRAVITY * params.mass])
    f = thrust * thrust_direction(s.att) + gravity - params.drag * s.v + force
    a = f / params.mass + accel
    p = s.p + s.v * dt + 0.5 * a * dt**2
    v = s.v + a * dt
    tilt = jnp.clip(att_cmd[:2], -params.max_tilt, params.max_tilt)
    target = jnp.concatenate([tilt, att_cmd[2:]])
    att = s.att + (1.0 - jnp.exp(-params.attitude_bandwidth * dt)) * (target - s.att)
    thr_target = jnp.clip(thr_cmd, 0.0, params.max_throttle)
    thr = s.thr + (1.0 - jnp.exp(-dt / params.throttle_time_constant)) * (thr_target - s.thr)
    return VehicleState(p=p, v=v, att=att, thr=thr)
