"""Calibration of a cable robot from measured poses: gradients through the cable model.

For every measured pose the platform is in static equilibrium, so the wrench computed
with the measured pose, the encoder lengths and the right robot parameters vanishes. The
calibration minimises the mean square of these scaled equilibrium residuals (and, if
force sensors are assumed, of the tension residuals) with optax; no equilibrium solve is
needed inside the loop, only the cable model and its derivatives.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from functools import partial

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from .._solution import Status
from ._equilibrium import jacobian_and_value, scales, wrench_scale
from ._robot import (
    CableRobot,
    _magnitudes,
    _wrench_and_forces,
    check_cable_model,
    rotation_matrix,
)

PARAMS = ("anchors", "length_offsets", "EA", "mu")
#: Parameter groups fitted only when asked for (and the robot has what they describe).
OPTIONAL_PARAMS = ("pulley_radius", "pulley_axis")
_ALL_PARAMS = PARAMS + OPTIONAL_PARAMS
METHODS = ("gauss_newton", "lbfgs")
_LOG_SCALE = 0.1  # EA and mu parameters: one unit is a factor exp(0.1), about 10 %
_AXIS_SCALE = 0.01  # pulley axis tilts: one unit is 0.01 rad (about 0.6 degree)
_MAX_STEP = 3.0  # Levenberg-Marquardt trust cap: 3 units (3 cm, or a factor 1.35) per step


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class CalibrationHistory:
    """Progress of ``calibrate`` (a pytree).

    Attributes:
        loss: (linearisations * (adam_steps + steps),) loss after each optimiser step,
            the rounds one after another (the loss jumps where the weights change).
        grad_norm: same shape, norm of the gradient in the scaled parameters.
        initial_loss: loss of the initial guess.
        parameter_std: standard deviations of the fitted parameters, by name, shaped
            like them: anchors (m, 3) and length offsets (m,) in m, EA and mu (m,) as
            relative (log) factors, pulley radii (m,) in m and axis tilts (m, 2) in rad.
            The Laplace approximation at the fit,
            ``s^2 (J^T J)^-1`` over all residual rows (prior rows included) with
            ``s^2 = sum(r^2) / (rows - parameters)``: what the data and the prior
            determine; a large value marks a combination the poses barely see.
        status: ``jaxcable.Status`` code (int8) of the fit: ``OK`` where the last round's
            loss is finite and its last step changed it by at most ``sqrt(eps)`` of itself,
            or it rose at some step of its last ``max(1, steps // 10)`` (the optimiser has
            settled, at its rounding floor if it rose), ``NOT_CONVERGED`` where it was still
            decreasing (give more ``steps``), ``OVERFLOW`` where the final loss is not
            finite. ``converged`` is ``status == OK``.

    Examples:
        See ``calibrate``, which returns one.
    """

    loss: jax.Array
    grad_norm: jax.Array
    initial_loss: jax.Array
    parameter_std: dict[str, jax.Array]
    status: jax.Array | None = None

    @property
    def converged(self) -> jax.Array:
        """True where the fit settled (``status == Status.OK``)."""
        return self.status == Status.OK


def fit_status(loss: jax.Array, window: int) -> jax.Array:
    """``Status`` of a fit from its loss history (see ``CalibrationHistory.status``).

    Examples:
        >>> import jax.numpy as jnp
        >>> from jaxcable import Status
        >>> from jaxcable.cdpr._calibration import fit_status
        >>> int(fit_status(jnp.array([3.0, 2.0, 1.0, 1.0, 1.0]), 2)) == Status.OK
        True
        >>> int(fit_status(jnp.array([3.0, 2.0, 1.0]), 1)) == Status.NOT_CONVERGED
        True
        >>> int(fit_status(jnp.array([3.0, 1e-11, 3e-11, 1.5e-11]), 2)) == Status.OK
        True
    """
    loss = jnp.asarray(loss)
    last = loss[-1]
    start = max(loss.shape[0] - 1 - window, 0)
    rtol = jnp.sqrt(jnp.finfo(loss.dtype).eps)
    # A descent method's loss rises only where rounding noise outweighs its progress.
    rose = jnp.any(jnp.diff(loss[start:]) > 0)
    step = jnp.abs(loss[max(loss.shape[0] - 2, 0)] - last)
    settled = (step <= rtol * jnp.abs(last)) | rose
    status = jnp.where(settled, Status.OK, Status.NOT_CONVERGED)
    return jnp.where(jnp.isfinite(last), status, Status.OVERFLOW).astype(jnp.int8)


def calibration_residuals(
    robot: CableRobot,
    poses: ArrayLike,
    lengths: ArrayLike,
    *,
    measured_tensions: ArrayLike | None = None,
    tension_weight: float = 1.0,
    weights: ArrayLike | None = None,
    tension_correction: ArrayLike | None = None,
    cable_model: str = "irvine",
) -> jax.Array:
    """Residuals of the calibration for ``n`` measurements, shape ``(n, 6)`` or ``(n, 6 + m)``.

    Row ``k`` is the scaled wrench ``(F / (m g), M / (m g s))`` (see
    ``jaxcable.cdpr.scaled_wrench``) at the measured pose ``poses[k]`` with the encoder
    lengths ``lengths[k]``, or, with ``weights`` (n, 6, 6), ``weights[k] @ W_k`` with the
    unscaled wrench ``W_k`` (see ``pose_weights``). With ``measured_tensions`` (n, m)
    (force sensors at the platform end, N) it is followed by
    ``tension_weight * (T_model - T_measured) / (m g)``. With ``tension_correction``
    (n, m, 6) matrices ``S_k`` (see ``pose_linearisation``), ``T_model`` is taken at
    the pose that removes the wrench residual, to first order ``T_k + S_k W_k``: the
    measured pose carries camera noise, and on stiff cables a millimetre of pose changes
    the tension by far more than a force sensor's noise.

    Examples:
        Four poses of a lab robot whose winches are 2 mm off: the true robot's commanded
        lengths hold each pose exactly (straight cables), the nominal robot's do not.

        >>> import jax; jax.config.update("jax_enable_x64", True)  # float64: a stiff robot
        >>> import dataclasses
        >>> import jax.numpy as jnp
        >>> from jaxcable import cdpr
        >>> robot = cdpr.examples.lab_robot()
        >>> true = dataclasses.replace(robot, length_offsets=robot.length_offsets + 0.002)
        >>> poses = jnp.array([[0.0, 0.0, 0.5, 0, 0, 0], [0.1, 0.05, 0.45, 0, 0, 0],
        ...                    [-0.1, 0.05, 0.55, 0, 0, 0], [0.05, -0.1, 0.6, 0, 0, 0]])
        >>> def holding(robot, pose):  # lengths that hold the pose, 10 N reference tension
        ...     T = cdpr.tension_distribution(robot, pose, 10.0)
        ...     return cdpr.lengths_for_tensions(robot, pose, T, cable_model="straight")
        >>> lengths = jax.jit(jax.vmap(holding, (None, 0)))(true, poses)
        >>> residuals = jax.jit(cdpr.calibration_residuals, static_argnames="cable_model")
        >>> r = residuals(robot, poses, lengths, cable_model="straight")  # compiled once
        >>> r.shape, bool(jnp.abs(r).max() > 1e-3)
        ((4, 6), True)
        >>> r = residuals(true, poses, lengths, cable_model="straight")
        >>> bool(jnp.abs(r).max() < 1e-10)
        True
    """
    check_cable_model(cable_model)
    poses = jnp.asarray(poses)
    lengths = jnp.asarray(lengths, poses.dtype)

    def one(pose, L):
        # One cable solve per pose serves the wrench and the tensions.
        W, f = _wrench_and_forces(robot, pose[:3], rotation_matrix(pose[3:]), L, cable_model)
        return W, _magnitudes(f)

    W, T = jax.vmap(one)(poses, lengths)
    if weights is None:
        r = W * wrench_scale(robot)[None, :]  # scaled_wrench
    else:
        r = jax.vmap(jnp.matmul)(jnp.asarray(weights, poses.dtype), W)
    if measured_tensions is None:
        return r
    if tension_correction is not None:
        T = T + jax.vmap(jnp.matmul)(jnp.asarray(tension_correction, T.dtype), W)
    dT = (T - jnp.asarray(measured_tensions, T.dtype)) / (robot.mass * robot.g)
    return jnp.concatenate([r, tension_weight * dT], axis=-1)


def pose_weights(
    robot: CableRobot,
    poses: ArrayLike,
    lengths: ArrayLike,
    *,
    pose_unit: float = 1e-3,
    cable_model: str = "irvine",
) -> jax.Array:
    """Weights ``C_k = D K_k^{-1} / pose_unit`` (n, 6, 6) that turn a wrench residual into
    the pose error it causes, to first order.

    ``K_k`` is ``jaxcable.cdpr.platform_stiffness`` of ``robot`` at the measured pose
    ``poses[k]`` and ``D = diag(1, 1, 1, s, s, s)`` with ``s`` the platform size, so
    ``C_k W_k`` is the displacement (translation, and rotation times ``s``) in units of
    ``pose_unit`` (m) that would remove the wrench. Camera noise is roughly isotropic in
    pose, so these residuals weigh the measurements by their information (stiff
    directions, where a millimetre of camera noise is a large force, count less).
    """
    compliance, _ = pose_linearisation(robot, poses, lengths, cable_model=cable_model)
    return _pose_scaled(robot, compliance, pose_unit)


def _pose_scaled(robot: CableRobot, compliance: jax.Array, pose_unit: float) -> jax.Array:
    """``D K^{-1} / pose_unit`` of ``pose_weights`` from the compliances ``K^{-1}``."""
    _, size = scales(robot)
    D = jnp.concatenate([jnp.ones((3,)), jnp.full((3,), size)]) / pose_unit
    return D[:, None] * compliance


def pose_linearisation(
    robot: CableRobot, poses: ArrayLike, lengths: ArrayLike, *, cable_model: str = "irvine"
) -> tuple[jax.Array, jax.Array]:
    """Per pose, the compliance ``K_k^{-1}`` (n, 6, 6) and ``S_k = (dT/dd) K_k^{-1}``
    (n, m, 6).

    ``K_k`` is ``jaxcable.cdpr.platform_stiffness`` at ``poses[k]`` (computed with the
    tension derivatives in one forward-mode pass); a wrench ``W``
    is removed by the displacement ``d = K^{-1} W`` (translation m, rotation rad, as in
    ``platform_stiffness``), which changes the cable tensions at the platform by
    ``S W`` to first order (the ``tension_correction`` of
    ``calibration_residuals``).

    Examples:
        Setup of ``calibration_residuals``; 8 cables:

        >>> import jax; jax.config.update("jax_enable_x64", True)  # float64: a stiff robot
        >>> import dataclasses
        >>> import jax.numpy as jnp
        >>> from jaxcable import cdpr
        >>> robot = cdpr.examples.lab_robot()
        >>> true = dataclasses.replace(robot, length_offsets=robot.length_offsets + 0.002)
        >>> poses = jnp.array([[0.0, 0.0, 0.5, 0, 0, 0], [0.1, 0.05, 0.45, 0, 0, 0],
        ...                    [-0.1, 0.05, 0.55, 0, 0, 0], [0.05, -0.1, 0.6, 0, 0, 0]])
        >>> def holding(robot, pose):  # lengths that hold the pose, 10 N reference tension
        ...     T = cdpr.tension_distribution(robot, pose, 10.0)
        ...     return cdpr.lengths_for_tensions(robot, pose, T, cable_model="straight")
        >>> lengths = jax.jit(jax.vmap(holding, (None, 0)))(true, poses)
        >>> linearisation = jax.jit(cdpr.pose_linearisation, static_argnames="cable_model")
        >>> compliance, S = linearisation(robot, poses, lengths, cable_model="straight")
        >>> compliance.shape, S.shape
        ((4, 6, 6), (4, 8, 6))
    """
    check_cable_model(cable_model)

    def one(pose, L):
        p, R = pose[:3], rotation_matrix(pose[3:])

        def wrench_and_tensions(d):
            # The perturbation of platform_stiffness: p + d[:3], exp([d[3:]]_x) R.
            Rd = rotation_matrix(d[3:]) @ R
            W, f = _wrench_and_forces(robot, p + d[:3], Rd, L, cable_model)
            return W, _magnitudes(f)

        # One forward-mode pass gives K = -dW/dd and dT/dd from the same cable solves.
        dW, dT = jax.jacfwd(wrench_and_tensions)(jnp.zeros_like(pose))
        compliance = jnp.linalg.inv(-dW)
        return compliance, dT @ compliance

    poses = jnp.asarray(poses)
    return jax.vmap(one)(poses, jnp.asarray(lengths, poses.dtype))


def _tilted_axes(axis: ArrayLike, tilt: ArrayLike) -> jax.Array:
    """Unit axes ``(k + a t1 + b t2) / |k + a t1 + b t2|``: the (m, 3) or (3,) unit vectors
    ``axis`` tilted by the (m, 2) ``tilt = (a, b)`` (the tangents of the tilt angles, rad for
    small tilts) along two unit vectors ``t1, t2`` perpendicular to ``k`` (``t1`` in the plane
    of ``k`` and the world z axis, or of the x axis for a near-vertical ``k``). Smooth in both
    arguments, the identity at ``tilt = 0``."""
    tilt = jnp.asarray(tilt)
    k = jnp.broadcast_to(jnp.asarray(axis, tilt.dtype), tilt.shape[:-1] + (3,))
    z, x = jnp.eye(3, dtype=k.dtype)[2:3], jnp.eye(3, dtype=k.dtype)[0:1]
    ref = jnp.where(jnp.abs(k[:, 2:3]) < 0.9, z, x)
    t1 = ref - jnp.sum(ref * k, axis=-1, keepdims=True) * k
    t1 = t1 / jnp.linalg.norm(t1, axis=-1, keepdims=True)
    t2 = jnp.cross(k, t1)
    tilted = k + tilt[:, 0:1] * t1 + tilt[:, 1:2] * t2
    return tilted / jnp.linalg.norm(tilted, axis=-1, keepdims=True)


def _unpack(theta, guess: CableRobot, anchor_scale, offset_scale) -> CableRobot:
    """Robot from the scaled parameters: anchors and offsets as displacements in units of
    ``anchor_scale`` / ``offset_scale`` (m), EA and mu as log factors on the guess in
    units of 0.1 (about 10 %)."""
    anchors, offsets = guess.anchors, guess.length_offsets
    E, mu = guess.cable.E, guess.cable.mu
    if "anchors" in theta:
        anchors = anchors + anchor_scale * theta["anchors"]
    if "length_offsets" in theta:
        offsets = offsets + offset_scale * theta["length_offsets"]
    if "EA" in theta:
        E = E * jnp.exp(_LOG_SCALE * theta["EA"])  # A fixed: only the product EA enters
    if "mu" in theta:
        mu = mu * jnp.exp(_LOG_SCALE * theta["mu"])
    cable = dataclasses.replace(guess.cable, mu=mu, E=E)
    pulleys = guess.pulleys
    if "pulley_radius" in theta:  # in units of offset_scale, like the winch offsets
        radius = pulleys.radius + offset_scale * theta["pulley_radius"]
        pulleys = dataclasses.replace(pulleys, radius=radius)
    if "pulley_axis" in theta:
        pulleys = dataclasses.replace(
            pulleys, axis=_tilted_axes(pulleys.axis, _AXIS_SCALE * theta["pulley_axis"])
        )
    return dataclasses.replace(
        guess, anchors=anchors, length_offsets=offsets, cable=cable, pulleys=pulleys
    )


@partial(
    jax.jit,
    static_argnames=(
        "params",
        "cable_model",
        "steps",
        "adam_steps",
        "learning_rate",
        "tension_weight",
        "anchor_scale",
        "offset_scale",
        "weighting",
        "method",
        "prior",
        "linearisations",
    ),
)
def _run(
    guess,
    poses,
    lengths,
    measured_tensions,
    *,
    params,
    cable_model,
    steps,
    adam_steps,
    learning_rate,
    tension_weight,
    anchor_scale,
    offset_scale,
    weighting,
    method,
    prior,
    linearisations,
):
    m = jnp.shape(guess.anchors)[0]
    dtype = jnp.asarray(poses).dtype
    shapes = {"anchors": (m, 3), "length_offsets": (m,), "EA": (m,), "mu": (m,)}
    shapes |= {"pulley_radius": (m,), "pulley_axis": (m, 2)}
    theta0 = {k: jnp.zeros(shapes[k], dtype) for k in params}

    n_poses = jnp.shape(poses)[0]
    # Prior rows: the parameter's change from the guess over its standard deviation.
    unit = {"anchors": anchor_scale, "length_offsets": offset_scale}
    unit |= {"EA": _LOG_SCALE, "mu": _LOG_SCALE, "pulley_radius": offset_scale}
    unit["pulley_axis"] = _AXIS_SCALE
    prior_scale = {k: unit[k] / sigma for k, sigma in prior if k in params}

    def linearisation(theta):
        """Pose weights and tension corrections at the robot ``theta`` (weighting="pose")."""
        if weighting != "pose":
            return None, None
        robot = _unpack(theta, guess, anchor_scale, offset_scale)
        compliance, S = pose_linearisation(robot, poses, lengths, cable_model=cable_model)
        weights = _pose_scaled(robot, compliance, 1e-3)  # pose_weights' default unit
        return weights, None if measured_tensions is None else S

    def loss_residuals(theta, linear):
        weights, correction = linear
        robot = _unpack(theta, guess, anchor_scale, offset_scale)
        r = calibration_residuals(
            robot,
            poses,
            lengths,
            measured_tensions=measured_tensions,
            tension_weight=tension_weight,
            weights=weights,
            tension_correction=correction,
            cable_model=cable_model,
        ).ravel()
        rows = [r] + [(prior_scale[k] * theta[k]).ravel() for k in params if k in prior_scale]
        return jnp.concatenate(rows)

    fit = _levenberg_marquardt if method == "gauss_newton" else _lbfgs
    options = {} if method == "gauss_newton" else {"adam_steps": adam_steps, "lr": learning_rate}

    def one_round(theta, _):
        # The weights depend on the parameters: each round linearises at the last fit.
        residuals = partial(loss_residuals, linear=linearisation(theta))
        theta, history, normal = fit(theta, residuals, n_poses, steps, **options)
        return theta, (history, normal)

    theta, (rounds, normal) = jax.lax.scan(one_round, theta0, None, length=linearisations)
    residuals = partial(loss_residuals, linear=linearisation(theta))
    if normal is None or weighting == "pose":
        # Residuals at the fit's own weights: a Jacobian of their own.
        normal = _normal_equations(residuals, theta)
    else:
        # The same residuals as the last round's: its normal equations at the fit.
        normal = jax.tree_util.tree_map(lambda v: v[-1], normal)
    rows = jax.eval_shape(residuals, theta).size
    std = _parameter_std(normal, rows, theta, anchor_scale, offset_scale)
    history = CalibrationHistory(
        loss=rounds.loss.reshape(-1),
        grad_norm=rounds.grad_norm.reshape(-1),
        initial_loss=rounds.initial_loss[0],
        parameter_std=std,
        status=fit_status(rounds.loss[-1], max(1, steps // 10)),
    )
    return _unpack(theta, guess, anchor_scale, offset_scale), history


def _lbfgs(theta0, residuals, n_meas, steps, *, adam_steps, lr):
    """Optionally ``adam_steps`` of ``optax.adam``, then ``steps`` of ``optax.lbfgs`` (zoom
    line search) on ``sum(residuals^2) / n_meas``. Returns ``(theta, history, None)``: no
    normal equations (see ``_levenberg_marquardt``)."""
    import optax  # optional dependency (the "fit" extra)

    def loss(theta):
        r = residuals(theta)
        return jnp.sum(r * r) / n_meas

    def tree_norm(t):
        return jnp.sqrt(sum(jnp.sum(v * v) for v in jax.tree_util.tree_leaves(t)))

    # Stage 1 (optional): Adam, robust far from the optimum.
    adam = optax.adam(lr)

    def adam_step(carry, _):
        theta, state = carry
        value, grad = jax.value_and_grad(loss)(theta)
        updates, state = adam.update(grad, state, theta)
        theta = optax.apply_updates(theta, updates)
        return (theta, state), (value, tree_norm(grad))

    theta = theta0
    if adam_steps:
        (theta, _), (adam_loss, adam_gn) = jax.lax.scan(
            adam_step, (theta, adam.init(theta)), None, length=adam_steps
        )
    # Stage 2: L-BFGS with a zoom line search, fast near the optimum of this smooth
    # least-squares problem.
    lbfgs = optax.lbfgs()
    value_and_grad = optax.value_and_grad_from_state(loss)

    def lbfgs_step(carry, _):
        theta, state = carry
        value, grad = value_and_grad(theta, state=state)
        updates, state = lbfgs.update(grad, state, theta, value=value, grad=grad, value_fn=loss)
        theta = optax.apply_updates(theta, updates)
        return (theta, state), (value, tree_norm(grad))

    (theta, _), (lbfgs_loss, lbfgs_gn) = jax.lax.scan(
        lbfgs_step, (theta, lbfgs.init(theta)), None, length=steps
    )
    if adam_steps:
        loss_hist = jnp.concatenate([adam_loss[1:], lbfgs_loss, loss(theta)[None]])
        gn_hist = jnp.concatenate([adam_gn, lbfgs_gn])
    else:
        loss_hist = jnp.concatenate([lbfgs_loss[1:], loss(theta)[None]])
        gn_hist = lbfgs_gn
    initial = adam_loss[0] if adam_steps else lbfgs_loss[0]
    history = CalibrationHistory(
        loss=loss_hist, grad_norm=gn_hist, initial_loss=initial, parameter_std=None
    )
    return theta, history, None


def _normal_equations(residuals, theta):
    """``(J^T J, r . r)`` of ``residuals`` at ``theta`` (J in the flattened scaled
    parameters), as ``_levenberg_marquardt`` keeps them at its current point."""
    from jax.flatten_util import ravel_pytree

    flat, unravel = ravel_pytree(theta)
    J, r = jacobian_and_value(lambda f: residuals(unravel(f)), flat)
    return J.T @ J, r @ r


def _parameter_std(normal, rows, theta, anchor_scale, offset_scale):
    """Standard deviations of the parameters at ``theta`` (see ``CalibrationHistory``),
    from the normal equations of the ``rows`` residuals there (``_normal_equations``), in
    physical units."""
    from jax.flatten_util import ravel_pytree

    A, rr = normal
    flat, unravel = ravel_pytree(theta)
    # A tiny ridge keeps directions the rows do not see finite and huge, not NaN.
    A = A + jnp.diag(jnp.full(flat.shape, 1e-12 * jnp.max(jnp.diag(A))))
    s2 = rr / max(rows - flat.size, 1)
    std = unravel(jnp.sqrt(s2 * jnp.diag(jnp.linalg.inv(A))))
    unit = {"anchors": anchor_scale, "length_offsets": offset_scale}
    unit |= {"pulley_radius": offset_scale, "pulley_axis": _AXIS_SCALE}
    return {k: unit.get(k, _LOG_SCALE) * v for k, v in std.items()}


def _levenberg_marquardt(theta0, residuals, n_meas, steps):
    """Levenberg-Marquardt on the flattened scaled parameters, ``steps`` passes of a scan.

    Each step: the damped normal equations ``(J^T J + lam diag(J^T J)) d = -J^T r`` at the
    current point, the step capped at ``_MAX_STEP`` units, accepted if the loss drops
    (then ``lam /= 3``), else ``lam *= 4``. The trial point is evaluated with its
    Jacobian (forward mode, one tangent per parameter), so one model evaluation per pass
    serves both the acceptance test and, if accepted, the next normal equations; a
    rejected step keeps ``J^T J`` and ``J^T r`` instead of recomputing them. The scan
    runs ``steps + 1`` passes: the first evaluates the initial point (``d = 0``).

    Returns ``(theta, history, normal)``: ``history.parameter_std`` is left ``None``, and
    ``normal`` holds ``(J^T J, r . r)`` at ``theta`` (``_normal_equations``), from
    which ``_parameter_std`` follows without a Jacobian of its own.
    """
    from jax.flatten_util import ravel_pytree

    flat0, unravel = ravel_pytree(theta0)

    def res(flat):
        return residuals(unravel(flat))

    def sq(r):
        v = jnp.sum(r * r)
        return jnp.where(jnp.isfinite(v), v, jnp.inf)

    def step(carry, k):
        flat, d, lam, value, A, g = carry
        trial = flat + d
        J, r = jacobian_and_value(res, trial)
        new_value = sq(r)
        first = k == 0  # the initial point (d = 0), taken as is
        accept = (new_value < value) | first
        flat = jnp.where(accept, trial, flat)
        value = jnp.where(accept, new_value, value)
        A = jnp.where(accept, J.T @ J, A)
        g = jnp.where(accept, J.T @ r, g)
        lam = jnp.where(first, lam, jnp.where(accept, lam / 3.0, lam * 4.0))
        # The next step, from the (possibly unchanged) current point.
        diag = jnp.diag(A)
        damped = A + jnp.diag(lam * diag + 1e-12 * jnp.max(diag))
        d = -jnp.linalg.solve(damped, g)
        d = d * jnp.minimum(1.0, _MAX_STEP / jnp.maximum(jnp.max(jnp.abs(d)), 1e-300))
        d = jnp.where(jnp.all(jnp.isfinite(d)), d, 0.0)
        return (flat, d, lam, value, A, g), (value / n_meas, jnp.sqrt(g @ g) * 2.0 / n_meas)

    p = flat0.size
    dtype = flat0.dtype
    init = (
        flat0,
        jnp.zeros_like(flat0),
        jnp.asarray(1e-2, dtype),
        jnp.asarray(jnp.inf, dtype),
        jnp.zeros((p, p), dtype),
        jnp.zeros((p,), dtype),
    )
    (flat, _, _, value, A, _), (values, grad_norms) = jax.lax.scan(
        step, init, jnp.arange(steps + 1)
    )
    # Pass k (k >= 1) reports the loss after step k; the gradient norm that step k started
    # from was reported by pass k - 1.
    history = CalibrationHistory(
        loss=values[1:], grad_norm=grad_norms[:-1], initial_loss=values[0], parameter_std=None
    )
    return unravel(flat), history, (A, value)


def calibrate(
    robot_guess: CableRobot,
    measured_poses: ArrayLike,
    commanded_lengths: ArrayLike,
    *,
    params: tuple[str, ...] = PARAMS,
    measured_tensions: ArrayLike | None = None,
    tension_weight: float = 1.0,
    cable_model: str = "irvine",
    steps: int = 200,
    adam_steps: int = 0,
    learning_rate: float = 0.05,
    anchor_scale: float = 0.01,
    offset_scale: float = 0.01,
    weighting: str = "wrench",
    method: str = "gauss_newton",
    prior: Mapping[str, float] | None = None,
    linearisations: int | None = None,
) -> tuple[CableRobot, CalibrationHistory]:
    """Fit robot parameters to measured equilibrium poses by gradient-based optimisation.

    Minimises ``(sum_k |r_k|^2 + |p|^2) / n`` over the chosen parameters, with ``r_k``
    the residuals of ``calibration_residuals`` for the ``n`` poses: the scaled wrench
    at each measured pose with the encoder lengths (zero at the true parameters without
    noise), and optionally tension residuals; ``p`` are the prior rows (below).
    Gradients flow through the cable model (the implicit derivative of
    ``jaxcable.solve``); no equilibrium solve is needed. Parameters are scaled so all
    are of order one: anchors and length offsets as displacements in units of
    ``anchor_scale`` and ``offset_scale`` (m), ``EA`` and ``mu`` as log factors (so they
    stay positive, one unit ~ 10 %). ``method="gauss_newton"`` (default): ``steps`` of
    Levenberg-Marquardt with a forward-mode Jacobian (the problem is a small, badly
    conditioned least-squares problem, where it beats first-order methods);
    ``method="lbfgs"``: optionally ``adam_steps`` of ``optax.adam``, then ``steps`` of
    ``optax.lbfgs`` (zoom line search). Either runs in one jitted ``lax.scan``.

    Identifiability: the world frame is the measurement (camera) frame and gravity is
    known, so with poses spread over the workspace anchors and length offsets do not
    trade off in principle, but with few poses and a stiff robot some combinations are
    barely seen by the data (small singular values of the residual Jacobian), and
    measurement noise then moves them by far more than the nominal errors: give a
    ``prior``. Fixed (not fitted): the platform attachment points, mass and centre of
    mass (the weight sets the force scale), ``g``. With ``cable_model="straight"`` the
    cables have no weight, so ``"mu"`` has no effect and is dropped from ``params``.

    Arguments:
        robot_guess: the nominal robot (initial guess), fields as in ``CableRobot``.
        measured_poses: (n, 6) measured equilibrium poses (camera), m and rad.
        commanded_lengths: (n, m) encoder lengths at those poses, m.
        params: which of ``"anchors"``, ``"length_offsets"``, ``"EA"``, ``"mu"`` to fit
            (default all four), and, only if asked for and for a robot with ``pulleys``,
            ``"pulley_radius"`` (in units of ``offset_scale``) and ``"pulley_axis"`` (two
            small tilts ``(a, b)`` of each swivel axis ``k``, (m, 2), in units of 0.01 rad:
            the fitted axis is ``k + a t1 + b t2`` normalised, ``t1, t2`` unit vectors
            perpendicular to ``k``).
        measured_tensions: optional (n, m) measured tensions at the platform end, N.
        tension_weight: weight of the tension residuals relative to the wrench ones.
        cable_model: ``"irvine"`` or ``"straight"``.
        steps: Levenberg-Marquardt or L-BFGS steps. adam_steps: Adam steps before
            L-BFGS (0 for none; ``method="lbfgs"`` only).
        learning_rate: Adam's learning rate (in scaled units).
        weighting: ``"wrench"`` (scaled wrench residuals) or ``"pose"`` (residuals
            turned into pose errors with the robot's stiffness, ``pose_weights``, and
            tensions compared at the pose corrected to equilibrium, see
            ``pose_linearisation``: a linearised errors-in-variables fit, right when
            the camera is the main noise).
        linearisations: rounds of ``steps`` each; every round recomputes the pose weights
            at the last round's fit (the first at the guess). The stiffness at a measured
            pose depends strongly on the parameters (a cable near slack in the guess may
            be taut in truth), so weights from the guess alone can be off by orders of
            magnitude. Default 3 for ``weighting="pose"``, 1 for ``"wrench"``.
        method: ``"gauss_newton"`` or ``"lbfgs"``.
        prior: standard deviations of the guess's errors, by parameter name: anchors and
            length offsets in m (per coordinate), EA and mu as relative (log) factors,
            pulley radii in m, pulley axis tilts in rad,
            e.g. ``{"anchors": 0.03, "length_offsets": 0.03, "EA": 0.3, "mu": 0.3}``.
            Adds the rows ``(param - guess) / sigma``: a maximum a-posteriori estimate
            when the data residuals are in units of their noise (``weighting="pose"``
            measures them in mm of pose, about one camera noise). Parameters not named
            have no prior.
        anchor_scale, offset_scale: parameter scales, m.

    Returns:
        ``(robot_fitted, history)`` with ``CalibrationHistory`` (loss per step, all
        rounds one after another: the loss jumps where the weights change; and the
        standard deviations of the fitted parameters, and the fit's ``status``).

    Raises:
        ValueError: for an unknown parameter name or cable model.

    Examples:
        A tiny problem: a lab robot whose winch offsets are 2 mm off, four exactly
        measured poses, straight cables, only the offsets fitted. The fit finds them:

        >>> import jax; jax.config.update("jax_enable_x64", True)  # float64: a stiff robot
        >>> import dataclasses
        >>> import jax.numpy as jnp
        >>> from jaxcable import cdpr
        >>> robot = cdpr.examples.lab_robot()
        >>> true = dataclasses.replace(robot, length_offsets=robot.length_offsets + 0.002)
        >>> poses = jnp.array([[0.0, 0.0, 0.5, 0, 0, 0], [0.1, 0.05, 0.45, 0, 0, 0],
        ...                    [-0.1, 0.05, 0.55, 0, 0, 0], [0.05, -0.1, 0.6, 0, 0, 0]])
        >>> def holding(robot, pose):  # lengths that hold the pose, 10 N reference tension
        ...     T = cdpr.tension_distribution(robot, pose, 10.0)
        ...     return cdpr.lengths_for_tensions(robot, pose, T, cable_model="straight")
        >>> lengths = jax.jit(jax.vmap(holding, (None, 0)))(true, poses)
        >>> fitted, history = cdpr.calibrate(
        ...     robot, poses, lengths, params=("length_offsets",), cable_model="straight", steps=10
        ... )
        >>> print(jnp.round(1e3 * fitted.length_offsets, 4))  # mm
        [2. 2. 2. 2. 2. 2. 2. 2.]
        >>> bool(history.loss[-1] < history.initial_loss), bool(history.converged)
        (True, True)
    """
    check_cable_model(cable_model)
    unknown = [p for p in params if p not in _ALL_PARAMS]
    if unknown:
        raise ValueError(f"params must be among {_ALL_PARAMS}, got {unknown}")
    for name in ("pulley_radius", "pulley_axis"):
        if name in params and robot_guess.pulleys is None:
            raise ValueError(f"calibrate: params has {name!r} but robot_guess.pulleys is None")
    if cable_model == "straight":
        params = tuple(p for p in params if p != "mu")
    params = tuple(p for p in _ALL_PARAMS if p in params)  # canonical order, hashable
    if not params:
        raise ValueError("calibrate: nothing to fit")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if weighting not in ("pose", "wrench"):
        raise ValueError(f"weighting must be 'pose' or 'wrench', got {weighting!r}")
    prior = dict(prior or {})
    bad = {k: v for k, v in prior.items() if k not in _ALL_PARAMS or not float(v) > 0}
    if bad:
        raise ValueError(f"prior: names must be among {_ALL_PARAMS} with sigma > 0, got {bad}")
    if linearisations is None:
        linearisations = 3 if weighting == "pose" else 1
    if not (isinstance(linearisations, int) and linearisations >= 1):
        raise ValueError(f"linearisations must be a positive int, got {linearisations!r}")
    poses = jnp.asarray(measured_poses)
    return _run(
        robot_guess,
        poses,
        jnp.asarray(commanded_lengths, poses.dtype),
        None if measured_tensions is None else jnp.asarray(measured_tensions, poses.dtype),
        params=params,
        cable_model=cable_model,
        steps=int(steps),
        adam_steps=int(adam_steps),
        learning_rate=float(learning_rate),
        tension_weight=float(tension_weight),
        anchor_scale=float(anchor_scale),
        offset_scale=float(offset_scale),
        weighting=weighting,
        method=method,
        prior=tuple(sorted((k, float(v)) for k, v in prior.items())),
        linearisations=linearisations,
    )
