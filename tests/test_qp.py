"""Objective and equality-constrained solves against scipy, proxsuite and finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import qpsolvers
from scipy.interpolate import BSpline

import jaxcalli as jc
from jaxcalli.objective import boundary_indices, min_jerk_objective, qp_data
from jaxcalli.qp import elimination, kkt
from jaxcalli.qp.banded import spline_tables
from jaxcalli.qp.bounded_band import kkt_residual
from jaxcalli.spline import Spline, knot_vector


def random_problem(n_waypoints=9, seed=0, w_g=1e-3, spans=None):
    rng = np.random.default_rng(seed)
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.4, 1.5, n_waypoints - 1))])
    waypoints = rng.normal(scale=0.3, size=(n_waypoints, 3))
    weights = rng.uniform(0.5, 2.0, n_waypoints)
    return jc.make_problem(waypoints, times, weights, w_g=w_g, spans=spans)


def scipy_objective(control_points, problem, spans):
    """J by scipy evaluation and Gauss-Legendre quadrature of the jerk (independent of G and H)."""
    T = float(problem.duration)
    spline = BSpline(np.asarray(knot_vector(spans, T)), control_points, 3)
    edges = np.linspace(0, T, spans + 1)
    nodes, weights = np.polynomial.legendre.leggauss(2)
    tq = np.concatenate([(a + b) / 2 + (b - a) / 2 * nodes for a, b in zip(edges[:-1], edges[1:])])
    wq = np.concatenate([(b - a) / 2 * weights for a, b in zip(edges[:-1], edges[1:])])
    jerk = np.sum(wq[:, None] * spline(tq, nu=3) ** 2)
    residual = spline(np.asarray(problem.times)) - np.asarray(problem.waypoints)
    return float(problem.w_g) * jerk + np.sum(np.asarray(problem.weights)[:, None] * residual**2)


def test_qp_data_value_equals_the_objective_by_quadrature():
    problem, spans = random_problem()
    data = qp_data(problem, spans)
    x = np.random.default_rng(5).normal(size=(spans + 3, 3))
    np.testing.assert_allclose(kkt.qp_value(data, jnp.asarray(x)), scipy_objective(x, problem, spans), rtol=1e-12)
    np.testing.assert_allclose(
        min_jerk_objective(Spline(jnp.asarray(x), problem.duration), problem), scipy_objective(x, problem, spans), rtol=1e-12
    )


@pytest.mark.parametrize("n_waypoints,spans", [(2, 4), (5, None), (12, 60)])
def test_kkt_and_elimination_agree(n_waypoints, spans):
    problem, spans = random_problem(n_waypoints, seed=n_waypoints, spans=spans)
    data = qp_data(problem, spans)
    a = kkt.solve_kkt(data)
    b = elimination.solve_elimination(data, spans)
    np.testing.assert_allclose(a.x, b.x, atol=1e-10)
    np.testing.assert_allclose(a.multipliers, b.multipliers, atol=1e-10 * np.abs(a.multipliers).max())
    np.testing.assert_allclose(a.value, b.value, rtol=1e-10)
    for sol in (a, b):
        residual = kkt_residual(problem, spline_tables(spans), None, None, sol)
        assert np.abs(residual.stationarity).max() < 1e-9 * np.abs(data.P).max()
        assert np.abs(residual.feasibility).max() < 1e-12


def test_solution_matches_proxsuite_through_qpsolvers():
    problem, spans = random_problem(10, seed=3)
    data = qp_data(problem, spans)
    ours = np.asarray(kkt.solve_kkt(data).x)
    for axis in range(3):
        x = qpsolvers.solve_qp(
            np.asarray(data.P),
            np.asarray(data.q[:, axis]),
            A=np.asarray(data.A),
            b=np.asarray(data.b[:, axis]),
            solver="proxqp",
            eps_abs=1e-12,
            eps_rel=0.0,
        )
        assert x is not None
        np.testing.assert_allclose(ours[:, axis], x, atol=1e-8)


def test_solution_is_at_rest_at_both_ends_and_starts_and_ends_on_the_waypoints():
    problem, spans = random_problem(6, seed=11)
    solution = jc.min_jerk_spline(problem, spans)
    c = np.asarray(solution.spline.control_points)
    T = float(problem.duration)
    spline = BSpline(np.asarray(knot_vector(spans, T)), c, 3)
    for t, d in ((0.0, problem.waypoints[0]), (T, problem.waypoints[-1])):
        np.testing.assert_allclose(spline(t), d, atol=1e-12)
        np.testing.assert_allclose(spline(t, nu=1), 0.0, atol=1e-10)
        np.testing.assert_allclose(spline(t, nu=2), 0.0, atol=1e-9)


def test_optimum_is_a_minimum_of_the_independent_objective():
    problem, spans = random_problem(7, seed=2)
    c = np.asarray(jc.min_jerk_spline(problem, spans).spline.control_points)
    best = scipy_objective(c, problem, spans)
    rng = np.random.default_rng(0)
    _, free = boundary_indices(spans)
    for _ in range(5):
        perturbed = c.copy()
        perturbed[list(free)] += 1e-4 * rng.normal(size=(len(free), 3))
        assert scipy_objective(perturbed, problem, spans) > best


def central_difference(f, x, direction):
    h = np.sqrt(np.finfo(np.float64).eps) * max(1.0, float(np.abs(x).max()))
    return (f(x + h * direction) - f(x - h * direction)) / (2 * h)


@pytest.mark.parametrize("method", ["kkt", "elimination"])
def test_gradient_of_the_optimal_value_wrt_times(method):
    """jax.grad through the solve vs central differences and vs the envelope theorem."""
    problem, spans = random_problem(8, seed=4)

    def value(times):
        return jc.min_jerk_spline(problem._replace(times=times), spans, method).value

    grad = np.asarray(jax.grad(value)(problem.times))
    rng = np.random.default_rng(1)
    for _ in range(3):
        direction = np.zeros(8)
        direction[1:] = rng.normal(size=7)  # times[0] stays 0
        direction /= np.linalg.norm(direction)
        fd = central_difference(lambda t: float(value(jnp.asarray(t))), np.asarray(problem.times), direction)
        np.testing.assert_allclose(grad @ direction, fd, rtol=1e-6, atol=1e-10)

    # Envelope theorem: dJ*/dtheta = partial L / partial theta at the optimum, x and y held fixed.
    data = qp_data(problem, spans)
    sol = kkt.solve_kkt(data)

    def lagrangian(times):
        d = qp_data(problem._replace(times=times), spans)
        return kkt.qp_value(d, sol.x) + jnp.sum(sol.multipliers * (d.A @ sol.x - d.b))

    envelope = np.asarray(jax.grad(lagrangian)(problem.times))
    np.testing.assert_allclose(grad, envelope, rtol=1e-9, atol=1e-9 * np.abs(envelope).max())


def test_gradient_wrt_waypoints_and_w_g():
    problem, spans = random_problem(5, seed=8)

    def value(waypoints, w_g):
        return jc.min_jerk_spline(problem._replace(waypoints=waypoints, w_g=w_g), spans).value

    gp, gw = jax.grad(value, argnums=(0, 1))(problem.waypoints, problem.w_g)
    direction = np.random.default_rng(2).normal(size=problem.waypoints.shape)
    fd = central_difference(lambda p: float(value(jnp.asarray(p), problem.w_g)), np.asarray(problem.waypoints), direction)
    np.testing.assert_allclose(np.sum(gp * direction), fd, rtol=1e-6)
    # dJ*/dw_g is the jerk integral at the optimum (envelope theorem).
    np.testing.assert_allclose(gw, jc.min_jerk_spline(problem, spans).jerk_cost, rtol=1e-9)


def test_vmap_over_a_batch_equals_a_loop():
    problems = [random_problem(6, seed=s, spans=12)[0] for s in range(3)]
    batch = jax.tree.map(lambda *xs: jnp.stack(xs), *problems)
    batched = jax.vmap(lambda p: jc.min_jerk_spline(p, 12))(batch)
    for i, p in enumerate(problems):
        one = jc.min_jerk_spline(p, 12)
        np.testing.assert_allclose(batched.spline.control_points[i], one.spline.control_points, atol=1e-12)
        np.testing.assert_allclose(batched.value[i], one.value, rtol=1e-12)


@pytest.mark.parametrize("solver", ["kkt", "elimination", "banded", "interior", "proxsuite"])
def test_every_registered_solver_meets_the_optimality_conditions(solver):
    """One protocol: each solver of the registry, through qp.solve, with bounds where it takes them;
    the one KKT residual (qp.bounded_band.kkt_residual) is zero to rounding for all of them."""
    from jaxcalli.bounds import BoundSpec
    from jaxcalli.qp import REGISTRY, band_rows, solve

    problem, spans = random_problem(12, seed=5, spans=10)
    bounded = REGISTRY[solver].takes_bounds
    box = BoundSpec(max_accel=0.6 * _peak_accel(problem, spans)).bounds() if bounded else None
    sol = solve(problem, spans, solver=solver, bounds=box)
    residual = kkt_residual(problem, spline_tables(spans), box, band_rows(spans) if bounded else None, sol)
    scale = float(np.abs(np.asarray(qp_data(problem, spans).q)).max())
    assert np.all(np.asarray(sol.status) == int(jc.Status.SOLVED))
    assert float(np.max(residual.stationarity)) <= 1e-9 * scale
    assert float(np.max(residual.feasibility)) <= 1e-9
    assert float(np.max(residual.complementarity)) <= 1e-9 * scale
    if bounded:
        assert int(np.count_nonzero(np.asarray(sol.active))) > 0  # the bound is active: a real bounded test


def _peak_accel(problem, spans):
    from jaxcalli.spline import Spline, evaluate

    x = jc.qp.solve(problem, spans, solver="banded").x
    t = np.linspace(0.0, float(problem.duration), 400)
    return float(np.abs(np.asarray(evaluate(Spline(x, problem.duration), t, order=2))[:, :2]).max())  # max_accel bounds x and y
