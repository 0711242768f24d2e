"""Several characters planned in one ``vmap``-ed, jitted call, sharded over the local devices.

(The batch *runner* over whole character sets, with its manifest, is :mod:`jaxcalli.batch`.)

The airshow flew four UAVs writing four characters at once; :func:`plan_batch` plans them
together: each character is padded to a common size, the batch is ``jax.vmap``-ed through the
re-segmentation (:mod:`jaxcalli.timing`) and the final minimum-jerk solve, and the batch
axis is sharded over ``jax.local_devices()`` with :mod:`jax.sharding`, so a larger fleet runs on
more devices without new code.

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

Buckets: ``N_b`` and ``m_b`` are rounded up to :data:`BUCKETS` (steps of at most 1.5x), and the
batch size up to a power of two that the device count divides, so the compiled program is
reused by any new character that falls in the same buckets.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from . import timing
from ._checks import require_x64
from .errors import InputError
from .objective import MinJerkProblem
from .options import EXECUTORS as OPTION_EXECUTORS
from .options import TimingOptions
from .planner import MinJerkSolution
from .qp import banded
from .spans import default_spans
from .spline import DEGREE, Spline
from .status import Status
from .timing.cost import banded_backend
from .timing.driver import OPTIMISERS, Progress, run_chunks

__all__ = ["BUCKETS", "EXECUTORS", "BatchPlan", "bucket", "choose_executor", "plan_batch"]

BUCKETS = (16, 24, 32, 48, 64, 96, 128, 192, 256, 384, 512, 768, 1024, 1536, 2048, 3072, 4096)
"""Padded sizes for waypoint and span counts; beyond the last, multiples of 1024."""


def bucket(size: int, buckets: Sequence[int] = BUCKETS) -> int:
    """The smallest bucket ``>= size``."""
    for b in buckets:
        if b >= size:
            return int(b)
    step = 1024
    return int(-(-size // step) * step)


def _batch_bucket(size: int, devices: int) -> int:
    """Batch size: ``devices`` times the smallest power of two that holds ``size``."""
    per_device = 1
    while per_device * devices < size:
        per_device *= 2
    return per_device * devices


class BatchPlan(NamedTuple):
    """One character's result of :func:`plan_batch` (host arrays, unpadded).

    Attributes:
        problem: the problem with the final (re-segmented) waypoint times.
        spans: its span count ``m``.
        solution: the minimum-jerk solution at those times, as :func:`~jaxcalli.planner.min_jerk_spline`.
        timing: the :class:`~jaxcalli.timing.ResegmentResult` (``durations`` and ``grad`` cut to
            the real ``N - 1`` segments), or ``None`` without re-segmentation.
        segment_cost: ``f`` at the final times, without the time cost (m^2).
        segment_cost_grad: ``(N - 1,)`` ``df/dT`` at the final times (m^2/s).
    """

    problem: MinJerkProblem
    spans: int
    solution: MinJerkSolution
    timing: timing.ResegmentResult | None
    segment_cost: float
    segment_cost_grad: np.ndarray


def _pad(problem: MinJerkProblem, n_pad: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    d = np.asarray(problem.waypoints, np.float64)
    t = np.asarray(problem.times, np.float64)
    w = np.asarray(problem.weights, np.float64)
    extra = n_pad - d.shape[0]
    d = np.concatenate([d, np.repeat(d[-1:], extra, axis=0)])
    t = np.concatenate([t, np.full(extra, t[-1])])
    w = np.concatenate([w, np.zeros(extra)])
    return d, t, w


def _backend(problem, tables) -> timing.Backend:
    return banded_backend(problem, tables)


def _start_one(problem, tables, seg_mask, options):
    T0 = timing.durations(problem) * seg_mask
    return OPTIMISERS[options.method].init(_backend(problem, tables), T0, seg_mask, options)


def _continue_one(problem, tables, seg_mask, options, state, stop):
    return OPTIMISERS[options.method].advance(_backend(problem, tables), state, seg_mask, options, stop)


def _final_one(problem, tables, seg_mask, T):
    """The minimum-jerk solve at durations ``T`` of one padded character (vmapped)."""
    be = _backend(problem, tables)
    final = timing.with_durations(problem, T)
    sol = banded.solve_banded(be.build(T))
    alpha = tables.spans.astype(T.dtype) / final.times[-1]
    jerk = jnp.sum(sol.x * banded.band_matvec(alpha**5 * tables.gram, sol.x))
    return dict(times=final.times, x=sol.x, multipliers=sol.multipliers, value=sol.value, jerk=jerk)


def _cost_and_grad_one(problem, tables, seg_mask, T):
    value, grad = jax.value_and_grad(_backend(problem, tables).cost)(T)
    return value, grad * seg_mask


@jax.jit
def _start_jit(problems, tables, seg_masks, options):
    return jax.vmap(_start_one, in_axes=(0, 0, 0, None))(problems, tables, seg_masks, options)


@jax.jit
def _continue_jit(problems, tables, seg_masks, options, state, stop):
    return jax.vmap(_continue_one, in_axes=(0, 0, 0, None, 0, None))(problems, tables, seg_masks, options, state, stop)


@jax.jit
def _final_jit(problems, tables, seg_masks, T):
    return jax.vmap(_final_one)(problems, tables, seg_masks, T)


@jax.jit
def _finish_jit(state, seg_masks, options):
    return jax.vmap(OPTIMISERS[options.method].finish, in_axes=(0, 0, None))(state, seg_masks, options)


@jax.jit
def _cost_and_grad_jit(problems, tables, seg_masks, T):
    return jax.vmap(_cost_and_grad_one)(problems, tables, seg_masks, T)


EXECUTORS = OPTION_EXECUTORS
"""How :func:`plan_batch` runs a batch: ``"vmap"`` (one padded, ``vmap``-ed program sharded over
the devices), ``"loop"`` (one padded program per character, each in its own size bucket, one
after another), ``"threads"`` (the same per-character programs on a thread pool, one thread a
core), ``"auto"`` (see :func:`choose_executor`)."""

logger = logging.getLogger("jaxcalli")


def choose_executor(executor: str, count: int, devices: Sequence[jax.Device]) -> str:
    """The executor ``"auto"`` stands for: ``"vmap"`` on an accelerator; on a CPU, per-character
    programs, on a thread pool when there are several characters and cores.

    Why (``benchmarks/bench_retiming.py``, ``benchmarks/results/retiming.md``): XLA's CPU backend
    runs a ``vmap``-ed ``lax.scan`` (the banded factor and sweeps) as one loop whose every step
    does the whole batch's small operations, so four characters cost about as much as four
    runs; padding them to a common size and the lockstep loop (every character iterates until the
    slowest stops) cost more on top. Per-character programs avoid both; threads add the second core.
    """
    if executor not in EXECUTORS:
        raise InputError(f"executor must be one of {EXECUTORS}, got {executor!r}")
    if executor != "auto":
        return executor
    if devices[0].platform != "cpu":
        return "vmap"
    return "threads" if count > 1 and (os.cpu_count() or 1) > 1 else "loop"


def plan_batch(
    problems: Sequence[MinJerkProblem],
    spans: Sequence[int] | None = None,
    *,
    resegment: bool = True,
    options: TimingOptions = TimingOptions(),
    buckets: Sequence[int] = BUCKETS,
    devices: Sequence[jax.Device] | None = None,
    progress: Progress | None = None,
    executor: str = "auto",
) -> list[BatchPlan]:
    """Plan several characters (minimum jerk, with re-segmentation by default) in one call.

    Args:
        problems: validated problems (:func:`~jaxcalli.make_problem`), any sizes.
        spans: span count per problem, default :func:`~jaxcalli.default_spans` of each.
        resegment: run the re-segmentation of :func:`jaxcalli.timing.resegment` first.
        options: :class:`~jaxcalli.TimingOptions`, shared by the batch.
        buckets: padded sizes (see :data:`BUCKETS`): a compiled program serves every character
            of the same buckets.
        devices: devices to shard the batch axis over, default ``jax.local_devices()``.
        progress: optional ``progress(iteration, objective, stationarity, step)`` called on the
            host every :data:`~jaxcalli.timing.PROGRESS_EVERY` iterations, with one value per
            padded batch entry (arrays).
        executor: one of :data:`EXECUTORS` (the choice is logged on the ``jaxcalli`` logger).

    Returns:
        One :class:`BatchPlan` per problem, in order; each equals its unbatched plan
        (:func:`~jaxcalli.timing.resegment` then :func:`~jaxcalli.min_jerk_spline`) to rounding.
    """
    require_x64("plan_batch")
    problems = list(problems)
    if not problems:
        raise InputError("plan_batch needs at least one problem")
    if all(isinstance(p, tuple) and len(p) == 2 and isinstance(p[0], MinJerkProblem) for p in problems):
        # what make_problem returns: (problem, spans) pairs
        if spans is None:
            spans = [m for _, m in problems]
        problems = [p for p, _ in problems]
    for i, p in enumerate(problems):
        if not isinstance(p, MinJerkProblem):
            raise InputError(f"problems[{i}] must be a jaxcalli.MinJerkProblem (or make_problem's (problem, spans) pair), "
                             f"got {type(p).__name__}")
    if spans is None:
        spans = [default_spans(p.times.shape[0], float(p.times[-1])) for p in problems]
    spans = [int(m) for m in spans]
    if len(spans) != len(problems):
        raise InputError(f"spans has {len(spans)} entries for {len(problems)} problems")
    for i, (p, m) in enumerate(zip(problems, spans)):
        if m < 4:
            raise InputError(f"spans[{i}] must be >= 4, got {m}")
        if resegment:
            options.check(p.times.shape[0] - 1, float(p.times[-1]))
    devices = list(jax.local_devices() if devices is None else devices)
    name = choose_executor(executor, len(problems), devices)
    logger.info("plan_batch: %d problem(s), executor %r (asked %r) on %s", len(problems), name, executor, devices[0].platform)
    if name == "vmap":
        return _plan_vmapped(problems, spans, resegment, options, buckets, devices, progress)

    def one(i):
        return _plan_vmapped([problems[i]], [spans[i]], resegment, options, buckets, devices[:1], progress)[0]

    if name == "loop" or len(problems) == 1:
        return [one(i) for i in range(len(problems))]
    with ThreadPoolExecutor(max_workers=min(len(problems), os.cpu_count() or 1)) as pool:
        return list(pool.map(one, range(len(problems))))


def _plan_vmapped(problems, spans, resegment, options, buckets, devices, progress) -> list[BatchPlan]:
    """The padded, ``vmap``-ed plan of ``problems`` sharded over ``devices``."""
    stacked, tables, seg_masks = _stack(problems, spans, buckets, len(devices))
    mesh = Mesh(np.asarray(devices), ("batch",))
    along = NamedSharding(mesh, PartitionSpec("batch"))
    stacked, tables, seg_masks = jax.device_put((stacked, tables, seg_masks), along)
    options = jax.device_put(options, NamedSharding(mesh, PartitionSpec()))
    result = None
    if resegment:
        state = run_chunks(
            lambda: _start_jit(stacked, tables, seg_masks, options),
            lambda s, stop: _continue_jit(stacked, tables, seg_masks, options, s, stop),
            options.max_iter,
            progress,
        )
        result = _finish_jit(state, seg_masks, options)
        T, grad = result.durations, result.grad
    else:
        T = timing.durations(stacked) * seg_masks
        _, grad = _cost_and_grad_jit(stacked, tables, seg_masks, T)
    # f is the final solve's value (a sum of squares) at the times returned, not the optimiser's
    # own figure (with the envelope gradient a Lagrangian, which agrees only to ~1e-7 relative).
    out = jax.device_get(dict(_final_jit(stacked, tables, seg_masks, T), grad=grad, result=result))
    return [_unpad(out, i, p, m) for i, (p, m) in enumerate(zip(problems, spans))]


def _stack(problems, spans, buckets, devices):
    """The padded, stacked problems, spline tables and segment masks (host arrays)."""
    n_pad = bucket(max(p.times.shape[0] for p in problems), buckets)
    m_pad = bucket(max(spans), buckets)
    b_pad = _batch_bucket(len(problems), devices)
    extra = b_pad - len(problems)
    padded = [_pad(p, n_pad) for p in problems] + [_pad(problems[0], n_pad)] * extra
    spans_all = list(spans) + [spans[0]] * extra
    sizes = [p.times.shape[0] for p in problems] + [problems[0].times.shape[0]] * extra
    w_g = [float(p.w_g) for p in problems] + [float(problems[0].w_g)] * extra
    stacked = MinJerkProblem(
        waypoints=np.stack([d for d, _, _ in padded]),
        times=np.stack([t for _, t, _ in padded]),
        weights=np.stack([w for _, _, w in padded]),
        w_g=np.asarray(w_g),
    )
    tabs = [banded.tables_numpy(m, m_pad) for m in spans_all]
    tables = banded.SplineTables(
        spans=np.asarray(spans_all, np.int32),
        coefficients=np.stack([c for c, _ in tabs]),
        gram=np.stack([g for _, g in tabs]),
    )
    seg_masks = np.stack([np.arange(n_pad - 1) < n - 1 for n in sizes]).astype(np.float64)
    return stacked, tables, seg_masks


def _unpad(out: dict, i: int, problem: MinJerkProblem, m: int) -> BatchPlan:
    n_wp = problem.times.shape[0]
    n = m + DEGREE
    times = np.asarray(out["times"][i][:n_wp])
    final = problem._replace(times=jnp.asarray(times))
    x = np.asarray(out["x"][i][:n])
    fixed = [0, 1, 2, n - 3, n - 2, n - 1]
    value = float(out["value"][i])
    jerk = float(out["jerk"][i])
    solution = MinJerkSolution(
        spline=Spline(control_points=jnp.asarray(x), duration=jnp.asarray(times[-1])),
        value=jnp.asarray(value),
        jerk_cost=jnp.asarray(jerk),
        fit_cost=jnp.asarray(value - float(problem.w_g) * jerk),
        multipliers=jnp.asarray(np.asarray(out["multipliers"][i])[fixed]),
        bound_multipliers=jnp.zeros((0, 3)),
        active=jnp.zeros((0, 3), jnp.int8),
        iterations=jnp.zeros(3, jnp.int32),
        status=jnp.full(3, int(Status.SOLVED), jnp.int32),
    )
    result = None
    if out["result"] is not None:
        r = jax.tree_util.tree_map(lambda a: np.asarray(a[i]), out["result"])
        result = r._replace(durations=r.durations[: n_wp - 1], initial_durations=r.initial_durations[: n_wp - 1],
                            grad=r.grad[: n_wp - 1])
    return BatchPlan(
        problem=final,
        spans=m,
        solution=solution,
        timing=result,
        segment_cost=value,
        segment_cost_grad=np.asarray(out["grad"][i][: n_wp - 1]),
    )
