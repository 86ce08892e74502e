"""JAX's persistent compilation cache: a per-user directory, opt-in for the library.

Compiling ``solve`` for a new shape, dtype or option set takes seconds. JAX can keep the
compiled programs on disk and load them in later processes (its *persistent compilation
cache*, keyed by everything XLA needs: the program, the JAX/XLA versions, the backend and
its flags), so a machine compiles each program once. The ``jaxcable`` command line turns
it on by default; a library never changes JAX's global configuration behind its user's
back, so library users opt in with one line::

    import jaxcable
    jaxcable.enable_compilation_cache()  # ~/.cache/jaxcable/jax, or $XDG_CACHE_HOME/...

Importing this module imports nothing of JAX.
"""

from __future__ import annotations

import os
from pathlib import Path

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
    ``jax.config.update("jax_enable_compilation_cache", False)``.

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

    directory = Path(default_cache_dir() if path is None else path).expanduser()
    directory.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(directory))
    jax.config.update("jax_enable_compilation_cache", True)
    return directory


__all__ = ["CACHE_ENV", "default_cache_dir", "enable_compilation_cache"]
