"""Public entry points of the minimum-jerk planner: validate, solve, wrap as a :class:`Trajectory`.

:func:`min_jerk_spline` is the pure, jittable core (a function of a :class:`MinJerkProblem`
and the static span count). :func:`solve_min_jerk` and :func:`plan_waypoints` are the
user-facing wrappers: they validate every argument on the host and raise :class:`InputError`
naming it, check that JAX runs in float64, and check the result is finite.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import numpy as np

from . import qp
from ._checks import as_float_array, check_choice, check_problem, require_x64
from .assemble import MinJerkSolution, assemble_trajectory, min_jerk_solution, warn_bounded_fit
from .bounds import BoundSpec
from .errors import InputError, SolverError
from .objective import MinJerkProblem, fit_cost, jerk_cost
from .options import DEFAULT_W_G, TimingOptions
from .qp.feasibility import check_feasible
from .spans import check_span_count, default_spans
from .spline import Spline
from .stats import resegment_stats
from .timing.cost import check_solver
from .trajectory import Trajectory

__all__ = ["MinJerkSolution", "default_spans", "make_problem", "min_jerk_spline", "plan_waypoints", "solve_min_jerk"]


def make_problem(
    waypoints: Any, times: Any, weights: Any = None, *, w_g: float = DEFAULT_W_G, spans: int | None = None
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
    require_x64("make_problem")
    p = as_float_array(waypoints, "waypoints")
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"waypoints must have shape (N, 3) (x, y, z in metres), got {p.shape}")
    n = p.shape[0]
    if n < 2:
        raise InputError(f"waypoints needs at least 2 points (start and end), got {n}")
    t = as_float_array(times, "times")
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
        w = as_float_array(weights, "weights")
        if w.shape != (n,):
            raise InputError(f"weights must have shape ({n},) to match waypoints, got {w.shape}")
        if np.any(w < 0):
            raise InputError(f"weights must be >= 0, got weights[{int(np.argmin(w))}] = {w.min():g}")
    w_g_value = as_float_array(w_g, "w_g")
    if w_g_value.shape != () or not w_g_value > 0:
        raise InputError(f"w_g must be a positive number (jerk weight in s^5), got {w_g!r}")
    if spans is None:
        spans = default_spans(n, t[-1])
    spans = check_span_count(spans)
    # device_put, not jnp.asarray: no program compiled for every new size
    put = lambda a: jax.device_put(np.asarray(a, np.float64))
    problem = MinJerkProblem(waypoints=put(p), times=put(t), weights=put(w), w_g=put(w_g_value))
    return problem, int(spans)


@jax.jit
def _wrap(problem: MinJerkProblem, sol: qp.QPSolution) -> MinJerkSolution:
    spline = Spline(control_points=sol.x, duration=problem.duration)
    return min_jerk_solution(sol, spline.spans, problem.duration, jerk_cost(spline), fit_cost(spline, problem))


def min_jerk_spline(
    problem: MinJerkProblem,
    spans: int,
    solver: str = "auto",
    bounds: Any = None,
    velocity: bool = False,
    on_failure: str = "raise",
) -> MinJerkSolution:
    """Pure core: the minimum-jerk spline for ``problem``.

    Jittable (``spans``, ``solver``, ``velocity``, ``on_failure`` static), differentiable with
    ``jax.grad`` in every field of ``problem`` (times included), and ``vmap``-able over a batch of
    problems of the same shapes. Called eagerly it runs two compiled programs, the solve
    (:func:`jaxcalli.qp.solve`, shared with the re-segmentation's checks) and the costs.

    Args:
        problem: the data; no validation here (see :func:`make_problem`).
        spans: static span count ``m >= 4``.
        solver: ``"kkt"`` (one LU solve of the KKT system), ``"elimination"`` (Cholesky of
            the free block, the paper's eq. 38-43), ``"banded"`` (banded Cholesky, O(n)),
            ``"auto"``; with ``bounds``, ``"proxsuite"`` (or ``"auto"``). See :mod:`jaxcalli.qp`.
        bounds: optional :class:`~jaxcalli.bounds.Bounds` (per-axis boxes, ``±inf`` for none), or
            a :class:`~jaxcalli.bounds.BoundSpec` (converted here, outside any trace).
        velocity: static: with ``bounds``, impose the velocity rows too.
        on_failure: with ``bounds``: ``"raise"`` or ``"nan"``.
    """
    require_x64("min_jerk_spline")
    problem = check_problem(problem, check_span_count(spans))
    check_choice(on_failure, ("raise", "nan"), "on_failure")
    if isinstance(bounds, BoundSpec):
        bounds, velocity = bounds.bounds(), velocity or bounds.has_velocity
    return _wrap(problem, qp.solve(problem, spans, solver=solver, bounds=bounds, velocity=velocity, on_failure=on_failure))


def solve_min_jerk(
    waypoints: Any,
    times: Any,
    weights: Any = None,
    *,
    w_g: float = DEFAULT_W_G,
    spans: int | None = None,
    solver: str = "auto",
    bounds: BoundSpec | None = None,
) -> MinJerkSolution:
    """Solve the minimum-jerk problem for waypoints reached at given times (at rest at both ends).

    Minimises ``w_g * integral |S'''(t)|^2 dt + sum_k w_k |S(t_k) - d_k|^2`` over clamped uniform
    cubic B-splines with ``spans`` spans on ``[0, times[-1]]``, with zero velocity and acceleration
    at the first and last waypoint. See :func:`make_problem` for the arguments.

    With ``bounds`` (a :class:`~jaxcalli.bounds.BoundSpec` that sets at least one bound), the
    acceleration / thrust / velocity bounds are imposed and the bounded QP is solved by the banded
    interior-point method (``solver="auto"`` or ``"interior"``) or by proxsuite (``"proxsuite"``).

    Raises:
        PrecisionError: JAX is not in float64 mode.
        InputError: a bad argument (named in the message).
        InfeasibleError: the bounds cannot be met in ``times[-1]``; ``min_duration`` is the
            shortest total time (all times scaled alike) at which they can.
        SolverError: the solve produced non-finite values or did not converge.
    """
    problem, spans = make_problem(waypoints, times, weights, w_g=w_g, spans=spans)
    spec = _check_bounds(bounds)
    qp.resolve_solver(solver, spans, spec is not None)  # a bad solver fails before any solve
    return _plan_one(problem, spans, spec, solver, None, None).solution


def _check_bounds(bounds: Any) -> BoundSpec | None:
    if bounds is None:
        return None
    if not isinstance(bounds, BoundSpec):
        raise InputError(f"bounds must be a jaxcalli.BoundSpec or None, got {type(bounds).__name__}")
    return None if bounds.is_empty else bounds


def _plan_one(
    problem: MinJerkProblem,
    spans: int,
    spec: BoundSpec | None,
    solver: str,
    resegment: Any,
    progress: Callable | None,
    pen_down: np.ndarray | None = None,
):
    """One problem through :func:`jaxcalli.plan_batch` (a batch of one, on its own unpadded spline: the
    same driver and final solve as every batch); its :attr:`~jaxcalli.batched.BatchPlan.error` raised.
    ``pen_down``: its ``(N,)`` flags, the segments of the re-timing's tracking term (None: none, the
    term is off; :func:`plan_waypoints` passes its own)."""
    from .batched import plan_batch

    if resegment is not None and not isinstance(resegment, TimingOptions):
        raise InputError(f"resegment must be a jaxcalli.TimingOptions or None, got {type(resegment).__name__}")
    if spec is not None:
        check_feasible(problem, spec, spans)  # infeasible bounds: say the shortest time first
    [plan] = plan_batch(
        [problem],
        [spans],
        resegment=resegment is not None,
        options=resegment or TimingOptions(),
        bounds=spec,
        solver=solver,
        progress=progress,
        executor="loop",
        buckets=(),
        pen_down=None if pen_down is None else [pen_down],
    )
    if plan.error is not None:
        raise plan.error
    if plan.timing is not None:
        durations = np.asarray(plan.timing.durations)
        if not np.all(np.isfinite(durations)) or np.any(durations <= 0) or not np.isfinite(float(plan.timing.value)):
            raise SolverError("time re-segmentation returned invalid durations; rerun without re-segmentation")
    return plan


def _flags(pen_down: Any, n: int) -> np.ndarray:
    if pen_down is None:
        return np.zeros(n, dtype=bool)
    flags = np.asarray(pen_down)
    if flags.shape != (n,) or not (flags.dtype == np.bool_ or (flags.dtype.kind in "iu" and np.isin(flags, (0, 1)).all())):
        raise InputError(f"pen_down must be {n} booleans (or 0/1) to match waypoints, got shape {flags.shape} of {flags.dtype}")
    return flags.astype(bool)


def _strokes(strokes: Any) -> tuple[np.ndarray, ...] | None:
    if strokes is None:
        return None
    out = []
    for i, stroke in enumerate(strokes):
        s = as_float_array(stroke, f"strokes[{i}]")
        if s.ndim != 2 or s.shape[1] != 2 or s.shape[0] < 1:
            raise InputError(f"strokes[{i}] must have shape (K, 2) with K >= 1, got {s.shape}")
        out.append(s)
    return tuple(out)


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
    solver: str = "auto",
    bounds: BoundSpec | None = None,
    resegment: TimingOptions | None = None,
    progress: Callable | None = None,
) -> Trajectory:
    """Plan a :class:`Trajectory` through waypoints (the minimum-jerk solve plus bookkeeping).

    Args:
        waypoints: ``(N, 3)`` brush-tip waypoints in metres (as :func:`solve_min_jerk`).
        times: ``(N,)`` waypoint times in seconds.
        weights: optional ``(N,)`` fit weights.
        w_g: jerk weight in s^5.
        spans: span count, default :func:`~jaxcalli.default_spans`.
        solver: the QP solver (see :func:`solve_min_jerk`).
        pen_down: ``(N,)`` booleans, True where the waypoint has the brush on the board
            (recorded in the file; default all False); the segments of the re-timing's tracking term
            (``resegment.tracking_weight`` > 0): without pen-down waypoints the term is off.
        name: what is written (e.g. the character).
        board_z: board surface height in metres; the brush touches where ``z <= board_z``.
        strokes: optional input strokes on the board, a sequence of ``(K, 2)`` arrays in metres.
        bounds: optional :class:`~jaxcalli.bounds.BoundSpec` (see :func:`solve_min_jerk`); the
            file's ``problem.bounds`` then records the effective per-axis boxes and ``stats.bounds``
            their check on dense samples (:func:`~jaxcalli.bounds.verify_bounds`).
        resegment: optional :class:`~jaxcalli.TimingOptions`: first re-segment the waypoint times
            (paper sec. 5.4, exact AD gradients; :func:`jaxcalli.timing.resegment`), then plan at
            the new times. The file records the new times and ``stats.resegment``. Default: plan
            at ``times`` as given.
        progress: optional ``progress(iteration, objective, stationarity, step)`` called during
            the re-segmentation.

    Returns:
        The trajectory, with ``problem`` (so it can be re-verified), ``pen`` (contact intervals
        from the planned z) and ``stats``: fit, jerk, peak speed and acceleration, and
        ``segment_cost`` (the optimal value ``f`` at the final times, m^2) with
        ``segment_cost_grad`` (``df/dT_i`` for the durations between consecutive waypoints, in
        order, m^2/s, by automatic differentiation).
    """
    require_x64("plan_waypoints")
    problem, spans = make_problem(waypoints, times, weights, w_g=w_g, spans=spans)
    spec = _check_bounds(bounds)
    qp.resolve_solver(solver, spans, spec is not None)  # a bad solver fails before any solve
    solver_name = check_solver(solver, spans, spec is not None)  # the one plan_batch uses
    flags = _flags(pen_down, problem.times.shape[0])
    z = as_float_array(board_z, "board_z")
    if z.shape != ():
        raise InputError(f"board_z must be one number (metres), got shape {z.shape}")
    board_z = float(z)
    stroke_arrays = _strokes(strokes)
    plan = _plan_one(problem, spans, spec, solver, resegment, progress, flags)  # the tracking term's segments
    resegment_block = None
    if plan.timing is not None and resegment is not None:
        resegment_block = resegment_stats(plan.timing, resegment, float(problem.duration))
    segment = {"segment_cost": plan.segment_cost, "segment_cost_grad": np.asarray(plan.segment_cost_grad).tolist()}
    traj = assemble_trajectory(
        plan.problem,
        spans,
        plan.solution,
        flags,
        name=name,
        board_z=board_z,
        strokes=stroke_arrays,
        solver=solver_name,
        segment=segment,
        resegment=resegment_block,
        bounds=spec,
    )
    if spec is not None:
        warn_bounded_fit(traj, name)
    return traj
