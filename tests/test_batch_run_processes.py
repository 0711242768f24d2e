"""The whole ``jaxcalli batch`` command killed (SIGINT, then SIGKILL) and rerun: it resumes, and the
folder never holds a half-written file or a manifest that says more than the files do."""

import os
import signal
import subprocess
import sys
import time

import jaxcalli as jc
from jaxcalli.batch import read_manifest
from jaxcalli.batch.manifest import LOCK

from .batch_helpers import latest, records, stroke_files
from .signals import sigint_default

N = 240  # enough characters that the run is still planning when the signal arrives, on a loaded machine too


def _command(listing, out, *extra):
    return [
        sys.executable,
        "-m",
        "jaxcalli.cli",
        "batch",
        str(listing),
        "--out",
        str(out),
        "--no-resegment",
        "--batch-size",
        "1",
        *extra,
    ]


def _env(tmp_path):
    # A persistent compilation cache shared by the three runs keeps the test short.
    return dict(
        os.environ,
        MPLBACKEND="Agg",
        JAX_COMPILATION_CACHE_DIR=str(tmp_path / "jax-cache"),
        JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
    )


def _done(out) -> int:
    try:
        return sum(r["status"] == "done" for r in read_manifest(out / "manifest.jsonl")[0].values())
    except (OSError, ValueError):
        return 0


def _start_and_stop(cmd, env, out, at_least: int, sig) -> subprocess.CompletedProcess:
    """Start ``cmd``, wait until the manifest says ``at_least`` characters are done, send ``sig``."""
    with sigint_default():
        p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    while _done(out) < at_least and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert p.poll() is None, "the run ended before it could be stopped: " + p.stderr.read()
    p.send_signal(sig)
    stdout, stderr = p.communicate(timeout=60)
    return subprocess.CompletedProcess(cmd, p.returncode, stdout, stderr)


def _consistent(out) -> set[str]:
    """Every 'done' record has its complete file; no temporary or unlisted trajectory is left."""
    done = {k for k, r in read_manifest(out / "manifest.jsonl")[0].items() if r["status"] == "done"}
    for key in done:
        jc.read_trajectory(out / f"{key}.trajectory.json")  # raises on a partial file
    names = os.listdir(out)
    assert not [f for f in names if f.endswith(".tmp")]
    files = {f[: -len(".trajectory.json")] for f in names if f.endswith(".trajectory.json")}
    assert done <= files  # a file may precede its record (killed in between), never the other way
    return done


def _stopped(tmp_path, sig, code: int):
    """``N`` characters planned by two workers and stopped by ``sig`` once one is done: the clean
    stop's checks (exit ``code``, the summary, no traceback, no lock file left); returns
    ``(names, listing, out, env, the finished run)``."""
    names = [f"s{i:03d}" for i in range(N)]
    listing = stroke_files(tmp_path / "in", names)
    out, env = tmp_path / "out", _env(tmp_path)
    stopped = _start_and_stop(_command(listing, out, "--workers", "2"), env, out, 1, sig)
    assert stopped.returncode == code, stopped.stderr
    assert "interrupted:" in stopped.stderr and "rerun the same command to resume" in stopped.stderr
    assert "Traceback" not in stopped.stderr
    assert not (out / LOCK).exists()  # the lock file goes with the run
    return names, listing, out, env, stopped


def test_killed_runs_resume_and_leave_no_half_written_file(tmp_path):
    names, listing, out, env, _ = _stopped(tmp_path, signal.SIGINT, 130)
    first = _consistent(out)
    assert 1 <= len(first) < N and records(out, "run")[-1]["interrupted"] is True

    killed = _start_and_stop(_command(listing, out), env, out, len(first) + 1, signal.SIGKILL)
    assert killed.returncode == -signal.SIGKILL
    second = _consistent(out)
    assert first < second and len(second) < N

    final = subprocess.run(_command(listing, out), env=env, capture_output=True, text=True, timeout=300)
    assert final.returncode == 0, final.stderr
    assert "skipped (already planned)" in final.stderr
    end = records(out, "run")[-1]
    assert end["skipped"] >= len(second) and end["planned"] == N - end["skipped"]
    assert _consistent(out) == set(names)
    assert sorted(r["key"] for r in records(out) if r["status"] == "done") == names  # each once
    assert set(latest(out)) == set(names)


def test_sigterm_stops_like_ctrl_c_with_its_own_exit_status(tmp_path):
    """SIGTERM (service managers, timeout, schedulers) stops a run as cleanly as SIGINT: the summary,
    the end record, no half-written file, the lock removed; exit status 143 (128 + SIGTERM)."""
    _, _, out, _, stopped = _stopped(tmp_path, signal.SIGTERM, 143)
    assert "jaxcalli: terminated" in stopped.stderr
    done = _consistent(out)
    end = records(out, "run")[-1]
    assert end["event"] == "end" and end["interrupted"] is True and 1 <= len(done) < N
