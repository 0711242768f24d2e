"""Benchmark: Newton re-timing (``method="newton"``) against projected L-BFGS (issue 21).

For 光, 成, 永, ``tests/data/tablet.json`` and a line of four characters (永和九年 on one board),
fixed and free total time, the re-timing alone
(:func:`jaxcalli.timing.resegment` on the problem of the path's own times with its pen-down flags,
so with the default tracking term, as ``jaxcalli write`` re-times; default options but ``method``,
``tol``, ``newton_start`` and ``max_iter = 1000``): iterations, evaluations (QP solves of the line
searches; a Newton run adds one per Hessian), the final KKT residual, the objective and the warm
time (median of repeats, compiled once before).

Rows: L-BFGS to its default ``tol = 1e-3``; L-BFGS to ``1e-6`` (its best: the lowest cost it
reaches in 1000 iterations); Newton (the default method) to ``1e-6`` starting its end game at KKT
``5e-2`` (the default ``newton_start``), ``1e-1`` and ``1e-2``.

    python benchmarks/bench_newton.py            # about 10 minutes on 2 cores
    python benchmarks/bench_newton.py --quick    # 一 fixed only (table under results/quick/)

The 16-character line (6,180 durations, fixed time) gets the default Newton and L-BFGS to 1e-3.

A second table times a Newton step on each source's start (warm, jitted): the banded step that
the default uses (:func:`jaxcalli.timing.newton_band.band_direction`), and the dense route's two
pieces, the structured Hessian (:func:`jaxcalli.timing.structured_hessian`, with the tracking
term) and the dense Cholesky solve of the Newton direction. The dense solve goes through jaxlib's LAPACK (scipy's OpenBLAS): with OpenBLAS's
own threads on a loaded 2-core machine it is up to 40 times slower than with
``OPENBLAS_NUM_THREADS=1`` (issue 21), so the header records that variable.

Wall-clock figures on a shared machine: compare rows of one run, not runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import _bench  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxcalli as jc  # noqa: E402
from jaxcalli import planner, timing  # noqa: E402
from jaxcalli.options import DEFAULT_TRACKING_WEIGHT, NEWTON_MAX_SEGMENTS  # noqa: E402
from jaxcalli.pipeline import prepare  # noqa: E402
from jaxcalli.timing.cost import segment_cost_for  # noqa: E402
from jaxcalli.timing.hessian import objective_of  # noqa: E402
from jaxcalli.timing.newton import newton_direction  # noqa: E402
from jaxcalli.timing.newton_band import band_direction  # noqa: E402
from jaxcalli.timing.tracking import pen_down_segments  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).parent / "results" / "newton.md"
TABLET = ROOT / "tests" / "data" / "tablet.json"
LINE = "line:永和九年"  # 1,239 durations: where a structured Hessian costs about 150 ms
LINE16 = "line:永和九年在癸丑暮春之初会于会稽山"  # 6,180 durations: above the dense Hessian's size limit
RUNS = (
    ("L-BFGS, tol 1e-3", dict(method="lbfgs", tol=1e-3)),
    ("L-BFGS, tol 1e-6", dict(method="lbfgs", tol=1e-6)),
    ("Newton (default), from KKT 5e-2, tol 1e-6", dict(method="newton", tol=1e-6)),
    ("Newton from KKT 1e-1, tol 1e-6", dict(method="newton", tol=1e-6, newton_start=1e-1)),
    ("Newton from KKT 1e-2, tol 1e-6", dict(method="newton", tol=1e-6, newton_start=1e-2)),
)


def _problem(source):
    """``(problem, spans, pen_down)`` of ``source``'s path at its own times (``"line:TEXT"``: the
    characters of TEXT side by side on one board, as ``--shared-board`` plans them)."""
    options = jc.PlanOptions()
    if str(source).startswith("line:"):
        options = jc.PlanOptions(layout=None)
        source = jc.join_on_board([jc.builtin_character(c) for c in source[5:]], jc.LayoutOptions(), name="line")
    prep = prepare(source, options)
    wp = prep.waypoints
    problem = planner.make_problem(wp.points, wp.times, wp.weights, w_g=options.w_g, spans=prep.spans)[0]
    return problem, prep.spans, np.asarray(wp.pen_down)


def _label(source) -> str:
    if str(source).startswith("line:"):
        return f"line {source[5:]}"
    return Path(source).name if "/" in str(source) else source


def rows_for(source, mode, repeats, runs=RUNS) -> list:
    problem, spans, pen_down = _problem(source)
    label = _label(source)
    rows, best = [], np.inf
    for name, settings in runs:
        options = jc.TimingOptions(mode=mode, max_iter=1000, **settings)
        run = lambda o=options: timing.resegment(problem, spans, o, pen_down=pen_down)
        r = run()
        seconds = _bench.measure(run, repeats=repeats, warmup=0).median
        it = int(r.iterations)
        kkt = float(np.asarray(r.history_grad_norm)[it])
        objective = float(r.objective)
        best = min(best, objective) if name.startswith("L-BFGS") else best
        rows.append(
            [label, mode, len(r.durations), name, it, int(r.evaluations), f"{kkt:.2e}", objective, f"{1e3 * seconds:.0f}"]
        )
    for row in rows:
        row[7] = f"{row[7]:.9e} ({row[7] / best - 1:+.1e})"
    return rows


def step_row(source, repeats) -> list:
    """``[source, durations, ms per structured Hessian, ms per dense Newton direction, ms per banded
    Newton step]`` at the start (the dense pieces only up to ``NEWTON_MAX_SEGMENTS``)."""
    problem, spans, pen_down = _problem(source)
    T = timing.durations(problem)
    mask = jnp.ones_like(T)
    segments = pen_down_segments(pen_down)
    cost = dataclasses.replace(segment_cost_for(problem, spans), segments=segments, tracking_weight=DEFAULT_TRACKING_WEIGHT)
    g = jax.jit(jax.grad(objective_of(cost)))(T)
    band = jax.jit(lambda T_: band_direction(cost, T_, g, mask > 0, "fixed", objective_of(cost)))
    b = _bench.measure(band, T, repeats=repeats).median
    label = _label(source)
    if T.shape[0] > NEWTON_MAX_SEGMENTS:
        return [label, int(T.shape[0]), "—", "—", f"{1e3 * b:.1f}"]
    hess = jax.jit(lambda T_: timing.structured_hessian(cost, T_, mask))
    H = hess(T)
    H = H + (1e-9 - float(jnp.min(jnp.linalg.eigvalsh(H)))) * jnp.eye(T.shape[0])  # positive definite
    direction = jax.jit(lambda H_: newton_direction(H_, T, mask > 0, T, "fixed"))
    h = _bench.measure(hess, T, repeats=repeats).median
    d = _bench.measure(direction, H, repeats=repeats).median
    return [label, int(T.shape[0]), f"{1e3 * h:.1f}", f"{1e3 * d:.1f}", f"{1e3 * b:.1f}"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    _bench.add_output_args(parser, RESULTS, "一 fixed only")
    args = parser.parse_args(argv)
    sources = ["一"] if args.quick else ["光", "成", "永", str(TABLET), LINE]
    modes = ["fixed"] if args.quick else ["fixed", "free"]
    steps = [step_row(source, 5 if args.quick else 10) for source in sources]
    print(_bench.table(STEP_HEADER, steps), flush=True)
    rows = []
    for source in sources:
        for mode in modes:
            rows += rows_for(source, mode, 2 if args.quick else 3)
            print(_bench.table(HEADER, rows[-len(RUNS) :]), flush=True)
    if not args.quick:  # the 16-character line: L-BFGS to its default tol and the default Newton, fixed time
        steps.append(step_row(LINE16, 3))
        rows += rows_for(LINE16, "fixed", 2, (RUNS[0], RUNS[2]))
        print(_bench.table(HEADER, rows[-2:]), flush=True)
    text = (
        f"# Newton re-timing (issue 21)\n\n`python benchmarks/bench_newton.py{' --quick' if args.quick else ''}` on "
        f"{_bench.machine()}, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}. Re-timing alone, "
        "warm; cost relative to the lowest L-BFGS cost of the source and mode. Wall-clock figures on a shared machine: "
        "compare rows of one run.\n\n" + _bench.table(HEADER, rows) + "\n\nOne Newton step's pieces at the start "
        "(warm, median):\n\n" + _bench.table(STEP_HEADER, steps) + "\n"
    )
    _bench.write_text(_bench.output_path(args, RESULTS), text)
    return 0


STEP_HEADER = [
    "source",
    "durations",
    "ms per structured Hessian",
    "ms per dense Newton direction",
    "ms per banded Newton step (the default)",
]
HEADER = ["source", "mode", "durations", "method", "iterations", "evaluations", "KKT", "objective (vs L-BFGS best)", "ms warm"]

if __name__ == "__main__":
    sys.exit(main())
