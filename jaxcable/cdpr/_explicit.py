"""Inverse kinetostatics in explicit unknowns: the workspace sweep's solver.

``inverse_kinetostatics`` takes the commanded lengths as unknowns, so each of its Newton
steps solves every cable (a root of (15.8) inside the step). The same equations can be
written with each cable's end tension ``(Fx_i, Fz_i)`` at B (in the cable's vertical plane)
and its unstrained length ``L_i`` as unknowns, beside the six multipliers ``lambda``; then
every equation is explicit:

    x(Fx_i, Fz_i, L_i) = x_i,   z(Fx_i, Fz_i, L_i) = z_i            (15.1), per cable,
    sum_i f_i + W_ext = 0,      f_i = -(Fx_i e_i + Fz_i up),          the wrench,
    t_i - t_ref_i - (A^T lambda)_i = 0,  t_i = |f_i|,                 the criterion,

with ``(x_i, z_i)`` the end B relative to the exit point P in the cable's vertical plane
(``e_i`` the horizontal unit vector from P toward B) and ``A`` the structure matrix of the
unit forces ``f_i / t_i``. Its root is the root of ``inverse_kinetostatics``'s equations
(the lengths there are ``L_i`` minus the winch offsets). Newton on these ``3 m + 6``
equations needs no inner solve; its Jacobian is assembled from the analytic partials of
(15.1), cable ``i``'s rows depending on cable ``i``'s unknowns (and ``lambda``) only.

The iteration is ``_newton.damped_newton`` without its line search (every step is accepted;
the step itself is shortened so that no horizontal tension or length crosses zero and no
length changes by more than a tenth of its chord). The result is then checked against the
package's cable model: the forces of the cables of
the found lengths come from ``cable_forces_3d`` (one solve per cable) and the scaled
residual of ``inverse_kinetostatics``'s equations must meet its tolerance, so a pose is
called solved only where the original equations hold.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ._equilibrium import wrench_scale
from ._inverse import (
    _parabolic_distribution,
    _parts,
    _sag_length_guess,
    _structure,
    straight_tensions,
)
from ._newton import damped_newton, damped_newton_batch
from ._robot import UP, rotation_matrix

_MAX_LENGTH_STEP = 0.1  # cap on one step's change of a length, fraction of the chord
_TO_BOUNDARY = 0.5  # a step moves Fx or L at most this fraction of the way to zero


def _planes(robot, B, p):
    """Per cable: the horizontal distance ``x`` and height ``z`` of B above P, the horizontal
    unit vector ``e`` from P toward B, the chord and the moment arm ``B - p``."""
    up = jnp.asarray(UP, B.dtype)
    d = B - jnp.broadcast_to(jnp.asarray(robot.anchors), B.shape)
    z = d @ up
    dh = d - z[:, None] * up[None, :]
    x2 = jnp.sum(dh * dh, axis=-1)
    ok = x2 > 0
    x = jnp.where(ok, jnp.sqrt(jnp.where(ok, x2, 1.0)), 0.0)
    e = dh / jnp.where(ok, x, 1.0)[:, None]
    chord = jnp.sqrt(x * x + z * z)
    arm = B - jnp.broadcast_to(p, B.shape)
    return x, z, e, chord, arm


def _asinh_difference(a, b, d):
    """``asinh(a) - asinh(b)`` for ``a >= b`` given ``d = a - b``, as ``_model.asinh_diff``
    (the same-sign rearrangement that does not cancel) with one ``log1p`` for both cases:
    for opposite signs ``asinh(a) - asinh(-|b|) = log((a + sqrt(1 + a^2)) (|b| + sqrt(1 +
    b^2)))``, a product of terms >= 1. The sweep's inner loop; the final check uses the
    cable model itself."""
    same_sign = (b >= 0) | (a <= 0)
    hi = jnp.where(b >= 0, a, -b)
    lo = jnp.where(b >= 0, b, -a)
    s_hi = jnp.sqrt(1.0 + hi * hi)
    s_lo = jnp.sqrt(1.0 + lo * lo)
    same = d * (1.0 + (hi + lo) / (s_hi + s_lo)) / (lo + s_lo)
    # Opposite signs: hi = -b >= 0 and lo = -a <= 0, so a + sqrt(1 + a^2) = s_lo - lo.
    opposite = (hi + s_hi) * (s_lo - lo) - 1.0
    return jnp.log1p(jnp.where(same_sign, same, opposite))


def _cable_rows(robot, x, z, e, chord, arm, t_ref, t_scale, H, V, L, lam):
    """Cable ``i``'s three equations and their partial derivatives in ``(Fx_i, Fz_i, L_i)``,
    each a function of cable ``i``'s unknowns and ``lambda`` only: the geometry misfit of
    (15.1) as the force of a taut cable stretched by it, over the platform weight, then the
    criterion over the tension scale. Returns ``(g, dFx, dFz, dL)``, each (3, m).

    With ``T = |(Fx, Fz)|`` at B, ``V0 = Fz - w L`` and ``T0 = |(Fx, V0)|`` at P, (15.1) is
    ``x = Fx L / EA + (Fx / w) D`` (``D`` the difference of the arcsinh terms) and
    ``z = L (Fz + V0) (1 / (2 EA) + 1 / (T + T0))`` (as ``_model.arc_position`` writes it),
    and differentiates to ``dx/dFx = L/EA + (D - Fz/T + V0/T0)/w``,
    ``dx/dFz = Fx (1/T - 1/T0)/w``, ``dx/dL = Fx/EA + Fx/T0``,
    ``dz/dFx = Fx (1/T - 1/T0)/w``, ``dz/dFz = L/EA + (Fz/T - V0/T0)/w`` and
    ``dz/dL = V0/EA + V0/T0``. Every iterate keeps ``Fx > 0`` and ``L > 0``."""
    w, EA = robot.cable.w, robot.cable.EA
    i_EA, i_w, i_ts = 1.0 / EA, 1.0 / w, 1.0 / t_scale
    stiff = EA / (chord * robot.mass * robot.g)
    V0 = V - w * L
    T = jnp.sqrt(H * H + V * V)
    T0 = jnp.sqrt(H * H + V0 * V0)
    i_T, i_T0, i_H = 1.0 / T, 1.0 / T0, 1.0 / H
    D = _asinh_difference(V * i_H, V0 * i_H, w * L * i_H)
    xs = H * L * i_EA + H * i_w * D
    zs = L * (V + V0) * (0.5 * i_EA + 1.0 / (T + T0))
    cross = H * (i_T - i_T0) * i_w
    dx = jnp.stack([L * i_EA + (D - V * i_T + V0 * i_T0) * i_w, cross, H * i_EA + H * i_T0])
    dz = jnp.stack([cross, L * i_EA + (V * i_T - V0 * i_T0) * i_w, V0 * i_EA + V0 * i_T0])
    # (A^T lambda)_i = u_i . c_i with u_i = -(Fx e_i + Fz up) / T and c_i = lam_F + lam_M x arm_i.
    c = lam[:3][None, :] + jnp.cross(lam[3:][None, :], arm)
    ce, cu = jnp.sum(c * e, axis=-1), c @ jnp.asarray(UP, c.dtype)
    p = H * ce + V * cu
    p_T3 = p * i_T * i_T * i_T
    rule = (T + p * i_T - t_ref) * i_ts
    dr_H = (H * i_T + ce * i_T - p_T3 * H) * i_ts
    dr_V = (V * i_T + cu * i_T - p_T3 * V) * i_ts
    g = jnp.stack([(xs - x) * stiff, (zs - z) * stiff, rule])
    zero = jnp.zeros_like(H)
    dFx = jnp.stack([dx[0] * stiff, dz[0] * stiff, dr_H])
    dFz = jnp.stack([dx[1] * stiff, dz[1] * stiff, dr_V])
    dL = jnp.stack([dx[2] * stiff, dz[2] * stiff, zero])
    return g, dFx, dFz, dL


class Lane(NamedTuple):
    """What one solve needs besides the robot: the cables' planes at the pose (``_planes``),
    the wrench to balance (gravity and the external one), the reference tensions and the
    tension scale of the criterion's rows."""

    x: jax.Array
    z: jax.Array
    e: jax.Array
    chord: jax.Array
    arm: jax.Array
    w_ext: jax.Array
    t_ref: jax.Array
    t_scale: jax.Array


