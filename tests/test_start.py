"""Where the re-timing starts (``TimingOptions.start``): the holds at the floor, the given durations reported."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxcalli import planner, timing
from jaxcalli.errors import InputError
from jaxcalli.timing.start import SAME_POINT, holds, start_durations

N = 8
SPANS = 14
HOLD = 3  # segment 3 joins waypoints 3 and 4, made equal


@pytest.fixture(scope="module")
def problem():
    """test_timing's problem (same sizes and options: the same compiled programs) with one hold."""
    rng = np.random.default_rng(5)
    p = np.cumsum(rng.normal(scale=0.1, size=(N, 3)), axis=0)
    p[HOLD + 1] = p[HOLD]
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.4, 1.2, N - 1))])
    w = rng.uniform(0.5, 2.0, N)
    return planner.make_problem(p, t, w, spans=SPANS)[0]


def test_holds_are_the_real_segments_between_equal_waypoints():
    p = np.zeros((6, 3))
    p[1] = [0.1, 0.0, 0.0]
    p[2] = p[1] + [0.0, 0.0, SAME_POINT / 10]  # rounding: the same point
    p[3] = p[2] + [0.0, 2 * SAME_POINT, 0.0]  # a move, however small
    p[4] = p[3]
    p[5] = p[4]  # a padded segment, below
    mask = np.array([True, True, True, True, False])
    np.testing.assert_array_equal(holds(jnp.asarray(p), mask), [False, True, False, True, False])


def test_the_start_puts_holds_at_the_floor_and_keeps_the_total():
    waypoints = jnp.asarray([[0.0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 0, 0], [2, 0, 0], [2, 0, 0]])
    T0 = jnp.asarray([1.0, 0.3, 2.0, 0.3, 0.0])  # the last segment padded
    mask = jnp.asarray([True, True, True, True, False])
    o = timing.TimingOptions(min_segment_time=0.05)
    T = np.asarray(start_durations(waypoints, T0, mask, o))
    np.testing.assert_array_equal(T[[1, 3, 4]], [0.05, 0.05, 0.0])
    assert abs(T.sum() - 3.6) <= 1e-15 * 3.6  # fixed total time: kept
    np.testing.assert_allclose(T[[0, 2]], np.array([1.0, 2.0]) * (3.6 - 0.1) / 3.0, rtol=1e-15)  # shared in proportion
    free = np.asarray(start_durations(waypoints, T0, mask, o.replace(mode="free", k_T=1e-3)))
    np.testing.assert_array_equal(free, [1.0, 0.05, 2.0, 0.05, 0.0])  # free total time: the moves keep theirs
    assert start_durations(waypoints, T0, mask, o.replace(start="given")) is T0
    still = T0.at[jnp.asarray([1, 3])].set(0.05)  # holds already at the floor: the given durations, bit for bit
    np.testing.assert_array_equal(start_durations(waypoints, still, mask, o), still)
    moving = waypoints.at[2, 1].set(1.0).at[4, 1].set(1.0)
    moving = moving.at[5, 1].set(2.0)
    np.testing.assert_array_equal(start_durations(moving, T0, mask, o), T0)  # no hold: bit for bit


def test_options_name_the_start():
    assert timing.TimingOptions().start == "holds_at_floor"
    assert timing.TimingOptions(method="lbfgs").start == "holds_at_floor"
    assert timing.TimingOptions(mode="free").start == "given"  # no fewer iterations there (bench_start)
    assert timing.TimingOptions(method="gradient").start == "given"  # the paper's method, as published
    with pytest.raises(InputError, match="start must be one of"):
        timing.TimingOptions(start="zero")


@pytest.mark.parametrize("method", ["newton", "gradient"])
def test_a_run_from_the_holds_reports_the_given_durations_as_its_start(problem, method):
    """The optimiser starts with the hold at the floor; ``initial_durations`` and ``initial_value``
    are the given durations' (the value before re-timing), the history starts at the optimiser's start."""
    T0 = np.asarray(timing.durations(problem))
    o = timing.TimingOptions(min_segment_time=0.2, method=method, start="holds_at_floor")
    o = o.replace(max_iter=5) if method == "gradient" else o
    r = timing.resegment(problem, SPANS, o)
    np.testing.assert_allclose(r.initial_durations, T0, rtol=1e-14)
    given = float(timing.segment_cost(problem, jnp.asarray(T0), SPANS))
    assert abs(float(r.initial_value) - given) <= 1e-12 * given
    T1 = start_durations(problem.waypoints, jnp.asarray(T0), np.ones(N - 1, bool), o)
    assert float(T1[HOLD]) == 0.2 and float(T0[HOLD]) > 0.2
    begin = float(timing.segment_cost(problem, T1, SPANS))
    hv = np.asarray(r.history_value)
    assert abs(hv[0] - begin) <= 1e-12 * begin
    assert float(r.value) <= begin
    if method == "newton":
        assert bool(r.converged)
