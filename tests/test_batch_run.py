"""The batch runner in this process: spec, bucket batches, manifest, resume, failures, compiles."""

import hashlib
import json
import os

import numpy as np
import pytest
from scipy.interpolate import BSpline

import jaxcalli as jc
import jaxcalli.batch as jb
from jaxcalli.batch.groups import make_batches
from jaxcalli.batch.manifest import Manifest
from jaxcalli.buckets import padded_sizes
from jaxcalli.errors import InputError, PlanCheckError

from .batch_helpers import FAST, SHORT_RESEGMENT, latest, stroke_files, worker_setup

# --------------------------------------------------------------------------- spec


def test_text_spec_is_one_item_per_character_once():
    items = jb.parse_spec("一 马一当")
    assert [(i.key, i.source) for i in items] == [("一", "一"), ("马", "马"), ("当", "当")]


def test_list_spec_reads_characters_and_files_relative_to_it(tmp_path):
    listing = stroke_files(tmp_path / "in", ["a", "b"], bad=["broken"])
    listing.write_text(listing.read_text(encoding="utf-8") + "\n光\n", encoding="utf-8")
    items = jb.parse_spec(listing)
    assert [i.key for i in items] == ["a", "b", "broken", "光"]
    assert isinstance(items[0].source, jc.Character) and items[3].source == "光"
    assert items[2].source is None and items[2].error[0] == "SourceError"


def test_kanjivg_all_is_every_plain_kanjivg_file():
    import importlib.metadata
    import re

    files = importlib.metadata.distribution("kanjivg").files
    plain = {f.parts[-1][:5] for f in files if re.fullmatch(r"[0-9a-f]{5}\.svg", f.parts[-1]) and f.parts[-2] == "kanji"}
    chars = jb.builtin_characters()
    assert len(chars) == len(plain) > 6000
    assert {f"{ord(c):05x}" for c in chars} == plain and "光" in chars


def test_empty_spec_is_refused():
    with pytest.raises(InputError, match="names no character"):
        jb.parse_spec("  ")


# --------------------------------------------------------------------------- batches


@pytest.mark.parametrize("count, batch_size", [(1, 8), (9, 8), (17, 8), (5, 2), (30, 4), (3, 1)])
def test_batches_hold_one_bucket_and_run_one_program(count, batch_size):
    sizes = [(f"c{i}", 20 + 7 * (i % 3), 40 + 13 * (i % 3)) for i in range(count)]  # one (16.., 48..) bucket
    sizes += [(f"d{i}", 100 + i % 20, 200 + i % 20) for i in range(count)]  # another
    batches = make_batches(sizes, batch_size)
    entries = [e for b in batches for e in b.entries]
    assert sorted(entries) == sorted(s[0] for s in sizes)  # every character exactly once
    shape = {s[0]: padded_sizes(s[1], s[2]) for s in sizes}
    for key in {b.bucket for b in batches}:
        mine = [b for b in batches if b.bucket == key]
        assert all(shape[e] == key and len(b.entries) <= batch_size for b in mine for e in b.entries)
        # plan_batch pads a batch to a power of two: one padded size per bucket, one program
        padded = {1 << (len(b.entries) + b.padding - 1).bit_length() for b in mine}
        assert len(padded) == 1, [(len(b.entries), b.padding) for b in mine]
    assert batches[0].bucket == (128, 256)  # large buckets first
    # the first batch of every bucket before any second one: the workers start on different buckets
    seen, firsts = set(), []
    for b in batches:
        firsts.append(b.bucket not in seen)
        seen.add(b.bucket)
    assert firsts == sorted(firsts, reverse=True), [b.bucket for b in batches]


# --------------------------------------------------------------------------- manifest


