"""Exports (jaxcalli.export) on a small planned trajectory, each read back the way its consumer reads it.

The references are independent of the export code: scipy's BSpline of the trajectory (placed by
an affine map of its control points), a Crazyswarm2-style CSV reader (numpy.loadtxt, Horner's
rule, local time per piece), a firmware-style decoder of the compressed format, and zipfile +
json + de Casteljau for the Skybrush show.
"""

import io
import json
import math
import re
import struct
import zipfile

import numpy as np
import pytest
from scipy.interpolate import BSpline
from scipy.optimize import brentq

import jaxcalli as jc
from jaxcalli.errors import InputError
from jaxcalli.export import ExportOptions, ToleranceError, build_exports, encode_compressed, spline_pieces
from jaxcalli.export.placement import Pose, parse_origin, place_side_by_side
from jaxcalli.export.refit import refit

# two strokes: hover, down, along, up, across, down, along, up (board frame, m and s)
_POINTS = [
    (0.1, 0.1, 0.05),
    (0.1, 0.1, 0.05),
    (0.1, 0.1, -0.005),
    (0.3, 0.15, -0.005),
    (0.3, 0.15, 0.05),
    (0.3, 0.15, 0.05),
    (0.2, 0.4, 0.05),
    (0.2, 0.4, 0.05),
    (0.2, 0.4, -0.005),
    (0.4, 0.35, -0.005),
    (0.4, 0.35, 0.05),
    (0.4, 0.35, 0.05),
]
_TIMES = [0.0, 1.0, 2.0, 4.5, 5.5, 6.0, 8.0, 9.0, 10.0, 12.5, 13.5, 14.5]


def small_trajectory(name="two"):
    """A two-stroke plan of 14.5 s (planned in about a second)."""
    p = np.array(_POINTS)
    return jc.plan_waypoints(p, np.array(_TIMES), pen_down=p[:, 2] < 0, name=name, spans=60)


@pytest.fixture(scope="module")
def traj():
    t = small_trajectory()
    assert len(t.pen) == 2 and t.spans == 60
    return t


def world_spline(traj, origin=(0.0, 0.0, 0.0), yaw_deg=0.0):
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    rotation = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return BSpline(traj.knots, traj.control_points @ rotation.T + np.asarray(origin), 3)


# --------------------------------------------------------------------------- a Crazyswarm2-style reader


def read_like_crazyswarm2(text):
    """Rows as Crazyswarm2's Trajectory.loadcsv reads them."""
    return np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, usecols=range(33), ndmin=2)


def _horner(p, t):
    x = 0.0
    for i in range(len(p)):
        x = x * t + p[len(p) - 1 - i]
    return x


def _derivative(p):
    return [(i + 1) * p[i + 1] for i in range(len(p) - 1)]


def eval_like_crazyswarm2(data, t, order=0):
    """Crazyswarm2's Trajectory.eval: the first piece whose end is at or after t, local time, Horner."""
    current = 0.0
    for row in data:
        if t <= current + row[0]:
            out = []
            for axis in range(3):
                p = list(row[1 + 8 * axis : 9 + 8 * axis])
                for _ in range(order):
                    p = _derivative(p)
                out.append(_horner(p, t - current))
            return np.array(out)
        current += row[0]
    raise AssertionError(f"t = {t} is past the end {current}")


def csv_of(files, suffix=".crazyflie.csv"):
    (name,) = [n for n in files if n.endswith(suffix)]
    return files[name].decode("utf-8")


# --------------------------------------------------------------------------- Crazyflie, exact


