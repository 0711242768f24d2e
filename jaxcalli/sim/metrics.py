"""Per-UAV flight metrics: tracking errors, ink against the input strokes, bearing faults.

Tracking errors are of the UAV (true position vs its reference, the planned tip plus the brush
offset), as Euclidean norms in 3-D, overall (the plan's duration) and while the brush is on the
board *according to the plan* (planned tip ``z <= board_z``), so two simulators are compared on the
same samples. The tip error adds what the attitude does to the tip (``L`` times the tilt).

Ink: the flown ink (tip path while in contact, width from the brush model) against the reference
ink, "a reference rendering of the input strokes with the same brush at nominal press" (issue 6):
the input strokes drawn with the footprint the brush model gives at the nominal press, the median
planned descent while the pen is down. ``ink_iou`` = |flown ∩ reference| / |flown ∪ reference|;
``missing_ink_fraction`` = |reference \\ flown| / |reference|.

Stray ink, as the issue words it, is "inked area farther than 5 mm from every input stroke":
``stray_ink_mm2`` is the flown ink farther than ``STRAY_DISTANCE`` (5 mm) from the input strokes'
centre lines. A brush whose nominal footprint is wider than 10 mm puts ink farther than 5 mm
from the centre line even when it writes perfectly, so the same measure of the reference ink is
reported as ``reference_stray_ink_mm2`` (the floor of ``stray_ink_mm2`` for a perfect flight).
Two further keys: ``stray_ink_transit_mm2``, the part of the stray ink laid by samples where the
plan has the brush *up* (the target "no stray ink from transits"), and
``stray_ink_beyond_reference_mm2``, the flown ink farther than 5 mm from the reference ink.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from .brush import footprint_width, normal_force
from .ink import BoardGrid, distance_to_polylines_m, render_path, render_polylines
from .params import SimParams

__all__ = ["STRAY_DISTANCE", "nominal_width", "tracking_metrics", "ink_metrics", "count_episodes"]

STRAY_DISTANCE = 0.005  # m


def count_episodes(flag: np.ndarray) -> int:
    """Number of maximal runs of True in a boolean sequence."""
    f = np.asarray(flag, dtype=bool)
    return int(np.count_nonzero(f[1:] & ~f[:-1]) + (1 if f.size and f[0] else 0))


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


def _max(x: np.ndarray) -> float:
    return float(np.max(x)) if x.size else float("nan")


def nominal_width(tip_ref_z: np.ndarray, planned_contact: np.ndarray, params: SimParams) -> tuple[float, float]:
    """(descent, width) in metres at the nominal press: the median planned descent while the pen is down."""
    d = params.board_z - np.asarray(tip_ref_z)[np.asarray(planned_contact)]
    if d.size == 0:
        return 0.0, 0.0
    d_nom = float(np.median(d))
    w = float(footprint_width(normal_force(d_nom, params.brush), params.brush))
    return d_nom, w


def tracking_metrics(flight, tip_ref: np.ndarray, valid: np.ndarray, params: SimParams) -> dict:
    """Tracking errors (mm, mm/s), contact statistics and bearing faults of one UAV's flight."""
    valid = np.asarray(valid, dtype=bool)
    p, p_r = np.asarray(flight.p)[valid], np.asarray(flight.p_ref)[valid]
    v, v_r = np.asarray(flight.v)[valid], np.asarray(flight.v_ref)[valid]
    tip, tip_r = np.asarray(flight.tip)[valid], np.asarray(tip_ref)[valid]
    planned = tip_r[:, 2] <= params.board_z
    flown = np.asarray(flight.descent)[valid] > 0.0
    fault = np.asarray(flight.fault)[valid]
    e = p - p_r
    ep = np.linalg.norm(e, axis=1)
    ev = np.linalg.norm(v - v_r, axis=1)
    et = np.linalg.norm(tip[:, :2] - tip_r[:, :2], axis=1)
    dt = float(params.dt)
    out = {
        "rms_position_error_mm": 1e3 * _rms(ep),
        "max_position_error_mm": 1e3 * _max(ep),
        "rms_velocity_error_mm_s": 1e3 * _rms(ev),
        "max_velocity_error_mm_s": 1e3 * _max(ev),
        "rms_position_error_contact_mm": 1e3 * _rms(ep[planned]),
        "max_position_error_contact_mm": 1e3 * _max(ep[planned]),
        "rms_velocity_error_contact_mm_s": 1e3 * _rms(ev[planned]),
        "max_velocity_error_contact_mm_s": 1e3 * _max(ev[planned]),
        "rms_position_error_contact_xyz_mm": [1e3 * _rms(e[planned, i]) for i in range(3)],
        "mean_z_error_contact_mm": 1e3 * float(np.mean(e[planned, 2])) if planned.any() else float("nan"),
        "rms_tip_error_contact_mm": 1e3 * _rms(et[planned]),
        "max_tip_error_contact_mm": 1e3 * _max(et[planned]),
        "planned_contact_s": dt * int(planned.sum()),
        "flown_contact_s": dt * int(flown.sum()),
        "flown_contact_outside_plan_s": dt * int((flown & ~planned).sum()),
        "max_bearing_compression_mm": 1e3 * float(np.max(np.asarray(flight.bearing)[valid], initial=0.0)),
        "bearing_faults": count_episodes(fault),
        "bearing_fault_s": dt * int(fault.sum()),
        "max_tilt_deg": float(np.degrees(np.max(np.abs(np.asarray(flight.att)[valid, :2]), initial=0.0))),
    }
    return out


