"""The bounded minimum-jerk QP: proxsuite inside JAX, differentiated exactly on the active set.

With per-axis box bounds the three axes decouple into three QPs that share one Hessian. After
eliminating the six fixed boundary control points (``x`` = the ``m - 3`` free ones), each is

    minimise 1/2 x^T P x + g^T x    subject to    lower <= C x <= upper,

with two-sided rows: the accelerations at the inner knots ``1 .. m - 1`` (the rows ``L s``; rows 0
and ``m`` are fixed at 0 by the rest boundary) and, optionally, the velocity control points
``2 .. m - 1`` (rows ``K s``).

**Scaling.** ``L = alpha**2 L_u`` and ``K = alpha K_u`` with ``alpha = m / T``, while the Hessian
holds ``w_g alpha**5 G_u``. For short spans these differ by orders of magnitude, so the QP is posed
in normalised units: rows ``C = L_u`` (resp. ``K_u``), entries ``O(1)`` and independent of the
times, bounds divided by ``alpha**2`` (resp. ``alpha``), and objective divided by
``sigma = mean(diag P)``. The solution ``x`` is unchanged; the multipliers become
``z_SI = sigma z / alpha**2`` (``/ alpha`` for velocity rows). ``benchmarks/bench_bounded_qp.py``
measures the condition numbers before and after.

**Forward solve** (:func:`solve_box_qp`): proxsuite's dense solver on the host through
``jax.pure_callback`` (``vmap_method="expand_dims"``: one host call per batch, not one per
element), one cached ``proxqp.dense.QP`` per (shape, axis, batch slot) that is re-solved with
``update`` and a warm start from its previous result. Its ``eps_abs`` is checked on the scaled
problem, then the result is *polished*: the active set read from the multipliers, the equality
KKT system of that set solved exactly, and kept when it is primal and dual feasible (else
proxsuite's own iterate is kept). A solve that does not reach ``PROXQP_SOLVED`` raises
(``on_failure="raise"``, default) or returns NaN with its status (``"nan"``, for line searches);
the host then runs an LP (HiGHS) to tell "infeasible" from "not converged".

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

**Envelope check** (:func:`envelope_grad`): the gradient of the Lagrangian in the problem data at
the fixed optimum ``(x*, z*)``, an independent formula for the optimal value's gradient.

**Infeasibility** (:func:`shortest_feasible_duration`): scaling every waypoint time by ``c`` scales
the accelerations by ``1 / c**2`` and velocities by ``1 / c``; with bounds containing 0 the set of
feasible ``c`` is ``[c*, inf)``. For acceleration bounds ``c*`` is exact, from one LP per axis
(``minimise tau = c**2`` s.t. ``tau h**2 l <= L_u s <= tau h**2 u``); with velocity bounds it is
bracketed by bisection on LP feasibility.
"""

from __future__ import annotations

import collections
import functools
import math
import threading
from typing import NamedTuple

import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl
import numpy as np
from jax import Array

from .bounds import Bounds, BoundSpec
from .errors import InfeasibleError, InputError, SolverError
from .objective import MinJerkProblem, boundary_indices, fit_cost, jerk_cost, qp_data
from .spline import DEGREE, Spline, _derivative_maps_unit

__all__ = [
    "BoundedMinJerkSolution",
    "BoxQP",
    "BoxQPSolution",
    "STATUS",
    "bounded_qp_data",
    "envelope_grad",
    "lagrangian",
    "min_jerk_bounded",
    "shortest_feasible_duration",
    "solve_box_qp",
]

STATUS = ("solved", "max_iter", "infeasible", "other")
"""Meaning of :attr:`BoxQPSolution.status` codes 0, 1, 2, 3."""

EPS_ABS = 1e-10
"""proxsuite's absolute tolerance on the scaled problem (before polishing)."""

MAX_ITER = 2000
"""proxsuite iteration cap per solve; infeasible problems stop here (proxsuite 0.8 does not detect them)."""

_BIG = 1e20  # proxsuite's infinity
_ACTIVE_TOL = 1e-9  # |z| above this (scaled units) marks a row active
_FEAS_TOL = 1e-9  # accepted primal violation of a polished solution (scaled units)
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


