"""Mooring lines: a horizontal seabed with friction, and buoyant lines (docs/mooring.md).

The O end (the anchor, A) is at the origin, the other end (the fairlead, B) at ``(x, z)``,
``z`` up. A horizontal seabed lies ``depth >= 0`` below O (``depth = 0``: the anchor rests on
it). Where the freely suspended solution of (15.1) would pass below the seabed, part of the
line rests on it; what is left is one scalar root in the horizontal tension ``H``
(eq. (M5) of docs/mooring.md), solved by the package's bracketed root and differentiated by
its one implicit-function rule.
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from ._cable import Cable
from ._engine import DIRECT, Evaluation, bracketed_root, default_tol
from ._fast import FAST, lean_jit
from ._implicit import implicit_root
from ._solution import Status

__all__ = ["Seabed", "SeabedSolution", "solve_seabed", "seabed_profile", "seabed_tension_along"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Seabed:
    """A horizontal seabed ``depth`` below the O end, with Coulomb friction.

    A pytree (both fields are leaves), so ``friction`` and ``depth`` pass through ``jit``,
    ``vmap`` and ``grad`` like the ``Cable`` fields, and may be arrays (one per line).

    Attributes:
        friction: friction coefficient ``CB >= 0`` between line and seabed: the laid part
            loses up to ``CB w`` of tension per metre toward the anchor (eq. (M3)). Used
            only with ``depth == 0`` (anchor on the seabed); a line resting on the seabed
            between two raised ends is solved without friction.
        depth: distance of the seabed below the O end, m (``>= 0``).

    Examples:
        >>> import jaxcable
        >>> chain = jaxcable.Cable(mu=100.0, E=1e9, A=1e-2)
        >>> sol = jaxcable.solve(80.0, 40.0, 100.0, chain, seabed=jaxcable.Seabed(friction=0.5))
        >>> print(f"laid {float(sol.laid_length):.2f} m, anchor {float(sol.Fx_O):.1f} N")
        laid 41.43 m, anchor 2375.7 N
    """

    friction: ArrayLike = 0.0
    depth: ArrayLike = 0.0


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SeabedSolution:
    """Tension of a mooring line with seabed contact, one entry per line.

    Signs as in ``jaxcable.Solution``: ``(Fx, Fz)`` is the line's tension at the ``(x, z)``
    end (the line pulls that support with ``-(Fx, Fz)``); ``(Fx_O, Fz_O)`` is the tension
    at the O end, which is the force the line puts on the O support (the anchor).

    Attributes:
        Fx: horizontal tension at the ``(x, z)`` end (and along the suspended part), N.
        Fz: vertical tension at the ``(x, z)`` end, N.
        Fx_O: horizontal tension at the O end, N: ``Fx`` less what friction takes,
            down to 0 (eq. (M3)).
        Fz_O: vertical tension at the O end, N: ``Fz - w L`` while fully suspended,
            0 with the anchor on the seabed, minus the weight of the part hanging from O
            with a seabed below O.
        laid_length: unstrained length resting on the seabed, m (0 when suspended, ``L``
            when the whole line lies on it).
        touchdown: True where some of the line rests on the seabed.
        iterations: root updates of the seabed root (0 where none was needed).
        status: ``jaxcable.Status`` code per line (``OK`` when converged).
    """

    Fx: jax.Array
    Fz: jax.Array
    Fx_O: jax.Array
    Fz_O: jax.Array
    laid_length: jax.Array
    touchdown: jax.Array
    iterations: jax.Array
    status: jax.Array

    @property
    def converged(self) -> jax.Array:
        """True where the tolerance was met on valid input (``status == Status.OK``)."""
        return self.status == Status.OK

    @property
    def T(self) -> jax.Array:
        """Tension magnitude at the ``(x, z)`` end, N."""
        return jnp.hypot(self.Fx, self.Fz)

    @property
    def T_O(self) -> jax.Array:
        """Tension magnitude at the O end (the anchor tension), N."""
        return jnp.hypot(self.Fx_O, self.Fz_O)


_LOG_2 = float(np.log(2.0))


@jax.custom_jvp
def asinh(t):
    """``asinh(t)``, elementwise, to a few ulp: ``log1p(|t| + t^2 / (1 + sqrt(1 + t^2)))``
    in the package's vector ``log1p`` (XLA's inverse hyperbolic sine is a scalar call on
    CPU); for ``|t| >= 1`` it is ``log 2 + log1p(p/2 - 1/2)``, with ``p/2`` written so that
    nothing overflows."""
    a = jnp.abs(t)
    small = a < 1.0  # double where: each branch sees a harmless argument
    s = jnp.where(small, a, 0.0)
    inv = 1.0 / jnp.where(small, 1.0, a)
    half = 0.5 * a + 0.5 * a / (inv + jnp.sqrt(inv * inv + 1.0))
    p = jnp.where(small, s + s * s / (1.0 + jnp.sqrt(1.0 + s * s)), half - 0.5)
    return jnp.sign(t) * (FAST.log1p(p) + jnp.where(small, 0.0, _LOG_2))


@asinh.defjvp
def _asinh_jvp(primals, tangents):
    (t,), (dt,) = primals, tangents
    return asinh(t), dt / jnp.hypot(1.0, t)


# ---------------------------------------------------------------------------------------
# The touchdown model in normalised units: lengths / L, forces / (w L), e = w L / EA.
# ---------------------------------------------------------------------------------------


def _hanging(h, height, e):
    """``(v, p)`` of a part that leaves the seabed horizontally and rises ``height``
    (over ``L``) with horizontal tension ``h``: its vertical tension ``v`` (over ``w L``)
    at the top, the root of the quadratic (M6) in ``u = sqrt(1 + (v/h)^2) - 1`` taken
    without cancellation, and ``p = u + v/h >= 0``, so that ``asinh(v/h) = log1p(p)``."""
    a = 0.5 * h * h * e
    b = h * (1.0 + h * e)
    up = height > 0  # at 0 the square root's derivative is infinite: "double where"
    rise = jnp.where(up, height, 1.0)
    u = 2.0 * rise / (b + jnp.sqrt(b * b + 4.0 * a * rise))
    q = jnp.sqrt(u * (u + 2.0))  # v / h
    return jnp.where(up, h * q, 0.0), jnp.where(up, u + q, 0.0)


def hanging_weight(h, height, e):
    """Vertical tension ``v`` (over ``w L``) at the top of a part that leaves the seabed
    horizontally and rises ``height`` (over ``L``) with horizontal tension ``h``: the root
    of the quadratic (M6) in ``u = sqrt(1 + (v/h)^2) - 1``, taken without cancellation."""
    return _hanging(h, height, e)[0]


def hanging_weight_slack(height, e):
    """``hanging_weight`` as ``h -> 0``: a vertical part, ``v + e v^2 / 2 = height``."""
    return 2.0 * height / (1.0 + jnp.sqrt(1.0 + 2.0 * e * height))


def _laid_integral(h, laid, c):
    """Integral of the tension (over ``w L^2``) along the laid part (M3): it falls from
    ``h`` at touchdown by ``c`` per unit length, and stays at 0 beyond where it reaches 0.
    For ``laid < 0`` (outside the model: only met by the root's trial points) it is the
    frictionless ``h laid``, which keeps the residual increasing there."""
    pos = jnp.maximum(laid, 0.0)
    absorbed = c * pos > h
    length = jnp.where(absorbed, h / jnp.where(absorbed, c, 1.0), pos)
    return length * (h - 0.5 * c * length) + jnp.minimum(laid, 0.0) * h


def reach(h, theta):
    """Horizontal reach ``x/L`` of a line with a laid part and horizontal tension ``h``,
    eq. (M4) (its hanging parts from (M6)); ``theta = (x_n, hA, hB, e, c)``."""
    _, hA, hB, e, c = theta
    vA, pA = _hanging(h, hA, e)
    vB, pB = _hanging(h, hB, e)
    laid = 1.0 - vA - vB
    # asinh(vA/h) + asinh(vB/h) as one logarithm of a sum of non-negative terms, in the
    # package's vector log1p (XLA's inverse hyperbolic sine is a scalar call on CPU).
    arcs = h * FAST.log1p(pA + pB + pA * pB)
    return laid + arcs + e * (h * (vA + vB) + _laid_integral(h, laid, c)), laid


def _residual(h, theta, opts):
    return reach(h, theta)[0] - theta[0]


def _reach_over_slack(t, params):
    """``(D, h)`` of a line with its anchor on the seabed, parametrised by ``t``, half the
    angle ``asinh(v/h)`` at the ``(x, z)`` end: ``D`` is its reach less the reach of the
    slack line (``h = 0``, eq. (M4) with (M6)), ``h`` its horizontal tension.

    With ``k = coth t`` the suspended part's height (M6) is ``z = v / k + e v^2 / 2``, a
    quadratic in ``v``, and ``h = v / sinh(2 t)``; everything is closed-form in ``t``.
    ``params = (z, e, c, v_slack)``."""
    z, e, c, v_slack = params
    y = jnp.exp(-2.0 * t)
    k = (1.0 + y) / (1.0 - y)
    v = 2.0 * z * k / (1.0 + jnp.sqrt(1.0 + 2.0 * e * z * k * k))
    h = 2.0 * v * y / ((1.0 - y) * (1.0 + y))
    return (v_slack - v) + 2.0 * h * t + e * (h * v + _laid_integral(h, 1.0 - v, c)), h


def touchdown_guess(x_n, z_n, e, c, v_slack, steps: int = 3):
    """Guess of the root ``h`` of (M5) for a line with its anchor on the seabed.

    In ``t`` (``_reach_over_slack``), ``log D`` is close to linear at both ends: about
    ``-2 t / 3`` for taut lines and ``log(4 t) - 2 t`` near slack (inextensible line:
    ``D / z = 1 - coth t + t / sinh^2 t``). The start ``t0 = (p + log1p(2 p)) / 2`` with
    ``p = -log(D / z)`` follows both ends of the inextensible line; ``steps`` Newton
    updates of ``log D(t) = log D`` then bring in the stretch and friction. ``t`` stays
    at or above the touchdown switch (``v = 1``). Arguments: reach and height of the end
    over ``L``, ``e = w L / EA``, friction, and the slack line's hanging weight
    (``hanging_weight_slack``); rooted lanes have ``x_n > 1 - v_slack``.
    """
    excess = x_n - (1.0 - v_slack)
    target = jnp.log(excess)
    p = jnp.maximum(jnp.log(z_n) - target, 0.0)
    low = jnp.arctanh(jnp.clip(z_n - 0.5 * e, 0.0, 0.5))
    t = jnp.maximum(0.5 * (p + jnp.log1p(2.0 * p)), low)
    params = (z_n, e, c, v_slack)
    reach_over_slack = partial(_reach_over_slack, params=params)
    for _ in range(steps):
        (D, _), (dD, _) = jax.jvp(reach_over_slack, (t,), (jnp.ones_like(t),))
        ok = (D > 0) & (dD < 0) & (D < jnp.inf)
        step = (FAST.log_rough(jnp.where(ok, D, 1.0)) - target) * D / jnp.where(ok, dD, -1.0)
        t = jnp.where(ok, jnp.clip(t - step, low, 300.0), t)
    # Near slack D(t) cancels and the updates can run off: D is about h (log(2 z / h) - 1)
    # there, and half of D / (2 + log(1 + 2 z / D)) is below h, a floor that keeps the
    # root's bracket search short.
    floor = 0.5 * excess / (2.0 + jnp.log1p(2.0 * z_n / excess))
    h = jnp.maximum(_reach_over_slack(t, params)[1], floor)
    # A line along the seabed (z = 0) is stretched by e times its laid integral (M3):
    # closed-form, the exact root.
    s = excess / e
    flat = jnp.where(s >= 0.5 * c, s + 0.5 * c, jnp.sqrt(2.0 * c * s))
    return jnp.where(z_n > 0, h, flat)


class SeabedOptions(NamedTuple):
    """Static options of the seabed root."""

    tol: float | None = None
    max_iter: int = 60


def _seabed_loop(theta, opts: SeabedOptions):
    x_n = theta[0]
    tol = opts.tol if opts.tol is not None else default_tol(x_n.dtype)
    noise = 8.0 * float(np.finfo(x_n.dtype).eps)

    def evaluate(h, params, order):
        def g(y):
            value, laid = reach(y, params)
            return value - params[0], laid

        def g1(y):
            (value, laid), (slope, _) = jax.jvp(g, (y,), (jnp.ones_like(y),))
            return value, laid, slope

        if order >= 2:  # the curvature too: Halley's updates (see bracketed_root)
            (value, laid, slope), (_, _, curvature) = jax.jvp(g1, (h,), (jnp.ones_like(h),))
        else:
            (value, laid, slope), curvature = g1(h), None
        scale = 1.0 + params[0] + jnp.abs(laid)
        at_noise = jnp.abs(value) <= noise * scale
        return Evaluation(value, slope, value > 0, at_noise, curvature)

    h0, guess_params = theta[-1], theta[:-1]
    h, iterations, done = bracketed_root(
        evaluate,
        h0,
        guess_params,
        tol=tol,
        max_iter=opts.max_iter,
        policy=DIRECT,
    )
    ok = done & jnp.isfinite(h) & (h > 0)
    return h, iterations, jnp.where(ok, Status.OK, Status.NOT_CONVERGED).astype(jnp.int8)


@implicit_root(lambda h, theta, opts: _residual(h, theta[:-1], opts))
def seabed_root(theta, opts: SeabedOptions):
    """Root ``h > 0`` of eq. (M5), ``reach(h) = x/L``, elementwise.

    ``theta = (x_n, hA, hB, e, c, h0)``: reach and heights of the two ends above the
    seabed over ``L``, ``e = w L / EA``, friction ``c``, and the guess ``h0`` (its
    derivative is zero: the root does not depend on it).

    Returns:
        ``(h, iterations, status)``.
    """
    return _seabed_loop(theta, opts)


# ---------------------------------------------------------------------------------------
# Lines: inputs -> forces.
# ---------------------------------------------------------------------------------------


def low_point_drop(h, v_o, e):
    """Depth (over ``L``) of the lowest point of a suspended line below its O end, for
    horizontal tension ``h`` and vertical tension ``v_o < 0`` at O (over ``w L``)."""
    pos = h > 0
    hs = jnp.where(pos, h, 1.0)  # a slack line (h = 0) hangs straight down: drop |v_o|
    q = v_o / hs
    u = q * q / (jnp.sqrt(1.0 + q * q) + 1.0)
    return jnp.where(pos, hs * u, jnp.abs(v_o)) + 0.5 * e * v_o * v_o


def line_forces(x, z, L, w, EA, friction, depth, *, tol=None, max_iter=60, options=None):
    """Forces of mooring lines from arrays (already broadcast, one dtype, valid lanes).

    ``w`` is the net weight per length (may be negative: buoyant lines are mirrored,
    ``z -> -z``, and never rest on the seabed). Returns a dict of the
    ``SeabedSolution`` fields (status only from the roots, before input checks).
    """
    from ._solve import solve  # the suspended solve; imported here (it dispatches to us)

    up = w < 0
    wa = jnp.abs(w)
    sign = jnp.where(up, -1.0, 1.0).astype(x.dtype)
    options = dict(tol=tol, max_iter=min(max_iter, 25)) if options is None else options
    W = wa * L
    e = W / EA
    x_n, d_n = x / L, depth / L
    hA, hB = d_n, (z + depth) / L
    # With the anchor on the seabed, contact is known without the suspended solve: the
    # suspended line meets the seabed at A (its vertical tension there 0) at the reach of
    # (15.1) with V = w L, whose tension follows from the height in closed form.
    rise = z / L - 0.5 * e
    known = ~up & (depth == 0) & (rise > 0) & (rise < 1)
    r = jnp.where(known, rise, 0.5)
    h_switch = (1.0 - r) * (1.0 + r) / (2.0 * r)
    landed = known & (x_n < h_switch * (asinh(1.0 / h_switch) + e))
    # The suspended solve for the other lanes (stand-ins where landed), skipped when
    # every lane has landed.
    one = jnp.ones_like(x)
    inputs = tuple(
        jnp.where(landed, b * one, a)
        for a, b in ((x, 0.8), (sign * z, 0.4), (L, 1.0), (wa, 1.0), (EA, 1e3))
    )

    def suspended(xs, zs, Ls, ws, EAs):
        sol = solve(xs, zs, Ls, Cable(mu=ws, E=EAs, A=1.0, g=1.0), **options)
        return sol.Fx, sol.Fz, sol.Fz_O, sol.status.astype(jnp.int8)

    def skipped(xs, *_):
        return one, one, -one, jnp.zeros(xs.shape, jnp.int8)

    Fx_s, Fz_s, Fz_O_s, status_s = jax.lax.cond(jnp.any(~landed), suspended, skipped, *inputs)
    h_s, vb_s, vo_s = Fx_s / W, Fz_s / W, Fz_O_s / W
    below = (vo_s < 0) & (vb_s > 0)
    drop = low_point_drop(jnp.where(below, h_s, 1.0), jnp.where(below, vo_s, -1.0), e)
    contact = landed | (~up & ~landed & below & (drop > d_n))
    # Friction acts only with the anchor on the seabed (the laid part then ends at O).
    c = jnp.where(depth > 0, 0.0, friction)
    vA0, vB0 = hanging_weight_slack(hA, e), hanging_weight_slack(hB, e)
    laid0 = 1.0 - vA0 - vB0
    slack = contact & (x_n <= laid0)
    rooted = contact & ~slack
    # Stand-in lanes for the root (a valid touchdown case), so no NaN enters it.
    theta = tuple(
        jnp.where(rooted, a, jnp.asarray(b, x.dtype))
        for a, b in ((x_n, 0.9), (hA, 0.0), (hB, 0.3), (e, 1e-3), (c, 0.0))
    )
    # With the anchor on the seabed a guess from the touchdown model; with a seabed below
    # O (two hanging parts) the suspended solve's tension.
    on_bed = rooted & (depth == 0)
    v_slack = jnp.where(rooted, vB0, hanging_weight_slack(theta[2], theta[3]))
    tight = touchdown_guess(theta[0], theta[2], theta[3], theta[4], v_slack)
    guess = jnp.where(rooted & jnp.isfinite(h_s) & (h_s > 0), h_s, 0.1)
    guess = jnp.where(on_bed & jnp.isfinite(tight) & (tight > 0), tight, guess)
    opts = SeabedOptions(tol, max_iter)
    h, iterations, status = seabed_root((*theta, jax.lax.stop_gradient(guess)), opts)
    vA = hanging_weight(h, theta[1], theta[3])
    vB = hanging_weight(h, theta[2], theta[3])
    laid_r = 1.0 - vA - vB
    ha_r = jnp.where(theta[1] > 0, h, jnp.maximum(h - theta[4] * laid_r, 0.0))

    def pick(rooted_value, slack_value, suspended_value):
        return jnp.where(rooted, rooted_value, jnp.where(slack, slack_value, suspended_value))

    zero = jnp.zeros_like(x)
    Fx = W * pick(h, zero, h_s)
    Fz = sign * W * pick(vB, vB0, vb_s)
    Fx_O = W * pick(ha_r, zero, h_s)
    Fz_O = sign * W * pick(0.0 - vA, 0.0 - vA0, vo_s)
    laid = L * pick(laid_r, laid0, zero)
    status = jnp.where(rooted, status, jnp.where(slack, Status.OK, status_s))
    iterations = jnp.where(rooted, iterations, 0)
    return dict(
        Fx=Fx,
        Fz=Fz,
        Fx_O=Fx_O,
        Fz_O=Fz_O,
        laid_length=laid,
        touchdown=contact,
        iterations=iterations,
        status=status.astype(jnp.int8),
    )


def _check_seabed(caller: str, seabed) -> None:
    if not isinstance(seabed, Seabed):
        raise TypeError(
            f"{caller}: seabed must be a jaxcable.Seabed(friction=..., depth=...) or None, got "
            f"{type(seabed).__name__}"
        )


def _fluid(cable):
    """The fluid fields of ``cable`` as inputs: a dry cable displaces nothing."""
    rho = 0.0 if cable.rho_fluid is None else cable.rho_fluid
    return dict(
        rho_fluid=rho, A_displaced=cable.A if cable.A_displaced is None else cable.A_displaced
    )


def _raise_broken(caller, arrays, rules) -> None:
    """``ValueError`` for the first eager rule broken: ``rules`` maps an input's name to
    ``(ok, text)``; traced masks are skipped (they go into ``valid``)."""
    for name, (ok, text) in rules.items():
        if isinstance(ok, jax.core.Tracer):
            continue
        bad = ~np.asarray(ok)
        if bad.any():
            raise ValueError(
                f"{caller}: {name} {text}; got {np.asarray(arrays[name])[bad].ravel()[0]!r}"
            )


#: Values of a harmless valid line for invalid lanes (the first half of the "double
#: where"): no NaN reaches a root or a derivative rule.
_STAND_IN = dict(x=1.0, z=0.5, L=1.0, friction=0.0, depth=0.0)


def _material(a) -> Cable:
    return Cable(
        mu=a["mu"],
        E=a["E"],
        A=a["A"],
        g=a["g"],
        rho_fluid=a["rho_fluid"],
        A_displaced=a["A_displaced"],
    )


def _net(cable: Cable) -> jax.Array:
    """Net weight per unit length in the fluid, eq. (M1), from array fields."""
    return (cable.mu - cable.rho_fluid * cable.A_displaced) * cable.g


def _cable_fields(cable: Cable) -> dict:
    """The fields of ``cable`` as inputs, in ``prepare_inputs``'s order (a dry cable's fluid
    fields: ``_fluid``)."""
    return dict(mu=cable.mu, E=cable.E, A=cable.A, g=cable.g, **_fluid(cable))


#: Inputs broadcast after the material and the seabed (in ``prepare_inputs``'s order).
_TRAILING = ("s",)


def _prepare_line(caller, cable, seabed, **geometry):
    """The preparation shared by ``MooringInputs`` and ``ProfileInputs``: check the
    ``cable`` and ``seabed`` types, broadcast and check the ``geometry`` keywords with the
    material and seabed fields (``prepare_inputs``), and derive the net weight (M1).

    Returns:
        ``(arrays, valid, material, seabed, w)``.
    """
    from ._solve import check_cable, prepare_inputs

    check_cable(caller, cable)
    _check_seabed(caller, seabed)
    leading = {k: v for k, v in geometry.items() if k not in _TRAILING}
    trailing = {k: v for k, v in geometry.items() if k in _TRAILING}
    a, valid = prepare_inputs(
        caller,
        **leading,
        **_cable_fields(cable),
        friction=seabed.friction,
        depth=seabed.depth,
        **trailing,
    )
    material = _material(a)
    return a, valid, material, Seabed(a["friction"], a["depth"]), _net(material)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class MooringInputs:
    """One mooring solve's inputs, broadcast to one shape and dtype (a pytree).

    The seabed counterpart of ``jaxcable._inputs.CableInputs``: the input layer's domain
    rule (``prepare_inputs``) plus the mooring rules of ``prepare``.

    Attributes:
        x, z: position of the ``(x, z)`` end (the fairlead), m, ``z`` up.
        L: unstrained length, m.
        cable: the material, every field an array (``rho_fluid = 0`` for a dry cable,
            ``A_displaced = A`` when not given).
        seabed: friction and depth, arrays.
        w: net weight per unit length in the fluid, eq. (M1), N/m (may be < 0), rounded
            once where the inputs are prepared (the rule ``w != 0`` checks that value).
        valid: lanes that obey the rules.
    """

    x: jax.Array
    z: jax.Array
    L: jax.Array
    cable: Cable
    seabed: Seabed
    w: jax.Array
    valid: jax.Array

    @classmethod
    def prepare(cls, caller, x, z, L, cable, seabed, seabed_given=True) -> MooringInputs:
        """Broadcast and check: the input layer's domain rule (``prepare_inputs``, which
        holds ``friction >= 0`` and ``depth >= 0``), plus the ``(x, z)`` end not below the
        seabed (with a seabed) and a net weight that is not zero; ``ValueError`` for eager
        values that break one, naming the argument."""
        if not seabed_given:
            seabed = Seabed(0.0, 0.0)
        a, valid, material, sea, w = _prepare_line(caller, cable, seabed, x=x, z=z, L=L)
        inputs = cls(a["x"], a["z"], a["L"], material, sea, w, valid)
        rules = {
            "z": (
                a["z"] >= -a["depth"] if seabed_given else jnp.isfinite(a["z"]),
                "must be >= -seabed.depth (the end above the seabed)",
            ),
            "rho_fluid": (inputs.w != 0, "must leave a net weight per length that is not zero"),
        }
        _raise_broken(caller, a, rules)
        for ok, _ in rules.values():
            valid &= ok
        return dataclasses.replace(inputs, valid=valid)

    def sanitized(self) -> MooringInputs:
        """Invalid lanes replaced by a harmless valid line (``_STAND_IN``, else 1)."""
        a = dict(x=self.x, z=self.z, L=self.L, **_cable_fields(self.cable))
        a.update(friction=self.seabed.friction, depth=self.seabed.depth)
        s = {k: jnp.where(self.valid, v, _STAND_IN.get(k, 1.0)) for k, v in a.items()}
        return MooringInputs(
            s["x"],
            s["z"],
            s["L"],
            _material(s),
            Seabed(s["friction"], s["depth"]),
            jnp.where(self.valid, self.w, 1.0),
            self.valid,
        )

    @property
    def EA(self) -> jax.Array:
        """Axial stiffness, N."""
        return self.cable.E * self.cable.A


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ProfileInputs:
    """The inputs of a mooring line's shape and tension along it (a pytree): the tension
    ``(Fx, Fz)`` at the ``(x, z)`` end, the line, the seabed and the arc lengths ``s``.

    Invalid lanes (the input layer's rule, ``Fx < 0``, ``s`` outside ``[0, L]``, a zero
    net weight, a negative friction or depth) are masked, not raised.
    """

    Fx: jax.Array
    Fz: jax.Array
    L: jax.Array
    cable: Cable
    seabed: Seabed
    s: jax.Array
    w: jax.Array  # net weight per length, eq. (M1), N/m (as in ``MooringInputs``)
    valid: jax.Array

    @classmethod
    def prepare(cls, caller, Fx, Fz, L, cable, s, seabed) -> ProfileInputs:
        """Broadcast and check (``prepare_inputs``), with the validity mask."""
        a, valid, material, sea, w = _prepare_line(caller, cable, seabed, Fx=Fx, Fz=Fz, L=L, s=s)
        inputs = cls(a["Fx"], a["Fz"], a["L"], material, sea, a["s"], w, valid)
        valid &= (a["Fx"] >= 0) & (a["s"] >= 0) & (a["s"] <= a["L"]) & (inputs.w != 0)
        return dataclasses.replace(inputs, valid=valid)

    def sanitized(self) -> ProfileInputs:
        """Invalid lanes replaced by a harmless valid line (1, no friction, no depth)."""
        stand_in = dict(friction=0.0, depth=0.0)
        a = dict(Fx=self.Fx, Fz=self.Fz, L=self.L, s=self.s, **_cable_fields(self.cable))
        a.update(friction=self.seabed.friction, depth=self.seabed.depth)
        b = {k: jnp.where(self.valid, v, stand_in.get(k, 1.0)) for k, v in a.items()}
        return ProfileInputs(
            b["Fx"],
            b["Fz"],
            b["L"],
            _material(b),
            Seabed(b["friction"], b["depth"]),
            b["s"],
            jnp.where(self.valid, self.w, 1.0),
            self.valid,
        )

    @property
    def EA(self) -> jax.Array:
        """Axial stiffness, N."""
        return self.cable.E * self.cable.A


def solve_mooring(x, z, L, cable, seabed, method, basis, tol, max_iter, algorithm):
    """``jaxcable.solve`` for a seabed or a cable in a fluid (its dispatch target)."""
    from ._solve import check_options

    check_options(method, basis, algorithm, max_iter, tol)
    suspended = dict(method=method, basis=basis, tol=tol, max_iter=max_iter, algorithm=algorithm)
    if seabed is None:
        return _solve_wet(x, z, L, cable, suspended)
    return solve_seabed(
        x, z, L, cable, seabed, tol=tol, max_iter=max(max_iter, 60), _options=suspended
    )


def _solve_wet(x, z, L, cable, options):
    """A suspended line with a net weight of either sign: a buoyant one (``w < 0``) is the
    mirror image (``z -> -z``, ``w -> -w``) of a hanging one. ``psi`` is the mirrored
    line's (> 0) and ``chi`` is negated with it, so ``Fz = Fx sinh(+-(chi + psi))``."""

    from ._solve import in_buckets

    inputs = MooringInputs.prepare("solve", x, z, L, cable, Seabed(), seabed_given=False)
    options = tuple(sorted(options.items()))
    return in_buckets(_wet_arrays, inputs, options, small=_wet_arrays_small, pad_scalars=False)


