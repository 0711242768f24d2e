"""The property-test audit of the public API (issue 23, item 6), the rest of ``jaxcalli.__all__``'s
functions: wrong types, shapes, values and keyword mix-ups drawn by hypothesis each raise an
``InputError`` naming the argument; ints, lists and float32 give what the float64 call gives.

Covered here: ``default_spans``, ``durations``, ``with_durations``, ``qp_data``, ``get_solver``,
``envelope_grad``, ``verify_bounds``, ``split_and_merge``, ``builtin_character``, ``load``,
``read_trajectory``, ``write_trajectory``, ``layout_character``, ``layout_text``,
``join_on_board``, ``build_waypoints``, ``check_plan``, ``plan_waypoints``, ``plan_batch``,
``fly_trajectories``, ``fly_files``, ``plan_character``, ``plan_characters`` and the option classes.
``shortest_feasible_duration`` is left out (see the note in issue 23). The first part:
``tests/test_api_audit.py``."""

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxcalli as jc
from jaxcalli.path.legs import turning_indices

N = 5
SPANS = 8
AUDIT = settings(max_examples=8, deadline=None)
#: values of the wrong kind for any argument that wants a problem, a character, options or a spline
JUNK = st.sampled_from([None, "x", 5, 1.5, True, [1, 2], (0.0,), {"a": 1}])
BAD_NUMBER = st.one_of(st.floats(max_value=0.0), st.sampled_from([float("nan"), float("inf"), "1", None]))


@pytest.fixture(scope="module")
def problem():
    p = np.c_[np.linspace(0, 1, N), np.linspace(0, 0.5, N) ** 2, np.zeros(N)]
    return jc.make_problem(p, np.arange(N, dtype=float), spans=SPANS)[0]


@pytest.fixture(scope="module")
def board():
    return jc.layout_character(jc.builtin_character("一"))


@pytest.fixture(scope="module")
def planned(problem):
    p = np.asarray(problem.waypoints)
    return jc.plan_waypoints(p, np.asarray(problem.times), spans=SPANS)


@AUDIT
@given(n=st.one_of(st.integers(max_value=1), st.sampled_from(["5", 5.5, None, True])), T=BAD_NUMBER)
def test_default_spans(n, T):
    with pytest.raises(jc.InputError, match="^n_waypoints must be an integer >= 2"):
        jc.default_spans(n, 4.0)
    with pytest.raises(jc.InputError, match="^duration must be a finite number > 0"):
        jc.default_spans(5, T)
    assert jc.default_spans(np.int64(11), np.float32(1.0)) == jc.default_spans(11, 1.0) == 20


@AUDIT
@given(junk=JUNK)
def test_durations_and_with_durations_want_a_problem(problem, junk):
    with pytest.raises(jc.InputError, match="^problem must be a jaxcalli.MinJerkProblem"):
        jc.durations(junk)
    with pytest.raises(jc.InputError, match="^problem must be a jaxcalli.MinJerkProblem"):
        jc.with_durations(junk, np.ones(N - 1))


@AUDIT
@given(shape=st.sampled_from([(0,), (N - 2,), (N,), (N - 1, 1), (1, N - 1), ()]))
def test_with_durations_of_a_wrong_shape(problem, shape):
    with pytest.raises(jc.InputError, match=rf"^durations must have shape \({N - 1},\)"):
        jc.with_durations(problem, np.ones(shape))


@AUDIT
@given(T=st.lists(st.integers(1, 5), min_size=N - 1, max_size=N - 1))
def test_durations_as_ints_and_lists_give_the_float64_numbers(problem, T):
    exact = jc.with_durations(problem, np.asarray(T, dtype=np.float64))
    for form in (T, np.asarray(T), np.asarray(T, dtype=np.float32)):
        got = jc.with_durations(problem, form)
        assert got.times.dtype == jnp.float64
        np.testing.assert_array_equal(got.times, exact.times)
        np.testing.assert_array_equal(jc.durations(got), jc.durations(exact))
    as_ints = problem._replace(times=jnp.asarray(np.cumsum([0, *T])))
    np.testing.assert_array_equal(jc.durations(as_ints), jc.durations(exact))


