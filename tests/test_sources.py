"""Loaders on real files: KanjiVG from the package, and the small SVG, JSON, InkML and Make Me a
Hanzi files in tests/data; malformed files of every format fail fast with a SourceError."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
import svgelements as se

from jaxcalli.errors import SourceError
from jaxcalli.layout import LayoutOptions, layout_character
from jaxcalli.sources import builtin_character, detect_format, has_builtin, load
from jaxcalli.turning import polyline_distance

DATA = Path(__file__).parent / "data"


def _kanjivg_path_starts(char):
    from jaxcalli.sources import _kanjivg_files

    text = _kanjivg_files()[f"{ord(char):05x}"].read_text(encoding="utf-8")
    return [(float(a), float(b)) for a, b in re.findall(r'<path[^>]* d="M\s*([-\d.]+)[ ,]([-\d.]+)', text)]


def test_kanjivg_guang_strokes_in_file_order():
    ch = builtin_character("光")
    assert ch.name == "光" and len(ch.strokes) == 6
    assert ch.frame is not None and (ch.frame.width, ch.frame.height, ch.frame.y_down) == (109, 109, True)
    starts = [tuple(s.points[0]) for s in ch.strokes]
    np.testing.assert_allclose(starts, _kanjivg_path_starts("光"), atol=1e-9)
    # first stroke in 05149.svg: M51.72,15.37 c...,1.93,5.27 c...,-0.03,26.62 (relative cubics)
    np.testing.assert_allclose(ch.strokes[0].points[-1], [51.72 + 1.93 - 0.03, 15.37 + 5.27 + 26.62], atol=1e-9)


@pytest.mark.parametrize(
    "char, n", [("成", 6), ("永", 5), ("一", 1), ("当", 6), ("先", 6), ("馬", 10), ("i", 2), ("S", 1), ("G", 2)]
)
def test_kanjivg_has_the_papers_characters(char, n):
    assert has_builtin(char)
    assert len(builtin_character(char).strokes) == n


def test_unknown_builtin_says_how_to_supply_a_file():
    assert not has_builtin("们")  # simplified: neither in KanjiVG nor bundled
    with pytest.raises(SourceError, match=r"'们' \(U\+4EEC\) is not among .*jaxcalli plan FILE"):
        builtin_character("们")


def test_simplified_ma_is_bundled_from_make_me_a_hanzi():
    """马 is not in KanjiVG; the bundled hanzi-writer file gives its three medians, y up."""
    assert has_builtin("马")
    ch = builtin_character("马")
    assert ch.name == "马" and len(ch.strokes) == 3
    assert ch.frame.width == 1024 and not ch.frame.y_down
    first = ch.strokes[0].points
    assert first.shape[1] == 2 and len(first) >= 2 and np.all(np.abs(first) < 1100)


def _dense_reference(path):
    """The SVG's shapes sampled 4000 times per segment, after transforms."""
    svg = se.SVG.parse(str(path), reify=True)
    out = []
    for e in svg.elements():
        if isinstance(e, se.Shape):
            for seg in se.Path(e) if not isinstance(e, se.Path) else e:
                if not isinstance(seg, se.Move) and seg.start is not None:
                    out.append(np.asarray(seg.npoint(np.linspace(0, 1, 4000)), dtype=float))
    return out


@pytest.mark.parametrize("fit", ["frame", "strokes"])
def test_svg_groups_transforms_and_chord_error_on_the_board(fit):
    ch = load(DATA / "drawing.svg")[0]
    # five strokes: cubic, rotated arc, polyline, and a path with two sub-paths; <text> ignored
    assert len(ch.strokes) == 5
    mm = ch.frame.width / 100  # svgelements works in px (100 mm wide document)
    np.testing.assert_allclose(ch.strokes[1].points[[0, -1]], [[50 * mm, 30 * mm], [50 * mm, 70 * mm]], atol=1e-6)
    np.testing.assert_allclose(ch.strokes[2].points, np.array([[20, 80], [50, 70], [80, 80]]) * mm, atol=1e-6)
    assert ch.strokes[3].points.shape == (2, 2)  # a straight line needs no samples
    opts = LayoutOptions(fit=fit)
    board = layout_character(ch, opts)
    ref = layout_character(
        ch._replace(
            strokes=tuple(ch.strokes[i]._replace(points=p) for i, p in enumerate(_group(_dense_reference(DATA / "drawing.svg"))))
        ),
        opts,
    )
    worst = max(polyline_distance(r.points, b.points).max() for r, b in zip(ref.strokes, board.strokes))
    assert worst < 0.5e-3
    assert worst > 0.05e-3  # sampled near the tolerance, not absurdly dense