class BoxQPSolution(NamedTuple):
    """Solution of a :class:`BoxQP`.

    Attributes:
        x: ``(n, d)`` primal solution.
        z: ``(r, d)`` multipliers, ``P x + g + C^T z = 0``; ``z > 0`` at the upper bound, ``< 0`` at
            the lower, exactly 0 for rows taken as inactive.
        active: ``(r, d)`` int8: +1 upper active, -1 lower active, 0 inactive.
        status: ``(d,)`` int32 codes of :data:`STATUS` (0 = solved).
        iterations: ``(d,)`` int32 proxsuite iterations.
    """

    x: Array
    z: Array
    active: Array
    status: Array
    iterations: Array


# --------------------------------------------------------------------------- host side


class _SolverCache:
    """proxsuite QP objects kept between calls, so a re-solve is an ``update`` plus a warm start."""

    def __init__(self, size: int = 64):
        self.size = size
        self.store: collections.OrderedDict = collections.OrderedDict()
        self.lock = threading.Lock()
        self.calls = 0  # host callback invocations (tests check the vmap method with it)

    def get(self, key):
        with self.lock:
            qp = self.store.pop(key, None)
            return qp

    def put(self, key, qp) -> None:
        with self.lock:
            self.store[key] = qp
            while len(self.store) > self.size:
                self.store.popitem(last=False)

    def clear(self) -> None:
        with self.lock:
            self.store.clear()


_CACHE = _SolverCache()


def clear_solver_cache() -> None:
    """Forget the cached proxsuite objects (the next solves start cold)."""
    _CACHE.clear()


def _proxsuite_solve(key, H, g, C, lower, upper, eps_abs: float, max_iter: int):
    """One axis: proxsuite (warm when a cached object exists), then polish; cold retry if needed.

    Returns ``(solved, x, z, active, iterations)``; ``active`` is None when not solved.
    """
    from proxsuite import proxqp

    n, r = H.shape[0], C.shape[0]
    qp = _CACHE.get(key)
    iterations = 0
    for attempt in ("warm", "cold"):
        if attempt == "warm":
            if qp is None:
                continue
            qp.settings.eps_abs = eps_abs
            qp.settings.max_iter = max_iter
            qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            qp.update(H, g, None, None, C, lower, upper, update_preconditioner=True)
        else:
            qp = _new_qp(n, r, eps_abs, max_iter)
            qp.init(H, g, None, None, C, lower, upper)
        qp.solve()
        iterations += int(qp.results.info.iter)
        solved = qp.results.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
        x, z = np.array(qp.results.x), np.array(qp.results.z)
        if not solved:
            continue
        polished = _polish(H, g, C, lower, upper, x, z)
        if polished is not None:
            _CACHE.put(key, qp)
            return True, *polished, iterations
        # proxsuite's stopping test has no complementarity term: a warm start from another
        # problem's multipliers can stop at once on a wrong active set, which polishing rejects.
        if attempt == "cold":
            scale = 1.0 + np.max(np.abs(z), initial=0.0)
            active = np.where(z > _ACTIVE_TOL * scale, 1, np.where(z < -_ACTIVE_TOL * scale, -1, 0)).astype(np.int8)
            _CACHE.put(key, qp)
            return True, x, np.where(active != 0, z, 0.0), active, iterations
    _CACHE.put(key, qp)
    return False, x, z, None, iterations


def _new_qp(n: int, r: int, eps_abs: float, max_iter: int):
    from proxsuite import proxqp

    qp = proxqp.dense.QP(n, 0, r)
    qp.settings.eps_abs = eps_abs
    qp.settings.eps_rel = 0.0
    qp.settings.max_iter = max_iter
    qp.settings.verbose = False
    return qp


def kkt_error(H, g, C, lower, upper, x, z) -> float:
    """Largest KKT residual of one QP (numpy): stationarity, primal violation, complementarity."""
    cx = C @ x
    stat = np.max(np.abs(H @ x + g + C.T @ z), initial=0.0)
    viol = np.max(np.maximum(cx - upper, lower - cx), initial=0.0)
    comp_up = np.max(np.abs(np.minimum(np.maximum(z, 0.0), upper - cx)), initial=0.0)
    comp_lo = np.max(np.abs(np.minimum(np.maximum(-z, 0.0), cx - lower)), initial=0.0)
    return float(max(stat, viol, comp_up, comp_lo))


