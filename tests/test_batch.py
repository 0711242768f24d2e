"""plan_batch: padded, bucketed, vmapped and sharded plans equal the unbatched ones."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from jaxcalli import batched as batch
from jaxcalli import buckets, planner, timing
from jaxcalli.errors import InputError

SIZES = (7, 5, 7)
OPTIONS = timing.TimingOptions(mode="fixed", max_iter=30)


def _problems(sizes=SIZES, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for n in sizes:
        p = np.cumsum(rng.normal(scale=0.1, size=(n, 3)), axis=0)
        t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 1.5, n - 1))])
        w = rng.uniform(0.5, 2.0, n)
        out.append(planner.make_problem(p, t, w))
    return out


@pytest.fixture(scope="module")
def batched():
    pairs = _problems()
    plans = batch.plan_batch([p for p, _ in pairs], [m for _, m in pairs], options=OPTIONS)
    return pairs, plans


def test_bucket():
    assert batch.bucket(5) == 16 and batch.bucket(16) == 16 and batch.bucket(17) == 24
    assert batch.bucket(4097) == 5120
    assert all(b2 <= 1.5 * b1 for b1, b2 in zip(batch.BUCKETS, batch.BUCKETS[1:]))
    assert (
        buckets.batch_bucket(3, 1) == 4
        and buckets.batch_bucket(3, 2) == 4
        and buckets.batch_bucket(5, 3) == 6
        and buckets.batch_bucket(7, 3) == 12
    )


def test_spans_pad_to_at_least_the_default_spans_of_the_waypoint_bucket():
    """``m_b`` is the bucket of ``max(m, 2 (N_b - 1))``: the one ``N`` past a bucket's lower edge
    (``2 (N - 1)`` spans, one bucket lower) shares its bucket-mates' ``m_b``."""
    assert buckets.padded_sizes(1025, 2048) == (1536, 3072) == buckets.padded_sizes(1536, 3070)
    assert buckets.padded_sizes(1024, 2046) == (1024, 2048)
    assert buckets.padded_sizes(769, 1536) == (1024, 2048) and buckets.padded_sizes(257, 512) == (384, 768)
    assert buckets.padded_sizes(6, 8) == (16, 32)  # few spans asked for: padded all the same
    assert buckets.padded_sizes(10, 100) == (16, 128)  # more spans than 2 (N_b - 1) (a long, slow path): their own bucket
    assert buckets.padded_sizes(6, 8, ()) == (6, 8)  # no buckets: no padding
    for n in range(2, 3000, 7):  # every N of a bucket with default spans (2 (N - 1)) shares one m_b
        assert (
            buckets.padded_sizes(n, max(4, 2 * (n - 1)))[1] == buckets.padded_sizes(batch.bucket(n), 2 * (batch.bucket(n) - 1))[1]
        )


def test_resegmented_batch_equals_unbatched(batched):
    pairs, plans = batched
    for (problem, spans), plan in zip(pairs, plans):
        ref = timing.resegment(problem, spans, OPTIONS)
        ref_problem = timing.with_durations(problem, ref.durations)
        ref_sol = planner.min_jerk_spline(ref_problem, spans)
        assert plan.spans == spans
        assert int(plan.timing.iterations) == int(ref.iterations) > 0
        np.testing.assert_allclose(plan.timing.durations, ref.durations, rtol=0, atol=1e-9)
        np.testing.assert_allclose(plan.problem.times, ref_problem.times, rtol=0, atol=1e-9)
        np.testing.assert_allclose(plan.solution.spline.control_points, ref_sol.spline.control_points, rtol=0, atol=1e-9)
        for name in ("value", "jerk_cost", "fit_cost"):
            a, b = float(getattr(plan.solution, name)), float(getattr(ref_sol, name))
            assert abs(a - b) <= 1e-9 * max(1.0, abs(b)), name
        np.testing.assert_allclose(plan.solution.multipliers, ref_sol.multipliers, rtol=0, atol=1e-9)
        assert abs(plan.segment_cost - float(ref.value)) <= 1e-9 * float(ref.value)
        np.testing.assert_allclose(plan.segment_cost_grad, ref.grad, rtol=0, atol=1e-9)


def test_plain_batch_equals_planner_and_does_not_recompile():
    pairs = _problems(seed=1)
    plans = batch.plan_batch([p for p, _ in pairs], [m for _, m in pairs], resegment=False)
    for (problem, spans), plan in zip(pairs, plans):
        ref = planner.min_jerk_spline(problem, spans)
        np.testing.assert_allclose(plan.solution.spline.control_points, ref.spline.control_points, rtol=0, atol=1e-9)
        assert plan.timing is None
        g = timing.segment_cost_grad(problem, timing.durations(problem), spans)
        np.testing.assert_allclose(plan.segment_cost_grad, g, rtol=0, atol=1e-9 * float(np.abs(g).max()))
    # Other characters, other sizes, same buckets: the compiled program is reused.
    before = batch._final_jit._cache_size()
    others = _problems(sizes=(6, 4, 7, 5), seed=2)
    batch.plan_batch([p for p, _ in others], [m for _, m in others], resegment=False)
    assert batch._final_jit._cache_size() == before


