"""The damped Newton loop of the cable-robot solvers (forward equilibrium, inverse kinetostatics).

One ``lax.while_loop`` with a single evaluation site: each pass evaluates the residual and its
Jacobian at the trial point ``z + alpha step``; if the residual norm dropped (Armijo,
``c = 1e-4``) the trial is accepted and the next Newton step ``-J^-1 r``, scaled by the
caller's ``cap``, is taken from it with ``alpha = 1``; otherwise ``alpha`` is halved, at most
``HALVINGS - 1`` times. The first pass evaluates ``z0`` (the norm starts at inf). A lane stops
when the norm meets ``tol``, when its count reaches ``max_count``, when the line search is
exhausted or a step is not finite (``stalled``), or when the caller's ``stop`` says the lane
is decided (at an accepted iterate after the start). The loop has no derivative of its own:
callers wrap it in ``jaxcable._implicit.implicit_root``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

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


def damped_newton(
    evaluate: Callable[[jax.Array], tuple[jax.Array, jax.Array, Any]],
    z0: jax.Array,
    *,
    tol: float,
    max_count: int,
    count: str,
    cap: Callable[[jax.Array], jax.Array],
    stop: Callable[[jax.Array, jax.Array, Any], jax.Array] | None = None,
) -> NewtonState:
    """Damped Newton from ``z0`` on ``evaluate(z) -> (r, dr/dz, aux)`` (1-D ``r`` and ``z``
    of one length, dimensionless ``r``; ``aux`` anything the caller's ``stop`` reads).

    Arguments:
        evaluate: residual, Jacobian and the caller's ``aux`` at a point.
        z0: starting point.
        tol: stop when ``|r| <= tol``.
        max_count: most ``count``s: ``"steps"`` (accepted Newton steps) or ``"passes"``
            (evaluations, line-search trials included: a bound on the cost under ``vmap``).
        cap: factor (<= 1) applied to a fresh Newton step, from the step itself.
        stop: optional ``stop(z, r, aux) -> bool`` at each accepted iterate after the start
            (``z0`` is only a guess): True ends the lane
            (the caller classifies it afterwards from ``stopped``).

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
    if count not in ("steps", "passes"):
        raise ValueError(f"count must be 'steps' or 'passes', got {count!r}")
    dtype = z0.dtype
    min_alpha = 0.5 ** (HALVINGS - 1)

    def cond(s):
        n = s.steps if count == "steps" else s.passes
        return (s.norm > tol) & (n < max_count) & ~s.stalled & ~s.stopped

    def body(s):
        trial = s.z + s.alpha * s.step
        r, J, aux = evaluate(trial)
        norm = jnp.sqrt(r @ r)
        norm = jnp.where(jnp.isfinite(norm), norm, jnp.inf)
        accept = norm <= (1.0 - 1e-4 * s.alpha) * s.norm
        step = -jnp.linalg.solve(J, r)
        finite = jnp.all(jnp.isfinite(step))
        step = jnp.where(finite, step, 0.0)
        first = jnp.isinf(s.norm)
        stopped = s.stopped
        if stop is not None:
            stopped = accept & ~first & stop(trial, r, aux)
        return NewtonState(
            z=jnp.where(accept, trial, s.z),
            r=jnp.where(accept, r, s.r),
            norm=jnp.where(accept, norm, s.norm),
            step=jnp.where(accept, step * cap(step), s.step),
            alpha=jnp.where(accept, 1.0, 0.5 * s.alpha).astype(dtype),
            steps=s.steps + (accept & ~first).astype(jnp.int32),
            passes=s.passes + 1,
            stalled=(~accept & (s.alpha <= min_alpha)) | (accept & ~finite),
            stopped=stopped,
        )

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


def solve_small(M, b):
    """``M^-1 b`` for one small square ``M`` by Gauss-Jordan elimination with partial
    pivoting, unrolled, rows picked and swapped by masks rather than by index (under
    ``vmap`` this stays vector arithmetic across the batch, where a batched LAPACK call
    factors one small matrix at a time and indexed updates become scatters)."""
    n = M.shape[0]
    A = jnp.concatenate([M, b[:, None]], axis=1)
    rows = jnp.arange(n)
    for k in range(n):
        col = jnp.where(rows >= k, jnp.abs(A[:, k]), -1.0)
        pick = rows == jnp.argmax(col)
        here = rows == k
        pivot_row = jnp.sum(jnp.where(pick[:, None], A, 0.0), axis=0)
        # Swap rows k and p (k's row goes to p), then eliminate column k elsewhere.
        A = jnp.where(pick[:, None], A[k][None, :], A)
        pivot_row = pivot_row / pivot_row[k]
        factor = jnp.where(here, 0.0, A[:, k])
        A = A - factor[:, None] * pivot_row[None, :]
        A = jnp.where(here[:, None], pivot_row[None, :], A)
    return A[:, n]
