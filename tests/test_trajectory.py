"""The trajectory file: round trip, independent re-verification with scipy, validation, atomicity."""

import json

import numpy as np
import pytest
from scipy.interpolate import BSpline

import jaxcalli as jc
from jaxcalli.trajectory import trajectory_to_dict

from .reference import reference_qp, solve_equality

TIMES = np.array([0.0, 1.2, 2.0, 3.1, 4.5])
POINTS = np.array([[0.0, 0.0, 0.08], [0.1, 0.0, -0.004], [0.3, 0.1, -0.004], [0.3, 0.4, -0.004], [0.5, 0.4, 0.08]])


@pytest.fixture(scope="module")
def trajectory():
    return jc.plan_waypoints(
        POINTS,
        TIMES,
        weights=[1, 2, 2, 2, 1],
        pen_down=POINTS[:, 2] < 0,
        name="光",
        spans=14,
        w_g=2e-3,
        strokes=[POINTS[1:4, :2]],
    )


def test_round_trip(tmp_path, trajectory):
    path = jc.write_trajectory(trajectory, tmp_path / "a.trajectory.json")
    back = jc.read_trajectory(path)
    assert back.name == "光" and back.duration == trajectory.duration
    np.testing.assert_array_equal(back.control_points, trajectory.control_points)
    np.testing.assert_allclose(back.knots, trajectory.knots, rtol=0, atol=0)
    assert back.pen == trajectory.pen and back.problem == json.loads(json.dumps(trajectory.problem))
    np.testing.assert_array_equal(back.strokes[0], POINTS[1:4, :2])
    t = np.linspace(0, trajectory.duration, 33)
    for order in range(4):
        np.testing.assert_array_equal(back.evaluate(t, order), trajectory.evaluate(t, order))
    raw = json.loads(path.read_text(encoding="utf-8"))
    assert raw["format"] == "jaxcalli.trajectory" and raw["version"] == 1 and raw["units"] == "m, s"
    assert "光" in path.read_text(encoding="utf-8")  # UTF-8, not escaped


def test_file_is_reproduced_and_reverified_by_scipy_alone(tmp_path, trajectory):
    """From the JSON only: scipy evaluates the spline, and re-solving the stated problem with an
    independent construction (scipy basis, quadrature Gram, numpy KKT) gives the same points."""
    path = jc.write_trajectory(trajectory, tmp_path / "b.json")
    raw = json.loads(path.read_text(encoding="utf-8"))
    knots = np.array(raw["spline"]["knots"])
    c = np.array(raw["spline"]["control_points"])
    spline = BSpline(knots, c, 3)
    t = np.linspace(0, raw["duration"], 41)
    np.testing.assert_allclose(spline(t), trajectory.position(t), atol=1e-13)

    P, q, A, b, _, _ = reference_qp(raw)
    x = solve_equality(P, q, A, b)
    np.testing.assert_allclose(c, x, atol=1e-10)


def test_writing_nan_fails_and_leaves_nothing(tmp_path, trajectory):
    bad = trajectory.replace(spline=trajectory.spline._replace(control_points=trajectory.spline.control_points * np.nan))
    target = tmp_path / "out" / "bad.json"
    with pytest.raises(jc.InputError, match="NaN"):
        jc.write_trajectory(bad, target)
    assert not target.exists()
    assert not list(tmp_path.rglob("*.tmp"))


def _write(tmp_path, data, name="t.json"):
    path = tmp_path / name
    path.write_text(json.dumps(data) if not isinstance(data, str) else data, encoding="utf-8")
    return path


