"""The lint rules of pyproject.toml ([tool.ruff]) hold on the package, the tests and the scripts."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_ruff_check_passes():
    pytest.importorskip("ruff")  # pinned in the test extra
    proc = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "jaxcalli", "tests", "benchmarks", "experiments"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
