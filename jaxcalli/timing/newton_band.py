"""The Newton step of the re-timing from the Hessian's band in the waypoint times (any size).

The dense step (:func:`~jaxcalli.timing.newton.newton_direction`) factorises the ``S x S`` Hessian in
the durations. In the waypoint times the same step is a banded system:

* the durations held at the floor tie their two waypoint times together: the times fall into
  *groups* that move as one (``group`` of each time: the count of free durations before it). The
  first group (time 0) does not move; the last (the end time) moves only with free total time.
  A step moves the inner groups by ``y`` ``(G,)`` (and the last by ``s``); the durations change by
  the differences of the times, ``d_T = diff(E y + e s)``, zero on every held duration and, for
  ``s = 0``, summing to zero (the plane of fixed total time);
* on those steps the Hessian is ``A_r = E^T A E``, ``A = d^2 G / dt^2`` the Hessian in the waypoint
  times with the spline's duration held (:func:`~jaxcalli.timing.hessian.knot_fixed_matvec`): the
  whole of ``f``'s Hessian on the plane (:mod:`~jaxcalli.timing.hessian`). ``A = diag(D) - C^T P^{-1} C``
  is dense, but its entries fall off fast away from the diagonal (``experiments/hessian_band.py``:
  ``1e-11`` of the diagonal at distance 32, ``1e-18`` at 64, on 一 to 麩), so ``A_r`` cut to
  half-bandwidth :data:`HALF_BAND` gives the step to ``1e-9``. Its band is found by probing:
  :data:`PROBES` products ``A_r V`` with ``V_jc = [j = c mod PROBES]`` (one banded solve of the QP
  matrix with ``3 PROBES`` right-hand sides), entry ``(i, j)`` of the band being ``(A_r V)_{i, j mod PROBES}``;
* the band is factorised block-tridiagonally (blocks of :data:`HALF_BAND`, a ``lax.scan``), and
  :data:`REFINE` steps of iterative refinement against the exact ``A_r`` (one more product each)
  remove what the cut band left out;
* free total time adds the last group's move ``s``: its column of the Hessian is one exact
  Hessian-vector product (forward over reverse AD), and the bordered system is solved with the
  band's factor twice.

Where the band (or the bordered system's Schur complement) is not positive definite, ``f`` is not
convex there: ``A_r + delta I``, ``delta`` from ``1e-8`` of the largest diagonal entry up tenfold,
until the step is a descent direction (as :func:`~jaxcalli.timing.newton.levenberg_direction`).

Cost: ``O(N PROBES)`` for the products and ``O(G HALF_BAND^2)`` for the factor, where the dense step
costs ``O(N^2)`` memory and ``O(S^3)`` time: no size limit. The result equals the dense step (tests/test_newton.py).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array, lax

from .cost import SegmentCost
from .hessian import KnotFixedPieces, knot_fixed_matvec, knot_fixed_pieces

__all__ = ["HALF_BAND", "PROBES", "REFINE", "SHIFTS", "band_direction"]

HALF_BAND = 32
"""Half-bandwidth of the reduced Hessian kept (also the block size of its factor)."""

PROBES = 2 * HALF_BAND + 1
"""Probing products that find the band: entries ``PROBES`` apart share one."""

REFINE = 2
"""Iterative refinement steps against the exact reduced Hessian."""

SHIFTS = 12
"""Most factorisations per Newton step (here and in :func:`~jaxcalli.timing.newton.levenberg_direction`):
the plain one, then shifts ``+ delta I`` growing tenfold (Levenberg) until the step is a descent direction."""


class _Groups:
    """The groups of waypoint times of a free set (see the module doc)."""

    def __init__(self, free: Array):
        S = free.shape[0]
        group = jnp.concatenate([jnp.zeros((1,), jnp.int32), jnp.cumsum(free.astype(jnp.int32))])  # (S + 1,)
        self.last = group == group[-1]  # (S + 1,) the end time's group
        self.inner = (group > 0) & ~self.last
        self.index = jnp.where(self.inner, group - 1, 0)  # (S + 1,) inner group of each time
        self.count = jnp.maximum(group[-1] - 1, 0)  # inner groups
        self.size = S  # static: at most S - 1 inner groups

    def lift(self, y: Array) -> Array:
        """``E y``: ``(S + 1, K)`` time moves of inner-group moves ``y`` ``(G, K)``."""
        return jnp.where(self.inner[:, None], y[self.index], 0.0)

    def reduce(self, v: Array) -> Array:
        """``E^T v``: ``(G, K)`` sums over each inner group of ``v`` ``(S + 1, K)``."""
        return jax.ops.segment_sum(jnp.where(self.inner[:, None], v, 0.0), self.index, self.size, indices_are_sorted=True)


def _times_of(g: Array) -> Array:
    """``(S + 1,)`` the waypoint-time form ``D^T g`` of a duration vector ``g`` ``(S,)`` (``T_k = t_{k+1} - t_k``)."""
    zero = jnp.zeros((1,), g.dtype)
    return jnp.concatenate([zero, g]) - jnp.concatenate([g, zero])


def _probe_band(pieces: KnotFixedPieces, gr: _Groups, dtype) -> Array:
    """``(nb, 2, b, b)`` the diagonal and sub-diagonal blocks of ``A_r`` cut to half-bandwidth ``b``
    (identity past the inner groups), from :data:`PROBES` products."""
    G, b = gr.size, HALF_BAND
    nb = -(-G // b)
    j = jnp.arange(G, dtype=jnp.int32)
    V = ((j[:, None] % PROBES) == jnp.arange(PROBES, dtype=jnp.int32)[None, :]) & (j < gr.count)[:, None]
    Y = gr.reduce(knot_fixed_matvec(pieces, gr.lift(V.astype(dtype))))  # (G, PROBES)
    Yp = jnp.zeros((nb * b + b, PROBES), dtype).at[:G].set(Y)
    real = jnp.arange(nb * b + b, dtype=jnp.int32) < gr.count
    i32 = lambda m: jnp.arange(m, dtype=jnp.int32)
    k, a, c = i32(nb)[:, None, None], i32(b)[None, :, None], i32(b)[None, None, :]

    def block(row0, col0):
        r, cc = row0 + a, col0 + c  # (nb, b, b) global row and column
        near = jnp.abs(r - cc) <= b
        value = Yp[jnp.minimum(r, nb * b + b - 1), cc % PROBES]
        return jnp.where(near & real[r] & real[cc], value, 0.0)

    diag = block(k * b, k * b) + jnp.where((a == c) & ~real[k * b + a], 1.0, 0.0)
    sub = block((k + 1) * b, k * b)  # rows of block k + 1, columns of block k
    return jnp.stack([diag, sub], axis=1)


def _factor(blocks: Array, delta: Array) -> tuple[Array, Array]:
    """Block-tridiagonal Cholesky of ``blocks + delta I``: ``(L_k, M_k)`` with ``L_k L_k^T`` the
    pivot blocks and ``M_k = A_{k, k-1} L_{k-1}^{-T}`` (``M_0 = 0``); NaN where not positive definite."""
    b = blocks.shape[-1]
    eye = jnp.eye(b, dtype=blocks.dtype)

    def step(L_prev, inputs):
        diag, sub_prev = inputs
        M = lax.linalg.triangular_solve(L_prev, sub_prev, left_side=False, lower=True, transpose_a=True)
        L = jnp.linalg.cholesky(diag + delta * eye - M @ M.T)
        return L, (L, M)

    subs = jnp.concatenate([jnp.zeros_like(blocks[:1, 1]), blocks[:-1, 1]])  # A_{k, k-1}
    _, (L, M) = lax.scan(step, eye, (blocks[:, 0], subs))
    return L, M


def _solve(L: Array, M: Array, rhs: Array) -> Array:
    """``(G, K)`` the solution of the factored system for ``rhs`` ``(G, K)``."""
    nb, b = L.shape[0], L.shape[-1]
    G, K = rhs.shape
    R = jnp.zeros((nb * b, K), rhs.dtype).at[:G].set(rhs).reshape(nb, b, K)
    tri = lambda A, B, trans: lax.linalg.triangular_solve(A, B, left_side=True, lower=True, transpose_a=trans)

    def fwd(z_prev, inputs):
        Lk, Mk, rk = inputs
        z = tri(Lk, rk - Mk @ z_prev, False)
        return z, z

    _, z = lax.scan(fwd, jnp.zeros((b, K), rhs.dtype), (L, M, R))
    M_next = jnp.concatenate([M[1:], jnp.zeros_like(M[:1])])

    def bwd(x_next, inputs):
        Lk, Mn, zk = inputs
        x = tri(Lk, zk - Mn.T @ x_next, True)
        return x, x

    _, x = lax.scan(bwd, jnp.zeros((b, K), rhs.dtype), (L, M_next, z), reverse=True)
    return x.reshape(nb * b, K)[:G]


class _Border(NamedTuple):
    """Free total time's extra unknown ``s`` (the end group's move): its time moves ``e`` ``(S + 1,)``,
    its Hessian column ``a`` ``(G, 1)`` and diagonal ``alpha``, and its right-hand side ``q``."""

    e: Array
    a: Array
    alpha: Array
    q: Array


def _border(T: Array, g: Array, gr: _Groups, f) -> _Border:
    """The end group's column of the Hessian: one forward-over-reverse product."""
    e = gr.last.astype(T.dtype)
    v = jnp.diff(e)  # (S,) the durations' change when the end group moves by 1 s
    h = jax.jvp(jax.grad(f), (T,), (v,))[1]
    return _Border(e, gr.reduce(_times_of(h)[:, None]), v @ h, -(v @ g))


