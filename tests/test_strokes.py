"""Stroke / Character validation: every rejection names the stroke and the point."""

import numpy as np
import pytest

from jaxcalli.errors import InputError
from jaxcalli.strokes import MAX_POINTS, Frame, Stroke, make_character, make_stroke


def test_valid_stroke_keeps_values_as_float64():
    s = make_stroke([[0, 1], [2, 3]], t=[0, 0.5], pressure=[0.0, 1.0], width=[0, 2])
    assert s.points.dtype == np.float64 and s.points.shape == (2, 2)
    np.testing.assert_array_equal(s.t, [0.0, 0.5])
    np.testing.assert_array_equal(s.pressure, [0.0, 1.0])
    assert s.width.dtype == np.float64
    np.testing.assert_array_equal(s.width, [0.0, 2.0])
    assert make_stroke([[0, 1]]).width is None


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(points=[]), "stroke 3: the stroke is empty"),
        (dict(points=[[0, 0], [1, np.nan]]), "stroke 3, point 1: coordinates"),
        (dict(points=[[0, 0], [np.inf, 1]]), "stroke 3, point 1"),
        (dict(points=[[0, 0, 0]]), "pairs"),
        (dict(points=[[0, 0], [1e12, 0]]), "point 1: coordinates"),
        (dict(points=[[0, 0], [1, 1], [2, 2]], t=[0, 1, 1]), "stroke 3, point 2: timestamps must increase"),
        (dict(points=[[0, 0], [1, 1]], t=[0]), "t has shape"),
        (dict(points=[[0, 0], [1, 1]], t=[0, np.nan]), "point 1: timestamp"),
        (dict(points=[[0, 0], [1, 1]], pressure=[0.5, 1.5]), "stroke 3, point 1: pressure 1.5"),
        (dict(points=[["a", 0]]), "must be numbers"),
        (dict(points=[[0, 0], [1, 1]], width=[1.0]), "width has shape"),
        (dict(points=[[0, 0], [1, 1]], width=[1.0, np.nan]), "stroke 3, point 1: width nan"),
        (dict(points=[[0, 0], [1, 1]], width=[-0.5, 1.0]), "stroke 3, point 0: width -0.5"),
        (dict(points=[[0, 0], [1, 1]], width=[0.0, 1e12]), "stroke 3, point 1: width"),
    ],
)
def test_bad_strokes_are_named(kwargs, message):
    with pytest.raises(InputError, match=message.replace("[", r"\[").replace("(", r"\(")):
        make_stroke(index=3, source="f.json", **kwargs)


def test_character_limits_and_order():
    strokes = [Stroke(np.array([[i, 0.0], [i, 1.0]])) for i in range(5)]
    ch = make_character("x", strokes, Frame(10, 10))
    assert [float(s.points[0, 0]) for s in ch.strokes] == [0, 1, 2, 3, 4]  # order kept
    assert ch.n_points == 10
    with pytest.raises(InputError, match="no strokes"):
        make_character("x", [])
    with pytest.raises(InputError, match="frame"):
        make_character("x", strokes, Frame(0, 10))
    big = Stroke(np.zeros((MAX_POINTS // 2 + 1, 2)))
    with pytest.raises(InputError, match="points in all"):
        make_character("x", [big, big])
