"""Tests of the cable profile (section 7 of docs/theory.md), cable_state and the plot helper.

References are independent of the code under test: the mpmath reference file, a 50-digit
mpmath evaluation of the section-7 formulas as printed, Gauss-Legendre quadrature of
``|d(x, z)/ds|``, dense sampling of the profile, and central finite differences.
"""

from __future__ import annotations

import csv
from pathlib import Path

import jax
import jax.numpy as jnp
import mpmath
import numpy as np
import pytest
from helpers import default_jit, eager_prefixes
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import jaxcable
from jaxcable import Cable, cable_state, profile, tension_along
from jaxcable.testsets import all_sets

REFERENCE = Path(__file__).resolve().parent / "data" / "reference_tensions.csv"
STEEL = Cable(mu=0.079, E=100e9, A=4e-6 * np.pi)

profile_jit = jax.jit(profile)
state_jit = default_jit(cable_state)  # also the eager tests' reference


def _reference():
    with REFERENCE.open() as f:
        rows = list(csv.DictReader(f))
    cols = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    return cols


def _ref_cable(ref):
    # w and EA are given directly: mu = w with g = 1, E = EA with A = 1.
    return Cable(mu=ref["w_N_per_m"], E=ref["EA_N"], A=np.ones_like(ref["EA_N"]), g=1.0)


def _mp_profile(H, Fz, L, w, EA, s, dps=50):
    """Section 7 as printed (plain differences), in 50-digit arithmetic."""
    with mpmath.workdps(dps):
        H, Fz, L, w, EA, s = (mpmath.mpf(float(v)) for v in (H, Fz, L, w, EA, s))
        V0 = Fz - w * L
        Vs = Fz - w * (L - s)
        x = H * s / EA + (H / w) * (mpmath.asinh(Vs / H) - mpmath.asinh(V0 / H))
        z = (V0 * s + w * s**2 / 2) / EA + (
            mpmath.sqrt(H**2 + Vs**2) - mpmath.sqrt(H**2 + V0**2)
        ) / w
        return float(x), float(z)


def _sample_sets(n=12, seed=3):
    """A few cables of every regime (chapter, upward, slack, taut, soft, ...), concatenated."""
    sets = all_sets(n, seed)
    cat = {
        f: np.concatenate([getattr(s, f) for s in sets.values()]) for f in "x z L mu E A g".split()
    }
    return cat, Cable(cat["mu"], cat["E"], cat["A"], cat["g"])


# ---------------------------------------------------------------------------------------
# profile and tension_along
# ---------------------------------------------------------------------------------------


def test_profile_ends_match_reference_file():
    ref = _reference()
    cable = _ref_cable(ref)
    Fx, Fz, L = ref["Fx_N"], ref["Fz_N"], ref["L_m"]
    x0, z0 = profile(Fx, Fz, L, cable, np.zeros_like(L))
    np.testing.assert_array_equal(np.asarray(x0), 0.0)
    np.testing.assert_array_equal(np.asarray(z0), 0.0)
    xL, zL = profile(Fx, Fz, L, cable, L)
    assert np.max(np.abs(np.asarray(xL) - ref["x_m"]) / L) < 1e-12
    assert np.max(np.abs(np.asarray(zL) - ref["z_m"]) / L) < 1e-12

    w = ref["w_N_per_m"]
    np.testing.assert_allclose(tension_along(Fx, Fz, L, cable, L), np.hypot(Fx, Fz), rtol=1e-15)
    np.testing.assert_allclose(
        tension_along(Fx, Fz, L, cable, np.zeros_like(L)), np.hypot(Fx, Fz - w * L), rtol=1e-15
    )


def test_profile_interior_against_mpmath():
    ref = _reference()
    idx = [0, 1, 7, 42, 99, 180, 249]
    t = np.array([0.05, 0.3, 0.5, 0.77, 0.999])
    for i in idx:
        L, w, EA = ref["L_m"][i], ref["w_N_per_m"][i], ref["EA_N"][i]
        H, Fz = ref["Fx_N"][i], ref["Fz_N"][i]
        cable = Cable(mu=w, E=EA, A=1.0, g=1.0)
        xs, zs = profile_jit(H, Fz, L, cable, L * t)
        for j, tj in enumerate(t):
            xm, zm = _mp_profile(H, Fz, L, w, EA, L * tj)
            assert abs(float(xs[j]) - xm) <= 1e-13 * L
            assert abs(float(zs[j]) - zm) <= 1e-13 * L


