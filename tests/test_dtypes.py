"""Integer, list and float32 inputs (issue 23, item 1): every public numeric function promotes them to
float64 once, at its entry, and returns what the float64 call returns (bit for bit: the data are
small integers, exact in every dtype), or refuses a non-real dtype by name."""

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxcalli as jc
from jaxcalli import objective, timing

N = 5
SPANS = 8

durations_st = st.lists(st.integers(1, 3), min_size=N - 1, max_size=N - 1)
points_st = st.lists(st.lists(st.integers(-3, 3), min_size=3, max_size=3), min_size=N, max_size=N)
FORMS = {
    "int": lambda a: np.asarray(a, np.int64),
    "int32": lambda a: np.asarray(a, np.int32),
    "list": lambda a: np.asarray(a).tolist(),
    "float32": lambda a: np.asarray(a, np.float32),
    "jax int": lambda a: jnp.asarray(np.asarray(a, np.int64)),
    "jax float32": lambda a: jnp.asarray(np.asarray(a, np.float32)),
}
EXAMPLES = settings(max_examples=4, deadline=None)


def _times(T) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(T)])


def _problems(points, T, form):
    """``(float64 problem, the same problem with every field in ``form``)``."""
    exact = jc.MinJerkProblem(
        np.asarray(points, np.float64), np.asarray(_times(T), np.float64), np.ones(N), np.asarray(1e-3, np.float64)
    )
    f64 = jc.MinJerkProblem(*(jnp.asarray(a) for a in exact))
    cast = FORMS[form]
    other = jc.MinJerkProblem(cast(points), cast(_times(T)), cast(np.ones(N, np.int64)), exact.w_g)
    return f64, other


@pytest.mark.parametrize("form", FORMS)
@EXAMPLES
@given(points=points_st, T=durations_st)
def test_the_re_segmentation_cost_and_its_gradient(form, points, T):
    f64, other = _problems(points, T, form)
    T64 = np.asarray(T, np.float64)
    reference = timing.segment_cost(f64, T64, SPANS)
    cast = FORMS[form]
    np.testing.assert_array_equal(timing.segment_cost(f64, cast(T), SPANS), reference)
    np.testing.assert_array_equal(timing.segment_cost(other, T64, SPANS), reference)
    np.testing.assert_array_equal(
        timing.segment_cost(f64, cast(T), SPANS, solver="kkt"), timing.segment_cost(f64, T64, SPANS, solver="kkt")
    )
    grad = timing.segment_cost_grad(f64, T64, SPANS)
    np.testing.assert_array_equal(timing.segment_cost_grad(other, cast(T), SPANS), grad)
    np.testing.assert_array_equal(timing.durations(other), timing.durations(f64))
    np.testing.assert_array_equal(timing.with_durations(f64, cast(T)).times, f64.times)
    assert timing.with_durations(f64, cast(T)).times.dtype == jnp.float64


@pytest.mark.parametrize("form", FORMS)
@EXAMPLES
@given(points=points_st, T=durations_st)
def test_the_spline_and_its_qp(form, points, T):
    f64, other = _problems(points, T, form)
    for solver in ("banded", "kkt"):
        reference = jc.min_jerk_spline(f64, SPANS, solver=solver)
        got = jc.min_jerk_spline(other, SPANS, solver=solver)
        np.testing.assert_array_equal(got.spline.control_points, reference.spline.control_points)
        assert got.spline.control_points.dtype == jnp.float64
    for a, b in zip(jc.qp_data(other, SPANS), jc.qp_data(f64, SPANS)):
        np.testing.assert_array_equal(a, b)
    cast = FORMS[form]
    spline = jc.Spline(cast(np.asarray(points)[[0] * 3 + list(range(N)) + [N - 1] * 6][: SPANS + 3]), cast(sum(T)))
    exact = jc.Spline(jnp.asarray(spline.control_points, jnp.float64), jnp.asarray(float(sum(T))))
    np.testing.assert_array_equal(spline(cast(list(range(sum(T) + 1)))), exact(np.arange(sum(T) + 1.0)))


@pytest.mark.parametrize("form", FORMS)
@EXAMPLES
@given(points=points_st, T=durations_st)
def test_the_host_entry_points(form, points, T):
    cast = FORMS[form]
    problem, spans = jc.make_problem(cast(points), cast(_times(T)), cast(np.ones(N, np.int64)), w_g=1)
    reference, _ = jc.make_problem(np.asarray(points, np.float64), _times(T).astype(np.float64), w_g=1.0)
    for a, b in zip(problem, reference):
        assert a.dtype == jnp.float64
        np.testing.assert_array_equal(a, b)
    got = jc.solve_min_jerk(cast(points), cast(_times(T)), spans=SPANS)
    want = jc.solve_min_jerk(np.asarray(points, np.float64), _times(T).astype(np.float64), spans=SPANS)
    np.testing.assert_array_equal(got.spline.control_points, want.spline.control_points)


def test_integer_times_on_the_banded_path_give_the_float_numbers():
    """The issue's case: integer durations gave 1.356 (floats: 1.098e-4) and forward FD -1.36e6."""
    rng = np.random.default_rng(0)
    wp = np.c_[rng.uniform(0, 1, (8, 2)), np.zeros(8)]
    Ti = np.array([1, 2, 2, 1, 2, 1, 2])
    problem, spans = jc.make_problem(wp, _times(Ti).astype(float))
    f = jc.segment_cost(problem, Ti.astype(float), spans)
    assert jc.segment_cost(problem, Ti, spans) == f
    ad = jc.segment_cost_grad(problem, Ti.astype(float), spans)
    np.testing.assert_array_equal(
        jc.segment_cost_grad(problem, Ti, spans, gradient="forward"),
        jc.segment_cost_grad(problem, Ti.astype(float), spans, gradient="forward"),
    )
    raw = jc.MinJerkProblem(jnp.asarray(wp), jnp.asarray(_times(Ti)), jnp.ones(8), jnp.asarray(jc.DEFAULT_W_G))
    for solver in ("banded", "kkt", "elimination"):
        np.testing.assert_allclose(jc.min_jerk_spline(raw, spans, solver=solver).value, f, rtol=1e-9)
    assert np.all(np.isfinite(ad))


@pytest.mark.parametrize("bad", [np.array([1 + 1j, 2, 2, 1]), np.array(["1", "2", "2", "1"]), [object()] * 4])
def test_non_real_durations_are_refused_by_name(bad):
    problem, spans = jc.make_problem(np.zeros((N, 3)) + np.arange(N)[:, None], np.arange(N, dtype=float))
    with pytest.raises(jc.InputError, match="durations"):
        jc.segment_cost(problem, bad, spans)


def test_a_problem_that_is_not_a_min_jerk_problem_is_refused():
    with pytest.raises(jc.InputError, match="problem must be a jaxcalli.MinJerkProblem"):
        jc.segment_cost((np.zeros((3, 3)), np.arange(3.0), np.ones(3), 1e-3), np.ones(2), 4)
    with pytest.raises(jc.InputError, match=r"problem.times must be real"):
        objective.qp_data(jc.MinJerkProblem(np.zeros((3, 3)), np.array(["0", "1", "2"]), np.ones(3), 1e-3), 4)
