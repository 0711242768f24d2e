"""When can the bounds be met? The shortest time scale, by linear programs (HiGHS).

Scaling every waypoint time by ``c`` (the span count fixed) keeps the spline's shape in normalised
time and divides accelerations by ``c**2``, velocities by ``c``; with bounds that contain 0 the set
of feasible ``c`` is ``[c*, inf)``.

- :func:`shortest_scale` finds ``c*`` for the bounds alone (rest at both ends), or, with ``fit``,
  for the bounds *and* the pen-down waypoints held within a tolerance of their positions (per axis,
  x and y; a relaxation of "within the tolerance" in the plane). The second is what writing the
  character needs: the first is the rest-to-rest time from start to end and can be a few per cent of
  it. For acceleration bounds ``c*`` is exact, from one LP per axis (``minimise tau = c**2`` s.t.
  ``tau h**2 l <= L_u s <= tau h**2 u``); with velocity bounds it is bracketed by bisection on LP
  feasibility.
- :func:`check_feasible` raises :class:`~jaxcalli.errors.InfeasibleError` when the bounds alone
  cannot be met at the problem's own times.

Host functions (numpy + scipy).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..bounds import Bounds, BoundSpec
from ..errors import InfeasibleError, InputError
from ..objective import MinJerkProblem, boundary_indices, boundary_values
from ..spline import DEGREE, derivative_maps_unit, evaluate_numpy

__all__ = ["Fit", "check_feasible", "shortest_feasible_duration", "shortest_scale"]

_FIT_AXES = (0, 1)
"""The axes whose waypoints :class:`Fit` holds (the board plane; z carries the brush press)."""


class Fit(NamedTuple):
    """Waypoints that a plan must hold: ``mask`` ``(N,)`` bool (e.g. the pen-down ones) within
    ``tolerance`` (m) per axis of the board plane."""

    mask: np.ndarray
    tolerance: float


class _Axis(NamedTuple):
    """One axis's LP data, in the free control points ``x``: rows ``A x + a`` to bound by ``tau``
    (acceleration, scale ``h**2``) or ``c`` (velocity, scale ``h``), and the fixed fit box."""

    acc: np.ndarray
    acc_off: np.ndarray
    vel: np.ndarray | None
    vel_off: np.ndarray | None
    fit: np.ndarray | None
    fit_lo: np.ndarray | None
    fit_hi: np.ndarray | None


def _axes(problem: MinJerkProblem, spans: int, velocity: bool, fit: Fit | None) -> list[_Axis]:
    vel, acc = derivative_maps_unit(spans)
    fixed, free = (np.asarray(i) for i in boundary_indices(spans))
    p = np.asarray(problem.waypoints, dtype=np.float64)
    xF = np.asarray(boundary_values(p))
    rows_acc, rows_vel = acc[1:spans], vel[2:spans]
    H = None
    if fit is not None:
        mask = np.asarray(fit.mask, bool)
        if mask.shape != (p.shape[0],):
            raise InputError(f"fit.mask must have one entry per waypoint ({p.shape[0]}), got shape {mask.shape}")
        t = np.asarray(problem.times, dtype=np.float64)
        H = evaluate_numpy(np.eye(spans + DEGREE), float(t[-1]), t[mask])  # (K, n) basis values, no compile
    out = []
    for a in range(3):
        held = H is not None and a in _FIT_AXES and H.shape[0] > 0
        d = p[np.asarray(fit.mask, bool), a] if held and fit is not None else None
        out.append(
            _Axis(
                rows_acc[:, free],
                rows_acc[:, fixed] @ xF[:, a],
                rows_vel[:, free] if velocity else None,
                rows_vel[:, fixed] @ xF[:, a] if velocity else None,
                H[:, free] if held and H is not None else None,
                None if d is None or H is None or fit is None else d - fit.tolerance - H[:, fixed] @ xF[:, a],
                None if d is None or H is None or fit is None else d + fit.tolerance - H[:, fixed] @ xF[:, a],
            )
        )
    return out


def _two_sided(A, off, lo, hi, factor, A_ub, b_ub, tau_col=None) -> None:
    """Append ``factor lo <= A x + off <= factor hi`` (finite sides) to ``A_ub x <= b_ub``; with
    ``tau_col`` the factor multiplies the extra variable ``tau`` instead of being a number."""
    for sign, bound in ((1.0, hi), (-1.0, lo)):
        if not math.isfinite(bound):
            continue
        if tau_col is None:
            A_ub.append(sign * A)
            b_ub.append(sign * (factor * bound - off))
        else:  # sign (A x + off) <= sign tau factor bound
            A_ub.append(np.hstack([sign * A, np.full((A.shape[0], 1), -sign * factor * bound)]))
            b_ub.append(-sign * off)


def _fit_rows(ax: _Axis, A_ub, b_ub, extra: int) -> None:
    if ax.fit is None or ax.fit_lo is None or ax.fit_hi is None:
        return
    pad = np.zeros((ax.fit.shape[0], extra))
    A_ub.append(np.hstack([ax.fit, pad]))
    b_ub.append(ax.fit_hi)
    A_ub.append(np.hstack([-ax.fit, pad]))
    b_ub.append(-ax.fit_lo)


def _min_tau(ax: _Axis, lo: float, hi: float, h2: float) -> float:
    """``min tau`` s.t. ``tau h2 lo <= acc rows <= tau h2 hi`` and the fit box (one axis); inf if none."""
    from scipy.optimize import linprog

    A_ub: list = []
    b_ub: list = []
    _two_sided(ax.acc, ax.acc_off, lo, hi, h2, A_ub, b_ub, tau_col=True)
    if not A_ub:  # no acceleration bound on this axis: any scale
        return 0.0
    _fit_rows(ax, A_ub, b_ub, 1)
    n = ax.acc.shape[1]
    cost = np.zeros(n + 1)
    cost[-1] = 1.0
    res = linprog(cost, A_ub=np.vstack(A_ub), b_ub=np.concatenate(b_ub), bounds=[(None, None)] * n + [(0, None)], method="highs")
    return float(res.x[-1]) if res.status == 0 else math.inf


def _feasible(ax: _Axis, lo, hi, vlo, vhi, acc_factor, vel_factor) -> bool:
    from scipy.optimize import linprog

    A_ub: list = []
    b_ub: list = []
    _two_sided(ax.acc, ax.acc_off, lo, hi, acc_factor, A_ub, b_ub)
    if ax.vel is not None:
        _two_sided(ax.vel, ax.vel_off, vlo, vhi, vel_factor, A_ub, b_ub)
    _fit_rows(ax, A_ub, b_ub, 0)
    if not A_ub:
        return True
    n = ax.acc.shape[1]
    res = linprog(np.zeros(n), A_ub=np.vstack(A_ub), b_ub=np.concatenate(b_ub), bounds=[(None, None)] * n, method="highs")
    return res.status != 2


def _box(spec: BoundSpec | Bounds) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """``(accel lower, upper, velocity lower, upper, has velocity)`` of a spec or of its boxes."""
    if isinstance(spec, BoundSpec):
        return (*spec.box(), spec.has_velocity)
    lo, hi, vlo, vhi = (np.asarray(a, dtype=np.float64) for a in spec)
    return lo, hi, vlo, vhi, bool(np.isfinite(vlo).any() or np.isfinite(vhi).any())


def shortest_scale(
    problem: MinJerkProblem, spec: BoundSpec | Bounds, spans: int, fit: Fit | None = None, rtol: float = 1e-6
) -> float:
    """The smallest ``c`` such that, with every waypoint time scaled by ``c`` (``spans`` fixed), a spline
    at rest at both ends meets the bounds (and holds the ``fit`` waypoints): see the module doc.

    Host function (numpy + HiGHS); ``inf`` when no scale does (only possible with ``fit``). Exact for
    acceleration bounds (one LP per axis); with velocity bounds, bisection to relative ``rtol``
    returning the feasible end. The result is rounded up by ``rtol``.
    """
    lo, hi, vlo, vhi, velocity = _box(spec)
    h = float(problem.duration) / spans
    axes = _axes(problem, spans, velocity, fit)
    tau = max(_min_tau(ax, lo[a], hi[a], h * h) for a, ax in enumerate(axes))
    c = math.sqrt(tau)
    if velocity and math.isfinite(c):

        def ok(k: float) -> bool:
            return all(_feasible(ax, lo[a], hi[a], vlo[a], vhi[a], (h * k) ** 2, h * k) for a, ax in enumerate(axes))

        lo_c = max(c, 1e-6)
        if not ok(lo_c):
            hi_c = 2 * lo_c
            while not ok(hi_c):
                lo_c, hi_c = hi_c, 2 * hi_c
                if hi_c > 1e9:
                    return math.inf
            while hi_c - lo_c > rtol * hi_c:
                mid = 0.5 * (lo_c + hi_c)
                hi_c, lo_c = (mid, lo_c) if ok(mid) else (hi_c, mid)
            c = hi_c
        elif c == 0:
            c = 0.0
        else:
            c = lo_c
    return c * (1 + rtol)


def shortest_feasible_duration(problem: MinJerkProblem, spec: BoundSpec | Bounds, spans: int, rtol: float = 1e-6) -> float:
    """Shortest total time ``c * T`` at which the bounds alone can be met, scaling all waypoint times by ``c``
    (:func:`shortest_scale` without a fit: the rest-to-rest time, a lower bound on the time that
    writes the character). Host function (numpy + HiGHS), rounded up by ``rtol``.

    Raises:
        InputError: ``problem`` is not a valid problem (:func:`jaxcalli._checks.check_problem`),
            ``spec`` not a :class:`~jaxcalli.BoundSpec` (or its ``Bounds``), ``spans`` not an
            integer >= 4, or ``rtol`` not a finite number > 0.
    """
    from .._checks import check_problem
    from .._numbers import check_positive, check_type
    from ..spans import check_span_count

    spans = check_span_count(spans)
    problem = check_problem(problem, spans)
    check_type(spec, (BoundSpec, Bounds), "spec")
    rtol = check_positive(rtol, "rtol")
    return shortest_scale(problem, spec, spans, rtol=rtol) * float(problem.duration)


def check_feasible(problem: MinJerkProblem, spec: BoundSpec | Bounds, spans: int) -> None:
    """Raise :class:`InfeasibleError` (one line, with ``min_duration``) unless the bounds can be met in
    the problem's time: the bounds alone, at rest at both ends. Its ``min_duration`` is a lower
    bound, not a time known to write the character (see :func:`shortest_scale`)."""
    duration = float(problem.duration)
    shortest = shortest_feasible_duration(problem, spec, spans)
    if shortest > duration:
        what = "velocity and acceleration bounds" if _box(spec)[4] else "acceleration/thrust bounds"
        if not math.isfinite(shortest):
            raise InfeasibleError(f"the {what} cannot be met at any total time", min_duration=None)
        raise InfeasibleError(
            f"the {what} cannot be met in {duration:.4g} s, not even from rest to rest: that takes at least "
            f"{round_up(shortest):.4g} s (scale the waypoint times by at least {round_up(shortest / duration):.4g})",
            min_duration=shortest,
        )


def round_up(value: float, digits: int = 4) -> float:
    """``value`` rounded up to ``digits`` significant digits (times in messages that must be enough)."""
    if value <= 0 or not math.isfinite(value):
        return value
    e = math.floor(math.log10(value)) - digits + 1
    return math.ceil(value / 10**e - 1e-9) * 10**e
