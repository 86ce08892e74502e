"""Tests of jaxcable.cdpr.wrench_feasible_workspace: chunking, wrench sets, and the verdicts
against per-pose inverse solves and a NumPy straight-cable closed form; statuses of poses
where a cable would have to push. (That the example's slices finish, as they once did not,
is checked by tests/test_examples.py, which runs ``examples/cdpr_workspace.py --small``.)"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import straight_distribution

from jaxcable import Status, cdpr

T_MIN, T_MAX = 200.0, 5000.0
# The forward equilibrium as tests/test_cdpr.py compiles it (the compilation cache serves
# either file from the other).
EQ = jax.jit(cdpr.equilibrium)


def _poses():
    return np.array(
        [
            [0.0, 0.0, 8.0, 0.0, 0.0, 0.0],
            [5.0, 3.0, 6.0, 0.0, 0.0, 0.0],
            [16.0, 12.0, 6.0, 0.0, 0.0, 0.0],
            [-9.0, 6.0, 11.0, 0.0, 0.0, 0.05],
            [-3.0, -2.0, 15.0, 0.02, 0.0, 0.0],
            [8.0, -5.0, 10.0, 0.0, 0.03, 0.0],
        ]
    )


def _straight_margin(robot, pose, external):
    """The straight-cable closed form's margin to the tension limits (N)."""
    t = straight_distribution(robot, pose, 0.5 * (T_MIN + T_MAX), external)
    return min((t - T_MIN).min(), (T_MAX - t).min())


@pytest.mark.slow
def test_workspace_matches_per_pose_solves_over_chunks_and_wrench_sets():
    robot = cdpr.examples.building_robot()
    poses = _poses()
    wrenches = np.array([[0.0] * 6, [300.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0, 0, 0, 0, 0, 200.0]])
    # Chunks of 3: two calls of one compiled width; 9 lanes per chunk (poses x wrenches),
    # those running after 3 steps finished in groups of one.
    ws = cdpr.wrench_feasible_workspace(robot, poses, T_MIN, T_MAX, wrenches=wrenches, chunk=3)
    assert ws.feasible.shape == ws.margin.shape == ws.feasible_straight.shape == (6,)
    # One pose and wrench per call of one jitted program (eager calls run the code around
    # the Newton loop op by op, and a program batched over the 18 lanes compiles more slowly).
    inverse = jax.jit(
        lambda r, p, w: cdpr.inverse_kinetostatics(r, p, T_MIN, T_MAX, external=w, max_steps=40)
    )
    for k, pose in enumerate(poses):
        margins, codes, solved = [], [], []
        for w in wrenches:
            sol = inverse(robot, pose, w)
            margins.append(float(sol.margin))
            codes.append(int(sol.status))
            solved.append(float(sol.residual) <= cdpr.default_equilibrium_tol(np.float64))
        if all(solved):
            # Both solved the same equations: the same distribution, the same margin.
            np.testing.assert_allclose(ws.margin[k], min(margins), rtol=1e-9, atol=1e-9)
        else:
            # Decided where a cable would push: the margin of an iterate, negative in both.
            assert ws.margin[k] < 0 and min(margins) < 0
        assert ws.feasible[k] == all(c == Status.OK for c in codes)
        straight = min(_straight_margin(robot, pose, w) for w in wrenches)
        np.testing.assert_allclose(ws.margin_straight[k], straight, rtol=1e-9, atol=1e-6)
        assert ws.feasible_straight[k] == (straight >= 0)
    assert ws.feasible.any() and not ws.feasible.all()


def _sqrt_lane(a, z):
    """Square root of ``a`` as the root of ``z^2 / a - 1``, Jacobian included."""
    return z * z / a - 1.0, jnp.diag(2.0 * z / a), None


