"""The unstrained length that gives a wanted end tension (a winch controller's question).

For a fixed end position ``(x, z)`` and material, the tension magnitude at the ``(x, z)`` end,
``T(L) = |(Fx, Fz)|`` from ``jaxcable.solve``, is not monotone in the unstrained length L:
it falls from +inf (a short cable stretched over the chord) to a minimum ``T_min`` at a
length ``L*`` and then grows again, roughly like ``w L``, as a long cable hangs below its
ends. The working range of a winch is the **taut branch** ``0 < L <= L*``, on which T falls
strictly; ``length_for_tension`` inverts T there, for any ``T > T_min``, and
``min_tension`` gives ``(T_min, L*)``.

Both are bracketed, safeguarded Newton iterations in ``s = 1/L`` (on a taut cable
``T ~ EA (chord s - 1)`` is nearly linear in s) inside one ``lax.while_loop``, each step one
solve of (15.8) through ``jaxcable.solve`` with its derivative in L from the solve's
``custom_jvp``. Their own derivatives come from a ``custom_jvp`` implicit-function rule on
the residual (``_implicit.implicit_root``, the rule of ``_psi.root_psi`` too), so autodiff
never sees the loop. Both loops are ``_engine.bracketed_root`` (policies ``NESTED`` and
``STATIONARY``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from ._cable import Cable
from ._engine import NESTED, STATIONARY, Evaluation, bracketed_root, default_tol
from ._fast import lean_jit
from ._implicit import implicit_root
from ._inputs import EndInputs
from ._options import Options, check_max_iter
from ._solution import Status
from ._solve import check_cable, check_tol, friendly_arguments, in_buckets, is_eager, solve


@dataclasses.dataclass(frozen=True)
class LengthOptions:
    """Static (hashable) options: the outer loop's, and the ``Options`` of each solve."""

    tol: float | None
    max_iter: int
    solve: Options  # the options of jaxcable.solve
    branch: str = "taut"  # "taut" (L <= L*) or "slack" (L >= L*)


BRANCHES = ("taut", "slack")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class LengthSolution:
    """Result of ``length_for_tension`` with ``return_info=True`` (arrays broadcast).

    Attributes:
        L: unstrained length on the requested branch, m (NaN where not found).
        T: the end tension the solve gives at that length, N.
        iterations: outer Newton/bisection updates.
        status: ``Status``: ``OK`` where ``|T(L) - T_wanted| <= sqrt(eps_machine)
            T_wanted + tol L |dT/dL|`` (the second term: on a steep taut cable a relative
            ``tol`` in L moves T by more than ``sqrt(eps) T``); ``NOT_CONVERGED``
            (``max_iter`` reached, or the solve gave no tension on the way);
            ``INVALID_INPUT`` (an input breaks the rule, or T is not > 0);
            ``OUT_OF_RANGE`` (the wanted T is at or below ``T_min``: no length gives it).
            The property ``converged`` is ``status == OK``.
    """

    L: jax.Array
    T: jax.Array
    iterations: jax.Array
    status: jax.Array

    @property
    def converged(self) -> jax.Array:
        """True where the wanted tension was met (``status == Status.OK``)."""
        return self.status == Status.OK


def _tension_fn(end: EndInputs, opts: LengthOptions) -> Callable:
    """``T(L)``, the tension magnitude at the ``(x, z)`` end (a solve of (15.8))."""

    def tension(L):
        return solve(end.x, end.z, L, end.cable, options=opts.solve).T

    return tension


def _derivs(tension, L, order: int):
    """``T`` and its L-derivatives up to ``order`` (1 or 2) by nested forward mode."""
    ones = jnp.ones_like(L)

    def first(L):
        return jax.jvp(tension, (L,), (ones,))

    if order == 1:
        return first(L)
    (T, T_L), (_, T_LL) = jax.jvp(first, (L,), (ones,))
    return T, T_L, T_LL