def _wet(inputs: MooringInputs, options):
    from ._solution import Solution
    from ._solve import solve

    valid = inputs.valid
    s = inputs.sanitized()
    w = s.w
    sign = jnp.where(w < 0, -1.0, 1.0).astype(w.dtype)
    dry = Cable(mu=jnp.abs(w), E=s.EA, A=1.0, g=1.0)
    sol = solve(s.x, sign * s.z, s.L, dry, **dict(options))
    nan = jnp.asarray(jnp.nan, w.dtype)

    def out(value):
        return jnp.where(valid, value, nan)

    return Solution(
        Fx=out(sol.Fx),
        Fz=out(sign * sol.Fz),
        Fz_O=out(sign * sol.Fz_O),
        psi=out(sol.psi),
        chi=out(sign * sol.chi),
        iterations=sol.iterations,
        status=jnp.where(valid, sol.status, Status.INVALID_INPUT).astype(jnp.int8),
    )


def solve_seabed(
    x: ArrayLike,
    z: ArrayLike,
    L: ArrayLike,
    cable: Cable,
    seabed: Seabed,
    *,
    tol: float | None = None,
    max_iter: int = 60,
    _options=None,
) -> SeabedSolution:
    """Tension of mooring lines with a horizontal seabed (``jaxcable.solve(..., seabed=)``).

    The O end (anchor) is at the origin, the other end at ``(x, z)`` (m, ``x > 0``, ``z`` up,
    ``z >= -seabed.depth``); ``L`` is the unstrained length and ``cable`` the material, whose
    net weight per length in the fluid (``cable.w``) may be negative (a buoyant line,
    solved as the mirror image of a hanging one; it never rests on the seabed). Where the
    suspended line would pass below the seabed, part of it rests there: with friction
    (``seabed.friction``, anchor on the seabed) the tension falls along the laid part
    toward the anchor, to zero when friction takes it all. Lines wholly on the seabed, and
    slack lines hanging vertically from the ``(x, z)`` end onto the seabed (``Fx = 0``),
    are included. Inputs broadcast; works under ``jit`` and ``vmap``; differentiable in
    every input (``Cable`` and ``Seabed`` fields included) through the implicit-function
    rule of the root (M5). The forces are continuous across the touchdown switch; their
    derivatives are one-sided there and at the friction kink.

    Returns:
        ``SeabedSolution``. Traced lanes that break the domain rule hold NaN with
        ``Status.INVALID_INPUT``.

    Raises:
        ValueError: eager inputs that break the domain rule, naming the argument.

    Examples:
        A chain with part of its 100 m resting on a seabed through the anchor:

        >>> import jaxcable
        >>> chain = jaxcable.Cable(mu=100.0, E=1e9, A=1e-2)
        >>> sol = jaxcable.solve(80.0, 40.0, 100.0, chain, seabed=jaxcable.Seabed())
        >>> print(f"Fx = {float(sol.Fx):.1f} N, Fz = {float(sol.Fz):.1f} N")
        Fx = 22566.9 N, Fz = 57363.1 N
    """
    from ._solve import check_tol, in_buckets

    check_tol(tol)
    if not (isinstance(max_iter, int) and max_iter >= 1):
        raise ValueError(f"max_iter must be a positive int, got {max_iter!r}")
    inputs = MooringInputs.prepare("solve", x, z, L, cable, seabed)
    options = None if _options is None else tuple(sorted(_options.items()))
    return in_buckets(
        _solve_arrays,
        inputs,
        (tol, max_iter, options),
        small=_solve_arrays_small,
        pad_scalars=False,
    )


