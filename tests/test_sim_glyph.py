"""Figure titles show the character itself (issue 22, item 4): a CJK font is found and used."""

import io
import warnings

import numpy as np
import pytest
from matplotlib import font_manager, ft2font
from matplotlib.backends.backend_agg import FigureCanvasAgg

from jaxcalli import plots
from jaxcalli.sim.figures import ink_panel_figure, process_figure
from jaxcalli.sim.ink import board_grid


def _render_collecting(fig) -> list[str]:
    """Draw ``fig`` and return the messages of the missing-glyph warnings matplotlib gave."""
    FigureCanvasAgg(fig)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fig.savefig(io.BytesIO(), format="png", dpi=40)
    return [str(w.message) for w in caught if "missing from font" in str(w.message)]


def _figure_of(name: str):
    stroke = np.array([[0.0, 0.0], [0.3, 0.1]])
    grid = board_grid([stroke])
    ink = np.zeros((grid.rows, grid.cols), dtype=bool)
    tip = np.column_stack([stroke, np.zeros(2)])
    return process_figure([stroke], tip, tip, np.ones(2, bool), ink, grid, name)


def test_a_cjk_font_is_found_and_has_the_glyphs():
    family = plots.cjk_family()
    assert family is not None, "no CJK font: apt-get install fonts-wqy-microhei (.ci/run does)"
    path = font_manager.findfont(font_manager.FontProperties(family=family), fallback_to_default=False)
    font = ft2font.FT2Font(path)
    for ch in "光成一马当先":
        assert font.get_char_index(ord(ch)) != 0, f"{family} ({path}) has no glyph for {ch}"


def test_title_of_guang_is_drawn_with_a_glyph_not_a_code_point():
    fig = _figure_of("光")
    title = fig._suptitle.get_text()
    assert title.startswith("光:") and "U+" not in title
    assert _render_collecting(fig) == []
    # the control: the same title in the default font alone does miss the glyph
    fig._suptitle.set_fontfamily(["DejaVu Sans"])
    assert any("Glyph 20809" in m for m in _render_collecting(fig))  # 20809 = 0x5149


def test_panel_titles_have_glyphs_and_a_flat_character_gets_a_square_window():
    flat = np.array([[0.0, 0.0], [0.8, 0.0]])
    grid = board_grid([flat])
    ink = np.zeros((grid.rows, grid.cols), dtype=bool)
    fig = ink_panel_figure([ink, ink], [grid, grid], ["一", "马"])
    assert _render_collecting(fig) == []
    ax = fig.axes[0]
    width = np.diff(ax.get_xlim())[0]
    height = np.diff(ax.get_ylim())[0]
    assert width == pytest.approx(height)
    assert width == pytest.approx(grid.cols * grid.pixel)
