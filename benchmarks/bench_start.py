"""Benchmark: where the re-timing starts (``TimingOptions.start``, issue 21).

For each source, fixed and free total time, the default re-timing (Newton to KKT 1e-6, with the
tracking term, as ``jaxcalli write`` re-times: :func:`jaxcalli.timing.resegment` on the problem of
the path's own times and pen-down flags, ``max_iter = 1000``) from the given durations
(``start="given"``) and with the holds at the floor (``start="holds_at_floor"``, the default:
:mod:`jaxcalli.timing.start`): iterations, evaluations (QP solves), the final KKT residual, the
objective (relative to the run from the given durations), how many holds end at the floor, and
the warm time (median of repeats, compiled once before). The summary gives the ratio of
iterations and the spread of the objectives: the problem is not convex, and two starts may end in
neighbouring local minima.

    python benchmarks/bench_start.py            # about 4 minutes on 2 cores
    python benchmarks/bench_start.py --quick    # 一, fixed time (table under results/quick/)

Wall-clock figures on a shared machine: compare rows of one run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import _bench  # noqa: E402
import numpy as np  # noqa: E402
from bench_newton import LINE, LINE16, TABLET, _label, _problem  # noqa: E402

import jaxcalli as jc  # noqa: E402
from jaxcalli import timing  # noqa: E402
from jaxcalli.timing.start import holds  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "start.md"
SOURCES = ["光", "成", "永", "一", "马", "当", "先", "山", "川", "口", "人", str(TABLET), LINE]
HEADER = [
    "source",
    "mode",
    "durations",
    "holds",
    "start",
    "iterations",
    "evaluations",
    "KKT",
    "objective (vs given)",
    "holds at the floor",
    "ms warm",
]
SUMMARY = [
    "mode",
    "runs",
    "iterations, holds / given: median (range)",
    "ms, holds / given: median",
    "objective vs given: min, median, max",
    "runs in the same minimum (1e-9)",
]


def rows_for(source, mode: str, repeats: int) -> list:
    problem, spans, pen_down = _problem(source)
    hold = np.asarray(holds(problem.waypoints, np.ones(problem.times.shape[0] - 1, bool)))
    t_min = jc.TimingOptions().min_segment_time
    out, base = [], None
    for start in ("given", "holds_at_floor"):
        options = jc.TimingOptions(mode=mode, start=start, max_iter=1000)
        run = lambda o=options: timing.resegment(problem, spans, o, pen_down=pen_down)
        r = run()
        seconds = _bench.measure(run, repeats=repeats, warmup=0).median
        it = int(r.iterations)
        objective = float(r.objective)
        base = objective if base is None else base
        at_floor = int(np.sum(np.asarray(r.durations)[hold] <= t_min * (1 + 1e-9)))
        out.append(
            [
                _label(source),
                mode,
                hold.size,
                int(hold.sum()),
                start,
                it,
                int(r.evaluations),
                f"{float(np.asarray(r.history_grad_norm)[it]):.1e}",
                f"{objective:.9e} ({objective / base - 1:+.1e})",
                at_floor,
                f"{1e3 * seconds:.0f}",
            ]
        )
    return out


def summary(rows: list) -> list:
    out = []
    for mode in ("fixed", "free"):
        pairs = [(a, b) for a, b in zip(rows[::2], rows[1::2]) if a[1] == mode]
        if not pairs:
            continue
        its = np.array([b[5] / a[5] for a, b in pairs])
        ms = np.array([float(b[10]) / max(float(a[10]), 1e-9) for a, b in pairs])
        rel = np.array([float(b[8].split("(")[1].rstrip(")")) for a, b in pairs])
        out.append(
            [
                mode,
                len(pairs),
                f"{np.median(its):.2f} ({its.min():.2f}-{its.max():.2f})",
                f"{np.median(ms):.2f}",
                f"{rel.min():+.1e}, {np.median(rel):+.1e}, {rel.max():+.1e}",
                int(np.sum(np.abs(rel) <= 1e-9)),
            ]
        )
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    _bench.add_output_args(parser, RESULTS, "一, fixed time")
    args = parser.parse_args(argv)
    sources = ["一"] if args.quick else SOURCES
    modes = ["fixed"] if args.quick else ["fixed", "free"]
    rows = []
    for source in sources:
        for mode in modes:
            rows += rows_for(source, mode, 2 if args.quick else 3)
            print(_bench.table(HEADER, rows[-2:]), flush=True)
        # each source compiles programs of its own size: without this, XLA's code mappings passed
        # Linux's vm.max_map_count after about 40 of them ("LLVM compilation error: Cannot allocate memory")
        jax.clear_caches()
    if not args.quick:  # the 16-character line, fixed time
        rows += rows_for(LINE16, "fixed", 2)
        print(_bench.table(HEADER, rows[-2:]), flush=True)
    text = (
        f"# Where the re-timing starts (issue 21)\n\n`python benchmarks/bench_start.py{' --quick' if args.quick else ''}` "
        f"on {_bench.machine()}. The default re-timing (Newton to KKT 1e-6, tracking term on), warm, from the given "
        "durations and with the holds (segments between two equal waypoints) at the floor. Wall-clock figures on a "
        "shared machine: compare rows of one run.\n\n"
        + _bench.table(SUMMARY, summary(rows))
        + "\n\n"
        + _bench.table(HEADER, rows)
        + "\n"
    )
    _bench.write_text(_bench.output_path(args, RESULTS), text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
