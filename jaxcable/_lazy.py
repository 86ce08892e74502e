"""Modules imported at their first use, for the command line's quick start.

``np = LazyModule("numpy", __name__, "np")`` makes ``np`` a stand-in whose first attribute
access imports NumPy and puts the real module in its place in the importing module, so
later accesses cost nothing extra.
"""

from __future__ import annotations

import importlib
import sys


class LazyModule:
    """Stands for module ``name`` in the globals of module ``owner`` under ``alias``."""

    def __init__(self, name: str, owner: str, alias: str):
        self._name, self._owner, self._alias = name, owner, alias

    def __getattr__(self, attr: str):
        module = importlib.import_module(self._name)
        owner = sys.modules.get(self._owner)
        if owner is not None and getattr(owner, self._alias, None) is self:
            setattr(owner, self._alias, module)
        return getattr(module, attr)
