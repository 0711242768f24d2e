"""Where each board lies in the world: the pose of the board frame, and boards side by side.

A trajectory is in its board frame (x right, y up the board, z up). A :class:`Pose` places that
frame in the world frame (right-handed, z up; the exports call it ENU, x = east, y = north): the
board's origin at ``origin`` and the board turned by ``yaw`` about the world z axis::

    world = R(yaw) @ board + origin

Several boards without origins go side by side along the (turned) board x axis, ``spacing``
apart, so that the UAVs writing them at the same time never share air; :func:`check_separation`
verifies it on the paths themselves.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..errors import InputError
from .pieces import Pieces

__all__ = ["GAP", "Pose", "check_separation", "footprint", "parse_origin", "place_side_by_side"]

#: Free space between two side-by-side boards (m): the default spacing is the board width plus this.
GAP = 0.5


class Pose(NamedTuple):
    """The board frame in the world: ``world = rotation @ board + origin``.

    Attributes:
        origin: ``(3,)`` world position of the board frame's origin, m.
        yaw: rotation of the board about world z, radians (counter-clockwise seen from above).
    """

    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0

    @property
    def rotation(self) -> np.ndarray:
        """``(3, 3)`` rotation about z."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def points(self, p: np.ndarray) -> np.ndarray:
        """Board-frame positions ``(..., 3)`` to world positions."""
        return np.asarray(p, dtype=np.float64) @ self.rotation.T + np.asarray(self.origin, dtype=np.float64)

    def vectors(self, v: np.ndarray) -> np.ndarray:
        """Board-frame velocities, accelerations, ... ``(..., 3)`` to the world frame (no offset)."""
        return np.asarray(v, dtype=np.float64) @ self.rotation.T

    def pieces(self, pieces: Pieces) -> Pieces:
        """Board-frame polynomial pieces to the world frame (every coefficient turned, the constants moved)."""
        c = np.einsum("ij,pjk->pik", self.rotation, pieces.coefficients)
        c[:, :, 0] += np.asarray(self.origin, dtype=np.float64)
        return Pieces(pieces.durations, c)


def parse_origin(text: str) -> tuple[float, float, float]:
    """``"X,Y,Z"`` in metres to a tuple; :class:`InputError` naming ``--origin`` otherwise."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise InputError(f"--origin {text!r}: expected three finite numbers X,Y,Z in metres, e.g. --origin 0,0,1.5")
    return values


def footprint(world_path: np.ndarray) -> np.ndarray:
    """``(2, 2)`` horizontal bounding box ``[[x_min, y_min], [x_max, y_max]]`` of a world path ``(K, 3)``."""
    xy = np.asarray(world_path)[:, :2]
    return np.stack([xy.min(axis=0), xy.max(axis=0)])


def place_side_by_side(
    board_paths: Sequence[np.ndarray],
    origins: Sequence[tuple[float, float, float]] = (),
    yaw: float = 0.0,
    spacing: float | None = None,
    box: float | None = None,
) -> list[Pose]:
    """One pose per board.

    Args:
        board_paths: each board's path in its own frame, ``(K_i, 3)`` m (samples, or the spline's
            control points, whose box holds the curve).
        origins: none (boards side by side from the world origin), one (side by side from it),
            or one per board.
        yaw: the boards' rotation about world z, radians (all the same).
        spacing: distance between neighbouring board origins along the turned x axis, m;
            default: the board width plus :data:`GAP`, the width being ``box`` if given (the
            character box) else the x extent of all paths together.
        box: the character box side, m, if known.
    """
    count = len(board_paths)
    if len(origins) not in (0, 1, count):
        raise InputError(
            f"--origin given {len(origins)} times for {count} trajectories: give it once "
            f"(boards side by side from there) or once per trajectory"
        )
    if len(origins) == count:
        return [Pose(_xyz(o), yaw) for o in origins]
    if spacing is None:
        if box is not None:
            width = box
        else:
            x = np.concatenate([np.asarray(p)[:, 0] for p in board_paths])
            width = float(x.max() - min(x.min(), 0.0))
        spacing = width + GAP
    start = np.asarray(origins[0] if origins else (0.0, 0.0, 0.0), dtype=np.float64)
    step = Pose((0.0, 0.0, 0.0), yaw).vectors(np.array([spacing, 0.0, 0.0]))
    return [Pose(_xyz(start + i * step), yaw) for i in range(count)]


def _xyz(v) -> tuple[float, float, float]:
    x, y, z = map(float, v)
    return x, y, z


def check_separation(names: Sequence[str], world_paths: Sequence[np.ndarray], min_gap: float) -> float:
    """Smallest horizontal gap between the boxes around any two world paths, m (``inf`` for one path).

    Raises :class:`InputError` naming the two trajectories if a gap is below ``min_gap`` (the
    boxes are axis-aligned and contain the paths, so a gap between boxes is a gap between paths).
    """
    boxes = [footprint(p) for p in world_paths]
    smallest = math.inf
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            lo = np.maximum(boxes[i][0], boxes[j][0])
            hi = np.minimum(boxes[i][1], boxes[j][1])
            apart = np.maximum(lo - hi, 0.0)  # per axis: > 0 where the boxes are apart
            gap = float(np.hypot(*apart)) if np.any(apart > 0) else -float(np.min(hi - lo))
            smallest = min(smallest, gap)
            if gap < min_gap:
                where = "overlap" if gap <= 0 else f"are only {gap:.3f} m apart"
                raise InputError(
                    f"the paths of {names[i]} and {names[j]} {where} in the air (at least {min_gap:g} m "
                    "wanted): place the boards further apart with --spacing or --origin, or lower --min-gap"
                )
    return smallest
