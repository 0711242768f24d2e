"""Bounded QP benchmark: warm solve and gradient time vs control-point count; writes
``benchmarks/results/bounded_qp.md``.

Compared, on the same random-walk waypoint problem with acceleration bounds active:
- ``proxsuite-in-JAX``: :func:`jaxcalli.min_jerk_spline` with ``solver="proxsuite"`` and bounds
  (warm: the proxsuite object kept for the problem is updated and warm-started; the data change
  slightly between calls, as in a line search);
- ``equality-only``: :func:`jaxcalli.min_jerk_spline` with ``solver="kkt"`` (no bounds; the floor);
- ``qpax``: the pure-JAX interior-point peer (``qpax.solve_qp_primal``) on the same scaled,
  eliminated QP (one-sided rows ``[C; -C] x <= [u; -l]``), per axis under ``vmap``.
Gradient: ``jax.grad`` of the optimal value (proxsuite, equality) or of ``sum(x * P x)/2 + g.x``
(qpax) with respect to the waypoint times. Accuracy: max |x - x_proxsuite| over control points.
Also: a batch of four problems under ``vmap``, and the condition numbers of the active-set KKT
matrix before and after the time scaling, for short segments.

Usage: ``python benchmarks/bench_bounded_qp.py [--sizes 25 100 400 1000] [--repeat 5] [--quick] [--out FILE]``.
"""

from __future__ import annotations

import argparse
import platform
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import _bench  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxcalli.bounds import BoundSpec  # noqa: E402
from jaxcalli.planner import make_problem, min_jerk_spline  # noqa: E402
from jaxcalli.qp.bounded import bounded_qp_data  # noqa: E402
from jaxcalli.qp.feasibility import shortest_feasible_duration  # noqa: E402
from jaxcalli.spline import acceleration_map  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "bounded_qp.md"


def min_jerk_bounded(problem, bounds, spans):
    """The bounded minimum-jerk solve by proxsuite (acceleration rows only; a failed solve raises)."""
    return min_jerk_spline(problem, spans, "proxsuite", bounds, False, "raise")


def min_jerk_equality(problem, spans):
    """The equality-only solve by the dense KKT LU."""
    return min_jerk_spline(problem, spans, "kkt")


def problem_of(n_control: int, seed: int = 0, knot: float = 0.5):
    spans = n_control - 3
    n_wp = spans // 2 + 1
    rng = np.random.default_rng(seed)
    wp = np.cumsum(rng.normal(size=(n_wp, 3)) * 0.15, axis=0)
    t = np.linspace(0.0, spans * knot, n_wp)
    return make_problem(wp, t, spans=spans)


def timed(fn, repeat):
    """Best of ``repeat`` calls (each already compiled)."""
    return _bench.measure(fn, repeats=repeat, warmup=0).best


def bench_size(n_control: int, repeat: int, qpax_max: int):
    problem, spans = problem_of(n_control)
    free = min_jerk_equality(problem, spans)
    acc = np.asarray(acceleration_map(spans, problem.duration) @ free.spline.control_points)
    peak = np.abs(acc).max(axis=0)
    spec = BoundSpec(max_accel=0.6 * float(peak[:2].max()), max_accel_z=0.6 * float(peak[2]))
    bounds = spec.bounds()
    jitter = [problem.times * (1 + 1e-4 * k) for k in range(repeat + 1)]

    f_bounded = jax.jit(lambda t: min_jerk_bounded(problem._replace(times=t), bounds, spans).spline.control_points)
    g_bounded = jax.jit(jax.grad(lambda t: min_jerk_bounded(problem._replace(times=t), bounds, spans).value))
    f_eq = jax.jit(lambda t: min_jerk_equality(problem._replace(times=t), spans).spline.control_points)
    g_eq = jax.jit(jax.grad(lambda t: min_jerk_equality(problem._replace(times=t), spans).value))
    row = {"n": n_control}
    ref = f_bounded(problem.times)
    jax.block_until_ready(g_bounded(problem.times))
    jax.block_until_ready(f_eq(problem.times))
    jax.block_until_ready(g_eq(problem.times))
    it = iter(range(10**6))
    row["prox_solve"] = timed(lambda: f_bounded(jitter[next(it) % len(jitter)]), repeat)
    row["prox_grad"] = timed(lambda: g_bounded(jitter[next(it) % len(jitter)]), repeat)
    row["eq_solve"] = timed(lambda: f_eq(jitter[next(it) % len(jitter)]), repeat)
    row["eq_grad"] = timed(lambda: g_eq(jitter[next(it) % len(jitter)]), repeat)
    sol = min_jerk_bounded(problem, bounds, spans)
    row["active"] = int(np.count_nonzero(np.asarray(sol.active)))
    row["iters"] = int(np.asarray(sol.iterations).max())
    # batch of four under vmap vs one
    scales = jnp.asarray([1.0, 1.01, 0.99, 1.02])
    batch = jax.jit(jax.vmap(lambda c: min_jerk_bounded(problem._replace(times=problem.times * c), bounds, spans).value))
    jax.block_until_ready(batch(scales))
    row["batch4"] = timed(lambda: batch(scales * (1 + 1e-5 * next(it))), repeat)
    if n_control <= qpax_max:
        import qpax

        def qpax_x(t):
            scaled = bounded_qp_data(problem._replace(times=t), bounds, spans).qp
            C = scaled.C
            G = jnp.concatenate([C, -C])
            A0, b0 = jnp.zeros((0, C.shape[1])), jnp.zeros((0,))

            def one(g, lo, hi):
                return qpax.solve_qp_primal(scaled.P, g, A0, b0, G, jnp.concatenate([hi, -lo]), solver_tol=1e-10)

            x = jax.vmap(one, in_axes=(1, 1, 1), out_axes=1)(scaled.g, scaled.lower, scaled.upper)
            return x, scaled

        def qpax_cp(t):
            x, _ = qpax_x(t)
            return x

        def qpax_value(t):
            x, s = qpax_x(t)
            return 0.5 * jnp.sum(x * (s.P @ x)) + jnp.sum(s.g * x)

        fq, gq = jax.jit(qpax_cp), jax.jit(jax.grad(qpax_value))
        xq = fq(problem.times)
        jax.block_until_ready(gq(problem.times))
        row["qpax_solve"] = timed(lambda: fq(jitter[next(it) % len(jitter)]), repeat)
        row["qpax_grad"] = timed(lambda: gq(jitter[next(it) % len(jitter)]), repeat)
        row["qpax_err"] = float(jnp.max(jnp.abs(xq - ref[3:-3])))
    return row


