"""Source coordinates to board metres.

The board frame is x right, y up the board (towards the top of the character), z up, the surface
at ``z = 0`` (the planner's ``board_z``). Each character gets a square box of side ``box`` metres
whose lower-left corner is at ``origin``; inside it, a ``margin`` on every side, and the
character's region (its source frame, or the bounding box of its strokes) is scaled uniformly
(aspect ratio kept) to fit and centred. A y-down source is flipped so the character stands up.

Several characters either share one board side by side (``layout_text(..., shared=True)``: box
``i`` at ``x = i * (box + gap)``) or each get their own board at the origin.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .errors import InputError
from .strokes import Character, Frame, Stroke

__all__ = ["LayoutOptions", "layout_character", "layout_text", "character_extent"]


class LayoutOptions(NamedTuple):
    """How characters are placed on the board (all lengths in metres).

    Attributes:
        box: side of the square character box (the paper's characters were about 1 m).
        margin: free band inside the box on every side.
        fit: ``"frame"`` scales the source's writing area (KanjiVG's 109-unit square, a tablet's
            pad) to the box, so characters keep their relative size and place, as written;
            ``"strokes"`` scales the strokes' own bounding box. Sources without a frame always
            use ``"strokes"``.
        gap: space between neighbouring boxes on a shared board.
    """

    box: float = 1.0
    margin: float = 0.05
    fit: str = "frame"
    gap: float = 0.1


def _check(options: LayoutOptions) -> None:
    if not (np.isfinite(options.box) and options.box > 0):
        raise InputError(f"box must be a positive length in metres, got {options.box}")
    if not (np.isfinite(options.margin) and 0 <= options.margin < options.box / 2):
        raise InputError(f"margin must be in [0, box/2) = [0, {options.box / 2:g}) m, got {options.margin}")
    if options.fit not in ("frame", "strokes"):
        raise InputError(f"fit must be 'frame' or 'strokes', got {options.fit!r}")
    if not (np.isfinite(options.gap) and options.gap >= 0):
        raise InputError(f"gap must be a length >= 0 in metres, got {options.gap}")


def character_extent(ch: Character, fit: str = "frame") -> tuple[float, float, float, float]:
    """``(x0, y0, width, height)`` of the region of ``ch`` that is fitted to the box, source units."""
    if fit == "frame" and ch.frame is not None:
        f = ch.frame
        return f.x0, f.y0, f.width, f.height
    pts = np.concatenate([s.points for s in ch.strokes], axis=0)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return float(lo[0]), float(lo[1]), float(hi[0] - lo[0]), float(hi[1] - lo[1])


def layout_character(ch: Character, options: LayoutOptions = LayoutOptions(), origin=(0.0, 0.0)) -> Character:
    """``ch`` with its points in board metres; its frame becomes the box (y up).

    Timestamps and pressure are kept as they are; widths are scaled to metres like the points.
    """
    _check(options)
    x0, y0, w, h = character_extent(ch, options.fit)
    y_down = True if ch.frame is None else ch.frame.y_down
    inner = options.box - 2 * options.margin
    extent = max(w, h)
    scale = inner / extent if extent > 0 else 0.0  # a single dot goes to the centre
    cx, cy = x0 + w / 2, y0 + h / 2
    ox, oy = float(origin[0]), float(origin[1])
    sy = -scale if y_down else scale
    strokes = []
    for s in ch.strokes:
        p = np.empty_like(s.points)
        p[:, 0] = ox + options.box / 2 + (s.points[:, 0] - cx) * scale
        p[:, 1] = oy + options.box / 2 + (s.points[:, 1] - cy) * sy
        strokes.append(Stroke(p, s.t, s.pressure, None if s.width is None else s.width * scale))
    return Character(ch.name, tuple(strokes), Frame(options.box, options.box, y_down=False, x0=ox, y0=oy))


def layout_text(chars, options: LayoutOptions = LayoutOptions(), *, shared: bool = False) -> list[Character]:
    """Lay out several characters: side by side on one board (``shared``) or each on its own."""
    out = []
    for i, ch in enumerate(chars):
        origin = (i * (options.box + options.gap), 0.0) if shared else (0.0, 0.0)
        out.append(layout_character(ch, options, origin))
    return out
