"""The one interface of the QP solvers, and the one registry of their names.

A solver is a small frozen dataclass (hashable, so it is a static argument under ``jit``) with one
method,

    ``solve(problem, tables, bounds=None, rows=None, tracking=None) -> QPSolution``

that solves the minimum-jerk QP of ``problem`` on the spline ``tables``
(:func:`~jaxcalli.qp.banded.spline_tables`, possibly padded for a batch), with per-axis ``bounds``
(:class:`~jaxcalli.bounds.Bounds`) on the bound ``rows`` (:func:`~jaxcalli.qp.band_rows.band_rows`)
when given, and the predicted-tracking-error term ``w P`` in its objective when ``tracking`` is
given (:class:`~jaxcalli.qp.tip.Tracking`; the band solvers ``"banded"`` and ``"interior"`` take it,
the others raise an :class:`~jaxcalli.errors.InputError`). Every solver returns the same :class:`~jaxcalli.qp.solution.QPSolution`: all ``m_b + 3``
control points, the six boundary multipliers, the bound rows' multipliers in SI units, the active
set, iterations and status. The value and the Lagrangian as functions of the problem are the same
for every solver (:func:`~jaxcalli.qp.banded.objective_at`,
:func:`~jaxcalli.qp.bounded_band.lagrangian`), so they are not methods.

Unbounded versus bounded is the ``bounds`` argument: a bounded solver solves the equality QP too
(no bound rows); an equality solver refuses bounds. The planner, the re-timing cost and the
batch all take a solver from :func:`get_solver`; nothing else chooses one. No solver falls back on
another: a solve that fails says so in ``status`` and the caller decides.

Names (:data:`jaxcalli.options.SOLVERS`): ``"kkt"`` (dense LU of the KKT matrix), ``"elimination"``
(the paper's eq. 38-43), ``"banded"`` (banded Cholesky, O(n), padded tables allowed),
``"interior"`` (bounds: banded interior point in pure JAX, padded tables allowed), ``"proxsuite"``
(bounds: proxsuite on the host, the reference), ``"auto"`` (resolved by :func:`resolve_solver`).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

from .._checks import check_count
from ..bounds import Bounds
from ..errors import InputError
from ..objective import MinJerkProblem, qp_data
from ..options import SOLVERS
from ..spline import DEGREE
from . import banded
from .band_rows import BandRows
from .bounded_band import solve_band_bounded
from .elimination import solve_elimination
from .kkt import solve_kkt
from .solution import QPSolution, nan_unless_solved
from .tip import Tracking

__all__ = ["AUTO_BANDED_ABOVE", "ON_FAILURE", "QPSolver", "REGISTRY", "check_on_failure", "get_solver", "resolve_solver"]

AUTO_BANDED_ABOVE = 100
"""``solver="auto"`` uses the banded Cholesky above this many control points (KKT below)."""


@dataclasses.dataclass(frozen=True)
class QPSolver:
    """The protocol: ``solve(problem, tables, bounds=None, rows=None, tracking=None) -> QPSolution`` (see the module doc).

    Class attributes: ``name``; ``takes_bounds`` (solves the bounded QP); ``pads`` (accepts padded
    spline tables, so a batch of problems of different sizes runs as one program);
    ``takes_tracking`` (solves the QP with the tracking term).
    """

    name: ClassVar[str] = ""
    takes_bounds: ClassVar[bool] = False
    pads: ClassVar[bool] = False
    takes_tracking: ClassVar[bool] = False

    def solve(
        self,
        problem: MinJerkProblem,
        tables: banded.SplineTables,
        bounds: Bounds | None = None,
        rows: BandRows | None = None,
        tracking: Tracking | None = None,
    ) -> QPSolution:
        raise NotImplementedError

    def _refuse_bounds(self, bounds) -> None:
        if bounds is not None:
            raise InputError(f"solver {self.name!r} does not take bounds: use 'interior' or 'proxsuite'")

    def _refuse_tracking(self, tracking) -> None:
        if tracking is not None:
            raise InputError(refuses_tracking(self.name))


def refuses_tracking(name: str) -> str:
    """The message of a solver ``name`` that cannot take the tracking term."""
    return (
        f"solver {name!r} does not take the tracking term (TimingOptions.tracking_weight > 0, "
        "--tracking-weight): use solver 'banded' or 'interior' (or 'auto'), or tracking_weight=0"
    )


def _spans_of(tables: banded.SplineTables) -> int:
    """The static span count of unpadded tables (dense solvers)."""
    return tables.coefficients.shape[0]


@dataclasses.dataclass(frozen=True)
class KKT(QPSolver):
    """The equality QP as one dense LU of its KKT matrix (:mod:`~jaxcalli.qp.kkt`), O(n^3); unpadded tables."""

    name: ClassVar[str] = "kkt"

    def solve(self, problem, tables, bounds=None, rows=None, tracking=None):
        self._refuse_bounds(bounds)
        self._refuse_tracking(tracking)
        return solve_kkt(qp_data(problem, _spans_of(tables)))


@dataclasses.dataclass(frozen=True)
class Elimination(QPSolver):
    """The paper's closed form, eq. 38-43 (:mod:`~jaxcalli.qp.elimination`); unpadded tables."""

    name: ClassVar[str] = "elimination"

    def solve(self, problem, tables, bounds=None, rows=None, tracking=None):
        self._refuse_bounds(bounds)
        self._refuse_tracking(tracking)
        spans = _spans_of(tables)
        return solve_elimination(qp_data(problem, spans), spans)


