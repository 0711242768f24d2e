"""The public numeric entries check their problem (issue 23, item 3): durations (finite, > 0, length,
the start projected onto the floor), ``w_g`` (finite, > 0, a warning where the solvers stop
agreeing), the waypoint width and ``on_failure``; each refusal an ``InputError`` naming the input."""

import jax.numpy as jnp
import numpy as np
import pytest

import jaxcalli as jc
from jaxcalli._checks import STIFFNESS_WARN, stiffness
from jaxcalli.errors import ConditioningWarning

N = 6
SPANS = 8


@pytest.fixture(scope="module")
def problem():
    rng = np.random.default_rng(2)
    p = np.c_[rng.uniform(0, 1, (N, 2)), np.zeros(N)]
    problem, _ = jc.make_problem(p, np.arange(N, dtype=float), spans=SPANS)
    return problem


FAST = jc.TimingOptions(max_iter=3)


@pytest.mark.parametrize("bad", [-1.0, 0.0, np.nan, np.inf])
def test_resegment_refuses_durations_that_are_not_finite_and_positive(problem, bad):
    T = np.ones(N - 1)
    T[2] = bad
    with pytest.raises(jc.InputError, match=r"durations of problem.times must be finite and > 0.*segment 2"):
        jc.resegment(jc.with_durations(problem, T), SPANS, FAST)


def test_resegment_projects_the_start_onto_the_floor(problem):
    T = np.array([0.05, 1.0, 1.0, 1.0, 1.95])
    options = jc.TimingOptions(max_iter=2, min_segment_time=0.2)
    result = jc.resegment(jc.with_durations(problem, T), SPANS, options)
    start = np.asarray(result.initial_durations)
    assert start.min() >= 0.2 - 1e-12
    assert abs(start.sum() - T.sum()) <= 1e-12 * T.sum()  # fixed total time kept
    assert np.all(np.asarray(result.durations) >= 0.2 - 1e-12)


@pytest.mark.parametrize("w_g", [-1e-4, 0.0, np.nan, np.inf])
@pytest.mark.parametrize("solver", ["banded", "kkt"])
def test_every_entry_refuses_a_w_g_that_is_not_finite_and_positive(problem, w_g, solver):
    bad = problem._replace(w_g=jnp.asarray(w_g))
    T = jc.durations(problem)
    with pytest.raises(jc.InputError, match="problem.w_g must be one finite number > 0"):
        jc.segment_cost(bad, T, SPANS, solver=solver)
    with pytest.raises(jc.InputError, match="problem.w_g"):
        jc.segment_cost_grad(bad, T, SPANS, solver=solver)
    with pytest.raises(jc.InputError, match="problem.w_g"):
        jc.min_jerk_spline(bad, SPANS, solver=solver)
    with pytest.raises(jc.InputError, match="problem.w_g"):
        jc.resegment(bad, SPANS, FAST)


def test_a_stiff_w_g_is_warned_about_where_the_solvers_disagree(problem):
    stiff = problem._replace(w_g=jnp.asarray(1e30))
    T = jc.durations(problem)
    with pytest.warns(ConditioningWarning, match="agree only to about"):
        banded = float(jc.segment_cost(stiff, T, SPANS))
    with pytest.warns(ConditioningWarning):
        kkt = float(jc.segment_cost(stiff, T, SPANS, solver="kkt"))
    assert abs(banded - kkt) > 1e-8 * abs(banded)  # the warning is about a real disagreement
    assert stiffness(float(problem.w_g), SPANS, float(problem.duration), np.ones(N)) < 1e-3 * STIFFNESS_WARN
    # Below the threshold the solvers agree to 1e-16 times the ratio, with room.
    ratio = 1e-2 * STIFFNESS_WARN
    moderate = problem._replace(w_g=jnp.asarray(ratio / stiffness(1.0, SPANS, float(problem.duration), np.ones(N))))
    a, b = (float(jc.segment_cost(moderate, T, SPANS, solver=s)) for s in ("banded", "kkt"))
    assert abs(a - b) <= 1e-16 * ratio * 100 * abs(a)


def test_waypoints_must_be_3d(problem):
    flat = problem._replace(waypoints=problem.waypoints[:, :2])
    with pytest.raises(jc.InputError, match=r"problem.waypoints must have shape \(N, 3\)"):
        jc.segment_cost(flat, jc.durations(problem), SPANS)
    with pytest.raises(jc.InputError, match=r"problem.waypoints must have shape \(N, 3\)"):
        jc.min_jerk_spline(flat, SPANS)


def test_durations_of_the_wrong_length_are_refused(problem):
    with pytest.raises(jc.InputError, match=r"durations must have shape \(5,\)"):
        jc.segment_cost(problem, np.ones(N), SPANS)


def test_on_failure_must_be_raise_or_nan(problem):
    with pytest.raises(jc.InputError, match="on_failure must be one of"):
        jc.min_jerk_spline(problem, SPANS, on_failure="ignore")


def test_weights_must_be_finite_and_not_negative(problem):
    with pytest.raises(jc.InputError, match="problem.weights"):
        jc.segment_cost(problem._replace(weights=problem.weights.at[1].set(-1.0)), jc.durations(problem), SPANS)
