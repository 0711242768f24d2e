"""Benchmark: XLA's CPU schedule (breadth first, XLA's default, against depth first, the command's)
and its thread pool (one thread per CPU against one thread, ``JAXCALLI_XLA_THREADS=1``).

XLA's CPU compiler orders a program breadth first by default, so that its runtime can run independent
kernels on its thread pool at once; :func:`jaxcalli.cli.runtime.depth_first_xla_schedule` (which the
command's start-up calls) has it order them depth first. XLA sizes its CPU thread pools from the CPUs
the process may run on when its backend starts; :func:`jaxcalli.cli.runtime.single_xla_thread` starts
it with one thread (the command does with ``JAXCALLI_XLA_THREADS=1``). Both are fixed for the life of
the process, so each setting runs in a fresh process of its own, started as the command starts
(:func:`jaxcalli.cli.runtime.start_jax`) but with the compilation cache off, so that each row's
first call compiles its programs (the first call's seconds are a column), and times the same warm work: the re-timing alone
(:func:`jaxcalli.timing.resegment`, the default Newton method, as ``benchmarks/bench_newton.py``
sets it up) of 光 (fixed and free total time), of a line of four characters and of the 16-character
line; complete plans (:func:`jaxcalli.plan_character`) of 光 without and with ``--max-accel 0.1``;
and 一马当先 through :func:`jaxcalli.plan_characters`. Each setting runs in ``--rounds`` processes (2), the settings taken in turn, so that a
slow spell of the shared machine falls on each. Each row: the median of the repeats, their
range, and the processes' CPU time over the wall time of those repeats (2 on this 2-core machine
when a second core is kept busy). The table goes to ``benchmarks/results/xla_threads.md``.

    python benchmarks/bench_xla_threads.py            # about 15 minutes on 2 cores
    python benchmarks/bench_xla_threads.py --quick    # 一 only (table under results/quick/)

Wall-clock figures on a shared machine: compare the columns of one row.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import _bench

RESULTS = Path(__file__).parent / "results" / "xla_threads.md"
SETTINGS = (
    ("breadth first (XLA's default), a thread per CPU", {"XLA_FLAGS": "--xla_cpu_enable_concurrency_optimized_scheduler=true"}),
    ("depth first (the command's default), a thread per CPU", {}),
    ("depth first, one thread (JAXCALLI_XLA_THREADS=1)", {"JAXCALLI_XLA_THREADS": "1"}),
)
"""``(label, environment)`` of each process: the environment's additions to this one's (less its
``XLA_FLAGS`` and ``JAXCALLI_XLA_THREADS``)."""


def _work(quick: bool) -> list[tuple[str, object, int]]:
    """``(label, call, repeats)`` of the timed work (imported in the child, after JAX started)."""
    import bench_newton as bn

    import jaxcalli as jc
    from jaxcalli import timing

    def retime(source, mode):
        problem, spans, pen = bn._problem(source)
        options = jc.TimingOptions(method="newton", tol=1e-6, mode=mode, max_iter=1000)
        return lambda: timing.resegment(problem, spans, options, pen_down=pen)

    plain = jc.PlanOptions()
    bounded = plain.replace(bounds=jc.BoundSpec(max_accel=0.1))
    if quick:
        return [("re-timing of 一, fixed time", retime("一", "fixed"), 3)]
    return [
        ("re-timing of 光, fixed time", retime("光", "fixed"), 15),
        ("re-timing of 光, free time", retime("光", "free"), 15),
        ("complete plan of 光", lambda: jc.plan_character("光", plain), 15),
        ("complete plan of 光, --max-accel 0.1", lambda: jc.plan_character("光", bounded), 15),
        ("plan_characters 一马当先 (executor auto)", lambda: jc.plan_characters(list("一马当先"), plain), 5),
        ("re-timing of the line 永和九年 (1,240 durations)", retime(bn.LINE, "fixed"), 5),
        ("re-timing of the 16-character line (6,180 durations)", retime(bn.LINE16, "fixed"), 3),
    ]


def _child(quick: bool) -> None:
    """Start JAX as the command does, time the work, print one JSON line per row."""
    from jaxcalli.cli.runtime import start_jax

    start_jax()
    for label, call, repeats in _work(quick):
        start = time.perf_counter()
        call()  # compile and warm
        first = time.perf_counter() - start
        walls = []
        t0 = os.times()
        for _ in range(repeats):
            start = time.perf_counter()
            call()
            walls.append(time.perf_counter() - start)
        t1 = os.times()
        cpu = (t1.user + t1.system) - (t0.user + t0.system)
        print(json.dumps({"label": label, "first": first, "walls": walls, "cpu": cpu}), flush=True)


def _run(setting: dict, quick: bool) -> list[dict]:
    env = {k: v for k, v in os.environ.items() if k not in ("JAXCALLI_XLA_THREADS", "XLA_FLAGS")}
    if not quick:  # every first call compiles (a quick run keeps the caller's cache: it only checks the script)
        env = {k: v for k, v in env.items() if k != "JAX_COMPILATION_CACHE_DIR"} | {"JAXCALLI_NO_COMPILATION_CACHE": "1"}
    env |= setting
    cmd = [sys.executable, __file__, "--child"] + (["--quick"] if quick else [])
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"the timing process failed ({out.returncode}):\n{out.stderr[-3000:]}")
    return [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]


def _merged(rounds: list[list[dict]]) -> list[dict]:
    """Per row of the work: the median, least and most of the warm calls of every round, the CPU time
    over the wall time of them all, and the median first call."""
    rows = []
    for per_round in zip(*rounds):
        walls = [w for r in per_round for w in r["walls"]]
        rows.append(
            {
                "label": per_round[0]["label"],
                "first": statistics.median(r["first"] for r in per_round),
                "median": statistics.median(walls),
                "min": min(walls),
                "max": max(walls),
                "cpu": sum(r["cpu"] for r in per_round) / sum(walls),
            }
        )
    return rows


def _ms(row: dict) -> str:
    return f"{row['median'] * 1e3:.1f} ({row['min'] * 1e3:.0f}-{row['max'] * 1e3:.0f}), CPU/wall {row['cpu']:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    _bench.add_output_args(parser, RESULTS, "一 only")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument(
        "--rounds", type=int, default=2, help="processes per setting, the settings taken in turn (default 2; 1 with --quick)"
    )
    args = parser.parse_args()
    if args.child:
        _child(args.quick)
        return
    machine = _bench.machine().replace(", XLA CPU schedule depth first", "")  # the schedule is a column here
    rounds = 1 if args.quick else max(1, args.rounds)
    per_setting: list[list[list[dict]]] = [[] for _ in SETTINGS]
    for _ in range(rounds):  # in turn, so that a slow spell of the machine falls on every setting
        for runs, (_, setting) in zip(per_setting, SETTINGS):
            runs.append(_run(setting, args.quick))
    runs = [_merged(r) for r in per_setting]
    rows = []
    for breadth, depth, one in zip(*runs):
        rows.append(
            [
                breadth["label"],
                _ms(breadth),
                _ms(depth),
                _ms(one),
                f"{depth['median'] / breadth['median']:.2f}",
                f"{one['median'] / depth['median']:.2f}",
                f"{breadth['first']:.1f} / {depth['first']:.1f} / {one['first']:.1f}",
            ]
        )
    headers = [
        "work",
        *(f"warm ms, {label}" for label, _ in SETTINGS),
        "warm ratio, depth / breadth first",
        "warm ratio, one thread / per CPU (depth first)",
        "first call s, compiling (each setting)",
    ]
    doc = (
        "# XLA's CPU schedule and thread pool (issue 21)\n\n"
        f"`python benchmarks/bench_xla_threads.py{' --quick' if args.quick else ''}` on {machine}. Each setting in a "
        f"fresh process started as the `jaxcalli` command starts (`start_jax`), the compilation cache off, {rounds} "
        f"{'process' if rounds == 1 else 'processes'} a setting, the settings in turn; warm: median of the repeats of "
        "all of them (their range in brackets) and the processes' CPU time over their wall time; first call: the "
        "row's first call in its process (the median over the processes), compiling. Wall times of one run on a "
        "shared machine: compare the columns of "
        "one row.\n\n" + _bench.table(headers, rows) + "\n"
    )
    print(doc)
    _bench.write_text(_bench.output_path(args, RESULTS), doc)


if __name__ == "__main__":
    main()
