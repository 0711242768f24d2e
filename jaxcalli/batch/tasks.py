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
    """One character sent to a worker: its key, label and source (a built-in character or a Character)."""

    key: str
    label: str
    source: str | Character


class SizeResult(NamedTuple):
    """The problem size of one character: waypoints ``N`` and spline spans ``m``, or why it cannot be planned."""

    key: str
    waypoints: int = 0
    spans: int = 0
    reason: str | None = None
    error: str | None = None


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
    """Enable float64 and count XLA compilations in this process (idempotent)."""
    global _listening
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
    """Waypoint and span counts of each entry (load, lay out, build the path), or its error."""
    configure_worker()
    from ..layout import layout_character
    from ..path import build_waypoints
    from ..pipeline import load_sources
    from ..spans import default_spans

    out = []
    for e in entries:
        try:
            [(_, _, ch)] = load_sources([e.source], options)
            board = ch if options.layout is None else layout_character(ch, options.layout)
            wp = build_waypoints(board, options.path)
            n, total = len(wp.times), float(wp.times[-1])
            if options.timing is not None:
                options.timing.check(n - 1, total)  # else it would fail the whole batch
            out.append(SizeResult(e.key, n, default_spans(n, total)))
        except Exception as err:  # recorded, the run goes on
            out.append(SizeResult(e.key, reason=describe_error(err)[0], error=describe_error(err)[1]))
    return out


def plan_task(entries: Sequence[Entry], options, png: bool = False, padding: int = 0) -> TaskResult:
    """Plan one batch (characters of one size bucket) with :func:`jaxcalli.plan_characters`.

    ``padding`` extra copies of the first entry are planned with it and dropped, so that every
    batch of a bucket has the same padded size (one compiled program per bucket). A character
    that fails is recorded with its reason; the others are planned again without it.
    """
    configure_worker()
    t0 = time.perf_counter()
    _local.log, _local.phase = [], "per-character"
    try:
        jobs = list(entries) + [entries[0]._replace(key=f"{entries[0].key}~pad{i}") for i in range(padding)]
        outcome = _plan_isolating(jobs, options)
        results = [_result(e, outcome[e.key], png) for e in entries]
        log = _local.log
    finally:
        _local.log = None
    compiles = CompileLog(*(_total(log, phase) for phase in ("batched", "per-character")))
    return TaskResult(results, compiles, worker_id(), time.perf_counter() - t0)


def _total(log: list, phase: str) -> tuple[int, float]:
    secs = [s for p, s in log if p == phase]
    return len(secs), float(sum(secs))


class _Events:
    """What :func:`plan_characters` reported, to find which character stopped it."""

    def __init__(self):
        self.prepared = self.planned = self.batch = 0

    def __call__(self, event) -> None:
        if event.stage == "prepared":
            self.prepared += 1
        elif event.stage == "planned":
            self.planned += 1
        elif event.stage == "batch":
            self.batch += 1
            _local.phase = "batched" if self.batch % 2 == 1 else "per-character"


def _plan_isolating(jobs: list[Entry], options) -> dict[str, Any]:
    """``key -> Plan or exception`` for every job: plan them together; when that raises, record
    the character that raised and plan the rest together again.

    :func:`plan_characters` prepares the characters in order, then re-segments them in one
    batched call, then plans them in order, so its progress events name the one that raised.
    When they cannot (it raised before preparing any, or inside the batched call), the
    characters are planned one at a time instead.
    """
    from ..pipeline import plan_characters

    if options.executor == "auto":  # a batch is one padded program per bucket, compiled once for the run
        options = options.replace(executor="vmap")
    outcome: dict[str, Any] = {}
    remaining = list(jobs)
    while remaining:
        events = _Events()
        try:
            plans = plan_characters([j.source for j in remaining], options, names=[j.key for j in remaining],
                                    labels=[j.label for j in remaining], progress=events)
        except Exception as e:
            _local.phase = "per-character"
            culprit = _culprit(remaining, events)
            if culprit is None or len(remaining) == 1:
                if len(remaining) == 1:
                    outcome[remaining[0].key] = e
                    break
                return outcome | {j.key: _plan_alone(j, options) for j in remaining}
            outcome[culprit.key] = e
            remaining = [j for j in remaining if j is not culprit]
            continue
        outcome.update((j.key, p) for j, p in zip(remaining, plans))
        break
    return outcome


def _culprit(jobs: list[Entry], events: _Events) -> Entry | None:
    if events.prepared == 0 or events.batch == 1:  # loading, or inside the batched call
        return None
    if events.prepared < len(jobs):
        return jobs[events.prepared]
    return jobs[events.planned] if events.planned < len(jobs) else None


def _plan_alone(job: Entry, options):
    from ..pipeline import plan_characters

    try:
        return plan_characters([job.source], options, names=[job.key], labels=[job.label])[0]
    except Exception as e:
        return e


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
