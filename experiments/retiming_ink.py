"""Does re-timing improve the ink? The plans of ``jaxcalli write``, with the tracking term, flown (issue 22, item 2).

    python experiments/retiming_ink.py [--chars 光,成,一马当先] [--weights 0,10,30]
        [--free 0:1e-4,10:2e-4,30:4e-4] [--quick] [--out DIR]

Each group of ``--chars`` is planned as ``jaxcalli write GROUP`` plans it (一马当先: four UAVs, one
batched call): at the path's own times (``--no-resegment``); re-segmented with the total time kept
at each tracking weight ``w`` of ``--weights`` (``TimingOptions(tracking_weight=w)``, ``jaxcalli
write --tracking-weight w``: the term ``w P`` in the minimum-jerk QP, :mod:`jaxcalli.qp.tip`, whose
optimal value the re-timing minimises; 0: the QP without it); re-segmented with free total time
(``--free-time``) at each pair ``w:k_T`` of ``--free`` (weight and time cost). Every plan has the
default width profile; all are flown in one batched simulation (default ``FlightOptions``, seed 0).
Writes ``retiming_ink.md``: per plan duration, IoU, RMS position and tip error in contact, planning
time (first plan of its kind, compilation included, and the same plan again, warm) and the
targets of issue 22 it misses; then per timing the worst character, and the spread of one plan
flown at other places of the batch (the motion-capture noise differs by place).
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import NamedTuple

import _common as c
import jax

import jaxcalli as jc
from jaxcalli.limits import MAX_FLIGHT_SAMPLES
from jaxcalli.sim import FlightOptions, fly_trajectories_full

FLIGHT = FlightOptions(figures=False)
PROBES = 3  # extra flights of the first plan, at other places in the batch: the mocap noise's own spread
QUICK = f"--chars {c.QUICK_CHARACTER} --weights 10 --free 10:2e-4"


class Row(NamedTuple):
    """One plan of one character: its group, label, timing options (None: path times) and trajectory."""

    char: str
    label: str
    timing: jc.TimingOptions | None
    trajectory: jc.Trajectory
    cold_s: float
    warm_s: float
    group: int


def timings(weights: list[float], free: list[tuple[float, float]]) -> list[tuple[str, jc.TimingOptions | None]]:
    """``(label, TimingOptions or None)`` of every plan of a character (``free``: ``(w, k_T)`` pairs)."""
    out: list[tuple[str, jc.TimingOptions | None]] = [("path's own times (--no-resegment)", None)]
    out += [(f"total time kept, w = {w:g}", jc.TimingOptions(tracking_weight=w)) for w in weights]
    out += [(f"free time, k_T = {k:g}, w = {w:g}", jc.TimingOptions(mode="free", k_T=k, tracking_weight=w)) for w, k in free]
    return out


def plan_all(groups: list[str], plans) -> list[Row]:
    """Every group planned with every timing, cold then warm (one ``plan_characters`` call each)."""
    rows = []
    for g, group in enumerate(groups):
        for label, timing in plans:
            options = c.OPTIONS.replace(timing=timing)
            t0 = time.perf_counter()
            jc.plan_characters(list(group), options)
            t1 = time.perf_counter()
            trajs = [p.trajectory for p in jc.plan_characters(list(group), options)]
            t2 = time.perf_counter()
            rows += [Row(ch, label, timing, tr, t1 - t0, t2 - t1, g) for ch, tr in zip(group, trajs)]
            print(f"{group} {label}: {t1 - t0:.0f} s cold, {t2 - t1:.1f} s warm", flush=True)
    return rows


def fly(rows: list[Row]) -> list[dict]:
    """The flight metrics of every row: batched flights, as many plans per batch as the limit allows."""
    steps = (max(r.trajectory.duration for r in rows) + FLIGHT.hover_before_s + FLIGHT.hover_after_s + 1) * FLIGHT.rate_hz
    per = max(1, int(MAX_FLIGHT_SAMPLES // steps))
    out = []
    for i in range(0, len(rows), per):
        chunk = rows[i : i + per]
        names = [f"p{i + k}" for k in range(len(chunk))]
        out += [r.metrics for r in fly_trajectories_full([r.trajectory for r in chunk], None, FLIGHT, names=names)]
    return out


def misses(row: Row, m: dict, ref: tuple[float, float, float]) -> list[str]:
    """The targets of issue 22 that a plan misses (``ref``: IoU, RMS, duration of ``--no-resegment``)."""
    iou, rms, dur = m["ink_iou"], m["rms_position_error_contact_mm"], row.trajectory.duration
    if row.timing is None:
        return []
    if row.timing.mode == "free":
        out = [f"IoU {iou:.3f} < 0.85"] * (iou < 0.85) + [f"RMS {rms:.2f} > 4 mm"] * (rms > 4.0)
        short = 1.0 - dur / ref[2]
        return out + [f"{100 * short:.0f} % shorter < 25 %"] * (short < 0.25)
    out = [f"IoU {iou:.3f} < 0.9"] * (iou < 0.9) + [f"RMS {rms:.2f} > 3 mm"] * (rms > 3.0)
    out += [f"IoU < --no-resegment ({ref[0]:.3f})"] * (iou < ref[0])
    return out + [f"RMS > --no-resegment ({ref[1]:.2f})"] * (rms > ref[1])


def tables(rows: list[Row], metrics: list[dict]) -> tuple[list[list], list[list]]:
    """The per-plan rows and the per-timing summary (worst character, misses) of the tables."""
    refs = {
        r.char: (m["ink_iou"], m["rms_position_error_contact_mm"], r.trajectory.duration)
        for r, m in zip(rows, metrics)
        if r.timing is None
    }
    out, worst = [], {}
    for r, m in zip(rows, metrics):
        miss = misses(r, m, refs[r.char])
        size = sum(q.group == r.group and q.label == r.label for q in rows)
        together = f" ({size} together)" if size > 1 else ""
        cold, warm = f"{r.cold_s:.0f}{together}", f"{r.warm_s:.1f}{together}"
        out.append(
            [r.char, r.label, f"{r.trajectory.duration:.1f}", f"{m['ink_iou']:.3f}", f"{m['rms_position_error_contact_mm']:.2f}",
             f"{m['rms_tip_error_contact_mm']:.2f}", cold, warm, "; ".join(miss) or "-"]
        )  # fmt: skip
        w = worst.setdefault(r.label, [1.0, 0.0, 0.0, 0])
        w[0], w[1] = min(w[0], m["ink_iou"]), max(w[1], m["rms_position_error_contact_mm"])
        w[2], w[3] = max(w[2], r.trajectory.duration / refs[r.char][2]), w[3] + len(miss)
    summary = [[label, f"{a:.3f}", f"{b:.2f}", f"{d:.2f}", n] for label, (a, b, d, n) in worst.items()]
    return out, summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chars", default="光,成,一马当先", help="groups of characters, comma-separated")
    ap.add_argument("--weights", default="0,10,30", help="tracking weights, total time kept")
    ap.add_argument("--free", default="0:1e-4,10:2e-4,30:4e-4", help="free time: w:k_T pairs")
    c.bench.add_output_args(ap, c.RESULTS, QUICK)
    args = ap.parse_args(argv)
    if args.quick:
        args.chars, args.weights, args.free = c.QUICK_CHARACTER, "10", "10:2e-4"
    weights = [float(x) for x in args.weights.split(",") if x]
    free = [(float(w), float(k)) for w, k in (p.split(":") for p in args.free.split(",") if p)]
    rows = plan_all(args.chars.split(","), timings(weights, free))
    t0 = time.perf_counter()
    metrics = fly(rows + [rows[0]] * PROBES)
    fly_s = time.perf_counter() - t0
    per_plan, summary = tables(rows, metrics[: len(rows)])
    same = [metrics[0]] + metrics[len(rows) :]
    iou, rms = ([m[k] for m in same] for k in ("ink_iou", "rms_position_error_contact_mm"))
    command = f"--chars {args.chars} --weights {args.weights} --free {args.free}"
    text = f"""# Re-timing and the ink (issue 22)

