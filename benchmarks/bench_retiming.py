"""Benchmark: the re-timing targets of issue 10, each row marked met or missed.

Sections (all through the library pipeline, :func:`jaxcalli.plan_character`, with the defaults of
``jaxcalli write`` unless a row says otherwise):

1. convergence: the KKT residual (``stats.resegment.kkt_residual``, relative), iterations and
   the optimised cost (``segment_cost`` plus the tracking term ``w P`` and, free, ``k_T T``) of the
   default re-timing (``method="newton"``, to KKT 1e-6) against the paper's projected gradient
   descent (``method="gradient"``), fixed and free total time;
2. warm complete plans of 光 (path, solve, re-segmentation, checks), without and with an active
   ``--max-accel 0.1`` (issue 21: <= 100 ms) and ``0.01`` (issue 10: <= 300 ms); then the stages
   of the plan without bounds (time spent in each, within the same calls) and the solver's part,
   :func:`jaxcalli.plan_batch`, at the padded size bucket the pipeline uses and at the real size;
3. a sweep of ``--max-accel`` from 1 m/s² down past the infeasibility threshold: each plan is
   re-solved independently (proxsuite at the planned times: value within 1e-6, bounds met on
   dense samples) or ends in the shortest-time message; anything else is a solver failure;
4. 一马当先 with each executor of :func:`jaxcalli.plan_batch` against the sum of the singles;
5. a line of characters on one board (``--shared-board``) at two sizes;
6. the cold start of ``jaxcalli write 光`` in a fresh process, twice, with an empty
   per-user compilation cache before the first.

    python benchmarks/bench_retiming.py            # about 10 minutes on 2 cores
    python benchmarks/bench_retiming.py --quick    # 一 only, cold start of --version only (table under results/quick/)

Wall-clock figures on a shared machine: compare rows of one run, not runs.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import _bench  # noqa: E402
import numpy as np  # noqa: E402

import jaxcalli as jc  # noqa: E402
from jaxcalli.buckets import BUCKETS, padded_sizes  # noqa: E402
from jaxcalli.errors import InfeasibleError, PlanCheckError  # noqa: E402
from jaxcalli.pipeline import prepare  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).parent / "results" / "retiming.md"
TABLET = ROOT / "tests" / "data" / "tablet.json"
KKT_TARGET = jc.TimingOptions().tol  # the default's: 1e-6
SWEEP = (1.0, 0.3, 0.1, 0.03, 0.01, 0.003, 0.001, 0.0005, 0.0002, 0.0001)
LINE = "永和九年在癸丑暮春之初会于会稽山"


def _met(ok: bool) -> str:
    return "met" if ok else "**missed**"


def _options(mode="fixed", method="newton", max_accel=None, **more):
    bounds = jc.BoundSpec(max_accel=max_accel) if max_accel is not None else None
    return jc.PlanOptions(timing=jc.TimingOptions(mode=mode, method=method), bounds=bounds, **more)


def _warm(fn, repeats):
    fn()  # compiles
    t = _bench.measure(fn, repeats=repeats, warmup=0)
    return t.median


def convergence(sources, modes) -> tuple[str, bool]:
    rows, ok_all = [], True
    for src in sources:
        label = Path(src).name if os.sep in str(src) else src
        for mode in modes:
            out = {}
            for method in ("newton", "gradient"):
                plan, seconds = _bench.once(lambda s=src, o=_options(mode, method): jc.plan_character(s, o))
                r = plan.trajectory.stats["resegment"]
                out[method] = (r, _optimised_cost(plan, mode), seconds)
            (rl, fl, tl), (rg, fg, tg) = out["newton"], out["gradient"]
            ok = rl["kkt_residual"] <= KKT_TARGET and fl <= fg * (1 + 1e-9)
            ok_all &= ok
            rows.append(
                [
                    label,
                    mode,
                    f"{rl['kkt_residual']:.2e}",
                    rl["iterations"],
                    rl["status"],
                    f"{fl:.6e}",
                    f"{rg['kkt_residual']:.2e}",
                    rg["iterations"],
                    f"{fg:.6e}",
                    f"{100 * (fl / fg - 1):+.2f} %",
                    f"{tl:.2f} / {tg:.2f}",
                    _met(ok),
                ]
            )
    header = [
        "source",
        "mode",
        "Newton KKT",
        "it",
        "status",
        "Newton cost",
        "gradient KKT",
        "it",
        "gradient cost",
        "Newton vs gradient",
        "first-call s (Newton / gradient)",
        f"KKT <= {KKT_TARGET:g}, cost <= gradient's",
    ]
    return _bench.table(header, rows), ok_all


def _optimised_cost(plan, mode) -> float:
    """The cost the re-timing minimised (m²): ``f`` at the final times (``segment_cost``), plus the
    tracking term ``w P`` and, free, the time cost ``k_T T``."""
    stats = plan.trajectory.stats
    time_cost = jc.TimingOptions().k_T * plan.trajectory.duration if mode == "free" else 0.0
    return stats["segment_cost"] + stats["resegment"].get("tracking_term", 0.0) + time_cost


def warm_plans(char, repeats) -> tuple[str, list]:
    rows, figures = [], []
    cases = (
        ("no bounds", _options(), 0.050),
        ("--max-accel 0.1", _options(max_accel=0.1), 0.100),
        ("--max-accel 0.01", _options(max_accel=0.01), 0.300),
    )
    for label, options, target in cases:
        try:
            seconds = _warm(lambda o=options: jc.plan_character(char, o), repeats)
            plan = jc.plan_character(char, options)
            r = plan.trajectory.stats["resegment"]
            ok = seconds <= target and r["kkt_residual"] <= KKT_TARGET
            rows.append(
                [
                    char,
                    label,
                    f"{1e3 * seconds:.1f}",
                    f"{1e3 * target:.0f}",
                    f"{r['kkt_residual']:.2e}",
                    r["iterations"],
                    plan.trajectory.stats["times"],
                    _met(ok),
                ]
            )
        except (InfeasibleError, PlanCheckError) as e:
            rows.append([char, label, "—", f"{1e3 * target:.0f}", "—", "—", f"{type(e).__name__}: {str(e)[:90]}", _met(False)])
        figures.append(rows[-1])
    header = ["character", "bounds", "warm plan ms (median)", "target ms", "KKT", "it", "times", "target"]
    return _bench.table(header, rows), figures


STAGES = (
    ("jaxcalli.pipeline", "load_sources", "load the source"),
    ("jaxcalli.pipeline", "prepare", "layout, brush path, spans"),
    ("jaxcalli.planner", "make_problem", "problem"),
    ("jaxcalli.batched", "resegment_batch", "re-timing (padded to the size bucket)"),
    ("jaxcalli.batched", "_final_jit", "final QP solve (padded)"),
    ("jaxcalli.assemble", "solution_stats", "stats (fit, peaks on dense samples)"),
    ("jaxcalli.assemble", "contact_intervals", "pen intervals"),
    ("jaxcalli.stats", "resegment_stats", "re-timing stats (KKT residual)"),
    ("jaxcalli.pipeline", "check_step", "checks (check_plan: pen-up, ink, clearance)"),
)
"""``(module, function, stage)``: the functions a warm plan's stages are timed in (none calls another)."""


