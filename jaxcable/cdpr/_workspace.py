"""Wrench-feasible workspace with sagging cables, and the straight-cable one beside it.

A pose is feasible for a wrench when the exact (sagging cable) tension distribution closest to
the reference, the one ``inverse_kinetostatics`` computes, lies within ``[t_min, t_max]``; it is
feasible for a wrench set when it is feasible for every wrench of the set. The straight-cable
verdict at the same pose uses the closed form with chord directions (Pott's closed-form
tension distribution). Without pulleys the distribution is found by Newton in explicit
unknowns (``_explicit``: end tensions, lengths and multipliers, no cable solve inside the
iteration) and checked against the cable model, one lane per pose and wrench; the lanes a
chunk's first few steps leave running are finished in groups
(``_newton.damped_newton_batch``), so a chunk does not wait for its slowest pose. With
pulleys the distribution is found by ``inverse_kinetostatics`` itself. Poses stream through
the package's host pipeline (``_pipeline``), so millions of poses run in bounded memory.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache, partial

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from jax.typing import ArrayLike

from .._pipeline import BATCH_AXIS, Pipeline, batch_mesh, check_mesh
from .._solution import Status
from ._equilibrium import default_equilibrium_tol
from ._explicit import checked_batch
from ._inverse import check_limits, inverse_kinetostatics, straight_tensions
from ._robot import CableRobot, rotation_matrix


@dataclasses.dataclass(frozen=True)
class Workspace:
    """Result of ``wrench_feasible_workspace``: NumPy arrays of one entry per pose.

    Attributes:
        feasible: True where the sagging-cable distribution is solved and within the limits
            for every wrench of the set (``status == OK``).
        margin: N, the smallest ``min(t - t_min, t_max - t)`` over cables and wrenches
            (negative outside the limits; see ``InverseSolution.margin``; for a pose
            decided where a cable would push, the margin at the iterate that decided it,
            which depends on the iteration's path).
        status: ``jaxcable.Status`` (int8): ``OK`` (feasible), ``OUT_OF_RANGE``
            (infeasible: for some wrench the closest distribution leaves the limits, or
            asks a cable to push; see ``InverseSolution.status``) or ``NOT_CONVERGED``
            (for some wrench the equations were not solved within ``max_steps``, with every
            asked-for tension positive: undecided, and not counted feasible).
        feasible_straight: the same verdict for straight massless cables (closed form with
            chord directions, tensions at the same limits).
        margin_straight: N, the straight-cable margin.
        max_tension: N, the largest sagging-cable tension over cables and wrenches (a
            tension map; from the last iterate where not converged).
        iterations: the most Newton steps of the pose's solves (accepted steps of
            ``inverse_kinetostatics`` with pulleys).
    """

    feasible: np.ndarray
    margin: np.ndarray
    status: np.ndarray
    feasible_straight: np.ndarray
    margin_straight: np.ndarray
    max_tension: np.ndarray
    iterations: np.ndarray


def _classify(t, wanted, norm, pushed, tol, t_min, t_max):
    """Margin and status of one explicit solve, as ``inverse_kinetostatics`` classifies its
    solution."""
    solved = norm <= tol
    margin = jnp.min(jnp.minimum(t - t_min, t_max - t))
    wanted_margin = jnp.min(jnp.minimum(wanted - t_min, t_max - wanted))
    margin = jnp.where(solved, margin, jnp.minimum(wanted_margin, margin))
    pushes = ~solved & (pushed | (jnp.min(wanted) <= 0))
    status = jnp.where(
        solved,
        jnp.where(margin >= 0, Status.OK, Status.OUT_OF_RANGE),
        jnp.where(pushes, Status.OUT_OF_RANGE, Status.NOT_CONVERGED),
    ).astype(jnp.int8)
    return margin, status


def _worst(margin, status, m_s, t_top, steps):
    """Per pose, over its wrenches (the last axis): the smallest margins, the worst status,
    the largest tension and the most steps."""
    worst = jnp.where(
        jnp.any(status == Status.NOT_CONVERGED, axis=-1),
        Status.NOT_CONVERGED,
        jnp.where(jnp.any(status == Status.OUT_OF_RANGE, axis=-1), Status.OUT_OF_RANGE, Status.OK),
    ).astype(jnp.int8)
    return (
        jnp.min(margin, axis=-1),
        worst,
        jnp.min(m_s, axis=-1),
        jnp.max(t_top, axis=-1),
        jnp.max(steps, axis=-1),
    )


def _straight_margin(t_s, t_min, t_max):
    m_s = jnp.min(jnp.minimum(t_s - t_min, t_max - t_s))
    return jnp.where(jnp.isfinite(m_s), m_s, -jnp.inf)


def _explicit_poses(robot, poses, wrenches, t_min, t_max, t_ref, max_steps, first_steps):
    """The workspace outputs of ``poses`` (n, 6) by ``_explicit.checked_batch``: one lane per
    pose and wrench, the lanes still running after ``first_steps`` finished in groups of
    ``1 / _GROUP_SHARE`` of the lanes."""
    n, k = poses.shape[0], wrenches.shape[0]
    tol = default_equilibrium_tol(poses.dtype)
    lane_poses = jnp.repeat(poses, k, axis=0)
    lane_wrenches = jnp.tile(wrenches, (n, 1))
    group = max(1, (n * k) // _GROUP_SHARE)
    _, t, wanted, norm, pushed, steps, t_s = checked_batch(
        robot, lane_poses, lane_wrenches, t_ref, tol, max_steps, first_steps, group
    )
    margin, status = jax.vmap(lambda *a: _classify(*a, tol, t_min, t_max))(t, wanted, norm, pushed)
    m_s = jax.vmap(lambda t: _straight_margin(t, t_min, t_max))(t_s)
    out = (margin, status, m_s, jnp.max(t, axis=-1), steps)
    return _worst(*(v.reshape(n, k) for v in out))


def _pulley_pose(robot, pose, wrenches, t_min, t_max, t_ref, max_steps):
    """The workspace outputs of one pose of a robot with pulleys, by
    ``inverse_kinetostatics`` per wrench."""

    def per_wrench(w):
        sol = inverse_kinetostatics(
            robot, pose, t_min, t_max, external=w, reference=t_ref, max_steps=max_steps
        )
        p, R = pose[:3], rotation_matrix(pose[3:])
        t_s = straight_tensions(robot, p, R, w, t_ref)[0]
        m_s = _straight_margin(t_s, t_min, t_max)
        return sol.margin, sol.status, m_s, jnp.max(sol.tensions), sol.iterations

    return _worst(*jax.vmap(per_wrench)(wrenches))


#: Per-pose outputs of the workspace kernel, in order.
_FIELDS = ("margin", "status", "margin_straight", "max_tension", "iterations")


#: Lanes still running after the first steps are finished in groups of 1/_GROUP_SHARE of
#: the chunk's lanes.
_GROUP_SHARE = 16


@lru_cache(maxsize=16)
def _program(treedef, max_steps: int, first_steps: int):
    """The pipeline's kernel builder for a robot of structure ``treedef`` (hashable by
    value through the cache: equal arguments give the same builder, hence one compilation
    per chunk width). Inputs: the robot's leaves, the wrench set and the three tension
    vectors (replicated), then the six pose columns (sharded)."""

    def build(mesh, scalar):
        n_rep = sum(scalar)

        def local(*args):
            *leaves, wrenches, lo, hi, ref = args[:n_rep]
            robot = jax.tree_util.tree_unflatten(treedef, leaves)
            poses = jnp.stack(args[n_rep:], axis=-1)
            if robot.pulleys is None:
                return _explicit_poses(robot, poses, wrenches, lo, hi, ref, max_steps, first_steps)
            one = partial(
                _pulley_pose,
                robot,
                wrenches=wrenches,
                t_min=lo,
                t_max=hi,
                t_ref=ref,
                max_steps=max_steps,
            )
            return jax.vmap(one)(poses)

        specs = tuple(PartitionSpec() if s else PartitionSpec(BATCH_AXIS) for s in scalar)
        sharded = jax.shard_map(
            local, mesh=mesh, in_specs=specs, out_specs=PartitionSpec(BATCH_AXIS), check_vma=False
        )
        return jax.jit(sharded, in_shardings=tuple(NamedSharding(mesh, p) for p in specs))

    return build


def _stream(mesh, treedef, max_steps, first_steps, replicated, poses, chunk, dtype):
    """The workspace kernel over ``poses`` through the host pipeline: a dict of NumPy arrays
    by ``_FIELDS``."""
    scalar = (True,) * len(replicated) + (False,) * 6
    pipeline = Pipeline(
        mesh, (), dtype, scalar, _FIELDS, chunk, program=_program(treedef, max_steps, first_steps)
    )
    columns = [*replicated, *(np.ascontiguousarray(poses[:, j]) for j in range(6))]
    out = {f: [] for f in _FIELDS}
    for _, *values in pipeline.run((None, c) for c in pipeline.chunks(columns, len(poses))):
        for f, v in zip(_FIELDS, values, strict=True):
            out[f].append(v)
    empty = {"status": np.int8, "iterations": np.int32}
    return {
        f: np.concatenate(v) if v else np.zeros((0,), empty.get(f, dtype)) for f, v in out.items()
    }


def wrench_feasible_workspace(
    robot: CableRobot,
    poses: ArrayLike,
    t_min: ArrayLike,
    t_max: ArrayLike,
    *,
    wrenches: ArrayLike | None = None,
    reference: ArrayLike | None = None,
    chunk: int | None = None,
    max_steps: int = 10,
    first_steps: int = 3,
    mesh: Mesh | None = None,
) -> Workspace:
    """Static (wrench-) feasibility of many poses with sagging cables, and with straight ones.

    For each pose and each wrench of ``wrenches`` (applied besides gravity, as the
    ``external`` of ``inverse_kinetostatics``), the exact tension distribution closest to
    ``reference`` (default centred between the limits) is computed with the Irvine model;
    the pose is feasible where every one of them is solved and lies in ``[t_min, t_max]``.
    The straight-cable verdict uses the closed form with chord directions. This is the
    closed-form criterion: a pose it rejects may hold another, less centred, feasible
    distribution.

    Without pulleys, each distribution is found by damped Newton on the equations of
    ``inverse_kinetostatics`` written in explicit unknowns (each cable's end tension at the
    platform and unstrained length, eq. (15.1) as its two equations, and the multipliers),
    from the same first guess; the result counts as solved only where the scaled residual
    of ``inverse_kinetostatics``'s equations, with the forces of ``cable_forces`` for the
    found lengths, meets the forward solver's tolerance (``default_equilibrium_tol``). An
    iterate after the start at which the closest distribution asks a cable for a tension
    <= 0 decides the pose ``OUT_OF_RANGE``, as in ``inverse_kinetostatics``. Under
    ``vmap`` a loop runs until its slowest lane is done, so every pose and wrench of a
    chunk first gets ``first_steps`` Newton steps, and the few still running are then
    continued (from where they are, not from the start) in groups of a sixteenth of the
    chunk, up to ``max_steps``: the same iterates as one loop of ``max_steps``, in one
    compiled program. With pulleys, ``inverse_kinetostatics`` itself is called per pose.

    Poses stream from host memory through the package's one host pipeline
    (``jaxcable._pipeline``): chunks of at most ``chunk`` poses, the last one padded by
    repeating its last pose, sharded over ``mesh``'s devices, the next chunk launched
    before the previous one's results are copied back. A pose's verdict does not depend on
    the chunk around it.

    Arguments:
        robot: the ``CableRobot``.
        poses: (n, 6) poses (position m, rotation vector rad); any n (millions: they are
            processed ``chunk`` at a time, a handful of compiled widths).
        t_min, t_max: (m,) or scalar tension limits at the platform, N.
        wrenches: (k, 6) wrench set, force (N) and moment about the platform origin (N m),
            all of which must be feasible; default one zero wrench (gravity only).
        reference: (m,) or scalar reference tensions (default ``(t_min + t_max) / 2``).
        chunk: most poses per compiled call (default 2048, or 512 for robots with
            pulleys, whose per-pose solve nests loops; see the changelog's known problems).
        max_steps: most Newton steps of each distribution's solve (model evaluations of
            ``inverse_kinetostatics`` with pulleys); a pose whose solve needs more is
            ``NOT_CONVERGED``, not feasible.
        first_steps: Newton steps every pose and wrench of a chunk gets before the ones
            still running are gathered into groups and continued to ``max_steps`` (default
            3; ``first_steps >= max_steps``: one loop over the whole chunk). Changes the
            cost, not the answers. Robots without pulleys.
        mesh: 1-D ``"batch"`` mesh of this process's devices (default all of them,
            ``jaxcable._pipeline.batch_mesh()``).

    Returns:
        ``Workspace`` of NumPy arrays, one entry per pose.

    Examples:
        Three poses of the building robot, the last one near a corner of its frame where
        the closest distribution leaves the limits:

        >>> import jax; jax.config.update("jax_enable_x64", True)
        >>> import numpy as np
        >>> import jaxcable
        >>> from jaxcable import cdpr
        >>> robot = cdpr.examples.building_robot()
        >>> poses = np.array([[0, 0, 8, 0, 0, 0], [5, 3, 6, 0, 0, 0], [16, 12, 6, 0, 0, 0.0]])
        >>> ws = cdpr.wrench_feasible_workspace(robot, poses, 200.0, 5000.0, chunk=4)
        >>> ws.feasible, ws.feasible_straight
        (array([ True,  True, False]), array([ True,  True, False]))
        >>> [jaxcable.Status(int(s)).word for s in ws.status]
        ['ok', 'ok', 'out_of_range']
    """
    if chunk is None:
        chunk = 2048 if robot.pulleys is None else 512
    if not (isinstance(chunk, int) and chunk >= 1):
        raise ValueError(f"wrench_feasible_workspace: chunk must be a positive int, got {chunk!r}")
    if first_steps is None:
        first_steps = max_steps
    for name, value in (("max_steps", max_steps), ("first_steps", first_steps)):
        if not (isinstance(value, int) and value >= 1):
            raise ValueError(f"{name} must be a positive int, got {value!r}")
    check_limits(robot, t_min, t_max)
    poses = np.asarray(poses, dtype=np.result_type(float, np.asarray(robot.anchors).dtype))
    if poses.ndim != 2 or poses.shape[1] != 6:
        raise ValueError(
            f"wrench_feasible_workspace: poses must have shape (n, 6), got {poses.shape}"
        )
    dtype = poses.dtype
    if wrenches is None:
        wrenches = np.zeros((1, 6), dtype)
    wrenches = np.asarray(wrenches, dtype)
    if wrenches.ndim != 2 or wrenches.shape[1] != 6:
        raise ValueError(
            f"wrench_feasible_workspace: wrenches must have shape (k, 6), got {wrenches.shape}"
        )
    m = robot.num_cables
    lo = np.broadcast_to(np.asarray(t_min, dtype), (m,))
    hi = np.broadcast_to(np.asarray(t_max, dtype), (m,))
    if reference is None:
        ref = 0.5 * (lo + hi)
    else:
        ref = np.broadcast_to(np.asarray(reference, dtype), (m,))
    if mesh is None:
        mesh = batch_mesh()
    check_mesh("wrench_feasible_workspace", mesh)
    leaves, treedef = jax.tree_util.tree_flatten(robot)
    replicated = [np.asarray(v, dtype) for v in (*leaves, wrenches, lo, hi, ref)]
    first = min(first_steps, max_steps)
    res = _stream(mesh, treedef, max_steps, first, replicated, poses, chunk, dtype)
    status = res["status"].astype(np.int8)
    return Workspace(
        feasible=status == Status.OK,
        margin=res["margin"],
        status=status,
        feasible_straight=res["margin_straight"] >= 0,
        margin_straight=res["margin_straight"],
        max_tension=res["max_tension"],
        iterations=res["iterations"].astype(np.int32),
    )
