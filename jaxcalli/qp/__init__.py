"""QP solves of the minimum-jerk problem: one entry, :func:`solve`, and one solution type.

Solvers (``solver=``):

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

They agree to 1e-10 (tests/test_qp.py). :mod:`~jaxcalli.qp.feasibility` says when bounds can be
met at all (the shortest total time).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from ..bounds import Bounds
from ..errors import InputError
from ..objective import MinJerkProblem, boundary_indices, qp_data
from ..spline import DEGREE
from .banded import banded_qp, solve_banded, spline_tables
from .bounded import solve_bounded
from .bounded_band import solve_band_bounded
from .elimination import solve_elimination
from .kkt import solve_kkt
from .solution import QPSolution

__all__ = ["AUTO_BANDED_ABOVE", "QPSolution", "SOLVERS", "resolve_solver", "solve"]

SOLVERS = ("auto", "kkt", "elimination", "banded", "interior", "proxsuite")
EQUALITY_SOLVERS = ("kkt", "elimination", "banded")
BOUNDED_SOLVERS = ("interior", "proxsuite")

AUTO_BANDED_ABOVE = 100
"""``solver="auto"`` uses the banded Cholesky above this many control points (KKT below)."""


def resolve_solver(solver: str, spans: int, bounded: bool = False) -> str:
    """The solver that ``solver`` names for ``spans`` spans (``"auto"`` resolved), or :class:`InputError`."""
    if solver not in SOLVERS:
        raise InputError(f"solver must be one of {SOLVERS}, got {solver!r}")
    if bounded:
        if solver == "auto":
            return BOUNDED_SOLVERS[0]
        if solver not in BOUNDED_SOLVERS:
            raise InputError(f"solver {solver!r} does not take bounds: use one of {('auto',) + BOUNDED_SOLVERS}")
        return solver
    if solver == "auto":
        return "kkt" if spans + DEGREE <= AUTO_BANDED_ABOVE else "banded"
    if solver not in EQUALITY_SOLVERS:
        raise InputError(f"solver {solver!r} needs bounds; without bounds use one of {('auto',) + EQUALITY_SOLVERS}")
    return solver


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
        solver: see the module doc.
        bounds: optional per-axis boxes (:meth:`jaxcalli.BoundSpec.bounds`); ``±inf`` for none.
        velocity: static: with ``bounds``, add the velocity rows ``K s`` (else velocity bounds are ignored).
        on_failure: with bounds, ``"raise"`` or ``"nan"`` (see :func:`jaxcalli.qp.box.solve_box_qp`).

    Returns:
        :class:`QPSolution`: ``x`` the ``(m + 3, 3)`` control points, ``multipliers`` ``(6, 3)`` of
        the fixed boundary control points, the bound rows' multipliers and active set.
    """
    name = resolve_solver(solver, spans, bounds is not None)
    if name == "proxsuite":
        return solve_bounded(problem, bounds, spans, velocity, on_failure)
    if name == "interior":
        return solve_band_bounded(problem, bounds, spans, velocity)
    if name == "banded":
        sol = solve_banded(banded_qp(problem, spline_tables(spans)))
        fixed, _ = boundary_indices(spans)
        return sol._replace(multipliers=sol.multipliers[jnp.asarray(fixed)])
    data = qp_data(problem, spans)
    return solve_kkt(data) if name == "kkt" else solve_elimination(data, spans)