def _step(robot, lane, y):
    """Residual of the ``3 m + 6`` explicit equations at ``y = (Fx, Fz, L, lambda)``
    (rows: x, z, wrench, criterion), the Newton step, and the distribution
    ``t_ref + A^T lambda`` the criterion asks for. The step is found by block elimination:
    each cable's 3 x 3 block gives its unknowns in terms of ``d lambda``, and the wrench
    rows leave a 6 x 6 system in ``d lambda``."""
    x, z, e, chord, arm, w_ext, t_ref, t_scale = lane
    m = x.shape[0]
    H, V, L, lam = y[:m], y[m : 2 * m], y[2 * m : 3 * m], y[3 * m :]
    up = jnp.asarray(UP, x.dtype)
    scale = wrench_scale(robot)

    g, dH, dV, dL = _cable_rows(robot, x, z, e, chord, arm, t_ref, t_scale, H, V, L, lam)
    f = -(H[:, None] * e + V[:, None] * up[None, :])
    W = jnp.concatenate([jnp.sum(f, axis=0), jnp.sum(jnp.cross(arm, f), axis=0)])
    r_w = (W + w_ext) * scale
    r = jnp.concatenate([g[0], g[1], r_w, g[2]])
    A = _structure(f / jnp.sqrt(H * H + V * V)[:, None], arm)  # (6, m)
    # Cable blocks M_i (rows x, z, rule; columns Fx, Fz, L; the rule has no L): inverse
    # by the adjugate, applied to the residual (q) and to the rule's unit vector (s).
    a, b, c = dH, dV, dL  # each (3, m): rows x, z, rule
    det = a[0] * (b[1] * c[2] - b[2] * c[1]) - b[0] * (a[1] * c[2] - a[2] * c[1])
    det = det + c[0] * (a[1] * b[2] - a[2] * b[1])
    i_det = 1.0 / jnp.where(det != 0, det, 1.0)
    adj = jnp.stack(
        [
            jnp.stack(
                [b[1] * c[2] - c[1] * b[2], c[0] * b[2] - b[0] * c[2], b[0] * c[1] - c[0] * b[1]]
            ),
            jnp.stack(
                [c[1] * a[2] - a[1] * c[2], a[0] * c[2] - c[0] * a[2], c[0] * a[1] - a[0] * c[1]]
            ),
            jnp.stack(
                [a[1] * b[2] - b[1] * a[2], b[0] * a[2] - a[0] * b[2], a[0] * b[1] - b[0] * a[1]]
            ),
        ]
    )  # (3, 3, m): M_i^-1 = adj[:, :, i] / det_i
    q = jnp.einsum("jkm,km->jm", adj, g) * i_det[None, :]  # M^-1 g
    s = adj[:, 2, :] * i_det[None, :]  # M^-1 e_rule
    # d(Fx, Fz, L)_i = -q_i + s_i (A_i . d lambda) / t_scale; the wrench rows then read
    # r_w + S_e dFx + S_up dFz = 0 with S the structure of -e and -up (scaled).
    S_e = -_structure(e, arm) * scale[:, None]
    S_up = -_structure(jnp.broadcast_to(up, e.shape), arm) * scale[:, None]
    gcol = S_e * s[0][None, :] + S_up * s[1][None, :]  # (6, m)
    G = gcol @ A.T / t_scale
    rhs = -r_w + S_e @ q[0] + S_up @ q[1]
    dlam = jnp.linalg.solve(G, rhs[:, None])[:, 0]
    k = (A.T @ dlam) / t_scale
    d = -q + s * k[None, :]
    step = jnp.concatenate([d[0], d[1], d[2], dlam])
    return r, step, t_ref + A.T @ lam


