"""Handwriting pad latency: how long after the click the plan and the ink come back.

Each option set runs in a fresh process with a real pad server (uvicorn on 127.0.0.1) and an HTTP
client, as the page uses it. The characters are built-in KanjiVG strokes written the way the page
records them (1000-unit pad, a sample every 8 units at 120 Hz, 0.3 s between strokes, pen
pressure). Measured per option set:

* ``cold``: the first plan in the process (JAX traces and compiles for this problem size);
* ``warm``: the same strokes again under another name (not the server's cache: planned again);
* the other characters: new problem sizes, so JAX compiles again (the planner's compiled
  programs are keyed by array shapes);
* ``ink``: the simulated flight of the first plan (cold) and of the warm one.

Times are the server's own (``seconds`` in the answers) and from request to answer.

Usage: ``python benchmarks/bench_pad.py [--quick]`` (quick: one character, path times, 0.3 m box,
a few seconds after start-up; it prints the table and writes nothing).
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

CHARACTERS = "永光書"
MODES = {"path": {"resegment": False}, "resegment": {"resegment": True}}


def pad_strokes(char: str) -> list[dict]:
    """``char``'s KanjiVG strokes as the pad records them (see the module doc)."""
    import numpy as np

    from jaxcalli.sources import builtin_character

    out, t0 = [], 0.0
    for s in builtin_character(char).strokes:
        p = s.points * 1000 / 109
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        n = max(2, int(arc[-1] / 8))
        u = np.linspace(0, arc[-1], n)
        q = np.stack([np.interp(u, arc, p[:, 0]), np.interp(u, arc, p[:, 1])], 1)
        t = t0 + np.arange(n) / 120
        t0 = t[-1] + 0.3
        out.append(
            {
                "points": q.round(2).tolist(),
                "t": t.tolist(),
                "pointer": "pen",
                "pressure": (0.5 + 0.3 * np.sin(np.linspace(0, 3, n))).round(3).tolist(),
            }
        )
    return out


def worker(mode: str, chars: str, box: float) -> None:
    """One option set in this process; prints one JSON line per measurement."""
    import jax

    jax.config.update("jax_enable_x64", True)
    import httpx

    from jaxcalli.options import PlanOptions
    from jaxcalli.pad.server import TOKEN_HEADER, PadServer
    from jaxcalli.pad.service import PadService

    options = {"box": box, **MODES[mode]}
    srv = PadServer(PadService(Path("/nonexistent-bench-pad"), PlanOptions()), "127.0.0.1", 0).start()
    frame = {"width": 1000, "height": 1000, "y_down": True}
    with httpx.Client(base_url=srv.base_url, headers={TOKEN_HEADER: srv.token}, timeout=600) as c:

        def post(path, body):
            t0 = time.perf_counter()
            r = c.post(path, json=body)
            r.raise_for_status()
            return r.json(), time.perf_counter() - t0

        jobs = [(chars[0], "cold"), (chars[0], "warm")] + [(ch, "new size") for ch in chars[1:]]
        for i, (ch, label) in enumerate(jobs):
            strokes = pad_strokes(ch)
            body = {"characters": [{"name": f"c{i}", "strokes": strokes, "frame": frame}], "options": options}
            plan, trip = post("/api/plan", body)
            row = {
                "mode": mode,
                "char": ch,
                "label": label,
                "strokes": len(strokes),
                "points": sum(len(s["t"]) for s in strokes),
                "plan_s": plan["seconds"]["plan"],
                "answer_s": plan["seconds"]["answer"],
                "trip_s": trip,
                "duration_s": plan["plans"][0]["summary"]["duration_s"],
            }
            if label in ("cold", "warm"):
                ink, ink_trip = post("/api/ink", {"id": plan["id"]})
                row.update(fly_s=ink["seconds"]["fly"], ink_trip_s=ink_trip)
            print(json.dumps(row), flush=True)
    srv.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one character, path times, 0.3 m box")
    parser.add_argument("--out", default=None, help="the table (default benchmarks/results/pad.md; --quick: not written)")
    parser.add_argument("--worker", choices=sorted(MODES), help=argparse.SUPPRESS)
    parser.add_argument("--chars", default=CHARACTERS, help=argparse.SUPPRESS)
    parser.add_argument("--box", type=float, default=1.0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        return worker(args.worker, args.chars, args.box)
    runs = [("path", CHARACTERS[0], 0.3)] if args.quick else [(m, CHARACTERS, 1.0) for m in MODES]
    rows = []
    for mode, chars, box in runs:
        cmd = [sys.executable, __file__, "--worker", mode, "--chars", chars, "--box", str(box)]
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            sys.exit(f"worker {mode} failed:\n{done.stderr[-2000:]}")
        rows += [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]
    lines = [
        "# Handwriting pad: seconds from request to answer",
        "",
        f"`python {' '.join(sys.argv)}` on {platform.processor() or platform.machine()} "
        f"({platform.python_version()}); a fresh process per option set, box {runs[0][2]:g} m, default writing speed. "
        "plan s: the pipeline on the server; answer s: sampling and JSON; trip s: request to answer over HTTP; "
        "ink: the simulated flight (server s / trip s). Wall-clock times on a shared machine: compare rows, not runs.",
        "",
        "| times | character | strokes | points | run | plan s | answer s | trip s | ink s (trip) | flight s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ink = f"{r['fly_s']:.2f} ({r['ink_trip_s']:.2f})" if "fly_s" in r else "—"
        lines.append(
            f"| {'re-segmented' if r['mode'] == 'resegment' else 'path times'} | {r['char']} | {r['strokes']} "
            f"| {r['points']} | {r['label']} | {r['plan_s']:.2f} | {r['answer_s']:.2f} | {r['trip_s']:.2f} "
            f"| {ink} | {r['duration_s']:.1f} |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    out = args.out or (None if args.quick else "benchmarks/results/pad.md")
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(text, encoding="utf-8")
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
