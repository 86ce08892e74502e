"""Tests of jaxcable.cdpr: equilibrium, its derivatives, stiffness, lengths, calibration."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from jaxcable import Cable, Status, cdpr

# Module-level jitted functions, shared by all tests (both example robots have 8 cables,
# so they share every compilation); each is called for one pose at a time (in a loop where
# a test has several), so one compilation serves every test. Test-side arithmetic is NumPy:
# each eager jnp operation would compile a program of its own.
EQ = jax.jit(cdpr.equilibrium)
EQ_STRAIGHT = jax.jit(lambda r, L, p: cdpr.equilibrium(r, L, p, cable_model="straight"))
WRENCH = jax.jit(cdpr.wrench)
TENSIONS = jax.jit(cdpr.cable_tensions)
STIFFNESS = jax.jit(cdpr.platform_stiffness)
LENGTHS = jax.jit(
    lambda r, p, T: cdpr.lengths_for_tensions(r, p, cdpr.tension_distribution(r, p, T))
)
LENGTHS_STRAIGHT = jax.jit(
    lambda r, p, T: cdpr.lengths_for_tensions(
        r, p, cdpr.tension_distribution(r, p, T), cable_model="straight"
    )
)


def holding(robot, pose):
    """The lengths of the docstrings of ``calibrate`` and ``calibration_residuals``: this
    program, batched over poses, is theirs (the compilation cache serves both)."""
    T = cdpr.tension_distribution(robot, pose, 10.0)
    return cdpr.lengths_for_tensions(robot, pose, T, cable_model="straight")


HOLDING = jax.jit(jax.vmap(holding, (None, 0)))


def _robot_and_pose(name):
    robot = getattr(cdpr.examples, f"{name}_robot")()
    ws = getattr(cdpr.examples, f"{name}_workspace")()
    c = np.array([0.5 * ws["x"][1], 0.3 * ws["y"][0], np.mean(ws["z"])])
    return robot, np.array([*c, 0.0, 0.0, 0.0])


def _lengths(robot, pose):
    return np.asarray(LENGTHS(robot, pose, 0.5 * robot.mass * robot.g))


@pytest.mark.parametrize("name", ["building", "lab"])
def test_equilibrium_residual(name):
    robot, target = _robot_and_pose(name)
    L = _lengths(robot, target)
    size = float(np.max(np.linalg.norm(np.asarray(robot.attachments), axis=-1)))
    start = target + np.array([0.02, -0.01, 0.03, 0.02, -0.01, 0.01]) * size
    eq = EQ(robot, L, start)
    assert bool(eq.converged)
    W = np.asarray(WRENCH(robot, eq.pose, L))  # the model alone, independent of the loop
    weight = float(robot.mass * robot.g)
    assert np.linalg.norm(W[:3]) <= 1e-9 * weight
    assert np.linalg.norm(W[3:]) <= 1e-9 * weight * size


def test_equilibrium_gradients_match_finite_differences():
    robot, target = _robot_and_pose("building")
    L = _lengths(robot, target)
    eq0 = EQ(robot, L, target)

    def pose_of(L, anchors):
        r = dataclasses.replace(robot, anchors=anchors)
        return cdpr.equilibrium(r, L, eq0.pose).pose

    dL, dA = jax.jit(jax.jacfwd(pose_of, argnums=(0, 1)))(L, robot.anchors)
    h = 1e-5
    for i in (0, 3):
        e = np.zeros(L.shape)
        e[i] = h
        up, dn = (np.asarray(EQ(robot, L + s * e, eq0.pose).pose) for s in (1, -1))
        np.testing.assert_allclose(dL[:, i], (up - dn) / (2 * h), rtol=1e-5, atol=1e-7)
    anchors = np.asarray(robot.anchors)
    for i, k in ((1, 2), (6, 0)):
        e = np.zeros(anchors.shape)
        e[i, k] = h
        up, dn = (
            np.asarray(EQ(dataclasses.replace(robot, anchors=anchors + s * e), L, eq0.pose).pose)
            for s in (1, -1)
        )
        np.testing.assert_allclose(dA[:, i, k], (up - dn) / (2 * h), rtol=1e-5, atol=1e-7)


def test_irvine_matches_straight_cables_when_stiff_and_light():
    robot, target = _robot_and_pose("lab")
    # g as the robot's (8,) array: the same shapes as every robot here, the same programs.
    cable = Cable(mu=np.full(8, 1e-7), E=np.full(8, 1e13), A=np.full(8, 1e-6), g=robot.cable.g)
    stiff = dataclasses.replace(robot, cable=cable)
    L = LENGTHS_STRAIGHT(stiff, target, 0.25 * robot.mass * robot.g)
    a = EQ(stiff, L, target)
    b = EQ_STRAIGHT(stiff, L, target)
    assert bool(a.converged) and bool(b.converged)
    # The straight model is exact here (T from the straight structure matrix): the target.
    np.testing.assert_allclose(b.pose, target, atol=1e-9)
    np.testing.assert_allclose(a.pose, b.pose, atol=1e-6)


def test_sag_matters_for_the_building_robot():
    robot, target = _robot_and_pose("building")
    L = _lengths(robot, target)
    a, b = EQ(robot, L, target), EQ_STRAIGHT(robot, L, target)
    assert np.linalg.norm(np.asarray(a.pose)[:3] - np.asarray(b.pose)[:3]) > 0.01  # cm


def test_platform_stiffness_matches_finite_differences():
    robot, target = _robot_and_pose("building")
    L = _lengths(robot, target)
    pose = np.concatenate([target[:3], [0.05, -0.03, 0.1]])
    K = np.asarray(STIFFNESS(robot, pose, L))
    h = 1e-6
    base = Rotation.from_rotvec(pose[3:])
    for j in range(6):
        cols = []
        for s in (1.0, -1.0):
            d = np.zeros(6)
            d[j] = s * h
            rot = (Rotation.from_rotvec(d[3:]) * base).as_rotvec()  # world-frame rotation
            p = np.concatenate([pose[:3] + d[:3], rot])
            cols.append(np.asarray(WRENCH(robot, p, L)))
        fd = -(cols[0] - cols[1]) / (2 * h)
        np.testing.assert_allclose(K[:, j], fd, rtol=1e-5, atol=1e-6 * np.abs(K).max())


@jax.jit
def _rotation_and_derivatives(rotvecs):
    """``rotation_matrix`` of each row, and its Jacobian and one entry's Hessian at zero
    (one compiled program instead of one per eager operation)."""
    zero = jnp.zeros(3, rotvecs.dtype)
    J = jax.jacfwd(cdpr.rotation_matrix)(zero)
    H = jax.hessian(lambda r: cdpr.rotation_matrix(r)[0, 1])(zero)
    return jax.vmap(cdpr.rotation_matrix)(rotvecs), J, H


def test_rotation_matrix_matches_scipy_and_is_smooth_at_zero():
    rotvecs = np.array([[0.3, -0.2, 0.5], [1e-5, 2e-5, -1e-5], [0.0, 0.0, 2.5]])
    Rs, J, H = (np.asarray(a) for a in _rotation_and_derivatives(rotvecs))
    for r, R in zip(rotvecs, Rs, strict=True):
        np.testing.assert_allclose(R, Rotation.from_rotvec(r).as_matrix(), atol=1e-14)
    assert np.all(np.isfinite(J)) and np.all(np.isfinite(H))
    np.testing.assert_allclose(J[0, 1], [0.0, 0.0, -1.0], atol=1e-15)  # dR/dr = [e]_x


@pytest.mark.parametrize("model", ["irvine", "straight"])
def test_lengths_for_tensions_round_trip(model):
    robot, target = _robot_and_pose("building")
    robot = dataclasses.replace(robot, length_offsets=np.linspace(-0.02, 0.03, 8))
    T = np.linspace(300.0, 1500.0, 8)
    L = cdpr.lengths_for_tensions(robot, target, T, cable_model=model)
    back = cdpr.cable_tensions(robot, target, L, cable_model=model)
    # length_for_tension stops at a relative 1.8e-12 in 1/L; T amplifies that by ~EA/T.
    np.testing.assert_allclose(back, T, rtol=1e-8)


@pytest.mark.slow
def test_reduced_calibration_recovers_parameters():
    # Noise-free equilibria of a perturbed building robot at 12 poses, with tension
    # sensors; the nominal robot is the initial guess. Tolerances: anchors 1 mm,
    # offsets 1 mm, EA and mu 1 %.
    nominal = cdpr.examples.building_robot()
    rng = np.random.default_rng(1)
    c = jax.tree_util.tree_map(np.asarray, nominal.cable)
    true = dataclasses.replace(
        nominal,
        anchors=np.asarray(nominal.anchors) + rng.normal(0, 0.02, (8, 3)),
        length_offsets=rng.normal(0, 0.02, 8),
        cable=Cable(
            mu=c.mu * rng.uniform(0.8, 1.2, 8), E=c.E * rng.uniform(0.8, 1.2, 8), A=c.A, g=c.g
        ),
    )
    targets = cdpr.examples.grid_poses(cdpr.examples.building_workspace(), 12, seed=3)
    targets = np.asarray(targets) * [[0.7, 0.7, 1.0, 1.0, 1.0, 1.0]]  # away from the edges
    # Batched over the poses (vmapped programs of their own): the data must stay bit for bit
    # what they were, since the fit's status at its rounding floor (OK where the loss stops
    # moving) depends on the last digits of the data; one pose at a time gives a loss that
    # still creeps down by 1e-3 of itself per step at 1.6e-22, NOT_CONVERGED by the rule.
    cmd = jax.vmap(lambda p: LENGTHS(nominal, p, 0.5 * nominal.mass * nominal.g))(targets)
    eq = jax.vmap(lambda L, p: EQ(true, L, p))(cmd, targets)
    # Keep the poses where the straight-cable tension distribution gave taut cables.
    keep = np.asarray(eq.converged)
    assert keep.sum() >= 10
    poses, cmd = np.asarray(eq.pose)[keep], np.asarray(cmd)[keep]
    T = jax.vmap(lambda p, L: cdpr.cable_tensions(true, p, L))(poses, cmd)
    fit, hist = cdpr.calibrate(nominal, poses, cmd, measured_tensions=T, steps=60)
    assert float(hist.loss[-1]) < 1e-8 * float(hist.initial_loss)
    assert int(hist.status) == Status.OK and bool(hist.converged)
    # Noise-free data fitted exactly: no residual left, so no parameter uncertainty.
    assert set(hist.parameter_std) == {"anchors", "length_offsets", "EA", "mu"}
    assert hist.parameter_std["anchors"].shape == (8, 3)
    assert float(np.max(np.asarray(hist.parameter_std["anchors"]))) < 1e-4
    np.testing.assert_allclose(fit.anchors, true.anchors, atol=1e-3)
    np.testing.assert_allclose(fit.length_offsets, true.length_offsets, atol=1e-3)
    np.testing.assert_allclose(fit.cable.EA, true.cable.EA, rtol=1e-2)
    np.testing.assert_allclose(fit.cable.mu, true.cable.mu, rtol=1e-2)


def test_bad_options_raise():
    robot, target = _robot_and_pose("lab")
    with pytest.raises(ValueError, match="cable_model"):
        cdpr.wrench(robot, target, jnp.ones(8), cable_model="catenary")
    with pytest.raises(ValueError, match="params"):
        cdpr.calibrate(robot, target[None], jnp.ones((1, 8)), params=("mass",))


@pytest.mark.slow
def test_tension_correction_predicts_equilibrium_tensions():
    """T + S W at a pose off equilibrium recovers the equilibrium tensions to second order
    in the offset (pose_linearisation, used by weighting="pose")."""
    robot, target = _robot_and_pose("building")
    L = _lengths(robot, target)
    eq = EQ(robot, L, target)
    assert bool(eq.converged)
    # Jitted (compiled once for both offsets; the tensions and stiffness programs are the
    # file's): eager calls of these transformed functions cost more in op-by-op dispatch
    # than their compilations.
    linearisation = jax.jit(cdpr.pose_linearisation)
    T_eq = np.asarray(TENSIONS(robot, eq.pose, L))
    remaining = []
    for scale in (1e-4, 1e-5):  # m and rad
        off = np.asarray(eq.pose) + scale * np.array([1.0, -0.5, 0.7, 0.3, -0.2, 0.4])
        W = np.asarray(WRENCH(robot, off, L))
        compliance, S = (np.asarray(a) for a in linearisation(robot, off[None], L[None]))
        K = np.asarray(STIFFNESS(robot, off, L))
        np.testing.assert_allclose(compliance[0] @ K, np.eye(6), atol=1e-9)
        T_off = np.asarray(TENSIONS(robot, off, L))
        change = float(np.max(np.abs(T_off - T_eq)))
        remaining.append(float(np.max(np.abs(T_off + S[0] @ W - T_eq))))
        assert remaining[-1] < 1e-2 * change
    assert remaining[1] < 0.03 * remaining[0]  # quadratic: a factor 100 for 10x smaller


@pytest.mark.slow
def test_calibration_prior():
    """A tight prior keeps the guess; a bad prior name or sigma raises. Straight cables and
    the lab robot's winch offsets at the four poses of ``calibrate``'s docstring: the free
    fit is the docstring's program (compiled once for both)."""
    nominal = cdpr.examples.lab_robot()
    targets = np.array(
        [[0.0, 0.0, 0.5, 0, 0, 0], [0.1, 0.05, 0.45, 0, 0, 0], [-0.1, 0.05, 0.55, 0, 0, 0]]
        + [[0.05, -0.1, 0.6, 0, 0, 0]]
    )
    cmd = np.asarray(HOLDING(nominal, targets))
    poses = targets + 1e-3  # data that pull the parameters away from the guess
    fit = dict(params=("length_offsets",), cable_model="straight", steps=10)
    free, _ = cdpr.calibrate(nominal, poses, cmd, **fit)
    held, _ = cdpr.calibrate(nominal, poses, cmd, **fit, prior={"length_offsets": 1e-9})
    offsets = np.asarray(nominal.length_offsets)
    moved = float(np.max(np.abs(np.asarray(free.length_offsets) - offsets)))
    assert moved > 1e-4
    assert float(np.max(np.abs(np.asarray(held.length_offsets) - offsets))) < 1e-3 * moved
    with pytest.raises(ValueError, match="prior"):
        cdpr.calibrate(nominal, poses, cmd, prior={"mass": 0.1})
    with pytest.raises(ValueError, match="prior"):
        cdpr.calibrate(nominal, poses, cmd, prior={"EA": 0.0})