def _plane_step(solve, product, rhs: Array) -> Array:
    """``(G, 1)`` the refined solution of ``A_r y = rhs`` (``solve``: the cut band's; ``product``:
    the exact ``A_r``)."""
    # from y = 0 the first pass is the plain solve (``product(0) = 0``): one solve in the program
    return lax.fori_loop(0, REFINE + 1, lambda _, y: y + solve(rhs - product(y)), jnp.zeros_like(rhs))


def _bordered_step(solve, product, rhs: Array, b: _Border, delta: Array) -> tuple[Array, Array]:
    """``(y, s)`` of ``[[A_r, a], [a^T, alpha]] [y; s] = [rhs; q]`` by the band's factor twice (NaN
    where the Schur complement is not positive), refined against the exact product."""
    a = b.a[:, 0]
    alpha = b.alpha + delta

    def bordered(cy, cs):
        z = solve(jnp.concatenate([cy, b.a], axis=1))
        schur = alpha - a @ z[:, 1]
        ds = jnp.where(schur > 0, (cs - a @ z[:, 0]) / schur, jnp.nan)
        return z[:, :1] - z[:, 1:] * ds, ds

    def refine(_, c):  # from (0, 0) the first pass is the plain solve: one solve in the program
        y, s = c
        dy, ds = bordered(rhs - product(y) - b.a * s, b.q - (a @ y[:, 0] + alpha * s))
        return y + dy, s + ds

    return lax.fori_loop(0, REFINE + 1, refine, (jnp.zeros_like(rhs), jnp.zeros((), rhs.dtype)))