def test_bad_input():
    pairs = _problems(sizes=(5,))
    with pytest.raises(InputError, match="at least one"):
        batch.plan_batch([])
    with pytest.raises(InputError, match="spans"):
        batch.plan_batch([pairs[0][0]], [3, 4])


SHARDED = textwrap.dedent(
    """
    import json, sys
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    sys.path.insert(0, {tests!r})
    from test_batch import OPTIONS, _problems
    from jaxcalli import batched as batch, planner
    seen = []
    final_jit = batch._final_jit
    def spy(*args, **kwargs):
        out = final_jit(*args, **kwargs)
        seen.append(len(out.solution.x.sharding.device_set))
        return out
    batch._final_jit = spy
    pairs = _problems()
    plans = batch.plan_batch([p for p, _ in pairs], [m for _, m in pairs], options=OPTIONS, executor="vmap")
    err = max(float(np.abs(np.asarray(planner.min_jerk_spline(p.problem, p.spans).spline.control_points)
                           - np.asarray(p.solution.spline.control_points)).max()) for p in plans)
    print(json.dumps({{"devices": len(jax.local_devices()), "sharded_over": seen[0], "err": err,
                      "durations": [np.asarray(p.timing.durations).tolist() for p in plans]}}))
    """
)


def test_sharded_over_two_host_devices(batched):
    _, plans = batched
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    tests = os.path.dirname(os.path.abspath(__file__))
    proc = subprocess.run(
        [sys.executable, "-c", SHARDED.format(tests=tests)], env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["devices"] == 2 and out["sharded_over"] == 2
    assert out["err"] <= 1e-9
    for got, plan in zip(out["durations"], plans):
        np.testing.assert_allclose(got, plan.timing.durations, rtol=0, atol=1e-9)


def test_bounded_batch_is_padded_and_equals_each_bounded_solve():
    """Bounds batch too: problems of different sizes padded (bound rows with empty, unbounded rows)
    in one vmap-ed interior-point program give each problem's own bounded optimum (qp.solve with
    proxsuite, the reference), the real rows' multipliers and active set; proxsuite, which cannot
    pad, refuses vmap for different sizes with a reason."""
    from jaxcalli import qp
    from jaxcalli.bounds import BoundSpec

    pairs = _problems(sizes=(9, 6), seed=3)
    peak = min(_peak_accel(p, m) for p, m in pairs)  # the bound binds on both
    spec = BoundSpec(max_accel=0.5 * peak)
    plans = batch.plan_batch([p for p, _ in pairs], [m for _, m in pairs], resegment=False, bounds=spec, executor="vmap")
    for (problem, spans), plan in zip(pairs, plans):
        ref = qp.solve(problem, spans, solver="proxsuite", bounds=spec.bounds())
        assert plan.error is None
        np.testing.assert_allclose(plan.solution.spline.control_points, ref.x, atol=1e-9)
        np.testing.assert_allclose(float(plan.solution.value), float(ref.value), rtol=1e-9)
        assert plan.solution.active.shape == ref.active.shape and np.array_equal(plan.solution.active, ref.active)
        assert np.count_nonzero(ref.active) > 0  # the bound binds: a real bounded case
        scale = float(np.abs(ref.bound_multipliers).max())
        np.testing.assert_allclose(plan.solution.bound_multipliers, ref.bound_multipliers, atol=1e-7 * scale)
    with pytest.raises(InputError, match="executor 'vmap'"):
        batch.plan_batch(
            [p for p, _ in pairs], [m for _, m in pairs], resegment=False, bounds=spec, solver="proxsuite", executor="vmap"
        )


def _peak_accel(problem, spans):
    from jaxcalli import qp
    from jaxcalli.spline import Spline, evaluate

    x = qp.solve(problem, spans, solver="banded").x
    t = np.linspace(0.0, float(problem.duration), 400)
    return float(np.abs(np.asarray(evaluate(Spline(x, problem.duration), t, order=2))[:, :2]).max())  # max_accel bounds x and y


def test_a_batch_of_one_runs_unbatched_and_a_batch_of_several_vmapped():
    """over_batch: a ``vmap`` of a loop whose test depends on the entry has one test per entry (XLA
    then runs it while any holds and selects every carried value by its entry's test); a batch of
    one runs the entry's own loop, on its unbatched value."""
    import jax
    import jax.numpy as jnp

    from jaxcalli.timing.driver import over_batch

    def halve_until_small(x):
        return jax.lax.while_loop(lambda v: v > 1.0, lambda v: 0.5 * v, x)

    def loop_shapes(batch):
        jaxpr = jax.make_jaxpr(over_batch(halve_until_small, (0,)))(batch)
        (loop,) = [e for e in jaxpr.jaxpr.eqns if e.primitive.name == "while"]
        return loop.params["cond_jaxpr"].jaxpr.outvars[0].aval.shape, loop.outvars[0].aval.shape

    assert loop_shapes(jnp.asarray([10.0])) == ((), ())  # one test, the entry's own value
    assert loop_shapes(jnp.asarray([10.0, 3.0])) == ((2,), (2,))  # a test per entry
    np.testing.assert_array_equal(over_batch(halve_until_small, (0,))(jnp.asarray([10.0])), [0.625])
    np.testing.assert_array_equal(over_batch(halve_until_small, (0,))(jnp.asarray([10.0, 3.0])), [0.625, 0.75])
