"""JAX for the command line, started only when a command needs it: float64, the compilation cache,
one BLAS thread, XLA's depth-first CPU schedule and, on request, an XLA CPU thread pool of one.

``jaxcalli --help``, a usage error and a file refused on reading never import JAX (about 2 s of
CPU): :func:`jaxcalli.cli.main` starts it before a command's work unless the command reads its
inputs first (``set_defaults(reads_first=True)``) and calls :func:`start_jax` itself. The
refusals on reading that need no JAX are in :func:`check_trajectory_files`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path

from .._signals import sigterm_as_interrupt  # re-exported: the pad's and batch's clean stop

__all__ = [
    "DEPTH_FIRST",
    "XLA_THREADS",
    "check_trajectory_files",
    "depth_first_xla_schedule",
    "sigterm_as_interrupt",
    "single_blas_thread",
    "single_xla_thread",
    "start_jax",
]

_started = False


def start_jax() -> None:
    """Enable float64 (once, before any JAX work), the persistent compilation cache, one BLAS
    thread (:func:`single_blas_thread`), XLA's depth-first CPU schedule
    (:func:`depth_first_xla_schedule`) and, with ``JAXCALLI_XLA_THREADS=1``, XLA's CPU backend
    with a thread pool of one (:func:`single_xla_thread`); idempotent."""
    global _started
    if _started:
        return
    depth_first_xla_schedule()  # before the backend starts: XLA reads its flags then
    import jax

    jax.config.update("jax_enable_x64", True)
    from ..compile_cache import enable_compilation_cache

    enable_compilation_cache()  # ~/.cache/jaxcalli/jax; JAXCALLI_NO_COMPILATION_CACHE=1 turns it off
    single_blas_thread()
    if os.environ.get(XLA_THREADS, "").strip() == "1":
        single_xla_thread()
    _started = True


def _backend_started() -> bool:
    """Whether JAX's backends have started (XLA has read its flags and sized its pools); False where
    this JAX cannot tell (a private function of ``jax._src.xla_bridge``)."""
    from jax._src import xla_bridge

    return bool(getattr(xla_bridge, "backends_are_initialized", lambda: False)())


DEPTH_FIRST = "--xla_cpu_enable_concurrency_optimized_scheduler=false"
"""The ``XLA_FLAGS`` entry of :func:`depth_first_xla_schedule`."""


def depth_first_xla_schedule() -> bool:
    """Have XLA's CPU compiler order each program depth first (its memory-minimising scheduler)
    instead of breadth first for concurrency, by adding :data:`DEPTH_FIRST` to ``XLA_FLAGS``;
    returns whether it did: not where ``XLA_FLAGS`` already names the option (the user's choice
    wins) or the backend has started (XLA read its flags then, and a change would not apply).

    The breadth-first order lets XLA's CPU runtime run independent kernels of a loop body on its
    thread pool at once; the re-timing's kernels take microseconds, less than handing one to another
    thread costs. Depth first, the warm re-timing of 光 took 0.77 of the time (fixed total time; 0.88
    free) and its complete plan 0.89, the 16-character line 1.07 and the rest about the same, with
    the same numbers out, bit for bit; compiling takes as long (``benchmarks/results/xla_threads.md``).
    Worker processes inherit the variable."""
    name = DEPTH_FIRST.split("=")[0]
    flags = os.environ.get("XLA_FLAGS", "")
    if name in flags:
        return False
    if _backend_started():
        return False
    os.environ["XLA_FLAGS"] = f"{flags} {DEPTH_FIRST}".strip()
    return True


XLA_THREADS = "JAXCALLI_XLA_THREADS"
"""Environment variable: ``1`` starts the command's XLA CPU backend with a thread pool of one
(:func:`single_xla_thread`); unset, the pool has a thread per CPU (XLA's default)."""


def single_xla_thread() -> bool:
    """Start XLA's CPU backend with a thread pool of one thread; returns whether it did (not where
    the backend had started already or the platform cannot pin a process).

    XLA sizes its CPU thread pools from the CPUs the process may run on when the backend starts, and
    hands the independent kernels of a program to them. The re-timing's kernels take a few
    microseconds each, less than handing one to another core costs. With XLA's breadth-first
    schedule a pool of one took the warm re-timing of a character to about 0.8 of the time; with the
    command's depth-first one (:func:`depth_first_xla_schedule`), which hands fewer kernels over, it
    gains little (1.01 on 光, 0.85 on a line of four characters, 1.00 on the 16-character line;
    ``benchmarks/results/xla_threads.md``), and XLA compiles on the same pools, so a first call,
    which compiles, takes 1.4 to 1.9 times as long. A long-running process that plans many
    characters of sizes it has compiled may gain; a ``jaxcalli write`` of a new character loses, so
    the command's default leaves the pool alone (``JAXCALLI_XLA_THREADS=1`` asks for this). The
    process is put on one CPU while the backend starts and gets all its CPUs back at once: Python
    threads, BLAS and the batch runner's workers (which pin themselves) keep them."""
    if not hasattr(os, "sched_setaffinity"):
        return False
    import jax

    if _backend_started():
        return False
    cpus = os.sched_getaffinity(0)
    try:
        os.sched_setaffinity(0, {min(cpus)})
    except OSError:
        return False
    try:
        jax.devices()  # the backends start now, their pools sized from this affinity
    finally:
        os.sched_setaffinity(0, cpus)
    return True


def single_blas_thread() -> bool:
    """Run the loaded BLAS libraries (NumPy's and SciPy's OpenBLAS: jaxlib's CPU Cholesky and
    eigenvalue kernels call SciPy's) on one thread, unless ``OPENBLAS_NUM_THREADS`` is set (the
    user's choice wins); returns whether it limited them.

    On a CPU, XLA already runs a thread per core; OpenBLAS's own threads only fight it (the warm
    Newton re-timing of 光 took 1102 ms with them, 569 ms without, at load 14; issue 21). Set at
    run time with threadpoolctl: the environment variable is read when the library loads, which
    is at import."""
    if "OPENBLAS_NUM_THREADS" in os.environ:
        return False
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")
    return True


def check_trajectory_files(paths: Sequence[str]) -> None:
    """Refuse, without JAX, a trajectory file that cannot be read: missing, a folder, too large, empty,
    not JSON, or not a ``jaxcalli.trajectory`` file of this version (its fields are checked on reading)."""
    from ..errors import TrajectoryFileError
    from ..sources.reader import json_kind, loads_json, preview
    from ..trajectory_fields import read_limited

    for p in paths:
        path = Path(p)
        raw = read_limited(path)
        if not raw.strip():
            raise TrajectoryFileError(f"{path}: file is empty (expected a jaxcalli.trajectory JSON file)")
        try:
            data = loads_json(raw, str(path), TrajectoryFileError)
        except json.JSONDecodeError as exc:  # "Extra data" after the document
            raise TrajectoryFileError(f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
        if not isinstance(data, dict):
            raise TrajectoryFileError(f"{path}: top level: expected an object, got {json_kind(data)}")
        if data.get("format") != "jaxcalli.trajectory":
            hint = " (a handwriting file: plan it with `jaxcalli plan`)" if "strokes" in data and "spline" not in data else ""
            raise TrajectoryFileError(f"{path}: format: expected 'jaxcalli.trajectory', got {preview(data.get('format'))}{hint}")