def test_parameter_std_is_the_least_squares_covariance():
    """On a linear least-squares problem the reported standard deviations are
    sqrt(diag(s^2 (A^T A)^-1)) with s^2 = |r|^2 / (rows - parameters), in physical units
    (anchors and offsets times their scales, EA and mu times the log-factor unit): from a
    Jacobian of the residuals, and from the normal equations the Levenberg-Marquardt loop
    keeps at its fit (what ``calibrate`` uses with its default method)."""
    from jax.flatten_util import ravel_pytree

    from jaxcable.cdpr._calibration import (
        _LOG_SCALE,
        _levenberg_marquardt,
        _normal_equations,
        _parameter_std,
    )

    rng = np.random.default_rng(0)
    m = 3
    theta = {
        "anchors": jnp.asarray(rng.normal(size=(m, 3))),
        "length_offsets": jnp.asarray(rng.normal(size=m)),
        "mu": jnp.asarray(rng.normal(size=m)),
    }
    flat, unravel = ravel_pytree(theta)
    rows = 40
    A = rng.normal(size=(rows, flat.size)) * rng.uniform(0.1, 10.0, flat.size)
    b = rng.normal(size=rows)

    def residuals(t):
        return jnp.asarray(A) @ ravel_pytree(t)[0] - jnp.asarray(b)

    def expected(at):
        r = A @ np.asarray(ravel_pytree(at)[0]) - b
        s2 = r @ r / (rows - flat.size)
        return unravel(jnp.asarray(np.sqrt(s2 * np.diag(np.linalg.inv(A.T @ A)))))

    scales = {"anchors": 0.01, "length_offsets": 0.02, "mu": _LOG_SCALE}
    fit, _, at_fit = _levenberg_marquardt(theta, residuals, rows, 8)
    for at, normal in ((theta, _normal_equations(residuals, theta)), (fit, at_fit)):
        std = _parameter_std(normal, rows, at, anchor_scale=0.01, offset_scale=0.02)
        want = expected(at)
        for k in theta:
            np.testing.assert_allclose(std[k], scales[k] * want[k], rtol=1e-10)


