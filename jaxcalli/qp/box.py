"""A box-constrained QP solved by proxsuite inside JAX, differentiated exactly on its active set.

``d`` QPs with a shared Hessian and rows: ``min 1/2 x^T P x + g^T x  s.t.  lower <= C x <= upper``.

**Forward solve**: proxsuite's dense solver on the host through ``jax.pure_callback``
(``vmap_method="expand_dims"``: one host call per batch, not one per element), warm-started per
problem key (:class:`~jaxcalli.qp.proxsuite.ProxsuiteSolver`).

**Derivatives** (``jax.custom_jvp``): with the active set ``A`` (rows with a non-zero multiplier),
the KKT conditions ``P x + g + C^T z = 0``, ``C_A x = bound_A``, ``z_I = 0`` are differentiated:

    [[P, C^T D], [D C, -(I - D)]] [dx; dz] = [-(dP x + dg + dC^T z); D (dbound - dC x)],

``D = diag(active)``, solved in JAX (LU) with two steps of proximal iterative refinement
(regularisation ``eps D`` in the dual block), so that duplicated or redundant active rows
(a singular system) give finite tangents: the minimum-norm ``dz`` and the exact ``dx``. The rule
is linear in the tangents, so ``jvp``, ``jacfwd``, ``grad``, ``jacrev`` and ``vmap`` all work.
**Weakly active rows** (at a bound with zero multiplier) are treated as inactive: the derivative
returned is the one-sided derivative in the directions that release the bound. The optimal value's
derivative is the same from both sides (the row's multiplier is zero), so the value stays C^1.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl
import numpy as np
from jax import Array

from ..errors import InputError
from .proxsuite import DEFAULT_SOLVER, EPS_ABS, MAX_ITER, ProxsuiteSolver
from .solution import QPSolution

__all__ = ["BoxQP", "fingerprint", "solve_box_qp"]

_PROX_EPS = 1e-9  # proximal regularisation of the tangent system's dual block


class BoxQP(NamedTuple):
    """``d`` QPs with a shared Hessian and rows: ``min 1/2 x^T P x + g^T x  s.t.  lower <= C x <= upper``.

    Attributes:
        P: ``(n, n)`` symmetric positive definite.
        g: ``(n, d)`` one linear term per axis (column).
        C: ``(r, n)`` rows, shared by the axes.
        lower, upper: ``(r, d)``, ``lower <= upper``; ``±inf`` (or beyond ``±1e12``) for none.
    """

    P: Array
    g: Array
    C: Array
    lower: Array
    upper: Array


def fingerprint(*arrays: Array) -> Array:
    """``(len(arrays),)`` numbers that tell problems apart (a warm-start key; not differentiated)."""
    out = []
    for a in arrays:
        a = jnp.clip(jax.lax.stop_gradient(jnp.asarray(a, jnp.float64)), -1e20, 1e20).reshape(-1)
        weights = 1.0 + jnp.sin(jnp.arange(a.shape[0], dtype=jnp.float64) * 0.7071)
        out.append(jnp.sum(a * weights))
    return jnp.stack(out)


def _callback(qp: BoxQP, key: Array, solver: ProxsuiteSolver, on_failure: str, eps_abs: float, max_iter: int):
    n, d = qp.g.shape[-2:]
    r = qp.C.shape[-2]
    dtype = qp.P.dtype
    shapes = (
        jax.ShapeDtypeStruct((n, d), dtype),
        jax.ShapeDtypeStruct((r, d), dtype),
        jax.ShapeDtypeStruct((r, d), jnp.int8),
        jax.ShapeDtypeStruct((d,), jnp.int32),
        jax.ShapeDtypeStruct((d,), jnp.int32),
    )
    host = functools.partial(solver.host_solve, on_failure=on_failure, eps_abs=eps_abs, max_iter=max_iter)
    x, z, active, status, iterations = jax.pure_callback(host, shapes, *qp, key, vmap_method="expand_dims")
    value = 0.5 * jnp.sum(x * (qp.P @ x)) + jnp.sum(qp.g * x)
    return QPSolution(x, value, jnp.zeros((0, d), dtype), z, active, iterations, status)


@functools.partial(jax.custom_jvp, nondiff_argnums=(2, 3, 4, 5))
def _solve(qp: BoxQP, key: Array, solver, on_failure: str, eps_abs: float, max_iter: int) -> QPSolution:
    return _callback(qp, key, solver, on_failure, eps_abs, max_iter)


def _tangent_one_axis(P, C, x, z, active, rhs_p, dlo, dup, dC):
    """Tangent ``(dx, dz)`` of one axis; ``rhs_p = dP x + dg`` (n,), ``dlo``/``dup`` (r,)."""
    n = P.shape[0]
    on = active != 0
    D = on.astype(P.dtype)
    dbound = jnp.where(active > 0, dup, jnp.where(active < 0, dlo, 0.0))
    r1 = -(rhs_p + dC.T @ z)
    r2 = jnp.where(on, dbound - dC @ x, 0.0)
    M0 = jnp.block([[P, C.T * D[None, :]], [D[:, None] * C, -jnp.diag(1.0 - D)]])
    Meps = M0 - jnp.diag(jnp.concatenate([jnp.zeros(n, P.dtype), _PROX_EPS * D]))
    factor = jsl.lu_factor(Meps)
    rhs = jnp.concatenate([r1, r2])
    w = jsl.lu_solve(factor, rhs)
    for _ in range(2):  # proximal iterative refinement: converges to the exact (min-norm) tangent
        w = w + jsl.lu_solve(factor, rhs - M0 @ w)
    return w[:n], w[n:]


@_solve.defjvp
def _solve_jvp(solver, on_failure, eps_abs, max_iter, primals, tangents):
    (qp, key), (dqp, _) = primals, tangents
    sol = _solve(qp, key, solver, on_failure, eps_abs, max_iter)
    P, C = 0.5 * (qp.P + qp.P.T), qp.C
    dP = 0.5 * (dqp.P + dqp.P.T)
    rhs_p = dP @ sol.x + dqp.g  # (n, d)
    tangent = jax.vmap(_tangent_one_axis, in_axes=(None, None, 1, 1, 1, 1, 1, 1, None), out_axes=1)
    dx, dz = tangent(P, C, sol.x, sol.bound_multipliers, sol.active, rhs_p, dqp.lower, dqp.upper, dqp.C)
    dvalue = jnp.sum(dx * (P @ sol.x)) + 0.5 * jnp.sum(sol.x * (dP @ sol.x)) + jnp.sum(dqp.g * sol.x) + jnp.sum(qp.g * dx)
    zeros_int = lambda a: np.zeros(a.shape, dtype=jax.dtypes.float0)
    dsol = QPSolution(
        dx, dvalue, jnp.zeros_like(sol.multipliers), dz, zeros_int(sol.active), zeros_int(sol.iterations), zeros_int(sol.status)
    )
    return sol, dsol


def solve_box_qp(
    qp: BoxQP,
    *,
    key: Array | None = None,
    solver: ProxsuiteSolver | None = None,
    on_failure: str = "raise",
    eps_abs: float = EPS_ABS,
    max_iter: int = MAX_ITER,
) -> QPSolution:
    """Solve a :class:`BoxQP` with proxsuite (host), differentiable in every field of ``qp``.

    Args:
        qp: the data (float64); ``vmap`` adds leading batch axes.
        key: ``(k,)`` numbers naming the problem family: a solve is warm-started only from an
            earlier solve with the same key (and shape, axis and batch slot). Default: a
            fingerprint of all of ``qp`` (only an identical problem reuses a warm start).
        solver: the :class:`~jaxcalli.qp.proxsuite.ProxsuiteSolver` that keeps the warm starts
            (default :data:`~jaxcalli.qp.proxsuite.DEFAULT_SOLVER`; static under ``jit``).
        on_failure: ``"raise"`` (a non-converged or infeasible solve raises from the callback:
            :class:`SolverError` / :class:`InfeasibleError` eagerly, wrapped in JAX's runtime error
            under ``jit``) or ``"nan"`` (x and z are NaN, ``status`` says why).
        eps_abs: proxsuite's absolute tolerance (the result is then polished on its active set).
        max_iter: proxsuite's iteration cap.

    Returns:
        :class:`~jaxcalli.qp.solution.QPSolution` with ``value = 1/2 x^T P x + g^T x`` and the
        rows' multipliers in ``bound_multipliers`` (``multipliers`` is empty: no equality rows).
    """
    if on_failure not in ("raise", "nan"):
        raise InputError(f"on_failure must be 'raise' or 'nan', got {on_failure!r}")
    if key is None:
        key = fingerprint(*qp)
    return _solve(qp, key, solver or DEFAULT_SOLVER, on_failure, float(eps_abs), int(max_iter))
