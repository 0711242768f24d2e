"""The bounded minimum-jerk QP by a primal-dual interior-point method on the band form, in pure JAX.

The QP of :mod:`jaxcalli.qp.banded` (pinned boundary control points, Hessian of half-bandwidth 3)
with two-sided bound rows ``lower <= C x <= upper`` per axis: the acceleration control points
(rows of ``L``, three neighbours each) and optionally the velocity ones (rows of ``K``, two).
Every Newton step of Mehrotra's predictor-corrector method solves

    (P + C^T D C) dx = rhs,    D = z_lower / s_lower + z_upper / s_upper  (diagonal, per axis),

a band matrix of the same half-bandwidth, by the banded Cholesky of :mod:`jaxcalli.qp.banded`
(one factor per axis and step, ``O(n)``). No host callback: ``jit``, ``vmap`` and ``grad`` work.

Scaling: the rows are the unit rows ``L_u`` (``K_u``) with bounds divided by ``alpha**2``
(``alpha``), and the objective is divided by ``sigma``, the mean of the free diagonal (as in
:mod:`jaxcalli.qp.bounded`); multipliers are returned in SI units.

Derivatives (``jax.custom_jvp``): the final iterate solves the KKT conditions with
complementarity ``z s = mu`` (``mu`` below the tolerance); differentiating them at fixed ``mu``
gives the tangent ``(P + C^T D C) dx = -(dP x + dq) + C^T (D_u d upper + D_l d lower)``, the same
band system, solved with ``lax.custom_linear_solve`` so that reverse mode transposes it. As ``mu ->
0``, ``D`` goes to infinity on active rows and to 0 on inactive ones: this is the derivative on the
active set, to ``O(mu)``.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array, lax

from ..status import Status
from .band_rows import BandRows, band_rows, rows_gram_band, rows_matvec, rows_rmatvec
from .banded import BandedQP, axes_cholesky, axes_matvec, axes_solve, hessian_matvec, per_axis
from .interior_polish import POLISH_STEPS, RHO, polish
from .interior_problem import IPMProblem, objective_value, prepare_problem

__all__ = ["BandRows", "IPMState", "band_rows", "solve_interior"]

TOL = 1e-11
"""Relative tolerance on the dual and primal residuals and on the complementarity."""

MAX_ITER = 80
"""Interior-point iterations per solve (each one banded factor per axis)."""

GAP_TOL = 1e-10
"""Duality gap ``sum s z`` relative to the objective's own scale (the unbounded optimal value)."""

_STEP_TO_BOUNDARY = 0.995


class IPMState(NamedTuple):
    """Interior-point iterate, per axis (``(..., d)``): primal ``x``, slacks and multipliers of both sides."""

    x: Array
    s_lo: Array
    s_hi: Array
    z_lo: Array
    z_hi: Array
    it: Array
    done: Array


def _residuals(p: IPMProblem, st: IPMState):
    n = p.q.shape[0]
    Cx = rows_matvec(p.rows, st.x)
    z = jnp.where(p.has_hi, st.z_hi, 0.0) - jnp.where(p.has_lo, st.z_lo, 0.0)
    r_d = hessian_matvec(p.band, st.x) + p.q + rows_rmatvec(p.rows, z, n)
    r_lo = jnp.where(p.has_lo, Cx - p.lo - st.s_lo, 0.0)
    r_hi = jnp.where(p.has_hi, p.hi - Cx - st.s_hi, 0.0)
    return r_d, r_lo, r_hi


def _mu(p: IPMProblem, st: IPMState) -> Array:
    """``(d,)`` mean complementarity."""
    total = jnp.sum(jnp.where(p.has_lo, st.s_lo * st.z_lo, 0.0), axis=0) + jnp.sum(
        jnp.where(p.has_hi, st.s_hi * st.z_hi, 0.0), axis=0
    )
    count = (jnp.sum(p.has_lo, axis=0) + jnp.sum(p.has_hi, axis=0)).astype(total.dtype)
    return total / jnp.maximum(count, 1.0)


