"""Elementwise arithmetic for the solve's hot paths, written for XLA on CPU.

* ``log`` and ``log1p`` as vector arithmetic (about 2 ulp). XLA on CPU evaluates its own
  ``log`` at about 3.5 ns and ``log1p`` at about 4.7 ns per float64 element on the CPU of
  the README's benchmarks (scalar calls), against 1.4 ns for ``exp``; the solve takes a
  logarithm about ten times per cable. These reduce the argument with ``frexp`` (bit
  operations) and sum the series of ``2 atanh(s) = log((1 + s)/(1 - s))`` with
  ``|s| <= 3 - 2 sqrt(2) = 0.1716``: about 1.6 ns per element. Both carry a ``custom_jvp``
  (``d log(x) = dx / x``). ``log_rough`` is the shorter series the guesses use.
* ``frexp`` from the bits alone, with ``jnp.frexp``'s derivative.
* ``stored``: values XLA computes once instead of inside each consumer.

Subnormal arguments count as zero, as everywhere in XLA on CPU, which flushes them.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

_SQRT_HALF = float(np.sqrt(0.5))
_LOG_2 = float(np.log(2.0))


def _atanh_series(s, exponent, terms=None):
    """``exponent log 2 + 2 atanh(s)`` for ``|s| <= 0.1716`` (``s^2 <= 0.02944``)."""
    s2 = s * s
    # Terms s^(2k) / (2k + 1) until they fall below half an ulp: 10 in float64, 5 in float32.
    terms = terms or (10 if s.dtype == jnp.float64 else 5)
    series = 1.0 / (2 * terms + 1)
    for k in range(terms - 1, 0, -1):
        series = 1.0 / (2 * k + 1) + s2 * series
    return exponent * _LOG_2 + 2.0 * s * (1.0 + s2 * series)


@jax.custom_jvp
def frexp(u):
    """``(m, e)`` with ``u = m 2^e``, ``m`` in ``[1/2, 1)``, for positive normal ``u`` (as
    ``jnp.frexp``, from the bits alone: XLA on CPU flushes subnormal numbers, and callers
    handle zero, infinity and NaN). ``e`` has ``u``'s dtype."""
    if u.dtype == jnp.float64:
        bits, shift, bias, keep, half = jnp.uint64, 52, 1022, 0x800FFFFFFFFFFFFF, 0x3FE0000000000000
    else:
        bits, shift, bias, keep, half = jnp.uint32, 23, 126, 0x807FFFFF, 0x3F000000
    b = jax.lax.bitcast_convert_type(u, bits)
    exponent = ((b >> bits(shift)) & bits(0x7FF if shift == 52 else 0xFF)).astype(jnp.int32) - bias
    mantissa = jax.lax.bitcast_convert_type((b & bits(keep)) | bits(half), u.dtype)
    return mantissa, exponent.astype(u.dtype)


@frexp.defjvp
def _frexp_jvp(primals, tangents):
    (u,), (du,) = primals, tangents
    mantissa, exponent = frexp(u)
    # d(mantissa) = du 2^-e (as jnp.frexp's rule); the exponent is piecewise constant.
    power = jnp.ldexp(jnp.ones_like(u), -exponent.astype(jnp.int32))  # exact, unlike exp2
    return (mantissa, exponent), (du * power, jnp.zeros_like(exponent))


def _reduce(u):
    """``u = m 2^e`` with ``m`` in ``[sqrt(1/2), sqrt(2))``; returns ``s = (m-1)/(m+1)``, ``e``."""
    m, e = frexp(u)
    low = m < _SQRT_HALF
    m = jnp.where(low, 2.0 * m, m)
    e = e - low.astype(u.dtype)
    return (m - 1.0) / (m + 1.0), e


def _special(u, value):
    """IEEE results outside the positive finite numbers: log(0) = -inf, log(inf) = inf,
    log of a negative number or NaN = NaN."""
    value = jnp.where(u == jnp.inf, jnp.inf, value)
    value = jnp.where(u == 0, -jnp.inf, value)
    return jnp.where(u >= 0, value, jnp.nan)


@jax.custom_jvp
def log(x):
    """Natural logarithm, elementwise, to about 2 ulp (see the module docstring)."""
    s, e = _reduce(jnp.where((x > 0) & (x < jnp.inf), x, 1.0))
    return _special(x, _atanh_series(s, e))


@log.defjvp
def _log_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    return log(x), dx / x


@jax.custom_jvp
def log1p(x):
    """``log(1 + x)``, elementwise, to about 2 ulp of the result also for tiny ``x``.

    For ``x`` in ``(sqrt(1/2) - 1, sqrt(2) - 1)`` the series argument is
    ``s = x / (2 + x)`` exactly as written (no rounding of ``1 + x`` enters); elsewhere
    ``1 + x`` is reduced by ``frexp``, where its rounding is below an ulp of the result.
    """
    u = 1.0 + x
    near = (x > _SQRT_HALF - 1.0) & (x < 1.0 / _SQRT_HALF - 1.0)
    s_far, e_far = _reduce(jnp.where((u > 0) & (u < jnp.inf), u, 1.0))
    s = jnp.where(near, x / (2.0 + jnp.where(near, x, 0.0)), s_far)
    return _special(u, _atanh_series(s, jnp.where(near, 0.0, e_far)))


@log1p.defjvp
def _log1p_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    return log1p(x), dx / (1.0 + x)


def stored(*values):
    """``values`` unchanged, each divided by a runtime 1 (``sign(|v| + 1)``, not a
    constant XLA could fold).

    Why: XLA on CPU has no multi-output fusion. A value built from cheap arithmetic and
    used by several consumers is recomputed inside each of them, and the root iteration's
    state has up to seven consumers of one evaluation; a division, which XLA does not
    duplicate, makes it computed once and stored. The division is exact (``v / 1 = v``).
    """
    out = tuple(v / jnp.sign(jnp.abs(v) + 1.0) for v in values)
    return out if len(out) > 1 else out[0]


def log_rough(x):
    """Natural logarithm of positive finite ``x``, with an error below 1e-12 (relative
    where ``|log x| > 1``; float32: a few ulp) and no special values: for guesses, which
    need no more and call it often (seven series terms instead of ten)."""
    s, e = _reduce(x)
    return _atanh_series(s, e, 7 if x.dtype == jnp.float64 else 5)
