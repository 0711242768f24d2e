"""What every script in ``benchmarks/`` and ``experiments/`` shares: timing, the ``--quick`` and
``--out`` options, Markdown tables and the machine line.

This is not part of jaxcalli's API (it is not in the package; nothing in ``jaxcalli/`` imports
it). A benchmark imports it as ``import _bench`` (its own folder is on ``sys.path``);
``experiments/_common.py`` puts ``benchmarks/`` on ``sys.path`` first.

Timings: :func:`measure` (warm: best and median of repeats, blocked on JAX results),
:func:`first_call` (compilation included), :func:`once` (one call, its value and time) and
:func:`count_compiles` (XLA compilations in a block). Output: every script takes ``--quick``
(a tiny input, a few seconds) and ``--out``; :func:`output_path` sends a quick run's files to a
``quick/`` folder beside the committed results (git-ignored), so a quick run never overwrites them.

XLA: importing this module (before any JAX work) schedules XLA's CPU programs depth first, as the
``jaxcalli`` command does (:func:`jaxcalli.cli.runtime.depth_first_xla_schedule`); :func:`machine`
says which schedule a run had.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import jax
import numpy as np

from jaxcalli.cli.runtime import DEPTH_FIRST, depth_first_xla_schedule

depth_first_xla_schedule()  # as the command starts XLA: before the backend does

QUICK = "quick"
"""Folder (beside a script's default output) that a ``--quick`` run writes to; git-ignored."""


class Timing(NamedTuple):
    """Warm wall times of repeated calls, seconds."""

    best: float
    median: float
    samples: tuple[float, ...]


def measure(fn: Callable[..., Any], *args: Any, repeats: int = 20, min_time: float = 0.0, warmup: int = 1) -> Timing:
    """Time ``fn(*args)`` (blocked on its JAX results) after ``warmup`` untimed calls.

    Repeats at least ``repeats`` times and until ``min_time`` seconds have passed.
    """
    for _ in range(warmup):
        jax.block_until_ready(fn(*args))
    samples: list[float] = []
    start = time.perf_counter()
    while len(samples) < repeats or time.perf_counter() - start < min_time:
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        samples.append(time.perf_counter() - t0)
    return Timing(float(np.min(samples)), float(np.median(samples)), tuple(samples))


def first_call(fn: Callable[..., Any], *args: Any) -> float:
    """Seconds of one call of ``fn(*args)``, blocked on its results (the first call: compilation included)."""
    return once(fn, *args)[1]


def once(fn: Callable[..., Any], *args: Any) -> tuple[Any, float]:
    """``(fn(*args), seconds)`` of one call, blocked on its JAX results."""
    t0 = time.perf_counter()
    value = jax.block_until_ready(fn(*args))
    return value, time.perf_counter() - t0


class Compiles:
    """The XLA compilations seen so far by :func:`count_compiles`: their durations, seconds."""

    def __init__(self) -> None:
        self.seconds: list[float] = []

    @property
    def count(self) -> int:
        return len(self.seconds)

    def longer_than(self, seconds: float) -> int:
        """How many took longer than ``seconds`` (a program, not an eager op on a new shape)."""
        return sum(s > seconds for s in self.seconds)


@contextlib.contextmanager
def count_compiles() -> Iterator[Compiles]:
    """Record the XLA backend compilations inside the ``with`` block (``jax.monitoring`` events)."""
    counter = Compiles()

    def listener(event: str, duration: float, **kwargs: Any) -> None:
        if event.endswith("backend_compile_duration"):
            counter.seconds.append(float(duration))

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        yield counter
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)


def add_output_args(parser: argparse.ArgumentParser, default: Path, quick: str) -> None:
    """Add ``--quick`` (help: ``quick``, what the tiny run does) and ``--out`` (default ``default``)."""
    parser.add_argument("--quick", action="store_true", help=f"a tiny run in seconds: {quick}; writes under {QUICK}/")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help=f"where to write (default {_shown(default)}; with --quick {_shown(quick_path(default))})",
    )


def quick_path(default: Path) -> Path:
    """Where a ``--quick`` run writes instead of ``default`` (a file or a folder of results)."""
    return default.parent / QUICK / default.name if default.suffix else default / QUICK


def output_path(args: argparse.Namespace, default: Path) -> Path:
    """``--out`` if given, else ``default``, or :func:`quick_path` of it with ``--quick``."""
    if args.out is not None:
        return Path(args.out)
    return quick_path(default) if args.quick else default


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` atomically (creating the folder) and say so."""
    from jaxcalli._atomic import atomic_write_text

    atomic_write_text(path, text)
    print(f"wrote {path}")
    return path


def table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A Markdown table (left-aligned columns)."""
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out)


def machine() -> str:
    """Processor, CPU count, JAX version, XLA's CPU schedule and the load average when called."""
    flags = os.environ.get("XLA_FLAGS", "")
    option = DEPTH_FIRST.split("=")[0]
    schedule = (
        "depth first"
        if DEPTH_FIRST in flags
        else f"as XLA_FLAGS sets it ({flags})"
        if option in flags
        else "breadth first (XLA's default)"
    )
    return (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"jax {jax.__version__}, XLA CPU schedule {schedule}, load average {os.getloadavg()[0]:.1f} at start"
    )


def _shown(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)
