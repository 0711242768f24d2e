"""Does the re-timing with the tracking term in the QP converge? Iterations, KKT and planning time (issue 22, item 2).

    python experiments/retiming_tracking.py [--chars 光成] [--weights 0,3,10,30] [--repeats 3] [--quick] [--out DIR]

The term ``w P`` (:mod:`jaxcalli.qp.tip`) is part of the minimum-jerk QP, so the re-timing cost
``f_w(T)`` is the QP's optimal value and its gradient the envelope formula. For each character and
weight ``w`` this plans :func:`jaxcalli.plan_character` (default ``PlanOptions``, L-BFGS, total time
kept) with ``TimingOptions(tracking_weight=w)`` and reports the L-BFGS iterations, its stopping
status, the KKT residual reached (``stats.resegment.kkt_residual``), ``J`` and ``w P`` of the plan,
and the planning time: cold (compilation included) and warm (the minimum of ``--repeats`` plans).
Writes ``retiming_tracking.md``. ``--quick``: the quick character, ``w = 0, 10``, one repeat.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import _common as c
import jax

import jaxcalli as jc

QUICK = f"--chars {c.QUICK_CHARACTER} --weights 0,10 --repeats 1"


def measure(ch: str, w: float, repeats: int) -> dict:
    """One character at weight ``w``: the plan's re-timing figures and its planning times (s)."""
    options = c.OPTIONS.replace(timing=jc.TimingOptions(tracking_weight=w))
    t0 = time.perf_counter()
    traj = jc.plan_character(ch, options).trajectory
    cold = time.perf_counter() - t0
    warm = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jc.plan_character(ch, options)
        warm.append(time.perf_counter() - t0)
    r = traj.stats["resegment"]
    return {
        "iterations": r["iterations"],
        "status": r["status"],
        "kkt": r["kkt_residual"],
        "J": traj.stats["segment_cost"],
        "wP": r.get("tracking_term", 0.0),
        "cold": cold,
        "warm": min(warm),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chars", default="光成")
    ap.add_argument("--weights", default="0,3,10,30")
    ap.add_argument("--repeats", type=int, default=3, help="warm plans per case (the minimum is reported)")
    c.bench.add_output_args(ap, c.RESULTS, QUICK)
    args = ap.parse_args(argv)
    if args.quick:
        args.chars, args.weights, args.repeats = c.QUICK_CHARACTER, "0,10", 1
    weights = [float(w) for w in args.weights.split(",")]
    rows = []
    for ch in args.chars:
        for w in weights:
            rows.append((ch, w, measure(ch, w, args.repeats)))
            print(rows[-1], flush=True)
    end_load = os.getloadavg()[0]
    lines = [
        "# Re-timing with the tracking term in the QP: convergence and planning time (issue 22)",
        "",
        f"Produced by `nice -n 10 python experiments/retiming_tracking.py --chars {args.chars} --weights {args.weights} "
        f"--repeats {args.repeats}` ({c.MACHINE}; load average {end_load:.1f} at the end), one run. "
        "Default `PlanOptions` (L-BFGS, envelope gradient, tol 1e-3, total time kept) with "
        "`TimingOptions(tracking_weight=w)`: the QP minimises J + w P (P the predicted tip swing over the pen-down "
        "segments) and the re-timing its optimal value. KKT: `stats.resegment.kkt_residual` of the plan (relative). "
        "J: the plan's minimum-jerk objective; w P its tracking term (m^2). Planning: `jaxcalli.plan_character`, cold "
        f"(compilation included) and warm (the minimum of {args.repeats}); `warm / w = 0`: that ratio for the character.",
        "",
        "| char | w (1/s) | L-BFGS iterations | status | KKT residual | J (m^2) | w P (m^2) | planning cold (s) | "
        "planning warm (s) | warm / w = 0 |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    base = {ch: m["warm"] for ch, w, m in rows if w == 0}
    for ch, w, m in rows:
        ratio = f"{m['warm'] / base[ch]:.2f}" if ch in base else "-"
        lines.append(
            f"| {ch} | {w:g} | {m['iterations']} | {m['status']} | {m['kkt']:.1e} | {m['J']:.4g} | {m['wP']:.3g} | "
            f"{m['cold']:.1f} | {m['warm']:.2f} | {ratio} |"
        )
    c.write(c.bench.output_path(args, c.RESULTS), "retiming_tracking.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"jax {jax.__version__}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
