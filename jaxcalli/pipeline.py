"""The character pipeline as one library call: handwriting in, a checked, flyable plan out.

:func:`plan_character` does what ``jaxcalli write`` and ``jaxcalli plan`` do for one character:
load the source, lay it out on the board, find the turning points, build the brush path, solve
the minimum-jerk QP (with bounds if asked), re-segment the waypoint times, check the plan, and
retry more slowly when the check fails. :func:`plan_characters` does it for several at once,
re-segmenting them in one batched call (:func:`jaxcalli.plan_batch`) when that applies.

A source is a :class:`~jaxcalli.strokes.Character` (in source units; laid out with
``options.layout``, or already in board metres when ``options.layout`` is None), a path to a
handwriting file (SVG, jaxcalli JSON, InkML, Make Me a Hanzi), or a one-character string naming
a built-in character (KanjiVG, or the bundled Make Me a Hanzi files).
"""

from __future__ import annotations

import os
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ._checks import require_x64
from ._files import safe_name, unique_names
from .errors import BoundsFitWarning, InfeasibleError, InputError, PlanCheckError, SolverError
from .layout import layout_character
from .options import PlanOptions, TimingOptions
from .path import PlanCheck, Waypoints, build_waypoints, check_plan
from .strokes import Character
from .trajectory import Trajectory

__all__ = ["Plan", "ProgressEvent", "Source", "load_sources", "plan_character", "plan_characters"]

Source = Character | str | os.PathLike
"""What :func:`plan_character` plans: a character, a handwriting file, or a built-in character."""


class Plan(NamedTuple):
    """One planned character.

    Attributes:
        name: the output name (safe as a file name; unique within one :func:`plan_characters` call).
        label: where the character came from, for messages (a file, or ``'光'``).
        trajectory: the plan; its ``stats`` hold the planner's figures plus the check's
            (``ink_error_m``, ``min_transit_height_m``), ``time_scale`` (how much slower than the
            path's times it was planned) and ``times`` (``"re-segmented"`` or ``"path times"``).
        board: the character on the board, in metres.
        waypoints: the waypoints with the times actually planned (re-segmented when they were).
        check: :func:`~jaxcalli.path.check_plan` of the trajectory.
    """

    name: str
    label: str
    trajectory: Trajectory
    board: Character
    waypoints: Waypoints
    check: PlanCheck


class ProgressEvent(NamedTuple):
    """A progress report of :func:`plan_characters` (``message`` is for people).

    ``stage`` is one of ``"prepared"`` (waypoints built), ``"resegment"`` (an iteration report:
    ``iteration`` and ``value``, the objective; ``name`` is ``"batch"`` for a batched call),
    ``"batch"`` (a batched re-segmentation starts or ends), ``"retry"`` (a check failed and the
    plan is made again) and ``"planned"``.
    """

    name: str
    stage: str
    message: str
    iteration: int | None = None
    value: float | None = None


ProgressCallback = Callable[[ProgressEvent], None]


class _Job(NamedTuple):
    name: str
    label: str
    character: Character


def load_sources(sources: Sequence[Source], options: PlanOptions = PlanOptions()) -> list[tuple[str, str, Character]]:
    """``(name, label, character)`` for every character of ``sources`` (a file may hold several),
    all read before any planning; names are safe file names, unique."""
    from .sources import builtin_character, load

    box = options.layout.box if options.layout is not None else 1.0
    out = []
    for src in sources:
        if isinstance(src, Character):
            out.append((src.name or "character", f"'{src.name}'" if src.name else "character", src))
        elif isinstance(src, str) and len(src) == 1:
            out.append((src, f"'{src}'", builtin_character(src, box=box)))
        elif isinstance(src, (str, os.PathLike)):
            chars = load(src, box=box)
            stem = Path(src).stem
            for ch in chars:
                out.append((stem if len(chars) == 1 else f"{stem}-{ch.name}", str(src), ch))
        else:
            raise InputError(
                f"a source must be a jaxcalli.Character, a handwriting file path or one built-in character, "
                f"got {type(src).__name__}"
            )
    names = unique_names([safe_name(n) for n, _, _ in out])
    return [(n, label, ch) for n, (_, label, ch) in zip(names, out)]


