"""The work of a batch run, as functions that run in a worker (this process, a local process or
a Dask worker): :func:`size_task` (how large each character's problem is) and :func:`plan_task`
(plan one bucket batch). Both take and return plain, picklable values, and need only an
installed jaxcalli: handwriting files come as :class:`~jaxcalli.strokes.Character` s, results go
back as :class:`~jaxcalli.trajectory.Trajectory` s (numpy arrays) and PNG bytes; nothing is
written here.

These are process entry points: each enables float64 itself (:func:`configure_worker`), as the
``jaxcalli`` command does at start-up, because a Dask or pool worker runs no other start-up code.
In the calling process (no workers) the runner checks float64 first, so this changes nothing there.
"""

from __future__ import annotations

import os
import socket
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

from ..errors import JaxcalliError
from ..strokes import Character

__all__ = ["CharResult", "CompileLog", "Entry", "SizeResult", "TaskResult", "configure_worker", "plan_task", "size_task"]


class Entry(NamedTuple):
    """One character sent to a worker: its key, label and source (a built-in character or a
    Character), and, once sized, its ``prepared`` path (:class:`~jaxcalli.pipeline.Prepared`, which
    the planning task then uses instead of building it again)."""

    key: str
    label: str
    source: str | Character
    prepared: Any = None


class SizeResult(NamedTuple):
    """One character's ``prepared`` path (:class:`~jaxcalli.pipeline.Prepared`), whose waypoints
    ``N`` and spline spans ``m`` are its size, or why it cannot be planned."""

    key: str
    prepared: Any = None
    reason: str | None = None
    error: str | None = None

    @property
    def waypoints(self) -> int:
        """``N`` (0 without a path)."""
        return 0 if self.prepared is None else len(self.prepared.waypoints.times)

    @property
    def spans(self) -> int:
        """``m`` (0 without a path)."""
        return 0 if self.prepared is None else int(self.prepared.spans)


class CharResult(NamedTuple):
    """One character's outcome: the trajectory (and PNG bytes), or the failure's reason and message."""

    key: str
    trajectory: Any = None
    png: bytes | None = None
    reason: str | None = None
    error: str | None = None


class CompileLog(NamedTuple):
    """XLA compilations during one task, as ``(count, seconds)``: of the batched re-segmentation's
    programs, and of everything shaped by one character (the per-character stages after it: final
    solve, checks, figure; and single operations on one character's arrays inside it)."""

    batched: tuple[int, float] = (0, 0.0)
    per_character: tuple[int, float] = (0, 0.0)


class TaskResult(NamedTuple):
    """What :func:`plan_task` returns: one :class:`CharResult` per entry, in order."""

    results: list[CharResult]
    compiles: CompileLog
    worker: str
    seconds: float


_COMPILE_EVENT = "/jax/core/compile/backend_compile_duration"
_local = threading.local()
_listening = False


def configure_worker() -> None:
    """Enable float64, XLA's depth-first CPU schedule where the backend has not started (a worker the
    command started inherits it: :func:`~jaxcalli.cli.runtime.depth_first_xla_schedule`), and count
    XLA compilations in this process (idempotent)."""
    global _listening
    from ..cli.runtime import depth_first_xla_schedule

    depth_first_xla_schedule()
    import jax

    jax.config.update("jax_enable_x64", True)
    if not _listening:
        jax.monitoring.register_event_duration_secs_listener(_on_event)
        _listening = True


def _on_event(event: str, duration: float, **kwargs) -> None:
    log = getattr(_local, "log", None)
    if event == _COMPILE_EVENT and log is not None:
        phase = _local.phase
        if phase == "batched" and _is_eager_op(str(kwargs.get("fun_name", ""))):
            phase = "per-character"  # e.g. times[-1] of one character's problem: its own shape
        log.append((phase, float(duration)))


def _is_eager_op(fun_name: str) -> bool:
    """Whether a compilation is of one ``jax.lax`` / ``jax.numpy`` operation run eagerly (named
    ``jit(dynamic_slice)`` and the like), not of a jitted program."""
    import jax

    name = fun_name[4:-1] if fun_name.startswith("jit(") and fun_name.endswith(")") else fun_name
    return hasattr(jax.lax, name) or hasattr(jax.numpy, name)


def worker_id() -> str:
    """``host:pid`` of this process."""
    return f"{socket.gethostname()}:{os.getpid()}"


