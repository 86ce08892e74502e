"""jaxcable: tension of suspended elastic sagging cables (Irvine model) in JAX.

Differentiable, batched and jit-compiled: start with `solve` (end position to tension,
the inverse of eq. (15.1)) and `forward` (tension to end position, eq. (15.1)).

Examples:
    >>> import jaxcable
    >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
    >>> sol = jaxcable.solve(5.0, -2.0, 8.0, steel)
    >>> print(f"Fx = {sol.Fx:.4f} N, Fz = {sol.Fz:.4f} N")
    Fx = 1.1461 N, Fz = 2.2704 N
"""

from typing import TYPE_CHECKING

# Names are imported on first use (PEP 562): `import jaxcable` and the command line's
# --help and --version do not import JAX until a solver is used.
_LAZY = {
    "cdpr": (".cdpr", None),
    "moorpy": (".moorpy", None),
    "testsets": (".testsets", None),
    "solve_batched": ("._batch", "solve_batched"),
    "enable_compilation_cache": ("._cache", "enable_compilation_cache"),
    "Cable": ("._cable", "Cable"),
    "default_tol": ("._engine", "default_tol"),
    "length_for_tension": ("._length", "length_for_tension"),
    "min_tension": ("._length", "min_tension"),
    "forward": ("._model", "forward"),
    "Options": ("._options", "Options"),
    "CableState": ("._profile", "CableState"),
    "cable_state": ("._profile", "cable_state"),
    "profile": ("._profile", "profile"),
    "tension_along": ("._profile", "tension_along"),
    "Seabed": ("._seabed", "Seabed"),
    "SeabedSolution": ("._seabed", "SeabedSolution"),
    "Solution": ("._solution", "Solution"),
    "Status": ("._solution", "Status"),
    "status_word": ("._solution", "status_word"),
    "solve": ("._solve", "solve"),
    "cable_forces_3d": ("._spatial", "cable_forces_3d"),
    "stiffness": ("._spatial", "stiffness"),
    "stiffness_3d": ("._spatial", "stiffness_3d"),
}
__all__ = sorted(_LAZY)

if TYPE_CHECKING:  # the same names, for type checkers and the API docs
    from . import cdpr as cdpr
    from . import moorpy as moorpy
    from . import testsets as testsets
    from ._batch import solve_batched as solve_batched
    from ._cable import Cable as Cable
    from ._cache import enable_compilation_cache as enable_compilation_cache
    from ._engine import default_tol as default_tol
    from ._length import length_for_tension as length_for_tension
    from ._length import min_tension as min_tension
    from ._model import forward as forward
    from ._options import Options as Options
    from ._profile import CableState as CableState
    from ._profile import cable_state as cable_state
    from ._profile import profile as profile
    from ._profile import tension_along as tension_along
    from ._seabed import Seabed as Seabed
    from ._seabed import SeabedSolution as SeabedSolution
    from ._solution import Solution as Solution
    from ._solution import Status as Status
    from ._solution import status_word as status_word
    from ._solve import solve as solve
    from ._spatial import cable_forces_3d as cable_forces_3d
    from ._spatial import stiffness as stiffness
    from ._spatial import stiffness_3d as stiffness_3d


def __getattr__(name: str):
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            value = version("jaxcable")
        except PackageNotFoundError:  # a source tree on sys.path that was never installed
            value = "0+unknown"
    elif name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        value = importlib.import_module(module, __name__)
        if attr is not None:
            value = getattr(value, attr)
    else:
        raise AttributeError(f"module 'jaxcable' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted({*globals(), *_LAZY, "__version__"})
