"""Tests of the swivelling-pulley model: the r -> 0 and weightless limits against fixed exit
points and a straight-cable pulley geometry written here, derivatives, and a robot with
pulleys through the inverse and forward solvers."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxcable
from jaxcable import cdpr

STEEL = jaxcable.Cable(mu=0.25, E=100e9, A=2.5e-5)
UP = np.array([0.0, 0.0, 1.0])


def _setup():
    """Four pulleys 20 m up (cables arriving from above), platform points below."""
    A = np.array([[0.0, 0.0, 20.0], [1.0, 2.0, 20.0], [-3.0, 1.0, 19.0], [2.0, -2.0, 20.0]])
    B = np.array([[20.0, 0.0, 8.0], [-10.0, 12.0, 6.0], [5.0, -7.0, 10.0], [2.5, -2.2, 4.0]])
    return A, B


def _straight_pulley(A, B, r):
    """Straight-cable pulley kinematics, from the right triangle M-C-B: C is where the line
    from B touches the wheel on the side the cable wraps, reached from A by beta."""
    k = UP
    e = (B - A) - ((B - A) @ k) * k
    e /= np.linalg.norm(e)
    M = A + r * e
    n = np.cross(k, e)  # wheel-plane normal; the wrap turns about -n (from A towards -k)
    v = B - M
    d = np.linalg.norm(v)
    gamma = np.arccos(r / d)
    vhat = v / d
    # Rodrigues rotation of vhat about n by +gamma: towards the incoming side.
    c = vhat * np.cos(gamma) + np.cross(n, vhat) * np.sin(gamma)
    C = M + r * c
    a = (A - M) / r
    beta = np.arctan2(np.cross(a, c) @ -n, a @ c) % (2 * np.pi)
    return C, beta, np.linalg.norm(B - C)


@pytest.mark.slow
def test_weightless_cables_follow_straight_pulley_kinematics():
    A, B = _setup()
    r = np.array([0.1, 0.25, 0.05, 0.3])
    light = dataclasses.replace(STEEL, mu=STEEL.mu * 1e-8)
    T = 800.0
    refs = [_straight_pulley(A[i], B[i], r[i]) for i in range(4)]
    EA = float(STEEL.EA)
    L = np.array(
        [(lf + ri * beta) * EA / (EA + T) for (_, beta, lf), ri in zip(refs, r, strict=True)]
    )
    pul = cdpr.Pulleys(radius=jnp.asarray(r), axis=jnp.asarray(np.tile(UP, (4, 1))))
    g = cdpr.pulley_geometry(jnp.asarray(A), jnp.asarray(B), jnp.asarray(L), light, pul)
    assert np.all(np.asarray(g.converged))
    for i, (C, beta, lf) in enumerate(refs):
        np.testing.assert_allclose(np.asarray(g.exit_points[i]), C, rtol=0, atol=1e-7)
        np.testing.assert_allclose(float(g.wrap[i]), beta, rtol=1e-7)
        f = np.asarray(g.f_on_B[i])
        np.testing.assert_allclose(np.linalg.norm(f), T, rtol=1e-6)
        np.testing.assert_allclose(f / np.linalg.norm(f), (C - B[i]) / lf, atol=1e-7)


@pytest.mark.slow
def test_small_radius_gives_the_fixed_exit_point():
    A, B = _setup()
    L = np.linalg.norm(B - A, axis=1) * 1.0003
    pul = cdpr.Pulleys(radius=jnp.full(4, 1e-7), axis=jnp.asarray(UP))
    g = cdpr.pulley_geometry(jnp.asarray(A), jnp.asarray(B), jnp.asarray(L), STEEL, pul)
    fixed, _, _ = jaxcable.cable_forces_3d(jnp.asarray(A), jnp.asarray(B), jnp.asarray(L), STEEL)
    scale = np.linalg.norm(np.asarray(fixed), axis=1, keepdims=True)
    # The force changes with r at the rate EA / L times the moved length (~ r): 1e-7 m.
    np.testing.assert_allclose(np.asarray(g.f_on_B) / scale, np.asarray(fixed) / scale, atol=2e-5)
    np.testing.assert_allclose(np.asarray(g.exit_points), A, atol=1e-6)


@pytest.mark.slow
def test_pulley_derivatives_match_finite_differences():
    A, B = _setup()
    L = jnp.asarray(np.linalg.norm(B - A, axis=1) * 1.0003)

    @jax.jit
    def fz(r, b):
        pul = cdpr.Pulleys(radius=r, axis=jnp.asarray(UP))
        return cdpr.pulley_geometry(jnp.asarray(A), b, L, STEEL, pul).f_on_B[:, 2]

    r = jnp.array([0.1, 0.25, 0.05, 0.3])
    b = jnp.asarray(B)
    J_r, J_b = jax.jit(jax.jacfwd(fz, argnums=(0, 1)))(r, b)
    grad_r = jax.jit(jax.grad(lambda r, b: jnp.sum(fz(r, b))))(r, b)  # reverse mode, same rule
    h = 1e-6
    for i in range(4):
        e = jnp.zeros(4).at[i].set(h)
        fd = (fz(r + e, b) - fz(r - e, b)) / (2 * h)
        np.testing.assert_allclose(np.asarray(J_r[:, i]), np.asarray(fd), rtol=1e-5, atol=1e-3)
        np.testing.assert_allclose(float(grad_r[i]), float(jnp.sum(fd)), rtol=1e-5, atol=1e-3)
    e = jnp.zeros_like(b).at[1, 0].set(h)
    fd = (fz(r, b + e) - fz(r, b - e)) / (2 * h)
    np.testing.assert_allclose(np.asarray(J_b[:, 1, 0]), np.asarray(fd), rtol=1e-5, atol=1e-3)


def test_invalid_pulleys_raise():
    A, B = _setup()
    with pytest.raises(ValueError, match="radius"):
        cdpr.pulley_geometry(A, B, 25.0, STEEL, cdpr.Pulleys(radius=-0.1, axis=UP))
    with pytest.raises(ValueError, match="axis"):
        cdpr.pulley_geometry(A, B, 25.0, STEEL, cdpr.Pulleys(radius=0.1, axis=[1.0, 0, 0]))


RADIUS = 0.15
POSE = [2.0, 1.0, 8.0, 0.0, 0.0, 0.0]


@pytest.fixture(scope="module")
def solved_with_pulleys():
    """The building robot with pulleys of 0.15 m, solved once (one compiled batch) at a
    central pose and six grid poses; shared by the round trip and the calibration."""
    robot = dataclasses.replace(
        cdpr.examples.building_robot(),
        pulleys=cdpr.Pulleys(radius=jnp.full(8, RADIUS), axis=jnp.asarray(UP)),
    )
    grid = cdpr.examples.grid_poses(cdpr.examples.building_workspace(), 6, seed=1)
    poses = jnp.concatenate([jnp.asarray([POSE]), grid])
    solve = jax.jit(jax.vmap(lambda p: cdpr.inverse_kinetostatics(robot, p, 200.0, 5000.0)))
    return robot, poses, solve(poses)


@pytest.mark.slow
def test_robot_with_pulleys_round_trip(solved_with_pulleys):
    robot, poses, sols = solved_with_pulleys
    pose = poses[0]
    sol = jax.tree_util.tree_map(lambda x: x[0], sols)
    assert int(sol.status) == jaxcable.Status.OK
    eq = cdpr.equilibrium(robot, sol.lengths, pose + 0.01)
    assert bool(eq.converged)
    np.testing.assert_allclose(np.asarray(eq.pose), np.asarray(pose), atol=1e-9)
    # The wrap lengthens the commanded lengths against fixed exit points at A by about what
    # the straight-cable pulley geometry gives (sag changes the wrap by millimetres).
    plain = cdpr.inverse_kinetostatics(
        dataclasses.replace(robot, pulleys=None), pose, 200.0, 5000.0
    )
    A = np.asarray(robot.anchors)
    B = np.asarray(pose[:3]) + np.asarray(robot.attachments)
    expected = []
    for i in range(8):
        _, beta, lf = _straight_pulley(A[i], B[i], RADIUS)
        expected.append(RADIUS * beta + lf - np.linalg.norm(B[i] - A[i]))
    extra = np.asarray(sol.lengths - plain.lengths)
    assert np.all(extra > 0.01)
    np.testing.assert_allclose(extra, expected, atol=3e-3)


@pytest.mark.slow
def test_calibration_fits_pulley_radii(solved_with_pulleys):
    true, poses, sol = solved_with_pulleys
    ok = np.asarray(sol.residual) <= cdpr.default_equilibrium_tol(np.float64)
    assert ok.sum() >= 5
    guess = dataclasses.replace(true, pulleys=cdpr.Pulleys(radius=jnp.full(8, 0.1), axis=UP))
    fitted, history = cdpr.calibrate(
        guess, poses[ok], sol.lengths[ok], params=("pulley_radius",), steps=20
    )
    np.testing.assert_allclose(np.asarray(fitted.pulleys.radius), RADIUS, atol=1e-6)
    with pytest.raises(ValueError, match="pulley_radius"):
        cdpr.calibrate(
            cdpr.examples.building_robot(), poses, sol.lengths, params=("pulley_radius",)
        )
