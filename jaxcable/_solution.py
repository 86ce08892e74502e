"""The result of ``jaxcable.solve``, a pytree, and its status codes."""

from __future__ import annotations

import dataclasses
import enum
import operator
from typing import Any

import jax
import jax.numpy as jnp

from ._fast import new_frozen


class Status(enum.IntEnum):
    """Per-lane outcome of every jaxcable result (``Solution``, ``LengthSolution``,
    ``MinTension``, ``cdpr.Equilibrium``: a ``status`` field each); their ``converged``
    is ``status == OK``. Each code has a one-line ``message``.

    Examples:
        >>> import jaxcable
        >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
        >>> sol = jaxcable.solve(5.0, -2.0, 8.0, steel)
        >>> int(sol.status) == jaxcable.Status.OK, jaxcable.Status(int(sol.status)).word
        (True, 'ok')
        >>> [s.word for s in jaxcable.Status]
        ['ok', 'not_converged', 'invalid_input', 'out_of_range', 'overflow']
    """

    OK = 0  #: converged to the tolerance
    NOT_CONVERGED = 1  #: ``max_iter`` root updates without meeting the tolerance
    INVALID_INPUT = 2  #: an input breaks the domain rule (see ``jaxcable.solve``)
    OUT_OF_RANGE = 3  #: the wanted tension has no solution (length_for_tension: T <= T_min)
    OVERFLOW = 4  #: the answer or an intermediate is outside the dtype's range

    @property
    def word(self) -> str:
        """Short lower-case name, e.g. ``"ok"``, ``"not_converged"``, ``"invalid_input"``.

        >>> from jaxcable import Status
        >>> Status.NOT_CONVERGED.word
        'not_converged'
        """
        return self.name.lower()

    @property
    def message(self) -> str:
        """What the code means, in one line."""
        return _MESSAGES[self]


_MESSAGES = {
    Status.OK: "converged to the tolerance",
    Status.NOT_CONVERGED: "max_iter updates without meeting the tolerance",
    Status.INVALID_INPUT: (
        "an input breaks the domain rule (NaN, inf, or a length, position x or material "
        "value that is not a positive normal number); NaN returned"
    ),
    Status.OUT_OF_RANGE: "the wanted tension is out of range (at or below T_min); NaN returned",
    Status.OVERFLOW: (
        "the answer or an intermediate overflows or underflows the dtype (inf, or Fx "
        "rounding to 0); NaN returned"
    ),
}


def status_word(code: int) -> str:
    """The short name of a status code (``0 -> "ok"``), for an int or a 0-d array.

    Examples:
        >>> import jax.numpy as jnp
        >>> import jaxcable
        >>> jaxcable.status_word(0), jaxcable.status_word(jnp.int8(2))
        ('ok', 'invalid_input')
    """
    return Status(int(code)).word


@dataclasses.dataclass(frozen=True)
class Solution:
    """Tension of a suspended elastic cable, one entry per cable (arrays broadcast together).

    Sign convention (section 1 of docs/theory.md): the O end is at the origin, the
    other end at ``(x, z)`` with ``z`` up. ``(Fx, Fz)`` is the cable tension at the
    ``(x, z)`` end in N; the cable pulls that support with ``-(Fx, Fz)``. At the O end the
    tension is ``(Fx_O, Fz_O) = (Fx, Fz - w L)``, which is also the force on the O support.

    Attributes:
        Fx: horizontal tension component, N (> 0, constant along the cable).
        Fz: vertical tension component at the ``(x, z)`` end, N.
        Fz_O: vertical tension component at the O end, ``Fz - w L``, N.
        psi: the root of eq. (15.8), ``(alpha - beta)/2`` (15.5); small means taut.
        chi: ``(alpha + beta)/2`` (15.6), from eq. (15.9); the chord's "inclination".
        iterations: number of root updates computed (the chapter's iteration count).
        status: ``Status`` code (``0`` ok, ``1`` not converged, ``2`` invalid input,
            ``4`` overflow); the property ``converged`` is ``status == 0``. Lanes with
            ``INVALID_INPUT`` or ``OVERFLOW`` hold NaN.

    Examples:
        The README's cable, 5 m across and 2 m down, 8 m long:

        >>> import jaxcable
        >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
        >>> sol = jaxcable.solve(5.0, -2.0, 8.0, steel)
        >>> print(f"Fx = {sol.Fx:.4f} N, Fz = {sol.Fz:.4f} N, Fz_O = {sol.Fz_O:.4f} N")
        Fx = 1.1461 N, Fz = 2.2704 N, Fz_O = -3.9295 N
        >>> print(f"|T| = {sol.T:.4f} N at (x, z), {sol.T_O:.4f} N at O")
        |T| = 2.5433 N at (x, z), 4.0932 N at O
        >>> bool(sol.converged)
        True
    """

    Fx: jax.Array
    Fz: jax.Array
    Fz_O: jax.Array
    psi: jax.Array
    chi: jax.Array
    iterations: jax.Array
    status: jax.Array

    @property
    def converged(self) -> jax.Array:
        """True where the tolerance was met on valid input (``status == Status.OK``)."""
        return self.status == Status.OK

    @property
    def Fx_O(self) -> jax.Array:
        """Horizontal tension at the O end; equal to ``Fx``, N."""
        return self.Fx

    @property
    def T(self) -> jax.Array:
        """Tension magnitude at the ``(x, z)`` end, N."""
        return jnp.hypot(self.Fx, self.Fz)

    @property
    def T_O(self) -> jax.Array:
        """Tension magnitude at the O end, N."""
        return jnp.hypot(self.Fx, self.Fz_O)

    @property
    def alpha(self) -> jax.Array:
        """``asinh(Fz / Fx) = chi + psi`` (15.5): slope angle parameter at the (x, z) end."""
        return self.chi + self.psi

    @property
    def beta(self) -> jax.Array:
        """``asinh((Fz - w L) / Fx) = chi - psi`` (15.6): slope parameter at the O end."""
        return self.chi - self.psi


_FIELDS = tuple(field.name for field in dataclasses.fields(Solution))
_KEYS = tuple(jax.tree_util.GetAttrKey(name) for name in _FIELDS)
_leaves = operator.attrgetter(*_FIELDS)


def _flatten(solution: Solution):
    return _leaves(solution), None


def _flatten_with_keys(solution: Solution):
    return tuple(zip(_KEYS, _leaves(solution), strict=True)), None


def solution_of_fields(fields: Any) -> Solution:
    """A ``Solution`` of ``fields``: a dict, or pairs, of exactly its seven fields.

    Every jitted call returning a Solution builds one, so it skips the frozen dataclass's
    ``__init__`` (``jaxcable._fast.new_frozen``).
    """
    return new_frozen(Solution, fields)


def _unflatten(_, leaves) -> Solution:
    return solution_of_fields(zip(_FIELDS, leaves, strict=False))


jax.tree_util.register_pytree_with_keys(Solution, _flatten_with_keys, _unflatten, _flatten)