def _mutations(base):
    def setter(path, value):
        def apply(data):
            obj = data
            for key in path[:-1]:
                obj = obj[key]
            if value is KeyError:
                del obj[path[-1]]
            else:
                obj[path[-1]] = value
            return data

        return apply

    return [
        (setter(["format"], "other"), "format"),
        (setter(["version"], 2), "version"),
        (setter(["duration"], -1.0), "duration"),
        (setter(["duration"], "ten"), "duration"),
        (setter(["board_z"], KeyError), "board_z: missing"),
        (setter(["spline", "degree"], 2), "spline.degree"),
        (setter(["spline", "knots"], base["spline"]["knots"][:-1]), "knots"),
        (setter(["spline", "knots"], [0.0] * len(base["spline"]["knots"])), "spline.knots"),
        (setter(["spline", "control_points"], [[0, 0]] * len(base["spline"]["control_points"])), "control_points"),
        (setter(["spline", "control_points"], "x"), "spline.control_points"),
        (setter(["problem", "spans"], 3), "problem.spans"),
        (setter(["problem", "waypoints", "w"], [1.0]), "problem.waypoints.w"),
        (setter(["problem", "waypoints", "t"], list(reversed(base["problem"]["waypoints"]["t"]))), "problem.waypoints.t"),
        (setter(["problem", "waypoints", "pen_down"], [1] * 5), "pen_down"),
        (setter(["pen"], [[2.0, 1.0]]), "pen"),
        (setter(["strokes"], [[[0.0, "a"]]]), r"strokes\[0\]"),
    ]


def test_reading_validates_and_names_the_field(tmp_path, trajectory):
    base = trajectory_to_dict(trajectory)
    for i, (mutate, message) in enumerate(_mutations(base)):
        data = mutate(json.loads(json.dumps(base)))
        path = _write(tmp_path, data, f"m{i}.json")
        with pytest.raises(jc.TrajectoryFileError, match=message) as info:
            jc.read_trajectory(path)
        assert str(path) in str(info.value)


def test_reading_broken_files(tmp_path):
    with pytest.raises(jc.TrajectoryFileError, match="no such file"):
        jc.read_trajectory(tmp_path / "missing.json")
    with pytest.raises(jc.TrajectoryFileError, match="not valid JSON"):
        jc.read_trajectory(_write(tmp_path, '{"format": "jaxcalli.traj', "trunc.json"))
    with pytest.raises(jc.TrajectoryFileError, match="expected an object"):
        jc.read_trajectory(_write(tmp_path, [1, 2], "list.json"))
    nan_text = json.dumps(
        {
            "format": "jaxcalli.trajectory",
            "version": 1,
            "name": "x",
            "board_z": 0.0,
            "duration": 1.0,
            "spline": {"degree": 3, "knots": [0, 0, 0, 0, 1, 1, 1, 1], "control_points": [[0, 0, 0]] * 3 + [[float("nan")] * 3]},
            "pen": [],
        }
    )
    with pytest.raises(jc.TrajectoryFileError, match="NaN"):
        jc.read_trajectory(_write(tmp_path, nan_text, "nan.json"))
    (tmp_path / "bin.json").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(jc.TrajectoryFileError, match="UTF-8"):
        jc.read_trajectory(tmp_path / "bin.json")


def test_minimal_file_without_problem_is_read(tmp_path):
    data = {
        "format": "jaxcalli.trajectory",
        "version": 1,
        "name": "",
        "board_z": 0.0,
        "duration": 2.0,
        "spline": {
            "degree": 3,
            "knots": [0, 0, 0, 0, 2, 2, 2, 2],
            "control_points": [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]],
        },
        "problem": None,
        "pen": [],
        "stats": {},
    }
    traj = jc.read_trajectory(_write(tmp_path, data))
    np.testing.assert_allclose(
        traj.position([1.0]),
        BSpline(np.array(data["spline"]["knots"], float), np.array(data["spline"]["control_points"], float), 3)(1.0)[None],
    )


def test_a_scalar_time_gives_one_point_and_the_repr_is_short(trajectory):
    t = np.array([0.0, 1.0, trajectory.duration])
    assert trajectory.position(1.0).shape == (3,)
    np.testing.assert_array_equal(trajectory.velocity(1.0), trajectory.velocity(t)[1])
    text = repr(trajectory)
    assert len(text) < 200 and f"spans={trajectory.spans}" in text
