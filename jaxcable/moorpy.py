"""A drop-in for MoorPy's ``catenary`` (``moorpy.Catenary.catenary``), on jaxcable's solver.

Same arguments, meanings and returns, so that ``from jaxcable.moorpy import catenary``
replaces ``from moorpy.Catenary import catenary``. Unlike the original, arguments may be
arrays (broadcast, one compiled call), ``jit`` and ``vmap`` work, every output is
differentiable in every argument, the stiffness matrices are the exact derivatives (autodiff
through the implicit root), and no answer is an approximation: each line has a status in
``info["status"]``. See docs/mooring.md.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from ._seabed import line_forces, line_points, low_point_drop
from ._solution import Status
from ._solve import in_buckets, is_eager

__all__ = ["catenary", "PROFILE_U"]

#: ``info["ProfileType"]`` of a line resting on the seabed between two raised ends (MoorPy's
#: ``"U"``; an integer here, so that profile types form an array).
PROFILE_U = 9


def catenary(
    XF: ArrayLike,
    ZF: ArrayLike,
    L: ArrayLike,
    EA: ArrayLike,
    W: ArrayLike,
    CB: ArrayLike = 0,
    alpha: ArrayLike = 0,
    HF0: ArrayLike = 0,
    VF0: ArrayLike = 0,
    Tol: float = 0.000001,
    nNodes: int = 20,
    MaxIter: int = 100,
    plots: int = 0,
    depth: ArrayLike = 0,
):
    """End forces of a mooring line, MoorPy's ``catenary`` (same signature and returns).

    End A (anchor) at the origin, end B (fairlead) ``XF`` across (> 0) and ``ZF`` up.

    Arguments:
        XF, ZF: position of B relative to A, m.
        L: unstrained length, m (> 0). EA: axial stiffness, N (> 0).
        W: net weight per length in water, N/m (nonzero; < 0: a buoyant line, which never
            rests on the seabed).
        CB: ``>= 0``: A rests on a horizontal seabed with this friction coefficient;
            ``< 0``: the seabed lies ``|CB|`` below A (no friction), and the line may rest
            on it between its raised ends (``ProfileType`` ``PROFILE_U``).
        alpha: seabed slope, degrees: only 0 is supported (``ValueError`` otherwise).
        HF0, VF0, Tol, MaxIter: MoorPy's guesses and solver settings; accepted and not
            needed (the answer is exact to working precision whatever they are).
        nNodes: number of points in ``info["X"], info["Z"], info["s"], info["Te"]``.
        plots: 0 to 3 accepted (node data is always returned); drawing (> 3) is not.
        depth: water depth, m, used by MoorPy for buoyant lines reaching the surface;
            that is not modelled: such lines get ``Status.OUT_OF_RANGE``.

    Returns:
        ``(fAH, fAV, fBH, fBV, info)``: the forces the line puts on A and on B (horizontal
        positive from A to B, vertical positive up), and a dict with MoorPy's keys ``HF``,
        ``VF`` (tension at B, ``= -fBH, -fBV``), ``HA``, ``VA``, ``LBot`` (laid length),
        ``ProfileType`` (0 all on the seabed, 1 suspended, 2 touchdown with anchor
        tension, 3 touchdown with friction taking it all, 4 slack onto the seabed,
        5 slack between raised ends, ``PROFILE_U``), ``Zextreme``, ``stiffnessB``
        (``d(HF, VF)/d(XF, ZF)``, i.e. ``-d(fBH, fBV)/d(XF, ZF)``), ``stiffnessA``
        (``d(fAH, fAV)/d(XF, ZF)``: the seabed moves with A), ``stiffnessBA`` (``= -``
        ``stiffnessB``'s counterpart for B's forces under A's motion), node data ``X``,
        ``Z``, ``s``, ``Te``, and ``status`` (``jaxcable.Status`` per line), ``error``.
        Matrices have shape ``(..., 2, 2)``.

    Raises:
        ValueError: ``alpha != 0``, ``plots > 3``, or (eager calls) an argument outside
            its domain, naming it.

    Examples:
        MoorPy's first test case (a chain with 203 m on the seabed, friction 5):

        >>> import jax
        >>> from jaxcable.moorpy import catenary
        >>> fAH, fAV, fBH, fBV, info = catenary(400, 200, 500.0, 7.51e12, 800.0, CB=5.0)
        >>> print(f"{float(fBH):.1f} {float(fBV):.1f} {float(info['LBot']):.3f}")
        -96643.5 -237751.8 202.810
    """
    if is_eager(alpha) and np.any(np.asarray(alpha) != 0):
        raise ValueError(
            "catenary: alpha (seabed slope) must be 0; sloped seabeds are not supported"
        )
    if not isinstance(plots, (int, np.integer)) or not 0 <= plots <= 3:
        raise ValueError(f"catenary: plots must be 0 to 3 (no drawing), got {plots!r}")
    if not isinstance(nNodes, (int, np.integer)) or nNodes < 2:
        raise ValueError(f"catenary: nNodes must be an int >= 2, got {nNodes!r}")
    if not isinstance(MaxIter, (int, np.integer)) or MaxIter < 1:
        raise ValueError(f"catenary: MaxIter must be a positive int, got {MaxIter!r}")
    args = dict(XF=XF, ZF=ZF, L=L, EA=EA, W=W, CB=CB, depth=depth)
    dtype = jnp.result_type(*args.values(), float)
    arrays = {k: jnp.asarray(v, dtype) for k, v in args.items()}
    shape = jnp.broadcast_shapes(*(a.shape for a in arrays.values()))
    arrays = {k: jnp.broadcast_to(a, shape) for k, a in arrays.items()}
    if is_eager(arrays):
        _check_eager({k: np.asarray(v) for k, v in arrays.items()})
    return in_buckets(_catenary, arrays, int(nNodes), pad_scalars=False)


def _rules(a):
    xp = jnp if not isinstance(a["XF"], np.ndarray) else np
    finite = xp.ones(a["XF"].shape, bool)
    for v in a.values():
        finite = finite & xp.isfinite(v)
    seabed = xp.maximum(-a["CB"], 0.0)
    return {
        "XF": (a["XF"] > 0, "must be > 0"),
        "L": (a["L"] > 0, "must be > 0"),
        "EA": (a["EA"] > 0, "must be > 0"),
        "W": (a["W"] != 0, "must be nonzero"),
        "ZF": ((a["W"] < 0) | (a["ZF"] >= -seabed), "puts end B below the seabed"),
        "finite": (finite, "all arguments must be finite"),
    }


def _check_eager(a) -> None:
    for name, (ok, text) in _rules(a).items():
        bad = ~np.asarray(ok)
        if bad.any():
            label = "" if name == "finite" else f"{name} "
            raise ValueError(
                f"catenary: {label}{text}; got {a.get(name, a['XF'])[bad].ravel()[0]!r}"
            )


def _forces(XF, ZF, seabed, a):
    """``(fAH, fAV, fBH, fBV)`` and the other outputs, from sanitised arrays."""
    friction = jnp.maximum(a["CB"], 0.0)
    out = line_forces(XF, ZF, a["L"], a["W"], a["EA"], friction, seabed)
    forces = (out["Fx_O"], out["Fz_O"], -out["Fx"], -out["Fz"])
    return forces, out


def _lines(a, nNodes):
    ok = jnp.ones(a["XF"].shape, bool)
    for good, _ in _rules(a).values():
        ok &= good
    stand_in = dict(XF=80.0, ZF=40.0, L=100.0, EA=1e9, W=100.0, CB=0.0, depth=0.0)
    s = {k: jnp.where(ok, v, stand_in[k]) for k, v in a.items()}

    seabed = jnp.maximum(-s["CB"], 0.0)

    def f(XF, ZF, d):
        return _forces(XF, ZF, d, s)  # (forces, other outputs): the latter as aux

    ones, zeros = jnp.ones_like(s["XF"]), jnp.zeros_like(s["XF"])
    primal = (s["XF"], s["ZF"], seabed)
    # A rising with the seabed fixed: ZF falls and the seabed's depth below A grows.
    # With A on the seabed (CB >= 0) the seabed moves with A (A cannot lift off).
    fixed = (s["CB"] < 0).astype(ones.dtype)
    # The three directions (x, z, A's motion) in one forward pass: one primal solve.
    directions = (
        jnp.stack([ones, zeros, zeros]),
        jnp.stack([zeros, ones, ones]),
        jnp.stack([zeros, zeros, -fixed]),
    )

    def push(dx, dz, dd):
        return jax.jvp(f, primal, (dx, dz, dd), has_aux=True)

    forces, tangents, out = jax.vmap(push, out_axes=(None, 0, None))(*directions)
    d_x, d_z, d_a = (tuple(t[i] for t in tangents) for i in range(3))
    fAH, fAV, fBH, fBV = forces

    # The three matrices as one array: XLA then reads the tangents in one pass.
    k = jnp.stack(
        [-d_x[2], -d_z[2], -d_x[3], -d_z[3], d_x[0], d_a[0], d_x[1], d_a[1]]
        + [d_x[2], d_a[2], d_x[3], d_a[3]],
        0,
    )
    k = jnp.moveaxis(k, 0, -1).reshape(fAH.shape + (3, 2, 2))
    W = s["W"]
    up = W < 0
    touch, slack = out["touchdown"], out["touchdown"] & (out["Fx"] == 0)
    on_floor = (s["ZF"] == 0) & (seabed == 0)
    profile = jnp.where(
        ~touch,
        1,
        jnp.where(
            slack,
            jnp.where(seabed > 0, 5, 4),
            jnp.where(
                seabed > 0,
                PROFILE_U,
                jnp.where(on_floor & (out["laid_length"] >= s["L"]), 0, jnp.where(fAH > 0, 2, 3)),
            ),
        ),
    )
    # Extreme elevation (in the direction of the weight) of a suspended line, where inside.
    wl = jnp.abs(W) * s["L"]
    v_o, v_b = jnp.where(up, -fAV, fAV), jnp.where(up, -out["Fz"], out["Fz"])
    inside = ~touch & (v_o < 0) & (v_b > 0) & (out["Fx"] > 0)
    h = jnp.where(inside, out["Fx"] / wl, 1.0)
    drop = s["L"] * low_point_drop(h, jnp.where(inside, v_o / wl, -1.0), wl / s["EA"])
    z_extreme = jnp.where(inside, -drop, jnp.where(touch, -seabed, 0.0))
    z_extreme = jnp.where(up, -z_extreme, z_extreme)
    # A buoyant line rising above the water surface is outside the model.
    surface = s["depth"] - seabed
    above = up & (s["depth"] > 0) & ((s["ZF"] > surface) | (z_extreme > surface))
    status = jnp.where(above, Status.OUT_OF_RANGE, out["status"])
    status = jnp.where(ok, status, Status.INVALID_INPUT).astype(jnp.int8)
    good = ok & ~above
    t = jnp.linspace(0.0, 1.0, nNodes, dtype=s["L"].dtype)
    arc = s["L"][..., None] * t.reshape((1,) * s["L"].ndim + (nNodes,))
    xs, zs, Te = line_points(
        *(s[k][..., None] for k in ("XF", "ZF", "L", "W", "EA")),
        jnp.maximum(s["CB"], 0.0)[..., None],
        seabed[..., None],
        out["Fx"][..., None],
        out["Fz"][..., None],
        arc,
    )

    def clean(value, extra=0):
        mask = good.reshape(good.shape + (1,) * extra)
        return jnp.where(mask, value, jnp.nan)

    k = clean(k, 3)

    info = dict(
        HF=clean(out["Fx"]),
        VF=clean(out["Fz"]),
        HA=clean(fAH),
        VA=clean(fAV),
        LBot=clean(out["laid_length"]),
        ProfileType=jnp.where(good, profile, -3).astype(jnp.int32),
        Zextreme=clean(z_extreme),
        stiffnessA=k[..., 1, :, :],
        stiffnessB=k[..., 0, :, :],
        stiffnessBA=k[..., 2, :, :],
        X=clean(xs, 1),
        Z=clean(zs, 1),
        s=clean(arc, 1),
        Te=clean(Te, 1),
        status=status,
        error=status != Status.OK,
    )
    return clean(fAH), clean(fAV), clean(fBH), clean(fBV), info


# Compiled (nNodes static); eager calls of arrays go through ``_solve.in_buckets``'s sizes.
# Not the lean build of small calls: its stiffness matrices differ in the last bit.
_catenary = jax.jit(_lines, static_argnums=(1,))