def _evaluate(robot, lane, y):
    """``(r, step, wanted)`` for ``damped_newton`` (``jacobian=False``): the Newton step of
    ``_step`` shortened so that it moves no ``Fx`` or ``L`` more than half way to zero and
    no length by more than ``_MAX_LENGTH_STEP`` of its chord."""
    m = lane.x.shape[0]
    r, step, wanted = _step(robot, lane, y)
    H, L = y[:m], y[2 * m : 3 * m]
    dH, dL = step[:m], step[2 * m : 3 * m]
    shrink = jnp.minimum(
        jnp.min(jnp.where(dH < 0, -_TO_BOUNDARY * H / jnp.where(dH < 0, dH, -1.0), 1.0)),
        jnp.min(jnp.where(dL < 0, -_TO_BOUNDARY * L / jnp.where(dL < 0, dL, -1.0), 1.0)),
    )
    cap = _MAX_LENGTH_STEP / jnp.maximum(jnp.max(jnp.abs(dL) / lane.chord), 1e-300)
    alpha = jnp.minimum(1.0, jnp.minimum(shrink, cap))
    return r, alpha * step, wanted


def _pushes(z, r, wanted):
    """A cable asked for a tension <= 0: the lane is decided (it cannot push)."""
    return jnp.min(wanted) <= 0


def explicit_start(robot, pose, external, t_ref):
    """``(lane, y0, straight)``: the ``Lane`` of ``pose``, the first guess of the unknowns
    ``(Fx, Fz, L, lambda)`` (the straight-cable closed form corrected once for the end
    directions of parabolic cables, as ``inverse_kinetostatics``'s first guess), and the
    straight-cable closed form's tensions."""
    m = robot.num_cables
    p, R = pose[:3], rotation_matrix(pose[3:])
    t0, _, B, d, chord, w_ext = straight_tensions(robot, p, R, external, t_ref)
    x, z, e, chord, arm = _planes(robot, B, p)
    t1, lam0 = _parabolic_distribution(robot, B, d, chord, arm, w_ext, t_ref, t0)
    t_guess = jnp.maximum(t1, 0.1 * jnp.maximum(t_ref, jnp.mean(t_ref)))
    # Parabolic end force: horizontal part along the chord's, vertical lowered by w chord / 2.
    w = robot.cable.w
    H0 = t_guess * x / chord
    V0 = H0 * z / jnp.where(x > 0, x, 1.0) + 0.5 * w * chord
    scale0 = t_guess / jnp.hypot(H0, V0)
    L0 = _sag_length_guess(robot, d, chord, t_guess)
    t_scale = jnp.mean(jnp.abs(t_ref)) + robot.mass * robot.g / m
    y0 = jnp.concatenate([H0 * scale0, V0 * scale0, L0, lam0])
    return Lane(x, z, e, chord, arm, w_ext, t_ref, t_scale), y0, t0


