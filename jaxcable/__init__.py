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

from importlib.metadata import PackageNotFoundError as _PackageNotFoundError
from importlib.metadata import version as _version

from . import cdpr as cdpr
from . import testsets as testsets
from ._batch import solve_batched as solve_batched
from ._cable import Cable as Cable
from ._engine import default_tol as default_tol
from ._length import length_for_tension as length_for_tension
from ._length import min_tension as min_tension
from ._model import forward as forward
from ._options import Options as Options
from ._profile import CableState as CableState
from ._profile import cable_state as cable_state
from ._profile import profile as profile
from ._profile import tension_along as tension_along
from ._solution import Solution as Solution
from ._solution import Status as Status
from ._solution import status_word as status_word
from ._solve import solve as solve
from ._spatial import cable_forces_3d as cable_forces_3d
from ._spatial import stiffness as stiffness
from ._spatial import stiffness_3d as stiffness_3d

try:
    __version__: str = _version("jaxcable")
except _PackageNotFoundError:  # a source tree on sys.path that was never installed
    __version__ = "0+unknown"
