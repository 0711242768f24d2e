"""Figures of a planned trajectory (reads plans only).

:func:`plot_plan` draws one PNG: the input strokes, the turning points and the planned xy path
(pen down solid, pen up dashed) on the left; on the right z(t) against the board surface with
the contact intervals shaded, and |a(t)| per axis. Matplotlib is imported only when a figure is
drawn, through its object API (no pyplot, no global backend state).
"""

from __future__ import annotations

import functools
import io
import os
from pathlib import Path
from typing import Any

import numpy as np

from ._atomic import atomic_write_bytes

__all__ = ["cjk_family", "display_name", "plot_plan", "title_font"]


#: Font families with CJK glyphs, looked for among the installed fonts (first found wins).
CJK_FAMILIES = (
    "Noto Sans CJK",
    "Noto Serif CJK",
    "Source Han Sans",
    "Source Han Serif",
    "WenQuanYi",
    "Droid Sans Fallback",
    "AR PL",
    "IPAexGothic",
    "IPAGothic",
    "TakaoGothic",
    "Unifont",
)


#: File names of CJK fonts looked for among the system's font files when matplotlib's cached font
#: list has none (a font installed after the cache was built, e.g. by ``.ci/run``).
CJK_FILES = ("wqy-microhei", "wqy-zenhei", "notosanscjk", "notoserifcjk", "sourcehan", "droidsansfallback", "uming", "ukai")


def _register_cjk_file() -> None:
    """Add the first system font file named like a CJK font to matplotlib's font list (the cached
    list predates fonts installed since; adding one font is the only change, and it is idempotent)."""
    from matplotlib import font_manager

    for path in sorted(font_manager.findSystemFonts()):
        stem = Path(path).name.lower().replace("-", "").replace("_", "")
        if any(want.replace("-", "") in stem for want in CJK_FILES):
            try:
                font_manager.fontManager.addfont(path)
            except (OSError, RuntimeError, ValueError):  # an unreadable font file: try the next one
                continue
            return


def _find_cjk(names: list[str]) -> str | None:
    for wanted in CJK_FAMILIES:
        for name in names:
            if name.startswith(wanted):
                return name
    return None


@functools.lru_cache(maxsize=1)
def cjk_family() -> str | None:
    """The name of an installed font family with CJK glyphs (matplotlib's font list), or ``None``.

    When matplotlib's cached font list has none, the system's font files are searched once for a
    CJK font (:data:`CJK_FILES`) and it is added to matplotlib's list; figures pass the family per
    text (:func:`title_font`), no rcParams change. ``.ci/run`` installs Debian's
    ``fonts-wqy-microhei`` (1.6 MB, simplified and traditional Chinese and the kanji; Noto CJK is
    56 MB); ``apt install fonts-wqy-microhei`` or ``fonts-noto-cjk`` provides one by hand.
    """
    from matplotlib import font_manager

    found = _find_cjk(sorted({f.name for f in font_manager.fontManager.ttflist}))
    if found is None:
        _register_cjk_file()
        found = _find_cjk(sorted({f.name for f in font_manager.fontManager.ttflist}))
    return found


def display_name(name: str) -> str:
    """``name`` for a figure title: the glyphs (光) when a CJK font is installed
    (:func:`cjk_family`), else non-ASCII characters as code points (光 -> U+5149)."""
    if name.isascii() or cjk_family() is not None:
        return name
    return "".join(c if c.isascii() else f" U+{ord(c):04X} " for c in name).strip()


def title_font() -> dict:
    """Keyword arguments for a title that may hold CJK glyphs: the CJK family first, then
    matplotlib's default (``{}`` when there is no CJK font)."""
    family = cjk_family()
    return {"fontfamily": [family, "DejaVu Sans"]} if family else {}


def plot_plan(
    trajectory: Any, path: str | os.PathLike, *, turning=None, title: str | None = None, samples_per_second: float = 200.0
) -> Path:
    """Write the PNG of ``trajectory`` (a :class:`jaxcalli.trajectory.Trajectory`) to ``path``, atomically.

    Args:
        trajectory: the plan; its ``strokes`` (input strokes on the board) are drawn when present.
        path: the PNG file.
        turning: optional per-stroke ``(M, 2)`` turning points, m.
        title: figure title (default: the trajectory's name and duration).
        samples_per_second: sampling rate of the curves.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    T = float(trajectory.duration)
    t = np.linspace(0.0, T, max(int(T * samples_per_second), 2) + 1)
    p = np.asarray(trajectory.position(t))
    a = np.asarray(trajectory.acceleration(t))
    bz = float(trajectory.board_z)
    down = p[:, 2] <= bz

    fig = Figure(figsize=(12, 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.1, 1))
    ax = fig.add_subplot(grid[:, 0])
    if trajectory.strokes is not None:
        for k, s in enumerate(trajectory.strokes):
            s = np.asarray(s)
            ax.plot(
                s[:, 0], s[:, 1], color="0.75", lw=6, solid_capstyle="round", zorder=1, label="input strokes" if k == 0 else None
            )
    up_xy = np.where(down[:, None], np.nan, p[:, :2])
    dn_xy = np.where(down[:, None], p[:, :2], np.nan)
    ax.plot(up_xy[:, 0], up_xy[:, 1], color="tab:blue", lw=0.8, ls="--", zorder=2, label="pen up (z > board)")
    ax.plot(dn_xy[:, 0], dn_xy[:, 1], color="black", lw=1.6, zorder=3, label="pen down (z <= board)")
    if turning is not None:
        tp = np.concatenate([np.asarray(q).reshape(-1, 2) for q in turning])
        ax.plot(tp[:, 0], tp[:, 1], "o", ms=3.5, mfc="none", color="tab:red", zorder=4, label="turning points")
    ax.plot(*p[0, :2], "^", color="tab:green", ms=8, zorder=5, label="start")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m), up the board")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.07), ncol=3, fontsize=8)
    ax.grid(alpha=0.3)

    az = fig.add_subplot(grid[0, 1])
    az.plot(t, (p[:, 2] - bz) * 1e3, color="black", lw=1)
    az.axhline(0.0, color="tab:brown", lw=1, label="board surface")
    for t0, t1 in trajectory.pen:
        az.axvspan(t0, t1, color="tab:orange", alpha=0.2, lw=0)
    az.set_ylabel("z above board (mm)")
    az.set_title("brush tip height (shaded: brush on the board)", fontsize=9)
    az.grid(alpha=0.3)

    aa = fig.add_subplot(grid[1, 1], sharex=az)
    for i, (name, color) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"))):
        aa.plot(t, np.abs(a[:, i]), color=color, lw=0.9, label=f"|a_{name}|")
    aa.set_xlabel("t (s)")
    aa.set_ylabel("|acceleration| (m/s²)")
    aa.legend(fontsize=8, ncol=3)
    aa.grid(alpha=0.3)

    stats = getattr(trajectory, "stats", {}) or {}
    if title is None:
        name = display_name(trajectory.name)
        title = f"{name or 'trajectory'}: {T:.1f} s, {len(trajectory.pen)} pen-down intervals"
        if "peak_acceleration_norm_m_per_s2" in stats:
            title += f", peak |a| {stats['peak_acceleration_norm_m_per_s2']:.2f} m/s²"
    fig.suptitle(title, **title_font())

    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=100, format="png")
    return atomic_write_bytes(path, buffer.getvalue())