def _length_loop(end: EndInputs, opts: LengthOptions):
    if opts.branch == "slack":
        return _slack_loop(end, opts)
    tension = _tension_fn(end, opts)
    T_want = end.T
    dtype = T_want.dtype
    tol = opts.tol if opts.tol is not None else default_tol(dtype)
    w, EA, chord = end.w, end.EA, end.chord
    # Shallow elastic catenary: the stretched length L0 (1 + T_mean / EA), with the mean
    # tension about T - w z / 2 (tension grows by w per metre of height), exceeds the chord
    # by the parabolic sag excess w^2 x^2 chord / (24 T^2).
    T_mean = jnp.maximum(T_want - 0.5 * w * end.z, 0.5 * T_want)
    sag = (w * end.x / T_want) ** 2 / 24.0
    s0 = (EA + T_mean) / (chord * EA * (1.0 + sag))

    ulp = float(np.finfo(dtype).eps)

    def evaluate(s, end, order):
        L = 1.0 / s
        T, T_L = _derivs(_tension_fn(end, opts), L, 1)
        g = T - end.T
        # T is known to ~ulp (T + L |dT/dL|): a steep taut cable amplifies the rounding of L.
        noise = ulp * (end.T + L * jnp.abs(T_L))
        # Above the root: too short (T too high) and on the taut branch (T falls with L).
        return Evaluation(g, -L * L * T_L, (g > 0) & (T_L < 0), jnp.abs(g) <= 8.0 * noise)

    s, iterations, done = bracketed_root(
        evaluate,
        s0,
        end,
        tol=tol,
        max_iter=opts.max_iter,
        policy=NESTED,
    )
    L = 1.0 / s
    T, T_L = _derivs(tension, L, 1)
    # Met to sqrt(eps) of T, plus the change a relative tol in L makes on a steep cable.
    slack = float(np.sqrt(ulp)) * T_want + tol * L * jnp.abs(T_L)
    ok = done & (jnp.abs(T - T_want) <= slack)
    # A loop that ends without meeting T has closed its bracket on L* (where T is flat)
    # when T is below T_min; anywhere else (the solve gave no tension) it did not converge.
    flat = jnp.abs(L * T_L) <= 1e-3 * T
    out_of_range = done & ~ok & flat & (T_want < T)
    status = jnp.where(
        ok, Status.OK, jnp.where(out_of_range, Status.OUT_OF_RANGE, Status.NOT_CONVERGED)
    )
    return L, iterations, status.astype(jnp.int8)


def _slack_loop(end: EndInputs, opts: LengthOptions):
    """The slack branch ``L >= L*``, where T grows with L: bracketed Newton in L from
    ``L* max(T / T_min, 1.01)`` (T grows roughly in proportion to L there), with L* and
    T_min from ``_min_loop``."""
    tension = _tension_fn(end, opts)
    T_want = end.T
    dtype = T_want.dtype
    tol = opts.tol if opts.tol is not None else default_tol(dtype)
    L_star, _, min_status = _min_loop(end, dataclasses.replace(opts, tol=None))
    T_min = tension(L_star)
    ulp = float(np.finfo(dtype).eps)

    def evaluate(L, end, order):
        T, T_L = _derivs(_tension_fn(end, opts), L, 1)
        g = T - end.T
        noise = ulp * (end.T + L * jnp.abs(T_L))
        # Above the root: too long (T too high) and on the slack branch (T grows with L).
        return Evaluation(g, T_L, (g > 0) & (T_L > 0), jnp.abs(g) <= 8.0 * noise)

    L0 = L_star * jnp.maximum(T_want / T_min, 1.01)
    L, iterations, done = bracketed_root(
        evaluate,
        jnp.where(jnp.isfinite(L0), L0, 1.0),
        end,
        tol=tol,
        max_iter=opts.max_iter,
        policy=NESTED,
    )
    T, T_L = _derivs(tension, L, 1)
    slack = float(np.sqrt(ulp)) * T_want + tol * L * jnp.abs(T_L)
    ok = done & (jnp.abs(T - T_want) <= slack) & (L >= L_star * (1.0 - 1e-6))
    below = (min_status == Status.OK) & (T_want <= T_min)
    status = jnp.where(ok, Status.OK, jnp.where(below, Status.OUT_OF_RANGE, Status.NOT_CONVERGED))
    return L, iterations, status.astype(jnp.int8)


