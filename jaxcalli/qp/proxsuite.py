"""proxsuite on the host: the solver object behind :func:`jaxcalli.qp.box.solve_box_qp`.

:class:`ProxsuiteSolver` keeps one ``proxqp.dense.QP`` per *problem key* and re-solves it with
``update`` and a warm start from its previous result. The key is the shape, the axis, the batch
slot and a fingerprint of the problem that the caller passes (for the planner: the waypoints,
weights, ``w_g`` and bounds, which do not change while the re-segmentation moves the times), so a
solve never warm-starts from an unrelated problem of the same shape (two problems alternating
used to thrash one shared slot).

Each result is *polished*: the active set read from the multipliers, the equality KKT system of
that set solved exactly, and kept when it is primal and dual feasible (else proxsuite's own
iterate is kept). A solve that does not reach ``PROXQP_SOLVED`` is labelled by an LP (HiGHS):
infeasible, or not converged.
"""

from __future__ import annotations

import collections
import threading

import numpy as np

from ..errors import InfeasibleError, SolverError
from ..status import Status

__all__ = ["ACTIVE_TOL", "BIG", "DEFAULT_SOLVER", "EPS_ABS", "MAX_ITER", "ProxsuiteSolver", "kkt_error"]

EPS_ABS = 1e-10
"""proxsuite's absolute tolerance on the scaled problem (before polishing)."""

MAX_ITER = 2000
"""proxsuite iteration cap per solve; infeasible problems stop here (proxsuite 0.8 does not detect them)."""

BIG = 1e20
"""proxsuite's infinity."""

ACTIVE_TOL = 1e-9
"""``|z|`` above this (scaled units) marks a row active."""

_FEAS_TOL = 1e-9  # accepted primal violation of a polished solution (scaled units)


def kkt_error(H, g, C, lower, upper, x, z) -> float:
    """Largest KKT residual of one QP (numpy): stationarity, primal violation, complementarity."""
    cx = C @ x
    stat = np.max(np.abs(H @ x + g + C.T @ z), initial=0.0)
    viol = np.max(np.maximum(cx - upper, lower - cx), initial=0.0)
    comp_up = np.max(np.abs(np.minimum(np.maximum(z, 0.0), upper - cx)), initial=0.0)
    comp_lo = np.max(np.abs(np.minimum(np.maximum(-z, 0.0), cx - lower)), initial=0.0)
    return float(max(stat, viol, comp_up, comp_lo))


def _active_from(z: np.ndarray) -> np.ndarray:
    scale = 1.0 + np.max(np.abs(z), initial=0.0)
    return np.where(z > ACTIVE_TOL * scale, 1, np.where(z < -ACTIVE_TOL * scale, -1, 0)).astype(np.int8)


def _polish(H, g, C, lower, upper, x, z):
    """Exact solution on the active set read from ``z``; None when it is not primal-dual feasible."""
    import scipy.linalg as sl

    scale = 1.0 + np.max(np.abs(z), initial=0.0)
    active = _active_from(z)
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
    if np.any(zp * active < -ACTIVE_TOL * scale):
        return None
    if kkt_error(H, g, C, lower, upper, xp, zp) > _FEAS_TOL * (1.0 + np.max(np.abs(g), initial=0.0) + span):
        return None
    return xp, zp, active


def lp_feasible(C, lower, upper) -> bool:
    """Is ``{x : lower <= C x <= upper}`` non-empty? (HiGHS; used to label a failed solve.)"""
    from scipy.optimize import linprog

    n = C.shape[1]
    rows, rhs = [], []
    up, lo = upper < BIG / 2, lower > -BIG / 2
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