def _group(segments):
    # drawing.svg segments per stroke: cubic | arc | 2 lines | line | quad
    sizes = [1, 1, 2, 1, 1]
    out, k = [], 0
    for n in sizes:
        out.append(np.concatenate(segments[k : k + n]))
        k += n
    return out


def test_svg_tolerance_follows_the_box():
    small = load(DATA / "drawing.svg", box=0.2)[0]
    large = load(DATA / "drawing.svg", box=2.0)[0]
    assert large.n_points > small.n_points


def test_jaxcalli_json_with_times_pressure_and_frame():
    ch = load(DATA / "tablet.json")[0]
    assert ch.name == "tablet" and len(ch.strokes) == 3
    assert ch.frame.width == 800 and ch.frame.y_down
    np.testing.assert_array_equal(ch.strokes[1].t, [0.6, 0.7, 0.8, 0.95])
    np.testing.assert_array_equal(ch.strokes[0].pressure, [0.2, 0.5, 0.8, 0.6, 0.3])
    assert ch.strokes[2].points.shape == (1, 2)


def test_inkml_channels_units_pressure_and_difference_coding():
    ch = load(DATA / "pen.inkml")[0]
    assert len(ch.strokes) == 2
    s0, s1 = ch.strokes
    np.testing.assert_allclose(s0.t, [0, 0.01, 0.02, 0.03, 0.04])  # ms -> s
    np.testing.assert_allclose(s0.pressure, np.array([200, 400, 800, 1023, 600]) / 1023)
    np.testing.assert_allclose(s1.points, [[25, 5], [25, 15], [25, 25], [25, 40]])
    np.testing.assert_allclose(s1.t, [0.3, 0.31, 0.32, 0.33])


def test_make_me_a_hanzi_medians():
    (ch,) = load(DATA / "ma.json")
    assert ch.name == "马" and len(ch.strokes) == 3
    assert ch.frame.y0 == -124 and not ch.frame.y_down
    np.testing.assert_array_equal(ch.strokes[1].points[0], [400, 720])
    board = layout_character(ch)
    # y up in the source stays y up: the first stroke (top) is above the last one
    assert board.strokes[0].points[:, 1].min() > board.strokes[2].points[:, 1].max()


def test_make_me_a_hanzi_json_lines(tmp_path):
    line = (DATA / "ma.json").read_text(encoding="utf-8").strip()
    other = json.dumps({"character": "一", "strokes": [], "medians": [[[100, 400], [900, 420]]]}, ensure_ascii=False)
    f = tmp_path / "graphics.txt"
    f.write_text(line + "\n" + other + "\n", encoding="utf-8")
    chars = load(f)
    assert [c.name for c in chars] == ["马", "一"]


def test_format_detection_from_content(tmp_path):
    for src, fmt in [("drawing.svg", "svg"), ("tablet.json", "json"), ("pen.inkml", "inkml"), ("ma.json", "mmah")]:
        f = tmp_path / ("noext_" + fmt)
        f.write_bytes((DATA / src).read_bytes())
        assert detect_format(f) == fmt
        assert len(load(f)[0].strokes) >= 1


