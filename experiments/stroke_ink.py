"""Where the ink is lost, stroke by stroke: the plan against the flight (issue 22, 当 below IoU 0.9).

    python experiments/stroke_ink.py [--chars 一马当先] [--quick] [--out DIR]

The characters are planned together as ``jaxcalli write`` plans them (default options), once with
the waypoints between turning points on the input stroke (``PathOptions.follow_stroke``, the
default) and once on the chords between turning points (``follow_stroke=False``, before), and
flown in one batched simulation (default ``FlightOptions``, seed 0). Each ink pixel of the flight
or of the reference is given to its nearest input stroke; per stroke, ``stroke_ink.md`` lists how
far the planned pen-down path (planned descent >= 3 mm) lies from its input stroke (mean and
largest, mm), the IoU of the plan flown perfectly (the planned tip path, inked by the brush model at
the planned descent: what the plan itself loses) and the IoU of the flight (what tracking loses
on top). ``--quick``: the quick character.
"""

from __future__ import annotations

import argparse
import sys

import _common as c
import jax
import numpy as np

import jaxcalli as jc
from jaxcalli.sim import FlightOptions, fly_trajectories_full, sim_params
from jaxcalli.sim.ink import distance_to_polylines_m, render_path
from jaxcalli.sim.widths import WRITING_DESCENT
from jaxcalli.turning import polyline_distance

FLIGHT = FlightOptions(figures=False)
CASES = (("on the stroke (default)", True), ("on the chords", False))


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else float("nan")


def _runs(flag: np.ndarray) -> list[np.ndarray]:
    idx = np.flatnonzero(flag)
    return np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if idx.size else []


def stroke_rows(r, brush) -> list[list]:
    """Per stroke of one flown plan: length, planned offset mean / max (mm), plan IoU, flown IoU."""
    from jaxcalli.path.press import width_of_depth

    g, ref, ink = r.grid, r.ink_reference, r.ink
    tip_ref = r.tip_ref - np.array([0.0, 0.0, r.metrics["board"]["board_z"]])
    descent = -tip_ref[:, 2]
    planned = render_path(tip_ref[:, :2], width_of_depth(np.maximum(descent, 0.0), brush), g)
    nearest = np.argmin(np.stack([distance_to_polylines_m([s], g) for s in r.strokes]), axis=0)
    rows = []
    for k, (s, run) in enumerate(zip(r.strokes, _runs(descent >= WRITING_DESCENT))):
        off = 1e3 * np.asarray(polyline_distance(tip_ref[run, :2], s))
        mine = nearest == k
        length = 1e3 * float(np.sum(np.hypot(*np.diff(s, axis=0).T)))
        rows.append([k + 1, f"{length:.0f}", f"{off.mean():.2f}", f"{off.max():.2f}",
                     f"{_iou(planned & mine, ref & mine):.3f}", f"{_iou(ink & mine, ref & mine):.3f}"])  # fmt: skip
    rows.append(["all", "", "", "", f"{_iou(planned, ref):.3f}", f"{_iou(ink, ref):.3f}"])
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chars", default="一马当先", help="characters planned together")
    c.bench.add_output_args(ap, c.RESULTS, c.QUICK_CHARACTER)
    args = ap.parse_args(argv)
    chars = c.QUICK_CHARACTER if args.quick else args.chars
    plans, labels = [], []
    for label, follow in CASES:
        options = c.OPTIONS.replace(path=c.OPTIONS.path.replace(follow_stroke=follow))
        plans += [p.trajectory for p in jc.plan_characters(list(chars), options)]
        labels += [(ch, label) for ch in chars]
    results = fly_trajectories_full(plans, None, FLIGHT, names=[f"p{i}" for i in range(len(plans))])
    brush = sim_params(FLIGHT).brush
    body = []
    for (ch, label), r in zip(labels, results):
        body += [[ch, label] + row for row in stroke_rows(r, brush)]
    header = ["char", "waypoints between turning points", "stroke", "length (mm)", "planned path off the stroke, mean (mm)",
              "max (mm)", "IoU, the plan flown perfectly", "IoU, flown"]  # fmt: skip
    text = f"""# Where the ink is lost, stroke by stroke (issue 22)

Produced by `nice -n 10 python experiments/stroke_ink.py --chars {chars}` ({jax.devices()[0].platform}; {c.MACHINE}).
{"".join(chars)} planned together with the default options, the waypoints between turning points on the input
stroke (`PathOptions.follow_stroke`, the default) or on the chords between turning points (before), flown
with the default `FlightOptions`, seed 0. Per stroke: how far the planned pen-down path (planned descent >= 3 mm)
lies from the input stroke; the IoU against the reference ink of the plan flown perfectly (the planned tip path
inked by the brush model at the planned descent) and of the flight, each over the pixels nearest that stroke.

{c.bench.table(header, body)}
"""
    c.write(c.bench.output_path(args, c.RESULTS), "stroke_ink.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