def _on_seabed(inputs: MooringInputs, static) -> SeabedSolution:
    tol, max_iter, options = static
    valid = inputs.valid
    s = inputs.sanitized()
    out = line_forces(
        s.x,
        s.z,
        s.L,
        s.w,
        s.EA,
        s.seabed.friction,
        s.seabed.depth,
        tol=tol,
        max_iter=max_iter,
    )
    nan = jnp.asarray(jnp.nan, inputs.x.dtype)
    fields = {k: jnp.where(valid, v, nan) for k, v in out.items() if k not in _DISCRETE}
    fields["touchdown"] = out["touchdown"] & valid
    fields["iterations"] = jnp.where(valid, out["iterations"], 0)
    fields["status"] = jnp.where(valid, out["status"], Status.INVALID_INPUT).astype(jnp.int8)
    return SeabedSolution(**fields)


_DISCRETE = ("touchdown", "iterations", "status")

# Compiled (options static); eager calls go through ``_solve.in_buckets``, whose small sizes
# take the ``lean_jit`` builds (the same bits: tests/test_seabed.py).
_wet_arrays = jax.jit(_wet, static_argnums=(1,))
_wet_arrays_small = lean_jit(_wet, static_argnums=(1,))
_solve_arrays = jax.jit(_on_seabed, static_argnums=(1,))
_solve_arrays_small = lean_jit(_on_seabed, static_argnums=(1,))


