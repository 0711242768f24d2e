"""Crazyflie parts that the firmware takes: re-fitted and, where one upload cannot hold the writing, split.

The firmware holds one trajectory of at most ``max_pieces`` pieces (a ``uint8`` count: 255) in
``memory_bytes`` of trajectory memory (4096, 132 bytes a raw piece: 31 pieces). A part is a
stretch ``[t0, t1]`` of the trajectory re-fitted by :func:`~jaxcalli.export.refit.fit_within`
within the tolerance, with at most ``limits.pieces`` pieces:

1. the whole trajectory, when it fits in one part (no split);
2. otherwise consecutive strokes, grouped greedily (as many as fit in one part), cut at the cuts
   of :func:`~jaxcalli.export.split.stroke_windows`: the slowest moment of a pen-up gap, where the
   UAV nearly hovers in the air. Each part starts and ends at rest (the re-fit's ends), so the
   UAV waits there while the next part is uploaded;
3. with ``one_stroke_each`` (``--split-strokes``), one part a stroke.

The fits aim :data:`FLOAT32_ROOM` inside the tolerance: the firmware stores and evaluates the
pieces in float32, which moves them by about 1 µm (measured on 一马当先), and the tolerance
holds for what it flies.

A stroke that no part can hold within the tolerance is a :class:`PartError` that says which
part, what its best fit deviates, and what would meet it (a tolerance, or a memory size).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .crazyflie import MEMORY_BYTES, RAW_PIECE_BYTES
from .pieces import Pieces, window
from .refit import PIECE_LIMIT, Refit, ToleranceError, fit_within, refit
from .split import stroke_windows

__all__ = ["FLOAT32_ROOM", "Limits", "Part", "PartError", "firmware_parts"]

#: m: the fits stay this far inside the tolerance, room for the float32 rounding of the upload.
FLOAT32_ROOM = 5e-6


class Limits(NamedTuple):
    """What one uploaded part may hold.

    Attributes:
        max_pieces: pieces in one trajectory (the firmware's ``uint8`` count: 255).
        memory_bytes: trajectory memory, bytes (4096); a raw piece takes 132.
    """

    max_pieces: int = PIECE_LIMIT
    memory_bytes: int = MEMORY_BYTES

    @property
    def pieces(self) -> int:
        """The most pieces of one part: ``min(max_pieces, memory_bytes // 132)``."""
        return min(self.max_pieces, self.memory_bytes // RAW_PIECE_BYTES)

    def describe(self) -> str:
        """``31 pieces (4096 B of trajectory memory, 132 B a piece)`` or ``... (--max-pieces 12)``."""
        if self.pieces < self.memory_bytes // RAW_PIECE_BYTES:
            return f"{self.pieces} pieces (--max-pieces {self.max_pieces})"
        return f"{self.pieces} pieces ({self.memory_bytes} B of trajectory memory, {RAW_PIECE_BYTES} B a piece)"


class Part(NamedTuple):
    """One uploadable part: ``[start, end]`` s of the trajectory, strokes ``first..last`` (1-based)."""

    start: float
    end: float
    fit: Refit
    strokes: tuple[int, int]


class PartError(ToleranceError):
    """No part within the limits meets the tolerance; the message says what would."""


def firmware_parts(
    board: Pieces, board_z: float, limits: Limits, tolerance: float, *, label: str, one_stroke_each: bool = False
) -> list[Part]:
    """The parts of ``board`` (the trajectory's exact pieces, board frame) within ``limits`` and ``tolerance`` (m).

    Raises:
        PartError: a stroke that one part cannot hold within ``tolerance``.
        InputError: the trajectory must be split but never touches the board.
    """
    n, duration = limits.pieces, board.duration
    aim = tolerance - FLOAT32_ROOM if tolerance > 2 * FLOAT32_ROOM else tolerance
    if not one_stroke_each:
        whole = fit_within(board, board_z, n, aim)
        if whole is not None:
            return [Part(0.0, duration, whole, (1, max(1, len(whole.contact))))]
    windows = stroke_windows(board, board_z)
    parts, i = [], 0
    while i < len(windows):
        best: tuple[int, Refit] | None = None
        for j in range(i, i + 1 if one_stroke_each else len(windows)):
            fitted = fit_within(window(board, windows[i][0], windows[j][1]), board_z, n, aim)
            if fitted is None:
                break
            best = (j, fitted)
        if best is None:
            raise _strokes_error(board, board_z, windows, limits, tolerance, aim, label)
        j, fitted = best
        parts.append(Part(windows[i][0], windows[j][1], fitted, (i + 1, j + 1)))
        i = j + 1
    return parts


def _strokes_error(board: Pieces, board_z: float, windows, limits: Limits, tolerance: float, aim: float, label: str) -> PartError:
    """Which strokes fit no part, and what would meet them all (a looser tolerance, or more memory)."""
    failing: list[int] = []
    deviation, smallest = 0.0, 0.0  # smallest: pieces a part would need (inf: none up to 255)
    for k, (t0, t1) in enumerate(windows):
        part = window(board, t0, t1)
        if fit_within(part, board_z, limits.pieces, aim) is not None:
            continue
        failing.append(k + 1)
        try:
            refit(part, board_z, limits.pieces, aim, one_stroke=True)
        except ToleranceError as exc:
            deviation = max(deviation, exc.deviation)
            smallest = max(smallest, exc.smallest if exc.smallest is not None else math.inf)
    named = f"stroke {failing[0]}" if len(failing) == 1 else f"strokes {', '.join(map(str, failing))}"
    where = f"{label}: crazyflie: {named} of {len(windows)}"
    if math.isinf(deviation):
        got = f"{limits.pieces} pieces cannot keep the brush's contact with the board"
    else:
        got = f"the best fit in {limits.pieces} pieces deviates up to {deviation * 1e3:.3g} mm"
    advice = []
    if math.isfinite(deviation):
        advice.append(f"--tolerance-mm {math.ceil((deviation + FLOAT32_ROOM) * 1e4) / 10:g}")
    if math.isfinite(smallest):
        need = int(smallest)
        extra = f" --max-pieces {need}" if need > limits.max_pieces else ""
        advice.append(f"{need} pieces a part (--memory-bytes {need * RAW_PIECE_BYTES}{extra})")
    fix = " or ".join(advice) if advice else "lower writing speeds (a plan with fewer spans a stroke)"
    message = (
        f"{where}: {got}, more than --tolerance-mm {tolerance * 1e3:g} allows in one part of {limits.describe()}; "
        f"{fix} would meet it"
    )
    return PartError(message, deviation, None if math.isinf(smallest) else int(smallest))
