"""The shape of the cable and the quantities read off it: eqs. of section 7 of docs/theory.md.

``profile`` and ``tension_along`` evaluate the parametric Irvine profile at unstrained arc
length ``s`` for a given end tension; ``cable_state`` goes from geometry to everything an
engineer reads off the solved cable (end tensions and angles, lowest point, sag, stretched
length, maximum tension) in one call. Everything is elementwise and free of Python control
flow on values, so it jits, vmaps and differentiates; the differences in the section-7
formulas are rearranged (never approximated) so that taut cables (``w L << H``) do not
cancel.
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from ._cable import Cable, is_dry
from ._fast import lean_jit
from ._inputs import CableInputs, TensionInputs
from ._model import arc_position, asinh_diff, sinh_minus_x
from ._options import Options
from ._seabed import MooringInputs, Seabed, SeabedSolution, line_points
from ._solution import Solution, Status
from ._solve import check_cable, in_buckets, is_eager, on_host, solve

# ---------------------------------------------------------------------------------------
# Cancellation-free building blocks (shared by profile, strained length and cable_state).
# ---------------------------------------------------------------------------------------


def psi_minus_tanh(psi):
    """``psi - tanh(psi)`` for ``psi >= 0`` without cancellation at small psi.

    For ``psi < 1`` it is ``(psi (cosh psi - 1) - (sinh psi - psi)) / cosh psi`` with
    ``cosh psi - 1 = 2 sinh(psi/2)^2`` and a series for ``sinh psi - psi``: the two terms
    are ``~psi^3/2`` and ``~psi^3/6``, so at most a factor 1.5 is lost (the plain
    difference loses ``3/psi^2``).
    """
    small = psi < 1.0
    p = jnp.where(small, psi, 0.5)
    cm1 = 2.0 * jnp.sinh(0.5 * p) ** 2
    series_form = (p * cm1 - sinh_minus_x(p)) / jnp.cosh(p)
    return jnp.where(small, series_form, psi - jnp.tanh(psi))


def _tension_integral(Fx, Fz, L, w):
    """``integral_0^L T(s) ds`` in N m, closed form without cancellation.

    With ``V`` running linearly from ``V0 = Fz - w L`` to ``V1 = Fz`` (``ds = dV / w``),
    ``integral sqrt(H^2 + V^2) dV = (V T + H^2 asinh(V/H)) / 2``. For ``V0 V1 >= 0`` the
    difference ``V1 T1 - V0 T0`` is rewritten as
    ``w L (V1 + V0) (H^2 + V1^2 + V0^2) / (V1 T1 + V0 T0)``; for opposite signs it is a sum
    of magnitudes already.
    """
    H = Fx
    V1, V0 = Fz, Fz - w * L
    T1, T0 = jnp.hypot(H, V1), jnp.hypot(H, V0)
    same_sign = V1 * V0 >= 0
    denom = jnp.where(same_sign, V1 * T1 + V0 * T0, 1.0)  # != 0 there since V1 - V0 = w L > 0
    vt_diff = jnp.where(
        same_sign,
        w * L * (V1 + V0) * (H * H + V1 * V1 + V0 * V0) / denom,
        V1 * T1 - V0 * T0,
    )
    D = asinh_diff(V1 / H, V0 / H, w * L / H)
    return 0.5 * vt_diff / w + 0.5 * H * (H / w) * D


# ---------------------------------------------------------------------------------------
# Public functions of a given end tension.
# ---------------------------------------------------------------------------------------


def _prepare(caller: str, Fx, Fz, L, cable, s) -> TensionInputs:
    """The checked inputs of ``profile`` and ``tension_along`` (eager errors, traced NaN
    lanes)."""
    check_cable(caller, cable)
    return TensionInputs.prepare(caller, Fx, Fz, L, cable, s)


def profile(
    Fx: ArrayLike, Fz: ArrayLike, L: ArrayLike, cable: Cable, s: ArrayLike, seabed=None
) -> tuple[jax.Array, jax.Array]:
    """Position ``(x(s), z(s))`` of the strained cable at unstrained arc length ``s``.

    Section 7 of docs/theory.md: with ``H = Fx`` and ``V(s) = Fz - w (L - s)``,

        x(s) = H s / EA + (H / w) (asinh(V(s)/H) - asinh(V(0)/H))
        z(s) = (V(0) s + w s^2 / 2) / EA + (sqrt(H^2 + V(s)^2) - sqrt(H^2 + V(0)^2)) / w

    so ``(x(0), z(0)) = (0, 0)`` and ``(x(L), z(L))`` is the end position of eq. (15.1).
    Both differences are evaluated in rearranged forms that do not cancel for taut
    cables (see ``asinh_diff`` and ``arc_position``).

    Arguments:
        Fx, Fz: tension at the ``(x, z)`` end, N (``Fx > 0``, 15.2), e.g. from
            ``jaxcable.solve``.
        L: unstrained length, m.
        cable: ``jaxcable.Cable``.
        s: unstrained arc length from the O end, m, in ``[0, L]``. All arguments broadcast
            together (NumPy rules): for ``n`` cables and ``m`` points pass ``Fx[:, None]``,
            ... and ``s`` of shape ``(n, m)`` (e.g. ``L[:, None] * t[None, :]``).

    Returns:
        ``(x_s, z_s)`` in m (``z`` up), broadcast shape, dtype of the inputs. Traced
        invalid lanes (``Fx <= 0``, ``s`` outside ``[0, L]``, non-finite, bad material)
        are NaN.

    Raises:
        ValueError: eager inputs breaking the rules above.

    Examples:
        The README's cable at mid-length and at its end (``s`` from the O end, m):

        >>> import jax.numpy as jnp
        >>> import numpy as np
        >>> import jaxcable
        >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
        >>> sol = jaxcable.solve(5.0, -2.0, 8.0, steel)
        >>> xs, zs = jaxcable.profile(sol.Fx, sol.Fz, 8.0, steel, jnp.array([4.0, 8.0]))
        >>> print(np.asarray(xs, float).round(4), np.asarray(zs, float).round(4))
        [1.8838 5.    ] [-3.4561 -2.    ]
    """
    if seabed is not None or not is_dry(cable):  # mooring lines: docs/mooring.md
        from ._seabed import seabed_profile

        return seabed_profile(Fx, Fz, L, cable, s, seabed)
    inputs = _prepare("profile", Fx, Fz, L, cable, s)
    a = inputs.sanitized()  # stand-ins Fx = Fz = L = s = 1 form a valid cable
    x_s, z_s, _ = arc_position(a.Fx, a.Fz, a.L, a.w, a.EA, a.s)
    return jnp.where(inputs.valid, x_s, jnp.nan), jnp.where(inputs.valid, z_s, jnp.nan)


def tension_along(
    Fx: ArrayLike, Fz: ArrayLike, L: ArrayLike, cable: Cable, s: ArrayLike, seabed=None
) -> jax.Array:
    """Tension magnitude ``T(s) = sqrt(Fx^2 + (Fz - w (L - s))^2)`` in N (section 7).

    Arguments and broadcasting as in ``profile``. ``T(L) = hypot(Fx, Fz)`` at the
    ``(x, z)`` end and ``T(0) = hypot(Fx, Fz - w L)`` at the O end; ``T`` is convex in
    ``s`` with its minimum ``Fx`` where ``V(s) = 0``.

    Examples:
        At the O end, half-way, and at the ``(x, z)`` end (``T_O`` and ``T`` of the
        ``jaxcable.Solution``):

        >>> import jax.numpy as jnp
        >>> import numpy as np
        >>> import jaxcable
        >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
        >>> sol = jaxcable.solve(5.0, -2.0, 8.0, steel)
        >>> T = jaxcable.tension_along(sol.Fx, sol.Fz, 8.0, steel, jnp.array([0.0, 4.0, 8.0]))
        >>> print(np.asarray(T, float).round(4))
        [4.0932 1.4148 2.5433]
    """
    if seabed is not None or not is_dry(cable):  # mooring lines: docs/mooring.md
        from ._seabed import seabed_tension_along

        return seabed_tension_along(Fx, Fz, L, cable, s, seabed)
    inputs = _prepare("tension_along", Fx, Fz, L, cable, s)
    a = inputs.sanitized()
    T = jnp.hypot(a.Fx, a.Fz - a.w * (a.L - a.s))
    return jnp.where(inputs.valid, T, jnp.nan)


# ---------------------------------------------------------------------------------------
# Geometry -> everything.
# ---------------------------------------------------------------------------------------


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class CableState:
    """Everything read off a solved cable, one entry per cable (a pytree), see ``cable_state``.

    Conventions: O end at the origin, ``(x, z)`` end at the given position, ``z`` up;
    ``s`` is unstrained arc length from O (m); forces in N, lengths in m, angles in rad.

    Attributes:
        solution: the ``jaxcable.Solution`` (``converged``, ``status``, ``psi``...).
        Fx, Fz: tension at the ``(x, z)`` end; the cable pulls that support with
            ``-(Fx, Fz)``.
        Fx_O, Fz_O: tension at the O end (``Fx``, ``Fz - w L``), also the force on the O
            support.
        T_end, T_O: tension magnitudes at the ``(x, z)`` end and at O.
        angle_end, angle_O: angle of the cable tangent to the horizontal,
            ``atan2(V, H)``, at ``s = L`` and ``s = 0``; positive means the cable rises in
            the direction of increasing ``s`` (towards the ``(x, z)`` end). The elastic
            stretch is along the tangent, so the strained tangent is parallel to ``(H, V)``.
        lowest_s, lowest_x, lowest_z: the lowest point of the cable, the minimum of
            ``z(s)`` over ``[0, L]``: the interior point ``s* = L - Fz/w`` where ``V = 0``
            if ``0 < s* < L``, otherwise the lower end (O, ``s = 0``, when ``Fz - w L >= 0``;
            the ``(x, z)`` end, ``s = L``, when ``Fz <= 0``).
        lowest_interior: True where the lowest point is interior (``Fz > 0 > Fz - w L``).
        sag, sag_s, sag_x, sag_z: maximum sag, the largest distance of the cable from its
            chord (m, positive below the chord, never negative: the cable lies below its
            chord), at the point where the tangent is parallel to the chord,
            ``V(s)/H = z/x``. Absolute accuracy: a few ulp of the chord length.
        strained_length: the stretched length ``integral_0^L (1 + T(s)/EA) ds``, m.
        T_max, T_max_s: largest tension along the cable and its ``s`` (the end with the
            larger ``|V|``, since ``T(s)`` is convex).
        laid_length, touchdown: with a seabed (``cable_state(..., seabed=)``), the
            unstrained length resting on the seabed (m) and whether the line touches it;
            ``None`` without a seabed.

    With a seabed the O end is the anchor: ``Fx_O, Fz_O`` and ``T_O`` are the anchor's
    tension (friction reduces ``Fx_O``, down to 0, eq. (M3) of docs/mooring.md), the
    lowest point of a touching line is its touchdown point (``s = L - Fz/w``, where it
    leaves the seabed toward the ``(x, z)`` end; the whole laid part is as low), and
    ``T_max`` is the larger end tension (the laid part carries at most ``Fx``). For a
    buoyant line (net weight ``w < 0``) "below" means along the net weight: ``sag`` is
    its largest distance above the chord, and the lowest point is its lower end.

    Examples:
        >>> import jaxcable
        >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
        >>> st = jaxcable.cable_state(5.0, -2.0, 8.0, steel)
        >>> print(f"angle at O {st.angle_O:.4f} rad, interior low point {bool(st.lowest_interior)}")
        angle at O -1.2870 rad, interior low point True
    """

    solution: Solution
    Fx: jax.Array
    Fz: jax.Array
    Fx_O: jax.Array
    Fz_O: jax.Array
    T_end: jax.Array
    T_O: jax.Array
    angle_end: jax.Array
    angle_O: jax.Array
    lowest_s: jax.Array
    lowest_x: jax.Array
    lowest_z: jax.Array
    lowest_interior: jax.Array
    sag: jax.Array
    sag_s: jax.Array
    sag_x: jax.Array
    sag_z: jax.Array
    strained_length: jax.Array
    T_max: jax.Array
    T_max_s: jax.Array
    laid_length: jax.Array | None = None
    touchdown: jax.Array | None = None


def cable_state(
    x: ArrayLike,
    z: ArrayLike,
    L: ArrayLike,
    cable: Cable,
    *,
    seabed: Seabed | None = None,
    **solve_options: Any,
) -> CableState:
    """Solve the cable and read off its shape and loads in one call (a pytree of arrays).

    Arguments:
        x, z, L: end position of the cable and unstrained length, m (as ``solve``;
            broadcast together with the ``Cable`` fields).
        cable: ``jaxcable.Cable``; a ``Cable`` in a fluid is solved with its net weight
            (M1), which may be negative (a buoyant line).
        seabed: ``None`` (default) or a ``jaxcable.Seabed`` through the O end (the
            anchor), as for ``jaxcable.solve``: the state then has ``laid_length`` and
            ``touchdown``, and ``T_O`` is the anchor tension (docs/mooring.md, section 8).
        **solve_options: passed to ``jaxcable.solve`` (``method``, ``basis``, ``tol``,
            ``max_iter``, ``algorithm``).

    Returns:
        ``CableState``. Closed forms throughout (no sampling): with
        ``eps = w L / (2 EA)`` and psi the root of (15.8), ``Fz`` of (15.4)/(15.9) gives the
        lowest point ``s* = L - Fz/w = L/2 - (z/2) / (eps + tanh psi)`` and the
        chord-parallel point ``s = L - (Fz - Fx z/x)/w
        = L/2 - (z/2) (psi - tanh psi) / ((eps + tanh psi)(eps + psi))``, both free of
        cancellation for taut cables; positions come from ``profile``. Works under
        ``jit``/``vmap``; gradients with respect to ``x, z, L`` and the material flow
        through the implicit derivative of ``solve``. Invalid lanes are NaN (and
        ``lowest_interior`` False), with ``solution.status == Status.INVALID_INPUT``.

    Raises:
        ValueError: as ``jaxcable.solve``.

    Examples:
        The README's cable: the O end carries the larger tension, the lowest point is
        1.80 m below the (x, z) end, the cable hangs up to 2.57 m below its chord and is
        stretched by 0.01 mm:

        >>> import jaxcable
        >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
        >>> st = jaxcable.cable_state(5.0, -2.0, 8.0, steel)
        >>> print(f"T_max = {st.T_max:.4f} N at s = {st.T_max_s:.1f} m")
        T_max = 4.0932 N at s = 0.0 m
        >>> print(f"lowest point ({st.lowest_x:.4f}, {st.lowest_z:.4f}) m, sag {st.sag:.4f} m")
        lowest point (2.8777, -3.8029) m, sag 2.5705 m
        >>> print(f"stretched length {st.strained_length:.5f} m")
        stretched length 8.00001 m

        A chain anchored on the seabed, with friction: 41.43 m lie on the seabed, the
        anchor keeps 2375.7 N of the 22699.4 N horizontal tension:

        >>> chain = jaxcable.Cable(mu=100.0, E=1e9, A=1e-2)
        >>> st = jaxcable.cable_state(80.0, 40.0, 100.0, chain, seabed=jaxcable.Seabed(0.5))
        >>> print(f"laid {st.laid_length:.2f} m, anchor {st.T_O:.1f} N, Fx {st.Fx:.1f} N")
        laid 41.43 m, anchor 2375.7 N, Fx 22699.4 N
        >>> print(f"touchdown at x = {st.lowest_x:.2f} m, s = {st.lowest_s:.2f} m")
        touchdown at x = 41.49 m, s = 41.43 m
    """
    opts = Options.of(solve_options.pop("options", None), **solve_options)
    check_cable("cable_state", cable)
    inputs = CableInputs.prepare("cable_state", x, z, L, cable)
    if seabed is None and is_dry(cable):
        return in_buckets(cable_state_inputs, inputs, opts, small=cable_state_small, inline=True)
    # Mooring lines (docs/mooring.md): eager ones as one program too, their fields on the host.
    if not is_eager((inputs, cable, seabed)):
        return _mooring_state(x, z, L, cable, seabed, {"options": opts})
    # Their rules (the end above the seabed, friction >= 0, a net weight): raise here.
    MooringInputs.prepare("cable_state", x, z, L, cable, seabed, seabed_given=seabed is not None)
    line = (inputs, on_host(cable, inputs.x), on_host(seabed, inputs.x))
    return in_buckets(mooring_state_inputs, line, opts, small=mooring_state_small)


def _cable_state(inputs: CableInputs, opts: Options) -> CableState:
    """``cable_state`` of prepared inputs (``CableInputs.prepare``) of a cable in air."""
    sol = solve(inputs.x, inputs.z, inputs.L, inputs.cable, options=opts)
    valid, a = inputs.valid, inputs.sanitized()
    x, z, L = a.x, a.z, a.L
    w, EA = a.w, a.cable.E * a.cable.A
    eps = 0.5 * w * L / EA
    # Double where: harmless stand-ins (a valid cable) where solve returned NaN.
    Fx = jnp.where(valid, sol.Fx, 1.0)
    Fz = jnp.where(valid, sol.Fz, 0.5 * w * L)
    psi = jnp.where(valid, sol.psi, 1.0)
    Fz_O = Fz - w * L
    tanh_psi = jnp.tanh(psi)

    # Lowest point: V(s*) = 0 (minimum of z(s), dz/ds ~ V); clip to the lower end.
    s_low_free = 0.5 * L - 0.5 * z / (eps + tanh_psi)
    interior = (s_low_free > 0) & (s_low_free < L)
    s_low = jnp.clip(s_low_free, 0.0, L)
    x_low, z_low, _ = arc_position(Fx, Fz, L, w, EA, s_low)
    at_end = s_low_free >= L
    x_low = jnp.where(at_end, x, jnp.where(interior, x_low, 0.0))
    z_low = jnp.where(at_end, z, jnp.where(interior, z_low, 0.0))

    # Max sag: d/ds of (x(s) z - z(s) x) is (1/EA + 1/T)(H z - V(s) x), zero where
    # V(s)/H = z/x and decreasing in s, so a single maximum in (0, L).
    s_sag = 0.5 * L - 0.5 * z * psi_minus_tanh(psi) / ((eps + tanh_psi) * (eps + psi))
    s_sag = jnp.clip(s_sag, 0.0, L)
    x_sag, z_sag, _ = arc_position(Fx, Fz, L, w, EA, s_sag)
    sag = (x_sag * z - z_sag * x) / jnp.hypot(x, z)

    strained = L + _tension_integral(Fx, Fz, L, w) / EA
    return _state(
        sol,
        valid,
        Fx_O=sol.Fx,
        H=Fx,
        Fz=Fz,
        H_O=Fx,
        Fz_O=Fz_O,
        L=L,
        # Equal horizontal tensions: the larger |V| is the larger tension, without rounding.
        end_max=jnp.abs(Fz) >= jnp.abs(Fz_O),
        lowest=(s_low, x_low, z_low, interior),
        sag=(sag, s_sag, x_sag, z_sag),
        strained_length=strained,
    )


# Compiled (opts static), so that eager calls run one program; arrays go through
# ``_solve.in_buckets``'s sizes (traced calls inline it).
cable_state_inputs = jax.jit(_cable_state, static_argnums=(1,))


def _state(
    sol, valid, *, Fx_O, H, Fz, H_O, Fz_O, L, end_max, lowest, sag, strained_length, seabed=None
) -> CableState:
    """The ``CableState`` of a solved cable from its read-off quantities (dry or mooring).

    ``H, Fz`` and ``H_O, Fz_O`` are the (stand-in where invalid) tensions at the ``(x, z)``
    end and at O, ``Fx_O`` the reported O-end horizontal tension; ``end_max`` (None: compare
    the end tensions) says where ``T_max`` is; ``lowest`` is ``(s, x, z, interior)``,
    ``sag`` is ``(distance, s, x, z)``; ``seabed`` is ``(laid_length, touchdown)`` or None.
    Invalid lanes become NaN (and False).
    """

    def out(value):
        return jnp.where(valid, value, jnp.nan)

    T_end, T_O = jnp.hypot(H, Fz), jnp.hypot(H_O, Fz_O)
    if end_max is None:
        end_max = T_end >= T_O
    s_low, x_low, z_low, interior = lowest
    distance, s_sag, x_sag, z_sag = sag
    return CableState(
        solution=sol,
        Fx=sol.Fx,
        Fz=sol.Fz,
        Fx_O=Fx_O,
        Fz_O=sol.Fz_O,
        T_end=out(T_end),
        T_O=out(T_O),
        angle_end=out(jnp.arctan2(Fz, H)),
        angle_O=out(jnp.arctan2(Fz_O, H_O)),
        lowest_s=out(s_low),
        lowest_x=out(x_low),
        lowest_z=out(z_low),
        lowest_interior=valid & interior,
        sag=out(distance),
        sag_s=out(s_sag),
        sag_x=out(x_sag),
        sag_z=out(z_sag),
        strained_length=out(strained_length),
        T_max=out(jnp.where(end_max, T_end, T_O)),
        T_max_s=out(jnp.where(end_max, L, 0.0)),
        laid_length=None if seabed is None else out(seabed[0]),
        touchdown=None if seabed is None else seabed[1],
    )


@partial(jax.jit, static_argnums=(1,))
def mooring_state_inputs(line: tuple[CableInputs, Cable, Seabed | None], opts: Options):
    """``_mooring_state`` of an eager mooring line (its inputs, ``Cable`` and seabed on the
    host), compiled."""
    inputs, cable, seabed = line
    return _mooring_state(inputs.x, inputs.z, inputs.L, cable, seabed, {"options": opts})


# The small buckets of eager calls compile with the lean CPU emitters (the same bits).
cable_state_small = lean_jit(_cable_state, static_argnums=(1,))
mooring_state_small = lean_jit(mooring_state_inputs.__wrapped__, static_argnums=(1,))


def _stretch_integral(H, V_top, length, w):
    """``integral T ds`` over a suspended stretch of unstrained ``length`` whose vertical
    tension rises (by ``w > 0`` per metre) to ``V_top`` at its upper end, N m; also for
    ``H = 0`` (a vertical stretch, ``T = |V|``) and ``length = 0``."""
    ok = (H > 0) & (length > 0)
    regular = _tension_integral(
        jnp.where(ok, H, 1.0), jnp.where(ok, V_top, 1.0), jnp.where(ok, length, 1.0), w
    )
    V_bot = V_top - w * length
    vertical = (V_top * jnp.abs(V_top) - V_bot * jnp.abs(V_bot)) / (2.0 * w)
    return jnp.where(ok, regular, jnp.where(length > 0, vertical, 0.0))


def _mooring_state(x, z, L, cable, seabed, solve_options) -> CableState:
    """``cable_state`` of a mooring line: a seabed, or a cable in a fluid (docs/mooring.md).

    The parts of the line from O: a stretch hanging to the seabed (length ``s_A``, none
    with the anchor on it), the laid part (``L_B``), the stretch rising to the end; a
    suspended line is one stretch. Worked in the mirror frame of a buoyant line (section
    5), where the net weight ``|w|`` points down.
    """
    sol = solve(x, z, L, cable, seabed=seabed, **solve_options)
    inputs = CableInputs.prepare("cable_state", x, z, L, cable)
    shape, dtype = inputs.x.shape, inputs.x.dtype
    on_floor = seabed is not None
    sea = Seabed() if seabed is None else seabed
    rho = 0.0 if cable.rho_fluid is None else cable.rho_fluid
    area = cable.A if cable.A_displaced is None else cable.A_displaced
    c = inputs.cable

    def full(value):
        return jnp.broadcast_to(jnp.asarray(value, dtype), shape)

    w_net = (c.mu - full(rho) * full(area)) * c.g
    valid = inputs.valid & (sol.status != Status.INVALID_INPUT)
    if isinstance(sol, SeabedSolution):
        Fx_O, laid, touch = sol.Fx_O, sol.laid_length, sol.touchdown
    else:
        Fx_O, laid, touch = sol.Fx, jnp.zeros(shape, dtype), jnp.zeros(shape, bool)

    def ok(value, stand_in):
        return jnp.where(valid, value, stand_in)

    # Double where: a valid stand-in line (suspended, hanging) where the solve gave NaN.
    x_, z_, L_ = ok(inputs.x, 1.0), ok(inputs.z, 0.0), ok(inputs.L, 1.0)
    w = ok(w_net, 1.0)
    EA = ok(c.E * c.A, 1.0)
    friction, depth = ok(full(sea.friction), 0.0), ok(full(sea.depth), 0.0)
    H, Fz, Fz_O = ok(sol.Fx, 1.0), ok(sol.Fz, 0.5 * w * L_), ok(sol.Fz_O, -0.5 * w * L_)
    HO, laid, touch = ok(Fx_O, H), ok(laid, 0.0), touch & valid
    sign = jnp.where(w < 0, -1.0, 1.0).astype(dtype)
    wa, zm, VB = jnp.abs(w), sign * z_, sign * Fz

    # A slack line (H = 0 on the seabed) hangs vertically from O down to the seabed and
    # from the end down to it; its laid part reaches (x, -depth), the excess folded there.
    slack = touch & (H == 0)

    def at(s, on_laid_start=False):
        xs, zs, _ = line_points(x_, z_, L_, w, EA, friction, depth, H, Fz, s, on_floor)
        fold = 0.0 if on_laid_start else x_
        return jnp.where(slack, fold, xs), jnp.where(slack, 0.0 - depth, zs)

    # Unstrained arc lengths of the parts: V rises by |w| per metre from 0 on the seabed.
    s_B = jnp.where(touch, L_ - VB / wa, L_)  # where the line leaves the seabed toward B
    s_A = jnp.where(touch, s_B - laid, L_)  # end of the part hanging from O
    V_A = jnp.where(touch, 0.0, VB)  # vertical tension at s_A
    # Lowest point: V = 0 (the touchdown point on a touching line), else the lower end.
    s_free = L_ - VB / wa
    interior = (w > 0) & (s_free > 0) & (s_free < L_)
    lower_end = jnp.where((w > 0) & (s_free <= 0) | (w < 0) & (z_ >= 0), 0.0, L_)
    s_low = jnp.where(interior, s_free, lower_end)
    x_low, z_low = at(s_low)
    z_low = jnp.where(touch, 0.0 - depth, z_low)  # on the seabed (not the rounded rise)
    # Largest distance from the chord, along the weight: on each hanging part at the
    # tangent parallel to the chord, V/H = zm/x, or at an end of the (straight) laid part.
    slope = H * zm / x_
    arcs = (
        jnp.clip((slope - (V_A - wa * s_A)) / wa, 0.0, s_A),
        jnp.clip(s_B + slope / wa, s_B, L_),
        s_A,
        s_B,
    )
    points = [at(s, on_laid_start=i in (0, 2)) for i, s in enumerate(arcs)]
    candidates = jnp.stack(arcs)
    xs, zs = jnp.stack([p[0] for p in points]), jnp.stack([p[1] for p in points])
    distance = (xs * zm[None] - sign[None] * zs * x_[None]) / jnp.hypot(x_, z_)[None]
    best = jnp.argmax(distance, axis=0)

    def pick(values):
        return jnp.take_along_axis(values, best[None], axis=0)[0]

    # Stretched length: the hanging parts (closed form) and the laid part (M3).
    cw = jnp.where(depth > 0, 0.0, friction) * wa
    absorbed = cw * laid > H
    loaded = jnp.where(absorbed, H / jnp.where(absorbed, cw, 1.0), laid)
    laid_integral = loaded * (H - 0.5 * cw * loaded)
    integral = (
        _stretch_integral(H, V_A, s_A, wa)
        + laid_integral
        + jnp.where(touch, _stretch_integral(H, VB, L_ - s_B, wa), 0.0)
    )
    return _state(
        sol,
        valid,
        Fx_O=Fx_O,
        H=H,
        Fz=Fz,
        H_O=HO,
        Fz_O=Fz_O,
        L=L_,
        end_max=None,
        lowest=(s_low, x_low, z_low, interior),
        sag=(pick(distance), pick(candidates), pick(xs), pick(zs)),
        strained_length=L_ + integral / EA,
        seabed=(laid, touch) if on_floor else None,
    )
