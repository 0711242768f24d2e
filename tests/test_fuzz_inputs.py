"""Fuzzing every input format (issue 15): valid samples mutated by hypothesis (truncation, byte
flips, deep nesting, huge and tiny numbers, duplicated keys, wrong types, Unicode names).

The rule checked: a loader returns characters or raises a :class:`~jaxcalli.errors.JaxcalliError`
whose message names the file and holds no exception name; through the CLI entry point, exit 0 or
exit 2 with one line. Most examples go through the loaders in process (fast); a few through
``jaxcalli.cli.main`` (planning is the slow part: ``--no-plot --no-resegment``).

Seeded (``derandomize=True``), so a failure reproduces. ``JAXCALLI_FUZZ_EXAMPLES`` (default 60)
sets the examples per format for the loaders; the CLI runs a tenth of that. To see how many ran
and what they hit: ``pytest tests/test_fuzz_inputs.py --hypothesis-show-statistics``.
"""

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from jaxcalli import cli
from jaxcalli.errors import JaxcalliError
from jaxcalli.sources import load

from .hostile import EXCEPTION_NAME, check_rule, stroke_points, trajectory_dict

DATA = Path(__file__).parent / "data"
HANZI = Path(__file__).parents[1] / "jaxcalli" / "data" / "hanzi" / "09a6c.json"
EXAMPLES = int(os.environ.get("JAXCALLI_FUZZ_EXAMPLES", "60"))
LOADER = settings(
    max_examples=EXAMPLES,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.function_scoped_fixture],
)
CLI = settings(LOADER, max_examples=max(2, EXAMPLES // 10))


def _small_trajectory() -> bytes:
    """A valid trajectory file with a problem block (so its checks are fuzzed too)."""
    doc = trajectory_dict(stroke_points(), 6.0, strokes=[[[0.25, 0.5], [0.45, 0.5]]])
    t = [0.0, 2.0, 4.0, 6.0]
    doc["problem"] = {
        "w_g": 1e-4,
        "spans": 9,
        "boundary": "rest",
        "bounds": None,
        "waypoints": {
            "t": t,
            "p": [[0.2, 0.5, 0.05], [0.25, 0.5, -0.003], [0.45, 0.5, -0.003], [0.5, 0.5, 0.05]],
            "w": [1.0, 1.0, 1.0, 1.0],
            "pen_down": [False, True, True, False],
        },
    }
    doc["pen"] = [[1.5, 4.5]]
    return json.dumps(doc, indent=1).encode()


SAMPLES = {
    "json": (DATA / "tablet.json").read_bytes(),
    "inkml": (DATA / "pen.inkml").read_bytes(),
    "svg": (DATA / "painted.svg").read_bytes(),
    "svg-drawing": (DATA / "drawing.svg").read_bytes(),
    "mmah": HANZI.read_bytes(),
    "trajectory": _small_trajectory(),
}
SUFFIX = {
    "json": ".json",
    "inkml": ".inkml",
    "svg": ".svg",
    "svg-drawing": ".svg",
    "mmah": ".json",
    "trajectory": ".trajectory.json",
}

NUMBERS = [
    "1e308",
    "-1e308",
    "1e309",
    "-1e400",
    "4.9e-324",
    "1e-320",
    "-0",
    "0",
    "1e9",
    "1e10",
    "-1",
    "1e-9",
    "1" + "0" * 400,
    "123456789012345678901234567890",
    "1" * 5000,
    "NaN",
    "Infinity",
    "-Infinity",
    "0.5",
    "3",
]
ODD_TYPES = [None, True, False, "x", "", [], {}, [[1, 2]], {"a": 1}, 1e308, -1, 0, [None], "\u202e\u0000"]
_NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


# ----------------------------------------------------------------------------- byte mutations


def _truncate(draw, data: bytes) -> bytes:
    return data[: draw(st.integers(0, len(data)))]


def _flip(draw, data: bytes) -> bytes:
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 8))):
        if out:
            out[draw(st.integers(0, len(out) - 1))] = draw(st.integers(0, 255))
    return bytes(out)


