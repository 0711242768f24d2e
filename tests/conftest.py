"""Test configuration: float64 and strict promotion, set once for the whole test session."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
# The CLI turns on a per-user compilation cache (jaxcalli.compile_cache); tests never write to $HOME.
os.environ.setdefault("JAXCALLI_NO_COMPILATION_CACHE", "1")

import jax

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")
jax.config.update("jax_numpy_dtype_promotion", "strict")
