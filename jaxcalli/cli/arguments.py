"""The command line's options: the parent parsers shared by the subcommands, their checks, and
the :class:`~jaxcalli.PlanOptions` / :class:`~jaxcalli.sim.FlightOptions` they ask for.

Adding an option to every planning command: add it to :func:`planning_parent` and read it in
:func:`plan_options`. JAX-free at import (``jaxcalli --help`` stays quick).
"""

from __future__ import annotations

import argparse
import math
import re

from ..options import DEFAULT_K_T, DEFAULT_TRACKING_WEIGHT, DEFAULT_W_G, EXECUTORS, METHODS, PathOptions

__all__ = [
    "DEFAULT_OUT",
    "FLAGS",
    "checked_number",
    "common_parent",
    "count",
    "flight_options",
    "flight_parent",
    "nonnegative",
    "plan_options",
    "planning_parent",
    "port",
    "positive",
    "with_flags",
]

DEFAULT_OUT = "out"


def checked_number(convert, accept, expected: str, unparsed: str):
    """An argparse ``type=`` that converts with ``convert`` and accepts what ``accept`` passes;
    the errors say ``expected <unparsed>`` or ``expected <expected>`` and quote the text."""

    def parse(text: str):
        try:
            v = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {unparsed}, got {text!r}") from None
        if not accept(v):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return v

    return parse


positive = checked_number(float, lambda v: 0 < v < math.inf, "a positive number", "a number")
nonnegative = checked_number(float, lambda v: 0 <= v < math.inf, "a number >= 0", "a number")
count = checked_number(int, lambda v: v >= 1, "a whole number >= 1", "a whole number")
port = checked_number(int, lambda v: 0 <= v <= 65535, "a port from 0 to 65535", "a port number")


def common_parent() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    g = p.add_argument_group("output")
    g.add_argument(
        "--out", metavar="DIR", default=DEFAULT_OUT, help=f"folder for NAME.trajectory.json and NAME.png (default: {DEFAULT_OUT})"
    )
    g.add_argument("--no-plot", action="store_true", help="do not draw the PNG figures")
    g.add_argument("-q", "--quiet", action="store_true", help="print only errors")
    g.add_argument("--debug", action="store_true", help="show a traceback on internal errors")
    return p


def planning_parent() -> argparse.ArgumentParser:
    """The options of every planning command, one argument group a function."""
    p = argparse.ArgumentParser(add_help=False)
    from_defaults = PathOptions()
    _box_group(p, from_defaults)
    _path_group(p, from_defaults)
    _planner_group(p, from_defaults)
    _bounds_group(p, from_defaults)
    return p


def _box_group(p: argparse.ArgumentParser, from_defaults: PathOptions) -> None:
    """The character box on the board."""
    g = p.add_argument_group("character box on the board")
    g.add_argument(
        "--box",
        type=positive,
        default=1.0,
        metavar="M",
        help="side of the square box each character fills, metres (default: 1.0)",
    )
    g.add_argument(
        "--margin", type=nonnegative, default=0.05, metavar="M", help="free band inside the box, metres (default: 0.05)"
    )
    g.add_argument(
        "--fit",
        choices=("frame", "strokes"),
        default="frame",
        help="fit the source's writing area (frame: characters keep their size as "
        "written) or the strokes' own bounding box to the box (default: frame)",
    )


def _path_group(p: argparse.ArgumentParser, from_defaults: PathOptions) -> None:
    """The brush path: speeds, lift height, turning-point threshold."""
    g = p.add_argument_group("brush path")
    g.add_argument(
        "--writing-speed",
        type=positive,
        default=from_defaults.writing_speed,
        metavar="M/S",
        help="top brush speed on the board; for timestamped input (tablet, InkML) the "
        f"mean pen-down speed (default: {from_defaults.writing_speed})",
    )
    g.add_argument(
        "--transit-speed",
        type=positive,
        default=from_defaults.transit_speed,
        metavar="M/S",
        help=f"speed between strokes, brush lifted (default: {from_defaults.transit_speed})",
    )
    g.add_argument(
        "--vertical-speed",
        type=positive,
        default=from_defaults.vertical_speed,
        metavar="M/S",
        help=f"speed of lifting and lowering the brush (default: {from_defaults.vertical_speed})",
    )
    g.add_argument(
        "--lift-height",
        type=positive,
        default=from_defaults.lift_height,
        metavar="M",
        help=f"brush-tip height above the board between strokes (default: {from_defaults.lift_height})",
    )
    g.add_argument(
        "--threshold",
        type=positive,
        default=from_defaults.threshold * 1e3,
        metavar="MM",
        help="split-and-merge threshold: largest distance of the input to the "
        f"turning-point polyline, millimetres on the board (default: {from_defaults.threshold * 1e3:g})",
    )
    g.add_argument(
        "--uniform-width",
        action="store_true",
        help="one press along every stroke (or the pen pressure's): no width profile from the writing",
    )


