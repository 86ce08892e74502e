"""Forward kinetostatics: the platform pose where the wrench vanishes, and its stiffness.

``equilibrium`` runs the damped Newton loop of ``_newton`` on the 6-D wrench inside one
``lax.while_loop``; its derivative comes from the implicit function theorem on
``W(pose; robot, lengths) = 0`` through the package's one rule, ``_implicit.implicit_root``
with ``dense_solve``, so autodiff never sees the loop and ``jvp``, ``grad``, ``jacfwd``,
``jacrev`` and higher orders all work.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike, DTypeLike

from .._options import check_tol
from .._solution import Status
from ._newton import damped_newton, robot_root
from ._robot import (
    CableRobot,
    check_cable_model,
    check_per_cable,
    check_pose,
    rotation_matrix,
    wrench,
    wrench_at,
)

_MAX_ROTATION_STEP = 0.5  # rad, cap on one Newton step's rotation
_MAX_TRANSLATION_STEP = 0.25  # fraction of the anchor spread, cap on one step's translation


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Equilibrium:
    """Result of ``equilibrium`` (a pytree).

    Attributes:
        pose: (6,) equilibrium position (m) and rotation vector (rad).
        status: ``jaxcable.Status`` code (int8): ``OK`` where the scaled residual met the
            tolerance, ``NOT_CONVERGED`` otherwise (too many steps, or a line search that
            could not decrease the residual); ``converged`` is ``status == OK``.
        iterations: Newton steps taken (int32).
        residual: final scaled residual norm ``|(F / (m g), M / (m g s))|`` (see
            ``scaled_wrench``).

    Examples:
        See ``equilibrium``, which returns one; it is a pytree, so it passes out of
        ``jit``:

        >>> import jax
        >>> from jaxcable import cdpr
        >>> leaves = jax.tree_util.tree_leaves(cdpr.Equilibrium(1.0, 0, 0, 0.0))
        >>> len(leaves)
        4
    """

    pose: jax.Array
    status: jax.Array
    iterations: jax.Array
    residual: jax.Array

    @property
    def converged(self) -> jax.Array:
        """True where the tolerance was met (``status == Status.OK``)."""
        return self.status == Status.OK


def default_equilibrium_tol(dtype: DTypeLike) -> float:
    """Stopping tolerance on the scaled residual: ``eps**0.625`` (1.6e-10 in float64,
    4.7e-5 in float32), a little above what the cable solve's own tolerance allows.

    Examples:
        >>> import numpy as np
        >>> from jaxcable import cdpr
        >>> print(f"{cdpr.default_equilibrium_tol(np.float64):.2g}")
        1.6e-10
    """
    return float(np.finfo(dtype).eps ** 0.625)


def _scales(robot: CableRobot):
    """Weight ``m g`` (N) and the platform size ``s`` (m, largest attachment radius, 1 m if
    all attachments coincide with the origin) used to make the residual dimensionless."""
    weight = robot.mass * robot.g
    b = jnp.asarray(robot.attachments)
    size2 = jnp.max(jnp.sum(b * b, axis=-1))
    size = jnp.sqrt(jnp.where(size2 > 0, size2, 1.0))
    return weight, size


def scaled_wrench(
    robot: CableRobot, pose: ArrayLike, lengths: ArrayLike, *, cable_model: str = "irvine"
) -> jax.Array:
    """The wrench made dimensionless: ``(F / (m g), M / (m g s))`` with ``s`` the platform
    size (largest ``|attachments|``), so force and moment errors weigh alike.

    Examples:
        The wrench of the ``jaxcable.cdpr.wrench`` example over the weight ``m g``:

        >>> import jax; jax.config.update("jax_enable_x64", True)  # float64: a stiff robot
        >>> import jax.numpy as jnp
        >>> from jaxcable import cdpr
        >>> robot = cdpr.examples.lab_robot()
        >>> pose = jnp.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
        >>> T = cdpr.tension_distribution(robot, pose, 10.0)
        >>> lengths = cdpr.lengths_for_tensions(robot, pose, T)
        >>> print(f"{cdpr.scaled_wrench(robot, pose, lengths)[2]:.3e}")
        -1.165e-03
    """
    return wrench(robot, pose, lengths, cable_model=cable_model) * _wrench_scale(robot)


def _wrench_scale(robot: CableRobot) -> jax.Array:
    """The factors ``(1, 1, 1, 1/s, 1/s, 1/s) / (m g)`` of ``scaled_wrench``, (6,)."""
    weight, size = _scales(robot)
    return jnp.concatenate([jnp.full((3,), 1.0), jnp.full((3,), 1.0 / size)]) / weight


def _anchor_spread(robot):
    a = jnp.asarray(robot.anchors)
    c = jnp.mean(a, axis=0)
    return jnp.max(jnp.sqrt(jnp.sum((a - jnp.broadcast_to(c, a.shape)) ** 2, axis=-1)))


def _jacobian_and_value(fun, x):
    """``(dfun/dx, fun(x))`` by forward mode from one evaluation of ``fun`` (its primal
    output is returned as the aux value, so the cable solves are traced and run once)."""

    def both(x):
        y = fun(x)
        return y, y

    return jax.jacfwd(both, has_aux=True)(x)


def _newton(cable_model, tol, max_steps, robot, lengths, pose0):
    """Damped Newton on the scaled wrench (``_newton.damped_newton``), the Jacobian by
    forward mode from the same evaluation; each step capped at 0.5 rad and a quarter of the
    anchor spread; at most ``max_steps`` accepted steps."""

    def res(p):
        return scaled_wrench(robot, p, lengths, cable_model=cable_model)

    def evaluate(p):
        J, r = _jacobian_and_value(res, p)
        return r, J, None

    spread = _anchor_spread(robot)

    def cap(step):
        t_norm = jnp.sqrt(step[:3] @ step[:3])
        r_norm = jnp.sqrt(step[3:] @ step[3:])
        return jnp.minimum(
            jnp.minimum(1.0, _MAX_TRANSLATION_STEP * spread / jnp.maximum(t_norm, 1e-300)),
            _MAX_ROTATION_STEP / jnp.maximum(r_norm, 1e-300),
        )

    s = damped_newton(evaluate, pose0, tol=tol, max_count=max_steps, count="steps", cap=cap)
    return s.z, s.norm, s.steps


def _pose_residual(pose, theta, opts):
    """The scaled wrench whose zero ``_solve_pose`` finds; ``pose0`` only picks the branch."""
    robot, lengths, _ = theta
    cable_model, _, _ = opts
    return scaled_wrench(robot, pose, lengths, cable_model=cable_model)


# The shared implicit rule with a dense solve: d pose = -J^{-1} (dW/d(robot, lengths) . d),
# J = dW/dpose at the solution.
@robot_root(_pose_residual)
def _pose_root(theta, opts):
    cable_model, tol, max_steps = opts
    return _newton(cable_model, tol, max_steps, *theta)


def _solve_pose(cable_model, tol, max_steps, robot, lengths, pose0):
    return _pose_root((robot, lengths, pose0), (cable_model, tol, max_steps))


def equilibrium(
    robot: CableRobot,
    lengths: ArrayLike,
    pose0: ArrayLike,
    *,
    cable_model: str = "irvine",
    tol: float | None = None,
    max_steps: int = 50,
) -> Equilibrium:
    """Forward kinetostatic problem: the platform pose where the wrench vanishes.

    Solves ``W(pose) = 0`` (``wrench``, moments about the platform origin) from the
    start ``pose0`` by damped Newton on the scaled wrench ``(F / (m g), M / (m g s))``
    (``scaled_wrench``): the Jacobian ``dW/dpose`` by forward-mode autodiff through
    the cable model, each step capped (0.5 rad, a quarter of the anchor spread) and
    halved up to 11 times until the residual norm decreases. At most ``max_steps`` steps
    in one ``lax.while_loop``; failure (too many steps, or a line search that cannot
    decrease the residual) is reported in ``status`` (``converged``), never raised.

    Differentiable with respect to ``lengths`` and every field of ``robot`` by the
    implicit function theorem, ``d pose = -J^{-1} (dW/dtheta) dtheta``, through a
    ``custom_jvp`` whose rule calls ``equilibrium`` again (so higher orders work);
    ``pose0`` gets a zero tangent. The derivative is meaningful where ``converged``.

    Arguments:
        robot: the ``CableRobot``.
        lengths: (m,) commanded cable lengths, m.
        pose0: (6,) initial pose (position m, rotation vector rad).
        cable_model: ``"irvine"`` or ``"straight"`` (static).
        tol: stopping tolerance on the scaled residual norm (default
            ``default_equilibrium_tol`` of the dtype: 1.6e-10 in float64).
        max_steps: most Newton steps.

    Returns:
        ``Equilibrium`` (pose, status, iterations, residual; ``converged``).

    Examples:
        Lengths chosen with the straight-cable tension distribution at ``z = 0.5`` m leave
        a small force on the sagging cables' platform; it settles 0.22 um lower, and
        paying out 1 mm of every cable lowers it by 1.65 mm:

        >>> import jax; jax.config.update("jax_enable_x64", True)  # float64: a stiff robot
        >>> import jax.numpy as jnp
        >>> from jaxcable import cdpr
        >>> robot = cdpr.examples.lab_robot()
        >>> pose = jnp.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
        >>> T = cdpr.tension_distribution(robot, pose, 10.0)
        >>> lengths = cdpr.lengths_for_tensions(robot, pose, T)
        >>> settle = jax.jit(cdpr.equilibrium)  # compiled once, reused below
        >>> eq = settle(robot, lengths, pose)
        >>> print(f"converged {bool(eq.converged)}, z = {eq.pose[2]:.7f} m")
        converged True, z = 0.4999998 m
        >>> eq = settle(robot, lengths + 1e-3, pose)
        >>> print(f"converged {bool(eq.converged)}, z = {eq.pose[2]:.4f} m")
        converged True, z = 0.4984 m
    """
    check_cable_model(cable_model)
    if not (isinstance(max_steps, int) and max_steps >= 1):
        raise ValueError(f"max_steps must be a positive int, got {max_steps!r}")
    check_tol(tol)
    check_pose("equilibrium", pose0, "pose0")
    check_per_cable("equilibrium", robot, "lengths", lengths)
    dtype = jnp.result_type(lengths, pose0, float)
    lengths = jnp.asarray(lengths, dtype)
    pose0 = jnp.asarray(pose0, dtype)
    tol = default_equilibrium_tol(dtype) if tol is None else float(tol)
    pose, norm, it = _solve_pose(cable_model, tol, max_steps, robot, lengths, pose0)
    status = jnp.where(norm <= tol, Status.OK, Status.NOT_CONVERGED).astype(jnp.int8)
    return Equilibrium(pose=pose, status=status, iterations=it, residual=norm)


def platform_stiffness(
    robot: CableRobot, pose: ArrayLike, lengths: ArrayLike, *, cable_model: str = "irvine"
) -> jax.Array:
    """The 6x6 stiffness ``K = -dW/d(dp, dtheta)`` of the platform at ``pose``.

    ``W`` is the wrench of ``wrench`` (force, moment about the platform origin) and
    the perturbation is a translation ``dp`` (m) and a small rotation ``dtheta`` (rad)
    about world axes through the platform origin, applied on top of the pose:
    ``p -> p + dp``, ``R -> exp([dtheta]_x) R``. At zero rotation this equals the
    derivative with respect to the pose's rotation vector. With this sign a stable
    equilibrium has a positive definite symmetric part: the wrench resists displacement,
    ``dW = -K d``. Units: N/m, N, N m/rad blocks.

    Examples:
        The lab robot at the centre of its workspace (translations in N/m, rotations in
        N m/rad):

        >>> import jax; jax.config.update("jax_enable_x64", True)  # float64: a stiff robot
        >>> import jax.numpy as jnp
        >>> from jaxcable import cdpr
        >>> robot = cdpr.examples.lab_robot()
        >>> pose = jnp.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
        >>> T = cdpr.tension_distribution(robot, pose, 10.0)
        >>> lengths = cdpr.lengths_for_tensions(robot, pose, T)
        >>> K = jax.jit(cdpr.platform_stiffness)(robot, pose, lengths)
        >>> print(" ".join(f"{k:.4g}" for k in jnp.diag(K)))
        7.826e+04 5.331e+04 7.656e+04 54.72 582.9 594.1
        >>> bool(jnp.all(jnp.linalg.eigvalsh(0.5 * (K + K.T)) > 0))  # stable
        True
    """
    check_cable_model(cable_model)
    pose = jnp.asarray(pose)
    p, R = pose[:3], rotation_matrix(pose[3:])

    def W(delta):
        return wrench_at(robot, p + delta[:3], rotation_matrix(delta[3:]) @ R, lengths, cable_model)

    return -jax.jacfwd(W)(jnp.zeros_like(pose))


# Public names for the helpers other modules of the package use (calibration).
jacobian_and_value = _jacobian_and_value
scales = _scales
wrench_scale = _wrench_scale
