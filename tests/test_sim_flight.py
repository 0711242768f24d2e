"""Simulation core and flight entry points: determinism, vmap = single, faults, files written."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxcalli.errors import InputError
from jaxcalli.sim import PAPER_LOOP, FlightOptions, fly_files, fly_references, fly_trajectories, sim_params
from jaxcalli.sim.simulate import Reference, simulate, simulate_batch

from .plans import QuinticPlan

K = 1200  # 6 s at 200 Hz


def _press_reference(depth: float, k: int = K):
    """Tip descends from 5 cm to ``depth`` below the board (smoothly), writes 10 cm in x, lifts."""
    dt = 1.0 / 200.0
    t = np.arange(k) * dt
    s = np.clip((t - 0.5) / 1.5, 0, 1)
    down = 0.05 + (-depth - 0.05) * (3 * s**2 - 2 * s**3)
    x = 0.1 * np.clip((t - 2.0) / 3.0, 0, 1)
    p = np.stack([x, 0 * t, down], 1)
    v = np.gradient(p, dt, axis=0)
    a = np.gradient(v, dt, axis=0)
    return Reference(jnp.asarray(p), jnp.asarray(v), jnp.asarray(a))


def test_deterministic_given_key_and_vmap_equals_single():
    params = sim_params(FlightOptions(gust_std=0.2))
    ref = _press_reference(0.01)
    a = simulate(ref, params, jax.random.key(3))
    b = simulate(ref, params, jax.random.key(3))
    c = simulate(ref, params, jax.random.key(4))
    np.testing.assert_array_equal(np.asarray(a.p), np.asarray(b.p))
    assert np.max(np.abs(np.asarray(a.p - c.p))) > 1e-5  # noise and gusts do act
    refs = jax.tree.map(lambda x: jnp.stack([x, x[::-1] * 0 + x]), ref)
    keys = jnp.stack([jax.random.key(3), jax.random.key(4)])
    batch = simulate_batch(refs, params, keys)
    np.testing.assert_allclose(np.asarray(batch.p[0]), np.asarray(a.p), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(batch.p[1]), np.asarray(c.p), rtol=0, atol=1e-12)


def test_nominal_press_writes_without_fault_and_overpress_faults():
    params = sim_params(FlightOptions())
    ok, deep = fly_references([_press_reference(0.01)[:3], _press_reference(0.08)[:3]], params)
    assert np.any(ok.width > 0) and not np.any(ok.fault)
    assert 0 < np.max(ok.bearing) < params.brush.travel
    assert np.any(deep.fault) and np.max(deep.bearing) == params.brush.travel


def test_brush_feedforward_removes_the_contact_offset_and_friction_lag():
    """The paper's loop rides high on the board (the board carries the brush) and lags behind the
    friction; the brush feedforwards (defaults) remove most of both, without changing the loop."""
    ref = _press_reference(0.01)[:3]
    paper = sim_params(PAPER_LOOP._replace(ground_effect=False))  # ground effect is not the brush's
    (bare,) = fly_references([ref], paper)
    (normal_only,) = fly_references([ref], paper._replace(contact_feedforward=1.0))
    (both,) = fly_references([ref], paper._replace(contact_feedforward=1.0, friction_feedforward=1.0))
    on = (np.asarray(ref[0])[:, 2] <= 0) & (np.asarray(ref[1])[:, 0] > 0.02)  # planned contact, moving in +x
    z_bare = np.mean(bare.p[on, 2] - bare.p_ref[on, 2])
    z_ff = np.mean(normal_only.p[on, 2] - normal_only.p_ref[on, 2])
    assert z_bare > 2e-3  # contact pushes back: a z offset near the pad, as the paper saw
    assert abs(z_ff) < 0.3 * z_bare, (z_bare, z_ff)
    x_lag = np.mean(normal_only.p_ref[on, 0] - normal_only.p[on, 0])  # friction holds the UAV back
    x_ff = np.mean(both.p_ref[on, 0] - both.p[on, 0])
    assert x_lag > 1e-3 and abs(x_ff) < 0.5 * x_lag, (x_lag, x_ff)
    # the defaults are the paper's loop plus these two feedforwards and the latency prediction
    d = sim_params(FlightOptions())
    assert (d.contact_feedforward, d.friction_feedforward, d.sensing.predict_latency, d.tilt_compensation) == (1.0, 1.0, 1.0, 0.0)
    assert d.sensing.plan_acceleration == 1.0
    paper = sim_params(PAPER_LOOP)
    assert (paper.contact_feedforward, paper.friction_feedforward, paper.sensing.predict_latency) == (0.0, 0.0, 0.0)
    assert paper.sensing.plan_acceleration == 0.0
    np.testing.assert_array_equal(np.asarray(d.rpt.omega), np.asarray(paper.rpt.omega))


def _dip_reference(accel: float = 0.27, depth: float = 0.015, k: int = K):
    """A vertical press like tablet.json's third stroke: down from 5 cm at about 0.1 m/s, a dip at the
    constant upward acceleration ``accel`` (m/s^2; its half-width 77 samples) to ``depth`` below
    the board and back up; the acceleration's steps smoothed over 0.2 s. (K, 3) arrays."""
    dt = 1.0 / 200.0
    n_start, n_cruise, n_dip = 70, 52, 77
    v0 = accel * n_dip * dt
    steps = [
        (-v0 / (n_start * dt), n_start),
        (0.0, n_cruise),
        (accel, 2 * n_dip),
        (0.0, n_cruise),
        (-v0 / (n_start * dt), n_start),
    ]
    a_z = np.zeros(k)
    a_z[200 : 200 + sum(n for _, n in steps)] = np.concatenate([np.full(n, a) for a, n in steps])
    window = np.hanning(42)[1:-1]
    a_z = np.convolve(a_z, window / window.sum(), mode="same")
    v_z = np.cumsum(a_z) * dt
    z = np.cumsum(v_z) * dt
    z += -depth - z[200 + n_start + n_cruise + n_dip]  # the bottom of the dip at -depth
    zero = np.zeros(k)
    return tuple(np.stack([zero, zero, c], 1) for c in (z, v_z, a_z))


