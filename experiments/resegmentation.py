"""Reproduce the paper's re-segmentation claims (sec. 5.4, Fig. 6-9) on a hand-drawn vortex and 光.

    python experiments/resegmentation.py [--max-accel 0.2] [--quick] [--out DIR]

For each example: the plan at the path's own times, then re-segmented with fixed total time and
with free total time (time cost k_T = jaxcalli.options.DEFAULT_K_T). Writes
experiments/results/resegmentation.md (before/after table, warm and cold timings of 光) and
the figures resegmentation_<vortex|guang>_path.png (input vs spline without / with re-segmentation, the
paper's Fig. 6 and 8) and resegmentation_<vortex|guang>_accel.png (acceleration references, Fig. 7 and 9).
"""

from __future__ import annotations

import argparse
import subprocess
import sys

import _common as c
import numpy as np

import jaxcalli as jc
from jaxcalli import timing
from jaxcalli.options import DEFAULT_K_T
from jaxcalli.plots import display_name
from jaxcalli.spline import evaluate_numpy
from jaxcalli.status import Status

COLD = """
import time; t0 = time.perf_counter()
import jax; jax.config.update("jax_enable_x64", True)
import sys; sys.path.insert(0, {here!r})
import _common as c
import jaxcalli as jc
problem, spans, wp = c.example("光")
plan = jc.plan_batch([problem], [spans])[0]
print(time.perf_counter() - t0)
"""


SLUG = {"vortex": "vortex", "光": "guang"}


def figures(name, wp, plans, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, len(plans), figsize=(4.2 * len(plans), 4.2), sharex=True, sharey=True)
    for ax, (label, sol, times) in zip(axes, plans):
        t = np.linspace(0.0, float(times[-1]), 4000)
        p = _at(sol, t)
        down = p[:, 2] <= 0.0
        ax.plot(wp.points[:, 0], wp.points[:, 1], ".", ms=3, color="0.6", label="waypoints")
        ax.plot(np.where(down, p[:, 0], np.nan), np.where(down, p[:, 1], np.nan), "k-", lw=1.5, label="spline, brush down")
        ax.plot(
            np.where(~down, p[:, 0], np.nan),
            np.where(~down, p[:, 1], np.nan),
            "-",
            lw=0.6,
            color="tab:blue",
            label="spline, brush up",
        )
        ax.set_title(label, fontsize=9)
        ax.set_aspect("equal")
    axes[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"{display_name(name)}: input vs spline (paper Fig. {'6' if name == 'vortex' else '8'})")
    fig.tight_layout()
    fig.savefig(out / f"resegmentation_{SLUG.get(name, name)}_path.png", dpi=110)
    plt.close(fig)
    fig, axes = plt.subplots(3, 1, figsize=(8, 6.5), sharex=False)
    for label, sol, times in plans:
        t = np.linspace(0.0, float(times[-1]), 4000)
        a = _at(sol, t, 2)
        for k, ax in enumerate(axes):
            ax.plot(np.asarray(t), a[:, k], lw=0.8, label=label)
            ax.set_ylabel(f"a_{'xyz'[k]} (m/s²)")
    axes[-1].set_xlabel("t (s)")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{display_name(name)}: acceleration references (paper Fig. {'7' if name == 'vortex' else '9'})")
    fig.tight_layout()
    fig.savefig(out / f"resegmentation_{SLUG.get(name, name)}_accel.png", dpi=110)
    plt.close(fig)


def _at(sol, t, order=0) -> np.ndarray:
    """The solution's spline (or a derivative) at times ``t``, on the host: no eager JAX op to
    compile per array shape (:func:`jaxcalli.spline.evaluate_numpy`, the same numbers to rounding)."""
    spline = sol.spline
    return evaluate_numpy(spline.control_points, float(spline.duration), np.asarray(t), order)


