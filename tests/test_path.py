"""Pen-up path: waypoint structure, times, pressure, and the guarantee on planned trajectories."""

from pathlib import Path

import numpy as np
import pytest

from jaxcalli.errors import InputError
from jaxcalli.layout import layout_character
from jaxcalli.path import PathOptions, build_waypoints, check_plan
from jaxcalli.path.speed import profile_times as _profile_times
from jaxcalli.planner import plan_waypoints
from jaxcalli.sources import builtin_character, load
from jaxcalli.strokes import Character, Frame, Stroke

DATA = Path(__file__).parent / "data"
W_G = 1e-4  # the CLI's default for writing


def _board(points_list, **kw):
    ch = Character("t", tuple(Stroke(np.asarray(p, dtype=float), **kw) for p in points_list), Frame(1, 1, y_down=False))
    return layout_character(ch)


def _plan(board, wp):
    return plan_waypoints(wp.points, wp.times, wp.weights, wp.pen_down, w_g=W_G, strokes=[s.points for s in board.strokes])


def test_structure_heights_and_order():
    o = PathOptions()
    b = _board([[[0.1, 0.1], [0.9, 0.1]], [[0.5, 0.9], [0.5, 0.2]]])
    wp = build_waypoints(b, o)
    n = wp.points.shape[0]
    assert wp.times[0] == 0 and np.all(np.diff(wp.times) > 0)
    assert wp.weights.shape == wp.pen_down.shape == wp.stroke.shape == (n,)
    z = wp.points[:, 2]
    assert z[0] == z[-1] == pytest.approx(o.lift_height)  # starts and ends above the board
    np.testing.assert_allclose(wp.points[0, :2], b.strokes[0].points[0])
    np.testing.assert_allclose(wp.points[-1, :2], b.strokes[1].points[-1])
    assert np.all(z[wp.pen_down] <= o.board_z)
    assert np.all(z[~wp.pen_down] > o.board_z)
    assert np.all(z[wp.stroke == -1] == pytest.approx(o.lift_height))  # transit at lift height
    # one pen-down run per stroke, in order
    runs = np.flatnonzero(np.diff(wp.pen_down.astype(int)) == 1)
    assert len(runs) == 2 and wp.stroke[runs[0] + 1] == 0 and wp.stroke[runs[1] + 1] == 1
    # the writing itself (0.72 m + 0.63 m on a 0.9 m inner box, straight) starts and stops at
    # writing_accel: a trapezoid takes length / speed + speed / accel
    writing = sum(w[2] - w[1] - 2 * o.settle_time for w in wp.windows)
    assert writing == pytest.approx((0.72 + 0.63) / o.writing_speed + 2 * o.writing_speed / o.writing_accel)
    # the transit goes from rest to rest at transit_accel, then hovers approach_time above stroke 1
    assert wp.windows[1, 0] - o.approach_time - (wp.windows[0, 3] + o.settle_time) == pytest.approx(
        np.hypot(0.5 - 0.86, 0.86 - 0.14) / o.transit_speed + o.transit_speed / o.transit_accel
    )
    assert np.all(wp.points[wp.times > wp.windows[1, 0] - o.approach_time - 1e-9][:1, 2] == pytest.approx(o.lift_height))


def test_profile_times_trapezoid_triangle_and_caps():
    v, a = 0.1, 0.05
    s = np.linspace(0.0, 0.5, 11)  # long enough to cruise: length / speed + speed / accel
    assert _profile_times(s, np.full(11, v), v, a).sum() == pytest.approx(0.5 / v + v / a)
    s = np.linspace(0.0, 0.1, 6)  # too short to reach the speed: a triangle, 2 sqrt(L / a)
    assert _profile_times(s, np.full(6, v), v, a).sum() == pytest.approx(2 * np.sqrt(0.1 / a))
    # a cap in the middle of a long line: brake to it and speed up again
    s = np.array([0.0, 0.25, 0.5])
    t = _profile_times(s, np.array([v, 0.02, v]), v, a)
    ramp = (v - 0.02) / a
    one = ramp + (0.25 - (v * v - 0.02**2) / (2 * a) - v * v / (2 * a)) / v + v / a
    np.testing.assert_allclose(t, [one, one])


