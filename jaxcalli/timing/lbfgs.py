"""Projected L-BFGS on the segment durations (``method="lbfgs"``, and the first phase of the default ``"newton"``).

The variables are the durations scaled by their starting values (``options.start``'s,
:mod:`~jaxcalli.timing.start`), ``u = T / T_0`` (a 0.1 s lift
and a 3 s stroke then move alike), constrained to ``T_i >= T_min`` and, with fixed total time, to
``sum T = total``: in ``u``, a box below and a plane ``a . u = total`` with ``a = T_0``. Each
iteration:

* the *active set*: durations at the floor whose reduced gradient pushes them further down;
  they are held, the others are free;
* the *direction*: two-loop L-BFGS recursion (memory ``memory``) on the reduced gradient, with
  every stored curvature pair projected onto the current tangent space (free entries, and the
  plane for fixed total time), so that pairs from before an active-set change stay usable;
* the *step*: along the projection arc ``x(s) = P(u + s d)``, the unit step tried first, halved
  until Armijo's test ``F(x) <= F(u) + c grad F . (x - u)`` holds. The projection onto the capped
  plane is exact, by a semismooth Newton iteration on its multiplier (no sort);
* the *stop*: the KKT residual of the durations (:func:`kkt_residual`) below ``tol``; a line
  search that fails even from the plain reduced gradient (no decrease left to find); ``max_iter``.

``F`` is ``f(T)`` (plus ``k_T sum T`` in free mode), its value computed as a sum of squares at the
QP's solution and its gradient by ``gradient``: ``"ad"`` (through the solve) or ``"envelope"``
(the Lagrangian's derivative at the fixed solution: one solve per evaluation, no adjoint solve).
As :mod:`~jaxcalli.timing.descent`, the loop is :func:`init`, :func:`advance` (in chunks for
progress, one compiled program) and :func:`finish`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array, lax

from ..options import TimingOptions
from ..status import Status
from .cost import SegmentCost
from .projection import FLOOR_RTOL, project_plane
from .result import ResegmentResult
from .start import start_durations

__all__ = [
    "Direction",
    "LbfgsState",
    "advance",
    "finish",
    "init",
    "iterate",
    "kkt_residual",
    "objective",
    "quasi_newton_direction",
    "reduced",
]


_ROUNDING_ULPS = 2.0
_NOISY_STEP = 1e-8
"""A trial step shorter than ``_NOISY_STEP`` (27 halvings of the unit step) must lower ``F`` by
more than ``_ROUNDING_ULPS`` units in its last place, on top of Armijo's decrease: at the rounding
floor of ``F`` such a "decrease" is noise, and accepting it let a search halve its step 33 times an
iteration for hundreds of iterations without moving (KanjiVG's 娘 in the whole-set run: 500
iterations and 13,089 QP solves at KKT 1.6e-6; now 123 and 259, stopped by the failed search at
the same point; issue 21). Longer steps are judged by Armijo's test alone: near an optimum their
decreases may be as small, and still real (the gradient improves): with the rule from 1e-6 洶
stopped at KKT 1.5e-6 where it converges (7.6e-7)."""


class LbfgsState(NamedTuple):
    """State of the projected L-BFGS (a pytree; with a batch axis under ``vmap``).

    Attributes:
        u: ``(S,)`` scaled durations (``T = scale * u``); ``F``: ``()`` objective; ``g``: ``(S,)`` its
            gradient in ``u``.
        pairs_s, pairs_y: ``(memory, S)`` the last curvature pairs, newest last; ``count``: how many are valid.
        it, status, evals: iterations, :class:`~jaxcalli.status.Status` code, QP solves.
        residual: ``()`` KKT residual at ``u``.
        history_value, history_measure, history_step: ``(max_iter + 1,)`` per iteration.
        scale, lower: ``(S,)`` the start's durations (``u = 1`` there) and the floor in ``u``; ``total``: the total
            time; ``mask``: real segments.
        F_start, T_start: the given durations projected onto the feasible set, and ``F`` there
            (``F_start`` NaN until evaluated); ``u_given``: ``T_start / scale``, equal to ``u`` where
            the optimiser starts there (:mod:`~jaxcalli.timing.start`).
    """

    u: Array
    F: Array
    g: Array
    pairs_s: Array
    pairs_y: Array
    count: Array
    it: Array
    status: Array
    evals: Array
    residual: Array
    history_value: Array
    history_measure: Array
    history_step: Array
    scale: Array
    lower: Array
    total: Array
    mask: Array
    F_start: Array
    T_start: Array
    u_given: Array


def kkt_residual(durations: Array, grad: Array, mask: Array, mode: str, t_min, k_T=0.0) -> Array:
    """``()`` the relative KKT residual of re-segmented durations (0 exactly at a constrained optimum).

    With ``g = df/dT`` (``grad``, without the time cost) and the free durations those above the
    floor ``t_min``: fixed total time, ``mu = median(g_free)`` and the residual is
    ``max(max_free |g - mu|, max_floor max(0, mu - g)) / max |g|``; free total time, the same with
    ``g + k_T`` against 0 (``mu = -k_T``). The floor term counts durations at the floor that the
    gradient would raise.
    """
    mask = jnp.asarray(mask, bool)
    floor = mask & (durations <= t_min * (1.0 + FLOOR_RTOL))
    free = mask & ~floor
    if mode == "fixed":
        mu = jnp.nanmedian(jnp.where(free, grad, jnp.nan))
        mu = jnp.where(jnp.any(free), mu, 0.0)
    else:
        mu = -jnp.asarray(k_T, grad.dtype)
    off = jnp.max(jnp.where(free, jnp.abs(grad - mu), 0.0))
    up = jnp.max(jnp.where(floor, jnp.maximum(0.0, mu - grad), 0.0))
    scale = jnp.maximum(jnp.max(jnp.where(mask, jnp.abs(grad), 0.0)), jnp.finfo(grad.dtype).tiny)
    return jnp.maximum(off, up) / scale


def _project(y, st: LbfgsState, o: TimingOptions):
    if o.mode == "free":
        return jnp.where(st.mask, jnp.maximum(st.lower, y), 0.0)
    return project_plane(y, st.scale, st.lower, st.mask, st.total)


def objective(be: SegmentCost, o: TimingOptions):
    """``value_and_grad(T)`` of ``F(T) = f(T) (+ k_T sum T)`` in the durations."""
    k_T = o.k_T if o.mode == "free" else 0.0

    def f_ad(T):
        return be.objective(T, be.solve(T))

    def value_and_grad(T, maskf):
        if o.gradient == "envelope":  # with the tracking term too: w P is in the QP's objective
            sol = lax.stop_gradient(be.solve(T))
            f, g = jax.value_and_grad(lambda T_: be.lagrangian(T_, sol))(T)
        else:
            f, g = jax.value_and_grad(f_ad)(T)
        return f + k_T * jnp.sum(T * maskf), (g + k_T) * maskf

    return value_and_grad


def reduced(st_u, g, st: LbfgsState, o: TimingOptions):
    """Free set ``(S,)`` and the reduced gradient (zero on the active set, on the plane's tangent)."""
    floor = st.mask & (st_u <= st.lower * (1.0 + FLOOR_RTOL))
    a = st.scale
    if o.mode == "free":
        free = st.mask & ~(floor & (g > 0))
        return free, jnp.where(free, g, 0.0)
    off = st.mask & ~floor
    mu0 = jnp.sum(jnp.where(off, a * g, 0.0)) / jnp.maximum(jnp.sum(jnp.where(off, a * a, 0.0)), 1e-300)
    free = st.mask & ~(floor & (g - mu0 * a > 0))
    mu = jnp.sum(jnp.where(free, a * g, 0.0)) / jnp.maximum(jnp.sum(jnp.where(free, a * a, 0.0)), 1e-300)
    return free, jnp.where(free, g - mu * a, 0.0)


def _tangent(v, free, a, mode):
    """``v`` (``(n,)`` or rows ``(k, n)``) projected onto the free entries (and, fixed total time,
    the plane ``a . v = 0``)."""
    free = free if v.ndim == 1 else free[None, :]
    v = jnp.where(free, v, 0.0)
    if mode == "free":
        return v
    af = jnp.where(free, a if v.ndim == 1 else a[None, :], 0.0)
    return v - af * (jnp.sum(af * v, axis=-1, keepdims=True) / jnp.maximum(jnp.sum(af * af, axis=-1, keepdims=True), 1e-300))


def quasi_newton_direction(st: LbfgsState, free, r, o: TimingOptions):
    """``(d, used_pairs)``: ``d = -H r`` with the L-BFGS inverse Hessian of the pairs projected onto
    the tangent space, in the compact form of Byrd, Nocedal and Schnabel (1994):

        H = gamma I + [S  gamma Y] [[R^-T (D + gamma Y^T Y) R^-1, -R^-T], [-R^-1, 0]] [S  gamma Y]^T,

    ``R`` the upper triangle of ``S^T Y``, ``D`` its diagonal: a few matrix products whatever the
    memory, where the two-loop recursion is ``4 m`` dependent vector operations. Pairs that fail the
    curvature test on the tangent space are zeroed out (their unit diagonal keeps ``R`` invertible).
    """
    m = st.pairs_s.shape[0]
    S = _tangent(st.pairs_s, free, st.scale, o.mode)  # (m, n), oldest first
    Y = _tangent(st.pairs_y, free, st.scale, o.mode)
    W = jnp.concatenate([S, Y])  # (2m, n)
    gram = W @ W.T
    SS, SY, YY = jnp.diag(gram[:m, :m]), gram[:m, m:], gram[m:, m:]
    sy = jnp.diag(SY)
    valid = (jnp.arange(m) >= m - st.count) & (sy > 1e-10 * jnp.sqrt(SS * jnp.diag(YY))) & (SS > 0)
    both = valid[:, None] & valid[None, :]
    SY, YY = jnp.where(both, SY, 0.0), jnp.where(both, YY, 0.0)
    R = jnp.triu(SY) + jnp.diag(jnp.where(valid, 0.0, 1.0))
    newest = jnp.max(jnp.where(valid, jnp.arange(m), -1))
    gamma_pair = sy[newest] / jnp.where(newest >= 0, YY[newest, newest], 1.0)
    first = o.first_step / jnp.maximum(jnp.max(jnp.abs(r)), 1e-300)
    gamma = jnp.where(newest >= 0, gamma_pair, first)
    c = W @ r
    c1, c2 = jnp.where(valid, c[:m], 0.0), jnp.where(valid, gamma * c[m:], 0.0)
    solve_R = lambda b, trans: lax.linalg.triangular_solve(R, b[:, None], left_side=True, lower=False, transpose_a=trans)[:, 0]
    w = solve_R(c1, False)  # R^-1 c1
    top = solve_R(jnp.where(valid, sy, 0.0) * w + gamma * (YY @ w) - c2, True)
    Hr = gamma * r + top @ S - gamma * (w @ Y)
    d = -_tangent(Hr, free, st.scale, o.mode)
    ok = jnp.all(jnp.isfinite(d)) & (jnp.sum(d * r) < 0)
    return jnp.where(ok, d, -first * r), ok & (newest >= 0)


def init(be: SegmentCost, T0: Array, mask: Array, o: TimingOptions) -> LbfgsState:
    """Start from the feasible point nearest to ``o.start``'s durations for the given ``T0``
    (:func:`~jaxcalli.timing.start.start_durations`; ``mask``: real segments).

    Nothing is evaluated here (``F`` is ``inf``): the first pass of :func:`advance` evaluates the
    start through the line search's own code, so the compiled program holds the QP solve once.
    Where the start is not the given durations, a pass before it evaluates those (``F_start``,
    the result's ``initial_value``), through the same code.
    """
    mask = jnp.asarray(mask, bool)
    maskf = mask.astype(T0.dtype)
    T1 = start_durations(be.problem.waypoints, T0, mask, o)
    scale = jnp.where(mask, T1, 1.0)
    total = jnp.sum(T0 * maskf)
    lower = jnp.where(mask, o.min_segment_time / scale, 0.0)
    S = T0.shape[0]
    nan = jnp.full((o.max_iter + 1,), jnp.nan, T0.dtype)
    zeros = jnp.zeros((o.memory, S), T0.dtype)
    st = LbfgsState(
        u=jnp.where(mask, 1.0, 0.0),
        F=jnp.asarray(jnp.inf, T0.dtype),
        g=jnp.zeros_like(T0),
        pairs_s=zeros,
        pairs_y=zeros,
        count=jnp.asarray(0),
        it=jnp.asarray(0),
        status=jnp.asarray(int(Status.RUNNING)),
        evals=jnp.asarray(0),
        residual=jnp.asarray(jnp.inf, T0.dtype),
        history_value=nan,
        history_measure=nan,
        history_step=nan,
        scale=scale,
        lower=lower,
        total=total,
        mask=mask,
        F_start=jnp.asarray(jnp.nan, T0.dtype),
        T_start=T0,
        u_given=jnp.zeros_like(T0),
    )
    u = _project(st.u, st, o)
    moved = jnp.any(T1 != T0)
    u_given = jnp.where(moved, _project(jnp.where(mask, T0 / scale, 0.0), st, o), u)
    return st._replace(u=u, T_start=scale * u_given, u_given=u_given)


class _Search(NamedTuple):
    s: Array
    x: Array
    F: Array
    g: Array
    ok: Array
    k: Array


Direction = Callable[[LbfgsState, Array, Array, TimingOptions], tuple[Array, Array]]
"""``direction(state, free, r, options) -> (d, retry)``: a descent direction ``(S,)`` for the reduced
gradient ``r`` on the free entries, and whether a failed line search along it may be retried from
the plain gradient (curvature information was used); :func:`quasi_newton_direction` is L-BFGS's."""


def iterate(be: SegmentCost, st: LbfgsState, o: TimingOptions, direction: Direction | None = None) -> LbfgsState:
    """One iteration: the active set, a direction (L-BFGS's, or ``direction``), the projected arc search."""
    maskf = st.mask.astype(st.u.dtype)
    value_and_grad = objective(be, o)
    first = ~jnp.isfinite(st.F)  # the start is not evaluated yet: this pass does it (iteration 0)
    # ... after a pass that evaluates the given durations, where the start is not those (init)
    given = first & jnp.isnan(st.F_start) & jnp.any(st.u_given != st.u)
    free, r = reduced(st.u, st.g, st, o)
    d, used_pairs = (direction or quasi_newton_direction)(st, free, r, o)
    d = jnp.where(first, jnp.where(given, st.u_given - st.u, 0.0), d)

    def trial(s):
        x = _project(st.u + s * d, st, o)
        F, gT = value_and_grad(st.scale * x, maskf)
        finite = jnp.isfinite(F) & jnp.all(jnp.isfinite(gT))
        F = jnp.where(finite, F, jnp.inf)
        noise = _ROUNDING_ULPS * jnp.finfo(st.F.dtype).eps * jnp.abs(st.F)
        decrease = (F <= st.F + o.armijo * jnp.sum(st.g * (x - st.u))) & ((s >= _NOISY_STEP) | (F < st.F - noise))
        return x, F, gT * st.scale, finite & (first | decrease)

    def cond(ls: _Search):
        return (ls.k == 0) | ((~ls.ok) & (ls.k <= o.max_backtracks) & ~first)

    def body(ls: _Search):
        s = jnp.where(ls.k == 0, ls.s, ls.s * o.shrink)
        x, F, g, ok = trial(s)
        return _Search(s, x, F, g, ok, ls.k + 1)

    ls = lax.while_loop(cond, body, _Search(jnp.asarray(1.0, st.u.dtype), st.u, st.F, st.g, jnp.asarray(False), jnp.asarray(0)))
    take = ls.ok & ~given  # the given durations' pass only records their value
    u = jnp.where(take, ls.x, st.u)
    F = jnp.where(take, ls.F, st.F)
    g = jnp.where(take, ls.g, st.g)
    s_new, y_new = u - st.u, g - st.g
    keep = ls.ok & ~first & (jnp.sum(s_new * y_new) > 0)
    pairs_s = jnp.where(keep, jnp.roll(st.pairs_s, -1, axis=0).at[-1].set(s_new), st.pairs_s)
    pairs_y = jnp.where(keep, jnp.roll(st.pairs_y, -1, axis=0).at[-1].set(y_new), st.pairs_y)
    count = jnp.where(keep, jnp.minimum(st.count + 1, st.pairs_s.shape[0]), st.count)
    # A failed search with curvature pairs resets the memory and tries again from the gradient.
    count = jnp.where(~ls.ok & used_pairs, 0, count)
    it = st.it + jnp.where(first, 0, 1)
    k_T = o.k_T if o.mode == "free" else 0.0
    residual = jnp.where(
        given, st.residual, kkt_residual(st.scale * u, g / st.scale - k_T, st.mask, o.mode, o.min_segment_time, k_T)
    )
    failed = ~ls.ok & (first | ~used_pairs)
    status = jnp.where(
        given,
        int(Status.RUNNING),
        jnp.where(
            failed,
            int(Status.LINE_SEARCH_FAILED),
            jnp.where(
                residual <= o.tol, int(Status.CONVERGED), jnp.where(it >= o.max_iter, int(Status.MAX_ITER), int(Status.RUNNING))
            ),
        ),
    )
    # F_start: the given durations' value (inf where it did not evaluate), from their pass or the first one
    F_start = jnp.where(given, jnp.where(ls.ok, ls.F, jnp.inf), jnp.where(first & jnp.isnan(st.F_start), F, st.F_start))
    return st._replace(
        u=u,
        F=F,
        g=g,
        pairs_s=pairs_s,
        pairs_y=pairs_y,
        count=count,
        it=it,
        status=status,
        evals=st.evals + ls.k,
        residual=residual,
        history_value=st.history_value.at[it].set(F),
        history_measure=st.history_measure.at[it].set(residual),
        history_step=st.history_step.at[it].set(jnp.where(ls.ok & ~first, ls.s, jnp.nan)),
        F_start=F_start,
    )


def advance(be: SegmentCost, st: LbfgsState, mask: Array, o: TimingOptions, stop: Array) -> LbfgsState:
    """Iterate until a stopping test fires, ``max_iter``, or ``stop`` iterations in all (traced)."""

    def cond(s: LbfgsState):
        return (s.status == int(Status.RUNNING)) & (s.it < o.max_iter) & (s.it < stop)

    return lax.while_loop(cond, lambda s: iterate(be, s, o), st)


def finish(st: LbfgsState, mask: Array, o: TimingOptions) -> ResegmentResult:
    """The result at the last iterate (L-BFGS with Armijo never accepts an increase)."""
    maskf = st.mask.astype(st.u.dtype)
    k_T = o.k_T if o.mode == "free" else 0.0
    T = st.scale * st.u
    status = jnp.where(st.status == int(Status.RUNNING), int(Status.MAX_ITER), st.status)
    return ResegmentResult(
        durations=jnp.where(st.mask, T, 0.0),
        initial_durations=st.T_start,
        value=st.F - k_T * jnp.sum(T * maskf),
        initial_value=st.F_start - k_T * jnp.sum(st.T_start * maskf),
        objective=st.F,
        grad=(st.g / st.scale - k_T) * maskf,
        iterations=st.it,
        status=status,
        evaluations=st.evals,
        history_value=st.history_value,
        history_grad_norm=st.history_measure,
        history_step=st.history_step,
    )
