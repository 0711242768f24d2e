"""Measure issue 6's flight targets and write experiments/results/flight_targets.md plus figures.

    python experiments/flight_targets.py [--out experiments/results] [--no-peer] [--quick]

Plans 光, 成, 一, 先 as ``jaxcalli write`` does (``jaxcalli.plan_character`` with the default
``PlanOptions``: layout, path options, jerk weight, re-segmentation), flies 光 and 成 under several
models (the paper's outer loop exactly, the defaults, and one-at-a-time changes for the error
budget), flies the same plans in the rotorpy peer where it is installed, times four UAVs x 60 s at
200 Hz in one vmap-ed call, and writes the figures of the four-UAV flight with the default options.
"""

from __future__ import annotations

import argparse
import platform
import sys

import _common as c
import jax
import numpy as np

import jaxcalli as jc
from jaxcalli.sim import PAPER_LOOP, FlightOptions, fly_references, fly_trajectories_full, sim_params
from jaxcalli.sim.brush import footprint_width, normal_force
from jaxcalli.sim.flight import reference_from_trajectory
from jaxcalli.sim.ink import board_grid, render_path, render_polylines
from jaxcalli.sim.metrics import nominal_width, tracking_metrics
from jaxcalli.sim.simulate import Reference, simulate_batch

D = FlightOptions()  # the defaults: paper loop + brush feedforwards + latency prediction
SCENARIOS = [
    ("A. paper loop exactly, nominal model", PAPER_LOOP),
    (
        "B. paper loop, no ground effect, no friction, ideal mocap (the brush still touches)",
        PAPER_LOOP._replace(ground_effect=False, brush_friction=False, mocap_noise_mm=0.0, mocap_latency_ms=0.0),
    ),
    ("C. paper loop + brush normal-force feedforward", PAPER_LOOP._replace(contact_feedforward=True)),
    ("D. **defaults**: C + friction feedforward + latency prediction, nominal model", D),
    ("E. D without mocap noise and latency", D._replace(mocap_noise_mm=0.0, mocap_latency_ms=0.0)),
    ("F. D without ground effect", D._replace(ground_effect=False)),
    ("G. D + tilt compensation", D._replace(tilt_compensation=True)),
    ("H. D + gusts 0.1 m/s^2", D._replace(gust_std=0.1)),
]
TARGET = "D. **defaults**: C + friction feedforward + latency prediction, nominal model"


def plan(ch: str, timing: jc.TimingOptions | None = jc.TimingOptions()) -> jc.Trajectory:
    """Plan as `jaxcalli write` does: re-segmented with the total time kept, unless ``timing`` is None."""
    return jc.plan_character(ch, c.OPTIONS.replace(timing=timing)).trajectory


def fmt(x, nd=2):
    return f"{x:.{nd}f}" if isinstance(x, float) else str(x)


def verdict(m):
    met = (
        m["rms_position_error_contact_mm"] <= 5.0,
        m["ink_iou"] >= 0.8,
        m["stray_ink_transit_mm2"] == 0.0,
        m["bearing_faults"] == 0,
    )
    names = ["RMS", "IoU", "transit stray", "faults"]
    return "all" if all(met) else "missed: " + ", ".join(n for n, ok in zip(names, met) if not ok)


def row(label, m):
    xyz = "/".join(f"{v:.1f}" for v in m["rms_position_error_contact_xyz_mm"])
    return (
        f"| {label} | {m['name']} | {fmt(m['rms_position_error_contact_mm'])} | {fmt(m['max_position_error_contact_mm'], 1)} | {xyz} | "
        f"{fmt(m['mean_z_error_contact_mm'])} | {fmt(m['rms_tip_error_contact_mm'])} | {fmt(m['ink_iou'], 3)} | {fmt(m['missing_ink_fraction'], 3)} | "
        f"{fmt(m['stray_ink_transit_mm2'], 0)} | {fmt(m['stray_ink_mm2'], 0)} ({fmt(m['reference_stray_ink_mm2'], 0)}) | {fmt(m['stray_ink_beyond_reference_mm2'], 0)} | "
        f"{m['bearing_faults']} | {verdict(m)} |"
    )


