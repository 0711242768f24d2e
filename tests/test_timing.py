"""Time re-segmentation: f(T), its gradients (AD, envelope, finite differences), the optimiser."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxcalli import planner, timing
from jaxcalli.errors import InputError
from jaxcalli.options import DEFAULT_MIN_SEGMENT_TIME
from jaxcalli.qp import banded
from jaxcalli.spans import spans_for
from jaxcalli.status import Status
from jaxcalli.timing.gradients import _fd_scale

EQUALITY_SOLVERS = ("banded", "kkt", "elimination")
"""The equality QP solvers that compute f (the re-timing cost) alike."""

N = 8
SPANS = 14


@pytest.fixture(scope="module")
def problem():
    rng = np.random.default_rng(5)
    p = np.cumsum(rng.normal(scale=0.1, size=(N, 3)), axis=0)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.4, 1.2, N - 1))])
    w = rng.uniform(0.5, 2.0, N)
    prob, spans = planner.make_problem(p, t, w, spans=SPANS)
    return prob


def _T(problem):
    return timing.durations(problem)


def test_cost_is_the_planner_optimum(problem):
    ref = planner.min_jerk_spline(problem, SPANS)
    for backend in EQUALITY_SOLVERS:
        f = timing.segment_cost(problem, _T(problem), SPANS, solver=backend)
        assert abs(float(f) - float(ref.value)) <= 1e-12 * float(ref.value)


def test_default_spans_and_traced_times(problem):
    # Without spans= the problem's own plan decides; under jit it must be passed.
    prob, spans = planner.make_problem(np.asarray(problem.waypoints), np.asarray(problem.times))
    assert spans_for(prob, None) == spans
    with pytest.raises(InputError, match="spans"):
        jax.jit(lambda p: timing.segment_cost(p, timing.durations(p)))(prob)


def test_banded_matches_dense_qp(problem):
    from jaxcalli.objective import qp_data

    data = qp_data(problem, SPANS)
    band = jax.jit(banded.banded_qp)(problem, banded.spline_tables(SPANS))
    P = np.asarray(data.P)
    for d in range(4):
        np.testing.assert_allclose(np.asarray(band.band)[d:, d], np.diagonal(P, -d), rtol=0, atol=1e-13 * np.abs(P).max())
    x_ref = planner.min_jerk_spline(problem, SPANS).spline.control_points
    x = jax.jit(banded.solve_banded)(band).x
    np.testing.assert_allclose(x, x_ref, rtol=0, atol=1e-10)


def test_ad_matches_central_difference_along_random_directions(problem):
    T = _T(problem)
    f = jax.jit(lambda T: timing.segment_cost(problem, T, SPANS))
    grad = timing.segment_cost_grad(problem, T, SPANS)
    rng = np.random.default_rng(0)
    eps = float(np.finfo(np.float64).eps) ** (1 / 3) * max(1.0, float(jnp.max(T)))
    for _ in range(3):
        v = rng.normal(size=T.shape)
        v /= np.linalg.norm(v)
        fd = (f(T + eps * v) - f(T - eps * v)) / (2 * eps)
        ad = jnp.vdot(v, grad)
        assert abs(float(fd - ad)) <= 1e-6 * float(jnp.linalg.norm(grad))


@pytest.fixture(scope="module")
def gradients(problem):
    """``{solver: {(gradient, mode): df/dT}}``: the AD and envelope gradients in both modes, each
    solver's four in one compiled program (one compile per solver, not one per gradient and mode)."""
    grads = lambda solver, T: {
        (g, m): timing.segment_cost_grad(problem, T, SPANS, gradient=g, mode=m, solver=solver)
        for g in ("ad", "envelope")
        for m in timing.MODES
    }
    return {solver: jax.jit(lambda T, s=solver: grads(s, T))(_T(problem)) for solver in EQUALITY_SOLVERS}


@pytest.mark.parametrize("mode", timing.MODES)
@pytest.mark.parametrize("backend", EQUALITY_SOLVERS)
def test_ad_matches_envelope(gradients, mode, backend):
    ad, env = gradients[backend][("ad", mode)], gradients[backend][("envelope", mode)]
    scale = float(jnp.max(jnp.abs(ad)))
    assert float(jnp.max(jnp.abs(ad - env))) <= 1e-9 * scale


def test_backends_agree_on_gradient(gradients):
    a, b = gradients["banded"][("ad", "free")], gradients["kkt"][("ad", "free")]
    assert float(jnp.max(jnp.abs(a - b))) <= 1e-9 * float(jnp.max(jnp.abs(b)))