@settings(max_examples=60, deadline=None)
@given(
    L=st.floats(0.01, 500.0),
    log_w=st.floats(-3.0, 3.0),
    log_EA=st.floats(2.0, 10.0),
    log_H=st.floats(-4.0, 6.0),  # H / (w L): very slack to very taut
    v=st.floats(-3.0, 4.0),  # Fz / (w L)
    t=st.floats(0.0, 1.0),
)
def test_profile_sweep_against_mpmath(L, log_w, log_EA, log_H, v, t):
    w, EA = 10.0**log_w, 10.0**log_EA
    H, Fz = 10.0**log_H * w * L, v * w * L
    assume(np.hypot(H, max(abs(Fz), abs(Fz - w * L))) <= EA)  # strain at most 100 %
    cable = Cable(mu=w, E=EA, A=1.0, g=1.0)
    s = np.array([0.0, t * L, L])
    xs, zs = profile_jit(H, Fz, L, cable, s)
    assert float(xs[0]) == 0.0 and float(zs[0]) == 0.0
    for j in (1, 2):
        xm, zm = _mp_profile(H, Fz, L, w, EA, s[j])
        assert abs(float(xs[j]) - xm) <= 1e-12 * L, (xs[j], xm)
        assert abs(float(zs[j]) - zm) <= 1e-12 * L, (zs[j], zm)
    T = tension_along(H, Fz, L, cable, s)
    np.testing.assert_allclose(
        np.asarray(T)[[0, 2]], [np.hypot(H, Fz - w * L), np.hypot(H, Fz)], rtol=1e-14
    )


def test_profile_broadcasting_and_invalid_inputs():
    ref = _reference()
    i = np.array([3, 11])
    L = ref["L_m"][i]
    cable = Cable(ref["w_N_per_m"][i, None], ref["EA_N"][i, None], 1.0, 1.0)
    s = L[:, None] * np.linspace(0.0, 1.0, 7)[None, :]
    xs, zs = profile(ref["Fx_N"][i, None], ref["Fz_N"][i, None], L[:, None], cable, s)
    assert xs.shape == zs.shape == (2, 7)
    np.testing.assert_allclose(np.asarray(xs)[:, -1], ref["x_m"][i], atol=1e-12 * L.max())
    with pytest.raises(ValueError, match="Fx"):
        profile(-1.0, 1.0, 1.0, STEEL, 0.5)
    with pytest.raises(ValueError, match="s must lie"):
        profile(1.0, 1.0, 1.0, STEEL, 1.5)
    with pytest.raises(ValueError, match="L"):
        tension_along(1.0, 1.0, -1.0, STEEL, 0.5)
    # Traced invalid lanes are NaN, the others unaffected.
    xs, zs = profile_jit(np.array([1.0, -1.0, 1.0]), 1.0, 1.0, STEEL, np.array([0.5, 0.5, 2.0]))
    assert np.isfinite(xs[0]) and np.isnan(xs[1]) and np.isnan(zs[2])


# ---------------------------------------------------------------------------------------
# cable_state against quadrature and dense sampling
# ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sampled():
    geo, cable = _sample_sets()
    state = state_jit(geo["x"], geo["z"], geo["L"], cable)
    assert bool(np.all(state.solution.converged))
    return geo, cable, state


def test_strained_length_against_quadrature(sampled):
    geo, cable, state = sampled
    L = geo["L"]
    # |d(x, z)/ds| = 1 + T(s)/EA bends on the scale H/w around the lowest point, which is
    # tiny for near-vertical cables: Gauss-Legendre on panels graded geometrically about it.
    scale = np.asarray(state.Fx) / np.asarray(cable.w)
    steps = np.concatenate([[0.0], np.geomspace(1e-3, 1e9, 40)])
    centre = np.asarray(state.lowest_s)[:, None]
    edges = np.concatenate(
        [
            np.zeros((len(L), 1)),
            L[:, None],
            centre - scale[:, None] * steps,
            centre + scale[:, None] * steps,
        ],
        axis=1,
    )
    edges = np.sort(np.clip(edges, 0.0, L[:, None]), axis=1)
    a, b = edges[:, :-1, None], edges[:, 1:, None]
    nodes, weights = np.polynomial.legendre.leggauss(24)
    s = (0.5 * (a + b) + 0.5 * (b - a) * nodes).reshape(len(L), -1)
    wt = (0.5 * (b - a) * weights).reshape(len(L), -1)
    col = Cable(*(np.asarray(getattr(cable, f))[:, None] for f in ("mu", "E", "A", "g")))
    args = (state.Fx[:, None], state.Fz[:, None], L[:, None], col)

    def pos(s):
        return profile(*args, s)

    _, (dx, dz) = jax.jvp(pos, (s,), (jnp.ones_like(s),))
    quad = np.sum(np.hypot(np.asarray(dx), np.asarray(dz)) * wt, axis=1)
    np.testing.assert_allclose(state.strained_length, quad, rtol=1e-13)
    assert np.all(np.asarray(state.strained_length) >= L)