def _number(draw, data: bytes) -> bytes:
    spans = [m.span() for m in _NUMBER.finditer(data)]
    if not spans:
        return data
    a, b = spans[draw(st.integers(0, len(spans) - 1))]
    return data[:a] + draw(st.sampled_from(NUMBERS)).encode() + data[b:]


def _repeat(draw, data: bytes) -> bytes:
    """A slice repeated many times (duplicated points, elements, keys)."""
    if len(data) < 2:
        return data
    a = draw(st.integers(0, len(data) - 2))
    b = draw(st.integers(a + 1, min(len(data), a + 80)))
    return data[:b] + data[a:b] * draw(st.sampled_from([2, 10, 1000])) + data[b:]


def _nest_json(draw, data: bytes) -> bytes:
    spans = [m.span() for m in _NUMBER.finditer(data)]
    if not spans:
        return data
    a, b = spans[draw(st.integers(0, len(spans) - 1))]
    d = draw(st.sampled_from([2, 63, 64, 65, 5000]))
    return data[:a] + b"[" * d + data[a:b] + b"]" * d + data[b:]


def _nest_xml(draw, data: bytes) -> bytes:
    close = data.rfind(b"</")
    if close <= 0:
        return data
    tag = draw(st.sampled_from([b"g", b"traceGroup", b"use", b"svg"]))
    d = draw(st.sampled_from([2, 120, 130, 5000]))
    return data[:close] + (b"<" + tag + b">") * d + (b"</" + tag + b">") * d + data[close:]


def _xml_text(draw, data: bytes) -> bytes:
    """An attribute value or id replaced with arbitrary (escaped) text, Unicode included."""
    spans = [m.span(1) for m in re.finditer(rb'="([^"]*)"', data)]
    if not spans:
        return data
    a, b = spans[draw(st.integers(0, len(spans) - 1))]
    text = draw(st.text(max_size=12))
    esc = text.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;").encode("utf-8", "surrogatepass")
    return data[:a] + esc + data[b:]


# ----------------------------------------------------------------------------- JSON tree mutations


def _paths(obj, path=()):
    yield path
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, path + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:6]):
            yield from _paths(v, path + (i,))


def _replace(obj, path, value):
    if not path:
        return value
    obj[path[0]] = _replace(obj[path[0]], path[1:], value)
    return obj


def _get(obj, path):
    for p in path:
        obj = obj[p]
    return obj


def _json_tree(draw, data: bytes) -> bytes:
    """Wrong types, Unicode strings, deleted or duplicated keys in the parsed document."""
    obj = json.loads(data)
    paths = list(_paths(obj))
    path = paths[draw(st.integers(0, len(paths) - 1))]
    node = _get(obj, path)
    op = draw(st.sampled_from(["type", "unicode", "delete", "duplicate"]))
    if op == "type" or (op in ("delete", "duplicate") and not isinstance(node, dict)):
        obj = _replace(obj, path, draw(st.sampled_from(ODD_TYPES)))
    elif op == "unicode":
        obj = _replace(obj, path, draw(st.text(max_size=10)))
    elif op == "delete" and node:
        del node[draw(st.sampled_from(sorted(node)))]
    if op == "duplicate" and isinstance(node, dict) and node:
        key = draw(st.sampled_from(sorted(node)))
        text = json.dumps(obj, ensure_ascii=draw(st.booleans()))
        inner = json.dumps({key: draw(st.sampled_from(ODD_TYPES))})[1:-1]
        return text.replace(json.dumps(key) + ":", inner + ", " + json.dumps(key) + ":", 1).encode("utf-8", "surrogatepass")
    return json.dumps(obj, ensure_ascii=draw(st.booleans())).encode("utf-8", "surrogatepass")


BYTE_OPS = [_truncate, _flip, _number, _repeat]
OPS = {
    "json": BYTE_OPS + [_nest_json, _json_tree, _json_tree],
    "mmah": BYTE_OPS + [_nest_json, _json_tree, _json_tree],
    "trajectory": BYTE_OPS + [_nest_json, _json_tree, _json_tree],
    "inkml": BYTE_OPS + [_nest_xml, _xml_text],
    "svg": BYTE_OPS + [_nest_xml, _xml_text],
    "svg-drawing": BYTE_OPS + [_nest_xml, _xml_text],
}