@pytest.fixture(scope="module")
def finite_differences(problem):
    """``{(gradient, mode, form): df/dT}``: central and forward differences in both modes (the default
    ``fd="vmap"``) and forward in fixed time one solve after another (``batched=False``, the older
    spelling of ``fd="map"``), in one compiled program."""
    runs = {(g, m, "vmap"): dict(gradient=g, mode=m) for g in ("central", "forward") for m in timing.MODES}
    runs[("forward", "fixed", "map")] = dict(gradient="forward", mode="fixed", batched=False)
    fds = lambda T: {key: timing.segment_cost_grad(problem, T, SPANS, **kw) for key, kw in runs.items()}
    return jax.jit(fds)(_T(problem))


@pytest.mark.parametrize("mode", timing.MODES)
def test_finite_differences_estimate_the_same_vector(problem, gradients, finite_differences, mode):
    ad = gradients["banded"][("ad", mode)]
    scale = float(jnp.max(jnp.abs(ad)))
    central, forward = finite_differences[("central", mode, "vmap")], finite_differences[("forward", mode, "vmap")]
    assert float(jnp.max(jnp.abs(central - ad))) <= 1e-7 * scale
    assert float(jnp.max(jnp.abs(forward - ad))) <= 1e-4 * scale  # O(h) truncation, h = 1e-6
    assert float(jnp.max(jnp.abs(forward - ad))) > 1e-12 * scale  # ... and it is not AD in disguise
    if mode == "fixed":
        # The paper's loop (one solve after another) gives the vmapped values, up to the
        # rounding of f amplified by 1/h.
        looped = finite_differences[("forward", "fixed", "map")]
        np.testing.assert_allclose(looped, forward, rtol=0, atol=1e-7 * scale)
        assert abs(float(jnp.sum(ad))) <= 1e-12 * scale


def test_paper_directions():
    mask = jnp.ones(5, bool)
    free = timing.fd_directions(mask, "free")
    fixed = timing.fd_directions(mask, "fixed")
    np.testing.assert_array_equal(free, np.eye(5))
    np.testing.assert_allclose(fixed.sum(axis=1), 0.0, atol=1e-15)
    np.testing.assert_allclose(fixed[0], [1, -0.25, -0.25, -0.25, -0.25])
    # D = G g is S/(S-1) times the zero-sum projection of g, for any g.
    g = jnp.asarray(np.random.default_rng(1).normal(size=5))
    np.testing.assert_allclose(fixed @ g * _fd_scale(mask, "fixed"), g - g.mean(), atol=1e-14)
    padded = timing.fd_directions(jnp.array([True, True, True, False]), "fixed")
    np.testing.assert_allclose(padded[:, 3], 0.0)
    np.testing.assert_allclose(padded[0, :3], [1, -0.5, -0.5])


def test_projection_is_the_metric_projection():
    rng = np.random.default_rng(2)
    S, t_min, total = 9, 0.1, 3.0
    y = jnp.asarray(rng.normal(0.3, 0.4, S))
    metric = jnp.asarray(rng.uniform(0.5, 2.0, S))
    mask = jnp.ones(S, bool)
    x = timing.project(y, metric, mask, "fixed", t_min, jnp.asarray(total))
    assert abs(float(x.sum()) - total) <= 1e-12
    assert float(x.min()) >= t_min
    assert 0 < int(jnp.sum(x == t_min)) < S  # some at the floor, some not: a real test
    dist = lambda z: float(jnp.sum((z - y) ** 2 / metric))
    for _ in range(50):  # no other feasible point is nearer
        z = t_min + rng.dirichlet(np.ones(S)) * (total - S * t_min)
        assert dist(x) <= dist(jnp.asarray(z)) + 1e-12
    np.testing.assert_allclose(timing.project(y, metric, mask, "free", t_min, total), np.maximum(y, t_min))
    pm = jnp.array([True] * 6 + [False] * 3)
    xp = timing.project(y, metric, pm, "fixed", t_min, jnp.asarray(total))
    np.testing.assert_array_equal(xp[6:], 0.0)
    assert abs(float(xp.sum()) - total) <= 1e-12


@pytest.fixture(scope="module")
def fixed_result(problem):
    return timing.resegment(problem, SPANS, timing.TimingOptions(mode="fixed", min_segment_time=0.2))


