"""A solved minimum-jerk problem as a :class:`~jaxcalli.trajectory.Trajectory`: the file's
``problem`` block, its ``stats`` and the pen intervals (host work only), and the warning when
bounds distort the writing. Shared by :func:`jaxcalli.plan_waypoints` and the pipeline's batched
path, so that both write the same file."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from .bounds import BoundSpec, verify_bounds
from .objective import MinJerkProblem
from .qp import QPSolution
from .spline import DEGREE, Spline
from .stats import solution_stats
from .trajectory import Trajectory, contact_intervals

__all__ = ["BOUNDED_FIT_WARNING_M", "MinJerkSolution", "assemble_trajectory", "min_jerk_solution", "warn_bounded_fit"]


class MinJerkSolution(NamedTuple):
    """Result of a minimum-jerk solve (a pytree; fields may carry a batch axis).

    Attributes:
        spline: the optimal spline (control points ``(m + 3, 3)`` m, duration s).
        value: ``()`` optimal objective ``J = w_g * jerk + fit`` (m^2).
        jerk_cost: ``()`` jerk integral ``integral |S'''|^2 dt`` (m^2/s^5).
        fit_cost: ``()`` weighted fit ``sum_k w_k |S(t_k) - d_k|^2`` (m^2).
        multipliers: ``(6, 3)`` Lagrange multipliers of the six fixed boundary control points.
        bound_multipliers: ``(r, 3)`` multipliers of the bound rows in SI units (m^2 per m/s^2,
            or per m/s), > 0 at an upper bound, < 0 at a lower one; ``(0, 3)`` without bounds.
        active: ``(r, 3)`` int8, +1 / -1 / 0 (upper, lower, inactive).
        iterations: ``(3,)`` iterations of the QP solver per axis (0 for a direct solve).
        status: ``(3,)`` :class:`~jaxcalli.status.Status` codes per axis.
    """

    spline: Spline
    value: Array
    jerk_cost: Array
    fit_cost: Array
    multipliers: Array
    bound_multipliers: Array
    active: Array
    iterations: Array
    status: Array


def min_jerk_solution(qp_solution: QPSolution, spans: int, duration, jerk_cost, fit_cost) -> MinJerkSolution:
    """The :class:`MinJerkSolution` of one problem from its (possibly padded) :class:`~jaxcalli.qp.QPSolution`
    (the one place where it is assembled): the first ``spans + 3`` control points, ``duration`` s, and
    the two cost terms (m^2/s^5 and m^2, computed with the solve); ``value`` is the solver's.
    Host or traced arrays alike."""
    n = spans + DEGREE
    return MinJerkSolution(
        spline=Spline(control_points=_first(qp_solution.x, n), duration=jnp.asarray(duration)),
        value=jnp.asarray(qp_solution.value),
        jerk_cost=jnp.asarray(jerk_cost),
        fit_cost=jnp.asarray(fit_cost),
        multipliers=jnp.asarray(qp_solution.multipliers),
        bound_multipliers=jnp.asarray(qp_solution.bound_multipliers),
        active=jnp.asarray(qp_solution.active),
        iterations=jnp.asarray(qp_solution.iterations),
        status=jnp.asarray(qp_solution.status),
    )


def _problem_block(problem: MinJerkProblem, spans: int, flags: np.ndarray, spec: BoundSpec | None) -> dict:
    return {
        "w_g": float(problem.w_g),
        "spans": spans,
        "waypoints": {
            "t": np.asarray(problem.times).tolist(),
            "p": np.asarray(problem.waypoints).tolist(),
            "w": np.asarray(problem.weights).tolist(),
            "pen_down": flags.tolist(),
        },
        "boundary": "rest",
        "bounds": None if spec is None else spec.to_dict(),
    }


BOUNDED_FIT_WARNING_M = 0.008
"""A bounded plan whose pen-down waypoints lie further than this from the trajectory (m) warns
(:class:`~jaxcalli.errors.BoundsFitWarning`); the pipeline's check refuses such plans outright
(``PathOptions.ink_tolerance``, the same 8 mm by default)."""


def warn_bounded_fit(traj: Trajectory, name: str) -> None:
    import warnings

    from .errors import BoundsFitWarning

    fit = traj.stats.get("fit_max_pen_down_m")
    if fit is not None and fit > BOUNDED_FIT_WARNING_M:
        warnings.warn(
            f"{name or 'plan'}: the bounds pull a pen-down waypoint {1e3 * fit:.1f} mm off the trajectory "
            f"(more than {1e3 * BOUNDED_FIT_WARNING_M:g} mm): the writing will be distorted; allow more time "
            "(slower times, or a longer total time) or looser bounds",
            BoundsFitWarning,
            stacklevel=3,
        )


def assemble_trajectory(
    problem: MinJerkProblem,
    spans: int,
    solution: MinJerkSolution,
    pen_down: np.ndarray,
    *,
    name: str,
    board_z: float,
    strokes,
    solver: str,
    segment: dict,
    resegment: dict | None = None,
    bounds: BoundSpec | None = None,
) -> Trajectory:
    """The :class:`Trajectory` of a solved problem, its file's ``problem`` block and ``stats`` (host work only).

    ``segment`` is ``{"segment_cost": f, "segment_cost_grad": [...]}`` at the problem's times
    (:func:`jaxcalli.timing.segment_stats`, or a batched plan's own); ``resegment`` the block of
    :func:`jaxcalli.stats.resegment_stats`. Used by :func:`plan_waypoints` and by the pipeline's
    batched path, so that both write the same file.
    """
    stats = solution_stats(solution, problem, pen_down)
    stats["solver"] = solver
    stats.update(segment)
    if resegment is not None:
        stats["resegment"] = resegment
    if bounds is not None:
        stats["bounds"] = verify_bounds(solution.spline, bounds)
        stats["bounds"]["active_rows"] = int(np.count_nonzero(np.asarray(solution.active)))
        stats["bounds"]["qp_iterations"] = np.asarray(solution.iterations).tolist()
    return Trajectory(
        spline=solution.spline,
        name=str(name),
        board_z=float(board_z),
        problem=_problem_block(problem, spans, pen_down, bounds),
        pen=contact_intervals(solution.spline, board_z),
        strokes=strokes,
        stats=stats,
    )


def _first(x, n: int):
    """``x[:n]`` as a JAX array; a numpy array is sliced on the host and put on the device (an eager
    slice, or ``jnp.asarray``, of a new size compiles a small program for every character)."""
    return jax.device_put(x[:n]) if isinstance(x, np.ndarray) else jnp.asarray(x)[:n]
