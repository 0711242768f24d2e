"""SVG read as drawn (painting, hidden content, <use>), and stroke widths from every source."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from jaxcalli import cli
from jaxcalli.errors import SourceError
from jaxcalli.layout import LayoutOptions, layout_character
from jaxcalli.sources import builtin_character, load, load_json, load_mmah, load_svg
from jaxcalli.sources.mmah import outline_widths

DATA = Path(__file__).parent / "data"
SVG = '<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink" viewBox="0 0 100 100">{}</svg>'

#: tests/data/painted.svg: the strokes SVG paints, (start, end, width) in user units. Everything
#: else in the file is a fill, hidden, or painted only by reference.
VISIBLE = [
    ((10, 20), (90, 20), 2.0),  # class="ink" (CSS), with a marker and a clip path
    ((20, 70), (40, 70), 3.0),  # <use> of a 10-unit tick in <defs>, inside scale(2): width 1.5 * 2
    ((60, 80), (65, 80), 3.0),  # <use x y> of a <symbol>
    ((10, 90), (30, 90), 4.0),  # vector-effect: non-scaling-stroke
]


def test_only_painted_strokes_are_read():
    ch = load(DATA / "painted.svg")[0]
    got = [(tuple(s.points[0]), tuple(s.points[-1]), float(s.width[0])) for s in ch.strokes]
    assert got == VISIBLE
    for s in ch.strokes:
        np.testing.assert_array_equal(s.width, np.full(len(s.points), s.width[0]))


def test_all_shapes_takes_every_displayed_outline():
    """Every shape outside <defs>, <clipPath>, <mask>, <marker>, <symbol> and the display:none
    layer, whatever its paint, plus the two <use> copies; only painted ones carry a width."""
    ch = load(DATA / "painted.svg", all_shapes=True)[0]
    starts = [tuple(s.points[0]) for s in ch.strokes]
    #       background, visible-1, fill-only, hidden, opacity 0, transparent, zero width, uses, visible-4
    assert starts == [(0, 0), (10, 20), (10, 30), (10, 50), (10, 55), (10, 60), (10, 65), (20, 70), (60, 80), (10, 90)]
    widths = [None if s.width is None else float(s.width[0]) for s in ch.strokes]
    assert widths == [None, 2.0, None, None, None, None, None, 3.0, 3.0, 4.0]
    assert ch.strokes[0].points.shape == (5, 2)  # the background rectangle's outline, closed


@pytest.mark.parametrize(
    "body, what",
    [
        ('<rect width="100" height="100" fill="#eee"/><path d="M 0,0 L 9,9" fill="#000"/>', "its 2 shapes are"),
        ('<path d="M 0,0 L 9,9" stroke="#000" style="visibility:hidden"/>', "its one shape is"),
    ],
)
def test_no_stroked_geometry_is_refused(tmp_path, body, what):
    with pytest.raises(SourceError, match=f"no stroked geometry: {what} filled or hidden.*--svg-all-shapes"):
        load_svg(SVG.format(body).encode(), label="fills.svg")
    assert len(load_svg(SVG.format(body).encode(), all_shapes=True).strokes) >= 1


def test_fills_only_file_exits_2_with_one_line(tmp_path, capsys):
    f = tmp_path / "fills.svg"
    f.write_text(SVG.format('<rect width="100" height="100" fill="#eee" stroke="none"/>'), encoding="utf-8")
    assert cli.main(["plan", str(f), "--out", str(tmp_path / "o"), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "fills.svg" in err and "no stroked geometry" in err


def test_stroke_width_follows_transforms_and_layout_scales_it():
    body = (
        '<g transform="scale(3, 1)"><path d="M 0,0 L 10,0" stroke="#000" stroke-width="2"/></g>'
        '<path d="M 0,50 L 100,50" stroke="#000"/>'
    )
    ch = load_svg(SVG.format(body).encode())
    assert ch.strokes[0].width[0] == pytest.approx(2 * np.sqrt(3.0))  # sqrt |det| of the transform
    assert ch.strokes[1].width[0] == 1.0  # the SVG default
    opts = LayoutOptions(box=0.5, margin=0.05, fit="strokes")
    board = layout_character(ch, opts)
    scale = (0.5 - 2 * 0.05) / 100.0  # the strokes span 100 units
    np.testing.assert_allclose(board.strokes[1].width, ch.strokes[1].width * scale, rtol=1e-12)
    np.testing.assert_allclose(np.ptp(board.strokes[1].points[:, 0]), 100 * scale, rtol=1e-12)


def test_kanjivg_strokes_carry_their_width():
    ch = builtin_character("光")
    assert {float(w) for s in ch.strokes for w in s.width} == {3.0}  # style="stroke-width:3" on the group


def test_jaxcalli_json_width_list():
    doc = {"strokes": [{"points": [[0, 0], [10, 0]], "width": [1.5, 2.5]}, {"points": [[5, 5]]}]}
    ch = load_json(json.dumps(doc).encode(), label="w.json")
    np.testing.assert_array_equal(ch.strokes[0].width, [1.5, 2.5])
    assert ch.strokes[1].width is None
    bad = {"strokes": [{"points": [[0, 0], [10, 0]], "width": [1.5, -1]}]}
    with pytest.raises(SourceError, match=r"w.json: stroke 0, point 1: width -1.0 is not a length"):
        load_json(json.dumps(bad).encode(), label="w.json")
    with pytest.raises(SourceError, match=r"stroke 0, point 0: width must be a number"):
        load_json(json.dumps({"strokes": [{"points": [[0, 0]], "width": ["x"]}]}).encode(), label="w.json")


def test_outline_width_of_a_rectangle_is_twice_the_distance_to_its_edges():
    # a 100 x 20 bar from (0, 0): the centre line's width is 20 away from the ends, less near them
    doc = {
        "character": "一",
        "strokes": ["M 0 0 L 100 0 L 100 20 L 0 20 Z"],
        "medians": [[[5, 10], [50, 10], [97, 10], [50, 4], [120, 10]]],
    }
    (ch,) = load_mmah(json.dumps(doc, ensure_ascii=False).encode(), label="bar.json")
    np.testing.assert_allclose(ch.strokes[0].width, [10, 20, 6, 8, 0], atol=1e-12)  # outside: 0


def test_outline_width_hole_by_even_odd():
    outer = np.array([[0, 0], [10, 0], [10, 10], [0, 10], [0, 0]], float)
    hole = np.array([[4, 4], [6, 4], [6, 6], [4, 6], [4, 4]], float)
    np.testing.assert_allclose(outline_widths(np.array([[5, 5], [2, 5]]), [outer, hole]), [0, 4])


def _mpl_outline(d: str):
    """An independent reading of a Make Me a Hanzi outline (absolute M, L, Q, Z) with matplotlib."""
    from matplotlib.path import Path as MplPath

    verts, codes = [], []
    for cmd, args in re.findall(r"([MLQZ])([^MLQZ]*)", d):
        v = [float(x) for x in args.split()]
        if cmd == "Z":
            verts.append(verts[-1])
            codes.append(MplPath.CLOSEPOLY)
            continue
        pts = list(zip(v[::2], v[1::2]))
        verts += pts
        codes += {"M": [MplPath.MOVETO], "L": [MplPath.LINETO], "Q": [MplPath.CURVE3] * 2}[cmd][: len(pts)]
    return MplPath(verts, codes)


def test_bundled_hanzi_widths_match_an_independent_reading():
    """马: widths against matplotlib's flattening and inside test and a dense k-d tree distance."""
    from scipy.spatial import cKDTree

    doc = json.loads((Path(__file__).parents[1] / "jaxcalli" / "data" / "hanzi" / "09a6c.json").read_text())
    ch = builtin_character("马")
    for stroke, d, median in zip(ch.strokes, doc["strokes"], doc["medians"]):
        path = _mpl_outline(d)
        poly = np.concatenate(path.to_polygons(closed_only=True))
        seg = np.linspace(0, 1, 200)[:, None, None]
        dense = (poly[:-1] + seg * (poly[1:] - poly[:-1])).reshape(-1, 2)
        dist, _ = cKDTree(dense).query(np.asarray(median, float))
        ref = np.where(path.contains_points(median), 2 * dist, 0.0)
        np.testing.assert_allclose(stroke.width, ref, atol=1.5)  # 0.5-unit sampling on either side
        assert stroke.width.max() > 20  # a real stroke, not a hairline


def test_hand_made_hanzi_without_outlines_or_with_a_wrong_count():
    line = {"character": "一", "strokes": [], "medians": [[[100, 400], [900, 420]]]}
    (ch,) = load_mmah(json.dumps(line, ensure_ascii=False).encode())
    assert ch.strokes[0].width is None
    line["strokes"] = ["M 0 0 L 1 0 L 1 1 Z", "M 0 0 L 1 1 Z"]
    with pytest.raises(SourceError, match="2 outlines for 1 medians"):
        load_mmah(json.dumps(line).encode(), label="x.json")
    line["strokes"] = ["M 0 0 L a b"]
    with pytest.raises(SourceError, match="x.json: stroke 0: outline is not readable SVG path data"):
        load_mmah(json.dumps(line).encode(), label="x.json")
