"""Does re-timing improve the ink? 光 and 成 planned three ways and flown (issue 22, item 2).

    python experiments/retiming_ink.py [--out experiments/results] [--chars 光成]

The three plans of ``jaxcalli write``: re-segmented with the total time kept (the default), at the
path's own times (``--no-resegment``) and re-segmented with free total time (``--free-time``),
each with the default width profile, flown together (one batched simulation, default
``FlightOptions``). Writes ``retiming_ink.md``: IoU, RMS position error in contact, RMS tip error,
duration and planning time per plan.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import _common as c
import jax

import jaxcalli as jc
from jaxcalli.sim import FlightOptions, fly_trajectories_full

TIMINGS = [
    ("re-segmented, total time kept (default)", jc.TimingOptions()),
    ("path's own times (--no-resegment)", None),
    ("re-segmented, free time (--free-time)", jc.TimingOptions(mode="free")),
]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).parent / "results"))
    ap.add_argument("--chars", default="光成")
    args = ap.parse_args(argv)
    plans, rows = [], []
    for ch in args.chars:
        for label, timing in TIMINGS:
            t0 = time.perf_counter()
            plans.append(jc.plan_character(ch, c.OPTIONS.replace(timing=timing)).trajectory)
            rows.append((ch, label, time.perf_counter() - t0))
    results = fly_trajectories_full(plans, None, FlightOptions(figures=False), names=[f"{r[0]}{i}" for i, r in enumerate(rows)])
    lines = [
        "# Re-timing and the ink (issue 22)",
        "",
        f"Produced by `python experiments/retiming_ink.py --chars {args.chars}` ({jax.devices()[0].platform}, jax "
        f"{jax.__version__}); default `PlanOptions` but the timing, default `FlightOptions`, seed 0. Planning times "
        "are wall clock on a shared 2-core machine (compilation included for the first plan of each kind).",
        "",
        "| char | plan | duration (s) | IoU | RMS pos contact (mm) | RMS tip xy contact (mm) | width mean abs err (mm) | planning (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (ch, label, secs), tr, r in zip(rows, plans, results):
        m = r.metrics
        lines.append(
            f"| {ch} | {label} | {tr.duration:.1f} | {m['ink_iou']:.3f} | {m['rms_position_error_contact_mm']:.2f} | "
            f"{m['rms_tip_error_contact_mm']:.2f} | {m['width']['mean_abs_error_mm']:.2f} | {secs:.0f} |"
        )
        print(lines[-1], flush=True)
    out = Path(args.out) / "retiming_ink.md"
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
