"""Clamped, uniform, cubic B-splines on ``[0, T]`` as JAX functions (paper sec. 5, eq. 16-31, 45-52).

A spline with ``m`` spans lives on the normalised parameter ``u = alpha t`` with ``alpha = m / T``
and the clamped knot vector ``[0, 0, 0, 0, 1, 2, ..., m - 1, m, m, m, m]`` (``m + 7`` knots,
``m + 3`` basis functions ``F_i``, so ``m + 3`` control points per axis). On span ``j``
(``u in [j, j + 1]``, local parameter ``r = u - j``) exactly four basis functions,
``F_j .. F_{j+3}``, are non-zero, and each is a cubic polynomial in ``r``. Those polynomials are
built once per ``m`` by the Cox-de Boor recursion (exact rational arithmetic on integer knots),
and cached; everything that depends on the times or on ``T`` is a JAX expression, so it works
under ``jit``, ``vmap`` and ``grad`` (also with respect to ``t`` and ``T``).

Shapes are static: the number of spans ``m`` is a Python int (for a :class:`Spline`, it is
``control_points.shape[0] - 3``). Time derivatives carry the chain-rule factor ``alpha**order``.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from fractions import Fraction
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.typing import ArrayLike

__all__ = [
    "DEGREE",
    "Spline",
    "acceleration_map",
    "basis_matrix",
    "evaluate",
    "derivative_maps_unit",
    "evaluate_numpy",
    "evaluate_numpy_orders",
    "jerk_gram",
    "jerk_gram_band_unit",
    "jerk_gram_unit",
    "knot_vector",
    "locate",
    "span_coefficients",
    "span_polynomials",
    "unit_knots",
    "velocity_map",
]

DEGREE = 3
"""Polynomial degree of every spline in jaxcalli (cubic: C2, so the RPT controller gets p, v, a)."""


class Spline(NamedTuple):
    """A clamped uniform cubic B-spline on ``[0, duration]``.

    Attributes:
        control_points: ``(m + 3, d)`` control points (metres for a trajectory).
        duration: ``()`` total time ``T`` in seconds.
    """

    control_points: Array
    duration: Array

    @property
    def spans(self) -> int:
        """The static number of spans ``m``."""
        return np.shape(self.control_points)[0] - DEGREE

    def knots(self) -> Array:
        """``(m + 7,)`` knot vector in seconds."""
        return knot_vector(self.spans, self.duration)

    def __call__(self, t: ArrayLike, order: int = 0) -> Array:
        return evaluate(self, t, order)


def _check_spans(spans: int) -> int:
    if not isinstance(spans, (int, np.integer)) or isinstance(spans, bool) or spans < 1:
        from .errors import InputError

        raise InputError(f"spans must be an integer >= 1, got {spans!r}")
    return int(spans)


@functools.lru_cache(maxsize=64)
def _span_coefficients_np(spans: int) -> np.ndarray:
    """``(m, 4, 4)`` array ``C``: ``F_{j+a}(j + r) = sum_p C[j, a, p] r**p`` on span ``j``."""
    m = spans
    knots = [0] * DEGREE + list(range(m + 1)) + [m] * DEGREE  # m + 7 integer knots
    out = np.zeros((m, DEGREE + 1, DEGREE + 1))
    for j in range(m):
        mu = j + DEGREE  # knots[mu] == j, knots[mu + 1] == j + 1
        # Polynomials in r as lists of Fractions, lowest power first.
        basis = {mu: [Fraction(1)]}
        for p in range(1, DEGREE + 1):
            new = {}
            for i in range(mu - p, mu + 1):
                acc = [Fraction(0)] * (p + 1)
                left, right = basis.get(i), basis.get(i + 1)
                den = knots[i + p] - knots[i]
                if left is not None and den != 0:
                    # (u - k_i) / den, u = j + r
                    lin = [Fraction(j - knots[i], den), Fraction(1, den)]
                    acc = _poly_add(acc, _poly_mul(lin, left))
                den = knots[i + p + 1] - knots[i + 1]
                if right is not None and den != 0:
                    # (k_{i+p+1} - u) / den
                    lin = [Fraction(knots[i + p + 1] - j, den), Fraction(-1, den)]
                    acc = _poly_add(acc, _poly_mul(lin, right))
                new[i] = acc
            basis = new
        for a in range(DEGREE + 1):
            coeffs = basis[j + a]
            out[j, a, : len(coeffs)] = [float(c) for c in coeffs]
    out.setflags(write=False)
    return out


def _poly_mul(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:
    out = [Fraction(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for k, y in enumerate(b):
            out[i + k] += x * y
    return out


def _poly_add(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:
    n = max(len(a), len(b))
    a = a + [Fraction(0)] * (n - len(a))
    b = b + [Fraction(0)] * (n - len(b))
    return [x + y for x, y in zip(a, b)]


def span_coefficients(spans: int) -> np.ndarray:
    """Per-span polynomial coefficients of the basis in the local parameter (a constant).

    Returns:
        ``(m, 4, 4)`` read-only numpy array ``C`` with ``F_{j+a}(j + r) = sum_p C[j, a, p] r**p``
        for ``r in [0, 1]``.
    """
    return _span_coefficients_np(_check_spans(spans))


def unit_knots(spans: int) -> np.ndarray:
    """``(m + 7,)`` clamped uniform knots in ``u``: ``[0, 0, 0, 0, 1, ..., m - 1, m, m, m, m]`` (numpy)."""
    m = int(spans)
    return np.concatenate([np.zeros(DEGREE), np.arange(m + 1.0), np.full(DEGREE, float(m))])


def knot_vector(spans: int, duration: ArrayLike) -> Array:
    """``(m + 7,)`` clamped uniform knot vector on ``[0, duration]``, in seconds."""
    m = _check_spans(spans)
    return jnp.asarray(duration) / m * unit_knots(m)


def locate(t: Array, spans, duration: Array) -> tuple[Array, Array, Array]:
    """Span index ``(K,)`` int32, local parameter ``r`` ``(K,)`` and ``alpha = m / T``.

    ``spans`` is a Python int or a traced integer (padded batches). Times outside ``[0, T]`` are
    evaluated on the first or last span's polynomial (extrapolated); the right end ``t = T``
    belongs to the last span, so it is exact there. At an inner knot the span on the right is
    used (right-continuous, like scipy), also when rounding puts ``u`` a few ulps below the
    integer; ``r`` may then be -1e-15, which the polynomial does not mind.
    """
    alpha = spans / duration
    u = t * alpha
    nudge: np.floating | Array
    if isinstance(spans, (int, np.integer)):
        nudge = 16 * jnp.finfo(u.dtype).eps * max(1, spans)
    else:
        nudge = 16 * jnp.finfo(u.dtype).eps * jnp.maximum(1.0, spans)
    index = jnp.clip(jnp.floor(u + nudge), 0, spans - 1)
    r = u - index
    return index.astype(jnp.int32), r, alpha


_FALLING = ((1, 1, 1, 1), (0, 1, 2, 3), (0, 0, 2, 6), (0, 0, 0, 6))


def _local_basis(t: Array, spans: int, duration: Array, order: int) -> tuple[Array, Array]:
    """Non-zero basis values: span index ``(K,)`` and ``(K, 4)`` values of ``d^order F / dt^order``."""
    if order not in (0, 1, 2, 3):
        from .errors import InputError

        raise InputError(f"order must be 0, 1, 2 or 3 (position .. jerk), got {order!r}")
    coeffs = jnp.asarray(span_coefficients(spans))  # (m, 4, 4)
    index, r, alpha = locate(t, spans, duration)
    # d^order/dr^order of [1, r, r^2, r^3]: p!/(p - order)! r^(p - order) for p >= order.
    powers = [jnp.ones_like(r), r, r * r, r * r * r]
    zero = jnp.zeros_like(r)
    dpowers = jnp.stack(
        [_FALLING[order][p] * powers[p - order] if p >= order else zero for p in range(DEGREE + 1)], axis=-1
    )  # (K, 4)
    values = jnp.einsum("kap,kp->ka", coeffs[index], dpowers) * alpha**order
    return index, values


def basis_matrix(t: ArrayLike, spans: int, duration: ArrayLike, order: int = 0) -> Array:
    """The design matrix of basis values or their time derivatives.

    Args:
        t: ``(K,)`` times in seconds (``0 <= t <= duration``; the right end is exact).
        spans: number of spans ``m`` (static).
        duration: ``()`` total time ``T`` in seconds.
        order: 0 for ``F_i(t)``, 1, 2, 3 for the 1st, 2nd, 3rd time derivative (units 1/s**order).

    Returns:
        ``(K, m + 3)`` matrix ``H`` with ``H[k, i] = d^order F_i / dt^order (t_k)``.
    """
    t = jnp.atleast_1d(jnp.asarray(t, dtype=jnp.float64))
    duration = jnp.asarray(duration, dtype=t.dtype)
    index, values = _local_basis(t, spans, duration, order)
    rows = jnp.arange(t.shape[0])[:, None]
    cols = index[:, None] + jnp.arange(DEGREE + 1, dtype=index.dtype)[None, :]
    return jnp.zeros((t.shape[0], spans + DEGREE), values.dtype).at[rows, cols].set(values)


def evaluate(spline: Spline, t: ArrayLike, order: int = 0) -> Array:
    """Position (``order=0``) or its 1st, 2nd, 3rd time derivative at times ``t``.

    Args:
        spline: the spline, control points ``(m + 3, d)``.
        t: ``(K,)`` times in seconds (a scalar gives ``(1, d)``).
        order: derivative order 0..3.

    Returns:
        ``(K, d)`` values, in control-point units per second**order.
    """
    t = jnp.atleast_1d(jnp.asarray(t, dtype=jnp.float64))
    duration = jnp.asarray(spline.duration, dtype=t.dtype)
    index, values = _local_basis(t, spline.spans, duration, order)
    gathered = jnp.asarray(spline.control_points, jnp.float64)[
        index[:, None] + jnp.arange(DEGREE + 1, dtype=index.dtype)[None, :]
    ]  # (K, 4, d)
    return jnp.einsum("ka,kad->kd", values, gathered)


def evaluate_numpy(control_points: ArrayLike, duration: float, t: ArrayLike, order: int = 0) -> np.ndarray:
    """:func:`evaluate` on the host in NumPy: no compilation, whatever the sizes (for checks and plots).

    Args:
        control_points: ``(m + 3, d)`` control points.
        duration: ``T`` in seconds.
        t: ``(K,)`` times in seconds.
        order: 0 (position) to 3 (jerk).

    Returns:
        ``(K, d)`` float64, the same numbers as :func:`evaluate` to rounding.
    """
    return evaluate_numpy_orders(control_points, duration, t, (order,))[0]


def evaluate_numpy_orders(
    control_points: ArrayLike, duration: float, t: ArrayLike, orders: Sequence[int]
) -> tuple[np.ndarray, ...]:
    """:func:`evaluate_numpy` of several derivative ``orders`` at the same times ``t`` ``(K,)``:
    one ``(K, d)`` array per order (units per second**order), the same numbers as one call per
    order; the spans are located and gathered once."""
    c = np.asarray(control_points, dtype=np.float64)
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    m = c.shape[0] - DEGREE
    for order in orders:
        if order not in (0, 1, 2, 3):
            from .errors import InputError

            raise InputError(f"order must be 0, 1, 2 or 3 (position .. jerk), got {order!r}")
    alpha = m / float(duration)
    u = t * alpha
    index = np.clip(np.floor(u + 16 * np.finfo(np.float64).eps * max(1, m)), 0, m - 1).astype(np.int64)
    r = u - index
    powers = [np.ones_like(r), r, r * r, r * r * r]
    windows = c[np.arange(m)[:, None] + np.arange(DEGREE + 1)[None, :]]  # (m, 4 basis, d)
    gathered = np.einsum("sap,sad->spd", span_coefficients(m), windows)[index]  # (K, 4 powers, d): each sample's span
    out = []
    for order in orders:
        dpowers = np.stack(
            [_FALLING[order][p] * powers[p - order] if p >= order else np.zeros_like(r) for p in range(DEGREE + 1)], axis=-1
        )  # (K, 4)
        out.append(np.einsum("kp,kpd->kd", dpowers, gathered) * alpha**order)
    return tuple(out)


@functools.lru_cache(maxsize=64)
def jerk_gram_unit(spans: int) -> np.ndarray:
    """``(m + 3, m + 3)`` read-only jerk Gram matrix in ``u`` (:func:`jerk_gram` is ``alpha**5`` times it)."""
    coeffs = span_coefficients(spans)
    third = 6.0 * coeffs[:, :, 3]  # d^3 F / du^3 on each span: a constant
    gram = np.zeros((spans + DEGREE, spans + DEGREE))
    for j in range(spans):
        gram[j : j + 4, j : j + 4] += np.outer(third[j], third[j])
    gram.setflags(write=False)
    return gram


@functools.lru_cache(maxsize=64)
def jerk_gram_band_unit(spans: int) -> np.ndarray:
    """``(m + 3, 4)`` read-only lower band of :func:`jerk_gram_unit`: ``band[i, d] = G[i, i - d]``
    (zero where ``i < d``), built in ``O(m)`` without the dense matrix."""
    third = 6.0 * span_coefficients(spans)[:, :, 3]  # (m, 4)
    band = np.zeros((spans + DEGREE, DEGREE + 1))
    for a in range(DEGREE + 1):
        for b in range(a + 1):  # entry (j + a, j + b) of span j's outer product, d = a - b
            band[a : a + spans, a - b] += third[:, a] * third[:, b]
    band.setflags(write=False)
    return band


def jerk_gram(spans: int, duration: ArrayLike) -> Array:
    """Exact jerk Gram matrix ``G_ij = integral_0^T F_i'''(t) F_j'''(t) dt`` (eq. 34-37).

    The third derivative of a cubic is piecewise constant, so the integral is a finite sum;
    in time it is ``alpha**5`` times the Gram matrix in ``u``.

    Returns:
        ``(m + 3, m + 3)`` symmetric positive semi-definite matrix, units 1/s**5.
    """
    m = _check_spans(spans)
    alpha = m / jnp.asarray(duration)
    return alpha**5 * jnp.asarray(jerk_gram_unit(m))


@functools.lru_cache(maxsize=64)
def derivative_maps_unit(spans: int) -> tuple[np.ndarray, np.ndarray]:
    """Read-only velocity ``(m + 2, m + 3)`` and acceleration ``(m + 1, m + 3)`` maps in ``u``
    (:func:`velocity_map` and :func:`acceleration_map` are ``alpha`` and ``alpha**2`` times them)."""
    m = spans
    knots = unit_knots(m)
    # Degree 3 -> 2: Q_i = 3 (P_{i+1} - P_i) / (k_{i+4} - k_{i+1}), i = 0..m+1.
    vel = np.zeros((m + 2, m + 3))
    for i in range(m + 2):
        scale = 3.0 / (knots[i + 4] - knots[i + 1])
        vel[i, i], vel[i, i + 1] = -scale, scale
    # Degree 2 -> 1 on knots[1:-1]: R_i = 2 (Q_{i+1} - Q_i) / (k_{i+4} - k_{i+2}), i = 0..m.
    diff = np.zeros((m + 1, m + 2))
    for i in range(m + 1):
        scale = 2.0 / (knots[i + 4] - knots[i + 2])
        diff[i, i], diff[i, i + 1] = -scale, scale
    acc = diff @ vel
    vel.setflags(write=False)
    acc.setflags(write=False)
    return vel, acc


def velocity_map(spans: int, duration: ArrayLike) -> Array:
    """Velocity control-point map ``K`` (eq. 45-49).

    ``K s`` are the control points of the velocity, a clamped quadratic B-spline on the inner knots
    ``knots[1:-1]``. Rows: ``alpha [-3, 3]``, ``alpha [-3/2, 3/2]``, then ``alpha [-1, 1]``, mirrored
    at the end. By the convex hull property, bounding ``K s`` bounds the velocity everywhere, but
    conservatively (sufficient, not necessary).

    Returns:
        ``(m + 2, m + 3)`` matrix, units 1/s.
    """
    m = _check_spans(spans)
    return (m / jnp.asarray(duration)) * jnp.asarray(derivative_maps_unit(m)[0])


def acceleration_map(spans: int, duration: ArrayLike) -> Array:
    """Acceleration control-point map ``L`` (eq. 50-52).

    ``L s`` are the control points of the acceleration, a linear B-spline (piecewise linear) with
    breakpoints at the knots ``0, T/m, ..., T``: ``(L s)_i`` is exactly the acceleration at
    ``t = i T / m``, and bounding ``L s`` bounds the acceleration everywhere, exactly.
    First rows ``alpha**2 [6, -9, 3]``, ``alpha**2 [3/2, -5/2, 1]``, then ``alpha**2 [1, -2, 1]``.

    Returns:
        ``(m + 1, m + 3)`` matrix, units 1/s**2.
    """
    m = _check_spans(spans)
    return (m / jnp.asarray(duration)) ** 2 * jnp.asarray(derivative_maps_unit(m)[1])


def span_polynomials(spline: Spline) -> Array:
    """Each span as a polynomial in local time, for export.

    On span ``j``, for ``tau = t - j T / m`` in ``[0, T / m]``,
    ``S(t) = sum_p coeffs[j, p] * tau**p``.

    Returns:
        ``(m, 4, d)`` coefficients, lowest power first (units: control-point units / s**p).
    """
    m = spline.spans
    coeffs = jnp.asarray(span_coefficients(m))  # (m, 4 basis, 4 powers)
    alpha = m / jnp.asarray(spline.duration)
    windows = spline.control_points[jnp.arange(m)[:, None] + jnp.arange(DEGREE + 1)[None, :]]  # (m, 4, d)
    in_r = jnp.einsum("jap,jad->jpd", coeffs, windows)
    return in_r * (alpha ** jnp.arange(DEGREE + 1.0))[None, :, None]
