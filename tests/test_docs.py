"""The documentation site: it builds with warnings as errors (mkdocs + mkdocstrings, from the
docstrings), its worked examples run as written, and the stats page lists every key a plan writes."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import jaxcalli as jc

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"


def _blocks(page: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", (DOCS / page).read_text(encoding="utf-8"), flags=re.S)


@pytest.mark.parametrize("page", ["index.md", "examples/gradient-check.md", "examples/batched-planning.md"])
def test_the_examples_run_as_written(page, tmp_path, monkeypatch, capsys):
    blocks = _blocks(page)
    assert blocks, f"{page} has no python example"
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(DOCS / page), "exec"), namespace)
    assert capsys.readouterr().out.strip()  # each prints its figures


def _keys(d: dict, prefix: str = "") -> set[str]:
    out = set()
    for k, v in d.items():
        out |= _keys(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k}
    return out


def test_the_stats_page_lists_every_key():
    page = (DOCS / "stats.md").read_text(encoding="utf-8")
    listed = set(re.findall(r"`([a-zA-Z_][\w.]*)`", page))
    plan = jc.plan_character("一", jc.PlanOptions(bounds=jc.BoundSpec(max_accel=0.5)))
    missing = sorted(_keys(plan.trajectory.stats) - listed)
    assert not missing, f"docs/stats.md does not list {missing}"


def test_the_site_builds_strictly(tmp_path):
    pytest.importorskip("mkdocstrings")  # in the test extra
    mkdocs = shutil.which("mkdocs", path=str(Path(sys.executable).parent)) or shutil.which("mkdocs")
    proc = subprocess.run(
        [mkdocs, "build", "--strict", "--site-dir", str(tmp_path / "site")], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
