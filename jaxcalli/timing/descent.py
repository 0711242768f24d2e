"""Scaled projected gradient descent on ``T`` with Armijo backtracking (``method="gradient"``).

The paper's method (sec. 5.4) with exact gradients, in JAX (``lax.while_loop``, no optax).
Positivity and the minimum segment time ``T_min`` are kept by *projection* (a reparameterisation
such as ``T = T_min + exp(theta)`` was tried first: segments that the optimum pushes to ``T_min``
approach it ever more slowly, and on 光 2000 iterations did not converge). Each iteration:

* a scaled gradient step in log-durations, ``y = T - s T^2 grad F / |F_0|`` (a 0.1 s lift and a
  3 s stroke change by the same fraction per unit step: far better conditioned than the paper's
  steps in seconds);
* projection in the same metric onto the feasible set (:func:`~jaxcalli.timing.projection.project`);
* Armijo's test along the projection arc, ``F(x) <= F(T) + c grad F . (x - T)``, halving ``s``
  until it holds; the first trial step is the Barzilai-Borwein step of the last two iterates.

The objective ``F`` is ``f(T)`` for fixed total time and ``f(T) + k_T sum(T)`` for free total time.
It stops on a mean relative decrease below ``rtol`` over ``window`` iterations, on a projected
scaled gradient below ``gtol``, on a failed line search, or at ``max_iter``.

The loop is split into :func:`init`, :func:`advance` (iterate until a stop or a given iteration
count: the driver calls it in chunks to report progress, with the same compiled program) and
:func:`finish`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array, lax

from ..options import TimingOptions
from ..status import Status
from .cost import SegmentCost
from .gradients import gradient
from .projection import project
from .result import ResegmentResult
from .start import start_durations

__all__ = ["DescentState", "advance", "finish", "init", "solves_per_gradient"]


class DescentState(NamedTuple):
    """State of the descent (a pytree; with a batch axis under ``vmap``).

    Attributes:
        T: ``(S,)`` current durations, s.
        F: ``()`` objective at ``T``; ``g``: ``(S,)`` its gradient.
        step: ``()`` last accepted step size.
        dlog, dgl: ``(S,)`` last change of ``log T`` and of ``T grad F / |F_0|`` (Barzilai-Borwein).
        it: ``()`` iterations done; ``status``: ``()`` :class:`~jaxcalli.status.Status` code (0 running).
        evals: ``()`` QP solves so far.
        history_value, history_measure, history_step, history_best: ``(max_iter + 1,)`` per iteration.
        F_best, T_best, g_best: the best iterate so far.
        T_start, F_start: the feasible start; ``scale``: ``1 / |F_0|``; ``total``: the fixed total time.
    """

    T: Array
    F: Array
    g: Array
    step: Array
    dlog: Array
    dgl: Array
    it: Array
    status: Array
    evals: Array
    history_value: Array
    history_measure: Array
    history_step: Array
    history_best: Array
    F_best: Array
    T_best: Array
    g_best: Array
    T_start: Array
    F_start: Array
    scale: Array
    total: Array


class _LineSearch(NamedTuple):
    s: Array  # trial step
    x: Array  # trial point
    F_x: Array  # objective there (inf if not finite)
    ok: Array  # Armijo's test holds
    k: Array  # trials so far


def solves_per_gradient(o: TimingOptions, segments: int) -> int:
    """QP solves of one value-and-gradient evaluation of the objective (see :attr:`ResegmentResult.evaluations`)."""
    return {"ad": 1, "envelope": 2, "forward": segments + 2, "central": 2 * segments + 1}[o.gradient]


class _Problem(NamedTuple):
    """The objective ``F`` and its helpers for one backend, mask and options (closures)."""

    objective: object
    value_and_grad: object
    maskf: Array
    k_T: object


def _problem(be: SegmentCost, mask: Array, o: TimingOptions) -> _Problem:
    maskf = jnp.asarray(mask, bool).astype(jnp.float64)
    k_T = o.k_T if o.mode == "free" else 0.0

    def objective(T):
        return be.cost(T) + k_T * jnp.sum(T * maskf)

    def value_and_grad(T):
        if o.gradient == "ad":
            F, g = jax.value_and_grad(objective)(T)
            return F, g * maskf
        g = gradient(be, T, mask, o.gradient, "free", o.h)
        return objective(T), (g + k_T) * maskf

    return _Problem(objective, value_and_grad, maskf, k_T)


def _proj(y, T, mask, o, total):
    return project(y, T * T, mask, o.mode, o.min_segment_time, total)


def _stationarity(T, g, mask, o, scale, total):
    """``max_i |P(T - T^2 g / |F_0|) - T|_i / T_i``: zero exactly at a KKT point."""
    x = _proj(T - T * T * g * scale, T, mask, o, total)
    return jnp.max(jnp.abs(x - T) / jnp.where(mask, T, 1.0) * jnp.asarray(mask, T.dtype))


def init(be: SegmentCost, T0: Array, mask: Array, o: TimingOptions) -> DescentState:
    """Start from the feasible point nearest to ``o.start``'s durations for the given ``T0``
    (:func:`~jaxcalli.timing.start.start_durations`; ``mask``: real segments); ``F_start`` is the
    value at the given durations, ``T_start`` (evaluated apart where the start is not there)."""
    p = _problem(be, mask, o)
    mask = jnp.asarray(mask, bool)
    tiny = jnp.finfo(T0.dtype).tiny
    total = jnp.sum(T0 * p.maskf)
    T_start = _proj(jnp.where(mask, T0, 0.0), jnp.where(mask, T0, 1.0), mask, o, total)
    if o.start == "given":
        T_begin = T_start
        F0, g0 = p.value_and_grad(T_begin)
        F_given, given_solves = F0, 0
    else:
        T1 = start_durations(be.problem.waypoints, T0, mask, o)
        T_begin = _proj(jnp.where(mask, T1, 0.0), jnp.where(mask, T1, 1.0), mask, o, total)
        F0, g0 = p.value_and_grad(T_begin)
        moved = jnp.any(T1 != T0)
        F_given, given_solves = jnp.where(moved, p.objective(T_start), F0), jnp.where(moved, 1, 0)
    scale = 1.0 / jnp.maximum(jnp.abs(F0), tiny)
    nan = jnp.full((o.max_iter + 1,), jnp.nan, T0.dtype)
    r0 = _stationarity(T_begin, g0, mask, o, scale, total)
    step0 = o.first_step / jnp.maximum(jnp.max(jnp.abs(T_begin * g0 * scale)), tiny) / o.grow
    return DescentState(
        T=T_begin,
        F=F0,
        g=g0,
        step=step0,
        dlog=jnp.zeros_like(T0),
        dgl=jnp.zeros_like(T0),
        it=jnp.asarray(0),
        status=jnp.where(r0 <= o.gtol, int(Status.GRADIENT_SMALL), int(Status.RUNNING)),
        evals=jnp.asarray(solves_per_gradient(o, T0.shape[0])) + given_solves,
        history_value=nan.at[0].set(F0),
        history_measure=nan.at[0].set(r0),
        history_step=nan,
        history_best=nan.at[0].set(F0),
        F_best=F0,
        T_best=T_begin,
        g_best=g0,
        T_start=T_start,
        F_start=F_given,
        scale=scale,
        total=total,
    )


def _line_search(p: _Problem, state: DescentState, mask, o: TimingOptions) -> _LineSearch:
    T, F, g = state.T, state.F, state.g
    direction = T * T * g * state.scale
    # Non-monotone reference (Grippo-Lampariello-Lucidi): the largest of the last `nonmonotone` values.
    idx = jnp.arange(o.max_iter + 1)
    recent = (idx <= state.it) & (idx > state.it - o.nonmonotone)
    F_ref = jnp.max(jnp.where(recent, state.history_value, -jnp.inf))

    def trial(s):
        x = _proj(T - s * direction, T, mask, o, state.total)
        F_x = p.objective(x)
        F_x = jnp.where(jnp.isfinite(F_x), F_x, jnp.inf)
        return x, F_x, F_x <= F_ref + o.armijo * jnp.sum(g * (x - T))

    s = state.step * o.grow
    if o.trial == "bb":
        curv = jnp.sum(state.dlog * state.dgl)
        bb = jnp.sum(state.dlog * state.dlog) / jnp.where(curv > 0, curv, 1.0)
        s = jnp.where((curv > 0) & (state.it > 0), jnp.clip(bb, 1e-3 * s, 1e3 * s), s)

    def cond(ls: _LineSearch):
        return (ls.k == 0) | ((~ls.ok) & (ls.k <= o.max_backtracks))

    def body(ls: _LineSearch):
        s = jnp.where(ls.k == 0, ls.s, ls.s * o.shrink)
        x, F_x, ok = trial(s)
        return _LineSearch(s, x, F_x, ok, ls.k + 1)

    return lax.while_loop(cond, body, _LineSearch(s, T, F, jnp.asarray(False), jnp.asarray(0)))


def _iterate(p: _Problem, state: DescentState, mask, o: TimingOptions) -> DescentState:
    tiny = jnp.finfo(state.T.dtype).tiny
    ls = _line_search(p, state, mask, o)
    T_new = jnp.where(ls.ok, ls.x, state.T)
    F_new, g_new = p.value_and_grad(T_new)
    it = state.it + 1
    r = _stationarity(T_new, g_new, mask, o, state.scale, state.total)
    better = F_new < state.F_best
    F_best = jnp.where(better, F_new, state.F_best)
    hb = state.history_best.at[it].set(F_best)
    past = hb[jnp.maximum(it - o.window, 0)]
    rel = (past - F_best) / jnp.maximum(jnp.abs(F_best), tiny) / o.window
    rel = jnp.where(it >= o.window, rel, jnp.inf)
    status = jnp.where(
        ~ls.ok,
        int(Status.LINE_SEARCH_FAILED),
        jnp.where(
            r <= o.gtol,
            int(Status.GRADIENT_SMALL),
            jnp.where(rel < o.rtol, int(Status.STALLED), jnp.where(it >= o.max_iter, int(Status.MAX_ITER), int(Status.RUNNING))),
        ),
    )
    mean_T = 0.5 * (T_new + state.T)
    return state._replace(
        T=T_new,
        F=F_new,
        g=g_new,
        step=jnp.where(ls.ok, ls.s, state.step),
        dlog=(T_new - state.T) / jnp.where(mask, mean_T, 1.0) * p.maskf,
        dgl=(T_new * g_new - state.T * state.g) * state.scale,
        it=it,
        status=status,
        evals=state.evals + ls.k + solves_per_gradient(o, state.T.shape[0]),
        history_best=hb,
        F_best=F_best,
        T_best=jnp.where(better, T_new, state.T_best),
        g_best=jnp.where(better, g_new, state.g_best),
        history_value=state.history_value.at[it].set(F_new),
        history_measure=state.history_measure.at[it].set(r),
        history_step=state.history_step.at[it].set(jnp.where(ls.ok, ls.s, jnp.nan)),
    )


def advance(be: SegmentCost, state: DescentState, mask: Array, o: TimingOptions, stop: Array) -> DescentState:
    """Iterate until a stopping test fires, ``max_iter``, or ``stop`` iterations in all (traced)."""
    p = _problem(be, mask, o)
    mask = jnp.asarray(mask, bool)

    def cond(s: DescentState):
        return (s.status == int(Status.RUNNING)) & (s.it < o.max_iter) & (s.it < stop)

    return lax.while_loop(cond, lambda s: _iterate(p, s, mask, o), state)


def finish(state: DescentState, mask: Array, o: TimingOptions) -> ResegmentResult:
    """The result: the best iterate, ``f`` there and its full gradient ``df/dT`` (no projection, no time cost)."""
    maskf = jnp.asarray(mask, bool).astype(state.T.dtype)
    k_T = o.k_T if o.mode == "free" else 0.0
    status = jnp.where(state.status == int(Status.RUNNING), int(Status.MAX_ITER), state.status)
    T = state.T_best
    return ResegmentResult(
        durations=T,
        initial_durations=state.T_start,
        value=state.F_best - k_T * jnp.sum(T * maskf),
        initial_value=state.F_start - k_T * jnp.sum(state.T_start * maskf),
        objective=state.F_best,
        grad=(state.g_best - k_T) * maskf,
        iterations=state.it,
        status=status,
        evaluations=state.evals,
        history_value=state.history_value,
        history_grad_norm=state.history_measure,
        history_step=state.history_step,
    )
