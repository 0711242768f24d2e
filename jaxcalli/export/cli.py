"""Command-line pieces of the exports: ``jaxcalli export`` and ``--export`` on ``write`` / ``plan``.

    jaxcalli export out/光.trajectory.json --format crazyflie,setpoints,skyc --out flight
    jaxcalli export out/*.trajectory.json --format skyc --origin 0,0,1.2 --yaw 90
    jaxcalli write 一马当先 --export crazyflie,setpoints,skyc
    jaxcalli write 光 --export crazyflie                 # parts of <= 31 pieces (4 KB) each, and a manifest
    jaxcalli write 光 --export crazyflie --split-strokes # one part a stroke

This module imports only argparse at load time (``jaxcalli --help`` stays quick); the rest is
imported when a command runs. Option values are checked by :class:`~jaxcalli.export.files.ExportOptions`
(one-line :class:`~jaxcalli.errors.InputError`, exit code 2), before any planning.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from pathlib import Path

__all__ = ["add_export_command", "export_options", "export_parent", "export_trajectories", "run_export", "stale_exports"]

_FORMATS = "crazyflie, setpoints, skyc"


def export_parent(*, planning: bool) -> argparse.ArgumentParser:
    """A parent parser with the export options; ``planning`` adds ``--export FORMAT[,FORMAT]`` (write/plan)."""
    p = argparse.ArgumentParser(add_help=False)
    g = p.add_argument_group("exports for flight stacks (docs/export.md)")
    if planning:
        g.add_argument(
            "--export", metavar="FORMAT[,FORMAT]", default=None, help=f"also export the plans: {_FORMATS} (comma-separated)"
        )
    g.add_argument(
        "--origin",
        metavar="X,Y,Z",
        action="append",
        default=None,
        help="where the board frame's origin lies in the world, metres (once: boards side by side from "
        "there; or once per trajectory; default 0,0,0)",
    )
    g.add_argument(
        "--yaw", metavar="DEG", default="0", help="rotation of the boards about world z, degrees counter-clockwise (default: 0)"
    )
    g.add_argument(
        "--spacing", metavar="M", default=None, help="distance between side-by-side boards (default: the box size plus 0.5 m)"
    )
    g.add_argument(
        "--min-gap",
        metavar="M",
        default="0.5",
        help="refuse paths of two trajectories closer than this, horizontally (default: 0.5; 0: no check)",
    )
    g.add_argument(
        "--max-pieces",
        metavar="N",
        default="255",
        help="Crazyflie: most pieces in one part (default: 255, the firmware's uint8 count); each part also fits "
        "--memory-bytes, and a writing that one part cannot hold is split into parts at pen-up hovers",
    )
    g.add_argument(
        "--memory-bytes",
        metavar="B",
        default="4096",
        help="Crazyflie: trajectory memory of one upload, bytes; a raw piece takes 132 (default: 4096, so 31 pieces a part)",
    )
    g.add_argument(
        "--tolerance-mm",
        metavar="MM",
        default="2",
        help="Crazyflie: largest accepted deviation of the re-fitted degree-7 pieces from the trajectory, millimetres (default: 2)",
    )
    g.add_argument(
        "--split-strokes",
        action="store_true",
        help="Crazyflie: one part per brush-down stroke with its approach and lift (by default strokes share a part "
        "where they fit)",
    )
    g.add_argument("--rate", metavar="HZ", default="100", help="setpoints: rate in Hz (default: 100)")
    g.add_argument(
        "--frame",
        metavar="FRAME",
        default="enu",
        help="setpoints: enu (x east, y north, z up) or ned (PX4 / MAVSDK) (default: enu)",
    )
    return p


def add_export_command(sub, common: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Register ``jaxcalli export`` on the subparsers ``sub``; ``common`` gives --out, -q, --debug."""
    p = sub.add_parser(
        "export",
        parents=[common, export_parent(planning=False)],
        help="export trajectory files for Crazyflie, PX4/MAVSDK or Skybrush",
        description="Export each TRAJECTORY file (jaxcalli.trajectory JSON) for a flight stack: Crazyflie / "
        "Crazyswarm2 polynomial CSV (NAME.crazyflie.csv), a setpoint stream (NAME.setpoints.csv: "
        "position, velocity, acceleration at --rate Hz, ENU or NED) or a Skybrush show (NAME.skyc, "
        "show.skyc for several files). Every file is read back and checked against the spline "
        "before anything is written.",
    )
    p.add_argument("files", metavar="TRAJECTORY", nargs="+", help="trajectory files")
    p.add_argument("--format", metavar="FORMAT[,FORMAT]", required=True, help=f"{_FORMATS} (comma-separated)")
    p.set_defaults(func=run_export, reads_first=True)
    return p


