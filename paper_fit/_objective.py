"""The chapter's fit objective for the initial guess of Sect. 15.4, as pure JAX functions.

For ``k > 1`` the inextensible limit of (15.8) is ``sinh(psi)/psi = k`` (15.12), whose root is
the fixed point of ``psi <- asinh(k psi)`` (15.13). The chapter's initial guess (15.14) applies
that map three times to a basis function ``phi(k)``:

    psi_0 = asinh(k asinh(k asinh(k phi(k)))),   phi = a (k - 1)^b   or   phi = a acosh(k),

and chooses the constants by minimising the weighted squared fixed-point residual

    J = integral_{k=1}^{inf} ( (psi_0 - asinh(k psi_0)) / k )^2 dk.

**Change of variables.** With ``k = 1 + exp(u)`` (so ``dk = exp(u) du``, ``u`` in the whole real
line) the integrand ``g(u) = ((psi_0 - asinh(k psi_0)) / k)^2 exp(u)`` decays exponentially
at both ends, which is what a fixed Gauss-Legendre rule on a truncated range wants:

* ``u -> +inf`` (``k -> inf``): the fixed point grows like ``log k``, one step of (15.13)
  multiplies an error ``e`` by about ``1/psi``, the residual after three steps is
  ``~ c / log k`` (power basis, ``c ~ log(1 + b)``; ``~ c / log(k)^2`` for acosh), so the
  integrand in ``k`` falls like ``1 / (k log(k))^2`` and ``g(u) ~ c^2 exp(-u) / u^2``
  (``/ u^4`` for acosh). The neglected right tail is at most ``g(U_HI)``.
* ``u -> -inf`` (``k -> 1+``): ``psi_0`` stays near ``a delta^b`` (``delta = k - 1``) while the
  fixed point is ``~ sqrt(6 delta)``; the residual is ``~ psi_0^3 / 6``, so
  ``g(u) ~ exp((6 b + 1) u)`` (power) and ``~ exp(4 u)`` (acosh, ``acosh(k) ~ sqrt(2 delta)``).
  The neglected left tail is ``g(U_LO) / (6 b + 1)`` (power) or ``g(U_LO) / 4`` (acosh).

The plain substitution ``k = 1 + t / (1 - t)`` would instead leave an integrand
``~ 1 / log(1/(1 - t))^2`` at ``t -> 1``, which does not vanish fast enough for a polynomial rule.

The truncated range is split into three Gauss-Legendre panels at ``u = -2`` and ``u = 6``, where
most of the mass of ``g`` lies (``k`` from about 1.1 to 400); ``n`` nodes per panel. Measured
against a 30-digit mpmath quadrature of the full range at the chapter's constants, 16 nodes per
panel give ~1e-6 relative, 32 give ~1e-14, after which float64 rounding of the residual
(a difference of two nearly equal numbers) sets a floor of a few 1e-15 to 1e-14.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

BASES = ("power", "acosh")
"""Basis functions of the initial guess: ``a (k - 1)^b`` and ``a acosh(k)``."""

PAPER_CONSTANTS: dict[str, tuple[float, ...]] = {"power": (2.120, 0.413), "acosh": (1.666,)}
"""The constants printed in the chapter (Sect. 15.4) for each basis."""

PARAM_NAMES: dict[str, tuple[str, ...]] = {"power": ("a", "b"), "acosh": ("a",)}

FIXED_POINT_STEPS = 3
"""Applications of the map (15.13) in the guess (15.14)."""

U_LO = -16.0
U_HI = 40.0
PANEL_EDGES: tuple[float, ...] = (U_LO, -2.0, 6.0, U_HI)
"""Panels of the composite Gauss-Legendre rule in ``u = log(k - 1)``."""


def _check_basis(basis: str) -> None:
    if basis not in BASES:
        raise ValueError(f"basis must be one of {BASES}, got {basis!r}")


def acosh1p(delta: jax.Array) -> jax.Array:
    """``acosh(1 + delta)``, accurate also for tiny ``delta > 0`` (no ``1 + delta`` rounding)."""
    return jnp.log1p(delta + jnp.sqrt(delta * (delta + 2.0)))


def basis_function(delta: jax.Array, params: jax.Array, basis: str = "power") -> jax.Array:
    """The basis ``phi`` of (15.14) at ``k = 1 + delta``.

    Args:
        delta: ``k - 1 > 0``; passing ``delta`` rather than ``k`` keeps the near-taut end exact.
        params: ``[a, b]`` for ``basis="power"`` (``phi = a delta^b``), ``[a]`` for
            ``basis="acosh"`` (``phi = a acosh(1 + delta)``).
        basis: ``"power"`` or ``"acosh"``.
    """
    _check_basis(basis)
    if basis == "power":
        return params[0] * delta ** params[1]
    return params[0] * acosh1p(delta)


def fixed_point_map(psi: jax.Array, k: jax.Array) -> jax.Array:
    """One step ``psi <- asinh(k psi)`` of the fixed-point form (15.13) of ``sinh(psi)/psi = k``."""
    return jnp.arcsinh(k * psi)


def initial_guess(
    delta: jax.Array,
    params: jax.Array,
    basis: str = "power",
    steps: int = FIXED_POINT_STEPS,
) -> jax.Array:
    """The initial guess ``psi_0`` of eq. (15.14) at ``k = 1 + delta``.

    ``psi_0 = T^steps(phi(k))`` with ``T(psi) = asinh(k psi)`` (15.13) and ``phi`` the basis
    function (see :func:`basis_function`); the chapter uses ``steps = 3``.
    """
    k = 1.0 + delta
    psi = basis_function(delta, params, basis)
    for _ in range(steps):
        psi = fixed_point_map(psi, k)
    return psi


def integrand_u(u: jax.Array, params: jax.Array, basis: str = "power") -> jax.Array:
    """The integrand of ``J`` in ``u = log(k - 1)``: ``((psi_0 - asinh(k psi_0)) / k)^2 e^u``.

    ``psi_0`` is the guess (15.14) and ``asinh(k psi_0)`` one more step of (15.13), so the
    bracket is the fixed-point residual of the guess; ``e^u = dk/du``.
    """
    delta = jnp.exp(u)
    k = 1.0 + delta
    psi0 = initial_guess(delta, params, basis)
    residual = psi0 - fixed_point_map(psi0, k)
    return (residual / k) ** 2 * delta


def gauss_legendre_rule(
    nodes_per_panel: int, edges: Sequence[float] = PANEL_EDGES
) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights in ``u`` of the composite Gauss-Legendre rule on ``edges``."""
    if nodes_per_panel < 1:
        raise ValueError("nodes_per_panel must be >= 1")
    x, w = np.polynomial.legendre.leggauss(nodes_per_panel)
    us, ws = [], []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        half = 0.5 * (hi - lo)
        us.append(half * x + 0.5 * (hi + lo))
        ws.append(half * w)
    return np.concatenate(us), np.concatenate(ws)