def _polish(H, g, C, lower, upper, x, z):
    """Exact solution on the active set read from ``z``; None when it is not primal-dual feasible."""
    import scipy.linalg as sl

    scale = 1.0 + np.max(np.abs(z), initial=0.0)
    active = np.where(z > _ACTIVE_TOL * scale, 1, np.where(z < -_ACTIVE_TOL * scale, -1, 0)).astype(np.int8)
    idx = np.flatnonzero(active)
    try:
        factor = sl.cho_factor(H, lower=True)
    except np.linalg.LinAlgError:
        return None
    x0 = -sl.cho_solve(factor, g)
    zp = np.zeros_like(z)
    if idx.size:
        CA = C[idx]
        bA = np.where(active[idx] > 0, upper[idx], lower[idx])
        W = sl.cho_solve(factor, CA.T)
        S = CA @ W
        rhs = CA @ x0 - bA
        try:
            zA = sl.cho_solve(sl.cho_factor(S, lower=True), rhs)
            if not np.all(np.isfinite(zA)) or np.max(np.abs(S @ zA - rhs)) > 1e-9 * (1 + np.max(np.abs(rhs))):
                raise np.linalg.LinAlgError
        except np.linalg.LinAlgError:
            zA = np.linalg.lstsq(S, rhs, rcond=1e-13)[0]  # redundant active rows: minimum-norm z
        xp = x0 - W @ zA
        zp[idx] = zA
    else:
        xp = x0
    cx = C @ xp
    span = 1.0 + np.max(np.abs(cx), initial=0.0)
    if np.any(cx > upper + _FEAS_TOL * span) or np.any(cx < lower - _FEAS_TOL * span):
        return None
    if np.any(zp * active < -_ACTIVE_TOL * scale):
        return None
    if kkt_error(H, g, C, lower, upper, xp, zp) > _FEAS_TOL * (1.0 + np.max(np.abs(g), initial=0.0) + span):
        return None
    return xp, zp, active


def _lp_feasible(C, lower, upper) -> bool:
    """Is ``{x : lower <= C x <= upper}`` non-empty? (HiGHS; used to label a failed solve.)"""
    from scipy.optimize import linprog

    n = C.shape[1]
    rows, rhs = [], []
    up, lo = upper < _BIG / 2, lower > -_BIG / 2
    if up.any():
        rows.append(C[up])
        rhs.append(upper[up])
    if lo.any():
        rows.append(-C[lo])
        rhs.append(-lower[lo])
    if not rows:
        return True
    res = linprog(np.zeros(n), A_ub=np.vstack(rows), b_ub=np.concatenate(rhs), bounds=[(None, None)] * n, method="highs")
    return res.status != 2


def _host_solve(P, g, C, lower, upper, *, on_failure: str, eps_abs: float, max_iter: int):
    """Callback body: any leading batch shape (broadcast, as ``vmap_method="expand_dims"`` passes)."""
    _CACHE.calls += 1
    P, g, C, lower, upper = (np.asarray(a, dtype=np.float64) for a in (P, g, C, lower, upper))
    batch = np.broadcast_shapes(P.shape[:-2], g.shape[:-2], C.shape[:-2], lower.shape[:-2], upper.shape[:-2])
    n, d = g.shape[-2:]
    r = C.shape[-2]
    P = np.broadcast_to(P, batch + P.shape[-2:])
    g = np.broadcast_to(g, batch + g.shape[-2:])
    C = np.broadcast_to(C, batch + C.shape[-2:])
    lower = np.clip(np.broadcast_to(lower, batch + lower.shape[-2:]), -_BIG, _BIG)
    upper = np.clip(np.broadcast_to(upper, batch + upper.shape[-2:]), -_BIG, _BIG)
    lower = np.where(lower < -1e12, -_BIG, lower)
    upper = np.where(upper > 1e12, _BIG, upper)
    xs = np.empty(batch + (n, d))
    zs = np.empty(batch + (r, d))
    act = np.zeros(batch + (r, d), np.int8)
    status = np.zeros(batch + (d,), np.int32)
    iters = np.zeros(batch + (d,), np.int32)
    for b in np.ndindex(batch):
        H = np.ascontiguousarray(0.5 * (P[b] + P[b].T))
        Cb = np.ascontiguousarray(C[b])
        for a in range(d):
            gl, lo, up = (np.ascontiguousarray(v[b][:, a]) for v in (g, lower, upper))
            ok, x, z, active, it = _proxsuite_solve((n, r, a, b), H, gl, Cb, lo, up, eps_abs, max_iter)
            iters[b + (a,)] = it
            if not ok:
                code = 1 if _lp_feasible(Cb, lo, up) else 2
                status[b + (a,)] = code
                if on_failure == "raise":
                    axis = "xyz"[a] if d == 3 else str(a)
                    if code == 2:
                        raise InfeasibleError(f"the bounds on axis {axis} cannot be met (the QP is infeasible)")
                    raise SolverError(
                        f"proxsuite did not converge on axis {axis} in {it} iterations "
                        f"(max_iter={max_iter}, eps_abs={eps_abs:g})"
                    )
                x, z, active = np.full(n, np.nan), np.full(r, np.nan), np.zeros(r, np.int8)
            xs[b + (slice(None), a)] = x
            zs[b + (slice(None), a)] = z
            act[b + (slice(None), a)] = active
    return xs, zs, act, status, iters


