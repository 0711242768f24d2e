"""The limits of jaxcalli.limits: documented with the same values, re-exported where they were,
and each enforced before the work it guards (checked against independent references)."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxcalli.limits as limits
from jaxcalli.errors import InputError, SourceError
from jaxcalli.sources import load_svg
from jaxcalli.sources.reader import json_depth, parse_xml
from jaxcalli.sources.svg_tree import check_references

DOCS = Path(__file__).parents[1] / "docs" / "limits.md"


def _documented_value(name: str) -> str:
    row = re.search(rf"^\| `{name}`[^|]*\| ([^|]+) \|", DOCS.read_text(encoding="utf-8"), re.M)
    assert row, f"{name} is not in docs/limits.md"
    return row.group(1).strip()


@pytest.mark.parametrize("name", limits.__all__)
def test_every_limit_is_documented_with_its_value(name):
    value = getattr(limits, name)
    text = _documented_value(name).split()[0].replace(",", "")
    mib = 2**20 if text.endswith("MiB") or _documented_value(name).endswith("MiB") else 1
    assert float(text.removesuffix("MiB")) * mib == pytest.approx(float(value)), (name, text, value)


def test_old_names_still_import():
    from jaxcalli import sources, strokes

    assert strokes.MAX_POINTS is limits.MAX_POINTS and strokes.MAX_STROKES is limits.MAX_STROKES
    assert strokes.MAX_COORDINATE is limits.MAX_COORDINATE
    assert sources.MAX_FILE_BYTES is limits.MAX_FILE_BYTES and sources.MAX_SVG_BYTES is limits.MAX_SVG_BYTES


def _depth(value) -> int:
    """Nesting depth of a parsed JSON value, by recursion (the independent reference)."""
    if isinstance(value, dict):
        return 1 + max(map(_depth, value.values()), default=0)
    if isinstance(value, list):
        return 1 + max(map(_depth, value), default=0)
    return 0


_json = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(alphabet='[]{}"\\ab,:\n', max_size=6),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(alphabet='[]{}"\\x', max_size=4), inner, max_size=3),
    max_leaves=30,
)


@settings(max_examples=200, derandomize=True, deadline=None)
@given(_json)
def test_json_depth_matches_the_parsed_nesting(value):
    text = json.dumps(value).encode()
    assert json_depth(text) == _depth(value)
    assert json_depth(b" \n" + json.dumps(value, indent=2).encode()) == _depth(value)


def test_json_depth_stops_where_a_parser_would():
    assert json_depth(b"[1]]" + b"[" * 1000) == 1  # the stray "]" is a syntax error before the deep part
    assert json_depth(b'"[[[[" [[') == 2
    assert json_depth(b"[" * 100_000) == 100_000


def test_nesting_is_refused_before_the_parser_runs(monkeypatch, tmp_path):
    from jaxcalli.sources import load

    monkeypatch.setattr(json, "loads", lambda *a, **k: pytest.fail("parsed"))
    deep = tmp_path / "deep.json"
    deep.write_text("[" * (limits.MAX_JSON_DEPTH + 1) + "]" * (limits.MAX_JSON_DEPTH + 1))
    with pytest.raises(SourceError, match=r"deep.json: JSON nested deeper than 64 levels \(found 65\)"):
        load(deep)


def test_nesting_at_the_limit_is_read(tmp_path):
    from jaxcalli.sources import load

    ok = tmp_path / "ok.json"  # 64 levels: {"strokes": [{"points": [[0, 0]]}], "x": [[...]]}
    ok.write_text(json.dumps({"strokes": [{"points": [[0, 0]]}], "x": json.loads("[" * 63 + "]" * 63)}))
    assert len(load(ok)[0].strokes) == 1


def _svg(body: str) -> bytes:
    return f'<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink">{body}</svg>'.encode()


def test_xml_nesting_limit_counts_levels_exactly():
    n = limits.MAX_XML_DEPTH - 2  # <svg>, n groups, <path>: exactly the limit
    body = "<g>" * n + '<path d="M0 0 L1 1" stroke="#000"/>' + "</g>" * n
    assert len(load_svg(_svg(body)).strokes) == 1
    with pytest.raises(SourceError, match="nested deeper than 128 levels"):
        parse_xml(_svg("<g>" + body + "</g>"), "x.svg")


def test_xml_nesting_stops_reading_early(monkeypatch):
    """The deep document is refused after the first chunk that goes too deep, not after all of it."""
    import xml.etree.ElementTree as ET

    fed = []
    original = ET.XMLPullParser.feed
    monkeypatch.setattr(ET.XMLPullParser, "feed", lambda self, data: (fed.append(len(data)), original(self, data))[1])
    with pytest.raises(SourceError, match="nested deeper"):
        parse_xml(b"<svg>" + b"<g>" * 1_000_000 + b"</g>" * 1_000_000 + b"</svg>", "x.svg")
    assert len(fed) == 1  # 64 KiB of the 7 MB


@pytest.mark.parametrize(
    "body, message",
    [
        ('<g id="a"><use id="u" href="#a"/></g>', '<use id="u"> refers to #a, which contains it'),
        ('<g id="a"><g><use xlink:href="#b"/></g></g><g id="b"><use id="back" href="#a"/></g>', '<use id="back"> refers to #a'),
        ('<use href="#me" id="me"/>', '<use id="me"> refers to #me'),
        ('<symbol id="s"><use href="#s"/></symbol><use href="#s"/>', '<use href="#s"> refers to #s'),
    ],
)
def test_use_cycles_name_the_use(body, message):
    import xml.etree.ElementTree as ET

    with pytest.raises(SourceError, match=re.escape(message)):
        check_references(ET.fromstring(_svg(body)), "x.svg")


def test_use_expansion_is_counted_like_svgelements_expands_it():
    import io
    import xml.etree.ElementTree as ET

    import svgelements as se

    body = (
        '<defs><path id="p" d="M0 0 L1 1" stroke="#000"/><g id="two"><use href="#p"/><use href="#p"/></g></defs>'
        '<use href="#two"/><use xlink:href="#two" transform="translate(5)"/><use href="#missing"/>'
    )
    root = ET.fromstring(_svg(body))
    size = check_references(root, "x.svg")
    svg = se.SVG.parse(io.BytesIO(_svg(body)), reify=True)
    assert sum(isinstance(e, se.Shape) for e in svg.elements()) == 4  # what svgelements draws
    # svg, defs (p, two, 2 uses + 2 p), 3 uses (two -> 2 uses -> 2 p, twice; missing)
    assert size.elements == 1 + (1 + 1 + 1 + 2 * 2) + 2 * (1 + 1 + 2 * 2) + 1
    assert size.uses == 2 and size.depth == 5


def test_flight_envelope_of_a_known_reference():
    from jaxcalli.sim.checks import flight_envelope
    from jaxcalli.sim.params import GRAVITY, VehicleParams

    t = np.linspace(0, 1, 101)[:, None]
    a = np.tile([3.0, 0.0, -2.0], (101, 1))
    v, p = a * t, 0.5 * a * t**2
    env = flight_envelope(p, v, a, VehicleParams(mass=2.0))
    assert env.peak_tilt_rad == pytest.approx(np.arctan2(3.0, GRAVITY - 2.0))
    assert env.peak_thrust_n == pytest.approx(2.0 * np.hypot(3.0, GRAVITY - 2.0))
    assert env.min_lift_n == pytest.approx(2.0 * (GRAVITY - 2.0))
    assert env.peak_speed_m_s == pytest.approx(np.sqrt(13.0))
    assert env.extent_m == pytest.approx(1.5)


def test_envelope_refusals_and_warnings():
    from jaxcalli.sim.checks import FlightEnvelope, check_envelope
    from jaxcalli.sim.params import VehicleParams

    ok = FlightEnvelope(1.0, 0.3, 0.5, 0.05, 10.0, 9.0)
    assert check_envelope(ok, VehicleParams(), "f") == []
    for field, value, message in [
        ("extent_m", 51.0, "spans 51 m, more than the limit of 50 m"),
        ("peak_speed_m_s", 25.0, "flies at up to 25 m/s, more than the 20 m/s"),
        ("peak_accel_m_s2", np.nan, "accelerates at up to nan"),
    ]:
        with pytest.raises(InputError, match=f"f: the trajectory {message}"):
            check_envelope(ok._replace(**{field: value}), VehicleParams(), "f")
    warns = check_envelope(ok._replace(peak_tilt_rad=0.5, peak_thrust_n=40.0, min_lift_n=-1.0), VehicleParams(), "f")
    assert [w.split(":")[1].split(",")[0] for w in warns] == [
        " the plan needs 28.6° of tilt",
        " the plan needs 40.0 N of thrust",
        " the plan falls faster than free fall (10.8 m/s² downwards); the flight will lag the plan",
    ]


def test_ink_grid_crops_far_contact_and_counts_it():
    from jaxcalli.sim.checks import ink_grid
    from jaxcalli.sim.ink import board_grid

    strokes = [np.array([[0.0, 0.0], [0.5, 0.2]])]
    near = np.array([[0.55, 0.25], [-0.02, 0.0]])
    grid, off = ink_grid(strokes, near, 1.0, "f", np.zeros(2))
    assert grid == board_grid(strokes + [near]) and off == 0  # nothing cropped: the grid of before
    grid, off = ink_grid(strokes, np.vstack([near, [[900.0, 3.0]]]), 1.0, "f", np.zeros(2))
    assert grid == board_grid(strokes + [near]) and off == 1
    with pytest.raises(InputError, match=r"f: the ink raster would be 3300 x 3300 pixels .* more than the limit of 10000000"):
        ink_grid([np.array([[0.0, 0.0], [3.0, 3.0]])], near, 1.0, "f", np.zeros(2))


def test_ink_is_rendered_in_the_window_the_brush_can_reach(monkeypatch):
    """A short stroke on a large board: the distance transform runs on a window around it, and
    the ink equals the exact union of discs (a k-d tree against every densified centre)."""
    from scipy import ndimage
    from scipy.spatial import cKDTree

    from jaxcalli.sim.ink import BoardGrid, render_polylines

    shapes = []
    original = ndimage.distance_transform_edt
    monkeypatch.setattr(ndimage, "distance_transform_edt", lambda a, **k: (shapes.append(a.shape), original(a, **k))[1])
    grid = BoardGrid(0.0, 0.0, 1e-3, 2000, 3000)
    line = np.array([[1.0, 1.0], [1.03, 1.01], [1.05, 1.0]])
    ink = render_polylines([line], 0.004, grid)
    assert shapes and max(r * c for r, c in shapes) < 100 * 30  # not 2000 x 3000
    seg = np.linspace(0, 1, 400)[:, None]
    dense = np.concatenate([a + seg * (b - a) for a, b in zip(line[:-1], line[1:])])
    rows, cols = np.nonzero(np.ones((120, 120), bool))
    x = 0.98 + (cols + 0.5) * 1e-3
    y = 0.95 + (rows + 0.5) * 1e-3
    d, _ = cKDTree(dense).query(np.stack([x, y], 1))
    r0, c0 = grid.rows - 1 - (950 + rows), 980 + cols
    inked = ink[r0, c0]
    # the nearest centre pixel stands in for the nearest centre: exact to within a pixel
    assert np.all(inked[d < 0.002 - 1e-3]) and not np.any(inked[d > 0.002 + 1e-3])
    assert 0.9 < inked.sum() / np.count_nonzero(d <= 0.002) < 1.1
    assert ink.sum() == inked.sum()  # nothing outside the window either


def test_long_polylines_are_measured_exactly_and_only_near_the_points():
    from jaxcalli.turning import polyline_distance, segment_distance

    rng = np.random.default_rng(3)
    poly = np.cumsum(rng.normal(size=(5000, 2)) * 0.01, axis=0)
    poly[2500] += 3.0  # one long spike
    p = rng.uniform(poly.min(0) - 0.5, poly.max(0) + 0.5, (300, 2))
    brute = np.min([segment_distance(p, a, b) for a, b in zip(poly[:-1], poly[1:])], axis=0)
    np.testing.assert_allclose(polyline_distance(p, poly), brute, rtol=1e-12, atol=1e-15)
