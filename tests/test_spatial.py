"""3-D cable forces and stiffness matrices (section 8 of docs/theory.md)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import check_eager_against_jitted, touchdown_switch

import jaxcable
from jaxcable import Cable, testsets

STEEL = Cable(mu=0.079, E=100e9, A=4e-6 * np.pi)
EPS64 = float(np.finfo(np.float64).eps)

forces_3d = jax.jit(jaxcable.cable_forces_3d)
solve = jax.jit(jaxcable.solve)
stiffness = jax.jit(jaxcable.stiffness)
stiffness_3d = jax.jit(jaxcable.stiffness_3d)


def _total(P, B, L, up):
    f_B, f_P, _ = jaxcable.cable_forces_3d(P, B, L, STEEL, up)
    return jnp.sum(f_B * f_B) + jnp.sum(f_P)


#: Lanes of the batched calls of the slow tests below: each input shape costs a compilation,
#: so their calls pad the arrays' first axis to this many lanes and share one program per
#: function and signature (lanes are independent: tests/test_lanes.py).
LANES = 288


def _in_lanes(fn):
    """``fn`` (jitted) with every array argument padded along its first axis to ``LANES``
    by repeating its last row; results cut back to the inputs' number of rows."""
    jitted = jax.jit(fn)

    def call(*args):
        leaves, tree = jax.tree.flatten(args)
        n = max(np.shape(a)[0] for a in leaves if np.ndim(a))
        assert n <= LANES

        def pad(a):
            if not np.ndim(a):
                return a
            return np.pad(np.asarray(a), [(0, LANES - n)] + [(0, 0)] * (np.ndim(a) - 1), "edge")

        out = jitted(*jax.tree.unflatten(tree, [pad(a) for a in leaves]))
        return jax.tree.map(lambda v: np.asarray(v)[:n], out)

    return call


def steel(n):
    """``STEEL`` with one value per lane: the pytree of the mixed sets' cables, so that the
    slow tests share one program per function."""
    return Cable(*(np.full(n, float(getattr(STEEL, f))) for f in ("mu", "E", "A", "g")))


def vertical(n):
    """``up = (0, 0, 1)`` per lane (the calls pass ``up`` as an array, as the others do)."""
    return np.broadcast_to([0.0, 0.0, 1.0], (n, 3))


forces_3d_n = _in_lanes(jaxcable.cable_forces_3d)
solve_n = _in_lanes(jaxcable.solve)
stiffness_n = _in_lanes(jaxcable.stiffness)
stiffness_3d_n = _in_lanes(jaxcable.stiffness_3d)
grad_total_n = _in_lanes(jax.grad(_total, argnums=1))


def random_frames(rng, n):
    """Random unit ``up`` vectors and a random unit horizontal direction ``e`` for each."""
    up = rng.normal(size=(n, 3))
    up /= np.linalg.norm(up, axis=1, keepdims=True)
    e = rng.normal(size=(n, 3))
    e -= np.sum(e * up, axis=1, keepdims=True) * up
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    return up, e


def mixed_set(n, seed):
    sets = testsets.all_sets(n, seed)
    names = ["chapter", "upward", "horizontal", "near_vertical", "slack", "soft", "mooring"]
    parts = [sets[k] for k in names]

    def cat(field):
        return np.concatenate([getattr(p, field) for p in parts])

    return {f: cat(f) for f in ("x", "z", "L", "mu", "E", "A", "g")}


