"""The exact Hessian of the re-timing cost ``f(T)``: structured (banded solves) or by AD.

:func:`ad_hessian` is ``jax.jacfwd`` of the AD gradient (forward over reverse): exact for every QP
solver, the bounded ones included, at the price of ``S`` tangent solves through the whole
assembly. :func:`structured_hessian` uses the structure of the equality QP (issue 21). Hold the
knot spacing (the spline's duration) fixed; then ``G(t) = min_x Phi(x, t)`` over the free control
points, with ``Phi = w_g x^T Gram x + sum_k w_k |b(t_k)^T X_k - p_k|^2``, and

    d^2 G / dt^2 = diag(D) - C^T P^{-1} C,

``D_k = 2 w_k (|v_k|^2 + e_k . a_k)`` (residual ``e``, spline velocity ``v`` and acceleration ``a``
at ``t_k``), ``P`` the banded QP matrix and ``C`` one ``4 x 3`` block per waypoint,
``C_k = 2 w_k (b'_k e_k^T + b_k v_k^T)``: one banded solve with ``3 N`` right-hand sides and a
gather. ``G`` equals ``f`` on the plane ``sum T = const`` through ``T``, so the two Hessians agree
on its tangent space; the one direction off it (``v`` = the real segments' indicator) comes from a
single AD Hessian-vector product ``h = H v``, and with ``Pi = I - v w^T / (w^T v)`` (``w = v``),

    H = Pi^T H_G Pi + (w h^T Pi + Pi^T h w^T) / (w^T v) + w w^T (v^T h) / (w^T v)^2.

With the tracking term ``w E`` (:mod:`jaxcalli.qp.tip`'s ``P``) the structure is the same: with the
spline's duration held, ``E = (L/g)^2 sum_k e_k F(t_k)`` (``e_k`` = +1 where a pen-down segment
ends at ``t_k``, -1 where one starts, ``F(t) = integral_0^t |a_xy|^2``), again one term per waypoint
time. It adds ``2 w (L/g)^2 e_k a_k . j_k`` to ``D_k`` (acceleration ``a`` and jerk ``j`` on x and
y) and ``2 w (L/g)^2 e_k b''_k a_k^T`` to the x and y columns of ``C_k``, and the QP matrix ``P`` is
then its grouped band (x and y with the term, z without): two banded solves (checked against AD and
central differences, tests/test_newton.py). With bounds the Hessian is AD's.

Memory: ``P^{-1} C`` is ``(n, N, 3)`` and ``H`` dense ``(S, S)``. The Newton method's default step
does not form them: :func:`knot_fixed_pieces` and :func:`knot_fixed_matvec` (``d^2 G / dt^2``
times a few vectors, one banded solve) feed :mod:`~jaxcalli.timing.newton_band`; the dense
matrices serve the bounded problems (AD, up to :data:`~jaxcalli.options.NEWTON_MAX_SEGMENTS`
durations), the benchmarks and the tests.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array, lax

from ..qp import banded
from ..qp.tip import TIP_SWING, TRACKED_AXES, segment_ends
from ..spline import locate
from .cost import SegmentCost

__all__ = [
    "KnotFixedPieces",
    "ad_hessian",
    "hessian",
    "knot_fixed_matvec",
    "knot_fixed_pieces",
    "objective_of",
    "structured_hessian",
]


def objective_of(be: SegmentCost):
    """``f(T)``: the QP's optimal value at durations ``T`` (differentiable through the solve)."""
    return lambda T: be.objective(T, be.solve(T))


def ad_hessian(be: SegmentCost, T: Array) -> Array:
    """``(S, S)`` ``d^2 f / dT^2`` at durations ``T`` (m^2/s^2) by forward-over-reverse AD."""
    return jax.jacfwd(jax.grad(objective_of(be)))(T)


class KnotFixedPieces(NamedTuple):
    """The pieces of ``d^2 G / dt^2 = diag(D) - C^T P^{-1} C`` in the waypoint times (module doc).

    Attributes:
        D: ``(N,)`` the diagonal part (m^2/s^4).
        Ck: ``(N, 4, 3)`` the blocks of ``C`` (zero on pinned control points).
        rows: ``(N, 4)`` int32, the control points of each block.
        factor: the QP matrix's band factor (:func:`~jaxcalli.qp.banded.factorise`: shared, or grouped with the term).
        n: control points (static).
    """

    D: Array
    Ck: Array
    rows: Array
    factor: Array
    n: int