def band_direction(be: SegmentCost, T: Array, g: Array, free: Array, mode: str, f) -> Array:
    """``(S,)`` the Newton step in the durations (s): the minimiser of ``g . d + d . H d / 2`` with
    ``d = 0`` off ``free`` and, for ``mode="fixed"``, ``sum d = 0``, ``H`` the exact Hessian of ``f``
    at durations ``T`` ``(S,)`` (``g`` ``(S,)`` its gradient in s^-1 units of ``f``; ``f(T)`` the
    objective, for free time's one Hessian-vector product); shifted as in the module doc where
    ``H`` is not positive definite on those steps; NaN if no shift gives a positive definite system."""
    gr = _Groups(free)
    pieces = knot_fixed_pieces(be, T)
    blocks = _probe_band(pieces, gr, T.dtype)
    rhs = -gr.reduce(_times_of(g)[:, None])  # (G, 1)
    peak = jnp.max(jnp.abs(jnp.diagonal(blocks[:, 0], axis1=-2, axis2=-1)))
    border = None if mode == "fixed" else _border(T, g, gr, f)

    def attempt(delta):  # the time moves (S + 1,) of the step of A_r + delta I
        L, M = _factor(blocks, delta)
        solve = lambda r: _solve(L, M, r)
        product = lambda y: gr.reduce(knot_fixed_matvec(pieces, gr.lift(y))) + delta * y
        if border is None:
            return gr.lift(_plane_step(solve, product, rhs))[:, 0]
        y, s = _bordered_step(solve, product, rhs, border, delta)
        return gr.lift(y)[:, 0] + border.e * s

    def descent(dt):
        d = jnp.diff(dt)
        return jnp.all(jnp.isfinite(d)) & (jnp.sum(d * g) < 0)

    def cond(c):
        k, _, dt = c
        return (k == 0) | ((k < SHIFTS) & ~descent(dt))

    def body(c):  # attempt k: delta 0, then 1e-8 of the peak, growing tenfold (one attempt in the program)
        k, delta, _ = c
        delta = jnp.where(k == 0, 0.0, jnp.where(k == 1, 1e-8 * peak, 10.0 * delta))
        return k + 1, delta, attempt(delta)

    start = (jnp.asarray(0), jnp.zeros((), T.dtype), jnp.full((T.shape[0] + 1,), jnp.nan, T.dtype))
    dt = lax.while_loop(cond, body, start)[2]
    return jnp.diff(dt)
