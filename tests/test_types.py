"""mypy passes on the package at the level pyproject.toml's [tool.mypy] sets (defaults plus check_untyped_defs)."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_mypy_passes():
    pytest.importorskip("mypy")  # pinned in the test extra
    # files, level and per-module overrides come from pyproject.toml; the cache (.mypy_cache,
    # git-ignored) makes a second run a few seconds
    proc = subprocess.run(
        [sys.executable, "-m", "mypy", "--no-error-summary", "--cache-dir", str(ROOT / ".mypy_cache")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-6000:] + proc.stderr[-2000:]


def test_the_package_says_it_is_typed():
    assert (ROOT / "jaxcalli" / "py.typed").is_file()  # PEP 561: the wheel ships it (hatchling takes every file of the package)