def _factor(p: IPMProblem, st: IPMState):
    d_lo = jnp.where(p.has_lo, st.z_lo / st.s_lo, 0.0)
    d_hi = jnp.where(p.has_hi, st.z_hi / st.s_hi, 0.0)
    bands = per_axis(p.band) + rows_gram_band(p.rows, d_lo + d_hi, p.q.shape[0])  # (d, n, 4)
    return axes_cholesky(bands), d_lo, d_hi


def _newton(p: IPMProblem, st: IPMState, factors, d_lo, d_hi, r, comp_lo, comp_hi):
    """One Newton direction for the complementarity targets ``z s = -comp`` (see the module doc)."""
    r_d, r_lo, r_hi = r
    n = p.q.shape[0]
    g = jnp.where(p.has_lo, -comp_lo / st.s_lo - d_lo * r_lo, 0.0) - jnp.where(p.has_hi, -comp_hi / st.s_hi - d_hi * r_hi, 0.0)
    dx = axes_solve(factors, -r_d + rows_rmatvec(p.rows, g, n))
    Cdx = rows_matvec(p.rows, dx)
    ds_lo = Cdx + r_lo
    ds_hi = -Cdx + r_hi
    dz_lo = jnp.where(p.has_lo, (-comp_lo - st.z_lo * ds_lo) / st.s_lo, 0.0)
    dz_hi = jnp.where(p.has_hi, (-comp_hi - st.z_hi * ds_hi) / st.s_hi, 0.0)
    return dx, ds_lo, ds_hi, dz_lo, dz_hi


def _step_length(p: IPMProblem, st: IPMState, step, fraction) -> tuple[Array, Array]:
    """``(d,)`` step (at most 1, twice) keeping slacks and multipliers positive, times ``fraction``."""
    _, ds_lo, ds_hi, dz_lo, dz_hi = step

    def limit(v, dv, on):
        ratio = jnp.where(on & (dv < 0), -v / jnp.where(dv < 0, dv, -1.0), jnp.inf)
        return jnp.min(ratio, axis=0)

    a = jnp.minimum(
        jnp.minimum(limit(st.s_lo, ds_lo, p.has_lo), limit(st.s_hi, ds_hi, p.has_hi)),
        jnp.minimum(limit(st.z_lo, dz_lo, p.has_lo), limit(st.z_hi, dz_hi, p.has_hi)),
    )
    a = jnp.minimum(1.0, fraction * a)
    return a, a  # one step for primal and dual: the dual residual P x + q + C^T z then falls by (1 - a)