# ---------------------------------------------------------------------------------------
# Shape and tension along the line (eqs. (M7)-(M8)).
# ---------------------------------------------------------------------------------------


def _arc(H, V0, s, w, EA):
    """Position of a suspended stretch after unstrained length ``s`` from a point where the
    vertical tension is ``V0`` (horizontal ``H >= 0``; ``H = 0`` is a vertical part)."""
    pos = H > 0
    Hs = jnp.where(pos, H, 1.0)
    return _arc_from(H, V0, asinh(V0 / Hs), jnp.hypot(H, V0), s, w, EA)


def _arc_from(H, V0, asinh0, T0, s, w, EA):
    """``_arc`` with the start's ``asinh(V0 / H)`` and tension ``T0`` given (computed once
    per line, not once per point), eq. (M7)."""
    V = V0 + w * s
    pos = H > 0
    Hs = jnp.where(pos, H, 1.0)
    dx = jnp.where(pos, (H / w) * (asinh(V / Hs) - asinh0), 0.0)
    T = jnp.hypot(H, V)
    dz = (T - T0) / w
    return dx + H * s / EA, dz + (V0 * s + 0.5 * w * s * s) / EA, T


def line_points(x, z, L, w, EA, friction, depth, Fx, Fz, s, seabed=True):
    """``(x(s), z(s), T(s))`` at unstrained arc length ``s`` from O of a line with tension
    ``(Fx, Fz)`` at the ``(x, z)`` end; arrays broadcast, ``w`` of either sign.

    The parts: from O a stretch hanging to the seabed (its length from (M6); none with
    the anchor on the seabed), the laid part (stretched by the tension (M3); a slack
    line's laid part, longer than the span, is drawn straight to below the end and its
    excess folded there), and the stretch rising to ``(x, z)``. A suspended line is one
    stretch from O, eq. (15.1).
    """
    given = [a for a in (x, z) if a is not None]
    dtype = jnp.result_type(*given, L, w, EA, friction, depth, Fx, Fz, s, float)
    L, w, EA, friction, depth, Fx, Fz, s = (
        jnp.asarray(a, dtype) for a in (L, w, EA, friction, depth, Fx, Fz, s)
    )
    x = None if x is None else jnp.asarray(x, dtype)
    z = None if z is None else jnp.asarray(z, dtype)
    up = w < 0
    sign = jnp.where(up, -1.0, 1.0).astype(dtype)
    wa = jnp.abs(w)
    H, VB = Fx, sign * Fz
    zs = None if z is None else sign * z
    W = wa * L
    e = W / EA
    hA = depth / L
    h = H / W
    vA = jnp.where(
        h > 0, hanging_weight(jnp.where(h > 0, h, 1.0), hA, e), hanging_weight_slack(hA, e)
    )
    vA = vA * W
    VO = VB - W  # the suspended line's vertical tension at O
    below = (VO < 0) & (VB > 0)
    drop = L * low_point_drop(jnp.where(below, h, 1.0), jnp.where(below, VO / W, -1.0), e)
    contact = ~up & below & (drop > depth) & (VB + vA <= W * (1.0 + 1e-12)) & seabed
    sA = jnp.where(contact, vA / wa, L)  # unstrained end of the part hanging from O
    laid = jnp.where(contact, jnp.maximum(L - (vA + VB) / wa, 0.0), 0.0)
    sB = sA + laid  # where the line leaves the seabed toward (x, z)
    V0 = jnp.where(contact, -vA, VO)
    # Each point lies on the part hanging from O (the whole line when suspended), on the
    # laid part, or on the part rising from the seabed (vertical tension 0 at its start):
    # one arc per point, from its part's start.
    hanging = ~contact | (s < sA)
    pos = H > 0
    Hs = jnp.where(pos, H, 1.0)
    asinh_O, T_O = asinh(V0 / Hs), jnp.hypot(H, V0)
    xA, _, _ = _arc_from(H, V0, asinh_O, T_O, sA, wa, EA)
    # Laid part: tension falls from H at sB by c w per metre toward O, not below 0.
    c = jnp.where(depth > 0, 0.0, friction)
    t = jnp.clip(s - sA, 0.0, laid)
    cw = c * wa
    reaches = cw * laid > H
    t0 = jnp.where(reaches, laid - H / jnp.where(reaches, cw, 1.0), 0.0)
    tension = jnp.maximum(H - cw * (laid - t), 0.0)
    stretch = jnp.where(t > t0, (t - t0) * (H - cw * laid) + 0.5 * cw * (t * t - t0 * t0), 0.0)
    # Rising part, placed so that it ends exactly at (x, z).
    r = jnp.clip(s - sB, 0.0, L - sB)
    zero = jnp.zeros_like(H)
    xE, zE, _ = _arc_from(H, zero, zero, jnp.abs(H), L - sB, wa, EA)
    xp, zp, Tp = _arc_from(
        H,
        jnp.where(hanging, V0, 0.0),
        jnp.where(hanging, asinh_O, 0.0),
        jnp.where(hanging, T_O, jnp.abs(H)),
        jnp.where(hanging, jnp.minimum(s, sA), r),
        wa,
        EA,
    )
    t_end = laid
    whole = jnp.where(
        t_end > t0, (t_end - t0) * (H - cw * laid) + 0.5 * cw * (t_end**2 - t0**2), 0.0
    )
    # Without the end position (profile from forces), the laid part is drawn unfolded.
    x_touch = xA + laid + whole / EA if x is None else x - xE
    # A slack laid part (H = 0) spans only up to below the end; the rest is folded there.
    x2 = jnp.minimum(xA + t + stretch / EA, x_touch)
    xs = jnp.where(hanging, xp, jnp.where(s <= sB, x2, x_touch + xp))
    rise = -depth + zp if z is None else zs - zE + zp
    zs_ = jnp.where(hanging, zp, jnp.where(s <= sB, 0.0 - depth, rise))
    Ts = jnp.where(hanging, Tp, jnp.where(s <= sB, tension, Tp))
    return xs, sign * zs_, Ts


