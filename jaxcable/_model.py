"""The Irvine model: eqs. (15.1), (15.4), (15.7)-(15.9) as pure functions of arrays.

Everything here is elementwise and free of control flow, so it jits, vmaps and
differentiates. Formulas are rearranged (never approximated) so that they neither
cancel nor overflow anywhere in the valid domain; each rearrangement is noted.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import custom_jvp
from jax.typing import ArrayLike

from ._cable import Cable
from ._fast import FAST, Kernels

# Up to this psi (per dtype) the residual is log1p of a sum of terms that are small near
# the root (well conditioned); above it the logarithmic form that cannot overflow (both
# are the same function, eq. 15.8). The split keeps exp(4 psi), which the second
# derivative of the first form squares its way to, below overflow (Hessians through the
# solve); the second form's cancellation, ~4 psi ulp in G, is ~2 ulp in psi there.
PSI_SPLIT = {"float32": 16.0, "float64": 128.0}
# sinh(psi) - psi by its Taylor series up to here, directly above (no cancellation).
PSI_SERIES = 1.0


def asinh_diff(a, b, d):
    """``asinh(a) - asinh(b)`` for ``a >= b``, given ``d = a - b`` computed accurately.

    Same signs (the taut case, where the plain difference cancels): with
    ``hi >= lo >= 0`` the two magnitudes (``(a, b)`` or ``(-b, -a)``, by the odd symmetry),
    ``asinh(hi) - asinh(lo) = log((hi + sqrt(1+hi^2)) / (lo + sqrt(1+lo^2)))
    = log1p(d (1 + (hi + lo) / (sqrt(1+hi^2) + sqrt(1+lo^2))) / (lo + sqrt(1+lo^2)))``,
    a sum of positive terms that neither cancels nor overflows. Opposite signs: the plain
    difference adds two magnitudes and is already exact to rounding.
    """
    same_sign = (b >= 0) | (a <= 0)
    hi = jnp.where(b >= 0, a, -b)
    lo = jnp.where(b >= 0, b, -a)
    s_hi = jnp.hypot(1.0, hi)
    s_lo = jnp.hypot(1.0, lo)
    same = jnp.log1p(d * (1.0 + (hi + lo) / (s_hi + s_lo)) / (lo + s_lo))
    return jnp.where(same_sign, same, jnp.arcsinh(a) - jnp.arcsinh(b))


def arc_position(Fx, Fz, L, w, EA, s):
    """Section 7 at unstrained arc length ``s`` from O: ``(x(s), z(s), T(s))`` in m, m, N.

    At ``s = L`` this is eq. (15.1). Arguments are valid (sanitised) arrays.

    ``x(s) = H s / EA + (H/w) (asinh(V(s)/H) - asinh(V(0)/H))`` with the difference from
    ``asinh_diff`` (``V(s)/H - V(0)/H = w s / H`` exactly), and
    ``z(s) = (V(0) s + w s^2/2)/EA + (T(s) - T(0))/w = s (V(s) + V(0)) (1/(2 EA) +
    1/(T(s) + T(0)))``, using ``T(s)^2 - T(0)^2 = w s (V(s) + V(0))``: no difference of
    nearly equal numbers is left.
    """
    H = Fx
    V0 = Fz - w * L
    Vs = Fz - w * (L - s)  # exactly Fz at s = L
    D = asinh_diff(Vs / H, V0 / H, w * s / H)
    x_s = H * s / EA + (H / w) * D
    T_s = jnp.hypot(H, Vs)
    T_0 = jnp.hypot(H, V0)
    z_s = s * (Vs + V0) * (0.5 / EA + 1.0 / (T_s + T_0))
    return x_s, z_s, T_s


def forward(
    Fx: ArrayLike, Fz: ArrayLike, L: ArrayLike, cable: Cable
) -> tuple[jax.Array, jax.Array]:
    """End position ``(x, z)`` of a cable with tension ``(Fx, Fz)`` at that end, eq. (15.1).

    The O end is at the origin, ``z`` is positive up, gravity points down, and ``Fx > 0``
    (15.2). ``(Fx, Fz)`` is the tension at the ``(x, z)`` end in N (the cable pulls that
    support with ``-(Fx, Fz)``); ``L`` is the unstrained length in m.

    Evaluated as ``arc_position`` at ``s = L``: the differences of ``asinh`` and of
    square roots in (15.1) are rearranged so that taut cables (``w L << Fx``) do not
    cancel.

    Returns:
        ``(x, z)`` in m, broadcast over the inputs.

    Examples:
        The round trip: ``jaxcable.solve`` then ``forward`` puts the end back.

        >>> import jaxcable
        >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
        >>> sol = jaxcable.solve(5.0, -2.0, 8.0, steel)
        >>> x, z = jaxcable.forward(sol.Fx, sol.Fz, 8.0, steel)
        >>> print(f"x = {x:.4f} m, z = {z:.4f} m")
        x = 5.0000 m, z = -2.0000 m
    """
    x, z, _ = arc_position(Fx, Fz, L, cable.w, cable.EA, L)
    return x, z


@custom_jvp
def chord_excess(x: ArrayLike, z: ArrayLike, L: ArrayLike):
    """``r^2 - 1 = (x^2 + z^2 - L^2) / L^2``, accurate to a few ulp of the result.

    For taut cables the chord ``r L`` is within a few ulp-squared of ``L`` and the plain
    expression loses all digits; every square is therefore split exactly (Dekker's
    two-product) and the sum is accumulated in double-length arithmetic.
    """
    split = jnp.asarray(134217729.0 if jnp.result_type(x) == jnp.float64 else 4097.0, x.dtype)

    def square(a):
        c = split * a
        hi = c - (c - a)
        lo = a - hi
        p = a * a
        e = ((hi * hi - p) + 2.0 * hi * lo) + lo * lo
        return p, e

    def two_sum(a, b):
        s = a + b
        bb = s - a
        return s, (a - (s - bb)) + (b - bb)

    px, ex = square(x)
    pz, ez = square(z)
    pL, eL = square(L)
    s1, t1 = two_sum(px, pz)
    s2, t2 = two_sum(s1, -pL)
    if x.dtype == jnp.float64:
        total = s2 + (t1 + t2 + ex + ez - eL)
    else:
        # The error of the square nearest L^2 goes against eL's first: exact when that end
        # lies at distance L (z = L or x = L), where the other errors would otherwise round
        # the small remaining square away (float64 keeps its order, whose bits tests pin).
        z_big = jnp.abs(z) >= jnp.abs(x)
        e_big, e_small = jnp.where(z_big, ez, ex), jnp.where(z_big, ex, ez)
        total = s2 + ((t1 + t2) + (e_small + (e_big - eL)))
    return total / (L * L)


@chord_excess.defjvp
def _chord_excess_jvp(primals, tangents):
    x, z, L = primals
    dx, dz, dL = tangents
    out = chord_excess(x, z, L)
    dout = 2.0 * (x * dx + z * dz - L * dL) / (L * L) - 2.0 * out * dL / L
    return out, dout


def sinh_minus_x(psi):
    """``sinh(psi) - psi`` without cancellation, for ``|psi| <= 1`` (Taylor series)."""
    p2 = psi * psi
    # Horner form of sum_{n>=1} psi^(2n+1) / (2n+1)!, truncated where it is exact to an ulp.
    series = 1.0 / 1307674368000.0 + p2 * (1.0 / 355687428096000.0)  # 1/15!, 1/17!
    series = 1.0 / 39916800.0 + p2 * (1.0 / 6227020800.0 + p2 * series)  # 1/11!, 1/13!
    series = 1.0 / 120.0 + p2 * (1.0 / 5040.0 + p2 * (1.0 / 362880.0 + p2 * series))
    return psi * p2 * (1.0 / 6.0 + p2 * series)


def residual(psi, x_m, z_m, eps, rm1, ops: Kernels = FAST):
    """The root function of eq. (15.8) as ``log(1 + f(psi))``; see ``residual_with_scale``."""
    return residual_with_scale(psi, x_m, z_m, eps, rm1, ops=ops)[0]


def residual_with_scale(psi, x_m, z_m, eps, rm1, order: int = 0, ops: Kernels = FAST):
    """The root function of eq. (15.8), as ``log(1 + f(psi))``: same root, same sign.

    ``f(psi) = (x_m sinh(psi) / (eps + psi))^2 + (z_m / (eps coth(psi) + 1))^2 - 1``.

    ``log(1 + f)`` is strictly increasing in psi > 0 like ``f`` (section 3), equals ``f``
    to first order at the root, and is nearly linear for slack cables, where ``f`` grows
    like ``exp(2 psi)``. Two evaluations of the same function:

    * ``psi <= PSI_SPLIT``: ``f = (r^2 - 1) + x_m^2 (2p + p^2) + z_m^2 (q^2 - 2q)`` with
      ``p = (sinh psi - psi - eps)/(eps + psi)`` and ``q = eps/(eps + tanh psi)``. Every
      term is small near a taut root and computed to full relative accuracy, given
      ``rm1 = r^2 - 1`` from ``chord_excess``, so the root has full relative accuracy
      even where ``psi`` is tiny; near any root the terms are at most ~1, so ``G`` is
      known to a few ulp.
    * ``psi > PSI_SPLIT``: ``log(u^2 + v^2) = 2 psi + log(U + V)`` with
      ``U = u^2 exp(-2 psi) = (x_m (1 - exp(-2 psi)) / (2 (eps + psi)))^2`` and
      ``V = v^2 exp(-2 psi)``, one logarithm of terms that cannot overflow (it cancels to
      ``~ulp * 4 psi``, which is why it is not used for moderate psi, where flat residuals
      cannot afford that). There ``tanh psi = 1`` to working precision.

    Arguments are the normalised geometry ``x_m = x/L``, ``z_m = z/L``, the strain
    parameter ``eps = w L / (2 EA)`` and ``rm1 = x_m^2 + z_m^2 - 1``. ``order`` (1 or 2)
    adds the derivatives in psi, written out by hand for the root loop (nested autodiff
    of the expression costs several times as much); autodiff of ``order=0`` gives the
    same values and serves the implicit derivative.

    Transcendental calls and divisions dominate the cost on CPU, so each branch's
    operands are selected before one shared call: one ``exp`` (``exp(psi)`` for sinh, or
    ``exp(-2 psi)``), one ``log1p`` (``ops.log1p_or_log``), one ``rsqrt``, four
    divisions. ``ops`` (``jaxcable._fast``) holds the CPU-specific operations; with
    ``PLAIN`` the same function in plain ``jax.numpy``.

    Returns:
        ``(G, scale)``: the residual and the magnitude of the terms it sums, so that
        ``|G| <= 8 ulp * scale`` means psi is a root to working precision; then
        ``dG/dpsi`` for ``order >= 1`` and ``d2G/dpsi2`` for ``order == 2``.
    """
    split = PSI_SPLIT[jnp.dtype(psi.dtype).name]
    small = psi <= split
    psi_s = jnp.where(small, psi, split)
    series = psi_s <= PSI_SERIES
    # The barrier keeps XLA from rewriting 1 / exp(a) as a second exp(-a).
    exp_arg = jnp.where(small, jnp.where(series, PSI_SERIES, psi_s), -2.0 * psi)
    E = ops.barrier(jnp.exp(exp_arg))
    e2 = jnp.where(small, 0.0, E)  # exp(-2 psi) above the split
    inv_E = 1.0 / jnp.where(small, E, 1.0 - e2)  # 1/exp(psi) below, 1/(1 - e2) above
    # sinh(psi) - psi
    S = ops.stored(jnp.where(series, sinh_minus_x(psi_s), 0.5 * (E - inv_E) - psi_s))
    sh = psi_s + S
    rs = jax.lax.rsqrt(1.0 + sh * sh)  # sech psi
    tanh_psi = jnp.where(small, sh * rs, 1.0)
    a = 1.0 / (eps + psi)
    b = 1.0 / (eps + tanh_psi)  # also v / z_m = 1/(1 + eps) above the split
    p = (S - eps) * a
    q = eps * b
    xx, zz = x_m * x_m, z_m * z_m
    X = p * (2.0 + p)
    Z = q * (q - 2.0)
    f = ops.stored(rm1 + xx * X + zz * Z)
    U = (0.5 * x_m * (1.0 - e2) * a) ** 2
    V = (z_m * b) ** 2 * e2
    # One log1p serves both branches (the costliest call here).
    f_ok = f > -1.0
    log_arg, large_offset = ops.log1p_or_log(small, jnp.where(f_ok, f, 0.0), U + V)
    G = jnp.where(small, jnp.where(f_ok, log_arg, -jnp.inf), 2.0 * psi + large_offset + log_arg)
    c = 1.0 / jnp.where(small, jnp.where(f_ok, 1.0 + f, 1.0), U + V)
    scale = jnp.where(
        small, (jnp.abs(rm1) + jnp.abs(xx * X) + jnp.abs(zz * Z)) * c, 1.0 + 4.0 * psi
    )
    if order == 0:
        return G, scale

    # Below the split: derivatives of p and q, with (sinh - psi)' = cosh - 1 =
    # sinh^2 / (cosh + 1) and tanh' = sech^2.
    ch = (1.0 + sh * sh) * rs
    t1 = rs * rs
    p1 = (sh * sh / (ch + 1.0) - p) * a
    q1 = -q * b * t1
    f1 = xx * (2.0 * p1 * (1.0 + p)) + zz * (2.0 * q1 * (q - 1.0))
    # Above it: U' = 2 U (k - a) with k = 2 e2 / (1 - e2), V' = -2 V.
    k = 2.0 * e2 * inv_E
    U1 = 2.0 * U * (k - a)
    W1 = (U1 - 2.0 * V) * c
    G1 = jnp.where(small, f1 * c, 2.0 + W1)
    if order == 1:
        return G, scale, G1

    t2 = -2.0 * tanh_psi * t1
    p2 = (sh - 2.0 * p1) * a
    q2 = -b * (2.0 * q1 * t1 + q * t2)
    f2 = xx * (2.0 * (p2 * (1.0 + p) + p1 * p1)) + zz * (2.0 * (q2 * (q - 1.0) + q1 * q1))
    U2 = 2.0 * U1 * (k - a) + 2.0 * U * (a * a - k * (2.0 + k))
    G2 = jnp.where(small, f2 * c - G1 * G1, (U2 + 4.0 * V) * c - W1 * W1)
    return G, scale, G1, G2


def forces_from_psi(psi, x, z, L, w, eps, rm1):
    """End tension ``(Fx, Fz)`` from the root psi of (15.8), by (15.4) with (15.7), (15.9).

    With ``sech(chi) = x_m sinh(psi)/(eps + psi)`` (first line of 15.7) and
    ``tanh(chi)`` from (15.9), eq. (15.4) ``Fx = w L / (2 cosh(chi) sinh(psi))``,
    ``Fz = Fx sinh(chi + psi)`` simplifies to

        Fx = w x / (2 (eps + psi)),    Fz = (w L / 2) (eps + tanh psi + z_m) / (eps + tanh psi),

    which has no hyperbolic function of chi, cannot overflow for large psi, and keeps full
    relative accuracy for small psi. For a cable hanging below O (``z_m < -1/2``,
    ``tanh psi > 1/2``) the numerator may cancel (``z_m ~ -1``, ``tanh psi ~ 1``); there
    it is summed as
    ``eps + (1 + z_m) - (1 - tanh psi)`` with ``1 + z_m = (rm1 - x_m^2) / (z_m - 1)``
    (``rm1 = x_m^2 + z_m^2 - 1``, accurate) and ``1 - tanh psi = 2 e / (1 + e)``,
    ``e = exp(-2 psi)``.
    """
    x_m, z_m = x / L, z / L
    tanh_psi = jnp.tanh(psi)
    e2 = jnp.exp(-2.0 * psi)
    below = (z_m < -0.5) & (tanh_psi > 0.5)
    one_plus_z = (rm1 - x_m * x_m) / jnp.where(below, z_m - 1.0, -1.0)
    numerator = jnp.where(below, eps + one_plus_z - 2.0 * e2 / (1.0 + e2), eps + tanh_psi + z_m)
    Fx = w * x / (2.0 * (eps + psi))
    Fz = 0.5 * w * L * numerator / (eps + tanh_psi)
    # Where a product overflows (w L eps beyond the dtype's range while Fz is not), the
    # quotients first; elsewhere the expressions above, unchanged. Under a cond: the
    # extra divisions run only for an array that has such a lane.

    def quotients_first(Fx, Fz, *args):
        x, w, L, eps, psi, numerator, tanh_psi = args
        Fx = jnp.where(jnp.isfinite(Fx), Fx, (0.5 * w) * (x / (eps + psi)))
        Fz = jnp.where(jnp.isfinite(Fz), Fz, (0.5 * w * L) * (numerator / (eps + tanh_psi)))
        return Fx, Fz

    finite = jnp.all(jnp.isfinite(Fx) & jnp.isfinite(Fz))
    args = (x, w, L, eps, psi, numerator, tanh_psi)
    return jax.lax.cond(finite, lambda Fx, Fz, *_: (Fx, Fz), quotients_first, Fx, Fz, *args)
