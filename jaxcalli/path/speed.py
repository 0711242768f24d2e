"""Speed profiles from rest to rest: the time of every leg between waypoints.

A leg covers arc lengths ``s`` (its nodes) with the speed capped at each node (corners, the ends
at rest), reached from each other with acceleration at most ``a``; between two nodes the speed
accelerates, cruises and brakes. All NumPy, on the host.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["arc_length", "corner_speeds", "profile_times", "ramp_time"]


def arc_length(p: np.ndarray) -> np.ndarray:
    """``(K,)`` cumulative length along the polyline ``p`` ``(K, 2)``, starting at 0."""
    if p.shape[0] < 2:
        return np.zeros(p.shape[0])
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])


def ramp_time(d: float, v0: float, v1: float, vmax: float, a: float) -> float:
    """Time to cover ``d`` starting at ``v0`` and ending at ``v1`` with acceleration ``a`` and top speed ``vmax``.

    Needs ``|v1^2 - v0^2| <= 2 a d`` (the node speeds of :func:`profile_times` satisfy it).
    """
    one = lambda x: np.asarray([x], dtype=np.float64)
    return float(_ramp_times(one(d), one(v0), one(v1), one(vmax), a)[0])


def profile_times(s: np.ndarray, vcap: np.ndarray, vmax, a: float) -> np.ndarray:
    """Segment times along arc lengths ``s`` (nodes) for a speed profile that starts and ends at rest.

    Speeds at the nodes: at most ``vcap`` (0 at both ends), reached from each other with
    acceleration at most ``a`` (forward and backward pass); between nodes the speed accelerates,
    cruises at ``vmax`` (a scalar or one per segment) and brakes (:func:`ramp_time`).
    """
    d = np.diff(s)
    vseg = np.broadcast_to(np.asarray(vmax, dtype=np.float64), d.shape)
    v = np.asarray(vcap, dtype=np.float64).copy()
    v[1:] = np.minimum(v[1:], vseg)
    v[:-1] = np.minimum(v[:-1], vseg)
    v[0] = v[-1] = 0.0
    vs, reach = v.tolist(), (2.0 * a * d).tolist()  # the passes on Python floats: the same IEEE operations
    for i in range(1, len(vs)):
        vs[i] = min(vs[i], math.sqrt(vs[i - 1] ** 2 + reach[i - 1]))
    for i in range(len(vs) - 2, -1, -1):
        vs[i] = min(vs[i], math.sqrt(vs[i + 1] ** 2 + reach[i]))
    v = np.asarray(vs)
    return _ramp_times(d, v[:-1], v[1:], vseg, a)


def _ramp_times(d: np.ndarray, v0: np.ndarray, v1: np.ndarray, vmax: np.ndarray, a: float) -> np.ndarray:
    """:func:`ramp_time` of every segment at once: accelerate and brake where the two parts meet
    below ``vmax``, else accelerate, cruise at ``vmax`` and brake."""
    peak2 = a * d + 0.5 * (v0 * v0 + v1 * v1)  # speed^2 where the accelerating and braking parts meet
    meet = peak2 <= vmax * vmax
    ramp = (2.0 * np.sqrt(np.where(meet, peak2, 0.0)) - v0 - v1) / a
    cruise = d - (2.0 * vmax * vmax - v0 * v0 - v1 * v1) / (2.0 * a)
    with np.errstate(divide="ignore", invalid="ignore"):  # vmax = inf only where the ramps meet
        flat = (2.0 * vmax - v0 - v1) / a + cruise / vmax
    return np.where(d <= 0.0, 0.0, np.where(meet, ramp, flat))


def corner_speeds(tp: np.ndarray, vmax: float, a: float, cut: float) -> np.ndarray:
    """Speed cap at each turning point ``tp`` ``(M, 2)``.

    The brush takes the corner as an arc that cuts at most ``cut`` inside it, at centripetal
    acceleration ``a``: ``v = sqrt(a r)``, ``r = cut / (sec(theta / 2) - 1)`` for a turn of
    ``theta``. On a polyline that follows a curve of radius ``R`` within ``cut`` this gives about
    ``sqrt(a R)``, the speed at which the curve itself is taken at ``a``.
    """
    v = np.full(tp.shape[0], float(vmax))
    if tp.shape[0] < 3:
        return v
    u, w = tp[1:-1] - tp[:-2], tp[2:] - tp[1:-1]
    nu, nw = np.hypot(u[:, 0], u[:, 1]), np.hypot(w[:, 0], w[:, 1])
    turn = (nu > 0) & (nw > 0)
    dot = u[:, 0] * w[:, 0] + u[:, 1] * w[:, 1]
    c = np.clip(dot / np.where(turn, nu * nw, 1.0), -1.0, 1.0)
    sec1 = 1.0 / np.maximum(np.cos(0.5 * np.arccos(c)), 1e-9) - 1.0
    cap = turn & (sec1 > 0)
    v[1:-1] = np.where(cap, np.minimum(vmax, np.sqrt(a * cut / np.where(cap, sec1, 1.0))), v[1:-1])
    return v
