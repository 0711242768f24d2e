"""What a batch run tells its user: a tqdm progress bar (rate and ETA), log lines, the summary.

tqdm, not rich: it does one job (a progress bar with rate and ETA that falls back to plain
lines when the output is not a terminal), is pure Python without dependencies, and is among the
most used Python packages.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import NamedTuple

__all__ = ["BatchSummary", "Reporter", "summary_lines"]


class BatchSummary(NamedTuple):
    """The outcome of :func:`jaxcalli.batch.run`.

    Attributes:
        out: the output folder.
        total: characters in the spec.
        planned: characters planned by this run.
        failed: characters that failed in this run, by reason (the error's class).
        skipped: characters already planned with these options (not planned again).
        skipped_failed: characters that failed too often before (not tried again).
        wall_s: wall time of the run, s.
        interrupted: the run was stopped (Ctrl-C) before the end.
        batched_compiles: ``(count, seconds)`` of batched-program compilations, over all
            processes; ``repeated_compiles``: how many (bucket, process) pairs compiled more than once.
        per_character_compiles: ``(count, seconds)`` compiled in the per-character stages.
        workers: the processes that planned.
        worst_ink: ``(ink error m, label)`` of this run's plan farthest from its strokes; None if none.
        worst_kkt: ``(KKT residual, label)`` of this run's re-timing farthest from optimal; None if none.
    """

    out: str
    total: int
    planned: int
    failed: dict
    skipped: int
    skipped_failed: int
    wall_s: float
    interrupted: bool = False
    batched_compiles: tuple[int, float] = (0, 0.0)
    repeated_compiles: int = 0
    per_character_compiles: tuple[int, float] = (0, 0.0)
    workers: int = 0
    worst_ink: tuple[float, str] | None = None
    worst_kkt: tuple[float, str] | None = None

    @property
    def n_failed(self) -> int:
        return sum(self.failed.values())

    @property
    def rate(self) -> float:
        """Characters planned per second of wall time."""
        return self.planned / self.wall_s if self.wall_s > 0 else 0.0


def summary_lines(s: BatchSummary) -> list[str]:
    """The summary for people, one line each."""
    lines = [
        f"{'interrupted' if s.interrupted else 'done'}: {s.planned} planned, {s.n_failed} failed, "
        f"{s.skipped} skipped (already planned), {s.skipped_failed} skipped (failed before) of {s.total}; "
        f"{s.wall_s:.1f} s, {s.rate:.3g} characters/s"
    ]
    if s.worst_ink is not None:
        kkt = "" if s.worst_kkt is None else f", largest re-timing KKT residual {s.worst_kkt[0]:.1e} ({s.worst_kkt[1]})"
        lines.append(f"worst plans: largest ink error {s.worst_ink[0] * 1e3:.2f} mm ({s.worst_ink[1]}){kkt}")
    for reason, n in sorted(s.failed.items(), key=lambda kv: -kv[1]):
        lines.append(f"  failed: {n} x {reason} (see {s.out}/manifest.jsonl)")
    n, secs = s.batched_compiles
    pc, pc_secs = s.per_character_compiles
    lines.append(
        f"compilations: batched programs {n} ({secs:.1f} s) on {s.workers} process(es), "
        f"{'at most one per bucket per process' if s.repeated_compiles == 0 else f'{s.repeated_compiles} bucket(s) compiled twice in a process'}; "
        f"per-character stages {pc} ({pc_secs:.1f} s)"
    )
    if s.interrupted:
        lines.append("rerun the same command to resume")
    return lines


class Reporter:
    """Log lines and progress bars; everything goes to ``log`` (default: stderr) or nowhere when quiet."""

    def __init__(self, quiet: bool = False, log: Callable[[str], None] | None = None, bar: bool = True):
        self.quiet = quiet
        self._log = log
        self._bar_enabled = bar and not quiet
        self._bar = None

    def __call__(self, message: str) -> None:
        if self.quiet:
            return
        if self._bar is not None and self._log is None:
            self._bar.write(message, file=sys.stderr)
        elif self._log is not None:
            self._log(message)
        else:
            print(message, file=sys.stderr, flush=True)

    def bar(self, total: int, desc: str, unit: str = "char"):
        """A progress bar; use as a context manager. On a terminal a tqdm bar; otherwise (a log
        file) one line every :data:`LINE_INTERVAL` seconds with the same figures."""
        from tqdm import tqdm

        if self._bar_enabled and total > 0 and self._log is None and not sys.stderr.isatty():
            return _Bar(self, _LineBar(total, desc, unit, self))
        self._bar = tqdm(
            total=total,
            desc=desc,
            unit=unit,
            disable=not self._bar_enabled or total == 0,
            file=sys.stderr,
            dynamic_ncols=True,
            smoothing=0.05,
            mininterval=0.5,
        )
        return _Bar(self, self._bar)


LINE_INTERVAL = 30.0
"""Seconds between progress lines when stderr is not a terminal."""


class _LineBar:
    """tqdm's figures (count, rate, ETA) as a plain line now and then, for logs."""

    def __init__(self, total: int, desc: str, unit: str, reporter: Reporter):
        self.total, self.desc, self.unit, self.reporter = total, desc, unit, reporter
        self.n, self.postfix = 0, ""
        self.start = self.last = time.perf_counter()

    def update(self, k: int = 1) -> None:
        self.n += k
        now = time.perf_counter()
        if now - self.last >= LINE_INTERVAL:
            self.last = now
            self._line(now)

    def set_postfix(self, refresh: bool = True, **values) -> None:
        self.postfix = ", ".join(f"{k}={v}" for k, v in values.items())

    def _line(self, now: float) -> None:
        from tqdm import tqdm

        self.reporter(
            tqdm.format_meter(
                self.n, self.total, now - self.start, prefix=self.desc, unit=self.unit, postfix=self.postfix or None, ncols=100
            )
        )

    def close(self) -> None:
        if self.n:
            self._line(time.perf_counter())


class _Bar:
    def __init__(self, reporter: Reporter, bar):
        self._reporter, self.bar = reporter, bar

    def __enter__(self):
        return self.bar

    def __exit__(self, *exc) -> bool:
        self.bar.close()
        self._reporter._bar = None
        return False
