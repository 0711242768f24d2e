"""The figures in a trajectory file's ``stats``: fit, jerk, peak speed and acceleration, re-timing.

Every key is named with its unit (``_m``, ``_m_per_s2``, ...); ``docs/`` lists them all.
"""

from __future__ import annotations

import functools

import jax
import numpy as np

from ._numbers import power_of_two
from .objective import MinJerkProblem
from .options import TimingOptions
from .samples import span_samples
from .spline import DEGREE, Spline, evaluate_numpy
from .status import Status

__all__ = ["bounds_summary", "resegment_stats", "solution_stats"]

#: a bound counts as active where the peak reaches it to this relative tolerance
ACTIVE_RTOL = 1e-6


def _dense_samples(spline: Spline, problem: MinJerkProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Velocity and acceleration ``(3, K)`` at 33 points a span (:func:`~jaxcalli.samples.span_samples`),
    and the waypoint residuals ``(N,)`` (host, no compilation)."""
    c, T = np.asarray(spline.control_points), float(spline.duration)
    residual = np.linalg.norm(evaluate_numpy(c, T, np.asarray(problem.times)) - np.asarray(problem.waypoints), axis=1)
    return *span_samples(spline, 32, (1, 2)), residual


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
        "peak_speed_m_per_s": float(np.sqrt(np.max(np.sum(v * v, axis=0)))),
        "peak_acceleration_m_per_s2": np.maximum(a.max(axis=1), -a.min(axis=1)).tolist(),
        "peak_acceleration_norm_m_per_s2": float(np.sqrt(np.max(np.sum(a * a, axis=0)))),
        "dense_samples": int(v.shape[1]),
    }
    if pen_down.any():
        stats["fit_max_pen_down_m"] = float(residual[pen_down].max())
    return stats


def resegment_stats(result, options: TimingOptions, initial_duration: float) -> dict:
    """The ``stats.resegment`` block of a trajectory file.

    ``kkt_residual`` is :func:`jaxcalli.timing.kkt_residual` at the final durations (relative; 0
    exactly at a constrained optimum), whatever stopped the optimiser.
    """
    durations, grad = np.asarray(result.durations), np.asarray(result.grad)
    k_T = options.k_T if options.mode == "free" else 0.0
    residual = _padded_kkt_residual(durations, grad, options.mode, options.min_segment_time, k_T)
    tracking = {}
    if float(options.tracking_weight) > 0:  # files of weight 0 stay as they were
        tracking = {"tracking_weight_per_s": float(options.tracking_weight), "tracking_term": float(result.tracking)}
    return tracking | {
        "mode": options.mode,
        "method": options.method,
        "start": options.start,
        "gradient": options.gradient,
        "k_T_m2_per_s": options.k_T if options.mode == "free" else None,
        "iterations": int(result.iterations),
        "status": Status.describe(result.status),
        "evaluations": int(result.evaluations),
        "kkt_residual": float(residual),
        "initial_duration_s": float(initial_duration),
        "initial_segment_cost": float(result.initial_value),
    }


def _axis_summary(name: str, low: float, high: float, lo: float | None, hi: float | None, unit: str) -> tuple[str, bool]:
    """``|x''| 0.100 of 0.1 m/s² (active)`` for one axis: its peak next to its bound; and whether the bound is active."""
    peak = max(abs(low), abs(high))
    if lo is None and hi is None:
        return f"|{name}| {peak:.3f} {unit} (no bound)", False
    reached = [b for b, v in ((lo, low), (hi, high)) if b is not None and abs(v) >= abs(b) * (1 - ACTIVE_RTOL)]
    active = " (active)" if reached else ""
    if lo is not None and hi is not None and lo == -hi:
        return f"|{name}| {peak:.3f} of {hi:g} {unit}{active}", bool(reached)
    box = f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
    return f"{name} {low:.3f} to {high:.3f} within {box} {unit}{active}", bool(reached)


def bounds_summary(stats: dict, bounds: dict | None) -> str | None:
    """The per-axis peaks of a bounded plan next to its bounds, and which are active (one line), or None.

    Args:
        stats: a trajectory file's ``stats`` (its ``bounds`` block: ``acceleration_range_m_per_s2``,
            ``peak_speed_m_per_s``, ``active_rows``).
        bounds: its ``problem.bounds`` (the effective per-axis boxes, m/s² and m/s).
    """
    checked = stats.get("bounds") if isinstance(stats, dict) else None
    if not bounds or not checked:
        return None
    parts, active = [], []
    (low, high), acceleration = checked["acceleration_range_m_per_s2"], bounds["acceleration"]
    for axis, name in enumerate(("x''", "y''", "z''")):
        text, on = _axis_summary(name, low[axis], high[axis], acceleration["lower"][axis], acceleration["upper"][axis], "m/s²")
        parts.append(text)
        active += [name] if on else []
    velocity = bounds.get("velocity")
    if velocity:
        for axis, name in enumerate(("x'", "y'", "z'")):
            peak = checked["peak_speed_m_per_s"][axis]
            text, on = _axis_summary(name, -peak, peak, velocity["lower"][axis], velocity["upper"][axis], "m/s")
            parts.append(text)
            active += [name] if on else []
    thrust = bounds.get("thrust")
    if thrust and thrust.get("max_N") is not None:
        parts.append(f"thrust {checked['min_thrust_N']:.2f} to {checked['peak_thrust_N']:.2f} N")
    rows = checked.get("active_rows", 0)
    which = (
        f"active: {', '.join(active)} ({rows} rows of the QP at a bound)" if active else f"none active ({rows} rows at a bound)"
    )
    return f"bounds: peak {', '.join(parts)}; {which}"


def _padded_kkt_residual(durations: np.ndarray, grad: np.ndarray, mode: str, t_min: float, k_T: float) -> float:
    """:func:`jaxcalli.timing.kkt_residual` of ``(S,)`` durations and gradient, padded to the next
    power of two (masked) and jitted: one compiled program per power of two, where the eager call
    compiled about ten small programs for every character's own size (a batch run of the KanjiVG
    set compiles per character what it cannot share)."""
    n = durations.shape[0]
    pad = power_of_two(n) - n
    mask = np.arange(n + pad) < n
    padded = (np.pad(durations, (0, pad)), np.pad(grad, (0, pad)), mask)
    return float(_kkt_jit(*padded, mode, t_min, k_T))


@functools.partial(jax.jit, static_argnames=("mode",))
def _kkt_jit(durations, grad, mask, mode, t_min, k_T):
    from .timing import kkt_residual

    return kkt_residual(durations, grad, mask, mode, t_min, k_T)
