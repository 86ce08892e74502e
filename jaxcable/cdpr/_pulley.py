"""Swivelling pulleys of radius r at the exit points, with sagging cables.

A pulley turns freely about its swivel axis, a line of any direction through the point ``A``
where the cable, arriving along the axis from the winch (unit vector ``k`` towards it), first
touches the wheel. With ``u`` the unit vector from the axis towards the platform point B
(perpendicular to ``k``) and ``v = k x u``, the wheel (radius r) lies in the plane spanned by
``k`` and

    e = cos(gamma) u + sin(gamma) v,     normal n = k x e,     centre M = A + r e,

at the swivel angle ``gamma`` (measured from the plane through the axis and B). The cable
wraps the wheel from A by the angle beta and leaves it at

    C = M + r (cos(phi) e + sin(phi) k),     phi = pi + beta

tangentially. The free span from C to B is the Irvine cable (15.1), solved in the vertical
plane through C and B (``jaxcable.cable_forces_3d``, section 8 of docs/theory.md), and its
end force on C, ``f_C = Fx e_h + (Fz - w L_free) up`` with ``(Fx, Fz)`` of (15.4) and
``e_h`` the horizontal unit vector from C towards B, lies along its end tangent. Leaving
tangentially means that tangent is in the wheel plane and perpendicular to the radius
``C - M``. The commanded length runs from A: the wrapped arc (``r beta`` stretched by the
tension at C, the pulley being frictionless and the weight of the wrapped cable carried by
the wheel) plus the free span. For each cable the three unknowns
``(gamma, phi, L_free)`` (swivel angle, position of C on the wheel, unstrained free length)
solve

    f_C . n / |f_C| = 0,     f_C . (C - M) / (r |f_C|) = 0,
    (L_free + r beta EA / (EA + |f_C|) - L) / L = 0,

by Newton, vectorised over the cables, from the straight-cable pulley kinematics (Pott's
closed form: ``gamma = 0``, C where the line from B touches the wheel); derivatives by the
implicit function theorem (the package's one rule, ``_implicit.implicit_root`` with
``dense_solve``).

For a vertical axis the wheel plane through B is vertical, so it contains the sagging span
and ``gamma = 0`` holds exactly: only ``(phi, L_free)`` move. A tilted axis couples all
three: the sagging cable's end tangent leaves the plane through the axis and B, and the
wheel swivels after it.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .._cable import FIELDS, Cable
from .._inputs import is_concrete
from .._spatial import cable_forces_3d
from ._newton import robot_root

_MAX_ITER = 30


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Pulleys:
    """Swivelling pulleys at the exit points of a ``CableRobot`` (a pytree).

    With ``pulleys`` set, ``robot.anchors`` are the points ``A`` where each cable meets its
    wheel on the swivel axis, and the commanded lengths are measured from them. The wheel
    turns freely about the axis, which may point in any direction (a vertical axis, the
    usual mounting, or one tilted towards the workspace).

    Attributes:
        radius: (m,) or scalar wheel radii, m (> 0).
        axis: (m, 3) or (3,) unit vectors along each swivel axis pointing towards the
            winch (the cable arrives at A travelling along ``-axis``): ``+up`` for a winch
            above, ``-up`` for one below, or any other direction.

    Examples:
        >>> import jax.numpy as jnp
        >>> from jaxcable import cdpr
        >>> p = cdpr.Pulleys(radius=0.1, axis=jnp.array([0.0, 0.0, 1.0]))
        >>> float(p.radius)
        0.1
        >>> tilted = cdpr.Pulleys(radius=0.1, axis=jnp.array([0.0, 0.6, 0.8]))
    """

    radius: ArrayLike
    axis: ArrayLike


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class PulleyGeometry:
    """Where each cable leaves its pulley (``pulley_geometry``); arrays of leading shape (m,).

    Attributes:
        exit_points: (m, 3) points C where the cables leave the wheels, m.
        wrap: (m,) wrap angles beta, rad.
        free_lengths: (m,) unstrained lengths of the free spans from C to B, m.
        f_on_B: (m, 3) forces of the cables on the platform, N.
        converged: (m,) True where the in-plane, tangency and length equations were met
            with the cable leaving the wheel forwards (along the wrap).
        swivel: (m,) swivel angles gamma of the wheel planes about their axes, rad,
            measured from the plane through the axis and B (positive about the axis);
            0 for a vertical axis or a weightless cable.
        centres: (m, 3) wheel centres M, m.
    """

    exit_points: jax.Array
    wrap: jax.Array
    free_lengths: jax.Array
    f_on_B: jax.Array
    converged: jax.Array
    swivel: jax.Array
    centres: jax.Array


def check_pulleys(caller: str, pulleys: Pulleys) -> None:
    """``ValueError`` for radii that are not > 0 or swivel axes that are not unit vectors
    (an axis may point in any direction)."""
    if is_concrete(pulleys.radius):
        r = np.asarray(pulleys.radius, float)
        if not np.all(np.isfinite(r) & (r > 0)):
            raise ValueError(f"{caller}: pulleys.radius must be finite and > 0, got {r}")
    if is_concrete(pulleys.axis):
        k = np.asarray(pulleys.axis, float)
        if k.shape[-1:] != (3,) or k.ndim > 2:
            raise ValueError(
                f"{caller}: pulleys.axis must have shape (3,) or (m, 3), got {k.shape}"
            )
        k = k.reshape(-1, 3)
        norm = np.linalg.norm(k, axis=1)
        if not np.all(np.isfinite(k)) or not np.allclose(norm, 1.0, rtol=0, atol=1e-6):
            raise ValueError(f"{caller}: pulleys.axis must be unit vectors (norm 1), got {k}")


def _frame(A, k, B):
    """Unit vector ``u`` from the swivel axis towards B, perpendicular to the axis."""
    d = B - A
    dh = d - jnp.sum(d * k, axis=-1, keepdims=True) * k
    n2 = jnp.sum(dh * dh, axis=-1, keepdims=True)
    ok = n2 > 0
    return jnp.where(ok, dh / jnp.sqrt(jnp.where(ok, n2, 1.0)), 0.0)


def straight_tangent(A, k, r, B):
    """Straight-cable pulley kinematics (Pott's closed form, any axis ``k``): ``(phi, beta,
    free span)`` with the wheel in the plane through the axis and B and C at angle ``phi``
    (``C = M + r (cos phi u + sin phi k)``, ``phi = pi + beta``)."""
    e = _frame(A, k, B)
    M = A + r[:, None] * e
    b_r = jnp.sum((B - M) * e, axis=-1)
    b_k = jnp.sum((B - M) * k, axis=-1)
    d = jnp.sqrt(b_r * b_r + b_k * b_k)
    beta = jnp.pi + jnp.arctan2(b_k, b_r) - jnp.arccos(r / d)
    return jnp.pi + beta, beta, jnp.sqrt(d * d - r * r)


def _geometry(A, k, r, B, gamma, phi):
    """Wheel at swivel angle ``gamma``: exit point C, centre M, plane normal n, the unit
    radius ``(C - M) / r`` (not by subtraction: exact for any r) and the wheel's unit
    tangent t at C along the wrap."""
    u = _frame(A, k, B)
    v = jnp.cross(k, u)
    cg, sg = jnp.cos(gamma)[:, None], jnp.sin(gamma)[:, None]
    e = cg * u + sg * v
    n = cg * v - sg * u  # k x e
    cp, sp = jnp.cos(phi)[:, None], jnp.sin(phi)[:, None]
    M = A + r[:, None] * e
    radial = cp * e + sp * k
    C = M + r[:, None] * radial
    return C, M, n, radial, cp * k - sp * e


def _evaluate(y, theta, up):
    """Residuals (in-plane, tangency, length) at ``y = (gamma, phi, L_free)``, and the
    cable's end force at C and the wheel tangent there."""
    A, k, r, B, L, cable = theta
    gamma, phi, L_free = y[:, 0], y[:, 1], y[:, 2]
    C, _, n, radial, t = _geometry(A, k, r, B, gamma, phi)
    _, f_C, _ = cable_forces_3d(C, B, L_free, cable, up=up)
    T = jnp.sqrt(jnp.sum(f_C * f_C, axis=-1))
    in_plane = jnp.sum(f_C * n, axis=-1) / T
    tangency = jnp.sum(f_C * radial, axis=-1) / T
    EA = cable.EA
    beta = phi - jnp.pi
    length = (L_free + r * beta * EA / (EA + T) - L) / L
    return jnp.stack([in_plane, tangency, length], axis=-1), f_C, t


