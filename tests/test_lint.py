"""The lint and format rules of pyproject.toml ([tool.ruff]) hold on the package, the tests and the scripts."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CHECKED = ["jaxcalli", "tests", "benchmarks", "experiments"]


def _ruff(*args):
    pytest.importorskip("ruff")  # pinned in the test extra
    return subprocess.run([sys.executable, "-m", "ruff", *args], cwd=ROOT, capture_output=True, text=True, timeout=120)


def test_ruff_check_passes():
    proc = _ruff("check", "--no-cache", *CHECKED)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]


def test_ruff_format_check_passes():
    # `ruff format jaxcalli tests benchmarks experiments` fixes what this reports
    proc = _ruff("format", "--check", "--no-cache", *CHECKED)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
