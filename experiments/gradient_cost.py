"""Cost of one gradient of f(T): AD vs the paper's forward-difference loop vs vmapped FD.

    python experiments/gradient_cost.py [--sizes 15 30 60 120 240 480] [--repeats 10] [--quick] [--out DIR]

Writes experiments/results/gradient_cost.md and gradient_cost.png. Warm times are the best of
the repeats (the median is in parentheses); compile time (first call minus a warm call) is
reported separately. "paper loop" is eq. 56 as written: a Python loop of N - 1 jitted f
evaluations plus the base point; "lax.map" is the same loop compiled into one call; "vmap" solves
the N - 1 perturbed QPs as one batch. Backend: banded KKT (default) and, for comparison, the
dense KKT LU (``solver="kkt"``).
"""

from __future__ import annotations

import argparse

import _common as c
import jax
import jax.numpy as jnp
import numpy as np

from jaxcalli import timing


def measure(n: int, repeats: int, dense: bool, min_time: float = 0.2):
    problem, spans = c.spiral_problem(n)
    durations = timing.durations(problem)
    solver = "kkt" if dense else "banded"
    f = jax.jit(lambda T: timing.segment_cost(problem, T, spans, solver=solver))
    ad = jax.jit(jax.grad(lambda T: timing.segment_cost(problem, T, spans, solver=solver)))
    env = jax.jit(lambda T: timing.segment_cost_grad(problem, T, spans, gradient="envelope", solver=solver))
    fd_map = jax.jit(lambda T: timing.segment_cost_grad(problem, T, spans, gradient="forward", batched=False, solver=solver))
    fd_vmap = jax.jit(lambda T: timing.segment_cost_grad(problem, T, spans, gradient="forward", solver=solver))
    h = 1e-6
    E = [jnp.zeros_like(durations).at[i].set(h) for i in range(durations.shape[0])]

    def paper_loop(T):
        base = f(T)
        return jnp.stack([(f(T + e) - base) / h for e in E])

    out = {"n": n, "spans": spans}
    for name, fn in (("f", f), ("ad", ad), ("envelope", env), ("lax.map", fd_map), ("vmap", fd_vmap)):
        first = c.bench.first_call(fn, durations)
        t = c.bench.measure(fn, durations, repeats=repeats, min_time=min_time)
        out[name] = (t.best, t.median, max(first - t.best, 0.0))
    t = c.bench.measure(paper_loop, durations, repeats=max(3, repeats // 3))
    out["paper loop"] = (t.best, t.median, 0.0)
    g_ad, g_loop = np.asarray(ad(durations)), np.asarray(paper_loop(durations))
    out["loop_err"] = float(np.abs(g_loop - g_ad).max() / np.abs(g_ad).max())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[15, 30, 60, 120, 240, 480])
    ap.add_argument("--dense-up-to", type=int, default=240)
    ap.add_argument("--repeats", type=int, default=10)
    c.bench.add_output_args(ap, c.RESULTS, "--sizes 15 --dense-up-to 0 --repeats 3")
    args = ap.parse_args()
    if args.quick:
        args.sizes, args.dense_up_to, args.repeats = [15], 0, 3
    results = {}
    for dense in (False, True):
        for n in args.sizes:
            if dense and n > args.dense_up_to:
                continue
            r = measure(n, args.repeats, dense, min_time=0.0 if args.quick else 0.2)
            results[(dense, n)] = r
            print(
                ("dense " if dense else "banded ") + str(n), {k: v for k, v in r.items() if k not in ("n", "spans")}, flush=True
            )
    ms = lambda v: f"{v[0] * 1e3:.3g} ({v[1] * 1e3:.3g})"
    sections = []
    for dense in (False, True):
        rows = []
        for n in args.sizes:
            if (dense, n) not in results:
                continue
            r = results[(dense, n)]
            rows.append(
                [
                    n,
                    r["spans"],
                    ms(r["f"]),
                    ms(r["ad"]),
                    f"{r['ad'][0] / r['f'][0]:.2f}",
                    ms(r["envelope"]),
                    ms(r["paper loop"]),
                    f"{r['paper loop'][0] / r['ad'][0]:.0f}",
                    ms(r["lax.map"]),
                    f"{r['lax.map'][0] / r['ad'][0]:.0f}",
                    ms(r["vmap"]),
                    f"{r['vmap'][0] / r['ad'][0]:.1f}",
                ]
            )
        if not rows:
            continue
        header = [
            "N",
            "spans",
            "f (ms)",
            "AD (ms)",
            "AD / f",
            "envelope (ms)",
            "paper loop (ms)",
            "loop / AD",
            "lax.map FD (ms)",
            "map / AD",
            "vmap FD (ms)",
            "vmap / AD",
        ]
        comp = [
            [n, *(f"{results[(dense, n)][k][2]:.2f}" for k in ("f", "ad", "envelope", "lax.map", "vmap"))]
            for n in args.sizes
            if (dense, n) in results
        ]
        title = 'dense KKT LU (`solver="kkt"`)' if dense else "banded KKT (default)"
        sections.append(
            f"## {title}\n\nWarm, best (median) of repeats:\n\n{c.bench.table(header, rows)}\n\n"
            f"Compile time (s), first call minus warm:\n\n"
            f"{c.bench.table(['N', 'f', 'AD', 'envelope', 'lax.map FD', 'vmap FD'], comp)}\n"
        )
    errs = ", ".join(f"N={n}: {results[(False, n)]['loop_err']:.1e}" for n in args.sizes)
    text = f"""# Cost of one gradient of f(T) (issue 5)

`python experiments/gradient_cost.py --sizes {" ".join(map(str, args.sizes))} --repeats {args.repeats}`;
vortex subsampled to N waypoints, default spans. Targets: AD at least 50x faster than the paper's
forward-FD loop at N = 60, the ratio growing about linearly with N; AD at most 3x one f(T).

{chr(10).join(sections)}
Paper-loop gradient vs AD, max relative error (h = 1e-6): {errs}.

Machine: {c.MACHINE}. The machine is shared; best-of-repeats is the figure to compare.
"""
    out = c.bench.output_path(args, c.RESULTS)
    c.write(out, "gradient_cost.md", text)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for dense, style in ((False, "-"), (True, "--")):
        ns = [n for n in args.sizes if (dense, n) in results]
        for key in ("f", "ad", "paper loop", "lax.map", "vmap"):
            ax.loglog(
                ns,
                [results[(dense, n)][key][0] * 1e3 for n in ns],
                "o" + style,
                label=f"{key} ({'dense' if dense else 'banded'})",
            )
    ax.set_xlabel("waypoints N")
    ax.set_ylabel("warm time (ms)")
    ax.set_title("One gradient of f(T)")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(out / "gradient_cost.png", dpi=120)
    print(text)


if __name__ == "__main__":
    main()