@contextlib.contextmanager
def _timed_stages(spent: dict):
    """Within the block, every call of a :data:`STAGES` function adds its seconds (blocked on its
    JAX results) to ``spent[stage]``."""
    originals = []
    for module, name, stage in STAGES:
        mod = importlib.import_module(module)
        fn = getattr(mod, name)

        def timed(*args, _fn=fn, _stage=stage, **kwargs):
            t0 = time.perf_counter()
            out = jax.block_until_ready(_fn(*args, **kwargs))
            spent[_stage] = spent.get(_stage, 0.0) + time.perf_counter() - t0
            return out

        originals.append((mod, name, fn))
        setattr(mod, name, timed)
    try:
        yield
    finally:
        for mod, name, fn in originals:
            setattr(mod, name, fn)


def stages(char, repeats) -> str:
    """The warm plan of ``char`` (default options) by stage, medians over ``repeats`` calls, and
    :func:`jaxcalli.plan_batch` of its problem at its size bucket and at its real size."""
    options = _options()
    jc.plan_character(char, options)  # compiles
    runs = []
    for _ in range(repeats):
        spent = {}
        with _timed_stages(spent):
            t0 = time.perf_counter()
            jc.plan_character(char, options)
            spent["complete plan"] = time.perf_counter() - t0
        runs.append(spent)
    median = {k: float(np.median([r.get(k, 0.0) for r in runs])) for k in runs[0]}
    other = float(np.median([r["complete plan"] - sum(v for k, v in r.items() if k != "complete plan") for r in runs]))
    total = median["complete plan"]
    rows = [
        [stage, f"{1e3 * median.get(stage, 0.0):.1f}", f"{100 * median.get(stage, 0.0) / total:.0f} %"] for *_, stage in STAGES
    ]
    rows += [
        ["anything else (plan_batch's padding and unpadding, the loop)", f"{1e3 * other:.1f}", f"{100 * other / total:.0f} %"]
    ]
    rows += [["complete plan", f"{1e3 * total:.1f}", "100 %"]]
    prep = prepare(char, options)
    wp = prep.waypoints
    problem, spans = jc.make_problem(wp.points, wp.times, wp.weights, w_g=options.w_g, spans=prep.spans)
    n = problem.times.shape[0]
    n_b, m_b = padded_sizes(n, spans)
    for label, buckets in ((f"N {n} -> {n_b}, m {spans} -> {m_b} (the pipeline's)", BUCKETS), ("real size", ())):
        seconds = _warm(lambda b=buckets: jc.plan_batch([problem], [spans], buckets=b, pen_down=[wp.pen_down]), repeats)
        rows.append([f"plan_batch (re-timing and final solve) of {char}, {label}", f"{1e3 * seconds:.1f}", ""])
    return _bench.table([f"stage of the warm plan of {char}", "ms (median)", "share"], rows)


