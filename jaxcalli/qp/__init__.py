"""QP solves of the minimum-jerk problem: one solver interface, one registry, one solution type.

:mod:`~jaxcalli.qp.solvers` defines the protocol (``solver.solve(problem, tables, bounds, rows) ->
QPSolution``) and the registry of names; :func:`solve` is the jitted entry for one problem on its
own spline. Solvers (``solver=``):

``"kkt"``
    the equality-constrained QP as one dense LU of the KKT matrix (:mod:`~jaxcalli.qp.kkt`), O(n^3);
``"elimination"``
    the paper's closed form, eq. 38-43: Cholesky of the free block (:mod:`~jaxcalli.qp.elimination`);
``"banded"``
    the same QP in band form, banded Cholesky in ``lax.scan``, implicit differentiation (:mod:`~jaxcalli.qp.banded`), O(n);
``"interior"``
    with bounds: a primal-dual interior-point method whose every step is a banded Cholesky of
    ``P + C^T D C``, in pure JAX, differentiated through its KKT conditions
    (:mod:`~jaxcalli.qp.interior`, :mod:`~jaxcalli.qp.bounded_band`);
``"proxsuite"``
    with bounds: proxsuite on the host inside JAX, exact derivatives on the active set
    (:mod:`~jaxcalli.qp.bounded`, :mod:`~jaxcalli.qp.box`, :mod:`~jaxcalli.qp.proxsuite`): the reference;
``"auto"``
    ``"kkt"`` up to :data:`AUTO_BANDED_ABOVE` control points, ``"banded"`` above; ``"interior"`` with bounds.

They agree to 1e-10 (tests/test_qp.py). ``"banded"`` and ``"interior"`` also take the predicted
tracking-error term ``w P`` in the objective (:mod:`~jaxcalli.qp.tip`, ``solve(..., tracking=)``:
per-axis bands, the term on x and y); the others refuse it. The bound rows and their scaling are
:mod:`~jaxcalli.qp.band_rows`; the Lagrangian of every solver :func:`~jaxcalli.qp.bounded_band.lagrangian`.
:mod:`~jaxcalli.qp.feasibility` says when bounds can be met at all (the shortest total time).
"""

from __future__ import annotations

import functools

import jax
import numpy as np

from ..bounds import Bounds
from ..objective import MinJerkProblem
from ..options import SOLVERS
from ..status import Status
from .band_rows import band_rows
from .banded import spline_tables
from .bounded_band import KKTResidual, kkt_residual, lagrangian
from .solution import QPSolution, nan_unless_solved
from .solvers import AUTO_BANDED_ABOVE, REGISTRY, QPSolver, check_on_failure, get_solver, resolve_solver
from .tip import Tracking

__all__ = [
    "AUTO_BANDED_ABOVE",
    "KKTResidual",
    "QPSolution",
    "QPSolver",
    "REGISTRY",
    "SOLVERS",
    "Tracking",
    "band_rows",
    "get_solver",
    "kkt_residual",
    "lagrangian",
    "resolve_solver",
    "solve",
    "spline_tables",
]


def solve(
    problem: MinJerkProblem,
    spans: int,
    *,
    solver: str = "auto",
    bounds: Bounds | None = None,
    velocity: bool = False,
    on_failure: str = "raise",
) -> QPSolution:
    """The minimum-jerk QP of ``problem`` on ``spans`` spans (pure core: jittable, vmappable, differentiable).

    Args:
        problem: waypoints, times, weights, ``w_g`` (not validated here: see :func:`jaxcalli.make_problem`).
        spans: static span count ``m >= 4``.
        solver: a name of :data:`SOLVERS` (see the module doc).
        bounds: optional per-axis boxes (:meth:`jaxcalli.BoundSpec.bounds`); ``±inf`` for none.
        velocity: static: with ``bounds``, add the velocity rows ``K s`` (else velocity bounds are ignored).
        on_failure: what a failed bounded solve does (:data:`~jaxcalli.qp.solvers.ON_FAILURE`): with
            ``"nan"`` its control points, value and multipliers are NaN (so are their derivatives)
            and ``status`` says why; ``"raise"`` does the same under a trace (``jit``, ``vmap``,
            ``grad``) and, called eagerly, raises :class:`~jaxcalli.errors.InfeasibleError` (the
            bounds cannot be met in ``problem``'s time, even from rest to rest: ``min_duration`` is
            the shortest time that can) or :class:`~jaxcalli.errors.SolverError`.

    Returns:
        :class:`QPSolution`: ``x`` the ``(m + 3, 3)`` control points, ``multipliers`` ``(6, 3)`` of
        the fixed boundary control points, the bound rows' multipliers and active set.
    """
    check_on_failure(on_failure)
    sol = _solve_jit(problem, spans, solver, bounds, velocity)
    if on_failure == "raise" and bounds is not None and not isinstance(sol.status, jax.core.Tracer):
        _raise_failure(problem, spans, bounds, sol)
    return sol


@functools.partial(jax.jit, static_argnames=("spans", "solver", "velocity"))
def _solve_jit(problem: MinJerkProblem, spans: int, solver: str, bounds: Bounds | None, velocity: bool) -> QPSolution:
    qp_solver = get_solver(solver, spans, bounds is not None)  # proxsuite in "nan" mode: no raise in a callback
    rows = band_rows(spans, velocity) if bounds is not None else None
    sol = qp_solver.solve(problem, spline_tables(spans), bounds, rows)
    return sol if bounds is None else nan_unless_solved(sol)


def _raise_failure(problem: MinJerkProblem, spans: int, bounds: Bounds, sol: QPSolution) -> None:
    """Raise the library's error for a failed bounded solve (host): infeasible at this time, or not converged."""
    from .feasibility import check_feasible
    from .solution import solution_error

    if np.all(np.asarray(sol.status) == int(Status.SOLVED)):  # the status only: x may be traced (jax.grad)
        return
    check_feasible(problem, bounds, spans)  # raises InfeasibleError with the shortest time when it is one
    error = solution_error(sol)  # decided by the status alone
    assert error is not None
    raise error