@st.composite
def mutated(draw, kind: str) -> bytes:
    data = SAMPLES[kind]
    ops = draw(st.lists(st.sampled_from(OPS[kind]), min_size=1, max_size=3))
    for op in ops:
        event(f"{kind}: {op.__name__.strip('_')}")
        try:
            data = op(draw, data)
        except (ValueError, UnicodeDecodeError, RecursionError):  # a tree op on bytes an earlier op broke or nested
            pass
    return data


# ----------------------------------------------------------------------------- oracles


def _load_checked(path: Path) -> None:
    try:
        chars = load(path)
    except JaxcalliError as e:
        msg = str(e)
        event("refused")
        assert not EXCEPTION_NAME.search(msg), msg
        assert path.name in msg, msg
        return
    event("accepted")
    for ch in chars:
        for s in ch.strokes:
            assert np.isfinite(s.points).all()
            assert s.width is None or (np.isfinite(s.width).all() and (s.width >= 0).all())


def _trajectory_checked(path: Path) -> None:
    from jaxcalli.sim.flight import FlightOptions, prepare_flight, sim_params
    from jaxcalli.trajectory import read_trajectory

    try:
        traj = read_trajectory(path)
        prepare_flight(traj, FlightOptions(), sim_params(FlightOptions()), str(path))
    except JaxcalliError as e:
        event("refused")
        assert not EXCEPTION_NAME.search(str(e)) and path.name in str(e), str(e)
        return
    event("accepted")


def _write(tmp_path_factory, kind: str, data: bytes) -> Path:
    f = tmp_path_factory.mktemp("fuzz") / f"sample{SUFFIX[kind]}"
    f.write_bytes(data)
    return f


@pytest.mark.parametrize("kind", ["json", "inkml", "svg", "svg-drawing", "mmah"])
@LOADER
@given(data=st.data())
def test_loaders_on_mutated_samples(kind, tmp_path_factory, data):
    _load_checked(_write(tmp_path_factory, kind, data.draw(mutated(kind))))


@LOADER
@given(data=st.data())
def test_trajectory_reader_and_flight_checks_on_mutated_samples(tmp_path_factory, data):
    _trajectory_checked(_write(tmp_path_factory, "trajectory", data.draw(mutated("trajectory"))))


@pytest.mark.parametrize("kind", ["json", "inkml", "svg", "mmah"])
@CLI
@given(data=st.data())
def test_cli_plan_on_mutated_samples(kind, tmp_path_factory, capsys, data):
    f = _write(tmp_path_factory, kind, data.draw(mutated(kind)))
    rc = cli.main(["plan", str(f), "--out", str(f.parent / "out"), "--no-plot", "--no-resegment", "-q"])
    event(f"exit {rc}")
    # planning errors do not name the file yet (see test_hostile.py's xfail): the rest of the rule
    check_rule(rc, capsys.readouterr().err)


@pytest.fixture
def no_simulator(monkeypatch):
    import jaxcalli.sim.flight as flight

    def stop(*a, **k):
        raise JaxcalliError("stub: reached the simulator")

    monkeypatch.setattr(flight, "simulate_batch", stop)


@CLI
@given(data=st.data())
def test_cli_fly_on_mutated_trajectories(tmp_path_factory, capsys, no_simulator, data):
    """Through ``jaxcalli fly`` up to the flight (the simulator is stubbed: it is not under test)."""
    f = _write(tmp_path_factory, "trajectory", data.draw(mutated("trajectory")))
    rc = cli.main(["fly", str(f), "--out", str(f.parent / "out"), "--no-plot", "-q"])
    err = capsys.readouterr().err
    event("reached the simulator" if "stub" in err else f"exit {rc}")
    check_rule(rc, err, None if "stub" in err else f.name)
