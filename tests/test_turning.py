"""Split-and-merge: endpoints, order, the threshold guarantee, the merge step, degenerate strokes."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxcalli import turning
from jaxcalli.errors import InputError
from jaxcalli.turning import polyline_distance, segment_distance, split_and_merge

coords = st.floats(-0.5, 0.5, allow_nan=False, allow_infinity=False)
point = st.tuples(coords, coords)


@st.composite
def strokes(draw):
    pts = draw(st.lists(point, min_size=1, max_size=40))
    # repeat some points to exercise the duplicate handling
    reps = draw(st.lists(st.integers(1, 3), min_size=len(pts), max_size=len(pts)))
    out = [p for p, r in zip(pts, reps) for _ in range(r)]
    if draw(st.booleans()):
        out.append(out[0])  # closed loop
    return np.array(out, dtype=np.float64)


@settings(max_examples=150, deadline=None)
@given(strokes(), st.floats(1e-4, 0.05))
def test_every_point_within_threshold_endpoints_and_order_kept(pts, threshold):
    idx = split_and_merge(pts, threshold)
    k = pts.shape[0]
    assert idx[0] == 0
    assert np.all(np.diff(idx) > 0)
    if np.all(pts == pts[0]):
        assert idx.tolist() == [0]
    else:
        assert idx[-1] == k - 1
    d = polyline_distance(pts, pts[idx])
    assert d.max() <= threshold * (1 + 1e-12) + 1e-15
    # merge is complete: no interior turning point can be dropped
    for r in range(1, len(idx) - 1):
        seg = pts[idx[r - 1] : idx[r + 1] + 1]
        assert segment_distance(seg, pts[idx[r - 1]], pts[idx[r + 1]]).max() > threshold


def test_straight_line_gives_its_endpoints():
    x = np.linspace(0, 1, 50)
    pts = np.stack([x, 0.001 * np.sin(20 * x)], axis=1)
    assert split_and_merge(pts, 2e-3).tolist() == [0, 49]


def test_corner_is_found():
    pts = np.array([[0, 0], [0.25, 0], [0.5, 0], [0.5, 0.25], [0.5, 0.5]])
    assert split_and_merge(pts, 1e-3).tolist() == [0, 2, 4]


def test_closed_loop_is_split():
    a = np.linspace(0, 2 * np.pi, 65)
    pts = 0.1 * np.stack([np.cos(a), np.sin(a)], axis=1)
    idx = split_and_merge(pts, 2e-3)
    assert idx[0] == 0 and idx[-1] == 64 and len(idx) >= 8
    assert polyline_distance(pts, pts[idx]).max() <= 2e-3


def test_dot_and_repeated_points():
    assert split_and_merge(np.array([[0.3, 0.4]])).tolist() == [0]
    assert split_and_merge(np.array([[0.3, 0.4]] * 5)).tolist() == [0]
    pts = np.array([[0, 0], [0, 0], [0.5, 0.5], [0.5, 0.5], [1, 0], [1, 0]])
    idx = split_and_merge(pts, 1e-3)
    assert idx.tolist() == [0, 2, 5]  # first of each run, the last index as endpoint


def test_merge_step_joins_segments_that_fit():
    # Split takes C (farthest from A-B), then D and E; the merge then drops C, because the
    # segment D-E holds it within the threshold.
    pts = np.array([[0, 0], [0.2, 0.0195], [0.5, 0.02], [0.8, 0.0195], [1, 0]])
    idx = split_and_merge(pts, 5e-3)
    assert idx.tolist() == [0, 1, 3, 4]
    assert polyline_distance(pts, pts[idx]).max() <= 5e-3


def test_bad_arguments():
    with pytest.raises(InputError, match="threshold"):
        split_and_merge(np.zeros((3, 2)), 0.0)
    with pytest.raises(InputError, match="shape"):
        split_and_merge(np.zeros((0, 2)))
    with pytest.raises(InputError, match="finite"):
        split_and_merge(np.array([[0, np.nan]]))


@pytest.mark.parametrize("vertices", [2, 7, 600])  # 600: past the k-d tree threshold
def test_polyline_distance_is_the_nearest_segment(vertices, monkeypatch):
    """Every point's distance is the least over the segments, each by :func:`segment_distance`,
    with zero-length segments (repeated vertices) among them, across more than one block."""
    monkeypatch.setattr(turning, "_PAIRS", 2 * 32 * (vertices - 1))  # two groups of points at a time
    rng = np.random.default_rng(vertices)
    poly = np.cumsum(rng.normal(scale=0.01, size=(vertices, 2)), axis=0)
    poly[1:vertices:3] = poly[0 : vertices - 1 : 3]  # repeats
    p = poly[rng.integers(0, vertices, 300)] + rng.normal(scale=0.02, size=(300, 2))
    p = np.concatenate([p, poly[:2]])  # on the polyline: distance 0
    expected = np.min([segment_distance(p, poly[i], poly[i + 1]) for i in range(vertices - 1)], axis=0)
    np.testing.assert_allclose(polyline_distance(p, poly), expected, rtol=1e-12, atol=1e-15)
