"""Initial guesses for the root psi of eq. (15.8): the chapter's (15.12)-(15.15) and ours.

Guesses need no more accuracy than the root iteration can use, so they are built from
cheap operations; ``ops`` (``jaxcable._fast``) supplies the logarithm (a short series on
the fast path) and the float32 narrowing.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._fast import FAST, Kernels

#: Basis constants of eq. (15.14): power basis a (k - 1)^b, and acosh basis a acosh(k).
BASES = {"power": (2.120, 0.413), "acosh": (1.666, None)}


def _asinh_pos(t, ops: Kernels = FAST):
    """``asinh(t)`` for t >= 0, as one log and one sqrt (guess accuracy only); ``log(2 t)``
    for large t, where ``t * t`` would overflow."""
    big = t > 1e8
    return ops.log_rough(jnp.where(big, 2.0 * t, t + jnp.sqrt(jnp.where(big, 0.0, t * t) + 1.0)))


def basis_start(k, basis: str, k_minus_1=None, ops: Kernels = FAST):
    """The basis function of eq. (15.14) (before its fixed-point iterations), for k > 1;
    ``k_minus_1``, if given, is ``k - 1`` formed more accurately than from ``k``."""
    a, b = BASES[basis]
    km1 = jnp.maximum(k - 1.0 if k_minus_1 is None else k_minus_1, 0.0)
    if basis == "power":
        positive = km1 > 0
        # exp(b log(.)) rather than ** b, which XLA evaluates slowly on CPU.
        return a * jnp.where(
            positive, jnp.exp(b * ops.log_rough(jnp.where(positive, km1, 1.0))), 0.0
        )
    return a * jnp.arccosh(jnp.maximum(k, 1.0))


def chapter_guesses(x_m, z_m, eps, basis: str = "power", ops: Kernels = FAST):
    """The chapter's two starting points ``(psi_0, psi_1)`` (Sect. 15.4).

    k > 1 (eq. 15.12): ``psi_0`` from (15.14), three fixed-point iterations of
    ``psi = asinh(k psi)`` (15.13) from the basis, and ``psi_1`` from the Taylor step
    (15.15). 0 < k <= 1: ``psi_0 = 0``, ``psi_1 = eps / sqrt(x_m^2 + z_m^2)``.
    """
    k = jnp.sqrt(jnp.maximum(1.0 - z_m * z_m, 0.0)) / x_m
    sag = k > 1.0
    ks = jnp.where(sag, k, 2.0)
    psi0 = basis_start(ks, basis, ops=ops)
    for _ in range(3):
        psi0 = jnp.arcsinh(ks * psi0)
    sh, ch = jnp.sinh(psi0), jnp.cosh(psi0)
    psi1 = psi0 * (1.0 + (ks * psi0 - sh) / (ch * psi0 - sh))
    taut1 = eps / jnp.sqrt(x_m * x_m + z_m * z_m)
    return jnp.where(sag, psi0, 0.0), jnp.where(sag, psi1, taut1)


def quartic_guess(x_m, eps, rm1, steps: int = 5, ops: Kernels = FAST):
    """Positive root of the small-psi quartic of section 4 of docs/theory.md,

        Q(psi) = x_m^2 psi^4 / 3 + (r^2 - 1) psi^2 - 2 eps psi - eps^2 = 0,

    i.e. ``r^2 + x_m^2 psi^2 / 3 = (1 + eps/psi)^2`` (one positive root, by Descartes).

    Q is convex and increasing right of the root, so Newton from an upper bound descends
    monotonically onto it. Two upper bounds, the smaller taken:
    ``sqrt(max(1 - r^2, 0) / a) + (4 eps / a)^(1/3) + eps`` with ``a = x_m^2 / 3`` (each
    term dominates one balance: inextensible sag, sag with stretch, pure stretch), and
    ``eps / (r - 1)`` for a stretched chord (r > 1), from ``(1 + eps/psi)^2 >= r^2``.
    """
    a = x_m * x_m / 3.0
    r_minus_1 = rm1 / (jnp.sqrt(1.0 + rm1) + 1.0)
    stretched = r_minus_1 > 0
    # exp(log(.)/3) is cheaper than cbrt on CPU; the bound needs no last-ulp accuracy.
    bound = jnp.sqrt(jnp.maximum(-rm1, 0.0) / a) + jnp.exp(ops.log_rough(4.0 * eps / a) / 3.0)
    bound = bound + eps
    bound_stretch = eps / jnp.where(stretched, r_minus_1, 1.0)
    psi = jnp.where(stretched, jnp.minimum(bound, bound_stretch), bound)
    for _ in range(steps):
        p2 = psi * psi
        Q = ((a * p2 + rm1) * psi - 2.0 * eps) * psi - eps * eps
        dQ = (4.0 * a * p2 + 2.0 * rm1) * psi - 2.0 * eps
        psi = psi - Q / dQ
    return psi


def _slack_k(x_m, z_m, eps):
    """``k_eps = sqrt(1 - (z_m / (1 + eps))^2) / x_m`` of the slack-cable guess
    (``elastic_k_iterate``) and ``k_eps - 1``."""
    zr = z_m / (1.0 + eps)
    k = jnp.sqrt(jnp.maximum(1.0 - zr * zr, 0.0)) / x_m
    return k, k - 1.0


def _cancelling(x_m, z_m, eps, rm1):
    """The guesses' inputs that cancel: ``k`` and ``k - 1`` (``_slack_k``, from
    ``1 - (z_m / (1 + eps))^2``) and ``z_m^2 - 1 = rm1 - x_m^2``. ``narrowed_guess``
    forms them in float64 before narrowing to float32.

    In float32 ``1 + eps`` may round to 1 and ``1 - zr^2`` to 0 (a stiff cable along a
    vertical chord of length L), so there ``1 - zr^2`` is formed as
    ``(eps (2 + eps) - (z_m^2 - 1)) / (1 + eps)^2``, the same quantity without the
    cancellation (float64 keeps the direct form, whose bits the tests pin)."""
    excess_times = rm1 - x_m * x_m
    if x_m.dtype == jnp.float64:
        return (*_slack_k(x_m, z_m, eps), excess_times)
    one_plus = 1.0 + eps
    one_minus_zr2 = (eps * (2.0 + eps) - excess_times) / (one_plus * one_plus)
    k = jnp.sqrt(jnp.maximum(one_minus_zr2, 0.0)) / x_m
    return k, k - 1.0, excess_times


def elastic_k_iterate(x_m, z_m, eps, basis, steps, k, k_minus_1, ops: Kernels = FAST):
    """Slack-cable guess: eq. (15.12)-(15.14) with the strain of the cable included, and
    ``exp(-2 psi) - 1`` at its last Newton iterate.

    For large psi, ``tanh(psi) ~ 1`` in (15.8) gives ``sinh(psi) / (eps + psi) = k_eps``
    with ``k_eps = sqrt(1 - (z_m / (1 + eps))^2) / x_m`` (``k``, and ``k_minus_1`` formed
    without cancellation), the elastic form of (15.12); with eps = 0 it is the chapter's
    ``sinh(psi)/psi = k``. It is solved by ``steps`` Newton steps on
    ``log(sinh psi) - log(eps + psi) - log(k_eps)``, nearly linear for large psi, from
    the chapter's basis start (15.14). NaN where ``k_eps <= 1 + 1e-6`` (no sag, or so
    little that the quartic models it better).

    ``exp(.) - 1`` rather than ``expm1``: XLA on CPU calls ``expm1`` as a scalar function,
    which keeps the whole fused loop from vectorising; here psi > 2e-3 (k > 1 + 1e-6), so
    the difference loses at most 2e-14 relative, far below what a guess needs."""
    usable = k_minus_1 > 1e-6  # nearer k = 1 the quartic is the right model
    ks = jnp.where(usable, k, 2.0)
    inv_k = 1.0 / ks
    psi = _asinh_pos(ks * basis_start(ks, basis, jnp.where(usable, k_minus_1, 1.0), ops), ops)
    em1 = jnp.exp(-2.0 * psi) - 1.0
    for _ in range(steps):
        em1 = jnp.exp(-2.0 * psi) - 1.0
        r = 1.0 / (eps + psi)
        phi = psi + ops.log_rough(-0.5 * em1 * r * inv_k)  # one log per step
        # phi' = coth(psi) - r = (2 + em1 + em1 r) / (-em1): two divisions per step.
        psi = jnp.maximum(psi - phi * (-em1) / (2.0 + em1 + em1 * r), 0.5 * psi)
    return jnp.where(usable, psi, jnp.nan), em1


def vertical_stretch_guess(x_m, z_m, eps, excess_times, ops: Kernels = FAST):
    """Guess for a stretched, nearly vertical cable (``|z_m| > 1``, tiny ``x_m``).

    Dropping the x-term of (15.8) leaves ``|z_m| tanh(psi) / (eps + tanh(psi)) = 1``, so
    ``tanh(psi) = eps / (|z_m| - 1)``; ``|z_m| - 1`` is taken without cancellation from
    ``excess_times = z_m^2 - 1``, formed as ``rm1 - x_m^2`` (``_cancelling``). NaN where
    ``|z_m| - 1 <= eps`` (then the x-term cannot be dropped).

    Returns:
        ``(psi, error)``: the guess and an estimate of its relative error, the dropped
        ``u^2 = (x_m sinh(psi) / (eps + psi))^2`` over ``psi d(v^2)/dpsi``.
    """
    # |z_m| - 1 = (z_m^2 - 1) / (|z_m| + 1); divisions are merged (XLA stores each
    # division's result as an array of its own).
    t = eps * (jnp.abs(z_m) + 1.0) / jnp.where(excess_times > 0, excess_times, 1.0)
    usable = (excess_times > 0) & (t < 1.0)
    t = jnp.where(usable, t, 0.5)
    # atanh(t), by its series for small t, where the log of (1 + t) / (1 - t) keeps only
    # about ulp / t of relative accuracy (none in float32 below t ~ 1e-7: stiff cables
    # stretched along a vertical chord).
    t2 = t * t
    series = t * (1.0 + t2 * (1.0 / 3.0 + t2 * (0.2 + t2 / 7.0)))
    psi = jnp.where(t < 0.01, series, 0.5 * ops.log_rough((1.0 + t) / (1.0 - t)))
    # u^2 = (x_m t / (sqrt(1 - t^2) (eps + psi)))^2 (sinh(atanh t) = t / sqrt(1 - t^2)) over
    # psi d(v^2)/dpsi = 2 psi eps (1 - t^2) / (t (eps + t)), as one quotient.
    # With t / (eps + psi) formed first no factor underflows in float32 (stiff cables:
    # t and eps near 1e-13 would put t^3 and eps psi^2 below float32's range).
    one_minus_t2 = 1.0 - t * t
    ratio = t / (eps + psi)
    error = (x_m * x_m * t * ratio * ratio * (eps + t)) / (2.0 * psi * eps * one_minus_t2**2)
    return jnp.where(usable, psi, jnp.nan), jnp.where(usable, error, jnp.inf)


def robust_guess(x_m, z_m, eps, rm1, basis: str = "power", cancelling=None, ops: Kernels = FAST):
    """Our starting point: the best-modelled of three guesses.

    The quartic drops terms of relative size ~psi^2 / 15 in psi; the k-guess replaces
    ``tanh(psi)`` by 1 next to eps, which changes the z-term of (15.8) by about
    ``2 z_m^2 eps (coth(psi) - 1)``, a relative error in psi of that over
    ``psi df/dpsi ~ (2/3) x_m^2 psi^2 + 2 eps / psi``; the vertical-stretch guess drops
    the x-term (see ``vertical_stretch_guess``). The guess with the smallest
    estimated error is taken. ``cancelling``: the output of ``_cancelling``, if formed
    already (in a wider dtype).
    """
    if cancelling is None:
        cancelling = _cancelling(x_m, z_m, eps, rm1)
    k, k_minus_1, excess_times = cancelling
    quartic = quartic_guess(x_m, eps, rm1, ops=ops)
    slack, em1 = elastic_k_iterate(x_m, z_m, eps, basis, 2, k, k_minus_1, ops)
    ok = jnp.isfinite(slack)
    psi_k = jnp.where(ok, slack, 1.0)
    # coth - 1 = 2 e2 / (1 - e2), e2 = exp(-2 psi), at the last Newton iterate (close
    # enough for an error estimate; saves an exp).
    # The error as one quotient: 2 z_m^2 eps (coth - 1) / ((2/3) x_m^2 psi^2 + 2 eps / psi).
    numerator = -4.0 * z_m * z_m * eps * (1.0 + em1) * psi_k
    denominator = em1 * ((2.0 / 3.0) * x_m * x_m * psi_k**3 + 2.0 * eps)
    k_error = jnp.where(ok, numerator / jnp.where(ok, denominator, 1.0), jnp.inf)
    q_error = jnp.where(jnp.isfinite(quartic), quartic * quartic / 15.0, jnp.inf)
    psi_v, v_error = vertical_stretch_guess(x_m, z_m, eps, excess_times, ops)
    use_k = ok & (k_error < q_error)
    best, best_error = jnp.where(use_k, psi_k, quartic), jnp.minimum(k_error, q_error)
    return jnp.where(v_error < best_error, psi_v, best)


#: float64 cables with ``x_m >= NARROW_X_M`` and ``eps`` in ``NARROW_EPS`` take their guess
#: in float32 (``narrowed_guess``): there every float32 intermediate of the guess stays
#: a normal number (the robustness domain, x_m >= 1e-6 and 1e-14 <= eps <= 1, lies inside).
NARROW_X_M = 2.0**-20
NARROW_EPS = (1e-16, 1e4)
#: In float32 the k-guess cannot resolve ``k - 1`` below this (``exp(-2 psi) - 1`` keeps
#: too few digits); ``narrowed_guess`` leaves those lanes to the quartic.
NARROW_K_MINUS_1 = 1e-4


def narrowed_guess(x_m, z_m, eps, rm1, basis: str = "power", ops: Kernels = FAST):
    """``robust_guess``, computed in float32 for float64 input where that is safe
    (``ops.narrow``, the fast path; else ``robust_guess`` itself).

    On CPU a float32 vector holds twice the lanes of a float64 one, and the guess is a
    large part of a solve. A guess only starts the float64 root iteration, which brackets
    the root, so its accuracy sets the number of updates and never the result; in float32
    it is as good as in float64 except for taut cables whose k-guess (``k`` near 1) loses
    digits, where the iteration may take one update more. Lanes outside the box
    ``x_m >= NARROW_X_M``, ``eps`` in ``NARROW_EPS``, or whose float32 guess is not finite
    and positive, take the float64 guess, computed (under ``lax.cond``) only when some lane
    needs it. Other dtypes: ``robust_guess`` itself. Arrays of every size take the same
    guess, so a batch gives the same bits however it is chunked or sharded.
    """
    if x_m.dtype != jnp.float64 or not ops.narrow:
        return robust_guess(x_m, z_m, eps, rm1, basis, ops=ops)
    theta = (x_m, z_m, eps, rm1)

    def narrowed(arrays):
        return tuple(a.astype(jnp.float32) for a in arrays)

    k, k_minus_1, excess_times = _cancelling(*theta)
    k_minus_1 = jnp.where(k_minus_1 > NARROW_K_MINUS_1, k_minus_1, 0.0)
    cancelling = narrowed((k, k_minus_1, excess_times))
    # Stored: the box test and the lax.cond below both read it, and XLA would otherwise
    # compute the guess inside each.
    narrow = ops.stored(robust_guess(*narrowed(theta), basis, cancelling, ops))
    narrow = narrow.astype(x_m.dtype)
    fits = (x_m >= NARROW_X_M) & (eps >= NARROW_EPS[0]) & (eps <= NARROW_EPS[1])
    fits &= jnp.isfinite(narrow) & (narrow > 0)

    def with_wide_lanes(narrow, fits, theta):
        return jnp.where(fits, narrow, robust_guess(*theta, basis, ops=ops))

    return jax.lax.cond(
        jnp.all(fits), lambda narrow, fits, theta: narrow, with_wide_lanes, narrow, fits, theta
    )