def _iterate(p: IPMProblem, st: IPMState, tol) -> IPMState:
    r = _residuals(p, st)
    mu = _mu(p, st)
    factors, d_lo, d_hi = _factor(p, st)
    # Predictor (affine scaling): complementarity to zero.
    aff = _newton(p, st, factors, d_lo, d_hi, r, st.s_lo * st.z_lo, st.s_hi * st.z_hi)
    ap_aff, ad_aff = (a[None, :] for a in _step_length(p, st, aff, 1.0))
    s_lo_a, s_hi_a = st.s_lo + ap_aff * aff[1], st.s_hi + ap_aff * aff[2]
    z_lo_a, z_hi_a = st.z_lo + ad_aff * aff[3], st.z_hi + ad_aff * aff[4]
    mu_aff = _mu(p, st._replace(s_lo=s_lo_a, s_hi=s_hi_a, z_lo=z_lo_a, z_hi=z_hi_a))
    sigma = jnp.clip((mu_aff / jnp.maximum(mu, 1e-300)) ** 3, 0.0, 1.0)
    # Corrector: second-order term and centring.
    comp_lo = st.s_lo * st.z_lo + aff[1] * aff[3] - (sigma * mu)[None, :]
    comp_hi = st.s_hi * st.z_hi + aff[2] * aff[4] - (sigma * mu)[None, :]
    step = _newton(p, st, factors, d_lo, d_hi, r, comp_lo, comp_hi)
    a_p, a_d = _step_length(p, st, step, _STEP_TO_BOUNDARY)
    finite = jnp.all(jnp.isfinite(step[0]), axis=0) & jnp.all(jnp.isfinite(jnp.concatenate(step[1:])), axis=0)
    live = ~st.done & finite  # converged axes keep their iterate; a failed factor stops the axis
    on, ap, ad = live[None, :], a_p[None, :], a_d[None, :]
    new = IPMState(
        x=jnp.where(on, st.x + ap * step[0], st.x),
        s_lo=jnp.where(on & p.has_lo, st.s_lo + ap * step[1], st.s_lo),
        s_hi=jnp.where(on & p.has_hi, st.s_hi + ap * step[2], st.s_hi),
        z_lo=jnp.where(on & p.has_lo, st.z_lo + ad * step[3], st.z_lo),
        z_hi=jnp.where(on & p.has_hi, st.z_hi + ad * step[4], st.z_hi),
        it=st.it + live.astype(st.it.dtype),
        done=st.done,
    )
    return new._replace(done=st.done | ~finite | _converged(p, new, tol))


def _gap(p: IPMProblem, st: IPMState) -> Array:
    """``(d,)`` the duality gap ``sum s z`` per axis (scaled objective units)."""
    lo = jnp.sum(jnp.where(p.has_lo, st.s_lo * st.z_lo, 0.0), axis=0)
    return lo + jnp.sum(jnp.where(p.has_hi, st.s_hi * st.z_hi, 0.0), axis=0)


def _converged(p: IPMProblem, st: IPMState, tol) -> Array:
    """Residuals below ``tol`` relative to the data, and the duality gap below :data:`GAP_TOL` of
    the objective's value at the iterate (:func:`~jaxcalli.qp.interior_problem.objective_value`), so that a converged value is within
    about ``GAP_TOL`` of the optimum relative to itself, however small the optimum is against the
    terms of ``1/2 x^T P x + q^T x``."""
    r_d, r_lo, r_hi = _residuals(p, st)
    scale_d = 1.0 + jnp.max(jnp.abs(p.q), axis=0)
    scale_p = 1.0 + jnp.max(jnp.maximum(jnp.where(p.has_lo, jnp.abs(p.lo), 0.0), jnp.where(p.has_hi, jnp.abs(p.hi), 0.0)), axis=0)
    primal = jnp.maximum(jnp.max(jnp.abs(r_lo), axis=0), jnp.max(jnp.abs(r_hi), axis=0))
    return (
        (jnp.max(jnp.abs(r_d), axis=0) <= tol * scale_d)
        & (primal <= tol * scale_p)
        & (_gap(p, st) <= GAP_TOL * objective_value(p, st.x))
    )


def _start(p: IPMProblem, x0: Array) -> IPMState:
    """A start from ``x0`` with slacks of a point inside each row's box: ``C x0`` clipped to the middle
    80 % of a two-sided box (the slacks then add up to its width, as they must at the end), at least a
    tenth of the widest box above a one-sided bound; multipliers all equal (per axis)."""
    Cx = rows_matvec(p.rows, x0)
    both = p.has_lo & p.has_hi
    width = jnp.where(both, p.hi - p.lo, 0.0)
    scale = jnp.maximum(jnp.max(width, axis=0, keepdims=True), 1e-12)
    inside = jnp.clip(Cx, p.lo + 0.1 * width, p.hi - 0.1 * width)
    s_lo = jnp.where(both, inside - p.lo, jnp.where(p.has_lo, jnp.maximum(Cx - p.lo, 0.1 * scale), 1.0))
    s_hi = jnp.where(both, p.hi - inside, jnp.where(p.has_hi, jnp.maximum(p.hi - Cx, 0.1 * scale), 1.0))
    z0 = 1e-3 * jnp.maximum(jnp.max(jnp.abs(p.q), axis=0, keepdims=True), 1.0)
    z_lo = jnp.where(p.has_lo, z0 * jnp.ones_like(s_lo), 0.0)
    z_hi = jnp.where(p.has_hi, z0 * jnp.ones_like(s_hi), 0.0)
    d = x0.shape[1]
    return IPMState(x0, s_lo, s_hi, z_lo, z_hi, jnp.zeros((d,), jnp.int32), jnp.zeros((d,), bool))