def _dense(geo, cable, state, m=20001):
    L = geo["L"]
    s = L[:, None] * np.linspace(0.0, 1.0, m)[None, :]
    col = Cable(*(np.asarray(getattr(cable, f))[:, None] for f in ("mu", "E", "A", "g")))
    xs, zs = profile_jit(state.Fx[:, None], state.Fz[:, None], L[:, None], col, s)
    return s, np.asarray(xs), np.asarray(zs)


def test_lowest_point_and_sag_against_dense_sampling(sampled):
    geo, cable, state = sampled
    x, z, L = geo["x"], geo["z"], geo["L"]
    w, EA = np.asarray(cable.w), np.asarray(cable.EA)
    H = np.asarray(state.Fx)
    s, xs, zs = _dense(geo, cable, state)
    ds = L / (s.shape[1] - 1)
    # Both minima are quadratic with |second derivative| <= w (1/EA + 1/H) (dz/ds = V (1/EA + 1/T)).
    curv = w * (1.0 / EA + 1.0 / H) * ds**2 / 8.0
    fp = 1e-13 * L

    z_min = zs.min(axis=1)
    low_z = np.asarray(state.lowest_z)
    assert np.all(low_z <= z_min + fp)
    assert np.all(low_z >= z_min - curv * 1.01 - fp)
    interior = np.asarray(state.lowest_interior)
    assert interior.any() and (~interior).any()
    # Interior: V(s*) = 0, i.e. the tension there is H (its minimum).
    T_low = np.asarray(tension_along(state.Fx, state.Fz, L, cable, state.lowest_s))
    np.testing.assert_allclose(T_low[interior], H[interior], rtol=1e-9)
    # Otherwise the lower end.
    np.testing.assert_allclose(low_z[~interior], np.minimum(0.0, z[~interior]), atol=0.0)
    x_low, z_low = profile(state.Fx, state.Fz, L, cable, state.lowest_s)
    np.testing.assert_allclose(x_low, state.lowest_x, atol=1e-12 * L.max())
    np.testing.assert_allclose(z_low, state.lowest_z, atol=1e-12 * L.max())

    r = np.hypot(x, z)
    dist = (xs * z[:, None] - zs * x[:, None]) / r[:, None]
    d_max = dist.max(axis=1)
    sag = np.asarray(state.sag)
    fp = 1e-13 * np.maximum(r, L)
    assert np.all(dist.min(axis=1) >= -fp)  # the cable lies below its chord
    assert np.all(sag >= d_max - fp)
    assert np.all(sag <= d_max + curv * 1.01 + fp)
    # The tangent there is parallel to the chord: V(s) x = H z.
    V = np.asarray(state.Fz) - w * (L - np.asarray(state.sag_s))
    T = np.hypot(H, V)
    assert np.all(np.abs(V * x - H * z) <= 1e-9 * T * r)
    sx, sz = profile(state.Fx, state.Fz, L, cable, state.sag_s)
    np.testing.assert_allclose(sx, state.sag_x, atol=1e-12 * L.max())
    np.testing.assert_allclose(sz, state.sag_z, atol=1e-12 * L.max())


