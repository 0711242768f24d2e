"""Re-segment the waypoint times (paper sec. 5.4): the public driver of the optimisers.

:func:`resegment` validates its arguments on the host, then runs the optimiser named by
``options.method`` as two compiled programs, *start* (the feasible start, its value and
gradient) and *continue* (iterations until a stopping test fires or a given iteration count).
Without a progress callback *continue* runs to the end in one call; with one it runs in chunks of
:data:`PROGRESS_EVERY` iterations and the callback is called between them, on the host. Both use
the same compiled program, so turning progress on or off does not compile again, and no
callback is ever called from inside compiled code.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import require_x64
from ..errors import InputError, SolverError
from ..objective import MinJerkProblem
from ..options import TimingOptions
from ..spans import spans_for
from ..status import Status
from . import descent, lbfgs
from .cost import SOLVERS, backend_for, durations, split_bounds, with_durations
from .result import ResegmentResult

__all__ = ["OPTIMISERS", "PROGRESS_EVERY", "Progress", "resegment", "run_chunks"]

PROGRESS_EVERY = 25
"""Iterations between two progress reports."""

Progress = Callable[[int, float, float, float], None]
"""``progress(iteration, objective, stationarity, step)``, called on the host between chunks."""


OPTIMISERS = {"lbfgs": lbfgs, "gradient": descent}
"""``options.method`` -> the module with ``init(be, T0, mask, o)``, ``advance(be, state, mask, o, stop)``
and ``finish(state, mask, o)``."""


@functools.partial(jax.jit, static_argnames=("spans", "solver", "velocity"))
def _start(problem, options, box, spans, solver, velocity):
    be = backend_for(problem, spans, solver, box, velocity, on_failure="nan")
    T0 = durations(problem)
    return OPTIMISERS[options.method].init(be, T0, jnp.ones(T0.shape, bool), options)


@functools.partial(jax.jit, static_argnames=("spans", "solver", "velocity"))
def _continue(problem, options, box, state, stop, spans, solver, velocity):
    be = backend_for(problem, spans, solver, box, velocity, on_failure="nan")
    mask = jnp.ones(durations(problem).shape, bool)
    return OPTIMISERS[options.method].advance(be, state, mask, options, stop)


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
    h = np.asarray(history)
    return np.take_along_axis(h, it[..., None], axis=-1)[..., 0] if h.ndim > 1 else h[int(it)]


def _run(problem, spans, options, box, velocity, solver, progress) -> ResegmentResult:
    args = (spans, solver, velocity)
    state = run_chunks(
        lambda: _start(problem, options, box, *args),
        lambda s, stop: _continue(problem, options, box, s, stop, *args),
        options.max_iter,
        progress,
    )
    return OPTIMISERS[options.method].finish(state, jnp.ones(durations(problem).shape, bool), options)


def _bounded_check(problem, box, spans, velocity):
    """``(f_b, number of active bound rows)`` of the bounded QP at the problem's own times (NaN if it fails);
    the same compiled solve as the planner's final one (:func:`jaxcalli.qp.solve`)."""
    from ..qp import solve

    sol = solve(problem, spans, solver="interior", bounds=box, velocity=velocity, on_failure="nan")
    ok = bool(np.all(np.asarray(sol.status) == int(Status.SOLVED)))
    return (sol.value if ok else jnp.nan), jnp.sum(sol.active != 0)


def resegment(
    problem: MinJerkProblem,
    spans: int | None = None,
    options: TimingOptions = TimingOptions(),
    *,
    bounds: Any = None,
    solver: str = "banded",
    progress: Progress | None = None,
) -> ResegmentResult:
    """Re-segment the waypoint times of ``problem`` by descent on ``f`` (paper sec. 5.4).

    Starts from the problem's own durations. Compiled once per shape and static options.

    Not for ``jax.vmap``: it is a host-side driver (it checks its inputs, runs the optimiser in
    compiled chunks for progress reports and decides on the bounded phase between them). For
    batches use :func:`jaxcalli.plan_batch` (``executor="vmap"`` runs one ``vmap``-ed program of
    the same optimiser over padded problems). Over a fixed number of iterations its results equal
    this function's to 1e-9 in the durations, control points and costs, whatever the batch size
    and padding (``tests/test_batch.py::test_resegmented_batch_equals_unbatched``); run to
    convergence, rounding in the padded arithmetic can stop the two a few iterations apart, and
    they then agree to the stopping tolerance ``TimingOptions.tol``.

    Args:
        problem: a validated problem (:func:`~jaxcalli.make_problem`).
        spans: static span count, default that of the problem's own plan.
        options: :class:`~jaxcalli.TimingOptions`.
        bounds: optional :class:`~jaxcalli.BoundSpec`: re-segment the bounded QP's cost
            ``f_b``. First the equality QP's ``f`` is minimised (banded, fast); if no bound is active
            at its minimiser ``T*``, that is the answer, exactly: ``f_b >= f`` everywhere (more
            constraints) and ``f_b(T*) = f(T*)``, so ``T*`` is a local minimiser of ``f_b`` too.
            Otherwise the descent continues on ``f_b`` from ``T*`` (a trial step that makes the
            bounds infeasible is rejected by the line search).
        solver: ``"banded"`` or ``"kkt"``, the equality solver of ``f``.
        progress: optional ``progress(iteration, objective, stationarity, step)`` called on the
            host every :data:`PROGRESS_EVERY` iterations (no recompilation).

    Returns:
        :class:`~jaxcalli.timing.ResegmentResult`; ``with_durations(problem, result.durations)``
        is the re-timed problem.
    """
    require_x64("resegment")
    if not isinstance(options, TimingOptions):
        raise InputError(f"options must be a jaxcalli.TimingOptions, got {type(options).__name__}")
    if solver not in SOLVERS:
        raise InputError(f"solver must be one of {SOLVERS}, got {solver!r}")
    spans = spans_for(problem, spans)
    options.check(problem.times.shape[0] - 1, float(problem.times[-1]))
    box, velocity = split_bounds(bounds)
    first = _run(problem, spans, options, None, False, solver, progress)
    if box is None:
        return first
    f_start, _ = _bounded_check(problem, box, spans, velocity)
    f_end, active = _bounded_check(with_durations(problem, first.durations), box, spans, velocity)
    if not (np.isfinite(float(f_start)) and np.isfinite(float(f_end))):
        raise SolverError(
            "the bounded QP failed during time re-segmentation (no converged solve at the start or at the "
            "unbounded optimum); check that the bounds can be met, or plan without re-segmentation"
        )
    if int(active) == 0:  # f_b = f at T*: the same answer (and stop) as without bounds
        F_end = f_end + (options.k_T * jnp.sum(first.durations) if options.mode == "free" else 0.0)
        return first._replace(value=f_end, initial_value=f_start, objective=F_end)
    second = _run(with_durations(problem, first.durations), spans, options, box, velocity, solver, progress)
    return second._replace(
        initial_durations=first.initial_durations, initial_value=f_start,
        iterations=first.iterations + second.iterations, evaluations=first.evaluations + second.evaluations,
        history_value=jnp.concatenate([first.history_value, second.history_value]),
        history_grad_norm=jnp.concatenate([first.history_grad_norm, second.history_grad_norm]),
        history_step=jnp.concatenate([first.history_step, second.history_step]),
    )