def test_fixed_time_resegmentation(problem, fixed_result):
    r = fixed_result
    T0 = _T(problem)
    assert abs(float(r.durations.sum() - T0.sum())) <= 1e-12 * float(T0.sum())
    assert float(r.durations.min()) >= 0.2
    np.testing.assert_allclose(r.initial_durations, T0, rtol=1e-14)
    assert float(r.value) < 0.8 * float(r.initial_value)
    assert bool(r.converged)
    k = int(r.iterations)
    hv = np.asarray(r.history_value)
    assert np.all(np.diff(hv[: k + 1]) <= 0)  # Armijo: monotone
    assert np.all(np.isnan(hv[k + 1 :]))
    assert abs(hv[k] - float(r.value)) <= 1e-14 * hv[k]
    # The reported gradient is df/dT at the final times.
    g = timing.segment_cost_grad(problem, r.durations, SPANS)
    np.testing.assert_allclose(r.grad, g, rtol=0, atol=1e-12 * float(jnp.max(jnp.abs(g))))
    # Near-stationary: on segments above the floor the gradient is nearly equal (the multiplier).
    above = np.asarray(r.durations) > 0.2 + 1e-6
    ga = np.asarray(r.grad)[above]
    assert np.ptp(ga) <= 0.02 * np.abs(np.asarray(g)).max()


def test_restart_from_result_gains_little(problem, fixed_result):
    again = timing.resegment(
        timing.with_durations(problem, fixed_result.durations), SPANS, timing.TimingOptions(mode="fixed", min_segment_time=0.2)
    )
    assert float(again.value) <= float(fixed_result.value)
    assert float(fixed_result.value - again.value) <= 2e-3 * float(fixed_result.value)


def test_free_time_trades_time_for_cost(problem):
    cheap = timing.resegment(problem, SPANS, timing.TimingOptions(mode="free", k_T=1e-4))
    dear = timing.resegment(problem, SPANS, timing.TimingOptions(mode="free", k_T=1e-2))
    assert float(dear.durations.sum()) < float(cheap.durations.sum())
    for r, k_T in ((cheap, 1e-4), (dear, 1e-2)):
        assert float(r.objective) < float(r.initial_value + k_T * _T(problem).sum())
        above = np.asarray(r.durations) > DEFAULT_MIN_SEGMENT_TIME + 1e-6
        # Optimality: df/dT_i = -k_T on the segments above the floor (to the tolerance).
        np.testing.assert_allclose(np.asarray(r.grad)[above], -k_T, rtol=0.1)


def test_iteration_cap_history_and_progress(problem):
    from jaxcalli.timing import driver

    options = timing.TimingOptions(method="gradient", max_iter=2 * timing.PROGRESS_EVERY + 3, rtol=1e-30, gtol=1e-30)
    quiet = timing.resegment(problem, SPANS, options)
    compiled = driver._continue_jit._cache_size()
    calls = []
    r = timing.resegment(problem, SPANS, options, progress=lambda it, F, g, s: calls.append((int(it), float(F))))
    assert driver._continue_jit._cache_size() == compiled  # progress on or off: the same program
    n = int(r.iterations)
    assert n > timing.PROGRESS_EVERY
    every = timing.PROGRESS_EVERY
    assert [c[0] for c in calls] == list(range(every, n, every)) + [n]
    assert [c[1] for c in calls] == [float(r.history_value[c[0]]) for c in calls]
    np.testing.assert_array_equal(r.durations, quiet.durations)  # chunks do the same arithmetic
    assert np.isnan(r.history_step[0]) and np.sum(np.asarray(r.history_step[1 : n + 1]) > 0) >= n - 1
    assert int(r.evaluations) >= n + 1


def test_iteration_cap_is_a_status_not_convergence(problem):
    r = timing.resegment(problem, SPANS, timing.TimingOptions(max_iter=3, tol=1e-30, rtol=1e-30, gtol=1e-30))
    assert int(r.iterations) == 3 and Status.describe(r.status) == "iteration cap"
    assert not bool(r.converged)


def test_envelope_gradient_drives_the_same_descent(problem):
    o = timing.TimingOptions(method="gradient", max_iter=3, rtol=1e-30, gtol=1e-30)
    a = timing.resegment(problem, SPANS, o, progress=lambda *a: None)  # compiled by the test above
    e = timing.resegment(problem, SPANS, o.replace(gradient="envelope"), progress=lambda *a: None)
    np.testing.assert_allclose(e.durations, a.durations, rtol=1e-9)


def test_segment_stats(problem):
    stats = timing.segment_stats(problem, SPANS)
    assert set(stats) == {"segment_cost", "segment_cost_grad"}
    assert len(stats["segment_cost_grad"]) == N - 1
    ref = planner.min_jerk_spline(problem, SPANS)
    assert abs(stats["segment_cost"] - float(ref.value)) <= 1e-12 * float(ref.value)