def test_end_quantities(sampled):
    geo, cable, state = sampled
    L = geo["L"]
    w = np.asarray(cable.w)
    Fx, Fz = np.asarray(state.Fx), np.asarray(state.Fz)
    np.testing.assert_allclose(state.Fz_O, Fz - w * L, rtol=1e-12, atol=1e-12 * np.abs(Fz).max())
    np.testing.assert_array_equal(state.Fx_O, Fx)
    np.testing.assert_allclose(state.T_end, np.hypot(Fx, Fz), rtol=1e-14)
    np.testing.assert_allclose(state.T_O, np.hypot(Fx, Fz - w * L), rtol=1e-12)
    # Angles: the slope of the profile at the ends (finite differences in s).
    h = 1e-7 * L
    x0, z0 = profile(Fx, Fz, L, cable, h)
    x1, z1 = profile(Fx, Fz, L, cable, L - h)
    slack = np.asarray(state.solution.psi) > 1e-3  # where the end slope is not rounding-bound
    np.testing.assert_allclose(
        np.asarray(state.angle_O)[slack], np.arctan2(z0, x0)[slack], atol=1e-5
    )
    np.testing.assert_allclose(
        np.asarray(state.angle_end)[slack],
        np.arctan2(geo["z"] - z1, geo["x"] - x1)[slack],
        atol=1e-5,
    )
    # Max tension against dense sampling of tension_along.
    s = L[:, None] * np.linspace(0.0, 1.0, 2001)[None, :]
    col = Cable(*(np.asarray(getattr(cable, f))[:, None] for f in ("mu", "E", "A", "g")))
    T = np.asarray(tension_along(Fx[:, None], Fz[:, None], L[:, None], col, s))
    np.testing.assert_allclose(state.T_max, T.max(axis=1), rtol=1e-14)
    T_at = np.asarray(tension_along(Fx, Fz, L, cable, state.T_max_s))
    np.testing.assert_array_equal(T_at, np.asarray(state.T_max))  # ties (z = 0): either end
    assert np.all((np.asarray(state.T_max_s) == 0.0) | (np.asarray(state.T_max_s) == L))


# ---------------------------------------------------------------------------------------
# Transformations and dtypes
# ---------------------------------------------------------------------------------------

A_STEEL = 4e-6 * np.pi
# slack, upward (interior lowest point), steep, soft (EA = 20 N), taut, upward with the
# lowest point at O, downward with the lowest point at the (x, z) end.
GRAD_CASES = {
    "x": [8.0, 5.0, 3.0, 0.5, 5.0, 9.0, 4.0, 1.0],
    "z": [-2.0, 3.0, 5.0, -9.0, -1.0, 3.0, 5.0, -6.0],
    "L": [10.0, 9.0, 8.0, 10.0, 6.0, 9.48, 6.6, 6.1],
    "mu": [0.079, 0.079, 0.079, 0.079, 0.2, 0.079, 0.079, 0.079],
    "E": [100e9, 100e9, 100e9, 100e9, 20.0 / A_STEEL, 100e9, 100e9, 100e9],
}


def _sag_low(p):
    st_ = cable_state(p["x"], p["z"], p["L"], Cable(p["mu"], p["E"], A_STEEL))
    return st_.sag, st_.lowest_z


@pytest.mark.slow
def test_gradients_of_sag_and_lowest_point_against_finite_differences():
    p = {k: np.array(v) for k, v in GRAD_CASES.items()}
    grads = jax.jit(
        lambda p: (
            jax.grad(lambda q: jnp.sum(_sag_low(q)[0]))(p),
            jax.grad(lambda q: jnp.sum(_sag_low(q)[1]))(p),
        )
    )(p)
    f = jax.jit(_sag_low)
    sag0, low0 = (np.asarray(v) for v in f(p))
    assert low0[-2] == 0.0 and low0[-1] == p["z"][-1]  # the O end and the (x, z) end
    for name in p:
        # Central differences with one Richardson step (error O(h^4)).
        def central(h, name=name):
            up = dict(p, **{name: p[name] + h})
            dn = dict(p, **{name: p[name] - h})
            (sag_u, low_u), (sag_d, low_d) = f(up), f(dn)
            return [
                (np.asarray(u) - np.asarray(d)) / (2.0 * h)
                for u, d in ((sag_u, sag_d), (low_u, low_d))
            ]

        h = 1e-5 * p[name]
        coarse, fine = central(h), central(0.5 * h)
        for k, f0 in enumerate((sag0, low0)):
            fdiff = (4.0 * fine[k] - coarse[k]) / 3.0
            ad = np.asarray(grads[k][name])
            assert np.all(np.isfinite(ad)), (name, k)
            tol = 1e-6 * np.abs(fdiff) + 1e-9 * (np.abs(f0) + p["L"]) / p[name]
            assert np.all(np.abs(ad - fdiff) <= tol), (name, k, ad, fdiff)


