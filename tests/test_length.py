"""length_for_tension and min_tension: round trips through solve, limits, derivatives."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import check_eager_against_jitted, default_jit
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

import jaxcable
from jaxcable import Cable, Status, testsets

STEEL = Cable(mu=0.079, E=100e9, A=4e-6 * np.pi)

#: Lanes of every jitted call below. Each new input shape costs a compilation of the nested
#: loops (the larger part of this file's time), so every call pads its inputs to this many
#: lanes, or runs in blocks of it, and each function compiles once (lanes are independent:
#: tests/test_lanes.py).
LANES = 512


def _in_lanes(fn, jit=jax.jit):
    """``fn`` (``jit``-ted) on inputs broadcast to 1-D and padded to ``LANES`` lanes by
    repeating the last one; results sliced back to the inputs' broadcast shape."""
    jitted = jit(fn)

    def call(*args):
        leaves, tree = jax.tree.flatten(args)
        shape = np.broadcast_shapes(*(np.shape(a) for a in leaves))
        n = int(np.prod(shape))
        flat = [np.broadcast_to(np.asarray(a, np.float64), shape).reshape(-1) for a in leaves]
        blocks = []
        for start in range(0, n, LANES):
            part = [a[start : start + LANES] for a in flat]
            part = [np.pad(a, (0, LANES - a.size), mode="edge") for a in part]
            out = jitted(*jax.tree.unflatten(tree, part))
            blocks.append(jax.tree.map(np.asarray, out))
        return jax.tree.map(lambda *v: np.concatenate(v)[:n].reshape(shape), *blocks)

    return call


solve = _in_lanes(jaxcable.solve)
_min_info = _in_lanes(lambda x, z, c: jaxcable.min_tension(x, z, c, return_info=True))
# Also the reference of the eager test, whose small program is lean: a user's jitted one.
length_info = _in_lanes(
    lambda x, z, T, c: jaxcable.length_for_tension(x, z, T, c, return_info=True), default_jit
)
slack_info = _in_lanes(
    lambda x, z, T, c: jaxcable.length_for_tension(x, z, T, c, branch="slack", return_info=True)
)


def min_tension(x, z, cable):
    """``(T_min, L_star)`` of ``jaxcable.min_tension`` (the one compiled program, with info)."""
    info = _min_info(x, z, cable)
    return info.T_min, info.L_star


def _taut_branch_sets(n, seed):
    """Every regime set, restricted to the taut branch L < L* (the documented domain)."""
    names = ["chapter", "upward", "horizontal", "taut", "soft", "mooring", "tiny"]
    sets = testsets.all_sets(n, seed)
    fields = ("x", "z", "L", "mu", "E", "A", "g")
    s = {f: np.concatenate([getattr(sets[k], f) for k in names]) for f in fields}
    _, L_star = min_tension(s["x"], s["z"], Cable(s["mu"], s["E"], s["A"], s["g"]))
    keep = np.asarray(s["L"] < np.asarray(L_star))
    return {f: v[keep] for f, v in s.items()}


@pytest.mark.slow
def test_round_trip_across_regimes():
    s = _taut_branch_sets(60, seed=2)
    assert s["x"].shape[0] > 100
    cable = Cable(s["mu"], s["E"], s["A"], s["g"])
    T = np.asarray(solve(s["x"], s["z"], s["L"], cable).T)
    info = length_info(s["x"], s["z"], T, cable)
    assert np.all(np.asarray(info.converged))
    np.testing.assert_allclose(np.asarray(info.L), s["L"], rtol=1e-9)
    np.testing.assert_allclose(np.asarray(info.T), T, rtol=1e-10)


@settings(max_examples=30, deadline=None)
@given(
    x=st.floats(0.05, 30.0),
    angle=st.floats(-1.5, 1.5),
    stretch=st.floats(-0.3, 2e-3),
    EA=st.floats(1e3, 1e7),
    mu=st.floats(1e-3, 3.0),
)
@pytest.mark.slow
def test_round_trip_property(x, angle, stretch, EA, mu):
    """L -> solve -> T -> length_for_tension -> L on the taut branch; above it, the length
    found gives the same T and lies on the taut branch."""
    z = x * np.tan(angle)
    chord = np.hypot(x, z)
    L = chord * (1.0 - stretch)
    cable = Cable(mu, EA, 1.0)
    T_min, L_star = (float(v) for v in min_tension(x, z, cable))
    T = float(solve(x, z, L, cable).T)
    assume(T > T_min * (1 + 1e-6))
    info = length_info(x, z, T, cable)
    assert bool(info.converged)
    if L < L_star:
        np.testing.assert_allclose(float(info.L), L, rtol=1e-8)
    else:  # the slack-branch length has a taut-branch twin with the same end tension
        assert float(info.L) <= L_star * (1 + 1e-6)
        np.testing.assert_allclose(float(info.T), T, rtol=1e-10)


