"""What the planning and flying subcommands do: call the library pipeline, stage the files in a
temporary folder inside ``--out`` and move them into place as one set (:class:`jaxcalli._files.OutputSet`)."""

from __future__ import annotations

import time
from pathlib import Path

from .arguments import flight_options, plan_options, with_flags
from .runtime import check_trajectory_files, start_jax

__all__ = ["run_fly", "run_plan", "run_write"]


def report_flights(metrics, log) -> None:
    for m in metrics:
        log(
            f"{m['name']}: flown; RMS position error with the brush down "
            f"{m['rms_position_error_contact_mm']:.1f} mm, ink IoU {m['ink_iou']:.2f}, "
            f"stray ink from transits {m['stray_ink_transit_mm2']:.0f} mm², bearing faults {m['bearing_faults']}"
        )
        for warning in m.get("warnings", ()):
            log(f"warning: {warning}")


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
    from .._files import OutputSet
    from ..trajectory import write_trajectory

    names = [p.name for p in plans]
    failed = None
    with OutputSet(Path(args.out)) as out:
        for plan in plans:
            write_trajectory(plan.trajectory, out.tmp / f"{plan.name}.trajectory.json")
            if not args.no_plot:
                from ..plots import plot_plan

                plot_plan(plan.trajectory, out.tmp / f"{plan.name}.png", turning=plan.waypoints.turning)
        if getattr(args, "fly", False):
            from ..sim import fly_trajectories

            log(f"flying {len(plans)} UAV{'s' if len(plans) > 1 else ''} ...")
            metrics = fly_trajectories([p.trajectory for p in plans], out.tmp, flight_options(args), names=names)
            report_flights(metrics, log)
        if exports is not None:
            failed = _export(plans, exports, out.tmp, log)
        from ..export.cli import stale_exports

        out.commit(log, remove=_stale(names, args) + stale_exports(names, out))  # new plans: no old export matches
    if failed is not None:  # the plans are kept: say which export failed, what would meet it, how to rerun it
        files = " ".join(str(Path(args.out) / f"{n}.trajectory.json") for n in names)
        again = f"jaxcalli export {files} --format {','.join(exports.formats)} --out {args.out}"
        failed.args = (f"{failed} (the plans are written; export them again with: {again} and the option that meets it)",)
        raise failed
    return 0


def _export(plans, exports, folder: Path, log):
    """Build and write the exports into ``folder``; the error when one fails (nothing of them written)."""
    from ..errors import JaxcalliError
    from ..export.cli import export_trajectories

    try:
        export_trajectories([p.trajectory for p in plans], [p.name for p in plans], folder, exports, log)
    except JaxcalliError as e:
        return e
    return None


def _plan_and_write(sources, args, *, names=None, labels=None, options=None) -> int:
    from ..errors import JaxcalliError
    from ..export.cli import export_options

    log = _logger(args)
    exports = export_options(args)  # checked before any planning
    start_jax()  # the inputs are read: now JAX
    from ..pipeline import plan_characters

    try:
        plans = plan_characters(
            sources, options or plan_options(args), names=names, labels=labels, progress=_progress_printer(log)
        )
    except JaxcalliError as e:  # the library names option fields; say the flags too
        with_flags(e)
        raise
    report_bounds(plans, log)
    return _write_plans(plans, args, log, exports)


def report_bounds(plans, log) -> None:
    """For each bounded plan: its per-axis peaks next to the bounds, and which are active."""
    from ..stats import bounds_summary

    for plan in plans:
        summary = bounds_summary(plan.trajectory.stats, (plan.trajectory.problem or {}).get("bounds"))
        if summary is not None:
            log(f"{plan.name}: {summary}")


def run_write(args) -> int:
    from .._files import safe_name
    from ..errors import InputError
    from ..layout import join_on_board
    from ..sources import builtin_character

    text = "".join(args.text.split())
    if not text:
        raise InputError("TEXT is empty: give the characters to write, e.g. jaxcalli write 光")
    chars = [builtin_character(c, box=args.box) for c in text]  # all found before any planning
    if not args.shared_board:
        return _plan_and_write(chars, args)
    options = plan_options(args)
    joined = join_on_board(chars, options.layout, name=text)
    return _plan_and_write([joined], args, names=[safe_name(text)], options=options.replace(layout=None))


def run_plan(args) -> int:
    from .._files import safe_name, unique_names
    from ..sources import load

    sources, names, labels = [], [], []
    for f in args.files:
        chars = _load_handwriting(f, args, load)  # all read before any planning
        stem = _stem(f)
        sources += chars
        names += [stem if len(chars) == 1 else f"{stem}-{ch.name}" for ch in chars]
        labels += [str(f)] * len(chars)
    return _plan_and_write(sources, args, names=unique_names([safe_name(n) for n in names]), labels=labels)


def _stem(path: str) -> str:
    """The output name of a handwriting file: ``x.strokes.json`` (the pad's save) -> ``x``, ``x.svg`` -> ``x``."""
    stem = Path(path).stem
    return stem.removesuffix(".strokes") or stem


def _load_handwriting(path: str, args, load):
    """``load(path)``; a trajectory file given to ``plan`` is refused with where it belongs (fly, export)."""
    from ..errors import InputError, SourceError

    try:
        return load(path, format=args.format, box=args.box, all_shapes=args.svg_all_shapes)
    except SourceError:
        if _is_trajectory_file(path):
            raise InputError(
                f"{path}: is a trajectory file (jaxcalli.trajectory, written by write or plan), not handwriting: "
                f"fly it with `jaxcalli fly {path}` or export it with `jaxcalli export {path} --format crazyflie`"
            ) from None
        raise


def _is_trajectory_file(path: str) -> bool:
    """Whether the file's first 4 KB name the trajectory format (a look, not a parse: it was refused)."""
    import re

    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except OSError:
        return False
    return re.search(rb'"format"\s*:\s*"jaxcalli\.trajectory"', head) is not None


def run_fly(args) -> int:
    from .._files import OutputSet

    check_trajectory_files(args.files)  # refused before JAX starts
    start_jax()
    from ..sim import fly_files
    from ..trajectory import read_trajectory

    for f in args.files:  # every file checked before anything flies
        read_trajectory(f)
    log = _logger(args)
    with OutputSet(Path(args.out)) as out:
        log(f"flying {len(args.files)} UAV{'s' if len(args.files) > 1 else ''} ...")
        metrics = fly_files(args.files, out.tmp, flight_options(args))
        report_flights(metrics, log)
        out.commit(log)
    return 0