BAD = {
    "empty.json": ("", "empty"),
    "truncated.json": ('{"strokes": [{"points": [[0, 0], [1', "not valid JSON"),
    "types.json": ('{"strokes": [{"points": [[0, "a"]]}]}', r"stroke 0, point 0: y must be a number"),
    "nan.json": ('{"strokes": [{"points": [[0, 0], [NaN, 1]]}]}', "stroke 0, point 1: coordinates"),
    "times.json": ('{"strokes": [{"points": [[0, 0], [1, 1]], "t": [1, 0]}]}', "point 1: timestamps must increase"),
    "nostrokes.json": ('{"points": []}', 'no "strokes" key'),
    "emptystroke.json": ('{"strokes": [{"points": []}]}', "stroke 0: the stroke is empty"),
    "empty.svg": ("", "empty"),
    "truncated.svg": ('<svg xmlns="http://www.w3.org/2000/svg"><path d="M0 0 L', "not a readable SVG"),
    "noshape.svg": ('<svg xmlns="http://www.w3.org/2000/svg"><text>x</text></svg>', "no <path>"),
    "empty.inkml": ("", "empty"),
    "truncated.inkml": ('<ink xmlns="http://www.w3.org/2003/InkML"><trace>0 0, 1', "not well-formed"),
    "types.inkml": ('<ink xmlns="http://www.w3.org/2003/InkML"><trace>0 0, a b</trace></ink>', "stroke 0, point 1"),
    "nan.inkml": ('<ink xmlns="http://www.w3.org/2003/InkML"><trace>0 0, 1 1, nan 1</trace></ink>', "stroke 0, point 2"),
    "notrace.inkml": ('<ink xmlns="http://www.w3.org/2003/InkML"></ink>', "no <trace>"),
    "types.mmah.json": ('{"character": "x", "medians": [[[0, 0], [1]]]}', "stroke 0, point 1: expected"),
    "nan.mmah.json": ('{"character": "x", "medians": [[[0, 0], [NaN, 1]]]}', "stroke 0, point 1: coordinates"),
    "empty.mmah.json": ('{"character": "x", "medians": []}', "no strokes"),
    "unknown.bin": ("hello", "unknown format"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_malformed_files_raise_source_error_naming_the_file(tmp_path, name):
    text, message = BAD[name]
    f = tmp_path / name
    f.write_text(text, encoding="utf-8")
    with pytest.raises(SourceError, match=message) as e:
        load(f)
    assert name in str(e.value)


def huge_file(tmp_path, fmt, n=10_000_000):
    """A real 10-million-point file of format ``fmt``."""
    f = tmp_path / f"huge.{ {'svg': 'svg', 'json': 'json', 'inkml': 'inkml', 'mmah': 'json'}[fmt] }"
    body = {
        "svg": (b'<svg xmlns="http://www.w3.org/2000/svg"><path d="M0 0', b" L1 1", b'"/></svg>'),
        "json": (b'{"strokes": [{"points": [[0, 0]', b",[1,1]", b"]}]}"),
        "inkml": (b'<ink xmlns="http://www.w3.org/2003/InkML"><trace>0 0', b",1 1", b"</trace></ink>"),
        "mmah": (b'{"character": "x", "medians": [[[0, 0]', b",[1,1]", b"]]}"),
    }[fmt]
    f.write_bytes(body[0] + body[1] * (n - 1) + body[2])
    return f


@pytest.mark.parametrize("fmt", ["svg", "json", "inkml", "mmah"])
def test_ten_million_points_fail_fast(tmp_path, fmt, monkeypatch):
    """Refused from the file's size: its bytes are never read (so it is fast; timings are in no test)."""
    f = huge_file(tmp_path, fmt)
    monkeypatch.setattr(Path, "read_bytes", lambda self: pytest.fail("the file was read"))
    with pytest.raises(SourceError, match="limit"):
        load(f)


def test_too_many_points_below_the_byte_limit(tmp_path, monkeypatch):
    """Refused from the count, before any point is checked."""
    import jaxcalli.sources.reader as reader

    f = tmp_path / "many.json"
    f.write_text(json.dumps({"strokes": [{"points": [[0, 0]] * 600_000}]}, separators=(",", ":")))
    monkeypatch.setattr(reader, "number", lambda *a: pytest.fail("a point was checked"))
    with pytest.raises(SourceError, match="more than 500000 points"):
        load(f)
