"""Time re-segmentation: the cost ``f(T)``, its gradient, and gradient descent on ``T`` (sec. 5.4).

``T = [T_1, ..., T_{N-1}]`` are the durations between consecutive waypoints (seconds, ``T_i > 0``)
and ``f(T)`` is the optimal value of the minimum-jerk QP (eq. 55) when waypoint ``k`` is reached at
``t_k = T_1 + ... + T_k``. ``f`` nests the jerk minimisation: every evaluation solves the QP
exactly, so "alternate with the jerk minimisation until converged" is one descent on ``f``.

Gradients (:func:`segment_cost_grad`, selected by name):

``"ad"`` (default)
    ``jax.grad`` of ``f`` through the QP solve. With the default backend ``"banded"`` the solve
    is a ``lax.custom_linear_solve`` around a banded Cholesky of the KKT system reduced to the
    free control points (:mod:`jaxcalli.banded`), so the backward pass is one more solve with the
    same factor; with ``backend="kkt"`` it goes through ``jnp.linalg.solve`` of the dense KKT
    matrix (which also reuses its LU factors). Both give the same numbers to rounding.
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

Optimiser (:func:`resegment`): gradient descent with Armijo backtracking, in JAX
(``lax.while_loop``, no optax). Positivity and the minimum segment time ``T_min`` are kept by
*projection* (a reparameterisation such as ``T = T_min + exp(theta)`` was tried first: segments
that the optimum pushes to ``T_min`` approach it ever more slowly, and on 光 2000 iterations did
not converge). Each iteration:

* a scaled gradient step in log-durations, ``y = T - s T^2 grad F / |F_0|`` (a 0.1 s lift and a
  3 s stroke change by the same fraction per unit step: far better conditioned than the paper's
  steps in seconds);
* projection in the same metric onto the feasible set: ``{T_i >= T_min}`` for free total time,
  the capped simplex ``{T_i >= T_min, sum T = T_total}`` for fixed total time (exact, by sorting;
  no direction vectors needed);
* Armijo's test along the projection arc, ``F(x) <= F(T) + c grad F . (x - T)``, halving ``s``
  until it holds; the first trial step is the Barzilai-Borwein step of the last two iterates.

The objective ``F`` is ``f(T)`` for fixed total time and ``f(T) + k_T sum(T)`` for free total time.
It stops on a mean relative decrease below ``rtol`` over ``window`` iterations, on a projected
scaled gradient below ``gtol``, on a failed line search, or at ``max_iter``.

Why a time cost: with free total time, stretching every duration by ``s`` scales the jerk term by
``s**-5`` and leaves the fit term unchanged when the shape is kept, so ``f`` alone decreases
without bound as the total time grows. ``k_T`` (m^2/s) prices a second of flight in the units of
``f`` (the squared fit error plus ``w_g`` times the jerk integral). The default
:data:`DEFAULT_K_T` is documented where it is defined.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array, lax

from .errors import InputError, SolverError
from . import banded
from .objective import MinJerkProblem, QPData, qp_data
from .qp import qp_value, solve_kkt

__all__ = [
    "BACKENDS",
    "DEFAULT_K_T",
    "DEFAULT_MIN_SEGMENT_TIME",
    "GRADIENTS",
    "MODES",
    "ResegmentResult",
    "TimingOptions",
    "durations",
    "fd_directions",
    "resegment",
    "segment_cost",
    "segment_cost_grad",
    "segment_stats",
    "with_durations",
]

GRADIENTS = ("ad", "envelope", "forward", "central")
BACKENDS = ("banded", "kkt")
MODES = ("fixed", "free")

DEFAULT_K_T = 1e-4
"""Default time cost ``k_T`` in m^2/s for free total time.