@pytest.mark.slow
def test_steep_taut_cables_round_trip():
    """Stiff, nearly straight cables, where T(L) is steep (|dlnT/dlnL| up to ~1e5): the
    rounding of L alone moves T by more than sqrt(eps) T, which once made the loop report
    an in-range T as out of range (the first case below, found by the robot example)."""
    rng = np.random.default_rng(7)
    n = 400
    x = np.concatenate([[0.6274385201545833], rng.uniform(0.05, 30.0, n)])
    angle = np.concatenate([[np.arctan2(2.296786459909467, x[0])], rng.uniform(-1.55, 1.55, n)])
    z = x * np.tan(angle)
    EA = np.concatenate([[1.2e6], 10 ** rng.uniform(5, 9, n)])
    stretch = np.concatenate([[0.0], 10 ** rng.uniform(-7, -3, n)])
    cable = Cable(0.079, EA, 1.0)
    chord = np.hypot(x, z)
    L = chord * (1.0 - stretch)
    L[0] = 2.380806663
    T = np.array(solve(x, z, L, cable).T)
    T[0] = 73.7
    info = length_info(x, z, T, cable)
    assert np.all(np.asarray(info.status) == Status.OK)
    np.testing.assert_allclose(np.asarray(info.L)[1:], L[1:], rtol=1e-9)
    T_back = np.asarray(solve(x, z, np.asarray(info.L), cable).T)
    np.testing.assert_allclose(T_back, T, rtol=1e-6)
    eager = jaxcable.length_for_tension(x[0], z[0], 73.7, Cable(0.079, 1e11, 1.2e-5))
    np.testing.assert_allclose(float(eager), float(info.L[0]), rtol=1e-12)


@pytest.mark.slow
def test_min_tension_analytic_and_dense_sampling():
    # Nearly inextensible cable, ends at one height: c tanh c = 1 (see the docstring).
    c = brentq(lambda c: c * np.tanh(c) - 1.0, 0.5, 2.0)
    x = 4.0
    stiff = Cable(0.079, 1e20, 1.0)
    T_min, L_star = min_tension(np.array([x]), np.array([0.0]), stiff)
    w = float(stiff.w)
    np.testing.assert_allclose(float(T_min[0]), w * x * np.cosh(c) / (2 * c), rtol=1e-10)
    np.testing.assert_allclose(float(L_star[0]), x * np.sinh(c) / c, rtol=1e-7)
    # Elastic cables: no length on a dense grid has a smaller end tension.
    xs, zs = np.array([3.0, 0.5, 2.0]), np.array([-2.0, 4.0, -0.1])
    soft = Cable(0.5, 2e3, 1.0)
    T_min, L_star = (np.asarray(v) for v in min_tension(xs, zs, soft))
    for i in range(3):
        grid = np.asarray(L_star[i]) * np.linspace(0.9, 1.1, 2001)
        T_grid = np.asarray(
            solve(np.full_like(grid, xs[i]), np.full_like(grid, zs[i]), grid, soft).T
        )
        assert T_min[i] <= T_grid.min() * (1 + 1e-12)
        assert T_min[i] >= T_grid.min() * (1 - 1e-6)


@pytest.mark.slow
def test_out_of_range_tension():
    with pytest.raises(ValueError, match="T must exceed the minimum end tension T_min = 1.2"):
        jaxcable.length_for_tension(3.0, -2.0, 0.5, STEEL)
    with pytest.raises(ValueError, match="T must be > 0"):
        jaxcable.length_for_tension(3.0, -2.0, -1.0, STEEL)
    with pytest.raises(ValueError, match="x"):
        jaxcable.length_for_tension(-3.0, -2.0, 10.0, STEEL)
    # Traced: the out-of-range lane is NaN and flagged, the other lane is unaffected.
    info = length_info(np.array([3.0, 3.0]), np.array([-2.0, -2.0]), np.array([0.5, 50.0]), STEEL)
    assert np.isnan(float(info.L[0])) and int(info.status[0]) == Status.OUT_OF_RANGE
    assert int(info.status[1]) == Status.OK
    T = float(solve(3.0, -2.0, float(info.L[1]), STEEL).T)
    np.testing.assert_allclose(T, 50.0, rtol=1e-12)


