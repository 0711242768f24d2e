"""Speed profiles from rest to rest: the time of every leg between waypoints.

A leg covers arc lengths ``s`` (its nodes) with the speed capped at each node (corners, the ends
at rest), reached from each other with acceleration at most ``a``; between two nodes the speed
accelerates, cruises and brakes. All NumPy, on the host.
"""

from __future__ import annotations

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
    if d <= 0.0:
        return 0.0
    peak2 = a * d + 0.5 * (v0 * v0 + v1 * v1)  # speed^2 where the accelerating and braking parts meet
    if peak2 <= vmax * vmax:
        vp = np.sqrt(peak2)
        return (2.0 * vp - v0 - v1) / a
    cruise = d - (2.0 * vmax * vmax - v0 * v0 - v1 * v1) / (2.0 * a)
    return (2.0 * vmax - v0 - v1) / a + cruise / vmax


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
    for i in range(1, v.shape[0]):
        v[i] = min(v[i], np.sqrt(v[i - 1] ** 2 + 2.0 * a * d[i - 1]))
    for i in range(v.shape[0] - 2, -1, -1):
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2.0 * a * d[i]))
    return np.array([ramp_time(float(d[i]), float(v[i]), float(v[i + 1]), float(vseg[i]), a) for i in range(d.shape[0])])


def corner_speeds(tp: np.ndarray, vmax: float, a: float, cut: float) -> np.ndarray:
    """Speed cap at each turning point ``tp`` ``(M, 2)``.

    The brush takes the corner as an arc that cuts at most ``cut`` inside it, at centripetal
    acceleration ``a``: ``v = sqrt(a r)``, ``r = cut / (sec(theta / 2) - 1)`` for a turn of
    ``theta``. On a polyline that follows a curve of radius ``R`` within ``cut`` this gives about
    ``sqrt(a R)``, the speed at which the curve itself is taken at ``a``.
    """
    v = np.full(tp.shape[0], vmax)
    for j in range(1, tp.shape[0] - 1):
        u, w = tp[j] - tp[j - 1], tp[j + 1] - tp[j]
        nu, nw = float(np.hypot(*u)), float(np.hypot(*w))
        if nu <= 0 or nw <= 0:
            continue
        c = float(np.clip(np.dot(u, w) / (nu * nw), -1.0, 1.0))
        half = 0.5 * np.arccos(c)
        sec1 = 1.0 / max(np.cos(half), 1e-9) - 1.0
        if sec1 > 0:
            v[j] = min(vmax, np.sqrt(a * cut / sec1))
    return v
