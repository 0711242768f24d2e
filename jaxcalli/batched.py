"""Several characters planned in one ``vmap``-ed, jitted call, sharded over the local devices.

(The batch *runner* over whole character sets, with its manifest, is :mod:`jaxcalli.batch`.)

The airshow flew four UAVs writing four characters at once; :func:`plan_batch` plans them
together: each character is padded to a common size, the batch goes through the one
re-segmentation driver (:func:`jaxcalli.timing.driver.resegment_batch`, ``vmap``-ed; a batch of one,
such as each character of the per-character executors, runs unbatched) and the final
minimum-jerk solve (the same :class:`~jaxcalli.qp.QPSolver`), and the batch axis is sharded over
``jax.local_devices()`` with :mod:`jax.sharding`, so a larger fleet runs on more devices without
new code. This module keeps only the bucketing, the padding and the executor choice.

Padding, and why every result equals its unbatched plan:

* waypoints: a character with ``N`` waypoints is padded to ``N_b`` with copies of its last
  waypoint, at the end time, with weight 0. They add exactly zero to the QP, and the spline's
  domain stays ``[0, times[-1]]``. The padded segments (duration 0) are masked out of the
  optimiser: they stay at 0 and never enter a sum, a norm or the projection.
* control points: a character with ``m`` spans keeps its own clamped knot vector. The basis and
  the jerk Gram matrix come from tables of the real ``m`` padded to ``m_b``
  (:func:`jaxcalli.qp.banded.spline_tables`), and control points ``m + 3 .. m_b + 2`` are pinned to 0
  with identity rows, decoupled from the rest. The banded solve then does the same arithmetic on
  the real part as the unpadded solve.
* bound rows (with bounds): each block of rows is padded with empty rows of infinite bounds
  (:func:`jaxcalli.qp.band_rows.band_rows`), which never bind.
* solvers that need a problem on its own spline (``"kkt"``, ``"elimination"``, ``"proxsuite"``:
  :attr:`~jaxcalli.qp.QPSolver.pads` False) are not padded: each character is its own program
  (executors ``"loop"`` and ``"threads"``; ``"vmap"`` is refused with a reason).

Buckets (:mod:`jaxcalli.buckets`): ``N`` and ``m`` rounded up to :data:`BUCKETS`, ``m`` at least to
the span bucket of the waypoint bucket; the batch size to a power of two that the device count
divides. A compiled program is reused by any new character that falls in the same buckets.
"""

from __future__ import annotations

import functools
import logging
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from . import timing
from ._checks import check_count, check_problem, check_type, require_x64
from .assemble import MinJerkSolution, min_jerk_solution
from .bounds import BoundSpec
from .buckets import BUCKETS, batch_bucket, bucket, padded_sizes
from .errors import InputError, JaxcalliError, SolverError
from .objective import MinJerkProblem, jerk_integral
from .options import EXECUTORS as OPTION_EXECUTORS
from .options import TimingOptions
from .qp import QPSolution, QPSolver, banded
from .qp.band_rows import EMPTY, band_rows
from .qp.solution import solution_error
from .spans import default_spans
from .status import Status
from .timing.cost import SegmentCost, solver_pair, split_bounds
from .timing.driver import Batch, Progress, over_batch, resegment_batch, unbatch
from .timing.tracking import is_tracked, padded_segments, pen_down_flags

__all__ = ["BUCKETS", "EXECUTORS", "BatchPlan", "bucket", "choose_executor", "padded_sizes", "plan_batch"]


