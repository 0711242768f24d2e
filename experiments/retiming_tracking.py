"""Re-timing with a predicted-tracking-error term (issue 22, item 2): f(T) + w P(T), flown.

    python experiments/retiming_tracking.py [--chars 光] [--weights 0,1,10] [--max-iter 200] [--quick] [--out DIR]

For each character: the path's times (``--no-resegment``), the default re-segmentation, and the
re-segmentation of ``f(T) + w P(T)`` (:mod:`jaxcalli.timing.tracking`: ``P`` is the predicted tip
offset of the tilt, squared and integrated over the pen-down segments) for each weight ``w``,
total time kept, minimised here by SciPy's SLSQP (``sum T = total``, ``T >= 0.05 s``) with the JAX
gradient; each plan is then solved with :func:`jaxcalli.plan_waypoints` at its times and all are
flown in one batched simulation. ``w = 0`` is this optimiser on the default cost (a check against
the library's own re-segmentation). Writes ``retiming_tracking.md``. ``--quick``: the quick
character, ``w = 10``, 20 SLSQP iterations.
"""

from __future__ import annotations

import argparse
import sys
import time

import _common as c
import jax
import jax.numpy as jnp
import numpy as np
from scipy.optimize import minimize

import jaxcalli as jc
from jaxcalli.objective import MinJerkProblem
from jaxcalli.options import DEFAULT_MIN_SEGMENT_TIME
from jaxcalli.sim import FlightOptions, fly_trajectories_full
from jaxcalli.timing.cost import segment_cost_for
from jaxcalli.timing.tracking import pen_down_segments, predicted_tip_error, tracking_cost

QUICK = f"--chars {c.QUICK_CHARACTER} --weights 10 --max-iter 20"


def retime(plan, weight: float, max_iter: int = 200):
    """Durations minimising f + weight P from the path's times (total kept), and the seconds it took."""
    wp, spans = plan.waypoints, plan.trajectory.spans
    problem = MinJerkProblem(
        jnp.asarray(wp.points), jnp.asarray(wp.times), jnp.asarray(wp.weights), jnp.asarray(c.OPTIONS.w_g, dtype=float)
    )
    be = segment_cost_for(problem, spans)
    seg = pen_down_segments(wp.pen_down)
    T0 = np.diff(wp.times)
    scale = float(tracking_cost(be, jnp.asarray(T0), seg, weight, spans))
    fg = jax.jit(jax.value_and_grad(lambda T: tracking_cost(be, T, seg, weight, spans) / scale))

    def fun(T):
        v, g = fg(jnp.asarray(T))
        return float(v), np.asarray(g, dtype=float)

    t0 = time.perf_counter()
    res = minimize(
        fun,
        T0,
        jac=True,
        method="SLSQP",
        bounds=[(DEFAULT_MIN_SEGMENT_TIME, None)] * T0.size,
        constraints=[{"type": "eq", "fun": lambda T: T.sum() - T0.sum(), "jac": lambda T: np.ones_like(T)}],
        options={"maxiter": max_iter, "ftol": 1e-10},
    )
    T = np.maximum(res.x, DEFAULT_MIN_SEGMENT_TIME)
    T *= T0.sum() / T.sum()
    sol = be.solve(jnp.asarray(T))
    p = float(predicted_tip_error(sol.x, jnp.concatenate([jnp.zeros(1), jnp.cumsum(jnp.asarray(T))]), spans, seg))
    return np.concatenate([[0.0], np.cumsum(T)]), time.perf_counter() - t0, p, int(res.nit)


def solve_at(plan, times, name):
    wp = plan.waypoints
    return jc.plan_waypoints(
        wp.points,
        times,
        wp.weights,
        wp.pen_down,
        w_g=c.OPTIONS.w_g,
        spans=plan.trajectory.spans,
        name=name,
        strokes=[s.points for s in plan.board.strokes],
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chars", default="光")
    ap.add_argument("--weights", default="0,1,10")
    ap.add_argument("--max-iter", type=int, default=200, help="SLSQP iterations at most")
    c.bench.add_output_args(ap, c.RESULTS, QUICK)
    args = ap.parse_args(argv)
    if args.quick:
        args.chars, args.weights, args.max_iter = c.QUICK_CHARACTER, "10", 20
    weights = [float(w) for w in args.weights.split(",")]
    trajs, rows = [], []
    for ch in args.chars:
        base = jc.plan_character(ch, c.OPTIONS.replace(timing=None))
        trajs.append(base.trajectory)
        rows.append((ch, "path's own times (--no-resegment)", float("nan"), "-"))
        t0 = time.perf_counter()
        trajs.append(jc.plan_character(ch, c.OPTIONS).trajectory)
        rows.append((ch, "library re-segmentation (default)", time.perf_counter() - t0, "-"))
        for w in weights:
            times, secs, p, nit = retime(base, w, args.max_iter)
            trajs.append(solve_at(base, times, f"{ch}-w{w:g}"))
            rows.append((ch, f"f + {w:g} P (SLSQP, {nit} it.)", secs, f"{1e6 * p:.1f}"))
            print(rows[-1], flush=True)
    results = fly_trajectories_full(trajs, None, FlightOptions(figures=False), names=[f"p{i}" for i in range(len(trajs))])
    lines = [
        "# Re-timing with a predicted-tracking-error term (issue 22)",
        "",
        f"Produced by `python experiments/retiming_tracking.py --chars {args.chars} --weights {args.weights} --max-iter {args.max_iter}` "
        f"({jax.devices()[0].platform}, jax {jax.__version__}); default `PlanOptions` (width profile on), total "
        "time kept, default `FlightOptions`, seed 0. P: the predicted tip swing (L/g)^2 * integral of |a_xy|^2 over "
        "the pen-down segments (mm^2 s). Planning time: the optimiser alone (SLSQP), or the library's whole plan.",
        "",
        "| char | plan | duration (s) | P (mm^2 s) | IoU | RMS pos contact (mm) | RMS tip xy contact (mm) | planning (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (ch, label, secs, p), tr, r in zip(rows, trajs, results):
        m = r.metrics
        lines.append(
            f"| {ch} | {label} | {tr.duration:.1f} | {p} | {m['ink_iou']:.3f} | {m['rms_position_error_contact_mm']:.2f} | "
            f"{m['rms_tip_error_contact_mm']:.2f} | {secs:.0f} |"
        )
    c.write(c.bench.output_path(args, c.RESULTS), "retiming_tracking.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