@pytest.mark.slow
def test_derivatives_match_finite_differences():
    """grad of L in (x, z, T, mu, E) against central differences of length_for_tension."""
    args = np.array([3.0, -2.0, 40.0, 0.079, 1e6])

    def L_of(a):
        return jaxcable.length_for_tension(a[0], a[1], a[2], Cable(a[3], a[4], 1.0))

    # One program for the gradient and the second derivatives along T: forward over
    # reverse through the same implicit rule (its primal output is the gradient).
    e2 = np.eye(5)[2]
    grad_and_hess = jax.jit(lambda a: jax.jvp(jax.grad(L_of), (a,), (jnp.asarray(e2),)))
    grad, hess_row = (np.asarray(v) for v in grad_and_hess(jnp.asarray(args)))
    # The perturbed inputs, one lane each (up in i, then down in i), in one batched call.
    h = 1e-5 * np.abs(args)
    a = np.concatenate([args + np.diag(h), args - np.diag(h)])
    L = length_info(a[:, 0], a[:, 1], a[:, 2], Cable(a[:, 3], a[:, 4], 1.0)).L
    fd = (L[: args.size] - L[args.size :]) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-12)
    # Second order: the row of the Hessian along T against differences of the gradient.
    h = 1e-4 * args[2]
    fd = (
        np.asarray(grad_and_hess(args + h * e2)[0]) - np.asarray(grad_and_hess(args - h * e2)[0])
    ) / (2 * h)
    np.testing.assert_allclose(hess_row, fd, rtol=1e-5, atol=1e-14)


@pytest.mark.slow
def test_float32_round_trip_and_vmap():
    x = jnp.asarray([3.0, 5.0, 1.0], jnp.float32)
    z = jnp.asarray([-2.0, 1.0, -0.5], jnp.float32)
    L = jnp.asarray([3.6, 5.1, 1.1], jnp.float32)
    cable = Cable(jnp.float32(0.079), jnp.float32(100e9), jnp.float32(4e-6 * np.pi))
    T = jaxcable.solve(x, z, L, cable).T
    L_back = jax.jit(jax.vmap(lambda a, b, t: jaxcable.length_for_tension(a, b, t, cable)))(x, z, T)
    assert L_back.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(L_back), np.asarray(L), rtol=1e-5)


README_STEEL = Cable(mu=0.079, E=100e9, A=1.2566e-5)


@pytest.mark.slow
@pytest.mark.parametrize("T", [1e14, 1e16, 1e300])
def test_huge_tension_is_found_or_not_converged_never_blamed_on_T_min(T):
    """Old code: T >= 1e14 N raised "T must exceed T_min = 2.29 N" (INVALID_INPUT under
    jit), and T = 1e300 leaked solve's "L must be finite and > 0"."""
    for info in (
        jaxcable.length_for_tension(5.0, -2.0, T, README_STEEL, return_info=True),
        length_info(5.0, -2.0, T, README_STEEL),  # under jit
    ):
        status = int(info.status)
        assert status in (Status.OK, Status.NOT_CONVERGED), status
        if status == Status.OK:
            T_back = float(solve(5.0, -2.0, float(info.L), README_STEEL).T)
            np.testing.assert_allclose(T_back, T, rtol=1e-7)
        else:
            assert np.isnan(float(info.L)) and np.isnan(float(info.T))


@pytest.mark.slow
def test_slack_branch_gives_back_the_readme_cable():
    """The README's cable (x=5, z=-2, L=8): the taut branch answers 5.994 m for its
    tension, the slack branch 8 m; both solve forward to the wanted T."""
    T = float(solve(5.0, -2.0, 8.0, README_STEEL).T)
    slack = jaxcable.length_for_tension(5.0, -2.0, T, README_STEEL, branch="slack")
    taut = jaxcable.length_for_tension(5.0, -2.0, T, README_STEEL)
    np.testing.assert_allclose(float(slack), 8.0, rtol=1e-10)
    assert float(taut) < 6.0
    _, L_star = jaxcable.min_tension(5.0, -2.0, README_STEEL)
    assert float(taut) < float(L_star) < float(slack)


