"""The damped Newton loop of the cable-robot solvers (forward equilibrium, inverse kinetostatics,
the workspace's explicit inverse).

One ``lax.while_loop`` with a single evaluation site: each pass evaluates the residual and its
Newton step at the trial point ``z + alpha step``. With the line search (the default), if the
residual norm dropped (Armijo, ``c = 1e-4``) the trial is accepted and the next Newton step
``-J^-1 r``, scaled by the caller's ``cap``, is taken from it with ``alpha = 1``; otherwise
``alpha`` is halved, at most ``HALVINGS - 1`` times. Without it every trial is accepted (the
caller's step already keeps the iterate in its domain). The first pass evaluates ``z0`` (the
norm starts at inf). A lane stops when the norm meets ``tol``, when its count reaches
``max_count``, when the line search is exhausted or a step is not finite (``stalled``), or when
the caller's ``stop`` says the lane is decided (at an accepted iterate after the start).
``damped_newton_batch`` runs a batch of lanes with the slow ones gathered into groups. The
loop has no derivative of its own: callers wrap it in ``robot_root`` (the package's
``_implicit.implicit_root``, compiled for eager calls).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from .._fast import lean_jit
from .._implicit import dense_solve, implicit_root

#: Line-search trials: step lengths 1, 1/2, ..., 1/2048.
HALVINGS = 12


class NewtonState(NamedTuple):
    """Carry of ``damped_newton`` (and its result)."""

    z: jax.Array  # accepted iterate
    r: jax.Array  # residual there
    norm: jax.Array  # its norm (inf before the first evaluation)
    step: jax.Array  # capped Newton step from z
    alpha: jax.Array  # current step length on the line
    steps: jax.Array  # accepted Newton steps (int32)
    passes: jax.Array  # evaluations (int32)
    stalled: jax.Array  # line search exhausted, or a non-finite step
    stopped: jax.Array  # the caller's ``stop`` decided the lane


def robot_root(residual: Callable) -> Callable:
    """Decorator of a robot's root ``loop(theta, opts)``: its derivatives from
    ``implicit_root(residual, dense_solve)``, and the root compiled with ``_fast.lean_jit``,
    ``opts`` (hashable) static. Compiled, since the loop's closures are new on every call
    and an eager ``while_loop`` would be traced and compiled again for each call; with the
    lean emitters, as a robot's program is always small (one pose, a few cables)."""
    rule = implicit_root(residual, dense_solve)
    return lambda loop: lean_jit(rule(loop), static_argnums=(1,))


def _check_count(count):
    if count not in ("steps", "passes"):
        raise ValueError(f"count must be 'steps' or 'passes', got {count!r}")


def running(s: NewtonState, tol: float, max_count: int, count: str) -> jax.Array:
    """True where ``damped_newton`` with these settings would take another pass from ``s``."""
    n = s.steps if count == "steps" else s.passes
    return (s.norm > tol) & (n < max_count) & ~s.stalled & ~s.stopped