def plan_character(source: Source, options: PlanOptions = PlanOptions(), *, name: str | None = None,
                   progress: ProgressCallback | None = None) -> Plan:
    """Plan one character: load, lay out, path, solve, re-segment, check (see the module doc).

    Args:
        source: a :class:`~jaxcalli.strokes.Character`, a handwriting file (one character) or a
            one-character string naming a built-in character.
        options: :class:`~jaxcalli.PlanOptions` (the defaults of ``jaxcalli write``).
        name: the output name (default: the character's, or the file's stem).
        progress: optional callback taking a :class:`ProgressEvent`.

    Raises:
        SourceError / InputError: the source cannot be read, or an option is wrong.
        InfeasibleError: the bounds cannot be met; the message says the shortest time and speeds.
        PlanCheckError: no attempt passes :func:`~jaxcalli.path.check_plan`.
    """
    require_x64("plan_character")
    plans = plan_characters([source], options, names=None if name is None else [name], progress=progress)
    if len(plans) != 1:
        raise InputError(f"{source}: holds {len(plans)} characters; use plan_characters for several")
    return plans[0]


def plan_characters(sources: Sequence[Source], options: PlanOptions = PlanOptions(), *,
                    names: Sequence[str] | None = None, labels: Sequence[str] | None = None,
                    progress: ProgressCallback | None = None) -> list[Plan]:
    """Plan several characters (see :func:`plan_character`); one :class:`Plan` per character, in order.

    Without bounds and with re-segmentation, several characters are re-segmented in one batched,
    ``vmap``-ed call (:func:`jaxcalli.plan_batch`). ``names`` and ``labels`` (for messages)
    override the defaults, one per character.
    """
    require_x64("plan_characters")
    if not isinstance(options, PlanOptions):
        raise InputError(f"options must be a jaxcalli.PlanOptions, got {type(options).__name__}")
    report = progress or (lambda event: None)
    loaded = load_sources(list(sources), options)
    for what, given, k in (("names", names, 0), ("labels", labels, 1)):
        if given is not None:
            if len(given) != len(loaded):
                raise InputError(f"{what} has {len(given)} entries for {len(loaded)} characters")
            loaded = [tuple(str(g) if i == k else v for i, v in enumerate(row)) for g, row in zip(given, loaded)]
    jobs = [_Job(n, label, ch) for n, label, ch in loaded]
    prepared = [_prepare(job, options, report) for job in jobs]
    if options.bounds is None and options.solver == "auto":
        return _plan_padded(jobs, prepared, options, report)
    return [_plan(job, board, wp, options, report) for job, (board, wp) in zip(jobs, prepared)]


def _prepare(job: _Job, options: PlanOptions, report: ProgressCallback) -> tuple[Character, Waypoints]:
    from .spans import default_spans

    try:
        board = job.character if options.layout is None else layout_character(job.character, options.layout)
        wp = build_waypoints(board, options.path)
        default_spans(len(wp.times), wp.times[-1])  # refuses a plan over MAX_SPANS before anything is built
    except InputError as e:  # name the file or character the error is about
        if str(e).startswith(job.label):
            raise
        raise InputError(f"{job.label}: {e}") from None
    n_turn = sum(len(q) for q in wp.turning)
    report(ProgressEvent(job.name, "prepared",
                         f"{job.name}: {len(board.strokes)} strokes, {n_turn} turning points, {len(wp.times)} waypoints; planning ..."))
    return board, wp


class _Step(NamedTuple):
    label: str  # "re-segmented" or "path times"
    slow: float  # time scale against the path's times
    resegment: bool


def _schedule(options: PlanOptions) -> list[_Step]:
    """Re-segmented times first, then the path's own times, then ``retries`` times 1.5 times slower."""
    steps = [_Step("re-segmented", 1.0, True)] if options.timing is not None else []
    return steps + [_Step("path times", 1.5**k, False) for k in range(options.retries + 1)]