@pytest.mark.slow
def test_slack_branch_round_trips_across_regimes():
    """Slack lengths over a few regimes: forward solve gives the wanted T, L >= L*, and
    brentq on T(L) - T over [L*, 2 L] (an independent root finder) finds the same L."""
    s = testsets.all_sets(4, seed=3)
    names = ["chapter", "slack", "mooring", "upward"]
    x, z, L, mu, E, A, g = (
        np.concatenate([getattr(s[k], f) for k in names])
        for f in ("x", "z", "L", "mu", "E", "A", "g")
    )
    cable = Cable(mu, E, A, g)
    _, L_star = (np.asarray(v) for v in min_tension(x, z, cable))
    keep = L > 1.01 * L_star  # cables on the slack side: their own tension is the target
    T = np.asarray(solve(x, z, L, cable).T)
    info = slack_info(x[keep], z[keep], T[keep], Cable(mu[keep], E[keep], A[keep], g[keep]))
    assert np.all(np.asarray(info.status) == Status.OK)
    np.testing.assert_allclose(np.asarray(info.L), L[keep], rtol=1e-8)
    for i in np.flatnonzero(keep)[:3]:
        one = Cable(mu[i], E[i], A[i], g[i])

        def f(length, i=i, one=one):
            return float(solve(x[i], z[i], length, one).T) - T[i]

        root = brentq(f, L_star[i], 2 * L[i], xtol=1e-14 * L[i], rtol=1e-14)
        j = int(np.flatnonzero(np.flatnonzero(keep) == i)[0])
        np.testing.assert_allclose(float(info.L[j]), root, rtol=1e-9)


@pytest.mark.slow
def test_slack_branch_out_of_range_and_bad_branch():
    with pytest.raises(ValueError, match="T must exceed the minimum end tension"):
        jaxcable.length_for_tension(5.0, -2.0, 1.0, README_STEEL, branch="slack")
    info = slack_info(5.0, -2.0, 1.0, README_STEEL)  # under jit
    assert int(info.status) == Status.OUT_OF_RANGE and np.isnan(float(info.L))
    with pytest.raises(ValueError, match="branch must be one of"):
        jaxcable.length_for_tension(5.0, -2.0, 3.0, README_STEEL, branch="long")


@pytest.mark.slow
def test_min_tension_reports_a_status():
    """min_tension(return_info=True): NaN lanes say why (old code: bare NaN)."""
    info = _min_info(np.array([5.0, -1.0]), -2.0, README_STEEL)  # under jit
    assert [int(v) for v in info.status] == [Status.OK, Status.INVALID_INPUT]
    assert np.isnan(float(info.T_min[1])) and float(info.T_min[0]) > 0


@pytest.mark.slow
def test_eager_calls_share_a_small_program_with_a_jitted_calls_bits():
    """Eager calls of up to 256 ends are padded to one size (``_solve.in_buckets``), those
    of ``length_for_tension`` built with the lean CPU emitters (``_fast.lean_jit``); each
    end's length, tension, iteration count and status (and minimum tension) have the bits
    of the file's jitted call."""
    rng = np.random.default_rng(5)
    n = 37
    x = rng.uniform(1.0, 9.0, n)
    z = rng.uniform(-6.0, 6.0, n)
    L = np.hypot(x, z) * rng.uniform(1.0001, 1.5, n)
    T = solve(x, z, L, STEEL).T  # at least T_min by definition

    def lengths(x, z, T):
        return jaxcable.length_for_tension(x, z, T, STEEL, return_info=True)

    full = check_eager_against_jitted(
        lengths, (x, z, T), "_length_root", jitted=lambda x, z, T: length_info(x, z, T, STEEL)
    )
    assert np.all(np.asarray(full.status) == Status.OK)
    # min_tension's eager arrays too (a kernel of plain jax.jit), against the file's jitted call.
    least = check_eager_against_jitted(
        lambda x, z: jaxcable.min_tension(x, z, STEEL, return_info=True),
        (x, z),
        "_min_tension",
        jitted=lambda x, z: _min_info(x, z, STEEL),
    )
    assert np.all(np.asarray(least.status) == Status.OK)
    assert np.all(np.asarray(least.T_min) <= np.asarray(T))
