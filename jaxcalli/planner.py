"""Public entry points of the minimum-jerk planner: validate, solve, wrap as a :class:`Trajectory`.

:func:`min_jerk_spline` is the pure, jittable core (a function of a :class:`MinJerkProblem`
and the static span count). :func:`solve_min_jerk` and :func:`plan_waypoints` are the
user-facing wrappers: they validate every argument on the host and raise :class:`InputError`
naming it, check that JAX runs in float64, and check the result is finite.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from . import banded, timing
from .bounds import BoundSpec, verify_bounds
from .errors import InfeasibleError, InputError, PrecisionError, SolverError
from .objective import MinJerkProblem, boundary_indices, fit_cost, jerk_cost, qp_data
from .qp import solve_elimination, solve_kkt
from .qp_bounded import STATUS, BoundedMinJerkSolution, check_feasible, min_jerk_bounded
from .spline import DEGREE, Spline, evaluate
from .timing import TimingOptions
from .trajectory import Trajectory, contact_intervals

__all__ = [
    "DEFAULT_KNOT_INTERVAL",
    "DEFAULT_W_G",
    "MinJerkSolution",
    "default_spans",
    "make_problem",
    "min_jerk_spline",
    "plan_waypoints",
    "require_x64",
    "solve_min_jerk",
]

DEFAULT_W_G = 1e-4
"""Default jerk weight ``w_g`` in s^5.

