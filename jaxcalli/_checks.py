"""Checks shared by every public entry point: float64 mode, float64 arrays (promoted once, at the
entry), finite numbers, durations, ``w_g`` and option names."""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import InputError, PrecisionError

__all__ = ["X64_HINT", "as_float_array", "float64", "float64_problem", "require_x64", "rms"]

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


def as_float_array(value: Any, name: str) -> np.ndarray:
    """``value`` as a float64 numpy array of finite numbers, or :class:`InputError` naming ``name``."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be an array of numbers, got {type(value).__name__}") from None
    if not np.all(np.isfinite(array)):
        raise InputError(f"{name} contains NaN or infinite values")
    return array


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
    from .objective import MinJerkProblem

    if not isinstance(problem, MinJerkProblem):
        raise InputError(f"{name} must be a jaxcalli.MinJerkProblem (from jaxcalli.make_problem), got {type(problem).__name__}")
    return MinJerkProblem(*(float64(v, f"{name}.{f}") for f, v in zip(problem._fields, problem)))


def rms(x: np.ndarray) -> float:
    """Root mean square of ``x`` (NaN for an empty array)."""
    x = np.asarray(x, dtype=np.float64)
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")
