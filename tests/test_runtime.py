"""The command line's process setup (jaxcalli.cli.runtime): one BLAS thread unless the user chose, and
XLA's CPU thread pool of one (its threads counted by name in a fresh process)."""

import json
import os
import subprocess
import sys

import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from jaxcalli.cli.runtime import XLA_THREADS, single_blas_thread


def test_blas_runs_on_one_thread_unless_the_user_set_it(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    assert single_blas_thread() is False  # the user's setting wins: nothing is changed
    monkeypatch.delenv("OPENBLAS_NUM_THREADS")
    threadpool_limits(limits=2, user_api="blas")  # as OpenBLAS starts on a 2-core machine (tests set 1 before import)
    assert single_blas_thread() is True
    blas = [i for i in threadpool_info() if i["user_api"] == "blas"]
    assert blas and all(i["num_threads"] == 1 for i in blas)


_POOL_PROBE = """
import json, os, sys
import jax
from jaxcalli.cli import runtime
before = os.sched_getaffinity(0)
started = runtime.single_xla_thread() if sys.argv[1] == "helper" else None
if sys.argv[1] == "start_jax":
    runtime.start_jax()
after = os.sched_getaffinity(0)
jax.jit(lambda x: (x @ x, jax.numpy.sin(x) @ x, jax.numpy.cos(x) @ x))(jax.numpy.ones((512, 512)))[0].block_until_ready()
again = runtime.single_xla_thread()  # the backend has started by now, whatever the call
names = [open(f"/proc/self/task/{t}/comm").read().strip() for t in os.listdir("/proc/self/task")]
print(json.dumps({"started": started, "again": again, "same": before == after, "pool": sum(n.startswith("tf_XLAEigen") for n in names)}))
"""


def _pool_probe(call: str, setting: str | None = None) -> dict:
    """In a fresh process: ``call`` (``none``, ``helper``: :func:`single_xla_thread`, ``start_jax``
    with ``JAXCALLI_XLA_THREADS`` = ``setting``), then count XLA's pool threads after a computation."""
    env = {k: v for k, v in os.environ.items() if k not in (XLA_THREADS, "JAX_COMPILATION_CACHE_DIR")}
    env["JAXCALLI_NO_COMPILATION_CACHE"] = "1"
    if setting is not None:
        env[XLA_THREADS] = setting
    out = subprocess.run(
        [sys.executable, "-c", _POOL_PROBE, call], env=env, capture_output=True, text=True, timeout=120, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2, reason="needs two CPUs to pin")
def test_xla_starts_with_a_pool_of_one_on_request_and_the_process_keeps_its_cpus():
    every = _pool_probe("none")  # XLA's default: a thread per CPU
    if every["pool"] < 2:
        pytest.skip("XLA's pool threads are not named tf_XLAEigen in this jaxlib: the pool cannot be counted")
    one = _pool_probe("helper")
    assert one["started"] is True and one["again"] is False and every["again"] is False  # later calls find it started
    assert one["same"] and one["pool"] == 1  # the process has all its CPUs back; the pool has one thread
    assert _pool_probe("start_jax", "1")["pool"] == 1  # the command's start-up, asked for it
    default = _pool_probe("start_jax")  # the command's default leaves the pool alone
    assert default["pool"] == every["pool"] and default["same"]


_SCHEDULE_PROBE = """
import json, os, sys
import jax, jax.numpy as jnp
from jaxcalli.cli import runtime
if sys.argv[1] == "start_jax":
    runtime.start_jax()

def two_chains(x, y):  # sorts do not fuse: the compiled program keeps the chains' order
    a = jnp.sort(jnp.sort(jnp.sort(x) * 2.0) - 1.0)
    b = jnp.sort(jnp.sort(jnp.sort(y) * 3.0) - 2.0)
    return a + b

text = jax.jit(two_chains).lower(jnp.ones(8), jnp.ones(8)).compile().as_text()
entry = text[text.index("ENTRY"):]
sorts = [line.split("=")[0].split()[-1] for line in entry.splitlines() if " sort(" in line]
again = runtime.depth_first_xla_schedule()  # the backend has started: too late
print(json.dumps({"sorts": sorts, "flags": os.environ.get("XLA_FLAGS", ""), "again": again}))
"""


def _schedule_probe(call: str, flags: str | None = None) -> dict:
    """In a fresh process: ``call`` (``start_jax`` or ``none``) with ``XLA_FLAGS`` = ``flags``, then
    compile two independent chains of three sorts and return the order of the sorts in the program."""
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_COMPILATION_CACHE_DIR")}
    env["JAXCALLI_NO_COMPILATION_CACHE"] = "1"
    if flags is not None:
        env["XLA_FLAGS"] = flags
    out = subprocess.run(
        [sys.executable, "-c", _SCHEDULE_PROBE, call], env=env, capture_output=True, text=True, timeout=120, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def _chains(sorts: list[str]) -> list[int]:
    """Which chain (0: ``x``'s, 1: ``y``'s, by the order of their first sorts) each sort belongs to,
    in program order; the sorts of a chain are numbered consecutively by XLA."""
    first = sorted(sorts, key=lambda name: int(name.rsplit(".", 1)[-1]))
    return [first.index(name) // 3 for name in sorts]


def test_start_jax_schedules_depth_first_and_a_users_xla_flag_wins():
    from jaxcalli.cli.runtime import DEPTH_FIRST

    default = _schedule_probe("none")  # XLA's own default: breadth first, the chains interleaved
    assert _chains(default["sorts"]) == [0, 1, 0, 1, 0, 1], default
    command = _schedule_probe("start_jax", "--xla_cpu_enable_fast_math=false")
    assert _chains(command["sorts"]) == [0, 0, 0, 1, 1, 1], command  # one chain, then the other
    assert command["flags"] == f"--xla_cpu_enable_fast_math=false {DEPTH_FIRST}"  # the user's flags kept
    assert command["again"] is False and default["again"] is False  # once the backend started, nothing changes
    mine = _schedule_probe("start_jax", "--xla_cpu_enable_concurrency_optimized_scheduler=true")
    assert _chains(mine["sorts"]) == [0, 1, 0, 1, 0, 1] and mine["flags"].endswith("=true"), mine