def _plan_padded(jobs, prepared, options: PlanOptions, report: ProgressCallback) -> list[Plan]:
    """Unbounded plans through :func:`jaxcalli.plan_batch`: padded to size buckets, so one compiled
    program serves every character of a bucket; each step of :func:`_schedule` is one call for the
    characters whose plan has not passed its checks yet."""
    from .batched import plan_batch
    from .planner import make_problem
    from .spans import default_spans

    spans = [default_spans(len(wp.times), wp.times[-1]) for _, wp in prepared]
    plans: list[Plan | None] = [None] * len(jobs)
    pending, checks = list(range(len(jobs))), {}
    schedule = _schedule(options)
    for k, step in enumerate(schedule):
        if not pending:
            break
        problems = [make_problem(prepared[i][1].points, prepared[i][1].times * step.slow, prepared[i][1].weights,
                                 w_g=options.w_g, spans=spans[i])[0] for i in pending]
        if step.resegment and len(pending) > 1:
            report(ProgressEvent("batch", "batch", f"re-segmenting {len(pending)} characters in one batched call ..."))
        t0 = time.perf_counter()
        results = plan_batch(problems, [spans[i] for i in pending], resegment=step.resegment,
                             options=options.timing or TimingOptions(), executor=options.executor,
                             progress=_iteration_reporter("batch" if len(pending) > 1 else jobs[pending[0]].name, report))
        seconds = time.perf_counter() - t0
        if step.resegment and len(pending) > 1:
            report(ProgressEvent("batch", "batch", f"re-segmented {len(pending)} characters ({seconds:.1f} s)"))
        still = []
        for i, problem, result in zip(pending, problems, results):
            plan, chk = _checked(jobs[i], *prepared[i], result, problem, step, options, len(pending) > 1, seconds)
            if plan is not None:
                plans[i] = plan
                report(ProgressEvent(jobs[i].name, "planned", _planned_message(jobs[i].name, plan.trajectory, chk, step.label, seconds)))
                continue
            still.append(i)
            checks[i] = chk
            if k + 1 < len(schedule):
                nxt = schedule[k + 1]
                again = "at the path's own times" if nxt.slow == 1.0 else f"{nxt.slow:g}x slower"
                report(ProgressEvent(jobs[i].name, "retry", f"{jobs[i].name}: check failed ({chk.messages[0]}); planning again {again}"))
        pending = still
    if pending:
        raise _check_failure(jobs[pending[0]], checks[pending[0]], options)
    return plans


def _checked(job: _Job, board: Character, wp: Waypoints, result, problem, step: _Step, options: PlanOptions,
             batched: bool, seconds: float):
    """The trajectory of one batched result and its check: ``(Plan or None, PlanCheck)``."""
    from .assemble import assemble_trajectory
    from .stats import resegment_stats

    resegment = None
    if step.resegment:
        resegment = resegment_stats(result.timing, options.timing, float(problem.duration))
        if batched:
            resegment["batched"] = True
    segment = {"segment_cost": float(result.segment_cost), "segment_cost_grad": np.asarray(result.segment_cost_grad).tolist()}
    traj = assemble_trajectory(result.problem, result.spans, result.solution, np.asarray(wp.pen_down), name=job.name,
                               board_z=options.path.board_z, strokes=tuple(s.points for s in board.strokes),
                               solver="banded", segment=segment, resegment=resegment)
    used = wp.retimed(np.asarray(traj.problem["waypoints"]["t"]))
    chk = check_plan(traj, board, used, options.path)
    if not chk.ok:
        return None, chk
    stats = {**traj.stats, "ink_error_m": chk.ink_error, "min_transit_height_m": chk.min_transit_height,
             "time_scale": step.slow, "times": step.label}
    if resegment is not None:  # the block last, as the files have always had it
        stats["resegment"] = stats.pop("resegment")
    return Plan(job.name, job.label, traj.replace(stats=stats), board, used, chk), chk


def _check_failure(job: _Job, chk: PlanCheck, options: PlanOptions) -> PlanCheckError:
    advice = "a smaller --w-g, lower speeds" + (" or looser bounds" if options.bounds is not None else "")
    return PlanCheckError(f"{job.label}: the plan fails its checks: {'; '.join(chk.messages)} (try {advice})")