@pytest.mark.slow
def test_agrees_with_rotated_planar_solve():
    rng = np.random.default_rng(1)
    s = mixed_set(40, seed=3)
    n = s["x"].shape[0]
    cable = Cable(mu=s["mu"], E=s["E"], A=s["A"], g=s["g"])
    up, e = random_frames(rng, n)
    # A random length for up (it is normalised) and a random exit point.
    scale = rng.uniform(0.2, 5.0, size=(n, 1))
    P = rng.uniform(-20.0, 20.0, size=(n, 3))
    B = P + s["x"][:, None] * e + s["z"][:, None] * up
    # Reference: the planar solve at the offsets the points really have (long double).
    d = B.astype(np.longdouble) - P.astype(np.longdouble)
    upl = up.astype(np.longdouble)
    z_ref = np.sum(d * upl, axis=1)
    dh = d - z_ref[:, None] * upl
    x_ref = np.sqrt(np.sum(dh * dh, axis=1))
    e_ref = (dh / x_ref[:, None]).astype(np.float64)
    x_ref, z_ref = x_ref.astype(np.float64), z_ref.astype(np.float64)
    sol = solve_n(x_ref, z_ref, s["L"], cable)
    want_B = -(np.asarray(sol.Fx)[:, None] * e_ref + np.asarray(sol.Fz)[:, None] * up)
    want_P = np.asarray(sol.Fx)[:, None] * e_ref + np.asarray(sol.Fz_O)[:, None] * up

    f_B, f_P, sol3 = forces_3d_n(P, B, s["L"], cable, up * scale)
    assert np.all(np.asarray(sol3.converged))
    # Rounding of the 3-D geometry moves (x, z) by a few ulp of |P| + |B|; the force moves
    # by the stiffness times that: scale the tolerance by it.
    K = np.abs(np.asarray(stiffness_n(x_ref, z_ref, s["L"], cable))).max(axis=(1, 2))
    size = np.abs(P).max(axis=1) + np.abs(B).max(axis=1)
    tol = 64 * EPS64 * (np.linalg.norm(want_B, axis=1) + c_w(cable) * s["L"] + K * size)
    assert np.all(np.linalg.norm(np.asarray(f_B) - want_B, axis=1) <= tol)
    assert np.all(np.linalg.norm(np.asarray(f_P) - want_P, axis=1) <= tol)
    # The supports carry the weight of the cable.
    weight = -(s["mu"] * s["g"] * s["L"])[:, None] * up
    np.testing.assert_allclose(np.asarray(f_B + f_P), weight, rtol=1e-9, atol=0)


def c_w(cable):
    return np.asarray(cable.mu) * np.asarray(cable.g)