def _run(p: IPMProblem, x0: Array, tol, max_iter: int) -> IPMState:
    st = _start(p, x0)
    Cx = rows_matvec(p.rows, x0)
    feasible = jnp.all(jnp.where(p.has_lo, Cx >= p.lo, True) & jnp.where(p.has_hi, Cx <= p.hi, True), axis=0)
    # An axis whose unbounded optimum meets its bounds is solved by it (every multiplier 0): exact.
    f = feasible[None, :]
    st = st._replace(
        z_lo=jnp.where(f, 0.0, st.z_lo),
        z_hi=jnp.where(f, 0.0, st.z_hi),
        s_lo=jnp.where(f & p.has_lo, Cx - p.lo, st.s_lo),
        s_hi=jnp.where(f & p.has_hi, p.hi - Cx, st.s_hi),
    )
    st = st._replace(done=feasible | _converged(p, st, tol))
    return lax.while_loop(lambda s: (~jnp.all(s.done)) & (jnp.max(s.it) < max_iter), lambda s: _iterate(p, s, tol), st)


class _Result(NamedTuple):
    """Result of :func:`solve_interior`.

    Attributes:
        x: ``(n, d)`` primal solution (all control points).
        z: ``(r, d)`` multipliers of the rows in the problem's units (``P x + q + C^T z = 0`` with
            ``C`` the rows as given), > 0 at an upper bound, < 0 at a lower one.
        active: ``(r, d)`` int8, +1 / -1 / 0.
        iterations: ``(d,)`` int32 interior-point iterations; status: ``(d,)`` int32
            :class:`~jaxcalli.status.Status` codes.
        w_lo, w_hi: ``(r, d)`` the weights of the tangent system (scaled problem): the penalty on the
            polished active rows, else the barrier's ``z / s``.
        polished: ``(d,)`` bool, the active-set polish was accepted.
    """

    x: Array
    z: Array
    active: Array
    iterations: Array
    status: Array
    w_lo: Array
    w_hi: Array
    polished: Array


def _solve(data: BandedQP, rows: BandRows, lower: Array, upper: Array, tol: float, max_iter: int) -> _Result:
    p, sigma = prepare_problem(data, rows, lower, upper)
    st = _run(p, p.x_u, tol, max_iter)  # the start: the unbounded optimum
    z_hi = jnp.where(p.has_hi, st.z_hi, 0.0)
    z_lo = jnp.where(p.has_lo, st.z_lo, 0.0)
    active = jnp.where(p.has_hi & (z_hi > st.s_hi), 1, jnp.where(p.has_lo & (z_lo > st.s_lo), -1, 0)).astype(jnp.int8)
    x_pol, z_pol, polished, active_pol = polish(p, active, z_hi - z_lo)
    pol = polished[None, :]
    active = jnp.where(pol, active_pol, active)
    x = jnp.where(pol, x_pol, st.x)
    z = jnp.where(pol, z_pol, z_hi - z_lo)
    # The last iterate when the polish is refused: solved only if it meets the tolerance itself (no
    # looser second tolerance: the caller sees the status and decides).
    converged = polished | _converged(p, st, tol)
    status = jnp.where(converged, int(Status.SOLVED), jnp.where(st.done, int(Status.SOLVER_FAILED), int(Status.SOLVER_MAX_ITER)))
    w_lo = jnp.where(pol, jnp.where(active < 0, RHO, 0.0), jnp.where(p.has_lo, z_lo / st.s_lo, 0.0))
    w_hi = jnp.where(pol, jnp.where(active > 0, RHO, 0.0), jnp.where(p.has_hi, z_hi / st.s_hi, 0.0))
    return _Result(x, sigma * z, active, st.it, status.astype(jnp.int32), w_lo, w_hi, polished)


