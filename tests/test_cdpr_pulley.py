"""Tests of the swivelling-pulley model with swivel axes of any direction: the r -> 0 and
weightless limits against fixed exit points and a straight-cable pulley geometry written
here, rotation about the vertical, the tangency conditions checked with an independent
cable solve, derivatives, and a robot with tilted pulleys through the inverse and forward
solvers and the calibration."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import compilations

import jaxcable
from jaxcable import cdpr

STEEL = jaxcable.Cable(mu=0.25, E=100e9, A=2.5e-5)
UP = np.array([0.0, 0.0, 1.0])
# One compiled program for the four-cable solves of every test (the same argument shapes);
# the checks of the arguments run in eager calls (test_invalid_pulleys_raise).
GEOMETRY = jax.jit(cdpr.pulley_geometry)
# The forward equilibrium, and the inverse solve of three poses as test_cdpr_inverse.py
# writes it (the same program: the compilation cache serves either file from the other).
EQ = jax.jit(cdpr.equilibrium)
INVERSE = jax.jit(
    jax.vmap(lambda r, p, lo, hi: cdpr.inverse_kinetostatics(r, p, lo, hi), (None, 0, None, None))
)


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# One vertical axis (winch above), two tilted ones, a horizontal one and (in _setup) one
# pointing down (winch below the pulley: the cable comes up and wraps over the wheel).
AXES = _unit([[0.0, 0.0, 1.0], [0.3, -0.4, 1.0], [0.0, 1.0, 0.0], [0.4, 0.3, -1.0]])


def _setup():
    """Four pulleys 20 m up, platform points below."""
    A = np.array([[0.0, 0.0, 20.0], [1.0, 2.0, 20.0], [-3.0, 1.0, 19.0], [2.0, -2.0, 20.0]])
    B = np.array([[20.0, 0.0, 8.0], [-10.0, 12.0, 6.0], [5.0, -7.0, 10.0], [2.5, -2.2, 4.0]])
    return A, B


def _rotate(v, axis, angle):
    """Rodrigues rotation of the vectors ``v`` (..., 3) about the unit ``axis``."""
    axis = np.broadcast_to(axis, np.shape(v))
    c, s = np.cos(angle), np.sin(angle)
    dot = np.sum(v * axis, axis=-1, keepdims=True)
    return v * c + np.cross(axis, v) * s + axis * dot * (1 - c)


def _straight_pulley(A, B, r, k):
    """Straight-cable pulley kinematics for a swivel axis ``k`` (Pott's closed form): the
    swivel angle puts the wheel in the plane of the axis and B (B - A projected onto the
    plane normal to k), and C is where the line from B touches the wheel on the side the
    cable wraps (right triangle M-C-B), reached from A by beta."""
    e = (B - A) - ((B - A) @ k) * k
    e /= np.linalg.norm(e)
    M = A + r * e
    n = np.cross(k, e)  # wheel-plane normal; the wrap turns about -n (from A towards -k)
    v = B - M
    d = np.linalg.norm(v)
    vhat = v / d
    # Rotate vhat about n by +arccos(r / d): towards the incoming side.
    c = _rotate(vhat, n, np.arccos(r / d))
    C = M + r * c
    a = (A - M) / r
    beta = np.arctan2(np.cross(a, c) @ -n, a @ c) % (2 * np.pi)
    return C, beta, np.linalg.norm(B - C)


def _wheel(A, k, C, r):
    """Centre M, plane normal n and wrap angle of the wheel through A and C about the axis
    k: the plane contains k and C - A, and M lies a radius from A across the axis."""
    e = _unit((C - A) - np.sum((C - A) * k, axis=-1, keepdims=True) * k)
    M = A + r[:, None] * e
    n = np.cross(k, e)
    a, c = A - M, C - M
    beta = np.arctan2(np.sum(np.cross(a, c) * -n, axis=-1), np.sum(a * c, axis=-1))
    return M, n, beta % (2 * np.pi)


@pytest.mark.slow
def test_weightless_cables_follow_straight_pulley_kinematics():
    A, B = _setup()
    r = np.array([0.1, 0.25, 0.05, 0.3])
    light = dataclasses.replace(STEEL, mu=STEEL.mu * 1e-8)
    T = 800.0
    refs = [_straight_pulley(A[i], B[i], r[i], AXES[i]) for i in range(4)]
    EA = float(STEEL.EA)
    L = np.array(
        [(lf + ri * beta) * EA / (EA + T) for (_, beta, lf), ri in zip(refs, r, strict=True)]
    )
    pul = cdpr.Pulleys(radius=r, axis=AXES)
    g = GEOMETRY(A, B, L, light, pul)
    assert np.all(np.asarray(g.converged))
    np.testing.assert_allclose(np.asarray(g.swivel), 0.0, atol=1e-7)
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
    pul = cdpr.Pulleys(radius=np.full(4, 1e-9), axis=AXES)
    g = GEOMETRY(A, B, L, STEEL, pul)
    assert np.all(np.asarray(g.converged))
    fixed, _, _ = jaxcable.cable_forces_3d(A, B, L, STEEL)
    scale = np.linalg.norm(np.asarray(fixed), axis=1, keepdims=True)
    # The force changes with r at the rate EA / L times the moved length (up to r pi for
    # the cable wrapped over its downward axis): 3e-9 m, 5e-7 of the force.
    np.testing.assert_allclose(np.asarray(g.f_on_B) / scale, np.asarray(fixed) / scale, atol=2e-6)
    np.testing.assert_allclose(np.asarray(g.exit_points), A, atol=1e-8)


@pytest.fixture(scope="module")
def sagging():
    """The four sagging cables over tilted pulleys, and the same robot turned by 0.7 rad
    about the vertical through a point off the origin (one compiled shape, two calls)."""
    A, B = _setup()
    r = np.array([0.1, 0.25, 0.05, 0.3])
    L = np.linalg.norm(B - A, axis=1) * 1.0003 + 0.3
    g = GEOMETRY(A, B, L, STEEL, cdpr.Pulleys(radius=r, axis=AXES))
    o = np.array([3.0, -1.0, 0.0])
    A2, B2 = o + _rotate(A - o, UP, 0.7), o + _rotate(B - o, UP, 0.7)
    turned = cdpr.Pulleys(radius=r, axis=_rotate(AXES, UP, 0.7))
    g2 = GEOMETRY(A2, B2, L, STEEL, turned)
    return (A, B, r, L), g, g2


@pytest.mark.slow
def test_tangency_holds_at_the_solution(sagging):
    (A, B, r, L), g, _ = sagging
    assert np.all(np.asarray(g.converged))
    C, L_free = np.asarray(g.exit_points), np.asarray(g.free_lengths)
    # The end force at C from a separate cable solve over the free span.
    _, f_C, _ = jaxcable.cable_forces_3d(C, B, L_free, STEEL)
    f_C = np.asarray(f_C)
    T = np.linalg.norm(f_C, axis=1)
    M, n, beta = _wheel(A, AXES, C, r)
    np.testing.assert_allclose(np.linalg.norm(C - M, axis=1), r, rtol=1e-12)
    np.testing.assert_allclose(np.sum(f_C * n, axis=1) / T, 0.0, atol=1e-11)  # in the wheel
    np.testing.assert_allclose(np.sum(f_C * (C - M), axis=1) / (r * T), 0.0, atol=1e-11)
    # ... and along the wrap: the wheel's tangent at C turning about -n from A.
    assert np.all(np.sum(f_C * np.cross(-n, C - M), axis=1) > 0)
    EA = float(STEEL.EA)
    np.testing.assert_allclose(L_free + r * beta * EA / (EA + T), L, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(g.wrap), beta, atol=1e-12)
    np.testing.assert_allclose(np.asarray(g.centres), M, atol=1e-12)
    # Sag swivels the tilted wheels out of the plane through the axis and B; the vertical
    # one stays in it (the vertical-axis model: B in the wheel plane).
    assert np.all(np.abs(np.asarray(g.swivel[1:3])) > 0.1)
    np.testing.assert_allclose((B[0] - A[0]) @ n[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(float(g.swivel[0]), 0.0, atol=1e-12)


@pytest.mark.slow
def test_turning_the_robot_about_the_vertical_turns_the_answer(sagging):
    (A, B, r, L), g, g2 = sagging
    o = np.array([3.0, -1.0, 0.0])
    assert np.all(np.asarray(g2.converged))
    np.testing.assert_allclose(
        np.asarray(g2.exit_points), o + _rotate(np.asarray(g.exit_points) - o, UP, 0.7), atol=1e-10
    )
    np.testing.assert_allclose(
        np.asarray(g2.f_on_B), _rotate(np.asarray(g.f_on_B), UP, 0.7), rtol=0, atol=1e-9
    )
    for name in ("wrap", "swivel", "free_lengths"):
        np.testing.assert_allclose(
            np.asarray(getattr(g2, name)), np.asarray(getattr(g, name)), rtol=0, atol=1e-10
        )


@pytest.mark.slow
def test_pulley_derivatives_match_finite_differences():
    A, B = _setup()
    L = jnp.asarray(np.linalg.norm(B - A, axis=1) * 1.0003 + 0.3)

    def f(r, b, k):
        g = cdpr.pulley_geometry(jnp.asarray(A), b, L, STEEL, cdpr.Pulleys(radius=r, axis=k))
        return jnp.concatenate([g.f_on_B.reshape(-1), g.exit_points.reshape(-1), g.swivel])

    x = (np.array([0.1, 0.25, 0.05, 0.3]), B, AXES)
    # Forward mode along r, one coordinate of B and a tilt of each axis (perpendicular to
    # it, so the axes stay unit vectors to first order); reverse mode through the same rule.
    tilt = _unit(np.cross(AXES, [[1.0, 0.2, 0.1]]))
    db = np.zeros_like(B)
    db[1, 0] = 1.0
    dr = np.array([1.0, -0.5, 2.0, 0.7])
    w = np.linspace(0.5, 1.5, 28)
    directions = ((dr, 0 * db, 0 * tilt), (0 * dr, db, 0 * tilt), (0 * dr, 0 * db, tilt))

    @jax.jit
    def derivatives(x):
        """f, its forward derivative along each direction, and w^T df/dx: reverse mode,
        the transpose of the same linearisation (what ``jax.grad`` computes). One program,
        called at x and at the finite-difference points (for their values of f)."""
        y, lin = jax.linearize(f, *x)
        forward = jax.vmap(lin)(*(jnp.stack(d) for d in zip(*directions, strict=True)))
        return y, forward, jax.linear_transpose(lin, *x)(w)

    _, forward, back = derivatives(x)
    h = 1e-6
    for i, d in enumerate(directions):
        plus, minus = (
            np.asarray(derivatives(tuple(v + s * h * dv for v, dv in zip(x, d, strict=True)))[0])
            for s in (1, -1)
        )
        fd = (plus - minus) / (2 * h)
        scale = np.max(np.abs(fd))
        np.testing.assert_allclose(np.asarray(forward[i]), fd, rtol=0, atol=1e-6 * scale)
        np.testing.assert_allclose(float(np.sum(np.asarray(back[i]) * d[i])), w @ fd, rtol=1e-6)


def test_invalid_pulleys_raise():
    A, B = _setup()
    with pytest.raises(ValueError, match="radius"):
        cdpr.pulley_geometry(A, B, 25.0, STEEL, cdpr.Pulleys(radius=-0.1, axis=UP))
    with pytest.raises(ValueError, match="axis"):
        cdpr.pulley_geometry(A, B, 25.0, STEEL, cdpr.Pulleys(radius=0.1, axis=[2.0, 0, 0]))


RADIUS = 0.15
POSE = [2.0, 1.0, 8.0, 0.0, 0.0, 0.0]


def _tilted_axes(anchors):
    """Swivel axes tilted 15-20 degrees from the vertical, outwards and sideways."""
    out = _unit(np.asarray(anchors) * [1.0, 1.0, 0.0])
    return _unit(UP + 0.25 * out + 0.15 * np.cross(UP, out))


@pytest.fixture(scope="module")
def solved_with_pulleys():
    """The building robot with tilted pulleys of 0.15 m, solved once at a central pose and
    six grid poses; shared by the round trip and the calibration. One jitted pose at a
    time: a program batched over the poses (its loops batched) takes longer to compile."""
    robot = cdpr.examples.building_robot()
    axes = _tilted_axes(robot.anchors)
    robot = dataclasses.replace(robot, pulleys=cdpr.Pulleys(radius=np.full(8, RADIUS), axis=axes))
    grid = cdpr.examples.grid_poses(cdpr.examples.building_workspace(), 6, seed=1)
    poses = np.concatenate([[POSE], np.asarray(grid)])
    solve = jax.jit(lambda p: cdpr.inverse_kinetostatics(robot, p, 200.0, 5000.0))
    sols = [jax.tree_util.tree_map(np.asarray, solve(p)) for p in poses]
    return robot, poses, jax.tree_util.tree_map(lambda *v: np.stack(v), *sols)


@pytest.mark.slow
def test_robot_with_pulleys_round_trip(solved_with_pulleys):
    robot, poses, sols = solved_with_pulleys
    pose = np.asarray(poses[0])
    sol = jax.tree_util.tree_map(lambda x: np.asarray(x)[0], sols)
    assert int(sol.status) == jaxcable.Status.OK
    eq = EQ(robot, sol.lengths, pose + 0.01)
    assert bool(eq.converged)
    np.testing.assert_allclose(np.asarray(eq.pose), pose, atol=1e-9)
    # The wrap lengthens the commanded lengths against fixed exit points at A by about what
    # the straight-cable pulley geometry gives (sag changes the wrap by millimetres). The
    # fixed exit points: POSE and two more, the poses of test_cdpr_inverse.py.
    three = np.array([POSE, [-6.0, 4.0, 6.0, 0.03, -0.02, 0.05], [9.5, -6.5, 11.5, 0, 0, 0.1]])
    plain = INVERSE(dataclasses.replace(robot, pulleys=None), three, 200.0, 5000.0)
    A, axes = np.asarray(robot.anchors), np.asarray(robot.pulleys.axis)
    B = pose[:3] + np.asarray(robot.attachments)
    expected = []
    for i in range(8):
        _, beta, lf = _straight_pulley(A[i], B[i], RADIUS, axes[i])
        expected.append(RADIUS * beta + lf - np.linalg.norm(B[i] - A[i]))
    extra = sol.lengths - np.asarray(plain.lengths)[0]
    assert np.all(extra > 0.01)
    np.testing.assert_allclose(extra, expected, atol=3e-3)


@pytest.mark.slow
def test_calibration_fits_pulley_radii_and_axes(solved_with_pulleys):
    true, poses, sol = solved_with_pulleys
    ok = np.asarray(sol.residual) <= cdpr.default_equilibrium_tol(np.float64)
    assert ok.sum() >= 5
    # The guess: radii 5 cm off and every axis turned by about 1.5 degrees.
    axes = np.asarray(true.pulleys.axis)
    off = _rotate(axes, _unit(np.cross(axes, [[0.3, -0.8, 0.5]])), 0.025)
    guess = dataclasses.replace(true, pulleys=cdpr.Pulleys(radius=np.full(8, 0.1), axis=off))
    poses, lengths = np.asarray(poses)[ok], np.asarray(sol.lengths)[ok]
    fitted, history = cdpr.calibrate(
        guess, poses, lengths, params=("pulley_radius", "pulley_axis"), steps=20
    )
    np.testing.assert_allclose(np.asarray(fitted.pulleys.radius), RADIUS, atol=1e-6)
    np.testing.assert_allclose(np.asarray(fitted.pulleys.axis), axes, atol=1e-6)
    with pytest.raises(ValueError, match="pulley_axis"):
        cdpr.calibrate(cdpr.examples.building_robot(), poses, lengths, params=("pulley_axis",))


def test_eager_calls_at_new_values_compile_no_new_program():
    """An eager ``pulley_geometry`` at other values of the same shapes (the tilted axis of
    its docstring after the vertical one) reuses the compiled Newton loop (it once compiled
    a new one for every call)."""
    steel = jaxcable.Cable(mu=0.25, E=100e9, A=2.5e-5)
    A, B, L = np.array([[0.0, 0.0, 20.0]]), np.array([[20.0, 0.0, 8.0]]), np.array([23.45])
    vertical = cdpr.Pulleys(radius=np.array([0.1]), axis=np.array([[0.0, 0.0, 1.0]]))
    tilted = cdpr.Pulleys(radius=np.array([0.1]), axis=np.array([[0.0, 0.6, 0.8]]))
    cdpr.pulley_geometry(A, B, L, steel, vertical)
    with compilations() as compiled:
        g = cdpr.pulley_geometry(A, B, L, steel, tilted)
    assert compiled == []
    assert bool(g.converged[0]) and abs(float(g.swivel[0])) > 0.05