@pytest.mark.slow
@pytest.mark.parametrize("slack", [True, False])
def test_vertical_limit(slack):
    """B directly above or below P (offsets 0 .. 1e-9 m): finite, continuous, and equal to the
    planar solve at that offset (at 1e-40 L for an exactly vertical cable)."""
    rng = np.random.default_rng(7 + slack)
    n = 24
    up, e = random_frames(rng, n)
    L = rng.uniform(0.5, 20.0, n)
    sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)  # B above P, then below
    z = sign * L * (rng.uniform(0.1, 0.95, n) if slack else 1.0 + rng.uniform(1e-6, 1e-4, n))
    offset = np.concatenate([np.zeros(n // 3), 10.0 ** rng.uniform(-30, -9, n - n // 3)])
    P = np.zeros((n, 3)) if slack else rng.uniform(-3.0, 3.0, (n, 3))
    # Axis-aligned frames for the exact-zero offsets so that d_h is exactly 0 there.
    up[: n // 3] = np.array([0.0, 0.0, 1.0])
    e[: n // 3] = np.array([1.0, 0.0, 0.0])
    B = P + offset[:, None] * e + z[:, None] * up
    lanes = steel(n)
    f_B, f_P, sol3 = forces_3d_n(P, B, L, lanes, up)
    assert np.all(np.isfinite(np.asarray(f_B))) and np.all(np.asarray(sol3.converged))
    z3 = np.sum((B - P) * up, axis=1)
    x_planar = np.maximum(offset, 1e-40 * L)
    sol = solve_n(x_planar, z3, L, lanes)
    wL = float(STEEL.w) * L  # the scale of the vertical forces (Fz can cancel to ~0)
    for got, want in ((sol3.Fz, sol.Fz), (sol3.Fz_O, sol.Fz_O)):
        got, want = np.asarray(got), np.asarray(want)
        assert np.all(np.abs(got - want) <= 1e-10 * (np.abs(want) + wL))
    horizontal = np.asarray(f_B) + np.asarray(sol3.Fz)[:, None] * up
    assert np.all(np.linalg.norm(horizontal, axis=1) <= 1e-8 * np.abs(np.asarray(sol.Fz)) + 1e-300)
    assert np.all(np.asarray(sol3.Fx)[: n // 3] == 0.0)
    # Continuity: a further 1e-9 m sideways changes the force by at most that times the
    # lateral stiffness Fx/x, which is below (tension / chord) for a stretched cable and
    # below w/2 for a slack one (Fx/x = w / (2 (eps + psi))).
    B_off = B + 1e-9 * e
    f_B_off = np.asarray(forces_3d_n(P, B_off, L, lanes, up)[0])
    change = np.linalg.norm(f_B_off - np.asarray(f_B), axis=1)
    tension = np.maximum(np.linalg.norm(np.asarray(f_B), axis=1), np.linalg.norm(f_P, axis=1))
    assert np.all(change <= 2e-9 * (tension / np.abs(z) + float(STEEL.w)))
    # Finite derivatives: the stiffness, and reverse mode through the 3-D map.
    J = np.asarray(stiffness_3d_n(P, B, L, lanes, up))
    assert np.all(np.isfinite(J))

    grad = np.asarray(grad_total_n(P, B, L, up))
    assert np.all(np.isfinite(grad))


@pytest.mark.slow
def test_vertical_limit_float32():
    P = jnp.zeros((3, 3), jnp.float32)
    B = jnp.array([[0.0, 0.0, -2.0], [1e-9, 0.0, -2.0], [0.0, 0.0, 3.0]], jnp.float32)
    L = jnp.full(3, 2.5, jnp.float32)
    cable = Cable(jnp.float32(0.079), jnp.float32(100e9), jnp.float32(4e-6 * np.pi))
    f_B, f_P, sol = forces_3d(P, B, L, cable)
    assert f_B.dtype == jnp.float32 and sol.Fz.dtype == jnp.float32
    assert np.all(np.isfinite(np.asarray(f_B))) and np.all(np.asarray(sol.converged))
    J = stiffness_3d(P, B, L, cable)
    assert J.dtype == jnp.float32 and np.all(np.isfinite(np.asarray(J)))
    ref = solve_n(
        np.array([1e-40, 1e-9, 1e-40]), np.array([-2.0, -2.0, 3.0]), np.full(3, 2.5), steel(3)
    )
    np.testing.assert_allclose(np.asarray(sol.Fz), np.asarray(ref.Fz), rtol=1e-5)


@pytest.mark.slow
def test_gradient_matches_finite_differences():
    """Reverse-mode gradient of a scalar of both forces vs central differences in B, P, L."""
    rng = np.random.default_rng(11)
    up, e = random_frames(rng, 1)
    P = jnp.asarray(rng.uniform(-2, 2, 3))
    B = P + 3.0 * jnp.asarray(e[0]) - 1.5 * jnp.asarray(up[0])
    L = np.asarray(3.6)  # not weak-typed, as the perturbed values: one program for all
    weights = jnp.asarray(rng.normal(size=(2, 3)))
    upj = jnp.asarray(up[0])

    @jax.jit
    def scalar(P, B, L):
        fb, fp, _ = jaxcable.cable_forces_3d(P, B, L, STEEL, upj)
        return jnp.sum(weights[0] * fb) + jnp.sum(weights[1] * fp)

    grads = jax.jit(jax.grad(scalar, argnums=(0, 1, 2)))(P, B, L)
    h = 1e-6
    for k, arg in enumerate((P, B, L)):
        flat = np.atleast_1d(np.asarray(arg))
        for i in range(flat.size):
            step = np.zeros_like(flat)
            step[i] = h
            args = [P, B, L]
            shape = np.shape(arg)
            args[k] = jnp.asarray((flat + step).reshape(shape))
            up_v = scalar(*args)
            args[k] = jnp.asarray((flat - step).reshape(shape))
            fd = (up_v - scalar(*args)) / (2 * h)
            np.testing.assert_allclose(np.atleast_1d(grads[k])[i], fd, rtol=1e-6, atol=1e-6)


@pytest.mark.slow
def test_stiffness_finite_differences_and_symmetry():
    sets = testsets.all_sets(30, seed=5)
    s = {
        f: np.concatenate([getattr(sets[k], f) for k in ("chapter", "upward", "slack", "soft")])
        for f in ("x", "z", "L", "mu", "E", "A", "g")
    }
    cable = Cable(mu=s["mu"], E=s["E"], A=s["A"], g=s["g"])
    K = np.asarray(stiffness_n(s["x"], s["z"], s["L"], cable))
    assert K.shape == (s["x"].shape[0], 2, 2)
    # Steps well inside the scales on which the forces vary: x (slack, near-vertical) and
    # the chord's distance from L (near-taut).
    gap = np.abs(s["L"] - np.hypot(s["x"], s["z"]))
    h = 1e-3 * np.minimum(np.minimum(s["x"], s["L"]), np.maximum(gap, 1e-7 * s["L"]))

    def F(x, z):
        sol = solve_n(x, z, s["L"], cable)
        return np.stack([np.asarray(sol.Fx), np.asarray(sol.Fz)], axis=-1)

    # Fourth-order central differences (Richardson) in x and in z.
    for j, (dx, dz) in enumerate(((h, 0 * h), (0 * h, h))):
        fd = (
            8 * (F(s["x"] + dx, s["z"] + dz) - F(s["x"] - dx, s["z"] - dz))
            - (F(s["x"] + 2 * dx, s["z"] + 2 * dz) - F(s["x"] - 2 * dx, s["z"] - 2 * dz))
        ) / (12 * h[:, None])
        scale = np.abs(K).max(axis=(1, 2))[:, None]
        assert np.all(np.abs(K[:, :, j] - fd) <= 1e-6 * scale)
    # A conservative cable has a symmetric stiffness (an independent physical property).
    scale = np.abs(K).max(axis=(1, 2))
    assert np.all(np.abs(K[:, 0, 1] - K[:, 1, 0]) <= 1e-8 * scale)


def test_stiffness_matches_moorpy():
    catenary = pytest.importorskip("moorpy.Catenary").catenary
    cases = [(2.0, -1.0, 2.5), (5.0, 2.0, 6.0), (3.0, -4.0, 5.001), (10.0, -1.0, 10.2)]
    K = np.asarray(stiffness(*(np.array(c) for c in zip(*cases, strict=True)), STEEL))
    for (x, z, L), K_i in zip(cases, K, strict=True):
        *_, info = catenary(
            x, z, L, float(STEEL.EA), float(STEEL.w), CB=-1e4, Tol=1e-12, MaxIter=200
        )
        np.testing.assert_allclose(K_i, info["stiffnessB"], rtol=1e-6)


@pytest.mark.slow
def test_stiffness_3d_finite_differences_and_planar_form():
    rng = np.random.default_rng(13)
    n = 6
    up, e = random_frames(rng, n)
    side = np.cross(up, e)
    P = rng.uniform(-5, 5, (n, 3))
    x = rng.uniform(0.5, 4.0, n)
    z = rng.uniform(-4.0, 2.0, n)
    L = np.hypot(x, z) * rng.uniform(1.0, 1.3, n)
    B = P + x[:, None] * e + z[:, None] * up
    lanes = steel(n)
    J = np.asarray(stiffness_3d_n(P, B, L, lanes, up))
    # Central differences of the force on B.
    h = 1e-6
    fd = np.empty_like(J)
    for j in range(3):
        step = np.zeros(3)
        step[j] = h
        plus = np.asarray(forces_3d_n(P, B + step, L, lanes, up)[0])
        minus = np.asarray(forces_3d_n(P, B - step, L, lanes, up)[0])
        fd[:, :, j] = (plus - minus) / (2 * h)
    scale = np.abs(J).max(axis=(1, 2))[:, None, None]
    assert np.all(np.abs(J - fd) <= 1e-6 * scale)
    np.testing.assert_allclose(J, np.swapaxes(J, 1, 2), rtol=0, atol=1e-9 * scale.max())
    # The closed form of the docstring from the planar stiffness.
    K = np.asarray(stiffness_n(x, z, L, lanes))
    Fx = np.asarray(solve_n(x, z, L, lanes).Fx)

    def outer(a, b):
        return a[:, :, None] * b[:, None, :]

    K3 = (
        K[:, 0, 0, None, None] * outer(e, e)
        + K[:, 0, 1, None, None] * outer(e, up)
        + K[:, 1, 0, None, None] * outer(up, e)
        + K[:, 1, 1, None, None] * outer(up, up)
        + (Fx / x)[:, None, None] * outer(side, side)
    )
    np.testing.assert_allclose(J, -K3, rtol=0, atol=1e-10 * scale.max())


@pytest.mark.slow
def test_broadcasting_vmap_and_batch_agree():
    rng = np.random.default_rng(17)
    P = rng.uniform(-1, 1, (4, 3))
    B = rng.uniform(-1, 1, (4, 3)) + np.array([3.0, 0.0, -2.0])
    L = np.full(4, 4.5)
    f_B, f_P, _ = forces_3d_n(P, B, L, steel(4), vertical(4))
    # One exit point for all four, a scalar L, and the material as arrays: same answers.
    f_B1, _, _ = forces_3d(P[0], B, 4.5, Cable(np.full(4, 0.079), 100e9, STEEL.A))
    single = jax.jit(jax.vmap(lambda p, b: jaxcable.cable_forces_3d(p, b, 4.5, STEEL)[0]))
    P_same = np.broadcast_to(P[0], P.shape)
    np.testing.assert_allclose(np.asarray(single(P_same, B)), np.asarray(f_B1), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(single(P, B)), np.asarray(f_B), rtol=1e-12)
    assert f_P.shape == (4, 3)


@pytest.mark.slow
def test_invalid_input():
    with pytest.raises(ValueError, match="B\\[1\\]"):
        jaxcable.cable_forces_3d(np.zeros(3), np.array([1.0, np.nan, 0.0]), 2.0, STEEL)
    with pytest.raises(ValueError, match="L"):
        jaxcable.cable_forces_3d(np.zeros(3), np.ones(3), -2.0, STEEL)
    with pytest.raises(ValueError, match="up"):
        jaxcable.cable_forces_3d(np.zeros(3), np.ones(3), 2.0, STEEL, up=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="last axis"):
        jaxcable.cable_forces_3d(np.zeros(2), np.ones(3), 2.0, STEEL)
    # Traced: the bad lane is NaN with INVALID_INPUT, the other lane is unaffected.
    B = np.array([[1.0, 0.0, -1.0], [1.0, np.nan, -1.0]])
    f_B, _, sol = forces_3d_n(np.zeros((2, 3)), B, np.array([2.0, 2.0]), steel(2), vertical(2))
    assert np.all(np.isfinite(np.asarray(f_B[0]))) and np.all(np.isnan(np.asarray(f_B[1])))
    assert [jaxcable.status_word(c) for c in np.asarray(sol.status)] == ["ok", "invalid_input"]
    J = stiffness_3d_n(np.zeros((2, 3)), B, np.array([2.0, 2.0]), steel(2), vertical(2))
    assert np.all(np.isfinite(np.asarray(J[0]))) and np.all(np.isnan(np.asarray(J[1])))


# ---------------------------------------------------------------------------------------
# Mooring lines: seabed= (docs/mooring.md)
# ---------------------------------------------------------------------------------------

CHAIN = Cable(mu=100.0, E=1e9, A=1e-2)  # w = 981 N/m, EA = 1e7 N

# The seabed tests call the eager API one line at a time (scalar inputs, float64): a seabed
# program costs seconds to compile per shape and transformation, and the scalar solve,
# stiffness and 3-D stiffness are the programs the docstring examples of jaxcable._spatial
# compile too, so the tests below add none of their own (repeated calls reuse them).

# Touching lines: friction with anchor tension left, friction without friction, a seabed
# below the anchor (the line rests on it between raised ends).
SEA_X = np.array([80.0, 95.0, 70.0])
SEA_Z = np.array([40.0, 20.0, 30.0])
SEA_FRICTION = np.array([0.5, 0.0, 0.0])
SEA_DEPTH = np.array([0.0, 0.0, 10.0])


def _sea(i):
    return jaxcable.Seabed(friction=float(SEA_FRICTION[i]), depth=float(SEA_DEPTH[i]))


def _each(fn, n=3):
    """``fn(i)`` for the lines ``i < n``, stacked (NumPy)."""
    return np.stack([np.asarray(fn(i)) for i in range(n)])


def _seabed_forces(x, z):
    def one(i):
        sol = jaxcable.solve(float(x[i]), float(z[i]), 100.0, CHAIN, seabed=_sea(i))
        return [float(sol.Fx), float(sol.Fz)]

    return _each(one)


def test_seabed_stiffness_holds_one_solve_and_checks_the_mooring_rules():
    """Under ``jit`` a mooring line's stiffness solves the line once (its validity is the
    status of the solve its derivative goes through): as many while loops as ``solve``.
    Eager values that break a mooring rule still raise, naming the argument."""
    sea = jaxcable.Seabed(friction=0.5)
    x, z = np.array([80.0, 95.0]), np.array([40.0, 20.0])

    def loops(fn, *args):
        return jax.jit(fn).lower(*args).as_text().count("stablehlo.while")

    one = loops(lambda x, z: jaxcable.solve(x, z, 100.0, CHAIN, seabed=sea).Fx, x, z)
    assert one >= 1
    assert loops(lambda x, z: jaxcable.stiffness(x, z, 100.0, CHAIN, seabed=sea), x, z) == one
    P, B = np.zeros((2, 3)), np.stack([x, np.zeros(2), z], axis=1)
    assert loops(lambda B: jaxcable.stiffness_3d(P, B, 100.0, CHAIN, seabed=sea), B) == one
    with pytest.raises(ValueError, match="stiffness: z"):
        jaxcable.stiffness(80.0, -1.0, 100.0, CHAIN, seabed=sea)  # below the seabed
    with pytest.raises(ValueError, match="stiffness: friction"):
        jaxcable.stiffness(80.0, 40.0, 100.0, CHAIN, seabed=jaxcable.Seabed(friction=-0.1))
    with pytest.raises(ValueError, match="stiffness_3d: z"):
        jaxcable.stiffness_3d(np.zeros(3), np.array([80.0, 0.0, -1.0]), 100.0, CHAIN, seabed=sea)
    # The eager calls padded to a size bucket check the same rules first.
    with pytest.raises(ValueError, match="cable_forces_3d: z"):
        jaxcable.cable_forces_3d(np.zeros(3), np.array([80.0, 0.0, -1.0]), 100.0, CHAIN, seabed=sea)
    with pytest.raises(ValueError, match="cable_state: z"):
        jaxcable.cable_state(
            np.array([80.0, 70.0]), np.array([40.0, -1.0]), 100.0, CHAIN, seabed=sea
        )
    with pytest.raises(ValueError, match="cable_state: friction"):
        jaxcable.cable_state(80.0, 40.0, 100.0, CHAIN, seabed=jaxcable.Seabed(friction=-0.1))


def test_stiffness_with_seabed_against_finite_differences():
    laid = _each(
        lambda i: jaxcable.solve(SEA_X[i], SEA_Z[i], 100.0, CHAIN, seabed=_sea(i)).laid_length
    )
    assert np.all((laid > 1.0) & (laid < 99.0))  # touching, away from the switches
    K = _each(lambda i: jaxcable.stiffness(SEA_X[i], SEA_Z[i], 100.0, CHAIN, seabed=_sea(i)))
    h = 1e-3
    for j, (dx, dz) in enumerate(((h, 0.0), (0.0, h))):
        fd = (
            8 * (_seabed_forces(SEA_X + dx, SEA_Z + dz) - _seabed_forces(SEA_X - dx, SEA_Z - dz))
            - (
                _seabed_forces(SEA_X + 2 * dx, SEA_Z + 2 * dz)
                - _seabed_forces(SEA_X - 2 * dx, SEA_Z - 2 * dz)
            )
        ) / (12 * h)
        scale = np.abs(K).max(axis=(1, 2))[:, None]
        assert np.all(np.abs(K[:, :, j] - fd) <= 1e-7 * scale)
    # Without friction the line is conservative: K is symmetric (a written rule).
    assert abs(K[1, 0, 1] - K[1, 1, 0]) <= 1e-8 * np.abs(K[1]).max()
    assert abs(K[0, 0, 1] - K[0, 1, 0]) > 1e-6 * np.abs(K[0]).max()  # friction: it is not


def test_seabed_none_and_untouched_seabed_give_the_suspended_answer():
    x, z, L = np.array([5.0, 3.0, 6.0]), np.array([-2.0, 1.0, 0.5]), 8.0
    K = _each(lambda i: jaxcable.stiffness(x[i], z[i], L, STEEL))
    none = _each(lambda i: jaxcable.stiffness(x[i], z[i], L, STEEL, seabed=None))
    np.testing.assert_array_equal(none, K)
    # A seabed far below the cable is never touched: the suspended stiffness.
    deep = _each(
        lambda i: jaxcable.stiffness(
            x[i], z[i], L, STEEL, seabed=jaxcable.Seabed(SEA_FRICTION[i], 1e3)
        )
    )
    np.testing.assert_allclose(deep, K, rtol=1e-9)


def test_forces_continuous_across_touchdown():
    # Anchor on the seabed: the line touches where the suspended line's anchor tension
    # turns downward, Fz_O < 0 (docs/mooring.md, section 2): at x_switch in closed form.
    z, L = 40.0, 100.0
    x_switch = touchdown_switch(z, L, float(CHAIN.w), float(CHAIN.EA))
    x = x_switch + np.array([-1e-6, 1e-6])
    Fz_O = _each(lambda i: jaxcable.solve(x[i], z, L, CHAIN).Fz_O, 2)
    assert Fz_O[0] < 0 < Fz_O[1]  # the suspended solve: the switch is between them
    sea = jaxcable.Seabed(friction=0.3)
    out = [jaxcable.cable_forces_3d(np.zeros(3), [xi, 0.0, z], L, CHAIN, seabed=sea) for xi in x]
    f_B, f_P = (np.stack([np.asarray(o[k]) for o in out]) for k in (0, 1))
    assert bool(out[0][2].touchdown) and not bool(out[1][2].touchdown)
    K = _each(lambda i: jaxcable.stiffness(x[i], z, L, CHAIN, seabed=sea), 2)
    # Continuous: the jump over 2e-6 m is what the (one-sided) stiffness predicts.
    bound = 2e-6 * 1.5 * np.abs(K).max() + 1e-9 * np.abs(f_B).max()
    assert np.abs(f_B[0] - f_B[1]).max() <= bound
    assert np.abs(f_P[0] - f_P[1]).max() <= bound
    assert float(out[0][2].laid_length) < 1e-3


def test_3d_seabed_line_is_the_rotated_planar_solve():
    rng = np.random.default_rng(5)
    n = SEA_X.shape[0]
    up, e = random_frames(rng, n)
    P = rng.uniform(-50.0, 50.0, size=(n, 3))
    B = P + SEA_X[:, None] * e + SEA_Z[:, None] * up

    def forces(i, b, up_i):
        return jaxcable.cable_forces_3d(P[i], b, 100.0, CHAIN, up_i, seabed=_sea(i))

    out = [forces(i, B[i], up[i] * 3.0) for i in range(n)]
    f_B, f_P = (np.stack([np.asarray(o[k]) for o in out]) for k in (0, 1))
    # Reference: the 2-D seabed solve, rotated into the plane (e, up).
    ref = [jaxcable.solve(SEA_X[i], SEA_Z[i], 100.0, CHAIN, seabed=_sea(i)) for i in range(n)]
    Fx, Fz, Fx_O, Fz_O = (
        np.array([float(getattr(r, k)) for r in ref])[:, None] for k in ("Fx", "Fz", "Fx_O", "Fz_O")
    )
    scale = np.hypot(Fx, Fz)
    assert np.all(np.abs(f_B + Fx * e + Fz * up) <= 1e-9 * scale)
    assert np.all(np.abs(f_P - Fx_O * e - Fz_O * up) <= 1e-9 * scale)
    np.testing.assert_allclose(
        [float(o[2].laid_length) for o in out], [float(r.laid_length) for r in ref], rtol=1e-8
    )
    # Stiffness in 3-D: central differences of the force on B.
    J = _each(lambda i: jaxcable.stiffness_3d(P[i], B[i], 100.0, CHAIN, up[i], seabed=_sea(i)), n)
    h = 1e-4
    for j in range(3):
        step = np.zeros(3)
        step[j] = h
        plus = np.stack([np.asarray(forces(i, B[i] + step, up[i])[0]) for i in range(n)])
        minus = np.stack([np.asarray(forces(i, B[i] - step, up[i])[0]) for i in range(n)])
        fd = (plus - minus) / (2 * h)
        assert np.all(np.abs(J[:, :, j] - fd) <= 1e-5 * np.abs(J).max())


def test_3d_buoyant_line_uses_its_net_weight():
    # A buoyant rope (net weight < 0) between two points: the rotated planar solve of the
    # same cable (whose net weight solve takes from the fluid fields).
    rope = Cable.submerged(mu=4.0, E=3e9, A=3e-3, A_displaced=4.2e-3)
    e, up = np.array([0.6, 0.8, 0.0]), np.array([0.0, 0.0, 1.0])
    P = np.array([1.0, 2.0, -30.0])
    B = P + 30.0 * e + 10.0 * up
    f_B, f_P, _ = jaxcable.cable_forces_3d(P, B, 40.0, rope)
    ref = jaxcable.solve(30.0, 10.0, 40.0, rope)
    np.testing.assert_allclose(np.asarray(f_B), -(ref.Fx * e + ref.Fz * up), rtol=1e-9)
    # The supports carry the net weight, which pulls them up.
    np.testing.assert_allclose(np.asarray(f_B + f_P), -float(rope.w) * 40.0 * up, atol=1e-6)


@pytest.mark.slow
def test_eager_calls_share_a_program_per_function_with_a_jitted_calls_bits():
    """Eager calls of ``stiffness``, ``cable_forces_3d`` and ``stiffness_3d`` on arrays of
    up to 256 cables in air are padded to one size (``_solve.in_buckets``): a new array
    length compiles nothing, and every output has the bits of a jitted call."""
    rng = np.random.default_rng(3)
    n = 37
    x, z = rng.uniform(1.0, 9.0, n), rng.uniform(-6.0, 6.0, n)
    L = np.hypot(x, z) * rng.uniform(0.8, 1.5, n)  # taut and slack
    K = check_eager_against_jitted(
        lambda x, z, L: jaxcable.stiffness(x, z, L, STEEL), (x, z, L), "stiffness_in_air"
    )
    assert np.all(np.isfinite(K)) and K.shape == (n, 2, 2)
    angle = rng.uniform(0.0, 2.0 * np.pi, n)
    B = np.stack([x * np.cos(angle), x * np.sin(angle), z], axis=-1)
    P = np.zeros((n, 3))
    f_on_B, f_on_P, sol = check_eager_against_jitted(
        lambda P, B, L: jaxcable.cable_forces_3d(P, B, L, STEEL), (P, B, L), "forces_3d_in_air"
    )
    assert f_on_B.shape == (n, 3) and np.all(np.asarray(sol.status) == 0)
    J = check_eager_against_jitted(  # a kernel of plain jax.jit (helpers' docstring)
        lambda P, B, L: jaxcable.stiffness_3d(P, B, L, STEEL),
        (P, B, L),
        "stiffness_3d_in_air",
        jitted=jax.jit(lambda P, B, L: jaxcable.stiffness_3d(P, B, L, STEEL)),
    )
    assert J.shape == (n, 3, 3)
    # The vertical entry is minus the planar K_zz (the docstring's relation).
    np.testing.assert_allclose(J[:, 2, 2], -K[:, 1, 1], rtol=1e-12)


@pytest.mark.slow
def test_eager_mooring_calls_share_a_program_with_a_jitted_calls_bits():
    """Eager ``stiffness`` and ``cable_forces_3d`` of mooring lines (a seabed with friction
    given as a scalar) run one padded program per function (``_solve.in_buckets``, their
    fields broadcast on the host; the small ones with the lean emitters), with a jitted
    call's bits. (``stiffness_3d`` of a mooring line takes the same inputs as the forces and
    compiles as in air, with the default emitters.)"""
    rng = np.random.default_rng(4)
    n = 37
    x, z = rng.uniform(20.0, 120.0, n), rng.uniform(5.0, 80.0, n)
    L = np.hypot(x, z) * rng.uniform(1.0, 1.6, n)  # touching
    L[::6] = np.hypot(x, z)[::6] * 0.999  # stretched taut: suspended
    chain, sea = Cable(mu=100.0, E=1e9, A=1.0), jaxcable.Seabed(friction=0.5)
    K = check_eager_against_jitted(
        lambda x, z, L: jaxcable.stiffness(x, z, L, chain, seabed=sea),
        (x, z, L),
        "stiffness_moored",
    )
    assert np.all(np.isfinite(K))
    P = np.zeros((n, 3))
    B = np.stack([x, np.zeros(n), z], axis=-1)
    f_on_B, _, sol = check_eager_against_jitted(
        lambda P, B, L: jaxcable.cable_forces_3d(P, B, L, chain, seabed=sea),
        (P, B, L),
        "forces_3d_moored",
    )
    assert np.any(np.asarray(sol.touchdown)) and not np.all(np.asarray(sol.touchdown))
    # The planar line's end force is the 3-D one in the plane y = 0.
    np.testing.assert_array_equal(np.asarray(f_on_B)[:, 0], -np.asarray(sol.Fx))
