"""The tracking term in the library's re-timing (issue 22, item 2): TimingOptions.tracking_weight."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxcalli as jc
from jaxcalli import batched as batch
from jaxcalli import planner, timing
from jaxcalli.errors import InputError
from jaxcalli.qp import banded
from jaxcalli.timing.cost import segment_cost_for
from jaxcalli.timing.tracking import pen_down_segments, tip_error

jax.config.update("jax_enable_x64", True)

OPTIONS = timing.TimingOptions(mode="fixed", max_iter=30, tracking_weight=0.0)  # f alone, whatever the default


def _problem(n=9, seed=0):
    rng = np.random.default_rng(seed)
    p = np.cumsum(rng.normal(scale=0.1, size=(n, 3)), axis=0)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 1.5, n - 1))])
    problem, spans = planner.make_problem(p, t, rng.uniform(0.5, 2.0, n))
    down = np.ones(n, bool)
    down[[0, n // 2, n - 1]] = False
    return problem, spans, down


def test_padded_tables_give_the_same_term():
    problem, spans, down = _problem()
    be = segment_cost_for(problem, spans)
    T = jnp.diff(problem.times)
    x = be.solve(T).x
    seg = pen_down_segments(down)
    ref = float(jax.jit(tip_error)(x, problem.times, be.tables, seg))
    assert ref > 0
    # padded tables (a batch's): spans traced, control points beyond m + 3 pinned to 0, segments 0-padded
    pad_c, pad_g = banded.tables_numpy(spans, spans + 7)
    tables = banded.SplineTables(jnp.asarray(spans, jnp.int32), jnp.asarray(pad_c), jnp.asarray(pad_g))
    xp = jnp.concatenate([x, jnp.zeros((7, 3))])
    tp = jnp.concatenate([problem.times, jnp.full(4, problem.times[-1])])
    sp = jnp.concatenate([seg, jnp.zeros(4)])
    assert float(jax.jit(tip_error)(xp, tp, tables, sp)) == pytest.approx(ref, rel=1e-12)


def test_weight_must_be_a_number_at_least_zero():
    for bad in (-1.0, float("nan"), float("inf"), "1", True, None):
        with pytest.raises(InputError, match="tracking_weight"):
            timing.TimingOptions(tracking_weight=bad)


def test_weight_zero_is_todays_re_timing_exactly():
    problem, spans, down = _problem()
    today = timing.resegment(problem, spans, OPTIONS)
    with_flags = timing.resegment(problem, spans, OPTIONS.replace(tracking_weight=0.0), pen_down=down)
    np.testing.assert_array_equal(with_flags.durations, today.durations)
    assert float(with_flags.value) == float(today.value) and float(with_flags.tracking) == 0.0
    plans = batch.plan_batch([problem], [spans], options=OPTIONS, pen_down=[down], executor="vmap")
    plain = batch.plan_batch([problem], [spans], options=OPTIONS, executor="vmap")
    np.testing.assert_array_equal(plans[0].timing.durations, plain[0].timing.durations)
    assert plans[0].segment_cost == plain[0].segment_cost


def test_tracked_re_timing_lowers_its_cost_and_reports_the_parts_of_the_tracked_qp():
    problem, spans, down = _problem()
    o = OPTIONS.replace(tracking_weight=30.0)
    tracked = timing.resegment(problem, spans, o, pen_down=down)
    be = dataclasses.replace(segment_cost_for(problem, spans), segments=pen_down_segments(down), tracking_weight=30.0)

    @jax.jit
    def parts(T):
        sol = be.solve(T)
        return banded.objective_at(be.timed(T), be.tables, sol.x), be.tracking(T, sol), be.cost(T), sol.x

    T0, T1 = jnp.diff(problem.times), jnp.asarray(tracked.durations)
    J1, P1, f1, x1 = parts(T1)
    assert float(tracked.tracking) == pytest.approx(float(P1), rel=1e-9) and float(P1) > 0
    assert float(tracked.value) == pytest.approx(float(J1), rel=1e-9)  # J of the tracked QP's solution
    assert float(tracked.objective) == pytest.approx(float(f1), rel=1e-9)  # f_w = J + w P, minimised
    assert float(f1) == pytest.approx(float(J1 + P1), rel=1e-9) and float(f1) < float(parts(T0)[2])
    assert np.sum(T1) == pytest.approx(float(problem.times[-1]), rel=1e-12)
    [plan] = batch.plan_batch([problem], [spans], options=o, pen_down=[down], executor="loop", buckets=())
    np.testing.assert_allclose(
        np.asarray(plan.solution.spline.control_points), np.asarray(x1), rtol=0, atol=1e-12
    )  # the plan flies x_w


def test_vmapped_batch_equals_singles_with_the_term_on():
    pairs = [_problem(n, seed) for n, seed in ((9, 0), (7, 1), (11, 2))]
    o = OPTIONS.replace(tracking_weight=10.0)
    plans = batch.plan_batch(
        [p for p, _, _ in pairs], [m for _, m, _ in pairs], options=o, pen_down=[d for _, _, d in pairs], executor="vmap"
    )
    for (problem, spans, down), plan in zip(pairs, plans):
        ref = timing.resegment(problem, spans, o, pen_down=down)
        assert int(plan.timing.iterations) == int(ref.iterations) > 0
        np.testing.assert_allclose(plan.timing.durations, ref.durations, rtol=0, atol=1e-9)
        assert abs(float(plan.timing.tracking) - float(ref.tracking)) <= 1e-9 * float(ref.tracking)
        assert abs(plan.segment_cost - float(ref.value)) <= 1e-9 * float(ref.value)


def test_bad_pen_down():
    problem, spans, down = _problem()
    with pytest.raises(InputError, match="pen_down"):
        timing.resegment(problem, spans, OPTIONS, pen_down=down[:-1])
    with pytest.raises(InputError, match=r"pen_down has 2 entries"):
        batch.plan_batch([problem], [spans], options=OPTIONS, pen_down=[down, down])


def test_command_line_option():
    from jaxcalli import cli

    args = cli.build_parser().parse_args(["write", "一", "--tracking-weight", "10"])
    assert cli.plan_options(args).timing.tracking_weight == 10.0
    default = cli.plan_options(cli.build_parser().parse_args(["write", "一"])).timing.tracking_weight
    assert default == jc.TimingOptions().tracking_weight  # the command line's default is the library's
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(["write", "一", "--tracking-weight", "-1"])


def test_the_pipeline_hands_each_characters_pen_down_flags_to_plan_batch(monkeypatch):
    """plan_step._plan_batch passes every character's own flags (pen-up transits included), in order."""
    from jaxcalli import pipeline, plan_step

    seen = {}

    def record(problems, spans, **kw):
        seen.update(kw, problems=problems)
        return ["plan"] * len(problems)

    monkeypatch.setattr(batch, "plan_batch", record)
    options = jc.PlanOptions(timing=OPTIONS.replace(tracking_weight=10.0))
    prepared = [pipeline.prepare(ch, options) for ch in "一十"]
    problems = [object(), object()]
    step = plan_step.schedule(options)[0]
    results, _ = plan_step._plan_batch(problems, prepared, step, options, lambda event: None)
    assert results == ["plan", "plan"] and seen["problems"] == problems
    assert len(seen["pen_down"]) == 2
    for flags, prep in zip(seen["pen_down"], prepared):
        down = np.asarray(prep.waypoints.pen_down, bool)
        assert flags.shape == down.shape and np.array_equal(flags, down)
        assert down.any() and not down.all()  # transits in the air: the mask is not every segment
    assert seen["pen_down"][0].shape != seen["pen_down"][1].shape
