"""The predicted-tracking-error term of the re-timing (issue 22, item 2): value and gradient."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxcalli.objective import MinJerkProblem
from jaxcalli.spline import evaluate_numpy
from jaxcalli.timing.cost import segment_cost_for
from jaxcalli.timing.tracking import TIP_SWING, pen_down_segments, predicted_tip_error, tracking_cost

jax.config.update("jax_enable_x64", True)


def _problem():
    t = np.linspace(0.0, 6.0, 13)
    pts = np.column_stack([0.1 * np.sin(t), 0.05 * t, np.where((t > 1) & (t < 5), -0.01, 0.05)])
    return MinJerkProblem(jnp.asarray(pts), jnp.asarray(t), jnp.ones(13), jnp.asarray(1e-4)), (t > 1) & (t < 5)


def test_value_is_the_integral_of_the_tip_swing_over_pen_down_segments():
    problem, down = _problem()
    spans = 12
    be = segment_cost_for(problem, spans)
    T = jnp.diff(problem.times)
    x = be.solve(T).x
    seg = pen_down_segments(down)
    p = float(predicted_tip_error(x, problem.times, spans, seg, samples=64))
    # independent reference: the spline's acceleration on a fine grid (NumPy evaluator), trapezoid
    total = 0.0
    times = np.asarray(problem.times)
    for i in np.flatnonzero(np.asarray(seg)):
        tt = np.linspace(times[i], times[i + 1], 2001)
        a = evaluate_numpy(np.asarray(x), float(times[-1]), tt, order=2)
        total += np.trapezoid(np.sum(a[:, :2] ** 2, axis=1), tt)
    assert p == pytest.approx(TIP_SWING**2 * total, rel=1e-4)
    assert p > 0


def test_gradient_in_the_durations_matches_central_differences():
    problem, down = _problem()
    spans = 12
    be = segment_cost_for(problem, spans)
    seg = pen_down_segments(down)
    T = jnp.diff(problem.times)

    cost = jax.jit(lambda T: tracking_cost(be, T, seg, 10.0, spans))
    g = np.asarray(jax.jit(jax.grad(lambda T: tracking_cost(be, T, seg, 10.0, spans)))(T))
    h = 1e-6
    for i in (2, 4, 7, 10):
        e = np.zeros(T.shape[0])
        e[i] = h
        fd = (float(cost(T + e)) - float(cost(T - e))) / (2 * h)
        assert g[i] == pytest.approx(fd, rel=1e-5, abs=1e-10)
    assert float(cost(T)) > float(be.cost(T))  # the term adds a positive amount
