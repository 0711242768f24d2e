"""Finite differences of ``f(T)`` made fair to finite differences (the baselines AD is compared with).

What is differenced (:func:`fd_value`) is ``f`` evaluated as a sum of squares, with no constant
``sum w |d|^2`` to cancel against, each fit residual formed from control points relative to its
own waypoint, in a frame centred on the waypoints' mean (:func:`centred`; ``f`` is
translation-invariant, so moving the board does not change the FD error). Its rounding is then a
few ``eps`` relative to ``f`` rather than ``eps sum w |d|^2``. The central step
(:func:`central_step`) is chosen from that rounding, the segment count and the shortest segment.

The directions are the paper's (eq. 56, :func:`fd_directions`): ``g_i = e_i`` for free total time,
``g_i = e_i - (1 - e_i) / (S - 1)`` (zero sum) for fixed total time. ``D_i = g_i . grad f`` equals
``S / (S - 1)`` times the zero-sum projection of the gradient, so the differences are rescaled by
``(S - 1) / S`` (:func:`fd_scale`) and estimate the same vector as AD.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax.numpy as jnp
import numpy as np
from jax import Array

from ..objective import jerk_integral
from ..qp.banded import BAND, waypoint_basis
from ..status import Status
from .cost import SegmentCost

__all__ = [
    "FD_FORMS",
    "FD_NOISE",
    "PAPER_H",
    "central_step",
    "centred",
    "fd_directions",
    "fd_scale",
    "fd_value",
    "finite_difference",
]

FD_FORMS = ("vmap", "map", "loop")
"""How the perturbed solves run: ``"vmap"`` all as one ``jax.vmap``-ed batch in one compiled
program; ``"map"`` one after another inside one compiled program (``lax.map``); ``"loop"`` the
paper's loop, a Python loop calling one compiled ``f`` once per perturbed duration vector."""

FD_NOISE = 16 * float(np.finfo(np.float64).eps)
"""Relative rounding of :func:`fd_value` that :func:`central_step` assumes (measured about 5 eps at
N = 320 by the spread of central differences at small steps; 16 eps leaves room)."""

PAPER_H = 1e-6
"""The paper's forward-difference step (eq. 56), seconds: the default of ``gradient="forward"``."""


def centred(be: SegmentCost) -> SegmentCost:
    """``be`` with its waypoints moved by minus their mean: the same ``f`` (translation-invariant),
    with control points and waypoints of the size of the character rather than of its place."""
    d = be.problem.waypoints
    return dataclasses.replace(be, problem=be.problem._replace(waypoints=d - jnp.mean(d, axis=0, keepdims=True)))


def fd_value(be: SegmentCost, T: Array) -> Array:
    """``()`` ``f(T)`` (m^2) for finite differences: the solve's objective as a sum of squares, each
    fit residual ``S(t_k) - d_k = sum_a B_a(t_k) (x_{j+a} - d_k)`` (the basis sums to 1) formed from
    control points relative to its waypoint; NaN where the solve failed. Use it on :func:`centred`."""
    sol = be.solve(T)
    problem = be.timed(T)
    index, values, alpha = waypoint_basis(problem, be.tables)
    window = sol.x[index[:, None] + jnp.arange(BAND + 1, dtype=index.dtype)[None, :]]  # (N, 4, 3)
    residual = jnp.einsum("ka,kad->kd", values, window - problem.waypoints[:, None, :])
    fit = jnp.sum(problem.weights[:, None] * residual * residual)
    value = problem.w_g * jerk_integral(be.tables.coefficients, sol.x, alpha) + fit
    if be.tracked:  # + w P, the QP's own term (translation-invariant: an acceleration integral)
        value = value + be.tracking(T, sol)
    return jnp.where(jnp.all(sol.status == int(Status.SOLVED)), value, jnp.nan)


def central_step(T: Array, mask: Array) -> Array:
    """``()`` the central-difference step in seconds, ``(FD_NOISE S)**(1/3) min T`` over the ``S``
    real segments. It balances the truncation ``h^2 f^(3) / 6`` against the rounding
    ``FD_NOISE f / h`` where one duration moves about ``1/S`` of ``f`` (a segment's share) and
    ``f`` varies on the scale of the shortest segment (at N = 320, ``S = 319``: ``1e-4 min T``)."""
    m = jnp.asarray(mask, bool)
    count = jnp.sum(m.astype(jnp.float64))
    return (FD_NOISE * count) ** (1 / 3) * jnp.min(jnp.where(m, T, jnp.inf))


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


def fd_scale(mask: Array, mode: str) -> Array:
    """Factor turning the directional derivatives into the returned gradient (module doc)."""
    if mode == "free":
        return jnp.asarray(1.0)
    count = jnp.sum(jnp.asarray(mask, jnp.float64))
    return jnp.where(count > 1.0, (count - 1.0) / jnp.maximum(count, 1.0), 0.0)


def finite_difference(run: Callable, value: Callable, T: Array, mask: Array, method: str, mode: str, h: float | None) -> Array:
    """``(S,)`` forward (``method="forward"``) or central differences of ``value`` at ``T`` on
    :func:`fd_directions`; ``run`` maps ``value`` over the rows of an ``(S, S)`` array (a ``vmap``,
    a ``lax.map`` or a Python loop). ``h``: the step in seconds, default :data:`PAPER_H` forward,
    :func:`central_step` central."""
    directions = fd_directions(mask, mode)
    if h is not None:
        step = jnp.asarray(h, jnp.float64)
    else:
        step = jnp.asarray(PAPER_H) if method == "forward" else central_step(T, mask)
    if method == "forward":
        deriv = (run(T[None, :] + step * directions) - value(T)) / step
    else:
        deriv = (run(T[None, :] + step * directions) - run(T[None, :] - step * directions)) / (2.0 * step)
    g = deriv * fd_scale(mask, mode)
    return g * jnp.asarray(mask, g.dtype)
