"""Benchmark: bounds that always plan (issue 20), every case checked independently.

For 光, 成, 永 and 一 and every ``--max-accel`` of :data:`SWEEP` (and ``--max-thrust`` down to
9.811 N with ``--mass 1``), the complete plan through :func:`jaxcalli.plan_character` with the
defaults of ``jaxcalli write``. Each row says:

- the plan's time and its scale against the unbounded plan (``k``), the LP's lower bound ``k_lo``,
  the stretch ``k_up`` that is known to work, and the bounded solves the search took;
- ``k / largest failing k``: the plan is the fastest that passed within this ratio (<= 1.02 is
  the target), or ``k = k_lo`` (nothing faster can hold the pen-down waypoints);
- the plan re-solved independently: the QP rebuilt from the trajectory file's own numbers (scipy's
  basis, a quadrature Gram matrix: ``tests/reference.py``) and solved by clarabel to 1e-12, the
  control points' largest difference (m) and the values' (relative), and the bounds checked on
  dense samples (:func:`jaxcalli.bounds.verify_bounds`: largest violation);
- seconds: the whole plan, in one process (the first case of each character includes compiling).

Then the warm plan of 光 with ``--max-accel 0.01`` (median of repeats).

    python benchmarks/bench_bounds.py            # the whole sweep (about 10 minutes on 2 cores)
    python benchmarks/bench_bounds.py --quick    # 一 at three bounds (table under results/quick/)
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import _bench  # noqa: E402
import numpy as np  # noqa: E402

import jaxcalli as jc  # noqa: E402
from jaxcalli.bounds import BoundSpec, verify_bounds  # noqa: E402
from jaxcalli.errors import JaxcalliError  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.reference import reference_qp  # noqa: E402  (the independent re-solve of the tests)

RESULTS = Path(__file__).parent / "results" / "bounds.md"
SWEEP = (1.0, 0.3, 0.1, 0.03, 0.01, 0.003, 0.001, 0.0005, 0.0002, 0.0001)
THRUST = (12.0, 10.5, 9.9, 9.811)
CHARACTERS = "光成永一"


def _resolve(traj: jc.Trajectory) -> tuple[float, float]:
    """The plan against an independent re-solve of its own file: the QP rebuilt from the file's numbers
    (``tests/reference.py``: scipy's B-spline basis, a quadrature Gram matrix) and solved per axis by
    clarabel (through qpsolvers) to 1e-12. ``(largest control-point difference m, value difference
    relative)``; the plan's value from the same matrices."""
    import qpsolvers
    import scipy.sparse as sps

    from jaxcalli.trajectory import trajectory_to_dict

    raw = trajectory_to_dict(traj)
    knots = raw["spline"]["knots"]  # the last waypoint time can be 1 ulp past the last knot (m * (T / m))
    raw["problem"]["waypoints"]["t"] = np.clip(raw["problem"]["waypoints"]["t"], knots[0], knots[-1]).tolist()
    P, q, A, b, L, _ = reference_qp(raw)
    box = raw["problem"]["bounds"]["acceleration"]
    c = np.asarray(traj.control_points)
    dc, f_plan, f_ref = 0.0, 0.0, 0.0
    for axis in range(3):
        lo, hi = box["lower"][axis], box["upper"][axis]
        G, h = [], []
        if hi is not None:
            G.append(L), h.append(np.full(len(L), hi))
        if lo is not None:
            G.append(-L), h.append(np.full(len(L), -lo))
        x = qpsolvers.solve_qp(
            sps.csc_matrix(P),
            q[:, axis],
            G=sps.csc_matrix(np.vstack(G)) if G else None,
            h=np.concatenate(h) if h else None,
            A=sps.csc_matrix(A),
            b=b[:, axis],
            solver="clarabel",
            tol_gap_abs=1e-14,
            tol_gap_rel=1e-14,
            tol_feas=1e-12,
        )
        if x is None:
            return math.nan, math.nan
        dc = max(dc, float(np.max(np.abs(x - c[:, axis]))))
        f_plan += 0.5 * c[:, axis] @ P @ c[:, axis] + q[:, axis] @ c[:, axis]
        f_ref += 0.5 * x @ P @ x + q[:, axis] @ x
    const = float(
        np.sum(np.asarray(raw["problem"]["waypoints"]["w"])[:, None] * np.asarray(raw["problem"]["waypoints"]["p"]) ** 2)
    )
    return dc, (f_plan - f_ref) / (f_ref + const)


def _row(ch: str, label: str, spec: BoundSpec) -> list:
    t0 = time.perf_counter()
    try:
        plan = jc.plan_character(ch, jc.PlanOptions(bounds=spec))
    except JaxcalliError as e:
        return [ch, label, "**fails**: " + " ".join(str(e).split())[:120]] + [""] * 10 + [f"{time.perf_counter() - t0:.1f}"]
    seconds = time.perf_counter() - t0
    traj = plan.trajectory
    search = traj.stats["bounds"]["search"]
    failing = search["largest_failing_k"]
    ratio = "k = k_lo" if failing is None else f"{search['k'] / failing:.4f}"
    check = verify_bounds(traj.spline, spec, samples_per_span=64)
    violation = max(check.get("max_violation_acceleration_m_per_s2") or 0.0, check.get("max_violation_thrust_N") or 0.0)
    return [
        ch,
        label,
        f"{traj.duration:.1f}",
        f"{search['k']:.4g}",
        f"{search['k_lo']:.4g}",
        f"{search['k_up']:.4g}",
        search["solves"],
        ratio,
        f"{plan.check.ink_error * 1e3:.1f}",
        *(f"{v:.1e}" for v in _resolve(traj)),
        f"{violation:.1e}",
        "yes" if check["bounds_met"] else "**no**",
        f"{seconds:.1f}",
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    _bench.add_output_args(parser, RESULTS, "一 at three bounds")
    args = parser.parse_args(argv)
    chars = "一" if args.quick else CHARACTERS
    sweep = (0.1, 0.01, 0.0001) if args.quick else SWEEP
    thrust = (9.811,) if args.quick else THRUST
    header = [
        "character",
        "bound",
        "plan (s)",
        "k",
        "k_lo",
        "k_up",
        "solves",
        "k / largest failing k",
        "ink error (mm)",
        "re-solve |dc| (m)",
        "re-solve value (rel)",
        "violation",
        "bounds met",
        "seconds",
    ]
    rows = []
    for ch in chars:
        for a in sweep:
            rows.append(_row(ch, f"--max-accel {a:g}", BoundSpec(max_accel=a)))
            print(" | ".join(str(c) for c in rows[-1]), flush=True)
        for f in thrust:
            rows.append(_row(ch, f"--max-thrust {f:g} --mass 1", BoundSpec(max_thrust=f, mass=1.0)))
            print(" | ".join(str(c) for c in rows[-1]), flush=True)
    warm_char = "一" if args.quick else "光"
    options = jc.PlanOptions(bounds=BoundSpec(max_accel=0.01))
    timing = _bench.measure(lambda: jc.plan_character(warm_char, options), repeats=3 if args.quick else 5)
    text = "\n".join(
        [
            "# Bounds that always plan",
            "",
            f"`python benchmarks/bench_bounds.py{' --quick' if args.quick else ''}` on {_bench.machine()}. "
            "Each plan through `jaxcalli.plan_character` with the defaults of `jaxcalli write`; scales are "
            "against the unbounded (re-segmented) plan's times. Violation: largest excess over a bound on "
            "dense samples (m/s² or N; <= 0 means met). Re-solve: clarabel on the QP rebuilt from the file (tests/reference.py); value difference: plan minus re-solve, relative (negative: the plan is lower).",
            "",
            _bench.table(header, rows),
            "",
            f"Warm complete plan of {warm_char} with `--max-accel 0.01`: median {timing.median * 1e3:.0f} ms, "
            f"best {timing.best * 1e3:.0f} ms (target <= 300 ms).",
            "",
        ]
    )
    print(text)
    _bench.write_text(_bench.output_path(args, RESULTS), text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
