"""Tests of jaxcable.cdpr.inverse_kinetostatics: exactness (round trip through the forward
equilibrium), the stated redundancy criterion, the weightless limit, statuses, derivatives."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import compilations, straight_distribution

from jaxcable import Status, cdpr

T_MIN, T_MAX = 200.0, 5000.0
# Module-level compiled functions over a batch of three poses (one shape for every test).
INVERSE = jax.jit(
    jax.vmap(lambda r, p, lo, hi: cdpr.inverse_kinetostatics(r, p, lo, hi), (None, 0, None, None))
)
EQ = jax.jit(jax.vmap(cdpr.equilibrium, (None, 0, 0)))
# The model at one pose (the wrench as tests/test_cdpr.py compiles it: the compilation cache
# serves either file from the other), and the straight-cable inverse and wrench.
WRENCH = jax.jit(cdpr.wrench)
FORCES = jax.jit(cdpr.cable_forces)
STRAIGHT_INVERSE = jax.jit(
    lambda r, p, lo, hi, ext: cdpr.inverse_kinetostatics(
        r, p, lo, hi, external=ext, cable_model="straight"
    )
)
STRAIGHT_WRENCH = jax.jit(lambda r, p, L: cdpr.wrench(r, p, L, cable_model="straight"))


def _poses():
    return np.array(
        [
            [2.0, 1.0, 8.0, 0.0, 0.0, 0.0],
            [-6.0, 4.0, 6.0, 0.03, -0.02, 0.05],
            [9.5, -6.5, 11.5, 0.0, 0.0, 0.1],
        ]
    )


@pytest.mark.slow
def test_round_trip_through_forward_equilibrium_and_criterion():
    robot = cdpr.examples.building_robot()
    poses = _poses()
    sol = INVERSE(robot, poses, T_MIN, T_MAX)
    assert np.all(np.asarray(sol.residual) <= cdpr.default_equilibrium_tol(np.float64))
    # The forward solver, started 1 cm and 10 mrad away, comes back to the pose.
    start = poses + np.array([[0.01, -0.01, 0.01, 0.01, -0.01, 0.01]])
    eq = EQ(robot, sol.lengths, start)
    assert np.all(np.asarray(eq.converged))
    np.testing.assert_allclose(np.asarray(eq.pose), np.asarray(poses), rtol=0, atol=1e-9)
    weight = float(robot.mass * robot.g)
    lengths = np.asarray(sol.lengths)
    for k in range(len(poses)):
        # The model alone, outside the Newton loop: the wrench vanishes ...
        W = np.asarray(WRENCH(robot, poses[k], lengths[k]))
        assert np.linalg.norm(W) <= 1e-9 * weight
        # ... and t - t_ref has no component in the null space of the sagging cables'
        # structure matrix (the stated criterion), t_ref centred between the limits.
        f, B = (np.asarray(a) for a in FORCES(robot, poses[k], lengths[k]))
        t = np.linalg.norm(f, axis=1)
        np.testing.assert_allclose(np.asarray(sol.tensions)[k], t, rtol=1e-12)
        u = f / t[:, None]
        A = np.vstack([u.T, np.cross(B - poses[k, :3], u).T])
        null = np.linalg.svd(A)[2][6:]  # rows spanning the null space of A
        assert np.abs(null @ (t - 0.5 * (T_MIN + T_MAX))).max() <= 1e-7 * T_MAX
        margin = min((t - T_MIN).min(), (T_MAX - t).min())
        np.testing.assert_allclose(float(np.asarray(sol.margin)[k]), margin, rtol=1e-9)
        # Sag matters here: the chord-direction tensions are off by newtons.
        straight = straight_distribution(robot, poses[k], 0.5 * (T_MIN + T_MAX))
        assert np.abs(straight - t).max() > 1.0


@pytest.mark.slow
def test_statuses_per_pose():
    robot = cdpr.examples.building_robot()
    poses = _poses()
    sol = INVERSE(robot, poses, T_MIN, 2000.0)
    t = np.asarray(sol.tensions)
    inside = np.all((t >= T_MIN) & (t <= 2000.0), axis=1)
    solved = np.asarray(sol.residual) <= cdpr.default_equilibrium_tol(np.float64)
    expected = np.where(
        solved, np.where(inside, Status.OK, Status.OUT_OF_RANGE), Status.NOT_CONVERGED
    )
    np.testing.assert_array_equal(np.asarray(sol.status), expected)
    assert set(expected[solved]) == {Status.OK, Status.OUT_OF_RANGE}  # both in the batch
    assert np.all(np.isfinite(np.asarray(sol.lengths)))


@pytest.mark.slow
def test_weightless_cables_give_the_straight_closed_form():
    robot = cdpr.examples.building_robot()
    light = dataclasses.replace(
        robot, cable=dataclasses.replace(robot.cable, mu=robot.cable.mu * 1e-6)
    )
    poses = _poses()
    sol = INVERSE(light, poses, T_MIN, T_MAX)
    # Solved everywhere (the closest distribution leaves the limits at two of the poses).
    assert np.all(np.asarray(sol.residual) <= cdpr.default_equilibrium_tol(np.float64))
    for k in range(len(poses)):
        expected = straight_distribution(light, poses[k], 0.5 * (T_MIN + T_MAX))
        np.testing.assert_allclose(np.asarray(sol.tensions)[k], expected, rtol=1e-5)


@pytest.mark.slow
def test_lengths_derivative_matches_finite_differences():
    robot = cdpr.examples.building_robot()
    pose = _poses()[1]

    def lengths(p, mass):
        r = dataclasses.replace(robot, mass=mass)
        return cdpr.inverse_kinetostatics(r, p, T_MIN, T_MAX).lengths

    w = np.arange(1.0, 9.0)

    @jax.jit
    def derivatives(p, mass):
        """Forward mode: the Jacobian in pose and mass, columns of the linearisation;
        reverse mode through the same implicit rule: the gradient of a weighted sum in pose,
        its transpose (what ``jax.grad`` computes). One program."""
        _, lin = jax.linearize(lengths, p, mass)
        J_pose = jax.vmap(lambda e: lin(e, jnp.zeros_like(mass)), out_axes=1)(jnp.eye(6))
        J_mass = lin(jnp.zeros_like(p), jnp.ones_like(mass))
        grad = jax.linear_transpose(lin, p, mass)(jnp.asarray(w))[0]
        return J_pose, J_mass, grad

    J_pose, J_mass, grad = (np.asarray(a) for a in derivatives(pose, robot.mass))
    # The finite differences from the file's compiled inverse solve (three poses a call).
    steps = ((0, 1e-4), (2, 1e-4), (5, 1e-5))
    points = []
    for i, h in steps:
        e = np.zeros(6)
        e[i] = h
        points += [pose + e, pose - e]
    L = np.concatenate(
        [
            np.asarray(INVERSE(robot, np.stack(points[j : j + 3]), T_MIN, T_MAX).lengths)
            for j in (0, 3)
        ]
    )
    for n, (i, h) in enumerate(steps):
        fd = (L[2 * n] - L[2 * n + 1]) / (2 * h)
        np.testing.assert_allclose(J_pose[:, i], fd, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(float(grad[i]), float(w @ fd), rtol=1e-5, atol=1e-6)
    h = 1e-3
    up, dn = (
        np.asarray(
            INVERSE(
                dataclasses.replace(robot, mass=robot.mass + s * h),
                np.stack([pose] * 3),
                T_MIN,
                T_MAX,
            ).lengths
        )[0]
        for s in (1, -1)
    )
    np.testing.assert_allclose(J_mass, (up - dn) / (2 * h), rtol=1e-5, atol=1e-10)


def test_straight_model_is_the_closed_form_and_balances_straight_springs():
    robot = cdpr.examples.building_robot()
    pose = _poses()[0]
    sol = STRAIGHT_INVERSE(robot, pose, T_MIN, T_MAX, np.zeros(6))
    expected = straight_distribution(robot, pose, 0.5 * (T_MIN + T_MAX))
    np.testing.assert_allclose(np.asarray(sol.tensions), expected, rtol=1e-10)
    W = np.asarray(STRAIGHT_WRENCH(robot, pose, sol.lengths))
    assert np.linalg.norm(W) <= 1e-8 * float(robot.mass * robot.g)
    assert int(sol.status) == Status.OK


def test_external_wrench_moves_the_closed_form():
    robot = cdpr.examples.building_robot()
    pose = _poses()[0]
    push = np.array([100.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    sol = STRAIGHT_INVERSE(robot, pose, T_MIN, T_MAX, push)
    W = np.asarray(STRAIGHT_WRENCH(robot, pose, sol.lengths))
    np.testing.assert_allclose(W, -push, atol=1e-6)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(t_min=-1.0, t_max=10.0), "t_min"),
        (dict(t_min=10.0, t_max=5.0), "t_max"),
        (dict(t_min=jnp.ones(3), t_max=10.0), "t_min"),
    ],
)
def test_invalid_limits_raise(kwargs, match):
    robot = cdpr.examples.lab_robot()
    with pytest.raises(ValueError, match=match):
        cdpr.inverse_kinetostatics(robot, jnp.array([0.0, 0.0, 0.5, 0, 0, 0]), **kwargs)


def test_invalid_pose_and_external_raise():
    robot = cdpr.examples.lab_robot()
    with pytest.raises(ValueError, match="pose"):
        cdpr.inverse_kinetostatics(robot, jnp.zeros(3), 1.0, 10.0)
    with pytest.raises(ValueError, match="external"):
        cdpr.inverse_kinetostatics(robot, jnp.zeros(6), 1.0, 10.0, external=jnp.zeros(3))


def test_eager_calls_at_new_values_compile_no_new_program():
    """Eager ``inverse_kinetostatics`` and ``equilibrium``: a second call at other values
    of the same shapes reuses the compiled Newton loop (it once compiled a new one for
    every call). The first calls are those of ``inverse_kinetostatics``'s docstring."""
    robot = cdpr.examples.building_robot()
    first, other = np.array([2.0, 1.0, 8.0, 0, 0, 0]), np.array([0.0, 0.0, 8.0, 0, 0, 0])
    sol = cdpr.inverse_kinetostatics(robot, first, 200.0, 5000.0)
    cdpr.equilibrium(robot, sol.lengths, first + 0.01)
    with compilations() as compiled:
        sol = cdpr.inverse_kinetostatics(robot, other, 200.0, 5000.0)
        eq = cdpr.equilibrium(robot, sol.lengths, other + 0.01)
    assert compiled == []
    assert int(sol.status) == Status.OK and bool(eq.converged)
    np.testing.assert_allclose(np.asarray(eq.pose), other, atol=1e-9)
