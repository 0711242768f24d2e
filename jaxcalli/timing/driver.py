"""Re-segment the waypoint times (paper sec. 5.4): the one driver of the optimisers.

Every re-segmentation, of one problem or of a padded batch, runs through :func:`resegment_batch`
on a :class:`Batch` (problems stacked on a leading axis, each with its spline tables, segment
mask and, optionally, its bounds and bound rows). A single problem is a batch of one
(:func:`resegment`); :func:`jaxcalli.plan_batch` stacks padded problems. The optimiser named by
``options.method`` runs as two compiled programs (``vmap``-ed over a batch of several, on the entry
itself for a batch of one: :func:`over_batch`), *start* (the feasible start, its
value and gradient) and *continue* (iterations until a stopping test fires or a given iteration
count). Without a progress callback *continue* runs to the end in one call; with one it runs in
chunks of :data:`PROGRESS_EVERY` iterations and the callback is called between them, on the host.
Both use the same compiled program, so turning progress on or off does not compile again, and no
callback is ever called from inside compiled code.

With bounds, first the equality QP's ``f`` is minimised (banded, fast); the bounded QP's ``f_b``
is then checked at the start and at that minimiser ``T*``. Where no bound is active at ``T*``, that
is the answer, exactly: ``f_b >= f`` everywhere (more constraints) and ``f_b(T*) = f(T*)``, so
``T*`` is a local minimiser of ``f_b`` too. Elsewhere the descent continues on ``f_b`` from ``T*``
(a trial step that makes the bounds infeasible is rejected by the line search). A problem whose
bounded QP fails at the start or at ``T*`` gets the status ``SOLVER_FAILED``: a value per problem,
not an exception for the batch.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import check_duration_values, check_problem, require_x64
from ..errors import InputError, SolverError
from ..objective import MinJerkProblem
from ..options import TimingOptions
from ..qp import QPSolver, banded, get_solver
from ..qp.band_rows import band_rows
from ..qp.solvers import refuses_tracking
from ..spans import spans_for
from ..status import Status
from . import descent, lbfgs, newton
from .cost import SegmentCost, durations, solver_pair, split_bounds, with_durations
from .result import ResegmentResult
from .tracking import check_pen_down, is_tracked, pen_down_segments

__all__ = [
    "OPTIMISERS",
    "PROGRESS_EVERY",
    "Batch",
    "Progress",
    "batch_of_one",
    "over_batch",
    "resegment",
    "resegment_batch",
    "run_chunks",
    "unbatch",
]

PROGRESS_EVERY = 25
"""Iterations between two progress reports."""

Progress = Callable[[int, float, float, float], None]
"""``progress(iteration, objective, stationarity, step)``, called on the host between chunks (arrays,
one entry per batch entry)."""

OPTIMISERS = {"lbfgs": lbfgs, "gradient": descent, "newton": newton}
"""``options.method`` -> the module with ``init(be, T0, mask, o)``, ``advance(be, state, mask, o, stop)``
and ``finish(state, mask, o)``."""

_BANDED = get_solver("banded", 4)


@functools.partial(
    jax.tree_util.register_dataclass, data_fields=["problems", "tables", "masks", "bounds", "rows", "segments"], meta_fields=[]
)
@dataclasses.dataclass(frozen=True)
class Batch:
    """Problems stacked on a leading batch axis ``B`` (padded to common sizes), ready for the driver
    (a pytree).

    Attributes:
        problems: :class:`~jaxcalli.objective.MinJerkProblem` with fields ``(B, N_b, ...)``.
        tables: :class:`~jaxcalli.qp.banded.SplineTables` with fields ``(B, ...)``.
        masks: ``(B, N_b - 1)`` float64, 1 on each problem's real segments.
        bounds: optional :class:`~jaxcalli.bounds.Bounds` with fields ``(B, 3)``.
        rows: the bound rows (:func:`~jaxcalli.qp.band_rows.band_rows`) with fields ``(B, r_b, ...)``
            when ``bounds`` is given.
        segments: optional ``(B, N_b - 1)`` float64 pen-down segment masks
            (:func:`~jaxcalli.timing.tracking.pen_down_segments`, 0 on padded segments): the
            re-timing cost carries the tracking term when ``options.tracking_weight`` > 0.

    A batch of one, padded or not, runs unbatched; a batch of several ``vmap``-ed (:func:`over_batch`).
    """

    problems: MinJerkProblem
    tables: banded.SplineTables
    masks: Any
    bounds: Any = None
    rows: Any = None
    segments: Any = None

    def fields(self) -> tuple:
        """``(problems, tables, masks, bounds, rows, segments)``: the per-problem arguments, in order."""
        return self.problems, self.tables, self.masks, self.bounds, self.rows, self.segments

    def replace(self, **changes) -> Batch:
        return dataclasses.replace(self, **changes)


def batch_of_one(problem: MinJerkProblem, spans: int, bounds: Any = None, velocity: bool = False, pen_down: Any = None) -> Batch:
    """``problem`` on its own spline as a :class:`Batch` of one (no padding); ``pen_down``: optional
    ``(N,)`` flags of its waypoints (the segments of the tracking term)."""
    add = lambda tree: jax.tree_util.tree_map(lambda a: jnp.asarray(a)[None], tree)
    rows = band_rows(spans, velocity) if bounds is not None else None
    masks = jnp.ones((1, problem.times.shape[0] - 1))
    segments = None if pen_down is None else pen_down_segments(check_pen_down(pen_down, problem.times.shape[0]))[None]
    return Batch(add(problem), add(banded.spline_tables(spans)), masks, add(bounds), add(rows), segments)


def _cost(problem, tables, bounds, rows, segments, options, solver) -> SegmentCost:
    return SegmentCost(problem, tables, solver, bounds, rows, segments, options.tracking_weight)


def _start_one(problem, tables, mask, bounds, rows, segments, options, solver):
    T0 = durations(problem) * mask
    be = _cost(problem, tables, bounds, rows, segments, options, solver)
    return OPTIMISERS[options.method].init(be, T0, mask, options)


def _continue_one(problem, tables, mask, bounds, rows, segments, options, state, stop, solver, lanes=1):
    be = _cost(problem, tables, bounds, rows, segments, options, solver)
    if options.method == "newton":  # its phases run in step over the entries of a batch (newton.advance)
        return newton.advance(be, state, mask, options, stop, lanes)
    return OPTIMISERS[options.method].advance(be, state, mask, options, stop)


def over_batch(fn: Callable, in_axes: tuple) -> Callable:
    """``jax.vmap(fn, in_axes)`` over a batch of several; a batch of one runs ``fn`` itself on the
    entry (the batch axis taken off and put back).

    A batch of one is the pipeline's single plan (a character, padded to its size bucket, or a
    thread of the ``threads`` executor). Unbatched, it is the same arithmetic as a plain call, bit
    for bit (a ``vmap`` may order sums differently, and many iterations grow that into a different
    local minimum), and a smaller program: a ``vmap``-ed loop selects every carried value by the
    entry's own test each iteration. On 光 (issue 21, timed by hand in one session): its complete
    plan 67 -> 56 ms warm, the first call 8.5 -> 6.5 s, 一马当先 by threads 176 -> 149 ms."""

    def mapped(*args):
        sizes = {a.shape[0] for arg, ax in zip(args, in_axes) if ax == 0 for a in jax.tree_util.tree_leaves(arg)}
        if sizes != {1}:
            return jax.vmap(fn, in_axes=in_axes)(*args)
        take = [jax.tree_util.tree_map(lambda a: a[0], arg) if ax == 0 else arg for arg, ax in zip(args, in_axes)]
        return jax.tree_util.tree_map(lambda a: jnp.asarray(a)[None], fn(*take))

    return mapped


@functools.partial(jax.jit, static_argnames=("solver",))
def _start_jit(batch: Batch, options, solver):
    return over_batch(_start_one, (0, 0, 0, 0, 0, 0, None, None))(*batch.fields(), options, solver)


@functools.partial(jax.jit, static_argnames=("solver",))
def _continue_jit(batch: Batch, options, state, stop, solver):
    one = functools.partial(_continue_one, lanes=batch.masks.shape[0])  # static: the batch's entries
    run = over_batch(one, (0, 0, 0, 0, 0, 0, None, 0, None, None))
    return run(*batch.fields(), options, state, stop, solver)


@jax.jit
def _finish_jit(state, masks, options):
    return over_batch(OPTIMISERS[options.method].finish, (0, 0, None))(state, masks, options)


@functools.partial(jax.jit, static_argnames=("solver",))
def _bounded_check_jit(batch: Batch, T, weight, solver):
    """``(f_b, solved, active rows)`` per problem of the bounded QP (with the tracking term when
    ``batch.segments``) at durations ``T`` ``(B, S)``."""

    def one(problem, tables, bounds, rows, segments, T):
        sol = SegmentCost(problem, tables, solver, bounds, rows, segments, weight).solve(T)
        return sol.value, jnp.all(sol.status == int(Status.SOLVED)), jnp.sum(sol.active != 0)

    b = batch
    return over_batch(one, (0, 0, 0, 0, 0, 0))(b.problems, b.tables, b.bounds, b.rows, b.segments, T)


def run_chunks(start: Callable, advance: Callable, max_iter: int, progress: Progress | None):
    """``start()`` then ``advance(state, stop)`` until done: in one call, or in chunks with ``progress``."""
    state = start()
    if progress is None:
        return advance(state, jnp.asarray(max_iter))
    while True:
        stop = int(np.max(np.asarray(state.it))) + PROGRESS_EVERY
        state = advance(state, jnp.asarray(stop))
        it = np.asarray(state.it)
        progress(it, np.asarray(state.F), _last(state.history_measure, it), _last(state.history_step, it))
        if np.all((np.asarray(state.status) != int(Status.RUNNING)) | (it >= max_iter)):
            return state


def _last(history, it) -> np.ndarray:
    """The entry of ``history`` at iteration ``it`` of each batch entry."""
    return np.take_along_axis(np.asarray(history), it[..., None], axis=-1)[..., 0]


def _optimise(batch: Batch, options: TimingOptions, solver: QPSolver, progress: Progress | None) -> ResegmentResult:
    """One run of the optimiser over the batch; the result on the host, every field with the batch axis."""
    state = run_chunks(
        lambda: _start_jit(batch, options, solver),
        lambda s, stop: _continue_jit(batch, options, s, stop, solver),
        options.max_iter,
        progress,
    )
    return jax.device_get(_finish_jit(state, batch.masks, options))


def resegment_batch(
    batch: Batch,
    options: TimingOptions,
    solver: QPSolver | None = None,
    progress: Progress | None = None,
    equality: QPSolver = _BANDED,
) -> ResegmentResult:
    """Re-segment every problem of ``batch`` (see the module doc); the result on the host, per problem.

    ``solver`` is the bounded QP's solver (:func:`~jaxcalli.qp.get_solver`) when ``batch.bounds`` is
    given; ``equality`` the equality phase's (banded by default; a dense one only for unpadded tables). Histories of a bounded run hold both
    phases (``2 (max_iter + 1)`` entries, NaN-padded).
    """
    tracked = is_tracked(batch.segments, options)
    if not tracked:  # weight 0 or no pen-down segment: today's program and arithmetic, bit for bit
        batch = batch.replace(segments=None)
    if batch.bounds is not None and (solver is None or not solver.takes_bounds):
        raise InputError("resegment_batch: bounds need a bounded QP solver ('interior' or 'proxsuite')")
    for qp in (equality, solver if batch.bounds is not None else None):
        if tracked and qp is not None and not qp.takes_tracking:
            raise InputError(refuses_tracking(qp.name))
    first = _optimise(batch.replace(bounds=None, rows=None), options, equality, progress)
    if batch.bounds is None:
        return _split(first, batch, options, equality) if tracked else first
    weight = options.tracking_weight
    T_start = durations(batch.problems) * batch.masks
    f_start, ok_start, _ = jax.device_get(_bounded_check_jit(batch, T_start, weight, solver))
    f_end, ok_end, active = jax.device_get(_bounded_check_jit(batch, first.durations, weight, solver))
    retimed = batch.replace(problems=jax.vmap(with_durations)(batch.problems, jnp.asarray(first.durations)))
    second = _optimise(retimed, options, solver, progress) if np.any(active > 0) else None
    result = _combine(first, second, f_start, f_end, ok_start & ok_end, active, options)
    return _split(result, batch, options, solver) if tracked else result


@functools.partial(jax.jit, static_argnames=("solver",))
def _split_jit(batch: Batch, T, weight, solver):
    """``(J, w P)`` per problem at durations ``T`` ``(B, S)``: the two parts of the tracked QP's
    optimal value, the minimum-jerk objective (a sum of squares) and the tracking term, at its solution."""

    def one(problem, tables, bounds, rows, segments, T):
        be = SegmentCost(problem, tables, solver, bounds, rows, segments, weight)
        sol = be.solve(T)
        return banded.objective_at(be.timed(T), tables, sol.x), be.tracking(T, sol)

    b = batch
    return over_batch(one, (0, 0, 0, 0, 0, 0))(b.problems, b.tables, b.bounds, b.rows, b.segments, T)


def _split(result: ResegmentResult, batch: Batch, options: TimingOptions, solver: QPSolver) -> ResegmentResult:
    """``result`` of a tracked run with ``value`` and ``initial_value`` the minimum-jerk objective
    ``J`` of the tracked QP's solution and the term ``w P`` at the final durations in ``tracking``
    (``objective``: ``J + w P (+ k_T sum T)``, the minimised ``f``)."""
    weight = options.tracking_weight
    f_end, p_end = jax.device_get(_split_jit(batch, jnp.asarray(result.durations), weight, solver))
    f_start, _ = jax.device_get(_split_jit(batch, jnp.asarray(result.initial_durations), weight, solver))
    k_T = options.k_T if options.mode == "free" else 0.0
    objective = f_end + p_end + k_T * np.sum(np.asarray(result.durations), axis=-1)
    return result._replace(value=f_end, initial_value=f_start, objective=objective, tracking=p_end)


def _combine(
    first: ResegmentResult, second: ResegmentResult | None, f_start, f_end, ok, active, options: TimingOptions
) -> ResegmentResult:
    """Per problem: the equality phase's result where no bound is active at its minimiser, the
    bounded phase's elsewhere, ``SOLVER_FAILED`` where the bounded QP failed (host arrays)."""
    nan = np.full_like(first.history_value, np.nan)
    k_T = options.k_T if options.mode == "free" else 0.0
    stay = active == 0
    out = {}
    for field in ResegmentResult._fields:
        a = np.asarray(getattr(first, field))
        b = a if second is None else np.asarray(getattr(second, field))
        if field.startswith("history_"):
            a, b = np.concatenate([a, nan], axis=-1), np.concatenate([a, b], axis=-1)
        elif field in ("iterations", "evaluations") and second is not None:
            b = a + b
        elif field == "initial_durations":
            b = a
        out[field] = np.where(stay.reshape(stay.shape + (1,) * (a.ndim - 1)), a, b)
    out["value"] = np.where(stay, f_end, out["value"])
    out["objective"] = np.where(stay, f_end + k_T * np.sum(first.durations, axis=-1), out["objective"])
    out["initial_value"] = f_start
    out["status"] = np.where(ok, out["status"], int(Status.SOLVER_FAILED)).astype(np.asarray(first.status).dtype)
    return ResegmentResult(**out)