def _profile_inputs(caller, Fx, Fz, L, cable, s, seabed):
    present = seabed is not None
    seabed = Seabed() if seabed is None else seabed
    inputs = ProfileInputs.prepare(caller, Fx, Fz, L, cable, s, seabed)
    b = inputs.sanitized()
    out = line_points(
        None,
        None,
        b.L,
        b.w,
        b.EA,
        b.seabed.friction,
        b.seabed.depth,
        b.Fx,
        b.Fz,
        b.s,
        present,
    )
    return tuple(jnp.where(inputs.valid, v, jnp.nan) for v in out)


def seabed_profile(Fx, Fz, L, cable, s, seabed):
    """``jaxcable.profile(..., seabed=)``: position ``(x(s), z(s))`` of a mooring line with
    tension ``(Fx, Fz)`` at its ``(x, z)`` end (e.g. from ``solve(..., seabed=)``): the part
    hanging from O (with a seabed below O), the laid part on the seabed (``z = -depth``,
    stretched by its tension), and the part rising to the end. A slack line's laid part
    (``Fx = 0``) is drawn at its full length (its fold is not known from the forces).

    Examples:
        >>> import jax.numpy as jnp
        >>> import jaxcable
        >>> chain = jaxcable.Cable(mu=100.0, E=1e9, A=1e-2)
        >>> sea = jaxcable.Seabed(friction=0.5)
        >>> sol = jaxcable.solve(80.0, 40.0, 100.0, chain, seabed=sea)
        >>> x, z = jaxcable.profile(sol.Fx, sol.Fz, 100.0, chain, jnp.array([20.0, 100.0]),
        ...                         seabed=sea)
        >>> print(jnp.round(x, 4), jnp.round(z, 4))
        [20.0146 80.    ] [ 0. 40.]
    """
    xs, zs, _ = _profile_inputs("profile", Fx, Fz, L, cable, s, seabed)
    return xs, zs


def seabed_tension_along(Fx, Fz, L, cable, s, seabed):
    """``jaxcable.tension_along(..., seabed=)``: tension magnitude at arc length ``s``, N,
    along a mooring line (on the laid part it falls toward O by friction, eq. (M3))."""
    return _profile_inputs("tension_along", Fx, Fz, L, cable, s, seabed)[2]
