"""Board layout: box, margins, aspect ratio, y up, several characters."""

import numpy as np
import pytest

from jaxcalli.errors import InputError
from jaxcalli.layout import LayoutOptions, layout_character, layout_text
from jaxcalli.strokes import Character, Frame, Stroke


def _char(points, frame=None, name="c"):
    return Character(name, tuple(Stroke(np.asarray(p, dtype=float)) for p in points), frame)


def test_frame_fills_the_box_inside_margins_and_y_flips():
    ch = _char([[[0, 0], [200, 100]]], Frame(200, 100, y_down=True))
    b = layout_character(ch, LayoutOptions(box=1.0, margin=0.1))
    # 200 wide -> 0.8 m; 100 tall -> 0.4 m, centred; top-left (y_down) goes to the top
    np.testing.assert_allclose(b.strokes[0].points, [[0.1, 0.7], [0.9, 0.3]], atol=1e-12)
    assert b.frame == Frame(1.0, 1.0, y_down=False, x0=0.0, y0=0.0)


def test_y_up_source_keeps_y_and_aspect():
    ch = _char([[[0, 0], [10, 40]]], Frame(40, 40, y_down=False))
    p = layout_character(ch, LayoutOptions(box=2.0, margin=0.0)).strokes[0].points
    np.testing.assert_allclose(p, [[0.0, 0.0], [0.5, 2.0]], atol=1e-12)
    d = p[1] - p[0]
    assert d[1] / d[0] == pytest.approx(4.0)


def test_fit_strokes_uses_the_bounding_box():
    ch = _char([[[10, 10], [20, 15]]], Frame(100, 100))
    p = layout_character(ch, LayoutOptions(box=1.0, margin=0.0, fit="strokes")).strokes[0].points
    np.testing.assert_allclose(p, [[0.0, 0.75], [1.0, 0.25]], atol=1e-12)


def test_no_frame_uses_strokes_and_a_dot_goes_to_the_centre():
    p = layout_character(_char([[[5, 5]]]), LayoutOptions(box=1.0)).strokes[0].points
    np.testing.assert_allclose(p, [[0.5, 0.5]])


def test_several_characters_side_by_side_or_own_board():
    chars = [_char([[[0, 0], [1, 1]]], Frame(1, 1), name=n) for n in "一马当先"]
    o = LayoutOptions(box=1.0, margin=0.0, gap=0.2)
    shared = layout_text(chars, o, shared=True)
    assert [b.frame.x0 for b in shared] == pytest.approx([0.0, 1.2, 2.4, 3.6])
    np.testing.assert_allclose(shared[3].strokes[0].points[0], [3.6, 1.0])
    own = layout_text(chars, o, shared=False)
    assert all(b.frame.x0 == 0.0 for b in own)
    assert [b.name for b in own] == list("一马当先")


@pytest.mark.parametrize("bad", [dict(box=0.0), dict(margin=0.5), dict(fit="page"), dict(gap=-1.0)])
def test_bad_options(bad):
    with pytest.raises(InputError):
        layout_character(_char([[[0, 0]]]), LayoutOptions(**bad))
