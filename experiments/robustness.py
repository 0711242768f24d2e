"""What the writing survives: 光 flown under disturbances and model errors (issue 22, item 3).

    python experiments/robustness.py [--chars 光] [--quick] [--out DIR]

Each row flies the default plan (``jaxcalli write`` defaults) and a slower plan (half the writing
speed, the plan one would choose for a disturbed flight) in one batched simulation: gusts of
0.02 / 0.05 / 0.1 m/s^2, motion-capture noise and latency doubled, the bristle stiffness and the
ink rate (the footprint's spread per millimetre of compression) off by +-30 % from what the plan
assumes, and the board 5 mm closer to or farther from the UAV than planned. Writes
``robustness.md``: IoU, RMS position error in contact, stray ink from transits and beyond the
reference, bearing faults, per plan. ``--quick``: the quick character, its default plan, nominal
and gusts of 0.05 m/s^2 only.
"""

from __future__ import annotations

import argparse
import sys
import time

import _common as c
import jax

import jaxcalli as jc
from jaxcalli.sim import FlightOptions, fly_trajectories_full, sim_params

D = FlightOptions(figures=False)
QUICK = f"--chars {c.QUICK_CHARACTER}, the default plan, nominal and gusts 0.05 m/s^2"
SPEEDS = (("default", 1.0), ("slow", 0.5))


def scenarios():
    p = sim_params(D)
    b = p.brush
    return [
        ("nominal", D, p),
        ("gusts 0.02 m/s^2", D._replace(gust_std=0.02), None),
        ("gusts 0.05 m/s^2", D._replace(gust_std=0.05), None),
        ("gusts 0.1 m/s^2", D._replace(gust_std=0.1), None),
        ("mocap noise x2 (0.4 mm)", D._replace(mocap_noise_mm=0.4), None),
        ("mocap latency x2 (20 ms)", D._replace(mocap_latency_ms=20.0), None),
        ("bristles 30 % stiffer", D, p._replace(brush=b._replace(bristle_stiffness=1.3 * b.bristle_stiffness))),
        ("bristles 30 % softer", D, p._replace(brush=b._replace(bristle_stiffness=0.7 * b.bristle_stiffness))),
        ("ink rate +30 % (spread)", D, p._replace(brush=b._replace(spread=1.3 * b.spread))),
        ("ink rate -30 % (spread)", D, p._replace(brush=b._replace(spread=0.7 * b.spread))),
        ("board 5 mm closer", D, p._replace(board_z=0.005)),
        ("board 5 mm farther", D, p._replace(board_z=-0.005)),
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chars", default="光")
    c.bench.add_output_args(ap, c.RESULTS, QUICK)
    args = ap.parse_args(argv)
    cases, speeds = scenarios(), SPEEDS
    if args.quick:
        args.chars, cases, speeds = c.QUICK_CHARACTER, [cases[0], cases[2]], SPEEDS[:1]
    plans, labels = [], []
    t0 = time.perf_counter()
    for ch in args.chars:
        for label, speed in speeds:
            o = c.OPTIONS.replace(path=c.OPTIONS.path.replace(writing_speed=c.OPTIONS.path.writing_speed * speed))
            plans.append(jc.plan_character(ch, o).trajectory)
            labels.append(f"{ch} {label}")
    plan_s = time.perf_counter() - t0
    lines = [
        "# What the writing survives (issue 22)",
        "",
        f"Produced by `python experiments/robustness.py --chars {args.chars}{' --quick' * args.quick}` ({jax.devices()[0].platform}, jax {jax.__version__}). "
        "Plans as `jaxcalli write` makes them (width profile on, re-segmented); 'slow' is the same at half the writing "
        f"speed. Flight options the defaults (`FlightOptions()`), seed 0. Planning took {plan_s:.0f} s.",
        "",
        "| disturbance | plan | duration (s) | IoU | RMS pos contact (mm) | width error mean abs (mm) | stray from transits (mm^2) "
        "| stray beyond reference (mm^2) | bearing faults |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, opt, params in cases:
        t1 = time.perf_counter()
        results = fly_trajectories_full(plans, None, opt, names=labels, params=params)
        for lab, tr, r in zip(labels, plans, results):
            m = r.metrics
            lines.append(
                f"| {name} | {lab} | {tr.duration:.1f} | {m['ink_iou']:.3f} | {m['rms_position_error_contact_mm']:.2f} | "
                f"{m['width']['mean_abs_error_mm']:.2f} | {m['stray_ink_transit_mm2']:.0f} | {m['stray_ink_beyond_reference_mm2']:.0f} | "
                f"{m['bearing_faults']} |"
            )
        print(lines[-1], f"({time.perf_counter() - t1:.0f} s)", flush=True)
    c.write(c.bench.output_path(args, c.RESULTS), "robustness.md", "\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