class BatchPlan(NamedTuple):
    """One character's result of :func:`plan_batch` (host arrays, unpadded).

    Attributes:
        problem: the problem with the final (re-segmented) waypoint times.
        spans: its span count ``m``.
        solution: the minimum-jerk solution at those times (:class:`~jaxcalli.MinJerkSolution`).
        timing: the :class:`~jaxcalli.timing.ResegmentResult` (``durations`` and ``grad`` cut to
            the real ``N - 1`` segments), or ``None`` without re-segmentation.
        segment_cost: ``f`` at the final times, without the time cost (m^2); with the re-timing's
            tracking term, the minimum-jerk objective ``J`` of the plan (its ``w P`` is ``timing.tracking``).
        segment_cost_grad: ``(N - 1,)`` ``df/dT`` at the final times (m^2/s).
        error: None, or the :class:`~jaxcalli.errors.SolverError` that says why this character's
            plan is not usable (a failed bounded solve or re-segmentation): a value per character,
            the other characters of the batch are unaffected.
    """

    problem: MinJerkProblem
    spans: int
    solution: MinJerkSolution
    timing: timing.ResegmentResult | None
    segment_cost: float
    segment_cost_grad: np.ndarray
    error: JaxcalliError | None = None


def _pad(problem: MinJerkProblem, n_pad: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    d = np.asarray(problem.waypoints, np.float64)
    t = np.asarray(problem.times, np.float64)
    w = np.asarray(problem.weights, np.float64)
    extra = n_pad - d.shape[0]
    d = np.concatenate([d, np.repeat(d[-1:], extra, axis=0)])
    t = np.concatenate([t, np.full(extra, t[-1])])
    w = np.concatenate([w, np.zeros(extra)])
    return d, t, w


class _Final(NamedTuple):
    """The final solve of one padded character (a batch axis in :func:`_final_jit`)."""

    times: Any
    solution: QPSolution
    jerk: Any
    fit: Any
    value: Any
    grad: Any


def _final_one(problem, tables, mask, bounds, rows, segments, T, weight, solver, with_grad: bool) -> _Final:
    be = SegmentCost(problem, tables, solver, bounds, rows, segments, weight)  # the re-timing's QP, its term too
    timed = be.timed(T)
    if with_grad:  # df/dT by AD through the same solve (one solve, not two)
        (_, sol), grad = jax.value_and_grad(be.cost_and_solution, has_aux=True)(T)
        grad = grad * mask
    else:
        sol, grad = be.solve(T), jnp.zeros_like(T)
    alpha = tables.spans.astype(T.dtype) / timed.times[-1]
    jerk = jerk_integral(tables.coefficients, sol.x, alpha)
    value = banded.objective_at(timed, tables, sol.x)  # J (without w P), a sum of squares, accurate to rounding
    return _Final(timed.times, sol, jerk, value - timed.w_g * jerk, value, grad)


@functools.partial(jax.jit, static_argnames=("solver", "with_grad"))
def _final_jit(batch: Batch, T, weight, solver, with_grad):
    one = functools.partial(_final_one, solver=solver, with_grad=with_grad)
    return over_batch(one, (0, 0, 0, 0, 0, 0, 0, None))(*batch.fields(), T, weight)


EXECUTORS = OPTION_EXECUTORS
"""How :func:`plan_batch` runs a batch: ``"vmap"`` (one padded, ``vmap``-ed program sharded over
the devices), ``"loop"`` (one padded program per character, each in its own size bucket, one
after another), ``"threads"`` (the same per-character programs on a thread pool, one thread a
core), ``"auto"`` (see :func:`choose_executor`)."""

logger = logging.getLogger("jaxcalli")


def choose_executor(executor: str, count: int, devices: Sequence[jax.Device], pads: bool = True) -> str:
    """The executor ``"auto"`` stands for: ``"vmap"`` on an accelerator; on a CPU, per-character
    programs, on a thread pool when there are several characters and cores. Problems that cannot
    be padded to one size (``pads`` False: no buckets, or a solver that cannot pad, with problems
    of different sizes) run per character; ``"vmap"`` is then refused.

    Why (``benchmarks/bench_retiming.py``, ``benchmarks/results/retiming.md``): XLA's CPU backend
    runs a ``vmap``-ed ``lax.scan`` (the banded factor and sweeps) as one loop whose every step
    does the whole batch's small operations, so four characters cost about as much as four
    runs; padding them to a common size and the lockstep loop (every character iterates until the
    slowest stops) cost more on top. Per-character programs avoid both; threads add the second core.
    """
    if executor not in EXECUTORS:
        raise InputError(f"executor must be one of {EXECUTORS}, got {executor!r}")
    if executor == "vmap" and not pads and count > 1:
        raise InputError(
            "executor 'vmap' runs problems of different sizes as one padded program, which needs a solver "
            "that works on padded problems ('banded' or 'interior') and size buckets: use executor 'loop' "
            "or 'threads'"
        )
    if executor != "auto":
        return executor
    if devices[0].platform != "cpu" and pads:
        return "vmap"
    return "threads" if count > 1 and (os.cpu_count() or 1) > 1 else "loop"


def _problems_and_spans(problems, spans) -> tuple[list[MinJerkProblem], list[int]]:
    """The problems (``make_problem``'s pairs allowed) and their span counts, checked."""
    problems = list(problems)
    if not problems:
        raise InputError("plan_batch needs at least one problem")
    if all(isinstance(p, tuple) and len(p) == 2 and isinstance(p[0], MinJerkProblem) for p in problems):
        if spans is None:  # what make_problem returns: (problem, spans) pairs
            spans = [m for _, m in problems]
        problems = [p for p, _ in problems]
    for i, p in enumerate(problems):
        if not isinstance(p, MinJerkProblem):
            raise InputError(
                f"problems[{i}] must be a jaxcalli.MinJerkProblem (or make_problem's (problem, spans) pair), "
                f"got {type(p).__name__}"
            )
        problems[i] = check_problem(p, None, f"problems[{i}]")
    if spans is None:
        spans = [default_spans(p.times.shape[0], float(np.asarray(p.times)[-1])) for p in problems]
    spans = list(spans)
    if len(spans) != len(problems):
        raise InputError(f"spans has {len(spans)} entries for {len(problems)} problems")
    return problems, [check_count(m, f"spans[{i}]", 4) for i, m in enumerate(spans)]


class _Setup(NamedTuple):
    """What every character of one :func:`plan_batch` call shares (static)."""

    resegment: bool
    options: TimingOptions
    equality: QPSolver
    bounded: QPSolver | None
    bounds: Any
    velocity: bool
    buckets: Sequence[int]
    pen_down: Any = None

    @property
    def final(self) -> QPSolver:
        return self.bounded or self.equality


def plan_batch(
    problems: Sequence[MinJerkProblem],
    spans: Sequence[int] | None = None,
    *,
    resegment: bool = True,
    options: TimingOptions = TimingOptions(),
    bounds: BoundSpec | None = None,
    solver: str = "auto",
    buckets: Sequence[int] = BUCKETS,
    devices: Sequence[jax.Device] | None = None,
    progress: Progress | None = None,
    executor: str = "auto",
    pen_down: Sequence[Any] | None = None,
) -> list[BatchPlan]:
    """Plan several characters (minimum jerk, with re-segmentation by default) in one call.

    Args:
        problems: validated problems (:func:`~jaxcalli.make_problem`), any sizes.
        spans: span count per problem, default :func:`~jaxcalli.default_spans` of each.
        resegment: run the re-segmentation of :func:`jaxcalli.timing.resegment` first.
        options: :class:`~jaxcalli.TimingOptions`, shared by the batch.
        bounds: optional :class:`~jaxcalli.BoundSpec`, shared by the batch: the bounded QP
            (re-timed as :func:`jaxcalli.timing.resegment` does).
        solver: a QP solver name (:func:`jaxcalli.timing.cost.solver_pair`; ``"auto"``: banded,
            the interior point with bounds). Solvers that cannot pad run each character alone.
        buckets: padded sizes (see :data:`BUCKETS`): a compiled program serves every character
            of the same buckets; ``()``: no padding (each problem on its own spline, as
            :func:`jaxcalli.timing.resegment`; problems of different sizes then need executor
            ``"loop"`` or ``"threads"``).
        devices: devices to shard the batch axis over, default ``jax.local_devices()``.
        progress: optional ``progress(iteration, objective, stationarity, step)`` called on the
            host every :data:`~jaxcalli.timing.PROGRESS_EVERY` iterations, with one value per
            padded batch entry (arrays).
        executor: one of :data:`EXECUTORS` (the choice is logged on the ``jaxcalli`` logger).
        pen_down: optional ``(N,)`` booleans per problem, True where the waypoint has the brush on
            the board: the segments of the re-timing's tracking term (``options.tracking_weight``
            > 0, :mod:`jaxcalli.timing.tracking`); None: no segment counts (the term is off).

    Returns:
        One :class:`BatchPlan` per problem, in order; each equals its unbatched plan
        (:func:`~jaxcalli.timing.resegment` then :func:`~jaxcalli.min_jerk_spline`) to rounding. A
        character whose solve fails has :attr:`BatchPlan.error` set; the others are unaffected.
    """
    require_x64("plan_batch"), check_type(options, TimingOptions, "options")
    problems, spans = _problems_and_spans(problems, spans)
    flags = pen_down_flags(pen_down, [p.times.shape[0] for p in problems])
    if resegment:
        for p in problems:
            options.check(p.times.shape[0] - 1, float(np.asarray(p.times)[-1]))
    box, velocity = split_bounds(bounds)
    equality, bounded = solver_pair(solver, max(spans), box is not None)
    buckets = tuple(buckets) if _pads(equality, bounded) else ()
    setup = _Setup(resegment, options, equality, bounded, box, velocity, buckets, flags)
    devices = list(jax.local_devices() if devices is None else devices)
    name = choose_executor(executor, len(problems), devices, bool(buckets) or _same_size(problems, spans))
    logger.info(
        "plan_batch: %d problem(s), executor %r (asked %r) on %s, solver %r",
        len(problems),
        name,
        executor,
        devices[0].platform,
        setup.final.name,
    )
    if name == "vmap":
        return _plan_vmapped(problems, spans, setup, devices, progress)

    def one(i):
        return _plan_vmapped([problems[i]], [spans[i]], setup._replace(pen_down=[flags[i]]), devices[:1], progress)[0]

    if name == "loop" or len(problems) == 1:
        return [one(i) for i in range(len(problems))]
    with ThreadPoolExecutor(max_workers=min(len(problems), os.cpu_count() or 1)) as pool:
        return list(pool.map(one, range(len(problems))))


def _same_size(problems, spans) -> bool:
    return len({p.times.shape[0] for p in problems}) == 1 and len(set(spans)) == 1


def _pads(equality: QPSolver, bounded: QPSolver | None) -> bool:
    return equality.pads and (bounded is None or bounded.pads)


def _plan_vmapped(problems, spans, setup: _Setup, devices, progress) -> list[BatchPlan]:
    """The padded, ``vmap``-ed plan of ``problems`` sharded over ``devices``."""
    batch = _stack(problems, spans, setup, len(devices))
    mesh = Mesh(np.asarray(devices), ("batch",))
    batch = jax.device_put(batch, NamedSharding(mesh, PartitionSpec("batch")))
    options = jax.device_put(setup.options, NamedSharding(mesh, PartitionSpec()))
    result = None
    if setup.resegment:
        result = resegment_batch(batch, options, setup.bounded, progress, setup.equality)
        T = jnp.asarray(result.durations)
    else:
        T = timing.durations(batch.problems) * batch.masks
    # f is the final solve's value (a sum of squares) at the times returned, not the optimiser's
    # own figure (with the envelope gradient a Lagrangian, which agrees only to ~1e-7 relative).
    final = jax.device_get(_final_jit(batch, T, options.tracking_weight, setup.final, not setup.resegment))
    grad = final.grad if result is None else result.grad
    rows_kind = None if batch.rows is None else np.asarray(batch.rows.kind)
    return [_unpad(final, grad, result, rows_kind, i, p, m) for i, (p, m) in enumerate(zip(problems, spans))]


def _stack(problems, spans, setup: _Setup, devices: int) -> Batch:
    """The padded, stacked problems, spline tables, segment masks and bound rows (host arrays)."""
    sizes = [p.times.shape[0] for p in problems]
    n_pad, m_pad = padded_sizes(max(sizes), max(spans), setup.buckets)
    if not setup.buckets and (len(set(sizes)) > 1 or len(set(spans)) > 1):
        raise InputError("problems of different sizes cannot share one unpadded program")  # choose_executor prevents it
    b_pad = batch_bucket(len(problems), devices)
    extra = b_pad - len(problems)
    padded = [_pad(p, n_pad) for p in problems] + [_pad(problems[0], n_pad)] * extra
    spans_all = list(spans) + [spans[0]] * extra
    sizes = sizes + [sizes[0]] * extra
    w_g = [float(p.w_g) for p in problems] + [float(problems[0].w_g)] * extra
    stacked = MinJerkProblem(
        waypoints=np.stack([d for d, _, _ in padded]),
        times=np.stack([t for _, t, _ in padded]),
        weights=np.stack([w for _, _, w in padded]),
        w_g=np.asarray(w_g),
    )
    tabs = [banded.tables_numpy(m, m_pad) for m in spans_all]
    tables = banded.SplineTables(
        spans=np.asarray(spans_all, np.int32), coefficients=np.stack([c for c, _ in tabs]), gram=np.stack([g for _, g in tabs])
    )
    masks = np.stack([np.arange(n_pad - 1) < n - 1 for n in sizes]).astype(np.float64)
    segments = padded_segments(setup.pen_down, n_pad, extra) if setup.resegment else None
    segments = segments if is_tracked(segments, setup.options) else None  # weight 0: today's batch
    if setup.bounds is None:
        return Batch(stacked, tables, masks, segments=segments)
    bounds = jax.tree_util.tree_map(lambda a: np.broadcast_to(np.asarray(a), (b_pad,) + np.shape(a)), setup.bounds)
    rows = [band_rows(m, setup.velocity, m_pad, numpy=True) for m in spans_all]
    rows = jax.tree_util.tree_map(lambda *a: np.stack(a), *rows)
    return Batch(stacked, tables, masks, bounds, rows, segments)


def _unpad(final: _Final, grad, result, rows_kind, i: int, problem: MinJerkProblem, m: int) -> BatchPlan:
    n_wp = problem.times.shape[0]
    times = np.asarray(final.times)[i, :n_wp]  # sliced on the host: no program per character's size
    sol = jax.tree_util.tree_map(lambda a: np.asarray(a[i]), final.solution)
    if rows_kind is not None:  # the real bound rows only
        real = rows_kind[i] != EMPTY
        sol = sol._replace(bound_multipliers=sol.bound_multipliers[real], active=sol.active[real])
    sol = sol._replace(value=final.value[i])
    solution = min_jerk_solution(sol, m, times[-1], final.jerk[i], final.fit[i])
    timing_result = None if result is None else unbatch(result, i, n_wp - 1)
    return BatchPlan(
        problem=problem._replace(times=jax.device_put(times)),  # no program compiled per size
        spans=m,
        solution=solution,
        timing=timing_result,
        segment_cost=float(final.value[i]),
        segment_cost_grad=np.asarray(grad[i][: n_wp - 1]),
        error=_error(sol, timing_result),
    )


def _error(sol: QPSolution, result) -> JaxcalliError | None:
    """Why a character's plan is not usable (a value, see :attr:`BatchPlan.error`), or None."""
    if result is not None and int(result.status) == int(Status.SOLVER_FAILED):
        return SolverError(
            "the bounded QP failed during time re-segmentation (no converged solve at the start or "
            "at the unbounded optimum); check that the bounds can be met, or plan without re-segmentation"
        )
    return solution_error(sol)
