"""Test configuration: float64 by default, strict rank promotion (as optimistix/equinox do),
and one JAX persistent compilation cache for the whole run.

The cache lives in ``.pytest_cache/jax`` (git-ignored) and is named through the environment
before JAX is imported, so xdist workers, the subprocesses the slow tests start (the CLI,
examples, benchmarks) and later runs all load a program compiled once instead of compiling
it again; its keys include the program, so an edit to the code never reuses a stale entry.
"""

import os
from pathlib import Path

_CACHE = Path(__file__).resolve().parents[1] / ".pytest_cache" / "jax"
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(_CACHE))
os.environ.setdefault("JAXCABLE_CACHE_DIR", os.environ["JAX_COMPILATION_CACHE_DIR"])

import jax  # noqa: E402

jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")