# --------------------------------------------------------------------------- JAX side


def _solve_callback(qp: BoxQP, on_failure: str, eps_abs: float, max_iter: int):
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
    host = functools.partial(_host_solve, on_failure=on_failure, eps_abs=eps_abs, max_iter=max_iter)
    return jax.pure_callback(host, shapes, *qp, vmap_method="expand_dims")


@functools.partial(jax.custom_jvp, nondiff_argnums=(1, 2, 3))
def _solve(qp: BoxQP, on_failure: str, eps_abs: float, max_iter: int):
    return BoxQPSolution(*_solve_callback(qp, on_failure, eps_abs, max_iter))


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
def _solve_jvp(on_failure, eps_abs, max_iter, primals, tangents):
    (qp,), (dqp,) = primals, tangents
    sol = _solve(qp, on_failure, eps_abs, max_iter)
    P, C = 0.5 * (qp.P + qp.P.T), qp.C
    dP = 0.5 * (dqp.P + dqp.P.T)
    rhs_p = dP @ sol.x + dqp.g  # (n, d)
    tangent = jax.vmap(_tangent_one_axis, in_axes=(None, None, 1, 1, 1, 1, 1, 1, None), out_axes=1)
    dx, dz = tangent(P, C, sol.x, sol.z, sol.active, rhs_p, dqp.lower, dqp.upper, dqp.C)
    zeros_int = lambda a: np.zeros(a.shape, dtype=jax.dtypes.float0)  # noqa: E731
    dsol = BoxQPSolution(dx, dz, zeros_int(sol.active), zeros_int(sol.status), zeros_int(sol.iterations))
    return sol, dsol


def solve_box_qp(qp: BoxQP, *, on_failure: str = "raise", eps_abs: float = EPS_ABS, max_iter: int = MAX_ITER) -> BoxQPSolution:
    """Solve a :class:`BoxQP` with proxsuite (host), differentiable in every field of ``qp``.

    Args:
        qp: the data (float64); ``vmap`` adds leading batch axes.
        on_failure: ``"raise"`` (a non-converged or infeasible solve raises from the callback:
            :class:`SolverError` / :class:`InfeasibleError` eagerly, wrapped in JAX's runtime error
            under ``jit``) or ``"nan"`` (x and z are NaN, ``status`` says why).
        eps_abs: proxsuite's absolute tolerance (the result is then polished on its active set).
        max_iter: proxsuite's iteration cap.
    """
    if on_failure not in ("raise", "nan"):
        raise InputError(f"on_failure must be 'raise' or 'nan', got {on_failure!r}")
    return _solve(qp, on_failure, float(eps_abs), int(max_iter))


# --------------------------------------------------------------------------- the planner's QP