def test_bad_options(problem):
    with pytest.raises(InputError, match="mode"):
        timing.resegment(problem, SPANS, timing.TimingOptions(mode="loose"))
    with pytest.raises(InputError, match="min_segment_time"):
        timing.resegment(problem, SPANS, timing.TimingOptions(min_segment_time=10.0))
    with pytest.raises(InputError, match="k_T"):
        timing.resegment(problem, SPANS, timing.TimingOptions(mode="free", k_T=0.0))
    with pytest.raises(InputError, match="gradient"):
        timing.segment_cost_grad(problem, _T(problem), SPANS, gradient="backward")
    with pytest.raises(InputError, match="solver"):
        timing.segment_cost(problem, _T(problem), SPANS, solver="sparse")


@pytest.fixture(scope="module")
def bounded(problem):
    from jaxcalli.bounds import BoundSpec

    spec = BoundSpec(max_accel=0.3, max_accel_z=0.3)
    sol = planner.solve_min_jerk(problem.waypoints, problem.times, problem.weights, spans=SPANS, bounds=spec)
    assert int(np.abs(np.asarray(sol.active)).sum()) > 0  # the bounds bite at the path's times
    return spec, sol


def test_bounded_cost_and_gradients(problem, bounded):
    spec, sol = bounded
    T = _T(problem)
    v = jnp.asarray(np.random.default_rng(3).normal(size=T.shape))
    v = v / jnp.linalg.norm(v)
    eps = 1e-6

    cost = lambda T_: timing.segment_cost(problem, T_, SPANS, bounds=spec)

    def program(T):  # both gradients and the central difference along v: one compiled program
        grad = lambda g: timing.segment_cost_grad(problem, T, SPANS, bounds=spec, gradient=g)
        return grad("ad"), grad("envelope"), (cost(T + eps * v) - cost(T - eps * v)) / (2 * eps)

    ad, env, fd = jax.jit(program)(T)
    f = cost(T)  # eager: the program test_bounded_resegmentation's final check reuses
    assert abs(float(f) - float(sol.value)) <= 1e-9 * float(sol.value)
    assert float(f) > float(timing.segment_cost(problem, T, SPANS))  # the bounds cost something
    scale = float(jnp.max(jnp.abs(ad)))
    assert float(jnp.max(jnp.abs(ad - env))) <= 1e-9 * scale
    assert abs(float(fd - jnp.vdot(v, ad))) <= 1e-6 * float(jnp.linalg.norm(ad))


def test_bounded_resegmentation(problem, bounded):
    spec, sol = bounded
    r = timing.resegment(problem, SPANS, timing.TimingOptions(mode="fixed", min_segment_time=0.2), bounds=spec)
    assert abs(float(r.initial_value) - float(sol.value)) <= 1e-9 * float(sol.value)
    assert float(r.value) < float(r.initial_value)
    final = timing.segment_cost(problem, r.durations, SPANS, bounds=spec)
    assert abs(float(final) - float(r.value)) <= 1e-9 * float(r.value)
    assert abs(float(r.durations.sum() - _T(problem).sum())) <= 1e-12 * float(_T(problem).sum())


def test_a_search_at_the_rounding_floor_stops_instead_of_creeping(monkeypatch):
    """Asked for an unreachable tolerance, L-BFGS on 一 reaches the rounding floor of its cost; there a
    step halved below 1e-8 must lower the cost by more than rounding, so the search fails and the run
    stops, where accepting rounding as a decrease crept on to the iteration cap at ~6 solves an
    iteration (the whole-set run's 娘: 500 iterations, 13,089 solves; issue 21)."""
    import jaxcalli as jc
    from jaxcalli.pipeline import prepare
    from jaxcalli.timing import lbfgs

    options = jc.PlanOptions()
    wp = prepare("一", options).waypoints
    p, spans = planner.make_problem(wp.points, wp.times, wp.weights, w_g=options.w_g)
    # from the given durations: the run of the whole-set case, which reaches the floor in 347 iterations
    # (with the holds at the floor, L-BFGS alone still descends at iteration 400)
    o = timing.TimingOptions(method="lbfgs", tol=1e-15, max_iter=400, start="given")
    r = timing.resegment(p, spans, o, pen_down=wp.pen_down)
    assert Status.describe(r.status) == "line search failed" and int(r.iterations) < 400
    assert int(r.evaluations) < 2 * int(r.iterations)
    monkeypatch.setattr(lbfgs, "_NOISY_STEP", 0.0)  # the rule off: every step judged by Armijo alone
    jax.clear_caches()  # the constant is read when the program is traced
    try:
        creeping = timing.resegment(p, spans, o, pen_down=wp.pen_down)
    finally:
        monkeypatch.undo()
        jax.clear_caches()  # no later test may run the program without the rule
    assert Status.describe(creeping.status) == "iteration cap" and int(creeping.evaluations) > 4 * int(creeping.iterations)