def damped_newton(
    evaluate: Callable[[jax.Array], tuple[jax.Array, jax.Array, Any]],
    z0: jax.Array,
    *,
    tol: float,
    max_count: int,
    count: str,
    cap: Callable[[jax.Array], jax.Array] | None = None,
    stop: Callable[[jax.Array, jax.Array, Any], jax.Array] | None = None,
    line_search: bool = True,
    jacobian: bool = True,
) -> NewtonState:
    """Damped Newton from ``z0`` on ``evaluate(z) -> (r, dr/dz, aux)`` (1-D ``r`` and ``z``
    of one length, dimensionless ``r``; ``aux`` anything the caller's ``stop`` reads), or
    on ``evaluate(z) -> (r, step, aux)`` with ``jacobian=False``.

    Arguments:
        evaluate: residual, Jacobian and the caller's ``aux`` at a point.
        z0: starting point.
        tol: stop when ``|r| <= tol``.
        max_count: most ``count``s: ``"steps"`` (accepted Newton steps) or ``"passes"``
            (evaluations, line-search trials included: a bound on the cost under ``vmap``).
        cap: optional factor (<= 1) applied to a fresh Newton step, from the step itself
            (default 1).
        stop: optional ``stop(z, r, aux) -> bool`` at each accepted iterate after the start
            (``z0`` is only a guess): True ends the lane
            (the caller classifies it afterwards from ``stopped``).
        line_search: halve a step until the norm drops (Armijo); False: accept every
            trial (the caller's steps must keep the iterate where ``evaluate`` is defined).
        jacobian: ``evaluate``'s second output is ``dr/dz``; False: it is the Newton step
            itself (e.g. from a block elimination).

    Returns:
        The final ``NewtonState``.

    Examples:
        The root of ``z^2 - 2``:

        >>> import jax, jax.numpy as jnp
        >>> from jaxcable.cdpr._newton import damped_newton
        >>> ev = lambda z: (z * z - 2.0, jnp.diag(2.0 * z), None)
        >>> s = damped_newton(ev, jnp.array([1.0]), tol=1e-6, max_count=20, count="steps",
        ...                   cap=lambda step: 1.0)
        >>> print(f"{float(s.z[0]):.6f}")
        1.414214
    """
    _check_count(count)
    dtype = z0.dtype
    options = dict(cap=cap, stop=stop, line_search=line_search, jacobian=jacobian)

    def cond(s):
        return running(s, tol, max_count, count)

    def body(s):
        return newton_pass(evaluate, s, **options)

    init = NewtonState(
        z=z0,
        r=jnp.zeros_like(z0),
        norm=jnp.asarray(jnp.inf, dtype),
        step=jnp.zeros_like(z0),
        alpha=jnp.asarray(1.0, dtype),
        steps=jnp.zeros((), jnp.int32),
        passes=jnp.zeros((), jnp.int32),
        stalled=jnp.zeros((), bool),
        stopped=jnp.zeros((), bool),
    )
    return jax.lax.while_loop(cond, body, init)


def newton_pass(
    evaluate, s: NewtonState, *, cap=None, stop=None, line_search=True, jacobian=True
) -> NewtonState:
    """One pass of ``damped_newton``'s loop from ``s`` (see there): evaluate the trial
    point, accept it or halve the step, and take the next capped Newton step."""
    dtype = s.z.dtype
    min_alpha = 0.5 ** (HALVINGS - 1)
    trial = s.z + s.alpha * s.step
    r, J, aux = evaluate(trial)
    norm = jnp.sqrt(r @ r)
    norm = jnp.where(jnp.isfinite(norm), norm, jnp.inf)
    if line_search:
        accept = norm <= (1.0 - 1e-4 * s.alpha) * s.norm
    else:
        accept = jnp.ones((), bool)
    step = -jnp.linalg.solve(J, r) if jacobian else J
    finite = jnp.all(jnp.isfinite(step))
    step = jnp.where(finite, step, 0.0)
    if cap is not None:
        step = step * cap(step)
    first = jnp.isinf(s.norm)
    stopped = s.stopped
    if stop is not None:
        stopped = accept & ~first & stop(trial, r, aux)
    return NewtonState(
        z=jnp.where(accept, trial, s.z),
        r=jnp.where(accept, r, s.r),
        norm=jnp.where(accept, norm, s.norm),
        step=jnp.where(accept, step, s.step),
        alpha=jnp.where(accept, 1.0, 0.5 * s.alpha).astype(dtype),
        steps=s.steps + (accept & ~first).astype(jnp.int32),
        passes=s.passes + 1,
        stalled=(~accept & (s.alpha <= min_alpha)) | (accept & ~finite),
        stopped=stopped,
    )


