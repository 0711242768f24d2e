"""The pad's answers: plans and simulated ink as JSON the page draws over the writing.

Everything the page draws is in the character's own (pad) units, so it lies over the strokes as
they were written: board metres are mapped back through the inverse of the layout
(:func:`board_to_source`). The planned path is sampled with scipy (``Trajectory.to_scipy``: no JAX
compilation for a new spline size); the ink is the flight simulator's raster
(:func:`jaxcalli.sim.fly_trajectories_full`) as a transparent PNG data URL with its rectangle.
"""

from __future__ import annotations

import base64
import io
import math
from collections.abc import Sequence

import numpy as np

from ..layout import LayoutOptions, character_extent
from ..strokes import Character
from ..trajectory import trajectory_to_dict

__all__ = ["INK_RGBA", "PATH_RATE_HZ", "board_to_source", "ink_answer", "ink_png", "plan_answer"]

#: Rate at which the planned path is sampled for display, Hz (at most :data:`MAX_PATH_SAMPLES`).
PATH_RATE_HZ = 50.0
MAX_PATH_SAMPLES = 20_000
#: Colour of simulated ink on the page (RGBA, 0..255).
INK_RGBA = (20, 24, 32, 215)
#: Stats shown on the page, in this order (keys of ``Trajectory.stats``).
SUMMARY_KEYS = (
    "duration_s",
    "ink_error_m",
    "fit_max_m",
    "peak_acceleration_norm_m_per_s2",
    "min_transit_height_m",
    "times",
    "time_scale",
)
#: Flight metrics shown on the page.
FLIGHT_KEYS = ("ink_iou", "rms_position_error_contact_mm", "stray_ink_mm2", "missing_ink_fraction", "bearing_faults")


def board_to_source(xy: np.ndarray, character: Character, layout: LayoutOptions) -> np.ndarray:
    """Board metres ``(K, 2)`` back to the source units of ``character``, the inverse of
    :func:`jaxcalli.layout.layout_character` (origin at 0)."""
    x0, y0, w, h = character_extent(character, layout.fit)
    y_down = True if character.frame is None else character.frame.y_down
    extent = max(w, h)
    scale = (layout.box - 2 * layout.margin) / extent if extent > 0 else math.inf
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    out = np.empty_like(xy)
    out[:, 0] = x0 + w / 2 + (xy[:, 0] - layout.box / 2) / scale
    out[:, 1] = y0 + h / 2 + (xy[:, 1] - layout.box / 2) / (-scale if y_down else scale)
    return out


def _rounded(a: np.ndarray, digits: int) -> list:
    return np.round(np.asarray(a, dtype=float), digits).tolist()


def _sample_path(traj) -> tuple[np.ndarray, np.ndarray]:
    count = min(int(math.floor(traj.duration * PATH_RATE_HZ)) + 2, MAX_PATH_SAMPLES)
    t = np.linspace(0.0, traj.duration, count)
    return t, np.asarray(traj.to_scipy()(t), dtype=float)


def plan_answer(plan, character: Character, layout: LayoutOptions) -> dict:
    """One planned character for the page.

    Keys: ``name``; ``path`` with ``t`` (K,) s, ``xy`` (K, 2) pad units and ``z_mm`` (K,) height of
    the brush tip above the board (negative: pressed in); ``pen`` the pen-down intervals
    ``[[t_down, t_up], ...]`` s; ``turning`` per stroke the turning points (pad units);
    ``summary`` the figures shown on the page and ``stats`` all of the trajectory's stats.
    """
    traj = plan.trajectory
    t, p = _sample_path(traj)
    stats = trajectory_to_dict(traj)["stats"]
    summary = {"duration_s": traj.duration, **{k: stats.get(k) for k in SUMMARY_KEYS if k != "duration_s"}}
    return {
        "name": plan.name,
        "path": {
            "t": _rounded(t, 4),
            "xy": _rounded(board_to_source(p[:, :2], character, layout), 2),
            "z_mm": _rounded((p[:, 2] - traj.board_z) * 1e3, 2),
        },
        "pen": [[float(a), float(b)] for a, b in traj.pen],
        "turning": [_rounded(board_to_source(q, character, layout), 2) for q in plan.waypoints.turning],
        "summary": summary,
        "stats": stats,
    }


def ink_png(ink: np.ndarray, rgba: Sequence[int] = INK_RGBA) -> str:
    """A boolean raster ``(rows, cols)`` (row 0 at the top) as a PNG data URL: ink in ``rgba``,
    the rest transparent."""
    from matplotlib import image

    img = np.zeros(ink.shape + (4,), dtype=np.uint8)
    img[ink] = rgba
    buf = io.BytesIO()
    image.imsave(buf, img, format="png")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def ink_answer(result, character: Character, layout: LayoutOptions) -> dict:
    """One simulated flight for the page: ``png`` (data URL), ``rect`` ``[left, top, width, height]``
    of the image in pad units (for a y-down pad; ``flip`` true when the image must be drawn upside
    down, for a y-up source) and the flight ``metrics`` shown on the page."""
    g = result.grid
    corners = board_to_source(np.array([[g.x0, g.y0 + g.rows * g.pixel], [g.x0 + g.cols * g.pixel, g.y0]]), character, layout)
    (left, top), (right, bottom) = corners
    return {
        "name": result.name,
        "png": ink_png(np.asarray(result.ink, dtype=bool)),
        "rect": [float(left), float(min(top, bottom)), float(right - left), float(abs(bottom - top))],
        "flip": bool(top > bottom),
        "metrics": {k: _finite_or_none(result.metrics.get(k)) for k in FLIGHT_KEYS},
    }


def _finite_or_none(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None  # e.g. the IoU of a flight that left no ink
    return v
