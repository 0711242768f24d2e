"""Benchmark: one minimum-jerk solve (three axes, equality constraints only).

Warm wall time (median of repeats) of the whole jitted solve from waypoints and times (QP data
built and solved) by the KKT system, by elimination and by the banded Cholesky, and of proxsuite's dense solver on the
same, already built QP (three solves, one per axis, sharing the Hessian: the QP build is not in
its time). Compile time of the jitted paths is reported separately. Accuracy: max |x - x_kkt|.

    python benchmarks/bench_min_jerk.py [--repeats 20] [--out benchmarks/results/min_jerk.md] [--quick]
"""

from __future__ import annotations

import argparse
import platform
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import _bench  # noqa: E402
import numpy as np  # noqa: E402
import proxsuite  # noqa: E402

import jaxcalli as jc  # noqa: E402

CONTROL_POINTS = (50, 200, 1000)
RESULTS = Path(__file__).parent / "results" / "min_jerk.md"


def make_case(n_control: int, seed: int = 0):
    """A character-like problem: waypoints about every two spans, 0.25 s knot spacing."""
    spans = n_control - 3
    n_waypoints = spans // 2 + 1
    rng = np.random.default_rng(seed)
    duration = 0.25 * spans
    times = np.linspace(0.0, duration, n_waypoints)
    times[1:-1] += rng.uniform(-0.05, 0.05, n_waypoints - 2)
    walk = np.cumsum(rng.normal(scale=0.02, size=(n_waypoints, 3)), axis=0)
    return jc.make_problem(walk, times, w_g=1e-3, spans=spans)


def proxsuite_solver(data):
    P = np.asarray(data.P)
    q = np.asarray(data.q)
    A = np.asarray(data.A)
    b = np.asarray(data.b)
    n = P.shape[0]
    solvers = []
    for axis in range(3):
        qp = proxsuite.proxqp.dense.QP(n, A.shape[0], 0)
        qp.settings.eps_abs = 1e-10
        qp.settings.eps_rel = 0.0
        qp.init(P, q[:, axis], A, b[:, axis], None, None, None)
        solvers.append(qp)

    def solve():
        out = []
        for axis, qp in enumerate(solvers):
            qp.update(g=q[:, axis], b=b[:, axis])
            qp.solve()
            if qp.results.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
                raise RuntimeError(f"proxsuite did not converge: {qp.results.info.status}")
            out.append(np.array(qp.results.x))
        return np.stack(out, axis=1)

    return solve


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    _bench.add_output_args(parser, RESULTS, f"{CONTROL_POINTS[0]} control points, 2 repeats")
    args = parser.parse_args()
    sizes = CONTROL_POINTS[:1] if args.quick else CONTROL_POINTS
    if args.quick:
        args.repeats = 2

    rows = []
    for n_control in sizes:
        problem, spans = make_case(n_control)
        result = {}
        for solver in ("kkt", "elimination", "banded"):
            fn = jax.jit(lambda p, solver=solver: jc.min_jerk_spline(p, spans, solver).spline.control_points)
            x, compile_s = _bench.once(fn, problem)
            warm = _bench.measure(fn, problem, repeats=args.repeats, warmup=0).median
            result[solver] = (np.asarray(x), warm, compile_s)
        data = jc.qp_data(problem, spans)
        solve = proxsuite_solver(data)
        x_prox = solve()
        warm_prox = _bench.measure(solve, repeats=args.repeats, warmup=0).median
        x_kkt = result["kkt"][0]
        rows.append(
            (
                n_control,
                int(problem.times.shape[0]),
                result["kkt"][1] * 1e3,
                result["elimination"][1] * 1e3,
                warm_prox * 1e3,
                result["kkt"][2],
                result["elimination"][2],
                float(np.abs(result["elimination"][0] - x_kkt).max()),
                result["banded"][1] * 1e3,
                result["banded"][2],
                float(np.abs(result["banded"][0] - x_kkt).max()),
                float(np.abs(x_prox - x_kkt).max()),
            )
        )
        print(f"n = {n_control}: done", flush=True)

    header = (
        "| control points | waypoints | KKT warm (ms) | elimination warm (ms) | proxsuite warm (ms) "
        "| KKT compile (s) | elimination compile (s) | max abs diff elim-KKT (m) | banded warm (ms) "
        "| banded compile (s) | max abs diff banded-KKT (m) | max abs diff proxsuite-KKT (m) |\n"
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    )
    body = "".join(
        f"| {r[0]} | {r[1]} | {r[2]:.3f} | {r[3]:.3f} | {r[4]:.3f} | {r[5]:.2f} | {r[6]:.2f} | {r[7]:.1e} "
        f"| {r[8]:.3f} | {r[9]:.2f} | {r[10]:.1e} | {r[11]:.1e} |\n"
        for r in rows
    )
    note = (
        f"\nMachine: {platform.machine()}, {jax.devices()[0].platform} ({jax.device_count()} device), "
        f"jax {jax.__version__}, proxsuite {proxsuite.__version__}; median of {args.repeats} warm runs. "
        "KKT, elimination and banded times include building the QP data from waypoints and times; "
        "proxsuite's time is its three dense solves (one per axis) on the already built QP, warm "
        "(update + solve).\n"
    )
    table = "# Minimum-jerk solve (equality constraints only)\n\n" + header + body + note
    print(table)
    _bench.write_text(_bench.output_path(args, RESULTS), table)


if __name__ == "__main__":
    main()