@functools.lru_cache(maxsize=64)
def _unit_rows(spans: int, velocity: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit rows ``(r, n)`` (``L_u`` rows 1..m-1, then ``K_u`` rows 2..m-1), and their ``alpha`` powers."""
    vel, acc = _derivative_maps_unit(spans)
    blocks, powers, kinds = [acc[1:spans]], [np.full(spans - 1, 2.0)], [np.zeros(spans - 1, np.int8)]
    if velocity:
        blocks.append(vel[2:spans])
        powers.append(np.full(spans - 2, 1.0))
        kinds.append(np.ones(spans - 2, np.int8))
    rows = np.vstack(blocks)
    out = (rows, np.concatenate(powers), np.concatenate(kinds))
    for a in out:
        a.setflags(write=False)
    return out


class ScaledQP(NamedTuple):
    """The bounded problem in the solver's units, and how to map back.

    Attributes:
        qp: the scaled, eliminated :class:`BoxQP` (``n = m - 3`` free control points, 3 axes).
        sigma: ``()`` objective scale (``mean(diag P_free)``).
        alpha: ``()`` ``m / T`` in 1/s.
        const: ``()`` objective constant after elimination (m^2).
        row_scale: ``(r,)`` ``alpha**2`` (acceleration rows) or ``alpha`` (velocity rows).
        x_fixed: ``(6, 3)`` fixed boundary control points.
    """

    qp: BoxQP
    sigma: Array
    alpha: Array
    const: Array
    row_scale: Array
    x_fixed: Array


def bounded_qp_data(problem: MinJerkProblem, bounds: Bounds, spans: int, velocity: bool = False) -> ScaledQP:
    """Eliminate the boundary control points and scale (see the module docstring). Pure JAX."""
    data = qp_data(problem, spans)
    fixed, free = (np.asarray(i) for i in boundary_indices(spans))
    P = 0.5 * (data.P + data.P.T)
    xF = data.b
    P_pp = P[free][:, free]
    g = data.q[free] + P[free][:, fixed] @ xF
    const = data.c + jnp.sum(data.q[fixed] * xF) + 0.5 * jnp.sum(xF * (P[fixed][:, fixed] @ xF))
    rows, powers, kinds = _unit_rows(spans, velocity)
    C = jnp.asarray(rows[:, free])
    offset = jnp.asarray(rows[:, fixed]) @ xF  # (r, 3)
    alpha = spans / problem.duration
    row_scale = alpha ** jnp.asarray(powers)
    big = 1e20
    lo_acc, hi_acc = (jnp.clip(v, -big, big) for v in (bounds.accel_lower, bounds.accel_upper))
    lo_vel, hi_vel = (jnp.clip(v, -big, big) for v in (bounds.velocity_lower, bounds.velocity_upper))
    kind = jnp.asarray(kinds)[:, None]
    lo = jnp.where(kind == 0, lo_acc[None, :], lo_vel[None, :]) / row_scale[:, None] - offset
    hi = jnp.where(kind == 0, hi_acc[None, :], hi_vel[None, :]) / row_scale[:, None] - offset
    sigma = jnp.mean(jnp.diagonal(P_pp))
    qp = BoxQP(P=P_pp / sigma, g=g / sigma, C=C, lower=lo, upper=hi)
    return ScaledQP(qp=qp, sigma=sigma, alpha=alpha, const=const, row_scale=row_scale, x_fixed=xF)


class BoundedMinJerkSolution(NamedTuple):
    """Result of the bounded minimum-jerk solve (the fields of ``MinJerkSolution`` first).

    Attributes:
        spline: the optimal spline (control points ``(m + 3, 3)`` m, duration s).
        value: ``()`` optimal objective ``J`` (m^2).
        jerk_cost: ``()`` m^2/s^5.
        fit_cost: ``()`` m^2.
        multipliers: ``(6, 3)`` multipliers of the fixed boundary control points (full-QP convention
            ``P s + q + A^T y + R^T z = 0``).
        bound_multipliers: ``(r, 3)`` multipliers ``z`` of the bound rows ``R s`` in SI units
            (m^2 per m/s^2, or per m/s), > 0 at an upper bound, < 0 at a lower one.
        active: ``(r, 3)`` int8, +1 / -1 / 0 (upper, lower, inactive).
        status: ``(3,)`` int32 per axis, 0 = solved (see :data:`STATUS`).
        iterations: ``(3,)`` proxsuite iterations per axis.
    """

    spline: Spline
    value: Array
    jerk_cost: Array
    fit_cost: Array
    multipliers: Array
    bound_multipliers: Array
    active: Array
    status: Array
    iterations: Array


def _assemble(problem: MinJerkProblem, spans: int, velocity: bool, scaled: ScaledQP, sol: BoxQPSolution) -> BoundedMinJerkSolution:
    fixed, free = (np.asarray(i) for i in boundary_indices(spans))
    n = spans + DEGREE
    x = sol.x
    s = jnp.zeros((n, 3), x.dtype).at[free].set(x).at[fixed].set(scaled.x_fixed)
    qp = scaled.qp
    value = scaled.sigma * (0.5 * jnp.sum(x * (qp.P @ x)) + jnp.sum(qp.g * x)) + scaled.const
    z_si = scaled.sigma * sol.z / scaled.row_scale[:, None]
    rows, _, _ = _unit_rows(spans, velocity)
    R = jnp.asarray(rows) * scaled.row_scale[:, None]  # (r, n) rows in SI
    data = qp_data(problem, spans)
    P = 0.5 * (data.P + data.P.T)
    y = -(P[fixed] @ s + data.q[fixed] + R[:, fixed].T @ z_si)
    spline = Spline(control_points=s, duration=problem.duration)
    return BoundedMinJerkSolution(
        spline=spline,
        value=value,
        jerk_cost=jerk_cost(spline),
        fit_cost=fit_cost(spline, problem),
        multipliers=y,
        bound_multipliers=z_si,
        active=sol.active,
        status=sol.status,
        iterations=sol.iterations,
    )


@functools.partial(jax.jit, static_argnames=("spans", "velocity", "on_failure"))
def min_jerk_bounded(
    problem: MinJerkProblem, bounds: Bounds, spans: int, velocity: bool = False, on_failure: str = "raise"
) -> BoundedMinJerkSolution:
    """Pure core: the bounded minimum-jerk spline (jittable, ``grad``/``vmap``-able in ``problem`` and ``bounds``).

    Args:
        problem: the data (no validation here; see :func:`jaxcalli.planner.make_problem`).
        bounds: per-axis boxes (:meth:`jaxcalli.bounds.BoundSpec.bounds`); ``±inf`` for none.
        spans: static span count ``m >= 4``.
        velocity: static: add the velocity rows ``K s`` (else velocity bounds are ignored).
        on_failure: ``"raise"`` or ``"nan"`` (see :func:`solve_box_qp`).
    """
    scaled = bounded_qp_data(problem, bounds, spans, velocity)
    sol = solve_box_qp(scaled.qp, on_failure=on_failure)
    return _assemble(problem, spans, velocity, scaled, sol)


def lagrangian(
    problem: MinJerkProblem, bounds: Bounds, spans: int, velocity: bool, x: Array, z: Array
) -> Array:
    """``()`` the Lagrangian of the bounded QP at fixed free control points ``x`` ``(m - 3, 3)`` and
    scaled multipliers ``z`` ``(r, 3)``, as a function of the data; it equals the optimal value at
    the optimum, and its gradient in the data there is the optimal value's (envelope theorem)."""
    scaled = bounded_qp_data(problem, bounds, spans, velocity)
    qp = scaled.qp
    upper_term = jnp.sum(jnp.where(z > 0, z * qp.upper, 0.0))
    lower_term = jnp.sum(jnp.where(z < 0, z * qp.lower, 0.0))
    inner = 0.5 * jnp.sum(x * (qp.P @ x)) + jnp.sum(qp.g * x) + jnp.sum(z * (qp.C @ x)) - upper_term - lower_term
    return scaled.sigma * inner + scaled.const


@functools.partial(jax.jit, static_argnames=("spans", "velocity"))
def envelope_grad(problem: MinJerkProblem, bounds: Bounds, spans: int, velocity: bool = False):
    """The optimal value's gradient by the envelope theorem: ``dL/d(problem, bounds)`` at the optimum.

    Returns:
        ``(value, (d_problem, d_bounds))`` with the gradients as pytrees like the inputs.
    """
    scaled = bounded_qp_data(problem, bounds, spans, velocity)
    sol = solve_box_qp(scaled.qp)
    x, z = jax.lax.stop_gradient(sol.x), jax.lax.stop_gradient(sol.z)
    return jax.value_and_grad(lagrangian, argnums=(0, 1))(problem, bounds, spans, velocity, x, z)


# --------------------------------------------------------------------------- infeasibility


def _scale_lp(Cu, offset, lo, hi, h2) -> float:
    """``min tau`` s.t. ``tau h2 lo <= Cu x + offset <= tau h2 hi`` (one axis); inf if none."""
    from scipy.optimize import linprog

    n, r = Cu.shape[1], Cu.shape[0]
    A, b = [], []
    for sign, bound in ((1.0, np.full(r, float(hi))), (-1.0, np.full(r, float(lo)))):
        keep = np.isfinite(bound)
        if keep.any():
            # sign (Cu x + off) <= sign tau h2 bound  ->  sign Cu x - sign h2 bound tau <= -sign off
            A.append(np.hstack([sign * Cu[keep], -sign * h2 * bound[keep, None]]))
            b.append(-sign * offset[keep])
    if not A:
        return 0.0
    cost = np.zeros(n + 1)
    cost[-1] = 1.0
    res = linprog(cost, A_ub=np.vstack(A), b_ub=np.concatenate(b), bounds=[(None, None)] * n + [(0, None)], method="highs")
    return float(res.x[-1]) if res.status == 0 else math.inf


def _feasible_at(rows_acc, rows_vel, xF, free, fixed, box, h, c) -> bool:
    from scipy.optimize import linprog

    lo, hi, vlo, vhi = box
    for a in range(3):
        A, b = [], []
        for rows, l, u, factor in ((rows_acc, lo[a], hi[a], (h * c) ** 2), (rows_vel, vlo[a], vhi[a], h * c)):
            if rows is None:
                continue
            Cu, off = rows[:, free], rows[:, fixed] @ xF[:, a]
            if math.isfinite(u):
                A.append(Cu)
                b.append(u * factor - off)
            if math.isfinite(l):
                A.append(-Cu)
                b.append(off - l * factor)
        if A:
            res = linprog(np.zeros(len(free)), A_ub=np.vstack(A), b_ub=np.concatenate(b), bounds=[(None, None)] * len(free), method="highs")
            if res.status == 2:
                return False
    return True


def shortest_feasible_duration(problem: MinJerkProblem, spec: BoundSpec, spans: int, rtol: float = 1e-6) -> float:
    """Shortest total time ``c * T`` at which the bounds can be met, scaling all waypoint times by ``c``.

    Host function (numpy + HiGHS). Exact (one LP per axis) for acceleration bounds; with velocity
    bounds, bisection on ``c`` to relative ``rtol``, returning the feasible end. The result is
    rounded up by ``rtol`` so that planning at it succeeds.
    """
    lo, hi, vlo, vhi = spec.box()
    duration = float(problem.duration)
    h = duration / spans
    vel, acc = _derivative_maps_unit(spans)
    fixed, free = (np.asarray(i) for i in boundary_indices(spans))
    p = np.asarray(problem.waypoints)
    xF = np.concatenate([np.repeat(p[:1], 3, 0), np.repeat(p[-1:], 3, 0)])
    rows_acc = acc[1:spans]
    tau = 0.0
    for a in range(3):
        tau = max(tau, _scale_lp(rows_acc[:, free], rows_acc[:, fixed] @ xF[:, a], lo[a], hi[a], h * h))
    c = math.sqrt(tau)
    if spec.has_velocity:
        rows_vel = vel[2:spans]
        box = (lo, hi, vlo, vhi)
        lo_c = max(c, 1e-6)
        if not _feasible_at(rows_acc, rows_vel, xF, free, fixed, box, h, lo_c):
            hi_c = 2 * lo_c
            while not _feasible_at(rows_acc, rows_vel, xF, free, fixed, box, h, hi_c):
                lo_c, hi_c = hi_c, 2 * hi_c
                if hi_c > 1e9:
                    return math.inf
            while hi_c - lo_c > rtol * hi_c:
                mid = 0.5 * (lo_c + hi_c)
                if _feasible_at(rows_acc, rows_vel, xF, free, fixed, box, h, mid):
                    hi_c = mid
                else:
                    lo_c = mid
            c = hi_c
        else:
            c = lo_c if c > 0 else 0.0
    return c * duration * (1 + rtol)


def check_feasible(problem: MinJerkProblem, spec: BoundSpec, spans: int) -> None:
    """Raise :class:`InfeasibleError` (one line, with ``min_duration``) unless the bounds can be met in time."""
    duration = float(problem.duration)
    shortest = shortest_feasible_duration(problem, spec, spans)
    if shortest > duration:
        what = "velocity and acceleration bounds" if spec.has_velocity else "acceleration/thrust bounds"
        if not math.isfinite(shortest):
            raise InfeasibleError(f"the {what} cannot be met at any total time", min_duration=None)
        raise InfeasibleError(
            f"the {what} cannot be met in {duration:.4g} s: the shortest total time that meets them is "
            f"{_round_up(shortest):.4g} s (scale the waypoint times by {_round_up(shortest / duration):.4g})",
            min_duration=shortest,
        )


def _round_up(value: float, digits: int = 4) -> float:
    if value <= 0 or not math.isfinite(value):
        return value
    e = math.floor(math.log10(value)) - digits + 1
    return math.ceil(value / 10**e - 1e-9) * 10**e