For a character about 1 m across written at about 0.1 m/s with the default knot spacing
(:data:`DEFAULT_KNOT_INTERVAL`), this keeps the pen-down path within a few millimetres of the
input strokes (measured for 光, 成, 永 by ``jaxcalli write``: 3.1, 5.2, 3.5 mm) while the jerk term
still rounds the corners; 1e-3 gives a smoother but looser path (8.7 to 12.7 mm on the same
characters)."""

METHODS = ("auto", "kkt", "elimination", "banded")
"""Equality solves: ``"kkt"`` (dense LU of the KKT matrix), ``"elimination"`` (Cholesky of the
free block, eq. 38-43), ``"banded"`` (banded Cholesky of the free block, O(n): see
:mod:`jaxcalli.banded`); ``"auto"`` picks ``"kkt"`` up to :data:`AUTO_BANDED_ABOVE` control
points and ``"banded"`` above (they agree to 1e-10; the dense LU is O(n^3))."""

AUTO_BANDED_ABOVE = 100


def _resolve_method(method: str, spans: int) -> str:
    if method not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {method!r}")
    if method == "auto":
        return "kkt" if spans + DEGREE <= AUTO_BANDED_ABOVE else "banded"
    return method


class MinJerkSolution(NamedTuple):
    """Result of a minimum-jerk solve.

    Attributes:
        spline: the optimal spline (control points ``(m + 3, 3)`` m, duration s).
        value: ``()`` optimal objective ``J = w_g * jerk + fit`` (m^2).
        jerk_cost: ``()`` jerk integral ``integral |S'''|^2 dt`` (m^2/s^5).
        fit_cost: ``()`` weighted fit ``sum_k w_k |S(t_k) - d_k|^2`` (m^2).
        multipliers: ``(6, 3)`` Lagrange multipliers of the six fixed boundary control points.
    """

    spline: Spline
    value: Array
    jerk_cost: Array
    fit_cost: Array
    multipliers: Array


DEFAULT_KNOT_INTERVAL = 0.5
"""Longest default knot spacing in seconds (the time resolution of the default spline)."""


def default_spans(n_waypoints: int, duration: float) -> int:
    """Default span count ``max(4, 2 (N - 1), ceil(T / 0.5 s))``.

    Two spans per waypoint segment on average, and knots at most
    :data:`DEFAULT_KNOT_INTERVAL` apart, so long pen-down segments stay straight.
    """
    by_time = int(np.ceil(float(duration) / DEFAULT_KNOT_INTERVAL - 1e-9))
    return max(4, 2 * (int(n_waypoints) - 1), by_time)


def require_x64() -> None:
    """Raise :class:`PrecisionError` unless JAX is in float64 mode."""
    if jnp.asarray(1.0).dtype != jnp.float64:
        raise PrecisionError(
            "jaxcalli plans in float64: call jax.config.update('jax_enable_x64', True) "
            "once at start-up, before any JAX computation (the jaxcalli CLI does this itself)"
        )


def _as_float_array(value: Any, name: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be an array of numbers, got {type(value).__name__}") from None
    if not np.all(np.isfinite(array)):
        raise InputError(f"{name} contains NaN or infinite values")
    return array


def make_problem(
    waypoints: Any,
    times: Any,
    weights: Any = None,
    *,
    w_g: float = DEFAULT_W_G,
    spans: int | None = None,
) -> tuple[MinJerkProblem, int]:
    """Validate the arguments and build the problem and its span count.

    Args:
        waypoints: ``(N, 3)`` positions in metres, ``N >= 2``.
        times: ``(N,)`` seconds, ``times[0] == 0``, strictly increasing.
        weights: ``(N,)`` fit weights ``>= 0``, default all 1.
        w_g: jerk weight ``> 0`` in s^5.
        spans: span count ``m >= 4`` (``m + 3`` control points per axis), default
            :func:`default_spans`.

    Raises:
        InputError: naming the argument and what to change.
    """
    p = _as_float_array(waypoints, "waypoints")
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"waypoints must have shape (N, 3) (x, y, z in metres), got {p.shape}")
    n = p.shape[0]
    if n < 2:
        raise InputError(f"waypoints needs at least 2 points (start and end), got {n}")
    t = _as_float_array(times, "times")
    if t.shape != (n,):
        raise InputError(f"times must have shape ({n},) to match waypoints, got {t.shape}")
    if t[0] != 0.0:
        raise InputError(f"times must start at 0 s (the first waypoint), got times[0] = {t[0]:g}")
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise InputError(
            f"times must increase strictly: times[{k + 1}] = {t[k + 1]:g} s is not after "
            f"times[{k}] = {t[k]:g} s (every segment duration must be positive)"
        )
    if weights is None:
        w = np.ones(n)
    else:
        w = _as_float_array(weights, "weights")
        if w.shape != (n,):
            raise InputError(f"weights must have shape ({n},) to match waypoints, got {w.shape}")
        if np.any(w < 0):
            raise InputError(f"weights must be >= 0, got weights[{int(np.argmin(w))}] = {w.min():g}")
    w_g_value = _as_float_array(w_g, "w_g")
    if w_g_value.shape != () or not w_g_value > 0:
        raise InputError(f"w_g must be a positive number (jerk weight in s^5), got {w_g!r}")
    if spans is None:
        spans = default_spans(n, t[-1])
    if isinstance(spans, bool) or not isinstance(spans, (int, np.integer)) or spans < 4:
        raise InputError(
            f"spans must be an integer >= 4 (the rest boundary fixes 6 of the m + 3 control points), got {spans!r}"
        )
    problem = MinJerkProblem(
        waypoints=jnp.asarray(p), times=jnp.asarray(t), weights=jnp.asarray(w), w_g=jnp.asarray(w_g_value)
    )
    return problem, int(spans)


@functools.partial(jax.jit, static_argnames=("spans", "method"))
def min_jerk_spline(problem: MinJerkProblem, spans: int, method: str = "kkt") -> MinJerkSolution:
    """Pure core: the minimum-jerk spline for ``problem`` (equality constraints only).

    Jittable, differentiable with ``jax.grad`` in every field of ``problem`` (times included),
    and ``vmap``-able over a batch of problems of the same shapes.

    Args:
        problem: the data; no validation here (see :func:`make_problem`).
        spans: static span count ``m >= 4``.
        method: ``"kkt"`` (one LU solve of the KKT system), ``"elimination"`` (Cholesky of
            the free block, the paper's eq. 38-43) or ``"banded"`` (banded Cholesky, O(n)).
    """
    if method == "banded":
        solution = banded.solve_banded(banded.banded_qp(problem, banded.spline_tables(spans)))
        fixed, _ = boundary_indices(spans)
        solution = solution._replace(multipliers=solution.multipliers[jnp.asarray(fixed)])
    else:
        data = qp_data(problem, spans)
        if method == "kkt":
            solution = solve_kkt(data)
        elif method == "elimination":
            solution = solve_elimination(data, *boundary_indices(spans))
        else:
            raise InputError(f"method must be one of {METHODS[1:]}, got {method!r}")
    spline = Spline(control_points=solution.x, duration=problem.duration)
    return MinJerkSolution(
        spline=spline,
        value=solution.value,
        jerk_cost=jerk_cost(spline),
        fit_cost=fit_cost(spline, problem),
        multipliers=solution.multipliers,
    )


def solve_min_jerk(
    waypoints: Any,
    times: Any,
    weights: Any = None,
    *,
    w_g: float = DEFAULT_W_G,
    spans: int | None = None,
    method: str = "auto",
    bounds: BoundSpec | None = None,
) -> MinJerkSolution | BoundedMinJerkSolution:
    """Solve the minimum-jerk problem for waypoints reached at given times (at rest at both ends).

    Minimises ``w_g * integral |S'''(t)|^2 dt + sum_k w_k |S(t_k) - d_k|^2`` over clamped uniform
    cubic B-splines with ``spans`` spans on ``[0, times[-1]]``, with zero velocity and acceleration
    at the first and last waypoint. See :func:`make_problem` for the arguments.

    With ``bounds`` (a :class:`~jaxcalli.bounds.BoundSpec` that sets at least one bound), the
    acceleration / thrust / velocity bounds are imposed and the bounded QP is solved by proxsuite
    (:func:`jaxcalli.qp_bounded.min_jerk_bounded`); ``method`` is then ignored and the result is a
    :class:`~jaxcalli.qp_bounded.BoundedMinJerkSolution` (the same leading fields).

    Raises:
        PrecisionError: JAX is not in float64 mode.
        InputError: a bad argument (named in the message).
        InfeasibleError: the bounds cannot be met in ``times[-1]``; ``min_duration`` is the
            shortest total time (all times scaled alike) at which they can.
        SolverError: the solve produced non-finite values or did not converge.
    """
    problem, spans = make_problem(waypoints, times, weights, w_g=w_g, spans=spans)
    spec = _check_bounds(bounds)
    if spec is not None:
        return _solve_bounded_checked(problem, spans, spec)
    return _solve_checked(problem, spans, method)


def _check_bounds(bounds: Any) -> BoundSpec | None:
    if bounds is None:
        return None
    if not isinstance(bounds, BoundSpec):
        raise InputError(f"bounds must be a jaxcalli.bounds.BoundSpec or None, got {type(bounds).__name__}")
    return None if bounds.is_empty else bounds


def _solve_bounded_checked(problem: MinJerkProblem, spans: int, spec: BoundSpec) -> BoundedMinJerkSolution:
    require_x64()
    check_feasible(problem, spec, spans)
    solution = min_jerk_bounded(problem, spec.bounds(), spans, velocity=spec.has_velocity, on_failure="nan")
    status = np.asarray(solution.status)
    if np.any(status != 0):
        axis = int(np.flatnonzero(status)[0])
        reason = STATUS[int(status[axis])]
        if reason == "infeasible":
            raise InfeasibleError(f"the bounds cannot be met on axis {'xyz'[axis]} (the bounded QP is infeasible)")
        raise SolverError(f"the bounded QP did not converge on axis {'xyz'[axis]} ({reason}); try fewer spans or looser bounds")
    if not bool(jnp.all(jnp.isfinite(solution.spline.control_points))):
        raise SolverError("the bounded QP returned non-finite control points")
    return solution


def _solve_checked(problem: MinJerkProblem, spans: int, method: str) -> MinJerkSolution:
    require_x64()
    solution = min_jerk_spline(problem, spans, _resolve_method(method, spans))
    if not bool(jnp.all(jnp.isfinite(solution.spline.control_points))):
        raise SolverError(
            "the minimum-jerk solve returned non-finite control points; the problem is badly "
            "conditioned (try fewer spans, a larger w_g, or longer segment times)"
        )
    return solution


@jax.jit
def _dense_samples(spline: Spline, problem: MinJerkProblem) -> tuple[Array, Array, Array]:
    t = jnp.linspace(0.0, spline.duration, 32 * spline.spans + 1)
    residual = jnp.linalg.norm(evaluate(spline, problem.times) - problem.waypoints, axis=1)
    return evaluate(spline, t, 1), evaluate(spline, t, 2), residual


def _stats(solution: MinJerkSolution, problem: MinJerkProblem, pen_down: np.ndarray) -> dict:
    spline = solution.spline
    v, a, residual = (np.asarray(x) for x in _dense_samples(spline, problem))
    stats = {
        "duration_s": float(spline.duration),
        "spans": spline.spans,
        "control_points": spline.spans + DEGREE,
        "waypoints": int(problem.times.shape[0]),
        "objective_m2": float(solution.value),
        "jerk_cost_m2_per_s5": float(solution.jerk_cost),
        "fit_cost_m2": float(solution.fit_cost),
        "fit_rms_m": float(np.sqrt(np.mean(residual**2))),
        "fit_max_m": float(residual.max()),
        "peak_speed_m_per_s": float(np.linalg.norm(v, axis=1).max()),
        "peak_acceleration_m_per_s2": np.abs(a).max(axis=0).tolist(),
        "peak_acceleration_norm_m_per_s2": float(np.linalg.norm(a, axis=1).max()),
        "dense_samples": int(v.shape[0]),
    }
    if pen_down.any():
        stats["fit_max_pen_down_m"] = float(residual[pen_down].max())
    return stats


def _resegment(problem: MinJerkProblem, spans: int, options: Any, spec: BoundSpec | None, progress) -> tuple[MinJerkProblem, dict]:
    if not isinstance(options, timing.TimingOptions):
        raise InputError(f"resegment must be a jaxcalli.timing.TimingOptions or None, got {type(options).__name__}")
    require_x64()
    result = timing.resegment(problem, spans, options, bounds=spec, progress=progress)
    durations = np.asarray(result.durations)
    if not np.all(np.isfinite(durations)) or np.any(durations <= 0) or not np.isfinite(float(result.value)):
        raise SolverError("time re-segmentation returned invalid durations; rerun without re-segmentation")
    retimed = timing.with_durations(problem, jnp.asarray(durations))
    stats = {
        "mode": options.mode,
        "k_T_m2_per_s": options.k_T if options.mode == "free" else None,
        "iterations": int(result.iterations),
        "status": timing.STATUS[int(result.status)],
        "evaluations": int(result.evaluations),
        "initial_duration_s": float(problem.duration),
        "initial_segment_cost": float(result.initial_value),
    }
    return retimed, stats


def plan_waypoints(
    waypoints: Any,
    times: Any,
    weights: Any = None,
    pen_down: Any = None,
    *,
    w_g: float = DEFAULT_W_G,
    spans: int | None = None,
    name: str = "",
    board_z: float = 0.0,
    strokes: Any = None,
    method: str = "auto",
    bounds: BoundSpec | None = None,
    resegment: TimingOptions | None = None,
    progress: Callable | None = None,
) -> Trajectory:
    """Plan a :class:`Trajectory` through waypoints (the minimum-jerk solve plus bookkeeping).

    Args:
        waypoints, times, weights, w_g, spans, method: as :func:`solve_min_jerk`.
        pen_down: ``(N,)`` booleans, True where the waypoint has the brush on the board
            (recorded in the file; default all False).
        name: what is written (e.g. the character).
        board_z: board surface height in metres; the brush touches where ``z <= board_z``.
        strokes: optional input strokes on the board, a sequence of ``(K, 2)`` arrays in metres.
        bounds: optional :class:`~jaxcalli.bounds.BoundSpec` (see :func:`solve_min_jerk`); the
            file's ``problem.bounds`` then records the effective per-axis boxes and ``stats.bounds``
            their check on dense samples (:func:`~jaxcalli.bounds.verify_bounds`).
        resegment: optional :class:`~jaxcalli.timing.TimingOptions`: first re-segment the
            waypoint times by gradient descent on the optimal value (paper sec. 5.4, exact AD
            gradients; :func:`jaxcalli.timing.resegment`), then plan at the new times. The file
            records the new times and ``stats.resegment``. Default: plan at ``times`` as given.
        progress: optional ``progress(iteration, objective, grad_norm, step)`` called after each
            re-segmentation iteration.

    Returns:
        The trajectory, with ``problem`` (so it can be re-verified), ``pen`` (contact intervals
        from the planned z) and ``stats``: fit, jerk, peak speed and acceleration, and
        ``segment_cost`` (the optimal value ``f`` at the final times, m^2) with
        ``segment_cost_grad`` (``df/dT_i`` for the durations between consecutive waypoints, in
        order, m^2/s, by automatic differentiation).
    """
    problem, spans = make_problem(waypoints, times, weights, w_g=w_g, spans=spans)
    spec = _check_bounds(bounds)
    _resolve_method(method, spans)  # a bad method fails before any solve
    n = problem.times.shape[0]
    if pen_down is None:
        flags = np.zeros(n, dtype=bool)
    else:
        flags = np.asarray(pen_down)
        if flags.shape != (n,) or not (flags.dtype == np.bool_ or (flags.dtype.kind in "iu" and np.isin(flags, (0, 1)).all())):
            raise InputError(f"pen_down must be {n} booleans (or 0/1) to match waypoints, got shape {flags.shape} of {flags.dtype}")
        flags = flags.astype(bool)
    board_z = float(_as_float_array(board_z, "board_z"))
    stroke_arrays = None
    if strokes is not None:
        stroke_arrays = []
        for i, stroke in enumerate(strokes):
            s = _as_float_array(stroke, f"strokes[{i}]")
            if s.ndim != 2 or s.shape[1] != 2 or s.shape[0] < 1:
                raise InputError(f"strokes[{i}] must have shape (K, 2) with K >= 1, got {s.shape}")
            stroke_arrays.append(s)
        stroke_arrays = tuple(stroke_arrays)
    resegment_stats = None
    if resegment is not None:
        if spec is not None:
            check_feasible(problem, spec, spans)  # infeasible bounds: say the shortest time first
        problem, resegment_stats = _resegment(problem, spans, resegment, spec, progress)
    solution = _solve_checked(problem, spans, method) if spec is None else _solve_bounded_checked(problem, spans, spec)
    problem_block = {
        "w_g": float(problem.w_g),
        "spans": spans,
        "waypoints": {
            "t": np.asarray(problem.times).tolist(),
            "p": np.asarray(problem.waypoints).tolist(),
            "w": np.asarray(problem.weights).tolist(),
            "pen_down": flags.tolist(),
        },
        "boundary": "rest",
        "bounds": None if spec is None else spec.to_dict(),
    }
    stats = _stats(solution, problem, flags)
    stats["solver"] = _resolve_method(method, spans)
    stats.update(timing.segment_stats(problem, spans, bounds=spec))
    if resegment_stats is not None:
        stats["resegment"] = resegment_stats
    if spec is not None:
        stats["solver"] = "proxsuite"
        stats["bounds"] = verify_bounds(solution.spline, spec)
        stats["bounds"]["active_rows"] = int(np.count_nonzero(np.asarray(solution.active)))
        stats["bounds"]["proxsuite_iterations"] = np.asarray(solution.iterations).tolist()
    return Trajectory(
        spline=solution.spline,
        name=str(name),
        board_z=board_z,
        problem=problem_block,
        pen=contact_intervals(solution.spline, board_z),
        strokes=stroke_arrays,
        stats=stats,
    )
