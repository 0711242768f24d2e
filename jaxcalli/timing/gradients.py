"""The gradient of ``f(T)`` in the segment durations, by four methods (``gradient=``).

``"ad"`` (default)
    ``jax.grad`` of ``f`` through the QP solve. With the banded solver the solve is a
    ``lax.custom_linear_solve`` around a banded Cholesky (`jaxcalli.qp.banded`), so the
    backward pass is one more solve with the same factor; with ``solver="kkt"`` it goes through
    ``jnp.linalg.solve`` of the dense KKT matrix (which also reuses its LU factors).
``"envelope"``
    the envelope theorem: ``df/dT = dL/dT`` at the optimum, with the primal solution held fixed.
    For the equality QP the constraints ``A x = b`` do not depend on ``T``, so this is the partial
    derivative of the objective alone. One solve plus one explicit derivative: a cheap check.
``"forward"``
    the paper's eq. 56, ``(f(T + h g_i) - f(T)) / h`` with ``h = 1e-6`` s, one QP solve per segment.
    Directions ``g_i = e_i`` for free total time; for fixed total time the paper's zero-sum
    directions ``g_i = e_i - (1 - e_i) / (S - 1)`` (``S = N - 1`` segments).
``"central"``
    ``(f(T + h g_i) - f(T - h g_i)) / (2 h)`` on the same directions, two solves per segment, step
    ``h = (16 eps S)**(1/3) min T`` (`jaxcalli.timing.finite_differences.central_step`).

Both finite differences difference ``f`` computed fairly to FD (a sum of squares in a frame centred
on the waypoints: `jaxcalli.timing.finite_differences`), in one of three forms (``fd=``):
``"vmap"`` (default; every perturbed solve in one ``vmap``-ed batch), ``"map"`` (one after another
in one compiled program) or ``"loop"`` (the paper's loop: one compiled ``f`` called from Python
once per perturbed duration vector).

What is returned: with ``mode="free"`` the full gradient ``df/dT``; with ``mode="fixed"`` its
projection onto the plane ``sum(dT) = 0`` (remove the mean). The paper's zero-sum directional
derivatives ``D_i = g_i . grad f`` equal ``S / (S - 1)`` times that projection, so the finite
differences are rescaled by ``(S - 1) / S``, exactly, and every method estimates the same vector.
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array, lax

from .._checks import check_choice, check_problem, require_x64
from ..errors import InputError
from ..objective import MinJerkProblem
from ..options import GRADIENTS, MODES
from ..spans import spans_for
from .cost import SegmentCost, check_durations, check_solver, durations, segment_cost_for, split_bounds
from .finite_differences import FD_FORMS, centred, fd_directions, fd_value, finite_difference
from .finite_differences import fd_scale as _fd_scale  # noqa: F401  (the older private name, used by tests)

__all__ = ["FD_FORMS", "GRADIENTS", "MODES", "fd_directions", "gradient", "segment_cost_grad", "segment_stats"]


def _project(g: Array, mask: Array, mode: str) -> Array:
    if mode == "free":
        return g
    m = jnp.asarray(mask, g.dtype)
    mean = jnp.sum(g * m) / jnp.maximum(jnp.sum(m), 1.0)
    return (g - mean) * m


def gradient(be: SegmentCost, T: Array, mask: Array, method: str, mode: str, h: float | None, batched: bool = True) -> Array:
    """The gradient of ``f`` at ``T`` by ``method`` (traceable; ``mask`` marks real segments);
    finite differences in the ``"vmap"`` form (``batched``) or the ``"map"`` form (module doc)."""
    if method == "ad":
        g = jax.grad(be.cost)(T)
    elif method == "envelope":
        sol = lax.stop_gradient(be.solve(T))
        g = jax.grad(lambda T_: be.lagrangian(T_, sol))(T)
    elif method in ("forward", "central"):
        fair = centred(be)
        value = lambda T_: fd_value(fair, T_)
        run = jax.vmap(value) if batched else (lambda Ts: lax.map(value, Ts))
        return finite_difference(run, value, T, mask, method, mode, h)
    else:
        raise InputError(f"gradient must be one of {GRADIENTS}, got {method!r}")
    return _project(g, mask, mode) * jnp.asarray(mask, g.dtype)


def segment_cost_grad(
    problem: MinJerkProblem,
    durations: Array,
    spans: int | None = None,
    *,
    gradient: str = "ad",
    mode: str = "free",
    h: float | None = None,
    fd: str = "vmap",
    batched: bool | None = None,
    bounds: Any = None,
    solver: str = "banded",
) -> Array:
    """Gradient of `jaxcalli.timing.segment_cost` in the durations (m^2/s), by ``gradient``.

    Args:
        problem: the problem (`jaxcalli.make_problem`).
        durations: ``(N - 1,)`` segment durations in seconds.
        spans: span count, default that of the problem's own plan.
        bounds: optional bounds, as `jaxcalli.timing.segment_cost`.
        solver: the QP solver, as `jaxcalli.timing.segment_cost`.
        gradient: ``"ad"``, ``"envelope"``, ``"forward"`` or ``"central"`` (module doc).
        mode: ``"free"``: the full gradient ``df/dT``; ``"fixed"``: its zero-sum projection
            (the gradient within fixed total time).
        h: finite-difference step in seconds (default: ``1e-6`` forward, the paper's;
            ``(16 eps S)**(1/3) min T`` central, ``S`` segments). Ignored by ``"ad"`` and ``"envelope"``.
        fd: how finite differences run their solves: ``"vmap"`` (one batched program),
            ``"map"`` (sequential, in one compiled program) or ``"loop"`` (the paper's Python loop
            of compiled ``f`` calls; call it eagerly, not under ``jit``).
        batched: the older spelling of ``fd``: False means ``fd="map"``, True ``fd="vmap"``.

    Returns:
        ``(N - 1,)`` gradient.
    """
    require_x64("segment_cost_grad")
    problem = check_problem(problem, spans)
    if mode not in MODES:
        raise InputError(f"mode must be 'fixed' (keep the total time) or 'free' (with a time cost k_T), got {mode!r}")
    check_choice(gradient, GRADIENTS, "gradient")
    check_choice(fd, FD_FORMS, "fd")
    if batched is not None:
        fd = "vmap" if batched else "map"
    spans = spans_for(problem, spans)
    box, velocity = split_bounds(bounds)
    solver = check_solver(solver, spans, box is not None)
    T = check_durations(problem, durations)
    if fd == "loop" and gradient in ("forward", "central"):
        return _fd_loop(problem, T, box, spans, gradient, mode, h, solver, velocity)
    return _gradient_jit(problem, T, box, spans, gradient, mode, h, fd == "vmap", solver, velocity)


@functools.partial(jax.jit, static_argnames=("spans", "method", "mode", "h", "batched", "solver", "velocity"))
def _gradient_jit(problem, T, box, spans, method, mode, h, batched, solver, velocity):
    mask = jnp.ones(T.shape, bool)
    be = segment_cost_for(problem, spans, solver, box, velocity)
    return gradient(be, T, mask, method, mode, h, batched)


@functools.partial(jax.jit, static_argnames=("spans", "solver", "velocity"))
def _fd_value_jit(problem, T, box, spans, solver, velocity):
    return fd_value(centred(segment_cost_for(problem, spans, solver, box, velocity)), T)


def _fd_loop(problem, T, box, spans, method, mode, h, solver, velocity) -> Array:
    """The paper's loop: one call of the compiled :func:`fd_value` per perturbed duration vector."""
    value = lambda T_: _fd_value_jit(problem, T_, box, spans, solver, velocity)
    run = lambda Ts: jnp.stack([value(row) for row in Ts])
    return finite_difference(run, value, T, jnp.ones(T.shape, bool), method, mode, h)


def segment_stats(problem: MinJerkProblem, spans: int | None = None, *, bounds: Any = None, solver: str = "banded") -> dict:
    """``{"segment_cost": f, "segment_cost_grad": [df/dT_1, ...]}`` at the problem's own times.

    The two figures every trajectory file's ``stats`` carries: ``f`` without any time cost, and its
    full gradient with respect to the durations between consecutive waypoints, in order (AD).
    """
    problem = check_problem(problem, spans)
    spans = spans_for(problem, spans)
    box, velocity = split_bounds(bounds)
    solver = check_solver(solver, spans, box is not None)
    value, grad = _value_and_grad_jit(problem, box, spans, solver, velocity)
    return {"segment_cost": float(value), "segment_cost_grad": np.asarray(grad).tolist()}


@functools.partial(jax.jit, static_argnames=("spans", "solver", "velocity"))
def _value_and_grad_jit(problem, box, spans, solver, velocity) -> tuple[Array, Array]:
    be = segment_cost_for(problem, spans, solver, box, velocity)
    return jax.value_and_grad(be.cost)(durations(problem))
