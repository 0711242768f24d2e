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

The command only parses arguments, builds a :class:`~jaxcalli.PlanOptions`, calls the library
pipeline (:func:`jaxcalli.plan_characters`) and writes files; it holds no planning logic.

Adding a subcommand: write ``_add_NAME(sub, parents)`` that builds its parser and sets
``func=_run_NAME``, and list it in :data:`_SUBCOMMANDS`. Adding an option to every planning
command: add it to :func:`_planning_parent` and read it in :func:`plan_options`.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from .options import DEFAULT_K_T, DEFAULT_W_G, PathOptions

# Heavy modules (jax, numpy, matplotlib, the planner) are imported inside the functions that need
# them, after x64 is enabled, so `jaxcalli --help` stays quick (jaxcalli.options is JAX-free).

__all__ = ["build_parser", "main", "plan_options"]

DEFAULT_OUT = "out"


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

    def error(self, message):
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
    from_defaults = PathOptions()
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
    g.add_argument("--w-g", type=_positive, default=DEFAULT_W_G, metavar="S^5",
                   help="jerk weight: larger is smoother but strays further from the strokes "
                        f"(default: {DEFAULT_W_G:g})")
    g.add_argument("--no-resegment", action="store_true",
                   help="keep the path's waypoint times (by default they are re-segmented: gradient "
                        "descent on the optimal jerk cost, total time kept)")
    g.add_argument("--free-time", action="store_true",
                   help="re-segment with free total time and a time cost (shorter flights; the default "
                        "keeps the total time, which tracks better)")
    g.add_argument("--time-cost", type=_positive, default=DEFAULT_K_T, metavar="M²/S",
                   help=f"time cost k_T of --free-time (default: {DEFAULT_K_T:g}, for the default --w-g)")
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


def _add_pad(sub, parents):
    from .pad.cli import add_pad_command

    add_pad_command(sub, parents[1])


def _add_batch(sub, parents):
    from .batch.cli import add_batch_command

    add_batch_command(sub, parents[1])


#: Subcommands: name -> function adding its parser. `write` and `plan` get the common, planning,
#: flight and export options; `fly` the common and flight options; `export` the common ones and its own.
_SUBCOMMANDS = {"write": _add_write, "plan": _add_plan, "fly": _add_fly, "export": _add_export, "pad": _add_pad,
               "batch": _add_batch}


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



# --------------------------------------------------------------------------- running


def plan_options(args):
    """The :class:`~jaxcalli.PlanOptions` that the command-line options ask for."""
    from .layout import LayoutOptions
    from .options import PlanOptions, TimingOptions

    path = PathOptions(
        writing_speed=args.writing_speed,
        transit_speed=args.transit_speed,
        vertical_speed=args.vertical_speed,
        lift_height=args.lift_height,
        threshold=args.threshold * 1e-3,
    )
    timing = None
    if not args.no_resegment:
        timing = TimingOptions(mode="free" if args.free_time else "fixed", k_T=args.time_cost)
    bounds = None
    if any(v is not None for v in (args.max_accel, args.max_accel_z, args.max_thrust, args.min_thrust)):
        from .bounds import BoundSpec

        bounds = BoundSpec(max_accel=args.max_accel, max_accel_z=args.max_accel_z, max_thrust=args.max_thrust,
                           min_thrust=args.min_thrust, mass=args.mass)
    layout = LayoutOptions(box=args.box, margin=args.margin, fit=args.fit)
    return PlanOptions(layout=layout, path=path, w_g=args.w_g, bounds=bounds, timing=timing)


def _logger(args):
    return (lambda *a: None) if args.quiet else (lambda msg: print(msg, flush=True))


def _progress_printer(log):
    """Print the pipeline's progress events; re-segmentation iterations at most once a second."""
    last = [time.perf_counter()]

    def report(event) -> None:
        if event.stage == "resegment":
            now = time.perf_counter()
            if now - last[0] <= 1.0:
                return
            last[0] = now
        log(event.message)

    return report


#: Files a run writes per character besides ``NAME.trajectory.json``: the picture, and the flight's.
PLOT_FILES = ("{}.png",)
FLIGHT_FILES = ("{}.flight.json", "{}.ink.png", "{}.fig12.png", "{}.fig13.png", "{}.fig14.png")


def _stale(names, args) -> list[str]:
    """Outputs of an earlier run that this run does not write again (they would not match)."""
    patterns = (PLOT_FILES if args.no_plot else ()) + (() if getattr(args, "fly", False) else FLIGHT_FILES)
    return [p.format(n) for n in names for p in patterns]


def _write_plans(plans, args, log, exports=None) -> int:
    from ._files import OutputSet
    from .trajectory import write_trajectory

    with OutputSet(Path(args.out)) as out:
        for plan in plans:
            write_trajectory(plan.trajectory, out.tmp / f"{plan.name}.trajectory.json")
            if not args.no_plot:
                from .plots import plot_plan

                plot_plan(plan.trajectory, out.tmp / f"{plan.name}.png", turning=plan.waypoints.turning)
        if getattr(args, "fly", False):
            from .sim import fly_trajectories

            log(f"flying {len(plans)} UAV{'s' if len(plans) > 1 else ''} ...")
            metrics = fly_trajectories([p.trajectory for p in plans], out.tmp, _flight_options(args),
                                       names=[p.name for p in plans])
            _report_flights(metrics, log)
        if exports is not None:
            from .export.cli import export_trajectories

            export_trajectories([p.trajectory for p in plans], [p.name for p in plans], out.tmp, exports, log)
        out.commit(log, remove=_stale([p.name for p in plans], args))
    return 0


def _plan_and_write(sources, args, *, names=None, labels=None, options=None) -> int:
    from .export.cli import export_options
    from .pipeline import plan_characters

    log = _logger(args)
    exports = export_options(args)  # checked before any planning
    plans = plan_characters(sources, options or plan_options(args), names=names, labels=labels,
                            progress=_progress_printer(log))
    return _write_plans(plans, args, log, exports)


def _run_write(args) -> int:
    from ._files import safe_name
    from .errors import InputError
    from .layout import join_on_board
    from .sources import builtin_character

    text = "".join(args.text.split())
    if not text:
        raise InputError("TEXT is empty: give the characters to write, e.g. jaxcalli write 光")
    chars = [builtin_character(c, box=args.box) for c in text]  # all found before any planning
    if not args.shared_board:
        return _plan_and_write(chars, args)
    options = plan_options(args)
    joined = join_on_board(chars, options.layout, name=text)
    return _plan_and_write([joined], args, names=[safe_name(text)], options=options.replace(layout=None))


def _run_plan(args) -> int:
    from ._files import safe_name, unique_names
    from .sources import load

    sources, names, labels = [], [], []
    for f in args.files:
        chars = load(f, format=args.format, box=args.box)  # all read before any planning
        stem = Path(f).stem
        sources += chars
        names += [stem if len(chars) == 1 else f"{stem}-{ch.name}" for ch in chars]
        labels += [str(f)] * len(chars)
    return _plan_and_write(sources, args, names=unique_names([safe_name(n) for n in names]), labels=labels)


def _run_fly(args) -> int:
    from ._files import OutputSet
    from .sim import fly_files

    log = _logger(args)
    with OutputSet(Path(args.out)) as out:
        log(f"flying {len(args.files)} UAV{'s' if len(args.files) > 1 else ''} ...")
        metrics = fly_files(args.files, out.tmp, _flight_options(args))
        _report_flights(metrics, log)
        out.commit(log)
    return 0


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
