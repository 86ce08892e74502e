"""The CPU-specific arithmetic of the solve, behind one switch (``Options.fast``).

XLA on CPU evaluates some operations slowly or in ways that cost the fused loops their
vector code; the solve's hot paths therefore use, when ``fast`` is on (the default):

* ``log`` and ``log1p`` as vector arithmetic (about 2 ulp): the argument is reduced with
  ``frexp`` (bit operations) and the series of ``2 atanh(s) = log((1 + s)/(1 - s))`` is
  summed for ``|s| <= 3 - 2 sqrt(2) = 0.1716``; XLA's own calls are scalar functions on
  CPU, and the solve takes a logarithm about ten times per cable. Both carry a
  ``custom_jvp`` (``d log(x) = dx / x``). ``log_rough`` is the shorter series the guesses
  use.
* ``log_split``: ``log(S) = log1p(a) + b`` exactly, so that one ``log1p`` call serves a
  ``where`` whose other branch needs ``log1p`` of a small number.
* ``frexp`` from the bits alone, with ``jnp.frexp``'s derivative.
* ``stored``: values XLA computes once instead of inside each consumer (XLA on CPU has
  no multi-output fusion), and ``barrier``, XLA's optimisation barrier, which keeps it
  from rewriting ``1 / exp(a)`` as a second ``exp(-a)``.
* the float32 guess of float64 input (``jaxcable._guess.narrowed_guess``) is switched here
  too (``Kernels.narrow``).
* ``new_frozen``: a frozen dataclass built by filling its ``__dict__`` (host side; every
  jitted call returning a ``Solution`` builds one).
* ``lean_jit``: programs for small eager calls built with XLA's older elementwise emitters
  on CPU (``LEAN_COMPILER_OPTIONS``), which compile each fused kernel with far less work
  (the solve's bits unchanged; other programs' may differ in the last digit); large
  batches keep the default emitters, whose code runs faster.

``PLAIN`` (``fast=False``) is the same computation in plain ``jax.numpy``: no barrier, no
stored values, ``jnp.log``/``jnp.log1p``, the guess in the input's dtype. Its answers agree
with the fast path's to a few ulp (tested over the chapter's set and the hard sets); it
is the reference the tests compare against and the path to use on an accelerator.

Subnormal arguments count as zero, as everywhere in XLA on CPU, which flushes them.
"""

from __future__ import annotations

import dataclasses
import functools
import re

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


def log_split(S):
    """``(a, b)`` with ``log(S) = log1p(a) + b`` for ``S > 0``, exactly: ``S = m 2^n``,
    ``m`` in [1/2, 1), ``a = m - 1`` (exact, Sterbenz), ``b = n log 2``."""
    mantissa, exponent = frexp(S)
    return mantissa - 1.0, exponent * _LOG_2


def new_frozen(cls, fields):
    """An instance of the frozen dataclass ``cls`` with ``fields`` (a dict, or pairs), its
    ``__dict__`` filled directly instead of one ``object.__setattr__`` per field."""
    instance = object.__new__(cls)
    instance.__dict__.update(fields)
    return instance


def _identity(*values):
    return values if len(values) > 1 else values[0]


#: XLA options of the programs ``lean_jit`` builds on CPU: the elementwise emitters that
#: preceded the MLIR fusion emitters. Every fused kernel is a separate compilation, and the
#: older emitters do much less work per kernel; their elementwise arithmetic is the same (the
#: solve's bits, tested against the default emitters; other programs' may differ in the last
#: digit), their vector code slower for large arrays.
LEAN_COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


def _lean_options(backend: str) -> tuple:
    """``LEAN_COMPILER_OPTIONS`` as items where ``backend`` is CPU and this XLA knows them
    (``lean_jit`` finds out at its first compilation), else empty."""
    if backend != "cpu" or _LEAN_REFUSED:
        return ()
    return tuple(sorted(LEAN_COMPILER_OPTIONS.items()))


#: Set when XLA refused ``LEAN_COMPILER_OPTIONS`` (an XLA without them): default emitters.
_LEAN_REFUSED = False


def _refused(err: Exception) -> bool:
    """Whether ``err`` is XLA refusing an unknown compiler option (raised at compilation,
    before anything runs)."""
    return "compile option" in str(err)


