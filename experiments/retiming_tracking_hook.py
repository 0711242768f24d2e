"""The library's re-timing with the tracking term, flown: 光 and 成 at weights 0, 3, 10, 30 (issue 22, item 2).

    python experiments/retiming_tracking_hook.py [--chars 光成] [--weights 0,3,10,30] [--every-segment 10]
        [--quick] [--out DIR]

Each character is planned by :func:`jaxcalli.plan_character` (default ``PlanOptions``, total time
kept) with ``TimingOptions(tracking_weight=w)``, the term ``w P`` over the pen-down segments in the
minimum-jerk QP (:mod:`jaxcalli.qp.tip`) and the re-segmentation minimising its optimal value
(:mod:`jaxcalli.timing.tracking`), and at the path's own times
(``--no-resegment``) for reference; all plans are flown together (one batched simulation, default
``FlightOptions``). Writes ``retiming_tracking_hook.md``: IoU, RMS position and tip error in
contact, duration, planning time, ``f`` and ``w P`` of the plan.

The pipeline (``jaxcalli.plan_step``) hands each character's pen-down flags to ``plan_batch``;
``--every-segment w`` adds a plan at weight ``w`` without them (every segment counts, as
``jaxcalli write --tracking-weight w`` planned before the flags were passed), by wrapping
``jaxcalli.batched.plan_batch``. ``--quick``: the quick character at ``w = 10``, no every-segment plan.
"""

from __future__ import annotations

import argparse
import sys
import time

import _common as c
import jax

import jaxcalli as jc
from jaxcalli import batched
from jaxcalli.sim import FlightOptions, fly_trajectories_full

PLAN_BATCH = batched.plan_batch
QUICK = f"--chars {c.QUICK_CHARACTER} --weights 10, no --every-segment"


def _every_segment(*args, **kwargs):
    """``plan_batch`` without the pen-down flags the pipeline passes: every segment counts."""
    return PLAN_BATCH(*args, **{**kwargs, "pen_down": None})


def _plan(ch: str, timing, every_segment: bool = False) -> tuple:
    """``(trajectory, planning seconds)`` of ``ch`` (the tracking term over every segment if ``every_segment``)."""
    batched.plan_batch = _every_segment if every_segment else PLAN_BATCH
    try:
        t0 = time.perf_counter()
        traj = jc.plan_character(ch, c.OPTIONS.replace(timing=timing)).trajectory
        return traj, time.perf_counter() - t0
    finally:
        batched.plan_batch = PLAN_BATCH


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chars", default="光成")
    ap.add_argument("--weights", default="0,3,10,30")
    ap.add_argument("--every-segment", type=float, default=10.0, help="also this weight without pen-down flags")
    c.bench.add_output_args(ap, c.RESULTS, QUICK)
    args = ap.parse_args(argv)
    if args.quick:
        args.chars, args.weights, args.every_segment = c.QUICK_CHARACTER, "10", None
    weights = [float(w) for w in args.weights.split(",")]
    plans, rows = [], []
    for ch in args.chars:
        fixed, secs = _plan(ch, None)
        plans.append(fixed)
        rows.append((ch, "path's own times (--no-resegment)", secs))
        for w in weights:
            traj, secs = _plan(ch, jc.TimingOptions(tracking_weight=w))
            plans.append(traj)
            rows.append((ch, f"re-segmented, tracking_weight {w:g}" + (" (default)" if w == 0 else ""), secs))
            print(ch, w, f"{secs:.0f} s", flush=True)
        if args.every_segment is not None:  # the tracking term without the pen-down flags
            w = args.every_segment
            traj, secs = _plan(ch, jc.TimingOptions(tracking_weight=w), every_segment=True)
            plans.append(traj)
            rows.append((ch, f"re-segmented, tracking_weight {w:g}, every segment (no pen-down flags)", secs))
    results = fly_trajectories_full(plans, None, FlightOptions(figures=False), names=[f"{r[0]}{i}" for i, r in enumerate(rows)])
    lines = [
        "# The re-timing's tracking term, flown (issue 22, item 2)",
        "",
        f"Produced by `python experiments/retiming_tracking_hook.py --chars {args.chars} --weights {args.weights}{'' if args.every_segment is None else f' --every-segment {args.every_segment:g}'}` "
        f"({jax.devices()[0].platform}, jax {jax.__version__}); default `PlanOptions` but the timing (total time kept, "
        "L-BFGS), default `FlightOptions`, seed 0. `f`: the plan's QP value (`stats.segment_cost`); `w P`: the "
        "tracking term at the final durations (`stats.resegment.tracking_term`). Planning times are wall clock on a "
        "shared 2-core machine, compilation included for the first plan of each kind (weight 0: the default "
        "program; the first weight > 0 compiles the tracked one, later weights reuse it: the weight is traced).",
        "",
        "| char | plan | duration (s) | IoU | RMS pos contact (mm) | RMS tip xy contact (mm) | f (m^2) | w P (m^2) | planning (s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for (ch, label, secs), tr, r in zip(rows, plans, results):
        m = r.metrics
        reseg = tr.stats.get("resegment", {})
        term = reseg.get("tracking_term")
        lines.append(
            f"| {ch} | {label} | {tr.duration:.1f} | {m['ink_iou']:.3f} | {m['rms_position_error_contact_mm']:.2f} | "
            f"{m['rms_tip_error_contact_mm']:.2f} | {tr.stats['segment_cost']:.4g} | "
            f"{'-' if term is None else f'{term:.3g}'} | {secs:.0f} |"
        )
        print(lines[-1], flush=True)
    c.write(c.bench.output_path(args, c.RESULTS), "retiming_tracking_hook.md", "\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
