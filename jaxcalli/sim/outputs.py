"""The files a simulated flight writes: metrics, ink rasters and the paper's figures (host work only)."""

from __future__ import annotations

import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import atomic_write_bytes
from ..plots import display_name

__all__ = ["ink_png", "write_outputs"]


def ink_png(ink: np.ndarray) -> bytes:
    """A boolean ink raster as PNG bytes (ink black on white)."""
    from matplotlib import image

    buf = io.BytesIO()
    image.imsave(buf, (~ink).astype(np.uint8) * 255, cmap="gray", vmin=0, vmax=255, format="png")
    return buf.getvalue()


def write_outputs(out: Path, results: Sequence[Any], figures: bool) -> None:
    """The files of flown plans (:class:`~jaxcalli.sim.flight.FlightResult`) into ``out``: per UAV its
    metrics (``NAME.flight.json``) and ink (``NAME.ink.png``), with ``figures`` the paper's Fig. 12-14
    per UAV and, for several, the ink panel ``flight_panel.png``; each written atomically."""
    from .figures import figure_png, ink_panel_figure, process_figure, tracking_figure

    for r in results:
        files = {"metrics": f"{r.name}.flight.json", "ink": f"{r.name}.ink.png"}
        atomic_write_bytes(out / files["ink"], ink_png(r.ink))
        if figures:
            contact = r.tip_ref[:, 2] <= r.metrics["board"]["board_z"]
            for key, q, fig_no in (("fig12", "position", 12), ("fig13", "velocity", 13)):
                ref = r.flight.p_ref if q == "position" else r.flight.v_ref
                resp = r.flight.p if q == "position" else r.flight.v
                title = f"{display_name(r.metrics['name'])}: UAV {q} tracking, reference vs response (cf. paper Fig. {fig_no})"
                files[key] = f"{r.name}.{key}.png"
                atomic_write_bytes(out / files[key], figure_png(tracking_figure(r.t, ref, resp, q, contact, title)))
            files["fig14"] = f"{r.name}.fig14.png"
            fig = process_figure(r.strokes, r.tip_ref, r.flight.tip, contact, r.ink, r.grid, r.metrics["name"])
            atomic_write_bytes(out / files["fig14"], figure_png(fig))
        r.metrics["files"] = files
        atomic_write_bytes(out / files["metrics"], (json.dumps(r.metrics, indent=2, ensure_ascii=False) + "\n").encode("utf-8"))
    if len(results) > 1 and figures:
        notes = [f"IoU {r.metrics['ink_iou']:.2f}, RMS {r.metrics['rms_position_error_contact_mm']:.1f} mm" for r in results[:4]]
        fig = ink_panel_figure(
            [r.ink for r in results[:4]], [r.grid for r in results[:4]], [r.metrics["name"] for r in results[:4]], notes
        )
        atomic_write_bytes(out / "flight_panel.png", figure_png(fig))
