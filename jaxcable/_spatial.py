"""Cables in three dimensions (section 8 of docs/theory.md) and end stiffness matrices.

A cable from a fixed exit point P (pulley or anchor) to an attachment point B lies in the
vertical plane through P and B, so the planar solve of ``jaxcable.solve`` gives its
forces once the geometry is expressed in that plane: with ``up`` the unit vector against
gravity, ``d = B - P``, ``z = d . up``, ``d_h = d - z up``, ``x = |d_h|`` and ``e = d_h / x``.
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from ._cable import Cable, is_dry
from ._fast import lean_jit
from ._inputs import CableInputs, SpatialInputs
from ._options import Options
from ._seabed import MooringInputs, Seabed, SeabedSolution
from ._solution import Solution, Status
from ._solve import check_cable, in_buckets, is_eager, on_host, solve


def _vertical_floor(L: jax.Array) -> jax.Array:
    """The horizontal offset below which a cable is treated as exactly vertical, m.

    ``eps_machine**1.5 * L`` (3.3e-24 L in float64, 4.1e-11 L in float32). Below it, the
    planar solve is evaluated at this offset instead: the horizontal force ``(Fx/x) d_h``
    then differs from the exact one by at most ``(Fx/x) x_floor <= w L eps_machine**1.5``,
    below one rounding unit of forces of order ``w L``. Rounding of ``d - (d . up) up``
    alone leaves offsets of order ``eps_machine |d|``, so the floor is reached only by
    geometry that is vertical to a few bits. (A smaller floor, ``eps**2 L``, made the
    float32 planar solve miss its tolerance; measured.)
    """
    eps = float(np.finfo(L.dtype).eps)
    return L * eps**1.5


def _forces(inputs: SpatialInputs, solve_options, seabed=None):
    """Core of ``cable_forces_3d`` on prepared (sanitised) inputs: ``(f_on_B, f_on_P,
    solution)``, the planar solve (with ``seabed``, the mooring line's) in the plane."""
    d_h, z, u = inputs.d_h, inputs.z, inputs.up
    x2 = jnp.sum(d_h * d_h, axis=-1)
    floor = _vertical_floor(inputs.L)
    # Safe norm ("double where"): |d_h| has no derivative at d_h = 0, and the planar solve
    # needs x > 0, so below the floor it gets the floor and x itself is held at 0.
    offset = x2 > floor * floor
    x = jnp.where(offset, jnp.sqrt(jnp.where(offset, x2, 1.0)), 0.0)
    x_solve = jnp.where(offset, x, floor)
    if seabed is None:
        sol = solve(x_solve, z, inputs.L, inputs.cable, **solve_options)
        Fx_O = sol.Fx
    else:
        sol = solve(x_solve, z, inputs.L, inputs.cable, seabed=seabed, **solve_options)
        Fx_O = sol.Fx_O
    # Fx = w x / (2 (eps + psi)) is proportional to x, so Fx/x is finite at every offset and
    # the horizontal force Fx e = (Fx/x) d_h needs no unit vector e (undefined at x = 0).
    k_h = sol.Fx / x_solve
    horizontal = k_h[..., None] * d_h
    f_on_B = -(horizontal + sol.Fz[..., None] * u)
    if seabed is None:
        f_on_P = horizontal + sol.Fz_O[..., None] * u
        return f_on_B, f_on_P, dataclasses.replace(sol, Fx=k_h * x)
    # The anchor's horizontal force is what friction leaves of Fx (M3).
    k_o = Fx_O / x_solve
    f_on_P = k_o[..., None] * d_h + sol.Fz_O[..., None] * u
    return f_on_B, f_on_P, dataclasses.replace(sol, Fx=k_h * x, Fx_O=k_o * x)


def cable_forces_3d(
    P: ArrayLike,
    B: ArrayLike,
    L: ArrayLike,
    cable: Cable,
    up: ArrayLike = (0.0, 0.0, 1.0),
    *,
    seabed: Seabed | None = None,
    **solve_options: Any,
) -> tuple[jax.Array, jax.Array, Solution | SeabedSolution]:
    """Forces of a sagging cable between an exit point P and an attachment point B in 3-D.

    The cable hangs in the vertical plane through P and B (section 8 of docs/theory.md).
    With ``up`` normalised, ``d = B - P``, ``z = d . up``, ``d_h = d - z up``, ``x = |d_h|``
    and ``e = d_h / x``, the planar problem (15.1) is solved with its O end at P and its
    ``(x, z)`` end at B, and

        f_on_B = -(Fx e + Fz up),        f_on_P = Fx e + (Fz - w L) up,

    so ``f_on_B + f_on_P = -w L up``: the supports carry the cable's weight.

    Arguments:
        P: exit point (pulley or anchor), m, shape ``(..., 3)``.
        B: attachment point (platform), m, shape ``(..., 3)``.
        L: unstrained length, m, broadcasting against the leading axes ``...``.
        cable: ``Cable``; its fields broadcast against the leading axes.
        up: direction against gravity, shape ``(3,)`` or ``(..., 3)``; any non-zero
            vector, normalised here. Default ``(0, 0, 1)``.
        seabed: ``None`` (the default: a suspended cable), or a ``jaxcable.Seabed``: P is
            the anchor, the seabed the horizontal plane ``seabed.depth`` below P (normal
            ``up``), and the line may rest on it (docs/mooring.md). The line lies in the
            vertical plane through P and B as before; ``e`` is the horizontal
            anchor-to-fairlead direction, the laid part runs along it, and the planar
            solve is ``solve(x, z, L, cable, seabed=seabed)``. Then
            ``f_on_P = Fx_O e + Fz_O up`` (M9), the anchor keeping ``Fx_O`` of (M3), and
            ``f_on_B + f_on_P = -w L up + (seabed reaction and friction)``.
        **solve_options: passed to ``jaxcable.solve`` (``method``, ``basis``, ``tol``,
            ``max_iter``, ``algorithm``).

    Returns:
        ``(f_on_B, f_on_P, solution)``: the forces the cable exerts on B and on P in world
        coordinates (N, shape ``(..., 3)``), and the planar ``Solution`` (``Fx`` the
        horizontal tension, ``Fz`` the vertical tension at B, ``Fz_O`` at P); with a
        seabed the ``SeabedSolution`` (also ``Fx_O``, ``laid_length``, ``touchdown``).
        Lanes with invalid traced input (non-finite coordinates, L or a material field
        <= 0) hold NaN with ``status == Status.INVALID_INPUT``. Works under ``jit``,
        ``vmap`` and every autodiff transform (through the ``custom_jvp`` of
        ``jaxcable.solve``, or of the seabed root). A ``Cable`` in a fluid
        (``rho_fluid``) is solved with its net weight (M1).

    Raises:
        ValueError: (eager calls) for a coordinate that is not finite, ``L`` or a material
            field that is not > 0, a zero ``up``, a last axis that is not 3 long, or (with
            a seabed) B below the seabed (``z`` below ``-seabed.depth``) or a negative
            friction or depth.

    Note:
        Vertical limit. As ``x -> 0`` the planar solution has ``Fx = w x / (2 (eps + psi))``
        (15.4, 15.7) with ``eps = w L / (2 EA)``, so ``Fx/x`` stays finite and the horizontal
        force ``Fx e = (Fx/x) d_h`` is computed without ``e``; it tends to 0 exactly, and
        ``Fz`` tends to ``(w L / 2) (1 + (z/L) / (eps + 1))`` for a slack cable (``psi ->
        inf``) or to the stretched vertical cable's value (finite psi when
        ``|z| > L (1 + eps)``). Below an offset of ``eps_machine**1.5 * L`` (3.3e-24 L in
        float64) the planar solve is evaluated at that offset; forces and derivatives are
        finite there, including at ``x = 0`` (B directly above or below P). For a slack
        cable the horizontal stiffness ``Fx/x ~ w / (2 log(L/x))`` tends to 0 only
        logarithmically; it is held at its value at the floor offset below it.

    Examples:
        The README's cable turned into 3-D: ``B - P = (3, 4, -2)`` is 5 m across and 2 m
        down, so the planar forces are those of ``solve(5, -2, 8)``, with the horizontal
        part along ``e = (0.6, 0.8, 0)``; the two supports carry the weight ``w L``:

        >>> import jax.numpy as jnp
        >>> import numpy as np
        >>> import jaxcable
        >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
        >>> P, B = jnp.array([0.0, 0.0, 0.0]), jnp.array([3.0, 4.0, -2.0])
        >>> f_on_B, f_on_P, sol = jaxcable.cable_forces_3d(P, B, 8.0, steel)
        >>> print(np.asarray(f_on_B, float).round(4), f"Fx = {sol.Fx:.4f} N")
        [-0.6876 -0.9169 -2.2704] Fx = 1.1461 N
        >>> print(np.asarray(f_on_B + f_on_P, float).round(4), f"w L = {steel.w * 8.0:.4f} N")
        [ 0.      0.     -6.1999] w L = 6.1999 N

        A chain anchored on the seabed at P, its fairlead B 80 m away horizontally and
        40 m up: 41.4 m of it lie on the seabed toward B, and friction leaves the anchor
        a part of the horizontal tension:

        >>> chain = jaxcable.Cable(mu=100.0, E=1e9, A=1e-2)
        >>> sea = jaxcable.Seabed(friction=0.5)
        >>> B = jnp.array([48.0, 64.0, 40.0])
        >>> f_on_B, f_on_P, sol = jaxcable.cable_forces_3d(P, B, 100.0, chain, seabed=sea)
        >>> print(np.asarray(f_on_B, float).round(1), f"laid {float(sol.laid_length):.2f} m")
        [-13619.6 -18159.5 -57452.7] laid 41.43 m
        >>> print(np.asarray(f_on_P, float).round(1))
        [1425.4 1900.6    0. ]
    """
    check_cable("cable_forces_3d", cable)
    inputs = SpatialInputs.prepare("cable_forces_3d", P, B, L, cable, up)
    opts = Options.of(solve_options.pop("options", None), **solve_options)
    if seabed is None and is_dry(cable):
        return in_buckets(
            forces_3d_in_air,
            inputs,
            opts,
            small=forces_3d_in_air_small,
            shape=np.shape(inputs.L),
            inline=True,
        )
    if not is_eager((inputs, seabed)):
        return _forces_3d(inputs, {"options": opts}, seabed)
    _check_mooring_rules("cable_forces_3d", inputs, cable, seabed)  # eager: raise here
    return in_buckets(
        forces_3d_moored,
        _on_host(inputs, seabed),
        opts,
        small=forces_3d_moored_small,
        shape=np.shape(inputs.L),
    )


def _forces_3d(inputs: SpatialInputs, solve_options, seabed=None):
    """``cable_forces_3d`` of prepared inputs."""
    f_on_B, f_on_P, sol = _forces(inputs, solve_options, seabed)
    valid = inputs.valid

    def out(value):
        mask = valid if value.ndim == valid.ndim else valid[..., None]
        return jnp.where(mask, value, jnp.nan)

    status = jnp.where(valid, sol.status, Status.INVALID_INPUT).astype(jnp.int8)
    if isinstance(sol, SeabedSolution):
        sol = SeabedSolution(
            **{k: out(getattr(sol, k)) for k in ("Fx", "Fz", "Fx_O", "Fz_O", "laid_length")},
            touchdown=sol.touchdown & valid,
            iterations=sol.iterations,
            status=status,
        )
    else:
        sol = Solution(
            **{k: out(getattr(sol, k)) for k in ("Fx", "Fz", "Fz_O", "psi", "chi")},
            iterations=sol.iterations,
            status=status,
        )
    return out(f_on_B), out(f_on_P), sol


@partial(jax.jit, static_argnums=(1,))
def forces_3d_in_air(inputs: SpatialInputs, opts: Options):
    """``_forces_3d`` of a cable in air, compiled: eager calls run one program, their
    arrays padded to ``_solve.in_buckets``'s sizes (traced calls inline it)."""
    return _forces_3d(inputs, {"options": opts})


@partial(jax.jit, static_argnums=(1,))
def forces_3d_moored(line: tuple[SpatialInputs, Seabed | None], opts: Options):
    """``_forces_3d`` of a mooring line (``_on_host``'s inputs), compiled for eager calls."""
    return _forces_3d(line[0], {"options": opts}, line[1])


# The small buckets of eager calls compile with the lean CPU emitters (the same bits: tests).
forces_3d_in_air_small = lean_jit(forces_3d_in_air.__wrapped__, static_argnums=(1,))
forces_3d_moored_small = lean_jit(forces_3d_moored.__wrapped__, static_argnums=(1,))


def _check_mooring_rules(caller: str, inputs: SpatialInputs, cable: Cable, seabed) -> None:
    """The mooring rules on the planar line (B above the seabed, friction >= 0, a net
    weight; ``ValueError`` for eager values that break one, naming ``caller``), as for
    ``stiffness``; they do not involve the horizontal span (here 1). Eager inputs are
    checked on the host."""
    z = inputs.z
    span = (np if isinstance(z, np.ndarray) else jnp).ones_like(z)
    given = seabed is not None
    MooringInputs.prepare(caller, span, z, inputs.L, cable, seabed, seabed_given=given)


def _on_host(inputs: SpatialInputs, seabed: Seabed | None):
    """An eager mooring line's inputs with its fluid and seabed fields as arrays of the
    inputs' shape (``in_buckets`` pads them with the rest)."""
    cable = on_host(inputs.cable, inputs.L)
    return dataclasses.replace(inputs, cable=cable), on_host(seabed, inputs.L)


def _jvp_columns(fun, primal: jax.Array, tangents: jax.Array) -> tuple[jax.Array, Any]:
    """Directional derivatives of ``fun`` at ``primal`` along each row of ``tangents``, and
    the auxiliary output of ``fun`` (which returns ``(value, aux)``) at ``primal``.

    The rows are mapped with ``vmap`` while the primal stays unbatched, so the solve inside
    ``fun`` (and its ``while_loop``) runs once for all directions, and its status comes out
    as ``aux`` without a solve of its own.
    """

    def column(t):
        _, tangent, aux = jax.jvp(fun, (primal,), (t,), has_aux=True)
        return tangent, aux

    return jax.vmap(column, out_axes=(0, None))(tangents)


def stiffness(
    x: ArrayLike,
    z: ArrayLike,
    L: ArrayLike,
    cable: Cable,
    *,
    seabed: Seabed | None = None,
    **solve_options: Any,
) -> jax.Array:
    """Stiffness of the ``(x, z)`` end of a planar cable: ``d(Fx, Fz) / d(x, z)``, N/m.

    ``K[..., i, j] = dF_i / dq_j`` with ``F = (Fx, Fz)`` the tension at the ``(x, z)`` end
    (the ``Solution`` convention) and ``q = (x, z)`` that end's position, the O end
    and ``L`` held fixed. The force on the end support is ``-F``, so ``K`` is minus the
    derivative of that force: a restoring stiffness, positive on the diagonal for a
    stable cable. This is MoorPy's ``info["stiffnessB"]`` of ``Catenary.catenary``
    (derivatives of its end-B tensions ``HF, VF`` with respect to ``XF, ZF``), with or
    without seabed contact.

    Computed exactly (to rounding) by forward-mode autodiff through the implicit-function
    ``custom_jvp`` of ``jaxcable.solve``: one solve, two tangent directions. With a seabed
    it is the derivative of the root (M5) of docs/mooring.md through the same
    implicit-function rule, the seabed (and the anchor on it) held fixed while the
    ``(x, z)`` end moves; at the touchdown switch and the friction kink the forces are
    continuous and ``K`` is one-sided (the side the solve is on).

    Arguments:
        x, z, L, cable: as for ``jaxcable.solve`` (broadcasting).
        seabed: ``None`` (no seabed) or a ``jaxcable.Seabed`` through the O end, as for
            ``jaxcable.solve``.
        **solve_options: passed to ``jaxcable.solve``.

    Returns:
        Array of shape ``(..., 2, 2)``; NaN for lanes with invalid traced input.

    Raises:
        ValueError: for eager invalid input, as ``jaxcable.solve``.

    Examples:
        ``K[i, j] = dF_i / dq_j`` for the README's cable (N/m), symmetric:

        >>> import jax.numpy as jnp
        >>> import numpy as np
        >>> import jaxcable
        >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
        >>> K = jaxcable.stiffness(5.0, -2.0, 8.0, steel)
        >>> print(np.asarray(K, float).round(4))
        [[ 0.5123 -0.0472]
         [-0.0472  0.4226]]

        A chain with 41.4 m of its 100 m on a seabed with friction 0.5: friction makes
        ``K`` unsymmetric (the line is not conservative):

        >>> chain = jaxcable.Cable(mu=100.0, E=1e9, A=1e-2)
        >>> sea = jaxcable.Seabed(friction=0.5)
        >>> K = jaxcable.stiffness(80.0, 40.0, 100.0, chain, seabed=sea)
        >>> print(np.asarray(K, float).round(1))
        [[3141.5 2116.7]
         [2123.5 2479.1]]
    """
    check_cable("stiffness", cable)
    inputs = CableInputs.prepare("stiffness", x, z, L, cable)
    if seabed is not None or not is_dry(cable):  # mooring lines: docs/mooring.md
        # Their rules (z above the seabed, friction >= 0, a net weight): eager values raise
        # here; a traced lane that breaks one comes back INVALID_INPUT from the solve below.
        MooringInputs.prepare("stiffness", x, z, L, cable, seabed, seabed_given=seabed is not None)
    opts = Options.of(solve_options.pop("options", None), **solve_options)
    if seabed is None and is_dry(cable):
        return in_buckets(stiffness_in_air, inputs, opts, small=stiffness_in_air_small, inline=True)
    if not is_eager((inputs, cable, seabed)):
        return _stiffness(inputs, {"options": opts}, seabed, cable)
    line = (inputs, on_host(cable, inputs.x), on_host(seabed, inputs.x))
    return in_buckets(stiffness_moored, line, opts, small=stiffness_moored_small)


def _stiffness(inputs: CableInputs, solve_options, seabed=None, material=None) -> jax.Array:
    """``stiffness`` of prepared inputs; ``material``: a mooring line's own ``Cable``
    (default: the inputs' sanitised material)."""
    valid, a = inputs.valid, inputs.sanitized()
    material = a.cable if material is None else material

    def forces(q):
        sol = solve(q[0], q[1], a.L, material, seabed=seabed, **solve_options)
        return jnp.stack([sol.Fx, sol.Fz]), sol.status

    q = jnp.stack([a.x, a.z])
    eye = jnp.eye(2, dtype=q.dtype).reshape((2, 2) + (1,) * q[0].ndim)
    cols, status = _jvp_columns(forces, q, jnp.broadcast_to(eye, (2,) + q.shape))  # [j, i, ...]
    K = jnp.moveaxis(cols, (0, 1), (-1, -2))
    valid = valid & (status != Status.INVALID_INPUT)
    return jnp.where(valid[..., None, None], K, jnp.nan)


@partial(jax.jit, static_argnums=(1,))
def stiffness_in_air(inputs: CableInputs, opts: Options) -> jax.Array:
    """``_stiffness`` of a cable in air, compiled (as ``forces_3d_in_air``)."""
    return _stiffness(inputs, {"options": opts})


@partial(jax.jit, static_argnums=(1,))
def stiffness_moored(line: tuple[CableInputs, Cable, Seabed | None], opts: Options):
    """``_stiffness`` of a mooring line (its inputs, ``Cable`` and seabed on the host),
    compiled for eager calls."""
    inputs, cable, seabed = line
    return _stiffness(inputs, {"options": opts}, seabed, cable)


# As for the forces: the small buckets with the lean emitters (the same bits: tests).
stiffness_in_air_small = lean_jit(stiffness_in_air.__wrapped__, static_argnums=(1,))
stiffness_moored_small = lean_jit(stiffness_moored.__wrapped__, static_argnums=(1,))


def stiffness_3d(
    P: ArrayLike,
    B: ArrayLike,
    L: ArrayLike,
    cable: Cable,
    up: ArrayLike = (0.0, 0.0, 1.0),
    *,
    seabed: Seabed | None = None,
    **solve_options: Any,
) -> jax.Array:
    """Derivative of the force on the attachment point with respect to its position, N/m.

    ``J[..., i, j] = d f_on_B[i] / d B[j]`` in world coordinates, with ``f_on_B`` of
    ``cable_forces_3d`` and P, L held fixed. **Sign:** this is the derivative of the
    force *on* B, i.e. minus the restoring stiffness: ``J = -K3`` where, with ``e`` and
    ``up`` as in ``cable_forces_3d`` and ``K`` the planar ``stiffness``,

        K3 = K_xx e e^T + K_xz e up^T + K_zx up e^T + K_zz up up^T + (Fx/x)(I - e e^T - up up^T)

    (the last term: a sideways displacement turns the cable's plane). ``J`` is symmetric
    for a conservative cable, and negative semi-definite where the cable end is stable.
    With a seabed (P the anchor on or above it, the seabed held fixed) ``K`` is the
    planar ``stiffness(..., seabed=)`` and ``Fx`` the horizontal tension at B; friction
    makes ``J`` unsymmetric.

    Arguments:
        P, B, L, cable, up, seabed, **solve_options: as for ``cable_forces_3d``.

    Returns:
        Array of shape ``(..., 3, 3)``; NaN for lanes with invalid traced input. Finite
        for B directly above or below P (see the note of ``cable_forces_3d``).

    Examples:
        The cable of the ``cable_forces_3d`` example. ``J`` is symmetric, and its
        vertical entry is minus ``K_zz`` of the planar ``stiffness``:

        >>> import jax.numpy as jnp
        >>> import numpy as np
        >>> import jaxcable
        >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
        >>> P, B = jnp.array([0.0, 0.0, 0.0]), jnp.array([3.0, 4.0, -2.0])
        >>> J = jaxcable.stiffness_3d(P, B, 8.0, steel)
        >>> print(np.asarray(J, float).round(4))
        [[-0.3311 -0.1359  0.0283]
         [-0.1359 -0.4104  0.0378]
         [ 0.0283  0.0378 -0.4226]]

        The chain of the ``cable_forces_3d`` example, anchored on a seabed with friction
        0.5: ``J[2, 2]`` is minus ``K_zz`` of ``stiffness(80, 40, 100, seabed=)``, and
        friction makes ``J`` unsymmetric:

        >>> chain = jaxcable.Cable(mu=100.0, E=1e9, A=1e-2)
        >>> B = jnp.array([48.0, 64.0, 40.0])
        >>> J = jaxcable.stiffness_3d(P, B, 100.0, chain, seabed=jaxcable.Seabed(friction=0.5))
        >>> print(np.asarray(J, float).round(1))
        [[-1312.5 -1371.7 -1270. ]
         [-1371.7 -2112.7 -1693.4]
         [-1274.1 -1698.8 -2479.1]]
    """
    check_cable("stiffness_3d", cable)
    inputs = SpatialInputs.prepare("stiffness_3d", P, B, L, cable, up)
    if seabed is not None or not is_dry(cable):
        # Eager values that break a mooring rule raise here; a traced lane that breaks one
        # comes back INVALID_INPUT from the solve.
        _check_mooring_rules("stiffness_3d", inputs, cable, seabed)
    opts = Options.of(solve_options.pop("options", None), **solve_options)
    shape = np.shape(inputs.L)
    if seabed is None and is_dry(cable):
        return in_buckets(stiffness_3d_in_air, inputs, opts, shape=shape, inline=True)
    if not is_eager((inputs, seabed)):
        return _stiffness_3d(inputs, {"options": opts}, seabed)
    return in_buckets(stiffness_3d_moored, _on_host(inputs, seabed), opts, shape=shape)


def _stiffness_3d(inputs: SpatialInputs, solve_options, seabed=None) -> jax.Array:
    """``stiffness_3d`` of prepared inputs."""
    valid, B = inputs.valid, inputs.B

    def force(b):
        f_on_B, _, sol = _forces(dataclasses.replace(inputs, B=b), solve_options, seabed)
        return f_on_B, sol.status

    eye = jnp.eye(3, dtype=B.dtype).reshape((3,) + (1,) * (B.ndim - 1) + (3,))
    cols, status = _jvp_columns(force, B, jnp.broadcast_to(eye, (3,) + B.shape))  # [j, ..., i]
    J = jnp.moveaxis(cols, 0, -1)
    valid = valid & (status != Status.INVALID_INPUT)
    return jnp.where(valid[..., None, None], J, jnp.nan)


@partial(jax.jit, static_argnums=(1,))
def stiffness_3d_in_air(inputs: SpatialInputs, opts: Options) -> jax.Array:
    """``_stiffness_3d`` of a cable in air, compiled (as ``forces_3d_in_air``, but with the
    default emitters only: the lean ones change some of its last bits)."""
    return _stiffness_3d(inputs, {"options": opts})


@partial(jax.jit, static_argnums=(1,))
def stiffness_3d_moored(line: tuple[SpatialInputs, Seabed | None], opts: Options):
    """``_stiffness_3d`` of a mooring line (``_on_host``'s inputs), compiled for eager
    calls (default emitters only: the lean ones change some of its last bits)."""
    return _stiffness_3d(line[0], {"options": opts}, line[1])