@pytest.mark.slow
def test_jit_vmap_options_and_invalid_lanes(sampled):
    geo, cable, jitted = sampled
    m = 8  # a few cables of the chapter's set
    x, z, L = geo["x"][:m], geo["z"][:m], geo["L"][:m]
    mapped = jax.jit(jax.vmap(lambda a, b, c: cable_state(a, b, c, STEEL)))(x, z, L)
    for field in ("sag", "lowest_z", "strained_length", "T_max", "angle_O", "lowest_s"):
        np.testing.assert_allclose(
            getattr(mapped, field), np.asarray(getattr(jitted, field))[:m], rtol=1e-13
        )
    # Solver options pass through; a traced invalid lane is NaN, the others unaffected.
    newton = jax.jit(lambda a, b, c: cable_state(a, b, c, STEEL, method="newton", max_iter=30))
    bad = newton(np.where(np.arange(m) == 1, -1.0, x), z, L)
    assert np.isnan(np.asarray(bad.sag)[1]) and not bool(bad.lowest_interior[1])
    assert int(bad.solution.status[1]) == jaxcable.Status.INVALID_INPUT
    good = np.arange(m) != 1
    np.testing.assert_allclose(np.asarray(bad.sag)[good], np.asarray(mapped.sag)[good], rtol=1e-9)
    with pytest.raises(ValueError):
        cable_state(-1.0, 0.0, 1.0, STEEL)


def _agree_with_jitted(state, jitted, fields):
    """The solution of ``state`` has the bits of ``jitted``'s; the read-off quantities (fused
    differently in a program of another size) agree to rounding."""
    for field in fields:
        np.testing.assert_array_equal(
            getattr(state.solution, field), np.asarray(getattr(jitted.solution, field))
        )
    for field in ("T_O", "angle_O", "lowest_x", "lowest_z", "sag", "sag_z", "strained_length"):
        want = np.asarray(getattr(jitted, field))
        atol = 1e-13 * np.max(np.abs(want))
        np.testing.assert_allclose(getattr(state, field), want, rtol=1e-13, atol=atol)


@pytest.mark.slow
def test_eager_calls_share_a_program_and_agree_with_a_jitted_call(sampled):
    """Eager ``cable_state`` calls of up to 256 cables are padded to one size
    (``_solve.in_buckets``): a new array length compiles nothing, and a cable's answer does
    not depend on the size of the call; it agrees with a jitted call's. In air, and for
    mooring lines on a seabed (friction given as a scalar)."""
    geo, _, jitted = sampled  # every regime, the chapter's first

    def state_of(x, z, L, mu, E, A, g):
        return cable_state(x, z, L, Cable(mu, E, A, g))

    lanes = tuple(np.asarray(geo[f][:37]) for f in "x z L mu E A g".split())
    state = eager_prefixes(state_of, lanes, "_cable_state")
    fields = ("Fx", "Fz", "Fz_O", "psi", "chi", "iterations", "status")
    _agree_with_jitted(state, jax.tree.map(lambda v: np.asarray(v)[:37], jitted), fields)

    rng = np.random.default_rng(6)
    x, z = rng.uniform(20.0, 120.0, 37), rng.uniform(5.0, 80.0, 37)
    L = np.hypot(x, z) * rng.uniform(1.0, 1.6, 37)  # suspended and touching
    chain, sea = Cable(mu=100.0, E=1e9, A=1e-2), jaxcable.Seabed(friction=0.5)

    def moored(x, z, L):
        return cable_state(x, z, L, chain, seabed=sea)

    state = eager_prefixes(moored, (x, z, L), "mooring_state_inputs")
    assert np.any(np.asarray(state.touchdown)) and not np.all(np.asarray(state.touchdown))
    fields = ("Fx", "Fz", "Fx_O", "Fz_O", "laid_length", "iterations", "status")
    _agree_with_jitted(state, default_jit(moored)(x, z, L), fields)


