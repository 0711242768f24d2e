"""The bounded QP: proxsuite in JAX vs plain proxsuite and quadprog, its derivatives, failure modes.

One problem shape (6 waypoints, 10 spans) is reused so that compilation happens once per transform.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import qpsolvers
from proxsuite import proxqp

from jaxcalli.bounds import BoundSpec
from jaxcalli.errors import InfeasibleError
from jaxcalli.objective import qp_data
from jaxcalli.planner import make_problem, min_jerk_spline
from jaxcalli.qp.bounded import envelope_grad
from jaxcalli.qp.box import BoxQP, solve_box_qp
from jaxcalli.qp.feasibility import check_feasible, shortest_feasible_duration
from jaxcalli.qp.proxsuite import DEFAULT_SOLVER
from jaxcalli.spline import acceleration_map
from jaxcalli.status import Status

SOLVED, MAX_ITER, INFEASIBLE = int(Status.SOLVED), int(Status.SOLVER_MAX_ITER), int(Status.INFEASIBLE)


def min_jerk_bounded(problem, bounds, spans, velocity=False, on_failure="raise"):
    return min_jerk_spline(problem, spans, "proxsuite", bounds, velocity, on_failure)


SPANS = 10


def _problem(duration=3.0, seed=1):
    rng = np.random.default_rng(seed)
    wp = np.cumsum(rng.normal(size=(6, 3)) * 0.3, axis=0)
    return make_problem(wp, np.linspace(0.0, duration, 6) ** 1.1 * duration**-0.1, spans=SPANS)[0]


PROBLEM = _problem()
SPEC = BoundSpec(max_accel=0.6, max_accel_z=0.5)
BOUNDS = SPEC.bounds()


def _full_qp_numpy(problem, bounds, axis):
    """The full (non-eliminated) QP of one axis in SI units: P, q, A, b, L rows, l, u."""
    data = qp_data(problem, SPANS)
    L = np.asarray(acceleration_map(SPANS, problem.duration))
    lo, hi = float(bounds.accel_lower[axis]), float(bounds.accel_upper[axis])
    arrays = (data.P, data.q[:, axis], data.A, data.b[:, axis], L, np.full(L.shape[0], lo), np.full(L.shape[0], hi))
    return tuple(np.array(a, dtype=np.float64) for a in arrays)  # writable copies (quadprog needs them)


def _directional_fd(fun, *inputs, eps=None):
    """Central difference of ``e -> fun(e)`` at 0 (a unit direction), step scaled to the inputs."""
    if eps is None:
        eps = math.sqrt(np.finfo(np.float64).eps) * max([1.0] + [float(jnp.max(jnp.abs(x))) for x in inputs])
    return jax.tree.map(lambda p, m: (p - m) / (2 * eps), fun(eps), fun(-eps))


def test_agrees_with_plain_proxsuite_and_quadprog():
    sol = min_jerk_bounded(PROBLEM, BOUNDS, SPANS)
    assert np.all(np.asarray(sol.status) == SOLVED)
    assert np.any(np.asarray(sol.active) != 0), "the test problem must have active bounds"
    s = np.asarray(sol.spline.control_points)
    for axis in range(3):
        P, q, A, b, L, lo, hi = _full_qp_numpy(PROBLEM, BOUNDS, axis)
        plain = proxqp.dense.QP(P.shape[0], A.shape[0], L.shape[0])
        plain.settings.eps_abs = 1e-12
        plain.init(P, q, A, b, L, lo, hi)
        plain.solve()
        assert plain.results.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
        np.testing.assert_allclose(s[:, axis], plain.results.x, atol=1e-8)
        other = qpsolvers.solve_qp(P, q, G=np.vstack([L, -L]), h=np.concatenate([hi, -lo]), A=A, b=b, solver="quadprog")
        np.testing.assert_allclose(s[:, axis], other, atol=1e-8)
        # multipliers of the rows (proxsuite's z) in SI units; rows 0 and m are fixed (dropped)
        np.testing.assert_allclose(np.asarray(sol.bound_multipliers[:, axis]), plain.results.z[1:-1], atol=1e-7)
    acc = np.asarray(jnp.asarray(acceleration_map(SPANS, PROBLEM.duration)) @ sol.spline.control_points)
    assert np.all(acc <= np.asarray(BOUNDS.accel_upper) + 1e-12) and np.all(acc >= np.asarray(BOUNDS.accel_lower) - 1e-12)


def test_no_active_bound_equals_the_closed_form():
    loose = BoundSpec(max_accel=100.0, max_accel_z=100.0).bounds()
    sol = min_jerk_bounded(PROBLEM, loose, SPANS)
    ref = min_jerk_spline(PROBLEM, SPANS)
    assert np.all(np.asarray(sol.active) == 0)
    np.testing.assert_allclose(sol.spline.control_points, ref.spline.control_points, atol=1e-12)
    np.testing.assert_allclose(sol.value, ref.value, rtol=1e-12)
    np.testing.assert_allclose(sol.multipliers, ref.multipliers, atol=1e-9)
    grad = jax.jit(jax.grad(lambda t: min_jerk_bounded(PROBLEM._replace(times=t), loose, SPANS).value))(PROBLEM.times)
    grad_ref = jax.jit(jax.grad(lambda t: min_jerk_spline(PROBLEM._replace(times=t), SPANS).value))(PROBLEM.times)
    np.testing.assert_allclose(grad, grad_ref, atol=1e-10)


def _solution_of(times, waypoints, bounds=BOUNDS):
    sol = min_jerk_bounded(PROBLEM._replace(times=times, waypoints=waypoints), bounds, SPANS)
    return sol.spline.control_points, sol.value


def test_jvp_grad_jacfwd_jacrev_match_finite_differences_and_envelope():
    rng = np.random.default_rng(7)
    t0, w0 = PROBLEM.times, PROBLEM.waypoints
    dt = jnp.asarray(np.r_[0.0, rng.normal(size=4), 0.0])  # interior times only
    dw = jnp.asarray(rng.normal(size=w0.shape))
    dt, dw = dt / jnp.linalg.norm(dt), dw / jnp.linalg.norm(dw)
    (_, _), (ds, dv) = jax.jit(lambda t, w: jax.jvp(_solution_of, (t, w), (dt, dw)))(t0, w0)
    fd_s, fd_v = _directional_fd(lambda e: _solution_of(t0 + e * dt, w0 + e * dw), t0, w0)
    assert float(jnp.max(jnp.abs(ds - fd_s))) <= 1e-6 * float(jnp.max(jnp.abs(ds)))
    assert abs(float(dv - fd_v)) <= 1e-6 * abs(float(dv))
    # grad of the value (times, waypoints, bounds) by AD, against the JVP and the envelope formula
    g_t, g_w, g_b = jax.jit(jax.grad(lambda t, w, b: _solution_of(t, w, b)[1], argnums=(0, 1, 2)))(t0, w0, BOUNDS)
    np.testing.assert_allclose(jnp.vdot(g_t, dt) + jnp.vdot(g_w, dw), dv, rtol=1e-10)
    value, (g_problem, g_bounds) = envelope_grad(PROBLEM, BOUNDS, SPANS)
    np.testing.assert_allclose(value, _solution_of(t0, w0)[1], rtol=1e-12)
    for ad, env in (
        (g_t, g_problem.times),
        (g_w, g_problem.waypoints),
        (g_b.accel_upper, g_bounds.accel_upper),
        (g_b.accel_lower, g_bounds.accel_lower),
    ):
        np.testing.assert_allclose(env, ad, rtol=1e-9, atol=1e-9 * float(jnp.max(jnp.abs(ad))))
    assert float(jnp.max(jnp.abs(g_b.accel_upper))) > 0  # some upper bound is active and costs
    # forward and reverse Jacobians of the control points agree
    jf = jax.jit(jax.jacfwd(lambda t: _solution_of(t, w0)[0]))(t0)
    jr = jax.jit(jax.jacrev(lambda t: _solution_of(t, w0)[0]))(t0)
    np.testing.assert_allclose(jf, jr, atol=1e-12)
    np.testing.assert_allclose(
        jf[..., 1:-1] @ dt[1:-1], jax.jit(lambda t: jax.jvp(lambda u: _solution_of(u, w0)[0], (t,), (dt,))[1])(t0), atol=1e-12
    )


def test_vmap_is_one_host_call_and_equals_unbatched():
    scales = jnp.asarray([1.0, 1.15, 0.85])

    def value_at(c):
        return min_jerk_bounded(PROBLEM._replace(waypoints=c * PROBLEM.waypoints), BOUNDS, SPANS).value

    before = DEFAULT_SOLVER.calls
    values, grads = jax.jit(jax.vmap(jax.value_and_grad(value_at)))(scales)
    assert DEFAULT_SOLVER.calls - before == 1  # vmap_method="expand_dims": one callback for the batch
    for i, c in enumerate(scales):
        one = min_jerk_bounded(PROBLEM._replace(waypoints=c * PROBLEM.waypoints), BOUNDS, SPANS)
        np.testing.assert_allclose(values[i], one.value, rtol=1e-12)
        _, (g_problem, _) = envelope_grad(PROBLEM._replace(waypoints=c * PROBLEM.waypoints), BOUNDS, SPANS)
        np.testing.assert_allclose(grads[i], jnp.sum(g_problem.waypoints * PROBLEM.waypoints), rtol=1e-9)


def _small_qp(rng, rows=4):
    n, d = 5, 2
    M = rng.normal(size=(n, n))
    P = M @ M.T + np.eye(n)
    C = rng.normal(size=(rows, n))
    return P, rng.normal(size=(n, d)), C, -0.1 * np.ones((rows, d)), 0.1 * np.ones((rows, d))


def _as_qp(*arrays):
    return BoxQP(*(jnp.asarray(a) for a in arrays))


def test_duplicated_and_redundant_active_rows_give_finite_equal_gradients():
    P, g, C, lo, hi = _small_qp(np.random.default_rng(0))
    base = _as_qp(P, g, C, lo, hi)
    s0 = solve_box_qp(base)
    k = int(np.flatnonzero(np.asarray(s0.active)[:, 0])[0])  # a row active on axis 0
    # row 4 duplicates row k; row 5 is 2 x row k with doubled bounds (redundant, same set)
    rows = [k, k]
    dup = _as_qp(
        P,
        g,
        np.vstack([C, C[rows] * [[1.0], [2.0]]]),
        np.vstack([lo, lo[rows] * [[1.0], [2.0]]]),
        np.vstack([hi, hi[rows] * [[1.0], [2.0]]]),
    )
    s1 = solve_box_qp(dup)
    sign = int(np.asarray(s0.active)[k, 0])
    assert np.asarray(s1.active)[[k, 4, 5], 0].tolist() == [sign] * 3  # all three copies active
    np.testing.assert_allclose(s1.x, s0.x, atol=1e-12)

    def loss(qp):
        return jnp.sum(jnp.sin(solve_box_qp(qp).x))

    g0, g1 = jax.jit(jax.grad(loss))(base), jax.jit(jax.grad(loss))(dup)
    assert all(bool(jnp.all(jnp.isfinite(leaf))) for leaf in jax.tree.leaves(g1))
    np.testing.assert_allclose(g1.g, g0.g, atol=1e-10)
    np.testing.assert_allclose(g1.P, g0.P, atol=1e-10)
    # the sensitivity to row k's bound is shared among its copies and sums to the original one
    side = "upper" if sign > 0 else "lower"
    g0b, g1b = getattr(g0, side), getattr(g1, side)
    np.testing.assert_allclose(g1b[k] + g1b[4] + 2 * g1b[5], g0b[k], atol=1e-10)


def test_weakly_active_bound_returns_the_released_one_sided_derivative():
    rng = np.random.default_rng(3)
    P, g, C, lo, hi = _small_qp(rng, rows=2)
    x_free = -np.linalg.solve(P, g)
    hi = C @ x_free + np.array([[0.0, 1.0], [1.0, 1.0]])  # row 0 touches the bound of axis 0, z = 0
    lo = hi - 5.0
    qp = _as_qp(P, g, C, lo, hi)
    sol = solve_box_qp(qp)
    np.testing.assert_allclose(sol.x, x_free, atol=1e-12)
    assert np.asarray(sol.active).tolist() == [[0, 0], [0, 0]]
    # a direction of g that moves the free optimum off the bound (inside) vs one pushing it out
    v = np.linalg.solve(P, C[0])  # dx = -P^{-1} dg ; dg = +C_0 moves C_0 x down (inside)
    inward = np.zeros_like(g)
    inward[:, 0] = C[0] / np.linalg.norm(C[0])
    assert C[0] @ (-v) < 0

    @jax.jit
    def x_of(e, direction):
        return solve_box_qp(qp._replace(g=qp.g + e * direction)).x

    _, dx = jax.jit(jax.jvp, static_argnums=0)(lambda e: x_of(e, jnp.asarray(inward)), (0.0,), (1.0,))
    h = 1e-6
    forward = (x_of(h, jnp.asarray(inward)) - x_of(0.0, jnp.asarray(inward))) / h
    backward = (x_of(0.0, jnp.asarray(inward)) - x_of(-h, jnp.asarray(inward))) / h
    np.testing.assert_allclose(dx, forward, atol=1e-6)  # the released side
    assert float(jnp.max(jnp.abs(backward - forward))) > 1e-2  # the other side differs: a kink

    # the value stays differentiable: its derivative is the same from both sides
    @jax.jit
    def value(e):
        x = x_of(e, inward)
        return 0.5 * jnp.sum(x * (qp.P @ x)) + jnp.sum((qp.g + e * inward) * x)

    dv = jax.jit(jax.grad(value))(0.0)
    np.testing.assert_allclose((value(h) - value(0.0)) / h, dv, atol=1e-5)
    np.testing.assert_allclose((value(0.0) - value(-h)) / h, dv, atol=1e-5)


def test_short_segments_stay_accurate():
    # 0.05 s in total, 10 spans: alpha = 200 /s, w_g alpha^5 ~ 3e8 against a fit term ~ 1
    short = _problem(duration=0.05, seed=2)
    acc = acceleration_map(SPANS, short.duration) @ min_jerk_spline(short, SPANS).spline.control_points
    peak = np.max(np.abs(np.asarray(acc)), axis=0)
    spec = BoundSpec(max_accel=0.85 * max(peak[:2]), max_accel_z=0.85 * peak[2])
    check_feasible(short, spec, SPANS)
    bounds = spec.bounds()
    sol = min_jerk_bounded(short, bounds, SPANS)
    assert np.any(np.asarray(sol.active) != 0)
    for axis in range(3):
        P, q, A, b, L, lo, hi = _full_qp_numpy(short, bounds, axis)
        # quadprog needs the scaling too (unscaled, it reports failure): objective / max P, rows / alpha^2
        sigma, alpha2 = np.max(np.abs(P)), (SPANS / float(short.duration)) ** 2
        G, h = np.vstack([L, -L]) / alpha2, np.concatenate([hi, -lo]) / alpha2
        ref = qpsolvers.solve_qp(P / sigma, q / sigma, G=G, h=h, A=A, b=b, solver="quadprog")
        np.testing.assert_allclose(sol.spline.control_points[:, axis], ref, atol=1e-8)
    g_t = jax.jit(jax.grad(lambda t: min_jerk_bounded(short._replace(times=t), bounds, SPANS).value))(short.times)
    # stretch the total time and move the inner times (the jerk term, ~T^-5, dominates the value)
    direction = short.times / short.duration + jnp.asarray(np.r_[0.0, 1.0, -0.5, 0.3, 0.2, 0.0])
    direction = direction / jnp.linalg.norm(direction)
    fd = _directional_fd(
        lambda e: min_jerk_bounded(short._replace(times=short.times + e * direction), bounds, SPANS).value, eps=1e-6
    )
    # (the value ~6e6 m^2 cancels against its constant to ~1e-12 relative: a step of 1.5e-8 s sees
    # that noise at 1e-6; 1e-6 s is still 2e-5 of T, so truncation stays ~1e-10)
    np.testing.assert_allclose(jnp.vdot(g_t, direction), fd, rtol=1e-6)


def test_non_converged_solve_raises_or_flags():
    P, g, C, lo, hi = _small_qp(np.random.default_rng(5))
    qp = _as_qp(P, g, C, lo, hi)
    DEFAULT_SOLVER.clear()  # a warm start would converge in one iteration
    with pytest.raises(Exception, match="did not converge"):
        solve_box_qp(qp, max_iter=1)
    DEFAULT_SOLVER.clear()
    flagged = solve_box_qp(qp, max_iter=1, on_failure="nan")
    assert np.asarray(flagged.status).tolist() == [MAX_ITER, MAX_ITER]
    assert bool(jnp.all(jnp.isnan(flagged.x)))


def test_infeasible_bound_reports_the_shortest_feasible_time():
    spec = BoundSpec(max_accel=0.05, max_accel_z=0.05)
    shortest = shortest_feasible_duration(PROBLEM, spec, SPANS)
    duration = float(PROBLEM.duration)
    assert shortest > duration
    # rest to rest over a distance D with |a| <= A needs at least 2 sqrt(D / A) (bang-bang)
    dist = np.abs(np.asarray(PROBLEM.waypoints[-1] - PROBLEM.waypoints[0]))
    assert shortest >= 2 * math.sqrt(dist.max() / 0.05)
    with pytest.raises(InfeasibleError, match=r"cannot be met in 3 s, not even from rest to rest: that takes at least") as info:
        check_feasible(PROBLEM, spec, SPANS)
    assert "\n" not in str(info.value) and info.value.min_duration == pytest.approx(shortest)
    for factor, ok in ((1.001, True), (0.999, False)):
        scaled = PROBLEM._replace(times=PROBLEM.times * (shortest / duration) * factor)
        sol = min_jerk_bounded(scaled, spec.bounds(), SPANS, on_failure="nan")
        assert bool(np.all(np.asarray(sol.status) == SOLVED)) is ok
        if not ok:
            assert INFEASIBLE in np.asarray(sol.status).tolist()  # labelled infeasible by the LP check


def test_velocity_bounds_and_their_search():
    spec = BoundSpec(max_velocity=0.2, max_velocity_z=0.2, max_accel=1.0, max_accel_z=1.0)
    shortest = shortest_feasible_duration(PROBLEM, spec, SPANS)
    duration = float(PROBLEM.duration)
    scaled = PROBLEM._replace(times=PROBLEM.times * max(1.0, shortest / duration) * 1.01)
    sol = min_jerk_bounded(scaled, spec.bounds(), SPANS, velocity=True)
    assert np.all(np.asarray(sol.status) == SOLVED)
    from jaxcalli.spline import velocity_map

    kv = np.asarray(velocity_map(SPANS, scaled.duration) @ sol.spline.control_points)
    assert np.max(np.abs(kv)) <= 0.2 + 1e-10
    tight = PROBLEM._replace(times=PROBLEM.times * (shortest / duration) * 0.99)
    with pytest.raises(InfeasibleError):
        check_feasible(tight, spec, SPANS)
