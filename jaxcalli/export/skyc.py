"""Skybrush compiled shows (``.skyc``): a ZIP with ``show.json`` at its root, one drone per trajectory.

The JSON follows skybrush.js ``show-format``: ``version: 1``, ``environment.type: "indoor"``,
``swarm.drones[]`` of ``{type: "generic", settings: {name, trajectory}}``, the trajectory being
``{version: 1, points: [[t, [x, y, z], [control points]], ...]}``. Each point ends a Bezier
segment that starts at the previous point; the first point has no control points. A cubic
B-spline span is exactly one cubic Bezier segment (two inner control points), so the show is
the trajectory itself, with every number written in full (Skybrush's own tools round to mm and
ms when they compile for a drone; the rounding is theirs to make).

Frame: Skybrush's show frame is right-handed with z up (x towards the show's front, y to its
left); the world frame of the export (x east, y north, z up, boards placed by their pose) is
used as that frame unchanged.
"""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Sequence

import numpy as np

from .pieces import Pieces

__all__ = ["bezier_points", "read_skyc_points", "show_json", "skyc_bytes"]

#: ZIP entries get this fixed date, so the same show gives the same bytes.
_DATE = (2024, 1, 1, 0, 0, 0)


def bezier_points(pieces: Pieces) -> list:
    """Skybrush ``points`` for cubic pieces (world frame): ``[[t, [x, y, z], [[c1], [c2]]], ...]``."""
    if pieces.degree != 3:
        raise ValueError(f"Skybrush segments here are cubic, got degree {pieces.degree}")
    h = pieces.durations[:, None]
    a0, a1, a2, a3 = (pieces.coefficients[:, :, k] * h**k for k in range(4))  # powers of s = tau / h
    inner1 = a0 + a1 / 3.0
    inner2 = a0 + 2.0 * a1 / 3.0 + a2 / 3.0
    end = a0 + a1 + a2 + a3
    ends = pieces.starts
    points = [[0.0, a0[0].tolist(), []]]
    for i in range(pieces.count):
        points.append([float(ends[i + 1]), end[i].tolist(), [inner1[i].tolist(), inner2[i].tolist()]])
    return points


def show_json(names: Sequence[str], world_pieces: Sequence[Pieces], title: str = "") -> dict:
    """The ``show.json`` object: one generic drone per trajectory."""
    drones = [
        {"type": "generic", "settings": {"name": name, "trajectory": {"version": 1, "points": bezier_points(p)}}}
        for name, p in zip(names, world_pieces)
    ]
    return {
        "version": 1,
        "environment": {"type": "indoor"},
        "meta": {"title": title or ", ".join(names)},
        "swarm": {"drones": drones},
    }


def skyc_bytes(show: dict) -> bytes:
    """The ``.skyc`` ZIP holding ``show.json`` (deflated, fixed dates)."""
    text = json.dumps(show, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        info = zipfile.ZipInfo("show.json", date_time=_DATE)
        info.compress_type = zipfile.ZIP_DEFLATED
        archive.writestr(info, text.encode("utf-8"))
    return buffer.getvalue()


def read_skyc_points(data: bytes) -> list[tuple[np.ndarray, np.ndarray]]:
    """Back from ``.skyc`` bytes: per drone ``(times (S + 1,), (S, 4, 3) Bezier control points)``."""
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        show = json.loads(archive.read("show.json").decode("utf-8"))
    out = []
    for drone in show["swarm"]["drones"]:
        points = drone["settings"]["trajectory"]["points"]
        times = np.array([p[0] for p in points], dtype=np.float64)
        segments = np.array([[points[i][1], *points[i + 1][2], points[i + 1][1]] for i in range(len(points) - 1)])
        out.append((times, segments))
    return out
