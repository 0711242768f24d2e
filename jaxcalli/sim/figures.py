"""Figures of a flight: the paper's Fig. 12-13 (per axis), Fig. 14 (input | plan and flight | ink),
and a 2x2 panel of four UAVs' ink. Each returns a ``matplotlib.figure.Figure`` (no pyplot state)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from ..plots import display_name, title_font
from .ink import BoardGrid

__all__ = ["tracking_figure", "process_figure", "ink_panel_figure", "figure_png"]


def figure_png(fig: Figure, dpi: int = 110) -> bytes:
    """The figure as PNG bytes."""
    import io
    import warnings

    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    with warnings.catch_warnings():  # CJK names without a CJK font: boxes, not an error
        warnings.filterwarnings("ignore", message="Glyph .* missing from font", category=UserWarning)
        fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def tracking_figure(t, ref, resp, quantity: str = "position", contact=None, title: str = "") -> Figure:
    """Fig. 12 (``quantity="position"``, m) or Fig. 13 (``"velocity"``, m/s): reference vs response.

    ``ref`` and ``resp`` are (K, 3) of the UAV; ``contact`` (K,) shades where the brush is down.
    """
    unit = "m" if quantity == "position" else "m/s"
    fig = Figure(figsize=(8.0, 6.5), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    for i, (ax, name) in enumerate(zip(axes, "xyz")):
        if contact is not None and np.any(contact):
            ax.fill_between(t, 0, 1, where=contact, color="0.9", transform=ax.get_xaxis_transform(), lw=0)
        ax.plot(t, ref[:, i], "--", color="tab:blue", lw=1.2, label="reference")
        ax.plot(t, resp[:, i], "-", color="tab:red", lw=0.9, label="response")
        ax.set_ylabel(f"{name} ({unit})")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title or f"{quantity} tracking (grey: brush on the board)", **title_font())
    return fig


def _ink_axes(ax, ink: np.ndarray, grid: BoardGrid, title: str, square: bool = False):
    """The ink raster on ``ax`` at true aspect; ``square`` shows a square window around it (a flat
    character such as 一 then keeps a readable size in a grid of panels)."""
    ax.imshow(ink, cmap="gray_r", vmin=0, vmax=1, extent=grid.extent(), interpolation="nearest")
    ax.set_aspect("equal")
    if square:
        left, right, bottom, top = grid.extent()
        half = 0.5 * max(right - left, top - bottom)
        cx, cy = 0.5 * (left + right), 0.5 * (bottom + top)
        ax.set_xlim(cx - half, cx + half)
        ax.set_ylim(cy - half, cy + half)
    ax.set_title(title, fontsize=9, **title_font())
    ax.set_xlabel("x (m)")


def process_figure(strokes: Sequence[np.ndarray], tip_ref, tip, contact_ref, ink, grid: BoardGrid, name="") -> Figure:
    """Fig. 14: input strokes | planned tip path (dotted) with the flown tip path (solid) | ink."""
    fig = Figure(figsize=(12.0, 4.4), layout="constrained")
    a0, a1, a2 = fig.subplots(1, 3, sharex=True, sharey=True)
    for s in strokes:
        s = np.asarray(s)
        a0.plot(s[:, 0], s[:, 1], "-", color="k", lw=1.5)
    a0.set_title("input strokes", fontsize=9)
    a0.set_ylabel("y (m)")
    a0.set_aspect("equal")
    a1.plot(tip_ref[:, 0], tip_ref[:, 1], ":", color="tab:blue", lw=1.0, label="planned (tip)")
    down = np.where(contact_ref, tip[:, 1], np.nan)
    a1.plot(tip[:, 0], tip[:, 1], "-", color="tab:red", lw=0.6, alpha=0.5, label="flown")
    a1.plot(tip[:, 0], down, "-", color="tab:red", lw=1.4, label="flown, pen down")
    a1.legend(loc="lower right", fontsize=7)
    a1.set_title("planned path and flown path", fontsize=9)
    a1.set_aspect("equal")
    _ink_axes(a2, ink, grid, "ink on the board")
    for a in (a0, a1, a2):
        a.set_xlim(grid.extent()[:2])
        a.set_ylim(grid.extent()[2:])
    fig.suptitle(
        f"{display_name(name)}: input | plan and flight | ink" if name else "input | plan and flight | ink", **title_font()
    )
    return fig


def ink_panel_figure(inks: Sequence[np.ndarray], grids: Sequence[BoardGrid], names: Sequence[str], notes=None) -> Figure:
    """2x2 panel of (up to) four UAVs' ink; ``notes`` an optional line under each name."""
    fig = Figure(figsize=(9.0, 9.0), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    for i, ax in enumerate(axes):
        if i < len(inks):
            note = f"\n{notes[i]}" if notes is not None else ""
            _ink_axes(ax, inks[i], grids[i], f"UAV {i + 1}: {display_name(names[i])}{note}", square=True)
        else:
            ax.set_axis_off()
    count = min(len(inks), 4)
    fig.suptitle(f"{count} UAV{'s' if count > 1 else ''} writing at once (one vmap-ed simulation)")
    return fig