def _planner_group(p: argparse.ArgumentParser, from_defaults: PathOptions) -> None:
    """The planner: jerk weight, re-segmentation, executor."""
    g = p.add_argument_group("planner")
    g.add_argument(
        "--w-g",
        type=positive,
        default=DEFAULT_W_G,
        metavar="S^5",
        help=f"jerk weight: larger is smoother but strays further from the strokes (default: {DEFAULT_W_G:g})",
    )
    g.add_argument(
        "--no-resegment",
        action="store_true",
        help="keep the path's waypoint times (by default they are re-segmented: the optimal jerk "
        "cost minimised over the segment durations, by --retime-method, total time kept)",
    )
    g.add_argument(
        "--free-time",
        action="store_true",
        help="re-segment with free total time and a time cost (shorter flights; the default "
        "keeps the total time, which tracks better)",
    )
    g.add_argument(
        "--time-cost",
        type=positive,
        default=DEFAULT_K_T,
        metavar="M²/S",
        help=f"time cost k_T of --free-time (default: {DEFAULT_K_T:g}, for the default --w-g)",
    )
    g.add_argument(
        "--retime-method",
        choices=METHODS,
        default=METHODS[0],
        help="re-segmentation optimiser: newton (projected L-BFGS, then Newton steps on the exact Hessian, "
        "to KKT residual 1e-6), lbfgs (projected L-BFGS alone, to 1e-3) or gradient (the paper's projected "
        "gradient descent, the baseline) (default: newton)",
    )
    g.add_argument(
        "--tracking-weight",
        type=nonnegative,
        default=DEFAULT_TRACKING_WEIGHT,
        metavar="W",
        help="weight (1/s) of the predicted tip error (the brush's swing with the tilt) in the "
        f"re-segmented plan's QP and so in the re-segmentation's cost (default: {DEFAULT_TRACKING_WEIGHT:g}; "
        "0: off, the minimum-jerk plan)",
    )
    g.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="auto",
        help="how several characters are planned: one vmap-ed program, one after another "
        "(loop), or a thread each (threads); auto: vmap on an accelerator, threads on "
        "a multi-core CPU (default: auto)",
    )


def _bounds_group(p: argparse.ArgumentParser, from_defaults: PathOptions) -> None:
    """The vehicle bounds."""
    g = p.add_argument_group(
        "vehicle bounds (off by default: they need your vehicle's numbers, and the bounded QP is "
        "slower; peak accelerations are always in the file's stats)"
    )
    g.add_argument(
        "--max-accel",
        type=positive,
        default=None,
        metavar="A",
        help="bound |x''| and |y''| by A m/s² (exact on the spline: keeps the UAV near level so the brush does not swing)",
    )
    g.add_argument("--max-accel-z", type=positive, default=None, metavar="A", help="bound |z''| by A m/s²")
    g.add_argument(
        "--max-thrust",
        type=positive,
        default=None,
        metavar="F",
        help="bound the total thrust by F newtons (paper eq. 12-14; uses --mass)",
    )
    g.add_argument(
        "--min-thrust",
        type=nonnegative,
        default=None,
        metavar="F",
        help="smallest total thrust in newtons (default with --max-thrust: half the hover thrust)",
    )
    g.add_argument(
        "--mass",
        type=positive,
        default=1.0,
        metavar="KG",
        help="vehicle mass for the thrust bounds, kg (default: 1.0, the paper's UAV)",
    )
    g.add_argument(
        "--max-duration",
        type=positive,
        default=None,
        metavar="S",
        help="refuse a plan longer than S seconds (with bounds the plan is stretched until it meets them; "
        "the refusal names the time the character needs)",
    )