@functools.partial(jax.custom_jvp, nondiff_argnums=(4, 5))
def solve_interior(
    data: BandedQP, rows: BandRows, lower: Array, upper: Array, tol: float = TOL, max_iter: int = MAX_ITER
) -> _Result:
    """Solve ``min 1/2 x^T P x + q^T x`` (pinned entries fixed) s.t. ``lower <= C x <= upper`` per axis.

    Mehrotra's predictor-corrector from the unbounded optimum, then a polish: the equality QP on the
    active set read off the last iterate, by the method of multipliers on the same band factor
    structure, kept when it is primal and dual feasible (exact to rounding; else the interior point).

    Args:
        data: the band QP (:func:`jaxcalli.qp.banded.banded_qp`).
        rows: the bound rows (:func:`band_rows`), on all ``n`` control points.
        lower, upper: ``(r, d)`` bounds on ``C x`` in the rows' units; ``±inf`` for none.
        tol: relative tolerance; max_iter: iteration cap (static).
    """
    return _solve(data, rows, lower, upper, tol, max_iter)


@solve_interior.defjvp
def _solve_interior_jvp(tol, max_iter, primals, tangents):
    data, rows, lower, upper = primals
    d_data, _, d_lower, d_upper = tangents
    sol = solve_interior(data, rows, lower, upper, tol, max_iter)
    (p, sigma), (dp, _) = jax.jvp(
        lambda dd, lo, hi: prepare_problem(dd, rows, lo, hi), (data, lower, upper), (d_data, d_lower, d_upper)
    )
    x, n = sol.x, sol.x.shape[0]
    # Differentiating the (scaled) conditions at the solution: on the polished active set the equality
    # QP's tangent (the same method of multipliers, linear in the tangents), else the barrier system.
    weights = lax.stop_gradient(sol.w_lo + sol.w_hi)
    d_target = jnp.where(sol.w_hi > 0, dp.hi, 0.0) + jnp.where(sol.w_lo > 0, dp.lo, 0.0)
    rhs = -(hessian_matvec(dp.band, x) + dp.q)
    bands = per_axis(p.band) + rows_gram_band(p.rows, weights, n)
    factors = lax.stop_gradient(axes_cholesky(bands))

    def solve(b):
        return lax.custom_linear_solve(
            lambda v: axes_matvec(bands, v), b, solve=lambda _, c: axes_solve(factors, c), symmetric=True
        )

    shift = rhs + rows_rmatvec(p.rows, weights * d_target, n)

    def step(_, carry):
        _, dz = carry
        dx = solve(shift - rows_rmatvec(p.rows, dz, n))
        return dx, dz + jnp.where(sol.polished[None, :], weights * (rows_matvec(p.rows, dx) - d_target), 0.0)

    dx, dz = lax.fori_loop(0, POLISH_STEPS, step, (jnp.zeros_like(x), jnp.zeros_like(sol.z)))
    dz = jnp.where(sol.polished[None, :], dz, weights * rows_matvec(p.rows, dx) - sol.w_hi * dp.hi - sol.w_lo * dp.lo)
    zeros_int = lambda a: np.zeros(a.shape, dtype=jax.dtypes.float0)
    return sol, _Result(
        dx,
        sigma * dz,
        zeros_int(sol.active),
        zeros_int(sol.iterations),
        zeros_int(sol.status),
        jnp.zeros_like(sol.w_lo),
        jnp.zeros_like(sol.w_hi),
        zeros_int(sol.polished),
    )
