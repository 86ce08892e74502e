"""pytest configuration for the whole repository: float64 by default, one compilation cache.

Loaded before tests/ and the doctests of jaxcable/ are collected, so ``pytest jaxcable``
runs the docstring examples in float64, as ``pytest tests`` runs the tests.

Compiling the solver dominates the suite's time, and the xdist workers and the scripts the
tests run in subprocesses compile many of the same programs: they share JAX's persistent
compilation cache in ``.pytest_cache/jax`` (git-ignored; a rerun reuses it). Set
``JAX_COMPILATION_CACHE_DIR`` to use another folder. The run's programs are built with
XLA's older CPU emitters (``_lean_xla_flags``), which compile faster.
"""

import os
import subprocess
import sys
from pathlib import Path

import jax
import pytest

from jaxcable._fast import LEAN_COMPILER_OPTIONS

jax.config.update("jax_enable_x64", True)


def _lean_xla_flags() -> str:
    """``XLA_FLAGS`` that build every program of the run with XLA's older CPU emitters
    (``LEAN_COMPILER_OPTIONS``, the options of jaxcable's small eager programs), where this
    XLA knows them: less compilation, most of the suite's time. The emitters change
    no bit of the solve (the eager tests compare its lean programs with ones built with
    the default emitters, ``helpers.default_jit``) and at most the last digit of other
    programs, far below every tolerance of the other tests. ``JAXCABLE_TESTS_LEAN_XLA=0``
    runs the suite with XLA's defaults."""
    flags = " ".join(f"--{k}={str(v).lower()}" for k, v in LEAN_COMPILER_OPTIONS.items())
    known = os.environ.get("JAXCABLE_TESTS_LEAN_XLA")
    if known is None:
        # An unknown flag in XLA_FLAGS aborts the process: ask a child (once; the xdist
        # workers and the tests' subprocesses inherit the answer and the flags).
        child = subprocess.run(
            [sys.executable, "-c", "import jax.numpy as j; j.zeros(1).block_until_ready()"],
            env={**os.environ, "XLA_FLAGS": f"{os.environ.get('XLA_FLAGS', '')} {flags}"},
            capture_output=True,
        )
        known = "1" if child.returncode == 0 else "0"
        os.environ["JAXCABLE_TESTS_LEAN_XLA"] = known
    return flags if known == "1" else ""


LEAN_XLA_FLAGS = _lean_xla_flags()
if LEAN_XLA_FLAGS and LEAN_XLA_FLAGS not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {LEAN_XLA_FLAGS}".strip()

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
