"""rotorpy peer: the trajectory adaptor (always) and a short flight (only where rotorpy is installed)."""

import math

import numpy as np
import pytest

from jaxcalli.errors import InputError
from jaxcalli.sim.peer_rotorpy import RotorpyTrajectory

from .plans import QuinticPlan


def _Plan():
    """A 6 s tip path through the board in the middle."""
    t = [0.0, 1.5, 2.5, 4.0, 6.0]
    pts = [[0, 0, 0.05], [0, 0, -0.01], [0.05, 0.0, -0.01], [0.1, 0.02, -0.01], [0.1, 0.02, 0.05]]
    return QuinticPlan(t, pts)


def test_adaptor_clamps_time_and_offsets_the_brush():
    plan = _Plan()
    traj = RotorpyTrajectory(plan, offset=(0.0, 0.0, 0.3))
    keys = {"x", "x_dot", "x_ddot", "x_dddot", "x_ddddot", "yaw", "yaw_dot"}
    mid = traj.update(2.0)
    assert set(mid) == keys
    np.testing.assert_allclose(mid["x"], plan.position(np.array([2.0]))[0] + [0, 0, 0.3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(mid["x_dot"], plan.velocity(np.array([2.0]))[0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(mid["x_dddot"], plan.jerk(np.array([2.0]))[0], rtol=0, atol=1e-15)
    assert np.linalg.norm(mid["x_dot"]) > 1e-3  # moving there: the check is not of zeros
    end, before = traj.update(math.inf), traj.update(-1.0)  # rotorpy asks for update(inf)
    np.testing.assert_allclose(end["x"], plan.position(np.array([6.0]))[0] + [0, 0, 0.3], atol=1e-15)
    np.testing.assert_allclose(before["x"], plan.position(np.array([0.0]))[0] + [0, 0, 0.3], atol=1e-15)
    for k in ("x_dot", "x_ddot", "x_dddot", "x_ddddot"):
        assert np.all(end[k] == 0.0) and np.all(before[k] == 0.0)
    assert end["yaw"] == 0.0 and end["yaw_dot"] == 0.0
    with pytest.raises(InputError, match="NaN"):
        traj.update(float("nan"))


def test_rotorpy_flies_the_plan_with_small_error():
    pytest.importorskip("rotorpy")
    from jaxcalli.sim.peer_rotorpy import fly_rotorpy, peer_metrics

    f = fly_rotorpy(_Plan(), rate_hz=100.0, hover_before_s=0.5, hover_after_s=0.5)
    assert f.p.shape == (701, 3) and f.t[0] == -0.5
    m = peer_metrics(f)
    tc = np.clip(f.t, 0.0, 6.0)
    np.testing.assert_allclose(f.p_ref, _Plan().position(tc) + [0, 0, 0.3], atol=1e-15)
    assert m["planned_contact_s"] == pytest.approx(0.01 * np.count_nonzero(_Plan().position(tc)[:, 2] <= 0.0), abs=1e-12)
    assert m["planned_contact_s"] > 2.0
    # its own (stiff) SE3 controller: millimetres, and not trivially zero
    assert 0.01 < m["rms_position_error_contact_mm"] < 10.0
    assert m["max_position_error_mm"] < 30.0
    np.testing.assert_allclose(f.p[0], f.p_ref[0], atol=1e-12)  # starts in hover at the first point
