"""jaxcable.moorpy.catenary: MoorPy's published test values, MoorPy itself, and the
original equations (mpmath) where MoorPy's answer is an approximation."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import mpmath as mp
import numpy as np
import pytest
from helpers import check_eager_against_jitted

from jaxcable import Status
from jaxcable.moorpy import PROFILE_U, catenary

CASES = json.loads((Path(__file__).parent / "data" / "moorpy_catenary_cases.json").read_text())
# Cases whose published values MoorPy reached by its straight-line fallback ("hardest").
APPROXIMATE = {7}


@pytest.mark.slow
@pytest.mark.parametrize("index", [i for i in range(10) if i not in APPROXIMATE])
def test_published_moorpy_values(index):
    ins, want = CASES["cases"][index]
    fAH, fAV, fBH, fBV, info = catenary(*ins[:5], CB=ins[5], HF0=ins[6], VF0=ins[7])
    assert int(info["status"]) == Status.OK
    got = [float(v) for v in (fAH, fAV, fBH, fBV, info["LBot"])]
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=0)


def _mp_suspended(x, z, L, w, EA, start):
    """(H, V) from eq. (15.1) in mpmath."""
    mp.mp.dps = 40
    x, z, L, w, EA = (mp.mpf(v) for v in (x, z, L, w, EA))

    def eqs(H, V):
        Vo = V - w * L
        return [
            (H / w) * (mp.asinh(V / H) - mp.asinh(Vo / H)) + H * L / EA - x,
            (mp.sqrt(H**2 + V**2) - mp.sqrt(H**2 + Vo**2)) / w + (V * L - w * L**2 / 2) / EA - z,
        ]

    H, V = mp.findroot(eqs, [mp.mpf(s) for s in start])
    return float(H), float(V)


def test_hardest_case_is_exact_where_moorpy_approximates():
    ins, published = CASES["cases"][7]
    fAH, fAV, fBH, fBV, info = catenary(*ins[:5], CB=ins[5])
    assert int(info["status"]) == Status.OK and int(info["ProfileType"]) == 1
    XF, ZF, L, EA, W = ins[:5]
    H, V = _mp_suspended(XF, ZF, L, W, EA, start=(60000.0, 60000.0))
    np.testing.assert_allclose([-float(fBH), -float(fBV)], [H, V], rtol=1e-11)
    # MoorPy's published answer is its fallback, percents away from the solution.
    assert abs(published[2] + H) > 0.01 * H


def test_symmetric_u_shape_equals_two_halves():
    half = catenary(*CASES["symmetric_U"]["half"][:5], CB=0)
    u = catenary(*CASES["symmetric_U"]["U"][:5], CB=CASES["symmetric_U"]["U"][5])
    assert int(u[4]["ProfileType"]) == PROFILE_U and int(u[4]["status"]) == 0
    fBH1, fBV1 = float(half[2]), float(half[3])
    np.testing.assert_allclose([float(v) for v in u[:4]], [-fBH1, fBV1, fBH1, fBV1], rtol=1e-12)
    np.testing.assert_allclose(float(u[4]["LBot"]), 2 * float(half[4]["LBot"]), rtol=1e-12)


#: Lines of the jitted drop-in below: touchdown ... suspended, with (ZF, L, EA, W).
XF_4 = np.array([380.0, 400.0, 420.0, 480.0])
ARGS = (200.0, 500.0, 5e9, 800.0)
JITTED = jax.jit(lambda x, cb: catenary(x, *ARGS, CB=cb))


@pytest.mark.slow
def test_arrays_broadcast_and_jit_and_stiffness_is_the_derivative():
    XF, args, jitted = jnp.asarray(XF_4), ARGS, JITTED
    out = jitted(XF, 0.3)
    fAH, fAV, fBH, fBV, info = out
    assert info["stiffnessB"].shape == (4, 2, 2) and np.all(np.asarray(info["status"]) == 0)
    profile = np.asarray(info["ProfileType"])
    assert set(profile[:3]) <= {2, 3} and profile[3] == 1
    # stiffnessB = -d(fBH, fBV)/d(XF, ZF), by central differences of the (jitted) drop-in
    # itself: the same compiled program at the shifted offsets.
    h = 1e-4
    plus = jitted(XF + h, 0.3)
    minus = jitted(XF - h, 0.3)
    dfBH = (np.asarray(plus[2]) - np.asarray(minus[2])) / (2 * h)
    np.testing.assert_allclose(np.asarray(info["stiffnessB"])[:, 0, 0], -dfBH, rtol=1e-6)
    grads = jax.grad(lambda cb: catenary(400.0, *args, CB=cb)[0])(0.3)
    assert np.isfinite(float(grads)) and float(grads) < 0  # friction relieves the anchor


def test_unsupported_arguments_raise():
    with pytest.raises(ValueError, match="alpha"):
        catenary(400, 200, 500.0, 7.51e12, 800.0, alpha=10)
    with pytest.raises(ValueError, match="plots"):
        catenary(400, 200, 500.0, 7.51e12, 800.0, plots=4)
    with pytest.raises(ValueError, match="ZF"):
        catenary(400, -200, 500.0, 7.51e12, 800.0)


@pytest.mark.slow
def test_agrees_with_moorpy_where_it_converges():
    moorpy = pytest.importorskip("moorpy.Catenary")
    rng = np.random.default_rng(5)
    rows = []
    for _ in range(12):
        L = rng.uniform(100, 1000)
        z = rng.uniform(0.1, 0.8) * L
        x = rng.uniform(0.5, 0.95) * np.sqrt(L**2 - z**2) + 0.05 * L
        rows.append(
            (x, z, L, rng.choice([1e8, 1e10]), rng.uniform(50, 1500), rng.choice([0.0, 0.3, 2.0]))
        )
    rows = np.array(rows)
    ours = catenary(*rows[:, :5].T, CB=rows[:, 5])
    for i, r in enumerate(rows):
        ref = moorpy.catenary(*r[:5], CB=r[5], Tol=1e-10, MaxIter=200)
        if ref[4]["ProfileType"] not in (1, 2, 3, 4):
            continue
        got = [float(np.asarray(v)[i]) for v in ours[:4]]
        scale = max(abs(v) for v in ref[:4])
        np.testing.assert_allclose(got, ref[:4], atol=1e-7 * scale)
        assert int(np.asarray(ours[4]["ProfileType"])[i]) == ref[4]["ProfileType"]


@pytest.mark.slow
def test_eager_calls_share_a_small_program_with_a_jitted_calls_bits():
    """Eager calls of up to 256 lines are padded to one size (``_solve.in_buckets``);
    every output, the stiffness matrices and node coordinates included, has the bits of
    the jitted drop-in on the unpadded arrays."""

    def lines(XF):
        return catenary(XF, *ARGS, CB=0.3)

    full = check_eager_against_jitted(lines, (XF_4,), "_lines", jitted=lambda x: JITTED(x, 0.3))
    assert np.all(np.asarray(full[4]["status"]) == 0)