def _resolve_ok(plan, max_accel) -> tuple[bool, str]:
    """Re-solve the plan's QP with proxsuite at its own final times and check the bounds densely."""
    traj = plan.trajectory
    spec = jc.BoundSpec(max_accel=max_accel)
    wp = plan.waypoints
    ref = jc.solve_min_jerk(wp.points, wp.times, wp.weights, spans=traj.spans, solver="proxsuite", bounds=spec)
    rel = abs(float(ref.value) - traj.stats["objective_m2"]) / abs(float(ref.value))
    met = jc.verify_bounds(traj.spline, spec)["bounds_met"]
    return rel <= 1e-6 and met, f"re-solve {rel:.0e}, bounds {'met' if met else 'NOT met'}"


def sweep(chars, accels) -> tuple[str, int]:
    rows, failures = [], 0
    for char in chars:
        for a in accels:
            t0 = time.perf_counter()
            try:
                plan = jc.plan_character(char, _options(max_accel=a))
                ok, detail = _resolve_ok(plan, a)
                outcome = f"planned ({plan.trajectory.stats['times']}, x{plan.trajectory.stats['time_scale']:g})"
                failures += not ok
            except InfeasibleError as e:
                ok, outcome, detail = True, "shortest-time message", str(e)[:110]
            except PlanCheckError as e:
                ok, outcome, detail = True, "plan check failed (not a solver failure)", str(e)[:110]
            except Exception as e:  # a solver failure: what the target rules out
                failures += 1
                ok, outcome, detail = False, f"FAILED: {type(e).__name__}", str(e)[:110]
            rows.append([char, f"{a:g}", outcome, detail.replace("|", "/"), f"{time.perf_counter() - t0:.1f}"])
    header = ["character", "--max-accel", "outcome", "detail", "s (first call of a size compiles)"]
    return _bench.table(header, rows), failures


def executors(text, repeats, names=("loop", "threads", "vmap")) -> tuple[str, dict]:
    chars = list(text)
    singles = {c: _warm(lambda c=c: jc.plan_character(c), repeats) for c in chars}
    total = sum(singles.values())
    times = {}
    for name in names:
        options = jc.PlanOptions(executor=name)
        times[name] = _warm(lambda o=options: jc.plan_characters(chars, o), repeats)
    auto = _warm(lambda: jc.plan_characters(chars), repeats)
    rows = [[f"{c} alone", f"{1e3 * s:.0f}", ""] for c, s in singles.items()]
    rows.append(["sum of the singles", f"{1e3 * total:.0f}", ""])
    for name, s in times.items():
        rows.append([f"plan_characters, executor {name!r}", f"{1e3 * s:.0f}", f"{s / total:.2f}x the sum"])
    rows.append(
        [
            "plan_characters, executor 'auto' (the default)",
            f"{1e3 * auto:.0f}",
            f"{auto / total:.2f}x the sum; {_met(auto <= total)} (<= the sum), {_met(auto <= 0.100)} (<= 100 ms)",
        ]
    )
    return _bench.table(["call", "warm ms (median)", "against the singles"], rows), {"auto": auto, "sum": total, **times}


def line(text_short, text_long, repeats) -> tuple[str, dict]:
    rows, seconds = [], {}
    for text in (text_short, text_long):
        board = jc.join_on_board([jc.builtin_character(c) for c in text], jc.LayoutOptions(), name="line")
        options = jc.PlanOptions(layout=None)
        s = _warm(lambda b=board, o=options: jc.plan_character(b, o), repeats)
        plan = jc.plan_character(board, options)
        seconds[len(text)] = s
        rows.append(
            [
                len(text),
                len(plan.waypoints.times),
                plan.trajectory.spans,
                f"{s:.2f}",
                f"{plan.trajectory.stats['resegment']['kkt_residual']:.2e}",
                plan.trajectory.stats["resegment"]["iterations"],
            ]
        )
    n_short, n_long = len(text_short), len(text_long)
    ratio = seconds[n_long] / seconds[n_short]
    rows.append([f"{n_long}/{n_short}", "", "", f"ratio {ratio:.2f}", "", ""])
    return _bench.table(["characters", "waypoints", "spans", "warm s (median)", "KKT", "it"], rows), {
        "long": seconds[n_long],
        "ratio": ratio,
        "n": (n_short, n_long),
    }


