"""The tracking term inside the minimum-jerk QP (issue 22, item 2): value, QP solution, gradient.

``f_w(T) = min_x J(x, T) + w P(x, T)`` (:mod:`jaxcalli.qp.tip`): ``P`` against a NumPy integral, the
band and interior-point solutions against dense references (NumPy, proxsuite), the envelope gradient
against AD through the solve and central differences. Small problems (13 and 9 waypoints).
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxcalli import planner, timing
from jaxcalli.bounds import BoundSpec
from jaxcalli.errors import InputError
from jaxcalli.objective import MinJerkProblem
from jaxcalli.qp import banded, get_solver
from jaxcalli.qp.band_rows import band_rows, dense_rows, scaled_bounds
from jaxcalli.qp.bounded_band import kkt_residual
from jaxcalli.qp.tip import TIP_SWING, Tracking, tip_error
from jaxcalli.spline import evaluate_numpy
from jaxcalli.status import Status
from jaxcalli.timing import lbfgs
from jaxcalli.timing.cost import SegmentCost, segment_cost_for, split_bounds
from jaxcalli.timing.tracking import pen_down_segments

jax.config.update("jax_enable_x64", True)

W = 30.0


def _problem():
    t = np.linspace(0.0, 6.0, 13)
    pts = np.column_stack([0.1 * np.sin(t), 0.05 * t, np.where((t > 1) & (t < 5), -0.01, 0.05)])
    return MinJerkProblem(jnp.asarray(pts), jnp.asarray(t), jnp.ones(13), jnp.asarray(1e-4)), (t > 1) & (t < 5)


@pytest.fixture(scope="module")
def small():
    rng = np.random.default_rng(0)
    n = 9
    p = np.cumsum(rng.normal(scale=0.1, size=(n, 3)), axis=0)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 1.5, n - 1))])
    problem, spans = planner.make_problem(p, t, rng.uniform(0.5, 2.0, n))
    down = np.ones(n, bool)
    down[[0, n // 2, n - 1]] = False
    return problem, spans, pen_down_segments(down)


def test_value_is_the_integral_of_the_tip_swing_over_pen_down_segments():
    problem, down = _problem()
    spans = 12
    be = segment_cost_for(problem, spans)
    seg = pen_down_segments(down)
    x, p = jax.jit(lambda T: (lambda x: (x, tip_error(x, problem.times, be.tables, seg)))(be.solve(T).x))(jnp.diff(problem.times))
    p = float(p)
    total = 0.0  # independent reference: the spline's acceleration on a fine grid (NumPy evaluator), trapezoid
    times = np.asarray(problem.times)
    for i in np.flatnonzero(np.asarray(seg)):
        tt = np.linspace(times[i], times[i + 1], 2001)
        a = evaluate_numpy(np.asarray(x), float(times[-1]), tt, order=2)
        total += np.trapezoid(np.sum(a[:, :2] ** 2, axis=1), tt)
    assert p == pytest.approx(TIP_SWING**2 * total, rel=1e-6) and p > 0  # exact: no quadrature


def _dense_qp(problem, spans, term):
    """Per axis the dense Hessian and linear term of ``J + w P`` (``jax.hessian`` of the sum of squares)."""
    tables = banded.spline_tables(spans)
    n = spans + 3
    f = lambda x: banded.objective_at(problem, tables, x, term)
    x0 = jnp.zeros((n, 3))
    H, g = jax.jit(lambda v: (jax.hessian(lambda u: f(u.reshape(n, 3)))(v), jax.grad(f)(v.reshape(n, 3))))(x0.ravel())
    H, g = np.asarray(H).reshape(n, 3, n, 3), np.asarray(g)
    return [H[:, a, :, a] for a in range(3)], g, np.abs(H[:, 0, :, 1]).max() + np.abs(H[:, 0, :, 2]).max()


def test_band_solution_is_the_dense_qps_and_z_keeps_the_minimum_jerk_hessian(small):
    problem, spans, seg = small
    term = Tracking(seg, jnp.asarray(W))
    Hs, g, coupling = _dense_qp(problem, spans, term)
    assert coupling == 0.0  # the axes stay uncoupled
    tables = banded.spline_tables(spans)
    qp = get_solver("banded", spans)
    sol, plain, r, values = jax.jit(
        lambda p: (
            lambda s, s0: (
                s,
                s0,
                kkt_residual(p, tables, None, None, s, term),
                [banded.objective_at(p, tables, v.x, term) for v in (s, s0)],
            )
        )(qp.solve(p, tables, tracking=term), qp.solve(p, tables))
    )(problem)
    n, free = spans + 3, np.arange(3, spans)
    fixed = np.r_[0:3, n - 3 : n]
    for a in range(3):  # NumPy reference on the free control points
        xf = np.asarray(sol.x)[fixed, a]
        ref = np.linalg.solve(Hs[a][np.ix_(free, free)], -(g[free, a] + Hs[a][np.ix_(free, fixed)] @ xf))
        np.testing.assert_allclose(np.asarray(sol.x)[free, a], ref, rtol=0, atol=1e-10 * np.abs(ref).max())
    Hz, _, _ = _dense_qp(problem, spans, None)
    np.testing.assert_allclose(Hs[2], Hz[2], rtol=1e-13, atol=1e-13 * np.abs(Hz[2]).max())  # z: no term
    assert np.abs(Hs[0] - Hz[0]).max() > 1e-3 * np.abs(Hz[0]).max()  # x: the term is in
    assert np.abs(np.asarray(sol.x[:, :2] - plain.x[:, :2])).max() > 1e-3  # x, y trade jerk for the term
    assert float(jnp.max(r.stationarity)) <= 1e-12 * float(jnp.abs(sol.x).max())
    assert float(sol.value) == pytest.approx(float(values[0]), rel=1e-9) and float(values[0]) < float(values[1])


def test_interior_point_with_the_term_matches_proxsuite(small):
    proxsuite = pytest.importorskip("proxsuite")
    problem, spans, seg = small
    term = Tracking(seg, jnp.asarray(W))
    spec = BoundSpec(max_accel=0.25, max_accel_z=0.25)
    box, velocity = split_bounds(spec)
    rows = band_rows(spans, velocity)
    tables = banded.spline_tables(spans)
    sol = jax.jit(lambda p: get_solver("interior", spans, True).solve(p, tables, box, rows, tracking=term))(problem)
    assert int(jnp.max(sol.status)) == int(Status.SOLVED) and int(jnp.sum(sol.active != 0)) > 0  # solved, bounds active
    Hs, g, _ = _dense_qp(problem, spans, term)
    n = spans + 3
    C = dense_rows(rows, n)
    lo, hi, _ = (np.asarray(a) for a in scaled_bounds(box, rows, tables.spans, problem.duration))
    fixed = np.r_[0:3, n - 3 : n]
    A = np.eye(n)[fixed]
    for a in range(3):
        b = np.asarray(banded.banded_qp(problem, tables).x_pinned)[fixed, a]
        ref = proxsuite.proxqp.dense.solve(Hs[a], g[:, a], A, b, C, lo[:, a], hi[:, a], eps_abs=1e-12)
        np.testing.assert_allclose(np.asarray(sol.x)[:, a], ref.x, rtol=0, atol=1e-8 * np.abs(ref.x).max())


def test_envelope_gradient_matches_ad_through_the_solve_and_central_differences(small):
    problem, spans, seg = small
    be = dataclasses.replace(segment_cost_for(problem, spans), segments=seg, tracking_weight=W)
    T = jnp.diff(problem.times)
    envelope = jax.jit(jax.vmap(lambda T_: lbfgs.objective(be, timing.TimingOptions(gradient="envelope"))(T_, jnp.ones_like(T_))))
    g_ad = jax.jit(jax.grad(lambda T_: be.objective(T_, be.solve(T_))))(T)
    h = 1e-5
    E = h * np.eye(T.shape[0])
    F, g = envelope(jnp.concatenate([T[None], T[None] + E, T[None] - E]))  # one program: value and gradient
    F, g_env, S = np.asarray(F), np.asarray(g[0]), T.shape[0]
    fd = (F[1 : S + 1] - F[S + 1 :]) / (2 * h)
    scale = np.abs(fd).max()
    plain = jax.jit(segment_cost_for(problem, spans).cost)(T)
    assert F[0] > float(plain)  # the term is in
    np.testing.assert_allclose(np.asarray(g_env), fd, rtol=0, atol=1e-7 * scale)
    np.testing.assert_allclose(np.asarray(g_env), np.asarray(g_ad), rtol=0, atol=1e-10 * scale)


def test_bounded_envelope_gradient_with_the_term_matches_central_differences(small):
    problem, spans, seg = small
    box, velocity = split_bounds(BoundSpec(max_accel=0.25, max_accel_z=0.25))
    be = SegmentCost(
        problem, banded.spline_tables(spans), get_solver("interior", spans, True), box, band_rows(spans, velocity), seg, W
    )
    T = jnp.diff(problem.times)
    value_and_grad = jax.jit(jax.vmap(lambda T_: lbfgs.objective(be, timing.TimingOptions())(T_, jnp.ones_like(T_))))
    h = 1e-6
    E = h * np.eye(T.shape[0])
    F, g = value_and_grad(jnp.concatenate([T[None], T[None] + E, T[None] - E]))  # one program: value and gradient
    F, S = np.asarray(F), T.shape[0]
    fd = (F[1 : S + 1] - F[S + 1 :]) / (2 * h)
    np.testing.assert_allclose(np.asarray(g[0]), fd, rtol=0, atol=1e-6 * np.abs(fd).max())


@pytest.mark.parametrize("solver", ["kkt", "elimination", "proxsuite"])
def test_solvers_without_the_term_refuse_it(small, solver):
    problem, spans, seg = small
    qp = get_solver(solver, spans, solver == "proxsuite")
    with pytest.raises(InputError, match="tracking term"):
        qp.solve(problem, banded.spline_tables(spans), tracking=Tracking(seg, jnp.asarray(W)))


def test_re_timing_with_a_dense_solver_and_the_term_raises_before_solving(small):
    problem, spans, seg = small
    o = timing.TimingOptions(tracking_weight=W, max_iter=3)
    down = np.ones(problem.times.shape[0], bool)  # the term needs pen-down flags: without them it is off
    with pytest.raises(InputError, match="solver 'kkt' does not take the tracking term"):
        timing.resegment(problem, spans, o, solver="kkt", pen_down=down)
    assert timing.resegment(problem, spans, o, solver="kkt").iterations <= 3  # no flags: f alone, which kkt solves