def _min_loop(end: EndInputs, opts: LengthOptions):
    # T is flat at its minimum: a relative error d in L* costs only ~d^2 in T_min, while
    # dT/dL there is known to a few ulp of T/L only, so aim for sqrt(eps) in L*.
    tol = opts.tol if opts.tol is not None else float(np.sqrt(np.finfo(end.x.dtype).eps))
    # L* of an inextensible cable with ends at one height (see min_tension); the loop
    # brackets from there.
    s0 = 1.0 / (1.2577 * end.chord)

    def evaluate(s, end, order):
        L = 1.0 / s
        _, T_L, T_LL = _derivs(_tension_fn(end, opts), L, 2)
        L2 = L * L
        g = -L2 * T_L  # dT/ds, zero at the minimum, > 0 on the taut branch
        g_s = L2 * L * (2.0 * T_L + L * T_LL)
        return Evaluation(g, g_s, g > 0, g == 0)

    # No residual test (dT/dL is noise near its zero): small steps count only in a
    # narrow bracket.
    s, iterations, done = bracketed_root(
        evaluate,
        s0,
        end,
        tol=tol,
        max_iter=opts.max_iter,
        policy=STATIONARY,
    )
    status = jnp.where(done, Status.OK, Status.NOT_CONVERGED).astype(jnp.int8)
    return 1.0 / s, iterations, status


def _length_residual(L, end: EndInputs, opts):
    return _tension_fn(end, opts)(L) - end.T


@implicit_root(_length_residual)
def _length_root(end: EndInputs, opts):
    return _length_loop(end, opts)


# Compiled (opts static): the loop's closures are rebuilt on every call, so an eager
# while_loop would be traced and compiled again each time. Eager calls go through
# ``_solve.in_buckets``, whose small sizes take the ``lean_jit`` build (rarely 1 ulp off).
length_root = jax.jit(_length_root, static_argnums=(1,))
length_root_small = lean_jit(_length_root, static_argnums=(1,))


def _min_residual(L, end: EndInputs, opts):
    return _derivs(_tension_fn(end, opts), L, 1)[1]


@partial(jax.jit, static_argnums=(1,))
@implicit_root(_min_residual)
def _min_root(end: EndInputs, opts):
    return _min_loop(end, opts)


def _options(tol, max_iter, solve_options, branch: str = "taut") -> LengthOptions:
    options = solve_options.pop("options", None)
    solve_opts = Options.of(options, **solve_options)
    check_tol(tol)
    check_max_iter(max_iter)
    if branch not in BRANCHES:
        raise ValueError(f"branch must be one of {BRANCHES}, got {branch!r}")
    return LengthOptions(tol, max_iter, solve_opts, branch)


class MinTension(NamedTuple):
    """Result of ``min_tension`` with ``return_info=True`` (a pytree)."""

    T_min: jax.Array  #: N, NaN where not found
    L_star: jax.Array  #: m, NaN where not found
    iterations: jax.Array
    status: jax.Array  #: ``Status``: OK, NOT_CONVERGED or INVALID_INPUT

    @property
    def converged(self) -> jax.Array:
        """True where the minimum was found (``status == Status.OK``)."""
        return self.status == Status.OK


