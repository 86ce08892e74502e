"""Former home of the root machinery, kept only so that old imports still resolve.

The machinery now lives in ``_engine`` (``bracketed_root``, ``Policy``), ``_lanes``
(regrouping, chunks), ``_implicit`` (``implicit_root``), ``_psi`` (``root_psi``) and
``_options`` (``Options``). New code imports from those modules.
"""

from ._engine import default_tol
from ._lanes import CHUNK
from ._options import ALGORITHMS, METHODS, Options


class RootOptions(Options):
    """``Options`` with the NamedTuple spellings (``_fields``, ``_asdict``) old callers use."""

    _fields = Options.names()

    def _asdict(self) -> dict:
        return self.as_dict()


__all__ = ["ALGORITHMS", "CHUNK", "METHODS", "RootOptions", "default_tol"]