def ink_metrics(
    flight,
    valid: np.ndarray,
    strokes: Sequence[np.ndarray],
    width_nominal: float,
    grid: BoardGrid,
    planned: np.ndarray | None = None,
    stroke_widths: Sequence[np.ndarray] | None = None,
) -> tuple[dict, np.ndarray, np.ndarray]:
    """(metrics, flown ink, reference ink) on ``grid``; ``strokes`` are the input strokes in metres.

    ``planned`` (K,) marks the samples where the plan has the brush on the board (for
    ``stray_ink_transit_mm2``); without it that key is not computed. ``stroke_widths`` (one
    ``(K_i,)`` per stroke, m) draws the reference at the plan's intended widths
    (:func:`jaxcalli.sim.widths.intended_stroke_widths`) instead of ``width_nominal``.
    """
    valid = np.asarray(valid, dtype=bool)
    tip = np.asarray(flight.tip)[valid]
    width = np.asarray(flight.width)[valid]
    flown = render_path(tip[:, :2], width, grid)
    if stroke_widths is None:
        ref = render_polylines(strokes, width_nominal, grid)
    else:
        ref = np.zeros_like(flown)
        for line, w in zip(strokes, stroke_widths):
            ref |= render_path(np.asarray(line, dtype=float).reshape(-1, 2), np.asarray(w, dtype=float), grid)
    far_line = distance_to_polylines_m(strokes, grid) > STRAY_DISTANCE
    dist_ref = ndimage.distance_transform_edt(~ref) * grid.pixel if ref.any() else np.full(ref.shape, np.inf)
    inter = np.count_nonzero(flown & ref)
    union = np.count_nonzero(flown | ref)
    n_ref = np.count_nonzero(ref)
    area = grid.pixel_area_mm2
    out = {
        "ink_iou": float(inter / union) if union else float("nan"),
        "missing_ink_fraction": float(np.count_nonzero(ref & ~flown) / n_ref) if n_ref else float("nan"),
        "stray_ink_mm2": float(np.count_nonzero(flown & far_line) * area),
        "reference_stray_ink_mm2": float(np.count_nonzero(ref & far_line) * area),
        "stray_ink_beyond_reference_mm2": float(np.count_nonzero(flown & (dist_ref > STRAY_DISTANCE)) * area),
        "ink_area_mm2": float(np.count_nonzero(flown) * area),
        "reference_ink_area_mm2": float(n_ref * area),
        "nominal_width_mm": 1e3 * float(width_nominal),
        "mean_width_contact_mm": 1e3 * float(np.mean(width[width > 0])) if np.any(width > 0) else 0.0,
    }
    if planned is not None:
        up = ~np.asarray(planned, dtype=bool)[valid]
        transit = render_path(tip[:, :2], np.where(up, width, 0.0), grid)
        out["stray_ink_transit_mm2"] = float(np.count_nonzero(transit & far_line) * area)
        out["ink_from_transits_mm2"] = float(np.count_nonzero(transit) * area)
    return out, flown, ref
