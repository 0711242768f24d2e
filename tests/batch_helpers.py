"""Small inputs for the batch-runner tests: copies of one tiny stroke under different names (one
problem shape, so a process compiles the planner once), a list file, and manifest readers."""

from __future__ import annotations

import json
from pathlib import Path

import jaxcalli as jc

#: Fast options: no re-segmentation (most tests), or a short one (the compile test).
FAST = jc.PlanOptions(timing=None)
SHORT_RESEGMENT = jc.PlanOptions(timing=jc.TimingOptions(max_iter=10))


def stroke_files(folder: Path, names, *, bad=(), longer=()) -> Path:
    """Write ``NAME.json`` (one diagonal stroke, the same for all) for each name, a slightly longer
    one (62 instead of 59 waypoints: another size, the same bucket) for each name in ``longer``, a
    broken file for each name in ``bad``, and a list file naming them all; returns the list file."""
    folder.mkdir(parents=True, exist_ok=True)
    doc = {"frame": {"width": 10, "height": 10}, "strokes": [{"points": [[2, 2], [8, 8]]}]}
    long_doc = {"frame": {"width": 10, "height": 10}, "strokes": [{"points": [[2, 2], [8.9, 8.3]]}]}
    for n in names:
        (folder / f"{n}.json").write_text(json.dumps(long_doc if n in longer else doc), encoding="utf-8")
    for n in bad:
        (folder / f"{n}.json").write_text('{"strokes": [{"points": [[1, 2], [3]]}]}', encoding="utf-8")
    listing = folder / "list.txt"
    listing.write_text("# test characters\n" + "".join(f"{n}.json\n" for n in [*names, *bad]), encoding="utf-8")
    return listing


def records(out: Path, kind: str = "character") -> list[dict]:
    """Every record of ``kind`` in ``out/manifest.jsonl``, read as JSON lines, in order."""
    lines = (out / "manifest.jsonl").read_text(encoding="utf-8").splitlines()
    return [r for r in map(json.loads, filter(None, lines)) if r.get("kind") == kind]


def latest(out: Path) -> dict[str, dict]:
    """The latest character record per key."""
    return {r["key"]: r for r in records(out)}


def worker_setup(seconds: float) -> tuple[int, list[int], str | None]:
    """In a worker process, after ``seconds``: its pid, the CPUs it may run on, and JAX's
    persistent-cache folder there (a task for the executor tests)."""
    import os
    import time

    import jax

    time.sleep(seconds)
    return os.getpid(), sorted(os.sched_getaffinity(0)), jax.config.jax_compilation_cache_dir