def unbatch(result: ResegmentResult, i: int, segments: int) -> ResegmentResult:
    """Entry ``i`` of a batched result, its durations and gradient cut to its ``segments`` real segments."""
    r = jax.tree_util.tree_map(lambda a: np.asarray(a[i]), result)
    return r._replace(durations=r.durations[:segments], initial_durations=r.initial_durations[:segments], grad=r.grad[:segments])


def resegment(
    problem: MinJerkProblem,
    spans: int | None = None,
    options: TimingOptions = TimingOptions(),
    *,
    bounds: Any = None,
    solver: str = "banded",
    progress: Progress | None = None,
    pen_down: Any = None,
) -> ResegmentResult:
    """Re-segment the waypoint times of ``problem`` by descent on ``f`` (paper sec. 5.4).

    Starts from the problem's own durations. A batch of one through :func:`resegment_batch`, the
    driver :func:`jaxcalli.plan_batch` uses, so over a fixed number of iterations its results equal
    the batched ones to 1e-9 in the durations, control points and costs, whatever the batch size
    and padding (``tests/test_batch.py::test_resegmented_batch_equals_unbatched``); run to
    convergence, rounding in the padded arithmetic can stop the two a few iterations apart, and
    they then agree to the stopping tolerance ``TimingOptions.tol``.

    Not for ``jax.vmap``: it is a host-side driver (it checks its inputs, runs the optimiser in
    compiled chunks for progress reports and decides on the bounded phase between them). For
    batches use :func:`jaxcalli.plan_batch`.

    Args:
        problem: a validated problem (:func:`~jaxcalli.make_problem`).
        spans: static span count, default that of the problem's own plan.
        options: :class:`~jaxcalli.TimingOptions`.
        bounds: optional :class:`~jaxcalli.BoundSpec`: re-segment the bounded QP's cost ``f_b``
            (see the module doc).
        solver: a QP solver name (:func:`~jaxcalli.timing.cost.solver_pair`): an equality solver
            (``"banded"``, default, ``"kkt"``, ``"elimination"``) for ``f``, with the interior point
            for ``f_b``; or a bounded one (``"interior"``, ``"proxsuite"``) for ``f_b``, banded for ``f``.
        progress: optional ``progress(iteration, objective, stationarity, step)`` called on the
            host every :data:`PROGRESS_EVERY` iterations (no recompilation).
        pen_down: optional ``(N,)`` booleans, True where the waypoint has the brush on the board:
            the segments of the tracking term (``options.tracking_weight`` > 0); None: no segment
            counts (no pen state, no tip swing to predict: ``f`` alone).

    Returns:
        :class:`~jaxcalli.timing.ResegmentResult`; ``with_durations(problem, result.durations)``
        is the re-timed problem.

    Raises:
        SolverError: the bounded QP fails at the start or at the equality phase's minimiser.
    """
    require_x64("resegment")
    if not isinstance(options, TimingOptions):
        raise InputError(f"options must be a jaxcalli.TimingOptions, got {type(options).__name__}")
    problem = check_problem(problem, spans)
    check_duration_values(durations(problem), "the durations of problem.times")
    spans = spans_for(problem, spans)
    options.check(problem.times.shape[0] - 1, float(problem.times[-1]))
    box, velocity = split_bounds(bounds)
    equality, bounded = solver_pair(solver, spans, box is not None)
    one_progress = None if progress is None else (lambda *report: progress(*(np.asarray(a)[0] for a in report)))
    n = problem.times.shape[0]
    flags = np.zeros(n, bool) if pen_down is None else check_pen_down(pen_down, n)
    batch = batch_of_one(problem, spans, box, velocity, flags)
    result = resegment_batch(batch, options, bounded, one_progress, equality)
    one = unbatch(result, 0, problem.times.shape[0] - 1)
    if int(one.status) == int(Status.SOLVER_FAILED):
        raise SolverError(
            "the bounded QP failed during time re-segmentation (no converged solve at the start or at the "
            "unbounded optimum); check that the bounds can be met, or plan without re-segmentation"
        )
    return one
