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
from jax.experimental.compilation_cache import compilation_cache

import jaxcable
from jaxcable import _cache
from jaxcable.testsets import paper_set

ROOT = Path(__file__).resolve().parents[1]
STEEL = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)


@pytest.fixture
def store(tmp_path):
    """``enable_compilation_cache(tmp_path)`` for one test, JAX caching every program it
    compiles; JAX's cache settings and the store's state put back afterwards."""
    config = jax.config
    before = (
        config.jax_compilation_cache_dir,
        config.jax_enable_compilation_cache,
        config.jax_persistent_cache_min_compile_time_secs,
    )
    state = (_cache._ENABLED_DIR, dict(_cache._LOADED))
    _cache._LOADED.clear()
    try:
        _cache.enable_compilation_cache(tmp_path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        # JAX opens its cache's folder once per process: open it again here (and after).
        compilation_cache.reset_cache()
        yield tmp_path / "programs"
    finally:
        jax.config.update("jax_compilation_cache_dir", before[0])
        jax.config.update("jax_enable_compilation_cache", before[1])
        jax.config.update("jax_persistent_cache_min_compile_time_secs", before[2])
        compilation_cache.reset_cache()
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
    exports, reads = [], []
    export, read = jax.export.export, _cache._read
    monkeypatch.setattr(jax.export, "export", lambda *a, **k: exports.append(1) or export(*a, **k))
    monkeypatch.setattr(_cache, "_read", lambda path: reads.append(1) or read(path))
    s = paper_set(200, seed=3)
    args = (s.x, s.z, s.L, STEEL)

    def fresh():  # a call as from a new process: nothing loaded yet
        _cache._LOADED.clear()
        return _fields(jaxcable.solve(*args))

    def clear_jax_cache():  # JAX's own entries, beside the store's folder
        for entry in store.parent.iterdir():
            if entry.is_file():
                entry.unlink()

    stored = _fields(jaxcable.solve(*args))  # exported, compiled, both stored
    files = sorted(store.glob("*.jaxexport"))
    compiled = sorted(store.glob("*.xla"))
    assert len(files) == 1 and len(compiled) == 1 and len(exports) == 1
    loaded = fresh()  # XLA's compiled program read back: neither traced nor exported
    assert len(exports) == 1 and len(reads) == 1  # (the first call's look for an export)
    # Cut short: deleted, and the program compiled from the export (not traced again).
    compiled[0].write_bytes(compiled[0].read_bytes()[:100])
    rebuilt = fresh()  # JAX's cache had it: XLA cannot serialise that copy, so none stored
    assert len(exports) == 1 and len(reads) == 2 and not compiled[0].exists()
    clear_jax_cache()  # without JAX's cache: compiled here, and stored
    recompiled = fresh()
    assert len(exports) == 1 and len(reads) == 3 and compiled[0].exists()
    reloaded = fresh()
    assert len(exports) == 1 and len(reads) == 3
    for file in (*files, *compiled):  # both unreadable: traced again, both stored anew
        file.write_bytes(file.read_bytes()[:100])
    clear_jax_cache()
    again = fresh()
    assert len(exports) == 2 and sorted(store.glob("*.jaxexport")) == files
    assert compiled[0].stat().st_size > 100
    # A readable export that does not compile (and no compiled program): traced, the
    # export deleted.
    junk = dataclasses.replace(read(files[0]), mlir_module_serialized=b"not StableHLO")
    files[0].write_bytes(pickle.dumps(junk))
    compiled[0].unlink()
    broken = fresh()
    assert not files[0].exists() and len(exports) == 2
    jax.config.update("jax_enable_compilation_cache", False)  # the store off: traced
    traced = _fields(jaxcable.solve(*args))
    for other in (loaded, rebuilt, recompiled, reloaded, again, broken, traced):
        _assert_same_bits(stored, other)


def test_a_stored_program_xla_cannot_run_is_built_again(store, monkeypatch):
    """A compiled program that loads but fails at its first call: the file is deleted and
    the call answered by the program built from the export."""
    from jax.experimental import serialize_executable

    s = paper_set(50, seed=4)
    args = (s.x, s.z, s.L, STEEL)
    expected = _fields(jaxcable.solve(*args))
    (compiled,) = store.glob("*.xla")

    def unrunnable(*args, **kwargs):
        def run(*values):
            raise RuntimeError("INTERNAL: a kernel of the stored program is missing")

        return run

    monkeypatch.setattr(serialize_executable, "deserialize_and_load", unrunnable)
    _cache._LOADED.clear()
    _assert_same_bits(expected, _fields(jaxcable.solve(*args)))
    assert not compiled.exists()
    _assert_same_bits(expected, _fields(jaxcable.solve(*args)))  # the rebuilt program kept


def test_compiled_programs_are_kept_per_machine_and_xla_flags(store, monkeypatch):
    """XLA's CPU code is built for the host's processor and flags: a program compiled
    under other ``XLA_FLAGS`` or on another processor has another key, so it is not loaded."""
    spec = [jax.ShapeDtypeStruct((4,), np.float64)]
    key = _cache._key("p", "", spec, ())
    given = os.environ.get("XLA_FLAGS", "")
    monkeypatch.setenv("XLA_FLAGS", f"{given} --xla_backend_optimization_level=0")
    assert _cache._key("p", "", spec, ()) != key
    monkeypatch.setenv("XLA_FLAGS", given)
    assert _cache._key("p", "", spec, ()) == key
    monkeypatch.setattr(_cache, "_MACHINE", "another processor")
    assert _cache._key("p", "", spec, ()) != key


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
