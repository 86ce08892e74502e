"""JAX's persistent compilation cache: a per-user directory, opt-in for the library.

Compiling ``solve`` for a new shape, dtype or option set takes seconds. JAX can keep the
compiled programs on disk and load them in later processes (its *persistent compilation
cache*, keyed by everything XLA needs: the program, the JAX/XLA versions, the backend and
its flags), so a machine compiles each program once. The ``jaxcable`` command line turns
it on by default; a library never changes JAX's global configuration behind its user's
back, so library users opt in with one line::

    import jaxcable
    jaxcable.enable_compilation_cache()  # ~/.cache/jaxcable/jax, or $XDG_CACHE_HOME/...

While that cache is on, jaxcable also keeps the programs it compiles for eager calls and
for the command line's chunks in the same directory (``programs/``), as portable StableHLO
(``jax.export``) keyed by the JAX and jaxlib versions, jaxcable's own source, the backend,
the argument shapes and dtypes, the options and the compiler options, and beside each
XLA's compilation of it (``.xla``; XLA's CPU code is built for the host's processor, so
these are also keyed by the processor model and features and by ``XLA_FLAGS``). A later
process loads the compiled program, neither tracing the Python code nor lowering the
export; where there is none, it loads the export and XLA compiles that (or loads it from
JAX's cache) as any other program. A file that cannot be read or used is deleted and
built again, as without the store. The files are Python pickles: like JAX's own cache,
the directory must be writable by its user only.

Importing this module imports nothing of JAX.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import pickle
import platform
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

#: Environment variable naming the cache directory of ``default_cache_dir``.
CACHE_ENV = "JAXCABLE_CACHE_DIR"


def default_cache_dir() -> Path:
    """The per-user cache directory: ``$JAXCABLE_CACHE_DIR`` if set, else
    ``$XDG_CACHE_HOME/jaxcable/jax``, else ``~/.cache/jaxcable/jax``.

    Examples:
        >>> import os
        >>> from jaxcable._cache import default_cache_dir
        >>> default_cache_dir().name
        'jax'
    """
    given = os.environ.get(CACHE_ENV)
    if given:
        return Path(given).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "jaxcable" / "jax"


def enable_compilation_cache(path: str | os.PathLike | None = None) -> Path:
    """Turn on JAX's persistent compilation cache in ``path`` (default
    ``default_cache_dir()``) and return the directory used.

    This changes JAX's **global** configuration for the whole process (every later
    compilation of every library, not only jaxcable's): it sets exactly two options,
    ``jax_compilation_cache_dir`` to ``path`` and ``jax_enable_compilation_cache`` to
    True, and nothing else (JAX's own thresholds for what is worth caching stay as they
    are). The directory is created if needed. Nothing of this happens at
    ``import jaxcable``; call it once, before the first solve. To undo it, call
    ``jax.config.update("jax_enable_compilation_cache", False)``. jaxcable's store of
    exported programs (``programs/`` in ``path``, see the module docstring) is used while
    JAX's cache is on and still in ``path``.

    Examples:
        >>> import tempfile
        >>> import jax
        >>> from jaxcable._cache import enable_compilation_cache
        >>> before = jax.config.jax_compilation_cache_dir
        >>> with tempfile.TemporaryDirectory() as d:
        ...     used = enable_compilation_cache(d)
        ...     print(used.is_dir(), jax.config.jax_compilation_cache_dir == d)
        True True
        >>> jax.config.update("jax_compilation_cache_dir", before)
    """
    import jax

    global _ENABLED_DIR
    directory = Path(default_cache_dir() if path is None else path).expanduser()
    directory.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(directory))
    jax.config.update("jax_enable_compilation_cache", True)
    _ENABLED_DIR = str(directory)
    return directory


def store_programs_in(directory: str) -> None:
    """Keep jaxcable's exported programs beside JAX's cache in ``directory`` (the one JAX
    is configured with already; the command line's case), while that cache is on."""
    global _ENABLED_DIR
    _ENABLED_DIR = str(directory)


#: The directory ``enable_compilation_cache`` last set (None: never called).
_ENABLED_DIR: str | None = None
#: Version of the stored programs' format (part of every key).
_FORMAT = 1
#: Programs loaded or exported in this process, by key (bounded, oldest dropped first).
_LOADED: dict[str, Any] = {}
_MAX_LOADED = 64


def program_dir() -> Path | None:
    """The folder of stored programs, while the cache that ``enable_compilation_cache``
    turned on is still JAX's cache and still enabled; else None (no store)."""
    if _ENABLED_DIR is None:
        return None
    import jax

    config = jax.config
    if not config.jax_enable_compilation_cache or config.jax_compilation_cache_dir != _ENABLED_DIR:
        return None
    return Path(_ENABLED_DIR) / "programs"


def _source_fingerprint() -> str:
    """A hash of jaxcable's own Python source (a changed module changes every key)."""
    global _FINGERPRINT
    if _FINGERPRINT is None:
        root = Path(__file__).resolve().parent
        digest = hashlib.sha256()
        for file in sorted(root.rglob("*.py")):
            digest.update(str(file.relative_to(root)).encode())
            digest.update(file.read_bytes())
        _FINGERPRINT = digest.hexdigest()
    return _FINGERPRINT


_FINGERPRINT: str | None = None


def _key(name: str, static: str, args: Sequence[Any], compiler_options: tuple) -> str:
    import jax
    import jaxlib

    leaves, tree = jax.tree.flatten(args)
    config = jax.config
    client = jax.local_devices()[0].client  # not jax.extend, whose import is slow
    parts = (
        _FORMAT,
        jax.__version__,
        jaxlib.__version__,
        _source_fingerprint(),
        client.platform,
        client.platform_version,
        config.jax_enable_x64,
        config.jax_default_matmul_precision,
        config.jax_numpy_dtype_promotion,
        config.jax_numpy_rank_promotion,
        config.jax_enable_checks,
        name,
        static,
        str(tree),
        tuple(str(jax.typeof(leaf)) for leaf in leaves),
        compiler_options,
        os.environ.get("XLA_FLAGS", ""),
        _machine(),
    )
    return hashlib.sha256(repr(parts).encode()).hexdigest()[:40]


def _machine() -> str:
    """The processor that compiled programs are built for: XLA's CPU code uses the host's
    instruction set, so a compiled program is kept per processor model and feature list
    (a home directory shared by machines of several kinds keeps one per kind)."""
    global _MACHINE
    if _MACHINE is None:
        info = ""
        with contextlib.suppress(OSError):
            with open("/proc/cpuinfo") as cpuinfo:
                # The first processor's model and flags (Linux); the same for every core.
                for line in cpuinfo:
                    if not line.strip():
                        break
                    if line.startswith(("vendor_id", "model name", "flags", "Features")):
                        info += line.strip()
        _MACHINE = f"{platform.machine()} {platform.processor()} {info}"
    return _MACHINE


_MACHINE: str | None = None


def stored_program(
    name: str,
    make: Callable[[], Callable],
    args: Sequence[Any],
    *,
    static: str = "",
    compiler_options: tuple = (),
):
    """The compiled program of ``make()`` (a ``jax.jit`` function) for ``args`` (arrays or
    ``jax.ShapeDtypeStruct``), through the store of exported programs, or None where the
    store is off (``program_dir``) or failed (the caller then traces as usual).

    ``name`` and ``static`` (a stable text of everything else the program depends on,
    e.g. its options) are part of the key. The program is that of ``make()``'s export
    (traced and lowered once, then stored), called under ``jax.jit`` with
    ``compiler_options``: the same program run to run. XLA's compilation of it is stored
    too (``.xla``, for this processor and these ``XLA_FLAGS``) and loaded by later
    processes without lowering the export; without it, the export is compiled by XLA (or
    loaded from JAX's cache) like any other program, here, before anything runs. A stored
    file that cannot be used is deleted and built again."""
    folder = program_dir()
    if folder is None:
        return None
    try:
        key = _key(name, static, args, compiler_options)
    except Exception:  # e.g. a JAX without one of the names read: no store
        return None
    program = _LOADED.get(key)
    if program is not None:
        return program
    paths = (folder / f"{name}-{key}.jaxexport", folder / f"{name}-{key}.xla")

    def build():
        return _from_export(*paths, make, args, compiler_options)

    program = _read_compiled(paths[1])
    program = build() if program is None else _checked(program, paths[1], build)
    if program is None:
        return None
    if len(_LOADED) >= _MAX_LOADED:
        _LOADED.pop(next(iter(_LOADED)))
    _LOADED[key] = program
    return program


def _from_export(path: Path, compiled_path: Path, make, args, compiler_options):
    """The program compiled from the export stored at ``path`` (exported from ``make()``
    and stored first if absent or unreadable), its compilation stored at ``compiled_path``;
    None where exporting or compiling failed (a stored export that does not compile is
    deleted)."""
    import jax

    exported = _read(path)
    stored = exported is not None
    if not stored:
        try:
            exported = jax.export.export(make())(*args)  # for the default backend
        except Exception:
            return None
        _write(path, _dump_export(exported))
    hits = _cache_hits()
    try:
        callee = _without_lapack(exported)
        program = jax.jit(callee.call, compiler_options=dict(compiler_options) or None)
        program = program.lower(*args).compile()
    except Exception:
        if stored:  # exported again by the next call
            with contextlib.suppress(OSError):
                path.unlink()
        return None
    # XLA cannot serialise again a program it loaded from JAX's cache (the copy misses
    # kernels), so only a program compiled here is stored.
    if _cache_hits() == hits:
        _write(compiled_path, _dump_compiled(program))
    return program


def _checked(program, path: Path, build):
    """``program`` (loaded from ``path``), whose first call is checked: if XLA fails to run
    it, ``path`` is deleted and the call (and every later one) goes to ``build()``."""
    state = {"program": program, "checked": False}

    def call(*args):
        if state["checked"]:
            return state["program"](*args)
        import jax

        try:
            out = jax.block_until_ready(state["program"](*args))
        except Exception:
            with contextlib.suppress(OSError):
                path.unlink()
            state["program"] = build()
            if state["program"] is None:
                raise
            out = state["program"](*args)
        state["checked"] = True
        return out

    return call


#: Persistent-cache hits counted by ``_cache_hits``'s listener (JAX's own event).
_HITS = [0]
_LISTENING = False


def _cache_hits() -> int:
    """How many programs JAX has loaded from its persistent cache so far in this process
    (counted from the first call on; a listener of ``jax.monitoring``'s events)."""
    global _LISTENING
    if not _LISTENING:
        import jax

        def listener(event, *args, **kwargs):
            if event == "/jax/compilation_cache/cache_hits":
                _HITS[0] += 1

        jax.monitoring.register_event_listener(listener)
        _LISTENING = True
    return _HITS[0]


def _without_lapack(exported):
    """``exported`` made callable without JAX's LAPACK set-up, where its program calls
    no LAPACK function (jaxcable's programs do not): calling an export prepares LAPACK
    on CPU, which imports SciPy's linear algebra, a good part of a stored program's start.
    Its platform is then named a neutral one, with the platform check waived for it."""
    import dataclasses

    import jax

    if exported.platforms != ("cpu",) or b"lapack" in exported.mlir_module_serialized:
        return exported
    waived = jax.export.DisabledSafetyCheck.platform()
    return dataclasses.replace(
        exported,
        platforms=("any",),
        disabled_safety_checks=(*exported.disabled_safety_checks, waived),
    )


def _read(path: Path):
    """The ``jax.export.Exported`` stored at ``path``, or None (absent or unreadable)."""
    try:
        data = path.read_bytes()
    except OSError:
        return None
    try:
        import jax

        exported = pickle.loads(data)
        return exported if isinstance(exported, jax.export.Exported) else None
    except Exception:  # a file of another version, or cut short: export again
        return None


def _dump_export(exported) -> bytes | None:
    """``exported`` as bytes to store (None: it cannot be pickled)."""
    import dataclasses

    try:
        # Its derivative rule is a closure (not picklable); stored programs are only called.
        return pickle.dumps(dataclasses.replace(exported, _get_vjp=None))
    except Exception:
        return None


def _dump_compiled(program) -> bytes | None:
    """XLA's compiled ``program`` (a ``jax.stages.Compiled``) as bytes to store, with its
    argument and result structure (None: this backend or JAX cannot serialise it)."""
    try:
        from jax.experimental import serialize_executable

        return pickle.dumps(serialize_executable.serialize(program))
    except Exception:
        return None


def _read_compiled(path: Path):
    """The compiled program stored at ``path`` by ``_dump_compiled``, loaded onto the
    default backend, or None (absent, unreadable or refused by XLA: the file is deleted and
    the program built again from its export)."""
    try:
        data = path.read_bytes()
    except OSError:
        return None
    try:
        from jax.experimental import serialize_executable

        return serialize_executable.deserialize_and_load(*pickle.loads(data))
    except Exception:
        with contextlib.suppress(OSError):
            path.unlink()
        return None


def _write(path: Path, data: bytes | None) -> None:
    """Store ``data`` at ``path`` atomically (a failure to write only costs speed)."""
    if data is None:
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            temporary.write_bytes(data)
            os.replace(temporary, path)
        finally:
            temporary.unlink(missing_ok=True)
    except Exception:
        return


__all__ = ["CACHE_ENV", "default_cache_dir", "enable_compilation_cache"]
