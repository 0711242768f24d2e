"""The ``jaxcalli`` command.

    jaxcalli write 光                    # built-in character -> out/光.trajectory.json, out/光.png
    jaxcalli write 一马当先 --out plans   # one plan per character (马 needs a file, see below)
    jaxcalli plan drawing.svg pad.json --out plans
    jaxcalli write 光 --fly              # also fly it: out/光.ink.png, out/光.flight.json, figures
    jaxcalli fly out/光.trajectory.json

Exit codes: 0 success, 2 bad input or a plan that fails its checks (one line on stderr naming
the file and the problem), 1 an unexpected internal error (one line; ``--debug`` shows the
traceback). Outputs are written to a temporary folder inside ``--out`` and moved into place only
when every requested plan succeeded, so ``--out`` never holds half-written files.

Adding a subcommand: write ``_add_NAME(sub, parents)`` that builds its parser and sets
``func=_run_NAME``, and list it in :data:`_SUBCOMMANDS`. Adding an option to every planning
command: add it to :func:`_planning_parent` and read it in :func:`_options`.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
import unicodedata
from pathlib import Path
from typing import NamedTuple, Sequence

# Heavy modules (jax, numpy, matplotlib, jaxcalli's own) are imported inside the functions that
# need them, after x64 is enabled, so `jaxcalli --help` stays quick.

__all__ = ["main", "build_parser", "PlanJob", "plan_job"]

DEFAULT_OUT = "out"
#: Jerk weight w_g (s^5) used for writing: keeps the pen-down path within a few mm of the
#: strokes at the default speeds. The same value as ``jaxcalli.planner.DEFAULT_W_G``, repeated here
#: so that ``--help`` need not import JAX (tests/test_cli.py checks that the two agree).
DEFAULT_W_G_WRITING = 1e-4
#: How often a plan that fails its check is retried, each time 1.5 times slower.
RETRIES = 2


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (v > 0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def _nonnegative(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (v >= 0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return v


class _Parser(argparse.ArgumentParser):
    """argparse that exits with code 2 and one line (argparse's own convention) on bad usage."""

    def error(self, message):  # noqa: D102
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _common_parent() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    g = p.add_argument_group("output")
    g.add_argument("--out", metavar="DIR", default=DEFAULT_OUT,
                   help=f"folder for NAME.trajectory.json and NAME.png (default: {DEFAULT_OUT})")
    g.add_argument("--no-plot", action="store_true", help="do not draw the PNG figures")
    g.add_argument("-q", "--quiet", action="store_true", help="print only errors")
    g.add_argument("--debug", action="store_true", help="show a traceback on internal errors")
    return p


def _planning_parent() -> argparse.ArgumentParser:
    from_defaults = _defaults()
    p = argparse.ArgumentParser(add_help=False)
    g = p.add_argument_group("character box on the board")
    g.add_argument("--box", type=_positive, default=1.0, metavar="M",
                   help="side of the square box each character fills, metres (default: 1.0)")
    g.add_argument("--margin", type=_nonnegative, default=0.05, metavar="M",
                   help="free band inside the box, metres (default: 0.05)")
    g.add_argument("--fit", choices=("frame", "strokes"), default="frame",
                   help="fit the source's writing area (frame: characters keep their size as "
                        "written) or the strokes' own bounding box to the box (default: frame)")
    g = p.add_argument_group("brush path")
    g.add_argument("--writing-speed", type=_positive, default=from_defaults.writing_speed, metavar="M/S",
                   help="top brush speed on the board; for timestamped input (tablet, InkML) the "
                        f"mean pen-down speed (default: {from_defaults.writing_speed})")
    g.add_argument("--transit-speed", type=_positive, default=from_defaults.transit_speed, metavar="M/S",
                   help=f"speed between strokes, brush lifted (default: {from_defaults.transit_speed})")
    g.add_argument("--vertical-speed", type=_positive, default=from_defaults.vertical_speed, metavar="M/S",
                   help=f"speed of lifting and lowering the brush (default: {from_defaults.vertical_speed})")
    g.add_argument("--lift-height", type=_positive, default=from_defaults.lift_height, metavar="M",
                   help=f"brush-tip height above the board between strokes (default: {from_defaults.lift_height})")
    g.add_argument("--threshold", type=_positive, default=from_defaults.threshold * 1e3, metavar="MM",
                   help="split-and-merge threshold: largest distance of the input to the "
                        f"turning-point polyline, millimetres on the board (default: {from_defaults.threshold * 1e3:g})")
    g = p.add_argument_group("planner")
    g.add_argument("--w-g", type=_positive, default=DEFAULT_W_G_WRITING, metavar="S^5",
                   help="jerk weight: larger is smoother but strays further from the strokes "
                        f"(default: {DEFAULT_W_G_WRITING:g})")
    g.add_argument("--no-resegment", action="store_true",
                   help="keep the path's waypoint times (by default they are re-segmented: gradient "
                        "descent on the optimal jerk cost, total time kept)")
    g.add_argument("--free-time", action="store_true",
                   help="re-segment with free total time and a time cost (shorter flights; the default "
                        "keeps the total time, which tracks better)")
    g.add_argument("--time-cost", type=_positive, default=1e-4, metavar="M²/S",
                   help="time cost k_T of --free-time (default: 1e-4, for the default --w-g)")
    g = p.add_argument_group(
        "vehicle bounds (off by default: they need your vehicle's numbers, and the bounded QP is "
        "slower; peak accelerations are always in the file's stats)")
    g.add_argument("--max-accel", type=_positive, default=None, metavar="A",
                   help="bound |x''| and |y''| by A m/s² (exact on the spline: keeps the UAV near "
                        "level so the brush does not swing)")
    g.add_argument("--max-accel-z", type=_positive, default=None, metavar="A",
                   help="bound |z''| by A m/s²")
    g.add_argument("--max-thrust", type=_positive, default=None, metavar="F",
                   help="bound the total thrust by F newtons (paper eq. 12-14; uses --mass)")
    g.add_argument("--min-thrust", type=_nonnegative, default=None, metavar="F",
                   help="smallest total thrust in newtons (default with --max-thrust: half the hover thrust)")
    g.add_argument("--mass", type=_positive, default=1.0, metavar="KG",
                   help="vehicle mass for the thrust bounds, kg (default: 1.0, the paper's UAV)")
    return p


def _bounds(args):
    """The :class:`~jaxcalli.bounds.BoundSpec` the options ask for, or None."""
    if args.max_accel is None and args.max_accel_z is None and args.max_thrust is None and args.min_thrust is None:
        return None
    from .bounds import BoundSpec

    return BoundSpec(max_accel=args.max_accel, max_accel_z=args.max_accel_z, max_thrust=args.max_thrust,
                     min_thrust=args.min_thrust, mass=args.mass)


def _flight_parent() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    g = p.add_argument_group("simulated flight (jaxcalli.sim: quadrotor, RPT outer loop, brush, ink)")
    g.add_argument("--seed", type=int, default=0, metavar="N",
                   help="seed of the motion-capture noise and the gusts (default: 0)")
    g.add_argument("--gust-std", type=_nonnegative, default=0.0, metavar="A",
                   help="wind gusts: standard deviation of the gust acceleration per axis, m/s² (default: 0)")
    g.add_argument("--paper-loop", action="store_true",
                   help="fly the paper's outer loop with nothing added (no brush feedforward, no "
                        "latency prediction)")
    g.add_argument("--tilt-compensation", action="store_true",
                   help="steer the UAV so the brush tip, not the UAV, follows the plan when it tilts")
    return p


def _flight_options(args):
    from .sim import PAPER_LOOP, FlightOptions

    base = PAPER_LOOP if args.paper_loop else FlightOptions()
    return base._replace(seed=args.seed, gust_std=args.gust_std, figures=not args.no_plot,
                         tilt_compensation=args.tilt_compensation)


def _report_flights(metrics, log) -> None:
    for m in metrics:
        log(f"{m['name']}: flown; RMS position error with the brush down "
            f"{m['rms_position_error_contact_mm']:.1f} mm, ink IoU {m['ink_iou']:.2f}, "
            f"stray ink from transits {m['stray_ink_transit_mm2']:.0f} mm², bearing faults {m['bearing_faults']}")


def _defaults():
    from .path import PathOptions  # numpy only

    return PathOptions()


def _add_write(sub, parents):
    p = sub.add_parser(
        "write", parents=parents, help="plan built-in characters (KanjiVG), e.g. jaxcalli write 光",
        description="Plan a trajectory for each character of TEXT, from the built-in KanjiVG stroke "
                    "data (about 6,700 characters: kanji, kana, Latin letters, digits). Characters "
                    "not built in (simplified ones such as 马) can be given as files with "
                    "`jaxcalli plan FILE`.",
    )
    p.add_argument("text", metavar="TEXT", help="the characters to write (spaces are skipped)")
    p.add_argument("--shared-board", action="store_true",
                   help="write all characters side by side in one trajectory instead of one each")
    p.add_argument("--fly", action="store_true",
                   help="also fly the plans in the simulator (all UAVs at once) and write "
                        "NAME.flight.json, NAME.ink.png (the board after writing) and the flight figures")
    p.set_defaults(func=_run_write)


def _add_plan(sub, parents):
    p = sub.add_parser(
        "plan", parents=parents, help="plan handwriting files (SVG, JSON, InkML, Make Me a Hanzi)",
        description="Plan a trajectory for each handwriting FILE. Formats: SVG (every path is a "
                    "stroke, in document order), jaxcalli JSON ({\"strokes\": [{\"points\": "
                    "[[x, y], ...], \"t\": [...], \"pressure\": [...]}]}), InkML (<trace> elements) "
                    "and Make Me a Hanzi / hanzi-writer JSON (the medians). The format comes from "
                    "the extension or, failing that, from the content.",
    )
    p.add_argument("files", metavar="FILE", nargs="+", help="handwriting files")
    p.add_argument("--format", choices=("svg", "json", "inkml", "mmah"), default=None,
                   help="read every FILE in this format instead of detecting it")
    p.set_defaults(func=_run_plan)


def _add_fly(sub, parents):
    p = sub.add_parser(
        "fly", parents=[parents[0], _flight_parent()],
        help="fly trajectory files in the simulator and render the ink",
        description="Fly each TRAJECTORY file (jaxcalli.trajectory JSON, as written by `jaxcalli "
                    "write` or `plan`) with the simulated quadrotor and brush, all UAVs in one call, "
                    "and write NAME.flight.json (tracking errors, ink IoU, stray and missing ink, "
                    "bearing faults), NAME.ink.png and the figures.",
    )
    p.add_argument("files", metavar="TRAJECTORY", nargs="+", help="trajectory files")
    p.set_defaults(func=_run_fly)


def _add_export(sub, parents):
    from .export.cli import add_export_command

    add_export_command(sub, parents[0])


#: Subcommands: name -> function adding its parser. `write` and `plan` get the common, planning,
#: flight and export options; `fly` the common and flight options; `export` the common ones and its own.
_SUBCOMMANDS = {"write": _add_write, "plan": _add_plan, "fly": _add_fly, "export": _add_export}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``jaxcalli``."""
    parser = _Parser(
        prog="jaxcalli",
        description="Turn handwriting into jerk-optimal, flyable B-spline trajectories for a "
                    "calligraphy drone: strokes -> turning points -> pen-up path -> minimum-jerk "
                    "plan, written as NAME.trajectory.json plus a NAME.png picture.",
        epilog="examples:\n  jaxcalli write 光\n  jaxcalli write 永 --box 0.5 --out plans\n"
               "  jaxcalli plan drawing.svg tablet.json ma.json\n"
               "  jaxcalli write 光 --fly        (also simulate the flight and render the ink)\n"
               "  jaxcalli fly out/光.trajectory.json\n\n"
               "units: metres and seconds unless an option says otherwise. Exit code 0 on success, "
               "2 on bad input (one line naming the file and the problem).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    from .export.cli import export_parent

    parents = [_common_parent(), _planning_parent(), _flight_parent(), export_parent(planning=True)]
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for add in _SUBCOMMANDS.values():
        add(sub, parents)
    return parser


# --------------------------------------------------------------------------- the pipeline


class PlanJob(NamedTuple):
    """One plan to make: an output name and a character in source units."""

    name: str
    character: object  # jaxcalli.strokes.Character
    label: str  # where it came from, for messages


def _safe_name(text: str) -> str:
    ok = all(c.isalnum() or c in "-_" for c in text) and text not in ("", ".", "..")
    if ok:
        return unicodedata.normalize("NFC", text)
    return "-".join(f"U+{ord(c):04X}" if not (c.isalnum() or c in "-_") else c for c in text) or "character"


def _unique(names):
    seen = {}
    out = []
    for n in names:
        k = seen.get(n, 0) + 1
        seen[n] = k
        out.append(n if k == 1 else f"{n}-{k}")
    return out


def _options(args):
    from .layout import LayoutOptions
    from .path import PathOptions

    layout = LayoutOptions(box=args.box, margin=args.margin, fit=args.fit)
    path = PathOptions(
        writing_speed=args.writing_speed,
        transit_speed=args.transit_speed,
        vertical_speed=args.vertical_speed,
        lift_height=args.lift_height,
        threshold=args.threshold * 1e-3,
    )
    return layout, path


def _timing_options(args):
    """The re-segmentation options the flags ask for, or None with ``--no-resegment``."""
    if getattr(args, "no_resegment", False):
        return None
    from .timing import TimingOptions

    return TimingOptions(mode="free" if args.free_time else "fixed", k_T=args.time_cost)


def _progress(log, name: str):
    """A throttled ``progress(iteration, objective, grad_norm, step)`` printer (arrays in batches)."""
    import numpy as np

    last = [time.perf_counter()]

    def report(iteration, objective, grad_norm, step):
        now = time.perf_counter()
        if now - last[0] > 1.0:
            last[0] = now
            log(f"{name}: re-segmenting, iteration {int(np.max(iteration))}, "
                f"cost {float(np.max(objective)):.4g}")

    return report


def prepare_job(job: PlanJob, layout_opts, path_opts, *, shared: bool = False, log=print):
    """Lay out a job and build its waypoints: ``(board, waypoints)``."""
    from .layout import layout_character
    from .path import build_waypoints

    board = job.character if shared else layout_character(job.character, layout_opts)
    wp = build_waypoints(board, path_opts)
    n_turn = sum(len(q) for q in wp.turning)
    log(f"{job.name}: {len(board.strokes)} strokes, {n_turn} turning points, {len(wp.times)} waypoints; planning ...")
    return board, wp


def plan_job(job: PlanJob, layout_opts, path_opts, *, w_g: float, shared: bool = False, log=print, bounds=None,
             timing=None, retimed=None, prepared=None, spans=None):
    """Plan and check one job (laid out and turned into waypoints first unless ``prepared``).

    Attempts, until one passes :func:`jaxcalli.path.check_plan`: re-segmented times (``retimed``
    from a batched call, else re-segmentation with ``timing`` options inside the planner), then
    the path's own times, then :data:`RETRIES` times with all times 1.5 times longer. ``spans``
    (default: the planner's for the path's times) is the span count of every attempt, so that
    times re-segmented for a spline are planned on that same spline.

    Returns ``(trajectory, board, waypoints, check)``; if no attempt passes, raises
    :class:`~jaxcalli.errors.JaxcalliError` naming the job.
    """
    import numpy as np

    from .errors import InfeasibleError, JaxcalliError
    from .path import check_plan
    from .planner import plan_waypoints

    board, wp = prepared if prepared is not None else prepare_job(job, layout_opts, path_opts, shared=shared, log=log)
    strokes = [s.points for s in board.strokes]
    if spans is None:
        from .planner import default_spans

        spans = default_spans(len(wp.times), wp.times[-1])
    attempts = []  # (label, times, resegment options, time scale)
    if retimed is not None:
        attempts.append(("re-segmented", np.asarray(retimed), None, 1.0))
    elif timing is not None:
        attempts.append(("re-segmented", wp.times, timing, 1.0))
    attempts += [("path times", wp.times * 1.5**k, None, 1.5**k) for k in range(RETRIES + 1)]
    for i, (label, times, resegment, slow) in enumerate(attempts):
        t0 = time.perf_counter()
        try:
            traj = plan_waypoints(wp.points, times, wp.weights, wp.pen_down, w_g=w_g, name=job.name,
                                  board_z=path_opts.board_z, strokes=strokes, bounds=bounds, resegment=resegment,
                                  spans=spans,
                                  progress=None if resegment is None else _progress(log, job.name))
        except InfeasibleError as e:
            hint = ""
            if e.min_duration is not None:
                factor = e.min_duration / float(times[-1])
                hint = (f"; write {factor:.3g}x slower (e.g. --writing-speed {path_opts.writing_speed / factor:.3g} "
                        f"--transit-speed {path_opts.transit_speed / factor:.3g} --vertical-speed "
                        f"{path_opts.vertical_speed / factor:.3g}) or loosen the bounds")
            raise InfeasibleError(f"{job.label}: {e}{hint}", e.min_duration) from None
        final = np.asarray(traj.problem["waypoints"]["t"])
        # the stroke windows are waypoint times: carry them over to the times actually planned
        used = wp._replace(times=final, windows=np.interp(wp.windows, wp.times, final))
        chk = check_plan(traj, board, used, path_opts)
        dt = time.perf_counter() - t0
        if chk.ok:
            traj = traj.replace(stats={**traj.stats, "ink_error_m": chk.ink_error,
                                       "min_transit_height_m": chk.min_transit_height,
                                       "time_scale": slow, "times": label})
            transit = (f"lowest transit {chk.min_transit_height * 1e3:.0f} mm"
                       if np.isfinite(chk.min_transit_height) else "no transit")
            log(f"{job.name}: {traj.duration:.1f} s ({label}), pen-down path within {chk.ink_error * 1e3:.1f} mm "
                f"of the strokes, {transit}, "
                f"peak |a| {traj.stats['peak_acceleration_norm_m_per_s2']:.2f} m/s² ({dt:.1f} s)")
            return traj, board, used, chk
        if i + 1 < len(attempts):
            nxt = attempts[i + 1]
            again = "at the path's own times" if nxt[3] == 1.0 else f"{nxt[3]:g}x slower"
            log(f"{job.name}: check failed ({chk.messages[0]}); planning again {again}")
    advice = "a smaller --w-g, lower speeds" + (" or looser bounds" if bounds is not None else "")
    raise JaxcalliError(f"{job.label}: the plan fails its checks: {'; '.join(chk.messages)} (try {advice})")


def _plan_all(jobs: Sequence[PlanJob], args, layout_opts, path_opts, bounds, *, shared: bool, log):
    """Plan every job; several jobs without bounds are re-segmented together in one batched call."""
    timing = _timing_options(args)
    prepared = [prepare_job(job, layout_opts, path_opts, shared=shared, log=log) for job in jobs]
    retimed = [None] * len(jobs)
    spans = [None] * len(jobs)
    batch_info = [None] * len(jobs)
    if timing is not None and bounds is None and len(jobs) > 1:
        from .batch import plan_batch
        from .planner import make_problem

        problems = [make_problem(wp.points, wp.times, wp.weights, w_g=args.w_g) for _, wp in prepared]
        log(f"re-segmenting {len(jobs)} characters in one batched call ...")
        t0 = time.perf_counter()
        plans = plan_batch([p for p, _ in problems], [m for _, m in problems], resegment=True, options=timing,
                           progress=_progress(log, "batch"))
        log(f"re-segmented {len(jobs)} characters ({time.perf_counter() - t0:.1f} s)")
        retimed = [p.problem.times for p in plans]
        spans = [p.spans for p in plans]
        batch_info = [_batch_stats(p, timing) for p in plans]
        timing = None
    results = []
    for job, prep, times, m, info in zip(jobs, prepared, retimed, spans, batch_info):
        out = plan_job(job, layout_opts, path_opts, w_g=args.w_g, shared=shared, log=log, bounds=bounds,
                       timing=timing, retimed=times, prepared=prep, spans=m)
        if info is not None and out[0].stats.get("times") == "re-segmented":
            out = (out[0].replace(stats={**out[0].stats, "resegment": info}),) + out[1:]
        results.append(out)
    return results


def _batch_stats(plan, options) -> dict:
    from .timing import STATUS

    r = plan.timing
    return {"mode": options.mode, "k_T_m2_per_s": options.k_T if options.mode == "free" else None,
            "iterations": int(r.iterations), "status": STATUS[int(r.status)], "evaluations": int(r.evaluations),
            "initial_segment_cost": float(r.initial_value), "batched": True}


class _Staging:
    """A temporary folder inside ``out`` whose files are moved into ``out`` only on success."""

    def __init__(self, out: Path):
        from .errors import InputError

        if out.exists() and not out.is_dir():
            raise InputError(f"--out {out}: exists and is not a folder")
        out.mkdir(parents=True, exist_ok=True)
        self.out = out
        self.tmp = Path(tempfile.mkdtemp(prefix=".jaxcalli-", dir=out))

    def __enter__(self):
        return self

    def commit(self, log) -> None:
        umask = os.umask(0)
        os.umask(umask)
        for f in sorted(self.tmp.iterdir()):
            if f.is_file():
                os.chmod(f, 0o666 & ~umask)  # temporary files are private; results are not
                os.replace(f, self.out / f.name)
                log(f"wrote {self.out / f.name}")

    def __exit__(self, *exc):
        shutil.rmtree(self.tmp, ignore_errors=True)
        return False


def _logger(args):
    return (lambda *a: None) if args.quiet else (lambda msg: print(msg, flush=True))


def _run_jobs(jobs: Sequence[PlanJob], args, *, shared: bool = False) -> int:
    from .trajectory import write_trajectory

    from .export.cli import export_options, export_trajectories

    log = _logger(args)
    layout_opts, path_opts = _options(args)
    bounds = _bounds(args)
    exports = export_options(args)  # checked before any planning
    with _Staging(Path(args.out)) as staging:
        trajectories = []
        for job, (traj, board, wp, _) in zip(jobs, _plan_all(jobs, args, layout_opts, path_opts, bounds,
                                                             shared=shared, log=log)):
            write_trajectory(traj, staging.tmp / f"{job.name}.trajectory.json")
            if not args.no_plot:
                from .plots import plot_plan

                plot_plan(traj, staging.tmp / f"{job.name}.png", turning=wp.turning)
            trajectories.append(traj)
        if getattr(args, "fly", False):
            from .sim import fly_trajectories

            log(f"flying {len(trajectories)} UAV{'s' if len(trajectories) > 1 else ''} ...")
            metrics = fly_trajectories(trajectories, staging.tmp, _flight_options(args),
                                       names=[j.name for j in jobs])
            _report_flights(metrics, log)
        if exports is not None:
            export_trajectories(trajectories, [j.name for j in jobs], staging.tmp, exports, log)
        staging.commit(log)
    return 0


def _run_fly(args) -> int:
    from .sim import fly_files

    log = _logger(args)
    with _Staging(Path(args.out)) as staging:
        log(f"flying {len(args.files)} UAV{'s' if len(args.files) > 1 else ''} ...")
        metrics = fly_files(args.files, staging.tmp, _flight_options(args))
        _report_flights(metrics, log)
        staging.commit(log)
    return 0


def _run_write(args) -> int:
    from .errors import InputError
    from .layout import layout_text
    from .sources import builtin_character
    from .strokes import Character, Frame

    text = "".join(args.text.split())
    if not text:
        raise InputError("TEXT is empty: give the characters to write, e.g. jaxcalli write 光")
    chars = [builtin_character(c, box=args.box) for c in text]  # all found before any planning
    if args.shared_board:
        layout_opts, _ = _options(args)
        boards = layout_text(chars, layout_opts, shared=True)
        strokes = tuple(s for b in boards for s in b.strokes)
        width = len(boards) * layout_opts.box + (len(boards) - 1) * layout_opts.gap
        joined = Character(text, strokes, Frame(width, layout_opts.box, y_down=False))
        return _run_jobs([PlanJob(_safe_name(text), joined, f"'{text}'")], args, shared=True)
    names = _unique([_safe_name(c) for c in text])
    return _run_jobs([PlanJob(n, ch, f"'{c}'") for n, ch, c in zip(names, chars, text)], args)


def _run_plan(args) -> int:
    from .sources import load

    jobs = []
    for f in args.files:
        chars = load(f, format=args.format, box=args.box)  # all read before any planning
        stem = Path(f).stem
        for ch in chars:
            base = stem if len(chars) == 1 else f"{stem}-{ch.name}"
            jobs.append(PlanJob(_safe_name(base), ch, str(f)))
    names = _unique([j.name for j in jobs])
    return _run_jobs([j._replace(name=n) for j, n in zip(jobs, names)], args)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``jaxcalli`` command; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help (0) or a usage error (2), already printed
        return int(e.code or 0)
    import jax

    jax.config.update("jax_enable_x64", True)  # once, before any JAX work
    from .errors import JaxcalliError

    try:
        return args.func(args)
    except JaxcalliError as e:
        print(f"jaxcalli: error: {_one_line(str(e))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("jaxcalli: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # never a traceback unless asked
        if args.debug:
            raise
        print(f"jaxcalli: internal error: {type(e).__name__}: {_one_line(str(e))} (rerun with --debug for details)",
              file=sys.stderr)
        return 1


def _one_line(text: str) -> str:
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