def test_newton_batch_gives_each_lane_its_lone_iterates():
    """The grouped batch loop of the workspace against one ``damped_newton`` per lane: lanes
    of very different lengths (the slow ones finished in groups, the last group
    overlapping finished lanes), the same iterates, counts and roots (written rule:
    ``z = sqrt(a)``)."""
    from jaxcable.cdpr._newton import damped_newton, damped_newton_batch

    a = jnp.asarray([[2.0], [1e6], [3.0], [4e4], [5.0], [0.25], [1e4]])
    z0 = jnp.ones((7, 1))
    kw = dict(tol=1e-12, max_count=60, count="steps")
    # One lane at a time through one compiled program (jit is no vmap: each call is a lone
    # solve, and every lane has the same shapes).
    solve = jax.jit(lambda a, z0: damped_newton(lambda z: _sqrt_lane(a, z), z0, **kw))
    lone = [solve(a[k], z0[k]) for k in range(7)]
    for first, group in [(2, 3), (4, 1)]:
        s = damped_newton_batch(_sqrt_lane, a, z0, first=first, group=group, **kw)
        for k in range(7):
            assert int(s.steps[k]) == int(lone[k].steps)
            assert int(s.passes[k]) == int(lone[k].passes)
            np.testing.assert_array_equal(s.z[k], lone[k].z)
        np.testing.assert_allclose(s.z[:, 0], np.sqrt(np.asarray(a[:, 0])), rtol=1e-14)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(poses=np.zeros((3, 5))), "poses"),
        (dict(wrenches=np.zeros(6)), "wrenches"),
        (dict(chunk=0), "chunk"),
        (dict(first_steps=0), "first_steps"),
        (dict(t_min=-1.0), "t_min"),
    ],
)
def test_invalid_arguments_raise(kwargs, match):
    robot = cdpr.examples.lab_robot()
    args = dict(poses=np.zeros((3, 6)), t_min=1.0, t_max=10.0) | kwargs
    with pytest.raises(ValueError, match=match):
        cdpr.wrench_feasible_workspace(robot, **args)


@pytest.mark.slow
def test_poses_where_a_cable_would_push_are_out_of_range_not_unconverged():
    """In the corners of the frame the closest distribution asks cables to push (the NumPy
    closed form with chords: tensions below -1 kN); with sag no length can give that, and
    the pose is infeasible (OUT_OF_RANGE), not NOT_CONVERGED. At the centre, feasible. (Some
    such poses, e.g. (18, 0, 8), still end NOT_CONVERGED: the iteration reaches a small
    positive asked-for tension it cannot give and stalls there; they stay undecided.)"""
    robot = cdpr.examples.building_robot()
    poses = np.array(
        [[-18.0, -13.0, 8.0, 0, 0, 0], [18.0, -13.0, 8.0, 0, 0, 0], [0, 0, 8.0, 0, 0, 0]]
    )
    margins = [_straight_margin(robot, p, np.zeros(6)) for p in poses]
    assert margins[0] < -T_MIN - 1000 and margins[1] < -T_MIN - 1000 and margins[2] > 0
    ws = cdpr.wrench_feasible_workspace(robot, poses, T_MIN, T_MAX, chunk=4)
    np.testing.assert_array_equal(ws.status, [Status.OUT_OF_RANGE, Status.OUT_OF_RANGE, Status.OK])
    assert ws.margin[0] < -T_MIN and ws.margin[1] < -T_MIN and ws.margin[2] > 0


@pytest.mark.slow
def test_explicit_solver_lengths_give_back_the_pose():
    """Round trip: the lengths the sweep's solver returns, given to the forward
    ``equilibrium`` from a start 1 cm off, bring the platform back to the pose."""
    from jaxcable.cdpr._explicit import checked_inverse

    robot = cdpr.examples.building_robot()
    pose = np.array([2.0, 1.0, 8.0, 0.02, -0.01, 0.03])
    t_ref = np.full((8,), 0.5 * (T_MIN + T_MAX))
    tol = cdpr.default_equilibrium_tol(np.float64)
    solve = jax.jit(checked_inverse, static_argnums=(4, 5))
    lengths, t, _, norm, pushes, steps, _ = solve(robot, pose, np.zeros(6), t_ref, tol, 10)
    assert float(norm) <= tol and not bool(pushes) and 1 <= int(steps) <= 10
    eq = EQ(robot, lengths, pose + 0.01)
    assert bool(eq.converged)
    np.testing.assert_allclose(eq.pose, pose, atol=1e-9)
    tensions = jax.jit(cdpr.cable_tensions)(robot, pose, lengths)
    np.testing.assert_allclose(tensions, t, rtol=1e-9)
