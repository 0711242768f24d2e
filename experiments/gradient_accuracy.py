"""Gradient accuracy: AD vs central and forward differences over h (the V curve), AD vs envelope.

    python experiments/gradient_accuracy.py [--n 60] [--quick] [--out DIR]

Writes experiments/results/gradient_accuracy.md and gradient_accuracy.png. Problem: the vortex
subsampled to N waypoints (experiments/_common.py). Errors are max-norm, relative to the AD
gradient's max-norm; "fixed" uses the paper's zero-sum directions, rescaled (jaxcalli.timing).
"""

from __future__ import annotations

import argparse

import _common as c
import numpy as np

from jaxcalli import timing


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=60)
    c.bench.add_output_args(ap, c.RESULTS, "--n 15, fixed time only, one step h = 1e-6")
    args = ap.parse_args()
    out = c.bench.output_path(args, c.RESULTS)
    if args.quick:
        args.n = 15
    problem, spans = c.spiral_problem(args.n)
    durations = timing.durations(problem)
    hs = 10.0 ** -np.arange(2, 10.5, 0.5)
    modes = timing.MODES
    if args.quick:  # a compilation per (mode, gradient, h): keep few
        hs, modes = hs[[8]], modes[:1]
    rows, curves = [], {}
    for mode in modes:
        ad = np.asarray(timing.segment_cost_grad(problem, durations, spans, mode=mode))
        scale = np.abs(ad).max()
        err = lambda g: float(np.abs(np.asarray(g) - ad).max() / scale)
        env = err(timing.segment_cost_grad(problem, durations, spans, mode=mode, gradient="envelope"))
        kkt = err(timing.segment_cost_grad(problem, durations, spans, mode=mode, solver="kkt"))
        for fd in ("forward", "central"):
            curves[(mode, fd)] = [
                err(timing.segment_cost_grad(problem, durations, spans, mode=mode, gradient=fd, h=float(h))) for h in hs
            ]
        best_c = int(np.argmin(curves[(mode, "central")]))
        best_f = int(np.argmin(curves[(mode, "forward")]))
        paper = err(timing.segment_cost_grad(problem, durations, spans, mode=mode, gradient="forward"))
        central_default = err(timing.segment_cost_grad(problem, durations, spans, mode=mode, gradient="central"))
        rows.append(
            [
                mode,
                f"{env:.1e}",
                f"{kkt:.1e}",
                f"{central_default:.1e}",
                f"{curves[(mode, 'central')][best_c]:.1e} (h={hs[best_c]:.0e})",
                f"{paper:.1e}",
                f"{curves[(mode, 'forward')][best_f]:.1e} (h={hs[best_f]:.0e})",
            ]
        )
    sweep = [[f"{h:.0e}"] + [f"{curves[(m, k)][i]:.1e}" for m in modes for k in ("forward", "central")] for i, h in enumerate(hs)]
    text = f"""# Gradient accuracy (issue 5)

`python experiments/gradient_accuracy.py --n {args.n}`; vortex with N = {args.n} waypoints, {spans} spans.
Relative error = max |g - g_AD| / max |g_AD|. AD: `jax.grad` through the banded KKT solve (default).
Targets: AD within 1e-6 of central FD, within 1e-9 of the envelope formula.

{c.bench.table(["mode", "envelope", "AD via dense KKT", "central, default h", "central, best h", "forward, h = 1e-6 (paper)", "forward, best h"], rows)}

## Error against h (the V curve)

{c.bench.table(["h (s)", *(f"{m} {k}" for m in modes for k in ("forward", "central"))], sweep)}

Machine: {c.MACHINE}.
"""
    c.write(out, "gradient_accuracy.md", text)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for (mode, fd), ys in curves.items():
        ax.loglog(hs, ys, "o-" if fd == "central" else "s--", label=f"{fd}, {mode} time")
    ax.axhline(1e-6, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("step h (s)")
    ax.set_ylabel("max error / max |AD gradient|")
    ax.set_title(f"Finite differences vs AD, vortex N = {args.n}")
    ax.legend()
    ax.invert_xaxis()
    fig.tight_layout()
    fig.savefig(out / "gradient_accuracy.png", dpi=120)
    print(text)


if __name__ == "__main__":
    main()
