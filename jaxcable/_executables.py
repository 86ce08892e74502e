"""Compiled programs kept on disk whole: a warm start without tracing or lowering.

JAX's persistent compilation cache (``jaxcable._cache``) skips XLA's compilation, but a
process still traces and lowers each program to find its cache key. This store keeps the
compiled executable itself (``jax.experimental.serialize_executable``), under a key made
of everything the program depends on: the JAX and jaxlib versions, the backend, its
platform version and devices, the ``jax_enable_x64`` flag and ``XLA_FLAGS``, jaxcable's
version and a hash of its source files, the function, its static options, its compiler
options and the shapes and dtypes of its arguments. A later process with the same key
loads the program and runs it; any mismatch is a different key, and any error while
loading or saving falls back to the ordinary ``jit`` path (the answer is the same either
way: it is the same program).

It is off until ``enable`` names a directory (``jaxcable.enable_compilation_cache`` does,
next to JAX's cache). Loading runs code from that directory: keep it private to the user,
as JAX's own cache.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import pickle
import tempfile
from pathlib import Path

import jax
import numpy as np

#: Where executables are kept (``enable``), or None: the store is off.
_directory: Path | None = None
#: Executables of this process, by key, oldest first (at most ``_MAX_LOADED``).
_loaded: dict[str, object] = {}
_MAX_LOADED = 256


def enable(directory: str | os.PathLike | None) -> None:
    """Keep executables in ``directory`` (created if needed); ``None`` turns the store off."""
    global _directory
    if directory is None:
        _directory = None
        return
    path = Path(directory).expanduser()
    path.mkdir(parents=True, exist_ok=True)
    _directory = path


def directory() -> Path | None:
    """The store's directory, or None when it is off."""
    return _directory


def active() -> bool:
    """Whether the store is used: a directory is set and JAX's persistent cache is on in a
    directory (so that turning that off, as ``enable_compilation_cache`` documents, turns
    off both)."""
    config = jax.config
    return (
        _directory is not None
        and bool(config.jax_enable_compilation_cache)
        and bool(config.jax_compilation_cache_dir)
    )


@functools.cache
def _source_hash() -> str:
    """A hash of every Python file of the package (a change of the code is a new key)."""
    root = Path(__file__).parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _environment() -> tuple:
    """What a program's executable depends on outside its own arguments."""
    return _environment_of(bool(jax.config.jax_enable_x64), jax.default_backend())


@functools.cache
def _environment_of(x64: bool, backend: str) -> tuple:
    import jaxlib

    from . import __version__

    devices = jax.devices(backend)
    return (
        jax.__version__,
        jaxlib.__version__,
        backend,
        devices[0].client.platform_version,
        tuple((d.id, d.device_kind) for d in devices),
        x64,
        os.environ.get("XLA_FLAGS", ""),
        __version__,
        _source_hash(),
    )


def _signature(leaf) -> tuple:
    dtype = np.dtype(getattr(leaf, "dtype", None) or np.result_type(leaf))
    return (tuple(np.shape(leaf)), dtype.str, bool(getattr(leaf, "weak_type", False)))


def key(name: str, args: tuple, static_argnums: tuple = (), compiler_options: tuple = ()) -> str:
    """The store's key of program ``name`` called with the positional ``args`` (arrays,
    pytrees of them, and at ``static_argnums`` static values with a faithful ``repr``)
    under ``compiler_options``."""
    static = tuple(repr(a) for i, a in enumerate(args) if i in static_argnums)
    dynamic = tuple(a for i, a in enumerate(args) if i not in static_argnums)
    leaves, tree = jax.tree.flatten(dynamic)
    parts = (
        _environment(),
        name,
        static,
        repr(compiler_options),
        str(tree),
        tuple(_signature(leaf) for leaf in leaves),
    )
    return hashlib.sha256(repr(parts).encode()).hexdigest()


def compiled(jitted, args: tuple, name: str, static_argnums: tuple = (), compiler_options=()):
    """The compiled program of ``jitted`` (``jax.jit`` of the function called ``name``,
    with ``static_argnums`` and ``compiler_options``) for the positional ``args``: loaded
    from the store where it holds it, else compiled (through JAX's own caches) and saved
    there. The result takes the arguments not in ``static_argnums``; ``None`` while the
    store is off."""
    if not active():
        return None
    k = key(name, args, static_argnums, compiler_options)
    program = _loaded.get(k)
    if program is None:
        if jax.process_count() != 1:  # multi-controller programs name other processes
            return None
        path = _directory / f"{k}.exe"
        program = _load(path)
        if program is None:
            program, fresh = _compile(jitted, args)
            if fresh:
                _save(path, program)
        if len(_loaded) >= _MAX_LOADED:
            _loaded.pop(next(iter(_loaded)))
        _loaded[k] = program
    return program


def forget(name: str, args: tuple, static_argnums: tuple = (), compiler_options=()) -> None:
    """Drop the program of ``compiled``'s arguments from the store (memory and disk), e.g.
    one that failed to run after loading."""
    if _directory is None:
        return
    k = key(name, args, static_argnums, compiler_options)
    _loaded.pop(k, None)
    with contextlib.suppress(OSError):
        (_directory / f"{k}.exe").unlink()


def _compile(jitted, args: tuple):
    """``jitted.lower(*args).compile()``, and whether XLA compiled it here: a program that
    JAX's persistent cache gave back cannot be saved again (its reloaded copy fails at its
    first run), so only fresh ones are saved."""
    hits = []

    def listen(event, **kwargs):
        if event == "/jax/compilation_cache/cache_hits":
            hits.append(event)

    jax.monitoring.register_event_listener(listen)
    try:
        program = jitted.lower(*args).compile()
    finally:
        jax.monitoring.unregister_event_listener(listen)
    return program, not hits


def _load(path: Path):
    from jax.experimental import serialize_executable

    try:
        with open(path, "rb") as f:
            payload, in_tree, out_tree = pickle.load(f)
        return serialize_executable.deserialize_and_load(payload, in_tree, out_tree)
    except FileNotFoundError:
        return None
    except Exception:  # a stale or broken entry: compile as usual (and replace it)
        return None


def _save(path: Path, program) -> None:
    from jax.experimental import serialize_executable

    tmp = None
    try:
        blob = pickle.dumps(serialize_executable.serialize(program))
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            f.write(blob)
        os.replace(tmp, path)  # readers see the whole file or none
    except Exception:  # an unwritable directory or a program that cannot be serialized
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
