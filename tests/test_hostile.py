"""Hostile and absurd inputs through the CLI entry point, in process: exit 2 with one line that
names the file and says what is wrong, no exception names, nothing written, and the expensive
step never reached (its function is patched to fail)."""

import json

import pytest

from jaxcalli import cli
from jaxcalli.limits import MAX_TURNING_POINTS

from .hostile import CASES, SECRET, check_rule, stroke_points, trajectory_dict, write_cases


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    return write_cases(tmp_path_factory.mktemp("hostile"))


def _guard(monkeypatch, case):
    """The SVG parser and the simulator (and, for nesting, the JSON parser) fail the test if reached."""
    import svgelements

    import jaxcalli.sim.flight as flight

    def reached(*a, **k):
        raise AssertionError("the work the limit guards was started")

    monkeypatch.setattr(svgelements.SVG, "parse", staticmethod(reached))
    monkeypatch.setattr(flight, "simulate_batch", reached)
    if case.name.startswith("deep") and case.name.endswith(".json"):
        monkeypatch.setattr(json, "loads", reached)


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_hostile_input_exits_2_with_one_line(case, files, tmp_path, capsys, monkeypatch):
    _guard(monkeypatch, case)
    out = tmp_path / "out"
    rc = cli.main([case.command, str(files[case.name]), "--out", str(out), "--no-plot", "-q"])
    err = capsys.readouterr().err
    check_rule(rc, err, case.name)
    assert rc == 2 and case.message in err, err
    assert SECRET not in err
    assert not out.exists() or not any(p.is_file() for p in out.rglob("*"))


def test_deep_stats_in_a_trajectory_file(tmp_path, capsys):
    doc = trajectory_dict(stroke_points(), 10.0)
    doc["stats"] = json.loads("[" * 70 + "]" * 70)
    f = tmp_path / "stats.trajectory.json"
    f.write_text(json.dumps(doc))
    assert cli.main(["fly", str(f), "--out", str(tmp_path / "o"), "--no-plot", "-q"]) == 2
    assert "nested deeper than 64 levels (found 71)" in capsys.readouterr().err


def test_too_many_flight_steps_refused_before_flying(tmp_path, capsys, monkeypatch):
    import jaxcalli.sim.flight as flight

    monkeypatch.setattr(flight, "simulate_batch", lambda *a, **k: pytest.fail("flown"))
    paths = []
    for i in range(3):  # 3 x (1 s hover + 2,900 s + 2 s hover) at 200 Hz: 3 x (200 + 580,001 + 400) steps
        f = tmp_path / f"t{i}.trajectory.json"
        f.write_text(json.dumps(trajectory_dict(stroke_points(), 2900.0)))
        paths.append(str(f))
    assert cli.main(["fly", *paths, "--out", str(tmp_path / "o"), "--no-plot", "-q"]) == 2
    err = capsys.readouterr().err
    check_rule(2, err)
    assert "flying 3 UAVs together takes 1741803 simulation steps" in err and "more than the limit of 1500000" in err


def test_huge_trajectory_file_is_not_read(tmp_path, capsys, monkeypatch):
    from pathlib import Path

    f = tmp_path / "huge.trajectory.json"
    with open(f, "wb") as fh:  # a sparse 65 MiB file
        fh.truncate(65 * 2**20)
    monkeypatch.setattr(Path, "read_bytes", lambda self: pytest.fail("read"))
    assert cli.main(["fly", str(f), "--out", str(tmp_path / "o"), "-q"]) == 2
    err = capsys.readouterr().err
    check_rule(2, err, "huge.trajectory.json")
    assert "65.0 MiB, more than the limit of 64 MiB" in err


def test_absurd_seed_is_a_usage_error(tmp_path, capsys):
    f = tmp_path / "t.trajectory.json"
    f.write_text(json.dumps(trajectory_dict(stroke_points(), 10.0)))
    assert cli.main(["fly", str(f), "--seed", str(2**70), "--out", str(tmp_path / "o"), "-q"]) == 2
    check_rule(2, capsys.readouterr().err)


def _zigzag(tmp_path):
    n = 2 * MAX_TURNING_POINTS
    f = tmp_path / "zigzag.json"
    f.write_text(json.dumps({"strokes": [{"points": [[(i % 2) * 100, i] for i in range(n)]}]}))
    return f


def test_a_stroke_with_too_many_turning_points(tmp_path, capsys):
    rc = cli.main(["plan", str(_zigzag(tmp_path)), "--out", str(tmp_path / "o"), "--no-plot", "--no-resegment", "-q"])
    err = capsys.readouterr().err
    check_rule(rc, err)
    assert rc == 2 and f"more than {MAX_TURNING_POINTS} turning points" in err


def test_a_stroke_with_too_many_turning_points_names_the_file(tmp_path, capsys):
    cli.main(["plan", str(_zigzag(tmp_path)), "--out", str(tmp_path / "o"), "--no-plot", "--no-resegment", "-q"])
    assert "zigzag.json" in capsys.readouterr().err


def test_a_plan_with_too_many_spans_is_refused_before_building_it(tmp_path, capsys, monkeypatch):
    """1,000 zigzag points (a 15 kB file) ask for about 24,000 spans (4,000 points: 96,000 spans,
    a 68 GiB dense jerk Gram)."""
    import jaxcalli.spline as spline

    monkeypatch.setattr(spline, "span_coefficients", lambda *a: pytest.fail("the spline tables were built"))
    f = tmp_path / "zigzag.json"
    f.write_text(json.dumps({"strokes": [{"points": [[(i % 2) * 100, i * 0.5] for i in range(1000)]}]}))
    rc = cli.main(["plan", str(f), "--out", str(tmp_path / "o"), "--no-plot", "--no-resegment", "-q"])
    err = capsys.readouterr().err
    assert rc == 2 and "spans" in err, err
