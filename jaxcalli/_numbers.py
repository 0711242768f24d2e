"""Checks of plain arguments (counts, positive numbers, arrays of numbers, types) that raise an :class:`InputError` naming
them; re-exported by :mod:`jaxcalli._checks` (kept apart so that :mod:`jaxcalli.spans`, which
:mod:`jaxcalli._checks` uses, can use them too)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import InputError

__all__ = ["as_float_array", "check_count", "check_positive", "check_type", "power_of_two"]


def power_of_two(n: int) -> int:
    """The smallest power of two ``>= n`` (1 for ``n <= 1``)."""
    return 1 << max(int(n) - 1, 0).bit_length()


def check_count(value: Any, name: str, low: int = 0) -> int:
    """``value`` as an ``int`` if it is an integer (not a bool) ``>= low``, else an :class:`InputError`."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise InputError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def check_positive(value: Any, name: str, unit: str = "") -> float:
    """``value`` as a ``float`` if it is one finite real number > 0, else an :class:`InputError`."""
    try:
        x = None if isinstance(value, (bool, str, bytes)) else float(value)
    except (TypeError, ValueError):
        x = None
    if x is None or not np.isfinite(x) or x <= 0:
        raise InputError(f"{name} must be a finite number > 0{f' ({unit})' if unit else ''}, got {value!r}")
    return x


def check_type(value: Any, kind: type | tuple[type, ...], name: str) -> Any:
    """``value`` if it is an instance of ``kind``, else an :class:`InputError` naming ``name``."""
    if not isinstance(value, kind):
        kinds = kind if isinstance(kind, tuple) else (kind,)
        wanted = " or ".join(f"jaxcalli.{k.__name__}" for k in kinds)
        raise InputError(f"{name} must be a {wanted}, got {type(value).__name__}")
    return value


def as_float_array(value: Any, name: str) -> np.ndarray:
    """``value`` as a float64 numpy array of finite numbers, or :class:`InputError` naming ``name``."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be an array of numbers, got {type(value).__name__}") from None
    if not np.all(np.isfinite(array)):
        raise InputError(f"{name} contains NaN or infinite values")
    return array