def test_options_hash_is_canonical_json_of_to_dict():
    d = FAST.to_dict()
    expected = hashlib.sha256(json.dumps(d, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]
    assert jb.options_hash(FAST) == "sha256:" + expected
    assert jb.options_hash(FAST.replace(w_g=2e-4)) != jb.options_hash(FAST)


def test_manifest_drops_a_torn_last_line_and_keeps_the_latest_record(tmp_path):
    lines = [
        {"kind": "header", "format": "jaxcalli.batch-manifest", "version": 1},
        {"kind": "character", "key": "a", "status": "failed", "attempt": 1},
        {"kind": "character", "key": "a", "status": "done"},
    ]
    (tmp_path / "manifest.jsonl").write_text("".join(json.dumps(r) + "\n" for r in lines) + '{"kind": "char', encoding="utf-8")
    with Manifest.open(tmp_path) as m:
        assert m.records == {"a": lines[2]}
    text = (tmp_path / "manifest.jsonl").read_text(encoding="utf-8")
    assert text.endswith("\n") and [json.loads(x) for x in text.splitlines()][1:] == [lines[2]]  # compacted


def test_manifest_refuses_a_corrupt_line_in_the_middle(tmp_path):
    (tmp_path / "manifest.jsonl").write_text(
        '{"kind": "header", "format": "jaxcalli.batch-manifest"}\nnot json\n{"kind": "run"}\n', encoding="utf-8"
    )
    with pytest.raises(InputError, match=r"manifest.jsonl:2: not a manifest record"):
        Manifest.open(tmp_path)


def test_one_run_at_a_time_per_folder(tmp_path):
    with Manifest.open(tmp_path):
        with pytest.raises(InputError, match="another jaxcalli batch is running there"):
            Manifest.open(tmp_path)
    Manifest.open(tmp_path).close()  # released


def test_stale_temporary_files_of_a_killed_run_are_removed(tmp_path):
    stale = tmp_path / ".a.trajectory.json.x1y2.tmp"
    stale.write_text("{half", encoding="utf-8")
    mine = tmp_path / ".notes.tmp"
    mine.write_text("kept", encoding="utf-8")
    Manifest.open(tmp_path).close()
    assert not stale.exists() and mine.exists()


# --------------------------------------------------------------------------- runs


def _run(spec, out, options=FAST, **kw):
    return jb.run(spec, out, options, quiet=True, **kw)


def test_run_writes_readable_plans_and_resumes(tmp_path):
    listing = stroke_files(tmp_path / "in", ["a", "b", "c"])
    out = tmp_path / "out"
    s = _run(listing, out, batch_size=2)
    assert (s.planned, s.n_failed, s.skipped) == (3, 0, 0)
    recs = latest(out)
    assert sorted(recs) == ["a", "b", "c"] and all(r["status"] == "done" for r in recs.values())
    for key, r in recs.items():
        traj = jc.read_trajectory(out / f"{key}.trajectory.json")  # complete and valid
        t = np.linspace(0.0, traj.duration, 50)
        assert np.allclose(BSpline(traj.knots, traj.control_points, 3)(t), traj.position(t))
        assert r["options_hash"] == jb.options_hash(FAST) and r["stats"]["duration_s"] == pytest.approx(traj.duration)
        assert r["bucket"] == list(padded_sizes(r["stats"]["waypoints"], r["stats"]["spans"]))
    again = _run(listing, out)
    assert (again.planned, again.skipped) == (0, 3)
    (out / "b.trajectory.json").unlink()  # a lost file is planned again
    assert _run(listing, out).planned == 1 and (out / "b.trajectory.json").is_file()
    changed = _run(listing, out, FAST.replace(w_g=2e-4))  # other options: planned again
    assert changed.planned == 3 and {r["options_hash"] for r in latest(out).values()} == {jb.options_hash(FAST.replace(w_g=2e-4))}
    assert not [f for f in os.listdir(out) if f.endswith(".tmp")]


def test_a_failing_character_is_recorded_retried_once_and_the_run_goes_on(tmp_path):
    listing = stroke_files(tmp_path / "in", ["a", "b"], bad=["broken"])
    out = tmp_path / "out"
    s = _run(listing, out)
    assert s.planned == 2 and s.failed == {"SourceError": 1}
    bad = latest(out)["broken"]
    assert bad["status"] == "failed" and bad["attempt"] == 1 and "point 1" in bad["error"] and "\n" not in bad["error"]
    assert not (out / "broken.trajectory.json").exists()
    s2 = _run(listing, out)  # retried once ...
    assert (s2.planned, s2.failed, s2.skipped) == (0, {"SourceError": 1}, 2) and latest(out)["broken"]["attempt"] == 2
    s3 = _run(listing, out)  # ... then left alone
    assert (s3.failed, s3.skipped_failed) == ({}, 1)
    assert _run(listing, out, retry_failed=True).failed == {"SourceError": 1}


def _fake_planner(fail: str, *, when: str = "planning"):
    """plan_prepared as the pipeline documents it (one Plan or PlanFailure per character), with a
    failure for ``fail`` when ``planning``, or prepare raising for it when ``loading``; records the
    batches plan_prepared was given."""
    import jaxcalli.pipeline as pipeline

    real_plan, real_prepare, calls = pipeline.plan_prepared, pipeline.prepare, []

    def prepare(source, options, *, name, label, progress=None):
        if when == "loading" and name == fail:
            raise jc.SourceError(f"{fail}: unreadable")
        return real_prepare(source, options, name=name, label=label, progress=progress)

    def plan_prepared(prepared, options, *, progress=None):
        calls.append([p.name for p in prepared])
        return [
            pipeline.PlanFailure(p.name, p.label, PlanCheckError(f"{p.name}: the plan fails its checks: made up"))
            if p.name == fail
            else real_plan([p], FAST)[0]
            for p in prepared
        ]

    return prepare, plan_prepared, calls


def test_a_character_failing_inside_a_batch_costs_only_itself(tmp_path, monkeypatch):
    listing = stroke_files(tmp_path / "in", ["a", "b", "c", "d"])
    prepare, fake, calls = _fake_planner("c")
    monkeypatch.setattr("jaxcalli.pipeline.plan_prepared", fake)
    s = _run(listing, tmp_path / "out", batch_size=4)
    assert s.planned == 3 and s.failed == {"PlanCheckError": 1}
    assert calls == [["a", "b", "c", "d"]]  # failures are values: nobody is planned again
    assert latest(tmp_path / "out")["c"]["error"] == "c: the plan fails its checks: made up"


def test_a_character_failing_to_load_in_a_batch_costs_only_itself(tmp_path, monkeypatch):
    """A task's entries that bring no prepared path (not sized in this run) are prepared in the
    task: one that fails there costs only itself."""
    from jaxcalli.batch.tasks import Entry, plan_task
    from jaxcalli.sources import load

    stroke_files(tmp_path, ["a", "b", "c"])
    entries = [Entry(n, n, load(tmp_path / f"{n}.json")[0]) for n in "abc"]
    prepare, fake, calls = _fake_planner("b", when="loading")
    monkeypatch.setattr("jaxcalli.pipeline.plan_prepared", fake)
    monkeypatch.setattr("jaxcalli.pipeline.prepare", prepare)
    results = plan_task(entries, FAST).results
    assert [r.reason for r in results] == [None, "SourceError", None] and results[1].error == "b: unreadable"
    assert calls == [["a", "c"]]  # the others of its batch are planned together, once


def test_a_character_failing_to_load_costs_only_itself(tmp_path, monkeypatch):
    listing = stroke_files(tmp_path / "in", ["a", "b", "c"])
    prepare, fake, calls = _fake_planner("b", when="loading")
    monkeypatch.setattr("jaxcalli.pipeline.plan_prepared", fake)
    monkeypatch.setattr("jaxcalli.pipeline.prepare", prepare)
    s = _run(listing, tmp_path / "out", batch_size=4)
    assert s.planned == 2 and s.failed == {"SourceError": 1}
    assert calls == [["a", "c"]]  # recorded at the sizing; the others planned together, once
    assert latest(tmp_path / "out")["b"]["error"] == "b: unreadable"


def test_a_real_planning_failure_in_a_bucket_leaves_the_others_planned(tmp_path, monkeypatch):
    """No planner faked: the path of ``c`` (the longer stroke, not at 45°: another size of the same
    bucket, one batch) gets two waypoints with one time, the defect that failed 郡 and six of its
    bucket-mates."""
    import jaxcalli.pipeline as pipeline

    real = pipeline.build_waypoints

    def repeated_time(board, options):
        wp = real(board, options)
        dx, dy = np.abs(np.ptp(np.asarray(board.strokes[0].points), axis=0))
        if abs(dx - dy) <= 1e-9 * dx:  # the diagonal of a, b and d
            return wp
        times = wp.times.copy()
        times[30] = times[29]
        return wp._replace(times=times)

    monkeypatch.setattr(pipeline, "build_waypoints", repeated_time)
    listing = stroke_files(tmp_path / "in", ["a", "b", "c", "d"], longer=["c"])
    s = _run(listing, tmp_path / "out", SHORT_RESEGMENT, batch_size=4)
    assert s.planned == 3 and s.failed == {"InputError": 1}
    recs = latest(tmp_path / "out")
    assert len({tuple(r["bucket"]) for r in recs.values()}) == 1  # c was in the others' bucket
    assert all(recs[k]["status"] == "done" and recs[k]["stats"]["resegment"]["batched"] for k in "abd")
    assert recs["c"]["error"].split(": ")[0].endswith("c.json") and "times[30]" in recs["c"]["error"], recs["c"]["error"]


@pytest.mark.skipif(len(getattr(os, "sched_getaffinity", lambda _: ())(0)) < 2, reason="needs two CPUs to pin two workers to")
def test_local_workers_get_a_cpu_each_and_the_clients_compilation_cache(tmp_path, monkeypatch):
    import jax

    from jaxcalli.batch.executors import LocalProcesses

    monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR", raising=False)  # the workers' cache must come from the client's config
    before = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", str(tmp_path / "cache"))
    try:
        pool = LocalProcesses(2)
        outcomes = list(pool.run(worker_setup, [(1.5,), (1.5,)]))
        pool.close()
    finally:
        jax.config.update("jax_compilation_cache_dir", before)
    assert all(error is None for _, _, error in outcomes), outcomes
    pids, cpus, caches = zip(*(result for _, result, _ in outcomes))
    assert pool.pinned and len(set(pids)) == 2
    assert all(len(c) == 1 for c in cpus) and cpus[0] != cpus[1]  # one CPU each, not the same one
    assert set(caches) == {str(tmp_path / "cache")}
    unpinned = LocalProcesses(2, pin=False)  # no process starts before a task is submitted
    assert not unpinned.pinned and "one per CPU" not in unpinned.description
    unpinned.close()


def test_the_batched_program_compiles_once_per_bucket(tmp_path):
    import jax

    jax.clear_caches()  # a program another test of this worker compiled would not compile here again
    names = [f"k{i}" for i in range(6)]
    listing = stroke_files(tmp_path / "in", names, longer=names[3:])  # two sizes of one bucket
    s = _run(listing, tmp_path / "out", SHORT_RESEGMENT, batch_size=2)  # three batches
    assert s.planned == 6 and s.batched_compiles[0] > 0 and s.repeated_compiles == 0
    recs = latest(tmp_path / "out")
    assert len({r["stats"]["waypoints"] for r in recs.values()}) == 2 and len({tuple(r["bucket"]) for r in recs.values()}) == 1
    assert all(r["stats"]["times"] == "re-segmented" and r["stats"]["resegment"]["batched"] for r in recs.values())


def test_a_second_character_of_a_bucket_compiles_nothing(tmp_path):
    """Every program of a character's plan is shaped by its bucket, none by its own size: after one
    character of a bucket, another of a different size in that bucket compiles no XLA program."""
    import jax

    from jaxcalli.batch.run import task_options
    from jaxcalli.batch.tasks import Entry, plan_task
    from jaxcalli.sources import load

    jax.clear_caches()  # so that the first character compiles (or loads) its bucket's programs here
    stroke_files(tmp_path, ["a", "b"], longer=["b"])
    entries = [Entry(n, n, load(tmp_path / f"{n}.json")[0]) for n in ("a", "b")]
    options = task_options(SHORT_RESEGMENT)
    first = plan_task(entries[:1], options)
    second = plan_task(entries[1:], options)
    sizes = [r.trajectory.stats["waypoints"] for r in first.results + second.results]
    assert sizes[0] != sizes[1], sizes  # two sizes of one bucket
    assert first.compiles.batched[0] + first.compiles.per_character[0] > 0, first.compiles
    assert second.compiles == ((0, 0.0), (0, 0.0)), second.compiles


def test_planning_here_needs_float64(tmp_path):
    import jax

    jax.config.update("jax_enable_x64", False)
    try:
        with pytest.raises(jc.PrecisionError):
            _run("一", tmp_path / "out")
    finally:
        jax.config.update("jax_enable_x64", True)


# --------------------------------------------------------------------------- command


@pytest.mark.parametrize(
    "args, message",
    [
        ([], "give either SPEC"),
        (["一", "--kanjivg", "all"], "give either SPEC"),
        (["一", "--dask", "local", "--scheduler", "tcp://127.0.0.1:1"], "not both"),
        (["一", "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"], "--workers is for local runs"),
    ],
)
def test_command_refuses_contradictory_arguments_in_one_line(tmp_path, capsys, args, message):
    from jaxcalli.cli import main

    assert main(["batch", *args, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_command_plans_a_list_and_prints_the_summary(tmp_path, capsys):
    from jaxcalli.cli import main

    listing = stroke_files(tmp_path / "in", ["a", "b"], bad=["broken"])
    assert main(["batch", str(listing), "--out", str(tmp_path / "out"), "--no-resegment"]) == 0
    err = capsys.readouterr().err
    assert "done: 2 planned, 1 failed" in err and "failed: 1 x SourceError" in err
    assert sorted(p.name for p in (tmp_path / "out").glob("*.trajectory.json")) == ["a.trajectory.json", "b.trajectory.json"]


def test_planning_uses_the_path_the_sizing_built(tmp_path, monkeypatch):
    """A sized entry carries its prepared path to the planning task, which then builds no path of its
    own (``prepare`` is not called) and plans what an unsized entry of the same file plans."""
    import jaxcalli.pipeline as pipeline
    from jaxcalli.batch.tasks import Entry, plan_task, size_task
    from jaxcalli.sources import load

    stroke_files(tmp_path, ["a"])
    entry = Entry("a", "a", load(tmp_path / "a.json")[0])
    (sized,) = size_task([entry], FAST)
    fresh = plan_task([entry], FAST).results[0].trajectory
    assert sized.reason is None and (sized.waypoints, sized.spans) == (fresh.stats["waypoints"], fresh.spans)
    monkeypatch.setattr(pipeline, "prepare", lambda *a, **k: pytest.fail("the path was built again"))
    reused = plan_task([entry._replace(prepared=sized.prepared)], FAST).results[0].trajectory
    np.testing.assert_array_equal(reused.spline.control_points, fresh.spline.control_points)
    assert float(reused.spline.duration) == float(fresh.spline.duration)