class ProxsuiteSolver:
    """proxsuite QP objects kept between calls (LRU, ``size`` of them), keyed by problem.

    ``calls`` counts host callback invocations (the tests check the ``vmap`` method with it).
    """

    def __init__(self, size: int = 64):
        self.size = size
        self.store: collections.OrderedDict = collections.OrderedDict()
        self.lock = threading.Lock()
        self.calls = 0

    def clear(self) -> None:
        """Forget every kept QP (the next solves start cold)."""
        with self.lock:
            self.store.clear()

    def _take(self, key):
        with self.lock:
            return self.store.pop(key, None)

    def _keep(self, key, qp) -> None:
        with self.lock:
            self.store[key] = qp
            while len(self.store) > self.size:
                self.store.popitem(last=False)

    def solve_one(self, key, H, g, C, lower, upper, eps_abs: float, max_iter: int):
        """One axis: warm when a QP is kept under ``key``, then polish; cold retry if needed (not when
        an LP finds the constraints infeasible).

        Returns ``(solved, x, z, active, iterations, infeasible)``; ``active`` is None when not
        solved; ``infeasible``: the LP's answer where it was asked (a failed warm start), else None.
        """
        from proxsuite import proxqp

        n, r = H.shape[0], C.shape[0]
        qp = self._take(key)
        iterations = 0
        x = z = None
        infeasible = None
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
            x, z = np.array(qp.results.x), np.array(qp.results.z)
            if qp.results.info.status != proxqp.QPSolverOutput.PROXQP_SOLVED:
                if attempt == "warm":
                    infeasible = not lp_feasible(C, lower, upper)
                if infeasible:
                    # no cold start can solve it: proxsuite runs an infeasible QP to max_iter, which
                    # took 2.2 s on a 9-variable one (tests/test_scale_search.py's infeasible curve)
                    self._keep(key, qp)
                    return False, x, z, None, iterations, True
                continue
            polished = _polish(H, g, C, lower, upper, x, z)
            if polished is not None:
                self._keep(key, qp)
                return True, *polished, iterations, infeasible
            # proxsuite's stopping test has no complementarity term: a warm start can stop at once
            # on a wrong active set, which polishing rejects; the cold solve's iterate is kept.
            if attempt == "cold":
                active = _active_from(z)
                self._keep(key, qp)
                return True, x, np.where(active != 0, z, 0.0), active, iterations, infeasible
        self._keep(key, qp)
        return False, x, z, None, iterations, infeasible

    def host_solve(self, P, g, C, lower, upper, key, *, on_failure: str, eps_abs: float, max_iter: int):
        """Callback body: any leading batch shape (broadcast, as ``vmap_method="expand_dims"`` passes)."""
        self.calls += 1
        P, g, C, lower, upper, key = (np.asarray(a, dtype=np.float64) for a in (P, g, C, lower, upper, key))
        batch = np.broadcast_shapes(P.shape[:-2], g.shape[:-2], C.shape[:-2], lower.shape[:-2], upper.shape[:-2], key.shape[:-1])
        n, d = g.shape[-2:]
        r = C.shape[-2]
        P, g, C = (np.broadcast_to(a, batch + a.shape[-2:]) for a in (P, g, C))
        key = np.broadcast_to(key, batch + key.shape[-1:])
        lower = np.clip(np.broadcast_to(lower, batch + lower.shape[-2:]), -BIG, BIG)
        upper = np.clip(np.broadcast_to(upper, batch + upper.shape[-2:]), -BIG, BIG)
        lower = np.where(lower < -1e12, -BIG, lower)
        upper = np.where(upper > 1e12, BIG, upper)
        xs, zs = np.empty(batch + (n, d)), np.empty(batch + (r, d))
        act = np.zeros(batch + (r, d), np.int8)
        status = np.full(batch + (d,), int(Status.SOLVED), np.int32)
        iters = np.zeros(batch + (d,), np.int32)
        for b in np.ndindex(batch):
            H = np.ascontiguousarray(0.5 * (P[b] + P[b].T))
            Cb = np.ascontiguousarray(C[b])
            fingerprint = key[b].tobytes()
            for a in range(d):
                gl, lo, up = (np.ascontiguousarray(v[b][:, a]) for v in (g, lower, upper))
                ok, x, z, active, it, infeasible = self.solve_one((n, r, a, b, fingerprint), H, gl, Cb, lo, up, eps_abs, max_iter)
                iters[b + (a,)] = it
                if not ok:
                    if infeasible is None:  # not asked in solve_one (no warm start)
                        infeasible = not lp_feasible(Cb, lo, up)
                    code = Status.INFEASIBLE if infeasible else Status.SOLVER_MAX_ITER
                    status[b + (a,)] = int(code)
                    if on_failure == "raise":
                        _raise(code, "xyz"[a] if d == 3 else str(a), it, max_iter, eps_abs)
                    x, z, active = np.full(n, np.nan), np.full(r, np.nan), np.zeros(r, np.int8)
                xs[b + (slice(None), a)] = x
                zs[b + (slice(None), a)] = z
                act[b + (slice(None), a)] = active
        return xs, zs, act, status, iters


def _raise(code: Status, axis: str, iterations: int, max_iter: int, eps_abs: float):
    if code == Status.INFEASIBLE:
        raise InfeasibleError(f"the bounds on axis {axis} cannot be met (the QP is infeasible)")
    raise SolverError(
        f"proxsuite did not converge on axis {axis} in {iterations} iterations (max_iter={max_iter}, eps_abs={eps_abs:g})"
    )


def _new_qp(n: int, r: int, eps_abs: float, max_iter: int):
    from proxsuite import proxqp

    qp = proxqp.dense.QP(n, 0, r)
    qp.settings.eps_abs = eps_abs
    qp.settings.eps_rel = 0.0
    qp.settings.max_iter = max_iter
    qp.settings.verbose = False
    return qp


DEFAULT_SOLVER = ProxsuiteSolver()
"""The solver object used when none is passed (``DEFAULT_SOLVER.clear()`` forgets its QPs)."""
