"""Brush on its linear bearing: force, travel and fault, footprint width, friction; board raster and ink metrics."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxcalli.errors import InputError
from jaxcalli.sim.brush import contact, footprint_width, friction_force, normal_force
from jaxcalli.sim.ink import board_grid, distance_to_polylines_m, render_path, render_polylines
from jaxcalli.sim.metrics import count_episodes, ink_metrics
from jaxcalli.sim.params import GRAVITY, BrushParams
from jaxcalli.sim.simulate import Flight

B = BrushParams()
W = B.mass * GRAVITY
D0 = W / B.bristle_stiffness
D1 = (W + B.bearing_stiffness * B.travel) / B.bristle_stiffness + B.travel


def test_normal_force_breakpoints_and_slopes():
    n = lambda d: float(normal_force(d, B))
    assert n(-1e-3) == 0.0 and n(0.0) == 0.0
    np.testing.assert_allclose(n(D0), W, rtol=1e-12)  # the bristles carry the brush's weight, then it slides
    h = 1e-6
    np.testing.assert_allclose((n(0.5 * D0 + h) - n(0.5 * D0 - h)) / (2 * h), B.bristle_stiffness, rtol=1e-6)
    k_e = 1.0 / (1.0 / B.bristle_stiffness + 1.0 / B.bearing_stiffness)
    np.testing.assert_allclose((n(D0 + 0.01 + h) - n(D0 + 0.01 - h)) / (2 * h), k_e, rtol=1e-6)
    np.testing.assert_allclose((n(D1 + 0.002 + h) - n(D1 + 0.002 - h)) / (2 * h), B.stop_stiffness, rtol=1e-6)
    for d in (D0, D1):  # continuous at the breakpoints
        np.testing.assert_allclose(n(d - 1e-9), n(d + 1e-9), atol=1e-5)


def test_bearing_travel_and_fault():
    inside, at, past = (contact(jnp.asarray(d), B) for d in (D1 - 1e-4, D1 - 1e-12, D1 + 1e-4))
    assert not bool(inside.fault) and not bool(at.fault) and bool(past.fault)
    np.testing.assert_allclose(float(at.bearing), B.travel, rtol=1e-9)
    assert float(inside.bearing) < B.travel and float(past.bearing) == B.travel
    c = contact(jnp.asarray(0.5 * D0), B)
    assert bool(c.in_contact) and float(c.bearing) == 0.0  # shaft still on its bottom stop
    assert not bool(contact(jnp.asarray(-1e-3), B).in_contact)


def test_width_grows_with_compression():
    d = jnp.linspace(1e-4, D1, 200)
    w = np.asarray(footprint_width(normal_force(d, B), B))
    assert np.all(np.diff(w) > 0)  # strictly increasing until the belly width
    np.testing.assert_allclose(w[0], B.tip_width + 2 * B.spread * B.bristle_stiffness * 1e-4 / B.bristle_stiffness, rtol=1e-9)
    assert float(footprint_width(normal_force(-1e-3, B), B)) == 0.0
    assert float(footprint_width(jnp.asarray(100.0), B)) == B.max_width


def test_friction_opposes_motion_and_saturates():
    v = jnp.array([0.3, -0.4])
    f = np.asarray(friction_force(0.2, v, B))
    np.testing.assert_allclose(f / np.linalg.norm(f), -np.asarray(v) / 0.5, rtol=1e-12)
    assert B.friction * 0.2 * 0.999 < np.linalg.norm(f) < B.friction * 0.2
    np.testing.assert_allclose(np.asarray(friction_force(0.2, jnp.zeros(2), B)), 0.0)


def test_board_grid_resolution_and_errors():
    g = board_grid([np.array([[0.0, 0.0], [0.1, 0.05]])], px_per_mm=2.0, margin=0.01)
    assert (g.rows, g.cols) == (140, 240) and g.pixel == 5e-4
    with pytest.raises(InputError, match="px_per_mm"):
        board_grid([np.zeros((1, 2))], px_per_mm=0.5)


def test_render_straight_stroke_area_and_width():
    line = np.array([[0.0, 0.0], [0.1, 0.0]])
    g = board_grid([line], px_per_mm=2.0, margin=0.02)
    w = 0.01
    ink = render_polylines([line], w, g)
    area = ink.sum() * g.pixel**2
    np.testing.assert_allclose(area, 0.1 * w + np.pi * w**2 / 4, rtol=0.03)  # capsule
    column = ink[:, g.cols // 2]
    assert abs(column.sum() * g.pixel - w) <= 2 * g.pixel
    # a sampled path with the same constant width gives the same ink, to a few edge pixels
    xy = np.stack([np.linspace(0, 0.1, 37), np.zeros(37)], 1)
    assert np.count_nonzero(render_path(xy, np.full(37, w), g) ^ ink) < 0.005 * ink.sum()


def _fake_flight(xy, width):
    k = xy.shape[0]
    z = np.zeros((k, 3))
    tip = np.concatenate([xy, np.zeros((k, 1))], 1)
    return Flight(z, z, z, z, z, z[:, 0], tip, z[:, 0], z[:, 0], z[:, 0], width, z[:, 0] > 0, z)


def test_ink_metrics_on_stroke_and_offset():
    stroke = np.stack([np.linspace(0, 0.2, 50), np.zeros(50)], 1)
    g = board_grid([stroke], px_per_mm=1.0, margin=0.05)
    w = np.full(50, 0.01)
    same, _, _ = ink_metrics(_fake_flight(stroke, w), np.ones(50, bool), [stroke], 0.01, g)
    assert same["ink_iou"] == 1.0 and same["stray_ink_mm2"] == 0.0 and same["missing_ink_fraction"] == 0.0
    off, _, _ = ink_metrics(_fake_flight(stroke + [0.0, 0.02], w), np.ones(50, bool), [stroke], 0.01, g)
    assert off["ink_iou"] == 0.0 and off["missing_ink_fraction"] == 1.0
    assert off["stray_ink_mm2"] == off["ink_area_mm2"] > 0  # 20 mm off a 10 mm stroke: all stray
    # 12 mm off: the band 7..17 mm from the centre line is all farther than 5 mm from the stroke
    # (the definition); beyond 5 mm of the reference ink (edge at 5 mm) is the band 10..17
    near, _, _ = ink_metrics(_fake_flight(stroke + [0.0, 0.012], w), np.ones(50, bool), [stroke], 0.01, g)
    assert near["stray_ink_mm2"] == near["ink_area_mm2"] > 0
    np.testing.assert_allclose(near["stray_ink_beyond_reference_mm2"], 0.7 * near["ink_area_mm2"], rtol=0.1)
    assert near["ink_iou"] == 0.0
    lifted, _, _ = ink_metrics(_fake_flight(stroke, np.zeros(50)), np.ones(50, bool), [stroke], 0.01, g)
    assert lifted["ink_area_mm2"] == 0.0 and lifted["missing_ink_fraction"] == 1.0


def test_count_episodes():
    assert count_episodes(np.array([0, 1, 1, 0, 1, 0, 0, 1], bool)) == 3
    assert count_episodes(np.array([1, 1], bool)) == 1 and count_episodes(np.zeros(0, bool)) == 0


def test_stray_ink_of_a_wide_brush_and_from_transits():
    """A perfect 14 mm stroke still has ink 5..7 mm from its centre line: reported as the floor."""
    stroke = np.stack([np.linspace(0, 0.2, 50), np.zeros(50)], 1)
    g = board_grid([stroke], px_per_mm=2.0, margin=0.05)
    w = np.full(50, 0.014)
    same, _, _ = ink_metrics(_fake_flight(stroke, w), np.ones(50, bool), [stroke], 0.014, g)
    assert same["ink_iou"] == 1.0 and same["stray_ink_beyond_reference_mm2"] == 0.0
    assert same["stray_ink_mm2"] == same["reference_stray_ink_mm2"]
    # two bands 2 mm wide along 200 mm, plus the parts of the end caps beyond 5 mm
    caps = np.pi * (7.0**2 - 5.0**2) / 2
    # to the pixel edges: half a pixel (0.25 mm) on a 2 mm band is at most 12 %, it comes out ~4 %
    np.testing.assert_allclose(same["stray_ink_mm2"], 2 * 2.0 * 200.0 + caps, rtol=0.06)
    # a pen-up sample run 20 mm to the side: its ink is stray and from a transit
    xy = np.concatenate([stroke, stroke[:1] + [0.0, 0.02], stroke[:10] + [0.0, 0.02]])
    width = np.concatenate([w, [0.0], np.full(10, 0.006)])  # lifted between the two
    planned = np.concatenate([np.ones(50, bool), np.zeros(11, bool)])
    m, _, _ = ink_metrics(_fake_flight(xy, width), np.ones(61, bool), [stroke], 0.014, g, planned)
    blob = 0.006 * np.ptp(stroke[:10, 0]) * 1e6 + np.pi * 3.0**2  # a 6 mm capsule, mm^2
    np.testing.assert_allclose(m["stray_ink_transit_mm2"], blob, rtol=0.05)
    np.testing.assert_allclose(m["stray_ink_mm2"], same["stray_ink_mm2"] + m["stray_ink_transit_mm2"], rtol=1e-12)
    assert m["ink_from_transits_mm2"] == m["stray_ink_transit_mm2"]
    on, _, _ = ink_metrics(_fake_flight(stroke, w), np.ones(50, bool), [stroke], 0.014, g, np.ones(50, bool))
    assert on["stray_ink_transit_mm2"] == 0.0


def test_distance_to_polylines_matches_geometry():
    seg = np.array([[0.0, 0.0], [0.1, 0.03]])
    dot = np.array([[0.05, -0.03]])
    g = board_grid([seg, dot], px_per_mm=1.0, margin=0.02)
    d = distance_to_polylines_m([seg, dot], g)
    x = g.x0 + (np.arange(g.cols) + 0.5) * g.pixel
    y = g.y0 + (g.rows - 1 - np.arange(g.rows) + 0.5) * g.pixel
    q = np.stack(np.meshgrid(x, y), -1)
    a, b = seg
    s = np.clip(((q - a) @ (b - a)) / np.dot(b - a, b - a), 0.0, 1.0)
    exact = np.minimum(np.linalg.norm(q - (a + s[..., None] * (b - a)), axis=-1), np.linalg.norm(q - dot[0], axis=-1))
    err = d - exact
    assert err.min() >= -1e-12 and err.max() <= g.pixel / 8  # never nearer; at most 1/8 pixel farther