Produced by `nice -n 10 python experiments/retiming_ink.py {command}` ({jax.devices()[0].platform}; {c.MACHINE}),
one run. Default `PlanOptions` but the timing (`w`: `TimingOptions.tracking_weight`, the tracking term over the
pen-down segments in the minimum-jerk QP; `k_T`: the time cost of `--free-time`); groups of characters planned together as `jaxcalli
write` does; all plans flown with the default `FlightOptions`, seed 0 ({fly_s:.0f} s of flight simulation).
RMS: the position error while writing (in contact), mm. Planning: wall clock on a shared machine, the first
plan of a kind (compilation included) and the same plan again (warm); a group's time is its batched call.
Targets (issue 22): total time kept IoU >= 0.9, RMS <= 3 mm and at least as good as `--no-resegment`;
free time IoU >= 0.85, RMS <= 4 mm and >= 25 % shorter than the default (the path's total time).

{c.bench.table(["char", "plan", "duration (s)", "IoU", "RMS pos contact (mm)", "RMS tip xy contact (mm)", "planning cold (s)", "planning warm (s)", "misses"], per_plan)}

Per plan, over the characters: the worst IoU, the worst RMS, the longest duration against the path's, and the
number of targets missed.

{c.bench.table(["plan", "worst IoU", "worst RMS (mm)", "duration / path's", "misses"], summary)}

Noise floor: the first plan ({rows[0].char}, {rows[0].label}) flown {1 + PROBES} times, at different places in the
batch (each its own motion-capture noise): IoU {min(iou):.3f}-{max(iou):.3f}, RMS {min(rms):.2f}-{max(rms):.2f} mm.
"""
    c.write(c.bench.output_path(args, c.RESULTS), "retiming_ink.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
