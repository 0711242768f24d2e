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

They agree to 1e-10 (tests/test_qp.py). The bound rows and their scaling are
:mod:`~jaxcalli.qp.band_rows`; the Lagrangian of every solver :func:`~jaxcalli.qp.bounded_band.lagrangian`.
:mod:`~jaxcalli.qp.feasibility` says when bounds can be met at all (the shortest total time).
"""

from __future__ import annotations

import functools

import jax

from ..bounds import Bounds
from ..objective import MinJerkProblem
from ..options import SOLVERS
from .band_rows import band_rows
from .banded import spline_tables
from .bounded_band import KKTResidual, kkt_residual, lagrangian
from .solution import QPSolution
from .solvers import AUTO_BANDED_ABOVE, REGISTRY, QPSolver, get_solver, resolve_solver

__all__ = [
    "AUTO_BANDED_ABOVE",
    "KKTResidual",
    "QPSolution",
    "QPSolver",
    "REGISTRY",
    "SOLVERS",
    "band_rows",
    "get_solver",
    "kkt_residual",
    "lagrangian",
    "resolve_solver",
    "solve",
    "spline_tables",
]


@functools.partial(jax.jit, static_argnames=("spans", "solver", "velocity", "on_failure"))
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
        on_failure: with bounds and proxsuite, ``"raise"`` or ``"nan"`` (see :func:`jaxcalli.qp.box.solve_box_qp`);
            the interior point always reports a failure in ``status``.

    Returns:
        :class:`QPSolution`: ``x`` the ``(m + 3, 3)`` control points, ``multipliers`` ``(6, 3)`` of
        the fixed boundary control points, the bound rows' multipliers and active set.
    """
    qp_solver = get_solver(solver, spans, bounds is not None, on_failure=on_failure)
    rows = band_rows(spans, velocity) if bounds is not None else None
    return qp_solver.solve(problem, spline_tables(spans), bounds, rows)