def test_speeds_and_accelerations_implied_by_the_waypoints():
    o = PathOptions()
    b = _board([[[0.1, 0.1], [0.9, 0.1]], [[0.5, 0.9], [0.5, 0.5], [0.2, 0.2]]])
    wp = build_waypoints(b, o)
    dt = np.diff(wp.times)
    step = np.linalg.norm(np.diff(wp.points, axis=0), axis=1)
    v = step / dt
    near = (wp.points[1:, 2] < o.board_z + o.lift_height - 1e-9) | (wp.points[:-1, 2] < o.board_z + o.lift_height - 1e-9)
    assert dt[near].max() <= o.waypoint_interval + 1e-9  # no long gaps near the board
    on = wp.pen_down[1:] & wp.pen_down[:-1] & np.isclose(wp.points[1:, 2], wp.points[:-1, 2], rtol=0, atol=1e-12)
    assert v[on].max() <= o.writing_speed + 1e-12
    # the mean speeds of consecutive segments differ by at most writing_accel times their mean time
    for k in range(2):
        idx = np.flatnonzero(on & (wp.stroke[1:] == k))
        vv, tt = v[idx], dt[idx]
        assert vv[0] < 0.3 * o.writing_speed and vv[-1] < 0.3 * o.writing_speed  # starts and stops at rest
        assert np.all(np.abs(np.diff(vv)) <= o.writing_accel * 0.5 * (tt[1:] + tt[:-1]) * (1 + 1e-6))
    # the 90 degree corner of stroke 1 is taken slowly
    corner = np.flatnonzero(np.all(np.isclose(wp.points[:, :2], b.strokes[1].points[1]), axis=1) & wp.pen_down)
    assert corner.size == 1 and max(v[corner[0] - 1], v[corner[0]]) < 0.5 * o.writing_speed
    # the descent goes through the last touchdown_height and the press at touchdown_speed
    vert = (
        np.all(np.diff(wp.points[:, :2], axis=0) == 0, axis=1)
        & (np.diff(wp.points[:, 2]) < 0)
        & (wp.points[1:, 2] < o.board_z + o.touchdown_height - 1e-9)
    )
    assert vert.any() and v[vert].max() <= o.touchdown_speed + 1e-12


def test_timestamps_rescaled_to_writing_speed_and_pressure_sets_depth():
    o = PathOptions()
    b = layout_character(load(DATA / "tablet.json")[0])
    wp = build_waypoints(b, o)
    along = [w[2] - w[1] - (2 * o.settle_time if len(b.strokes[k].points) > 1 else o.dot_time) for k, w in enumerate(wp.windows)]
    length = sum(np.hypot(*np.diff(s.points, axis=0).T).sum() for s in b.strokes)
    assert sum(along) == pytest.approx(length / o.writing_speed)
    # the writer's rhythm is kept: stroke 1 took 0.35 s for its length, stroke 0 took 0.2 s
    l0, l1 = (np.hypot(*np.diff(s.points, axis=0).T).sum() for s in b.strokes[:2])
    assert along[1] / along[0] == pytest.approx((0.35 / 0.2), rel=1e-9)
    assert (l1 / along[1]) / (l0 / along[0]) == pytest.approx((l1 / 0.35) / (l0 / 0.2))
    # pressure 1.0 (stroke 1, point 2) gives press_max, the dot's 0.7 its share
    z = wp.points[:, 2]
    assert z[wp.pen_down].min() == pytest.approx(o.board_z - o.press_max)
    dot = wp.pen_down & (wp.stroke == 2)
    pressed = o.board_z - (o.press_min + 0.7 * (o.press_max - o.press_min))
    assert z[dot].min() == pytest.approx(pressed)
    assert np.count_nonzero(np.isclose(z[dot], pressed)) == 2  # reached, then held for dot_time


def test_bad_options_are_named():
    b = _board([[[0, 0], [1, 1]]])
    with pytest.raises(InputError, match="writing_speed"):
        build_waypoints(b, PathOptions(writing_speed=0.0))
    with pytest.raises(InputError, match="clearance"):
        build_waypoints(b, PathOptions(clearance=0.2))
    with pytest.raises(InputError, match="writing_accel"):
        build_waypoints(b, PathOptions(writing_accel=-0.1))
    with pytest.raises(InputError, match="touchdown_speed"):
        build_waypoints(b, PathOptions(touchdown_speed=0.0))


