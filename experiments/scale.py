"""Scale: a line of characters written as one trajectory; time(4N) / time(N).

    python experiments/scale.py [--text 永和九年在癸丑暮春之初会于会稽山] [--quick] [--out DIR]

Joins the characters side by side on one board as one character (jaxcalli.join_on_board, as
``jaxcalli write TEXT --shared-board`` does) and plans it as one trajectory (re-segmentation with
fixed total time, then the final solve), warm, best of the repeats, for the first 1, 4 and all
(16) characters. Writes experiments/results/scale.md.
"""

from __future__ import annotations

import argparse

import _common as c
import jax

import jaxcalli as jc
from jaxcalli import timing
from jaxcalli.status import Status

TEXT = "永和九年在癸丑暮春之初会于会稽山"


def line_problem(text: str):
    """The problem of ``jaxcalli write TEXT --shared-board``: the waypoints of the joined board, ``w_g``, spans."""
    opts = c.OPTIONS
    line = jc.join_on_board([jc.builtin_character(ch, box=opts.layout.box) for ch in text], opts.layout, name=text)
    wp = c.waypoints(line, opts.replace(layout=None))
    return jc.make_problem(wp.points, wp.times, wp.weights, w_g=opts.w_g)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--text", default=TEXT)
    ap.add_argument("--repeats", type=int, default=3)
    c.bench.add_output_args(ap, c.RESULTS, f"--text {c.QUICK_CHARACTER} --repeats 1")
    args = ap.parse_args()
    if args.quick:
        args.text, args.repeats = c.QUICK_CHARACTER, 1
    opts = jc.TimingOptions()
    rows, times = [], {}
    for k in sorted({1, max(1, len(args.text) // 4), len(args.text)}):
        problem, spans = line_problem(args.text[:k])

        def complete(problem=problem, spans=spans):
            r = timing.resegment(problem, spans, opts)
            return r, c.final_solve(timing.with_durations(problem, r.durations), spans)

        first = c.bench.first_call(complete)
        warm = c.bench.measure(complete, repeats=args.repeats)
        r, _ = complete()
        f_cost = c.bench.measure(
            jax.jit(lambda T, p=problem, m=spans: timing.segment_cost(p, T, m)), timing.durations(problem)
        ).best
        times[k] = warm.best
        rows.append(
            [
                k,
                problem.times.shape[0],
                spans,
                f"{warm.best:.3f} (median {warm.median:.3f})",
                f"{first:.1f}",
                int(r.iterations),
                Status.describe(r.status),
                f"{f_cost * 1e3:.3f}",
                f"{float(r.initial_value):.3g} -> {float(r.value):.3g}",
            ]
        )
        print(rows[-1], flush=True)
    ks = sorted(times)
    if len(ks) > 1:
        ratio = (
            f"time({ks[-1]} characters) / time({ks[-2]} characters) = **{times[ks[-1]] / times[ks[-2]]:.2f}** "
            f"(waypoints x{rows[-1][1] / rows[-2][1]:.1f})."
        )
    else:
        ratio = "One size only: no ratio."
    text = f"""# Scale: one trajectory for a line of characters (issue 5)

`python experiments/scale.py --text {args.text}`; complete warm plan (re-segmentation with fixed total
time to its default convergence test, then the final solve), banded KKT backend for both. Targets: 16
characters (over 1000 waypoints) under 2 s warm; time(4N) / time(N) at most 6.

{c.bench.table(["characters", "waypoints", "spans", "warm plan (s)", "cold (s)", "iterations", "stop", "one f(T) (ms)", "f before -> after"], rows)}

{ratio}

Machine: {c.MACHINE}.
"""
    c.write(c.bench.output_path(args, c.RESULTS), "scale.md", text)
    print(text)


if __name__ == "__main__":
    main()
