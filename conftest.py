"""pytest configuration for the whole repository: float64 by default, one compilation cache.

Loaded before tests/ and the doctests of jaxcable/ are collected, so ``pytest jaxcable``
runs the docstring examples in float64, as ``pytest tests`` runs the tests.

Compiling the solver dominates the suite's time, and the xdist workers and the scripts the
tests run in subprocesses compile many of the same programs: they share JAX's persistent
compilation cache in ``.pytest_cache/jax`` (git-ignored; a rerun reuses it). Set
``JAX_COMPILATION_CACHE_DIR`` to use another folder.
"""

import os
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

# Environment variables, so that subprocesses (examples, benchmarks, the CLI) share it too.
os.environ.setdefault(
    "JAX_COMPILATION_CACHE_DIR", str(Path(__file__).resolve().parent / ".pytest_cache" / "jax")
)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.1")
jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
jax.config.update(
    "jax_persistent_cache_min_compile_time_secs",
    float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"]),
)


def pytest_configure(config):
    """``pytest -n N`` (pytest-xdist) hands each worker whole files (``--dist loadfile``)
    unless ``--dist`` is given: a file's tests share their compiled programs, which a
    worker then traces and compiles once instead of each worker doing it for its share."""
    given = any(a.startswith("--dist") for a in config.invocation_params.args)
    if getattr(config.option, "dist", "no") == "load" and not given:
        config.option.dist = "loadfile"