def _residual(y, theta, up):
    return _evaluate(y, theta, up)[0]


def _columns(y, theta, up):
    """Residual and its per-cable 3x3 Jacobian (cable i depends on its own unknowns only).

    The three unit directions are one batched forward-mode pass (as ``jax.jacfwd``): the
    cable solve inside the residual is traced and run once, not once per direction."""

    def column(direction):
        return jax.jvp(lambda v: _residual(v, theta, up), (y,), (direction,))

    units = jnp.broadcast_to(jnp.eye(3, dtype=y.dtype)[:, None, :], (3, *y.shape))
    R, cols = jax.vmap(column, out_axes=(None, -1))(units)
    return R, cols  # J[i, eq, unknown]


def _solve3(J, R):
    """Per-cable ``J^-1 R`` by Cramer's rule on the rows; 0 where ``J`` is singular."""
    j0, j1, j2 = J[:, 0], J[:, 1], J[:, 2]
    c12, c20, c01 = jnp.cross(j1, j2), jnp.cross(j2, j0), jnp.cross(j0, j1)
    det = jnp.sum(j0 * c12, axis=-1)
    ok = jnp.isfinite(det) & (det != 0)
    det = jnp.where(ok, det, 1.0)
    x = (R[:, 0:1] * c12 + R[:, 1:2] * c20 + R[:, 2:3] * c01) / det[:, None]
    return jnp.where(ok[:, None], x, 0.0)


