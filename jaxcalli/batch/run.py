"""The batch runner: :func:`run` plans a whole character set into a folder, resumably.

A run: read the spec (:mod:`~jaxcalli.batch.spec`), open the folder's manifest
(:mod:`~jaxcalli.batch.manifest`) and skip what it says is done with the same options; size
the rest (:func:`~jaxcalli.batch.tasks.size_task`), group them into bucket batches
(:mod:`~jaxcalli.batch.groups`), plan the batches on an executor (this process, local
processes, or Dask) and, as each batch comes back, write its files atomically and append its
records to the manifest. Ctrl-C cancels what is running; the manifest stays consistent (it only
ever says ``done`` for characters whose files are complete), and rerunning resumes.
"""

from __future__ import annotations

import math
import os
import time
from collections import Counter
from collections.abc import Sequence
from typing import Any

from .._signals import sigterm_as_interrupt
from ..errors import InputError
from ..options import PlanOptions
from .manifest import Manifest, options_hash, utc_now
from .progress import BatchSummary, Reporter, summary_lines
from .report import worst
from .spec import Item, parse_spec
from .tasks import CharResult, Entry, SizeResult, TaskResult, plan_task, size_task

__all__ = ["run", "task_options"]

SIZE_CHUNK = 64
"""Characters per sizing task."""


def run(
    spec: str | os.PathLike | Sequence,
    out: str | os.PathLike,
    options: PlanOptions = PlanOptions(),
    client: Any = None,
    *,
    workers: int | None = None,
    png: bool = False,
    batch_size: int = 8,
    retry_failed: bool = False,
    quiet: bool = False,
    log=None,
    progress_bar: bool = True,
) -> BatchSummary:
    """Plan every character of ``spec`` into the folder ``out``; rerunning resumes.

    Args:
        spec: a text (``"一马当先"``), a list file or handwriting file, a sequence of sources,
            or :data:`~jaxcalli.batch.KANJIVG_ALL` (see :func:`~jaxcalli.batch.parse_spec`).
        out: the output folder: ``KEY.trajectory.json`` (and ``KEY.png``) per character, and
            ``manifest.jsonl``.
        options: the :class:`~jaxcalli.PlanOptions` of every character. Its ``executor`` is
            honoured; ``"auto"`` means ``"vmap"`` here on an accelerator, and ``"loop"`` (one
            character at a time, padded to its size bucket) on a CPU (:func:`task_options`):
            either way one compiled program serves the whole bucket.
        client: a ``dask.distributed.Client``: run the tasks on its cluster.
        workers: without ``client``, plan in this many local processes (default: this process).
        png: also write each character's picture (:func:`jaxcalli.plots.plot_plan`).
        batch_size: characters per batch (one task); batches hold one size bucket each.
        retry_failed: try characters again that failed twice before with these options.
        quiet: print nothing; ``log``: a function taking each message line (default: stderr);
            ``progress_bar``: show the tqdm bar.

    Returns:
        The :class:`~jaxcalli.batch.BatchSummary`.

    Raises:
        InputError: bad spec, options or folder; PrecisionError: planning in this process
        without float64. KeyboardInterrupt after a clean stop on Ctrl-C, :class:`~jaxcalli.errors.Terminated`
        (a KeyboardInterrupt) after one on SIGTERM (the summary is printed first, the end record
        written and the folder's lock removed).
    """
    from ..pipeline import check_options

    check_options(options)  # an executor that would be ignored is refused before the run starts
    _check_counts(batch_size, workers)
    report = Reporter(quiet, log, progress_bar)
    t0 = time.perf_counter()
    items = parse_spec(spec, box=options.layout.box if options.layout is not None else 1.0)
    executor = _executor(client, workers)
    with Manifest.open(out) as manifest, sigterm_as_interrupt():
        state = _RunState(manifest, options, png, report)
        todo = state.triage(items, retry_failed)
        report(
            f"{len(items)} characters: {len(todo)} to plan, {state.skipped} already planned, "
            f"{state.skipped_failed} failed before; planning on {executor.description}"
        )
        manifest.append(_start_record(spec, options, state.hash, len(items), len(todo)))
        failure: BaseException | None = None
        try:
            sized = _size(executor, todo, options, state)
            from ..pipeline import is_batched  # the same rule as the one plan_step pads by
            from .groups import make_batches

            lockstep = options.timing is not None and is_batched(options) and task_options(options).executor == "vmap"
            batches = make_batches(sized, batch_size, batched=lockstep)  # copies pad a batch for vmap only
            _plan(executor, batches, options, png, state)
        except KeyboardInterrupt as e:  # Ctrl-C, or SIGTERM (Terminated)
            state.interrupted, failure = True, e
        except Exception as e:  # a lost worker, or a bug: stop cleanly, say where it stopped, then raise
            state.interrupted, failure = True, e
        finally:
            executor.close(cancel=state.interrupted)
            summary = state.summary(len(items), time.perf_counter() - t0)
            manifest.append({"kind": "run", "event": "end", "time": utc_now(), **_summary_record(summary)})
    for line in summary_lines(summary):
        report(line)
    if failure is not None:
        raise failure
    return summary


