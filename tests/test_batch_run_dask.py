"""The Dask path: a LocalCluster of two worker processes, one killed in the middle of the run."""

import os
import signal
import threading
import time

import pytest

import jaxcalli as jc
import jaxcalli.batch as jb

from .batch_helpers import FAST, records, stroke_files

distributed = pytest.importorskip("distributed")

from jaxcalli.batch.distributed import local_cluster  # noqa: E402

N = 24


def _kill_a_worker_after_first_result(pids: dict, out, killed: list, stop: threading.Event):
    while not stop.is_set():
        done = [r for r in records(out) if r["status"] == "done"] if (out / "manifest.jsonl").exists() else []
        if done:
            busy = {r["worker"] for r in done}
            victim = next(pid for pid in pids.values() if any(w.endswith(f":{pid}") for w in busy))
            os.kill(victim, signal.SIGKILL)
            killed.append((victim, len(done)))
            return
        time.sleep(0.02)


@pytest.mark.filterwarnings(
    "ignore::DeprecationWarning", "ignore::ResourceWarning", "ignore::pytest.PytestUnraisableExceptionWarning"
)
def test_a_killed_dask_worker_loses_and_duplicates_nothing(tmp_path, monkeypatch):
    # The workers share a persistent compilation cache: the restarted one need not compile again.
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "jax-cache"))
    monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    names = [f"d{i:02d}" for i in range(N)]
    listing = stroke_files(tmp_path / "in", names)
    out = tmp_path / "out"
    killed, stop = [], threading.Event()
    with local_cluster(2) as client:
        pids = client.run(os.getpid)  # worker address -> pid (the worker processes, not their nannies)
        watcher = threading.Thread(target=_kill_a_worker_after_first_result, args=(pids, out, killed, stop))
        watcher.start()
        try:
            summary = jb.run(listing, out, FAST, client=client, batch_size=1, quiet=True)
        finally:
            stop.set()
            watcher.join()
    assert killed and killed[0][1] < N, "no worker was killed while characters were still to plan"
    assert (summary.planned, summary.n_failed) == (N, 0)
    done = [r["key"] for r in records(out) if r["status"] == "done"]
    assert sorted(done) == names  # every character exactly once
    for key in names:
        jc.read_trajectory(out / f"{key}.trajectory.json")
    assert len({r["worker"] for r in records(out)}) >= 2  # the work went on elsewhere
