"""The re-segmentation cost ``f(T)``: the optimal value of the minimum-jerk QP for segment durations ``T``.

``T = [T_1, ..., T_{N-1}]`` are the durations between consecutive waypoints (seconds, ``T_i > 0``)
and waypoint ``k`` is reached at ``t_k = T_1 + ... + T_k`` (eq. 55). ``f`` nests the jerk
minimisation: every evaluation solves the QP exactly.

A :class:`Backend` says how ``f`` is computed: the band form with a banded Cholesky
(``solver="banded"``, default, O(n)), the dense KKT system (``"kkt"``), or, with bounds, the
bounded QP by proxsuite (:mod:`jaxcalli.qp.bounded`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from .._checks import require_x64
from ..errors import InputError
from ..objective import MinJerkProblem, min_jerk_objective, qp_data
from ..qp import banded
from ..qp.kkt import qp_value, solve_kkt
from ..spans import spans_for
from ..spline import Spline

__all__ = ["Backend", "SOLVERS", "backend_for", "check_durations", "banded_backend", "durations", "segment_cost", "split_bounds", "with_durations"]

SOLVERS = ("banded", "kkt")
"""Equality solvers of ``f`` (the bounded QP replaces them when bounds are given)."""


def durations(problem: MinJerkProblem) -> Array:
    """``(N - 1,)`` durations between consecutive waypoints, seconds."""
    return jnp.diff(problem.times)


def with_durations(problem: MinJerkProblem, durations: Array) -> MinJerkProblem:
    """``problem`` with waypoint times ``[0, T_1, T_1 + T_2, ...]`` for ``durations`` ``(N - 1,)``."""
    T = jnp.asarray(durations)
    return problem._replace(times=jnp.concatenate([jnp.zeros((1,), T.dtype), jnp.cumsum(T)]))


class Backend(NamedTuple):
    """How ``f(T)`` is computed for one problem.

    ``build(T) -> data`` and ``solve(data) -> solution`` (fields ``x``, ``value``) give the QP's
    optimum; ``value_at(data, x)`` is the objective (or Lagrangian, with bounds) at a given ``x``,
    for the envelope formula of :mod:`~jaxcalli.timing.gradients`. ``objective(T, solution)`` is
    ``f`` at a solution evaluated as a sum of squares (accurate to rounding relative to ``f``;
    differentiable through the solve) and ``lagrangian(T, solution)`` the Lagrangian as a function
    of ``T`` at a fixed solution, whose gradient is ``df/dT`` (envelope theorem); the L-BFGS
    optimiser uses these two.
    """

    build: Callable[[Array], Any]
    solve: Callable[[Any], Any]
    value_at: Callable[[Any, Any], Array]
    objective: Callable[[Array, Any], Array]
    lagrangian: Callable[[Array, Any], Array]

    def cost(self, T: Array) -> Array:
        """``f(T)`` (the solver's own value)."""
        return self.solve(self.build(T)).value


def backend_for(
    problem: MinJerkProblem,
    spans: int,
    solver: str = "banded",
    bounds: Any = None,
    velocity: bool = False,
    on_failure: str = "raise",
    bounded_solver: str = "interior",
) -> Backend:
    """The :class:`Backend` for ``problem`` with ``spans`` spans.

    With ``bounds`` (a :class:`~jaxcalli.bounds.Bounds`), the bounded QP replaces either solver
    (``velocity`` adds the velocity rows): ``bounded_solver="interior"`` (the banded interior-point
    method, pure JAX) or ``"proxsuite"`` (on the host); the envelope formula then uses its
    Lagrangian (bound multipliers included). A failed bounded solve gives ``f = NaN`` with
    ``on_failure="nan"`` (the line search rejects the trial step) and raises with ``"raise"``
    (proxsuite; the interior-point method always returns NaN).
    """
    if bounds is not None:
        if bounded_solver == "interior":
            return _interior_backend(problem, spans, bounds, velocity)
        return _bounded_backend(problem, spans, bounds, velocity, on_failure)
    if solver == "banded":
        return banded_backend(problem, banded.spline_tables(spans))
    if solver == "kkt":
        def objective(T, sol):
            timed = with_durations(problem, T)
            return min_jerk_objective(Spline(sol.x, timed.duration), timed)

        return Backend(lambda T: qp_data(with_durations(problem, T), spans), solve_kkt, qp_value, objective, objective)
    raise InputError(f"solver must be one of {SOLVERS}, got {solver!r}")


def banded_backend(problem: MinJerkProblem, tables: banded.SplineTables) -> Backend:
    """The banded :class:`Backend` for ``problem`` and its (possibly padded) spline tables."""

    def objective(T, sol):
        return banded.objective_at(with_durations(problem, T), tables, sol.x)

    return Backend(lambda T: banded.banded_qp(with_durations(problem, T), tables), banded.solve_banded, banded.value_at,
                   objective, objective)


class _InteriorSolution(NamedTuple):
    x: tuple[Array, Array]  # (n, 3) control points and (r, 3) unit-row multipliers, for the Lagrangian
    value: Array  # f as a sum of squares, NaN if the solve failed


def _interior_backend(problem, spans, bounds, velocity) -> Backend:
    from ..qp.bounded_band import band_bounded_qp, lagrangian_at
    from ..qp.interior import band_rows, solve_interior
    from ..status import Status

    tables = banded.spline_tables(spans)
    rows = band_rows(spans, velocity)

    def build(T):
        timed = with_durations(problem, T)
        return timed, band_bounded_qp(timed, bounds, spans, velocity)

    def solve(built):
        timed, qp = built
        sol = solve_interior(qp.data, rows, qp.lower, qp.upper)
        ok = jnp.all(sol.status == int(Status.SOLVED))
        value = jnp.where(ok, banded.objective_at(timed, tables, sol.x), jnp.nan)
        return _InteriorSolution((sol.x, sol.z), value)

    def lagrangian(T, sol):
        return lagrangian_at(with_durations(problem, T), bounds, spans, velocity, *sol.x)

    return Backend(
        build,
        solve,
        lambda built, xz: lagrangian_at(built[0], bounds, spans, velocity, *xz),
        lambda T, sol: banded.objective_at(with_durations(problem, T), tables, sol.x[0]) + 0.0 * sol.value,
        lagrangian,
    )


class _BoundedSolution(NamedTuple):
    x: tuple[Array, Array]  # free control points and scaled multipliers, for the Lagrangian
    value: Array


def _bounded_backend(problem, spans, bounds, velocity, on_failure) -> Backend:
    from ..qp.bounded import bounded_qp_data, lagrangian, problem_key
    from ..qp.box import solve_box_qp

    key = problem_key(problem, bounds)

    def solve(p):
        scaled = bounded_qp_data(p, bounds, spans, velocity)
        sol = solve_box_qp(scaled.qp, key=key, on_failure=on_failure)
        return _BoundedSolution(x=(sol.x, sol.bound_multipliers), value=scaled.sigma * sol.value + scaled.const)

    def value_at(p, xz):
        return lagrangian(p, bounds, spans, velocity, xz[0], xz[1])

    return Backend(
        lambda T: with_durations(problem, T),
        solve,
        value_at,
        lambda T, sol: sol.value,
        lambda T, sol: value_at(with_durations(problem, T), sol.x),
    )


def split_bounds(bounds: Any) -> tuple[Any, bool]:
    """``(Bounds or None, velocity)`` from a :class:`~jaxcalli.bounds.BoundSpec`, ``Bounds`` or None."""
    if bounds is None:
        return None, False
    from ..bounds import Bounds, BoundSpec

    if isinstance(bounds, BoundSpec):
        return (None, False) if bounds.is_empty else (bounds.bounds(), bounds.has_velocity)
    if isinstance(bounds, Bounds):
        finite_v = bool(np.any(np.isfinite(np.asarray(bounds.velocity_lower))) or np.any(np.isfinite(np.asarray(bounds.velocity_upper))))
        return bounds, finite_v
    raise InputError(f"bounds must be a jaxcalli.BoundSpec (or Bounds) or None, got {type(bounds).__name__}")


def segment_cost(
    problem: MinJerkProblem,
    durations: Array,
    spans: int | None = None,
    *,
    bounds: Any = None,
    solver: str = "banded",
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
        solver: ``"banded"`` or ``"kkt"`` (ignored with bounds).

    Returns:
        ``()`` ``f(T)``, without any time cost.
    """
    require_x64("segment_cost")
    spans = spans_for(problem, spans)
    box, velocity = split_bounds(bounds)
    if solver not in SOLVERS:
        raise InputError(f"solver must be one of {SOLVERS}, got {solver!r}")
    return _cost_jit(problem, check_durations(problem, durations), box, spans, solver, velocity)


def check_durations(problem: MinJerkProblem, durations: Any) -> Array:
    """``durations`` as an array of the ``N - 1`` segment durations of ``problem``, or an
    :class:`~jaxcalli.errors.InputError` saying what they are; their values are checked (finite,
    > 0) when they are concrete, outside ``jit``."""
    T = jnp.asarray(durations)
    n = problem.times.shape[0]
    if T.shape != (n - 1,):
        raise InputError(
            f"durations must have shape ({n - 1},), the segment durations between the {n} waypoints, got shape "
            f"{T.shape}; from the waypoint times: jaxcalli.durations(problem) or jnp.diff(times)"
        )
    try:
        values = np.asarray(T)
    except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
        return T  # traced (under jit, vmap or grad): the shape is checked, the values cannot be
    if not (np.all(np.isfinite(values)) and np.all(values > 0)):
        raise InputError(f"durations must be finite and > 0 (seconds), got min {values.min():.4g}")
    return T


@functools.partial(jax.jit, static_argnames=("spans", "solver", "velocity"))
def _cost_jit(problem, T, box, spans, solver, velocity):
    return backend_for(problem, spans, solver, box, velocity).cost(T)