def flight_parent() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    g = p.add_argument_group("simulated flight (jaxcalli.sim: quadrotor, RPT outer loop, brush, ink)")
    g.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the motion-capture noise and the gusts (default: 0)")
    g.add_argument(
        "--gust-std",
        type=nonnegative,
        default=0.0,
        metavar="A",
        help="wind gusts: standard deviation of the gust acceleration per axis, m/s² (default: 0)",
    )
    g.add_argument(
        "--paper-loop",
        action="store_true",
        help="fly the paper's outer loop with nothing added (no brush feedforward, no latency prediction)",
    )
    g.add_argument(
        "--tilt-compensation",
        action="store_true",
        help="steer the UAV so the brush tip, not the UAV, follows the plan when it tilts",
    )
    return p


def flight_options(args):
    from ..sim import PAPER_LOOP, FlightOptions

    base = PAPER_LOOP if args.paper_loop else FlightOptions()
    return base._replace(
        seed=args.seed, gust_std=args.gust_std, figures=not args.no_plot, tilt_compensation=args.tilt_compensation
    )


def plan_options(args):
    """The :class:`~jaxcalli.PlanOptions` that the command-line options ask for."""
    from ..layout import LayoutOptions
    from ..options import PlanOptions, TimingOptions

    path = PathOptions(
        writing_speed=args.writing_speed,
        transit_speed=args.transit_speed,
        vertical_speed=args.vertical_speed,
        lift_height=args.lift_height,
        threshold=args.threshold * 1e-3,
        uniform_width=bool(getattr(args, "uniform_width", False)),
    )
    timing = None
    if not args.no_resegment:
        timing = TimingOptions(
            mode="free" if args.free_time else "fixed",
            k_T=args.time_cost,
            method=args.retime_method,
            tracking_weight=float(getattr(args, "tracking_weight", DEFAULT_TRACKING_WEIGHT)),
        )
    bounds = None
    if any(v is not None for v in (args.max_accel, args.max_accel_z, args.max_thrust, args.min_thrust)):
        from ..bounds import BoundSpec

        bounds = BoundSpec(
            max_accel=args.max_accel,
            max_accel_z=args.max_accel_z,
            max_thrust=args.max_thrust,
            min_thrust=args.min_thrust,
            mass=args.mass,
        )
    layout = LayoutOptions(box=args.box, margin=args.margin, fit=args.fit)
    return PlanOptions(
        layout=layout,
        path=path,
        w_g=args.w_g,
        bounds=bounds,
        timing=timing,
        executor=args.executor,
        max_duration=args.max_duration,
    )


#: The command-line flag of each option field that library messages name (``PathOptions.threshold``),
#: with the factor from the field's unit to the flag's (the threshold is in millimetres on the command line).
FLAGS = {
    "PlanOptions.w_g": ("--w-g", 1.0),
    "PlanOptions.executor": ("--executor", 1.0),
    "PlanOptions.bounds": ("--max-accel / --max-accel-z / --max-thrust / --min-thrust", 1.0),
    "PlanOptions.max_duration": ("--max-duration", 1.0),
    "PathOptions.writing_speed": ("--writing-speed", 1.0),
    "PathOptions.transit_speed": ("--transit-speed", 1.0),
    "PathOptions.vertical_speed": ("--vertical-speed", 1.0),
    "PathOptions.lift_height": ("--lift-height", 1.0),
    "PathOptions.threshold": ("--threshold", 1e3),
    "LayoutOptions.box": ("--box", 1.0),
    "LayoutOptions.margin": ("--margin", 1.0),
}

_FIELD = re.compile(r"\b(\w+Options\.\w+)(?: = ([-+0-9.eE]+))?")


def flag_hint(message: str) -> str:
    """``(command line: --writing-speed 0.031 ...)`` for the option fields that ``message`` names
    (``PathOptions.writing_speed = 0.031``; with the value converted to the flag's unit), or ``""``."""
    flags = []
    for field, value in _FIELD.findall(message):
        if field in FLAGS:
            flag, scale = FLAGS[field]
            text = flag if not value else f"{flag} {float(value) * scale:.3g}"
            if text not in flags:
                flags.append(text)
    return f" (command line: {' '.join(flags)})" if flags else ""


def with_flags(error: BaseException) -> BaseException:
    """``error`` (the same object) with :func:`flag_hint` of its message appended, so that a
    library message about ``PlanOptions.w_g`` also names ``--w-g``."""
    hint = flag_hint(str(error))
    if hint:
        error.args = (f"{error}{hint}",)
    return error