def _options(tol, max_steps):
    return dict(
        tol=0.1 * tol,
        max_count=max_steps,
        count="steps",
        stop=_pushes,
        line_search=False,
        jacobian=False,
    )


def _lengths(robot, z):
    """Commanded lengths of one lane's unknowns (offsets excluded)."""
    m = robot.num_cables
    return z[2 * m : 3 * m] - jnp.asarray(robot.length_offsets)


def explicit_inverse(robot, pose, external, t_ref, tol, max_steps):
    """The sagging-cable inverse at ``pose`` by Newton in the explicit unknowns.

    Returns ``(lengths, lam, straight, t_scale, pushes, steps)``: commanded lengths
    (offsets excluded), the multipliers, the straight-cable closed form's tensions (the
    first guess), the tension scale of the criterion's rows, whether an iterate after the
    start asked a cable for a tension <= 0 (the lane is then decided and stopped there, as
    ``inverse_kinetostatics`` does), and the Newton steps taken. A lane stops when the
    scaled residual of the explicit equations is below a tenth of ``tol``, or after
    ``max_steps`` steps."""
    m = robot.num_cables
    lane, y0, t0 = explicit_start(robot, pose, external, t_ref)
    s = damped_newton(lambda y: _evaluate(robot, lane, y), y0, **_options(tol, max_steps))
    return _lengths(robot, s.z), s.z[3 * m :], t0, lane.t_scale, s.stopped, s.steps


def _check(robot, pose, external, t_ref, t_scale, lengths, lam):
    """The cable model's check of a solve: ``(tensions, wanted, norm)``, the tensions at B
    of the cables of ``lengths`` (``cable_forces``), the distribution ``t_ref + A^T lambda``
    with their end directions, and the scaled residual norm of ``inverse_kinetostatics``'s
    equations there."""
    W, _, t, _, A, _ = _parts("irvine", robot, pose, lengths)
    wanted = t_ref + A.T @ lam
    r = jnp.concatenate([(W + external) * wrench_scale(robot), (t - wanted) / t_scale])
    norm = jnp.sqrt(r @ r)
    return t, wanted, jnp.where(jnp.isfinite(norm), norm, jnp.inf)


def checked_inverse(robot, pose, external, t_ref, tol, max_steps):
    """``explicit_inverse`` and the check with the cable model: ``(lengths, tensions,
    wanted, norm, pushes, steps, straight)`` with the tensions at B of the cables of those
    lengths, the distribution ``t_ref + A^T lambda`` the criterion asks for with their end
    directions, the scaled residual norm of ``inverse_kinetostatics``'s equations there,
    and the straight-cable closed form's tensions (the first guess)."""
    lengths, lam, t0, t_scale, pushes, steps = explicit_inverse(
        robot, pose, external, t_ref, tol, max_steps
    )
    t, wanted, norm = _check(robot, pose, external, t_ref, t_scale, lengths, lam)
    return lengths, t, wanted, norm, pushes, steps, t0


def checked_batch(robot, poses, externals, t_ref, tol, max_steps, first, group):
    """``checked_inverse`` on a batch of lanes (``poses`` (n, 6) and ``externals`` (n, 6)),
    every lane first given ``first`` steps and the lanes still running then finished
    ``group`` at a time (``_newton.damped_newton_batch``): the same outputs, with a leading
    axis, and the same iterates as one ``vmap`` of ``checked_inverse``."""
    m = robot.num_cables
    lanes, y0, t0 = jax.vmap(lambda p, w: explicit_start(robot, p, w, t_ref))(poses, externals)
    s = damped_newton_batch(
        partial(_evaluate, robot),
        lanes,
        y0,
        first=first,
        group=group,
        **_options(tol, max_steps),
    )
    # The check is its own program part: fused with the iteration it compiles far longer.
    z = jax.lax.optimization_barrier(s.z)
    lengths = jax.vmap(partial(_lengths, robot))(z)
    t, wanted, norm = jax.vmap(lambda p, w, ts, L, lam: _check(robot, p, w, t_ref, ts, L, lam))(
        poses, externals, lanes.t_scale, lengths, z[:, 3 * m :]
    )
    return lengths, t, wanted, norm, s.stopped, s.steps, t0


__all__ = ["checked_batch", "checked_inverse", "explicit_inverse", "explicit_start"]