def test_estimator_with_the_planned_acceleration_adds_no_drift_to_a_press():
    """Under the dip's sustained 0.27 m/s^2 the plain alpha-beta estimate's velocity lags by
    ``A (T (alpha / beta - 1/2) + latency)`` (9.4 mm/s), which the loop takes for tracking: the UAV
    drifts 6 mm against the flight on true states over the 0.6 s press, below the plan going down and
    above it coming up (tablet.json's third stroke lifted off early so). Predicting with the
    planned acceleration, the flight stays within a millimetre of the one on true states."""
    ref = _dip_reference()
    press = -ref[0][:, 2] >= 3e-3  # planned descent of at least 3 mm
    assert 0.5 < press.sum() / 200.0 < 0.7
    d = sim_params(FlightOptions())
    (truth,) = fly_references([ref], d._replace(sensing=d.sensing._replace(use_truth=1.0)))
    (new,) = fly_references([ref], d)
    (old,) = fly_references([ref], sim_params(FlightOptions(estimator_plan_acceleration=False)))
    dz_new = (new.p[:, 2] - truth.p[:, 2])[press]
    dz_old = (old.p[:, 2] - truth.p[:, 2])[press]
    assert np.max(np.abs(dz_new)) < 1e-3, np.max(np.abs(dz_new))
    assert np.max(np.abs(dz_old)) > 2e-3 and dz_old[-1] - dz_old[0] > 4e-3, (dz_old[0], dz_old[-1])
    assert np.all(new.width[press] > 0)


def test_fly_references_pads_and_checks():
    params = sim_params(FlightOptions())
    short = _press_reference(0.01, 400)
    f_short, f_long = fly_references([short, _press_reference(0.01)], params)
    assert f_short.p.shape == (400, 3) and f_long.p.shape == (K, 3)
    with pytest.raises(InputError, match="reference 0"):
        fly_references([(np.zeros((5, 3)), np.zeros((4, 3)), np.zeros((5, 3)))], params)
    with pytest.raises(InputError, match="rate_hz"):
        sim_params(FlightOptions(rate_hz=100.0))
    with pytest.raises(InputError, match="mocap_rate_hz"):
        sim_params(FlightOptions(mocap_rate_hz=70.0))


def _Plan(name):
    """A tip path through a few points, down on the board in the middle."""
    t = [0.0, 1.5, 2.5, 4.5, 5.5, 7.0]
    pts = [[0, 0, 0.05], [0, 0, 0.03], [0, 0, -0.01], [0.12, 0.05, -0.01], [0.12, 0.05, 0.03], [0.12, 0.05, 0.05]]
    return QuinticPlan(t, pts, name=name, strokes=[np.array([[0.0, 0.0], [0.12, 0.05]])])


def test_fly_trajectories_writes_metrics_ink_and_figures(tmp_path):
    res = fly_trajectories([_Plan("a"), _Plan("b")], tmp_path, FlightOptions(hover_before_s=0.5, hover_after_s=0.5))
    need = {
        "rms_position_error_contact_mm",
        "max_position_error_contact_mm",
        "ink_iou",
        "stray_ink_mm2",
        "missing_ink_fraction",
        "bearing_faults",
    }
    for r in res:
        assert need <= set(r)
        on_disk = json.loads((tmp_path / f"{r['name']}.flight.json").read_text(encoding="utf-8"))
        assert on_disk["format"] == "jaxcalli.flight" and need <= set(on_disk)
        for f in on_disk["files"].values():
            assert (tmp_path / f).stat().st_size > 0
        assert r["bearing_faults"] == 0 and r["planned_contact_s"] > 1.0
        assert r["ink_iou"] > 0.3 and r["max_position_error_contact_mm"] < 50
    assert (tmp_path / "flight_panel.png").exists()
    assert not list(tmp_path.glob("*.tmp"))  # atomic writes leave nothing behind


def test_fly_files_reads_planned_trajectory(tmp_path):
    trajectory = pytest.importorskip("jaxcalli.trajectory")
    planner = pytest.importorskip("jaxcalli.planner")
    pts = np.array([[0, 0, 0.05], [0, 0, -0.01], [0.1, 0.0, -0.01], [0.1, 0.0, 0.05]])
    traj = planner.plan_waypoints(
        pts, np.array([0.0, 1.5, 3.5, 5.0]), pen_down=np.array([False, True, True, False]), name="line", strokes=[pts[1:3, :2]]
    )
    path = trajectory.write_trajectory(traj, tmp_path / "line.json")
    (r,) = fly_files([path], tmp_path / "out", FlightOptions(figures=False))
    assert r["trajectory"] == str(path) and (tmp_path / "out" / "line.ink.png").exists()
    assert r["planned_contact_s"] > 0.5


def test_figures_name_characters_by_glyph_when_a_cjk_font_is_installed(monkeypatch):
    from jaxcalli import plots

    monkeypatch.setattr(plots, "cjk_family", lambda: None)
    assert plots.display_name("光 2") == "U+5149  2" and plots.title_font() == {}
    monkeypatch.setattr(plots, "cjk_family", lambda: "Noto Sans CJK JP")
    assert plots.display_name("光 2") == "光 2"
    assert plots.title_font() == {"fontfamily": ["Noto Sans CJK JP", "DejaVu Sans"]}
