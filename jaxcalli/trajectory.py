"""The :class:`Trajectory` type and the trajectory file (``jaxcalli.trajectory``, version 1).

A trajectory is a clamped uniform cubic B-spline of the brush tip's position (with the bearing at
rest) in the board frame: x right, y up the board, z up, board surface at ``z = board_z``; the
brush touches the board where ``z <= board_z``. It carries the problem it solves, so anyone can
re-verify it: ``scipy.interpolate.BSpline(knots, control_points, 3)`` evaluates it exactly.

The file is UTF-8 JSON::

    {"format": "jaxcalli.trajectory", "version": 1, "name": str,
     "units": "m, s", "frame": "x right, y up the board, z up; board surface at z = board_z",
     "board_z": float, "duration": float,
     "spline": {"degree": 3, "knots": [n + 4 floats, s], "control_points": [[x, y, z], ...]},
     "problem": {"w_g": float, "spans": int,
                 "waypoints": {"t": [...], "p": [[x, y, z], ...], "w": [...], "pen_down": [bool, ...]},
                 "boundary": "rest", "bounds": null or {...}} or null,
     "pen": [[t_down, t_up], ...],
     "strokes": [[[x, y], ...], ...] or null,      # input strokes on the board (m), optional
     "stats": {...}}

Writing is atomic (a temporary file in the same folder, then a rename); reading validates every
field and names what is wrong.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ._atomic import atomic_write_text
from ._checks import check_path, check_type
from .errors import InputError, TrajectoryFileError
from .sources.reader import json_kind, loads_json, preview
from .spline import DEGREE, Spline, evaluate_numpy, unit_knots
from .trajectory_fields import FieldReader, check_problem, check_strokes, read_limited

__all__ = [
    "FORMAT",
    "FRAME",
    "VERSION",
    "Trajectory",
    "contact_intervals",
    "read_trajectory",
    "trajectory_to_dict",
    "write_trajectory",
]

FORMAT = "jaxcalli.trajectory"
VERSION = 1
FRAME = "x right, y up the board, z up; board surface at z = board_z"
UNITS = "m, s"


@dataclasses.dataclass(frozen=True, eq=False)
class Trajectory:
    """A planned brush-tip trajectory with the problem it solves.

    Attributes:
        spline: the B-spline; control points ``(n, 3)`` in metres, duration in seconds.
        name: what was written (e.g. the character).
        board_z: height of the board surface (m); the brush touches where ``z <= board_z``.
        problem: the ``problem`` block of the file (JSON-ready dict) or ``None``.
        pen: intervals ``(t_down, t_up)`` in seconds with the brush on the board.
        strokes: the input strokes on the board, each ``(K, 2)`` in metres, or ``None``.
        stats: JSON-ready figures (fit error, peak acceleration, jerk cost, ...).
    """

    spline: Spline
    name: str = ""
    board_z: float = 0.0
    problem: dict | None = None
    pen: tuple[tuple[float, float], ...] = ()
    strokes: tuple[np.ndarray, ...] | None = None
    stats: dict = dataclasses.field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Total time in seconds."""
        return float(self.spline.duration)

    @property
    def spans(self) -> int:
        """Number of spline spans ``m``."""
        return self.spline.spans

    @property
    def knots(self) -> np.ndarray:
        """``(n + 4,)`` knot vector in seconds (numpy arithmetic: a JAX operation on a shape of one
        character's own would compile a program per size, in the batch runner's main process one
        per written file)."""
        return float(np.asarray(self.spline.duration)) / self.spans * unit_knots(self.spans)

    @property
    def control_points(self) -> np.ndarray:
        """``(n, 3)`` control points in metres."""
        return np.asarray(self.spline.control_points)

    def evaluate(self, t: Any, order: int = 0) -> np.ndarray:
        """Position (``order=0``), velocity, acceleration or jerk (1, 2, 3) at times ``t`` ``(K,)``.

        Returns ``(K, 3)`` in m/s**order, or ``(3,)`` for a scalar ``t``. Times outside
        ``[0, duration]`` raise :class:`InputError` (the vehicle hovers at the end points there;
        use :meth:`sample` for a clamped reference).
        """
        if np.ndim(t) == 0:
            return self.evaluate(np.asarray([t], dtype=np.float64), order)[0]
        t = np.asarray(t, dtype=np.float64)
        if t.ndim != 1:
            raise InputError(f"t must be a 1-D array of times, got shape {t.shape}")
        if not np.all(np.isfinite(t)) or t.size and (t.min() < 0 or t.max() > self.duration * (1 + 1e-12)):
            raise InputError(f"t must be finite and within [0, {self.duration:g}] s")
        if order not in (0, 1, 2, 3):
            raise InputError(f"order must be 0, 1, 2 or 3, got {order!r}")
        return evaluate_numpy(self.control_points, self.duration, np.minimum(t, self.duration), order)

    def position(self, t: Any) -> np.ndarray:
        """``(K, 3)`` brush-tip position in metres."""
        return self.evaluate(t, 0)

    def velocity(self, t: Any) -> np.ndarray:
        """``(K, 3)`` velocity in m/s."""
        return self.evaluate(t, 1)

    def acceleration(self, t: Any) -> np.ndarray:
        """``(K, 3)`` acceleration in m/s**2."""
        return self.evaluate(t, 2)

    def jerk(self, t: Any) -> np.ndarray:
        """``(K, 3)`` jerk in m/s**3."""
        return self.evaluate(t, 3)

    def sample(self, rate_hz: float = 200.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Reference at a fixed rate: times ``(K,)``, position, velocity, acceleration ``(K, 3)``."""
        if not rate_hz > 0:
            raise InputError(f"rate_hz must be positive, got {rate_hz!r}")
        count = int(math.floor(self.duration * rate_hz + 1e-9)) + 1
        t = np.arange(count) / rate_hz
        return t, self.position(t), self.velocity(t), self.acceleration(t)

    def to_scipy(self):
        """The same curve as a ``scipy.interpolate.BSpline`` (needs scipy)."""
        from scipy.interpolate import BSpline

        return BSpline(self.knots, self.control_points, DEGREE)

    def __repr__(self) -> str:
        return (
            f"Trajectory(name={self.name!r}, duration={self.duration:.6g} s, spans={self.spans}, "
            f"strokes={len(self.pen)}, stats={len(self.stats)} keys)"
        )

    def replace(self, **changes: Any) -> Trajectory:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)


def contact_intervals(spline: Spline, board_z: float = 0.0, resolution: float = 1e-3) -> tuple[tuple[float, float], ...]:
    """Intervals ``(t_down, t_up)`` in seconds where the tip's ``z <= board_z``.

    Found on samples every ``resolution`` seconds (at least 16 per span), with the crossings
    refined by linear interpolation between samples.
    """
    duration = float(spline.duration)
    count = max(int(math.ceil(duration / resolution)), 16 * spline.spans) + 1
    t = np.linspace(0.0, duration, count)
    z = evaluate_numpy(np.asarray(spline.control_points)[:, 2:3], duration, t, 0)[:, 0] - board_z
    down = np.concatenate([[False], z <= 0.0, [False]])
    edges = np.flatnonzero(np.diff(down.astype(np.int8)))  # run starts and ends (exclusive), in turn
    intervals = []
    for start, stop in zip(edges[::2], edges[1::2]):
        end = stop - 1
        t_down = t[start] if start == 0 else _crossing(t[start - 1], t[start], z[start - 1], z[start])
        t_up = t[end] if end == count - 1 else _crossing(t[end], t[end + 1], z[end], z[end + 1])
        intervals.append((float(t_down), float(t_up)))
    return tuple(intervals)


def _crossing(t0: float, t1: float, z0: float, z1: float) -> float:
    return t0 if z0 == z1 else t0 + (t1 - t0) * z0 / (z0 - z1)


# --------------------------------------------------------------------------- writing


def _finite_list(array: np.ndarray, what: str) -> list:
    array = np.asarray(array, dtype=np.float64)
    if not np.all(np.isfinite(array)):
        raise InputError(f"{what} contains NaN or infinite values; refusing to write a trajectory with them")
    return array.tolist()


def _json_ready(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    if isinstance(value, (np.ndarray, jax.Array)):
        return _json_ready(np.asarray(value).tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    return value


def trajectory_to_dict(trajectory: Trajectory) -> dict:
    """The JSON-ready dict of the trajectory file."""
    return {
        "format": FORMAT,
        "version": VERSION,
        "name": trajectory.name,
        "units": UNITS,
        "frame": FRAME,
        "board_z": float(trajectory.board_z),
        "duration": trajectory.duration,
        "spline": {
            "degree": DEGREE,
            "knots": _finite_list(trajectory.knots, "spline.knots"),
            "control_points": _finite_list(trajectory.control_points, "spline.control_points"),
        },
        "problem": _json_ready(trajectory.problem),
        "pen": [[float(a), float(b)] for a, b in trajectory.pen],
        "strokes": None
        if trajectory.strokes is None
        else [_finite_list(s, f"strokes[{i}]") for i, s in enumerate(trajectory.strokes)],
        "stats": _json_ready(trajectory.stats),
    }


def write_trajectory(trajectory: Trajectory, path: str | os.PathLike, scratch: str | os.PathLike | None = None) -> Path:
    """Write the trajectory file atomically (temporary file in the same folder, then rename).

    Returns the path written. Raises :class:`InputError` if any number is not finite; nothing is
    left at ``path`` then. ``scratch``: where the temporary file goes (see
    :func:`jaxcalli._atomic.atomic_write_bytes`; the batch runner's own scratch folder).
    """
    check_type(trajectory, Trajectory, "trajectory")
    path = Path(check_path(path))
    text = json.dumps(trajectory_to_dict(trajectory), ensure_ascii=False, allow_nan=False, indent=1)
    return atomic_write_text(path, text + "\n", scratch)


# --------------------------------------------------------------------------- reading


def read_trajectory(path: str | os.PathLike) -> Trajectory:
    """Read and validate a trajectory file.

    Raises:
        TrajectoryFileError: the file is missing, larger than :data:`~jaxcalli.limits.MAX_TRAJECTORY_BYTES`,
            not UTF-8 JSON, nested deeper than :data:`~jaxcalli.limits.MAX_JSON_DEPTH`, or a field
            is missing, of the wrong type or shape, not finite, or inconsistent (knots not clamped
            uniform on ``[0, duration]``, control-point count not ``len(knots) - 4``, more
            strokes or points than :data:`~jaxcalli.limits.MAX_STROKES` /
            :data:`~jaxcalli.limits.MAX_POINTS`); the message names the file and the field.
    """
    path = Path(check_path(path))
    raw = read_limited(path)
    try:
        data = loads_json(raw, str(path), TrajectoryFileError)
    except json.JSONDecodeError as exc:  # "Extra data" after the document
        raise TrajectoryFileError(f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    return trajectory_from_dict(data, path)


def trajectory_from_dict(data: Any, path: str | os.PathLike = "<trajectory>") -> Trajectory:
    """Validate a parsed trajectory file (see :func:`read_trajectory`)."""
    r = FieldReader(Path(path))
    if not isinstance(data, dict):
        raise r.fail("top level", f"expected an object, got {json_kind(data)}")
    if data.get("format") != FORMAT:
        raise r.fail("format", f"expected {FORMAT!r}, got {preview(data.get('format'))}")
    version = r.get(data, "version", "", int)
    if version != VERSION:
        raise r.fail("version", f"this jaxcalli reads version {VERSION}, got {version}")
    name = r.get(data, "name", "", str)
    board_z = r.number(data, "board_z", "")
    duration = r.number(data, "duration", "")
    if duration <= 0:
        raise r.fail("duration", f"must be positive, got {duration:g}")

    spline_block = r.get(data, "spline", "", dict)
    if r.get(spline_block, "degree", "spline.", int) != DEGREE:
        raise r.fail("spline.degree", f"must be {DEGREE}")
    knots = r.array(r.get(spline_block, "knots", "spline.", list), "spline.knots", (), min_rows=2 * DEGREE + 2)
    points = r.array(r.get(spline_block, "control_points", "spline.", list), "spline.control_points", (3,), min_rows=DEGREE + 1)
    if knots.shape[0] != points.shape[0] + DEGREE + 1:
        raise r.fail(
            "spline", f"{points.shape[0]} control points need {points.shape[0] + DEGREE + 1} knots, got {knots.shape[0]}"
        )
    spans = points.shape[0] - DEGREE
    expected = duration / spans * np.concatenate([np.zeros(DEGREE), np.arange(spans + 1.0), np.full(DEGREE, float(spans))])
    if not np.allclose(knots, expected, rtol=1e-9, atol=1e-9 * duration):
        raise r.fail(
            "spline.knots", f"must be the clamped uniform knot vector on [0, duration] = [0, {duration:g}] s with {spans} spans"
        )

    problem = r.get(data, "problem", "", dict, optional=True)
    if problem is not None:
        check_problem(r, problem, spans, duration)
    pen_raw = r.get(data, "pen", "", list)
    pen = r.array(pen_raw, "pen", (2,)) if pen_raw else np.zeros((0, 2))
    if np.any(pen[:, 1] < pen[:, 0]):
        raise r.fail("pen", "each interval must be [t_down, t_up] with t_down <= t_up")
    strokes_raw = r.get(data, "strokes", "", list, optional=True)
    strokes = None
    if strokes_raw is not None:
        strokes = check_strokes(r, strokes_raw)
    stats = r.get(data, "stats", "", dict, optional=True) or {}
    spline = Spline(control_points=jnp.asarray(points), duration=jnp.asarray(duration))
    return Trajectory(
        spline=spline,
        name=name,
        board_z=board_z,
        problem=problem,
        pen=tuple((float(a), float(b)) for a, b in pen),
        strokes=strokes,
        stats=stats,
    )
