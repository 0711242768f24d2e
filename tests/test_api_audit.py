"""A property-test audit of the public numeric API (issue 23, item 6, a first part): wrong shapes,
values and keyword mix-ups, drawn by hypothesis, each raise an ``InputError`` naming the argument.

Covered: ``make_problem``, ``solve_min_jerk``, ``min_jerk_spline``, ``segment_cost``,
``segment_cost_grad``, ``resegment``. Dtypes (ints, lists, float32): ``tests/test_dtypes.py``."""

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxcalli as jc

N = 5
SPANS = 8
AUDIT = settings(max_examples=8, deadline=None)


@pytest.fixture(scope="module")
def problem():
    p = np.c_[np.linspace(0, 1, N), np.linspace(0, 0.5, N) ** 2, np.zeros(N)]
    return jc.make_problem(p, np.arange(N, dtype=float), spans=SPANS)[0]


@AUDIT
@given(length=st.integers(0, 9).filter(lambda k: k != N - 1), extra=st.booleans())
def test_durations_of_a_wrong_shape(problem, length, extra):
    T = np.ones((length, 2) if extra else (length,))
    for fn in (jc.segment_cost, jc.segment_cost_grad):
        with pytest.raises(jc.InputError, match=r"^durations must have shape \(4,\)"):
            fn(problem, T, SPANS)


@AUDIT
@given(width=st.sampled_from([1, 2, 4, 6]))
def test_waypoints_of_a_wrong_width(problem, width):
    wide = problem._replace(waypoints=jnp.zeros((N, width)))
    with pytest.raises(jc.InputError, match=r"problem.waypoints must have shape \(N, 3\)"):
        jc.segment_cost(wide, jc.durations(problem), SPANS)
    with pytest.raises(jc.InputError, match=r"problem.waypoints must have shape \(N, 3\)"):
        jc.min_jerk_spline(wide, SPANS)
    with pytest.raises(jc.InputError, match=r"^waypoints must have shape \(N, 3\)"):
        jc.make_problem(np.zeros((N, width)), np.arange(N, dtype=float))


@AUDIT
@given(w_g=st.one_of(st.floats(max_value=0.0), st.just(float("nan")), st.just(float("inf"))))
def test_a_w_g_that_is_not_positive_and_finite(problem, w_g):
    with pytest.raises(jc.InputError, match="w_g"):
        jc.make_problem(np.asarray(problem.waypoints), np.asarray(problem.times), w_g=w_g)
    bad = problem._replace(w_g=jnp.asarray(w_g))
    for call in (
        lambda: jc.segment_cost(bad, jc.durations(problem), SPANS),
        lambda: jc.segment_cost_grad(bad, jc.durations(problem), SPANS),
        lambda: jc.min_jerk_spline(bad, SPANS),
        lambda: jc.resegment(bad, SPANS, jc.TimingOptions(max_iter=2)),
    ):
        with pytest.raises(jc.InputError, match="problem.w_g"):
            call()


@AUDIT
@given(
    keyword=st.sampled_from(["gradient", "mode", "fd", "solver"]),
    value=st.one_of(st.sampled_from(["Central", "fixd", "python", "band", "", "AD"]), st.integers(), st.none()),
)
def test_a_keyword_given_a_wrong_value(problem, keyword, value):
    if keyword == "solver" and value is None:
        value = "none"
    with pytest.raises(jc.InputError, match=keyword):
        jc.segment_cost_grad(problem, jc.durations(problem), SPANS, **{keyword: value})


@AUDIT
@given(on_failure=st.one_of(st.text(max_size=6).filter(lambda s: s not in ("raise", "nan")), st.integers()))
def test_on_failure_given_a_wrong_value(problem, on_failure):
    with pytest.raises(jc.InputError, match="on_failure"):
        jc.min_jerk_spline(problem, SPANS, on_failure=on_failure)


@AUDIT
@given(k=st.integers(0, N - 2), value=st.sampled_from([-1.0, 0.0, float("nan"), float("inf"), -1e-9]))
def test_a_bad_duration_anywhere(problem, k, value):
    T = np.ones(N - 1)
    T[k] = value
    with pytest.raises(jc.InputError, match=rf"durations must be finite and > 0 \(seconds\): segment {k}"):
        jc.segment_cost(problem, T, SPANS)
    with pytest.raises(jc.InputError, match=rf"durations of problem.times must be finite and > 0.*segment {k}"):
        jc.resegment(jc.with_durations(problem, T), SPANS, jc.TimingOptions(max_iter=2))
