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
import pytest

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


@pytest.fixture(autouse=True)
def _cache_settings_kept():
    """JAX's cache settings and jaxcable's store put back after every test: the command
    line, run in-process, turns the cache off (``--no-cache``) or the store on, and a
    worker would otherwise compile its later tests without reading or writing the cache."""
    from jaxcable import _cache

    config = jax.config
    before = (
        config.jax_enable_compilation_cache,
        config.jax_compilation_cache_dir,
        _cache._ENABLED_DIR,
    )
    yield
    config.update("jax_enable_compilation_cache", before[0])
    config.update("jax_compilation_cache_dir", before[1])
    _cache._ENABLED_DIR = before[2]


#: The files that take longest in all (fast and slow tests, as CI runs them), longest first,
#: from the durations CI lists. Each xdist worker takes the next file when it is done with
#: one, in this order and then the other files (those with the most tests first), so the
#: files left for the end are short and the workers finish together; by the number of tests
#: alone a file of a few long tests could start last and keep one worker busy alone.
HEAVIEST_FIRST = (
    "tests/test_benchmarks.py",
    "tests/test_cdpr_pulley.py",
    "tests/test_cdpr.py",
    "tests/test_examples.py",
    "tests/test_length.py",
    "tests/test_psi.py",
    "tests/test_spatial.py",
    "tests/test_solve.py",
    "tests/test_cdpr_inverse.py",
    "tests/test_seabed.py",
    "tests/test_batch.py",
    "tests/test_cdpr_workspace.py",
    "tests/test_cli.py",
    "tests/test_profile.py",
    "tests/test_moorpy.py",
    "tests/test_latency.py",
)


def pytest_configure(config):
    """``pytest -n N`` (pytest-xdist) hands each worker whole files (``--dist loadfile``)
    unless ``--dist`` is given: a file's tests share their compiled programs, which a
    worker then traces and compiles once instead of each worker doing it for its share.
    The files go out in the order of ``pytest_collection_modifyitems`` below."""
    given = any(a.startswith("--dist") for a in config.invocation_params.args)
    if getattr(config.option, "dist", "no") == "load" and not given:
        config.option.dist = "loadfile"
        config.option.loadscopereorder = False


@pytest.hookimpl(trylast=True)  # after ``-m`` has deselected the other set
def pytest_collection_modifyitems(config, items):
    """Files in ``HEAVIEST_FIRST`` order, then the others by their number of tests."""
    first = HEAVIEST_FIRST
    counts: dict[str, int] = {}
    for item in items:
        path = item.nodeid.split("::")[0]
        counts[path] = counts.get(path, 0) + 1

    def key(item):
        path = item.nodeid.split("::")[0]
        return (0, first.index(path)) if path in first else (1, -counts[path])

    items.sort(key=key)
