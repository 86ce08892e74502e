"""The bracketed scalar root engine: every scalar root of the package goes through it.

``bracketed_root`` finds, elementwise, the root in ``y > 0`` of a function increasing
through it, from a guess, with a bracket that makes it never diverge. How it iterates is a
``Policy`` (a frozen, hashable object); the presets name the combinations in use. The lane
strategy (regrouping pending lanes) lives in ``jaxcable._lanes``; derivatives through a
root come from ``jaxcable._implicit.implicit_root``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import DTypeLike

from . import _lanes


def default_tol(dtype: DTypeLike, algorithm: str = "robust") -> float:
    """Stopping tolerance for ``dtype``: machine epsilon to the power 3/4.

    That is 1.8e-12 in float64 (the chapter's 1e-12) and 6.4e-6 in float32. For the robust
    algorithm it is relative to psi, for the chapter's it is absolute, as in Algorithm 1.

    Examples:
        >>> import numpy as np
        >>> import jaxcable
        >>> print(f"{jaxcable.default_tol(np.float64):.2g}, {jaxcable.default_tol(np.float32):.2g}")
        1.8e-12, 6.4e-06
    """
    return float(np.finfo(dtype).eps ** 0.75)


@dataclasses.dataclass(frozen=True)
class Policy:
    """How ``bracketed_root`` iterates (static, hashable).

    Attributes:
        secant: later updates use the slope through the last two points (one evaluation
            without derivative per update) instead of the exact slope.
        guard_crawl: bisect when a step moves less than 1e-3 of a bracket wider than 5%
            (steep, strongly curved functions).
        trust_residual: ``|g|`` within its noise, and a step landing on a bracket end,
            mean a root; False for a ``g`` whose rounding noise is unknown (a stationary
            point's derivative), where small steps count only in a narrow bracket.
        regroup: gather the pending lanes of 1-D arrays into groups (``_lanes``); costs
            compile time, so loops whose evaluation nests a solve leave it off.
    """

    secant: bool = False
    guard_crawl: bool = False
    trust_residual: bool = True
    regroup: bool = True


#: A cheap, exactly known function evaluated directly (psi of (15.8)): Newton updates.
DIRECT = Policy()
#: The same with secant updates (``method="secant"``).
DIRECT_SECANT = Policy(secant=True)
#: A function whose evaluation nests a solve (lengths for a tension): no regrouping.
NESTED = Policy(guard_crawl=True, regroup=False)
#: A stationary point (the minimum tension's ``dT/dL = 0``): its residual is noise.
STATIONARY = Policy(guard_crawl=True, trust_residual=False, regroup=False)


class Evaluation(NamedTuple):
    """One evaluation of a scalar root function ``g`` for ``bracketed_root``."""

    value: jax.Array  # g(y)
    slope: jax.Array | None  # dg/dy (order >= 1); None asks for the secant slope
    above: jax.Array  # y lies above the root (usually g > 0)
    at_noise: jax.Array  # |g| is within its rounding noise: y is a root to working precision
    curvature: jax.Array | None = None  # d2g/dy2 (order 2, where the function provides it)


class _State(NamedTuple):
    y: jax.Array
    g: jax.Array
    slope: jax.Array  # dg/dy: exact, or through the last two points (secant)
    lo: jax.Array
    hi: jax.Array
    iterations: jax.Array
    done: jax.Array


def bracketed_root(
    evaluate: Callable[[jax.Array, Any, int], Evaluation],
    y0: jax.Array,
    params: Any,
    *,
    tol: float,
    max_iter: int,
    policy: Policy = DIRECT,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Root in ``y > 0`` of a function increasing through its root, elementwise; every
    root of the package (psi of (15.8), lengths) uses it.

    ``evaluate(y, params, order)`` returns an ``Evaluation`` with derivatives up to
    ``order`` (0, 1 or 2; the curvature is optional); ``params`` is a pytree of arrays
    shaped like ``y0`` (the lanes' data, passed explicitly so that lanes can be
    regrouped). The first update is a Newton step with the exact slope at ``y0`` (a secant
    through a second point near an accurate guess would need ``g`` to change by more than
    its rounding noise); later updates use the exact slope, or the slope through the last
    two points (``policy.secant``: one evaluation without derivative
    per update). A step is taken only if it stays in the bracket ``[lo, hi]`` of
    evaluated points below/above the root (closed: a step landing on an evaluated end
    means the root is there, unless ``policy.trust_residual`` is False, for a ``g`` whose
    rounding noise is unknown); otherwise the bracket is bisected, geometrically while it
    spans more than a factor 4, or grown/shrunk by 4 while it is open.
    ``policy.guard_crawl`` also bisects when a step moves less than 1e-3 of a bracket
    wider than 5% (steep, strongly curved ``g``).

    Stops per lane on ``at_noise``, a relative step ``<= tol`` (without
    ``trust_residual``: only inside a bracket narrower than 1e-3), or a bracket narrower
    than ``tol`` relative. The result is polished by one last step from the stored value
    and slope (no evaluation; it squares the error the step test left) when that step
    stays within ``tol`` and the bracket.

    Near a good guess one step is enough, and is taken without a second evaluation: with
    the curvature ``g''`` at ``y0`` the step is ``d + c d^2`` (``d = -g/g'``,
    ``c = -g''/(2 g')``, Halley's correction), accepted when ``|c d^2| <= tol y`` and
    ``|d| <= eps^(1/3) y`` (the remaining error is ``O(d^3)``, about ``eps y``, also where
    ``g''`` nearly vanishes); without it the plain step ``d`` when ``|d| <= tol y``. With
    the curvature, the other lanes (``max_iter >= 2``) take Halley's step
    ``d / (1 - c d)`` as a second straight-line update, evaluated with its curvature and
    accepted by the same test (with ``policy.regroup``, on those lanes only, gathered by
    ``_lanes.over_groups``). Only lanes still pending enter the ``while_loop``, whose
    first step is again Halley's (no pass runs when none is pending); with
    ``policy.regroup``, in 1-D arrays they are gathered into groups first (see
    ``_in_groups``), so a few slow lanes do not keep the whole array iterating (it
    costs compile time: loops whose evaluation nests a solve leave it off).

    Why straight-line updates: on CPU a pass of the ``while_loop``, with its bracket logic
    and the regrouping, costs several times an evaluation (chapter's set: 99.5 % of the
    cables finish at the guess, the rest at the second point, and no loop runs).

    Derivatives: wrap the function calling ``bracketed_root`` in
    ``jaxcable._implicit.implicit_root`` (autodiff must not see the loop).

    Examples:
        The cube root of 2 (``g = y^3 - 2``, increasing):

        >>> import jax.numpy as jnp
        >>> from jaxcable._engine import Evaluation, bracketed_root, NESTED
        >>> def cube(y, target, order):
        ...     g = y**3 - target
        ...     return Evaluation(g, 3 * y**2, g > 0, g == 0)
        >>> y, iterations, done = bracketed_root(
        ...     cube, jnp.array([1.0]), jnp.array([2.0]), tol=1e-6, max_iter=30, policy=NESTED
        ... )
        >>> print(f"{float(y[0]):.6f}", bool(done[0]))
        1.259921 True

    Returns:
        ``(y, iterations, done)``; ``iterations`` counts the updates of ``y``.
    """
    first = evaluate(y0, params, 2)
    lo, hi = _bracket(y0, first.above, jnp.zeros_like(y0), jnp.full_like(y0, jnp.inf))
    trust_residual = policy.trust_residual
    quick, accepted, slope, halley = _first_step(first, y0, tol, trust_residual)
    y = jnp.where(quick, accepted, y0)
    # A lane accepted here holds its final y with g = 0 (so the polish below keeps it).
    g = jnp.where(quick, 0.0, first.value)
    state = _State(y, g, slope, lo, hi, quick.astype(jnp.int32), first.at_noise | quick)
    if first.curvature is not None and trust_residual and max_iter >= 2:
        # A second straight-line update for the lanes left: Halley's step, evaluated with
        # its curvature and accepted by the same test. It costs less than a pass of the
        # loop, and usually leaves no lane pending (the loop then runs no pass).
        moving = ~state.done & (halley > lo) & (halley < hi)
        second = partial(_second_update, evaluate, tol=tol, trust_residual=trust_residual)
        if policy.regroup and _lanes.groupable(y0):
            # Most lanes are final after the first update (99.5 % of the chapter's set), so
            # one group usually holds the others, and the update runs on that group only.
            state = _lanes.over_groups(
                lambda valid, group, lanes: second(valid, group, *lanes),
                moving,
                state,
                (halley, params),
                _lanes.SECOND_GROUP,
            )
        else:
            state = second(moving, state, halley, params)
    iterate = partial(_iterate, evaluate, tol=tol, max_iter=max_iter, policy=policy)
    if policy.regroup:
        final = _in_groups(iterate, state, params, max_iter)
    else:
        final = iterate(state, params)
    safe, polished = _newton_step(final.g, final.slope, final.y)
    # Only a step within tol is a polish; a longer one means a stale or noisy slope.
    use = safe & (polished >= final.lo) & (polished <= final.hi)
    use &= jnp.abs(polished - final.y) <= tol * final.y
    return jnp.where(use, polished, final.y), final.iterations, final.done


def _first_step(ev: Evaluation, y, tol, trust_residual):
    """The update from an evaluation at ``y`` outside the loop (the guess, or the second
    point). Returns ``(quick, accepted, slope, halley)``: ``quick`` marks lanes whose step
    is final without another evaluation and ``accepted`` is where it ends; ``slope`` is the
    slope to store for the next update, scaled where the curvature is known so that
    ``y - g / slope`` is Halley's step ``d / (1 - c d)``, and ``halley`` is where that step
    ends (NaN where the slope is unusable).
    """
    if ev.curvature is None or not trust_residual:
        safe, cand = _newton_step(ev.value, ev.slope, y)
    else:
        # One division serves the step and the curvature term.
        safe = _usable_slope(ev.slope)
        inv_slope = 1.0 / jnp.where(safe, ev.slope, 1.0)
        cand = y - ev.value * inv_slope
    quick, slope, halley = jnp.zeros_like(ev.at_noise), ev.slope, jnp.where(safe, cand, jnp.nan)
    if trust_residual:
        step = cand - y
        if ev.curvature is None:
            small = jnp.abs(step) <= tol * y
        else:
            c = -0.5 * ev.curvature * inv_slope  # c = -g''/(2 g') of the correction c d^2
            correction = c * step**2
            # The remaining error is O(d^3) with G''' in it, not bounded by the correction.
            cubic_ok = jnp.abs(step) <= float(np.finfo(y.dtype).eps) ** (1 / 3) * y
            small = (jnp.abs(correction) <= tol * y) & cubic_ok
            cand = cand + correction
            # 1 - c d, used only while it is near 1.
            factor = 1.0 - c * step
            scaled = safe & (factor > 0.5) & (factor < 2.0)
            slope = jnp.where(scaled, ev.slope * factor, slope)
            halley = jnp.where(scaled, y + step / jnp.where(scaled, factor, 1.0), halley)
        quick = ~ev.at_noise & safe & small
    return quick, cand, slope, halley


def _second_update(evaluate, moving, state: _State, halley, params, *, tol, trust_residual):
    """The second straight-line update of ``bracketed_root``: lanes ``moving`` go to
    Halley's end point ``halley``, evaluated with its curvature and accepted by the test of
    ``_first_step``; the other lanes keep ``state``."""
    y1 = jnp.where(moving, halley, state.y)
    second = evaluate(y1, params, 2)
    lo1, hi1 = _bracket(y1, second.above, state.lo, state.hi)
    quick, accepted, slope, _ = _first_step(second, y1, tol, trust_residual)
    quick &= moving

    def pick(after_second, now):
        return jnp.where(moving, after_second, now)

    return _State(
        y=pick(jnp.where(quick, accepted, y1), state.y),
        g=pick(jnp.where(quick, 0.0, second.value), state.g),
        slope=pick(slope, state.slope),
        lo=pick(lo1, state.lo),
        hi=pick(hi1, state.hi),
        iterations=state.iterations + moving.astype(jnp.int32) + quick.astype(jnp.int32),
        done=state.done | (moving & (second.at_noise | quick)),
    )


def _bracket(y, above, lo, hi):
    return jnp.where(above, lo, jnp.maximum(lo, y)), jnp.where(above, jnp.minimum(hi, y), hi)


def _usable_slope(slope):
    return jnp.isfinite(slope) & (slope > 0)


def _newton_step(g, slope, y):
    safe = _usable_slope(slope)
    return safe, y - g / jnp.where(safe, slope, 1.0)


def _pending(s: _State, max_iter: int):
    return ~s.done & (s.iterations < max_iter)


def _iterate(evaluate, state: _State, params, *, tol, max_iter, policy: Policy):
    """The ``while_loop`` of ``bracketed_root`` from ``state`` until every lane stops."""
    secant, guard_crawl, trust_residual = policy.secant, policy.guard_crawl, policy.trust_residual
    ulp = float(np.finfo(state.y.dtype).eps)

    def body(s):
        active = _pending(s, max_iter)
        safe, cand = _newton_step(s.g, s.slope, s.y)
        if trust_residual:
            inside = safe & (cand >= s.lo) & (cand <= s.hi)
        else:
            inside = safe & (cand > s.lo) & (cand < s.hi)
        closed = (s.lo > 0) & jnp.isfinite(s.hi)
        if guard_crawl:
            crawl = closed & (s.hi - s.lo > 0.05 * s.hi)
            inside &= ~(crawl & (jnp.abs(cand - s.y) < 1e-3 * (s.hi - s.lo)))
        wide = (s.lo > 0) & (s.hi > 4.0 * s.lo)
        fallback = jnp.where(
            jnp.isinf(s.hi),
            4.0 * jnp.maximum(s.lo, s.y),
            jnp.where(
                s.lo <= 0,
                0.25 * s.hi,
                jnp.where(wide, jnp.sqrt(s.lo * s.hi), 0.5 * (s.lo + s.hi)),
            ),
        )
        # A converging step may round onto a bracket end; it is accepted, not bisected.
        small_step = safe & (jnp.abs(cand - s.y) <= tol * s.y)
        if not trust_residual:
            small_step &= closed & (s.hi - s.lo <= 1e-3 * s.hi)
        new = jnp.where(inside, cand, jnp.where(small_step, jnp.clip(cand, s.lo, s.hi), fallback))
        e = evaluate(new, params, 0 if secant else 1)
        if secant:
            # Through points closer than tol the secant is rounding noise: keep the slope.
            moved = jnp.abs(new - s.y) > tol * s.y
            slope = jnp.where(moved, (e.value - s.g) / jnp.where(moved, new - s.y, 1.0), s.slope)
        else:
            slope = e.slope
        lo, hi = _bracket(new, e.above, s.lo, s.hi)
        tight = jnp.isfinite(hi) & ((hi - lo) <= jnp.maximum(tol, 4.0 * ulp) * hi)
        done = small_step | e.at_noise | tight

        def keep(a, b):
            return jnp.where(active, a, b)

        return _State(
            y=keep(new, s.y),
            g=keep(e.value, s.g),
            slope=keep(slope, s.slope),
            lo=keep(lo, s.lo),
            hi=keep(hi, s.hi),
            iterations=s.iterations + active.astype(jnp.int32),
            done=s.done | (active & done),
        )

    return jax.lax.while_loop(lambda s: jnp.any(_pending(s, max_iter)), body, state)


def _in_groups(iterate, state: _State, params, max_iter: int) -> _State:
    """``iterate(state, params)`` on the lanes still pending, gathered into groups.

    The pending lanes of a 1-D array (a chunk of ``_lanes.in_chunks``) are gathered
    ``len // GROUP`` at a time (``_lanes.over_groups``; unused slots are marked done) and
    iterated until each has stopped; with a good guess one group holds them all. Other
    shapes (scalars under ``vmap``, short arrays) iterate in place.
    """
    if not _lanes.groupable(state.y):
        return iterate(state, params)

    def iterate_group(valid, group, group_params):
        return iterate(group._replace(done=group.done | ~valid), group_params)

    return _lanes.over_groups(iterate_group, _pending(state, max_iter), state, params, _lanes.GROUP)