def conditioning(knot: float, n_control: int = 25):
    """cond of the active-set KKT matrix [[P, C_A^T], [C_A, 0]] unscaled (SI) vs scaled, and of P."""
    problem, spans = problem_of(n_control, knot=knot)
    free = min_jerk_equality(problem, spans)
    acc = np.asarray(acceleration_map(spans, problem.duration) @ free.spline.control_points)
    peak = np.abs(acc).max(axis=0)
    for factor in (0.6, 0.7, 0.8, 0.9, 0.95):
        spec = BoundSpec(max_accel=factor * float(peak[:2].max()), max_accel_z=factor * float(peak[2]))
        if shortest_feasible_duration(problem, spec, spans) <= float(problem.duration):
            break
    bounds = spec.bounds()
    scaled = bounded_qp_data(problem, bounds, spans)
    sol = min_jerk_bounded(problem, bounds, spans)
    active = np.flatnonzero(np.asarray(sol.active)[:, 0])
    P, C = np.asarray(scaled.qp.P), np.asarray(scaled.qp.C)[active]
    sigma, alpha = float(scaled.sigma), float(scaled.alpha)
    Psi, Csi = P * sigma, C * alpha**2

    def kkt(Pm, Cm):
        k = Cm.shape[0]
        return np.linalg.cond(np.block([[Pm, Cm.T], [Cm, np.zeros((k, k))]]))

    return {
        "knot": knot,
        "alpha": alpha,
        "cond_P": np.linalg.cond(P),
        "kkt_si": kkt(Psi, Csi),
        "kkt_scaled": kkt(P, C),
        "active": active.size,
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[25, 100, 400, 1000])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--qpax-max", type=int, default=400, help="largest size run with qpax (its dense IPM is slow)")
    _bench.add_output_args(parser, RESULTS, "--sizes 25 --repeat 1 --qpax-max 0, conditioning at one knot spacing")
    args = parser.parse_args()
    knots = (0.5, 0.05, 0.01)
    if args.quick:
        args.sizes, args.repeat, args.qpax_max, knots = [25], 1, 0, knots[:1]
    rows = []
    for n in args.sizes:
        rows.append(bench_size(n, args.repeat, args.qpax_max))
        print(rows[-1], flush=True)
    conds = [conditioning(k) for k in knots]
    ms = lambda v: f"{1e3 * v:.2f}" if v is not None else "-"
    lines = [
        "# Bounded QP benchmark",
        "",
        f"`python benchmarks/bench_bounded_qp.py --sizes {' '.join(map(str, args.sizes))} --repeat {args.repeat}`"
        f" on {platform.machine()} CPU ({jax.devices()[0].device_kind}, {jax.local_device_count()} device), jax {jax.__version__}. "
        "Best of the repeats, ms, warm (compiled; each call with slightly changed times). 3 axes per solve. "
        "Acceleration bounds at 0.6 x the unbounded peak (active rows listed).",
        "",
        "| control points | active rows | proxsuite iters | proxsuite solve | proxsuite grad | equality solve | equality grad | qpax solve | qpax grad | qpax max err vs proxsuite (m) | vmap batch of 4 (proxsuite) | batch4 / one |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['n']} | {r['active']} | {r['iters']} | {ms(r['prox_solve'])} | {ms(r['prox_grad'])} | {ms(r['eq_solve'])} | {ms(r['eq_grad'])} | "
            f"{ms(r.get('qpax_solve'))} | {ms(r.get('qpax_grad'))} | {r.get('qpax_err', float('nan')):.1e} | {ms(r['batch4'])} | {r['batch4'] / r['prox_solve']:.2f} |"
        )
    lines += [
        "",
        "## Conditioning (25 control points): active-set KKT matrix before and after the time scaling",
        "",
        "| knot spacing (s) | alpha (1/s) | active rows (x) | cond KKT, SI units | cond KKT, scaled | cond P (either) |",
        "|---|---|---|---|---|---|",
    ]
    for c in conds:
        lines.append(
            f"| {c['knot']} | {c['alpha']:.0f} | {c['active']} | {c['kkt_si']:.2e} | {c['kkt_scaled']:.2e} | {c['cond_P']:.2e} |"
        )
    print("\n".join(lines))
    _bench.write_text(_bench.output_path(args, RESULTS), "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
