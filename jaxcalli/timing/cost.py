"""The re-segmentation cost ``f(T)``: the optimal value of the minimum-jerk QP for segment durations ``T``.

``T = [T_1, ..., T_{N-1}]`` are the durations between consecutive waypoints (seconds, ``T_i > 0``)
and waypoint ``k`` is reached at ``t_k = T_1 + ... + T_k`` (eq. 55). ``f`` nests the jerk
minimisation: every evaluation solves the QP exactly.

A :class:`SegmentCost` computes ``f`` with one of the QP solvers of :mod:`jaxcalli.qp` (the band
form with a banded Cholesky by default, O(n); any name of :data:`jaxcalli.options.SOLVERS`; with
bounds the interior point or proxsuite).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from .._checks import check_duration_values, check_durations_of, check_problem, float64, float64_problem, require_x64
from ..errors import InputError
from ..objective import MinJerkProblem
from ..options import SOLVERS
from ..qp import QPSolution, QPSolver, banded, get_solver
from ..qp.band_rows import band_rows
from ..qp.bounded_band import lagrangian
from ..qp.solvers import REGISTRY
from ..qp.tip import Tracking, tip_error
from ..spans import spans_for
from ..status import Status

__all__ = [
    "SegmentCost",
    "check_durations",
    "check_solver",
    "solver_pair",
    "durations",
    "segment_cost",
    "segment_cost_for",
    "split_bounds",
    "with_durations",
]


def durations(problem: MinJerkProblem) -> Array:
    """``(N - 1,)`` durations between consecutive waypoints, seconds."""
    return jnp.diff(float64_problem(problem).times)


def with_durations(problem: MinJerkProblem, durations: Array) -> MinJerkProblem:
    """``problem`` with waypoint times ``[0, T_1, T_1 + T_2, ...]`` for ``durations`` ``(N - 1,)``."""
    T = check_durations_of(problem, durations)
    return problem._replace(times=jnp.concatenate([jnp.zeros((1,), T.dtype), jnp.cumsum(T)]))


@dataclasses.dataclass(frozen=True)
class SegmentCost:
    """``f(T)`` of one problem: its QP solved by one :class:`~jaxcalli.qp.QPSolver` at durations ``T``.

    Built inside traced code (it holds arrays); every optimiser, gradient and the batch use it.

    Attributes:
        problem: the problem (its times are replaced by ``T``'s).
        tables: its spline tables (:func:`~jaxcalli.qp.banded.spline_tables`, possibly padded).
        solver: the QP solver (:func:`~jaxcalli.qp.get_solver`).
        bounds, rows: optional :class:`~jaxcalli.bounds.Bounds` and their rows
            (:func:`~jaxcalli.qp.band_rows.band_rows`): ``f`` is then the bounded QP's optimal value.
        segments: optional ``(N - 1,)`` pen-down segment mask
            (:func:`~jaxcalli.timing.tracking.pen_down_segments`, 0 on padded segments): the QP
            is then that of ``J + tracking_weight * P`` (:mod:`jaxcalli.qp.tip`: the term is in the
            minimum-jerk QP itself, so ``f`` is its optimal value and the envelope gradient holds);
            None (default): the minimum-jerk QP alone.
        tracking_weight: ``w`` (1/s, traced: a new weight does not compile again), used with ``segments``.
    """

    problem: MinJerkProblem
    tables: banded.SplineTables
    solver: QPSolver
    bounds: Any = None
    rows: Any = None
    segments: Any = None
    tracking_weight: Any = 0.0

    @property
    def tracked(self) -> bool:
        """Whether the cost carries the tracking term (static: ``segments`` given)."""
        return self.segments is not None

    @property
    def term(self) -> Tracking | None:
        """The QP's tracking term (:class:`~jaxcalli.qp.tip.Tracking`), None without ``segments``."""
        return None if self.segments is None else Tracking(self.segments, jnp.asarray(self.tracking_weight))

    def tracking(self, T: Array, sol: QPSolution) -> Array:
        """``w P`` (m^2) at durations ``T`` and solution ``sol`` (0 without ``segments``): the term's
        part of ``f``."""
        if self.segments is None:
            return jnp.zeros((), T.dtype)
        return self.tracking_weight * tip_error(sol.x, self.timed(T).times, self.tables, self.segments)

    def timed(self, T: Array) -> MinJerkProblem:
        """The problem with waypoint times from durations ``T``."""
        return with_durations(self.problem, T)

    def solve(self, T: Array) -> QPSolution:
        """The QP's solution at durations ``T``."""
        return self.solver.solve(self.timed(T), self.tables, self.bounds, self.rows, tracking=self.term)

    def cost(self, T: Array) -> Array:
        """``f(T)``: the solver's optimal value, NaN where the solve failed."""
        return self.cost_and_solution(T)[0]

    def cost_and_solution(self, T: Array) -> tuple[Array, QPSolution]:
        """``(f(T), the solution it came from)``: for ``jax.value_and_grad(..., has_aux=True)``, one
        solve (with ``segments``, ``f`` is the optimal value of ``J + w P``)."""
        sol = self.solve(T)
        return jnp.where(_solved(sol), sol.value, jnp.nan), sol

    def objective(self, T: Array, sol: QPSolution) -> Array:
        """``f`` at ``sol`` as a sum of squares (:func:`~jaxcalli.qp.banded.objective_at`): accurate to
        rounding relative to ``f``, differentiable through the solve; NaN where the solve failed.
        With ``segments``, ``J + w P``."""
        value = banded.objective_at(self.timed(T), self.tables, sol.x, self.term)
        return jnp.where(_solved(sol), value, jnp.nan)

    def lagrangian(self, T: Array, sol: QPSolution) -> Array:
        """The Lagrangian in ``T`` at the fixed solution ``sol`` (its gradient is ``df/dT``: the envelope
        theorem; with ``segments`` that of ``J + w P``, the QP's objective)."""
        value = lagrangian(self.timed(T), self.tables, self.bounds, self.rows, sol, self.term)
        return jnp.where(_solved(sol), value, jnp.nan)


def _solved(sol: QPSolution) -> Array:
    return jnp.all(sol.status == int(Status.SOLVED))


def segment_cost_for(
    problem: MinJerkProblem, spans: int, solver: str = "banded", bounds: Any = None, velocity: bool = False
) -> SegmentCost:
    """The :class:`SegmentCost` of ``problem`` on its own (unpadded) ``spans``-span spline; ``solver``
    a name of :data:`jaxcalli.options.SOLVERS` (``"auto"``: banded, or the interior point with bounds)."""
    equality, bounded_solver = solver_pair(solver, spans, bounds is not None)
    qp_solver = bounded_solver or equality
    rows = band_rows(spans, velocity) if bounds is not None else None
    return SegmentCost(problem, banded.spline_tables(spans), qp_solver, bounds, rows)


def split_bounds(bounds: Any) -> tuple[Any, bool]:
    """``(Bounds or None, velocity)`` from a :class:`~jaxcalli.bounds.BoundSpec`, ``Bounds`` or None."""
    if bounds is None:
        return None, False
    from ..bounds import Bounds, BoundSpec

    if isinstance(bounds, BoundSpec):
        return (None, False) if bounds.is_empty else (bounds.bounds(), bounds.has_velocity)
    if isinstance(bounds, Bounds):
        finite_v = bool(
            np.any(np.isfinite(np.asarray(bounds.velocity_lower))) or np.any(np.isfinite(np.asarray(bounds.velocity_upper)))
        )
        return bounds, finite_v
    raise InputError(f"bounds must be a jaxcalli.BoundSpec (or Bounds) or None, got {type(bounds).__name__}")


def segment_cost(
    problem: MinJerkProblem, durations: Array, spans: int | None = None, *, bounds: Any = None, solver: str = "banded"
) -> Array:
    """``f(T)``: the optimal minimum-jerk objective (m^2) with segment durations ``T``.

    Differentiable in ``durations`` (and in every field of ``problem``), jittable and vmappable.

    Args:
        problem: waypoints, weights, ``w_g``; its ``times`` only set the default ``spans``.
        durations: ``(N - 1,)`` segment durations in seconds, all positive.
        spans: static span count; default :func:`~jaxcalli.planner.default_spans` of ``N`` and
            ``problem.times[-1]`` (the span count of the problem's own plan).
        bounds: optional :class:`~jaxcalli.bounds.BoundSpec`: ``f`` is then the optimal value of
            the bounded QP (acceleration / thrust / velocity bounds).
        solver: a QP solver name (:data:`jaxcalli.options.SOLVERS`; ``"banded"`` by default; with
            bounds one that takes them, ``"banded"`` meaning the interior point).

    Returns:
        ``()`` ``f(T)``, without any time cost.
    """
    require_x64("segment_cost")
    problem = check_problem(problem, spans)
    spans = spans_for(problem, spans)
    box, velocity = split_bounds(bounds)
    solver = check_solver(solver, spans, box is not None)
    return _cost_jit(problem, check_durations(problem, durations), box, spans, solver, velocity)


def solver_pair(solver: str, spans: int, bounded: bool) -> tuple[QPSolver, QPSolver | None]:
    """The re-timing's two QP solvers for ``solver`` (an :class:`InputError` for a bad name): the
    equality solver of ``f`` (``"banded"`` unless ``solver`` names another equality solver) and,
    with bounds, the bounded one (``solver`` if it takes bounds, else the interior point)."""
    if solver not in SOLVERS:
        raise InputError(f"solver must be one of {SOLVERS}, got {solver!r}")
    takes_bounds = REGISTRY[solver].takes_bounds if solver != "auto" else False
    equality = get_solver("banded" if solver == "auto" or takes_bounds else solver, spans)
    if not bounded:
        return equality, None
    return equality, get_solver(solver if takes_bounds else "interior", spans, True)


def check_solver(solver: str, spans: int, bounded: bool) -> str:
    """The name of the solver of ``f`` that ``solver`` stands for (see :func:`solver_pair`)."""
    equality, bounded_solver = solver_pair(solver, spans, bounded)
    return (bounded_solver or equality).name


def check_durations(problem: MinJerkProblem, durations: Any) -> Array:
    """``durations`` as an array of the ``N - 1`` segment durations of ``problem``, or an
    :class:`~jaxcalli.errors.InputError` saying what they are; their values are checked (finite,
    > 0) when they are concrete, outside ``jit``."""
    T = float64(durations, "durations")
    n = problem.times.shape[0]
    if T.shape != (n - 1,):
        raise InputError(
            f"durations must have shape ({n - 1},), the segment durations between the {n} waypoints, got shape "
            f"{T.shape}; from the waypoint times: jaxcalli.durations(problem) or jnp.diff(times)"
        )
    check_duration_values(T)  # traced (under jit, vmap or grad): the shape is checked, the values cannot be
    return T


@functools.partial(jax.jit, static_argnames=("spans", "solver", "velocity"))
def _cost_jit(problem, T, box, spans, solver, velocity):
    return segment_cost_for(problem, spans, solver, box, velocity).cost(T)