def objective(
    params: jax.Array,
    basis: str = "power",
    nodes_per_panel: int = 48,
    edges: Sequence[float] = PANEL_EDGES,
) -> jax.Array:
    """The chapter's objective ``J = int_1^inf ((psi_0 - asinh(k psi_0)) / k)^2 dk``.

    ``psi_0`` is the guess (15.14) with basis ``basis`` and constants ``params``. Computed in
    ``u = log(k - 1)`` by the composite Gauss-Legendre rule of :func:`gauss_legendre_rule` on
    ``[U_LO, U_HI]``; the truncated tails are bounded by :func:`tail_estimates` (below 1e-15
    relative near the optimum). Differentiable in ``params``.
    """
    u, w = gauss_legendre_rule(nodes_per_panel, edges)
    params = jnp.asarray(params)
    g = integrand_u(jnp.asarray(u, params.dtype), params, basis)
    return jnp.sum(jnp.asarray(w, params.dtype) * g)


def tail_estimates(
    params: jax.Array,
    basis: str = "power",
    u_lo: float = U_LO,
    u_hi: float = U_HI,
) -> tuple[float, float]:
    """Asymptotic sizes of the parts of ``J`` left out by truncating ``u`` to ``[u_lo, u_hi]``.

    Left: ``g(u) ~ C exp(lam u)`` with ``lam = 6 b + 1`` (power) or ``4`` (acosh), so the left
    tail is ``g(u_lo) / lam``. Right: ``g(u) ~ C exp(-u) / u^m`` (``m = 2`` or ``4``), whose tail
    beyond ``u_hi`` is at most ``g(u_hi)``. Returns ``(left, right)``.
    """
    params = jnp.asarray(params)
    lam = 6.0 * float(params[1]) + 1.0 if basis == "power" else 4.0
    g_lo = float(integrand_u(jnp.asarray(u_lo, params.dtype), params, basis))
    g_hi = float(integrand_u(jnp.asarray(u_hi, params.dtype), params, basis))
    return g_lo / lam, g_hi
