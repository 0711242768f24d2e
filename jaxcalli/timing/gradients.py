"""The gradient of ``f(T)`` in the segment durations, by four methods (``gradient=``).

``"ad"`` (default)
    ``jax.grad`` of ``f`` through the QP solve. With the banded solver the solve is a
    ``lax.custom_linear_solve`` around a banded Cholesky (:mod:`jaxcalli.qp.banded`), so the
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
    ``(f(T + h g_i) - f(T - h g_i)) / (2 h)`` on the same directions, ``h = eps**(1/3) max(1, max T)``.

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

from .._checks import require_x64
from ..errors import InputError
from ..objective import MinJerkProblem
from ..options import GRADIENTS, MODES
from ..spans import spans_for
from .cost import SegmentCost, check_durations, check_solver, durations, segment_cost_for, split_bounds

__all__ = ["GRADIENTS", "MODES", "fd_directions", "gradient", "segment_cost_grad", "segment_stats"]


def fd_directions(mask: Array, mode: str) -> Array:
    """``(S, S)`` finite-difference directions, one per row (paper eq. 56).

    ``mode="free"``: ``g_i = e_i``. ``mode="fixed"``: ``g_i = e_i - (1 - e_i) / (S - 1)`` on the
    real segments (``mask``), zero sum. Rows and columns of padded segments are zero.
    """
    mask = jnp.asarray(mask, bool)
    m = mask.astype(jnp.float64)
    eye = jnp.eye(mask.shape[0]) * m[:, None] * m[None, :]
    if mode == "free":
        return eye
    count = jnp.sum(m)
    others = (m[:, None] * m[None, :] - eye) / jnp.maximum(count - 1.0, 1.0)
    return eye - others


def _fd_scale(mask: Array, mode: str) -> Array:
    """Factor turning the directional derivatives into the returned gradient (see module doc)."""
    if mode == "free":
        return jnp.asarray(1.0)
    count = jnp.sum(jnp.asarray(mask, jnp.float64))
    return jnp.where(count > 1.0, (count - 1.0) / jnp.maximum(count, 1.0), 0.0)


def _project(g: Array, mask: Array, mode: str) -> Array:
    if mode == "free":
        return g
    m = jnp.asarray(mask, g.dtype)
    mean = jnp.sum(g * m) / jnp.maximum(jnp.sum(m), 1.0)
    return (g - mean) * m


def gradient(be: SegmentCost, T: Array, mask: Array, method: str, mode: str, h: float | None, batched: bool = True) -> Array:
    """The gradient of ``f`` at ``T`` by ``method`` (traceable; ``mask`` marks real segments)."""
    if method == "ad":
        g = jax.grad(be.cost)(T)
    elif method == "envelope":
        sol = lax.stop_gradient(be.solve(T))
        g = jax.grad(lambda T_: be.lagrangian(T_, sol))(T)
    elif method in ("forward", "central"):
        directions = fd_directions(mask, mode)
        if h is None:
            h = 1e-6 if method == "forward" else float(np.finfo(np.float64).eps ** (1 / 3))
        step = h * jnp.maximum(1.0, jnp.max(T)) if method == "central" else jnp.asarray(h)
        run = jax.vmap(be.cost) if batched else (lambda Ts: lax.map(be.cost, Ts))
        if method == "forward":
            deriv = (run(T[None, :] + step * directions) - be.cost(T)) / step
        else:
            deriv = (run(T[None, :] + step * directions) - run(T[None, :] - step * directions)) / (2.0 * step)
        g = deriv * _fd_scale(mask, mode)
        return g * jnp.asarray(mask, g.dtype)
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
    batched: bool = True,
    bounds: Any = None,
    solver: str = "banded",
) -> Array:
    """Gradient of :func:`~jaxcalli.timing.segment_cost` in the durations (m^2/s), by ``gradient``.

    Args:
        problem: the problem (:func:`~jaxcalli.make_problem`).
        durations: ``(N - 1,)`` segment durations in seconds.
        spans: span count, default that of the problem's own plan.
        bounds: optional bounds, as :func:`~jaxcalli.timing.segment_cost`.
        solver: the QP solver, as :func:`~jaxcalli.timing.segment_cost`.
        gradient: ``"ad"``, ``"envelope"``, ``"forward"`` or ``"central"`` (module doc).
        mode: ``"free"``: the full gradient ``df/dT``; ``"fixed"``: its zero-sum projection
            (the gradient within fixed total time).
        h: finite-difference step in seconds (default: ``1e-6`` forward, the paper's;
            ``eps**(1/3)`` relative for central). Ignored by ``"ad"`` and ``"envelope"``.
        batched: finite differences as one ``vmap`` over the segments (default) or as a
            sequential ``lax.map``, one solve after another like the paper's loop.

    Returns:
        ``(N - 1,)`` gradient.
    """
    require_x64("segment_cost_grad")
    if mode not in MODES:
        raise InputError(f"mode must be 'fixed' (keep the total time) or 'free' (with a time cost k_T), got {mode!r}")
    if gradient not in GRADIENTS:
        raise InputError(f"gradient must be one of {GRADIENTS}, got {gradient!r}")
    spans = spans_for(problem, spans)
    box, velocity = split_bounds(bounds)
    solver = check_solver(solver, spans, box is not None)
    return _gradient_jit(problem, check_durations(problem, durations), box, spans, gradient, mode, h, batched, solver, velocity)


@functools.partial(jax.jit, static_argnames=("spans", "method", "mode", "h", "batched", "solver", "velocity"))
def _gradient_jit(problem, T, box, spans, method, mode, h, batched, solver, velocity):
    mask = jnp.ones(T.shape, bool)
    be = segment_cost_for(problem, spans, solver, box, velocity)
    return gradient(be, T, mask, method, mode, h, batched)


def segment_stats(problem: MinJerkProblem, spans: int | None = None, *, bounds: Any = None, solver: str = "banded") -> dict:
    """``{"segment_cost": f, "segment_cost_grad": [df/dT_1, ...]}`` at the problem's own times.

    The two figures every trajectory file's ``stats`` carries: ``f`` without any time cost, and its
    full gradient with respect to the durations between consecutive waypoints, in order (AD).
    """
    spans = spans_for(problem, spans)
    box, velocity = split_bounds(bounds)
    solver = check_solver(solver, spans, box is not None)
    value, grad = _value_and_grad_jit(problem, box, spans, solver, velocity)
    return {"segment_cost": float(value), "segment_cost_grad": np.asarray(grad).tolist()}


@functools.partial(jax.jit, static_argnames=("spans", "solver", "velocity"))
def _value_and_grad_jit(problem, box, spans, solver, velocity) -> tuple[Array, Array]:
    be = segment_cost_for(problem, spans, solver, box, velocity)
    return jax.value_and_grad(be.cost)(durations(problem))
