"""One step of the planning loop of :mod:`jaxcalli.pipeline`: the schedule of steps, and the
solve of one step for every character still pending (:func:`solve_step`), the one place where
the pipeline's plans are made (re-segmenting their times first when the step says so).

Without bounds and with solver ``"auto"`` a step is one :func:`jaxcalli.plan_batch` call for all
its characters; else :func:`jaxcalli.plan_waypoints` per character. Errors of one character
(:class:`~jaxcalli.errors.JaxcalliError`) are returned as values in its place.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .errors import BoundsFitWarning, JaxcalliError
from .options import PlanOptions, TimingOptions
from .trajectory import Trajectory

if TYPE_CHECKING:
    from .pipeline import Prepared

__all__ = ["ProgressCallback", "ProgressEvent", "Step", "is_batched", "schedule", "solve_step"]


class ProgressEvent(NamedTuple):
    """A progress report of :func:`jaxcalli.plan_characters` (``message`` is for people).

    ``stage`` is one of ``"prepared"`` (waypoints built), ``"resegment"`` (an iteration report:
    ``iteration`` and ``value``, the objective; ``name`` is ``"batch"`` for a batched call),
    ``"batch"`` (a batched re-segmentation of several characters: two events, one as the call
    starts and one as it ends, also when it fails), ``"retry"`` (a check or a solve failed and the
    plan is made again) and ``"planned"``.
    """

    name: str
    stage: str
    message: str
    iteration: int | None = None
    value: float | None = None


ProgressCallback = Callable[[ProgressEvent], None]


def is_batched(options: PlanOptions) -> bool:
    """Whether :func:`jaxcalli.pipeline.plan_prepared` plans a step's characters in one :func:`jaxcalli.plan_batch`
    call (no bounds and solver ``"auto"``), so that ``options.executor`` applies."""
    return options.bounds is None and options.solver == "auto"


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


def solve_step(batch: list[Prepared], step: Step, options: PlanOptions,
               report: ProgressCallback) -> list[tuple[Trajectory | JaxcalliError, float]]:
    """The plans of one step, ``(Trajectory or the JaxcalliError it raised, seconds)`` per
    character, re-segmented first when ``step.resegment``: every plan of the pipeline is made here.

    Without bounds and with solver ``"auto"``, one :func:`jaxcalli.plan_batch` call for all
    (:func:`_solve_batched`); else :func:`jaxcalli.plan_waypoints` per character.
    """
    if is_batched(options):
        return _solve_batched(batch, step, options, report)
    return [_solve_one(prep, step, options, report) for prep in batch]


def _solve_one(prep: Prepared, step: Step, options: PlanOptions, report: ProgressCallback) -> tuple[Trajectory | JaxcalliError, float]:
    from .planner import plan_waypoints

    wp, t0 = prep.waypoints, time.perf_counter()
    try:
        with warnings.catch_warnings():  # the check refuses (and retries) what the warning is about
            warnings.simplefilter("ignore", BoundsFitWarning)
            traj = plan_waypoints(wp.points, wp.times * step.slow, wp.weights, wp.pen_down, w_g=options.w_g, name=prep.name,
                                  board_z=options.path.board_z, strokes=[s.points for s in prep.board.strokes],
                                  bounds=options.bounds, resegment=options.timing if step.resegment else None,
                                  spans=prep.spans, solver=options.solver,
                                  progress=_iteration_reporter(prep.name, report) if step.resegment else None)
    except JaxcalliError as e:
        return e, time.perf_counter() - t0
    return traj, time.perf_counter() - t0


def _solve_batched(batch: list[Prepared], step: Step, options: PlanOptions,
                   report: ProgressCallback) -> list[tuple[Trajectory | JaxcalliError, float]]:
    """One :func:`jaxcalli.plan_batch` call for the characters whose problem can be made (the
    others get their error, e.g. times that do not increase); when the call itself raises for
    several, each is planned alone, so that the error is its own character's."""
    from .planner import make_problem

    out: list = [None] * len(batch)
    problems = {}
    for i, prep in enumerate(batch):
        wp = prep.waypoints
        try:
            problems[i] = make_problem(wp.points, wp.times * step.slow, wp.weights, w_g=options.w_g, spans=prep.spans)[0]
        except JaxcalliError as e:
            out[i] = (e, 0.0)
    ok = list(problems)
    if not ok:
        return out
    try:
        results, seconds = _plan_batch([problems[i] for i in ok], [batch[i] for i in ok], step, options, report)
    except JaxcalliError as e:
        if len(ok) > 1:
            return [r if r is not None else _solve_batched([batch[i]], step, options, report)[0] for i, r in enumerate(out)]
        out[ok[0]] = (e, 0.0)
        return out
    for i, result in zip(ok, results):
        out[i] = (_assembled(batch[i], problems[i], result, step, options, len(ok) > 1), seconds)
    return out


def _plan_batch(problems: list, batch: list[Prepared], step: Step, options: PlanOptions, report: ProgressCallback):
    """``(plan_batch's results, seconds)``; a re-segmentation of several characters is reported
    as it starts and as it ends (also when it raises)."""
    from .batched import plan_batch

    many = step.resegment and len(batch) > 1
    if many:
        report(ProgressEvent("batch", "batch", f"re-segmenting {len(batch)} characters in one batched call ..."))
    t0, done = time.perf_counter(), f"re-segmenting {len(batch)} characters failed"
    try:
        results = plan_batch(problems, [p.spans for p in batch], resegment=step.resegment,
                             options=options.timing or TimingOptions(), executor=options.executor,
                             progress=_iteration_reporter("batch" if len(batch) > 1 else batch[0].name, report))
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

    resegment = None
    if step.resegment:
        resegment = resegment_stats(result.timing, options.timing, float(problem.duration)) | ({"batched": True} if batched else {})
    segment = {"segment_cost": float(result.segment_cost), "segment_cost_grad": np.asarray(result.segment_cost_grad).tolist()}
    try:
        return assemble_trajectory(result.problem, result.spans, result.solution, np.asarray(prep.waypoints.pen_down),
                                   name=prep.name, board_z=options.path.board_z,
                                   strokes=tuple(s.points for s in prep.board.strokes), solver="banded", segment=segment,
                                   resegment=resegment)
    except JaxcalliError as e:
        return e


def _iteration_reporter(name: str, report: ProgressCallback):
    def progress(iteration, objective, stationarity, step):
        it, value = int(np.max(iteration)), float(np.max(objective))
        report(ProgressEvent(name, "resegment", f"{name}: re-segmenting, iteration {it}, cost {value:.4g}", it, value))

    return progress