At the optimum ``df/dT_i = -k_T`` for every segment above the minimum duration, so ``k_T`` is
the increase of ``f`` accepted to save a second: 1e-4 m^2/s is, per second saved, a 1 mm error on
each of 100 waypoints, or the CLI's jerk weight (1e-4 s^5) times one unit (m^2/s^5) of jerk
integral. Chosen on the paper's two examples with the CLI's ``w_g`` (``experiments/resegmentation.py``,
table in ``experiments/results/resegmentation.md``): the total time drops by about a third
while ``f`` and the jerk integral drop too and the fit error and peak acceleration stay at their
values before re-segmentation, the paper's claim. 3e-4 shortens further at a visibly worse fit
and peak acceleration; 1e-3 more than halves the time at twice the peak acceleration. Much
smaller values (1e-6) lengthen the flight instead: the jerk term wins. Scale it with ``w_g``.
With fixed total time no ``k_T`` is used."""

DEFAULT_MIN_SEGMENT_TIME = 0.05
"""Shortest duration between consecutive waypoints, seconds (a tenth of the default knot spacing)."""


# ----------------------------------------------------------------------------- the cost


def durations(problem: MinJerkProblem) -> Array:
    """``(N - 1,)`` durations between consecutive waypoints, seconds."""
    return jnp.diff(problem.times)


def with_durations(problem: MinJerkProblem, T: Array) -> MinJerkProblem:
    """``problem`` with waypoint times ``[0, T_1, T_1 + T_2, ...]``."""
    T = jnp.asarray(T)
    return problem._replace(times=jnp.concatenate([jnp.zeros((1,), T.dtype), jnp.cumsum(T)]))


def _spans_for(problem: MinJerkProblem, spans: int | None) -> int:
    if spans is not None:
        return int(spans)
    from .planner import default_spans

    try:
        duration = float(problem.times[-1])
    except (jax.errors.ConcretizationTypeError, TypeError):
        raise InputError(
            "spans is needed when problem.times is traced (under jit or vmap): pass spans= "
            "(e.g. the plan's spans, planner.default_spans(N, T) by default)"
        ) from None
    return default_spans(problem.times.shape[0], duration)


Solve = Callable[[QPData], Any]
"""A QP solve: ``QPData -> solution`` with fields ``x`` ``(n, 3)`` and ``value`` ``()``."""


class Backend(NamedTuple):
    """How ``f(T)`` is computed: ``build(T) -> data``, ``solve(data) -> solution`` (``.x``,
    ``.value``) and ``value_at(data, x)`` (the objective at a given ``x``, for the envelope formula)."""

    build: Callable[[Array], Any]
    solve: Callable[[Any], Any]
    value_at: Callable[[Any, Array], Array]


def backend_for(
    problem: MinJerkProblem,
    spans: int,
    backend: str = "banded",
    solve: Solve | None = None,
    bounds: Any = None,
    velocity: bool = False,
    on_failure: str = "raise",
) -> Backend:
    """The :class:`Backend` named ``backend`` for ``problem`` with ``spans`` spans.

    With ``bounds`` (a :class:`~jaxcalli.bounds.Bounds`), the bounded QP of
    :mod:`jaxcalli.qp_bounded` (proxsuite, exact derivatives on the active set; ``velocity``
    adds the velocity rows) replaces either backend, and the envelope formula uses its Lagrangian
    (bound multipliers included). ``on_failure`` is passed to its solve (``"nan"`` in the line
    search, so an infeasible trial step is rejected).

    ``"banded"`` (default): band Hessian, banded Cholesky of the free block (:mod:`jaxcalli.banded`),
    ``O(n)``. ``"kkt"``: the dense QP data of :func:`~jaxcalli.objective.qp_data` and ``solve``
    (default :func:`~jaxcalli.qp.solve_kkt`, one LU of the KKT matrix), ``O(n^3)``; a solve
    with the same signature (e.g. a bounded QP) can be swapped in here. Both give the same
    optimum to rounding.
    """
    if bounds is not None:
        if solve is not None:
            raise InputError("pass either bounds= (the bounded QP) or solve=, not both")
        return _bounded_backend(problem, spans, bounds, velocity, on_failure)
    if backend == "banded":
        if solve is not None:
            raise InputError("solve= swaps the QP solve of backend='kkt'; pass backend='kkt' with it")
        tables = banded.spline_tables(spans)
        return Backend(lambda T: banded.banded_qp(with_durations(problem, T), tables), banded.solve_banded, banded.value_at)
    if backend == "kkt":
        return Backend(lambda T: qp_data(with_durations(problem, T), spans), solve or solve_kkt, qp_value)
    raise InputError(f"backend must be one of {BACKENDS}, got {backend!r}")


class _BoundedSolution(NamedTuple):
    x: tuple[Array, Array]  # free control points and scaled multipliers, for the Lagrangian
    value: Array


def _bounded_backend(problem, spans, bounds, velocity, on_failure) -> Backend:
    from .qp_bounded import bounded_qp_data, lagrangian, solve_box_qp

    def solve(p):
        scaled = bounded_qp_data(p, bounds, spans, velocity)
        sol = solve_box_qp(scaled.qp, on_failure=on_failure)
        qp, x = scaled.qp, sol.x
        value = scaled.sigma * (0.5 * jnp.sum(x * (qp.P @ x)) + jnp.sum(qp.g * x)) + scaled.const
        return _BoundedSolution(x=(x, sol.z), value=value)

    return Backend(
        lambda T: with_durations(problem, T),
        solve,
        lambda p, xz: lagrangian(p, bounds, spans, velocity, xz[0], xz[1]),
    )


def _split_bounds(bounds: Any) -> tuple[Any, bool]:
    """``(Bounds or None, velocity)`` from a :class:`~jaxcalli.bounds.BoundSpec`, ``Bounds`` or None."""
    if bounds is None:
        return None, False
    from .bounds import Bounds, BoundSpec

    if isinstance(bounds, BoundSpec):
        return (None, False) if bounds.is_empty else (bounds.bounds(), bounds.has_velocity)
    if isinstance(bounds, Bounds):
        finite_v = bool(np.any(np.isfinite(np.asarray(bounds.velocity_lower))) or np.any(np.isfinite(np.asarray(bounds.velocity_upper))))
        return bounds, finite_v
    raise InputError(f"bounds must be a jaxcalli.bounds.BoundSpec (or Bounds) or None, got {type(bounds).__name__}")


def segment_cost(
    problem: MinJerkProblem,
    T: Array,
    spans: int | None = None,
    *,
    bounds: Any = None,
    backend: str = "banded",
    solve: Solve | None = None,
) -> Array:
    """``f(T)``: the optimal minimum-jerk objective (m^2) with segment durations ``T``.

    Differentiable in ``T`` (and in every field of ``problem``), jittable and vmappable.

    Args:
        problem: waypoints, weights, ``w_g``; its ``times`` only set the default ``spans``.
        T: ``(N - 1,)`` durations in seconds, all positive.
        spans: static span count; default :func:`~jaxcalli.planner.default_spans` of ``N`` and
            ``problem.times[-1]`` (the span count of the problem's own plan).
        bounds: optional :class:`~jaxcalli.bounds.BoundSpec`: ``f`` is then the optimal value of
            the bounded QP (acceleration / thrust / velocity bounds).
        backend, solve: see :func:`backend_for`.

    Returns:
        ``()`` ``f(T)``, without any time cost.
    """
    spans = _spans_for(problem, spans)
    box, velocity = _split_bounds(bounds)
    backend_for(problem, spans, backend, solve, box, velocity)  # validates the names
    return _cost_jit(problem, jnp.asarray(T), box, spans, backend, solve, velocity)


@functools.partial(jax.jit, static_argnames=("spans", "backend", "solve", "velocity"))
def _cost_jit(problem, T, box, spans, backend, solve, velocity):
    return _cost(backend_for(problem, spans, backend, solve, box, velocity))(T)


def _cost(be: Backend) -> Callable[[Array], Array]:
    return lambda T: be.solve(be.build(T)).value


# ----------------------------------------------------------------------------- gradients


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


def _gradient(
    be: Backend,
    T: Array,
    mask: Array,
    method: str,
    mode: str,
    h: float | None,
    batched: bool = True,
) -> Array:
    """The gradient of ``f`` at ``T`` by ``method``; see :func:`segment_cost_grad`."""
    cost = _cost(be)
    if method == "ad":
        g = jax.grad(cost)(T)
    elif method == "envelope":
        x = lax.stop_gradient(be.solve(be.build(T)).x)
        g = jax.grad(lambda T_: be.value_at(be.build(T_), x))(T)
    elif method in ("forward", "central"):
        directions = fd_directions(mask, mode)
        if h is None:
            h = 1e-6 if method == "forward" else float(np.finfo(np.float64).eps ** (1 / 3))
        step = h * jnp.maximum(1.0, jnp.max(T)) if method == "central" else jnp.asarray(h)
        run = jax.vmap(cost) if batched else (lambda Ts: lax.map(cost, Ts))
        if method == "forward":
            deriv = (run(T[None, :] + step * directions) - cost(T)) / step
        else:
            deriv = (run(T[None, :] + step * directions) - run(T[None, :] - step * directions)) / (2.0 * step)
        g = deriv * _fd_scale(mask, mode)
        return g * jnp.asarray(mask, g.dtype)
    else:
        raise InputError(f"gradient method must be one of {GRADIENTS}, got {method!r}")
    return _project(g, mask, mode) * jnp.asarray(mask, g.dtype)


def segment_cost_grad(
    problem: MinJerkProblem,
    T: Array,
    spans: int | None = None,
    *,
    method: str = "ad",
    mode: str = "free",
    h: float | None = None,
    batched: bool = True,
    bounds: Any = None,
    backend: str = "banded",
    solve: Solve | None = None,
) -> Array:
    """Gradient of :func:`segment_cost` in ``T`` (m^2/s), by ``method``.

    Args:
        problem, T, spans, bounds, backend, solve: as :func:`segment_cost`.
        method: ``"ad"``, ``"envelope"``, ``"forward"`` or ``"central"`` (module doc).
        mode: ``"free"``: the full gradient ``df/dT``; ``"fixed"``: its zero-sum projection
            (the gradient within fixed total time).
        h: finite-difference step in seconds (default: ``1e-6`` forward, the paper's;
            ``eps**(1/3)`` relative for central). Ignored by ``"ad"`` and ``"envelope"``.
        batched: finite differences as one ``vmap`` over the segments (default) or as a
            sequential ``lax.map``, one solve after another like the paper's loop.

    Returns:
        ``(N - 1,)`` gradient.
    """
    _check_mode(mode)
    if method not in GRADIENTS:
        raise InputError(f"method must be one of {GRADIENTS}, got {method!r}")
    spans = _spans_for(problem, spans)
    box, velocity = _split_bounds(bounds)
    backend_for(problem, spans, backend, solve, box, velocity)  # validates the names
    return _gradient_jit(problem, jnp.asarray(T), box, spans, method, mode, h, batched, backend, solve, velocity)


@functools.partial(
    jax.jit, static_argnames=("spans", "method", "mode", "h", "batched", "backend", "solve", "velocity")
)
def _gradient_jit(problem, T, box, spans, method, mode, h, batched, backend, solve, velocity):
    mask = jnp.ones(T.shape, bool)
    be = backend_for(problem, spans, backend, solve, box, velocity)
    return _gradient(be, T, mask, method, mode, h, batched)


def segment_stats(
    problem: MinJerkProblem, spans: int | None = None, *, bounds: Any = None, backend: str = "banded", solve: Solve | None = None
) -> dict:
    """``{"segment_cost": f, "segment_cost_grad": [df/dT_1, ...]}`` at the problem's own times.

    The two figures every trajectory file's ``stats`` carries: ``f`` without any time cost, and its
    full gradient with respect to the durations between consecutive waypoints, in order (AD).
    """
    spans = _spans_for(problem, spans)
    box, velocity = _split_bounds(bounds)
    value, grad = _value_and_grad_jit(problem, box, spans, backend, solve, velocity)
    return {"segment_cost": float(value), "segment_cost_grad": np.asarray(grad).tolist()}


@functools.partial(jax.jit, static_argnames=("spans", "backend", "solve", "velocity"))
def _value_and_grad_jit(problem, box, spans, backend, solve, velocity) -> tuple[Array, Array]:
    be = backend_for(problem, spans, backend, solve, box, velocity)
    return jax.value_and_grad(_cost(be))(durations(problem))


def _check_mode(mode: str) -> None:
    if mode not in MODES:
        raise InputError(f"mode must be 'fixed' (keep the total time) or 'free' (with a time cost k_T), got {mode!r}")


# ----------------------------------------------------------------------------- optimiser


class TimingOptions(NamedTuple):
    """Settings of :func:`resegment` (hashable: a static argument under ``jit``).

    Attributes:
        mode: ``"fixed"`` keeps the total time; ``"free"`` lets it change, with the time cost.
        k_T: time cost in m^2/s (``mode="free"`` only), default :data:`DEFAULT_K_T`.
        min_segment_time: shortest duration between consecutive waypoints, s.
        max_iter: iteration cap.
        rtol: stop when the objective fell by less than ``rtol`` (relative) per iteration, on
            average over the last ``window`` iterations.
        window: iterations averaged by the ``rtol`` test (one slow iteration does not stop it).
        gtol: stop when the projected scaled gradient ``max_i |P(T - T^2 grad F / |F_0|) - T|_i / T_i``
            is below this (zero exactly at a constrained optimum).
        gradient: ``"ad"``, ``"envelope"``, ``"forward"`` or ``"central"``.
        h: finite-difference step (s), ``None`` for the method's default.
        armijo: sufficient-decrease constant ``c`` of ``F(x) <= F(T) + c grad F . (x - T)``.
        shrink: backtracking factor of the step.
        grow: factor on the last accepted step for the next first trial.
        max_backtracks: backtracking steps before the line search gives up.
        first_step: largest relative duration change of the first trial step.
        trial: first trial step of each line search: ``"bb"`` the Barzilai-Borwein step
            ``|d log T|^2 / (d log T . d (T grad F))`` of the last two iterates (the descent direction is
            still the negative gradient and Armijo still decides), or ``"grow"``: ``grow``
            times the last accepted step.
        memory: Armijo's reference value is the largest of the last ``memory`` objective values
            (1: the classical monotone test, as in the paper; 10: the non-monotone
            Grippo-Lampariello-Lucidi test of spectral projected gradient, often fewer
            iterations, but the ``rtol`` test then stops it earlier, less converged). The best
            iterate is returned.
    """

    mode: str = "fixed"
    k_T: float = DEFAULT_K_T
    min_segment_time: float = DEFAULT_MIN_SEGMENT_TIME
    max_iter: int = 500
    rtol: float = 1e-5
    window: int = 5
    gtol: float = 1e-6
    gradient: str = "ad"
    h: float | None = None
    armijo: float = 1e-4
    shrink: float = 0.5
    grow: float = 2.0
    max_backtracks: int = 40
    first_step: float = 0.1
    trial: str = "bb"
    memory: int = 1


STATUS = ("running", "mean relative decrease below rtol", "gradient below gtol", "iteration cap", "line search failed")
"""Meaning of :attr:`ResegmentResult.status` (index into this tuple)."""


class ResegmentResult(NamedTuple):
    """Result of :func:`resegment` (a pytree; every field may carry a batch axis).

    Attributes:
        durations: ``(S,)`` final durations, s (0 for padded segments).
        initial_durations: ``(S,)`` the durations it started from: the given ones projected onto
            the feasible set (unchanged when all are at least ``min_segment_time``), s.
        value: ``()`` ``f`` at the final durations, without the time cost (m^2).
        initial_value: ``()`` ``f`` at the initial durations (m^2).
        objective: ``()`` the minimised objective, ``f`` plus ``k_T sum(T)`` in free mode.
        grad: ``(S,)`` full gradient ``df/dT`` at the final durations (m^2/s), by ``gradient``.
        iterations: ``()`` iterations taken.
        status: ``()`` int index into :data:`STATUS`.
        evaluations: ``()`` evaluations of the objective (each one QP solve), gradients included.
        history_value: ``(max_iter + 1,)`` objective per iteration (entry 0: start), NaN after
            the last.
        history_grad_norm: ``(max_iter + 1,)`` the projected scaled gradient of ``gtol`` per
            iteration, NaN after.
        history_step: ``(max_iter + 1,)`` accepted step size per iteration (entry 0: NaN).
    """

    durations: Array
    initial_durations: Array
    value: Array
    initial_value: Array
    objective: Array
    grad: Array
    iterations: Array
    status: Array
    evaluations: Array
    history_value: Array
    history_grad_norm: Array
    history_step: Array

    @property
    def converged(self) -> Array:
        """True where the stop was a convergence test (not the cap or a failed line search)."""
        return (self.status == 1) | (self.status == 2)


def project(y: Array, metric: Array, mask: Array, mode: str, t_min: float, total: Array) -> Array:
    """Projection onto the feasible durations in the diagonal metric ``sum (x - y)^2 / metric``.

    ``mode="free"``: ``{x >= t_min}``, i.e. ``max(t_min, y)``. ``mode="fixed"``: the capped simplex
    ``{x >= t_min, sum x = total}``: ``x = max(t_min, y - tau metric)`` with the ``tau`` that makes the
    sum exact, found exactly by sorting the breakpoints (``O(S log S)``). Padded segments
    (``mask`` False) stay at 0.
    """
    m = jnp.asarray(mask, bool)
    if mode == "free":
        return jnp.where(m, jnp.maximum(t_min, y), 0.0)
    mf = m.astype(y.dtype)
    d = jnp.where(m, metric, 0.0)
    yv = jnp.where(m, y, 0.0)
    safe_d = jnp.where(m, metric, 1.0)
    tau = jnp.where(m, (yv - t_min) / safe_d, -jnp.inf)  # x_i leaves the floor for tau < tau_i
    order = jnp.argsort(tau)
    tau_s, y_s, d_s, m_s = tau[order], yv[order], d[order], mf[order]
    # For tau in (tau_s[k-1], tau_s[k]]: sorted entries < k are at the floor, entries >= k are free.
    floor_before = jnp.cumsum(m_s * t_min) - m_s * t_min
    y_from = jnp.sum(y_s) - (jnp.cumsum(y_s) - y_s)
    d_from = jnp.sum(d_s) - (jnp.cumsum(d_s) - d_s)
    h = floor_before + y_from - tau_s * d_from  # sum at tau = tau_s[k]; decreasing in k
    h = jnp.where(m_s > 0, h, jnp.inf)
    k = jnp.argmax(h <= total)  # first breakpoint where the sum drops to the total
    tau_star = (floor_before[k] + y_from[k] - total) / d_from[k]
    return jnp.where(m, jnp.maximum(t_min, yv - tau_star * d), 0.0)


def _descend(
    be: Backend,
    T0: Array,
    mask: Array,
    options: TimingOptions,
    progress: Callable | None = None,
) -> ResegmentResult:
    """The jittable optimiser on the cost of ``be``; ``mask`` marks the real segments.

    Scaled projected gradient descent (module doc): the step is taken in log-durations,
    ``y = T - s T^2 grad F / |F_0|``, then projected in the metric ``T^2`` onto the feasible set,
    and accepted by Armijo's test along the projection arc,
    ``F(x) <= F(T) + c grad F . (x - T)``.
    """
    o = options
    mask = jnp.asarray(mask, bool)
    maskf = mask.astype(T0.dtype)
    tiny = jnp.finfo(T0.dtype).tiny
    total = jnp.sum(T0 * maskf)
    cost = _cost(be)
    k_T = o.k_T if o.mode == "free" else 0.0

    def objective(T):
        return cost(T) + k_T * jnp.sum(T * maskf)

    def value_and_grad(T):
        if o.gradient == "ad":
            F, g = jax.value_and_grad(objective)(T)
            return F, g * maskf
        g = _gradient(be, T, mask, o.gradient, "free", o.h)
        return objective(T), (g + k_T) * maskf

    def proj(y, T):
        return project(y, T * T, mask, o.mode, o.min_segment_time, total)

    # Start from the feasible point nearest to the given durations.
    T_start = proj(jnp.where(mask, T0, 0.0), jnp.where(mask, T0, 1.0))
    F0, g0 = value_and_grad(T_start)
    scale = 1.0 / jnp.maximum(jnp.abs(F0), tiny)

    def direction(T, g):
        return T * T * g * scale

    def stationarity(T, g):
        """``max_i |P(T - T^2 g / |F_0|) - T|_i / T_i``: zero exactly at a KKT point."""
        x = proj(T - direction(T, g), T)
        return jnp.max(jnp.abs(x - T) / jnp.where(mask, T, 1.0) * maskf)

    nan = jnp.full((o.max_iter + 1,), jnp.nan, T0.dtype)
    r0 = stationarity(T_start, g0)
    step0 = o.first_step / jnp.maximum(jnp.max(jnp.abs(T_start * g0 * scale)), tiny) / o.grow
    init = dict(
        T=T_start, F=F0, g=g0, step=step0, dlog=jnp.zeros_like(T0), dgl=jnp.zeros_like(T0),
        it=jnp.asarray(0), status=jnp.where(r0 <= o.gtol, 2, 0), evals=jnp.asarray(1),
        hv=nan.at[0].set(F0), hg=nan.at[0].set(r0), hs=nan,
        hb=nan.at[0].set(F0), F_best=F0, T_best=T_start, g_best=g0,
    )

    def line_search(state):
        T, F, g = state["T"], state["F"], state["g"]
        p = direction(T, g)
        # Non-monotone reference (Grippo-Lampariello-Lucidi): the largest of the last `memory` values.
        idx = jnp.arange(o.max_iter + 1)
        recent = (idx <= state["it"]) & (idx > state["it"] - o.memory)
        F_ref = jnp.max(jnp.where(recent, state["hv"], -jnp.inf))

        def trial(s):
            x = proj(T - s * p, T)
            F_x = objective(x)
            F_x = jnp.where(jnp.isfinite(F_x), F_x, jnp.inf)
            return x, F_x, F_x <= F_ref + o.armijo * jnp.sum(g * (x - T))

        s = state["step"] * o.grow
        if o.trial == "bb":
            dlog, dgl = state["dlog"], state["dgl"]
            curv = jnp.sum(dlog * dgl)
            bb = jnp.sum(dlog * dlog) / jnp.where(curv > 0, curv, 1.0)
            s = jnp.where((curv > 0) & (state["it"] > 0), jnp.clip(bb, 1e-3 * s, 1e3 * s), s)

        def cond(ls):
            return (ls[4] == 0) | ((~ls[3]) & (ls[4] <= o.max_backtracks))

        def body(ls):
            s = jnp.where(ls[4] == 0, ls[0], ls[0] * o.shrink)
            x, F_x, ok = trial(s)
            return s, x, F_x, ok, ls[4] + 1

        start = (s, T, F, jnp.asarray(False), jnp.asarray(0))
        s, x, F_x, ok, k = lax.while_loop(cond, body, start)
        return s, x, ok, k

    def body(state):
        s, x, ok, evals = line_search(state)
        T_new = jnp.where(ok, x, state["T"])
        F_new, g_new = value_and_grad(T_new)
        it = state["it"] + 1
        r = stationarity(T_new, g_new)
        better = F_new < state["F_best"]
        F_best = jnp.where(better, F_new, state["F_best"])
        hb = state["hb"].at[it].set(F_best)
        past = hb[jnp.maximum(it - o.window, 0)]
        rel = (past - F_best) / jnp.maximum(jnp.abs(F_best), tiny) / o.window
        rel = jnp.where(it >= o.window, rel, jnp.inf)
        status = jnp.where(
            ~ok, 4,
            jnp.where(r <= o.gtol, 2,
                      jnp.where(rel < o.rtol, 1, jnp.where(it >= o.max_iter, 3, 0))),
        )
        if progress is not None:
            jax.debug.callback(progress, it, F_new, r, s)
        mean_T = 0.5 * (T_new + state["T"])
        return dict(
            T=T_new, F=F_new, g=g_new, step=jnp.where(ok, s, state["step"]),
            dlog=(T_new - state["T"]) / jnp.where(mask, mean_T, 1.0) * maskf,
            dgl=(T_new * g_new - state["T"] * state["g"]) * scale,
            it=it, status=status, evals=state["evals"] + evals + 1, hb=hb, F_best=F_best,
            T_best=jnp.where(better, T_new, state["T_best"]), g_best=jnp.where(better, g_new, state["g_best"]),
            hv=state["hv"].at[it].set(F_new), hg=state["hg"].at[it].set(r),
            hs=state["hs"].at[it].set(jnp.where(ok, s, jnp.nan)),
        )

    def cond(state):
        return (state["status"] == 0) & (state["it"] < o.max_iter)

    state = lax.while_loop(cond, body, init)
    status = jnp.where(state["status"] == 0, 3, state["status"])
    T = state["T_best"]
    # Reported: the best iterate, f and its full gradient df/dT (no projection, no time cost).
    return ResegmentResult(
        durations=T,
        initial_durations=T_start,
        value=state["F_best"] - k_T * jnp.sum(T * maskf),
        initial_value=F0 - k_T * jnp.sum(T_start * maskf),
        objective=state["F_best"],
        grad=(state["g_best"] - k_T) * maskf,
        iterations=state["it"],
        status=status,
        evaluations=state["evals"],
        history_value=state["hv"],
        history_grad_norm=state["hg"],
        history_step=state["hs"],
    )


def check_options(options: TimingOptions, segments: int, total: float | None = None) -> None:
    """Raise :class:`InputError` naming the first setting that cannot work."""
    o = options
    _check_mode(o.mode)
    if o.gradient not in GRADIENTS:
        raise InputError(f"gradient must be one of {GRADIENTS}, got {o.gradient!r}")
    for name in ("min_segment_time", "rtol", "gtol", "armijo", "first_step"):
        v = getattr(o, name)
        if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive number, got {v!r}")
    if not (isinstance(o.k_T, (int, float)) and np.isfinite(o.k_T) and o.k_T >= 0):
        raise InputError(f"k_T must be a number >= 0 (time cost in m^2/s), got {o.k_T!r}")
    if o.mode == "free" and o.k_T == 0:
        raise InputError("mode='free' needs k_T > 0: without a time cost f decreases for ever as the total time grows")
    if not 0 < o.shrink < 1 or not o.grow >= 1:
        raise InputError(f"need 0 < shrink < 1 and grow >= 1, got shrink={o.shrink!r}, grow={o.grow!r}")
    if not isinstance(o.memory, int) or o.memory < 1:
        raise InputError(f"memory must be an integer >= 1, got {o.memory!r}")
    if not isinstance(o.window, int) or o.window < 1:
        raise InputError(f"window must be an integer >= 1, got {o.window!r}")
    if o.trial not in ("bb", "grow"):
        raise InputError(f"trial must be 'bb' or 'grow', got {o.trial!r}")
    if not isinstance(o.max_iter, int) or o.max_iter < 1 or not isinstance(o.max_backtracks, int) or o.max_backtracks < 1:
        raise InputError(f"max_iter and max_backtracks must be integers >= 1, got {o.max_iter!r}, {o.max_backtracks!r}")
    if total is not None and o.mode == "fixed" and total <= segments * o.min_segment_time:
        raise InputError(
            f"the total time {total:g} s cannot hold {segments} segments of at least min_segment_time = "
            f"{o.min_segment_time:g} s: lower min_segment_time or use mode='free'"
        )


def resegment(
    problem: MinJerkProblem,
    spans: int | None = None,
    options: TimingOptions = TimingOptions(),
    *,
    bounds: Any = None,
    backend: str = "banded",
    solve: Solve | None = None,
    progress: Callable | None = None,
) -> ResegmentResult:
    """Re-segment the waypoint times of ``problem`` by gradient descent on ``f`` (paper sec. 5.4).

    Starts from the problem's own durations. Jitted once per shape and options.

    Args:
        problem: a validated problem (:func:`~jaxcalli.planner.make_problem`).
        spans: static span count, default that of the problem's own plan.
        options: :class:`TimingOptions`.
        bounds: optional :class:`~jaxcalli.bounds.BoundSpec`: re-segment the bounded QP's cost
            ``f_b``. First the equality QP's ``f`` is minimised (banded, fast); if no bound is active
            at its minimiser ``T*``, that is the answer, exactly: ``f_b >= f`` everywhere (more
            constraints) and ``f_b(T*) = f(T*)``, so ``T*`` is a local minimiser of ``f_b`` too.
            Otherwise the descent continues on ``f_b`` from ``T*`` (proxsuite; a trial step that
            makes the bounds infeasible is rejected by the line search).
        backend, solve: see :func:`backend_for`.
        progress: optional ``progress(iteration, objective, grad_norm, step)``, called on the host
            after every iteration (``jax.debug.callback``); for a progress display.

    Returns:
        :class:`ResegmentResult`; ``with_durations(problem, result.durations)`` is the re-timed
        problem.
    """
    spans = _spans_for(problem, spans)
    segments = problem.times.shape[0] - 1
    check_options(options, segments, float(problem.times[-1]))
    box, velocity = _split_bounds(bounds)
    backend_for(problem, spans, backend, solve, box, velocity)  # validates the names
    if box is not None:
        first = resegment(problem, spans, options, backend=backend, solve=solve, progress=progress)
        f_start, _ = _bounded_check(problem, box, spans, velocity)
        f_end, active = _bounded_check(with_durations(problem, first.durations), box, spans, velocity)
        if not (np.isfinite(float(f_start)) and np.isfinite(float(f_end))):
            raise SolverError(
                "the bounded QP failed during time re-segmentation (no converged solve at the start or at the "
                "unbounded optimum); check that the bounds can be met, or plan without re-segmentation"
            )
        if int(active) == 0:  # f_b = f at T*: the same answer (and stop) as without bounds
            F_end = f_end + (options.k_T * jnp.sum(first.durations) if options.mode == "free" else 0.0)
            return first._replace(value=f_end, initial_value=f_start, objective=F_end)
        second = _resegment_args(with_durations(problem, first.durations), spans, options, box, velocity, backend, solve, progress)
        return second._replace(
            initial_durations=first.initial_durations, initial_value=f_start,
            iterations=first.iterations + second.iterations, evaluations=first.evaluations + second.evaluations,
            history_value=jnp.concatenate([first.history_value, second.history_value]),
            history_grad_norm=jnp.concatenate([first.history_grad_norm, second.history_grad_norm]),
            history_step=jnp.concatenate([first.history_step, second.history_step]),
        )
    return _resegment_args(problem, spans, options, None, False, backend, solve, progress)


@functools.partial(jax.jit, static_argnames=("spans", "velocity"))
def _bounded_check(problem, box, spans, velocity):
    """``(f_b, number of active bound rows)`` of the bounded QP at the problem's own times."""
    from .qp_bounded import bounded_qp_data, solve_box_qp

    scaled = bounded_qp_data(problem, box, spans, velocity)
    sol = solve_box_qp(scaled.qp, on_failure="nan")
    qp, x = scaled.qp, sol.x
    value = scaled.sigma * (0.5 * jnp.sum(x * (qp.P @ x)) + jnp.sum(qp.g * x)) + scaled.const
    return value, jnp.sum(sol.active != 0)


def _resegment_args(problem, spans, options, box, velocity, backend, solve, progress):
    static, numbers = split_options(options)
    args = (problem, numbers, box, spans, static, backend, solve, velocity)
    if progress is None:
        return _resegment_jit(*args, False)
    _PROGRESS.append(progress)
    try:
        result = jax.block_until_ready(_resegment_jit(*args, True))
        jax.effects_barrier()
    finally:
        _PROGRESS.pop()
    return result


NUMERIC_OPTIONS = ("k_T", "min_segment_time", "rtol", "gtol", "armijo", "shrink", "grow", "first_step")
"""Fields of :class:`TimingOptions` passed to the compiled optimiser as data: changing them does
not compile again (the others are static)."""


def split_options(options: TimingOptions) -> tuple[TimingOptions, Array]:
    """``(static, numbers)``: the options with the numeric fields blanked, and those as an array."""
    numbers = jnp.asarray([float(getattr(options, f)) for f in NUMERIC_OPTIONS])
    return options._replace(**{f: None for f in NUMERIC_OPTIONS}), numbers


def join_options(static: TimingOptions, numbers: Array) -> TimingOptions:
    """Inverse of :func:`split_options` (inside a traced function the numbers are traced)."""
    return static._replace(**{f: numbers[i] for i, f in enumerate(NUMERIC_OPTIONS)})


_PROGRESS: list[Callable] = []
"""The progress callbacks of the running :func:`resegment` calls (a stack). The compiled code
calls :func:`_report`, which forwards to the innermost one, so a new callback does not compile
again."""


def _report(*args) -> None:
    if _PROGRESS:
        _PROGRESS[-1](*args)


@functools.partial(jax.jit, static_argnames=("spans", "static", "backend", "solve", "velocity", "report"))
def _resegment_jit(problem, numbers, box, spans, static, backend, solve, velocity, report):
    T0 = durations(problem)
    options = join_options(static, numbers)
    be = backend_for(problem, spans, backend, solve, box, velocity, on_failure="nan")
    return _descend(be, T0, jnp.ones(T0.shape, bool), options, _report if report else None)
