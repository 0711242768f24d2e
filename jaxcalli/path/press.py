"""How hard the brush presses along each stroke: a width profile from the writing, as press depths.

The ink width of the brush on its bearing is set by how far the tip is commanded below the board
(:mod:`jaxcalli.sim.brush`: the footprint widens with the bristles' compression). So a width
profile along a stroke is planned as the brush-tip height of its pen-down waypoints,
``board_z - depth``, with the depth that the brush model gives for the wanted width
(:func:`jaxcalli.sim.brush.descent_for_width`), kept in ``[press_min, press_max]`` (at the
defaults 4 to 20 mm, 11.7 to 19.0 mm of ink, well inside the bearing's 35 mm of travel).

Where the profile comes from, per character (:func:`press_profiles`):

* **pressure** (pad, tablet JSON, InkML ``F``): as before, ``press_min + pressure (press_max -
  press_min)`` (the width follows through the brush model);
* **width** (SVG ``stroke-width``, a Make Me a Hanzi outline's width along its median): the
  *relative* width ``w / median(w)`` over the character times the nominal width (the footprint at
  ``press_depth``), clipped to the brush's range: the source's absolute widths (6 cm on a 1 m
  Make Me a Hanzi box) are far beyond any brush, its shape is what the brush can follow;
* **neither**, or one width everywhere (KanjiVG and other centre-line fonts, whose SVG gives every
  stroke the same ``stroke-width``): a calligraphic default, :func:`calligraphic_profile`.

The profile sets the depth of every waypoint along the stroke (:func:`node_depths`).
``PathOptions.uniform_width`` turns the width profiles off: the nominal depth, or the pressure's
map at the turning points and linear between them (the behaviour before the profiles).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..strokes import Character, Stroke
from .options import PathOptions

if TYPE_CHECKING:  # the brush model imports JAX: loaded when a profile is computed, not with the path
    from ..sim.params import BrushParams

__all__ = ["calligraphic_profile", "node_depths", "press_profiles", "profiled", "width_of_depth"]

START_PRESS = 1.3  # -, width at the start of a stroke (the brush set down), times the nominal width
BODY = 0.85  # -, width through the stroke, times the nominal width
END_PRESS = 1.2  # -, width of a stroke that ends with a press (dun), times the nominal width
RAMP_FRACTION = 0.3  # -, the start and end ramps take this share of the stroke's length ...
FLAT_WIDTH = 0.01  # -, source widths that all lie within this share of their median carry no profile
RAMP_MIN, RAMP_MAX = 0.04, 0.12  # m, ... kept in this range (at 0.1 m/s, 0.4 to 1.2 s: the z loop can follow)


def _brush(brush: BrushParams | None) -> BrushParams:
    from ..sim.params import BrushParams

    return BrushParams() if brush is None else brush


def width_of_depth(depth, brush: BrushParams | None = None) -> np.ndarray:
    """Footprint width (m) of the brush pressed ``depth`` (m) below the board (host NumPy; default
    brush: :class:`~jaxcalli.sim.params.BrushParams`)."""
    from ..sim.brush import footprint_width, normal_force

    brush = _brush(brush)
    return np.asarray(footprint_width(normal_force(np.asarray(depth, dtype=float), brush), brush), dtype=float)


def _arc(points: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])


def _flicks(points: np.ndarray) -> bool:
    """Whether a stroke ends with a flick (lifted while moving): its last 2 cm go left (a falling
    left stroke, pie) or up (a rising stroke or a hook); a stroke ending rightwards or down presses."""
    s = _arc(points)
    j = int(np.searchsorted(s, s[-1] - 0.02, side="right")) - 1
    d = points[-1] - points[max(j, 0)]
    norm = float(np.hypot(*d))
    return norm > 0 and (d[0] < -0.3 * norm or d[1] > 0.3 * norm)


def calligraphic_profile(points: np.ndarray, nominal: float, lo: float) -> np.ndarray:
    """Widths (m, ``(K,)``) along a centre-line stroke ``points`` ``(K, 2)`` (board metres, y up).

    The brush is set down pressed (``START_PRESS`` times ``nominal``), lightens through the
    stroke (``BODY``) and ends with a press (``END_PRESS``) or, for a stroke that leaves left or
    up (:func:`_flicks`), a flick that thins to ``lo``; each change is a cosine ramp over
    ``RAMP_FRACTION`` of the stroke (4 to 12 cm). A dot is pressed at the start width.
    """
    s = _arc(np.asarray(points, dtype=float))
    if s[-1] <= 0:
        return np.full(s.shape, START_PRESS * nominal)
    ramp = float(np.clip(RAMP_FRACTION * s[-1], RAMP_MIN, RAMP_MAX))
    ramp = min(ramp, 0.5 * s[-1])

    def bump(u):  # 1 at u <= 0, 0 at u >= 1, a cosine between
        return 0.5 * (1.0 + np.cos(np.pi * np.clip(u, 0.0, 1.0)))

    end = lo if _flicks(points) else END_PRESS * nominal
    body = BODY * nominal
    w = body + (START_PRESS * nominal - body) * bump(s / ramp)
    return w + (end - body) * bump((s[-1] - s) / ramp)


def _limits(o: PathOptions, brush: BrushParams) -> tuple[float, float]:
    from ..sim.brush import travel_descent

    deepest = min(o.press_max, travel_descent(brush))
    return o.press_min, deepest


def profiled(board: Character, o: PathOptions) -> bool:
    """Whether ``board``'s strokes are pressed by their profile at every waypoint along them; not
    with ``uniform_width``, where the depth (nominal, or the pressure's) is set at the turning
    points and linear between them, as before the profiles."""
    return not o.uniform_width


def press_profiles(board: Character, o: PathOptions, brush: BrushParams | None = None) -> list[np.ndarray]:
    """Press depth (m, ``(K_i,)``, below the board) at every point of every stroke of ``board``
    (a character on the board, metres); see the module doc for the sources (default brush:
    :class:`~jaxcalli.sim.params.BrushParams`)."""
    from ..sim.brush import descent_for_width

    brush = _brush(brush)
    if o.uniform_width or any(s.pressure is not None for s in board.strokes):
        return [_uniform(s, o) for s in board.strokes]
    d_lo, d_hi = _limits(o, brush)
    w_lo, w_hi = (float(v) for v in width_of_depth([d_lo, d_hi], brush))
    nominal = float(width_of_depth(o.press_depth, brush))
    every = np.concatenate([s.width for s in board.strokes if s.width is not None] or [np.zeros(0)])
    scale = float(np.median(every[every > 0])) if np.any(every > 0) else 0.0
    if all(s.width is not None for s in board.strokes) and scale > 0 and np.ptp(every) > FLAT_WIDTH * scale:
        widths = [nominal * np.asarray(s.width) / scale for s in board.strokes]
    else:  # no widths, or one width everywhere (a centre-line font's stroke-width): the default
        widths = [calligraphic_profile(s.points, nominal, w_lo) for s in board.strokes]
    return [np.clip(descent_for_width(np.clip(w, w_lo, w_hi), brush), d_lo, d_hi) for w in widths]


def _uniform(s: Stroke, o: PathOptions) -> np.ndarray:
    if s.pressure is not None:
        return o.press_min + s.pressure * (o.press_max - o.press_min)
    return np.full(s.points.shape[0], o.press_depth)


def node_depths(
    points: np.ndarray, idx: np.ndarray, depth: np.ndarray, xy: np.ndarray, seg: np.ndarray, at: np.ndarray | None = None
) -> np.ndarray:
    """Depth (m) at waypoints ``xy`` ``(N, 2)`` between turning points: waypoint n belongs to chord
    ``seg[n - 1]`` (from ``points[idx[seg]]`` to ``points[idx[seg + 1]]``); its place along the
    chord is mapped to the same share of the stroke's arc between those points, where ``depth``
    ``(K,)`` (per stroke point) is interpolated. The first waypoint is the stroke start. ``at``
    ``(N,)``, where given, is each waypoint's arc length along the stroke (m), used as it is (the
    waypoints on the stroke itself, :class:`~jaxcalli.path.PathOptions` ``follow_stroke``)."""
    s = _arc(points)
    if at is not None:
        return np.interp(np.asarray(at, dtype=float), s, depth)
    xy = np.asarray(xy, dtype=float)
    a, b = points[idx[seg]], points[idx[seg + 1]]
    ab = b - a
    f = np.clip(np.einsum("ij,ij->i", xy[1:] - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
    at_ = s[idx[seg]] + f * (s[idx[seg + 1]] - s[idx[seg]])
    return np.concatenate([[depth[idx[0]]], np.interp(at_, s, depth)])