@AUDIT
@given(w_g=st.sampled_from([-1.0, 0.0, float("nan"), float("inf")]), width=st.sampled_from([1, 2, 4]))
def test_qp_data_checks_its_problem(problem, w_g, width):
    with pytest.raises(jc.InputError, match="^problem.w_g must be one finite number > 0"):
        jc.qp_data(problem._replace(w_g=jnp.asarray(w_g)), SPANS)
    with pytest.raises(jc.InputError, match=r"^problem.waypoints must have shape \(N, 3\)"):
        jc.qp_data(problem._replace(waypoints=jnp.zeros((N, width))), SPANS)


def test_qp_data_of_float32_and_int_fields_is_the_float64_qp(problem):
    lower = problem._replace(waypoints=problem.waypoints.astype(jnp.float32), times=jnp.arange(N))
    exact = jc.qp_data(problem._replace(waypoints=jnp.asarray(np.float32(problem.waypoints), jnp.float64)), SPANS)
    got = jc.qp_data(lower, SPANS)
    for a, b in zip(got, exact):
        assert a.dtype == jnp.float64
        np.testing.assert_array_equal(a, b)


@AUDIT
@given(spans=st.sampled_from([0, -1, 2.5, "8", None, True]), solver=st.sampled_from(["band", "KKT", "", None, 3]))
def test_get_solver(spans, solver):
    with pytest.raises(jc.InputError, match="^spans must be an integer >= 1"):
        jc.get_solver("kkt", spans)
    with pytest.raises(jc.InputError, match="^solver must be one of"):
        jc.get_solver(solver, SPANS)
    with pytest.raises(jc.InputError, match="^on_failure must be one of"):
        jc.get_solver("proxsuite", SPANS, on_failure=str(solver))


@AUDIT
@given(junk=JUNK, spans=st.sampled_from([0, 3, 8.0, "8", None]))
def test_envelope_grad(problem, junk, spans):
    bounds = jc.BoundSpec(max_accel=0.6).bounds()
    with pytest.raises(jc.InputError, match="^bounds must be a jaxcalli.Bounds"):
        jc.envelope_grad(problem, junk, SPANS)
    with pytest.raises(jc.InputError, match="^bounds must be a jaxcalli.Bounds"):
        jc.envelope_grad(problem, jc.BoundSpec(max_accel=0.6), SPANS)  # the spec, not its boxes
    with pytest.raises(jc.InputError, match="^problem must be a jaxcalli.MinJerkProblem"):
        jc.envelope_grad(junk, bounds, SPANS)
    with pytest.raises(jc.InputError, match="^spans must be an integer >= 4"):
        jc.envelope_grad(problem, bounds, spans)


def test_envelope_grad_of_int_times_is_the_float64_gradient(problem):
    bounds = jc.BoundSpec(max_accel=0.6).bounds()
    value, (g, _) = jc.envelope_grad(problem, bounds, SPANS)
    value_i, (g_i, _) = jc.envelope_grad(problem._replace(times=jnp.arange(N)), bounds, SPANS)
    assert value_i == value
    np.testing.assert_array_equal(g_i.waypoints, g.waypoints)


@AUDIT
@given(junk=JUNK, samples=st.sampled_from([0, -1, 3.5, "32", None]))
def test_verify_bounds(planned, junk, samples):
    with pytest.raises(jc.InputError, match="^spline must be a jaxcalli.Spline"):
        jc.verify_bounds(junk)
    if junk is not None:  # None is the documented default spec
        with pytest.raises(jc.InputError, match="^spec must be a jaxcalli.BoundSpec"):
            jc.verify_bounds(planned.spline, junk)
    with pytest.raises(jc.InputError, match="^samples_per_span must be an integer >= 1"):
        jc.verify_bounds(planned.spline, None, samples)
    assert jc.verify_bounds(planned.spline, None, np.int64(4)) == jc.verify_bounds(planned.spline, None, 4)


@AUDIT
@given(points=st.sampled_from(["abc", [["a", "b"]], np.ones(5), np.ones((4, 3)), np.full((3, 2), np.nan)]))
def test_split_and_merge(points):
    with pytest.raises(jc.InputError, match="^points "):
        jc.split_and_merge(points)
    xy = [[0, 0], [1, 1], [2, 0], [3, 0]]
    exact = jc.split_and_merge(np.asarray(xy, dtype=np.float64), 0.1)
    for form in (xy, np.asarray(xy), np.asarray(xy, dtype=np.float32)):
        np.testing.assert_array_equal(jc.split_and_merge(form, 0.1), exact)


