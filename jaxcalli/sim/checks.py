"""What is checked before a flight is simulated, and how big the ink raster may be.

A trajectory can pass every check of the file format and still be absurd for the vehicle: one
control point a million metres away is a valid spline. Before anything is allocated for a flight,
:func:`check_duration` bounds the samples, :func:`flight_envelope` measures the reference (extent,
peak speed, acceleration, and the tilt and thrust it asks of the vehicle) and
:func:`check_envelope` refuses what no quadrotor of this kind could fly (the limits of
:mod:`jaxcalli.limits`) and returns warnings for what exceeds this vehicle's own limits (the
simulation then saturates and lags the plan). :func:`check_batch` bounds the steps of one batched
flight, and :func:`ink_grid` sizes the ink raster from where the plan puts ink, cropped around it,
refusing more than :data:`~jaxcalli.limits.MAX_BOARD_PIXELS`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError
from ..limits import (
    BOARD_CROP_MARGIN_M,
    MAX_BOARD_PIXELS,
    MAX_FLIGHT_ACCEL_M_S2,
    MAX_FLIGHT_DURATION_S,
    MAX_FLIGHT_EXTENT_M,
    MAX_FLIGHT_SAMPLES,
    MAX_FLIGHT_SPEED_M_S,
)
from .ink import BoardGrid
from .params import GRAVITY, VehicleParams

__all__ = ["FlightEnvelope", "check_duration", "flight_envelope", "check_envelope", "check_batch", "planned_ink_grid", "ink_grid"]

#: Free band around the ink on the raster, m (as :func:`jaxcalli.sim.ink.board_grid`).
GRID_MARGIN_M = 0.05


class FlightEnvelope(NamedTuple):
    """What a reference asks of the vehicle (SI units; tilt in radians, thrust in newtons)."""

    extent_m: float  # side of the smallest box holding the tip's path (largest of x, y, z)
    peak_speed_m_s: float
    peak_accel_m_s2: float
    peak_tilt_rad: float  # tilt of the thrust axis the acceleration needs (where it needs upward thrust)
    peak_thrust_n: float  # mass times the largest specific force |a + g|
    min_lift_n: float  # mass times the smallest vertical specific force; below 0: faster than free fall

    def as_dict(self) -> dict:
        """JSON-ready figures (tilt in degrees)."""
        d = self._asdict()
        d["peak_tilt_deg"] = math.degrees(d.pop("peak_tilt_rad"))
        return {k: float(v) for k, v in d.items()}


def check_duration(duration: float, label: str) -> None:
    """Refuse a duration that is not finite and positive or over :data:`MAX_FLIGHT_DURATION_S`."""
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"{label}: duration must be a finite, positive time, got {duration!r} s")
    if duration > MAX_FLIGHT_DURATION_S:
        raise InputError(
            f"{label}: the trajectory lasts {duration:.4g} s, more than the {MAX_FLIGHT_DURATION_S:g} s "
            "a flight may last (a battery lasts 10-20 minutes); split it"
        )


def flight_envelope(p: np.ndarray, v: np.ndarray, a: np.ndarray, vehicle: VehicleParams) -> FlightEnvelope:
    """Figures of a reference sampled as ``p``, ``v``, ``a`` ``(K, 3)`` (m, m/s, m/s^2), for ``vehicle``."""
    p, v, a = (np.asarray(x, dtype=np.float64) for x in (p, v, a))
    specific = a + np.array([0.0, 0.0, GRAVITY])  # thrust per unit mass the vehicle must give
    up = specific[:, 2] > 0  # where the specific force points down, the free-fall warning speaks instead
    tilt = np.arctan2(np.hypot(specific[up, 0], specific[up, 1]), specific[up, 2])
    mass = float(vehicle.mass)
    return FlightEnvelope(
        extent_m=float(np.max(np.ptp(p, axis=0))) if p.size else 0.0,
        peak_speed_m_s=float(np.max(np.linalg.norm(v, axis=1), initial=0.0)),
        peak_accel_m_s2=float(np.max(np.linalg.norm(a, axis=1), initial=0.0)),
        peak_tilt_rad=float(np.max(tilt, initial=0.0)),
        peak_thrust_n=mass * float(np.max(np.linalg.norm(specific, axis=1), initial=0.0)),
        min_lift_n=mass * float(np.min(specific[:, 2], initial=GRAVITY)),
    )


def check_envelope(env: FlightEnvelope, vehicle: VehicleParams, label: str) -> list[str]:
    """Refuse a reference no quadrotor of this kind could fly; warn where it exceeds ``vehicle``'s limits.

    Raises :class:`InputError` (with the figure and the limit) for an extent over
    :data:`MAX_FLIGHT_EXTENT_M`, a peak speed over :data:`MAX_FLIGHT_SPEED_M_S` or a peak
    acceleration over :data:`MAX_FLIGHT_ACCEL_M_S2`. Returns one line per vehicle limit the
    reference exceeds: the tilt it needs over ``max_tilt``, thrust over the most the motors give
    (``max_throttle * thrust_per_throttle``) or a descent faster than free fall.
    """
    if not env.extent_m <= MAX_FLIGHT_EXTENT_M:
        raise InputError(
            f"{label}: the trajectory spans {env.extent_m:.4g} m, more than the limit of "
            f"{MAX_FLIGHT_EXTENT_M:g} m for one flight (a corrupt control point, or millimetres read as metres?)"
        )
    for value, limit, what, unit in (
        (env.peak_speed_m_s, MAX_FLIGHT_SPEED_M_S, "flies at up to", "m/s"),
        (env.peak_accel_m_s2, MAX_FLIGHT_ACCEL_M_S2, "accelerates at up to", "m/s²"),
    ):
        if not value <= limit:
            raise InputError(
                f"{label}: the trajectory {what} {value:.4g} {unit}, more than the {limit:g} {unit} "
                "a calligraphy quadrotor can fly; plan it slower"
            )
    warnings = []
    max_thrust = float(vehicle.max_throttle) * float(vehicle.thrust_per_throttle)
    if env.peak_tilt_rad > float(vehicle.max_tilt):
        warnings.append(
            f"{label}: the plan needs {math.degrees(env.peak_tilt_rad):.1f}° of tilt, more than the "
            f"vehicle's {math.degrees(float(vehicle.max_tilt)):.1f}°; the flight will lag the plan"
        )
    if env.peak_thrust_n > max_thrust:
        warnings.append(
            f"{label}: the plan needs {env.peak_thrust_n:.1f} N of thrust, more than the vehicle's "
            f"{max_thrust:.1f} N; the flight will lag the plan"
        )
    if env.min_lift_n < 0:
        warnings.append(
            f"{label}: the plan falls faster than free fall ({GRAVITY - env.min_lift_n / float(vehicle.mass):.1f} "
            "m/s² downwards); the flight will lag the plan"
        )
    return warnings


def check_batch(lengths: Sequence[int]) -> None:
    """Refuse a batched flight of more than :data:`MAX_FLIGHT_SAMPLES` steps (UAVs x the longest)."""
    total = len(lengths) * max(lengths, default=0)
    if total > MAX_FLIGHT_SAMPLES:
        raise InputError(
            f"flying {len(lengths)} UAV{'s' if len(lengths) > 1 else ''} together takes {total} simulation "
            f"steps (each as long as the longest), more than the limit of {MAX_FLIGHT_SAMPLES}; "
            "fly fewer or shorter trajectories at a time"
        )


def _box(points: Sequence[np.ndarray]) -> np.ndarray | None:
    """``[[xmin, ymin], [xmax, ymax]]`` of the ``(n, 2)`` arrays, or ``None`` if they are all empty."""
    pts = [np.asarray(q, dtype=np.float64).reshape(-1, 2) for q in points if np.size(q)]
    if not pts:
        return None
    allp = np.concatenate(pts)
    return np.stack([allp.min(axis=0), allp.max(axis=0)])


def _grid(box: np.ndarray, px_per_mm: float) -> BoardGrid:
    lo, hi = box[0] - GRID_MARGIN_M, box[1] + GRID_MARGIN_M
    pixel = 1e-3 / px_per_mm
    cols, rows = (max(int(np.ceil(v)), 1) for v in (hi - lo) / pixel)
    return BoardGrid(float(lo[0]), float(lo[1]), pixel, rows, cols)


def planned_ink_grid(planned: Sequence[np.ndarray], px_per_mm: float, label: str, fallback: np.ndarray) -> BoardGrid:
    """The raster the planned ink (input strokes and planned contact, ``(n, 2)`` arrays in metres)
    needs, with :data:`BOARD_CROP_MARGIN_M` around it; ``fallback`` ``(2,)`` stands in for a plan
    without ink. Raises :class:`InputError` over :data:`MAX_BOARD_PIXELS`."""
    box = _box(planned)
    if box is None:
        box = np.stack([fallback, fallback]).astype(np.float64)
    grid = _grid(box + [[-BOARD_CROP_MARGIN_M] * 2, [BOARD_CROP_MARGIN_M] * 2], px_per_mm)
    if grid.rows * grid.cols > MAX_BOARD_PIXELS:
        raise InputError(
            f"{label}: the ink raster would be {grid.cols} x {grid.rows} pixels "
            f"({grid.cols * grid.pixel:.2f} m x {grid.rows * grid.pixel:.2f} m at {px_per_mm:g} px/mm), more than "
            f"the limit of {MAX_BOARD_PIXELS}; write the characters on separate boards"
        )
    return grid


def ink_grid(
    planned: Sequence[np.ndarray], flown: ArrayLike, px_per_mm: float, label: str, fallback: np.ndarray
) -> tuple[BoardGrid, int]:
    """The ink raster: the planned ink and the flown contact ``(n, 2)`` that lies within
    :data:`BOARD_CROP_MARGIN_M` of it, plus a margin; and how many flown contact samples lie
    outside (not drawn). Raises :class:`InputError` over :data:`MAX_BOARD_PIXELS` (see
    :func:`planned_ink_grid`, which a caller can run before flying)."""
    crop = planned_ink_grid(planned, px_per_mm, label, fallback)
    flown = np.asarray(flown, dtype=np.float64).reshape(-1, 2)
    lo = np.array([crop.x0, crop.y0]) + GRID_MARGIN_M
    hi = lo + np.array([crop.cols, crop.rows]) * crop.pixel - 2 * GRID_MARGIN_M
    near = np.all((flown >= lo) & (flown <= hi), axis=1)
    box = _box(list(planned) + [flown[near]])
    if box is None:
        box = np.stack([fallback, fallback]).astype(np.float64)
    return _grid(box, px_per_mm), int(np.count_nonzero(~near))
