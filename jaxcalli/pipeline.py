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
from typing import NamedTuple

import numpy as np

from ._checks import require_x64
from ._files import safe_name, unique_names
from .errors import InfeasibleError, InputError, JaxcalliError, PlanCheckError, SolverError
from .layout import layout_character
from .options import PlanOptions
from .path import PlanCheck, Waypoints, build_waypoints, check_plan
from .plan_step import Prepared, ProgressCallback, ProgressEvent, Step, is_batched, schedule, solve_step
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


class PlanFailure(NamedTuple):
    """A character that could not be planned: its ``name``, ``label`` and the ``error`` (a
    :class:`~jaxcalli.errors.JaxcalliError` whose message starts with the label)."""

    name: str
    label: str
    error: BaseException

    @property
    def reason(self) -> str:
        """The error's class name (``"PlanCheckError"``, ``"InfeasibleError"``, ...)."""
        return type(self.error).__name__

    @property
    def message(self) -> str:
        """The error's message on one line."""
        return " ".join(str(self.error).split()) or self.reason


def _ignore(event: ProgressEvent) -> None:
    pass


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
        InfeasibleError: the bounds cannot be met; the message says the shortest time and speeds.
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
    report = progress or _ignore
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
        raise _labelled(e, label) from None
    n_turn = sum(len(q) for q in wp.turning)
    (progress or _ignore)(
        ProgressEvent(
            name,
            "prepared",
            f"{name}: {len(board.strokes)} strokes, {n_turn} turning points, {len(wp.times)} waypoints; planning ...",
        )
    )
    return Prepared(name, label, board, wp, spans)


def _labelled(error: BaseException, label: str) -> BaseException:
    """``error`` with its message starting with ``label`` (the same object, its class kept)."""
    if not str(error).startswith(label):
        error.args = (f"{label}: {error}",)
    return error


def plan_prepared(
    prepared: Sequence[Prepared], options: PlanOptions = PlanOptions(), *, progress: ProgressCallback | None = None
) -> list[Plan | PlanFailure]:
    """The planning loop: one :class:`Plan` or :class:`PlanFailure` per prepared character, in order.

    Each step of the schedule (re-segmented times, the path's times, then ``options.retries``
    times 1.5 times slower) solves every pending character (:func:`~jaxcalli.plan_step.solve_step`),
    checks each plan (:func:`~jaxcalli.path.check_plan`) and keeps those that fail for the next step. A
    failed check or a :class:`SolverError` is retried at the next step; any other
    :class:`JaxcalliError` (e.g. :class:`InfeasibleError`, with how much slower to write) ends
    that character's planning. A character's failure never stops the others.
    """
    require_x64("plan_prepared")
    check_options(options)
    report = progress or _ignore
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
        if isinstance(result, InfeasibleError):
            result = _infeasible(result, float(prep.waypoints.times[-1]) * step.slow, options)
        return PlanFailure(prep.name, prep.label, _labelled(result, prep.label))
    plan, chk = _check(prep, result, step, options)
    if plan is not None:
        report(ProgressEvent(prep.name, "planned", _planned_message(prep.name, plan.trajectory, chk, step.label, seconds)))
        return plan
    if nxt is not None:
        report(ProgressEvent(prep.name, "retry", _retry_message(prep.name, f"check failed ({chk.messages[0]})", nxt)))
        return None
    return PlanFailure(prep.name, prep.label, _check_failure(prep, chk, options))


def _retry_message(name: str, why: str, nxt: Step) -> str:
    again = "at the path's own times" if nxt.slow == 1.0 else f"{nxt.slow:g}x slower"
    return f"{name}: {why}; planning again {again}"


def _check(prep: Prepared, traj: Trajectory, step: Step, options: PlanOptions) -> tuple[Plan | None, PlanCheck]:
    """:func:`~jaxcalli.path.check_plan` of one trajectory: ``(Plan or None when it fails, PlanCheck)``;
    the plan's stats get the check's figures and the step's time scale."""
    assert traj.problem is not None  # the planner always writes the problem block
    used = prep.waypoints.retimed(np.asarray(traj.problem["waypoints"]["t"]))
    chk = check_plan(traj, prep.board, used, options.path)
    if not chk.ok:
        return None, chk
    stats = {
        **traj.stats,
        "ink_error_m": chk.ink_error,
        "min_transit_height_m": chk.min_transit_height,
        "time_scale": step.slow,
        "times": step.label,
    }
    if "resegment" in stats:  # the block last, as the files have always had it
        stats["resegment"] = stats.pop("resegment")
    return Plan(prep.name, prep.label, traj.replace(stats=stats), prep.board, used, chk), chk


def _planned_message(name: str, traj: Trajectory, chk: PlanCheck, label: str, seconds: float) -> str:
    transit = f"lowest transit {chk.min_transit_height * 1e3:.0f} mm" if np.isfinite(chk.min_transit_height) else "no transit"
    return (
        f"{name}: {traj.duration:.1f} s ({label}), pen-down path within {chk.ink_error * 1e3:.1f} mm "
        f"of the strokes, {transit}, peak |a| {traj.stats['peak_acceleration_norm_m_per_s2']:.2f} m/s² ({seconds:.1f} s)"
    )


def _check_failure(prep: Prepared, chk: PlanCheck, options: PlanOptions) -> PlanCheckError:
    advice = (
        "a smaller jerk weight (PlanOptions.w_g), lower speeds (PathOptions.writing_speed, PathOptions.transit_speed, "
        "PathOptions.vertical_speed)" + (" or looser bounds (PlanOptions.bounds)" if options.bounds is not None else "")
    )
    return PlanCheckError(f"{prep.label}: the plan fails its checks: {'; '.join(chk.messages)} (try {advice})")


def _infeasible(e: InfeasibleError, duration: float, options: PlanOptions) -> InfeasibleError:
    """``e`` with how much slower to write: the path's speeds that reach the shortest feasible time (m/s)."""
    if e.min_duration is None:
        return e
    factor = e.min_duration / duration
    p = options.path
    e.args = (
        f"{e}; write {factor:.3g}x slower (PathOptions.writing_speed = {p.writing_speed / factor:.3g} m/s, "
        f"PathOptions.transit_speed = {p.transit_speed / factor:.3g} m/s, PathOptions.vertical_speed = "
        f"{p.vertical_speed / factor:.3g} m/s) or loosen the bounds (PlanOptions.bounds)",
    )
    return e
