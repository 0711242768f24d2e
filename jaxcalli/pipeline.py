"""The character pipeline as one library call: handwriting in, a checked, flyable plan out.

:func:`plan_character` does what ``jaxcalli write`` and ``jaxcalli plan`` do for one character:
load the source, lay it out on the board, find the turning points, build the brush path
(:func:`prepare`), then one planning loop (:func:`plan_prepared`) over a schedule of steps
(re-segmented times, the path's own times, then slower): each step solves the minimum-jerk QP of
every character still pending (re-segmenting its times inside the solve when the step says so),
checks each plan, and leaves the characters that fail their check for the next step.
:func:`plan_characters` does it for several at once, in one batched call
(:func:`jaxcalli.plan_batch`) per step when that applies.

Failures are values: :func:`plan_prepared` returns one :class:`Plan` or :class:`PlanFailure` per
character, so one character that cannot be planned does not stop the others;
:func:`plan_characters` raises the first failure.

A source is a :class:`~jaxcalli.strokes.Character` (in source units; laid out with
``options.layout``, or already in board metres when ``options.layout`` is None), a path to a
handwriting file (SVG, jaxcalli JSON, InkML, Make Me a Hanzi), or a one-character string naming
a built-in character (KanjiVG, or the bundled Make Me a Hanzi files).

Messages name the quantity and its option field (``PathOptions.writing_speed = 0.05 m/s``), not
a command-line flag; the ``jaxcalli`` command adds its flags (:func:`jaxcalli.cli.arguments.with_flags`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from ._checks import require_x64
from ._files import safe_name, unique_names
from .errors import InfeasibleError, InputError, JaxcalliError, SolverError
from .layout import layout_character
from .options import PlanOptions
from .path import build_waypoints
from .plan_result import Plan, PlanFailure, check_failure, check_step, labelled, planned_message
from .plan_step import Prepared, ProgressCallback, ProgressEvent, Step, ignore_progress, is_batched, schedule, solve_step
from .strokes import Character
from .trajectory import Trajectory

__all__ = [
    "Plan",
    "PlanFailure",
    "Prepared",
    "ProgressEvent",
    "Source",
    "check_options",
    "is_batched",
    "load_sources",
    "plan_character",
    "plan_characters",
    "plan_prepared",
    "prepare",
]

Source = Character | str | os.PathLike
"""What :func:`plan_character` plans: a character, a handwriting file, or a built-in character."""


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


def check_options(options: PlanOptions) -> PlanOptions:
    """``options``, or an :class:`InputError`: not a :class:`~jaxcalli.PlanOptions`, or the executor
    ``"vmap"`` with an explicit solver (``executor`` is how :func:`jaxcalli.plan_batch` runs a step;
    with an explicit solver each character is planned on its own spline, so there is no common
    padded program to ``vmap``)."""
    if not isinstance(options, PlanOptions):
        raise InputError(f"options must be a jaxcalli.PlanOptions, got {type(options).__name__}")
    if options.executor == "vmap" and not is_batched(options):
        raise InputError(
            f"executor 'vmap' (PlanOptions.executor) runs characters padded to common sizes, which solver 'auto' "
            f"does; with solver {options.solver!r} (PlanOptions.solver) each character is planned on its own spline: "
            "use executor 'loop', 'threads' or 'auto'"
        )
    return options


def plan_character(
    source: Source, options: PlanOptions = PlanOptions(), *, name: str | None = None, progress: ProgressCallback | None = None
) -> Plan:
    """Plan one character: load, lay out, path, solve, re-segment, check (see the module doc).

    Args:
        source: a :class:`~jaxcalli.strokes.Character`, a handwriting file (one character) or a
            one-character string naming a built-in character.
        options: :class:`~jaxcalli.PlanOptions` (the defaults of ``jaxcalli write``).
        name: the output name (default: the character's, or the file's stem).
        progress: optional callback taking a :class:`ProgressEvent`.

    Raises:
        SourceError / InputError: the source cannot be read, or an option is wrong.
        InfeasibleError: the plan is longer than ``options.max_duration``; the message names the time it needs.
        PlanCheckError: no attempt passes :func:`~jaxcalli.path.check_plan`.
    """
    require_x64("plan_character")
    plans = plan_characters([source], options, names=None if name is None else [name], progress=progress)
    if len(plans) != 1:
        raise InputError(f"{source}: holds {len(plans)} characters; use plan_characters for several")
    return plans[0]


def plan_characters(
    sources: Sequence[Source],
    options: PlanOptions = PlanOptions(),
    *,
    names: Sequence[str] | None = None,
    labels: Sequence[str] | None = None,
    progress: ProgressCallback | None = None,
) -> list[Plan]:
    """Plan several characters (see :func:`plan_character`); one :class:`Plan` per character, in order.

    Every source is read and prepared before any planning. Without bounds, each step of the
    planning loop is one batched call (:func:`jaxcalli.plan_batch`) for the characters still
    pending. ``names`` and ``labels`` (for messages) override the defaults, one per character.

    Raises:
        JaxcalliError: the first failure's error (see :func:`plan_character`), in the order of
            the characters, after all were planned; :func:`plan_prepared` returns them as values.
    """
    require_x64("plan_characters")
    check_options(options)
    report = progress or ignore_progress
    loaded = load_sources(list(sources), options)
    for what, given, k in (("names", names, 0), ("labels", labels, 1)):
        if given is not None:
            if len(given) != len(loaded):
                raise InputError(f"{what} has {len(given)} entries for {len(loaded)} characters")
            loaded = [(str(g), row[1], row[2]) if k == 0 else (row[0], str(g), row[2]) for g, row in zip(given, loaded)]
    prepared = [prepare(ch, options, name=n, label=label, progress=report) for n, label, ch in loaded]
    plans = []
    for outcome in plan_prepared(prepared, options, progress=report):
        if isinstance(outcome, PlanFailure):
            raise outcome.error
        plans.append(outcome)
    return plans


def prepare(
    source: Source,
    options: PlanOptions = PlanOptions(),
    *,
    name: str | None = None,
    label: str | None = None,
    progress: ProgressCallback | None = None,
) -> Prepared:
    """Load one character (unless ``source`` is a :class:`~jaxcalli.strokes.Character`), lay it out
    on the board, build its brush path and count its spline spans; reports ``"prepared"``.

    Raises:
        InputError: (or a subclass such as SourceError; the message starts with the label) the
            source cannot be read or holds several characters, the plan would need more than
            :data:`~jaxcalli.limits.MAX_SPANS` spans, or the re-segmentation cannot hold the
            path's segments (:meth:`~jaxcalli.TimingOptions.check`).
    """
    from .spans import default_spans

    if isinstance(source, Character):
        character, label = source, label or (f"'{source.name}'" if source.name else "character")
        name = name or source.name or "character"
    else:
        loaded = load_sources([source], options)
        if len(loaded) != 1:
            raise InputError(f"{source}: holds {len(loaded)} characters; prepare takes one (see load_sources)")
        [(default_name, default_label, character)] = loaded
        name, label = name or default_name, label or default_label
    try:
        board = character if options.layout is None else layout_character(character, options.layout)
        wp = build_waypoints(board, options.path)
        spans = default_spans(len(wp.times), wp.times[-1])  # refuses a plan over MAX_SPANS before anything is built
        if options.timing is not None:
            options.timing.check(len(wp.times) - 1, float(wp.times[-1]))
    except InputError as e:  # name the file or character the error is about
        raise labelled(e, label) from None
    n_turn = sum(len(q) for q in wp.turning)
    (progress or ignore_progress)(
        ProgressEvent(
            name,
            "prepared",
            f"{name}: {len(board.strokes)} strokes, {n_turn} turning points, {len(wp.times)} waypoints; planning ...",
        )
    )
    return Prepared(name, label, board, wp, spans)


def plan_prepared(
    prepared: Sequence[Prepared], options: PlanOptions = PlanOptions(), *, progress: ProgressCallback | None = None
) -> list[Plan | PlanFailure]:
    """The planning loop: one :class:`Plan` or :class:`PlanFailure` per prepared character, in order.

    Each step of the schedule (re-segmented times, the path's times, then ``options.retries``
    times 1.5 times slower) solves every pending character (:func:`~jaxcalli.plan_step.solve_step`),
    checks each plan (:func:`~jaxcalli.path.check_plan`) and keeps those that fail for the next step. A
    failed check or a :class:`SolverError` is retried at the next step; any other
    :class:`JaxcalliError` ends that character's planning. A character's failure never stops the others.

    With bounds (``options.bounds``), the loop plans without them first; each unbounded plan's
    times are then stretched just enough to meet the bounds (:mod:`jaxcalli.scale_search`: a
    bracket from the plan itself and an LP, then a bisection with the bounded QP and the check), so
    that every bound plans.
    """
    require_x64("plan_prepared")
    check_options(options)
    report = progress or ignore_progress
    if options.bounds is None:
        outcomes = _planning_loop(prepared, options, report)
    else:
        from .scale_search import plan_bounded

        unbounded = _planning_loop(prepared, options.replace(bounds=None), _as_unbounded(report))
        outcomes = plan_bounded(prepared, unbounded, options, report)
    return [_within_time(o, options) for o in outcomes]


def _within_time(outcome: Plan | PlanFailure, options: PlanOptions) -> Plan | PlanFailure:
    """``outcome``, or a :class:`PlanFailure` when its plan is longer than ``options.max_duration``."""
    if options.max_duration is None or isinstance(outcome, PlanFailure):
        return outcome
    T = outcome.trajectory.duration
    if T <= options.max_duration:
        return outcome
    from .qp.feasibility import round_up

    need = round_up(T, 4)
    if options.bounds is not None:
        why = (
            f"the fastest plan that meets the bounds takes {need:.4g} s (planned and checked), more than "
            f"PlanOptions.max_duration = {options.max_duration:g} s: allow {need:.4g} s or loosen the bounds (PlanOptions.bounds)"
        )
    else:
        factor = T / options.max_duration
        p = options.path
        why = (
            f"the plan takes {need:.4g} s, more than PlanOptions.max_duration = {options.max_duration:g} s: allow "
            f"{need:.4g} s or write {factor:.3g}x faster (PathOptions.writing_speed = {p.writing_speed * factor:.3g} m/s, "
            f"PathOptions.transit_speed = {p.transit_speed * factor:.3g} m/s)"
        )
    return PlanFailure(outcome.name, outcome.label, InfeasibleError(f"{outcome.label}: {why}", min_duration=T))


def _as_unbounded(report: ProgressCallback) -> ProgressCallback:
    """``report`` for the unbounded pass of a bounded plan: its plans are reported as ``"unbounded"``
    (:func:`~jaxcalli.plan_step.ignore_progress` stays itself)."""
    if report is ignore_progress:
        return report

    def unbounded(event: ProgressEvent) -> None:
        if event.stage == "planned":
            event = event._replace(stage="unbounded", message=f"without the bounds: {event.message}")
        report(event)

    return unbounded


def _planning_loop(prepared: Sequence[Prepared], options: PlanOptions, report: ProgressCallback) -> list[Plan | PlanFailure]:
    """The loop over the schedule's steps (see :func:`plan_prepared`)."""
    outcomes: list[Plan | PlanFailure | None] = [None] * len(prepared)
    pending = list(range(len(prepared)))
    steps = schedule(options)
    for k, step in enumerate(steps):
        nxt = steps[k + 1] if k + 1 < len(steps) else None
        solved = solve_step([prepared[i] for i in pending], step, options, report) if pending else []
        for i, (result, seconds) in zip(pending, solved):
            outcomes[i] = _outcome(prepared[i], result, seconds, step, nxt, options, report)
        pending = [i for i in pending if outcomes[i] is None]
    return [o for o in outcomes if o is not None]  # every character has its outcome by the last step


