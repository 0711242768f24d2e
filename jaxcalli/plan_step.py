"""One step of the planning loop of :mod:`jaxcalli.pipeline`: the schedule of steps, and the
solve of one step for every character still pending (:func:`solve_step`), the one place where
the pipeline's plans are made (re-segmenting their times first when the step says so).

A step is one :func:`jaxcalli.plan_batch` call for all its characters, with the options' bounds,
solver and executor: with solver ``"auto"`` the characters are padded to size buckets (one
compiled program serves a bucket); an explicit solver plans each character on its own spline
(as :func:`jaxcalli.plan_waypoints` does). Errors of one character
(:class:`~jaxcalli.errors.JaxcalliError`: its problem cannot be made, its bounds cannot be met,
its solve failed) are returned as values in its place.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from .errors import JaxcalliError
from .options import PlanOptions, TimingOptions
from .path import Waypoints
from .strokes import Character
from .trajectory import Trajectory

__all__ = ["Prepared", "ProgressCallback", "ProgressEvent", "Step", "ignore_progress", "is_batched", "schedule", "solve_step"]


class Prepared(NamedTuple):
    """A character ready to plan (:func:`jaxcalli.pipeline.prepare`).

    Attributes:
        name: the output name; label: where it came from, for messages.
        board: the character on the board, in metres.
        waypoints: the brush path at the path's own times (s).
        spans: the spline's span count (:func:`~jaxcalli.default_spans`, checked against
            :data:`~jaxcalli.limits.MAX_SPANS`).
    """

    name: str
    label: str
    board: Character
    waypoints: Waypoints
    spans: int


class ProgressEvent(NamedTuple):
    """A progress report of :func:`jaxcalli.plan_characters` (``message`` is for people).

    ``stage`` is one of ``"prepared"`` (waypoints built), ``"resegment"`` (an iteration report:
    ``iteration`` and ``value``, the objective; ``name`` is ``"batch"`` for a batched call),
    ``"batch"`` (a batched re-segmentation of several characters: two events, one as the call
    starts and one as it ends, also when it fails), ``"retry"`` (a check or a solve failed and the
    plan is made again), ``"planned"``, and with bounds ``"unbounded"`` (the plan without the
    bounds that the bounded one starts from) and ``"bounds"`` (the time-scale search,
    :mod:`jaxcalli.scale_search`).
    """

    name: str
    stage: str
    message: str
    iteration: int | None = None
    value: float | None = None


ProgressCallback = Callable[[ProgressEvent], None]


def ignore_progress(event: ProgressEvent) -> None:
    """The callback of a caller that asked for no progress: with it, the re-timing runs as one
    compiled call instead of chunks of :data:`~jaxcalli.timing.PROGRESS_EVERY` iterations with a
    host round trip between them (the same iterations, the same numbers)."""


def is_batched(options: PlanOptions) -> bool:
    """Whether a step's characters are padded to common size buckets (solver ``"auto"``), so that
    ``executor="vmap"`` can run them as one program; with an explicit solver each character is
    planned on its own spline (executors ``"loop"`` and ``"threads"``)."""
    return options.solver == "auto"


class Step(NamedTuple):
    """One step of the planning loop: ``label`` (``"re-segmented"`` or ``"path times"``), ``slow``
    (the time scale against the path's times) and whether the times are re-segmented first."""

    label: str
    slow: float
    resegment: bool


def schedule(options: PlanOptions) -> list[Step]:
    """Re-segmented times first, then the path's own times, then ``retries`` times 1.5 times slower."""
    steps = [Step("re-segmented", 1.0, True)] if options.timing is not None else []
    return steps + [Step("path times", 1.5**k, False) for k in range(options.retries + 1)]


def solve_step(
    batch: list[Prepared], step: Step, options: PlanOptions, report: ProgressCallback
) -> list[tuple[Trajectory | JaxcalliError, float]]:
    """The plans of one step, ``(Trajectory or the JaxcalliError it raised, seconds)`` per
    character, re-segmented first when ``step.resegment``: every plan of the pipeline is made here,
    by one :func:`jaxcalli.plan_batch` call for the characters whose problem can be made (the
    others get their error, e.g. times that do not increase). With bounds, the bounded QP is solved
    at the given times (:mod:`jaxcalli.scale_search` chooses them)."""
    from .planner import make_problem

    out: list = [None] * len(batch)
    problems = {}
    for i, prep in enumerate(batch):
        wp = prep.waypoints
        try:
            problem = make_problem(wp.points, wp.times * step.slow, wp.weights, w_g=options.w_g, spans=prep.spans)[0]
            problems[i] = problem
        except JaxcalliError as e:
            out[i] = (e, 0.0)
    ok = list(problems)
    if not ok:
        return out
    results, seconds = _plan_batch([problems[i] for i in ok], [batch[i] for i in ok], step, options, report)
    for i, result in zip(ok, results):
        out[i] = (result.error or _assembled(batch[i], problems[i], result, step, options, len(ok) > 1), seconds)
    return out


def _plan_batch(problems: list, batch: list[Prepared], step: Step, options: PlanOptions, report: ProgressCallback):
    """``(plan_batch's results, seconds)``; a re-segmentation of several characters is reported
    as it starts and as it ends (also when it raises). Each character's pen-down flags go with it:
    the re-timing's tracking term (``TimingOptions.tracking_weight`` > 0) counts only the segments
    with the brush on the board (at weight 0 they are not used)."""
    from .batched import plan_batch
    from .buckets import BUCKETS

    many = step.resegment and len(batch) > 1
    if many:
        report(ProgressEvent("batch", "batch", f"re-segmenting {len(batch)} characters in one batched call ..."))
    t0, done = time.perf_counter(), f"re-segmenting {len(batch)} characters failed"
    try:
        results = plan_batch(
            problems,
            [p.spans for p in batch],
            resegment=step.resegment,
            options=options.timing or TimingOptions(),
            bounds=options.bounds,
            solver=options.solver,
            buckets=BUCKETS if is_batched(options) else (),
            executor=options.executor,
            progress=_iteration_reporter("batch" if len(batch) > 1 else batch[0].name, report),
            pen_down=[np.asarray(p.waypoints.pen_down) for p in batch],
        )
        seconds = time.perf_counter() - t0
        done = f"re-segmented {len(batch)} characters ({seconds:.1f} s)"
    finally:
        if many:
            report(ProgressEvent("batch", "batch", done))
    return results, seconds


def _assembled(prep: Prepared, problem, result, step: Step, options: PlanOptions, batched: bool) -> Trajectory | JaxcalliError:
    """The trajectory of one :class:`~jaxcalli.batched.BatchPlan` (or the JaxcalliError assembling it raised)."""
    from .assemble import assemble_trajectory
    from .stats import resegment_stats
    from .timing.cost import check_solver

    resegment = None
    if step.resegment and options.timing is not None:
        resegment = resegment_stats(result.timing, options.timing, float(np.asarray(problem.times)[-1])) | (
            {"batched": True} if batched else {}
        )
    segment = {"segment_cost": float(result.segment_cost), "segment_cost_grad": np.asarray(result.segment_cost_grad).tolist()}
    bounds = None if options.bounds is None or options.bounds.is_empty else options.bounds
    try:
        return assemble_trajectory(
            result.problem,
            result.spans,
            result.solution,
            np.asarray(prep.waypoints.pen_down),
            name=prep.name,
            board_z=options.path.board_z,
            strokes=tuple(s.points for s in prep.board.strokes),
            solver=check_solver(options.solver, result.spans, bounds is not None),
            segment=segment,
            resegment=resegment,
            bounds=bounds,
        )
    except JaxcalliError as e:
        return e


def _iteration_reporter(name: str, report: ProgressCallback):
    """The re-timing's ``progress(iteration, objective, stationarity, step)`` that reports to
    ``report``; None when ``report`` is :func:`ignore_progress` (nothing listens)."""
    if report is ignore_progress:
        return None

    def progress(iteration, objective, stationarity, step):
        it, value = int(np.max(iteration)), float(np.max(objective))
        report(ProgressEvent(name, "resegment", f"{name}: re-segmenting, iteration {it}, cost {value:.4g}", it, value))

    return progress
