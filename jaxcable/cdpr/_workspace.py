"""Wrench-feasible workspace with sagging cables, and the straight-cable one beside it.

A pose is feasible for a wrench when ``inverse_kinetostatics`` finds the exact (sagging cable)
tension distribution closest to the reference and it lies within ``[t_min, t_max]``; it is
feasible for a wrench set when it is feasible for every wrench of the set. The straight-cable
verdict at the same pose uses the closed form with chord directions (Pott's closed-form
tension distribution). Poses are processed in chunks of one compiled shape, so millions of
poses run in bounded memory.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .._solution import Status
from ._inverse import check_limits, inverse_kinetostatics, straight_tensions
from ._robot import CableRobot, rotation_matrix


@dataclasses.dataclass(frozen=True)
class Workspace:
    """Result of ``wrench_feasible_workspace``: NumPy arrays of one entry per pose.

    Attributes:
        feasible: True where the sagging-cable distribution is solved and within the limits
            for every wrench of the set (``status == OK``).
        margin: N, the smallest ``min(t - t_min, t_max - t)`` over cables and wrenches
            (negative outside the limits; see ``InverseSolution.margin``).
        status: ``jaxcable.Status`` (int8): ``OK``, ``OUT_OF_RANGE`` (solved, some
            tension outside the limits for some wrench) or ``NOT_CONVERGED`` (for some
            wrench the equations were not solved; such a pose is not feasible).
        feasible_straight: the same verdict for straight massless cables (closed form with
            chord directions, tensions at the same limits).
        margin_straight: N, the straight-cable margin.
        max_tension: N, the largest sagging-cable tension over cables and wrenches (a
            tension map; from the last iterate where not converged).
    """

    feasible: np.ndarray
    margin: np.ndarray
    status: np.ndarray
    feasible_straight: np.ndarray
    margin_straight: np.ndarray
    max_tension: np.ndarray


def _one_pose(robot, pose, wrenches, t_min, t_max, t_ref, max_steps):
    def per_wrench(w):
        sol = inverse_kinetostatics(
            robot, pose, t_min, t_max, external=w, reference=t_ref, max_steps=max_steps
        )
        p, R = pose[:3], rotation_matrix(pose[3:])
        t_s = straight_tensions(robot, p, R, w, t_ref)[0]
        m_s = jnp.min(jnp.minimum(t_s - t_min, t_max - t_s))
        m_s = jnp.where(jnp.isfinite(m_s), m_s, -jnp.inf)
        return sol.margin, sol.status, m_s, jnp.max(sol.tensions)

    margin, status, m_s, t_max = jax.vmap(per_wrench)(wrenches)
    worst = jnp.where(
        jnp.any(status == Status.NOT_CONVERGED),
        Status.NOT_CONVERGED,
        jnp.where(jnp.any(status == Status.OUT_OF_RANGE), Status.OUT_OF_RANGE, Status.OK),
    ).astype(jnp.int8)
    return jnp.min(margin), worst, jnp.min(m_s), jnp.max(t_max)


def _chunk_fn(max_steps):
    """The compiled per-chunk function for ``max_steps`` (cached in ``_CHUNK_FNS``)."""

    def run(robot, poses, wrenches, t_min, t_max, t_ref):
        return jax.vmap(lambda p: _one_pose(robot, p, wrenches, t_min, t_max, t_ref, max_steps))(
            poses
        )

    return jax.jit(run)


_CHUNK_FNS: dict = {}


def wrench_feasible_workspace(
    robot: CableRobot,
    poses: ArrayLike,
    t_min: ArrayLike,
    t_max: ArrayLike,
    *,
    wrenches: ArrayLike | None = None,
    reference: ArrayLike | None = None,
    chunk: int = 4096,
    max_steps: int = 10,
) -> Workspace:
    """Static (wrench-) feasibility of many poses with sagging cables, and with straight ones.

    For each pose and each wrench of ``wrenches`` (applied besides gravity, as the
    ``external`` of ``inverse_kinetostatics``), the exact tension distribution closest to
    ``reference`` (default centred between the limits) is computed with the Irvine model;
    the pose is feasible where every one of them is solved and lies in ``[t_min, t_max]``.
    The straight-cable verdict uses the closed form with chord directions. This is the
    closed-form criterion: a pose it rejects may hold another, less centred, feasible
    distribution.

    Arguments:
        robot: the ``CableRobot``.
        poses: (n, 6) poses (position m, rotation vector rad); any n (millions: they are
            processed ``chunk`` at a time, the last chunk padded, one compilation).
        t_min, t_max: (m,) or scalar tension limits at the platform, N.
        wrenches: (k, 6) wrench set, force (N) and moment about the platform origin (N m),
            all of which must be feasible; default one zero wrench (gravity only).
        reference: (m,) or scalar reference tensions (default ``(t_min + t_max) / 2``).
        chunk: poses per compiled call.
        max_steps: most model evaluations of each inverse solve (see
            ``inverse_kinetostatics``); a pose whose solve needs more is not feasible.

    Returns:
        ``Workspace`` of NumPy arrays, one entry per pose.

    Examples:
        Three poses of the building robot, the last one near a corner of its frame where
        the closest distribution leaves the limits:

        >>> import jax; jax.config.update("jax_enable_x64", True)
        >>> import numpy as np
        >>> from jaxcable import cdpr
        >>> robot = cdpr.examples.building_robot()
        >>> poses = np.array([[0, 0, 8, 0, 0, 0], [5, 3, 6, 0, 0, 0], [16, 12, 6, 0, 0, 0.0]])
        >>> ws = cdpr.wrench_feasible_workspace(robot, poses, 200.0, 5000.0, chunk=4)
        >>> ws.feasible, ws.feasible_straight
        (array([ True,  True, False]), array([ True,  True, False]))
    """
    if not (isinstance(chunk, int) and chunk >= 1):
        raise ValueError(f"wrench_feasible_workspace: chunk must be a positive int, got {chunk!r}")
    check_limits(robot, t_min, t_max)
    poses = np.asarray(poses, dtype=np.result_type(float, np.asarray(robot.anchors).dtype))
    if poses.ndim != 2 or poses.shape[1] != 6:
        raise ValueError(
            f"wrench_feasible_workspace: poses must have shape (n, 6), got {poses.shape}"
        )
    dtype = poses.dtype
    if wrenches is None:
        wrenches = np.zeros((1, 6), dtype)
    wrenches = jnp.asarray(wrenches, dtype)
    if wrenches.ndim != 2 or wrenches.shape[1] != 6:
        raise ValueError(
            f"wrench_feasible_workspace: wrenches must have shape (k, 6), got {wrenches.shape}"
        )
    m = robot.num_cables
    lo = jnp.broadcast_to(jnp.asarray(t_min, dtype), (m,))
    hi = jnp.broadcast_to(jnp.asarray(t_max, dtype), (m,))
    ref = (
        0.5 * (lo + hi)
        if reference is None
        else jnp.broadcast_to(jnp.asarray(reference, dtype), (m,))
    )
    fn = _CHUNK_FNS.setdefault(max_steps, _chunk_fn(max_steps))
    n = len(poses)
    size = min(chunk, max(n, 1))
    rows = -(-n // size)
    padded = np.empty((rows * size, 6), dtype)
    padded[:n] = poses
    padded[n:] = poses[0] if n else 0.0
    out = [[], [], [], []]
    for k in range(rows):
        res = fn(robot, jnp.asarray(padded[k * size : (k + 1) * size]), wrenches, lo, hi, ref)
        for acc, a in zip(out, res, strict=True):
            acc.append(a)
    margin, status, m_s, t_top = (np.concatenate([np.asarray(a) for a in acc])[:n] for acc in out)
    return Workspace(
        feasible=status == Status.OK,
        margin=margin,
        status=status,
        feasible_straight=m_s >= 0,
        margin_straight=m_s,
        max_tension=t_top,
    )