def describe_error(e: BaseException) -> tuple[str, str]:
    """``(reason, one-line message)``: the class name for jaxcalli's errors, ``internal ...`` otherwise."""
    message = " ".join(str(e).split()) or type(e).__name__
    if isinstance(e, JaxcalliError):
        return type(e).__name__, message
    return f"internal {type(e).__name__}", message


def size_task(entries: Sequence[Entry], options) -> list[SizeResult]:
    """The prepared path of each entry (:func:`jaxcalli.pipeline.prepare`: load, lay out, build the
    path), whose waypoint and span counts size it, or its error. The path goes back to the runner so
    that planning does not build it again (a KanjiVG character's took about 20 ms, profiled by hand:
    a tenth of its plan)."""
    configure_worker()
    from ..pipeline import prepare

    out = []
    for e in entries:
        try:
            prep = prepare(e.source, options, name=e.key, label=e.label)
            out.append(SizeResult(e.key, prep))
        except Exception as err:  # recorded, the run goes on
            reason, message = describe_error(err)
            out.append(SizeResult(e.key, reason=reason, error=message))
    return out


def plan_task(entries: Sequence[Entry], options, png: bool = False, padding: int = 0) -> TaskResult:
    """Plan one batch (characters of one size bucket) with :func:`jaxcalli.pipeline.plan_prepared`.

    ``padding`` extra copies of the first entry are planned with it and dropped, so that every
    batch of a bucket has the same padded size (one compiled program per bucket). A character
    that fails is recorded with its reason; the others are planned all the same (failures are
    values, one per character).
    """
    configure_worker()
    t0 = time.perf_counter()
    _local.log, _local.phase = [], "per-character"
    try:
        outcome = _plan_entries(list(entries), options, padding)
        results = [_result(e, outcome[e.key], png) for e in entries]
        log = _local.log
    finally:
        _local.log = None
    compiles = CompileLog(*(_total(log, phase) for phase in ("batched", "per-character")))
    return TaskResult(results, compiles, worker_id(), time.perf_counter() - t0)


def _total(log: list, phase: str) -> tuple[int, float]:
    secs = [s for p, s in log if p == phase]
    return len(secs), float(sum(secs))


def _track_phase(event) -> None:
    """Compilations between the two ``"batch"`` events of a batched call are the batched program's."""
    if event.stage == "batch":
        _local.phase = "batched" if _local.phase != "batched" else "per-character"


def _plan_entries(entries: list[Entry], options, padding: int) -> dict[str, Any]:
    """``key -> Plan or exception`` for every entry: each prepared on its own (a failure is its
    own; an entry sized in this run brings its prepared path), then all planned together, with
    ``padding`` copies of the first prepared one."""
    from ..pipeline import PlanFailure, plan_prepared, prepare

    outcome: dict[str, Any] = {}
    prepared = []
    for e in entries:
        if e.prepared is not None:
            prepared.append(e.prepared)
            continue
        try:
            prepared.append(prepare(e.source, options, name=e.key, label=e.label))
        except Exception as err:
            outcome[e.key] = err
    if not prepared:
        return outcome
    prepared += [prepared[0]._replace(name=f"{prepared[0].name}~pad{i}") for i in range(padding)]
    try:
        plans = plan_prepared(prepared, options, progress=_track_phase)
    except Exception as err:  # not a JaxcalliError (those are values): a bug; whose is found one at a time
        _local.phase = "per-character"
        if len(prepared) == 1:
            return outcome | {prepared[0].name: err}
        for e in entries:
            if e.key not in outcome:
                outcome |= _plan_entries([e], options, 0)
        return outcome
    for prep, plan in zip(prepared, plans):
        outcome[prep.name] = plan.error if isinstance(plan, PlanFailure) else plan
    return outcome


def _result(entry: Entry, outcome: Any, png: bool) -> CharResult:
    if isinstance(outcome, BaseException):
        reason, message = describe_error(outcome)
        return CharResult(entry.key, reason=reason, error=message)
    import jax

    traj = outcome.trajectory
    traj = traj.replace(spline=jax.device_get(traj.spline))  # plain numpy on the way back
    if not png:
        return CharResult(entry.key, traj)
    try:
        return CharResult(entry.key, traj, _png_bytes(outcome))
    except Exception as e:
        reason, message = describe_error(e)
        return CharResult(entry.key, reason=f"figure: {reason}", error=message)


def _png_bytes(plan) -> bytes:
    from ..plots import plot_plan

    with tempfile.TemporaryDirectory(prefix="jaxcalli-batch-") as tmp:
        path = Path(tmp) / "plan.png"
        plot_plan(plan.trajectory, path, turning=plan.waypoints.turning)
        return path.read_bytes()
