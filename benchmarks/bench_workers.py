"""Benchmark: local batch workers pinned to a CPU each against unpinned ones (issue 21).

The same warm work three ways: one process plans the characters twice over; two worker processes
(:class:`jaxcalli.batch.executors.LocalProcesses`), pinned (the default) and unpinned, plan them
once each. Every process first plans one of the characters (compiling, or loading from the shared
compilation cache), then the timed tasks run. The table (wall time, characters per second, and the
throughput against one process) goes to ``benchmarks/results/workers.md``.

    python benchmarks/bench_workers.py            # 5 large KanjiVG characters, re-timed (about 2 min)
    python benchmarks/bench_workers.py --quick    # 一二 without re-timing
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

if "JAX_COMPILATION_CACHE_DIR" not in os.environ:  # before JAX is imported; the workers inherit it
    os.environ["JAX_COMPILATION_CACHE_DIR"] = tempfile.mkdtemp(prefix="bench-workers-jax-cache-")
os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"

import _bench
import jax

jax.config.update("jax_enable_x64", True)

import jaxcalli as jc  # noqa: E402
from jaxcalli.batch.executors import LocalProcesses  # noqa: E402
from jaxcalli.batch.run import task_options  # noqa: E402
from jaxcalli.batch.tasks import Entry, plan_task  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "workers.md"


def _timed_pool(pin: bool, entries: list, options) -> float:
    """Wall time of two tasks of ``entries`` on two workers, after each planned one character."""
    pool = LocalProcesses(2, pin=pin)
    try:
        list(pool.run(plan_task, [(entries[:1], options)] * 2))  # warm (both start at once: one each)
        t0 = time.perf_counter()
        outcomes = list(pool.run(plan_task, [(entries, options)] * 2))
        wall = time.perf_counter() - t0
    finally:
        pool.close()
    if any(error is not None for _, _, error in outcomes):
        raise SystemExit(f"a task failed: {[e for _, _, e in outcomes if e is not None]}")
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    _bench.add_output_args(parser, RESULTS, "plans 一二 without re-timing")
    args = parser.parse_args()
    text, options = ("一二", jc.PlanOptions(timing=None)) if args.quick else ("躪躙鑿驪鬱", jc.PlanOptions())
    options = task_options(options)
    entries = [Entry(c, c, c) for c in text]
    machine = _bench.machine()
    plan_task(entries[:1], options)  # warm this process
    t0 = time.perf_counter()
    for _ in range(2):
        plan_task(entries, options)
    one = time.perf_counter() - t0
    rows = [["one process", 2 * len(entries), f"{one:.2f}", f"{2 * len(entries) / one:.2f}", "1.00x"]]
    for pin in (True, False):
        wall = _timed_pool(pin, entries, options)
        label = "two workers, " + ("pinned to a CPU each (the default)" if pin else "unpinned (pin=False)")
        rows.append([label, 2 * len(entries), f"{wall:.2f}", f"{2 * len(entries) / wall:.2f}", f"{one / wall:.2f}x"])
    table = _bench.table(["planned by", "characters", "wall s (warm)", "characters/s", "throughput against one process"], rows)
    doc = (
        "# Local batch workers: pinned against unpinned (issue 21)\n\n"
        f"`python benchmarks/bench_workers.py{' --quick' if args.quick else ''}` on {machine}; characters {text}, "
        f"each planned twice, default options{' without re-timing' if args.quick else ''}. "
        "Wall times of one run on a shared machine: compare rows of one run.\n\n" + table + "\n"
    )
    print(doc)
    _bench.write_text(_bench.output_path(args, RESULTS), doc)


if __name__ == "__main__":
    main()
