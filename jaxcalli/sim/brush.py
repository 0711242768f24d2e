"""Brush on a linear bearing: contact with the board, bearing travel, friction, ink footprint width.

The brush hangs below the UAV on a linear bearing (paper, Fig. 3). Let ``d`` be how far the bristle
tip *would* be below the board surface with the bearing at rest (``d = board_z - tip_z``, ``d > 0``
in contact). The model is quasi-static (the brush mass is small):

1. ``0 < d <= d0``: the bristles compress, ``N = k_b d``; the shaft still sits on its bottom stop
   until the bristle force carries the brush's weight, ``d0 = m_b g / k_b``.
2. ``d0 < d <= d1``: the shaft slides up the bearing against its light return spring ``k_s``:
   bristles and spring in series, ``N = m_b g + k_e (d - d0)``, ``1/k_e = 1/k_b + 1/k_s``; the
   bearing compression is ``c = (N - m_b g) / k_s``.
3. ``d > d1`` (``c`` would exceed the travel): the shaft is on its top stop, ``N`` grows with the
   stop stiffness; this is a **bearing fault**.

The board pushes the UAV up with ``N`` and, while the tip moves, drags it with Coulomb friction
``mu N`` against the tip's horizontal velocity (smoothed near zero speed).

Ink footprint (a cone-tip brush): the bristles compress by ``delta = N / k_b`` and the footprint
width is ``w = tip_width + 2 spread delta``, clipped to ``max_width`` (the belly of the brush). So
the width grows with compression: steeply while the bristles take the weight, then slowly (the
bearing takes most of any further press), which is what the bearing is for.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .params import GRAVITY, BrushParams

__all__ = ["Contact", "contact", "descent_for_width", "footprint_width", "friction_force", "normal_force", "travel_descent"]


class Contact(NamedTuple):
    """Brush state for one descent ``d`` (m): force (N), bearing compression (m), width (m), fault."""

    in_contact: jax.Array
    normal: jax.Array
    bearing: jax.Array
    width: jax.Array
    fault: jax.Array


def _breakpoints(b: BrushParams):
    weight = b.mass * GRAVITY
    d0 = weight / b.bristle_stiffness
    n_travel = weight + b.bearing_stiffness * b.travel
    d1 = n_travel / b.bristle_stiffness + b.travel
    k_e = b.bristle_stiffness * b.bearing_stiffness / (b.bristle_stiffness + b.bearing_stiffness)
    return weight, d0, d1, n_travel, k_e


def normal_force(d, b: BrushParams):
    """Board reaction ``N`` (N) for the descent ``d`` (m), piecewise linear and continuous."""
    weight, d0, d1, n_travel, k_e = _breakpoints(b)
    n1 = b.bristle_stiffness * d
    n2 = weight + k_e * (d - d0)
    n3 = n_travel + b.stop_stiffness * (d - d1)
    return jnp.where(d <= 0.0, 0.0, jnp.where(d <= d0, n1, jnp.where(d <= d1, n2, n3)))


def footprint_width(normal, b: BrushParams):
    """Ink width (m) for the normal force ``normal`` (N); zero when the tip is off the board."""
    w = jnp.minimum(b.tip_width + 2.0 * b.spread * normal / b.bristle_stiffness, b.max_width)
    return jnp.where(normal > 0.0, w, 0.0)


def contact(d, b: BrushParams) -> Contact:
    """Everything about the brush for the descent ``d`` (m)."""
    weight, _, d1, _, _ = _breakpoints(b)
    n = normal_force(d, b)
    bearing = jnp.clip((n - weight) / b.bearing_stiffness, 0.0, b.travel)
    return Contact(in_contact=d > 0.0, normal=n, bearing=bearing, width=footprint_width(n, b), fault=d > d1)


def friction_force(normal, v_xy, b: BrushParams):
    """Coulomb friction (N, (2,)) of the bristles against the horizontal tip velocity ``v_xy``."""
    speed = jnp.sqrt(jnp.sum(v_xy**2) + b.friction_speed**2)
    return -b.friction * normal * v_xy / speed


def travel_descent(b: BrushParams) -> float:
    """The descent (m) at which the shaft reaches the top of the bearing's travel (``d1``): pressing
    further is a bearing fault."""
    return float(_breakpoints(b)[2])


def descent_for_width(width, b: BrushParams) -> np.ndarray:
    """The descent ``d`` (m) whose footprint is ``width`` (m): the inverse of
    ``footprint_width(normal_force(d))`` on ``(0, d1]`` (host NumPy, any shape).

    Widths at or below the bare tip give the touch (0); widths past the one at the end of the
    bearing's travel give ``d1`` (the caller limits the press further, see :mod:`jaxcalli.path.press`).
    """
    weight, d0, d1, _, k_e = _breakpoints(b)
    w = np.asarray(width, dtype=float)
    n = np.maximum(w - b.tip_width, 0.0) * b.bristle_stiffness / (2.0 * b.spread)
    d = np.where(n <= weight, n / b.bristle_stiffness, d0 + (n - weight) / k_e)
    return np.minimum(d, d1)
