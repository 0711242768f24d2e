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

import dataclasses
import math
from typing import Any

import numpy as np

from ._numbers import as_float_array, check_type
from .errors import InputError
from .strokes import Character, Frame, Stroke

__all__ = ["LayoutOptions", "character_extent", "join_on_board", "layout_character", "layout_text"]


@dataclasses.dataclass(frozen=True)
class LayoutOptions:
    """How characters are placed on the board (all lengths in metres), validated when made.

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

    def __post_init__(self) -> None:
        if not (_finite(self.box) and self.box > 0):
            raise InputError(f"box must be a positive length in metres, got {self.box}")
        if not (_finite(self.margin) and 0 <= self.margin < self.box / 2):
            raise InputError(f"margin must be in [0, box/2) = [0, {self.box / 2:g}) m, got {self.margin}")
        if self.fit not in ("frame", "strokes"):
            raise InputError(f"fit must be 'frame' or 'strokes', got {self.fit!r}")
        if not (_finite(self.gap) and self.gap >= 0):
            raise InputError(f"gap must be a length >= 0 in metres, got {self.gap}")

    def replace(self, **changes: Any) -> LayoutOptions:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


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
    check_type(ch, Character, "ch"), check_type(options, LayoutOptions, "options")
    xy = as_float_array(origin, "origin")
    if xy.shape != (2,):
        raise InputError(f"origin must be two numbers (x, y in metres), got shape {xy.shape}")
    x0, y0, w, h = character_extent(ch, options.fit)
    y_down = True if ch.frame is None else ch.frame.y_down
    inner = options.box - 2 * options.margin
    extent = max(w, h)
    scale = inner / extent if extent > 0 else 0.0  # a single dot goes to the centre
    cx, cy = x0 + w / 2, y0 + h / 2
    ox, oy = float(xy[0]), float(xy[1])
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
    if isinstance(chars, (str, bytes, Character)):
        raise InputError(f"chars must be a sequence of jaxcalli.Character, got {type(chars).__name__}")
    for i, ch in enumerate(chars):
        check_type(ch, Character, f"chars[{i}]")
        origin = (i * (options.box + options.gap), 0.0) if shared else (0.0, 0.0)
        out.append(layout_character(ch, options, origin))
    return out


def join_on_board(chars, options: LayoutOptions = LayoutOptions(), name: str | None = None) -> Character:
    """Several characters side by side on one board, as one character in board metres
    (its strokes in writing order, character after character)."""
    chars = list(chars)
    if not chars:
        raise InputError("join_on_board needs at least one character")
    if name is not None and not isinstance(name, str):
        raise InputError(f"name must be a str or None, got {type(name).__name__}")
    boards = layout_text(chars, options, shared=True)
    strokes = tuple(s for b in boards for s in b.strokes)
    width = len(boards) * options.box + (len(boards) - 1) * options.gap
    label = name if name is not None else "".join(c.name for c in chars)
    return Character(label, strokes, Frame(width, options.box, y_down=False))
