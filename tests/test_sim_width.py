"""Width from the writing (issue 22, item 1): the press profile, its inverse brush model, and a
flight whose flown width follows the intended one."""

from pathlib import Path

import jax
import numpy as np
import pytest

import jaxcalli as jc
from jaxcalli.layout import layout_character
from jaxcalli.path import build_waypoints
from jaxcalli.path.press import calligraphic_profile, press_profiles, width_of_depth
from jaxcalli.sim import FlightOptions, fly_trajectories
from jaxcalli.sim.brush import descent_for_width, footprint_width, normal_force, travel_descent
from jaxcalli.sim.params import BrushParams
from jaxcalli.sim.widths import intended_stroke_widths, width_report
from jaxcalli.sources import builtin_character, load
from jaxcalli.strokes import Stroke, make_character

B = BrushParams()
DATA = Path(__file__).parent / "data"


def test_descent_for_width_inverts_the_footprint_on_the_bearing_range():
    jax.config.update("jax_enable_x64", True)
    d = np.linspace(1e-4, travel_descent(B) - 1e-6, 400)
    w = np.asarray(footprint_width(normal_force(d, B), B))
    np.testing.assert_allclose(descent_for_width(w, B), d, rtol=0, atol=1e-12)
    # central finite difference of the forward model against the inverse's slope, mid-bearing
    h, d0 = 1e-6, 0.012
    slope = (float(footprint_width(normal_force(d0 + h, B), B)) - float(footprint_width(normal_force(d0 - h, B), B))) / (2 * h)
    inv = (descent_for_width(width_of_depth(d0) + 1e-6, B) - descent_for_width(width_of_depth(d0) - 1e-6, B)) / 2e-6
    assert inv == pytest.approx(1.0 / slope, rel=1e-6)
    assert descent_for_width(1.0, B) == pytest.approx(travel_descent(B))  # past the travel: its end
    assert descent_for_width(0.0, B) == 0.0


def test_calligraphic_default_presses_at_the_start_and_flicks_a_left_falling_stroke():
    right = np.column_stack([np.linspace(0, 0.4, 200), np.zeros(200)])
    pie = np.column_stack([np.linspace(0, -0.3, 200), np.linspace(0, -0.3, 200)])
    w_r = calligraphic_profile(right, 0.0145, 0.0117)
    w_p = calligraphic_profile(pie, 0.0145, 0.0117)
    mid = 100
    assert w_r[0] > w_r[mid] and w_r[-1] > w_r[mid]  # set down pressed, ends with a press (dun)
    assert w_p[0] > w_p[mid] > w_p[-1] == pytest.approx(0.0117)  # thins to the lightest at the end


def _board(ch, o=jc.PathOptions()):
    return layout_character(ch, jc.LayoutOptions())


def test_press_profiles_by_source_and_uniform_width():
    o = jc.PathOptions()
    guang = _board(builtin_character("光"))
    depths = press_profiles(guang, o)
    every = np.concatenate(depths)
    assert every.min() >= o.press_min - 1e-12 and every.max() <= o.press_max + 1e-12
    assert np.ptp(every) > 0.005  # a profile, though KanjiVG gives every stroke one stroke-width
    flat = press_profiles(guang, o.replace(uniform_width=True))
    assert all(np.all(d == o.press_depth) for d in flat)
    # pressure: the same map as before the profiles, with or without uniform_width
    (tablet,) = load(DATA / "tablet.json")
    tb = _board(tablet)
    for opt in (o, o.replace(uniform_width=True)):
        for d, s in zip(press_profiles(tb, opt), tb.strokes):
            np.testing.assert_allclose(d, o.press_min + s.pressure * (o.press_max - o.press_min))
    # Make Me a Hanzi widths: the wider the outline around a median point, the deeper the press
    (ma,) = load(DATA / "ma.json")
    mb = _board(ma)
    for d, s in zip(press_profiles(mb, o), mb.strokes):
        inside = (s.width > 0) & (d > o.press_min + 1e-9) & (d < o.press_max - 1e-9)
        if inside.sum() > 2:
            assert np.all(np.diff(d[inside][np.argsort(s.width[inside])]) >= -1e-12)


def test_waypoints_carry_the_profile_and_uniform_width_reproduces_the_old_press():
    o = jc.PathOptions()
    guang = _board(builtin_character("光"))
    wp = build_waypoints(guang, o)
    down = -wp.points[wp.pen_down, 2]
    assert np.ptp(down[down >= 0.003]) > 0.005
    flat = build_waypoints(guang, o.replace(uniform_width=True))
    writing = flat.points[flat.pen_down, 2]
    assert set(np.round(writing[writing <= -0.003], 12)) == {-o.press_depth}
    problem = {"waypoints": {"p": flat.points.tolist(), "pen_down": flat.pen_down.tolist()}}
    assert intended_stroke_widths(problem, 0.0, [s.points for s in guang.strokes], B) is None  # nominal reference


def test_width_report_against_a_known_flight():
    z = -np.concatenate([np.zeros(5), np.linspace(0.004, 0.02, 50), np.zeros(5), np.full(30, 0.01)])
    planned = z <= 0
    planned[:5] = False
    intended = width_of_depth(-z)
    flown = np.where(planned, intended + 0.0005, 0.0)
    rep = width_report(z, planned, flown, B)
    assert len(rep["strokes"]) == 2
    assert rep["strokes"][0]["correlation"] == pytest.approx(1.0)
    assert rep["strokes"][1]["correlation"] is None  # a flat stroke: nothing to correlate
    assert rep["mean_error_mm"] == pytest.approx(0.5) and rep["mean_abs_error_mm"] == pytest.approx(0.5)


@pytest.mark.parametrize("kind", ["mmah", "pressure"])
def test_flown_width_follows_the_intended_width(kind):
    """One stroke with a width profile (a Make Me a Hanzi style outline width, or pen pressure),
    planned and flown: along it the flown width correlates >= 0.9 with the intended one and the
    mean error is at most 1 mm (issue 22's targets)."""
    jax.config.update("jax_enable_x64", True)
    x = np.linspace(100.0, 700.0, 61)
    y = 500.0 + 0.0 * x
    bump = np.sin(np.linspace(0, np.pi, 61))
    if kind == "mmah":
        stroke = Stroke(np.column_stack([x, y]), width=40.0 + 60.0 * bump)
    else:
        stroke = Stroke(np.column_stack([x, y]), pressure=0.1 + 0.8 * bump)
    ch = make_character(kind, [stroke], jc.Frame(800.0, 800.0, y_down=False))
    traj = jc.plan_character(ch, jc.PlanOptions(timing=None)).trajectory
    (m,) = fly_trajectories([traj], None, FlightOptions(figures=False))
    (row,) = m["width"]["strokes"]
    assert row["intended_mm"][2] - row["intended_mm"][1] > 4.0  # the plan does vary the width
    assert row["correlation"] >= 0.9, row
    assert abs(row["mean_error_mm"]) <= 1.0 and row["mean_abs_error_mm"] <= 1.0, row
    assert m["ink_reference_width"].startswith("intended")