@pytest.mark.slow
def test_float32_inputs(sampled):
    geo, cable, st64 = sampled
    keep = geo["x"] / geo["L"] > 1e-3  # stay clear of float32's limits for near-vertical cables
    g32 = {k: np.asarray(v, np.float32) for k, v in geo.items()}
    c32 = Cable(g32["mu"], g32["E"], g32["A"], g32["g"])
    st32 = state_jit(g32["x"], g32["z"], g32["L"], c32)
    L = geo["L"]
    r = np.hypot(geo["x"], geo["z"])
    ok = np.asarray(st32.solution.converged) & keep
    assert ok.mean() > 0.8
    for field in ("sag", "lowest_z", "lowest_x", "strained_length", "sag_x", "sag_z"):
        v32 = np.asarray(getattr(st32, field))
        assert v32.dtype == np.float32, field
        assert np.all(np.isfinite(v32[ok])), field
        # float32 inputs are float64 inputs rounded by ~6e-8: compare on the length scale.
        err = np.abs(v32.astype(np.float64) - np.asarray(getattr(st64, field)))
        assert np.all(err[ok] <= 2e-4 * np.maximum(L, r)[ok]), (field, err[ok].max())
    xs, zs = profile(st32.Fx, st32.Fz, g32["L"], c32, g32["L"])
    assert xs.dtype == np.float32
    assert np.all(np.abs(np.asarray(xs) - g32["x"])[ok] <= 1e-5 * L[ok])
    assert np.all(np.abs(np.asarray(zs) - g32["z"])[ok] <= 1e-5 * L[ok])


# ---------------------------------------------------------------------------------------
# Plot helper (examples/profile.py runs in tests/test_examples.py)
# ---------------------------------------------------------------------------------------


def test_plot_cable_artists():
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxcable import plot

    fig, ax = plt.subplots()
    art = plot.cable(ax, 9.0, 3.0, 9.48, STEEL, 40, sag=True)
    assert len(art["profile"]) == 1 and len(art["arrows"]) == 2 and len(art["texts"]) == 2
    assert len(art["chord"]) == 1 and len(art["lowest"]) == 1 and len(art["legend"]) == 1
    xd, zd = art["profile"][0].get_data()
    assert abs(xd[-1] - 9.0) < 1e-9 and abs(zd[-1] - 3.0) < 1e-9
    plt.close(fig)


# ---------------------------------------------------------------------------------------
# cable_state of mooring lines (seabed=, buoyant lines; docs/mooring.md)
# ---------------------------------------------------------------------------------------

CHAIN = Cable(mu=100.0, E=1e9, A=1e-2)  # w = 981 N/m, EA = 1e7 N
#: Lanes of the eager seabed calls (a seabed solve costs seconds to compile per shape):
#: padded with the last line to the lanes of tests/test_seabed.py, whose compiled solve
#: they share.
SEA_LANES = 16


def _pad(values):
    return np.pad(np.asarray(values, float), (0, SEA_LANES - len(values)), "edge")


MOOR_X = _pad([80.0, 95.0, 70.0, 50.0])
MOOR_Z = _pad([40.0, 20.0, 30.0, 40.0])
# Friction with anchor tension left; no friction; a seabed 10 m below the anchor; slack
# (and copies of the slack line).
MOOR_SEA = jaxcable.Seabed(friction=_pad([0.5, 0.0, 0.0, 0.0]), depth=_pad([0, 0, 10, 0.0]))


@jax.jit
def _profile_and_tension(Fx, Fz, L, cable, s, seabed):
    """``profile`` and ``tension_along`` of mooring lines in one compiled program."""
    xs, zs = profile(Fx, Fz, L, cable, s, seabed=seabed)
    return xs, zs, tension_along(Fx, Fz, L, cable, s, seabed)