def _check_counts(batch_size: Any, workers: Any) -> None:
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise InputError(f"batch_size must be an integer >= 1, got {batch_size!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InputError(f"workers must be an integer >= 1, got {workers!r}")


def _start_record(spec: Any, options: PlanOptions, options_hash: str, characters: int, to_plan: int) -> dict:
    """The manifest's record of a run's start."""
    return {
        "kind": "run",
        "event": "start",
        "time": utc_now(),
        "options_hash": options_hash,
        "options": options.to_dict(),
        "spec": _describe(spec),
        "characters": characters,
        "to_plan": to_plan,
        "version": _version(),
    }


def _executor(client: Any, workers: int | None):
    from .executors import InProcess, LocalProcesses

    if client is not None:
        from .distributed import DaskExecutor

        return DaskExecutor(client)
    if workers is not None:
        return LocalProcesses(workers)
    from .._checks import require_x64

    require_x64("jaxcalli.batch.run")  # in this process; worker processes enable it themselves
    return InProcess()


class _RunState:
    """The manifest and the counts of one run; writes each character's files and record."""

    def __init__(self, manifest: Manifest, options: PlanOptions, png: bool, report: Reporter):
        self.manifest, self.options, self.png, self.report = manifest, options, png, report
        self.hash = options_hash(options)
        self.labels: dict[str, str] = {}
        self.attempts: dict[str, int] = {}
        self.planned = self.skipped = self.skipped_failed = 0
        self.failed: Counter = Counter()
        self.interrupted = False
        self.batched = [0, 0.0]
        self.per_character = [0, 0.0]
        self.compiled: Counter = Counter()  # (worker, bucket) -> tasks that compiled the batched program
        self.workers: set[str] = set()
        self.worst_ink: tuple[float, str] | None = None  # (ink error m, label) of this run's plans
        self.worst_kkt: tuple[float, str] | None = None  # (KKT residual, label)

    def files(self, key: str) -> list[str]:
        return [f"{key}.trajectory.json"] + ([f"{key}.png"] if self.png else [])

    def triage(self, items: list[Item], retry_failed: bool) -> list[Entry]:
        todo = []
        for item in items:
            what, attempt = self.manifest.state(item.key, self.hash, self.files(item.key), retry_failed)
            if what == "done":
                self.skipped += 1
                continue
            if what == "failed":
                self.skipped_failed += 1
                continue
            self.labels[item.key], self.attempts[item.key] = item.label, attempt
            if item.error is not None:
                self.fail(item.key, *item.error)
            else:
                todo.append(Entry(item.key, item.label, item.source))
        return todo

    def fail(self, key: str, reason: str, error: str, **extra) -> None:
        for name in (f"{key}.trajectory.json", f"{key}.png"):  # outputs of other options
            (self.manifest.out / name).unlink(missing_ok=True)
        self.manifest.append(self._record(key, "failed", reason=reason, error=error, **extra))
        self.failed[reason] += 1

    def done(self, key: str, result: CharResult, **extra) -> None:
        from .._atomic import atomic_write_bytes
        from ..errors import JaxcalliError
        from ..trajectory import write_trajectory

        out = self.manifest.out
        try:
            scratch = self.manifest.scratch  # temporaries outside the folder: a SIGKILL leaves none there
            if result.png is not None:
                atomic_write_bytes(out / f"{key}.png", result.png, scratch)
            write_trajectory(result.trajectory, out / f"{key}.trajectory.json", scratch)  # last, as OutputSet does
        except JaxcalliError as e:  # e.g. a number that is not finite; a full disk stops the run
            self.fail(key, type(e).__name__, " ".join(str(e).split()), **extra)
            return
        files = self.files(key)
        record = self._record(key, "done", files=files, stats=_scalars(result.trajectory.stats), **extra)
        self.manifest.append(record)
        self.planned += 1
        self.worst_ink = worst([record], "ink_error_m", than=self.worst_ink)
        self.worst_kkt = worst([record], "resegment", "kkt_residual", than=self.worst_kkt)

    def _record(self, key: str, status: str, **fields) -> dict:
        return {
            "kind": "character",
            "key": key,
            "label": self.labels.get(key, key),
            "status": status,
            "options_hash": self.hash,
            "attempt": self.attempts.get(key, 1),
            **fields,
            "finished": utc_now(),
        }

    def compiles(self, result: TaskResult, bucket: tuple[int, int], size: int) -> None:
        self.workers.add(result.worker)
        n, secs = result.compiles.batched
        self.per_character[0] += result.compiles.per_character[0]
        self.per_character[1] += result.compiles.per_character[1]
        self.batched[0] += n
        self.batched[1] += secs
        if n:
            self.compiled[(result.worker, bucket)] += 1
            self.report(
                f"compiled the batched program of bucket N<={bucket[0]}, m<={bucket[1]} (batch of {size}) "
                f"on {result.worker}: {n} XLA programs, {secs:.1f} s"
            )

    def summary(self, total: int, wall: float) -> BatchSummary:
        return BatchSummary(
            str(self.manifest.out),
            total,
            self.planned,
            dict(self.failed),
            self.skipped,
            self.skipped_failed,
            wall,
            self.interrupted,
            (self.batched[0], self.batched[1]),
            sum(1 for v in self.compiled.values() if v > 1),
            (self.per_character[0], self.per_character[1]),
            len(self.workers),
            self.worst_ink,
            self.worst_kkt,
        )


def _size(executor, todo: list[Entry], options: PlanOptions, state: _RunState) -> list[tuple[Entry, int, int]]:
    """``(entry, N, m)`` of every character that can be planned, each entry with its prepared path;
    the others are recorded as failed."""
    chunks = [todo[i : i + SIZE_CHUNK] for i in range(0, len(todo), SIZE_CHUNK)]
    sized = []
    with state.report.bar(len(todo), "sizing") as bar:
        for i, results, error in executor.run(size_task, [(chunk, options) for chunk in chunks]):
            if error is not None:
                results = [SizeResult(e.key, reason=_task_reason(error), error=_one_line(error)) for e in chunks[i]]
            by_key = {e.key: e for e in chunks[i]}
            for r in results:
                if r.reason is not None:
                    state.fail(r.key, r.reason, r.error)
                else:
                    sized.append((by_key[r.key]._replace(prepared=r.prepared), r.waypoints, r.spans))
            bar.update(len(chunks[i]))
    return sized


def task_options(options: PlanOptions) -> PlanOptions:
    """The options the tasks plan with: ``executor="auto"`` becomes ``"vmap"`` on an accelerator,
    where the plans go through :func:`jaxcalli.plan_batch` (one padded program per bucket and batch
    size, compiled once per process; see :mod:`~jaxcalli.batch.groups`). On a CPU it becomes
    ``"loop"``: per-character programs, each padded to its bucket (so one compiled program still
    serves a bucket), one after another in the task's thread (where the compile log counts them;
    ``--workers`` gives the other cores). The ``vmap``-ed loop runs every character of a batch until the slowest stops, and XLA's CPU
    backend runs its scans no faster than one after another: a 16-character KanjiVG sample took
    11.5 s warm with ``vmap`` and 2.4 s one character at a time (``benchmarks/bench_batch_run.py``,
    issue 21). Any
    other executor is kept as given. The manifest's options hash is that of the options asked for."""
    import jax

    from ..pipeline import is_batched

    if options.executor == "auto" and is_batched(options):
        return options.replace(executor="vmap" if jax.default_backend() != "cpu" else "loop")
    return options


def _plan(executor, batches, options: PlanOptions, png: bool, state: _RunState) -> None:
    options = task_options(options)
    calls = [(b.entries, options, png, b.padding) for b in batches]
    with state.report.bar(sum(len(b.entries) for b in batches), "planning") as bar:
        for i, result, error in executor.run(plan_task, calls):
            batch = batches[i]
            extra = {"bucket": list(batch.bucket)}
            if error is not None:
                for e in batch.entries:
                    state.fail(e.key, _task_reason(error), _one_line(error), **extra)
            else:
                state.compiles(result, batch.bucket, len(batch.entries) + batch.padding)
                share = result.seconds / (len(batch.entries) + batch.padding)
                for r in result.results:
                    fields = dict(extra, seconds=round(share, 3), worker=result.worker)
                    if r.reason is None:
                        state.done(r.key, r, **fields)
                    else:
                        state.fail(r.key, r.reason, r.error, **fields)
            bar.update(len(batch.entries))
            bar.set_postfix(failed=sum(state.failed.values()), refresh=False)


def _task_reason(error: BaseException) -> str:
    name = type(error).__name__
    return name if name == "KilledWorker" else f"task {name}"


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__


def _scalars(stats: dict) -> dict:
    """The JSON-ready scalar figures of a trajectory's stats (non-finite numbers as None)."""
    out = {}
    for k, v in stats.items():
        if isinstance(v, dict):
            v = _scalars(v)
        elif isinstance(v, (list, tuple)) and len(v) <= 3 and all(isinstance(x, (int, float)) for x in v):
            v = [x if math.isfinite(x) else None for x in v]
        elif isinstance(v, float):
            v = v if math.isfinite(v) else None
        elif not isinstance(v, (int, str, bool)) and v is not None:
            continue
        out[k] = v
    return out


def _summary_record(s: BatchSummary) -> dict:
    return {
        "planned": s.planned,
        "failed": s.failed,
        "skipped": s.skipped,
        "skipped_failed": s.skipped_failed,
        "wall_s": round(s.wall_s, 3),
        "interrupted": s.interrupted,
        "batched_compiles": list(s.batched_compiles),
        "per_character_compiles": list(s.per_character_compiles),
        "workers": s.workers,
    }


def _describe(spec) -> str:
    if isinstance(spec, (str, os.PathLike)):
        return str(spec) if len(str(spec)) <= 200 else str(spec)[:200] + "..."
    return f"{len(spec)} sources"


def _version() -> str:
    from .. import __version__

    return __version__