def cold_start(command) -> tuple[str, tuple[float, float]]:
    """``jaxcalli COMMAND...`` (a list of arguments) twice in a fresh process, the per-user
    compilation cache empty before the first: seconds and the cache's size."""
    cache = Path(tempfile.mkdtemp(prefix="bench-cache-"))
    env = {k: v for k, v in os.environ.items() if k not in ("JAXCALLI_NO_COMPILATION_CACHE", "JAX_COMPILATION_CACHE_DIR")}
    env.update(XDG_CACHE_HOME=str(cache), MPLBACKEND="Agg")
    runs = []
    for _ in range(2):
        out = tempfile.mkdtemp(prefix="bench-cold-")
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "jaxcalli.cli", *command, *(["--out", out] if command[0] == "write" else [])],
            check=True,
            env=env,
            cwd=ROOT,
        )
        runs.append(time.perf_counter() - t0)
    size = sum(f.stat().st_size for f in cache.rglob("*") if f.is_file())
    rows = [
        ["first (empty cache)", f"{runs[0]:.1f}", ""],
        ["second", f"{runs[1]:.1f}", f"{100 * runs[1] / runs[0]:.0f} % of the first; {_met(runs[1] <= 0.4 * runs[0])} (<= 40 %)"],
        ["cache size", f"{size / 2**20:.1f} MiB", ""],
    ]
    cmd = " ".join(["jaxcalli", *command])
    return f"`{cmd}` in a fresh process (interpreter start and imports included):\n\n" + _bench.table(
        ["run", "s", "target"], rows
    ), (runs[0], runs[1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    _bench.add_output_args(parser, RESULTS, "一 only, two sweep values, no vmap, no line, cold start of --version")
    args = parser.parse_args(argv)
    from jaxcalli.cli.runtime import single_blas_thread

    limited = single_blas_thread()  # as the jaxcalli command runs: the bounded Newton's dense solves
    machine = _bench.machine() + (", BLAS on one thread (as the jaxcalli command)" if limited else ", OPENBLAS_NUM_THREADS set")
    q = args.quick
    sections = []

    def add(title, body):
        sections.append(f"## {title}\n\n{body}\n")
        print(sections[-1], flush=True)

    table, _ = convergence(["一"] if q else ["光", "成", "永", str(TABLET)], ["fixed"] if q else ["fixed", "free"])
    add(f"1. Convergence (KKT residual <= {KKT_TARGET:g}, cost at or below projected gradient's)", table)
    table, _ = warm_plans("一" if q else "光", 2 if q else 10)
    table += "\n\n" + stages("一" if q else "光", 2 if q else 10)
    add("2. Warm complete plan (<= 50 ms; <= 100 ms with --max-accel 0.1, <= 300 ms with 0.01), by stage", table)
    table, failures = sweep(["一"] if q else ["光", "成", "永", "一"], (0.3, 0.01) if q else SWEEP)
    add(f"3. --max-accel sweep: {failures} solver failure(s) or failed re-solve(s); target 0: {_met(failures == 0)}", table)
    # --quick: no vmap-ed batch and no line (each a program of its own to compile; tests/test_batch.py covers vmap)
    table, _ = executors("一二" if q else "一马当先", 1 if q else 10, ("loop", "threads") if q else ("loop", "threads", "vmap"))
    add("4. Executors (<= 100 ms warm and <= the sum of the singles on CPU)", table)
    if q:
        add("5. A line on one board", "not run with --quick")
    else:
        table, fig = line(LINE[:4], LINE, 3)
        targets = f"long line <= 1.5 s: {_met(fig['long'] <= 1.5)}; time(4N)/time(N) <= 5: {_met(fig['ratio'] <= 5)}"
        add(f"5. A line on one board ({fig['n'][0]} and {fig['n'][1]} characters): {targets}", table)
    # --quick: `jaxcalli --version` (the two cold processes, no compiling: tests/test_cli.py's
    # subprocess smoke test fills and checks the per-user cache with a cold `jaxcalli write 一`)
    table, _ = cold_start(["--version"] if q else ["write", "光", "--no-plot", "-q"])
    add("6. Cold start with the per-user compilation cache (second <= 40 % of the first)", table)

    text = (
        f"# Re-timing (issues 10 and 21): targets, met or missed\n\n`python benchmarks/bench_retiming.py{' --quick' if q else ''}` "
        f"on {machine}. Wall-clock figures on a shared machine: compare rows of one run.\n\n" + "\n".join(sections)
    )
    _bench.write_text(_bench.output_path(args, RESULTS), text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