def _number(option: str, text, kind=float):
    from ..errors import InputError

    if text is None:
        return None
    try:
        return kind(text)
    except (TypeError, ValueError):
        what = "an integer" if kind is int else "a number"
        raise InputError(f"{option} {text!r}: expected {what}") from None


def export_options(args, formats: str | None = None):
    """The :class:`~jaxcalli.export.files.ExportOptions` of parsed ``args`` (None when nothing is to be exported)."""
    from .files import ExportOptions
    from .placement import parse_origin

    formats = formats if formats is not None else getattr(args, "export", None)
    if formats is None:
        return None
    return ExportOptions(
        formats=tuple(f.strip().lower() for f in formats.split(",")),
        origins=tuple(parse_origin(o) for o in (args.origin or ())),
        yaw_deg=_number("--yaw", args.yaw),
        spacing=_number("--spacing", args.spacing),
        box=getattr(args, "box", None),
        min_gap=_number("--min-gap", args.min_gap),
        max_pieces=_number("--max-pieces", args.max_pieces, int),
        memory_bytes=_number("--memory-bytes", args.memory_bytes, int),
        tolerance_mm=_number("--tolerance-mm", args.tolerance_mm),
        split_strokes=bool(args.split_strokes),
        rate_hz=_number("--rate", args.rate),
        frame=str(args.frame).lower(),
    )


def export_trajectories(
    trajectories: Sequence, names: Sequence[str], out_dir, options, log: Callable[[str], None] = print
) -> list[Path]:
    """Build, check and then write every export of ``trajectories`` into ``out_dir``; the paths written."""
    from .files import build_exports, write_exports

    return write_exports(build_exports(trajectories, names, options, log), out_dir)


_PATTERNS = {
    "crazyflie": ("{}.crazyflie.csv", "{}.crazyflie.json", "{}.crazyflie.part*.csv"),
    "setpoints": ("{}.setpoints.csv",),
    "skyc": ("{}.skyc",),
}


def stale_exports(names: Sequence[str], out, formats: Sequence[str] | None = None) -> list[str]:
    """Export files in ``out.out`` of an earlier run for ``names`` that this run (staged in the
    :class:`~jaxcalli._files.OutputSet` ``out``) does not write again, in ``formats`` (None: all,
    as after new plans, which no earlier export matches)."""
    folder = Path(out.out)
    if not folder.is_dir():
        return []
    formats = tuple(_PATTERNS) if formats is None else formats
    staged = set(out.staged())
    found = {p.name for n in names for f in formats for pattern in _PATTERNS[f] for p in folder.glob(pattern.format(n))}
    return sorted(found - staged)


def _name(path: str) -> str:
    name = Path(path).name
    for suffix in (".trajectory.json", ".json"):
        if name.endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)]
    return Path(path).stem or "trajectory"


def run_export(args) -> int:
    """``jaxcalli export``: read every file first, then build, check and write the exports."""
    from ..cli.runtime import check_trajectory_files, start_jax
    from ..errors import InputError

    options = export_options(args, args.format)
    check_trajectory_files(args.files)  # a file that cannot be read is refused before JAX starts
    start_jax()
    from ..trajectory import read_trajectory

    trajectories = [read_trajectory(f) for f in args.files]
    names = [_name(f) for f in args.files]
    if len(set(names)) != len(names):
        raise InputError(f"two TRAJECTORY files have the same name ({', '.join(names)}): their exports would collide")
    from .._files import OutputSet

    log = (lambda *a: None) if args.quiet else (lambda msg: print(msg, flush=True))
    with OutputSet(Path(args.out)) as out:  # every file built and checked, then published as a set
        export_trajectories(trajectories, names, out.tmp, options, log)
        out.commit(log, remove=stale_exports(names, out, options.formats))
    return 0
