"""The implicit-function derivative, one rule for every root of the package.

A root ``y(theta)`` of ``R(y, theta) = 0`` found by an iteration has the derivative
``dR/dy . dy = -dR/dtheta . dtheta`` (implicit function theorem). ``implicit_root`` makes a
root function a ``custom_jvp`` whose rule solves that linear system with ``y`` from the
root function itself, so that differentiating the rule again goes through the same rule:
forward, reverse and higher-order derivatives never see the loop. The linear step is a
parameter: ``divide`` for elementwise scalar roots (psi of (15.8), lengths), ``dense_solve``
for a vector root (the platform equilibrium of ``jaxcable.cdpr``).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

#: ``linear_solve(residual_of_y, y, rhs)``: ``dy`` with ``dR/dy . dy = rhs`` at ``y``.
LinearSolve = Callable[[Callable[[jax.Array], jax.Array], jax.Array, jax.Array], jax.Array]


def divide(residual_of_y, y, rhs):
    """The elementwise scalar step ``rhs / (dR/dy)``; 0 where ``dR/dy`` is 0 or not finite
    (a lane without a root there: its tangent is meaningless, and kept finite)."""
    _, r_y = jax.jvp(residual_of_y, (y,), (jnp.ones_like(y),))
    ok = jnp.isfinite(r_y) & (r_y != 0)
    return jnp.where(ok, rhs / jnp.where(ok, r_y, 1.0), 0.0)


def dense_solve(residual_of_y, y, rhs):
    """The step for a vector root: ``J^-1 rhs`` with the Jacobian ``J = dR/dy`` by forward
    mode (a dense LU solve; ``y`` and ``R`` are 1-D of one length)."""
    J = jax.jacfwd(residual_of_y)(y)
    return jnp.linalg.solve(J, rhs)


def _zero_tangent(value):
    value = jnp.asarray(value)
    if jnp.issubdtype(value.dtype, jnp.inexact):
        return jnp.zeros_like(value)
    return np.zeros(value.shape, jax.dtypes.float0)


def implicit_root(
    residual: Callable[[jax.Array, Any, Any], jax.Array], linear_solve: LinearSolve = divide
):
    """Decorator: give a root function ``root(theta, opts) -> (y, *info)`` the derivative
    of the implicit function ``residual(y, theta, opts) = 0``.

    ``theta`` is a pytree of arrays (differentiated), ``opts`` static (hashable; the
    ``custom_jvp``'s non-differentiable argument). ``y`` is the first output; ``info``
    (iteration counts, statuses, residual norms...) gets zero tangents. The rule is
    ``dy = linear_solve(lambda v: residual(v, theta, opts), y, -dR/dtheta . dtheta)``.

    Examples:
        The square root by bisection-free Newton, differentiated without seeing the loop:

        >>> import jax, jax.numpy as jnp
        >>> from jaxcable._implicit import implicit_root
        >>> def res(y, a, opts):
        ...     return y * y - a
        >>> @implicit_root(res)
        ... def root(a, opts):
        ...     y = jax.lax.fori_loop(0, 30, lambda i, y: 0.5 * (y + a / y), jnp.ones_like(a))
        ...     return y, jnp.int32(30)
        >>> print(f"{float(jax.grad(lambda a: root(a, None)[0])(4.0)):.6f}")
        0.250000
    """

    def wrap(loop):
        @partial(jax.custom_jvp, nondiff_argnums=(1,))
        def root(theta, opts):
            return loop(theta, opts)

        @root.defjvp
        def _jvp(opts, primals, tangents):
            (theta,), (dtheta,) = primals, tangents
            y, *info = root(theta, opts)
            _, r_theta = jax.jvp(lambda th: residual(y, th, opts), (theta,), (dtheta,))
            dy = linear_solve(lambda v: residual(v, theta, opts), y, -r_theta)
            return (y, *info), (dy, *(_zero_tangent(a) for a in info))

        # The loop's name, not "root": it names the compiled program (and its stored copy).
        for attr in ("__module__", "__name__", "__qualname__", "__doc__"):
            setattr(root, attr, getattr(loop, attr))
        return root

    return wrap
