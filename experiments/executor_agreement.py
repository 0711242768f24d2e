"""Do the executors give the same plan? 山川口人 planned one by one and by each executor, per re-timing method.

    python experiments/executor_agreement.py [--text 山川口人] [--quick] [--out DIR]

Issue 21: stopping the re-timing at KKT 1e-3 leaves plans that depend on how they were computed
(a padded ``vmap`` batch runs other arithmetic than a single plan, and an optimiser stopped early
amplifies rounding into millimetres). For each method (the default, Newton to 1e-6, and L-BFGS at
its tolerance 1e-3) every character is planned alone (``plan_character``) and all together with
``executor`` ``loop``, ``threads`` and ``vmap`` (``plan_characters``); each plan is compared with
the single plan of its character: the largest waypoint-time difference and the largest distance
between the two trajectories sampled at the same times (every 10 ms over the shorter duration),
the worst of the characters. Writes experiments/results/executor_agreement.md.
"""

from __future__ import annotations

import argparse
import time

import _common as c
import numpy as np

import jaxcalli as jc

EXECUTORS = ("loop", "threads", "vmap")
METHODS = {"Newton, tol 1e-6 (default)": jc.TimingOptions(), "L-BFGS, tol 1e-3": jc.TimingOptions(method="lbfgs")}


def difference(a: jc.Plan, b: jc.Plan, step: float = 0.01) -> tuple[float, float]:
    """``(largest waypoint-time difference s, largest distance m)`` between plans ``a`` and ``b``."""
    ta, tb = np.asarray(a.trajectory.problem["waypoints"]["t"]), np.asarray(b.trajectory.problem["waypoints"]["t"])
    dt = float(np.max(np.abs(ta - tb))) if ta.shape == tb.shape else float("inf")
    t = np.arange(0.0, min(a.trajectory.duration, b.trajectory.duration), step)
    dx = float(np.max(np.linalg.norm(a.trajectory.evaluate(t) - b.trajectory.evaluate(t), axis=1)))
    return dt, dx


def kkt(plan: jc.Plan) -> float:
    return float(plan.trajectory.stats["resegment"]["kkt_residual"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--text", default="山川口人")
    c.bench.add_output_args(ap, c.RESULTS, "--text 一十 (two characters)")
    args = ap.parse_args()
    text = "一十" if args.quick else args.text
    rows = []
    for label, timing in METHODS.items():
        options = jc.PlanOptions(timing=timing)
        t0 = time.perf_counter()
        single = [jc.plan_character(ch, options) for ch in text]
        print(f"{label}: single plans in {time.perf_counter() - t0:.1f} s, KKT {max(kkt(p) for p in single):.1e}")
        for executor in EXECUTORS:
            t0 = time.perf_counter()
            plans = jc.plan_characters(list(text), options.replace(executor=executor))
            seconds = time.perf_counter() - t0
            diffs = [difference(p, s) for p, s in zip(plans, single, strict=True)]
            worst_t, worst_x = max(d[0] for d in diffs), max(d[1] for d in diffs)
            rows.append(
                [
                    label,
                    executor,
                    f"{max(kkt(p) for p in plans):.1e}",
                    f"{max(kkt(p) for p in single):.1e}",
                    f"{worst_t * 1e3:.3g}",
                    f"{worst_x * 1e3:.3g}",
                    f"{seconds:.1f}",
                ]
            )
            print(" | ".join(rows[-1]))
    header = ["re-timing", "executor", "KKT (worst)", "single plans' KKT", "waypoint times, ms", "distance, mm", "s (first call)"]
    text_md = (
        f"# Executor agreement (issue 21)\n\n`python experiments/executor_agreement.py --text {text}` on {c.MACHINE}. "
        f"Each plan of the {len(text)} characters {text} by an executor against the single plan of the same character "
        "(`plan_character`), the worst character: the largest waypoint-time difference and the largest distance between "
        "the two trajectories at the same times (every 10 ms). The seconds include compilation.\n\n"
        + c.bench.table(header, rows)
        + "\n"
    )
    c.bench.write_text(c.bench.output_path(args, c.RESULTS) / "executor_agreement.md", text_md)


if __name__ == "__main__":
    main()