def test_crazyflie_csv_read_as_crazyswarm2_matches_the_spline_to_1e9(traj):
    # limits that hold its 60 spans: the exact cubic pieces
    opts = ExportOptions(formats=("crazyflie",), origins=((1.0, -2.0, 0.5),), yaw_deg=30.0, memory_bytes=60 * 132)
    text = csv_of(build_exports([traj], ["two"], opts, log=lambda m: None))
    assert text.splitlines()[0] == ("duration," + ",".join(f"{a}^{k}" for a in ("x", "y", "z", "yaw") for k in range(8)))
    data = read_like_crazyswarm2(text)
    assert data.shape == (traj.spans, 33)  # the clamped end knots' zero-length spans are gone
    assert np.all(data[:, 0] > 0) and data[:, 0].sum() == pytest.approx(traj.duration, abs=1e-12)
    assert np.all(data[:, 25:33] == 0)  # yaw 0
    assert np.all(data[:, 5:9] == 0) and np.all(data[:, 13:17] == 0)  # cubic spans, padded with zeros
    reference = world_spline(traj, (1.0, -2.0, 0.5), 30.0)
    for t in np.linspace(0.0, traj.duration, 1000):
        for order in (0, 1, 2):
            np.testing.assert_allclose(eval_like_crazyswarm2(data, t, order), reference(t, order), rtol=0, atol=1e-9)


def test_compressed_format_decodes_like_the_firmware(traj):
    pieces = Pose((0.5, 0.25, 1.0), 0.3).pieces(spline_pieces(traj))
    data = encode_compressed(pieces)
    # firmware reader (pptraj_compressed.c): start point, then (header, uint16 ms, int16 mm points) until duration 0
    start = np.array(struct.unpack_from("<4h", data, 0), dtype=float)
    offset, t_ms, previous, decoded = 8, 0, start[:3] / 1000, []
    while True:
        header, duration = struct.unpack_from("<BH", data, offset)
        offset += 3
        if duration == 0:
            break
        controls = []
        for axis in range(3):
            count = {0: 0, 1: 1, 2: 3, 3: 7}[(header >> (2 * axis)) & 3]
            values = struct.unpack_from(f"<{count}h", data, offset)
            offset += 2 * count
            controls.append(np.concatenate([[previous[axis]], np.array(values) / 1000]))
        assert (header >> 6) & 3 == 0  # yaw constant
        t_ms += duration
        end = np.array([c[-1] for c in controls])
        decoded.append((t_ms / 1000, end))
        previous = end
    assert offset == len(data)  # the terminator is the last thing
    assert len(decoded) == pieces.count
    assert t_ms / 1000 == pytest.approx(traj.duration, abs=5e-4)
    tau = pieces.durations[:, None] ** np.arange(4)
    exact_ends = np.einsum("pak,pk->pa", pieces.coefficients, tau)
    np.testing.assert_allclose(np.array([e for _, e in decoded]), exact_ends, atol=0.5e-3 + 1e-12)
    np.testing.assert_allclose(start[:3] / 1000, pieces.coefficients[0, :, 0], atol=0.5e-3 + 1e-12)


# --------------------------------------------------------------------------- Crazyflie, --max-pieces


def _crossings(f, t0, t1, board_z=0.0, samples=20001):
    """Times in [t0, t1] where f(t)[2] crosses board_z, by dense sampling and brentq."""
    t = np.linspace(t0, t1, samples)
    z = np.array([f(x)[2] for x in t]) - board_z
    flips = np.nonzero(np.sign(z[:-1]) != np.sign(z[1:]))[0]
    return [brentq(lambda x: f(x)[2] - board_z, t[i], t[i + 1], xtol=1e-13) for i in flips]