@dataclasses.dataclass(frozen=True)
class Banded(QPSolver):
    """The equality QP in band form, banded Cholesky, implicit differentiation (:mod:`~jaxcalli.qp.banded`), O(n)."""

    name: ClassVar[str] = "banded"
    pads: ClassVar[bool] = True
    takes_tracking: ClassVar[bool] = True

    def solve(self, problem, tables, bounds=None, rows=None, tracking=None):
        self._refuse_bounds(bounds)
        sol = banded.solve_banded(banded.banded_qp(problem, tables, tracking))
        return sol._replace(multipliers=sol.multipliers[banded.boundary_rows(tables)])


def _bounded_needs_rows(name: str, bounds, rows) -> None:
    if bounds is not None and rows is None:
        raise InputError(f"solver {name!r}: bounds need their rows (jaxcalli.qp.band_rows.band_rows)")


@dataclasses.dataclass(frozen=True)
class Interior(QPSolver):
    """The bounded QP by the banded primal-dual interior-point method in pure JAX
    (:mod:`~jaxcalli.qp.interior`, :mod:`~jaxcalli.qp.bounded_band`); without bounds, the banded solve."""

    name: ClassVar[str] = "interior"
    takes_bounds: ClassVar[bool] = True
    pads: ClassVar[bool] = True
    takes_tracking: ClassVar[bool] = True

    def solve(self, problem, tables, bounds=None, rows=None, tracking=None):
        if bounds is None:
            return Banded().solve(problem, tables, tracking=tracking)
        _bounded_needs_rows(self.name, bounds, rows)
        return nan_unless_solved(solve_band_bounded(problem, tables, bounds, rows, tracking))


@dataclasses.dataclass(frozen=True)
class Proxsuite(QPSolver):
    """The bounded QP by proxsuite on the host, exact derivatives on its active set
    (:mod:`~jaxcalli.qp.bounded`, :mod:`~jaxcalli.qp.box`); unpadded tables; the reference.

    ``on_failure``: ``"nan"`` (a failed solve returns NaN and says so in ``status``) or ``"raise"``
    (it raises from the host callback).
    """

    name: ClassVar[str] = "proxsuite"
    takes_bounds: ClassVar[bool] = True
    on_failure: str = "nan"

    def solve(self, problem, tables, bounds=None, rows=None, tracking=None):
        from .bounded import solve_bounded

        self._refuse_tracking(tracking)
        if bounds is None:
            return KKT().solve(problem, tables)
        spans = _spans_of(tables)
        _bounded_needs_rows(self.name, bounds, rows)
        velocity = rows.coef.shape[0] > spans - 1
        return solve_bounded(problem, bounds, spans, velocity, self.on_failure)


REGISTRY: dict[str, type[QPSolver]] = {cls.name: cls for cls in (KKT, Elimination, Banded, Interior, Proxsuite)}
"""Solver name -> class; with ``"auto"`` these are :data:`jaxcalli.options.SOLVERS`."""

assert set(REGISTRY) | {"auto"} == set(SOLVERS), "options.SOLVERS and the registry must name the same solvers"


def resolve_solver(solver: str, spans: int, bounded: bool = False) -> str:
    """The solver name that ``solver`` stands for with ``spans`` spans (``"auto"`` resolved), or :class:`InputError`.

    ``"auto"``: ``"interior"`` with bounds; else ``"kkt"`` up to :data:`AUTO_BANDED_ABOVE` control
    points and ``"banded"`` above.
    """
    if solver not in SOLVERS:
        raise InputError(f"solver must be one of {SOLVERS}, got {solver!r}")
    if solver == "auto":
        if bounded:
            return Interior.name
        return KKT.name if spans + DEGREE <= AUTO_BANDED_ABOVE else Banded.name
    if bounded and not REGISTRY[solver].takes_bounds:
        bounded_names = ("auto",) + tuple(n for n, c in REGISTRY.items() if c.takes_bounds)
        raise InputError(f"solver {solver!r} does not take bounds: use one of {bounded_names}")
    return solver


ON_FAILURE = ("raise", "nan")
"""What a failed bounded solve does: raise on the host, or return NaNs (its ``status`` says why)."""


def check_on_failure(on_failure: str) -> str:
    """``on_failure``, or an :class:`InputError` unless it is one of :data:`ON_FAILURE`."""
    if on_failure not in ON_FAILURE:
        raise InputError(f"on_failure must be one of {ON_FAILURE}, got {on_failure!r}")
    return on_failure


def get_solver(solver: str, spans: int, bounded: bool = False, *, on_failure: str = "nan") -> QPSolver:
    """The :class:`QPSolver` that ``solver`` names (see :func:`resolve_solver`); ``on_failure`` (checked
    for every solver) is proxsuite's: the interior point returns NaNs on failure."""
    name = resolve_solver(solver, check_count(spans, "spans", 1), bounded)
    check_on_failure(on_failure)
    if name == Proxsuite.name:
        return Proxsuite(on_failure)
    return REGISTRY[name]()
