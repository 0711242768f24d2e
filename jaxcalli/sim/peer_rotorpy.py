"""Peer cross-check: fly a jaxcalli plan in rotorpy with rotorpy's own vehicle and SE3 controller.

rotorpy (UPenn, ``pip install rotorpy``, the optional extra ``peers``) is an independent quadrotor
simulator: a rigid body with rotor dynamics and aerodynamic drag integrated by ``solve_ivp``, and
the geometric SE(3) tracking controller of Lee, Leok and McClamroch (2010). Nothing of
:mod:`jaxcalli.sim` is used, so the two simulators share only the plan and the error metric.

Two pieces:

* :class:`RotorpyTrajectory` is rotorpy's trajectory interface: ``update(t)`` returns the flat
  outputs ``x, x_dot, x_ddot, x_dddot, x_ddddot, yaw, yaw_dot`` of the *UAV*, the plan's brush tip
  plus the brush length along z (as :func:`jaxcalli.sim.simulate.uav_reference` without tilt
  compensation). ``t`` is clamped to ``[0, duration]`` (rotorpy calls ``update(inf)`` for the
  end point); outside it the derivatives are zero (hover). Snap is zero: the plan is a cubic
  B-spline, whose snap is impulses at the knots.
* :func:`fly_rotorpy` runs the closed loop (controller on the true state, rotorpy's
  ``Multirotor.step`` per control period, heading held at 0) from hover at the first point and
  returns the same tracking metrics as :func:`jaxcalli.sim.metrics.tracking_metrics` computes
  (UAV position against its reference, overall and while the plan has the brush on the board).

The peer has no board, brush or ground effect, and its default vehicle is rotorpy's AscTec
Hummingbird (0.5 kg), not the paper's 1 kg vehicle: it checks the *tracking* of the plan by a
different vehicle model and controller, not the writing. rotorpy is imported only inside
:func:`fly_rotorpy` and :func:`hummingbird_params`, so importing this module never needs it.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ..errors import InputError

__all__ = ["RotorpyTrajectory", "PeerFlight", "hummingbird_params", "fly_rotorpy", "peer_metrics"]


class RotorpyTrajectory:
    """rotorpy trajectory interface for a plan (``duration``, ``position/velocity/acceleration``).

    ``offset`` (m, (3,)) is added to the plan's position: the brush tip's plan becomes the UAV's
    reference (default ``(0, 0, brush_length)``).
    """

    def __init__(self, plan: Any, offset=(0.0, 0.0, 0.30)):
        self.duration = float(plan.duration)
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise InputError(f"the plan's duration must be positive and finite, got {plan.duration!r}")
        self.offset = np.asarray(offset, dtype=float).reshape(3)
        self._spline = plan.to_scipy() if hasattr(plan, "to_scipy") else None
        self._plan = plan

    def _derivative(self, t: float, order: int) -> np.ndarray:
        if self._spline is not None:
            return np.asarray(self._spline(t, nu=order), dtype=float).reshape(3)
        f = (self._plan.position, self._plan.velocity, self._plan.acceleration, getattr(self._plan, "jerk", None))[order]
        if f is None:
            return np.zeros(3)
        return np.asarray(f(np.array([t])), dtype=float).reshape(3)

    def update(self, t: float) -> dict:
        """Flat outputs at time ``t`` (s), clamped to ``[0, duration]``; ``t`` may be ``inf``."""
        t = float(t)
        if math.isnan(t):
            raise InputError("update(t) needs a time, got NaN")
        inside = 0.0 <= t <= self.duration
        tc = min(max(t, 0.0), self.duration)
        out = {"x": self._derivative(tc, 0) + self.offset}
        for key, order in (("x_dot", 1), ("x_ddot", 2), ("x_dddot", 3)):
            out[key] = self._derivative(tc, order) if inside else np.zeros(3)
        out["x_ddddot"] = np.zeros(3)
        out["yaw"] = 0.0
        out["yaw_dot"] = 0.0
        return out


class PeerFlight(NamedTuple):
    """A rotorpy flight sampled at the control rate: plan time (s), UAV position/velocity, references."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    p_ref: np.ndarray
    v_ref: np.ndarray
    tip_ref_z: np.ndarray


