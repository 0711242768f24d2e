"""Wrong arguments at the public entry points give an InputError that names the argument (issue 16),
never a wrong number or an error from deep inside JAX."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxcalli as jc

PTS = np.array([[0.0, 0.0, 0.05], [0.0, 0.0, -0.005], [0.3, 0.1, -0.005], [0.3, 0.1, 0.05]])
T = np.array([0.0, 1.5, 5.0, 6.5])
PROBLEM, SPANS = jc.make_problem(PTS, T)
DURATIONS = np.diff(T)

CASES = {
    "spans given where an option was meant": (lambda: jc.segment_cost_grad(PROBLEM, DURATIONS, 2), "spans"),
    "a method name in the spans slot": (lambda: jc.segment_cost_grad(PROBLEM, DURATIONS, "ad"), "spans"),
    "too few spans for min_jerk_spline": (lambda: jc.min_jerk_spline(PROBLEM, 3), "spans"),
    "times passed as durations": (lambda: jc.segment_cost(PROBLEM, T, SPANS), "durations"),
    "negative durations": (lambda: jc.segment_cost(PROBLEM, -DURATIONS, SPANS), "durations"),
    "an unknown gradient": (lambda: jc.segment_cost_grad(PROBLEM, DURATIONS, SPANS, gradient="fd"), "gradient"),
    "a dict for the timing options": (lambda: jc.resegment(PROBLEM, SPANS, {"mode": "free"}), "options"),
    "not a problem in plan_batch": (lambda: jc.plan_batch([PTS]), "problems[0]"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_wrong_arguments_name_themselves(name):
    call, argument = CASES[name]
    with pytest.raises(jc.InputError, match=argument.replace("[", r"\[").replace("]", r"\]")):
        call()


@settings(max_examples=25, deadline=None, derandomize=True, database=None)
@given(st.one_of(st.integers(-3, 3), st.floats(allow_nan=True), st.text(max_size=3), st.booleans(), st.none().map(lambda _: 2.5)))
def test_any_bad_span_count_is_refused_by_name(spans):
    with pytest.raises(jc.InputError, match="spans"):
        jc.segment_cost(PROBLEM, DURATIONS, spans)


@settings(max_examples=25, deadline=None, derandomize=True, database=None)
@given(st.integers(0, 6).filter(lambda n: n != 3))
def test_durations_of_the_wrong_length_are_refused_by_name(n):
    with pytest.raises(jc.InputError, match="durations must have shape"):
        jc.segment_cost(PROBLEM, np.ones(n), SPANS)


def test_make_problems_pairs_are_accepted_by_plan_batch_and_traced_durations_still_work():
    plans = jc.plan_batch([jc.make_problem(PTS, T)], resegment=False)
    direct = jc.min_jerk_spline(PROBLEM, SPANS)
    np.testing.assert_allclose(
        np.asarray(plans[0].solution.spline.control_points), np.asarray(direct.spline.control_points), atol=1e-10
    )
    g = jax.grad(lambda d: jc.segment_cost(PROBLEM, d, SPANS))(jnp.asarray(DURATIONS))  # traced: shape checked only
    np.testing.assert_allclose(np.asarray(g), np.asarray(jc.segment_cost_grad(PROBLEM, DURATIONS, SPANS)), rtol=1e-6)
