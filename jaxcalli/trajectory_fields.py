"""Field-by-field reading of a trajectory file (:mod:`jaxcalli.trajectory`): every error names
the file and the key path, and says what was expected, in JSON's words; the limits of
:mod:`jaxcalli.limits` are checked before the work they bound."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .errors import TrajectoryFileError
from .limits import MAX_COORDINATE, MAX_POINTS, MAX_STROKES, MAX_TRAJECTORY_BYTES
from .sources.reader import json_kind

__all__ = ["FieldReader", "read_limited", "check_strokes", "check_problem"]


class FieldReader:
    """Field access that names the file and the key path in every error."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, where: str, what: str) -> TrajectoryFileError:
        return TrajectoryFileError(f"{self.path}: {where}: {what}")

    def get(self, obj: Mapping, key: str, where: str, kinds: type | tuple, optional: bool = False) -> Any:
        if key not in obj:
            if optional:
                return None
            raise self.fail(where + key, "missing")
        value = obj[key]
        if value is None and optional:
            return None
        if isinstance(value, bool) and bool not in (kinds if isinstance(kinds, tuple) else (kinds,)):
            raise self.fail(where + key, f"expected {kind_names(kinds)}, got a boolean")
        if not isinstance(value, kinds):
            raise self.fail(where + key, f"expected {kind_names(kinds)}, got {json_kind(value)}")
        return value

    def number(self, obj: Mapping, key: str, where: str) -> float:
        try:
            value = float(self.get(obj, key, where, (int, float)))
        except OverflowError:
            raise self.fail(where + key, "a number too large") from None
        if not math.isfinite(value):
            raise self.fail(where + key, "not a finite number")
        if abs(value) > MAX_COORDINATE:
            raise self.fail(where + key, f"{value:g} is beyond ±{MAX_COORDINATE:g}")
        return value

    def array(self, value: Any, where: str, shape_tail: tuple[int, ...], min_rows: int = 0) -> np.ndarray:
        try:
            array = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise self.fail(where, "expected a (nested) list of numbers of equal lengths") from None
        except OverflowError:
            raise self.fail(where, "contains a number too large") from None
        if array.ndim != 1 + len(shape_tail) or array.shape[1:] != shape_tail:
            expected = "[" + ", ".join(["N", *map(str, shape_tail)]) + "]"
            raise self.fail(where, f"expected shape {expected}, got {list(array.shape)}")
        if array.shape[0] < min_rows:
            raise self.fail(where, f"needs at least {min_rows} entries, got {array.shape[0]}")
        if not np.all(np.isfinite(array)):
            raise self.fail(where, "contains NaN or infinite values")
        if array.size and np.abs(array).max() > MAX_COORDINATE:
            raise self.fail(where, f"contains values beyond ±{MAX_COORDINATE:g}")
        if any(isinstance(v, bool) for v in np.asarray(value, dtype=object).ravel()):
            raise self.fail(where, "contains booleans where numbers are expected")
        return array


def kind_names(kinds: type | tuple) -> str:
    kinds = kinds if isinstance(kinds, tuple) else (kinds,)
    names = {
        dict: "an object",
        list: "a list",
        str: "a string",
        int: "a number" if float in kinds else "an integer",
        float: "a number",
        bool: "a boolean",
    }
    return " or ".join(dict.fromkeys(names.get(k, k.__name__) for k in kinds))


def read_limited(path: Path) -> bytes:
    """The bytes of a trajectory file, refusing folders and files over :data:`MAX_TRAJECTORY_BYTES`."""
    try:
        size = path.stat().st_size
        if path.is_dir():
            raise TrajectoryFileError(f"{path}: is a folder, not a trajectory file")
        if size > MAX_TRAJECTORY_BYTES:
            raise TrajectoryFileError(
                f"{path}: file is {size / 2**20:.1f} MiB, more than the limit of "
                f"{MAX_TRAJECTORY_BYTES / 2**20:.0f} MiB for trajectory files"
            )
        return path.read_bytes()
    except FileNotFoundError:
        raise TrajectoryFileError(f"{path}: no such file") from None
    except OSError as exc:
        raise TrajectoryFileError(f"{path}: cannot read ({exc.strerror or 'unreadable'})") from None


def check_strokes(r: FieldReader, raw: list) -> tuple[np.ndarray, ...]:
    if len(raw) > MAX_STROKES:
        raise r.fail("strokes", f"{len(raw)} strokes is more than the limit of {MAX_STROKES}")
    out, total = [], 0
    for i, s in enumerate(raw):
        out.append(r.array(s, f"strokes[{i}]", (2,), min_rows=1))
        total += out[-1].shape[0]
        if total > MAX_POINTS:
            raise r.fail("strokes", f"more than {MAX_POINTS} points in all")
    return tuple(out)


def check_problem(r: FieldReader, problem: dict, spans: int, duration: float) -> None:
    r.number(problem, "w_g", "problem.")
    if r.get(problem, "spans", "problem.", int) != spans:
        raise r.fail("problem.spans", f"must equal the spline's span count {spans}")
    if r.get(problem, "boundary", "problem.", str) != "rest":
        raise r.fail("problem.boundary", "only 'rest' is defined in version 1")
    wp = r.get(problem, "waypoints", "problem.", dict)
    t = r.array(r.get(wp, "t", "problem.waypoints.", list), "problem.waypoints.t", (), min_rows=2)
    count = t.shape[0]
    p = r.array(r.get(wp, "p", "problem.waypoints.", list), "problem.waypoints.p", (3,))
    w = r.array(r.get(wp, "w", "problem.waypoints.", list), "problem.waypoints.w", ())
    pen_down = r.get(wp, "pen_down", "problem.waypoints.", list)
    for key, n in (("p", p.shape[0]), ("w", w.shape[0]), ("pen_down", len(pen_down))):
        if n != count:
            raise r.fail(f"problem.waypoints.{key}", f"has {n} entries, t has {count}")
    if not all(isinstance(v, bool) for v in pen_down):
        raise r.fail("problem.waypoints.pen_down", "expected a list of booleans")
    if np.any(np.diff(t) <= 0) or abs(t[0]) > 1e-12 or abs(t[-1] - duration) > 1e-9 * max(1.0, duration):
        raise r.fail("problem.waypoints.t", "must increase strictly from 0 to the duration")
    if np.any(w < 0):
        raise r.fail("problem.waypoints.w", "weights must be >= 0")
    bounds = problem.get("bounds")
    if bounds is not None and not isinstance(bounds, dict):
        raise r.fail("problem.bounds", "expected null or an object")
