"""Projected L-BFGS with a Newton end game on the exact Hessian (``method="newton"``).

Two phases. A single problem (or a batch of one) runs them in one ``lax.while_loop``, each
iteration taking its direction from the phase it is in and its step from one projected arc search
(:func:`~jaxcalli.timing.lbfgs.iterate`: the compiled program holds that search, and its QP solve,
once); the Newton direction is computed in a ``lax.cond`` branch taken only in the end game. A
``vmap``-ed batch of several runs them in step, each a loop of its own (see :func:`advance`), so that
its entries take their Newton steps together; under ``vmap`` the Hessian is computed only in
iterations where some entry is in the end game, never as the unused branch of a select:

* **finding the active set**: projected L-BFGS iterations (:func:`~jaxcalli.timing.lbfgs.iterate`)
  until the set of free durations (those not held at the floor ``T_min``) has stayed the same for
  ``newton_after`` iterations in a row (from the start of ``options.start``: by default with the
  path's pauses already at the floor, :mod:`~jaxcalli.timing.start`);
* **Newton end game**: the Newton step of the quadratic model on the free durations with the
  exact Hessian ``H = d^2 f / dT^2``,

      [[H_ff, a_f], [a_f^T, 0]] [d_f; lambda] = [-g_f; 0]     (fixed total time, a = T_0)

  (free total time: ``H_ff d_f = -g_f``), the held durations not moving. Without bounds it comes
  from the Hessian's band in the waypoint times (:func:`~jaxcalli.timing.newton_band.band_direction`:
  a few banded solves, no dense matrix, any size; on a line of four characters, 1,240 durations, a
  tenth of the dense route's time: ``benchmarks/results/newton.md``, step table). With bounds ``H`` is forward-over-reverse AD's
  (:func:`~jaxcalli.timing.hessian.hessian`) and the step a Cholesky factorisation of ``H_ff``,
  up to :data:`~jaxcalli.options.NEWTON_MAX_SEGMENTS` durations (padded); above it that phase
  is left out of the program (projected L-BFGS alone, to the same ``tol`` and ``max_iter``).
  The step is searched along the projection arc with Armijo's test, exactly as L-BFGS's steps
  (so every accepted step decreases the objective, and durations may still reach or leave the
  floor). Where the model is not positive definite (f is not convex there) the step is that of
  ``H + delta I``, ``delta`` grown tenfold until the step is a descent direction
  (:func:`levenberg_direction`; on 光, fixed time: 225 iterations in all instead of 248 with the
  L-BFGS direction there, issue 21); only if no shift gives one is the L-BFGS direction taken. A
  Newton step whose line search fails sends the iteration back to the first phase.

The gradient is that of ``options.gradient`` (the envelope formula by default). ``evaluations`` counts a Hessian as one evaluation. Why the two phases: projected
Newton from the start changes the active set a few durations at a time and ends in a worse local
minimum on 光 (issue 21); the end game after the active set has settled converges quadratically.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import jax.scipy.linalg
from jax import Array, lax

from ..options import NEWTON_MAX_SEGMENTS, TimingOptions
from ..status import Status
from . import lbfgs
from .cost import SegmentCost
from .hessian import hessian, objective_of
from .lbfgs import LbfgsState
from .newton_band import SHIFTS as _SHIFTS
from .newton_band import band_direction
from .result import ResegmentResult

__all__ = ["NewtonState", "advance", "finish", "init", "levenberg_direction", "newton_direction"]


class NewtonState(NamedTuple):
    """State of the Newton re-timing (a pytree; with a batch axis under ``vmap``).

    Attributes:
        inner: the :class:`~jaxcalli.timing.lbfgs.LbfgsState` (iterate, gradient, curvature pairs,
            histories).
        free_prev: ``(S,)`` bool, the free set of the last iteration.
        stable: ``()`` iterations in a row with the same free set.
        hessians: ``()`` Hessians computed.
    """

    inner: LbfgsState
    free_prev: Array
    stable: Array
    hessians: Array

    @property
    def it(self) -> Array:
        return self.inner.it

    @property
    def F(self) -> Array:
        return self.inner.F

    @property
    def status(self) -> Array:
        return self.inner.status

    @property
    def history_measure(self) -> Array:
        return self.inner.history_measure

    @property
    def history_step(self) -> Array:
        return self.inner.history_step


def levenberg_direction(H: Array, g: Array, free: Array, a: Array, mode: str, r: Array) -> Array:
    """``(S,)`` :func:`newton_direction` of ``H``, or where that is no descent direction for the
    reduced gradient ``r`` (``H_ff`` not positive definite: f is not convex there), of
    ``H + delta I`` with ``delta`` from ``1e-8 max |diag H_ff|`` up tenfold (at most
    :data:`~jaxcalli.timing.newton_band.SHIFTS` factorisations); NaN if none is."""
    diag = jnp.max(jnp.where(free, jnp.abs(jnp.diagonal(H)), 0.0))
    eye = jnp.eye(H.shape[0], dtype=H.dtype)

    def descent(d):
        return jnp.all(jnp.isfinite(d)) & (jnp.sum(d * r) < 0) & (d @ H @ d > 0)

    def cond(c):
        k, _, d = c
        return (k < _SHIFTS) & ~(descent(d) | ((k > 1) & jnp.all(jnp.isfinite(d)) & (jnp.sum(d * r) < 0)))

    def body(c):
        k, delta, _ = c
        return k + 1, delta * 10.0, newton_direction(H + delta * eye, g, free, a, mode)

    d0 = newton_direction(H, g, free, a, mode)
    return lax.while_loop(cond, body, (jnp.asarray(1), 1e-8 * diag, d0))[2]


def newton_direction(H: Array, g: Array, free: Array, a: Array, mode: str) -> Array:
    """``(S,)`` the minimiser ``d`` of ``g . d + d . H d / 2`` with ``d = 0`` off ``free`` and, for
    ``mode="fixed"``, ``a . d = 0``: with the Cholesky factor of ``H_ff``, ``y_g = H_ff^-1 g_f``,
    ``y_a = H_ff^-1 a_f`` and ``d = -(y_g - lambda y_a)``, ``lambda = a . y_g / a . y_a`` (the
    bordered system's solution). NaN where ``H_ff`` is not positive definite."""
    both = free[:, None] & free[None, :]
    Hf = jnp.where(both, H, 0.0) + jnp.diag(jnp.where(free, 0.0, 1.0))
    af = jnp.where(free, a, 0.0)
    factor = jax.scipy.linalg.cho_factor(Hf, lower=True)
    y = jax.scipy.linalg.cho_solve(factor, jnp.stack([jnp.where(free, g, 0.0), af], axis=1))
    lam = jnp.sum(af * y[:, 0]) / jnp.sum(af * y[:, 1]) if mode == "fixed" else 0.0
    return jnp.where(free, -(y[:, 0] - lam * y[:, 1]), 0.0)


def init(be: SegmentCost, T0: Array, mask: Array, o: TimingOptions) -> NewtonState:
    """L-BFGS's start (:func:`~jaxcalli.timing.lbfgs.init`), no free set seen yet."""
    st = lbfgs.init(be, T0, mask, o)
    return NewtonState(st, jnp.zeros_like(st.mask), jnp.asarray(0), jnp.asarray(0))


def _free(st: LbfgsState, o: TimingOptions) -> Array:
    return lbfgs.reduced(st.u, st.g, st, o)[0]


def _end_game_direction(be: SegmentCost, st: LbfgsState, free: Array, r: Array, o: TimingOptions) -> Array:
    """``(S,)`` the Newton step in ``u`` on the free durations (exact Hessian, shifted where ``f`` is
    not convex there; see the module doc); NaN where no shift gives a positive definite model."""
    T = st.scale * st.u
    if be.bounds is None:  # the band in the waypoint times: any size (newton_band)
        return band_direction(be, T, st.g / st.scale, free, o.mode, objective_of(be)) / st.scale
    H = st.scale[:, None] * hessian(be, T, st.mask.astype(st.u.dtype)) * st.scale[None, :]  # in u = T / T_0
    return levenberg_direction(H, st.g, free, st.scale, o.mode, r)


def _running(ns: NewtonState, o: TimingOptions, stop: Array) -> Array:
    return (ns.inner.status == int(Status.RUNNING)) & (ns.inner.it < o.max_iter) & (ns.inner.it < stop)


def _ready(ns: NewtonState, o: TimingOptions, stop: Array) -> Array:
    """Whether this iteration takes the Newton step: still running (under ``vmap`` an entry that
    has stopped must not run the Newton loop for the others), the free set settled and the
    residual small."""
    return _running(ns, o, stop) & (ns.stable >= o.newton_after) & (ns.inner.residual <= o.newton_start)


def _iterate(be: SegmentCost, ns: NewtonState, o: TimingOptions, stop: Array, phase: str) -> NewtonState:
    """One iteration through one projected arc search (:func:`~jaxcalli.timing.lbfgs.iterate`), its
    direction by ``phase``: ``"quasi"`` L-BFGS's, ``"newton"`` the Newton step, ``"either"`` the
    Newton step where :func:`_ready` and L-BFGS's elsewhere."""
    st = ns.inner
    ready = _ready(ns, o, stop) if phase == "either" else jnp.asarray(phase == "newton")

    def direction(st: LbfgsState, free, r, o: TimingOptions):
        d_q, used_pairs = lbfgs.quasi_newton_direction(st, free, r, o)
        if phase == "quasi":
            return d_q, used_pairs
        if phase == "newton":
            d_n = _end_game_direction(be, st, free, r, o)
        else:  # "either" runs unbatched only (lanes == 1: driver.over_batch), so a cond computes the
            # step in the iterations that take it (under vmap it would be a select, computing it always)
            d_n = lax.cond(ready, lambda: _end_game_direction(be, st, free, r, o), lambda: jnp.zeros_like(d_q))
        ok = jnp.all(jnp.isfinite(d_n)) & (jnp.sum(d_n * r) < 0)  # else the L-BFGS direction
        return jnp.where(ready & ok, d_n, d_q), ready | used_pairs

    new = lbfgs.iterate(be, st, o, direction)
    free = _free(new, o)
    same = jnp.all(free == ns.free_prev)
    accepted = jnp.any(new.u != st.u)  # a Newton step whose search fails sends the loop back to L-BFGS
    stable = jnp.where(jnp.where(ready, accepted, jnp.isfinite(st.F)) & same, ns.stable + 1, 0)
    return NewtonState(new, free, stable, ns.hessians + jnp.where(ready, 1, 0))


def advance(be: SegmentCost, ns: NewtonState, mask: Array, o: TimingOptions, stop: Array, lanes: int = 1) -> NewtonState:
    """Iterate until a stopping test fires, ``max_iter``, or ``stop`` iterations in all (traced).

    ``lanes``: the entries of the ``vmap``-ed batch this runs in (static). With one, each iteration
    takes the direction of its phase (one loop, one arc search). With more, the phases run in step:
    an L-BFGS loop until no running entry is still settling, then a Newton loop until none is ready,
    so that the entries take their Newton steps together (each Newton iteration computes the step
    for every entry of the batch; with each entry in its own phase 一马当先 took 3.9 s instead of
    0.48 s), at the price of a second arc search in the program.
    """
    running = lambda s: _running(s, o, stop)
    step = lambda phase: lambda s: _iterate(be, s, o, stop, phase)
    if be.bounds is not None and ns.inner.u.shape[-1] > NEWTON_MAX_SEGMENTS:  # no dense AD Hessian of this size
        return lax.while_loop(running, step("quasi"), ns)
    if lanes == 1:
        return lax.while_loop(running, step("either"), ns)
    ready = lambda s: _ready(s, o, stop)

    def both(s: NewtonState):
        s = lax.while_loop(lambda s: running(s) & ~ready(s), step("quasi"), s)
        return lax.while_loop(ready, step("newton"), s)

    return lax.while_loop(running, both, ns)


def finish(ns: NewtonState, mask: Array, o: TimingOptions) -> ResegmentResult:
    """L-BFGS's result at the last iterate, a Hessian counted as one evaluation."""
    result = lbfgs.finish(ns.inner, mask, o)
    return result._replace(evaluations=result.evaluations + ns.hessians)
