"""A cable-driven parallel robot as a pytree: geometry, cables, platform, and its wrench.

Conventions used throughout ``jaxcable.cdpr``:

* World frame with ``z`` up (``UP = (0, 0, 1)``), gravity along ``-UP``.
* A pose is a 6-vector ``(p, r)``: ``p`` (m) the position of the origin of the platform
  frame in the world, ``r`` the rotation vector (rad) of the platform frame, so a point
  ``b`` of the platform frame sits at ``p + R(r) b`` in the world (Rodrigues).
* The wrench is the 6-vector ``(F, M)``: the net force (N) on the platform and the net
  moment (N m) **about the platform origin p** (not the centre of mass).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from .._cable import Cable
from .._length import length_for_tension
from .._spatial import cable_forces_3d
from ._pulley import Pulleys, check_pulleys, pulley_geometry

CABLE_MODELS = ("irvine", "straight")
UP = (0.0, 0.0, 1.0)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class CableRobot:
    """A cable robot with ``m`` cables, a pytree (every field may be differentiated).

    Attributes:
        anchors: (m, 3) world positions of the cable exit points P (pulleys), m.
        attachments: (m, 3) attachment points B in the platform frame, m.
        cable: ``jaxcable.Cable`` with fields of shape (m,) (or scalars).
        mass: platform mass, kg (cables excluded: their weight is in the cable model).
        com: (3,) platform centre of mass in the platform frame, m.
        length_offsets: (m,) winch length offsets, m: the unstrained length of cable ``i``
            is ``lengths[i] + length_offsets[i]`` for commanded (encoder) ``lengths``.
        g: gravitational acceleration acting on the platform, m/s^2 (use the same value
            as ``cable.g``).
        pulleys: optional ``Pulleys`` (swivelling pulleys of radius r at the exit points,
            swivel axes of any direction; ``anchors`` are then the points where the cables
            meet the wheels on the axes and the lengths include the wrapped arcs); ``None``
            (default) for fixed exit points. Irvine cable model only.

    Examples:
        The small lab robot of ``jaxcable.cdpr.examples``, or one of your own:

        >>> import jax.numpy as jnp
        >>> import jaxcable
        >>> from jaxcable import cdpr
        >>> robot = cdpr.examples.lab_robot()
        >>> robot.num_cables, robot.anchors.shape
        (8, (8, 3))
        >>> two = cdpr.CableRobot(
        ...     anchors=jnp.array([[-1.0, 0.0, 1.0], [1.0, 0.0, 1.0]]),
        ...     attachments=jnp.zeros((2, 3)),
        ...     cable=jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5),
        ...     mass=1.0,
        ...     com=jnp.zeros(3),
        ...     length_offsets=jnp.zeros(2),
        ... )
        >>> two.num_cables
        2
    """

    anchors: ArrayLike
    attachments: ArrayLike
    cable: Cable
    mass: ArrayLike
    com: ArrayLike
    length_offsets: ArrayLike
    g: ArrayLike = 9.81
    pulleys: Pulleys | None = None

    @property
    def num_cables(self) -> int:
        """Number of cables ``m``."""
        return jnp.shape(self.anchors)[0]


def check_cable_model(cable_model: str) -> None:
    """Raise ``ValueError`` for an unknown (static) cable model name."""
    if cable_model not in CABLE_MODELS:
        raise ValueError(f"cable_model must be one of {CABLE_MODELS}, got {cable_model!r}")


def check_pose(caller: str, pose: ArrayLike, name: str = "pose") -> jax.Array:
    """``pose`` as an array, or ``ValueError`` unless its shape is (6,): position (m) and
    rotation vector (rad). Shapes are static, so this holds under ``jit`` too."""
    pose = jnp.asarray(pose)
    if pose.shape != (6,):
        raise ValueError(
            f"{caller}: {name} must have shape (6,), position (m) and rotation vector (rad), "
            f"e.g. [x, y, z, 0, 0, 0]; got shape {pose.shape}"
        )
    return pose


def check_per_cable(caller: str, robot: CableRobot, name: str, values: ArrayLike) -> None:
    """``ValueError`` unless ``values`` holds one number per cable (shape (m,), or a scalar
    for all)."""
    shape = jnp.shape(values)
    m = robot.num_cables
    if shape not in ((), (m,)):
        raise ValueError(
            f"{caller}: {name} must have one value per cable, shape ({m},) for this robot's "
            f"{m} cables (or a scalar); got shape {shape}"
        )


def rotation_matrix(rotvec: ArrayLike) -> jax.Array:
    """Rotation matrix of a rotation vector (Rodrigues), shape (3,) -> (3, 3).

    ``R = I + a K + b K^2`` with ``K`` the cross-product matrix of ``r``, ``a = sin(t)/t``,
    ``b = 2 sin^2(t/2)/t^2`` (no cancellation) and ``t = |r|``. Below ``t^2 = 1e-8`` the
    Taylor series is used, behind a double ``where``, so values and all derivatives are
    finite (and exact) at zero rotation.

    Examples:
        A quarter turn about z takes x to y:

        >>> import jax.numpy as jnp
        >>> from jaxcable import cdpr
        >>> R = cdpr.rotation_matrix(jnp.array([0.0, 0.0, jnp.pi / 2]))
        >>> print(jnp.round(R @ jnp.array([1.0, 0.0, 0.0]), 6) + 0.0)
        [0. 1. 0.]
    """
    r = jnp.asarray(rotvec)
    t2 = r @ r
    small = t2 < 1e-8
    t = jnp.sqrt(jnp.where(small, 1.0, t2))
    a = jnp.where(small, 1.0 - t2 / 6.0, jnp.sin(t) / t)
    b = jnp.where(small, 0.5 - t2 / 24.0, 2.0 * (jnp.sin(0.5 * t) / t) ** 2)
    zero = jnp.zeros_like(r[0])
    K = jnp.stack(
        [
            jnp.stack([zero, -r[2], r[1]]),
            jnp.stack([r[2], zero, -r[0]]),
            jnp.stack([-r[1], r[0], zero]),
        ]
    )
    return jnp.eye(3, dtype=K.dtype) + a * K + b * (K @ K)


def _straight_forces(P, B, L, cable):
    """Elastic straight massless spring: tension ``EA (d - L)/L`` along the chord, zero when
    slack (``d <= L``). Returns the force on the platform at B, (m, 3)."""
    d = B - P
    dist2 = jnp.sum(d * d, axis=-1)
    ok = dist2 > 0
    dist = jnp.sqrt(jnp.where(ok, dist2, 1.0))
    T = jnp.maximum(cable.EA * (dist - L) / L, 0.0)
    T = jnp.where(ok, T, 0.0)
    return -(T / dist)[:, None] * d


def _world_attachments(robot: CableRobot, p, R):
    b = jnp.asarray(robot.attachments)
    return jnp.broadcast_to(p, b.shape) + b @ R.T


def cable_forces(
    robot: CableRobot, pose: ArrayLike, lengths: ArrayLike, *, cable_model: str = "irvine"
) -> tuple[jax.Array, jax.Array]:
    """Force of each cable on the platform and the world attachment points.

    Arguments:
        robot: the ``CableRobot``.
        pose: (6,) position (m) and rotation vector (rad).
        lengths: (m,) commanded lengths, m (``robot.length_offsets`` is added).
        cable_model: ``"irvine"`` (elastic sagging cable, ``jaxcable.cable_forces_3d``)
            or ``"straight"`` (massless straight elastic spring, zero force when slack).

    Returns:
        ``(f_on_B, B)``: (m, 3) forces on the platform (N) and (m, 3) world points (m).

    Examples:
        >>> import jax; jax.config.update("jax_enable_x64", True)  # float64: a stiff robot
        >>> import jax.numpy as jnp
        >>> from jaxcable import cdpr
        >>> robot = cdpr.examples.lab_robot()
        >>> pose = jnp.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
        >>> lengths = cdpr.lengths_for_tensions(robot, pose, 3.0)
        >>> f, B = cdpr.cable_forces(robot, pose, lengths)
        >>> print(jnp.round(B[0], 4), jnp.round(jnp.linalg.norm(f, axis=1), 4))
        [0.08 0.06 0.54] [3. 3. 3. 3. 3. 3. 3. 3.]
    """
    check_cable_model(cable_model)
    pose = check_pose("cable_forces", pose)
    check_per_cable("cable_forces", robot, "lengths", lengths)
    R = rotation_matrix(pose[3:])
    return _forces_at(robot, pose[:3], R, lengths, cable_model)


def _forces_at(robot, p, R, lengths, cable_model):
    B = _world_attachments(robot, p, R)
    L = jnp.asarray(lengths) + jnp.asarray(robot.length_offsets)
    P = jnp.broadcast_to(jnp.asarray(robot.anchors), B.shape)
    if robot.pulleys is not None:
        if cable_model != "irvine":
            raise ValueError("pulleys are modelled with cable_model='irvine' only")
        check_pulleys("cable_forces", robot.pulleys)
        f_on_B = pulley_geometry(P, B, L, robot.cable, robot.pulleys, up=UP).f_on_B
    elif cable_model == "irvine":
        f_on_B, _, _ = cable_forces_3d(P, B, L, robot.cable, up=UP)
    else:
        f_on_B = _straight_forces(P, B, L, robot.cable)
    return f_on_B, B


def _wrench_and_forces(robot, p, R, lengths, cable_model):
    """Wrench (see ``wrench``) for a platform position ``p`` and rotation matrix ``R``,
    and the (m, 3) cable forces on the platform it was summed from (one cable solve for
    callers that need both, e.g. the calibration residuals)."""
    f, B = _forces_at(robot, p, R, lengths, cable_model)
    up = jnp.asarray(UP, f.dtype)
    arm = B - jnp.broadcast_to(p, B.shape)
    weight = -robot.mass * robot.g * up
    com_arm = R @ jnp.asarray(robot.com)
    force = jnp.sum(f, axis=0) + weight
    moment = jnp.sum(jnp.cross(arm, f), axis=0) + jnp.cross(com_arm, weight)
    return jnp.concatenate([force, moment]), f


def wrench_at(robot, p, R, lengths, cable_model):
    """Wrench for a platform position ``p`` and rotation matrix ``R`` (see ``wrench``)."""
    return _wrench_and_forces(robot, p, R, lengths, cable_model)[0]


def _magnitudes(f):
    """Row norms of the (m, 3) forces, 0 (with a zero derivative) for a zero force."""
    T2 = jnp.sum(f * f, axis=-1)
    ok = T2 > 0
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, T2, 1.0)), 0.0)


def wrench(
    robot: CableRobot, pose: ArrayLike, lengths: ArrayLike, *, cable_model: str = "irvine"
) -> jax.Array:
    """Net wrench on the platform from all cables and gravity, shape (6,).

    ``W = (sum_i f_i + m g (-up),  sum_i (B_i - p) x f_i + (R c) x m g (-up))``: the force
    (N) and the moment (N m) about the platform origin ``p`` (the position part of the
    pose), with ``f_i`` the force of cable ``i`` on the platform at its world attachment
    point ``B_i = p + R b_i`` and ``c`` the centre of mass in the platform frame. The
    platform is in static equilibrium where ``W = 0``.

    Arguments:
        robot: the ``CableRobot``.
        pose: (6,) position (m) and rotation vector (rad).
        lengths: (m,) commanded cable lengths, m (``robot.length_offsets`` is added).
        cable_model: ``"irvine"`` or ``"straight"`` (static; see ``cable_forces``).

    Examples:
        Lengths for the straight-cable tension distribution at the centre pose nearly
        balance the lab robot's 14.7 N platform; with sagging cables a small force is left
        over (N, and N m):

        >>> import jax; jax.config.update("jax_enable_x64", True)  # float64: a stiff robot
        >>> import jax.numpy as jnp
        >>> from jaxcable import cdpr
        >>> robot = cdpr.examples.lab_robot()
        >>> pose = jnp.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
        >>> T = cdpr.tension_distribution(robot, pose, 10.0)
        >>> lengths = cdpr.lengths_for_tensions(robot, pose, T)
        >>> W = cdpr.wrench(robot, pose, lengths)
        >>> print(f"F_z = {W[2]:.4f} N, largest |W| = {jnp.abs(W).max():.4f}")
        F_z = -0.0171 N, largest |W| = 0.0171
    """
    check_cable_model(cable_model)
    pose = check_pose("wrench", pose)
    check_per_cable("wrench", robot, "lengths", lengths)
    return wrench_at(robot, pose[:3], rotation_matrix(pose[3:]), lengths, cable_model)


def cable_tensions(
    robot: CableRobot, pose: ArrayLike, lengths: ArrayLike, *, cable_model: str = "irvine"
) -> jax.Array:
    """Tension magnitude of each cable at its platform end B, (m,), N (0 for a slack
    straight cable, with a zero derivative there).

    Examples:
        The inverse of ``lengths_for_tensions``:

        >>> import jax; jax.config.update("jax_enable_x64", True)  # float64: a stiff robot
        >>> import jax.numpy as jnp
        >>> from jaxcable import cdpr
        >>> robot = cdpr.examples.lab_robot()
        >>> pose = jnp.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
        >>> lengths = cdpr.lengths_for_tensions(robot, pose, 3.0)
        >>> print(jnp.round(cdpr.cable_tensions(robot, pose, lengths), 6))
        [3. 3. 3. 3. 3. 3. 3. 3.]
    """
    f, _ = cable_forces(robot, pose, lengths, cable_model=cable_model)
    return _magnitudes(f)


def lengths_for_tensions(
    robot: CableRobot, pose: ArrayLike, tensions: ArrayLike, *, cable_model: str = "irvine"
) -> jax.Array:
    """Commanded lengths that give each cable the tension magnitude ``tensions`` at B.

    Each cable is treated in its vertical plane through P and B (docs/theory.md, section 8):
    ``x`` is the horizontal distance from the exit point P to B and ``z`` the height of B
    above P; the planar O end is at P and the (x, z) end at B, so
    ``jaxcable.length_for_tension`` returns the unstrained length with
    ``hypot(Fx, Fz) = T`` at B. For ``cable_model="straight"``, ``L = EA d / (EA + T)``
    with ``d = |B - P|``. The winch offsets are subtracted, so the result can be passed to
    ``wrench`` as ``lengths``.

    Arguments:
        robot: the ``CableRobot``.
        pose: (6,) position (m) and rotation vector (rad).
        tensions: (m,) tension magnitudes at the platform, N (> 0).
        cable_model: ``"irvine"`` or ``"straight"``.

    Returns:
        (m,) commanded lengths, m. The directions of the forces follow from the cable
        model, so the wrench at ``pose`` vanishes only if the tensions were chosen for it.

    Examples:
        >>> import jax; jax.config.update("jax_enable_x64", True)  # float64: a stiff robot
        >>> import jax.numpy as jnp
        >>> from jaxcable import cdpr
        >>> robot = cdpr.examples.lab_robot()
        >>> pose = jnp.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
        >>> T = cdpr.tension_distribution(robot, pose, 10.0)
        >>> print(jnp.round(cdpr.lengths_for_tensions(robot, pose, T)[:2], 5))
        [1.09684 1.20938]
    """
    check_cable_model(cable_model)
    pose = check_pose("lengths_for_tensions", pose)
    check_per_cable("lengths_for_tensions", robot, "tensions", tensions)
    B = _world_attachments(robot, pose[:3], rotation_matrix(pose[3:]))
    P = jnp.broadcast_to(jnp.asarray(robot.anchors), B.shape)
    d = B - P
    T = jnp.broadcast_to(jnp.asarray(tensions, d.dtype), d.shape[:1])
    if cable_model == "irvine":
        up = jnp.asarray(UP, d.dtype)
        z = d @ up
        dh = d - z[:, None] * up[None, :]
        x = jnp.sqrt(jnp.sum(dh * dh, axis=-1))
        L = length_for_tension(x, z, T, robot.cable)
    else:
        dist = jnp.sqrt(jnp.sum(d * d, axis=-1))
        EA = robot.cable.EA
        L = EA * dist / (EA + T)
    return L - jnp.asarray(robot.length_offsets)


def tension_distribution(
    robot: CableRobot, pose: ArrayLike, reference_tension: ArrayLike
) -> jax.Array:
    """A tension distribution that holds the platform at ``pose``, straight-cable estimate.

    With the structure matrix ``A`` (6 x m) of the unit chord directions from B to P (and
    their moments about the platform origin), returns the ``T`` closest to
    ``reference_tension * 1`` with ``A T = -W_gravity``:
    ``T = t 1 + A^+ (-W_gravity - A t 1)`` (minimum-norm correction). The chord is not the
    tangent of a sagging cable, so the result balances the weight only approximately for
    the Irvine model; it is meant for choosing commanded lengths (with
    ``lengths_for_tensions``) that keep every cable in tension. Not guaranteed
    positive: raise ``reference_tension`` if some entry is small. Returns (m,), N.

    Examples:
        The tensions closest to 10 N each that hold the lab robot's 14.7 N platform at the
        centre of its workspace, for straight cables:

        >>> import jax; jax.config.update("jax_enable_x64", True)  # float64: a stiff robot
        >>> import jax.numpy as jnp
        >>> from jaxcable import cdpr
        >>> robot = cdpr.examples.lab_robot()
        >>> pose = jnp.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
        >>> print(jnp.round(cdpr.tension_distribution(robot, pose, 10.0), 3))
        [3.09  2.974 3.09  2.974 3.09  2.974 3.09  2.974]
    """
    pose = jnp.asarray(pose)
    p, R = pose[:3], rotation_matrix(pose[3:])
    B = _world_attachments(robot, p, R)
    d = jnp.broadcast_to(jnp.asarray(robot.anchors), B.shape) - B
    u = d / jnp.sqrt(jnp.sum(d * d, axis=-1, keepdims=True))
    arm = B - jnp.broadcast_to(p, B.shape)
    A = jnp.concatenate([u, jnp.cross(arm, u)], axis=-1).T
    up = jnp.asarray(UP, u.dtype)
    weight = -robot.mass * robot.g * up
    W_g = jnp.concatenate([weight, jnp.cross(R @ jnp.asarray(robot.com), weight)])
    t = jnp.full(u.shape[:1], reference_tension, u.dtype)
    return t + jnp.linalg.pinv(A) @ (-W_g - A @ t)
