"""When can the bounds be met? The shortest total time, exactly, by linear programs (HiGHS).

Scaling every waypoint time by ``c`` scales the accelerations by ``1 / c**2`` and velocities by
``1 / c``; with bounds containing 0 the set of feasible ``c`` is ``[c*, inf)``. For acceleration
bounds ``c*`` is exact, from one LP per axis (``minimise tau = c**2`` s.t.
``tau h**2 l <= L_u s <= tau h**2 u``); with velocity bounds it is bracketed by bisection on LP
feasibility. Host functions (numpy + scipy).
"""

from __future__ import annotations

import math

import numpy as np

from ..bounds import BoundSpec
from ..errors import InfeasibleError
from ..objective import MinJerkProblem, boundary_indices, boundary_values
from ..spline import derivative_maps_unit

__all__ = ["check_feasible", "shortest_feasible_duration"]


def _scale_lp(Cu, offset, lo, hi, h2) -> float:
    """``min tau`` s.t. ``tau h2 lo <= Cu x + offset <= tau h2 hi`` (one axis); inf if none."""
    from scipy.optimize import linprog

    n, r = Cu.shape[1], Cu.shape[0]
    A, b = [], []
    for sign, bound in ((1.0, np.full(r, float(hi))), (-1.0, np.full(r, float(lo)))):
        keep = np.isfinite(bound)
        if keep.any():
            # sign (Cu x + off) <= sign tau h2 bound  ->  sign Cu x - sign h2 bound tau <= -sign off
            A.append(np.hstack([sign * Cu[keep], -sign * h2 * bound[keep, None]]))
            b.append(-sign * offset[keep])
    if not A:
        return 0.0
    cost = np.zeros(n + 1)
    cost[-1] = 1.0
    res = linprog(cost, A_ub=np.vstack(A), b_ub=np.concatenate(b), bounds=[(None, None)] * n + [(0, None)], method="highs")
    return float(res.x[-1]) if res.status == 0 else math.inf


def _feasible_at(rows_acc, rows_vel, xF, free, fixed, box, h, c) -> bool:
    from scipy.optimize import linprog

    lo, hi, vlo, vhi = box
    for a in range(3):
        A, b = [], []
        for rows, l, u, factor in ((rows_acc, lo[a], hi[a], (h * c) ** 2), (rows_vel, vlo[a], vhi[a], h * c)):
            if rows is None:
                continue
            Cu, off = rows[:, free], rows[:, fixed] @ xF[:, a]
            if math.isfinite(u):
                A.append(Cu)
                b.append(u * factor - off)
            if math.isfinite(l):
                A.append(-Cu)
                b.append(off - l * factor)
        if A:
            res = linprog(
                np.zeros(len(free)), A_ub=np.vstack(A), b_ub=np.concatenate(b), bounds=[(None, None)] * len(free), method="highs"
            )
            if res.status == 2:
                return False
    return True


def shortest_feasible_duration(problem: MinJerkProblem, spec: BoundSpec, spans: int, rtol: float = 1e-6) -> float:
    """Shortest total time ``c * T`` at which the bounds can be met, scaling all waypoint times by ``c``.

    Host function (numpy + HiGHS). Exact (one LP per axis) for acceleration bounds; with velocity
    bounds, bisection on ``c`` to relative ``rtol``, returning the feasible end. The result is
    rounded up by ``rtol`` so that planning at it succeeds.
    """
    lo, hi, vlo, vhi = spec.box()
    duration = float(problem.duration)
    h = duration / spans
    vel, acc = derivative_maps_unit(spans)
    fixed, free = (np.asarray(i) for i in boundary_indices(spans))
    p = np.asarray(problem.waypoints)
    xF = np.asarray(boundary_values(p))
    rows_acc = acc[1:spans]
    tau = 0.0
    for a in range(3):
        tau = max(tau, _scale_lp(rows_acc[:, free], rows_acc[:, fixed] @ xF[:, a], lo[a], hi[a], h * h))
    c = math.sqrt(tau)
    if spec.has_velocity:
        rows_vel = vel[2:spans]
        box = (lo, hi, vlo, vhi)
        lo_c = max(c, 1e-6)
        if not _feasible_at(rows_acc, rows_vel, xF, free, fixed, box, h, lo_c):
            hi_c = 2 * lo_c
            while not _feasible_at(rows_acc, rows_vel, xF, free, fixed, box, h, hi_c):
                lo_c, hi_c = hi_c, 2 * hi_c
                if hi_c > 1e9:
                    return math.inf
            while hi_c - lo_c > rtol * hi_c:
                mid = 0.5 * (lo_c + hi_c)
                if _feasible_at(rows_acc, rows_vel, xF, free, fixed, box, h, mid):
                    hi_c = mid
                else:
                    lo_c = mid
            c = hi_c
        else:
            c = lo_c if c > 0 else 0.0
    return c * duration * (1 + rtol)


def check_feasible(problem: MinJerkProblem, spec: BoundSpec, spans: int) -> None:
    """Raise :class:`InfeasibleError` (one line, with ``min_duration``) unless the bounds can be met in time."""
    duration = float(problem.duration)
    shortest = shortest_feasible_duration(problem, spec, spans)
    if shortest > duration:
        what = "velocity and acceleration bounds" if spec.has_velocity else "acceleration/thrust bounds"
        if not math.isfinite(shortest):
            raise InfeasibleError(f"the {what} cannot be met at any total time", min_duration=None)
        raise InfeasibleError(
            f"the {what} cannot be met in {duration:.4g} s: the shortest total time that meets them is "
            f"{_round_up(shortest):.4g} s (scale the waypoint times by {_round_up(shortest / duration):.4g})",
            min_duration=shortest,
        )


def _round_up(value: float, digits: int = 4) -> float:
    if value <= 0 or not math.isfinite(value):
        return value
    e = math.floor(math.log10(value)) - digits + 1
    return math.ceil(value / 10**e - 1e-9) * 10**e
