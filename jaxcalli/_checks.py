"""Checks shared by every public entry point: float64 mode, float64 arrays (promoted once, at the
entry), finite numbers, problems (shapes, ``w_g``), durations and option names.

Value checks run only on concrete values (outside ``jit``, ``vmap`` and ``grad``); under a trace
the shapes are checked and the values cannot be.
"""

from __future__ import annotations

import os
import warnings
from typing import Any

import numpy as np

from ._numbers import as_float_array, check_count, check_positive, check_type
from .errors import ConditioningWarning, InputError, PrecisionError

__all__ = [
    "PROBLEM_FIELDS",
    "STIFFNESS_WARN",
    "X64_HINT",
    "as_float_array",
    "check_choice",
    "check_count",
    "check_durations_of",
    "check_like",
    "check_sized",
    "check_path",
    "check_positive",
    "check_type",
    "check_duration_values",
    "check_problem",
    "concrete",
    "float64",
    "float64_problem",
    "require_x64",
    "rms",
    "stiffness",
]

PROBLEM_FIELDS = ("waypoints", "times", "weights", "w_g")
"""The fields of :class:`~jaxcalli.objective.MinJerkProblem` (which imports this module)."""

STIFFNESS_WARN = 1e10
"""Stiffness ratio (:func:`stiffness`) above which a :class:`ConditioningWarning` is issued: there
the banded, KKT and elimination solvers agree only to about ``1e-16`` times the ratio (measured:
ratio 1e9, 1e-8 to 7e-7; 1e13, 2e-4 to 4e-4; 1e17, 10 to 90 %)."""

X64_HINT = "jax.config.update('jax_enable_x64', True)"
"""The one line that turns float64 on (the CLI and ``tests/conftest.py`` run it at start-up)."""


def require_x64(what: str = "jaxcalli") -> None:
    """Raise :class:`PrecisionError` unless JAX runs in float64 (cheap; call outside ``jit``)."""
    import jax

    if not jax.config.read("jax_enable_x64"):
        raise PrecisionError(
            f"{what} plans in float64: call {X64_HINT} once at start-up, before any JAX "
            "computation (the jaxcalli CLI does this itself)"
        )


def float64(value: Any, name: str) -> Any:
    """``value`` as a float64 JAX array, promoted once here: ints, bools, lists and float32 become
    float64 (traced values too, so it is safe under ``jit``); complex, strings and objects raise an
    :class:`InputError` naming ``name``. Values are not checked (see :func:`as_float_array`)."""
    import jax
    import jax.numpy as jnp

    if isinstance(value, jax.Array):
        kind = value.dtype.kind
    else:
        try:
            value = np.asarray(value)
        except (TypeError, ValueError):
            raise InputError(f"{name} must be an array of numbers, got {type(value).__name__}") from None
        kind = value.dtype.kind
    if kind not in "biuf":
        raise InputError(f"{name} must be real numbers (float64), got an array of dtype {value.dtype}")
    return value if isinstance(value, jax.Array) and value.dtype == jnp.float64 else jnp.asarray(value, jnp.float64)


def float64_problem(problem: Any, name: str = "problem") -> Any:
    """``problem`` (a :class:`~jaxcalli.objective.MinJerkProblem`) with every field float64
    (:func:`float64`), or an :class:`InputError` if it is not one (build it with ``make_problem``)."""
    if getattr(problem, "_fields", None) != PROBLEM_FIELDS:  # MinJerkProblem, without importing it here
        raise InputError(f"{name} must be a jaxcalli.MinJerkProblem (from jaxcalli.make_problem), got {type(problem).__name__}")
    return type(problem)(*(float64(v, f"{name}.{f}") for f, v in zip(problem._fields, problem)))


def concrete(value: Any) -> np.ndarray | None:
    """``value`` as a numpy array, or None when it is traced (its values unknown)."""
    import jax

    try:
        return np.asarray(value)
    except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
        return None


def check_choice(value: Any, choices: tuple, name: str) -> Any:
    """``value`` if it is one of ``choices``, else an :class:`InputError` naming ``name``."""
    if not isinstance(value, str) or value not in choices:
        raise InputError(f"{name} must be one of {choices}, got {value!r}")
    return value


def check_like(value: Any, attrs: tuple[str, ...], name: str, kind: str) -> Any:
    """``value`` if it has every attribute in ``attrs`` (duck typing), else an :class:`InputError`."""
    if not all(hasattr(value, a) for a in attrs):
        raise InputError(f"{name} must be a jaxcalli.{kind} (with {', '.join(attrs)}), got {type(value).__name__}")
    return value