def _newton(theta, y0, up, tol):
    def cond(s):
        y, R, it = s
        return (it < _MAX_ITER) & (jnp.max(jnp.abs(R)) > tol)

    def body(s):
        y, R, it = s
        R, J = _columns(y, theta, up)
        step = _solve3(J, R)
        # Keep the wheel and C near the guess's half turn and the free length positive.
        step = step.at[:, :2].set(jnp.clip(step[:, :2], -0.5, 0.5))
        step = step.at[:, 2].set(jnp.clip(step[:, 2], -0.5 * y[:, 2], 0.5 * y[:, 2]))
        return y - step, R, it + 1

    R0 = jnp.full_like(y0, jnp.inf)
    y, _, _ = jax.lax.while_loop(cond, body, (y0, R0, jnp.zeros((), jnp.int32)))
    R, f_C, t = _evaluate(y, theta, up)
    forwards = jnp.sum(f_C * t, axis=-1) > 0
    return y, (jnp.max(jnp.abs(R), axis=-1) <= 10 * tol) & forwards


def _flat_residual(y_flat, theta, tol):
    """``_residual`` on the flattened unknowns ``(gamma_0, phi_0, L_free_0, gamma_1, ...)``;
    the last entry of ``theta``, the start, only picks the branch."""
    *cables, up, _ = theta
    return _residual(y_flat.reshape(-1, 3), tuple(cables), up).reshape(-1)


# The shared implicit rule: dy = -(dR/dy)^{-1} (dR/dtheta . dtheta), dR/dy block diagonal.
@robot_root(_flat_residual)
def _root(theta, tol):
    *cables, up, y0 = theta
    y, ok = _newton(tuple(cables), y0, up, tol)
    return y.reshape(-1), ok


def _solve(theta, y0, up, tol):
    y, ok = _root((*theta, up, y0), tol)
    return y.reshape(-1, 3), ok