def test_cable_state_with_seabed():
    L, w, EA = 100.0, 981.0, 1e7
    st_ = cable_state(MOOR_X, MOOR_Z, L, CHAIN, seabed=MOOR_SEA)
    sol = jaxcable.solve(MOOR_X, MOOR_Z, L, CHAIN, seabed=MOOR_SEA)
    laid = np.asarray(st_.laid_length)
    np.testing.assert_array_equal(laid, np.asarray(sol.laid_length))
    assert np.all(np.asarray(st_.touchdown)) and np.all(laid > 1.0)
    assert np.all(np.asarray(sol.status) == 0)
    np.testing.assert_array_equal(np.asarray(st_.T_O), np.hypot(sol.Fx_O, sol.Fz_O))
    assert float(st_.T_O[0]) < float(sol.Fx[0])  # friction takes tension off the anchor
    Fx, Fz = np.asarray(st_.Fx), np.asarray(st_.Fz)
    # Touchdown point (written rule): V = 0 there, V grows by w per metre to Fz at the end.
    np.testing.assert_allclose(np.asarray(st_.lowest_s), L - Fz / w, rtol=1e-12)
    np.testing.assert_array_equal(np.asarray(st_.lowest_z), -np.asarray(MOOR_SEA.depth))
    # Dense sampling of the touching, taut lines (0-2) along their profile and tension.
    s = np.linspace(0.0, L, 40001)
    xs, zs, T = (
        np.asarray(v)
        for v in _profile_and_tension(Fx[:3, None], Fz[:3, None], L, CHAIN, s[None, :], _lanes(3))
    )
    np.testing.assert_allclose(xs[:, -1], MOOR_X[:3], rtol=1e-10)  # the profile ends at B
    distance = (xs * MOOR_Z[:3, None] - zs * MOOR_X[:3, None]) / np.hypot(MOOR_X, MOOR_Z)[:3, None]
    sag = np.asarray(st_.sag)[:3]
    assert np.all(distance.max(axis=1) <= sag + 1e-9) and np.all(distance.max(axis=1) > sag - 1e-6)
    strained = L + np.trapezoid(T, s, axis=1) / EA
    np.testing.assert_allclose(np.asarray(st_.strained_length)[:3], strained, rtol=1e-11)
    np.testing.assert_allclose(np.asarray(st_.T_max)[:3], T.max(axis=1), rtol=1e-12)
    i = np.argmin(np.abs(s[None, :] - np.asarray(st_.lowest_s)[:3, None]), axis=1)
    np.testing.assert_allclose(np.asarray(st_.lowest_x)[:3], xs[np.arange(3), i], atol=5e-3)
    # The slack line (3) hangs vertically from the end onto the seabed (written rules).
    assert float(Fx[3]) == 0.0
    np.testing.assert_allclose(float(laid[3]), L - float(Fz[3]) / w, rtol=1e-12)
    x3, z3 = MOOR_X[3], MOOR_Z[3]
    assert (float(st_.lowest_x[3]), float(st_.lowest_z[3])) == (x3, 0.0)
    np.testing.assert_allclose(float(st_.sag[3]), x3 * z3 / np.hypot(x3, z3), rtol=1e-12)
    np.testing.assert_allclose(
        float(st_.strained_length[3]), L + float(Fz[3]) ** 2 / (2 * w * EA), rtol=1e-12
    )


def _lanes(n):
    return jaxcable.Seabed(
        friction=np.asarray(MOOR_SEA.friction)[:n, None], depth=np.asarray(MOOR_SEA.depth)[:n, None]
    )


def test_cable_state_of_a_buoyant_line_is_the_mirrored_hanging_line():
    rope = Cable.submerged(mu=4.0, E=3e9, A=3e-3, A_displaced=4.2e-3)  # w < 0
    w = float(rope.w)
    st_ = cable_state(30.0, 10.0, 40.0, rope)
    # Mirror image (docs/mooring.md, section 5): a dry cable of weight |w|, z -> -z.
    dry = cable_state(30.0, -10.0, 40.0, Cable(mu=-w, E=float(rope.EA), A=1.0, g=1.0))
    assert st_.laid_length is None and dry.laid_length is None
    for k, sign in (("Fx", 1), ("Fz", -1), ("Fz_O", -1), ("T_max", 1), ("sag", 1)):
        np.testing.assert_allclose(
            float(getattr(st_, k)), sign * float(getattr(dry, k)), rtol=1e-10
        )
    np.testing.assert_allclose(float(st_.strained_length), float(dry.strained_length), rtol=1e-14)
    # Its lowest point is its lower end, O (the line bulges upward).
    assert (float(st_.lowest_x), float(st_.lowest_z)) == (0.0, 0.0)


def test_cable_state_with_seabed_gradients_against_finite_differences():
    sea = jaxcable.Seabed(friction=0.5)

    def read(x):
        st_ = cable_state(x, 40.0, 100.0, CHAIN, seabed=sea)
        return jnp.stack([st_.T_O, st_.laid_length, st_.sag, st_.strained_length])

    x0, h = 80.0, 1e-3
    jac = np.asarray(jax.jacfwd(read)(x0))
    fd = (
        8 * (np.asarray(read(x0 + h)) - np.asarray(read(x0 - h)))
        - (np.asarray(read(x0 + 2 * h)) - np.asarray(read(x0 - 2 * h)))
    ) / (12 * h)
    np.testing.assert_allclose(jac, fd, rtol=1e-6)
