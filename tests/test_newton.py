"""Newton re-timing (``method="newton"``): the exact Hessian, convergence, and batches.

Small and fast (issue 21): tiny problems (5 to 6 waypoints, 8 spans), every Hessian compared under
``jax.jit`` (eager AD through the solvers' loops is slow), and each compiled re-timing program
reused by the tests of its problem shape. The large-character figures are in
``benchmarks/bench_newton.py``.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxcalli import batched, planner, timing
from jaxcalli.bounds import BoundSpec
from jaxcalli.errors import InputError
from jaxcalli.options import NEWTON_MAX_SEGMENTS
from jaxcalli.qp import banded, get_solver
from jaxcalli.timing.cost import SegmentCost, segment_cost_for
from jaxcalli.timing.hessian import ad_hessian, hessian, structured_hessian
from jaxcalli.timing.newton import newton_direction
from jaxcalli.timing.tracking import pen_down_segments

SPANS = 8


def _problem(n=6, seed=5, spans=SPANS):
    rng = np.random.default_rng(seed)
    p = np.cumsum(rng.normal(scale=0.1, size=(n, 3)), axis=0)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.4, 1.2, n - 1))])
    w = rng.uniform(0.5, 2.0, n)
    return planner.make_problem(p, t, w, spans=spans)[0]


@pytest.fixture(scope="module")
def problem():
    return _problem()


def _central_fd_hessian(be, T, h):
    """Columns ``(g(T + h e_i) - g(T - h e_i)) / 2h`` of the AD gradient ``g`` (one compiled program)."""
    g = jax.jit(jax.vmap(jax.grad(lambda T_: be.objective(T_, be.solve(T_)))))
    E = h * np.eye(T.shape[0])
    return np.asarray(g(T[None, :] + E) - g(T[None, :] - E)).T / (2 * h)


def test_structured_and_ad_hessians_match_central_differences_of_the_gradient(problem):
    be = segment_cost_for(problem, SPANS)
    T = timing.durations(problem)
    fd = _central_fd_hessian(be, T, 1e-5)
    ad = np.asarray(jax.jit(lambda T_: ad_hessian(be, T_))(T))
    st = np.asarray(jax.jit(lambda T_: structured_hessian(be, T_, jnp.ones_like(T_)))(T))
    scale = np.abs(fd).max()
    assert np.abs(ad - fd).max() <= 1e-6 * scale
    assert np.abs(st - fd).max() <= 1e-6 * scale
    assert np.abs(st - ad).max() <= 1e-10 * scale  # the same matrix, two ways
    assert np.abs(st - st.T).max() <= 1e-12 * scale


def test_tracked_structured_hessian_is_ads_and_matches_central_differences(problem):
    """With the tracking term (weight 10) the structured form (two banded solves, the term's
    per-waypoint pieces) equals forward-over-reverse AD through the solve."""
    T = timing.durations(problem)
    segments = pen_down_segments(np.asarray([True, True, True, False, True, True]))
    be = SegmentCost(problem, banded.spline_tables(SPANS), get_solver("banded", SPANS), segments=segments, tracking_weight=10.0)
    st = np.asarray(jax.jit(lambda T_: hessian(be, T_, jnp.ones_like(T_)))(T))
    ad = np.asarray(jax.jit(lambda T_: ad_hessian(be, T_))(T))
    fd = _central_fd_hessian(be, T, 1e-5)
    scale = np.abs(fd).max()
    assert np.abs(st - fd).max() <= 1e-6 * scale
    assert np.abs(st - ad).max() <= 1e-10 * scale
    assert np.abs(st - st.T).max() <= 1e-12 * scale


def test_newton_direction_solves_the_bordered_system():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(6, 6))
    H, g, a = jnp.asarray(A @ A.T + np.eye(6)), jnp.asarray(rng.normal(size=6)), jnp.asarray(rng.uniform(0.5, 2, 6))
    free = jnp.asarray([True, True, False, True, True, True])
    d = newton_direction(H, g, free, a, "fixed")
    f = np.asarray(free)
    assert float(d[2]) == 0.0 and abs(float(a @ d)) <= 1e-12
    r = np.asarray(H @ d + g)[f]  # H_ff d_f + g_f = -lambda a_f
    lam = -r[0] / float(a[0])
    np.testing.assert_allclose(r, -lam * np.asarray(a)[f], rtol=0, atol=1e-10)
    d_free = newton_direction(H, g, free, a, "free")
    np.testing.assert_allclose(np.asarray(H @ d_free + g)[f], 0.0, rtol=0, atol=1e-10)


def _kkt(r, options):
    return float(
        timing.kkt_residual(r.durations, r.grad, np.ones_like(r.durations), options.mode, options.min_segment_time, options.k_T)
    )


@pytest.mark.parametrize("mode", timing.MODES)
def test_newton_converges_to_1e_6_at_no_higher_cost_than_lbfgs(problem, mode):
    """Floor inactive (0.05 s) and active (0.6 s): one compiled program per mode (``t_min`` is traced)."""
    for t_min in (0.05, 0.6):
        newton = timing.TimingOptions(mode=mode, method="newton", tol=1e-6, min_segment_time=t_min)
        r = timing.resegment(problem, SPANS, newton)
        assert r.converged and _kkt(r, newton) <= 1e-6
        if t_min == 0.6 and mode == "fixed":
            assert np.any(np.asarray(r.durations) <= t_min * (1 + 1e-10))  # the floor is active
        assert np.all(np.asarray(r.durations) >= t_min * (1 - 1e-12))
        if mode == "fixed":
            assert abs(float(np.sum(r.durations)) - float(np.sum(timing.durations(problem)))) <= 1e-12 * 10
        for tol in (1e-3, 1e-6):
            ref = timing.resegment(problem, SPANS, newton.replace(method="lbfgs", tol=tol))
            assert float(r.objective) <= float(ref.objective) * (1 + 1e-12)
            if tol == 1e-6 and t_min == 0.05:
                assert int(r.iterations) < int(ref.iterations) or not ref.converged
        final = timing.segment_cost(problem, r.durations, SPANS)
        assert abs(float(final) - float(r.value)) <= 1e-12 * float(r.value)


def test_tracked_newton_at_weight_10_converges_at_no_higher_cost_than_lbfgs(problem):
    """The tracking term (AD Hessian through the solve) with ``tracking_weight = 10``."""
    pen_down = np.asarray([True, True, True, False, True, True])
    o = timing.TimingOptions(method="newton", tol=1e-6, tracking_weight=10.0)
    r = timing.resegment(problem, SPANS, o, pen_down=pen_down)
    ref = timing.resegment(problem, SPANS, o.replace(method="lbfgs"), pen_down=pen_down)
    assert r.converged and _kkt(r, o) <= 1e-6 and float(r.tracking) > 0
    assert float(r.objective) <= float(ref.objective) * (1 + 1e-12)


def test_bounded_newton_converges_with_ads_hessian(problem):
    """Bounds active: the bounded phase runs Newton on the piecewise smooth f_b, with AD's Hessian
    (the equality phase's program is the convergence test's: same shape and static options)."""
    spec = BoundSpec(max_accel=0.3, max_accel_z=0.3)
    o = timing.TimingOptions(mode="fixed", min_segment_time=0.2, method="newton", tol=1e-6)
    r = timing.resegment(problem, SPANS, o, bounds=spec)
    assert r.converged and _kkt(r, o) <= 1e-6 and float(r.value) < float(r.initial_value)
    final = timing.segment_cost(problem, r.durations, SPANS, bounds=spec)
    assert abs(float(final) - float(r.value)) <= 1e-9 * float(r.value)
    assert float(final) > float(timing.segment_cost(problem, r.durations, SPANS)) * (1 + 1e-9)  # f_b > f: the bounds bite


def test_padded_vmapped_batch_equals_the_single_plans(problem):
    """Two problems of 6 and 5 waypoints padded into one ``vmap``-ed program, against the singles."""
    small = _problem(n=5, seed=2)
    pairs = [(problem, SPANS), (small, SPANS)]
    o = timing.TimingOptions(method="newton", tol=1e-6)
    plans = batched.plan_batch([p for p, _ in pairs], [s for _, s in pairs], options=o, executor="vmap")
    for (prob, s), plan in zip(pairs, plans):
        ref = timing.resegment(prob, s, o)
        assert ref.converged and int(plan.timing.status) == int(ref.status)
        np.testing.assert_allclose(plan.timing.durations, ref.durations, rtol=0, atol=1e-7)
        assert abs(float(plan.timing.objective) - float(ref.objective)) <= 1e-12 * float(ref.objective)


def test_newton_options_are_checked():
    with pytest.raises(InputError, match="newton_after"):
        timing.TimingOptions(method="newton", newton_after=0)
    with pytest.raises(InputError, match="newton_start"):
        timing.TimingOptions(method="newton", newton_start=-1.0)
    with pytest.raises(InputError, match="gradient"):
        timing.TimingOptions(method="newton", gradient="central")
    o = timing.TimingOptions()
    assert (o.method, o.tol) == ("newton", 1e-6)  # converged by default
    o.check(NEWTON_MAX_SEGMENTS + 1, 1e4)  # longer paths are taken (L-BFGS alone, below)


def test_bounded_newton_above_its_size_limit_is_lbfgs_alone(problem, monkeypatch):
    """With bounds (AD's dense Hessian) above NEWTON_MAX_SEGMENTS durations the Newton end game is
    left out of the program: the bounded descent is projected L-BFGS's, iterate for iterate."""
    import jaxcalli.timing.lbfgs as lbfgs
    import jaxcalli.timing.newton as newton

    monkeypatch.setattr(newton, "NEWTON_MAX_SEGMENTS", 3)
    be = segment_cost_for(problem, SPANS, bounds=BoundSpec(max_accel=0.3, max_accel_z=0.3).bounds())
    T = timing.durations(problem)
    mask = jnp.ones_like(T)
    o = timing.TimingOptions(method="newton", tol=1e-6, max_iter=40, min_segment_time=0.2)
    stop = jnp.asarray(o.max_iter)
    ns = jax.jit(lambda T_: newton.advance(be, newton.init(be, T_, mask, o), mask, o, stop))(T)
    ls = jax.jit(lambda T_: lbfgs.advance(be, lbfgs.init(be, T_, mask, o), mask, o, stop))(T)
    assert int(ns.hessians) == 0 and int(ns.inner.it) == int(ls.it) and int(ns.inner.evals) == int(ls.evals)
    np.testing.assert_array_equal(ns.inner.u, ls.u)


@pytest.mark.parametrize("mode", timing.MODES)
def test_banded_newton_step_is_the_dense_one(mode):
    """The Newton step from the band of the Hessian in the waypoint times (probed, cut to half-
    bandwidth 32, refined) equals the dense step of the structured Hessian in the durations, with
    the tracking term and durations held, on 80 waypoints (three blocks of the band)."""
    from jaxcalli.timing.hessian import objective_of
    from jaxcalli.timing.newton_band import HALF_BAND, band_direction

    n = 80
    p = _problem(n=n, seed=3, spans=2 * n)
    pen = np.random.default_rng(1).uniform(size=n) < 0.7
    be = SegmentCost(
        p, banded.spline_tables(2 * n), get_solver("banded", 2 * n), segments=pen_down_segments(pen), tracking_weight=10.0
    )
    o = timing.TimingOptions(mode=mode, tol=1e-8)
    free_time = timing.TimingOptions(mode="free", tol=1e-8)  # f's free-time minimum: H positive definite there
    T = jnp.asarray(timing.resegment(p, 2 * n, free_time, pen_down=pen).durations)
    f = objective_of(be)
    g = jax.jit(jax.grad(f))(T) + (o.k_T if mode == "free" else 0.0)  # jitted: op by op it took 24 s
    floor = np.asarray(T) <= o.min_segment_time * (1 + 1e-10)  # held: f's minimum is on their bound
    free = jnp.asarray((np.random.default_rng(2).uniform(size=n - 1) < 0.85) & ~floor)
    H = jax.jit(lambda T_: structured_hessian(be, T_, jnp.ones_like(T_)))(T)
    f_ = np.asarray(free)
    Hf, gf = np.asarray(H)[np.ix_(f_, f_)], np.asarray(g)[f_]
    if mode == "fixed":  # the bordered system [[H_ff, 1], [1^T, 0]] [d_f; lambda] = [-g_f; 0], dense
        k = int(f_.sum())
        K = np.block([[Hf, np.ones((k, 1))], [np.ones((1, k)), np.zeros((1, 1))]])
        step = np.linalg.solve(K, np.concatenate([-gf, [0.0]]))[:k]
    else:
        step = np.linalg.solve(Hf, -gf)
    dense = np.zeros(n - 1)
    dense[f_] = step
    band = jax.jit(lambda T_, g_: band_direction(be, T_, g_, free, mode, f))(T, g)
    assert n - 1 > 2 * HALF_BAND
    np.testing.assert_array_equal(np.asarray(band)[~np.asarray(free)], 0.0)
    if mode == "fixed":
        assert abs(float(jnp.sum(band))) <= 1e-12 * float(jnp.max(jnp.abs(band)))
    assert float(jnp.max(jnp.abs(band - dense))) <= 1e-8 * float(jnp.max(jnp.abs(dense)))


def test_newton_runs_above_the_dense_size_limit(problem, monkeypatch):
    """Without bounds the Newton steps need no dense Hessian: with NEWTON_MAX_SEGMENTS below the
    problem's size the run still takes Newton steps and converges to 1e-6 (the banded step)."""
    import jaxcalli.timing.newton as newton

    monkeypatch.setattr(newton, "NEWTON_MAX_SEGMENTS", 3)
    o = timing.TimingOptions(method="newton", tol=1e-6, max_iter=78)
    r = timing.resegment(problem, SPANS, o)
    lbfgs = timing.resegment(problem, SPANS, o.replace(method="lbfgs"))
    assert r.converged and _kkt(r, o) <= 1e-6 and int(r.iterations) < int(lbfgs.iterations)