def metrics(problem, spans, sol):
    t = np.linspace(0.0, float(problem.times[-1]), 32 * spans + 1)
    a = _at(sol, t, 2)
    res = np.linalg.norm(_at(sol, problem.times) - np.asarray(problem.waypoints), axis=1)
    return dict(
        T=float(problem.times[-1]),
        f=float(sol.value),
        jerk=float(sol.jerk_cost),
        rms=1e3 * float(np.sqrt(np.mean(res**2))),
        fmax=1e3 * float(res.max()),
        amax=float(np.linalg.norm(a, axis=1).max()),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-accel", type=float, default=0.2)
    c.bench.add_output_args(
        ap,
        c.RESULTS,
        f"{c.QUICK_CHARACTER} only, fixed time only, one repeat, no 1e-9 reference "
        "runs, no plan_batch row (batch_speed.py has it), no cold process",
    )
    args = ap.parse_args()
    out = c.bench.output_path(args, c.RESULTS)
    examples, timed, repeats, modes = ("vortex", "光"), "光", 10, ("fixed", "free")
    if args.quick:  # each mode and each timed call is a program to compile: keep few
        examples, timed, repeats, modes = (c.QUICK_CHARACTER,), c.QUICK_CHARACTER, 1, ("fixed",)
    rows, timings = [], []
    for name in examples:
        problem, spans, wp = c.example(name)
        plans = []
        base = jc.min_jerk_spline(problem, spans, "kkt")
        m0 = metrics(problem, spans, base)
        rows.append([name, "before (path timing)", "-", *fmt(m0)])
        plans.append(("without re-segmentation", base, problem.times))
        for mode in modes:
            opts = jc.TimingOptions(mode=mode)
            r = timing.resegment(problem, spans, opts)
            new = timing.with_durations(problem, r.durations)
            sol = jc.min_jerk_spline(new, spans, "kkt")
            m = metrics(new, spans, sol)
            iterations = f"{int(r.iterations)} ({Status.describe(r.status)})"
            if not args.quick:
                ref = timing.resegment(problem, spans, opts.replace(rtol=1e-9, max_iter=20000))
                gap = (float(r.objective) - float(ref.objective)) / abs(float(ref.objective))
                iterations += f"; {gap * 100:.2g} % above a 1e-9 run ({int(ref.iterations)} it.)"
            rows.append([name, f"re-segmented, {mode} time", iterations, *fmt(m)])
            plans.append((f"re-segmented, {mode} total time", sol, new.times))
        figures(name, wp, plans, out)
        if name == timed:
            timings += time_character(name, problem, spans, args.max_accel, repeats, batch=not args.quick)
    if not args.quick:
        cold = [
            float(
                subprocess.run(
                    [sys.executable, "-c", COLD.format(here=str(c.Path(__file__).parent))],
                    capture_output=True,
                    text=True,
                    check=True,
                )
                .stdout.strip()
                .splitlines()[-1]
            )
            for _ in range(2)
        ]
        timings.append(
            [
                "cold: fresh process, import + load 光 + plan_batch([光]) (compile included)",
                f"{min(cold):.2f} s (best of 2)",
                "< 10 s",
            ]
        )
    figure_names = ",\n".join(
        ", ".join(f"`resegmentation_{SLUG.get(n, n)}_{kind}.png`" for kind in ("path", "accel")) for n in examples
    )
    text = f"""# Re-segmentation: the paper's claims (issue 5)

`python experiments/resegmentation.py --max-accel {args.max_accel}`. Waypoints from the library's
pipeline (default layout, `jaxcalli.path` defaults), jerk weight w_g = {c.OPTIONS.w_g:g} s^5 (the
CLI's), default spans; k_T = {DEFAULT_K_T:g} m^2/s in free time. "fit" is the distance of the
spline at t_k to waypoint k; peak |a| over 32 samples per span.

{c.bench.table(["example", "plan", "iterations", "T (s)", "f (m^2)", "jerk (m^2/s^5)", "fit rms (mm)", "fit max (mm)", "peak |a| (m/s^2)"], rows)}

## Timings of {timed} (warm = best of repeats)

{c.bench.table(["what", "time", "target"], timings)}

Figures: {figure_names}.

Machine: {c.MACHINE}.
"""
    c.write(out, "resegmentation.md", text)
    print(text)


def fmt(m):
    return [f"{m['T']:.1f}", f"{m['f']:.3g}", f"{m['jerk']:.3g}", f"{m['rms']:.2f}", f"{m['fmax']:.2f}", f"{m['amax']:.3f}"]


def time_character(name, problem, spans, max_accel, repeats, batch=True):
    """The timing rows of one character (光 in the committed table); the plan_batch row if ``batch``."""
    out = []
    opts = jc.TimingOptions()
    measure = c.bench.measure

    def complete():
        r = timing.resegment(problem, spans, opts)
        return c.final_solve(timing.with_durations(problem, r.durations), spans)

    t = measure(complete, repeats=repeats)
    out.append(
        [
            "warm complete plan (resegment + banded final solve), no bound",
            f"{t.best * 1e3:.1f} ms (median {t.median * 1e3:.1f})",
            "< 100 ms",
        ]
    )
    r = timing.resegment(problem, spans, opts)
    t = measure(lambda: timing.resegment(problem, spans, opts), repeats=repeats)
    out.append(
        [
            f"... of which the re-segmentation ({int(r.iterations)} iterations, {int(r.evaluations)} QP solves)",
            f"{t.best * 1e3:.1f} ms",
            "",
        ]
    )
    new = timing.with_durations(problem, r.durations)
    t = measure(lambda: jc.min_jerk_spline(new, spans, "kkt"), repeats=repeats)
    out.append(["planner.min_jerk_spline (dense KKT LU) at the final times, for comparison", f"{t.best * 1e3:.1f} ms", ""])
    if batch:
        t = measure(lambda: jc.plan_batch([problem], [spans]), repeats=repeats)
        out.append(
            [
                f"warm plan_batch([{name}]) (the same, padded to its bucket)",
                f"{t.best * 1e3:.1f} ms (median {t.median * 1e3:.1f})",
                "< 100 ms",
            ]
        )
    spec = jc.BoundSpec(max_accel=max_accel)
    active0 = int(
        np.abs(
            np.asarray(
                jc.solve_min_jerk(
                    problem.waypoints, problem.times, problem.weights, w_g=float(problem.w_g), spans=spans, bounds=spec
                ).active
            )
        ).sum()
    )

    def bounded():
        r = timing.resegment(problem, spans, opts, bounds=spec)
        return jc.solve_min_jerk(
            problem.waypoints,
            timing.with_durations(problem, r.durations).times,
            problem.weights,
            w_g=float(problem.w_g),
            spans=spans,
            bounds=spec,
        )

    sol = bounded()
    t = measure(bounded, repeats=max(1, repeats // 2))
    out.append(
        [
            f"warm complete plan with --max-accel {max_accel} ({active0} bound rows active before, "
            f"{int(np.abs(np.asarray(sol.active)).sum())} after)",
            f"{t.best * 1e3:.0f} ms (median {t.median * 1e3:.0f})",
            "< 300 ms",
        ]
    )
    return out


if __name__ == "__main__":
    main()
