"""The figures in a trajectory file's ``stats``: fit, jerk, peak speed and acceleration, re-timing.

Every key is named with its unit (``_m``, ``_m_per_s2``, ...); ``docs/`` lists them all.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .objective import MinJerkProblem
from .options import TimingOptions
from .spline import DEGREE, Spline, evaluate_numpy
from .status import Status

__all__ = ["resegment_stats", "solution_stats"]


def _dense_samples(spline: Spline, problem: MinJerkProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Velocity and acceleration at 32 samples a span, and the waypoint residuals (host, no compilation)."""
    c, T = np.asarray(spline.control_points), float(spline.duration)
    t = np.linspace(0.0, T, 32 * spline.spans + 1)
    residual = np.linalg.norm(evaluate_numpy(c, T, np.asarray(problem.times)) - np.asarray(problem.waypoints), axis=1)
    return evaluate_numpy(c, T, t, 1), evaluate_numpy(c, T, t, 2), residual


def solution_stats(solution, problem: MinJerkProblem, pen_down: np.ndarray) -> dict:
    """The fit, jerk, peak speed and acceleration figures of a trajectory file's ``stats``."""
    spline = solution.spline
    v, a, residual = (np.asarray(x) for x in _dense_samples(spline, problem))
    stats = {
        "duration_s": float(spline.duration),
        "spans": spline.spans,
        "control_points": spline.spans + DEGREE,
        "waypoints": int(problem.times.shape[0]),
        "objective_m2": float(solution.value),
        "jerk_cost_m2_per_s5": float(solution.jerk_cost),
        "fit_cost_m2": float(solution.fit_cost),
        "fit_rms_m": float(np.sqrt(np.mean(residual**2))),
        "fit_max_m": float(residual.max()),
        "peak_speed_m_per_s": float(np.linalg.norm(v, axis=1).max()),
        "peak_acceleration_m_per_s2": np.abs(a).max(axis=0).tolist(),
        "peak_acceleration_norm_m_per_s2": float(np.linalg.norm(a, axis=1).max()),
        "dense_samples": int(v.shape[0]),
    }
    if pen_down.any():
        stats["fit_max_pen_down_m"] = float(residual[pen_down].max())
    return stats


def resegment_stats(result, options: TimingOptions, initial_duration: float) -> dict:
    """The ``stats.resegment`` block of a trajectory file.

    ``kkt_residual`` is :func:`jaxcalli.timing.kkt_residual` at the final durations (relative; 0
    exactly at a constrained optimum), whatever stopped the optimiser.
    """
    from .timing import kkt_residual

    durations, grad = np.asarray(result.durations), np.asarray(result.grad)
    k_T = options.k_T if options.mode == "free" else 0.0
    residual = kkt_residual(
        jnp.asarray(durations), jnp.asarray(grad), jnp.ones(durations.shape, bool), options.mode, options.min_segment_time, k_T
    )
    return {
        "mode": options.mode,
        "method": options.method,
        "gradient": options.gradient,
        "k_T_m2_per_s": options.k_T if options.mode == "free" else None,
        "iterations": int(result.iterations),
        "status": Status.describe(result.status),
        "evaluations": int(result.evaluations),
        "kkt_residual": float(residual),
        "initial_duration_s": float(initial_duration),
        "initial_segment_cost": float(result.initial_value),
    }
