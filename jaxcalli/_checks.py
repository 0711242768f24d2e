"""Checks shared by every public entry point: float64 mode and arrays of finite numbers."""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import InputError, PrecisionError

__all__ = ["X64_HINT", "as_float_array", "require_x64", "rms"]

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


def rms(x: np.ndarray) -> float:
    """Root mean square of ``x`` (NaN for an empty array)."""
    x = np.asarray(x, dtype=np.float64)
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")
