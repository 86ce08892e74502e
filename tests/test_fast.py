"""The CPU-specific arithmetic of ``jaxcable._fast`` (vectorised logarithms, frexp), chi,
against independent references (mpmath, NumPy), and the fast path against the plain one."""

import jax
import jax.numpy as jnp
import mpmath
import numpy as np
import pytest

import jaxcable
from jaxcable import _fast
from jaxcable._solve import _chi

mpmath.mp.dps = 40


def _relative_errors(values, exact):
    return np.array(
        [
            float(abs((mpmath.mpf(float(v)) - r) / r)) if r != 0 else abs(float(v))
            for v, r in zip(values, exact, strict=True)
        ]
    )


def _log_arguments(dtype, rng):
    info = np.finfo(dtype)
    wide = np.exp(rng.uniform(np.log(info.tiny), np.log(info.max), 1500))
    near_one = 1.0 + rng.uniform(-1e-6, 1e-6, 300)
    return np.concatenate([wide, rng.uniform(0.5, 2.0, 500), near_one, [info.tiny]]).astype(dtype)


def _log1p_arguments(dtype, rng):
    tiny = np.exp(rng.uniform(-60, -1, 800)) * rng.choice([-1.0, 1.0], 800)
    toward_minus_one = -1.0 + np.exp(rng.uniform(-20, -1, 300))
    large = np.exp(rng.uniform(0, 80, 500))
    edges = np.array([np.sqrt(0.5) - 1.0, np.sqrt(2.0) - 1.0])
    edges = np.concatenate([edges, np.nextafter(edges, 0.0), np.nextafter(edges, 1.0)])
    x = np.concatenate([tiny, toward_minus_one, large, rng.uniform(-0.5, 0.5, 500), edges])
    return x.astype(dtype)[x.astype(dtype) > -1]


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_log_and_log1p_match_mpmath_to_a_few_ulp(dtype):
    rng = np.random.default_rng(7)
    eps = float(np.finfo(dtype).eps)
    x = _log_arguments(dtype, rng)
    out = np.asarray(jax.jit(_fast.log)(jnp.asarray(x)))
    assert out.dtype == dtype
    exact = [mpmath.log(mpmath.mpf(float(v))) for v in x]
    assert _relative_errors(out, exact).max() <= 3 * eps
    # XLA on CPU treats subnormal numbers as zero (so does its own log in float64): the
    # result is then -inf, never above the logarithm of the smallest normal number.
    info = np.finfo(dtype)
    subnormal = jnp.asarray(np.array([info.smallest_subnormal, info.tiny / 3], dtype))
    assert (np.asarray(_fast.log(subnormal)) <= np.log(info.tiny)).all()
    y = _log1p_arguments(dtype, rng)
    out = np.asarray(jax.jit(_fast.log1p)(jnp.asarray(y)))
    exact = [mpmath.log1p(mpmath.mpf(float(v))) for v in y]
    assert _relative_errors(out, exact).max() <= 3 * eps


def test_special_values_follow_ieee():
    x = jnp.asarray([0.0, -0.0, jnp.inf, -1.0, -jnp.inf, jnp.nan, 1.0])
    expected = np.array([-np.inf, -np.inf, np.inf, np.nan, np.nan, np.nan, 0.0])
    both = jax.jit(lambda x: (_fast.log(x), _fast.log1p(x - 1.0)))  # one program
    log, log1p = both(x)
    np.testing.assert_array_equal(np.asarray(log), expected)
    np.testing.assert_array_equal(np.asarray(log1p), expected)


@jax.jit
def _log_derivatives(x):
    """The derivatives of the test below, jitted whole (one program; eager, each
    transformed piece would compile on its own)."""
    first = jax.vmap(jax.grad(_fast.log))(x)
    second = jax.vmap(jax.grad(jax.grad(_fast.log1p)))(x)
    return first, second, jax.jacrev(_fast.log1p)(x), jax.jacfwd(_fast.log1p)(x)


def test_derivatives_are_those_of_the_logarithm():
    x = np.array([1e-3, 0.7, 2.0, 1e6])
    first, second, rev, fwd = (np.asarray(v) for v in _log_derivatives(x))
    np.testing.assert_allclose(first, 1.0 / x, rtol=1e-15)
    np.testing.assert_allclose(second, -1.0 / (1.0 + x) ** 2, rtol=1e-15)
    np.testing.assert_allclose(rev, fwd, rtol=1e-15)


