"""Width from the writing, flown (issue 22, item 1): the flown width against the intended one.

    python experiments/width_ink.py [--quick] [--out DIR]

Plans with the default options (width profile on): 光 (KanjiVG, the calligraphic default profile),
the Make Me a Hanzi test character 马 (``tests/data/ma.json``, widths from its outlines) and the
pressure-carrying tablet file ``tests/data/tablet.json``, plus 光 with ``--uniform-width``; flies
them in one batched simulation (default ``FlightOptions``) and writes ``width_ink.md`` (per
stroke: intended and flown width range, correlation along the stroke, mean error) and
``width_ink.png`` (the four inks). ``--quick``: the quick character with and without
``--uniform-width``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import _common as c
import jax

import jaxcalli as jc
from jaxcalli.sim import FlightOptions, fly_trajectories_full
from jaxcalli.sim.figures import figure_png, ink_panel_figure

DATA = Path(__file__).resolve().parent.parent / "tests" / "data"
CASES = [
    ("光", "光", False),
    ("光 --uniform-width", "光", True),
    ("马 (Make Me a Hanzi)", DATA / "ma.json", False),
    ("tablet.json (pressure)", DATA / "tablet.json", False),
]
QUICK_CASES = [(c.QUICK_CHARACTER, c.QUICK_CHARACTER, False), (f"{c.QUICK_CHARACTER} --uniform-width", c.QUICK_CHARACTER, True)]


def _fmt(x):
    return "n/a (flat)" if x is None else f"{x:.3f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    c.bench.add_output_args(ap, c.RESULTS, f"{c.QUICK_CHARACTER} with and without --uniform-width")
    args = ap.parse_args(argv)
    cases = QUICK_CASES if args.quick else CASES
    plans = []
    for _, src, uniform in cases:
        o = c.OPTIONS.replace(path=c.OPTIONS.path.replace(uniform_width=uniform))
        plans.append(jc.plan_character(src, o).trajectory)
    names = [n for n, _, _ in cases]
    results = fly_trajectories_full(plans, None, FlightOptions(figures=False), names=names)
    lines = [
        "# Width from the writing, flown (issue 22)",
        "",
        f"Produced by `python experiments/width_ink.py{' --quick' * args.quick}` ({jax.devices()[0].platform}, jax {jax.__version__}); default "
        "`PlanOptions` (re-segmented), default `FlightOptions`, seed 0. Per stroke, over the samples where the plan "
        "presses at least 3 mm (touchdown and lift left out): the intended width (the brush model at the planned tip "
        "height) and the flown one (the simulated brush), min-max in mm, the correlation along the stroke and the "
        "mean error (flown - intended). Targets: correlation >= 0.9, mean error <= 1 mm.",
        "",
        "| plan | IoU | RMS pos contact (mm) | stroke | intended (mm) | flown (mm) | correlation | mean error (mm) | mean abs error (mm) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in zip(names, results):
        m = r.metrics
        for k, s in enumerate(m["width"]["strokes"]):
            head = f"| {name} | {m['ink_iou']:.3f} | {m['rms_position_error_contact_mm']:.2f} " if k == 0 else "| | | "
            lines.append(
                head + f"| {k + 1} | {s['intended_mm'][1]:.1f}-{s['intended_mm'][2]:.1f} | {s['flown_mm'][1]:.1f}-"
                f"{s['flown_mm'][2]:.1f} | {_fmt(s['correlation'])} | {s['mean_error_mm']:.2f} | {s['mean_abs_error_mm']:.2f} |"
            )
    out = c.bench.output_path(args, c.RESULTS)
    c.write(out, "width_ink.md", "\n".join(lines) + "\n")
    notes = [f"IoU {r.metrics['ink_iou']:.2f}, width error {r.metrics['width']['mean_abs_error_mm']:.2f} mm" for r in results]
    fig = ink_panel_figure([r.ink for r in results], [r.grid for r in results], names, notes)
    (out / "width_ink.png").write_bytes(figure_png(fig, dpi=80))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