def check_sized(values: Any, n: int, name: str, what: str) -> Any:
    """``values`` if it is None or holds ``n`` entries (one per ``what``), else an :class:`InputError`."""
    if values is not None and (isinstance(values, (str, bytes)) or len(values) != n):
        got = repr(values) if isinstance(values, (str, bytes)) else f"{len(values)} entries"
        raise InputError(f"{name} must hold one entry per {what} ({n}), got {got}")
    return values


def check_path(value: Any, name: str = "path") -> Any:
    """``value`` if it is a file path (``str`` or ``os.PathLike``), else an :class:`InputError`."""
    if not isinstance(value, (str, os.PathLike)):
        raise InputError(f"{name} must be a file path (str or os.PathLike), got {type(value).__name__}")
    return value


def check_durations_of(problem: Any, durations: Any) -> Any:
    """``durations`` as float64 of shape ``(N - 1,)`` for ``problem``'s ``N`` waypoints, or an
    :class:`InputError` (values are not checked: see :func:`check_duration_values`)."""
    n = float64_problem(problem).times.shape[0]
    T = float64(durations, "durations")
    if T.shape != (n - 1,):
        raise InputError(f"durations must have shape ({n - 1},) for the problem's {n} waypoints, got {T.shape}")
    return T


def check_duration_values(values: Any, name: str = "durations") -> None:
    """:class:`InputError` unless every concrete duration in ``values`` is finite and > 0 (s)."""
    T = concrete(values)
    if T is None or T.size == 0:
        return
    bad = ~(np.isfinite(T) & (T > 0))
    if np.any(bad):
        k = int(np.argmax(bad.ravel()))
        raise InputError(f"{name} must be finite and > 0 (seconds): segment {k} is {T.ravel()[k]:.4g} s")


def stiffness(w_g: float, spans: int, duration: float, weights: np.ndarray) -> float:
    """``20 w_g (m / T)**5 / max w``: the jerk term's largest Hessian entry (20 is that of the unit
    jerk Gram matrix) over the fit term's, the factor by which the QP's conditioning exceeds the
    fit's own."""
    top = float(np.max(weights)) if np.size(weights) else 0.0
    return float("inf") if top <= 0 else 20.0 * w_g * (spans / duration) ** 5 / top


def check_problem(problem: Any, spans: int | None = None, name: str = "problem") -> Any:
    """``problem`` with float64 fields (:func:`float64_problem`), or an :class:`InputError`: waypoints
    not ``(N, 3)``, times not ``(N,)``, ``w_g`` not one finite number > 0, weights not finite and
    >= 0. Warns (:class:`ConditioningWarning`) past :data:`STIFFNESS_WARN` (with ``spans`` spans,
    default the problem's own; concrete values only)."""
    problem = float64_problem(problem, name)
    d, t, w = problem.waypoints, problem.times, problem.weights
    if d.ndim != 2 or d.shape[1] != 3:
        raise InputError(f"{name}.waypoints must have shape (N, 3) (x, y, z in metres), got {d.shape}")
    if t.shape != (d.shape[0],) or w.shape != (d.shape[0],):
        raise InputError(f"{name}.times and .weights must have shape ({d.shape[0]},), got {t.shape} and {w.shape}")
    w_g, weights = concrete(problem.w_g), concrete(w)
    if w_g is not None and (w_g.shape != () or not np.isfinite(w_g) or not w_g > 0):
        raise InputError(f"{name}.w_g must be one finite number > 0 (jerk weight in s^5), got {w_g!r}")
    if weights is not None and not np.all(np.isfinite(weights) & (weights >= 0)):
        raise InputError(f"{name}.weights must be finite and >= 0")
    times = concrete(t)
    if w_g is not None and weights is not None and times is not None and times.size and times[-1] > 0:
        from .spans import spans_for

        ratio = stiffness(float(w_g), spans_for(problem, spans), float(times[-1]), weights)
        if ratio > STIFFNESS_WARN:
            warnings.warn(
                f"{name}: w_g = {float(w_g):.3g} s^5 is stiff at this knot spacing (ratio {ratio:.2g}): the QP "
                f"solvers agree only to about {1e-16 * ratio:.0e} relative; lower w_g or use fewer spans",
                ConditioningWarning,
                stacklevel=3,
            )
    return problem


def rms(x: np.ndarray) -> float:
    """Root mean square of ``x`` (NaN for an empty array)."""
    x = np.asarray(x, dtype=np.float64)
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")