def knot_fixed_pieces(be: SegmentCost, T: Array) -> KnotFixedPieces:
    """:class:`KnotFixedPieces` at durations ``T``: one QP solve and one factorisation."""
    problem, tables = be.timed(T), be.tables
    t, total = problem.times, problem.times[-1]
    spans = tables.spans.astype(t.dtype)
    x = be.solve(T).x  # (n, 3)
    term = be.term
    data = banded.banded_qp(problem, tables, term)
    factor = banded.factorise(banded.pinned_system(data)[0])  # shared (n, 4), or grouped (2, n, 4) with the term

    def basis(t_):
        index, r, _ = locate(t_, spans, total)
        powers = jnp.stack([jnp.ones_like(r), r, r * r, r * r * r], axis=-1)
        return jnp.einsum("kap,kp->ka", tables.coefficients[index], powers)

    ones = jnp.ones_like(t)  # row k depends on t_k alone: one tangent gives every derivative

    def derivative(f):
        return lambda t_: jax.jvp(f, (t_,), (ones,))[1]

    b, db = jax.jvp(basis, (t,), (ones,))
    d2b = derivative(derivative(basis))(t)
    rows = locate(t, spans, total)[0][:, None] + jnp.arange(banded.BAND + 1, dtype=jnp.int32)[None, :]  # (N, 4)
    window = x[rows]  # (N, 4, 3)
    e = jnp.einsum("ka,kad->kd", b, window) - problem.waypoints
    v, acc = jnp.einsum("ka,kad->kd", db, window), jnp.einsum("ka,kad->kd", d2b, window)
    w = problem.weights
    D = 2.0 * w * (jnp.sum(v * v, axis=1) + jnp.sum(e * acc, axis=1))
    Ck = 2.0 * w[:, None, None] * (db[:, :, None] * e[:, None, :] + b[:, :, None] * v[:, None, :])  # (N, 4, 3)
    if term is not None:  # w E = w (L/g)^2 sum_k e_k F(t_k) on x and y (module doc)
        s = 2.0 * term.weight * TIP_SWING**2 * segment_ends(term.segments)  # (N,)
        a_xy = acc[:, :TRACKED_AXES]
        jerk = jnp.einsum("ka,kad->kd", derivative(derivative(derivative(basis)))(t), window[:, :, :TRACKED_AXES])
        D = D + s * jnp.sum(a_xy * jerk, axis=1)
        Ck = Ck.at[:, :, :TRACKED_AXES].add(s[:, None, None] * d2b[:, :, None] * a_xy[:, None, :])
    Ck = jnp.where(data.pinned[rows][:, :, None], 0.0, Ck)
    return KnotFixedPieces(D, Ck, rows, factor, x.shape[0])


def knot_fixed_matvec(pieces: KnotFixedPieces, W: Array) -> Array:
    """``(N, K)`` ``d^2 G / dt^2`` times ``W`` ``(N, K)``: one banded solve with ``3 K`` right-hand sides."""
    p = pieces
    N, K = W.shape
    CW = jnp.zeros((p.n, K, 3), W.dtype).at[p.rows].add(p.Ck[:, :, None, :] * W[:, None, :, None])  # (n, K, 3)
    X = banded.factor_solve(p.factor, CW)
    return p.D[:, None] * W - jnp.einsum("kjc,kjlc->kl", p.Ck, X[p.rows])


def _knot_fixed_hessian(be: SegmentCost, T: Array) -> Array:
    """``(N, N)`` ``d^2 G / dt^2`` in the waypoint times, the spline's duration held (module doc)."""
    p = knot_fixed_pieces(be, T)
    N = p.D.shape[0]
    C = jnp.zeros((p.n, N, 3), p.D.dtype).at[p.rows, jnp.arange(N)[:, None]].add(p.Ck)
    X = banded.factor_solve(p.factor, C)  # P^{-1} C, one solve per group of axes with the term
    M = sum(jnp.einsum("kc,klc->kl", p.Ck[:, j], X[p.rows[:, j]]) for j in range(banded.BAND + 1))  # C^T P^{-1} C
    return jnp.diag(p.D) - M


def _suffix_sums(a: Array, axis: int) -> Array:
    """``out[i] = sum_{k >= i} a[k]`` along ``axis``, as an associative scan: ``lax.cumsum`` on the CPU
    is a reduce-window that XLA fuses with its producer (the whole ``C^T P^{-1} C`` recomputed per
    window, 2.3 times slower on 光, issue 21)."""
    return lax.associative_scan(jnp.add, a, reverse=True, axis=axis)


def structured_hessian(be: SegmentCost, T: Array, mask: Array) -> Array:
    """``(S, S)`` ``d^2 f / dT^2`` at durations ``T`` by the structured form (equality QP, with or
    without the tracking term;
    ``mask``: the real segments, zero rows and columns elsewhere)."""
    A = _knot_fixed_hessian(be, T)[1:, 1:]  # t_j = T_0 + ... + T_{j-1}: drop t_0 = 0
    HG = _suffix_sums(_suffix_sums(A, 0), 1)
    m = jnp.asarray(mask, T.dtype)
    h = jax.jvp(jax.grad(objective_of(be)), (T,), (m,))[1] * m
    n = jnp.sum(m)
    Gm = HG @ m  # Pi = I - m m^T / n, applied as rank-one updates: O(S^2)
    PiHPi = HG - (jnp.outer(Gm, m) + jnp.outer(m, Gm)) / n + jnp.outer(m, m) * (m @ Gm) / (n * n)
    hPi = h - m * (h @ m) / n
    H = PiHPi + (jnp.outer(m, hPi) + jnp.outer(hPi, m)) / n + jnp.outer(m, m) * (m @ h) / (n * n)
    return H * m[:, None] * m[None, :]


def hessian(be: SegmentCost, T: Array, mask: Array) -> Array:
    """``(S, S)`` the exact Hessian: structured for the equality QP (with or without the tracking
    term), AD with bounds."""
    if be.bounds is not None:
        return ad_hessian(be, T) * (mask[:, None] * mask[None, :])
    return structured_hessian(be, T, mask)
