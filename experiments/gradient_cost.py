"""The paper's comparison in one command: seconds per gradient of f(T) for AD, the envelope formula and
each finite-difference form, their ratios to one f, and the accuracy of each.

    python experiments/gradient_cost.py [--sizes 15 60 240] [--full] [--repeats 5] [--quick] [--out DIR]

Writes experiments/results/gradient_cost.md (one table) and gradient_cost.png (one figure). The
default sizes keep the run to a few minutes on a shared 2-core machine; ``--full`` runs N = 15, 30,
60, 120, 240, 480, 1000 (tens of minutes there). Problem: the vortex subsampled to N waypoints,
default spans, banded solver, fixed total time (the paper's zero-sum directions).

What is timed (warm, best of the repeats, after one untimed call that compiles): ``f`` one jitted
f(T); ``AD`` one jitted ``jax.grad``; ``envelope`` one solve plus the explicit derivative; each
finite difference in the library's three forms (``segment_cost_grad(..., fd=...)``), forward (eq. 56,
h = 1e-6 s, S + 1 solves) and central (2 S solves, step ``(16 eps S)**(1/3) min T``): ``vmap`` all
perturbed solves in one batched program, ``map`` one after another in one compiled program,
``loop`` the paper's loop, a Python loop calling the compiled f once per perturbed duration vector.

Accuracy: max |g - g_AD| / max |g_AD|; AD itself is checked against the envelope formula, an
independent derivation (same solve, no differentiation through it).
"""

from __future__ import annotations

import argparse

import _common as c
import jax
import numpy as np

from jaxcalli import timing

FORMS = ("vmap", "map", "loop")
FULL = [15, 30, 60, 120, 240, 480, 1000]


def _rel(g, ref) -> float:
    return float(np.max(np.abs(np.asarray(g) - ref)) / np.max(np.abs(ref)))


def measure(n: int, repeats: int) -> dict:
    """Seconds (best of ``repeats``) and accuracy of every gradient at N = ``n``."""
    problem, spans = c.spiral_problem(n)
    T = timing.durations(problem)
    grad = lambda **kw: lambda T_: timing.segment_cost_grad(problem, T_, spans, mode="fixed", **kw)
    methods = {
        "f": jax.jit(lambda T_: timing.segment_cost(problem, T_, spans)),
        "AD": jax.jit(grad()),
        "envelope": jax.jit(grad(gradient="envelope")),
    }
    for method in ("forward", "central"):
        for form in FORMS:
            fn = grad(gradient=method, fd=form)
            methods[f"{method} {form}"] = fn if form == "loop" else jax.jit(fn)
    ad = np.asarray(methods["AD"](T))
    out: dict = {"n": n, "spans": spans, "seconds": {}, "error": {}}
    for name, fn in methods.items():
        value = jax.block_until_ready(fn(T))  # compiles
        slow = name.endswith("loop") or name.endswith("map")
        t = c.bench.measure(fn, T, repeats=max(2, repeats // 2) if slow else repeats, min_time=0 if slow else 0.3, warmup=0)
        out["seconds"][name] = t.best
        if name != "f":
            out["error"][name] = _rel(value, ad)
    out["error"]["AD"] = _rel(ad, np.asarray(methods["envelope"](T)))  # AD against the envelope
    print(n, {k: f"{v:.3g}" for k, v in out["seconds"].items()}, flush=True)
    return out


def _table(results: list[dict]) -> str:
    header = ["N", "spans", "method", "seconds", "/ one f", "/ AD", "max rel. error"]
    rows = []
    for r in results:
        sec, f, ad = r["seconds"], r["seconds"]["f"], r["seconds"]["AD"]
        for name in sec:
            error = "" if name == "f" else f"{r['error'][name]:.1e}" + (" (vs envelope)" if name == "AD" else "")
            rows.append([r["n"], r["spans"], name, f"{sec[name]:.3g}", f"{sec[name] / f:.3g}", f"{sec[name] / ad:.3g}", error])
    return c.bench.table(header, rows)


def _figure(results: list[dict], path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4.2))
    ns = [r["n"] for r in results]
    for name in results[0]["seconds"]:
        style = "--" if name.startswith("central") else "-"
        ax.loglog(ns, [r["seconds"][name] for r in results], "o" + style, label=name)
        if name != "f":
            bx.loglog(ns, [max(r["error"][name], 1e-17) for r in results], "o" + style, label=name)
    ax.set(xlabel="waypoints N", ylabel="seconds per call (warm, best)", title="Cost of one gradient of f(T)")
    bx.set(xlabel="waypoints N", ylabel="max |g - g_AD| / max |g_AD|", title="Accuracy (AD: against the envelope)")
    ax.legend(fontsize=7, ncol=2)
    bx.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[15, 60, 240])
    ap.add_argument("--full", action="store_true", help=f"N = {' '.join(map(str, FULL))}")
    ap.add_argument("--repeats", type=int, default=5)
    c.bench.add_output_args(ap, c.RESULTS, "--sizes 15 --repeats 3")
    args = ap.parse_args()
    if args.full:
        args.sizes = FULL
    if args.quick:
        args.sizes, args.repeats = [15], 3
    results = [measure(n, args.repeats) for n in args.sizes]
    command = "python experiments/gradient_cost.py " + ("--full" if args.full else "--sizes " + " ".join(map(str, args.sizes)))
    text = f"""# Cost and accuracy of one gradient of f(T)

`{command} --repeats {args.repeats}`: the vortex subsampled to N waypoints, default spans, banded
solver, fixed total time. Warm seconds per call (best of the repeats, at least 0.3 s of them for
the fast ones), over one f(T) and over one AD gradient, and the max relative error against AD
(AD's own row: against the envelope formula). Forward: h = 1e-6 s (the paper's), S + 1 solves; central: h = (16 eps S)^(1/3)
min T, 2 S solves. Forms: `vmap` (one batched program), `map` (sequential, one compiled
program), `loop` (the paper's Python loop of compiled f calls). The script's docstring says what
each timing covers.

{_table(results)}

Machine: {c.MACHINE}; load average at the end {c.bench.machine().rsplit("load average ", 1)[1].split(" ")[0]}.
The machine is shared: compare the ratios within one row, measured in one run.
"""
    out = c.bench.output_path(args, c.RESULTS)
    c.write(out, "gradient_cost.md", text)
    _figure(results, out / "gradient_cost.png")
    print(text)


if __name__ == "__main__":
    main()
