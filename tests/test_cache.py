"""The store of exported programs (``jaxcable._cache``): on only while the compilation
cache that jaxcable turned on is JAX's, the same bits as the traced programs, loaded by
another process without tracing, and any unreadable program traced again."""

import dataclasses
import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import numpy as np
import pytest

import jaxcable
from jaxcable import _cache
from jaxcable.testsets import paper_set

ROOT = Path(__file__).resolve().parents[1]
STEEL = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)


@pytest.fixture
def store(tmp_path):
    """``enable_compilation_cache(tmp_path)`` for one test; JAX's cache settings and the
    store's state put back afterwards."""
    before = (jax.config.jax_compilation_cache_dir, jax.config.jax_enable_compilation_cache)
    state = (_cache._ENABLED_DIR, dict(_cache._LOADED))
    _cache._LOADED.clear()
    try:
        _cache.enable_compilation_cache(tmp_path)
        yield tmp_path / "programs"
    finally:
        jax.config.update("jax_compilation_cache_dir", before[0])
        jax.config.update("jax_enable_compilation_cache", before[1])
        _cache._ENABLED_DIR = state[0]
        _cache._LOADED.clear()
        _cache._LOADED.update(state[1])


def _fields(sol):
    return {name: np.asarray(getattr(sol, name)) for name in ("Fx", "Fz", "psi", "chi", "status")}


def _assert_same_bits(a, b):
    for name in a:
        assert a[name].dtype == b[name].dtype
        assert a[name].tobytes() == b[name].tobytes(), name


def test_store_follows_the_cache_jaxcable_turned_on(store):
    assert _cache.program_dir() == store
    jax.config.update("jax_enable_compilation_cache", False)  # the user turns it off
    assert _cache.program_dir() is None
    jax.config.update("jax_enable_compilation_cache", True)
    jax.config.update("jax_compilation_cache_dir", str(store.parent / "other"))  # or moves it
    assert _cache.program_dir() is None


def test_stored_programs_give_the_traced_bits(store, monkeypatch):
    exports = []
    export = jax.export.export
    monkeypatch.setattr(jax.export, "export", lambda *a, **k: exports.append(1) or export(*a, **k))
    s = paper_set(200, seed=3)
    args = (s.x, s.z, s.L, STEEL)
    stored = _fields(jaxcable.solve(*args))  # exported and stored
    files = sorted(store.glob("*.jaxexport"))
    assert len(files) == 1 and len(exports) == 1
    _cache._LOADED.clear()
    loaded = _fields(jaxcable.solve(*args))  # read back from the file, not traced
    assert len(exports) == 1
    for file in files:  # an unreadable program (here cut short): traced again
        file.write_bytes(file.read_bytes()[:100])
    _cache._LOADED.clear()
    again = _fields(jaxcable.solve(*args))
    assert len(exports) == 2 and sorted(store.glob("*.jaxexport")) == files  # stored anew
    # A readable program that does not compile: traced, and the file deleted.
    junk = dataclasses.replace(_cache._read(files[0]), mlir_module_serialized=b"not StableHLO")
    files[0].write_bytes(pickle.dumps(junk))
    _cache._LOADED.clear()
    broken = _fields(jaxcable.solve(*args))
    assert not files[0].exists() and len(exports) == 2
    jax.config.update("jax_enable_compilation_cache", False)  # the store off: traced
    traced = _fields(jaxcable.solve(*args))
    for other in (loaded, again, broken, traced):
        _assert_same_bits(stored, other)


@pytest.mark.slow
def test_programs_stored_by_another_process(tmp_path):
    """A second process loads the first one's programs without tracing them (export is
    never called there) and gets the same bits; the command line twice over the same
    cache writes the same bytes (a program loaded from the cache runs to its end)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_COMPILATION_CACHE")}
    env.update(JAX_PLATFORMS="cpu", JAXCABLE_CACHE_DIR=str(tmp_path / "cache"))
    code = textwrap.dedent(
        f"""
        import jax
        jax.config.update("jax_enable_x64", True)
        import numpy as np
        import jaxcable
        exports = []
        export = jax.export.export
        def counted(*args, **kwargs):
            exports.append(1)
            return export(*args, **kwargs)
        jax.export.export = counted
        jaxcable.enable_compilation_cache({str(tmp_path / "cache")!r})
        x = np.linspace(0.5, 7.5, 40)
        s = jaxcable.solve(x, -2.0, 8.0, jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5))
        print(np.asarray(s.Fx).tobytes().hex(), np.asarray(s.Fz).tobytes().hex())
        print("exported", len(exports))
        """
    )
    out = [
        subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=ROOT
        )
        for _ in range(2)
    ]
    for run in out:
        assert run.returncode == 0, run.stderr[-2000:]
    first, second = (run.stdout.splitlines() for run in out)
    assert first[-1] == "exported 1" and second[-1] == "exported 0"  # loaded, not traced
    assert first[0] == second[0]
    csv = tmp_path / "in.csv"
    s = paper_set(300, seed=4)
    csv.write_text(
        "x,z,L\n"
        + "".join(
            f"{a!r},{b!r},{c!r}\n"
            for a, b, c in zip(s.x.tolist(), s.z.tolist(), s.L.tolist(), strict=True)
        )
    )
    steel = ["--mu", "0.079", "--E", "100e9", "--A", "1.2566e-5"]
    cli = [sys.executable, "-m", "jaxcable.cli", "solve", "-i", str(csv), *steel, "-q"]
    runs = [subprocess.run(cli, env=env, capture_output=True, cwd=ROOT) for _ in range(2)]
    assert [r.returncode for r in runs] == [0, 0], runs[-1].stderr[-2000:]
    assert runs[0].stdout == runs[1].stdout and runs[1].stderr == b""
    assert any((tmp_path / "cache" / "programs").glob("chunk-*.jaxexport"))