def lean_jit(fn, **jit_kwargs):
    """``jax.jit(fn, **jit_kwargs)``, whose programs are built with
    ``LEAN_COMPILER_OPTIONS`` on the CPU backend (where XLA knows them): for small eager
    calls, whose time is mostly compilation. Under an outer ``jit`` (a tracer) it is
    ``fn`` inlined into that program, as any ``jax.jit``.

    While jaxcable's compilation cache is on (``jaxcable._cache.program_dir``), its
    programs go through the store of exported programs (``_cache.stored_program``), so a
    later process does not trace them again."""
    default = jax.jit(fn, **jit_kwargs)
    lean = {}
    static = tuple(jit_kwargs.get("static_argnums", ()))
    # The function's full name keys its stored programs (two functions never share one).
    qualified = f"{getattr(fn, '__module__', '')}.{getattr(fn, '__qualname__', 'program')}"
    name = re.sub(r"\W+", "_", qualified).strip("_") or "program"

    @functools.wraps(fn)
    def call(*args, **kwargs):
        global _LEAN_REFUSED
        options = _lean_options(jax.default_backend())
        # Under an outer trace, compiler options are refused (they belong to the outer jit).
        if not options or kwargs or not _all_concrete(args):
            return default(*args, **kwargs)
        try:
            program = _stored(fn, name, args, static, options)
            if program is not None:
                return program(*(a for i, a in enumerate(args) if i not in static))
            if options not in lean:
                lean[options] = jax.jit(fn, **jit_kwargs, compiler_options=dict(options))
            return lean[options](*args)
        except Exception as err:
            if not _refused(err):
                raise
            _LEAN_REFUSED = True
            return default(*args)

    return call


def _stored(fn, name, args, static, options):
    """``fn`` for ``args`` from the store of exported programs, or None (store off)."""
    from ._cache import program_dir, stored_program

    if program_dir() is None:
        return None
    fixed = {i: args[i] for i in static}
    dynamic = [a for i, a in enumerate(args) if i not in static]

    def make():
        def program(*values):
            values = iter(values)
            return fn(*(fixed[i] if i in fixed else next(values) for i in range(len(args))))

        return jax.jit(program)

    return stored_program(
        name, make, dynamic, static=repr(tuple(fixed.items())), compiler_options=options
    )


def _all_concrete(args) -> bool:
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree.leaves(args))


@dataclasses.dataclass(frozen=True)
class Kernels:
    """The switchable operations of the solve: ``FAST`` (the CPU tricks above) or
    ``PLAIN`` (``jax.numpy`` as written). Use ``kernels(fast)``."""

    fast: bool

    def stored(self, *values):
        """``values`` unchanged; computed once and stored (``fast``), see ``stored``."""
        return stored(*values) if self.fast else _identity(*values)

    def barrier(self, value):
        """``value`` behind XLA's optimisation barrier (``fast``), else itself."""
        return jax.lax.optimization_barrier(value) if self.fast else value

    def log(self, x):
        return log(x) if self.fast else jnp.log(x)

    def log1p(self, x):
        return log1p(x) if self.fast else jnp.log1p(x)

    def log_rough(self, x):
        """A logarithm good enough for guesses (positive finite ``x``)."""
        return log_rough(x) if self.fast else jnp.log(x)

    def log1p_or_log(self, use_log1p, a, S):
        """``(value, offset)`` with ``value + offset`` equal to ``log1p(a)`` where
        ``use_log1p`` and to ``log(S)`` elsewhere (``S > 0`` there); the fast path makes
        it one ``log1p`` call (``log_split``), the plain path two calls and offset 0."""
        if self.fast:
            arg, offset = log_split(S)
            return log1p(jnp.where(use_log1p, a, arg)), offset
        # Double where: the branch not taken sees a harmless argument.
        value = jnp.where(use_log1p, jnp.log1p(a), jnp.log(jnp.where(use_log1p, 1.0, S)))
        return value, 0.0

    @property
    def narrow(self) -> bool:
        """Whether float64 input takes its guess in float32 (``narrowed_guess``)."""
        return self.fast


FAST = Kernels(True)
PLAIN = Kernels(False)


def kernels(fast: bool) -> Kernels:
    """``FAST`` or ``PLAIN``."""
    return FAST if fast else PLAIN
