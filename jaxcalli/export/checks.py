"""Checks on every export before anything is written: the output read back and compared with the spline.

Each check reads the bytes that would be written the way their consumer does (the Crazyflie CSV
with ``numpy.loadtxt`` as Crazyswarm2, the setpoint CSV, the ``.skyc`` ZIP and its JSON with
Bezier evaluation), then verifies: every number finite, every duration > 0, the total duration
equal to the trajectory's (to 1e-9 s per second), and the curve within ``limit`` of
``scipy.interpolate.BSpline`` of the trajectory placed in the world, on a dense grid. They
return the largest deviation for the log, or raise :class:`ExportCheckError`.
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import numpy as np

from ..errors import JaxcalliError
from .crazyflie import read_csv_pieces
from .pieces import evaluate_pieces
from .placement import Pose
from .setpoints import COLUMNS, to_frame
from .skyc import read_skyc_points

__all__ = ["ExportCheckError", "check_crazyflie", "check_setpoints", "check_skyc", "world_spline"]

_DENSE = 20  # samples per span of the trajectory (at least)


class ExportCheckError(JaxcalliError):
    """An export failed its read-back check (a bug, or numbers that a format cannot hold)."""


def world_spline(trajectory, pose: Pose):
    """The trajectory placed by ``pose``, as ``scipy.interpolate.BSpline`` (an affine map of the control points)."""
    from scipy.interpolate import BSpline

    return BSpline(trajectory.knots, pose.points(trajectory.control_points), 3)


def _dense_times(t0: float, t1: float, spans: int) -> np.ndarray:
    return np.linspace(t0, t1, max(4001, _DENSE * spans + 1))


def _durations_ok(what: str, durations: np.ndarray, expected: float) -> None:
    if not np.all(np.isfinite(durations)) or np.any(durations <= 0):
        raise ExportCheckError(f"{what}: a duration is not a positive finite number")
    total = float(np.sum(durations))
    if abs(total - expected) > 1e-9 * max(1.0, expected):
        raise ExportCheckError(f"{what}: durations add up to {total!r} s, the trajectory lasts {expected!r} s")


def _within(what: str, deviation: float, limit: float, unit: str = "m") -> float:
    if not deviation <= limit:
        raise ExportCheckError(
            f"{what}: read back, it deviates {deviation:.3g} {unit} from the trajectory (at most {limit:.3g} {unit} expected)"
        )
    return deviation


def _horner32(pieces, t: np.ndarray) -> np.ndarray:
    """Positions ``(K, 3)`` as the firmware evaluates them: float32 coefficients, float32 local time, Horner."""
    index = np.clip(np.searchsorted(pieces.starts, t, side="left") - 1, 0, pieces.count - 1)
    tau = (t - pieces.starts[index]).astype(np.float32)
    c = pieces.coefficients.astype(np.float32)[index]  # (K, 3, 8)
    out = np.zeros((t.shape[0], 3), dtype=np.float32)
    for k in range(c.shape[-1] - 1, -1, -1):
        out = out * tau[:, None] + c[:, :, k]
    return out.astype(np.float64)


def check_crazyflie(what: str, text: str, reference, t0: float, t1: float, limit: float, limit32: float) -> tuple[float, float]:
    """Check a Crazyflie CSV covering ``[t0, t1]`` of the world ``reference`` spline.

    Returns the deviation (m) of the file's numbers (within ``limit``) and of their float32
    evaluation, as uploaded to and evaluated by the firmware (within ``limit32``).
    """
    pieces = read_csv_pieces(text)
    if not np.all(np.isfinite(pieces.coefficients)):
        raise ExportCheckError(f"{what}: a coefficient is not finite")
    _durations_ok(what, pieces.durations, t1 - t0)
    t = _dense_times(t0, t1, len(reference.t) - 7)
    local = np.clip(t - t0, 0.0, pieces.duration)
    expected = reference(t)
    deviation = float(np.max(np.linalg.norm(evaluate_pieces(pieces, local) - expected, axis=1)))
    deviation32 = float(np.max(np.linalg.norm(_horner32(pieces, local) - expected, axis=1)))
    return _within(what, deviation, limit), _within(f"{what} (float32)", deviation32, limit32)


def check_setpoints(what: str, text: str, reference, duration: float, frame: str, limit: float) -> float:
    """Check a setpoint CSV against the world ``reference`` spline; the largest deviation of p, v, a."""
    table = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)
    if table.shape[1] != len(COLUMNS) or not np.all(np.isfinite(table)):
        raise ExportCheckError(f"{what}: expected {len(COLUMNS)} finite columns")
    t = table[:, 0]
    if t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise ExportCheckError(f"{what}: times must start at 0 and increase")
    _durations_ok(what, np.diff(t), duration)
    deviation = 0.0
    for order, columns in ((0, slice(1, 4)), (1, slice(4, 7)), (2, slice(7, 10))):
        expected = to_frame(reference(t, order), frame)
        deviation = max(deviation, float(np.max(np.abs(table[:, columns] - expected))))
    return _within(what, deviation, limit, "m, m/s or m/s²")


def _bezier(segments: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Cubic Bezier ``(K, 4, 3)`` control points at fractions ``s`` ``(K,)``."""
    w = np.stack([(1 - s) ** 3, 3 * s * (1 - s) ** 2, 3 * s**2 * (1 - s), s**3], axis=1)
    return np.einsum("ki,kij->kj", w, segments)


def check_skyc(what: str, data: bytes, references: Sequence, durations: Sequence[float], limit: float) -> float:
    """Check a ``.skyc`` against one world spline per drone; the largest deviation, m."""
    drones = read_skyc_points(data)
    if len(drones) != len(references):
        raise ExportCheckError(f"{what}: {len(drones)} drones, expected {len(references)}")
    deviation = 0.0
    for (times, segments), reference, duration in zip(drones, references, durations):
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(segments))):
            raise ExportCheckError(f"{what}: a number is not finite")
        if times[0] != 0.0:
            raise ExportCheckError(f"{what}: the first point is not at t = 0")
        _durations_ok(what, np.diff(times), duration)
        t = _dense_times(0.0, duration, segments.shape[0])
        k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, segments.shape[0] - 1)
        s = np.clip((t - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0)
        deviation = max(deviation, float(np.max(np.linalg.norm(_bezier(segments[k], s) - reference(t), axis=1))))
    return _within(what, deviation, limit)