def test_refit_is_c4_at_rest_keeps_contact_and_reports_its_deviation(traj):
    result = refit(spline_pieces(traj), traj.board_z, 12, 2e-3)
    assert not result.exact and result.pieces.count == 12 and result.pieces.degree == 7
    from jaxcalli.export import crazyflie_csv

    data = read_like_crazyswarm2(crazyflie_csv(result.pieces))
    assert data.shape[0] == 12
    ends = np.cumsum(data[:, 0])
    for i in range(11):  # joins: derivatives 0..4 equal from both sides
        left, right = data[i], data[i + 1]
        for order in range(5):
            for axis in range(3):
                p, q = list(left[1 + 8 * axis : 9 + 8 * axis]), list(right[1 + 8 * axis : 9 + 8 * axis])
                for _ in range(order):
                    p, q = _derivative(p), _derivative(q)
                a, b = _horner(p, left[0]), _horner(q, 0.0)
                assert a == pytest.approx(b, rel=1e-7, abs=1e-9), (i, order, axis)
    for t in (0.0, traj.duration):  # at rest at both ends
        for order in (1, 2):
            np.testing.assert_allclose(eval_like_crazyswarm2(data, t, order), 0.0, atol=1e-9)
    assert ends[-1] == pytest.approx(traj.duration, abs=1e-12)
    # contact: the same crossings of the board, to 1e-6 s
    spline = traj.to_scipy()
    before = _crossings(spline, 0.0, traj.duration)
    after = _crossings(lambda t: eval_like_crazyswarm2(data, t), 0.0, traj.duration)
    assert len(before) == len(after) == 4
    np.testing.assert_allclose(after, before, atol=1e-6)
    # the reported deviation is what a dense evaluation finds
    t = np.linspace(0.0, traj.duration, 30001)
    fitted = np.array([eval_like_crazyswarm2(data, x) for x in t])
    measured = np.max(np.linalg.norm(fitted - spline(t), axis=1))
    assert 0 < result.max_deviation < 2e-3
    assert measured <= result.max_deviation + 1e-9 and measured >= 0.97 * result.max_deviation


def test_refit_refuses_with_the_smallest_piece_count_that_meets_the_tolerance(traj):
    reference, tolerance = spline_pieces(traj), 1e-5
    with pytest.raises(ToleranceError) as info:
        refit(reference, traj.board_z, 5, tolerance, label="two")
    err = info.value
    assert isinstance(err, InputError) and "\n" not in str(err)
    assert str(err).startswith("two: --max-pieces 5 deviates up to ")
    smallest = err.smallest
    assert f"the smallest --max-pieces that meets it is {smallest}" in str(err)
    assert 12 < smallest < traj.spans  # from the greedy sequence, not the exact pieces
    assert refit(reference, traj.board_z, smallest, tolerance).max_deviation <= tolerance
    with pytest.raises(ToleranceError):
        refit(reference, traj.board_z, smallest - 1, tolerance)


def test_exact_pieces_when_they_fit_and_fewer_pieces_than_transitions_refused(traj):
    assert refit(spline_pieces(traj), traj.board_z, traj.spans, 1e-3).exact
    with pytest.raises(ToleranceError, match="fewer than its contact transitions need"):
        refit(spline_pieces(traj), traj.board_z, 2, 1e-3)


def test_split_strokes_one_file_a_stroke_at_rest_within_max_pieces(traj):
    opts = ExportOptions(formats=("crazyflie",), split_strokes=True, max_pieces=8)
    files = build_exports([traj], ["two"], opts, log=lambda m: None)
    assert sorted(files) == ["two.crazyflie.json", "two.crazyflie.part01.csv", "two.crazyflie.part02.csv"]
    spline, start = traj.to_scipy(), 0.0
    for name in sorted(files)[1:]:
        data = read_like_crazyswarm2(files[name].decode())
        assert data.shape[0] <= 8
        duration = data[:, 0].sum()
        for order in (1, 2):
            for t in (0.0, duration):
                np.testing.assert_allclose(eval_like_crazyswarm2(data, t, order), 0.0, atol=1e-9)
        crossings = _crossings(lambda t, data=data: eval_like_crazyswarm2(data, t), 0.0, duration, samples=4001)
        assert len(crossings) == 2  # one stroke: down, up
        t = np.linspace(0.0, duration, 2001)
        fitted = np.array([eval_like_crazyswarm2(data, x) for x in t])
        assert np.max(np.linalg.norm(fitted - spline(start + t), axis=1)) < 2e-3
        start += duration
    assert start == pytest.approx(traj.duration, abs=1e-9)


# --------------------------------------------------------------------------- what the firmware takes

PIECE_COUNT_MAX = 255  # the firmware's piece count is a uint8
TRAJECTORY_MEMORY = 4096  # bytes; a raw poly4d piece is 33 float32 = 132 bytes


