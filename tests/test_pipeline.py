"""The one planning loop of jaxcalli.pipeline: prepare -> solve -> check -> retry, failures as
values per character, prepare as the batch sizing uses it, and what the messages name."""

import jax
import numpy as np
import pytest

import jaxcalli as jc
import jaxcalli.pipeline as pipeline
import jaxcalli.plan_result as plan_result
from jaxcalli.batch.run import task_options
from jaxcalli.batch.tasks import Entry, size_task
from jaxcalli.cli.arguments import flag_hint, with_flags
from jaxcalli.errors import InputError, PlanCheckError
from jaxcalli.pipeline import Plan, PlanFailure, Prepared, plan_prepared, prepare

PATH_TIMES = jc.PlanOptions(timing=None, retries=1)  # steps: path times, 1.5x slower
SHORT = jc.PlanOptions(timing=jc.TimingOptions(max_iter=3), retries=1)  # re-segmented first


@pytest.fixture(scope="module")
def one() -> Prepared:
    return prepare("一", PATH_TIMES)


@pytest.fixture(scope="module")
def ten() -> Prepared:
    return prepare("十", PATH_TIMES)


def _failing_check(when):
    """check_plan that fails (message "made up") for the trajectories where ``when(traj)``."""
    real = plan_result.check_plan

    def check(traj, board, wp, options, **kw):
        chk = real(traj, board, wp, options, **kw)
        return chk._replace(ok=False, messages=("made up",)) if when(traj) else chk

    return check


# --------------------------------------------------------------------------- prepare


def test_prepare_lays_out_builds_the_path_and_counts_spans(one):
    assert (one.name, one.label) == ("一", "'一'")
    assert one.spans == jc.default_spans(len(one.waypoints.times), one.waypoints.times[-1])
    assert one.board.strokes and one.waypoints.points.shape == (len(one.waypoints.times), 3)


def test_prepare_errors_name_the_character():
    with pytest.raises(InputError, match=r"^'一': the total time .* min_segment_time"):
        prepare("一", jc.PlanOptions(timing=jc.TimingOptions(min_segment_time=100.0)))


def test_size_task_is_prepare(monkeypatch):
    calls = []

    def recording(source, options, **kw):
        calls.append(source)
        return prepare(source, options, **kw)

    monkeypatch.setattr("jaxcalli.pipeline.prepare", recording)
    [ok, bad] = size_task(
        [Entry("一", "'一'", "一"), Entry("x", "'x'", "一")], PATH_TIMES.replace(timing=jc.TimingOptions(min_segment_time=100.0))
    )
    assert calls == ["一", "一"] and ok.reason == bad.reason == "InputError" and ok.error.startswith("'一':")
    [sized] = size_task([Entry("一", "'一'", "一")], PATH_TIMES)
    p = prepare("一", PATH_TIMES)
    assert (sized.waypoints, sized.spans, sized.reason) == (len(p.waypoints.times), p.spans, None)


# --------------------------------------------------------------------------- the loop


def test_a_failed_check_at_re_segmented_times_is_retried_at_the_path_times(monkeypatch):
    monkeypatch.setattr("jaxcalli.plan_result.check_plan", _failing_check(lambda traj: "resegment" in traj.stats))
    events = []
    [plan] = plan_prepared([prepare("一", SHORT)], SHORT, progress=events.append)
    assert isinstance(plan, Plan) and plan.trajectory.stats["times"] == "path times"
    assert plan.trajectory.stats["time_scale"] == 1.0 and "resegment" not in plan.trajectory.stats
    retries = [e.message for e in events if e.stage == "retry"]
    assert retries == ["一: check failed (made up); planning again at the path's own times"]
    assert [e.stage for e in events][-1] == "planned"


def test_the_loop_stops_after_the_last_step_with_a_failure_naming_the_character(monkeypatch, one):
    monkeypatch.setattr("jaxcalli.plan_result.check_plan", _failing_check(lambda traj: True))
    events = []
    [failure] = plan_prepared([one], PATH_TIMES, progress=events.append)
    assert isinstance(failure, PlanFailure) and failure.reason == "PlanCheckError"
    assert failure.message.startswith("'一': the plan fails its checks: made up (try a smaller jerk weight (PlanOptions.w_g)")
    assert [e.message for e in events if e.stage == "retry"] == ["一: check failed (made up); planning again 1.5x slower"]
    with pytest.raises(PlanCheckError, match="^'一': the plan fails its checks"):
        pipeline.plan_characters(["一"], PATH_TIMES)


def test_a_failed_check_does_not_fail_the_others_of_its_batch(monkeypatch, one, ten):
    monkeypatch.setattr("jaxcalli.plan_result.check_plan", _failing_check(lambda traj: traj.name == "十"))
    a, b = plan_prepared([one, ten], PATH_TIMES)
    assert isinstance(a, Plan) and a.name == "一"
    assert isinstance(b, PlanFailure) and b.name == "十" and b.message.startswith("'十': the plan fails its checks")


