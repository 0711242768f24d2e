"""The export files of a set of trajectories, built and checked in memory, then written atomically.

:func:`build_exports` makes every requested file's bytes, checks each by reading it back
(:mod:`jaxcalli.export.checks`) and only then returns them; :func:`write_exports` writes them,
each atomically. So a bad option, a tolerance not met or a failed check writes nothing.

Names: ``NAME.crazyflie.csv`` (or ``NAME.crazyflie.partNN.csv`` with ``split_strokes``),
``NAME.setpoints.csv``, and ``NAME.skyc`` for one trajectory or ``show.skyc`` (one drone each)
for several.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from .._atomic import atomic_write_bytes
from ..errors import InputError
from .checks import check_crazyflie, check_setpoints, check_skyc, world_spline
from .crazyflie import PIECES_PER_UPLOAD, crazyflie_csv, crazyflie_stats
from .pieces import spline_pieces, window
from .placement import Pose, check_separation, place_side_by_side
from .refit import PIECE_LIMIT, refit
from .setpoints import FRAMES, setpoint_table, setpoints_csv
from .skyc import show_json, skyc_bytes
from .split import stroke_windows

__all__ = ["FORMATS", "ExportOptions", "build_exports", "write_exports"]

FORMATS = ("crazyflie", "setpoints", "skyc")
EXACT = 1e-9  # m: what the exact exports must reproduce
#: Crazyflie pieces when --split-strokes is given without --max-pieces: one upload each.
SPLIT_DEFAULT_PIECES = PIECES_PER_UPLOAD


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
        max_pieces: Crazyflie pieces at most (None: the exact pieces, one per span).
        tolerance_mm: largest accepted deviation of the ``max_pieces`` re-approximation, mm.
        split_strokes: one Crazyflie file per brush-down stroke.
        rate_hz: setpoint rate, Hz.
        frame: setpoint frame, ``enu`` or ``ned``.
    """

    formats: tuple[str, ...] = ("crazyflie",)
    origins: tuple[tuple[float, float, float], ...] = ()
    yaw_deg: float = 0.0
    spacing: float | None = None
    box: float | None = None
    min_gap: float = 0.5
    max_pieces: int | None = None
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
        if self.max_pieces is not None and (
            isinstance(self.max_pieces, bool) or not isinstance(self.max_pieces, int) or self.max_pieces < 1
        ):
            raise InputError(
                f"--max-pieces must be an integer >= 1 (one Crazyflie upload holds {PIECES_PER_UPLOAD}), got {self.max_pieces!r}"
            )
        if not (math.isfinite(self.tolerance_mm) and self.tolerance_mm > 0):
            raise InputError(f"--tolerance-mm must be a positive number of millimetres, got {self.tolerance_mm!r}")
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise InputError(f"--rate must be a positive number of setpoints per second, got {self.rate_hz!r}")
        if self.frame not in FRAMES:
            raise InputError(f"--frame must be one of {', '.join(FRAMES)}, got {self.frame!r}")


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
    reference = world_spline(trajectory, pose)
    board = spline_pieces(trajectory)
    max_pieces = options.max_pieces or (SPLIT_DEFAULT_PIECES if options.split_strokes else None)
    windows = stroke_windows(board, trajectory.board_z) if options.split_strokes else [(0.0, trajectory.duration)]
    files = {}
    for k, (t0, t1) in enumerate(windows):
        part = window(board, t0, t1) if options.split_strokes else board
        label = f"{name} part {k + 1:02d} (stroke {k + 1})" if options.split_strokes else name
        filename = f"{name}.crazyflie.part{k + 1:02d}.csv" if options.split_strokes else f"{name}.crazyflie.csv"
        started = time.perf_counter()
        fitted, note, limit, reported = part, "exact cubic spans", EXACT, 0.0
        if max_pieces is not None:
            result = refit(
                part, trajectory.board_z, max_pieces, options.tolerance_mm * 1e-3, label=label, one_stroke=options.split_strokes
            )
            fitted, reported = result.pieces, result.max_deviation
            if not result.exact:
                note = f"degree 7, C4 joins, contact kept, refit in {time.perf_counter() - started:.1f} s"
                limit = options.tolerance_mm * 1e-3 + EXACT
        text = crazyflie_csv(pose.pieces(fitted))
        # the refit's own figure is refined around its largest errors: report the larger of the two
        deviation = max(reported, check_crazyflie(filename, text, reference, t0, t1, limit))
        files[filename] = text.encode("utf-8")
        log(
            f"{label}: crazyflie: {_describe(crazyflie_stats(fitted))} ({note}); "
            f"max deviation from the B-spline {_length(deviation)}"
        )
    return files


def _describe(stats) -> str:
    uploads = f"{stats.uploads} upload{'s' if stats.uploads != 1 else ''} of {PIECES_PER_UPLOAD}"
    compressed = (
        f"compressed {stats.compressed_bytes:,} B ({math.ceil(stats.compressed_bytes / 4096)} x 4 KB)"
        if stats.compressed_bytes is not None
        else f"compressed: not representable ({stats.compressed_note})"
    )
    limit = f", more than the {PIECE_LIMIT} one trajectory may have" if stats.pieces > PIECE_LIMIT else ""
    return f"{stats.pieces} pieces{limit}, {uploads}, {compressed}"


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
