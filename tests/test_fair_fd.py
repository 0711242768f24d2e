"""Finite differences fair to FD (issue 23, item 2): central FD within 1e-8 of AD at N = 320, the FD
error independent of where the board is, and the three forms (vmap, map, loop) the same numbers.

Compiling dominates here (each gradient program takes seconds to compile and milliseconds to run,
at N = 8 as at N = 320), so the tests run on two problems, the N = 320 spiral and issue 8's eight
points, and the programs of one (shape, gradient, mode) are compiled once and shared by the tests
that use them.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxcalli as jc
from jaxcalli import timing
from jaxcalli.timing.cost import segment_cost_for
from jaxcalli.timing.finite_differences import centred, fd_value


def _spiral(n: int, seed: int = 0):
    """``n`` waypoints on a two-turn spiral in a 1 m box, durations 0.3-0.7 s."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, n)
    r = 0.1 + 0.4 * s
    p = np.stack([r * np.cos(4 * np.pi * s), r * np.sin(4 * np.pi * s), 0.02 * np.sin(9 * s)], axis=1)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 0.7, n - 1))])
    return jc.make_problem(p, t)


def _rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(np.asarray(b))))


@pytest.fixture(scope="module")
def big():
    return _spiral(320)


@pytest.mark.parametrize("mode", timing.MODES)
def test_central_fd_is_within_1e8_of_ad_at_320(big, mode):
    problem, spans = big
    T = timing.durations(problem)
    ad = timing.segment_cost_grad(problem, T, spans, mode=mode)
    central = timing.segment_cost_grad(problem, T, spans, gradient="central", mode=mode)
    assert _rel(central, ad) <= 1e-8
    # The envelope formula is an independent check of AD itself.
    assert _rel(timing.segment_cost_grad(problem, T, spans, gradient="envelope", mode=mode), ad) <= 1e-10


def test_fd_error_does_not_depend_on_where_the_board_is(big):
    problem, spans = big
    T = timing.durations(problem)
    ad = timing.segment_cost_grad(problem, T, spans)
    errors = {}
    for shift in (0.0, 100.0):
        moved = problem._replace(waypoints=problem.waypoints + shift)
        errors[shift] = [_rel(timing.segment_cost_grad(moved, T, spans, gradient=g), ad) for g in ("central", "forward")]
    central, forward = errors[0.0]
    assert errors[100.0][0] <= 1e-8 and abs(errors[100.0][0] - central) <= 0.2 * central
    assert errors[100.0][1] <= 1e-5 and abs(errors[100.0][1] - forward) <= 0.2 * forward  # O(h), h = 1e-6


@pytest.fixture(scope="module")
def issue8():
    """Issue 8's eight points moved by 100 m, and their durations."""
    rng = np.random.default_rng(0)
    wp = np.c_[rng.uniform(0, 1, (8, 2)), np.zeros(8)] + 100.0
    T = np.array([1.0, 2, 2, 1, 2, 1, 2])
    problem, spans = jc.make_problem(wp, np.concatenate([[0.0], np.cumsum(T)]))
    return problem, spans, T


def test_the_issue_8_point_case_moved_by_100_m(issue8):
    """Before: forward 0.47 and central 0.07 off AD once the board was moved by 100 m."""
    problem, spans, T = issue8
    ad = jc.segment_cost_grad(problem, T, spans)
    assert _rel(jc.segment_cost_grad(problem, T, spans, gradient="central"), ad) <= 1e-8
    assert _rel(jc.segment_cost_grad(problem, T, spans, gradient="forward"), ad) <= 1e-5


@functools.partial(jax.jit, static_argnames="spans")
def _values(problem, T, spans):
    """``(fd_value of the centred problem, objective as a sum of squares)`` at ``T``, in one program."""
    be = segment_cost_for(problem, spans)
    return fd_value(centred(be), T), be.objective(T, be.solve(T))


def test_fd_value_is_f_and_translation_invariant(big):
    problem, spans = big
    T = timing.durations(problem)
    f = float(timing.segment_cost(problem, T, spans))
    fair, stable = (float(v) for v in _values(problem, T, spans))  # stable: the same f as a sum of squares
    assert abs(fair - stable) <= 1e-13 * stable
    assert abs(stable - f) <= 1e-9 * f  # segment_cost's value carries the rounding of sum w |d|^2
    moved, _ = _values(problem._replace(waypoints=problem.waypoints + 100.0), T, spans)
    assert abs(float(moved) - stable) <= 1e-12 * stable


def test_the_three_fd_forms_give_the_same_numbers(issue8):
    """On the issue-8 problem in free mode (its AD and vmap programs are the issue-8 test's): the forms
    differ only in how they run the solves; the fixed-mode directions are the N = 320 test's."""
    problem, spans, T = issue8
    ad = timing.segment_cost_grad(problem, T, spans)
    forms = {fd: timing.segment_cost_grad(problem, T, spans, gradient="central", fd=fd) for fd in ("vmap", "map", "loop")}
    assert _rel(forms["map"], forms["vmap"]) <= 1e-9
    assert _rel(forms["loop"], forms["vmap"]) <= 1e-9
    assert _rel(forms["vmap"], ad) <= 1e-8
    legacy = timing.segment_cost_grad(problem, T, spans, gradient="central", batched=False)
    np.testing.assert_array_equal(legacy, forms["map"])


def test_bad_fd_form_is_refused():
    problem, spans = _spiral(6)
    with pytest.raises(jc.InputError, match="fd must be one of"):
        jc.segment_cost_grad(problem, timing.durations(problem), spans, gradient="central", fd="python")


def test_central_step_is_from_the_scale_of_f_and_t():
    from jaxcalli.timing.finite_differences import FD_NOISE, central_step

    T = jnp.array([0.5, 0.2, 0.9, 0.4])
    assert float(central_step(T, jnp.ones(4, bool))) == pytest.approx((4 * FD_NOISE) ** (1 / 3) * 0.2, rel=1e-14)
    masked = central_step(jnp.array([0.5, 0.3, 0.0]), jnp.array([True, True, False]))  # padded segment ignored
    assert float(masked) == pytest.approx((2 * FD_NOISE) ** (1 / 3) * 0.3, rel=1e-14)