def firmware_parts_read_back(files, name, memory=TRAJECTORY_MEMORY, max_pieces=PIECE_COUNT_MAX):
    """``[(start_s, rows)]`` of a Crazyflie export as a user flies it: the one CSV, or the manifest's parts in
    order; each CSV read as Crazyswarm2 reads it and checked against the firmware's limits."""
    if f"{name}.crazyflie.json" not in files:
        listed = [{"file": f"{name}.crazyflie.csv", "start_s": 0.0}]
    else:
        manifest = json.loads(files[f"{name}.crazyflie.json"])
        assert manifest["format"] == "jaxcalli.crazyflie-parts" and manifest["version"] == 1
        listed = manifest["parts"]
        assert [p["part"] for p in listed] == list(range(1, len(listed) + 1))
    parts, clock = [], 0.0
    for entry in listed:
        rows = read_like_crazyswarm2(files[entry["file"]].decode("utf-8"))
        assert rows.shape[1] == 33 and all(len(rows[0, 1 + 8 * a : 9 + 8 * a]) == 8 for a in range(4))  # 8 floats an axis
        assert 1 <= rows.shape[0] <= max_pieces and rows.shape[0] * 132 <= memory, (entry["file"], rows.shape[0])
        assert np.all(np.isfinite(rows)) and np.all(rows[:, 0] > 0)
        assert entry["start_s"] == pytest.approx(clock, abs=1e-9)  # the parts follow each other without a gap
        if "start_m" in entry:
            np.testing.assert_allclose(firmware_eval(rows, np.array([0.0]))[0], entry["start_m"], atol=1e-5)
        parts.append((clock, rows))
        clock += float(rows[:, 0].sum())
    return parts


def firmware_eval(rows, t):
    """Positions ``(K, 3)`` as pptraj.c's piecewise_eval computes them: float32 coefficients and time,
    the time reduced by each piece's duration in turn (the last piece holds past the end), Horner's rule."""
    rows32 = rows.astype(np.float32)
    out = np.zeros((len(t), 3))
    for k, tk in enumerate(np.asarray(t, dtype=np.float32)):
        i = 0
        while i < len(rows32) - 1 and tk > rows32[i, 0]:
            tk = np.float32(tk - rows32[i, 0])
            i += 1
        tk = min(tk, rows32[i, 0])
        for axis in range(3):
            x = np.float32(0.0)
            for c in rows32[i, 1 + 8 * axis : 9 + 8 * axis][::-1]:
                x = np.float32(x * tk + c)
            out[k, axis] = x
    return out


def firmware_deviation(parts, reference, samples=2000):
    """Largest distance (m) between the parts as flown and ``reference(t)`` (the whole trajectory's time)."""
    worst = 0.0
    for start, rows in parts:
        local = np.linspace(0.0, float(rows[:, 0].sum()), samples)
        worst = max(worst, float(np.max(np.linalg.norm(firmware_eval(rows, local) - reference(start + local), axis=1))))
    return worst


def test_default_export_fits_the_firmware_and_splits_at_a_hover_when_one_part_cannot_hold_it(traj):
    # whole, 5 pieces deviate 19 mm: two parts, one a stroke, each at rest at both ends
    files = build_exports([traj], ["two"], ExportOptions(max_pieces=5), log=lambda m: None)
    assert sorted(files) == ["two.crazyflie.json", "two.crazyflie.part01.csv", "two.crazyflie.part02.csv"]
    parts = firmware_parts_read_back(files, "two", max_pieces=5)
    assert len(parts) == 2
    spline = traj.to_scipy()
    assert firmware_deviation(parts, spline) <= 2e-3
    for _, rows in parts:
        end = float(rows[:, 0].sum())
        for order in (1, 2):
            for t in (0.0, end):
                np.testing.assert_allclose(eval_like_crazyswarm2(rows, t, order), 0.0, atol=1e-9)
    assert parts[-1][0] + parts[-1][1][:, 0].sum() == pytest.approx(traj.duration, abs=1e-9)
    manifest = json.loads(files["two.crazyflie.json"])
    np.testing.assert_allclose(manifest["parts"][0]["end_m"], manifest["parts"][1]["start_m"], atol=1e-12)
    # the firmware's defaults: one part of at most 31 pieces (4096 B) holds this small plan
    files = build_exports([traj], ["two"], ExportOptions(), log=lambda m: None)
    assert sorted(files) == ["two.crazyflie.csv"]
    parts = firmware_parts_read_back(files, "two")
    assert parts[0][1].shape[0] <= 31 and firmware_deviation(parts, spline) <= 2e-3