def damped_newton_batch(
    evaluate: Callable[[Any, jax.Array], tuple[jax.Array, jax.Array, Any]],
    data: Any,
    z0: jax.Array,
    *,
    first: int,
    group: int,
    tol: float,
    max_count: int,
    count: str,
    **options: Any,
) -> NewtonState:
    """``damped_newton`` on every lane of a batch, the slow lanes gathered into groups.

    Lane ``k`` solves ``evaluate(data_k, z) -> (r, J or step, aux)`` from ``z0[k]`` (``data``
    a pytree of arrays with the lanes on their leading axis). Under ``vmap`` a loop runs
    until its slowest lane is done, so all lanes first get at most ``first`` counts; the
    lanes still running are then continued, ``group`` at a time (gathered, largest residual
    first, iterated up to ``max_count`` by single passes of one flat loop, with no loop
    inside another, scattered back), until none is left. Each lane's
    iterates are those of ``damped_newton`` with ``max_count`` alone; ``options`` are its
    other keywords.

    Returns:
        The final ``NewtonState`` of every lane (leading axis the lanes).

    Examples:
        Square roots, ``z^2 / a - 1 = 0``: every lane needs more than three passes
        (line-search trials included) and is finished in a group of one, with the
        iterates of a lone ``damped_newton``:

        >>> import jax, jax.numpy as jnp
        >>> from jaxcable.cdpr._newton import damped_newton, damped_newton_batch
        >>> ev = lambda a, z: (z * z / a - 1.0, jnp.diag(2.0 * z / a), None)
        >>> a = jnp.array([[2.0], [3.0], [1e6]])
        >>> kw = dict(tol=1e-6, max_count=30, count="passes")
        >>> s = damped_newton_batch(ev, a, jnp.ones((3, 1)), first=3, group=1, **kw)
        >>> [round(float(v), 4) for v in s.z[:, 0]], [int(k) for k in s.passes]
        ([1.4142, 1.7321, 1000.0], [5, 5, 13])
        >>> int(damped_newton(lambda z: ev(a[2], z), jnp.ones(1), **kw).passes)
        13
    """
    _check_count(count)
    n = z0.shape[0]
    group = max(1, min(group, n))
    kw = dict(tol=tol, count=count, **options)

    def lane(d, z):
        return damped_newton(partial(evaluate, d), z, max_count=min(first, max_count), **kw)

    s = jax.vmap(lane)(data, z0)
    if first >= max_count:
        return s
    going = running(s, tol, max_count, count)
    # Running lanes first, largest residual first: the slowest lanes tend to share groups.
    order = jnp.argsort(jnp.where(going, -s.norm, jnp.inf), stable=True)
    groups = (jnp.sum(going) + group - 1) // group

    def take(tree, idx):
        return jax.tree_util.tree_map(lambda x: x[idx], tree)

    def load(g, s):
        # The last group may start earlier (a slice stays in bounds): those lanes are done.
        idx = jax.lax.dynamic_slice(order, (jnp.minimum(g, groups - 1) * group,), (group,))
        return idx, take(data, idx), take(s, idx)

    def one_pass(d, b):
        go = running(b, tol, max_count, count)
        after = newton_pass(partial(evaluate, d), b, **options)
        return jax.tree_util.tree_map(lambda x, y: jnp.where(go, x, y), after, b)

    # One flat loop of single passes over the current group (no loop inside a loop); a
    # finished group is scattered back and the next one gathered.
    def cond(c):
        return c[0] < groups

    def body(c):
        g, idx, d, b, s = c
        b = jax.vmap(one_pass)(d, b)

        def swap(c):
            g, idx, d, b, s = c
            s = jax.tree_util.tree_map(lambda x, y: x.at[idx].set(y), s, b)
            return (g + 1, *load(g + 1, s), s)

        done = ~jnp.any(running(b, tol, max_count, count))
        return jax.lax.cond(done, swap, lambda c: c, (g, idx, d, b, s))

    g0 = jnp.zeros((), groups.dtype)
    return jax.lax.while_loop(cond, body, (g0, *load(g0, s), s))[-1]
