"""The export files of a set of trajectories, built and checked in memory, then written atomically.

:func:`build_exports` makes every requested file's bytes, checks each by reading it back
(:mod:`jaxcalli.export.checks`) and only then returns them; :func:`write_exports` writes them,
each atomically. So a bad option, a tolerance not met or a failed check writes nothing.

Names: ``NAME.crazyflie.csv`` when one part that the firmware takes holds the writing, or
``NAME.crazyflie.partNN.csv`` with the manifest ``NAME.crazyflie.json`` (:mod:`~.parts`),
``NAME.setpoints.csv``, and ``NAME.skyc`` for one trajectory or ``show.skyc`` (one drone each)
for several.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from .._atomic import atomic_write_bytes
from ..errors import InputError
from .checks import check_crazyflie, check_setpoints, check_skyc, world_spline
from .crazyflie import MEMORY_BYTES, RAW_PIECE_BYTES, crazyflie_csv, crazyflie_stats
from .parts import Limits, firmware_parts
from .pieces import evaluate_pieces, spline_pieces
from .placement import Pose, check_separation, place_side_by_side
from .refit import PIECE_LIMIT
from .setpoints import FRAMES, setpoint_table, setpoints_csv
from .skyc import show_json, skyc_bytes

__all__ = ["FORMATS", "ExportOptions", "build_exports", "write_exports"]

FORMATS = ("crazyflie", "setpoints", "skyc")
EXACT = 1e-9  # m: what the exact exports must reproduce


@dataclasses.dataclass(frozen=True)
class ExportOptions:
    """What to export and how; every field is checked on construction (:class:`InputError`).

    Attributes:
        formats: some of :data:`FORMATS`.
        origins: none, one, or one per trajectory: where each board frame's origin lies in the world, m.
        yaw_deg: rotation of the boards about world z, degrees.
        spacing: distance between side-by-side board origins, m (None: board width + 0.5 m).
        box: the character box side, m, if known (the board width for the default spacing).
        min_gap: smallest accepted horizontal distance between two trajectories' paths, m (0: no check).
        max_pieces: Crazyflie pieces in one part at most (the firmware's ``uint8`` count: 255).
        memory_bytes: Crazyflie trajectory memory, bytes (4096: 31 raw pieces of 132 B); with
            ``max_pieces`` it bounds each part (:class:`~jaxcalli.export.parts.Limits`).
        tolerance_mm: largest accepted deviation of the re-fitted pieces, mm.
        split_strokes: one Crazyflie part per brush-down stroke (even when fewer parts would do).
        rate_hz: setpoint rate, Hz.
        frame: setpoint frame, ``enu`` or ``ned``.
    """

    formats: tuple[str, ...] = ("crazyflie",)
    origins: tuple[tuple[float, float, float], ...] = ()
    yaw_deg: float = 0.0
    spacing: float | None = None
    box: float | None = None
    min_gap: float = 0.5
    max_pieces: int = PIECE_LIMIT
    memory_bytes: int = MEMORY_BYTES
    tolerance_mm: float = 2.0
    split_strokes: bool = False
    rate_hz: float = 100.0
    frame: str = "enu"

    def __post_init__(self):
        object.__setattr__(self, "formats", tuple(dict.fromkeys(self.formats)))  # each once, in order
        unknown = [f for f in self.formats if f not in FORMATS]
        if unknown or not self.formats:
            raise InputError(
                f"unknown export format {unknown[0] if unknown else ''!r}: choose from {', '.join(FORMATS)} "
                "(several with commas, e.g. crazyflie,setpoints)"
            )
        for origin in self.origins:
            if len(origin) != 3 or not all(math.isfinite(float(v)) for v in origin):
                raise InputError(f"--origin {origin!r}: expected three finite numbers X,Y,Z in metres")
        _finite("--yaw", self.yaw_deg)
        if self.spacing is not None and not (math.isfinite(self.spacing) and self.spacing > 0):
            raise InputError(f"--spacing must be a positive number of metres, got {self.spacing!r}")
        if not (math.isfinite(self.min_gap) and self.min_gap >= 0):
            raise InputError(f"--min-gap must be a number of metres >= 0, got {self.min_gap!r}")
        if isinstance(self.max_pieces, bool) or not isinstance(self.max_pieces, int) or not 1 <= self.max_pieces <= PIECE_LIMIT:
            raise InputError(
                f"--max-pieces must be an integer from 1 to {PIECE_LIMIT} (the firmware counts pieces in a uint8), "
                f"got {self.max_pieces!r}"
            )
        if isinstance(self.memory_bytes, bool) or not isinstance(self.memory_bytes, int) or self.memory_bytes < RAW_PIECE_BYTES:
            raise InputError(
                f"--memory-bytes must be an integer >= {RAW_PIECE_BYTES} (one raw piece; the Crazyflie has {MEMORY_BYTES}), "
                f"got {self.memory_bytes!r}"
            )
        if not (math.isfinite(self.tolerance_mm) and self.tolerance_mm > 0):
            raise InputError(f"--tolerance-mm must be a positive number of millimetres, got {self.tolerance_mm!r}")
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise InputError(f"--rate must be a positive number of setpoints per second, got {self.rate_hz!r}")
        if self.frame not in FRAMES:
            raise InputError(f"--frame must be one of {', '.join(FRAMES)}, got {self.frame!r}")

    @property
    def limits(self) -> Limits:
        """The firmware limits each Crazyflie part must fit."""
        return Limits(self.max_pieces, self.memory_bytes)


def _finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        raise InputError(f"{name} must be a finite number, got {value!r}")


def _placements(trajectories, names, options: ExportOptions, log) -> list[Pose]:
    # the control points: their box holds the curve (convex hull property), and they are exact
    paths = [tr.control_points for tr in trajectories]
    poses = place_side_by_side(paths, options.origins, math.radians(options.yaw_deg), options.spacing, options.box)
    if len(trajectories) > 1:
        gap = check_separation(names, [pose.points(p) for pose, p in zip(poses, paths)], options.min_gap)
        log(
            f"boards placed {', '.join(f'{n} at ({o[0]:g}, {o[1]:g}, {o[2]:g}) m' for n, (o, _) in zip(names, poses))}; "
            f"paths at least {gap:.2f} m apart"
        )
    return poses


def _crazyflie_files(trajectory, name: str, pose: Pose, options: ExportOptions, log) -> dict[str, bytes]:
    """One CSV when one part holds the writing, else ``NAME.crazyflie.partNN.csv`` and the manifest ``NAME.crazyflie.json``."""
    reference = world_spline(trajectory, pose)
    started = time.perf_counter()
    parts = firmware_parts(
        spline_pieces(trajectory),
        trajectory.board_z,
        options.limits,
        options.tolerance_mm * 1e-3,
        label=name,
        one_stroke_each=options.split_strokes,
    )
    seconds = time.perf_counter() - started
    files, rows = {}, []
    for k, part in enumerate(parts):
        several = len(parts) > 1 or options.split_strokes
        label = f"{name} part {k + 1:02d} of {len(parts)} ({_strokes(part.strokes)})" if several else name
        filename = f"{name}.crazyflie.part{k + 1:02d}.csv" if several else f"{name}.crazyflie.csv"
        fitted = pose.pieces(part.fit.pieces)
        text = crazyflie_csv(fitted)
        tolerance = options.tolerance_mm * 1e-3
        limit = EXACT if part.fit.exact else tolerance + EXACT
        deviation, deviation32 = check_crazyflie(filename, text, reference, part.start, part.end, limit, tolerance)
        # the refit's own figure is refined around its largest errors: report the larger of the two
        deviation = max(part.fit.max_deviation, deviation)
        files[filename] = text.encode("utf-8")
        note = "exact cubic spans" if part.fit.exact else "degree 7, C4 joins, at rest at both ends, contact kept"
        log(
            f"{label}: crazyflie: {_describe(crazyflie_stats(fitted))} ({note}); max deviation from the B-spline "
            f"{_length(deviation)} (in float32, as the firmware evaluates it: {_length(deviation32)})"
        )
        rows.append(_manifest_row(k, filename, part, fitted, max(deviation, deviation32)))
    log(
        f"{name}: crazyflie: {len(parts)} part{'s' if len(parts) > 1 else ''} of at most {options.limits.describe()}, fitted in {seconds:.1f} s"
    )
    if len(rows) > 1 or options.split_strokes:
        files[f"{name}.crazyflie.json"] = _manifest(name, trajectory.duration, options, rows)
    return files


def _strokes(strokes: tuple[int, int]) -> str:
    first, last = strokes
    return f"stroke {first}" if first == last else f"strokes {first}-{last}"


def _manifest_row(k: int, filename: str, part, fitted, deviation: float) -> dict:
    ends = evaluate_pieces(fitted, [0.0, fitted.duration])
    return {
        "part": k + 1,
        "file": filename,
        "start_s": part.start,
        "duration_s": fitted.duration,
        "start_m": ends[0].tolist(),
        "end_m": ends[1].tolist(),
        "pieces": fitted.count,
        "strokes": list(part.strokes),
        "max_deviation_m": deviation,
    }


def _manifest(name: str, duration: float, options: ExportOptions, rows: list[dict]) -> bytes:
    """``NAME.crazyflie.json``: which part, when, from which start point (world frame, m and s)."""
    manifest = {
        "format": "jaxcalli.crazyflie-parts",
        "version": 1,
        "trajectory": name,
        "duration_s": duration,
        "tolerance_m": options.tolerance_mm * 1e-3,
        "limits": {"max_pieces": options.limits.max_pieces, "memory_bytes": options.limits.memory_bytes, "piece_bytes": 132},
        "fly": "in order; each part starts and ends at rest: upload part k + 1 while the UAV hovers at the end of "
        "part k (its start point), then start it with relative=False at start_s",
        "parts": rows,
    }
    return (json.dumps(manifest, indent=1, ensure_ascii=False) + "\n").encode("utf-8")


def _describe(stats) -> str:
    """``31 pieces (4,092 B raw), compressed 1,406 B`` (the compressed format is printed, not written)."""
    compressed = (
        f"compressed {stats.compressed_bytes:,} B"
        if stats.compressed_bytes is not None
        else f"compressed: not representable ({stats.compressed_note})"
    )
    return f"{stats.pieces} pieces ({stats.pieces * RAW_PIECE_BYTES:,} B raw), {compressed}"


def _length(metres: float) -> str:
    return f"{metres * 1e3:.3f} mm" if metres >= 1e-6 else f"{metres:.1e} m"


def build_exports(
    trajectories: Sequence, names: Sequence[str], options: ExportOptions, log: Callable[[str], None] = print
) -> dict[str, bytes]:
    """File name -> bytes of every export, each read back and checked (see the module doc)."""
    if len(trajectories) != len(names) or not trajectories:
        raise InputError("give one name per trajectory, and at least one trajectory")
    poses = _placements(trajectories, names, options, log)
    files: dict[str, bytes] = {}
    for trajectory, name, pose in zip(trajectories, names, poses):
        if "crazyflie" in options.formats:
            files.update(_crazyflie_files(trajectory, name, pose, options, log))
        if "setpoints" in options.formats:
            table = setpoint_table(trajectory, pose, options.rate_hz, options.frame)
            filename = f"{name}.setpoints.csv"
            text = setpoints_csv(table)
            deviation = check_setpoints(filename, text, world_spline(trajectory, pose), trajectory.duration, options.frame, EXACT)
            files[filename] = text.encode("utf-8")
            log(
                f"{name}: setpoints: {table.shape[0]:,} rows at {options.rate_hz:g} Hz, {options.frame.upper()}; "
                f"max deviation from the spline's derivatives {deviation:.1e}"
            )
    if "skyc" in options.formats:
        filename = f"{names[0]}.skyc" if len(names) == 1 else "show.skyc"
        world = [pose.pieces(spline_pieces(tr)) for tr, pose in zip(trajectories, poses)]
        data = skyc_bytes(show_json(names, world))
        deviation = check_skyc(
            filename,
            data,
            [world_spline(tr, pose) for tr, pose in zip(trajectories, poses)],
            [tr.duration for tr in trajectories],
            EXACT,
        )
        files[filename] = data
        segments = sum(p.count for p in world)
        log(
            f"{filename}: skyc: {len(names)} drone{'s' if len(names) > 1 else ''}, {segments:,} cubic Bezier "
            f"segments, indoor, world frame (z up); max deviation {_length(deviation)}"
        )
    return files


def write_exports(files: dict[str, bytes], out_dir: str | os.PathLike) -> list[Path]:
    """Write each file atomically into ``out_dir``; the paths written."""
    out_dir = Path(out_dir)
    return [atomic_write_bytes(out_dir / name, data) for name, data in files.items()]
