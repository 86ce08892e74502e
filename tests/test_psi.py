"""The psi problem (`_psi`, `_guess`, `_engine`): every regime converges, bounded worst
case, accuracy, bad input."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import relative_force_error
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxcable
from jaxcable._model import chord_excess, residual, residual_with_scale
from jaxcable.reference import reference_tension

SETS = jaxcable.testsets.all_sets(2_000, seed=5)
SOLVE = jax.jit(jaxcable.solve, static_argnames=("method",))
# (15.1) jitted: one program per shape (eager, each of its operations compiles on its own).
FORWARD = jax.jit(jaxcable.forward)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["secant", "newton"])
@pytest.mark.parametrize("name", list(SETS))
def test_every_regime_converges_with_bounded_worst_case(name, method):
    s = SETS[name]
    sol = SOLVE(s.x, s.z, s.L, s.cable, method=method)
    assert bool(np.all(np.asarray(sol.converged))), name
    worst = int(sol.iterations.max())
    assert worst <= (5 if name == "chapter" else 8), (name, worst)
    x, z = FORWARD(sol.Fx, sol.Fz, s.L, s.cable)
    err = np.maximum(np.abs(np.asarray(x) - s.x), np.abs(np.asarray(z) - s.z)) / s.L
    assert err.max() <= 1e-12, (name, err.max())


@pytest.mark.parametrize("name", list(SETS))
def test_tension_against_50_digit_reference(name):
    s = SETS[name]
    idx = np.random.default_rng(0).choice(len(s), 12, replace=False)
    # The whole set (the program of the sweep above; a cable's bits do not depend on its
    # batch), checked on 12 of its cables.
    whole = SOLVE(s.x, s.z, s.L, s.cable, method="secant")
    Fx_all, Fz_all, T_all = (np.asarray(v)[idx] for v in (whole.Fx, whole.Fz, whole.T))
    w, EA = s.mu[idx] * s.g[idx], s.E[idx] * s.A[idx]
    for j, i in enumerate(idx):
        start = (float(Fx_all[j]) * (1 + 1e-7), float(Fz_all[j]) + 1e-7 * float(T_all[j]))
        Fx, Fz = reference_tension(s.x[i], s.z[i], s.L[i], w[j], EA[j], start, dps=40)
        err = relative_force_error(Fx_all[j], Fz_all[j], float(Fx), float(Fz))
        assert err <= 1e-11, (name, i, err)


@st.composite
def cables(draw):
    """Any valid cable of the stated domain: inclination, chord/L from slack to stretched,
    soft to stiff, tiny to mooring-size."""
    L = draw(st.floats(1e-3, 2e3))
    angle = draw(st.floats(-np.pi / 2, np.pi / 2))
    ratio = draw(st.one_of(st.floats(1e-4, 1.0), st.floats(0.9999, 1.0003)))
    eps = 10.0 ** draw(st.floats(-14, 0))
    w = 10.0 ** draw(st.floats(-4, np.log10(3e3)))
    x = max(L * ratio * np.cos(angle), 1e-6 * L)
    z = L * ratio * np.sin(angle)
    return x, z, L, w, w * L / (2 * eps)


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(cables())
def test_property_converges_round_trips_and_gradients_are_finite(case):
    x, z, L, w, EA = case
    cable = jaxcable.Cable(w / 9.81, EA, 1.0)
    sol = SOLVE(x, z, L, cable, method="secant")
    assert bool(sol.converged) and int(sol.iterations) <= 8
    xr, zr = FORWARD(sol.Fx, sol.Fz, L, cable)
    assert abs(float(xr) - x) <= 1e-12 * L and abs(float(zr) - z) <= 1e-12 * L
    grads = GRAD_FX(np.array([x, z, L, w / 9.81, EA]))
    assert np.all(np.isfinite(np.asarray(grads)))


def _fx_of(values):
    x, z, L, mu, EA = values
    return jaxcable.solve(x, z, L, jaxcable.Cable(mu, EA, 1.0)).Fx


GRAD_FX = jax.jit(jax.grad(_fx_of))


@jax.jit
def _residual_at(psi, x, z, L, eps):
    """The residual at each ``psi`` of one cable, jitted whole (one program for every
    example; eager, each operation would compile on its own)."""
    rm1 = chord_excess(x, z, L)
    return jax.vmap(lambda p: residual(p, x / L, z / L, eps, rm1))(psi)


@settings(max_examples=100, deadline=None)
@given(cables(), st.lists(st.floats(1e-8, 50.0), min_size=2, max_size=2, unique=True))
def test_property_residual_is_strictly_increasing(case, psis):
    x, z, L, w, EA = case
    eps = w * L / (2 * EA)
    lo, hi = sorted(psis)
    g_lo, g_hi = np.asarray(_residual_at(np.array([lo, hi]), x, z, L, eps))
    assert float(g_lo) < float(g_hi)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["secant", "newton"])
def test_whole_domain_sweep_round_trips(method):
    """60,000 random cables over the whole domain (as benchmarks/domain.py), plus cases
    that once failed (below): every lane converges and round-trips to 1e-14 L."""
    rng = np.random.default_rng(11)
    n = 60_000
    L = rng.uniform(1e-3, 2e3, n)
    angle = rng.uniform(-np.pi / 2, np.pi / 2, n)
    angle[::5] = 0.0
    taut = rng.uniform(size=n) < 0.5
    ratio = np.where(taut, rng.uniform(0.9999, 1.0003, n), rng.uniform(1e-4, 1.0, n))
    eps = 10.0 ** rng.uniform(-14, 0, n)
    w = 10.0 ** rng.uniform(-4, np.log10(3e3), n)
    x = np.maximum(L * ratio * np.cos(angle), 1e-6 * L)
    z = L * ratio * np.sin(angle)
    EA = w * L / (2.0 * eps)
    # (x, z, L, w, EA): a secant-polish case, and three whose Halley-corrected first step
    # was once accepted with a 1e-11 error (nearly zero curvature, third order dominant).
    cases = np.array(
        [
            [
                301.64096709606497,
                0.5913592333900863,
                301.64154676766975,
                2343.7404168688213,
                1817503.1490054168,
            ],
            [
                96.411825445521927,
                72.558317965130001,
                120.65272024998904,
                56.904351532086665,
                2876888.7364807767,
            ],
            [1.0000007646272875, 0.0, 1.0, 507.17907925570728, 3171783.4021083759],
            [
                1042.5685890096179,
                -1166.0819184503946,
                1564.1780593843421,
                0.00027146874132945444,
                1502.7491273950279,
            ],
        ]
    )
    x, z, L, w, EA = (np.append(a, c) for a, c in zip((x, z, L, w, EA), cases.T, strict=True))
    cable = jaxcable.Cable(w / 9.81, EA, 1.0)
    sol = SOLVE(x, z, L, cable, method=method)
    assert bool(np.all(np.asarray(sol.converged)))
    xr, zr = FORWARD(sol.Fx, sol.Fz, L, cable)
    err = np.maximum(np.abs(np.asarray(xr) - x), np.abs(np.asarray(zr) - z)) / L
    assert float(err.max()) < 1e-14  # measured 1.1e-15 over 400,000 (benchmarks/domain.py)


def test_taut_limit_and_k_equals_one_have_finite_gradients():
    L = 10.0
    for ratio in (1 - 1e-4, 1 - 1e-12, 1.0, 1 + 1e-12, 1 + 3e-4):
        for angle in (0.0, 0.7, -1.4):
            x, z = L * ratio * np.cos(angle), L * ratio * np.sin(angle)
            g = GRAD_FX(np.array([x, z, L, 0.079, 1.2566e6]))
            assert bool(np.all(np.isfinite(np.asarray(g)))), (ratio, angle, g)
    # k = 1 exactly: the chord equals L horizontally (the two guess branches meet)
    g = GRAD_FX(np.array([3.0, 4.0, 5.0, 0.079, 1.2566e6]))
    assert bool(np.all(np.isfinite(np.asarray(g))))


def test_no_overflow_for_extremely_slack_cables():
    for x_over_L in (1e-6, 1e-30, 1e-100):
        sol = SOLVE(x_over_L * 10.0, -1.0, 10.0, jaxcable.Cable(0.079, 1e11, 1e-5), method="secant")
        assert bool(sol.converged) and np.isfinite(float(sol.Fx)) and float(sol.Fx) > 0


@pytest.mark.parametrize(
    ("name", "bad"),
    [
        ("x", 0.0),
        ("x", -1.0),
        ("L", 0.0),
        ("z", np.nan),
        ("mu", -0.1),
        ("E", 0.0),
        ("A", np.inf),
        ("g", 0.0),
    ],
)
def test_eager_invalid_input_raises_naming_the_argument(name, bad):
    args = {"x": 5.0, "z": -2.0, "L": 8.0, "mu": 0.079, "E": 1e11, "A": 1e-5, "g": 9.81}
    args[name] = bad
    with pytest.raises(ValueError, match=rf"\b{name} must be"):
        jaxcable.solve(
            args["x"],
            args["z"],
            args["L"],
            jaxcable.Cable(args["mu"], args["E"], args["A"], args["g"]),
        )


@pytest.mark.slow
def test_invalid_lanes_under_jit_are_data_and_leave_others_bit_identical():
    x = np.array([5.0, 0.0, 5.0, -1.0, 5.0, 5.0])
    z = np.array([-2.0, -2.0, np.nan, -2.0, -2.0, -2.0])
    L = np.array([8.0, 8.0, 8.0, 8.0, 8.0, -8.0])
    cable = jaxcable.Cable(0.079, 1e11, 1e-5)
    sol = SOLVE(x, z, L, cable, method="secant")
    good = np.array([True, False, False, False, True, False])
    assert np.array_equal(np.asarray(sol.converged), good)
    assert np.all(np.asarray(sol.status)[~good] == jaxcable.Status.INVALID_INPUT)
    assert np.all(np.isnan(np.asarray(sol.Fx)[~good]))
    # The good lanes in a batch of only good lanes (repeated to the same size: the same
    # program, a batch with no invalid lane).
    only = np.flatnonzero(good)[np.arange(len(x)) % good.sum()]
    alone = SOLVE(x[only], z[only], L[only], cable, method="secant")
    first = np.arange(good.sum())  # each good lane's first slot in that batch
    assert np.array_equal(np.asarray(sol.Fx)[good], np.asarray(alone.Fx)[first])
    assert np.array_equal(np.asarray(sol.Fz)[good], np.asarray(alone.Fz)[first])

    def loss(L, x, z):
        s = jaxcable.solve(x, z, L, cable)
        return jnp.sum(jnp.where(s.converged, s.Fx, 0.0))

    g = jax.jit(jax.grad(loss))(L, x, z)
    assert bool(np.all(np.isfinite(np.asarray(g)))) and np.all(np.asarray(g)[~good] == 0)


@pytest.mark.slow
def test_float32_with_x64_disabled_has_no_nan_anywhere():
    """A fresh process with x64 off: every regime converges, finite, float32 accuracy."""
    script = textwrap.dedent(
        """
        import json, jax, jax.numpy as jnp, numpy as np, jaxcable
        assert not jax.config.jax_enable_x64
        out = {}
        for name, s in jaxcable.testsets.all_sets(500, seed=2).items():
            sol = jax.jit(jaxcable.solve)(s.x, s.z, s.L, s.cable)
            fin = np.isfinite(np.asarray(sol.Fx)) & np.isfinite(np.asarray(sol.Fz))
            x, z = jaxcable.forward(sol.Fx, sol.Fz, s.L.astype(np.float32), s.cable)
            rt = np.max(np.maximum(np.abs(np.asarray(x) - s.x), np.abs(np.asarray(z) - s.z)) / s.L)
            conv = int(np.asarray(sol.converged).sum())
            out[name] = [str(sol.Fx.dtype), int(fin.sum()), conv, float(rt)]
        print(json.dumps(out))
        """
    )
    import json

    env = {"JAX_ENABLE_X64": "0", "JAX_PLATFORMS": "cpu", "PATH": "", "HOME": "/tmp"}
    # The test run's compilation cache (conftest.py), shared with the other processes.
    env.update(
        {
            k: v
            for k, v in os.environ.items()
            if k.startswith(("JAX_COMPILATION_CACHE", "JAX_PERSIST"))
        }
    )
    res = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, check=True
    )
    out = json.loads(res.stdout.strip().splitlines()[-1])
    for name, (dtype, finite, converged, rt) in out.items():
        assert dtype == "float32" and finite == 500 and converged == 500, (name, out[name])
        assert rt < 1e-5, (name, rt)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_hand_written_residual_derivatives_match_autodiff(dtype):
    """The root loop's slope and curvature of (15.8) are written out by hand; autodiff of
    the plain residual is the independent check, over psi from 1e-6 to 1e3 (both forms).
    Autodiff's second derivatives must be finite wherever G is (they serve Hessians
    through the solve; once exp(4 psi) overflowed just below the split of the two forms)."""
    rng = np.random.default_rng(2)
    n = 50_000
    top = 3 if dtype == np.float64 else 2
    psi = 10.0 ** rng.uniform(-6, top, n)
    x_m = 10.0 ** rng.uniform(-8, 0, n)
    z_m = rng.uniform(-1.2, 1.2, n)
    eps = 10.0 ** rng.uniform(-12, 0, n)
    rm1 = x_m**2 + z_m**2 - 1.0
    psi, *params = (jnp.asarray(a, dtype) for a in (psi, x_m, z_m, eps, rm1))

    def autodiff(p):
        def slope(q):
            return jax.jvp(lambda r: residual(r, *params), (q,), (jnp.ones_like(q),))[1]

        return slope(p), jax.jvp(slope, (p,), (jnp.ones_like(p),))[1]

    G, _, G1, G2 = jax.jit(partial(residual_with_scale, order=2))(psi, *params)
    ad1, ad2 = jax.jit(autodiff)(psi)
    G = np.asarray(G)
    assert np.all(G == np.asarray(jax.jit(residual)(psi, *params)))
    defined = np.isfinite(G)  # G = -inf where f <= -1, far below a root
    assert defined.mean() > 0.9
    tight = dtype == np.float64
    for hand, auto in ((G1, ad1), (G2, ad2)):
        hand, auto = np.asarray(hand)[defined], np.asarray(auto)[defined]
        assert np.all(np.isfinite(hand)) and np.all(np.isfinite(auto))
        rel = np.abs(hand - auto) / np.abs(auto)
        assert np.median(rel) < (1e-14 if tight else 1e-5)
        assert np.percentile(rel, 99) < (1e-9 if tight else 1e-2)


@pytest.mark.slow
@pytest.mark.parametrize(("method", "max_iter"), [("secant", 1), ("secant", 25), ("newton", 2)])
def test_regrouped_iteration_matches_iteration_in_place(method, max_iter):
    """Pending lanes of an array are gathered into groups for the while_loop; a vmap over
    scalars iterates them in place. Both give the same roots, counts and statuses,
    including lanes stopped by max_iter (non-convergence stays data)."""
    sets = jaxcable.testsets.regime_sets(160, seed=3)
    fields = ("x", "z", "L", "mu", "E", "A", "g")
    stacked = {k: np.concatenate([getattr(t, k) for t in sets.values()]) for k in fields}
    s = jaxcable.testsets.CableSet("mixed", *(stacked[k] for k in fields))
    n = len(s)
    assert n >= jaxcable._lanes.GROUP_MIN

    def one(x, z, L, cable):
        return jaxcable.solve(x, z, L, cable, method=method, max_iter=max_iter)

    grouped = jax.jit(one)(s.x, s.z, s.L, s.cable)
    axes = jaxcable.Cable(0, 0, 0, 0)
    in_place = jax.jit(jax.vmap(one, in_axes=(0, 0, 0, axes)))(s.x, s.z, s.L, s.cable)
    loop_lanes = np.asarray(SOLVE(s.x, s.z, s.L, s.cable, method=method).iterations) > 1
    assert loop_lanes.sum() > n // 32  # more than one small group's worth
    np.testing.assert_array_equal(grouped.status, in_place.status)
    np.testing.assert_array_equal(grouped.iterations, in_place.iterations)
    # The float32 guess (float64 input) may round differently in the two compiled
    # programs; a converged lane does not show it, a lane stopped by max_iter=1 may.
    done = np.asarray(grouped.converged)
    psi_grouped, psi_in_place = np.asarray(grouped.psi), np.asarray(in_place.psi)
    np.testing.assert_allclose(psi_grouped[done], psi_in_place[done], rtol=1e-13)
    np.testing.assert_allclose(psi_grouped[~done], psi_in_place[~done], rtol=1e-8)
    if max_iter == 1:
        assert not bool(np.all(np.asarray(grouped.converged)))


@pytest.mark.slow
def test_narrowed_guess_is_as_good_as_the_float64_guess():
    """float64 input takes its guess in float32 inside a box (jaxcable._guess.NARROW_*),
    the float64 guess outside it. Over the robustness domain the float32 guess is about as
    close to the root as the float64 one; lanes outside the box get the float64 guess's
    exact bits and still solve; a batch wholly inside the box (no float64 guess computed)
    gives its lanes the same guesses as a mixed batch; float32 input is unchanged."""
    from jaxcable import _guess

    rng = np.random.default_rng(17)
    n = 20_000
    angle = rng.uniform(-np.pi / 2, np.pi / 2, n)
    angle[::5] = 0.0
    angle[1::11] = np.pi / 2
    taut = rng.uniform(size=n) < 0.5
    ratio = np.where(taut, rng.uniform(0.9999, 1.0003, n), rng.uniform(1e-4, 1.0, n))
    x_m = np.maximum(ratio * np.cos(angle), 1e-6)
    z_m = ratio * np.sin(angle)
    eps = 10.0 ** rng.uniform(-14, 0, n)
    # Outside the box: x_m below 2^-20, eps below 1e-16 or above 1e4.
    m = 300
    outside = (
        np.r_[10.0 ** rng.uniform(-12, -6.1, m), rng.uniform(0.1, 1.0, 2 * m)],
        np.r_[rng.uniform(-1.0, 1.0, m), rng.uniform(-0.5, 0.5, 2 * m)],
        np.r_[
            10.0 ** rng.uniform(-12, -2, m),
            10.0 ** rng.uniform(-20, -16.1, m),
            10.0 ** rng.uniform(4.1, 6, m),
        ],
    )
    x_m, z_m, eps = (np.r_[a, b] for a, b in zip((x_m, z_m, eps), outside, strict=True))
    rm1 = np.asarray(chord_excess(jnp.asarray(x_m), jnp.asarray(z_m), jnp.ones_like(x_m)))
    theta = tuple(jnp.asarray(a) for a in (x_m, z_m, eps, rm1))
    narrowed = np.asarray(jax.jit(_guess.narrowed_guess)(*theta))
    wide = np.asarray(jax.jit(_guess.robust_guess)(*theta))
    box = (x_m >= _guess.NARROW_X_M) & (eps >= _guess.NARROW_EPS[0])
    box &= eps <= _guess.NARROW_EPS[1]
    assert box[:n].all() and not box[n:].any()
    np.testing.assert_array_equal(narrowed[~box], wide[~box])

    cable = jaxcable.Cable(1.0, 9.81 / (2.0 * eps), 1.0, 9.81)  # L = 1: w L / (2 EA) = eps
    sol = SOLVE(x_m, z_m, jnp.ones_like(theta[0]), cable)
    assert bool(np.all(np.asarray(sol.converged)))
    xr, zr = jaxcable.forward(sol.Fx, sol.Fz, 1.0, cable)
    trip = np.abs(np.asarray(xr) - x_m) + np.abs(np.asarray(zr) - z_m)
    # Measured 1.1e-15; 1.5e-10 for eps above 1e4 (stretched 1e4-fold, far outside the
    # robustness domain; the same before the float32 guess, which these lanes do not take).
    assert float(trip[: n + 2 * m].max()) < 1e-13
    assert float(trip[n + 2 * m :].max()) < 1e-8

    psi = np.asarray(sol.psi)[box]
    err_narrow = np.abs(narrowed[box] / psi - 1.0)
    err_wide = np.abs(wide[box] / psi - 1.0)
    excess = err_narrow - 10.0 * err_wide
    # Measured over 200,000 such cables: at most 2.2e-4, and above 1e-6 for 0.17 %.
    assert float(excess.max()) < 1e-3
    assert float(np.mean(excess > 1e-6)) < 0.01

    inside = jax.jit(_guess.narrowed_guess)(*(a[:n] for a in theta))
    np.testing.assert_array_equal(np.asarray(inside), narrowed[:n])
    single = tuple(a.astype(jnp.float32) for a in theta)
    np.testing.assert_array_equal(
        np.asarray(jax.jit(_guess.narrowed_guess)(*single)),
        np.asarray(jax.jit(_guess.robust_guess)(*single)),
    )
