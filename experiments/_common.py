"""Shared pieces of the issue-5 experiments: the test problems and the final solve.

Timing, tables, ``--quick`` / ``--out`` and the machine line are in ``benchmarks/_bench.py``
(shared with the benchmarks; re-exported here as ``c.bench``). Importing this module enables
float64 (the experiments are scripts; library modules never do).
"""

from __future__ import annotations

import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import _bench as bench  # noqa: E402
import numpy as np  # noqa: E402

import jaxcalli as jc  # noqa: E402
from jaxcalli import qp  # noqa: E402
from jaxcalli.pipeline import load_sources  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
OPTIONS = jc.PlanOptions()
"""The pipeline's defaults (those of ``jaxcalli write``): layout, path options, ``w_g``."""
MACHINE = bench.machine()  # at start: the load average before the run
QUICK_CHARACTER = "一"  # the smallest built-in test character (59 waypoints): the --quick runs' input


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


def vortex_character() -> jc.Character:
    """The vortex as a one-stroke character in its 100-unit frame (laid out like any source)."""
    from jaxcalli.strokes import make_character

    pts, t = vortex_strokes()
    return make_character("vortex", [(pts, t, None)], jc.Frame(100.0, 100.0, y_down=True))


def source(name: str):
    """``"vortex"`` or a built-in character, as a source of the pipeline."""
    if name == "vortex":
        return vortex_character()
    from jaxcalli.sources import has_builtin

    if not has_builtin(name):
        raise SystemExit(f"{name} is not a built-in character (is kanjivg installed?)")
    return name


def waypoints(src, options: jc.PlanOptions = OPTIONS) -> jc.Waypoints:
    """The waypoints at the path's own times that :func:`jaxcalli.plan_character` plans for ``src``.

    The pipeline's first stage with its own loader and options (the rest of a plan, the solve and
    the check, is not needed here and costs a compilation): laid out by ``options.layout`` (none
    when it is None: a board character), path by ``options.path``.
    """
    ((_, _, ch),) = load_sources([src], options)
    board = ch if options.layout is None else jc.layout_character(ch, options.layout)
    return jc.build_waypoints(board, options.path)


def example(name: str, options: jc.PlanOptions = OPTIONS):
    """``(problem, spans, waypoints)`` of ``"vortex"`` or a built-in character: the pipeline's
    waypoints, ``w_g`` and default spans."""
    wp = waypoints(source(name), options)
    problem, spans = jc.make_problem(wp.points, wp.times, wp.weights, w_g=options.w_g)
    return problem, spans, wp


def spiral_problem(n: int, seed: int = 0):
    """A vortex subsampled to exactly ``n`` waypoints in a 1 m box, times from the hand (the pipeline's ``w_g``)."""
    pts, t = vortex_strokes(seed, samples=max(400, 4 * n))
    idx = np.linspace(0, pts.shape[0] - 1, n).round().astype(int)
    p = np.zeros((n, 3))
    p[:, :2] = pts[idx] / 100.0
    times = t[idx]
    times = times / times[-1] * (0.5 * n)  # about 0.5 s a segment
    return jc.make_problem(p, times, w_g=OPTIONS.w_g)


def final_solve(problem, spans: int):
    """The minimum-jerk solve by the banded solver (as plan_batch does): O(n), unlike the dense
    KKT LU, which dominates at thousands of control points."""
    return qp.solve(problem, spans, solver="banded")


def write(out: Path, name: str, text: str) -> Path:
    """Write the table ``name`` into the folder ``out``."""
    return bench.write_text(out / name, text)