def hummingbird_params() -> dict:
    """rotorpy's own vehicle parameters (AscTec Hummingbird, 0.5 kg), a copy."""
    from rotorpy.vehicles.hummingbird_params import quad_params

    return dict(quad_params)


def fly_rotorpy(
    plan: Any,
    *,
    rate_hz: float = 100.0,
    hover_before_s: float = 1.0,
    hover_after_s: float = 2.0,
    brush_length: float = 0.30,
    board_z: float | None = None,
    quad_params: dict | None = None,
) -> PeerFlight:
    """Fly ``plan`` in rotorpy (its ``Multirotor`` and ``SE3Control``); needs ``pip install rotorpy``.

    The control runs every ``1 / rate_hz`` s on the true state and rotorpy integrates the vehicle
    over that period. ``board_z`` defaults to ``plan.board_z`` (0 if absent); it only marks the
    contact samples for the metrics.
    """
    try:
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError as e:  # pragma: no cover - exercised only without rotorpy
        raise ImportError("the rotorpy peer needs rotorpy: pip install 'jaxcalli[peers]' (or pip install rotorpy)") from e
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise InputError(f"rate_hz must be positive, got {rate_hz!r}")
    if not (hover_before_s >= 0 and hover_after_s >= 0):
        raise InputError("hover_before_s and hover_after_s must be >= 0")
    params = hummingbird_params() if quad_params is None else dict(quad_params)
    traj = RotorpyTrajectory(plan, offset=(0.0, 0.0, brush_length))
    bz = float(getattr(plan, "board_z", 0.0)) if board_z is None else float(board_z)
    dt = 1.0 / rate_hz
    n = int(round((hover_before_s + traj.duration + hover_after_s) / dt)) + 1
    t = np.arange(n) * dt - hover_before_s

    hover_speed = math.sqrt(params["mass"] * 9.81 / (params["num_rotors"] * params["k_eta"]))
    start = traj.update(0.0)
    state = {
        "x": start["x"].copy(),
        "v": np.zeros(3),
        "q": np.array([0.0, 0.0, 0.0, 1.0]),
        "w": np.zeros(3),
        "wind": np.zeros(3),
        "rotor_speeds": np.full(params["num_rotors"], hover_speed),
    }
    vehicle = Multirotor(params, initial_state=state, control_abstraction="cmd_motor_speeds")
    controller = SE3Control(params)
    p = np.empty((n, 3))
    v = np.empty((n, 3))
    p_ref = np.empty((n, 3))
    v_ref = np.empty((n, 3))
    for k in range(n):
        flat = traj.update(t[k])
        p[k], v[k], p_ref[k], v_ref[k] = state["x"], state["v"], flat["x"], flat["x_dot"]
        control = controller.update(t[k], state, flat)
        state = vehicle.step(state, control, dt)
    return PeerFlight(t=t, p=p, v=v, p_ref=p_ref, v_ref=v_ref, tip_ref_z=p_ref[:, 2] - brush_length - bz)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


def peer_metrics(f: PeerFlight) -> dict:
    """Tracking errors (mm, mm/s) of a peer flight, with the keys of ``tracking_metrics``."""
    planned = f.tip_ref_z <= 0.0
    e = f.p - f.p_ref
    ep = np.linalg.norm(e, axis=1)
    ev = np.linalg.norm(f.v - f.v_ref, axis=1)
    return {
        "rms_position_error_mm": 1e3 * _rms(ep),
        "max_position_error_mm": 1e3 * float(np.max(ep)),
        "rms_velocity_error_mm_s": 1e3 * _rms(ev),
        "rms_position_error_contact_mm": 1e3 * _rms(ep[planned]),
        "max_position_error_contact_mm": 1e3 * float(np.max(ep[planned], initial=0.0)) if planned.any() else float("nan"),
        "rms_velocity_error_contact_mm_s": 1e3 * _rms(ev[planned]),
        "rms_position_error_contact_xyz_mm": [1e3 * _rms(e[planned, i]) for i in range(3)],
        "planned_contact_s": float(np.count_nonzero(planned) * (f.t[1] - f.t[0])) if f.t.size > 1 else 0.0,
    }