def _outcome(
    prep: Prepared,
    result: Trajectory | JaxcalliError,
    seconds: float,
    step: Step,
    nxt: Step | None,
    options: PlanOptions,
    report: ProgressCallback,
) -> Plan | PlanFailure | None:
    """What one step made of one character: its :class:`Plan`, its final :class:`PlanFailure`, or
    None when it is to be planned again at step ``nxt``."""
    if isinstance(result, JaxcalliError):
        if isinstance(result, SolverError) and nxt is not None:  # near the feasibility threshold: slower has room
            report(ProgressEvent(prep.name, "retry", _retry_message(prep.name, str(result), nxt)))
            return None
        return PlanFailure(prep.name, prep.label, labelled(result, prep.label))
    plan, chk = check_step(prep, result, step, options)
    if plan is not None:
        report(ProgressEvent(prep.name, "planned", planned_message(prep.name, plan.trajectory, chk, step.label, seconds)))
        return plan
    if nxt is not None:
        report(ProgressEvent(prep.name, "retry", _retry_message(prep.name, f"check failed ({chk.messages[0]})", nxt)))
        return None
    return PlanFailure(prep.name, prep.label, check_failure(prep, chk, options))


def _retry_message(name: str, why: str, nxt: Step) -> str:
    again = "at the path's own times" if nxt.slow == 1.0 else f"{nxt.slow:g}x slower"
    return f"{name}: {why}; planning again {again}"
