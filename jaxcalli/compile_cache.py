"""JAX's persistent compilation cache for the command line: a second cold run reuses the first's
compiled programs instead of compiling them again.

The folder is ``$XDG_CACHE_HOME/jaxcalli/jax`` (``~/.cache/jaxcalli/jax`` by default). Set
``JAXCALLI_NO_COMPILATION_CACHE=1`` to turn it off; a ``JAX_COMPILATION_CACHE_DIR`` that is
already set is left as it is (JAX reads it itself). Entries are keyed by JAX on the program,
the JAX/XLA versions and the device, so a stale entry is never used; the folder can be deleted
at any time.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["OPT_OUT", "cache_folder", "enable_compilation_cache"]

OPT_OUT = "JAXCALLI_NO_COMPILATION_CACHE"
"""Environment variable: any value but ``""`` or ``"0"`` turns the cache off."""

MIN_COMPILE_SECONDS = 0.0
"""Programs that compile faster than this are not stored. 0: every program, also the many small
ones of a plan (measured on 光: the second cold run 3.3 s against 4.3 s with a 0.2 s threshold;
the whole cache stays under 1 MiB)."""


def cache_folder() -> Path:
    """``$XDG_CACHE_HOME/jaxcalli/jax``, or ``~/.cache/jaxcalli/jax``."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "jaxcalli" / "jax"


def enable_compilation_cache(folder: str | os.PathLike | None = None) -> Path | None:
    """Turn on JAX's persistent compilation cache in ``folder`` (default :func:`cache_folder`).

    Returns the folder, or ``None`` when the cache stays off: opted out by :data:`OPT_OUT`,
    ``JAX_COMPILATION_CACHE_DIR`` already set, or the folder cannot be made (a read-only home).
    Call it once, at the start of a process, before any JAX work.
    """
    if os.environ.get(OPT_OUT, "") not in ("", "0") or os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return None
    path = Path(folder) if folder is not None else cache_folder()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    import jax

    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path