@AUDIT
@given(char=st.sampled_from([5, None, "", "山川", b"x"]), box=BAD_NUMBER)
def test_builtin_character(char, box):
    with pytest.raises(jc.InputError, match="one at a time|not among|must be"):
        jc.builtin_character(char)
    with pytest.raises(jc.InputError, match="^box must be a finite number > 0"):
        jc.builtin_character("山", box=box)
    with pytest.raises(jc.InputError, match="^chord_error must be a finite number > 0"):
        jc.builtin_character("山", chord_error=box)


@AUDIT
@given(path=st.sampled_from([5, None, 1.5, [b"a"], object()]))
def test_file_paths(planned, tmp_path_factory, path):
    with pytest.raises(jc.InputError, match="^path must be a file path"):
        jc.load(path)
    with pytest.raises(jc.InputError, match="^path must be a file path"):
        jc.read_trajectory(path)
    with pytest.raises(jc.InputError, match="^path must be a file path"):
        jc.write_trajectory(planned, path)
    with pytest.raises(jc.InputError, match=r"^paths\[\] must be a file path"):
        jc.fly_files([path], tmp_path_factory.mktemp("fly"))


@AUDIT
@given(junk=JUNK)
def test_write_trajectory_wants_a_trajectory(tmp_path_factory, junk):
    out = tmp_path_factory.mktemp("write") / "t.json"
    with pytest.raises(jc.InputError, match="^trajectory must be a jaxcalli.Trajectory"):
        jc.write_trajectory(junk, out)
    assert not out.exists()


@AUDIT
@given(junk=JUNK, origin=st.sampled_from([(np.nan, 0.0), (0.0, np.inf), (0, 0, 0), (1.0,), "ab", None]))
def test_layout(junk, origin):
    ch = jc.builtin_character("一")
    with pytest.raises(jc.InputError, match="^ch must be a jaxcalli.Character"):
        jc.layout_character(junk)
    with pytest.raises(jc.InputError, match="^options must be a jaxcalli.LayoutOptions"):
        jc.layout_character(ch, junk)
    with pytest.raises(jc.InputError, match="^origin "):
        jc.layout_character(ch, origin=origin)
    with pytest.raises(jc.InputError, match=r"^chars(\[1\])? must be"):
        jc.layout_text([ch, junk] if not isinstance(junk, str) else junk)
    with pytest.raises(jc.InputError, match="^chars|^join_on_board needs"):
        jc.join_on_board([] if junk is None else [junk])
    a = jc.layout_character(ch, origin=(np.int64(2), np.float32(0.5)))
    b = jc.layout_character(ch, origin=(2.0, 0.5))
    for s, t in zip(a.strokes, b.strokes):
        np.testing.assert_array_equal(s.points, t.points)


@AUDIT
@given(junk=JUNK, indices=st.sampled_from([[], [[0, 99]], [[-1, 0]], [[1, 0]], [[0.0, 1.0]], "ab", [[0, 1], [0, 1]]]))
def test_build_waypoints(board, junk, indices):
    with pytest.raises(jc.InputError, match="^board must be a jaxcalli.Character"):
        jc.build_waypoints(junk)
    with pytest.raises(jc.InputError, match="^options must be a jaxcalli.PathOptions"):
        jc.build_waypoints(board, junk)
    with pytest.raises(jc.InputError, match=r"^indices(\[0\])? must"):
        jc.build_waypoints(board, indices=indices)
    auto = jc.build_waypoints(board)
    given_ = jc.build_waypoints(board, indices=[np.asarray(i, dtype=np.int32) for i in turning_indices(board)])
    np.testing.assert_array_equal(given_.points, auto.points)
    np.testing.assert_array_equal(given_.times, auto.times)


