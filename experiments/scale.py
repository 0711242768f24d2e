"""Scale: a line of characters written as one trajectory; time(4N) / time(N).

    python experiments/scale.py [--text 永和九年在癸丑暮春之初会于会稽山]

Lays the characters side by side on one board (jaxcalli.layout.layout_text, shared), joins their
strokes into one character and plans it as one trajectory (re-segmentation with fixed total
time, then the final solve), warm, best of the repeats, for the first 1, 4 and all (16)
characters. Writes experiments/results/scale.md.
"""

from __future__ import annotations

import argparse

import _common as c
import jax

from jaxcalli import planner, timing
from jaxcalli.layout import layout_text
from jaxcalli.path import build_waypoints
from jaxcalli.sources import builtin_character
from jaxcalli.strokes import Character, Frame

TEXT = "永和九年在癸丑暮春之初会于会稽山"


def line_problem(text: str):
    boards = layout_text([builtin_character(ch) for ch in text], shared=True)
    strokes = tuple(s for b in boards for s in b.strokes)
    width = boards[-1].frame.x0 + boards[-1].frame.width
    line = Character(text, strokes, Frame(width, boards[0].frame.height, y_down=False))
    wp = build_waypoints(line)
    return planner.make_problem(wp.points, wp.times, wp.weights, w_g=c.W_G_WRITING)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--text", default=TEXT)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    opts = timing.TimingOptions()
    rows, times = [], {}
    for k in sorted({1, max(1, len(args.text) // 4), len(args.text)}):
        problem, spans = line_problem(args.text[:k])

        def complete(problem=problem, spans=spans):
            r = timing.resegment(problem, spans, opts)
            return r, c.final_solve(timing.with_durations(problem, r.durations), spans)

        first = c.cold(complete)
        best, med = c.bench(complete, repeats=args.repeats)
        r, _ = complete()
        f_cost, _ = c.bench(jax.jit(lambda T, p=problem, m=spans: timing.segment_cost(p, T, m)), timing.durations(problem))
        times[k] = best
        rows.append([k, problem.times.shape[0], spans, f"{best:.3f} (median {med:.3f})", f"{first:.1f}",
                     int(r.iterations), timing.STATUS[int(r.status)], f"{f_cost * 1e3:.3f}",
                     f"{float(r.initial_value):.3g} -> {float(r.value):.3g}"])
        print(rows[-1], flush=True)
    ks = sorted(times)
    ratio = times[ks[-1]] / times[ks[-2]] if len(ks) > 1 else float("nan")
    text = f"""# Scale: one trajectory for a line of characters (issue 5)

`python experiments/scale.py --text {args.text}`; complete warm plan (re-segmentation with fixed total
time to its default convergence test, then the final solve), banded KKT backend for both. Targets: 16
characters (over 1000 waypoints) under 2 s warm; time(4N) / time(N) at most 6.

{c.table(["characters", "waypoints", "spans", "warm plan (s)", "cold (s)", "iterations", "stop", "one f(T) (ms)", "f before -> after"], rows)}

time({ks[-1]} characters) / time({ks[-2]} characters) = **{ratio:.2f}** (waypoints x{rows[-1][1] / rows[-2][1]:.1f}).

Machine: {c.machine()}.
"""
    c.write("scale.md", text)
    print(text)


if __name__ == "__main__":
    main()