def test_an_export_that_cannot_meet_its_tolerance_says_what_would(traj):
    opts = ExportOptions(max_pieces=5, tolerance_mm=0.01)
    with pytest.raises(ToleranceError) as info:
        build_exports([traj], ["two"], opts, log=lambda m: None)
    message = str(info.value)
    assert "\n" not in message and message.startswith("two: crazyflie: strokes 1, 2 of 2: ")
    found = re.search(
        r"--tolerance-mm ([0-9.]+) or (\d+) pieces a part \(--memory-bytes (\d+) --max-pieces (\d+)\) would meet it", message
    )
    assert found, message
    tolerance, pieces = float(found.group(1)), int(found.group(2))
    assert tolerance > 0.01 and pieces > 5 and int(found.group(3)) == 132 * pieces
    # each advice meets it
    build_exports([traj], ["two"], ExportOptions(max_pieces=5, tolerance_mm=tolerance), log=lambda m: None)
    files = build_exports([traj], ["two"], ExportOptions(max_pieces=pieces, tolerance_mm=0.01), log=lambda m: None)
    assert firmware_deviation(firmware_parts_read_back(files, "two", max_pieces=pieces), traj.to_scipy()) <= 0.01e-3 + 1e-7


# --------------------------------------------------------------------------- setpoints


@pytest.mark.parametrize("frame", ["enu", "ned"])
def test_setpoints_are_the_spline_derivatives_in_enu_and_ned(traj, frame):
    opts = ExportOptions(formats=("setpoints",), origins=((2.0, 1.0, 1.5),), yaw_deg=-40.0, rate_hz=40.0, frame=frame)
    text = build_exports([traj], ["two"], opts, log=lambda m: None)["two.setpoints.csv"].decode()
    lines = text.splitlines()
    assert lines[0] == "t_s,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,ax_m_s2,ay_m_s2,az_m_s2,yaw_rad,pen_down"
    table = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1)
    t = table[:, 0]
    np.testing.assert_allclose(t[:-1], np.arange(t.shape[0] - 1) / 40.0, atol=1e-15)
    assert t[-1] == traj.duration
    reference = world_spline(traj, (2.0, 1.0, 1.5), -40.0)
    for order, cols in ((0, slice(1, 4)), (1, slice(4, 7)), (2, slice(7, 10))):
        enu = reference(t, order)
        expected = enu if frame == "enu" else np.stack([enu[:, 1], enu[:, 0], -enu[:, 2]], axis=1)  # north, east, down
        np.testing.assert_allclose(table[:, cols], expected, rtol=0, atol=1e-9)
    assert np.all(table[:, 10] == (0.0 if frame == "enu" else math.pi / 2))  # facing east in both
    np.testing.assert_array_equal(table[:, 11], (traj.to_scipy()(t)[:, 2] <= traj.board_z).astype(float))


# --------------------------------------------------------------------------- Skybrush


def _de_casteljau(points, s):
    points = [np.asarray(p, float) for p in points]
    while len(points) > 1:
        points = [(1 - s) * a + s * b for a, b in zip(points[:-1], points[1:])]
    return points[0]


def _skyc_position(points, t):
    for i in range(1, len(points)):
        if t <= points[i][0] or i == len(points) - 1:
            t0, t1 = points[i - 1][0], points[i][0]
            return _de_casteljau([points[i - 1][1], *points[i][2], points[i][1]], (t - t0) / (t1 - t0))
    raise AssertionError