@friendly_arguments
def min_tension(
    x: ArrayLike,
    z: ArrayLike,
    cable: Cable,
    *,
    tol: float | None = None,
    max_iter: int = 64,
    return_info: bool = False,
    **solve_options: Any,
) -> tuple[jax.Array, jax.Array] | MinTension:
    """Smallest tension the ``(x, z)`` end can have over all unstrained lengths, and where.

    Minimises ``T(L) = |(Fx, Fz)|`` at the ``(x, z)`` end (solve of (15.8), forces by
    (15.4)) over ``L > 0`` by a bracketed Newton iteration on ``dT/dL = 0`` (second
    derivatives by nested forward mode through the solve's ``custom_jvp``).

    For example, an inextensible cable between supports at one height has
    ``T_min = w x cosh(c) / (2 c) ~ 0.75444 w x`` at ``L* = x sinh(c) / c ~ 1.25774 x``,
    ``c tanh c = 1``; a cable hanging nearly straight down to the ``(x, z)`` end
    (``z < 0``, ``x -> 0``) has ``T_min -> 0``.

    Arguments:
        x, z: end position, m (``x > 0``), broadcasting with the material.
        cable: ``Cable``.
        tol: relative tolerance on ``1/L*``; default ``sqrt(eps_machine)`` (T is flat at
            its minimum, so T_min is then exact to rounding).
        max_iter: most outer updates.
        return_info: return a ``MinTension`` with the iteration count and a
            ``Status`` per lane (which says why a lane is NaN).
        **solve_options: passed to ``jaxcable.solve``.

    Returns:
        ``(T_min, L_star)`` in N and m; NaN where the input is invalid or the iteration did
        not converge (``return_info=True`` says which). Differentiable:
        ``dT_min = dT/dtheta`` at ``L*`` (envelope theorem), and ``L*`` by the implicit
        function theorem on ``dT/dL = 0``.

    Examples:
        For the README's end position (5 m across, 2 m down) no length of this steel
        rope gives that end less than 2.29 N, reached at an unstrained length of 6.68 m:

        >>> import jaxcable
        >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
        >>> T_min, L_star = jaxcable.min_tension(5.0, -2.0, steel)
        >>> print(f"T_min = {T_min:.4f} N at L* = {L_star:.2f} m")
        T_min = 2.2909 N at L* = 6.68 m
    """
    opts = _options(tol, max_iter, solve_options)
    check_cable("min_tension", cable)
    inputs = EndInputs.prepare("min_tension", x, z, cable)
    info = in_buckets(min_tension_inputs, inputs, opts, pad_scalars=False, inline=True)
    return info if return_info else (info.T_min, info.L_star)


def _min_tension(inputs: EndInputs, opts: LengthOptions) -> MinTension:
    """``min_tension`` of prepared inputs (``EndInputs.prepare``): the stationary root and
    the tension there, NaN and a status where there is none."""
    valid, end = inputs.valid, inputs.sanitized()
    L_star, iterations, status = _min_root(end, opts)
    good = valid & (status == Status.OK)
    T_min = _tension_fn(end, opts)(jnp.where(good, L_star, 1.0))
    T_min, L_star = jnp.where(good, T_min, jnp.nan), jnp.where(good, L_star, jnp.nan)
    status = jnp.where(valid, status, Status.INVALID_INPUT).astype(jnp.int8)
    return MinTension(T_min, L_star, iterations, status)


# Compiled (opts static), so that eager calls run one program; arrays go through
# ``_solve.in_buckets``'s sizes (default emitters: the lean ones change its iteration
# paths); traced calls inline it.
min_tension_inputs = jax.jit(_min_tension, static_argnums=(1,))


