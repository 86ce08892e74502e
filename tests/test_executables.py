"""The store of whole compiled programs (``jaxcable._executables``): a program saved by one
call is loaded by a later one without tracing, gives the bits of the ordinary ``jit``
path, and any broken entry or changed argument falls back to compiling."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxcable import _executables, _fast


def _scaled(x, factor):
    return jnp.sin(x) * factor + jnp.log1p(jnp.abs(x))


@pytest.fixture
def store(tmp_path, monkeypatch):
    """The store on in ``tmp_path`` (and JAX's cache flags it follows), restored after."""
    before = jax.config.jax_compilation_cache_dir, jax.config.jax_enable_compilation_cache
    jax.config.update("jax_compilation_cache_dir", str(tmp_path))
    jax.config.update("jax_enable_compilation_cache", True)
    _executables.enable(tmp_path / "executables")
    monkeypatch.setattr(_executables, "_loaded", {})
    yield tmp_path / "executables"
    _executables.enable(None)
    jax.config.update("jax_compilation_cache_dir", before[0])
    jax.config.update("jax_enable_compilation_cache", before[1])


def _traces(fn):
    """Run ``fn`` and return the number of jaxprs JAX traced meanwhile."""
    events = []

    def listen(event, duration, **kwargs):
        if event == "/jax/core/compile/jaxpr_trace_duration":
            events.append(event)

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        fn()
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
    return len(events)


def test_a_saved_program_is_loaded_without_tracing_and_gives_the_same_bits(store):
    lean = _fast.lean_jit(_scaled, static_argnums=(1,))
    x = np.linspace(-3.0, 3.0, 19)
    expected = np.asarray(jax.jit(_scaled, static_argnums=(1,))(x, 2.5))  # the plain path
    first = np.asarray(lean(x, 2.5))
    assert len(list(store.glob("*.exe"))) == 1
    _executables._loaded.clear()  # as a new process: only the file is left
    out = []
    assert _traces(lambda: out.append(np.asarray(lean(x, 2.5)))) == 0
    for got in (first, out[0]):
        np.testing.assert_array_equal(got, expected)
    # Another static value, shape or dtype is another program.
    np.testing.assert_array_equal(lean(x, 3.0), jax.jit(_scaled, static_argnums=(1,))(x, 3.0))
    lean(x[:5], 2.5)
    lean(x.astype(np.float32), 2.5)
    assert len(list(store.glob("*.exe"))) == 4


def test_a_broken_entry_falls_back_to_compiling(store):
    lean = _fast.lean_jit(_scaled, static_argnums=(1,))
    x = np.linspace(0.5, 1.5, 7)
    expected = np.asarray(lean(x, 1.5))
    (path,) = store.glob("*.exe")
    path.write_bytes(b"not a program")
    _executables._loaded.clear()
    np.testing.assert_array_equal(lean(x, 1.5), expected)
    assert path.read_bytes() != b"not a program"  # replaced by a good one


def test_the_store_follows_jax_cache_flag_and_traced_calls_inline(store):
    lean = _fast.lean_jit(_scaled, static_argnums=(1,))
    x = np.linspace(0.5, 1.5, 7)
    jax.config.update("jax_enable_compilation_cache", False)
    assert not _executables.active()
    lean(x, 0.5)
    assert list(store.glob("*.exe")) == []
    jax.config.update("jax_enable_compilation_cache", True)
    # Under an outer jit the function is inlined, as any jax.jit; nothing is stored.
    outer = jax.jit(lambda v: lean(v, 0.5) * 2.0)
    np.testing.assert_array_equal(outer(x), jax.jit(lambda v: _scaled(v, 0.5) * 2.0)(x))
    assert list(store.glob("*.exe")) == []


def test_the_key_names_what_the_program_depends_on():
    x = np.ones(4)
    base = _executables.key("f", (x, 1.0), (1,))
    assert base == _executables.key("f", (np.zeros(4), 1.0), (1,))  # values are not in it
    assert base != _executables.key("g", (x, 1.0), (1,))
    assert base != _executables.key("f", (x, 2.0), (1,))
    assert base != _executables.key("f", (np.ones(5), 1.0), (1,))
    assert base != _executables.key("f", (x.astype(np.float32), 1.0), (1,))
    assert base != _executables.key("f", (x, 1.0), (1,), (("an_option", False),))


def test_a_program_from_jax_cache_is_not_saved_again(store):
    """A program that JAX's persistent cache gave back is not saved (its reloaded copy
    failed at its first run: "Function ... not found"); the call still gives its bits."""
    before = jax.config.jax_persistent_cache_min_compile_time_secs
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    try:
        x = np.linspace(-2.0, 2.0, 11)
        plain = _fast.lean_jit(_scaled, static_argnums=(1,))
        _executables.enable(None)  # JAX's cache only: it keeps the program
        expected = np.asarray(plain(x, 4.5))
        _executables.enable(store)
        jax.clear_caches()  # as a new process: the program is in JAX's cache alone
        lean = _fast.lean_jit(_scaled, static_argnums=(1,))
        np.testing.assert_array_equal(lean(x, 4.5), expected)
        assert list(store.glob("*.exe")) == []
        _executables._loaded.clear()
        np.testing.assert_array_equal(lean(x, 4.5), expected)
    finally:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", before)