def test_planned_guang_keeps_the_guarantee():
    o = PathOptions()
    b = layout_character(builtin_character("光"))
    wp = build_waypoints(b, o)
    traj = _plan(b, wp)
    chk = check_plan(traj, b, wp, o)
    assert chk.ok, chk.messages
    assert chk.contacts == 6 == len(traj.pen)
    assert chk.ink_error < o.ink_tolerance
    assert chk.min_transit_height > 0.05  # 8 cm lift, 2 cm required
    assert 20 < traj.duration < 90  # tens of seconds for a 1 m character
    # what the flight needs from the plan (docs/notes/path-flight.md): gentle pen-down
    # accelerations (a 0.3 m brush puts the tip L |a| / g off when the UAV tilts) and arrival at
    # rest above each stroke start before the descent
    t = np.linspace(0.0, traj.duration, int(traj.duration * 100) + 1)
    p, v, a = (np.asarray(f(t)) for f in (traj.position, traj.velocity, traj.acceleration))
    down = p[:, 2] <= o.board_z
    assert np.sqrt(np.mean(np.sum(a[down, :2] ** 2, axis=1))) < 0.06
    for k in range(1, 6):
        sel = (t >= wp.windows[k, 0] - 0.5 * o.approach_time) & (t <= wp.windows[k, 1])
        assert np.linalg.norm(v[sel, :2], axis=1).max() < 2e-3
        assert np.linalg.norm(p[sel, :2] - b.strokes[k].points[0], axis=1).max() < 2e-3


def test_planned_dot_and_close_strokes_tablet():
    o = PathOptions()
    b = layout_character(load(DATA / "tablet.json")[0])
    wp = build_waypoints(b, o)
    traj = _plan(b, wp)
    chk = check_plan(traj, b, wp, o)
    assert chk.ok, chk.messages
    assert chk.contacts == 3  # the dot touches once


def test_check_plan_catches_a_bad_plan():
    o = PathOptions()
    b = layout_character(load(DATA / "tablet.json")[0])
    wp = build_waypoints(b, o)
    # far too little time for the lifts: the smoothing spline cannot leave the board
    squeezed = wp._replace(times=wp.times * 0.05)
    traj = plan_waypoints(squeezed.points, squeezed.times, squeezed.weights, squeezed.pen_down, w_g=1e-3)
    chk = check_plan(traj, b, squeezed, o)
    assert not chk.ok and chk.messages


@pytest.mark.parametrize("accel", [0.0, None])
def test_a_stroke_starting_where_the_last_ended_keeps_times_increasing(accel):
    """The transit between them has length 0: it still takes min_move_time (it once took 0 s and
    repeated a waypoint time, failing 院 and 郡)."""
    o = PathOptions() if accel is None else PathOptions(transit_accel=accel)
    wp = build_waypoints(_board([[(0.1, 0.1), (0.5, 0.5)], [(0.5, 0.5), (0.9, 0.2)]]), o)
    dt = np.diff(wp.times)
    assert np.all(dt > 0), dt.min()


@pytest.mark.parametrize("char", ["院", "郡"])
def test_kanji_with_coincident_stroke_ends_have_increasing_times(char):
    wp = build_waypoints(layout_character(builtin_character(char)), PathOptions())
    assert np.all(np.diff(wp.times) > 0), np.diff(wp.times).min()


def test_waypoints_between_turning_points_lie_on_the_stroke_not_on_the_chord():
    """A gently curved stroke (a circular arc whose sag stays under the split-and-merge threshold
    per chord): with ``follow_stroke`` every pen-down waypoint lies on the input stroke; on the
    chords (``follow_stroke=False``, as before) they sit up to the threshold off it. The turning
    points, the times' structure and the press are the same."""
    from jaxcalli.turning import polyline_distance

    a = np.linspace(np.pi * 0.6, np.pi * 0.4, 200)
    board = _board([np.stack([0.5 + 0.6 * np.cos(a), -0.1 + 0.6 * np.sin(a)], axis=1)])
    pts = board.strokes[0].points
    on = build_waypoints(board, PathOptions())
    chord = build_waypoints(board, PathOptions(follow_stroke=False))
    d_on = polyline_distance(on.points[on.pen_down, :2], pts)
    d_chord = polyline_distance(chord.points[chord.pen_down, :2], pts)
    assert d_on.max() < 1e-9
    assert 0.3 * PathOptions().threshold < d_chord.max() <= PathOptions().threshold + 1e-9
    assert on.points.shape == chord.points.shape and np.array_equal(on.pen_down, chord.pen_down)
    for t_on, t_chord in zip(on.turning, chord.turning):
        np.testing.assert_array_equal(t_on, t_chord)
    # the press follows the same profile (the arc position of each waypoint): depths agree closely
    np.testing.assert_allclose(on.points[:, 2], chord.points[:, 2], atol=2e-4)
    # the stroke is a little longer along the curve than along its chords: it takes a little longer
    assert chord.times[-1] <= on.times[-1] < chord.times[-1] + 0.05
    with pytest.raises(InputError, match="follow_stroke"):
        PathOptions(follow_stroke=1)
