"""Swivelling pulleys of radius r at the exit points, with sagging cables.

A pulley turns freely about its swivel axis, a vertical line through the point ``A`` where the
cable, arriving along the axis from the winch, first touches the wheel. The wheel (radius r,
centre ``M = A + r e``, ``e`` the horizontal unit vector from the axis towards the platform
point B) lies in the vertical plane through the axis and B, which is also the plane of the
sagging cable from the wheel to B, so the swivel angle is that of B. The cable wraps the wheel
from A by the angle beta and leaves it at ``C`` tangentially: the sagging cable's end force at
C is perpendicular to the radius ``C - M``. The commanded length runs from A: it is the
wrapped arc (``r beta`` stretched by the tension at C, the pulley being frictionless) plus
the free span from C to B. For each cable the two unknowns ``(phi, L_free)`` (position of C
on the wheel, unstrained free length) solve

    (f_C . (C - M)) / (r |f_C|) = 0,     L_free + r beta EA / (EA + |f_C|) - L = 0,

by Newton, vectorised over the cables, from the straight-cable tangent point (Pott's pulley
kinematics); derivatives by the implicit function theorem (the package's one rule,
``_implicit.implicit_root`` with ``dense_solve``).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .._cable import FIELDS, Cable
from .._implicit import dense_solve, implicit_root
from .._inputs import is_concrete
from .._spatial import cable_forces_3d

_MAX_ITER = 30


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Pulleys:
    """Swivelling pulleys at the exit points of a ``CableRobot`` (a pytree).

    With ``pulleys`` set, ``robot.anchors`` are the points ``A`` where each cable meets its
    wheel on the swivel axis, and the commanded lengths are measured from them.

    Attributes:
        radius: (m,) or scalar wheel radii, m (> 0).
        axis: (m, 3) or (3,) unit vectors along each swivel axis pointing towards the
            winch (the cable arrives at A travelling along ``-axis``); each must be
            vertical, ``+up`` (winch above) or ``-up`` (winch below).

    Examples:
        >>> import jax.numpy as jnp
        >>> from jaxcable import cdpr
        >>> p = cdpr.Pulleys(radius=0.1, axis=jnp.array([0.0, 0.0, 1.0]))
        >>> float(p.radius)
        0.1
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
        converged: (m,) True where the tangency and length equations were met.
    """

    exit_points: jax.Array
    wrap: jax.Array
    free_lengths: jax.Array
    f_on_B: jax.Array
    converged: jax.Array


def check_pulleys(caller: str, pulleys: Pulleys, up) -> None:
    """``ValueError`` for radii that are not > 0 or swivel axes that are not vertical."""
    if is_concrete(pulleys.radius):
        r = np.asarray(pulleys.radius, float)
        if not np.all(np.isfinite(r) & (r > 0)):
            raise ValueError(f"{caller}: pulleys.radius must be finite and > 0, got {r}")
    if is_concrete(pulleys.axis) and is_concrete(up):
        k = np.asarray(pulleys.axis, float).reshape(-1, 3)
        u = np.asarray(up, float)
        if not np.allclose(np.abs(k @ u), 1.0, atol=1e-9) or not np.allclose(
            np.linalg.norm(k, axis=1), 1.0, atol=1e-9
        ):
            raise ValueError(
                f"{caller}: pulleys.axis must be vertical unit vectors (+up or -up), got {k}"
            )


def _frame(A, k, B):
    """Unit vector ``e`` from the swivel axis towards B, perpendicular to the axis."""
    d = B - A
    dh = d - jnp.sum(d * k, axis=-1, keepdims=True) * k
    n2 = jnp.sum(dh * dh, axis=-1, keepdims=True)
    ok = n2 > 0
    return jnp.where(ok, dh / jnp.sqrt(jnp.where(ok, n2, 1.0)), 0.0)


def straight_tangent(A, k, r, B):
    """Straight-cable pulley kinematics: ``(phi, beta, free span)`` with C at angle ``phi``
    (``C = M + r (cos phi e + sin phi k)``, ``phi = pi + beta``)."""
    e = _frame(A, k, B)
    M = A + r[:, None] * e
    b_r = jnp.sum((B - M) * e, axis=-1)
    b_k = jnp.sum((B - M) * k, axis=-1)
    d = jnp.sqrt(b_r * b_r + b_k * b_k)
    beta = jnp.pi + jnp.arctan2(b_k, b_r) - jnp.arccos(r / d)
    return jnp.pi + beta, beta, jnp.sqrt(d * d - r * r)


def _geometry(A, k, r, B, phi):
    e = _frame(A, k, B)
    M = A + r[:, None] * e
    C = M + r[:, None] * (jnp.cos(phi)[:, None] * e + jnp.sin(phi)[:, None] * k)
    return C, M


def _residual(y, theta, up):
    A, k, r, B, L, cable = theta
    phi, L_free = y[:, 0], y[:, 1]
    C, M = _geometry(A, k, r, B, phi)
    _, f_C, _ = cable_forces_3d(C, B, L_free, cable, up=up)
    T = jnp.sqrt(jnp.sum(f_C * f_C, axis=-1))
    tangency = jnp.sum(f_C * (C - M), axis=-1) / (r * T)
    EA = cable.EA
    beta = phi - jnp.pi
    length = (L_free + r * beta * EA / (EA + T) - L) / L
    return jnp.stack([tangency, length], axis=-1)


def _columns(y, theta, up):
    """Residual and its per-cable 2x2 Jacobian (cable i depends on its own unknowns only)."""

    def res(v):
        return _residual(v, theta, up)

    e0 = jnp.zeros_like(y).at[:, 0].set(1.0)
    e1 = jnp.zeros_like(y).at[:, 1].set(1.0)
    R, c0 = jax.jvp(res, (y,), (e0,))
    _, c1 = jax.jvp(res, (y,), (e1,))
    return R, jnp.stack([c0, c1], axis=-1)  # J[i, eq, unknown]


def _solve2(J, R):
    det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
    ok = jnp.abs(det) > 0
    det = jnp.where(ok, det, 1.0)
    d0 = (J[:, 1, 1] * R[:, 0] - J[:, 0, 1] * R[:, 1]) / det
    d1 = (-J[:, 1, 0] * R[:, 0] + J[:, 0, 0] * R[:, 1]) / det
    return jnp.where(ok[:, None], jnp.stack([d0, d1], axis=-1), 0.0)


def _newton(theta, y0, up, tol):
    def cond(s):
        y, R, it = s
        return (it < _MAX_ITER) & (jnp.max(jnp.abs(R)) > tol)

    def body(s):
        y, R, it = s
        R, J = _columns(y, theta, up)
        step = _solve2(J, R)
        # Keep C on the wheel's useful half turn and the free length positive.
        step = step.at[:, 0].set(jnp.clip(step[:, 0], -0.5, 0.5))
        step = step.at[:, 1].set(jnp.clip(step[:, 1], -0.5 * y[:, 1], 0.5 * y[:, 1]))
        return y - step, R, it + 1

    R0 = jnp.full_like(y0, jnp.inf)
    y, _, _ = jax.lax.while_loop(cond, body, (y0, R0, jnp.zeros((), jnp.int32)))
    R = _residual(y, theta, up)
    return y, jnp.max(jnp.abs(R), axis=-1) <= 10 * tol


def _flat_residual(y_flat, theta, tol):
    """``_residual`` on the flattened unknowns ``(phi_0, L_free_0, phi_1, ...)``; the last
    entry of ``theta``, the start, only picks the branch."""
    *cables, up, _ = theta
    return _residual(y_flat.reshape(-1, 2), tuple(cables), up).reshape(-1)


# The shared implicit rule: dy = -(dR/dy)^{-1} (dR/dtheta . dtheta), dR/dy block diagonal.
@implicit_root(_flat_residual, dense_solve)
def _root(theta, tol):
    *cables, up, y0 = theta
    y, ok = _newton(tuple(cables), y0, up, tol)
    return y.reshape(-1), ok


def _solve(theta, y0, up, tol):
    y, ok = _root((*theta, up, y0), tol)
    return y.reshape(-1, 2), ok


def pulley_geometry(
    A: ArrayLike,
    B: ArrayLike,
    L: ArrayLike,
    cable: Cable,
    pulleys: Pulleys,
    up: ArrayLike = (0.0, 0.0, 1.0),
) -> PulleyGeometry:
    """Exit points, wrap angles and platform forces of sagging cables over swivelling pulleys.

    Arguments:
        A: (m, 3) points where the cables meet their wheels on the swivel axes, m.
        B: (m, 3) platform attachment points in the world, m.
        L: (m,) unstrained cable lengths measured from A, m.
        cable: ``jaxcable.Cable`` (fields (m,) or scalars).
        pulleys: ``Pulleys``.
        up: the direction against gravity.

    Returns:
        ``PulleyGeometry``. Differentiable in every input (implicit function theorem).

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
    """
    up = jnp.asarray(up, jnp.result_type(A, B, float))
    up = up / jnp.linalg.norm(up)
    check_pulleys("pulley_geometry", pulleys, up)
    A, B = jnp.asarray(A, up.dtype), jnp.asarray(B, up.dtype)
    m = A.shape[0]
    L = jnp.broadcast_to(jnp.asarray(L, up.dtype), (m,))
    r = jnp.broadcast_to(jnp.asarray(pulleys.radius, up.dtype), (m,))
    k = jnp.broadcast_to(jnp.asarray(pulleys.axis, up.dtype), (m, 3))
    cable = Cable(
        **{f: jnp.broadcast_to(jnp.asarray(getattr(cable, f), up.dtype), (m,)) for f in FIELDS}
    )
    phi0, beta0, _ = straight_tangent(A, k, r, B)
    y0 = jax.lax.stop_gradient(jnp.stack([phi0, L - r * beta0], axis=-1))
    tol = float(np.finfo(up.dtype).eps) * 64
    theta = (A, k, r, B, L, cable)
    y, ok = _solve(theta, y0, up, tol)
    phi, L_free = y[:, 0], y[:, 1]
    C, _ = _geometry(A, k, r, B, phi)
    f_on_B, _, _ = cable_forces_3d(C, B, L_free, cable, up=up)
    return PulleyGeometry(
        exit_points=C, wrap=phi - jnp.pi, free_lengths=L_free, f_on_B=f_on_B, converged=ok
    )
