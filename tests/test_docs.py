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
    _no_raw_roles(tmp_path / "site")


RAW_ROLE = re.compile(r":(?:py:)?(?:func|class|mod|data|attr|meth|obj|exc|const):`")
NAME = re.compile(r"\bjaxcalli(?:\.[A-Za-z_]\w*)+(?![\w-])")  # not a format name such as jaxcalli.crazyflie-parts


def _resolves(name: str) -> bool:
    """Whether ``name`` (``jaxcalli.a.b``) is an importable module or an attribute reached from one
    (a dataclass field, a class annotation, or an attribute an instance sets, counts)."""
    import importlib

    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for attr in parts[k:]:
            if not hasattr(obj, attr):  # a dataclass field without a default is only an annotation
                return isinstance(obj, type) and (attr in getattr(obj, "__annotations__", {}) or _sets(obj, attr))
            obj = getattr(obj, attr)
        return True
    return False


def _sets(cls: type, attr: str) -> bool:
    """Whether a method of ``cls`` assigns ``self.<attr>``."""
    import inspect

    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return False
    return re.search(rf"self\.{attr}\s*[:=]", source) is not None


def _no_raw_roles(site: Path) -> None:
    """The built pages show no Sphinx role as text (docs/griffe_roles.py turns them into links)."""
    raw = []
    for page in site.rglob("*.html"):
        html = page.read_text(encoding="utf-8")
        raw += [f"{page.relative_to(site)}: {m.group(0)}" for m in RAW_ROLE.finditer(html)]
    assert not raw, f"{len(raw)} raw Sphinx roles on the site, e.g. {raw[:5]}"


def _doc_sources() -> list[Path]:
    pages = [p for p in DOCS.rglob("*.md") if "notes" not in p.relative_to(DOCS).parts]
    return [ROOT / "README.md", *pages]


def test_every_jaxcalli_name_the_docs_mention_exists():
    dead = {
        f"{page.relative_to(ROOT)}: {name}"
        for page in _doc_sources()
        for name in NAME.findall(page.read_text(encoding="utf-8"))
        if not _resolves(name.rstrip("."))
    }
    assert not dead, f"names that do not exist: {sorted(dead)}"


def test_every_name_in_a_docstring_role_exists():
    """Every Sphinx role in the package's docstrings, resolved as the site resolves it
    (docs/griffe_roles.py, from the docstring's own scope), names an object that exists: in the
    package, the standard library or a dependency."""
    griffe = pytest.importorskip("griffe")
    sys.path.insert(0, str(DOCS))
    try:
        import griffe_roles
    finally:
        sys.path.remove(str(DOCS))
    package = griffe.load("jaxcalli", search_paths=[str(ROOT)])
    names, dead = griffe_roles.index(package), set()
    for obj in griffe_roles.walk(package):
        for match in griffe_roles.ROLE.finditer(obj.docstring.value if obj.docstring else ""):
            name = griffe_roles.resolve(obj, match.group(3), names)
            in_a_class = any(name in cls.members for cls in obj.module.classes.values())  # :meth:`close`
            if not (_resolves(name) or _resolves(f"{obj.module.path}.{name}") or _resolves(f"builtins.{name}") or in_a_class):
                dead.add(f"{obj.path}: {match.group(0)} -> {name}")
    assert not dead, f"{len(dead)} roles name what does not exist: {sorted(dead)}"
