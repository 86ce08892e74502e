"""The psi problem: the root of eq. (15.8), from its guess, residual and the engine.

``root_psi`` runs, per cable, the robust loop (``robust_guess``/``narrowed_guess`` and
``residual_with_scale`` through ``_engine.bracketed_root``) or the chapter's Algorithm 1
as printed, over chunks of the batch (``_lanes.in_chunks``); its derivative is the
implicit rule of ``_implicit.implicit_root`` on ``residual``, so autodiff never sees a
``while_loop``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._engine import DIRECT, DIRECT_SECANT, Evaluation, bracketed_root, default_tol
from ._fast import kernels
from ._guess import chapter_guesses, narrowed_guess
from ._implicit import implicit_root
from ._lanes import in_chunks
from ._model import residual, residual_with_scale
from ._options import Options
from ._solution import Status


def _chapter_f(psi, x_m, z_m, eps):
    """Eq. (15.8) exactly as printed, for the literal transcription of Algorithm 1."""
    sh = jnp.sinh(psi)
    coth = jnp.cosh(psi) / jnp.where(psi == 0, 1.0, sh)
    z_term = jnp.where(psi == 0, 0.0, z_m / (eps * coth + 1.0))
    return (x_m * sh / (eps + psi)) ** 2 + z_term**2 - 1.0


def _with_slope(fn, psi, *params):
    return jax.jvp(lambda p: fn(p, *params), (psi,), (jnp.ones_like(psi),))


def _robust_loop(x_m, z_m, eps, rm1, opts: Options):
    tol = opts.tol if opts.tol is not None else default_tol(x_m.dtype)
    noise = 8.0 * float(np.finfo(x_m.dtype).eps)
    ops = kernels(opts.fast)

    def evaluate(psi, params, order):
        G, scale, *derivatives = ops.stored(
            *residual_with_scale(psi, *params, order=order, ops=ops)
        )
        dG, ddG = (*derivatives, None, None)[:2]
        return Evaluation(G, dG, G > 0, jnp.abs(G) <= noise * scale, ddG)

    psi0 = ops.stored(narrowed_guess(x_m, z_m, eps, rm1, opts.basis, ops))
    return bracketed_root(
        evaluate,
        psi0,
        (x_m, z_m, eps, rm1),
        tol=tol,
        max_iter=opts.max_iter,
        policy=DIRECT_SECANT if opts.method == "secant" else DIRECT,
    )


class _ChapterState(NamedTuple):
    psi: jax.Array
    F: jax.Array
    slope: jax.Array  # dF/dpsi (Newton) or F at the previous point (secant)
    psi_prev: jax.Array
    iterations: jax.Array
    done: jax.Array


def _chapter_loop(x_m, z_m, eps, rm1, opts: Options):
    """Algorithm 1 as printed (Sect. 15.5): no bracket, absolute tolerance."""
    dtype = x_m.dtype
    tol = opts.tol if opts.tol is not None else default_tol(dtype, "chapter")
    psi0, psi1 = chapter_guesses(x_m, z_m, eps, opts.basis, kernels(opts.fast))
    params = (x_m, z_m, eps)
    newton = opts.method == "newton"
    if newton:
        F1, slope = _with_slope(_chapter_f, psi1, *params)
    else:
        F1, slope = _chapter_f(psi1, *params), _chapter_f(psi0, *params)
    zero = jnp.zeros(psi0.shape, jnp.int32)
    state = _ChapterState(psi1, F1, slope, psi0, zero, jnp.zeros(psi0.shape, bool))

    def cond(s):
        return jnp.any(~s.done & (s.iterations < opts.max_iter))

    def body(s):
        active = ~s.done & (s.iterations < opts.max_iter)
        denom = s.slope if newton else (s.F - s.slope) / (s.psi - s.psi_prev)
        new = s.psi - s.F / denom
        done = jnp.abs(new - s.psi) < tol
        if newton:
            F, dF = _with_slope(_chapter_f, new, *params)
        else:
            F, dF = _chapter_f(new, *params), s.F

        def keep(a, b):
            return jnp.where(active, a, b)

        return s._replace(
            psi=keep(new, s.psi),
            F=keep(F, s.F),
            slope=keep(dF, s.slope),
            psi_prev=keep(s.psi, s.psi_prev),
            iterations=s.iterations + active.astype(jnp.int32),
            done=s.done | (active & done),
        )

    final = jax.lax.while_loop(cond, body, state)
    ok = final.done & jnp.isfinite(final.psi) & (final.psi > 0)
    return final.psi, final.iterations, ok


def psi_residual(psi, theta, opts: Options):
    """The residual of (15.8) whose root ``root_psi`` finds (``_model.residual``)."""
    return residual(psi, *theta, ops=kernels(opts.fast))


# Padding lanes of the last chunk: a valid cable (x_m, z_m, eps, rm1).
_PAD = (1.0, 0.0, 1.0, 0.0)


@implicit_root(psi_residual)
def root_psi(theta, opts: Options):
    """Root psi > 0 of eq. (15.8) for normalised geometry and strain, elementwise.

    ``theta = (x_m, z_m, eps, rm1)``, arrays of one shape and dtype: ``x_m = x/L``,
    ``z_m = z/L``, ``eps = w L / (2 EA)`` and ``rm1 = x_m^2 + z_m^2 - 1`` (see
    ``chord_excess``); ``opts`` an ``Options``. Differentiable in ``theta`` by
    ``implicit_root`` (the implicit rule of ``jaxcable._implicit``).

    Returns:
        ``(psi, iterations, status)``: the root, the number of root updates, and a
        ``Status`` code (``OK`` or ``NOT_CONVERGED``).
    """
    loop = _robust_loop if opts.algorithm == "robust" else _chapter_loop
    psi, iterations, converged = in_chunks(lambda t: loop(*t, opts), theta, _PAD)
    status = jnp.where(converged, Status.OK, Status.NOT_CONVERGED).astype(jnp.int8)
    return psi, iterations, status