@AUDIT
@given(junk=JUNK, step=BAD_NUMBER)
def test_check_plan(planned, board, junk, step):
    wp = jc.build_waypoints(board)
    with pytest.raises(jc.InputError, match="^trajectory must be a jaxcalli.Trajectory"):
        jc.check_plan(junk, board, wp)
    with pytest.raises(jc.InputError, match="^board must be a jaxcalli.Character"):
        jc.check_plan(planned, junk, wp)
    with pytest.raises(jc.InputError, match="^wp must be a jaxcalli.Waypoints"):
        jc.check_plan(planned, board, junk)
    with pytest.raises(jc.InputError, match="^options must be a jaxcalli.PathOptions"):
        jc.check_plan(planned, board, wp, junk)
    with pytest.raises(jc.InputError, match="^step must be a finite number > 0"):
        jc.check_plan(planned, board, wp, step=step)


@AUDIT
@given(junk=JUNK, spans=st.sampled_from([[0], [3], [8.5], ["8"], [None], [8, 8]]))
def test_plan_batch(problem, junk, spans):
    with pytest.raises(jc.InputError, match=r"^problems\[0\] must be a jaxcalli.MinJerkProblem"):
        jc.plan_batch([junk])
    with pytest.raises(jc.InputError, match=r"^spans(\[0\])? "):
        jc.plan_batch([problem], spans, resegment=False)
    with pytest.raises(jc.InputError, match="^options must be a jaxcalli.TimingOptions"):
        jc.plan_batch([problem], options=junk)
    with pytest.raises(jc.InputError, match=r"^problems\[0\].w_g must be one finite number > 0"):
        jc.plan_batch([problem._replace(w_g=jnp.asarray(-1e-4))], resegment=False)


@AUDIT
@given(
    junk=st.sampled_from(["x", [1, 2], {"a": 1}, object()]),
    keyword=st.sampled_from(["spans", "w_g", "board_z", "solver", "bounds", "resegment"]),
)
def test_plan_waypoints_names_the_keyword(problem, junk, keyword):
    with pytest.raises(jc.InputError, match=keyword):
        jc.plan_waypoints(np.asarray(problem.waypoints), np.asarray(problem.times), **{keyword: junk})


@AUDIT
@given(junk=JUNK)
def test_fly_checks_before_flying(planned, tmp_path_factory, junk):
    with pytest.raises(jc.InputError, match=r"^trajectories\[1\] must be a jaxcalli.Trajectory"):
        jc.fly_trajectories([planned, junk])
    with pytest.raises(jc.InputError, match="^options must be a jaxcalli.FlightOptions"):
        jc.fly_trajectories([planned], options=junk)
    with pytest.raises(jc.InputError, match="^names must hold one entry per trajectory"):
        jc.fly_trajectories([planned], names=["a", "b"])
    with pytest.raises(jc.InputError, match="^sources must hold one entry per trajectory"):
        jc.fly_trajectories([planned], sources=[])
    missing = tmp_path_factory.mktemp("fly") / "missing.json"
    with pytest.raises(jc.InputError, match="missing.json: no such file"):
        jc.fly_files(str(missing), missing.parent)  # one path, not a list of characters


@AUDIT
@given(junk=st.sampled_from([5, None, 1.5, [1, 2], object()]))
def test_plan_character_refuses_what_is_not_a_source(junk):
    with pytest.raises(jc.InputError, match="source must be"):
        jc.plan_character(junk)
    with pytest.raises(jc.InputError, match="^options must be a jaxcalli.PlanOptions"):
        jc.plan_character("一", junk)
    with pytest.raises(jc.InputError, match="^names has 2 entries for 1 characters"):
        jc.plan_characters(["一"], names=["a", "b"])


@AUDIT
@given(
    cls_field=st.sampled_from(
        [
            ("TimingOptions", "tol"),
            ("TimingOptions", "min_segment_time"),
            ("PathOptions", "writing_speed"),
            ("PathOptions", "threshold"),
            ("LayoutOptions", "box"),
            ("PlanOptions", "w_g"),
            ("BoundSpec", "max_accel"),
            ("BoundSpec", "mass"),
        ]
    ),
    value=st.one_of(st.floats(max_value=0.0), st.sampled_from([float("nan"), float("inf"), "a"])),
)
def test_option_classes_refuse_a_bad_number_by_name(cls_field, value):
    cls, field = cls_field
    with pytest.raises(jc.InputError, match=f"^{field} must be"):
        getattr(jc, cls)(**{field: value})
