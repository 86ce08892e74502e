"""`solve`: accuracy against mpmath, derivatives, transforms, dtypes, options, size buckets."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mpmath as mp
import numpy as np
import pytest
from helpers import (
    STEEL,
    cable_from_w_EA,
    compilations,
    default_jit,
    load_reference,
    relative_force_error,
)

import jaxcable
from jaxcable.reference import reference_tension

REF = load_reference()
STEEL_CABLE = jaxcable.Cable(STEEL["mu"], STEEL["E"], STEEL["A"])


@pytest.mark.parametrize("method", ["secant", "newton"])
@pytest.mark.parametrize("basis", ["power", "acosh"])
def test_reference_file_accuracy(method, basis):
    cable = cable_from_w_EA(REF["w"], REF["EA"])
    sol = jaxcable.solve(REF["x"], REF["z"], REF["L"], cable, method=method, basis=basis)
    assert bool(np.all(np.asarray(sol.converged)))
    err = relative_force_error(sol.Fx, sol.Fz, REF["Fx"], REF["Fz"])
    assert err.max() <= 1e-12, err.max()


@pytest.mark.parametrize("method", ["secant", "newton"])
def test_chapter_algorithm_on_reference_file(method):
    """The literal Algorithm 1 also reaches the reference where it converges."""
    cable = cable_from_w_EA(REF["w"], REF["EA"])
    sol = jaxcable.solve(REF["x"], REF["z"], REF["L"], cable, method=method, algorithm="chapter")
    conv = np.asarray(sol.converged)
    assert conv.mean() > 0.9
    err = relative_force_error(sol.Fx, sol.Fz, REF["Fx"], REF["Fz"])[conv]
    assert err.max() <= 1e-9


def test_forward_matches_mpmath_and_round_trip():
    cable = cable_from_w_EA(REF["w"], REF["EA"])
    x, z = jaxcable.forward(REF["Fx"], REF["Fz"], REF["L"], cable)
    scale = REF["L"]
    assert np.max(np.abs(np.asarray(x) - REF["x"]) / scale) < 1e-13
    assert np.max(np.abs(np.asarray(z) - REF["z"]) / scale) < 1e-13
    sol = jaxcable.solve(REF["x"], REF["z"], REF["L"], cable)
    xr, zr = jaxcable.forward(sol.Fx, sol.Fz, REF["L"], cable)
    assert np.max(np.abs(np.asarray(xr) - REF["x"]) / scale) < 1e-13
    assert np.max(np.abs(np.asarray(zr) - REF["z"]) / scale) < 1e-13


CASES = [  # x, z, L, w, EA: slack, taut, stretched, upward, soft, long and heavy
    (5.0, -2.0, 8.0, 0.775, 1.2566e6),
    (9.99, -0.3, 10.0, 0.775, 1.2566e6),
    (7.0, 7.0, 9.899, 0.775, 1.2566e6),
    (3.0, 4.0, 5.0000001, 0.775, 1.2566e6),
    (2.0, 1.0, 3.0, 2.0, 150.0),
    (800.0, -150.0, 1000.0, 1500.0, 1e9),
]


@pytest.mark.parametrize("case", CASES)
def test_against_independent_mpmath_solve_of_15_1(case):
    x, z, L, w, EA = case
    sol = jaxcable.solve(x, z, L, cable_from_w_EA(w, EA))
    start = (float(sol.Fx) * (1 + 1e-6), float(sol.Fz) * (1 - 1e-6))
    Fx_ref, Fz_ref = reference_tension(x, z, L, w, EA, start)
    err = relative_force_error(sol.Fx, sol.Fz, float(Fx_ref), float(Fz_ref))
    assert err <= 1e-12


PARAMS = ("x", "z", "L", "mu", "E", "A", "g")


def _forces(values):
    x, z, L, mu, E, A, g = values
    sol = jaxcable.solve(x, z, L, jaxcable.Cable(mu, E, A, g))
    return jnp.stack([sol.Fx, sol.Fz])


FORCES_JACFWD = jax.jit(jax.jacfwd(_forces))
FORCES_JACREV = jax.jit(jax.jacrev(_forces))


def _fx(values):
    return _forces(values)[0]


FX_HESSIAN = jax.jit(jax.hessian(_fx))
FX_HESSIAN_REV_FWD = jax.jit(jax.jacrev(jax.jacfwd(_fx)))
# jvp of the forces, jitted whole (eager, each piece of the rule would compile on its own).
FORCES_JVP = jax.jit(lambda v, t: jax.jvp(_forces, (v,), (t,))[1])


def _mp_forces(values):
    """mpmath solve of (15.1) at exact mpf inputs, from the float64 answer as the start."""
    x, z, L, mu, E, A, g = values
    start = tuple(float(v) for v in _forces(tuple(float(v) for v in values)))
    return reference_tension(x, z, L, mu * g, E * A, start, dps=40)


@pytest.mark.parametrize("case", [CASES[0], CASES[1], CASES[3], CASES[4]])
def test_gradients_all_seven_inputs_vs_mpmath_central_differences(case):
    x, z, L, w, EA = case
    values = (x, z, L, w / 9.81, EA / 2.0, 2.0, 9.81)
    jac = np.asarray(FORCES_JACFWD(jnp.array(values)))
    with mp.workdps(50):
        for i, name in enumerate(PARAMS):
            h = mp.mpf(10) ** -15 * abs(values[i])
            plus, minus = list(map(mp.mpf, values)), list(map(mp.mpf, values))
            plus[i] += h
            minus[i] -= h
            fp, fm = _mp_forces(plus), _mp_forces(minus)
            fd = np.array([float((a - b) / (2 * h)) for a, b in zip(fp, fm, strict=True)])
            # relative to the size of this input's effect on |(Fx, Fz)|
            scale = np.abs(fd).max()
            assert np.all(np.abs(jac[:, i] - fd) <= 1e-7 * scale), (name, jac[:, i], fd)


def test_jacfwd_equals_jacrev_and_jvp():
    values = np.array((5.0, -2.0, 8.0, 0.079, 100e9, 4e-6 * np.pi, 9.81))
    jf = np.asarray(FORCES_JACFWD(values))
    jr = np.asarray(FORCES_JACREV(values))
    np.testing.assert_allclose(jf, jr, rtol=1e-13, atol=0)
    tangent = np.arange(1.0, 8.0) * values * 1e-3
    jvp = np.asarray(FORCES_JVP(values, tangent))
    np.testing.assert_allclose(jvp, jf @ tangent, rtol=1e-12)


@pytest.mark.parametrize("case", CASES)
def test_hessian_vs_finite_differences_of_gradient(case):
    x, z, L, w, EA = case
    values = np.array((x, z, L, w / 9.81, EA, 1.0, 9.81))

    hess = np.asarray(FX_HESSIAN(values))
    np.testing.assert_allclose(hess, np.asarray(FX_HESSIAN_REV_FWD(values)), rtol=1e-10)

    def grad(v):  # the gradient of Fx: the first row of the reverse-mode Jacobian
        return np.asarray(FORCES_JACREV(v))[0]

    for i in range(3):  # x, z, L: second derivatives are nonzero and nontrivial
        h = 1e-6 * abs(float(values[i]))
        e = np.zeros(7)
        e[i] = h
        fd = (grad(values + e) - grad(values - e)) / (2 * h)
        np.testing.assert_allclose(hess[:, i], fd, rtol=2e-5, atol=1e-6 * np.abs(fd).max())
    assert np.abs(hess[:3, :3]).max() > 0  # a rule that differentiates the loop gives zero


def test_broadcast_vmap_jit_eager_agree():
    rng = np.random.default_rng(3)
    x = rng.uniform(1, 9, 12)
    z = rng.uniform(-5, 5, 12)
    L = np.hypot(x, z) * rng.uniform(1.0, 1.6, 12)
    mu = rng.uniform(0.05, 0.1, 12)
    cable = jaxcable.Cable(mu, 100e9, 4e-6 * np.pi)
    eager = jaxcable.solve(x, z, L, cable)
    jitted = jax.jit(jaxcable.solve)(x, z, L, cable)
    axes = jaxcable.Cable(0, None, None, None)
    vmapped = jax.vmap(jaxcable.solve, in_axes=(0, 0, 0, axes))(x, z, L, cable)
    looped = [
        jaxcable.solve(x[i], z[i], L[i], jaxcable.Cable(mu[i], 100e9, 4e-6 * np.pi))
        for i in range(12)
    ]
    for field in ("Fx", "Fz", "psi", "chi"):
        ref = np.asarray(getattr(eager, field))
        # same numbers up to the last bits of XLA's vectorised vs scalar transcendentals
        tol = {"rtol": 1e-13, "atol": 1e-15 * np.abs(ref).max()}
        np.testing.assert_allclose(getattr(jitted, field), ref, **tol)
        np.testing.assert_allclose(getattr(vmapped, field), ref, **tol)
        np.testing.assert_allclose([getattr(s, field) for s in looped], ref, **tol)
    grid = jaxcable.solve(
        x.reshape(3, 4),
        z.reshape(3, 4),
        L.reshape(3, 4),
        jaxcable.Cable(mu.reshape(3, 4), 100e9, 4e-6 * np.pi),
    )
    assert grid.Fx.shape == (3, 4)
    np.testing.assert_allclose(np.asarray(grid.Fx).ravel(), eager.Fx, rtol=1e-13)


def test_large_arrays_solved_in_chunks_agree_with_per_cable_solves():
    s = jaxcable.testsets.paper_set(2 * jaxcable._lanes.CHUNK + 77, seed=4)
    chunked = jaxcable.solve(s.x, s.z, s.L, s.cable)
    axes = jaxcable.Cable(0, 0, 0, 0)
    # jitted whole: one program (eager, vmap would compile each batched piece on its own)
    single = jax.jit(jax.vmap(jaxcable.solve, in_axes=(0, 0, 0, axes)))(s.x, s.z, s.L, s.cable)
    assert bool(np.all(np.asarray(chunked.converged)))
    np.testing.assert_allclose(chunked.Fx, single.Fx, rtol=1e-12)
    np.testing.assert_allclose(
        chunked.Fz, single.Fz, rtol=1e-12, atol=1e-12 * np.abs(single.Fz).max()
    )
    assert np.abs(np.asarray(chunked.iterations) - np.asarray(single.iterations)).max() <= 1


def test_cable_fields_broadcast_and_scalar_geometry():
    mu = jnp.array([0.05, 0.079, 0.2])
    sol = jaxcable.solve(5.0, -2.0, 8.0, jaxcable.Cable(mu, 100e9, 1.2566e-5))
    assert sol.Fx.shape == (3,)
    assert np.all(np.diff(np.asarray(sol.Fx)) > 0)  # heavier cable, more tension


def test_float32_follows_inputs_and_is_accurate():
    cable = cable_from_w_EA(REF["w"].astype(np.float32), REF["EA"].astype(np.float32))
    x, z, L = (REF[k].astype(np.float32) for k in ("x", "z", "L"))
    sol = jaxcable.solve(x, z, L, cable)
    assert sol.Fx.dtype == jnp.float32 and sol.psi.dtype == jnp.float32
    assert bool(np.all(np.asarray(sol.converged)))
    sol64 = jaxcable.solve(
        *(np.asarray(a, np.float64) for a in (x, z, L)),
        cable_from_w_EA(
            REF["w"].astype(np.float32).astype(float), REF["EA"].astype(np.float32).astype(float)
        ),
    )
    err = relative_force_error(sol.Fx, sol.Fz, sol64.Fx, sol64.Fz)
    assert err.max() < 2e-3 and np.median(err) < 1e-5, (err.max(), np.median(err))
    g = jax.jit(
        jax.grad(
            lambda L: (
                jaxcable.solve(
                    x[0],
                    z[0],
                    L,
                    jaxcable.Cable(np.float32(0.079), np.float32(1e11), np.float32(1.2566e-5)),
                ).Fx
            )
        )
    )(L[0])
    assert g.dtype == jnp.float32 and np.isfinite(g)


def test_default_tolerance_scales_with_dtype():
    assert jaxcable.default_tol(jnp.float64) == pytest.approx(np.finfo(np.float64).eps ** 0.75)
    assert jaxcable.default_tol(jnp.float32) == pytest.approx(np.finfo(np.float32).eps ** 0.75)


def test_solution_end_O_tension_and_properties():
    sol = jaxcable.solve(5.0, -2.0, 8.0, STEEL_CABLE)
    w = STEEL["mu"] * 9.81
    np.testing.assert_allclose(sol.Fz_O, sol.Fz - w * 8.0, rtol=1e-14)
    np.testing.assert_allclose(sol.T_O, np.hypot(sol.Fx, sol.Fz - w * 8.0), rtol=1e-14)
    np.testing.assert_allclose(sol.alpha, np.arcsinh(sol.Fz / sol.Fx), rtol=1e-12)
    np.testing.assert_allclose(sol.beta, np.arcsinh(sol.Fz_O / sol.Fx), rtol=1e-12)
    assert jaxcable.status_word(sol.status) == "ok" and int(sol.iterations) >= 1


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"method": "bisect"}, "method"),
        ({"basis": "cubic"}, "basis"),
        ({"algorithm": "magic"}, "algorithm"),
        ({"max_iter": 0}, "max_iter"),
    ],
)
def test_bad_options_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        jaxcable.solve(5.0, -2.0, 8.0, STEEL_CABLE, **kwargs)


def test_chapter_algorithm_non_convergence_is_data():
    sol = jaxcable.solve(9.9999, -0.01, 10.0, STEEL_CABLE, algorithm="chapter", max_iter=2)
    assert not bool(sol.converged)
    assert int(sol.status) == jaxcable.Status.NOT_CONVERGED
    assert int(sol.iterations) == 2


def test_eager_calls_are_padded_to_a_few_sizes_with_unchanged_bits():
    """Eager calls of different lengths share a compiled program (size buckets; the small
    ones built by ``_fast.lean_jit`` with the older CPU emitters, the jitted call below
    with the default ones), and each cable's answer is the bits of a jitted call on the
    unpadded array."""
    from jaxcable import _solve

    # The written rule: one bucket of 256 for every small call, 1,024 and the chunk, then
    # multiples of the chunk with <= 25 % padding.
    sizes = (1, 16, 17, 256, 257, 1025, 2048)
    assert [_solve.bucket_size(n) for n in sizes] == [256, 256, 256, 256, 1024, 2048, 2048]
    chunk = _solve.CHUNK
    for n in (chunk + 1, 5 * chunk + 1, 40 * chunk + 7, 10**7):
        size = _solve.bucket_size(n)
        assert size % chunk == 0 and n <= size <= max(n * 1.25, n + chunk)
    rng = np.random.default_rng(3)
    x = rng.uniform(1.0, 9.0, 37)
    z = rng.uniform(-6.0, 6.0, 37)
    L = np.hypot(x, z) * rng.uniform(1.0001, 1.5, 37)
    full = default_jit(lambda x, z, L: jaxcable.solve(x, z, L, STEEL_CABLE))(x, z, L)
    with compilations() as compiled:
        parts = [jaxcable.solve(x[:n], z[:n], L[:n], STEEL_CABLE) for n in (3, 5, 9, 16)]
        scalar = jaxcable.solve(float(x[7]), float(z[7]), float(L[7]), STEEL_CABLE)
        whole = jaxcable.solve(x, z, L, STEEL_CABLE)
    # Only the solve programs: the slices and pads of the eager calls compile too.
    assert len([name for name in compiled if "solve" in name]) <= 1  # the one small bucket
    assert whole.Fx.shape == (37,) and scalar.Fx.shape == ()
    for sol, index in [*((p, slice(0, len(p.Fx))) for p in parts), (whole, slice(None))]:
        for name in ("Fx", "Fz", "psi", "chi", "iterations", "status"):
            np.testing.assert_array_equal(getattr(sol, name), getattr(full, name)[index])
    for name in ("Fx", "Fz", "psi", "chi"):
        assert float(getattr(scalar, name)) == float(getattr(full, name)[7])