@friendly_arguments
def length_for_tension(
    x: ArrayLike,
    z: ArrayLike,
    T: ArrayLike,
    cable: Cable,
    *,
    tol: float | None = None,
    max_iter: int = 64,
    return_info: bool = False,
    branch: str = "taut",
    **solve_options: Any,
) -> jax.Array | LengthSolution:
    """Unstrained length L for which the ``(x, z)`` end carries tension magnitude T.

    Solves ``|(Fx, Fz)| = T`` for L, with ``(Fx, Fz)`` the tension at the ``(x, z)`` end from
    ``jaxcable.solve`` (the O end at the origin, ``z`` up). Every ``T > T_min`` has two
    lengths: by default the one on the **taut branch** ``L <= L*``, where the end tension
    falls strictly from +inf to its minimum ``T_min`` (see ``min_tension``), the
    winch's working range; ``branch="slack"`` gives the other, ``L >= L*``, a longer cable
    whose end tension grows again with its hanging weight (e.g. a sagging cable of known
    tension: the taut answer for the same T is a much shorter, stretched cable).

    **Valid range of T:** ``T > T_min(x, z, cable)``. A wanted T at or below it has no
    solution: eager calls raise ``ValueError`` naming ``T`` and quoting ``T_min``; traced
    calls return NaN with ``status == OUT_OF_RANGE`` (on the taut branch the loop closes
    on L* by bisection, which costs up to ``max_iter`` updates for that lane). A lane the
    iteration cannot finish (e.g. a strain beyond what the solve resolves) is NaN with
    ``NOT_CONVERGED``, never blamed on ``T_min``.

    Method (taut): bracketed Newton in ``s = 1/L`` from the straight elastic cable's
    ``L0 = chord EA / (EA + T - w z / 2)``; one solve (with its L-derivative) per update.
    Slack: ``min_tension``'s L* first, then bracketed Newton in L above it.
    Derivatives (``jvp``, ``grad``, higher orders) by the implicit function theorem on
    ``T(L; theta) = T``: ``dL = (dT - dT/dtheta . dtheta) / (dT/dL)``, with the partial
    derivatives from the solve's own ``custom_jvp``. Works under ``jit`` and ``vmap``;
    dtype follows the inputs.

    Arguments:
        x, z: end position, m (``x > 0``).
        T: wanted tension magnitude at the ``(x, z)`` end, N (> 0).
        cable: ``Cable``; inputs broadcast together.
        tol: relative tolerance on ``1/L``; default ``eps_machine**0.75``.
        max_iter: most outer updates (typically 3-8 are needed).
        return_info: return a ``LengthSolution`` instead of the bare length.
        branch: ``"taut"`` (default, ``L <= L*``) or ``"slack"`` (``L >= L*``).
        **solve_options: passed to ``jaxcable.solve``.

    Returns:
        L in m (NaN where not found), or a ``LengthSolution`` if ``return_info``.

    Raises:
        ValueError: (eager) for invalid input as ``jaxcable.solve`` (and ``T`` not
            > 0), or a T at or below ``T_min``.

    Examples:
        The README's 8 m cable carries 2.5433 N at its (5, -2) end. Asked for that
        tension, ``length_for_tension`` answers with the *taut-branch* length, 5.994 m,
        not 8 m: the 8 m cable hangs past the minimum-tension length ``L*`` (6.68 m, see
        ``min_tension``), where the same tension comes back on the slack branch.

        >>> import jaxcable
        >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
        >>> T = jaxcable.solve(5.0, -2.0, 8.0, steel).T
        >>> print(f"T = {T:.4f} N")
        T = 2.5433 N
        >>> L = jaxcable.length_for_tension(5.0, -2.0, T, steel)
        >>> print(f"L = {L:.3f} m, and back: T = {jaxcable.solve(5.0, -2.0, L, steel).T:.4f} N")
        L = 5.994 m, and back: T = 2.5433 N
    """
    opts = _options(tol, max_iter, solve_options, branch)
    check_cable("length_for_tension", cable)
    inputs = EndInputs.prepare("length_for_tension", x, z, cable, T)
    # An eager call's inputs obey the rules (else prepare raised), so nothing needs a stand-in
    # and the steps around the root run on the host: a new array length compiles nothing.
    concrete = is_eager(inputs)
    xp = np if concrete else jnp
    valid, end = inputs.valid, inputs if concrete else inputs.sanitized()
    L, iterations, status = in_buckets(
        length_root, end, opts, small=length_root_small, pad_scalars=False
    )
    status = xp.where(valid, status, Status.INVALID_INPUT).astype(np.int8)
    out_of_range = valid & (status == Status.OUT_OF_RANGE)
    if concrete and bool(np.any(out_of_range)):
        index = tuple(int(i) for i in np.argwhere(np.asarray(out_of_range))[0])
        lane = end.lane(index)
        T_min, _ = min_tension(lane.x, lane.z, lane.cable, options=opts.solve)
        where = f" at index {index}" if index else ""
        raise ValueError(
            f"length_for_tension: T must exceed the minimum end tension T_min = "
            f"{float(T_min):.6g} N for this geometry; got T = "
            f"{float(lane.T):.6g} N{where}"
        )
    ok = status == Status.OK
    # device_put, not jnp.asarray: the latter compiles a copy per shape and dtype.
    out = jax.device_put if concrete else (lambda value: value)
    L_out = out(xp.where(ok, L, np.nan))
    if not return_info:
        return L_out
    # The tension at the found length (a harmless stand-in length elsewhere, so that an
    # eager call never reaches solve's own input checks).
    T_found = _tension_fn(end, opts)(xp.where(ok, L, 1.0))
    return LengthSolution(
        L=L_out,
        T=out(xp.where(ok, T_found, np.nan)),
        iterations=iterations,
        status=out(status),
    )
