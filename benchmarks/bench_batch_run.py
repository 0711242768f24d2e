"""Benchmark: throughput of ``jaxcalli batch`` on a fixed sample of KanjiVG characters.

Three passes over the same sample, each into a fresh folder, with one persistent JAX
compilation cache for the whole benchmark (``JAX_COMPILATION_CACHE_DIR``, set here):

* cold, one process: every program compiled for the first time;
* warm, one process: the same process again (its compiled programs in memory);
* warm, N workers (``--workers N`` local processes, default 2): fresh processes whose programs
  come from the persistent cache.

For each: wall time, characters per second, seconds per character, the projected time for
every plain KanjiVG character (about 6,700) at that rate, and the compilations (batched
programs; per-character stages) with their seconds. The table goes to
``benchmarks/results/batch_run.md``.

    python benchmarks/bench_batch_run.py                   # 200 characters, default options (long)
    python benchmarks/bench_batch_run.py --sample 40 --workers 2
    python benchmarks/bench_batch_run.py --no-resegment    # the path's own times
    python benchmarks/bench_batch_run.py --quick           # 6 characters, --no-resegment: seconds
    python benchmarks/bench_batch_run.py --sample 16 --executor vmap --out benchmarks/results/batch_run_vmap.md
"""

from __future__ import annotations

import argparse
import os
import platform
import random
import sys
import tempfile
import time
from pathlib import Path

if "JAX_COMPILATION_CACHE_DIR" not in os.environ:  # before JAX is imported; workers inherit it (and
    # re-import this module when they start: they keep the parent's folder)
    os.environ["JAX_COMPILATION_CACHE_DIR"] = tempfile.mkdtemp(prefix="bench-batch-jax-cache-")
os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
os.environ.setdefault("MPLBACKEND", "Agg")

import jax

jax.config.update("jax_enable_x64", True)

import jaxcalli as jc  # noqa: E402
import jaxcalli.batch as jb  # noqa: E402
from jaxcalli.options import EXECUTORS  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "batch_run.md"
SEED = 14
QUICK = "一二三"


def sample(n: int) -> list[str]:
    """The fixed sample: ``n`` plain KanjiVG characters drawn with seed 14, in code-point order."""
    return sorted(random.Random(SEED).sample(jb.builtin_characters(), n))


def _pass(label: str, chars: list[str], options, folder: Path, **kw) -> dict:
    t0 = time.perf_counter()
    s = jb.run(chars, folder, options, quiet=True, **kw)
    wall = time.perf_counter() - t0
    total = len(jb.builtin_characters())
    rate = s.planned / wall if wall > 0 else 0.0
    print(f"{label}: {s.planned} planned, {s.n_failed} failed in {wall:.1f} s", file=sys.stderr, flush=True)
    return dict(
        label=label,
        n=len(chars),
        planned=s.planned,
        failed=s.failed,
        wall=wall,
        rate=rate,
        per_char=wall / max(len(chars), 1),
        projected=total / rate if rate else float("inf"),
        batched=s.batched_compiles,
        repeated=s.repeated_compiles,
        per_character=s.per_character_compiles,
    )


def _hms(seconds: float) -> str:
    if seconds == float("inf"):
        return "-"
    h, rest = divmod(int(round(seconds)), 3600)
    return f"{h} h {rest // 60:02d} min" if h else f"{rest // 60} min {rest % 60:02d} s"


def _table(rows: list[dict], args, chars: list[str]) -> str:
    opts = "--no-resegment" if args.no_resegment else "default options (re-segmentation on)"
    lines = [
        f"# Batch runner throughput ({opts})",
        "",
        f"`python benchmarks/bench_batch_run.py{' --quick' if args.quick else ''}"
        f"{' --no-resegment' if args.no_resegment and not args.quick else ''} --sample {len(chars)} --workers {args.workers}"
        f"{f' --executor {args.executor}' if args.executor != 'auto' else ''}` "
        f"on {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, jax {jax.__version__}; "
        f"batch size {args.batch_size}; sample: {len(chars)} KanjiVG characters (seed {SEED}): {''.join(chars[:40])}"
        f"{'...' if len(chars) > 40 else ''}. Wall times of one run on a shared machine. The projection is "
        f"{len(jb.builtin_characters())} characters at the measured rate.",
        "",
        "| pass | characters | failed | wall s | characters/s | s/character | projected whole set | batched compiles (s) | "
        "per-character compiles (s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        failed = ", ".join(f"{n} {k}" for k, n in r["failed"].items()) or "0"
        again = f", {r['repeated']} repeated" if r["repeated"] else ""
        lines.append(
            f"| {r['label']} | {r['n']} | {failed} | {r['wall']:.1f} | {r['rate']:.3g} | {r['per_char']:.2f} | "
            f"{_hms(r['projected'])} | {r['batched'][0]} ({r['batched'][1]:.1f}){again} | "
            f"{r['per_character'][0]} ({r['per_character'][1]:.1f}) |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help=f"{QUICK} with --no-resegment (seconds)")
    parser.add_argument("--sample", type=int, default=200, help="characters in the sample (default 200)")
    parser.add_argument("--workers", type=int, default=2, help="local worker processes of the last pass (default 2)")
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--no-resegment", action="store_true", help="plan at the path's own times")
    parser.add_argument("--executor", choices=EXECUTORS, default="auto", help="PlanOptions.executor (default auto)")
    parser.add_argument("--out", type=Path, default=None, help=f"the table (default {RESULTS}; --quick: not written)")
    args = parser.parse_args(argv)
    if args.quick:
        args.no_resegment = True
    chars = list(QUICK) if args.quick else sample(args.sample)
    options = jc.PlanOptions(timing=None, executor=args.executor) if args.no_resegment else jc.PlanOptions(executor=args.executor)
    root = Path(tempfile.mkdtemp(prefix="bench-batch-"))
    common = dict(batch_size=args.batch_size)
    rows = [
        _pass("cold, one process", chars, options, root / "cold", **common),
        _pass("warm, one process", chars, options, root / "warm-1", **common),
        _pass(f"warm, {args.workers} workers", chars, options, root / "warm-n", workers=args.workers, **common),
    ]
    table = _table(rows, args, chars)
    print(table)
    out = args.out or (None if args.quick else RESULTS)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(table, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