def test_calibration_status_follows_the_written_rule():
    """``CalibrationHistory.status``: OK when the last round's last step changed its loss
    by at most sqrt(eps) of itself or the loss rose within its last window of steps,
    NOT_CONVERGED while it still decreases, OVERFLOW for a loss that is not finite (the
    rule of the docstring)."""
    from jaxcable.cdpr._calibration import fit_status

    eps = float(np.finfo(np.float64).eps)
    settled = np.array([10.0, 1.0, 0.5, 0.5 * (1 + 0.5 * np.sqrt(eps)), 0.5])
    moving = np.array([10.0, 1.0, 0.5, 0.5, 0.5 * (1 - 4 * np.sqrt(eps))])
    assert int(fit_status(jnp.asarray(settled), 2)) == Status.OK
    assert int(fit_status(jnp.asarray(moving), 2)) == Status.NOT_CONVERGED
    # At the rounding floor the loss goes up and down by more than sqrt(eps): settled.
    floor = np.array([10.0, 2.0e-11, 1.9e-11, 3.7e-11, 1.6e-11])
    assert int(fit_status(jnp.asarray(floor), 3)) == Status.OK
    # Superlinear convergence to a loss that no longer moves: settled.
    fast = np.array([10.0, 6.4e-11, 7.2e-14, 1.4e-17, 5.2e-22, 1.6e-22, 1.6e-22])
    assert int(fit_status(jnp.asarray(fast), 6)) == Status.OK
    assert int(fit_status(jnp.asarray([1.0, np.nan]), 1)) == Status.OVERFLOW
