"""The public API: every re-exported name resolves, and importing the CLI stays light."""

import subprocess
import sys

import jaxcalli


def test_every_public_name_resolves():
    for name in jaxcalli.__all__:
        assert getattr(jaxcalli, name) is not None, name
    assert set(jaxcalli.__all__) <= set(dir(jaxcalli))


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
