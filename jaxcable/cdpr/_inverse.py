"""Inverse kinetostatics with sagging cables: the lengths that hold a pose, and their tensions.

For a pose, the cables' end forces ``f_i`` at the platform depend on their unstrained lengths
only (``cable_forces``). ``inverse_kinetostatics`` finds the commanded lengths ``l`` (m unknowns)
for which the platform is in exact static equilibrium under the cable model, with the
redundancy of ``m > 6`` cables resolved by the straight-cable rule of ``tension_distribution``
applied to the sagging cables' own end directions:

    A(l) t(l) + W_ext = 0,        t(l) - t_ref = A(l)^T lambda,

with ``t_i = |f_i|`` the tension at the platform, ``A`` the 6 x m structure matrix of the unit
end forces ``u_i = f_i / t_i`` (and their moments about the platform origin) and ``lambda``
six multipliers: among the distributions that balance the wrench with the directions at the
solution, ``t`` is the one closest to ``t_ref`` in the Euclidean norm (``t - t_ref`` has no
component in the null space of ``A``). For weightless cables ``A`` is the chord matrix and
``t`` is the closed form of ``tension_distribution``, which is also the first guess.
The ``m + 6`` equations in ``(l, lambda)`` are solved by the damped Newton loop of ``_newton``
(``equilibrium``'s); the derivative comes from the implicit function theorem through the
package's one rule, ``_implicit.implicit_root`` with ``dense_solve``.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .._inputs import is_concrete
from .._options import check_tol
from .._solution import Status
from ._equilibrium import default_equilibrium_tol, wrench_scale
from ._newton import damped_newton, robot_root
from ._robot import (
    UP,
    CableRobot,
    _magnitudes,
    _world_attachments,
    _wrench_and_forces,
    check_cable_model,
    check_per_cable,
    check_pose,
    rotation_matrix,
)

_MAX_LENGTH_STEP = 0.1  # cap on one Newton step's change of a length, fraction of the chord


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class InverseSolution:
    """Result of ``inverse_kinetostatics`` (a pytree; fields gain a leading axis under vmap).

    Attributes:
        lengths: (m,) commanded cable lengths, m (``robot.length_offsets`` excluded, as
            ``wrench`` and ``equilibrium`` take them).
        tensions: (m,) tension magnitudes at the platform attachment points, N.
        margin: ``min_i min(t_i - t_min_i, t_max_i - t_i)``, N: how far the distribution
            lies inside the tension limits (negative outside; from the last iterate where
            the status is ``NOT_CONVERGED``; for a pose decided because a cable would have
            to push, the margin of the asked-for tensions ``reference + A^T lambda``).
        status: ``jaxcable.Status`` code (int8): ``OK``; ``OUT_OF_RANGE`` (infeasible for
            the criterion: the equations are solved but a tension leaves ``[t_min, t_max]``,
            or the iteration reached an iterate where the closest distribution with that
            iterate's end directions asks a cable for a tension <= 0, which no cable can
            give: the pose is decided there, without further steps); ``NOT_CONVERGED``
            (``max_steps`` reached, a line search that cannot decrease the residual, or a
            singular structure matrix, with every asked-for tension positive).
        residual: final norm of the scaled residual (wrench over ``m g`` and the criterion
            over the tension scale).
        iterations: accepted Newton steps (int32).
    """

    lengths: jax.Array
    tensions: jax.Array
    margin: jax.Array
    status: jax.Array
    residual: jax.Array
    iterations: jax.Array


def _gravity_wrench(robot: CableRobot, R):
    up = jnp.asarray(UP, R.dtype)
    weight = -robot.mass * robot.g * up
    return jnp.concatenate([weight, jnp.cross(R @ jnp.asarray(robot.com), weight)])


def _structure(u, arm):
    """6 x m structure matrix of unit forces ``u`` (m, 3) applied at ``arm`` (m, 3)."""
    return jnp.concatenate([u, jnp.cross(arm, u)], axis=-1).T


def _closed_form(A, w_ext, t_ref):
    """``(t, lambda)``: the ``t`` closest to ``t_ref`` with ``A t + w_ext = 0``,
    ``t = t_ref + A^T lambda``, ``lambda = -(A A^T)^{-1} (w_ext + A t_ref)``."""
    lam = -jnp.linalg.solve(A @ A.T, (w_ext + A @ t_ref)[:, None])[:, 0]
    return t_ref + A.T @ lam, lam


def straight_distribution(
    robot: CableRobot, pose: ArrayLike, external: ArrayLike, reference: ArrayLike
) -> jax.Array:
    """Straight-cable closed form: the tensions closest to ``reference`` that balance gravity
    and the ``external`` wrench (force, moment about the platform origin) with the cables'
    chord directions, (m,), N (see ``tension_distribution``)."""
    pose = jnp.asarray(pose)
    p, R = pose[:3], rotation_matrix(pose[3:])
    return straight_tensions(robot, p, R, external, reference)[0]


def straight_tensions(robot, p, R, external, t_ref):
    B = _world_attachments(robot, p, R)
    d = jnp.broadcast_to(jnp.asarray(robot.anchors), B.shape) - B
    chord = jnp.sqrt(jnp.sum(d * d, axis=-1))
    A = _structure(d / chord[:, None], B - jnp.broadcast_to(p, B.shape))
    w_ext = _gravity_wrench(robot, R) + external
    t, lam = _closed_form(A, w_ext, t_ref)
    return t, lam, B, d, chord, w_ext


def _parabolic_distribution(robot, B, d, chord, arm, w_ext, t_ref, t):
    """One fixed-point pass from straight-cable tensions ``t``: the end directions of
    parabolic cables with those tensions (the vertical force at B lowered by half the
    cable weight ``w chord / 2``), then the closed form with them. Returns ``(t, lambda)``."""
    up = jnp.asarray(UP, d.dtype)
    h = d @ up  # height of P above B
    dh = d - h[:, None] * up[None, :]
    x = jnp.sqrt(jnp.sum(dh * dh, axis=-1))
    H = jnp.abs(t) * x / chord
    f = (
        H[:, None] * dh / x[:, None]
        + (H * h / x - 0.5 * robot.cable.w * chord)[:, None] * up[None, :]
    )
    u = f / jnp.sqrt(jnp.sum(f * f, axis=-1, keepdims=True))
    return _closed_form(_structure(u, arm), w_ext, t_ref)


def _sag_length_guess(robot, d, chord, t):
    """Unstrained length of a shallow elastic catenary with end tension ``t`` at B (the guess
    of ``length_for_tension``): the chord shortened by the mean strain and lengthened by the
    parabolic sag excess ``(w x / t)^2 / 24``."""
    up = jnp.asarray(UP, d.dtype)
    z = -(d @ up)  # height of B above P (d = P - B)
    x = jnp.sqrt(jnp.maximum(chord * chord - z * z, 0.0))
    w = robot.cable.w
    EA = robot.cable.EA
    t_mean = jnp.maximum(t - 0.5 * w * z, 0.5 * t)
    sag = (w * x / t) ** 2 / 24.0
    return chord * (1.0 + sag) * EA / (EA + t_mean)


def _parts(cable_model, robot, pose, lengths):
    """Wrench (gravity included), end forces (m, 3), their tensions and unit directions, the
    structure matrix and the moment arms at ``pose`` for commanded ``lengths``."""
    p, R = pose[:3], rotation_matrix(pose[3:])
    W, f = _wrench_and_forces(robot, p, R, lengths, cable_model)
    t = _magnitudes(f)
    u = f / jnp.where(t > 0, t, 1.0)[:, None]
    B = _world_attachments(robot, p, R)
    arm = B - jnp.broadcast_to(p, B.shape)
    return W, f, t, u, _structure(u, arm), arm


def _residual(cable_model, robot, pose, external, t_ref, t_scale, z):
    """The m + 6 scaled equations in ``z = (lengths, lambda)``: the wrench over ``m g`` (and
    the platform size for moments), then ``(t - t_ref - A^T lambda) / t_scale``."""
    m = robot.num_cables
    lengths, lam = z[:m], z[m:]
    W, _, t, _, A, _ = _parts(cable_model, robot, pose, lengths)
    r_wrench = (W + external) * wrench_scale(robot)
    r_rule = (t - t_ref - A.T @ lam) / t_scale
    return jnp.concatenate([r_wrench, r_rule])


def _residual_and_jacobian(cable_model, robot, pose, external, t_ref, t_scale, z):
    """``_residual``, its Jacobian in ``z`` and the wanted tensions ``t_ref + A^T lambda``,
    from one forward-mode pass: cable ``i``'s force depends on its own length only, so a
    tangent of ones gives every ``df_i/dl_i``."""
    m = robot.num_cables
    lengths, lam = z[:m], z[m:]

    def parts(lens):
        return _parts(cable_model, robot, pose, lens)

    (W, f, t, u, A, arm), (_, df, dt, du, _, _) = jax.jvp(
        parts, (lengths,), (jnp.ones_like(lengths),)
    )
    scale = wrench_scale(robot)
    r = jnp.concatenate([(W + external) * scale, (t - t_ref - A.T @ lam) / t_scale])
    # Column i of d(wrench)/dl: (df_i, arm_i x df_i); row i of the rule: dt_i - dA_i . lambda.
    J_wl = _structure(df, arm) * scale[:, None]
    dA_lam = du @ lam[:3] + jnp.cross(arm, du) @ lam[3:]
    J_rl = jnp.diag((dt - dA_lam) / t_scale)
    J = jnp.block([[J_wl, jnp.zeros((6, 6), z.dtype)], [J_rl, -A.T / t_scale]])
    return r, J, t_ref + A.T @ lam


def _newton(cable_model, tol, max_steps, robot, pose, external, t_ref, t_scale, z0):
    """Damped Newton on the scaled residual (``_newton.damped_newton``, the loop of
    ``equilibrium``'s solver) with the one-tangent Jacobian of ``_residual_and_jacobian``. A
    step changes no length by more than a tenth of its chord. At most ``max_steps`` passes
    (evaluations), so a batch under ``vmap`` costs a bounded number of them. A lane stops
    early at an accepted iterate after the start where the closest distribution with that
    iterate's end directions, ``t_ref + A^T lambda``, asks a cable for a tension <= 0: a
    cable cannot push (the caller classifies it from the last iterate)."""
    m = robot.num_cables
    d = jnp.asarray(robot.anchors) - _world_attachments(robot, pose[:3], rotation_matrix(pose[3:]))
    chord = jnp.sqrt(jnp.sum(d * d, axis=-1))

    def evaluate(z):
        return _residual_and_jacobian(cable_model, robot, pose, external, t_ref, t_scale, z)

    def cap(step):
        biggest = jnp.max(jnp.abs(step[:m]) / chord)
        return jnp.minimum(1.0, _MAX_LENGTH_STEP / jnp.maximum(biggest, 1e-300))

    def pushes(z, r, wanted):
        return jnp.min(wanted) <= 0

    s = damped_newton(
        evaluate, z0, tol=tol, max_count=max_steps, count="passes", cap=cap, stop=pushes
    )
    return s.z, s.norm, s.steps


def _lengths_residual(z, theta, opts):
    """The residual whose zero ``_lengths_root`` finds; ``z0`` only picks the branch."""
    robot, pose, external, t_ref, t_scale, _ = theta
    cable_model, _, _ = opts
    return _residual(cable_model, robot, pose, external, t_ref, t_scale, z)


# The shared implicit rule with a dense solve: dz = -(dF/dz)^{-1} (dF/dtheta . dtheta).
@robot_root(_lengths_residual)
def _lengths_root(theta, opts):
    cable_model, tol, max_steps = opts
    return _newton(cable_model, tol, max_steps, *theta)


def _solve_lengths(cable_model, tol, max_steps, robot, pose, external, t_ref, t_scale, z0):
    return _lengths_root((robot, pose, external, t_ref, t_scale, z0), (cable_model, tol, max_steps))


def check_limits(robot, t_min, t_max):
    check_per_cable("inverse_kinetostatics", robot, "t_min", t_min)
    check_per_cable("inverse_kinetostatics", robot, "t_max", t_max)
    if is_concrete(t_min) and is_concrete(t_max):
        lo, hi = np.asarray(t_min, float), np.asarray(t_max, float)
        if not (np.all(np.isfinite(lo)) and np.all(lo >= 0)):
            raise ValueError(f"inverse_kinetostatics: t_min must be finite and >= 0, got {lo}")
        if not (np.all(np.isfinite(hi)) and np.all(hi > lo)):
            raise ValueError(
                f"inverse_kinetostatics: t_max must be finite and > t_min, got t_max = {hi}, "
                f"t_min = {lo}"
            )


def _check_external(external, dtype):
    if external is None:
        return jnp.zeros((6,), dtype)
    external = jnp.asarray(external, dtype)
    if external.shape != (6,):
        raise ValueError(
            "inverse_kinetostatics: external must have shape (6,), force (N) and moment "
            f"about the platform origin (N m); got shape {external.shape}"
        )
    return external


def inverse_kinetostatics(
    robot: CableRobot,
    pose: ArrayLike,
    t_min: ArrayLike,
    t_max: ArrayLike,
    *,
    external: ArrayLike | None = None,
    reference: ArrayLike | None = None,
    cable_model: str = "irvine",
    tol: float | None = None,
    max_steps: int = 40,
) -> InverseSolution:
    """Commanded lengths and tensions that hold the platform at ``pose`` in static equilibrium.

    The unknowns are the ``m`` commanded lengths. The platform carries its weight (``robot``'s
    mass and centre of mass) and the ``external`` wrench; the cables' end forces come from
    the cable model, so with ``cable_model="irvine"`` the sag and the sagging cables' end
    directions are exact. Of the ``m - 6`` dimensional family of balancing distributions, the
    one returned is **closest to** ``reference`` (default: centred between the limits,
    ``(t_min + t_max) / 2``): ``t - reference = A^T lambda`` with ``A`` the structure matrix
    of the cables' unit end forces at the solution, i.e. the closed form of
    ``tension_distribution`` (the straight-cable method of Pott's closed-form tension
    distribution) made exact for the sagging cables. It solves

        A(l) t(l) + W_ext = 0,   t(l) - reference - A(l)^T lambda = 0

    for ``(l, lambda)`` by damped Newton, from the straight-cable closed form (chord
    directions) and lengths of shallow elastic catenaries with those tensions. The
    distribution is checked against the limits afterwards: a pose whose closest distribution
    leaves ``[t_min, t_max]`` is reported ``OUT_OF_RANGE`` (it may still have another, less
    centred feasible distribution: the test is conservative, as the closed form is).

    With ``cable_model="straight"`` the closed form itself is returned (exact for straight
    springs), with lengths ``EA d / (EA + t)``.

    Differentiable in ``pose``, ``external``, ``reference`` and every field of ``robot``
    (implicit function theorem through a ``jax.custom_jvp`` on the Newton root, whose rule
    calls the solver again, so higher orders work; ``t_min`` and ``t_max`` enter only the
    status and the margin). Works under ``jit`` and ``vmap`` over poses.

    Arguments:
        robot: the ``CableRobot``.
        pose: (6,) position (m) and rotation vector (rad).
        t_min, t_max: (m,) or scalar tension limits at the platform end, N
            (``0 <= t_min < t_max``).
        external: (6,) wrench applied to the platform besides gravity: force (N) and moment
            about the platform origin (N m). Default zero.
        reference: (m,) or scalar reference tensions, N (default ``(t_min + t_max) / 2``).
        cable_model: ``"irvine"`` (default) or ``"straight"`` (static).
        tol: stopping tolerance on the scaled residual norm (default
            ``default_equilibrium_tol`` of the dtype, the forward solver's).
        max_steps: most evaluations of the model (Newton steps and line-search trials).

    Returns:
        ``InverseSolution`` (lengths, tensions, margin, status, residual, iterations).

    Examples:
        The building robot, tensions between 200 N and 5 kN at the platform: started 1 cm off,
        ``equilibrium`` with the returned lengths brings the platform back to the asked pose.

        >>> import jax; jax.config.update("jax_enable_x64", True)
        >>> import jax.numpy as jnp
        >>> import jaxcable
        >>> from jaxcable import cdpr
        >>> robot = cdpr.examples.building_robot()
        >>> pose = jnp.array([2.0, 1.0, 8.0, 0.0, 0.0, 0.0])
        >>> sol = cdpr.inverse_kinetostatics(robot, pose, 200.0, 5000.0)
        >>> print(jaxcable.status_word(sol.status), jnp.round(sol.tensions[:2], 1))
        ok [1087.4  841. ]
        >>> eq = cdpr.equilibrium(robot, sol.lengths, pose + 0.01)
        >>> bool(eq.converged), bool(jnp.abs(eq.pose - pose).max() < 1e-9)
        (True, True)
    """
    check_cable_model(cable_model)
    if not (isinstance(max_steps, int) and max_steps >= 1):
        raise ValueError(f"max_steps must be a positive int, got {max_steps!r}")
    check_tol(tol)
    pose = check_pose("inverse_kinetostatics", pose)
    check_limits(robot, t_min, t_max)
    dtype = jnp.result_type(pose, robot.anchors, float)
    pose = jnp.asarray(pose, dtype)
    m = robot.num_cables
    t_min = jnp.broadcast_to(jnp.asarray(t_min, dtype), (m,))
    t_max = jnp.broadcast_to(jnp.asarray(t_max, dtype), (m,))
    if reference is None:
        t_ref = 0.5 * (t_min + t_max)
    else:
        check_per_cable("inverse_kinetostatics", robot, "reference", reference)
        t_ref = jnp.broadcast_to(jnp.asarray(reference, dtype), (m,))
    external = _check_external(external, dtype)
    tol = default_equilibrium_tol(dtype) if tol is None else float(tol)

    p, R = pose[:3], rotation_matrix(pose[3:])
    t0, lam0, B, d, chord, w_ext = straight_tensions(robot, p, R, external, t_ref)
    offsets = jnp.asarray(robot.length_offsets)
    if cable_model == "straight":
        EA = robot.cable.EA
        lengths = EA * chord / (EA + t0) - offsets
        W, _ = _wrench_and_forces(robot, p, R, lengths, cable_model)
        norm = jnp.linalg.norm((W + external) * wrench_scale(robot))
        # A tension <= 0 (a cable pushing) is outside any t_min >= 0: OUT_OF_RANGE below.
        solved = jnp.all(jnp.isfinite(t0))
        tensions, steps, pushes = t0, jnp.zeros((), jnp.int32), jnp.min(t0) <= 0
        margin = jnp.min(jnp.minimum(tensions - t_min, t_max - tensions))
    else:
        arm = B - jnp.broadcast_to(p, B.shape)
        t1, lam0 = _parabolic_distribution(robot, B, d, chord, arm, w_ext, t_ref, t0)
        t_guess = jnp.maximum(t1, 0.1 * jnp.maximum(t_ref, jnp.mean(t_ref)))
        l0 = _sag_length_guess(robot, d, chord, t_guess) - offsets
        t_scale = jnp.mean(jnp.abs(t_ref)) + robot.mass * robot.g / m
        z0 = jnp.concatenate([l0, lam0])
        z, norm, steps = _solve_lengths(
            cable_model, tol, max_steps, robot, pose, external, t_ref, t_scale, z0
        )
        lengths = z[:m]
        _, f = _wrench_and_forces(robot, p, R, lengths, cable_model)
        tensions = _magnitudes(f)
        solved = norm <= tol
        margin = jnp.min(jnp.minimum(tensions - t_min, t_max - tensions))
        # Unsolved lanes: the distribution the criterion asks for at the last iterate.
        u = f / jnp.where(tensions > 0, tensions, 1.0)[:, None]
        wanted = t_ref + _structure(u, arm).T @ z[m:]
        wanted_margin = jnp.min(jnp.minimum(wanted - t_min, t_max - wanted))
        margin = jnp.where(solved, margin, jnp.minimum(wanted_margin, margin))
        pushes = ~solved & (jnp.min(wanted) <= 0)
    status = jnp.where(
        solved,
        jnp.where(margin >= 0, Status.OK, Status.OUT_OF_RANGE),
        jnp.where(pushes, Status.OUT_OF_RANGE, Status.NOT_CONVERGED),
    ).astype(jnp.int8)
    return InverseSolution(
        lengths=lengths,
        tensions=tensions,
        margin=margin,
        status=status,
        residual=norm,
        iterations=steps,
    )
