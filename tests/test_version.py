"""The version is defined once (jaxcalli/_version.py) and reported the same everywhere."""

import importlib.metadata
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import jaxcalli
import jaxcalli.cli as cli
from jaxcalli._version import __version__

ROOT = Path(__file__).resolve().parent.parent


def test_version_command_prints_the_version_and_exits_0():
    proc = subprocess.run(
        [sys.executable, "-m", "jaxcalli.cli", "--version"], capture_output=True, text=True, timeout=60, cwd=ROOT
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == f"jaxcalli {jaxcalli.__version__}\n"
    assert proc.stderr == ""


def test_version_in_process_without_jax(capsys):
    code = "import sys; from jaxcalli.cli import main; rc = main(['--version']); print(rc, 'jax' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.stdout.split() == ["jaxcalli", __version__, "0", "False"], proc.stderr
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out == f"jaxcalli {__version__}\n"


def test_one_version_everywhere():
    assert jaxcalli.__version__ == __version__
    assert "__version__" in dir(jaxcalli)
    parts = __version__.split(".")
    assert len(parts) == 3 and all(p.isdigit() for p in parts), __version__  # MAJOR.MINOR.PATCH
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    assert project["tool"]["hatch"]["version"]["path"] == "jaxcalli/_version.py"


def test_installed_metadata_has_the_version():
    try:
        installed = importlib.metadata.version("jaxcalli")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("jaxcalli is not installed (pip install -e .)")
    assert installed == __version__  # reinstall (pip install -e .) after changing _version.py
    (script,) = importlib.metadata.entry_points(group="console_scripts", name="jaxcalli")
    assert script.value == "jaxcalli.cli:main"


def test_the_changelog_has_the_version():
    headings = [line for line in (ROOT / "CHANGELOG.md").read_text(encoding="utf-8").splitlines() if line.startswith("## ")]
    assert headings[0] == "## Unreleased"
    assert any(h.startswith(f"## {__version__} - ") for h in headings), f"CHANGELOG.md: no section for {__version__}"
