"""Benchmark: the whole KanjiVG set through ``jaxcalli batch`` (issue 21, item 4).

Runs ``jaxcalli batch --kanjivg all --out DIR --workers N`` (default options) as a user would, then
summarises the folder's manifest: the run's wall time (sizing and planning, from the manifest's end
record), planned and failed characters (each failure with its own message), the largest ink error
and KKT residual (:func:`jaxcalli.batch.folder_report`), the compilations, and a table per size
bucket (characters, re-timing iterations, the largest KKT residual, seconds per character).

    python benchmarks/bench_kanjivg_all.py --folder /tmp/kanjivg      # plan the set (15-25 min on 2 cores)
    python benchmarks/bench_kanjivg_all.py --summarise /tmp/kanjivg-cold /tmp/kanjivg-warm
    python benchmarks/bench_kanjivg_all.py --quick                    # 一二 without re-timing: seconds

``--summarise`` only reads folders that runs have filled (one row each in the run table; the
first folder's characters give the other tables). The persistent compilation cache is the
command's own (``~/.cache/jaxcalli/jax``) unless ``--cache DIR`` names another: an empty folder
gives a cold run (every bucket's programs compiled once, by one of the workers), a folder that a
run has filled a warm one. The table goes to ``benchmarks/results/kanjivg_all.md``.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import _bench
import jax
import numpy as np

from jaxcalli.batch import folder_report, read_manifest, report_markdown

RESULT = Path(__file__).parent / "results" / "kanjivg_all.md"


def run(out: Path, workers: int, cache: Path | None, spec: list[str]) -> dict:
    """Plan ``spec`` (command-line arguments) into ``out``; the children's CPU seconds and peak memory."""
    env = dict(os.environ)
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
        env["XDG_CACHE_HOME"] = str(cache)  # the command's cache is XDG_CACHE_HOME/jaxcalli/jax
    cmd = [sys.executable, "-m", "jaxcalli.cli", "batch", *spec, "--out", str(out), "--workers", str(workers)]
    print(" ".join(cmd[2:]), flush=True)
    subprocess.run(cmd, env=env, check=True)
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return {"cpu_s": usage.ru_utime + usage.ru_stime, "peak_rss_gb": usage.ru_maxrss / 2**20}


def _runs(out: Path) -> list[dict]:
    _, runs = read_manifest(out / "manifest.jsonl")
    return [r for r in runs if r.get("event") == "end"]


def run_rows(folders: list[Path], labels: list[str]) -> str:
    rows = []
    for folder, label in zip(folders, labels):
        for end in _runs(folder):
            n, secs = end.get("batched_compiles", [0, 0.0])
            k, ksecs = end.get("per_character_compiles", [0, 0.0])
            wall = float(end["wall_s"])
            rows.append(
                [
                    label,
                    end["planned"],
                    sum(end.get("failed", {}).values()),
                    f"{wall:.0f} ({int(wall // 60)} min {wall % 60:.0f} s)",
                    f"{end['planned'] / wall:.2f}" if wall > 0 else "",
                    f"{n} ({secs:.0f} s)",
                    f"{k} ({ksecs:.0f} s)",
                    end.get("workers", ""),
                    "yes" if end.get("interrupted") else "no",
                ]
            )
    header = "run|planned|failed|wall s|characters/s|batched compiles|per-character compiles|workers|interrupted".split("|")
    return _bench.table(header, rows)


def bucket_rows(folder: Path) -> str:
    records, _ = read_manifest(folder / "manifest.jsonl")
    by = defaultdict(list)
    for r in records.values():
        if r.get("status") == "done":
            by[tuple(r.get("bucket") or ())].append(r)
    rows = []
    for key in sorted(by, key=lambda k: tuple(-x for x in k)):
        recs = by[key]
        seg = [r["stats"].get("resegment") or {} for r in recs]
        its = [s["iterations"] for s in seg if "iterations" in s]
        kkt = [s["kkt_residual"] for s in seg if s.get("kkt_residual") is not None]
        secs = [float(r.get("seconds") or 0.0) for r in recs]
        rows.append(
            [
                ", ".join(map(str, key)),
                len(recs),
                f"{min(its)}-{max(its)} (median {int(np.median(its))})" if its else "",
                f"{max(kkt):.1e}" if kkt else "",
                f"{np.mean(secs):.3f}",
                f"{sum(secs):.0f}",
            ]
        )
    header = "bucket (N, m)|characters|re-timing iterations|largest KKT residual|s/character (one worker)|worker s".split("|")
    return _bench.table(header, rows)


def _machine(summarised: bool) -> str:
    """The machine; its load only when this process ran the plan (a summary is read later)."""
    if not summarised:
        return _bench.machine()
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, jax {jax.__version__}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folder", type=Path, help="the batch folder to plan into (default: a new temporary one)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--cache", type=Path, help="XDG_CACHE_HOME for the run (default: the user's)")
    parser.add_argument("--summarise", type=Path, nargs="+", help="only summarise these filled folders")
    parser.add_argument("--labels", nargs="+", help="a name per --summarise folder (default: the folder names)")
    _bench.add_output_args(parser, RESULT, "plans 一二 without re-timing")
    args = parser.parse_args()
    measured = None
    if args.summarise:
        folders = args.summarise
    else:
        folder = args.folder or Path(tempfile.mkdtemp(prefix="bench-kanjivg-")) / "out"
        spec = ["一二", "--no-resegment"] if args.quick else ["--kanjivg", "all"]
        measured = run(folder, args.workers, args.cache, spec)
        folders = [folder]
    labels = args.labels or [f.name for f in folders]
    if len(labels) != len(folders):
        parser.error("give one --labels name per --summarise folder")
    text = (
        "# The whole KanjiVG set through `jaxcalli batch` (issue 21, item 4)\n\n"
        f"`python benchmarks/bench_kanjivg_all.py{' --quick' if args.quick else ''}` on {_machine(bool(args.summarise))}: "
        f"`jaxcalli batch {'一二 --no-resegment' if args.quick else '--kanjivg all'} --out DIR --workers {args.workers}`, "
        "default options. Wall times of single runs on a shared machine.\n\n"
        "Runs (wall time from the manifest's end record: sizing and planning):\n\n"
        + run_rows(folders, labels)
        + "\n\n"
        + (f"CPU {measured['cpu_s']:.0f} s, peak memory of a process {measured['peak_rss_gb']:.2f} GB.\n\n" if measured else "")
        + f"The folder `{labels[0]}` (`jaxcalli batch --report --out DIR`):\n\n"
        + report_markdown(folder_report(folders[0]))
        + "\nPer size bucket (the largest first, the order the run planned them in):\n\n"
        + bucket_rows(folders[0])
        + "\n"
    )
    print(text)
    _bench.write_text(_bench.output_path(args, RESULT), text)


if __name__ == "__main__":
    main()