def test_chi_matches_mpmath_at_the_solved_psi():
    """chi of (15.9), atanh(z_m tanh(psi) / (eps + tanh(psi))), over every regime."""
    sets = jaxcable.testsets.regime_sets(40, seed=11)
    worst = 0.0
    for s in sets.values():
        sol = jaxcable.solve(s.x, s.z, s.L, s.cable)
        eps = s.mu * s.g * s.L / (2 * s.E * s.A)
        x_m, z_m = jnp.asarray(s.x / s.L), jnp.asarray(s.z / s.L)
        chi = np.asarray(_chi(sol.psi, x_m, z_m, eps, _fast.FAST))
        for i in range(len(s.x)):
            psi = mpmath.mpf(float(sol.psi[i]))
            tanh = mpmath.tanh(psi)
            w = mpmath.mpf(float(s.mu[i])) * mpmath.mpf(float(s.g[i]))
            e = (
                w
                * mpmath.mpf(float(s.L[i]))
                / (2 * mpmath.mpf(float(s.E[i])) * mpmath.mpf(float(s.A[i])))
            )
            v = (mpmath.mpf(float(s.z[i])) / mpmath.mpf(float(s.L[i]))) * tanh / (e + tanh)
            exact = mpmath.atanh(v)
            scale = max(abs(exact), mpmath.mpf(1e-300))
            worst = max(worst, float(abs(mpmath.mpf(float(chi[i])) - exact) / scale))
    # XLA's own log1p left 2e-14 here (its error reaches ~100 ulp near -1).
    assert worst <= 5e-15


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_frexp_and_rough_log_on_positive_normal_numbers(dtype):
    info = np.finfo(dtype)
    rng = np.random.default_rng(3)
    x = np.exp(rng.uniform(np.log(info.tiny), np.log(info.max), 2000)).astype(dtype)
    x = np.concatenate([x, [info.tiny, info.max, 1.0, 0.5, np.nextafter(dtype(1), dtype(0))]])
    mantissa, exponent = jax.jit(_fast.frexp)(jnp.asarray(x))
    m_ref, e_ref = np.frexp(x)
    np.testing.assert_array_equal(np.asarray(mantissa), m_ref)
    np.testing.assert_array_equal(np.asarray(exponent), e_ref.astype(dtype))
    # d(mantissa)/du = 2^-e: the residual's logarithmic form is differentiated through it.
    _, (dm, de) = jax.jvp(_fast.frexp, (jnp.asarray(x),), (jnp.ones_like(x),))
    normal = np.ldexp(np.ones_like(x), -e_ref) >= info.tiny  # XLA flushes subnormals
    np.testing.assert_array_equal(np.asarray(dm)[normal], np.ldexp(np.ones_like(x), -e_ref)[normal])
    assert not np.any(np.asarray(de))
    rough = np.asarray(jax.jit(_fast.log_rough)(jnp.asarray(x)))
    exact = np.array([float(mpmath.log(mpmath.mpf(float(v)))) for v in x])
    bound = 1e-12 if dtype == np.float64 else 3 * float(info.eps)
    assert np.max(np.abs(rough - exact) / np.maximum(np.abs(exact), 1.0)) <= bound


@pytest.mark.slow
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_fast_path_agrees_with_the_plain_path_to_a_few_ulp(dtype):
    """``fast=True`` (the CPU tricks) against ``fast=False`` (plain jax.numpy) over the
    chapter's set and every hard set: same statuses, forces, psi and chi within a few ulp
    (Fz relative to the tension, chi to max(|chi|, 1): where they pass through 0), and
    iteration counts within one (the plain guess is not narrowed to float32)."""
    sets = jaxcable.testsets.all_sets(150, seed=2)
    c = {k: np.concatenate([getattr(s, k) for s in sets.values()]).astype(dtype) for k in "xzL"}
    m = {
        k: np.concatenate([getattr(s, k) for s in sets.values()]).astype(dtype)
        for k in ("mu", "E", "A", "g")
    }
    cable = jaxcable.Cable(**m)
    fast = jaxcable.solve(c["x"], c["z"], c["L"], cable)
    plain = jaxcable.solve(c["x"], c["z"], c["L"], cable, fast=False)
    np.testing.assert_array_equal(np.asarray(fast.status), np.asarray(plain.status))
    assert np.all(np.abs(np.asarray(fast.iterations) - np.asarray(plain.iterations)) <= 1)
    eps = float(np.finfo(dtype).eps)
    T = np.asarray(fast.T)
    scales = {
        "Fx": np.abs(np.asarray(fast.Fx)),
        "Fz": T,
        "psi": np.asarray(fast.psi),
        "chi": np.maximum(np.abs(np.asarray(fast.chi)), 1.0),
    }
    for name, scale in scales.items():
        a, b = np.asarray(getattr(fast, name)), np.asarray(getattr(plain, name))
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
        ok = np.isfinite(a)
        ulps = np.abs(a - b)[ok] / (eps * scale[ok])
        # chi = atanh(v) is ill-conditioned in psi where |v| -> 1 (near-vertical cables):
        # there the few ulp by which the two roots differ grow.
        assert ulps.max() <= (32 if name == "chi" else 8), (name, ulps.max())


def test_lean_compiler_options_only_where_xla_runs_on_cpu():
    """Small eager calls are compiled with the older CPU emitters (the same bits: the
    size-bucket test of tests/test_solve.py compares them with a default-compiled call);
    other backends keep their defaults, and so does an XLA that lacks the option."""
    assert _fast._lean_options("gpu") == ()
    assert _fast._lean_options("tpu") == ()
    options = dict(_fast._lean_options("cpu"))
    assert options in ({}, _fast.LEAN_COMPILER_OPTIONS)
    negate = _fast.lean_jit(jnp.negative)
    assert float(negate(2.0)) == -2.0
    # Under an outer jit it is inlined (compiler options on a nested jit would raise).
    assert float(jax.jit(lambda x: negate(x) * 3.0)(2.0)) == -6.0


def test_lean_jit_falls_back_where_xla_refuses_the_options(monkeypatch):
    """An XLA that does not know the lean options refuses them at the first compilation
    (before anything runs): that call, and every later one, uses the default emitters."""
    monkeypatch.setattr(_fast, "LEAN_COMPILER_OPTIONS", {"xla_cpu_no_such_option_here": True})
    monkeypatch.setattr(_fast, "_LEAN_REFUSED", False)
    if jax.default_backend() != "cpu":
        pytest.skip("the lean options are for XLA on CPU")
    halve = _fast.lean_jit(lambda x: x / 2.0)
    assert float(halve(np.float64(3.0))) == 1.5
    assert _fast._LEAN_REFUSED and _fast._lean_options("cpu") == ()
    assert float(halve(np.float64(5.0))) == 2.5