def test_a_bad_problem_is_its_own_failure_and_the_others_plan_together(one, ten):
    """Two waypoints at one time (as KanjiVG's 院 and 郡 once gave): make_problem refuses that
    character; the two others are planned, re-segmented in one batched call."""
    t = one.waypoints.times.copy()
    t[5] = t[4]
    bad = one._replace(name="bad", label="'bad'", waypoints=one.waypoints._replace(times=t))
    events = []
    plans = plan_prepared([one, bad, ten], SHORT, progress=events.append)
    assert [type(p) for p in plans] == [Plan, PlanFailure, Plan]
    assert plans[1].reason == "InputError" and plans[1].message.startswith("'bad': times must increase strictly: times[5]")
    for p in (plans[0], plans[2]):
        assert p.trajectory.stats["times"] == "re-segmented" and p.trajectory.stats["resegment"]["batched"] is True
    assert [e.message for e in events if e.stage == "batch"][0] == "re-segmenting 2 characters in one batched call ..."
    assert len([e for e in events if e.stage == "batch"]) == 2


def test_plan_characters_is_prepare_then_the_loop(one):
    [plan] = pipeline.plan_characters(["一"], PATH_TIMES)
    [again] = plan_prepared([one], PATH_TIMES)
    np.testing.assert_array_equal(plan.trajectory.control_points, again.trajectory.control_points)
    assert plan.trajectory.stats["times"] == "path times" and plan.trajectory.stats["time_scale"] == 1.0


# --------------------------------------------------------------------------- executor, messages


def test_the_executor_is_honoured_with_bounds_and_vmap_refused_without_padding():
    bounded = jc.PlanOptions(bounds=jc.BoundSpec(max_accel=1.0), executor="loop")
    assert pipeline.check_options(bounded) is bounded  # bounded plans go through plan_batch too
    assert pipeline.check_options(bounded.replace(executor="vmap")).executor == "vmap"  # the interior point pads
    with pytest.raises(InputError, match=r"executor 'vmap' \(PlanOptions.executor\).*solver 'kkt'"):
        pipeline.check_options(jc.PlanOptions(solver="kkt", executor="vmap"))
    with pytest.raises(InputError, match="executor"):
        pipeline.plan_characters(["一"], jc.PlanOptions(solver="kkt", executor="vmap"))


def test_a_batch_run_plans_auto_per_character_on_a_cpu_and_keeps_what_was_asked(monkeypatch):
    monkeypatch.setattr(jax, "default_backend", lambda: "cpu")  # the rule on a CPU, whatever runs the tests
    assert task_options(jc.PlanOptions()).executor == "loop"  # per-character programs, padded to the bucket
    assert task_options(jc.PlanOptions(executor="threads")).executor == "threads"
    assert task_options(jc.PlanOptions(executor="vmap")).executor == "vmap"
    monkeypatch.setattr(jax, "default_backend", lambda: "gpu")
    assert task_options(jc.PlanOptions()).executor == "vmap"
    bounded = jc.PlanOptions(bounds=jc.BoundSpec(max_accel=1.0))
    assert task_options(bounded).executor == "vmap"  # the interior point pads: one program per bucket
    explicit = jc.PlanOptions(solver="banded")
    assert task_options(explicit) == explicit  # each character on its own spline


def test_the_command_line_names_the_flags_of_the_fields_a_message_names():
    e = jc.InfeasibleError(
        "'一': too fast; write 2x slower (PathOptions.writing_speed = 0.05 m/s, PathOptions.transit_speed "
        "= 0.1 m/s) or loosen the bounds (PlanOptions.bounds)",
        3.0,
    )
    assert with_flags(e) is e and e.min_duration == 3.0
    assert str(e).endswith(
        "(command line: --writing-speed 0.05 --transit-speed 0.1 --max-accel / --max-accel-z / --max-thrust / --min-thrust)"
    )
    assert flag_hint("raise the turning-point threshold (PathOptions.threshold = 0.004)") == " (command line: --threshold 4)"
    assert flag_hint("nothing about options") == "" and flag_hint("PathOptions.ink_tolerance") == ""


def test_too_many_spans_names_the_threshold_field_and_the_command_its_flag():
    """1,000 zigzag points ask for about 24,000 spans: refused by prepare, before anything is built."""
    from jaxcalli.strokes import Character, Frame, make_stroke

    zigzag = Character("zigzag", (make_stroke([[(i % 2) * 100, i * 0.5] for i in range(1000)]),), Frame(100.0, 500.0))
    with pytest.raises(InputError, match=r"^'zigzag': the plan would need \d+ spline spans") as info:
        prepare(zigzag, PATH_TIMES)
    assert "PathOptions.threshold" in str(info.value) and "--" not in str(info.value)
    assert str(with_flags(info.value)).endswith("(command line: --threshold)")