def _iteration_reporter(name: str, report: ProgressCallback):
    def progress(iteration, objective, stationarity, step):
        it, value = int(np.max(iteration)), float(np.max(objective))
        report(ProgressEvent(name, "resegment", f"{name}: re-segmenting, iteration {it}, cost {value:.4g}", it, value))

    return progress


def _plan(job: _Job, board: Character, wp: Waypoints, options: PlanOptions, report: ProgressCallback) -> Plan:
    """Plan and check one job with :func:`jaxcalli.plan_waypoints` (bounds, or an explicit solver); the
    first step of :func:`_schedule` whose plan passes :func:`check_plan` wins."""
    from .planner import plan_waypoints
    from .spans import default_spans

    spans = default_spans(len(wp.times), wp.times[-1])
    strokes = [s.points for s in board.strokes]
    schedule = _schedule(options)
    for i, step in enumerate(schedule):
        t0 = time.perf_counter()
        times = wp.times * step.slow
        try:
            with warnings.catch_warnings():  # the check below refuses (and retries) what the warning is about
                warnings.simplefilter("ignore", BoundsFitWarning)
                traj = plan_waypoints(wp.points, times, wp.weights, wp.pen_down, w_g=options.w_g, name=job.name,
                                      board_z=options.path.board_z, strokes=strokes, bounds=options.bounds,
                                      resegment=options.timing if step.resegment else None, spans=spans,
                                      solver=options.solver,
                                      progress=_iteration_reporter(job.name, report) if step.resegment else None)
        except InfeasibleError as e:
            raise _infeasible(job, e, times, options) from None
        except SolverError as e:  # near the feasibility threshold: the slower steps have room to spare
            if i + 1 == len(schedule):
                raise SolverError(f"{job.label}: {e}") from None
            nxt = schedule[i + 1]
            again = "at the path's own times" if nxt.slow == 1.0 else f"{nxt.slow:g}x slower"
            report(ProgressEvent(job.name, "retry", f"{job.name}: {e}; planning again {again}"))
            continue
        used = wp.retimed(np.asarray(traj.problem["waypoints"]["t"]))
        chk = check_plan(traj, board, used, options.path)
        if chk.ok:
            stats = {**traj.stats, "ink_error_m": chk.ink_error, "min_transit_height_m": chk.min_transit_height,
                     "time_scale": step.slow, "times": step.label}
            if "resegment" in stats:
                stats["resegment"] = stats.pop("resegment")
            traj = traj.replace(stats=stats)
            report(ProgressEvent(job.name, "planned", _planned_message(job.name, traj, chk, step.label, time.perf_counter() - t0)))
            return Plan(job.name, job.label, traj, board, used, chk)
        if i + 1 < len(schedule):
            nxt = schedule[i + 1]
            again = "at the path's own times" if nxt.slow == 1.0 else f"{nxt.slow:g}x slower"
            report(ProgressEvent(job.name, "retry", f"{job.name}: check failed ({chk.messages[0]}); planning again {again}"))
    raise _check_failure(job, chk, options)


def _planned_message(name: str, traj: Trajectory, chk: PlanCheck, label: str, seconds: float) -> str:
    transit = (f"lowest transit {chk.min_transit_height * 1e3:.0f} mm"
               if np.isfinite(chk.min_transit_height) else "no transit")
    return (f"{name}: {traj.duration:.1f} s ({label}), pen-down path within {chk.ink_error * 1e3:.1f} mm "
            f"of the strokes, {transit}, peak |a| {traj.stats['peak_acceleration_norm_m_per_s2']:.2f} m/s² ({seconds:.1f} s)")


def _infeasible(job: _Job, e: InfeasibleError, times: np.ndarray, options: PlanOptions) -> InfeasibleError:
    hint = ""
    if e.min_duration is not None:
        factor = e.min_duration / float(times[-1])
        p = options.path
        hint = (f"; write {factor:.3g}x slower (e.g. --writing-speed {p.writing_speed / factor:.3g} "
                f"--transit-speed {p.transit_speed / factor:.3g} --vertical-speed "
                f"{p.vertical_speed / factor:.3g}) or loosen the bounds")
    return InfeasibleError(f"{job.label}: {e}{hint}", e.min_duration)
