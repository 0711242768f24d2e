"""Every script in experiments/ and benchmarks/ runs on a tiny input (``--quick``) and writes its table.

Each script runs in its own process, as a user runs it (``python experiments/x.py``), with
``MPLBACKEND=Agg``, and writes under this test's temporary folder (``--out``). The processes share
the session's persistent JAX compilation cache (tests/conftest.py), so programs that several
scripts or other tests compile (the re-segmentation of the quick character, for one) are compiled
once, and a second run of the suite compiles almost nothing. No timing is asserted.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# (script, table it writes); an experiment's --out is a folder, a benchmark's the table itself
SCRIPTS = [
    ("experiments/batch_speed.py", "batch_speed.md"),
    ("experiments/flight_targets.py", "flight_targets.md"),
    ("experiments/gradient_accuracy.py", "gradient_accuracy.md"),
    ("experiments/gradient_cost.py", "gradient_cost.md"),
    ("experiments/hessian_band.py", "hessian_band.md"),
    ("experiments/resegmentation.py", "resegmentation.md"),
    ("experiments/scale.py", "scale.md"),
    ("benchmarks/bench_batch_run.py", "batch_run.md"),
    ("benchmarks/bench_bounded_qp.py", "bounded_qp.md"),
    ("benchmarks/bench_export.py", "export.md"),
    ("benchmarks/bench_min_jerk.py", "min_jerk.md"),
    ("benchmarks/bench_pad.py", "pad.md"),
    ("benchmarks/bench_retiming.py", "retiming.md"),
    ("benchmarks/bench_bounds.py", "bounds.md"),
    ("benchmarks/bench_newton.py", "newton.md"),
    ("benchmarks/bench_start.py", "start.md"),
    ("benchmarks/bench_kanjivg_all.py", "kanjivg_all.md"),
    ("benchmarks/bench_workers.py", "workers.md"),
    ("benchmarks/bench_xla_threads.py", "xla_threads.md"),
]

NOT_RUN = {
    # flight experiments of issue 22: their --quick forms fly 一 but take 20-120 s each (compiling the
    # flight and the tracked re-timing), too long for the suite; run them by hand (issue 22's note)
    "experiments/robustness.py",
    "experiments/width_ink.py",
    "experiments/retiming_ink.py",
    "experiments/retiming_tracking.py",
    "experiments/retiming_tracking_hook.py",
    "experiments/stroke_ink.py",
    # plans two characters alone and by three executors, with L-BFGS and with Newton (compiling the
    # padded vmap programs of both): its --quick form took 230 s of wall time at load 9
    "experiments/executor_agreement.py",
}
"""Scripts this test does not run, each named here with its reason (a new script must be added to
SCRIPTS, or here): a gap, listed in the closing note of issue 22."""


@pytest.fixture(scope="session")
def compilation_cache() -> Path:
    """The session's persistent compilation cache (tests/conftest.py), shared with the other tests."""
    return Path(os.environ["JAX_COMPILATION_CACHE_DIR"])


def test_every_script_is_run_here():
    found = {
        str(p.relative_to(ROOT))
        for d in ("experiments", "benchmarks")
        for p in (ROOT / d).glob("*.py")
        if not p.name.startswith("_")
    }
    assert found - NOT_RUN == {script for script, _ in SCRIPTS}


@pytest.mark.parametrize("script, table", SCRIPTS, ids=[Path(s).stem for s, _ in SCRIPTS])
def test_script_quick_writes_its_table(script, table, tmp_path, compilation_cache):
    out = tmp_path if script.startswith("experiments/") else tmp_path / table
    env = {
        **os.environ,
        "MPLBACKEND": "Agg",
        "JAX_COMPILATION_CACHE_DIR": str(compilation_cache),
        "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
        "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES": "0",
    }
    proc = subprocess.run(
        [sys.executable, script, "--quick", "--out", str(out)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, f"{script} --quick failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    text = (tmp_path / table).read_text(encoding="utf-8")
    assert text.startswith("# ") and "|---" in text, text[:500]


def _bench():
    spec = importlib.util.spec_from_file_location("_bench", ROOT / "benchmarks" / "_bench.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("default", ["experiments/results", "benchmarks/results/min_jerk.md"])
def test_quick_runs_never_write_over_the_committed_results(default):
    bench = _bench()
    committed = ROOT / default
    quick = bench.quick_path(committed)
    assert quick != committed and bench.QUICK in quick.relative_to(ROOT).parts
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    probe = quick / "probe.md" if not committed.suffix else quick
    ignored = subprocess.run(["git", "check-ignore", "-q", "--no-index", str(probe.relative_to(ROOT))], cwd=ROOT)
    assert ignored.returncode == 0, f"{probe} is not git-ignored"
