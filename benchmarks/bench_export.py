"""Benchmark: the exports of whole characters, and the Crazyflie refit's figures and timings.

For each trajectory: the default Crazyflie export (the firmware's limits: parts of at most 31
pieces; the parts, their largest deviation as the firmware evaluates them in float32, and the
wall time of the whole export with its read-back checks), spans (= exact cubic pieces), the
compressed size of the exact pieces,
the refit at ``--max-pieces`` (deviation or refusal, wall time including the search for the
smallest N when it refuses), the smallest N that meets ``--tolerance-mm`` and its deviation and
time, ``--split-strokes`` (parts, worst deviation, time), and the time of the setpoint (100 Hz)
and Skybrush exports with their read-back checks.

    python benchmarks/bench_export.py                  # plans 一马当先 and 光 first (about 40 s)
    python benchmarks/bench_export.py out/*.trajectory.json
    python benchmarks/bench_export.py --quick          # a small two-stroke plan, seconds (table under results/quick/)
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import tempfile
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import _bench  # noqa: E402
import numpy as np  # noqa: E402

import jaxcalli as jc  # noqa: E402
from jaxcalli.export import ExportOptions, ToleranceError, build_exports, crazyflie_stats, spline_pieces  # noqa: E402
from jaxcalli.export.pieces import window  # noqa: E402
from jaxcalli.export.refit import refit  # noqa: E402
from jaxcalli.export.split import stroke_windows  # noqa: E402

CHARACTERS = "一马当先光"
RESULTS = Path(__file__).parent / "results" / "export.md"


def _quiet(_message: str) -> None:
    pass


def _trajectories(args) -> list[tuple[str, object]]:
    if args.quick:
        p = np.array(
            [
                (0.1, 0.1, 0.05),
                (0.1, 0.1, -0.005),
                (0.3, 0.15, -0.005),
                (0.3, 0.15, 0.05),
                (0.2, 0.4, 0.05),
                (0.2, 0.4, -0.005),
                (0.4, 0.35, -0.005),
                (0.4, 0.35, 0.05),
            ]
        )
        t = np.array([0.0, 1.5, 4.0, 5.0, 7.0, 8.0, 10.5, 11.5])
        return [("two strokes", jc.plan_waypoints(p, t, pen_down=p[:, 2] < 0, spans=60))]
    if args.files:
        return [(Path(f).name.split(".")[0], jc.read_trajectory(f)) for f in args.files]
    from jaxcalli.cli import main

    folder = Path(tempfile.mkdtemp(prefix="bench-export-"))
    if main(["write", CHARACTERS, "--no-plot", "-q", "--out", str(folder)]) != 0:
        sys.exit(f"planning {CHARACTERS} failed")
    return [(c, jc.read_trajectory(folder / f"{c}.trajectory.json")) for c in CHARACTERS]


def _timed(fn):
    return _bench.once(fn)


def _refit_row(traj, max_pieces: int, tolerance: float) -> dict:
    reference = spline_pieces(traj)
    row = {}
    try:
        result, seconds = _timed(lambda: refit(reference, traj.board_z, max_pieces, tolerance))
        row["at_n"] = f"{result.max_deviation * 1e3:.4f} mm"
        row["at_n_s"], row["smallest"] = seconds, f"(meets at {max_pieces})"
        smallest = None
    except ToleranceError as err:
        row["at_n"] = f"refused: {err.deviation * 1e3:.2f} mm"
        smallest, row["smallest"] = err.smallest, "none <= 255"
        _, row["at_n_s"] = _timed(lambda: _refusal(reference, traj.board_z, max_pieces, tolerance))
    if smallest is not None:
        best, best_s = _timed(lambda: refit(reference, traj.board_z, smallest, tolerance))
        row["smallest"] = f"{smallest} ({best.max_deviation * 1e3:.3f} mm, {best_s:.2f} s)"
    windows = stroke_windows(reference, traj.board_z)

    def split():
        return [refit(window(reference, a, b), traj.board_z, max_pieces, tolerance) for a, b in windows]

    try:
        parts, row["split_s"] = _timed(split)
    except ToleranceError as err:
        row["split"], row["split_s"] = f"refused: a part needs {err.smallest}", math.nan
        return row
    row["split"] = (
        f"{len(parts)} part{'s' if len(parts) > 1 else ''}, <= {max(p.pieces.count for p in parts)} "
        f"pieces, {max(p.max_deviation for p in parts) * 1e3:.4f} mm"
    )
    return row


def _default_row(traj, name: str) -> dict:
    """The default Crazyflie export: parts, worst float32 deviation, wall time."""
    import re

    said: list[str] = []
    files, seconds = _timed(lambda: build_exports([traj], [name], ExportOptions(), said.append))
    found = re.findall(r"as the firmware evaluates it: ([0-9.e-]+) (mm|m)\)", "\n".join(said))
    worst = max(float(value) * (1.0 if unit == "mm" else 1e3) for value, unit in found)
    parts = sum(1 for f in files if f.endswith(".csv"))
    return {"default": f"{parts} part{'s' if parts > 1 else ''}, {worst:.4f} mm", "default_s": seconds}


def _refusal(reference, board_z, max_pieces, tolerance):
    try:
        refit(reference, board_z, max_pieces, tolerance)
    except ToleranceError:
        pass


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="*", help=f"trajectory files (default: plan {CHARACTERS})")
    _bench.add_output_args(parser, RESULTS, "a small two-stroke plan only")
    parser.add_argument("--max-pieces", type=int, default=31)
    parser.add_argument("--tolerance-mm", type=float, default=2.0)
    args = parser.parse_args()
    rows = []
    for name, traj in _trajectories(args):
        stats = crazyflie_stats(spline_pieces(traj))
        row = {
            "name": name,
            "duration": traj.duration,
            "spans": traj.spans,
            "strokes": len(traj.pen),
            "compressed": stats.compressed_bytes,
        }
        row.update(_default_row(traj, name))
        row.update(_refit_row(traj, args.max_pieces, args.tolerance_mm * 1e-3))
        _, row["setpoints_s"] = _timed(lambda: build_exports([traj], [name], ExportOptions(formats=("setpoints",)), _quiet))
        _, row["skyc_s"] = _timed(lambda: build_exports([traj], [name], ExportOptions(formats=("skyc",)), _quiet))
        rows.append(row)
    n, tol = args.max_pieces, args.tolerance_mm
    lines = [
        f"# Exports: Crazyflie by default (parts that the firmware takes) and refit in one part of {n}, --tolerance-mm {tol:g}",
        "",
        f"`python {' '.join(sys.argv)}` on {platform.processor() or platform.machine()}, "
        f"{platform.python_version()}, numpy {np.__version__}. Times are wall seconds of one run "
        "(a refusal's time includes the search for the smallest N).",
        "",
        f"| trajectory | duration s | spans (exact pieces) | strokes | default export: parts of <= 31, float32 deviation "
        f"| its time s | exact compressed B | one part of {n} | time s "
        f"| smallest N (deviation, time) | --split-strokes | split time s | setpoints s | skyc s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['name']} | {r['duration']:.1f} | {r['spans']} | {r['strokes']} | {r['default']} | {r['default_s']:.2f} "
            f"| {r['compressed']:,} | {r['at_n']} "
            f"| {r['at_n_s']:.2f} | {r['smallest']} | {r['split']} | {r['split_s']:.2f} | {r['setpoints_s']:.2f} "
            f"| {r['skyc_s']:.2f} |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    _bench.write_text(_bench.output_path(args, RESULTS), text)


if __name__ == "__main__":
    main()
