"""Shared pieces of the issue-5 experiments: test paths, timing, Markdown tables.

Importing this module enables float64 (the experiments are scripts; library modules never do).
"""

from __future__ import annotations

import functools
import platform
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxcalli import planner  # noqa: E402
from jaxcalli.layout import layout_character  # noqa: E402
from jaxcalli.path import build_waypoints  # noqa: E402
from jaxcalli.sources import builtin_character, has_builtin  # noqa: E402
from jaxcalli.strokes import make_character  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
W_G_WRITING = 1e-4  # the CLI's jerk weight for writing (jaxcalli.cli.DEFAULT_W_G_WRITING)


def vortex_strokes(seed: int = 0, turns: float = 3.0, samples: int = 400):
    """A hand-drawn vortex: an Archimedean spiral drawn at a human pace, with jitter.

    Returns ``(points (K, 2) in a 100-unit frame, y down; t (K,) s)``: the pen speeds up along the
    spiral and slows in the last turn, the tablet samples at jittered instants, the hand wobbles
    by about 0.4 % of the size.
    """
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, samples)
    theta = 2 * np.pi * turns * s
    r = 45.0 * s
    pts = np.stack([50 + r * np.cos(theta), 50 + r * np.sin(theta)], axis=1)
    pts += rng.normal(scale=0.4, size=pts.shape)
    speed = 0.6 + 0.8 * np.sin(np.pi * s) + 0.1 * rng.standard_normal(samples)  # arbitrary units
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    dt = seg / np.clip(speed[1:], 0.2, None) * 0.01 * rng.uniform(0.8, 1.2, samples - 1)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    return pts, t


def vortex_character():
    from jaxcalli.strokes import Frame

    pts, t = vortex_strokes()
    return make_character("vortex", [(pts, t, None)], Frame(100.0, 100.0, y_down=True))


def character_waypoints(ch):
    """Waypoints of a character through the library's pipeline (default layout and path)."""
    return build_waypoints(layout_character(ch))


def example(name: str):
    """``(problem, spans, waypoints)`` of ``"vortex"`` or a built-in character, with the CLI's ``w_g``."""
    if name == "vortex":
        ch = vortex_character()
    else:
        if not has_builtin(name):
            raise SystemExit(f"{name} is not a built-in character (is kanjivg installed?)")
        ch = builtin_character(name)
    wp = character_waypoints(ch)
    problem, spans = planner.make_problem(wp.points, wp.times, wp.weights, w_g=W_G_WRITING)
    return problem, spans, wp


def spiral_problem(n: int, seed: int = 0):
    """A vortex subsampled to exactly ``n`` waypoints in a 1 m box, times from the hand (``w_g`` of the CLI)."""
    pts, t = vortex_strokes(seed, samples=max(400, 4 * n))
    idx = np.linspace(0, pts.shape[0] - 1, n).round().astype(int)
    p = np.zeros((n, 3))
    p[:, :2] = pts[idx] / 100.0
    times = t[idx]
    times = times / times[-1] * (0.5 * n)  # about 0.5 s a segment
    return planner.make_problem(p, times, w_g=W_G_WRITING)


@functools.lru_cache(maxsize=None)
def _final_solver(spans: int):
    from jaxcalli import banded

    tables = banded.spline_tables(spans)
    return jax.jit(lambda problem: banded.solve_banded(banded.banded_qp(problem, tables)))


def final_solve(problem, spans: int):
    """The minimum-jerk solve by the banded backend (as plan_batch does): O(n), unlike the
    planner's dense KKT LU, which dominates at thousands of control points."""
    return _final_solver(spans)(problem)


def bench(fn, *args, repeats: int = 20, min_time: float = 0.0):
    """``(best, median)`` warm wall time in seconds of ``fn(*args)`` (blocked on the result)."""
    jax.block_until_ready(fn(*args))
    times = []
    start = time.perf_counter()
    while len(times) < repeats or time.perf_counter() - start < min_time:
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return float(np.min(times)), float(np.median(times))


def cold(fn, *args):
    """Seconds of the first call (compilation included)."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    return time.perf_counter() - t0


def machine() -> str:
    import os

    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
            f"jax {jax.__version__}, load average {os.getloadavg()[0]:.1f} at start")


def table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out)


def write(name: str, text: str) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / name
    path.write_text(text, encoding="utf-8")
    print(f"wrote {path}")
    return path