def pulley_geometry(
    A: ArrayLike,
    B: ArrayLike,
    L: ArrayLike,
    cable: Cable,
    pulleys: Pulleys,
    up: ArrayLike = (0.0, 0.0, 1.0),
) -> PulleyGeometry:
    """Exit points, wrap angles and platform forces of sagging cables over swivelling pulleys.

    Solves the three equations per cable of the module docstring (wheel plane, tangency,
    commanded length) for the swivel angle, the exit point and the free length.

    Arguments:
        A: (m, 3) points where the cables meet their wheels on the swivel axes, m.
        B: (m, 3) platform attachment points in the world, m.
        L: (m,) unstrained cable lengths measured from A, m.
        cable: ``jaxcable.Cable`` (fields (m,) or scalars).
        pulleys: ``Pulleys`` (swivel axes of any direction).
        up: the direction against gravity.

    Returns:
        ``PulleyGeometry``. Differentiable in every input (implicit function theorem).

    Raises:
        ValueError: (eager calls) for a radius that is not > 0 or an axis that is not a unit
            vector.

    Examples:
        A 0.1 m pulley 20 m up and a slack 8 mm steel cable: it wraps the wheel by less than
        the chord's angle to the vertical, since the sagging cable leaves it more steeply:

        >>> import jax; jax.config.update("jax_enable_x64", True)
        >>> import jax.numpy as jnp
        >>> import jaxcable
        >>> from jaxcable import cdpr
        >>> steel = jaxcable.Cable(mu=0.25, E=100e9, A=2.5e-5)
        >>> A = jnp.array([[0.0, 0.0, 20.0]])
        >>> B = jnp.array([[20.0, 0.0, 8.0]])
        >>> pul = cdpr.Pulleys(radius=jnp.array([0.1]), axis=jnp.array([[0.0, 0.0, 1.0]]))
        >>> g = cdpr.pulley_geometry(A, B, jnp.array([23.45]), steel, pul)
        >>> print(f"wrap {float(g.wrap[0]):.4f} rad, chord angle {float(jnp.arctan2(20, 12)):.4f}")
        wrap 0.8754 rad, chord angle 1.0304

        With the axis tilted sideways the sagging span leaves the plane through the axis and
        B, and the wheel swivels after it:

        >>> tilted = cdpr.Pulleys(radius=jnp.array([0.1]), axis=jnp.array([[0.0, 0.6, 0.8]]))
        >>> g = cdpr.pulley_geometry(A, B, jnp.array([23.45]), steel, tilted)
        >>> print(f"swivel {float(g.swivel[0]):.4f} rad, converged {bool(g.converged[0])}")
        swivel 0.1162 rad, converged True
    """
    up = jnp.asarray(up, jnp.result_type(A, B, float))
    up = up / jnp.linalg.norm(up)
    check_pulleys("pulley_geometry", pulleys)
    A, B = jnp.asarray(A, up.dtype), jnp.asarray(B, up.dtype)
    m = A.shape[0]
    L = jnp.broadcast_to(jnp.asarray(L, up.dtype), (m,))
    r = jnp.broadcast_to(jnp.asarray(pulleys.radius, up.dtype), (m,))
    k = jnp.broadcast_to(jnp.asarray(pulleys.axis, up.dtype), (m, 3))
    k = k / jnp.linalg.norm(k, axis=-1, keepdims=True)  # unit under jit too
    cable = Cable(
        **{f: jnp.broadcast_to(jnp.asarray(getattr(cable, f), up.dtype), (m,)) for f in FIELDS}
    )
    phi0, beta0, _ = straight_tangent(A, k, r, B)
    y0 = jnp.stack([jnp.zeros_like(phi0), phi0, L - r * beta0], axis=-1)
    y0 = jax.lax.stop_gradient(y0)
    tol = float(np.finfo(up.dtype).eps) * 64
    theta = (A, k, r, B, L, cable)
    y, ok = _solve(theta, y0, up, tol)
    gamma, phi, L_free = y[:, 0], y[:, 1], y[:, 2]
    C, M, _, _, _ = _geometry(A, k, r, B, gamma, phi)
    f_on_B, _, _ = cable_forces_3d(C, B, L_free, cable, up=up)
    return PulleyGeometry(
        exit_points=C,
        wrap=phi - jnp.pi,
        free_lengths=L_free,
        f_on_B=f_on_B,
        converged=ok,
        swivel=gamma,
        centres=M,
    )