HEADER = (
    "| model | char | RMS pos contact (mm) | max pos contact (mm) | RMS x/y/z contact (mm) | mean z err contact (mm) | RMS tip xy contact (mm) | IoU | missing | "
    "stray from transits (mm^2) | stray, issue definition (reference's own) (mm^2) | stray beyond reference ink (mm^2) | faults | targets |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def plan_ceiling(traj):
    """IoU of the plan itself: the planned tip path drawn with the brush model at the planned descent."""
    p = np.asarray(traj.position(np.linspace(0.0, traj.duration, int(traj.duration * 200) + 1)))
    params = sim_params(D)
    planned = p[:, 2] <= traj.board_z
    strokes = [np.asarray(s, float) for s in traj.strokes]
    _, w_nom = nominal_width(p[:, 2] - traj.board_z, planned, params)
    grid = board_grid(strokes + [p[planned, :2]])
    ref = render_polylines(strokes, w_nom, grid)
    w = np.asarray(footprint_width(normal_force(traj.board_z - p[:, 2], params.brush), params.brush))
    ink = render_path(p[:, :2], w, grid)
    d = traj.board_z - p[planned, 2]
    return np.count_nonzero(ink & ref) / np.count_nonzero(ink | ref), np.percentile(d, [5, 50, 95]) * 1e3


def free_air(trajs):
    """jaxcalli's vehicle in free air (no board, brush or ground effect, true state): the peer's conditions."""
    opt = D._replace(
        ground_effect=False,
        brush_friction=False,
        mocap_noise_mm=0.0,
        mocap_latency_ms=0.0,
        contact_feedforward=False,
        friction_feedforward=False,
    )
    params = sim_params(opt)
    refs = []
    for tr in trajs:
        _, p, v, a = reference_from_trajectory(tr, opt)
        refs.append((p - [0, 0, tr.board_z], v, a))
    flights = fly_references(refs, params._replace(board_z=-10.0))
    out = []
    for (p, _, _), f in zip(refs, flights):
        ideal = params._replace(sensing=params.sensing._replace(use_truth=1.0))
        out.append(tracking_metrics(f, p, np.ones(p.shape[0], bool), ideal))
    return out


def timing(trajs, repeats: int = 5, seconds: float = 60.0):
    """Warm and first-call time of simulate_batch for 4 UAVs x ``seconds`` s at 200 Hz."""
    params = sim_params(D)
    n = int(seconds * 200) + 1
    refs = []
    for tr in trajs:
        t = np.minimum(np.arange(n) / 200.0, tr.duration)
        inside = (np.arange(n) / 200.0 <= tr.duration).astype(float)[:, None]
        refs.append((tr.position(t), tr.velocity(t) * inside, tr.acceleration(t) * inside))
    ref = Reference(*(jax.numpy.asarray(np.stack([r[i] for r in refs])) for i in range(3)))
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.key(0), i))(jax.numpy.arange(len(trajs)))
    first = c.bench.first_call(simulate_batch, ref, params, keys)
    warm = c.bench.measure(simulate_batch, ref, params, keys, repeats=repeats, warmup=0)
    _, with_transfer = c.bench.once(fly_references, refs, params)
    return first, warm.median, warm.best, with_transfer, n


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-peer", action="store_true", help="skip the rotorpy rows")
    c.bench.add_output_args(
        ap, c.RESULTS, f"{c.QUICK_CHARACTER} alone, models A and D, no free-time row, a 2 s speed test, no peer"
    )
    args = ap.parse_args(argv)
    out = c.bench.output_path(args, c.RESULTS)
    fig_dir = out / "flight"
    chars, flown, free_time = ["光", "成", "一", "先"], ["光", "成"], ["光", "成"]
    scenarios, speed_seconds, repeats = SCENARIOS, 60.0, 5
    if args.quick:
        chars, flown, free_time = [c.QUICK_CHARACTER], [c.QUICK_CHARACTER], []
        scenarios, speed_seconds, repeats, args.no_peer = [SCENARIOS[0], SCENARIOS[3]], 2.0, 1, True
    trajs = {ch: plan(ch) for ch in chars}
    pair = [trajs[ch] for ch in flown]

    rows = []
    for label, opt in scenarios:
        for r in fly_trajectories_full(pair, None, opt):
            rows.append((label, r.metrics))
    slow = [plan(ch, timing=None) for ch in flown]
    slow_rows = [("D, plans at the path's own times (`--no-resegment`)", r.metrics) for r in fly_trajectories_full(slow, None, D)]
    if free_time:
        free = [plan(ch, timing=jc.TimingOptions(mode="free")) for ch in free_time]
        slow_rows += [
            ("D, plans re-segmented with free total time (`--free-time`)", r.metrics)
            for r in fly_trajectories_full(free, None, D)
        ]
    ceilings = [plan_ceiling(tr) for tr in pair + slow]

    peer_note, peer = "", None
    if args.no_peer:
        peer_note = "rotorpy rows skipped (--no-peer)." if not args.quick else "rotorpy rows skipped (--quick)."
    else:
        try:
            import rotorpy  # noqa: F401
        except ImportError:
            peer_note = "rotorpy is not installed (`pip install 'jaxcalli[peers]'`): the peer rows are skipped."
        else:
            from jaxcalli.sim.peer_rotorpy import fly_rotorpy, peer_metrics

            peer, peer_s = c.bench.once(lambda: [peer_metrics(fly_rotorpy(tr, rate_hz=100.0)) for tr in pair])
    air = free_air(pair)

    first, warm, best, with_transfer, n = timing([trajs[ch] for ch in chars], repeats, speed_seconds)
    _, t_full = c.bench.once(fly_trajectories_full, [trajs[ch] for ch in chars], fig_dir, D)
    fly_trajectories_full([trajs[ch] for ch in chars], fig_dir / "paper_loop", PAPER_LOOP)

    L = ["# Flight targets (issue 6)\n"]
    L.append(
        f"Produced by `python experiments/flight_targets.py` on {platform.machine()} CPU, {jax.device_count()} JAX device(s) "
        f"({jax.devices()[0].platform}), jax {jax.__version__}, Python {sys.version.split()[0]}. "
        "Simulation at 200 Hz, mocap 100 Hz with 0.2 mm noise and 10 ms latency (nominal), ground effect and brush friction on, seed 0. "
        "Plans exactly as `jaxcalli write` makes them (`jaxcalli.plan_character`, default layout and `PathOptions`: writing 0.1 m/s, "
        f"press 10 mm, lift 8 cm, w_g = {c.OPTIONS.w_g:g}, waypoint times re-segmented with the total time kept) "
        "for 1 m characters. "
        "This is simulation: the published aerial writing reached 2.9 cm RMS and IoU 0.59 in real flight.\n"
    )
    L.append(
        "Targets: RMS position error in contact <= 5 mm; ink IoU >= 0.8; no stray ink from transits; no bearing fault. "
        "The target row is D (the defaults of `FlightOptions`).\n"
    )
    L.append(HEADER)
    for label, m in rows + slow_rows:
        L.append(row(label, m))
    L.append("")
    L.append(
        "Error columns are of the UAV against its reference (the planned tip plus the brush length along z), over the samples where the "
        "plan has the brush on the board; the tip column is the bristle tip against the planned tip in the board plane (it adds the brush "
        "length times the tilt). IoU is against the input strokes drawn with the same brush at the nominal press (the median planned "
        "descent). Stray ink as the issue defines it is ink farther than 5 mm from every input stroke (its centre line); the brush's "
        "nominal footprint is about 14.5 mm wide, so the reference rendering itself has the area in brackets farther than 5 mm from the "
        "centre lines: that much is the floor of the issue-definition column for a perfect flight. 'From transits' is the part laid while "
        "the plan has the brush up. Rows B, C and E-H change one thing each (error budget). A, B, C are the paper's outer loop with "
        "nothing added; D-H add, through the reference acceleration a_r only, the brush's known force on the board during planned "
        "contact, and bring the mocap estimate forward by its latency (gains and poles are the paper's).\n"
    )
    L.append("## The plan's own ceiling\n")
    L.append(
        "| plan | IoU of the planned tip path drawn at the planned descent | planned descent in contact, 5 / 50 / 95 % (mm) |"
    )
    L.append("|---|---|---|")
    for i, (tr, (iou, pct)) in enumerate(zip(pair + slow, ceilings)):
        times = "path's own times" if i >= len(pair) else "re-segmented (default)"
        L.append(f"| {tr.name}, {times}, {tr.duration:.0f} s | {iou:.3f} | {' / '.join(f'{x:.1f}' for x in pct)} |")
    L.append("")
    L.append("## Peer cross-check: the same plans in rotorpy\n")
    L.append(
        "| simulator | vehicle and controller | char | RMS pos contact (mm) | RMS x/y/z contact (mm) | max pos contact (mm) | RMS pos overall (mm) | RMS vel contact (mm/s) |"
    )
    L.append("|---|---|---|---|---|---|---|---|")
    target_rows = {m["name"]: m for label, m in rows if label == TARGET}
    for tr, a in zip(pair, air):
        m = target_rows[tr.name]
        for sim_name, what, mm in (
            ("jaxcalli, defaults (row D)", "1 kg, paper's RPT + eq. 1-2, brush on the board, nominal model", m),
            ("jaxcalli, free air", "1 kg, paper's RPT, no board, no ground effect, true state", a),
        ):
            xyz = "/".join(f"{v:.1f}" for v in mm["rms_position_error_contact_xyz_mm"])
            L.append(
                f"| {sim_name} | {what} | {tr.name} | {fmt(mm['rms_position_error_contact_mm'])} | {xyz} | {fmt(mm['max_position_error_contact_mm'], 1)} | "
                f"{fmt(mm['rms_position_error_mm'])} | {fmt(mm['rms_velocity_error_contact_mm_s'], 1)} |"
            )
        if peer is not None:
            pm = peer[pair.index(tr)]
            xyz = "/".join(f"{v:.1f}" for v in pm["rms_position_error_contact_xyz_mm"])
            L.append(
                f"| rotorpy 3.0.0 | Hummingbird 0.5 kg, rotor dynamics and drag, SE3Control, true state, 100 Hz, free air | {tr.name} | "
                f"{fmt(pm['rms_position_error_contact_mm'])} | {xyz} | {fmt(pm['max_position_error_contact_mm'], 1)} | {fmt(pm['rms_position_error_mm'])} | "
                f"{fmt(pm['rms_velocity_error_contact_mm_s'], 1)} |"
            )
    L.append("")
    if peer is None:
        L.append(peer_note + "\n")
    else:
        L.append(
            f"rotorpy flights: {peer_s:.1f} s for both characters. The peer has no board or brush, so compare it with the free-air row; "
            "'contact' there means the samples where the plan has the brush down.\n"
        )
    L.append(f"## Speed: {len(chars)} UAVs x {speed_seconds:g} s at 200 Hz in one call\n")
    L.append("| quantity | value |")
    L.append("|---|---|")
    L.append(f"| steps per UAV | {n} |")
    L.append(f"| first call (compile + run) | {first:.2f} s |")
    L.append(f"| warm `simulate_batch`, median of {repeats} (min) | {warm:.3f} s ({best:.3f} s) |")
    L.append(f"| warm `fly_references` (numpy in and out) | {with_transfer:.3f} s |")
    L.append(f"| `fly_trajectories` with metrics, ink and all figures ({len(chars)} UAVs) | {t_full:.2f} s |")
    L.append(f"| target: warm < 2 s | {'met' if warm < 2.0 else 'missed'} |")
    L.append("")
    L.append(
        "Figures (defaults, row D) in `experiments/results/flight/`: `<char>.fig12.png` (position, cf. paper Fig. 12), "
        "`<char>.fig13.png` (velocity, Fig. 13), `<char>.fig14.png` (input | plan and flight | ink, Fig. 14), `<char>.ink.png`, "
        "and `flight_panel.png` (the four UAVs' ink); the paper's loop exactly (row A) in `flight/paper_loop/`."
    )
    c.write(out, "flight_targets.md", "\n".join(L) + "\n")
    print("\n".join(L))


if __name__ == "__main__":
    main()
