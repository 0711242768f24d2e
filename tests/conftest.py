"""Test configuration: float64 and strict promotion, and one persistent compilation cache, set once
for the whole test session.

The cache: JAX stores every program it compiles in one folder, which both pytest-xdist workers and
every process a test starts (the CLI, the scripts) read and write, so a program that several test
files (or a test and the subprocess it runs) need is compiled once. The folder is pytest's cache
folder (``.pytest_cache/d/jax-compilation-cache``, emptied past :data:`CACHE_LIMIT`), so a second
run of the suite compiles little; a fresh clone (CI) starts empty. With ``-p no:cacheprovider`` it
is a temporary folder for the session; a ``JAX_COMPILATION_CACHE_DIR`` already set is used as it is.
It is set through JAX's own environment variables, so subprocesses inherit it; the CLI's per-user
cache (jaxcalli.compile_cache) stays off, and tests never write to $HOME.

OpenBLAS (scipy's, which jaxlib's CPU LAPACK calls: Cholesky, eigenvalues) runs on one thread
(``OPENBLAS_NUM_THREADS=1``, set before NumPy is first imported): with two pytest-xdist workers on
two cores its own threads only fight XLA's (issue 21 measured 30 Newton directions of 光 in 2173 ms
with the default threads, 58 ms with one). Its results are the same.

XLA's CPU compiler schedules depth first (``jaxcalli.cli.runtime.depth_first_xla_schedule``, added to
``XLA_FLAGS`` before JAX starts, so the subprocesses inherit it), as the command does.
"""

import os
import shutil
import tempfile
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("JAXCALLI_NO_COMPILATION_CACHE", "1")

import jax
import pytest

from jaxcalli.cli.runtime import depth_first_xla_schedule

depth_first_xla_schedule()

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")
jax.config.update("jax_numpy_dtype_promotion", "strict")

CACHE_DIR = "JAX_COMPILATION_CACHE_DIR"
CACHE_LIMIT = 512 * 2**20
"""The cache folder is emptied at the start of a session past this many bytes (stale entries pile up)."""
_TEMPORARY = pytest.StashKey[str]()  # the session's temporary cache folder, removed at its end


def _cache_folder(config) -> str:
    folder = os.environ.get(CACHE_DIR)
    if folder:  # a worker (set by the controller, below), a subprocess, or the user's own choice
        return folder
    cache = getattr(config, "cache", None)  # None with -p no:cacheprovider
    if cache is None:
        config.stash[_TEMPORARY] = tempfile.mkdtemp(prefix="jaxcalli-tests-jax-cache-")
        return config.stash[_TEMPORARY]
    path = Path(cache.mkdir("jax-compilation-cache"))
    if sum(f.stat().st_size for f in path.iterdir() if f.is_file()) > CACHE_LIMIT:
        shutil.rmtree(path, ignore_errors=True)
        path = Path(cache.mkdir("jax-compilation-cache"))
    return str(path)


def pytest_configure(config):
    # Runs in the controller before the xdist workers start: they, and every subprocess, inherit these.
    folder = _cache_folder(config)
    os.environ[CACHE_DIR] = folder
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")  # every program, also the small ones
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")
    jax.config.update("jax_compilation_cache_dir", folder)  # this process imported JAX before the variables were set
    jax.config.update(
        "jax_persistent_cache_min_compile_time_secs", float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"])
    )
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", int(os.environ["JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES"]))
    # JAX writes an entry without a lock: a process that reads it half-written gets a warning and
    # compiles the program itself. That is not a failure of the test that was running.
    config.addinivalue_line("filterwarnings", "ignore:Error reading persistent compilation cache entry:UserWarning")
    config.addinivalue_line("filterwarnings", "ignore:Error writing persistent compilation cache entry:UserWarning")


MAX_MAPPINGS = 30_000
"""A worker drops JAX's compiled programs after a test file once it holds this many memory mappings."""


def _mappings() -> int:
    """This process's memory mappings (Linux ``/proc/self/maps``; 0 where there is none)."""
    try:
        with open("/proc/self/maps", "rb") as f:
            return sum(1 for _ in f)
    except OSError:
        return 0


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Drop JAX's in-memory compiled programs after a test file once the worker holds
    :data:`MAX_MAPPINGS` memory mappings.

    XLA:CPU maps every compiled program's code into memory of its own, and JAX keeps the programs
    as long as their functions' caches do: an xdist worker that runs half the suite holds
    thousands, and it passed Linux's ``vm.max_map_count`` (65530) near the end of the run. Then
    mmap fails inside XLA and the worker dies ("Fatal Python error: Aborted" or a segmentation
    fault while compiling; four runs of 2026-12-24, each in a different test). Measured then, a
    worker's mappings grew by about 5,000 a minute, 21,675 of them anonymous (the programs' code);
    one test file adds at most about 16,000. Clearing after every file also worked, but the suite
    took 14.6 minutes instead of 9 (programs come back from the persistent cache on disk, traced
    again).
    """
    yield
    if _mappings() > MAX_MAPPINGS:
        jax.clear_caches()


def pytest_unconfigure(config):
    folder = config.stash.get(_TEMPORARY, None)  # only in the process that made it, after the workers ended
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)
