"""The public API: every re-exported name resolves, the lazy export table, ``__all__``, ``dir()`` and
the names for type checkers agree, and importing the CLI stays light."""

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import jaxcalli

INIT = Path(jaxcalli.__file__)
#: the names jaxcalli/__init__.py imports at once (cheap: no JAX), not through the lazy table
EAGER = {"errors", "status"}


def test_every_public_name_resolves():
    for name in jaxcalli.__all__:
        assert getattr(jaxcalli, name) is not None, name
    assert set(jaxcalli.__all__) <= set(dir(jaxcalli))


def test_all_is_the_table_plus_the_eager_names():
    names = jaxcalli.__all__
    assert names == sorted(set(names)), "__all__: sorted, no duplicates"
    lazy = set(jaxcalli._EXPORTS)
    assert lazy <= set(names), sorted(lazy - set(names))
    for name in set(names) - lazy:  # imported at once by __init__, from a light module
        value = vars(jaxcalli)[name]
        assert value.__module__.removeprefix("jaxcalli.") in EAGER, (name, value.__module__)


def test_each_name_comes_from_the_module_the_table_names():
    for name, module in jaxcalli._EXPORTS.items():
        home = importlib.import_module(f"jaxcalli.{module}")
        value = getattr(jaxcalli, name)
        assert value is getattr(home, name), (name, module)
        if hasattr(home, "__all__"):
            assert name in home.__all__, f"{name} is not public in jaxcalli.{module}"
        defined_in = getattr(value, "__module__", None)  # constants (DEFAULT_W_G) have none
        if defined_in is not None:
            # the module itself, or one of its submodules that it re-exports from
            assert defined_in == home.__name__ or defined_in.startswith(home.__name__ + "."), (name, defined_in)


def test_dir_lists_the_public_names():
    assert dir(jaxcalli) == sorted(set(jaxcalli.__all__) | {"__version__"})


def test_type_checking_imports_match_the_table():
    """The ``if TYPE_CHECKING:`` block of __init__.py (for type checkers and IDEs) names the same
    modules as the lazy table, one import per name."""
    tree = ast.parse(INIT.read_text(encoding="utf-8"))
    (block,) = [n for n in tree.body if isinstance(n, ast.If) and "TYPE_CHECKING" in ast.unparse(n.test)]
    seen = {}
    for node in block.body:
        assert isinstance(node, ast.ImportFrom) and node.level == 1, ast.unparse(node)
        for alias in node.names:
            assert alias.asname == alias.name, ast.unparse(node)  # `X as X`: a re-export
            assert alias.name not in seen, alias.name
            seen[alias.name] = node.module
    assert seen == jaxcalli._EXPORTS


def test_star_import_in_a_fresh_interpreter():
    code = (
        "import jax; jax.config.update('jax_enable_x64', True)\n"
        "import jaxcalli\n"
        "ns = {}\n"
        "exec('from jaxcalli import *', ns)\n"
        "missing = sorted(set(jaxcalli.__all__) - set(ns))\n"
        "print(len(jaxcalli.__all__), missing)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.split() == [str(len(jaxcalli.__all__)), "[]"], out.stdout + out.stderr[-2000:]


def test_unknown_name_is_an_attribute_error():
    try:
        jaxcalli.no_such_thing  # noqa: B018
    except AttributeError as e:
        assert "no_such_thing" in str(e)
    else:
        raise AssertionError("expected AttributeError")


def test_importing_the_cli_does_not_import_jax():
    code = "import sys, jaxcalli.cli; print('jax' in sys.modules, 'matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.split() == ["False", "False"], out.stderr