def test_skyc_read_back_matches_to_1e6(traj):
    other = traj.replace(name="b")
    files = build_exports([traj, other], ["a", "b"], ExportOptions(formats=("skyc",)), log=lambda m: None)
    assert list(files) == ["show.skyc"]
    with zipfile.ZipFile(io.BytesIO(files["show.skyc"])) as z:
        assert z.namelist() == ["show.json"]
        show = json.loads(z.read("show.json"))
    assert show["version"] == 1 and show["environment"]["type"] == "indoor"
    drones = show["swarm"]["drones"]
    assert [d["type"] for d in drones] == ["generic", "generic"]
    poses = place_side_by_side([traj.control_points] * 2)  # as the export places them
    for drone, pose in zip(drones, poses):
        trajectory = drone["settings"]["trajectory"]
        points = trajectory["points"]
        assert trajectory["version"] == 1 and points[0][2] == [] and len(points) == traj.spans + 1
        assert all(len(p[2]) == 2 for p in points[1:]) and np.all(np.diff([p[0] for p in points]) > 0)
        reference = world_spline(traj, pose.origin)
        for t in np.linspace(0.0, traj.duration, 1000):
            np.testing.assert_allclose(_skyc_position(points, t), reference(t), rtol=0, atol=1e-6)
    single = build_exports([traj], ["a"], ExportOptions(formats=("skyc",)), log=lambda m: None)
    assert list(single) == ["a.skyc"]


# --------------------------------------------------------------------------- placement and options


def test_boards_side_by_side_and_overlap_refused(traj):
    path = traj.to_scipy()(np.linspace(0.0, traj.duration, 500))
    poses = place_side_by_side([path] * 3, box=1.0, yaw=math.radians(90))
    np.testing.assert_allclose([p.origin for p in poses], [[0, 0, 0], [0, 1.5, 0], [0, 3.0, 0]], atol=1e-12)
    np.testing.assert_allclose(poses[1].points([1.0, 0.0, 0.2]), [0.0, 2.5, 0.2], atol=1e-12)  # board x -> world y
    log = []
    files = build_exports([traj, traj], ["a", "b"], ExportOptions(formats=("setpoints",), origins=((5, 5, 0),)), log=log.append)
    a, b = (np.loadtxt(io.StringIO(files[f"{n}.setpoints.csv"].decode()), delimiter=",", skiprows=1) for n in "ab")
    assert b[:, 1].min() - a[:, 1].max() >= 0.5 and np.all(a[:, 2] >= 5)  # side by side from the origin
    assert "at least" in log[0]
    with pytest.raises(InputError, match="overlap"):
        build_exports(
            [traj, traj], ["a", "b"], ExportOptions(formats=("setpoints",), origins=((0, 0, 0), (0.1, 0, 0))), log=lambda m: None
        )


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"formats": ("gcode",)}, "unknown export format 'gcode'"),
        ({"formats": ()}, "unknown export format"),
        ({"max_pieces": 0}, "--max-pieces must be an integer from 1 to 255"),
        ({"max_pieces": 256}, "--max-pieces must be an integer from 1 to 255"),
        ({"memory_bytes": 131}, "--memory-bytes must be an integer >= 132"),
        ({"rate_hz": 0.0}, "--rate must be a positive"),
        ({"rate_hz": -5.0}, "--rate must be a positive"),
        ({"tolerance_mm": 0.0}, "--tolerance-mm"),
        ({"frame": "xyz"}, "--frame must be one of enu, ned"),
        ({"spacing": -1.0}, "--spacing"),
    ],
)
def test_bad_options_are_one_line_input_errors(kwargs, match):
    with pytest.raises(InputError, match=match) as info:
        ExportOptions(**kwargs)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("text", ["1,2", "1,2,3,4", "a,b,c", "1,nan,2", ""])
def test_malformed_origin(text):
    with pytest.raises(InputError, match="--origin"):
        parse_origin(text)
    assert parse_origin(" 1, -2.5 ,3") == (1.0, -2.5, 3.0)
