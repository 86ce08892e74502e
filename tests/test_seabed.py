"""Seabed contact, friction and buoyant lines (jaxcable._seabed, docs/mooring.md).

References: mpmath.findroot on the ORIGINAL two-unknown equations of a line with a laid
part (reach and height in (H, V), with the laid length L - V/w and the friction integral
written as the integral of the tension over the laid part), and on (15.1) for suspended
lines; round trips of the results through those equations in NumPy.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mpmath as mp
import numpy as np
import pytest
from helpers import check_eager_against_jitted, touchdown_switch
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxcable

G = 9.81


def cable(w, EA):
    return jaxcable.Cable(mu=w / G, E=EA, A=1.0, g=G)


#: Lanes of the jitted derivative programs below: a seabed program costs seconds to compile
#: per input shape, so they pad their inputs to this many lanes and share one program
#: (lanes are independent: test_lanes.py). Eager calls are padded by jaxcable itself.
LANES = 16


def _padded(*arrays):
    """``arrays`` broadcast to one 1-D shape of at most ``LANES`` lanes and padded to
    ``LANES`` by repeating the last lane; with the number of real lanes."""
    shape = np.broadcast_shapes(*(np.shape(a) for a in arrays))
    n = int(np.prod(shape))
    assert len(shape) <= 1 and n <= LANES
    padded = [
        np.pad(np.broadcast_to(np.asarray(a, float), (n,)), (0, LANES - n), "edge") for a in arrays
    ]
    return padded, n


def solve_lanes(x, z, L, w, EA, friction=0.0, depth=0.0):
    """``jaxcable.solve(..., seabed=)`` of lines in one eager call (padded by jaxcable to
    one size for every call of at most 256 lines, repeating the last line); the fields of
    the ``SeabedSolution`` as NumPy arrays."""
    x, z, L, w, EA, friction, depth = np.broadcast_arrays(x, z, L, w, EA, friction, depth)
    sol = jaxcable.solve(x, z, L, cable(w, EA), seabed=jaxcable.Seabed(friction, depth))
    return {k: np.asarray(getattr(sol, k)) for k in _FIELDS}


_FIELDS = ("Fx", "Fz", "Fx_O", "Fz_O", "laid_length", "touchdown", "iterations", "status")


def _laid_tension_integral(H, w, c, LB):
    """Integral over the laid part of max(H - c w t, 0), t from touchdown toward A."""
    if c == 0:
        return H * LB
    zero_at = H / (c * w)  # distance from touchdown where the tension reaches zero
    t = min(LB, zero_at)
    return mp.quad(lambda u: H - c * w * u, [0, t]) if t > 0 else mp.mpf(0)


def mp_touchdown(x, z, L, w, EA, c, start):
    """(H, V) of a line whose A end rests on the seabed, from the original equations."""
    mp.mp.dps = 40
    x, z, L, w, EA, c = (mp.mpf(v) for v in (x, z, L, w, EA, c))

    def equations(H, V):
        LB = L - V / w
        stretch = (H * (V / w) + _laid_tension_integral(H, w, c, LB)) / EA
        reach = LB + (H / w) * mp.asinh(V / H) + stretch
        height = (H / w) * (mp.sqrt(1 + (V / H) ** 2) - 1) + V**2 / (2 * EA * w)
        return [reach - x, height - z]

    H, V = mp.findroot(equations, [mp.mpf(s) for s in start])
    LB = L - V / w
    return float(H), float(V), float(max(H - c * w * LB, 0)), float(LB)


TOUCHDOWN = [
    # x, z, L, w, EA, friction: chains and wires, friction 0, partial, absorbing it all.
    (400.0, 200.0, 500.0, 800.0, 7.51e12, 0.0),
    (400.0, 200.0, 500.0, 800.0, 7.51e12, 0.1),
    (400.0, 200.0, 500.0, 800.0, 7.51e12, 5.0),
    (80.0, 40.0, 100.0, 981.0, 1e7, 0.5),
    (760.0, 100.0, 800.0, 1500.0, 5e8, 1.0),  # shallow water, long laid part
    (99.0, 3.0, 100.0, 50.0, 2e5, 0.3),  # soft synthetic, nearly all laid, stretched
]


@pytest.mark.parametrize("case", TOUCHDOWN)
def test_touchdown_matches_mpmath_original_equations(case):
    x, z, L, w, EA, c = case
    sol = jaxcable.solve(x, z, L, cable(w, EA), seabed=jaxcable.Seabed(friction=c))
    assert int(sol.status) == 0 and bool(sol.touchdown)
    start = (1.2 * float(sol.Fx), 0.9 * float(sol.Fz))
    H, V, HA, LB = mp_touchdown(x, z, L, w, EA, c, start)
    scale = np.hypot(H, V)
    for got, want in ((sol.Fx, H), (sol.Fz, V), (sol.Fx_O, HA)):
        assert abs(float(got) - want) <= 1e-11 * scale
    assert abs(float(sol.laid_length) - LB) <= 1e-10 * L
    assert float(sol.Fz_O) == 0.0


def test_suspended_with_seabed_is_the_plain_solve():
    steel = cable(800.0, 7.51e12)
    a = jaxcable.solve(460.0, 200.0, 500.0, steel, seabed=jaxcable.Seabed(friction=1.0))
    b = jaxcable.solve(460.0, 200.0, 500.0, steel)
    assert not bool(a.touchdown) and float(a.laid_length) == 0.0
    np.testing.assert_allclose([a.Fx, a.Fz, a.Fz_O], [b.Fx, b.Fz, b.Fz_O], rtol=1e-14)
    assert float(b.Fz_O) > 0


def _forces(x, z, L, friction, w, EA):
    """Fx, Fz, Fx_O and the laid length of one line, and (aux) its status and Fx."""
    s = jaxcable.solve(x, z, L, cable(w, EA), seabed=jaxcable.Seabed(friction=friction))
    return jnp.stack([s.Fx, s.Fz, s.Fx_O, s.laid_length]), (s.status, s.Fx)


def _anchor(x, z, L, friction, w, EA):
    """Fx_O + Fx + Fz of one line (a scalar for reverse mode), and (aux) status and Fx."""
    F, aux = _forces(x, z, L, friction, w, EA)
    return F[0] + F[1] + F[2], aux


#: Forward-mode Jacobian of ``_forces`` in (x, z, L, friction) and reverse-mode gradient of
#: ``_anchor`` in (x, friction), lane by lane, each one program for ``LANES`` lanes.
_jac_lanes = jax.jit(jax.vmap(jax.jacfwd(_forces, argnums=(0, 1, 2, 3), has_aux=True)))
_grad_lanes = jax.jit(jax.vmap(jax.grad(_anchor, argnums=(0, 3), has_aux=True)))


def _in_lanes(fn, *arrays):
    """``fn`` over up to ``LANES`` lines padded to ``LANES`` lanes, cut back to the lines."""
    padded, n = _padded(*arrays)
    return jax.tree.map(lambda v: np.asarray(v)[:n], fn(*padded))


@pytest.mark.slow
def test_forces_continuous_and_gradients_finite_across_touchdown():
    z, L, w, EA = 200.0, 500.0, 800.0, 5e8
    x_star = touchdown_switch(z, L, w, EA)
    xs = x_star * (1.0 + np.array([-1e-6, -1e-12, 0.0, 1e-12, 1e-6]))
    sol = solve_lanes(xs, z, L, w, EA, 0.7)
    assert np.all(sol["status"] == 0)
    F = sol["Fx"]
    assert np.ptp(F[1:4]) <= 1e-6 * F[2]  # continuous at the switch
    jac, (status, _) = _in_lanes(_jac_lanes, xs, z, L, 0.7, w, EA)
    assert np.all(status == 0)
    assert all(np.all(np.isfinite(j)) for j in jac)
    dFx_dx = jac[0][:, 0]
    assert np.all(dFx_dx > 0)  # one-sided slopes of the same sign on both sides


@pytest.mark.slow
def test_gradients_finite_through_friction_kink_and_slack_switch():
    # x from slack (H = 0) through "friction takes it all" to anchor tension > 0.
    z, L, w, EA, c = 40.0, 100.0, 981.0, 1e7, 0.5
    xs = np.linspace(55.0, 92.0, 64)
    sol = {}
    for start in range(0, xs.size, LANES):
        part = solve_lanes(xs[start : start + LANES], z, L, w, EA, c)
        sol = {k: np.concatenate([sol.get(k, v[:0]), v]) for k, v in part.items()}
    assert np.all(sol["status"] == 0)
    HA = sol["Fx_O"]
    assert (HA == 0).any() and (HA > 0).any() and (sol["Fx"] == 0).any()
    # Reverse mode over the sweep, then (last block) at the exact slack switch
    # x = L - (hanging length), and a traced friction < 0: its lane alone is NaN with
    # INVALID_INPUT (the traced half of test_invalid_inputs_raise_naming_the_argument).
    hanging = 2 * z / (1 + np.sqrt(1 + 2 * w * z / EA))
    x_all = np.concatenate([xs, [L - hanging, 80.0, 80.0]])
    c_all = np.concatenate([np.full(xs.size + 1, c), [-1.0, c]])
    grads, status, Fx = [], [], []
    for start in range(0, x_all.size, LANES):
        part = slice(start, start + LANES)
        g, (st_, Fx_) = _in_lanes(_grad_lanes, x_all[part], z, L, c_all[part], w, EA)
        grads.append(np.stack(g, axis=-1))
        status.append(st_)
        Fx.append(Fx_)
    grads, status, Fx = (np.concatenate(v) for v in (grads, status, Fx))
    bad = xs.size + 1
    assert int(status[bad]) == int(jaxcable.Status.INVALID_INPUT) and np.isnan(Fx[bad])
    good = np.arange(x_all.size) != bad
    assert np.all(status[good] == 0) and np.all(np.isfinite(Fx[good]))
    assert np.all(np.isfinite(grads[good]))
    np.testing.assert_allclose(Fx[: xs.size], sol["Fx"], rtol=1e-12)  # the same lines


@pytest.mark.slow
def test_derivatives_match_finite_differences():
    x, z, L, w, EA, c = 80.0, 40.0, 100.0, 981.0, 1e7, 0.05

    def f(p):
        s = jaxcable.solve(p[0], p[1], p[2], cable(w, p[3]), seabed=jaxcable.Seabed(friction=p[4]))
        return jnp.stack([s.Fx, s.Fz, s.Fx_O, s.laid_length])

    p = np.array([x, z, L, EA, c])
    jac_fn = jax.jit(jax.jacfwd(f))
    jac = np.asarray(jac_fn(p))
    # Reverse mode, and second order through the implicit rule too (forward over
    # reverse along x): the gradient of Fx is the primal output of one program.
    e0 = np.eye(5)[0]
    grad_and_hess = jax.jit(lambda q: jax.jvp(jax.grad(lambda r: f(r)[0]), (q,), (e0,)))
    jac_rev, hess_row = (np.asarray(v) for v in grad_and_hess(p))

    def jac_at(q):  # dFx/dx, from the forward-mode program
        return float(np.asarray(jac_fn(q))[0, 0])

    h = 1e-6 * np.abs(p)
    step = np.diag(h)
    # The perturbed points, each an eager scalar solve (one compiled program for all).
    fd = np.stack(
        [(np.asarray(f(p + step[i])) - np.asarray(f(p - step[i]))) / (2 * h[i]) for i in range(5)],
        axis=1,
    )
    np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
    np.testing.assert_allclose(jac_rev, jac[0], rtol=1e-10)
    # d2Fx/dx2 against differences of the forward-mode dFx/dx.
    fd2 = (jac_at(p + step[0]) - jac_at(p - step[0])) / (2 * h[0])
    np.testing.assert_allclose(hess_row[0], fd2, rtol=1e-5)


def test_entirely_on_seabed():
    L, w, EA, c = 100.0, 100.0, 1e6, 0.3
    sol = solve_lanes(np.array([90.0, 100.0, 100.05]), 0.0, L, w, EA, c)
    assert np.all(sol["status"] == 0)
    np.testing.assert_array_equal(sol["Fx"][:2], 0.0)
    # Stretched along the seabed: x - L = (integral of the tension) / EA, the tension
    # falling from H by c w per metre: (x - L) EA = H^2 / (2 c w) while H < c w L.
    H = np.sqrt(0.05 * EA * 2 * c * w)
    np.testing.assert_allclose(sol["Fx"][2], H, rtol=1e-10)
    assert sol["Fx_O"][2] == 0.0 and sol["laid_length"][2] == L


def test_slack_line_hangs_vertically_from_B():
    z, L, w, EA = 30.0, 100.0, 100.0, 1e8
    sol = jaxcable.solve(50.0, z, L, cable(w, EA), seabed=jaxcable.Seabed())
    # Hanging part: its weight V, its stretched length z: V/w + V^2/(2 EA w) = z.
    V = float(mp.findroot(lambda v: v / w + v**2 / (2 * EA * w) - z, w * z))
    assert float(sol.Fx) == 0.0
    np.testing.assert_allclose(float(sol.Fz), V, rtol=1e-13)
    np.testing.assert_allclose(float(sol.laid_length), L - V / w, rtol=1e-13)


def test_buoyant_line_is_the_mirror_of_a_hanging_one():
    rope = jaxcable.Cable.submerged(mu=4.0, E=3e9, A=3e-3, A_displaced=4.2e-3)
    w = (4.0 - 1025.0 * 4.2e-3) * 9.81
    assert w < 0 and np.isclose(float(rope.w), w)
    x, z, L = 60.0, 50.0, 100.0
    for seabed in (None, jaxcable.Seabed(friction=0.5)):
        sol = jaxcable.solve(x, z, L, rope, seabed=seabed)
        assert int(sol.status) == 0
        H, V, VO = float(sol.Fx), float(sol.Fz), float(sol.Fz_O)
        EA = 3e9 * 3e-3
        # Eq. (15.1) with the (negative) net weight, evaluated in NumPy.
        xr = (H / w) * (np.arcsinh(V / H) - np.arcsinh(VO / H)) + H * L / EA
        zr = (np.hypot(H, V) - np.hypot(H, VO)) / w + (V * L - w * L**2 / 2) / EA
        np.testing.assert_allclose([xr, zr], [x, z], rtol=1e-11)
        np.testing.assert_allclose(VO, V - w * L, rtol=1e-12)
        assert VO > 0  # the buoyant line pulls its anchor up


def test_invalid_inputs_raise_naming_the_argument():
    steel = cable(100.0, 1e8)
    with pytest.raises(ValueError, match="friction"):
        jaxcable.solve(80.0, 40.0, 100.0, steel, seabed=jaxcable.Seabed(friction=-1.0))
    with pytest.raises(ValueError, match="z"):
        jaxcable.solve(80.0, -4.0, 100.0, steel, seabed=jaxcable.Seabed())
    with pytest.raises(ValueError, match="mu"):
        jaxcable.solve(
            80.0, 4.0, 100.0, jaxcable.Cable(mu=-1.0, E=1e9, A=1.0), seabed=jaxcable.Seabed()
        )
    # Traced, a friction < 0 is a NaN lane with INVALID_INPUT, the others unaffected:
    # test_gradients_finite_through_friction_kink_and_slack_switch (it compiles a program).


def test_float32():
    args = (jnp.float32(80.0), jnp.float32(40.0), jnp.float32(100.0))
    c32 = jaxcable.Cable(mu=jnp.float32(100.0), E=jnp.float32(1e9), A=jnp.float32(1e-2))
    s32 = jaxcable.solve(*args, c32, seabed=jaxcable.Seabed(friction=jnp.float32(0.5)))
    s64 = jaxcable.solve(
        80.0,
        40.0,
        100.0,
        jaxcable.Cable(mu=100.0, E=1e9, A=1e-2),
        seabed=jaxcable.Seabed(friction=0.5),
    )
    assert s32.Fx.dtype == jnp.float32 and int(s32.status) == 0
    for a, b in ((s32.Fx, s64.Fx), (s32.Fz, s64.Fz), (s32.Fx_O, s64.Fx_O)):
        assert abs(float(a) - float(b)) <= 2e-5 * float(s64.T)


def _numpy_residuals(x, z, L, w, EA, c, H, V):
    """Relative residuals of the original touchdown equations (laid part integrated in
    closed form: the tension falls linearly from H, clipped at 0)."""
    LB = L - V / w
    t = np.where(c * w * LB > H, H / np.where(c > 0, c * w, 1.0), LB)
    laid = t * H - 0.5 * c * w * t**2
    Hs = np.where(H > 0, H, 1.0)
    reach = LB + np.where(H > 0, (H / w) * np.arcsinh(V / Hs), 0) + (H * V / w + laid) / EA
    height = np.where(H > 0, (H / w) * (np.hypot(1.0, V / Hs) - 1.0), V / w) + V**2 / (2 * EA * w)
    return np.abs(reach - x) / L, np.abs(height - z) / L


@settings(max_examples=12, deadline=None)
@given(
    depth_ratio=st.floats(0.01, 0.95),
    span=st.floats(0.0, 1.0),
    log_e=st.floats(-10.0, -0.5),
    friction=st.sampled_from([0.0, 0.05, 0.5, 3.0, 100.0]),
    w=st.sampled_from([10.0, 1500.0]),
)
def test_sweep_zero_non_converged(depth_ratio, span, log_e, friction, w):
    L = 300.0
    EA = w * L / 10.0**log_e
    z = depth_ratio * L
    # Spans from slack (H = 0) to the touchdown switch; the last lanes fully suspended.
    hanging = 2 * z / (1 + np.sqrt(1 + 2 * w * z / EA))  # v + w v^2 / (2 EA) = z
    x_lo = L - hanging
    x_hi = touchdown_switch(z, L, w, EA) if z > w * L**2 / (2 * EA) else 1.05 * L
    x = x_lo + (x_hi - x_lo) * np.clip(np.linspace(0.0, 1.0, 16) * (0.5 + span), 0, 1.02)
    sol = jaxcable.solve(x, z, L, cable(w, EA), seabed=jaxcable.Seabed(friction=friction))
    status = np.asarray(sol.status)
    assert np.all(status == 0), status
    H, V = np.asarray(sol.Fx), np.asarray(sol.Fz)
    touch = np.asarray(sol.touchdown)
    rx, rz = _numpy_residuals(x, z, L, w, EA, friction, H, V)
    rooted = touch & (H > 0)  # slack lanes (H = 0) satisfy the height equation only
    assert np.all(rx[rooted] <= 1e-9) and np.all(rz[touch] <= 1e-9)
    slack = H == 0
    assert np.all(x[slack] <= np.asarray(sol.laid_length)[slack] * (1 + 1e-12))
    assert np.all(np.diff(H) >= -1e-9 * np.abs(H).max())  # more reach, more tension


def test_profile_and_tension_along_a_laid_line():
    x, z, L, w, EA, c = 80.0, 40.0, 100.0, 981.0, 1e7, 0.5
    line, sea = cable(w, EA), jaxcable.Seabed(friction=c)
    sol = jaxcable.solve(x, z, L, line, seabed=sea)
    s = jnp.array([0.0, 10.0, float(sol.laid_length), 70.0, L])
    xs, zs = jaxcable.profile(sol.Fx, sol.Fz, L, line, s, seabed=sea)
    T = jaxcable.tension_along(sol.Fx, sol.Fz, L, line, s, seabed=sea)
    np.testing.assert_allclose([xs[-1], zs[-1]], [x, z], rtol=1e-12)
    np.testing.assert_array_equal(np.asarray(zs[:3]), 0.0)
    # The written rule: tension at O is the anchor tension, at touchdown H, at the end T.
    np.testing.assert_allclose(
        [T[0], T[2], T[-1]], [sol.Fx_O, sol.Fx, np.hypot(sol.Fx, sol.Fz)], rtol=1e-12
    )
    # On the laid part x(s) = s + (integral of the tension from O to s) / EA, with the
    # tension max(H - c w (LB - t), 0) integrated by mpmath.
    H, LB = float(sol.Fx), float(sol.laid_length)
    zero_at = max(LB - H / (c * w), 0.0)
    integral = mp.quad(lambda t: max(H - c * w * (LB - t), 0), [0, zero_at, 10.0])
    np.testing.assert_allclose(float(xs[1]), 10.0 + float(integral) / EA, rtol=1e-13)


@pytest.mark.parametrize("depth", [0.0, 20.0])
def test_profile_of_a_slack_line_rests_on_the_seabed(depth):
    """A slack line (H = 0) from its forces: it lies on the seabed, then rises vertically to
    B. (The contact test once took 0/0 for H = 0 and drew the line as a suspended fold.)"""
    L, w, EA = 100.0, 981.0, 1e7
    line, sea = cable(w, EA), jaxcable.Seabed(friction=0.5, depth=depth)
    VB = 0.6 * w * L  # 60 m hang above the seabed
    s = jnp.array([0.0, 30.0, 40.0 - depth, 70.0, L])
    _, zs = jaxcable.profile(0.0, VB, L, line, s, seabed=sea)
    T = jaxcable.tension_along(0.0, VB, L, line, s, seabed=sea)
    # The written rule: a vertical piece falls from O onto the seabed (its weight vA, its
    # stretched length the depth), the laid part carries no tension, the rising piece of
    # unstrained length r = s - sB carries w r and is stretched to r + w r^2 / (2 EA).
    vA = float(mp.findroot(lambda v: v / w + v**2 / (2 * EA * w) - depth, w * depth))
    sA, sB = vA / w, L - VB / w
    want_z, want_T = [], []
    for si in map(float, s):
        if si <= sA:
            want_z.append(-(si + w * (sA**2 - (sA - si) ** 2) / (2 * EA) - 0.0))
            want_T.append(vA - w * si)
        elif si <= sB:
            want_z.append(-depth)
            want_T.append(0.0)
        else:
            r = si - sB
            want_z.append(-depth + r + w * r * r / (2 * EA))
            want_T.append(w * r)
    np.testing.assert_allclose(np.asarray(zs), want_z, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(np.asarray(T), want_T, rtol=1e-12, atol=1e-6)


def test_vector_asinh_within_a_few_ulp_of_mpmath():
    """``_seabed.asinh`` (the package's vector log1p) against mpmath, from tiny to huge
    arguments of both signs, and its derivative ``1 / sqrt(1 + t^2)``."""
    from jaxcable._seabed import asinh

    t = np.array([1e-300, 1e-17, 3e-9, 0.01, 0.5, 0.999, 1.0, 1.001, 7.5, 3e4, 2e9, 1e160, 1e308])
    t = np.concatenate([t, -t, [0.0]])
    mp.mp.dps = 40
    got = np.asarray(jax.jit(asinh)(jnp.asarray(t)))
    ref = np.array([float(mp.asinh(mp.mpf(float(v)))) for v in t])
    tiny = np.finfo(np.float64).tiny
    assert np.all(np.abs(got - ref) <= 4 * np.spacing(np.maximum(np.abs(ref), tiny)))
    t = t[np.abs(t) < 1e300]  # 1 / sqrt(1 + t^2) would be subnormal (flushed on CPU)
    slope = np.asarray(jax.vmap(jax.grad(asinh))(jnp.asarray(t)))
    ref_slope = np.array([float(1 / mp.sqrt(1 + mp.mpf(float(v)) ** 2)) for v in t])
    np.testing.assert_allclose(slope, ref_slope, rtol=1e-15, atol=0)


def test_a_line_does_not_depend_on_whether_its_batch_has_suspended_lines():
    """With the anchor on the seabed, contact is decided in closed form and the suspended
    solve runs only when some lane needs it: lines that touch down get the same bits in a
    batch of touchdown lines (solve skipped) as next to a suspended one (solve run)."""
    L, w, EA = 100.0, 981.0, 1e7
    z = np.array([40.0, 40.0, 10.0, 40.0])
    landed = np.array([80.0, 60.0, 95.0, 85.0])
    mixed = np.array([80.0, 60.0, 95.0, 99.0])  # the last line is fully suspended
    friction = np.array([0.5, 0.0, 3.0, 0.5])
    # Padded by jaxcable with the last line: all lanes touch down in ``a``.
    a = solve_lanes(landed, z, L, w, EA, friction)
    b = solve_lanes(mixed, z, L, w, EA, friction)
    assert np.all(a["touchdown"]) and not b["touchdown"][3]
    for name in ("Fx", "Fz", "Fx_O", "Fz_O", "laid_length", "iterations", "status"):
        assert np.array_equal(a[name][:3], b[name][:3])
    assert b["Fz_O"][3] > 0  # suspended: the plain solve's answer, anchor tension up
    plain = jaxcable.solve(99.0, 40.0, L, cable(w, EA))
    assert b["Fx"][3] == float(plain.Fx) and b["Fz"][3] == float(plain.Fz)


def test_eager_calls_share_a_small_program_with_a_jitted_calls_bits():
    """Eager seabed calls of up to 256 lines are padded to one size and built with the
    lean CPU emitters (``_solve.in_buckets``, ``_fast.lean_jit``); each line's answer,
    laid or suspended, has the bits of a jitted call on the unpadded array."""
    rng = np.random.default_rng(11)
    n = 37
    x = rng.uniform(20.0, 120.0, n)
    z = rng.uniform(5.0, 80.0, n)
    L = np.hypot(x, z) * rng.uniform(1.0, 1.6, n)
    mu = rng.uniform(50.0, 150.0, n)  # not w / g: XLA and NumPy round that differently
    friction = rng.uniform(0.0, 1.0, n)

    def lines(x, z, L, mu, friction):
        chain = jaxcable.Cable(mu=mu, E=1e9, A=1.0)
        return jaxcable.solve(x, z, L, chain, seabed=jaxcable.Seabed(friction))

    full = check_eager_against_jitted(lines, (x, z, L, mu, friction), "_on_seabed")
    assert 0 < np.mean(np.asarray(full.touchdown)) < 1
