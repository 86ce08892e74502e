"""The cable material as a JAX pytree."""

from __future__ import annotations

import dataclasses

import jax
from jax.typing import ArrayLike


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Cable:
    """Material of an elastic cable (Irvine model, section 1 of docs/theory.md).

    Every field may be a Python float or an array that broadcasts against the geometry
    (one value per cable). The class is a pytree, so it passes through ``jit``, ``vmap``
    and ``grad``, and derivatives with respect to every field are available.

    Attributes:
        mu: mass per unit unstrained length, kg/m (> 0).
        E: Young's modulus, Pa (> 0).
        A: cross-section area, m^2 (> 0). Only the product ``EA`` enters the model.
        g: gravitational acceleration, m/s^2 (> 0), 9.81 by default.
        rho_fluid: density of the fluid the cable is immersed in, kg/m^3 (``None``, the
            default: in air, buoyancy neglected; ``None`` is no pytree leaf, so a dry
            cable stays dry under ``jit``). Its buoyancy reduces the weight per length to
            ``w = (mu - rho_fluid A_displaced) g``, which may be negative (a buoyant line:
            solved as the mirror image of a hanging one, see docs/mooring.md).
        A_displaced: cross-section of fluid displaced per unit length, m^2 (``None``, the
            default: ``A``). Differs from ``A`` for wire ropes and chains, whose metallic
            area carries the load but whose volume displaces more.

    Examples:
        A 4 mm steel wire rope; ``w`` is the weight per metre (N/m), ``EA`` the axial
        stiffness (N):

        >>> import jaxcable
        >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
        >>> print(f"w = {steel.w:.4f} N/m, EA = {steel.EA:.4g} N")
        w = 0.7750 N/m, EA = 1.257e+06 N

        Fields may be arrays, one value per cable (here three weights):

        >>> import jax.numpy as jnp
        >>> cables = jaxcable.Cable(mu=jnp.array([0.02, 0.079, 0.3]), E=100e9, A=1.2566e-5)
        >>> cables.w.shape
        (3,)
    """

    mu: ArrayLike
    E: ArrayLike
    A: ArrayLike
    g: ArrayLike = 9.81
    rho_fluid: ArrayLike | None = None
    A_displaced: ArrayLike | None = None

    @classmethod
    def submerged(
        cls,
        mu: ArrayLike,
        E: ArrayLike,
        A: ArrayLike,
        *,
        rho_fluid: ArrayLike = 1025.0,
        A_displaced: ArrayLike | None = None,
        g: ArrayLike = 9.81,
    ) -> Cable:
        """A cable in a fluid, sea water (1025 kg/m^3) by default.

        Examples:
            A buoyant rope: 4.0 kg/m dry, 4.2e-3 m^2 displaced (4.3 kg/m of sea water):

            >>> import jaxcable
            >>> rope = jaxcable.Cable.submerged(mu=4.0, E=3e9, A=3e-3, A_displaced=4.2e-3)
            >>> print(f"w = {float(rope.w):.3f} N/m")
            w = -2.992 N/m
        """
        return cls(mu=mu, E=E, A=A, g=g, rho_fluid=rho_fluid, A_displaced=A_displaced)

    @property
    def w(self) -> ArrayLike:
        """Net weight per unit unstrained length in the fluid,
        ``w = (mu - rho_fluid A_displaced) g`` (``mu g`` in air), N/m."""
        if _is_dry(self):
            return self.mu * self.g
        area = self.A if self.A_displaced is None else self.A_displaced
        return (self.mu - self.rho_fluid * area) * self.g

    @property
    def EA(self) -> ArrayLike:
        """Axial stiffness ``E A``, N."""
        return self.E * self.A


FIELDS = ("mu", "E", "A", "g")


def _is_dry(cable: Cable) -> bool:
    """True for a cable without buoyancy (``rho_fluid`` left at its default ``None``)."""
    return getattr(cable, "rho_fluid", None) is None


is_dry = _is_dry
