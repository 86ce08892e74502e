"""The input layer: what solve and its siblings accept, what they refuse, and why."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import mpmath
import numpy as np
import pytest

import jaxcable
from jaxcable import Cable, Status
from jaxcable._solve import broken_rule
from jaxcable.reference import forward_mp, reference_tension

STEEL = Cable(mu=0.079, E=100e9, A=1.2566e-5)


def test_python_lists_are_taken_as_numpy_arrays():
    sol = jaxcable.solve([5.0, 6.0], -2, 8, STEEL)
    ref = jaxcable.solve(np.array([5.0, 6.0]), -2.0, 8.0, STEEL)
    np.testing.assert_array_equal(sol.Fx, ref.Fx)
    np.testing.assert_array_equal(sol.Fz, ref.Fz)
    big = jaxcable.solve([2**70, 5], -2, 8, STEEL)
    assert bool(jnp.all(big.converged))
    assert float(jaxcable.solve(2**70, -2, 8, STEEL).Fx) == float(big.Fx[0])


def test_wrong_cable_argument_says_what_to_pass():
    with pytest.raises(TypeError, match=r"cable must be a jaxcable.Cable\(mu="):
        jaxcable.solve(5.0, -2.0, 8.0, 0.079)
    with pytest.raises(TypeError, match="cable must be a jaxcable.Cable"):
        jaxcable.length_for_tension(5.0, -2.0, 3.0, {"mu": 0.079})


def test_moorpy_names_point_to_jaxcable_names():
    with pytest.raises(TypeError, match=r"XF= -> x .*EA= -> cable=Cable"):
        jaxcable.solve(XF=5.0, ZF=-2.0, L=8.0, EA=1e6, W=1.0)
    with pytest.raises(TypeError, match="EA= -> cable=Cable"):
        jaxcable.length_for_tension(5.0, -2.0, 3.0, STEEL, EA=1e6)
    with pytest.raises(TypeError, match="XF= -> x"):
        jaxcable.solve_batched(5.0, -2.0, 8.0, STEEL, XF=5.0)


@pytest.mark.parametrize(
    "value, word",
    [
        (np.float16(5.0), "float16"),
        (jnp.asarray(5.0, jnp.bfloat16), "bfloat16"),
        (5.0 + 1j, "complex"),
        (np.array([5.0 + 0j]), "complex"),
        ("5", "real number"),
    ],
)
def test_unsupported_dtypes_raise_naming_the_argument(value, word):
    with pytest.raises(TypeError, match=rf"solve: x .*{word}"):
        jaxcable.solve(value, -2.0, 8.0, STEEL)
    with pytest.raises(TypeError, match=rf"solve_batched: L .*{word}"):
        jaxcable.solve_batched(5.0, -2.0, value, STEEL)


BAD_TOLS = [0.0, -1.0, float("nan"), float("inf"), 1.0, 100.0]


@pytest.mark.parametrize("tol", BAD_TOLS)
def test_tol_must_lie_strictly_between_0_and_1(tol):
    """The rule (0 < tol < 1, finite) in every function that takes tol."""
    calls = [
        lambda: jaxcable.solve(5.0, -2.0, 8.0, STEEL, tol=tol),
        lambda: jaxcable.solve_batched(5.0, -2.0, 8.0, STEEL, tol=tol),
        lambda: jaxcable.length_for_tension(5.0, -2.0, 3.0, STEEL, tol=tol),
        lambda: jaxcable.length_for_tension(5.0, -2.0, 3.0, STEEL, method="newton", tol=tol),
        lambda: jaxcable.min_tension(5.0, -2.0, STEEL, tol=tol),
    ]
    for call in calls:
        with pytest.raises(ValueError, match="0 < tol < 1"):
            call()


def test_cdpr_arguments_of_the_wrong_shape_name_the_argument():
    robot = jaxcable.cdpr.examples.lab_robot()
    m = robot.num_cables
    pose = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"pose must have shape \(6,\)"):
        jaxcable.cdpr.wrench(robot, pose[:3], np.ones(m))
    with pytest.raises(ValueError, match=rf"lengths must have one value per cable, shape \({m},\)"):
        jaxcable.cdpr.wrench(robot, pose, np.ones(3))
    with pytest.raises(ValueError, match=r"pose0 must have shape \(6,\)"):
        jaxcable.cdpr.equilibrium(robot, np.ones(m), pose[:3])
    with pytest.raises(ValueError, match="lengths must have one value per cable"):
        jaxcable.cdpr.equilibrium(robot, np.ones(m + 1), pose)
    with pytest.raises(ValueError, match="tensions must have one value per cable"):
        jaxcable.cdpr.lengths_for_tensions(robot, pose, np.ones(2))
    with pytest.raises(ValueError, match="0 < tol < 1"):
        jaxcable.cdpr.equilibrium(robot, np.ones(m), pose, tol=0.0)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_subnormal_inputs_follow_the_one_rule_eager_and_under_jit(dtype):
    """The written rule: positive quantities are normal numbers of the working dtype.
    Eager calls raise, jit gives INVALID_INPUT, the CLI's rule (broken_rule) agrees; the
    smallest normal number itself is accepted everywhere."""
    tiny = np.finfo(dtype).smallest_normal
    subnormal = dtype(tiny / 4)
    args = (dtype(-2.0), dtype(8.0), Cable(*(dtype(v) for v in (0.079, 100e9, 1.2566e-5, 9.81))))
    rule = r"solve: x must be finite and > 0 \(a normal float.., >= "
    with pytest.raises(ValueError, match=rule):
        jaxcable.solve(subnormal, *args)
    assert int(jax.jit(jaxcable.solve)(subnormal, *args).status) == Status.INVALID_INPUT
    assert broken_rule("x", float(subnormal), dtype) is not None
    assert broken_rule("z", float(subnormal), dtype) is None  # z may be anything finite
    assert broken_rule("x", float(tiny), dtype) is None
    eager = jaxcable.solve(dtype(tiny), *args)
    assert int(jax.jit(jaxcable.solve)(dtype(tiny), *args).status) == int(eager.status)


def test_float64_rule_applies_to_values_rounded_to_float32():
    """A float64 number that rounds to 0 or inf in float32 breaks the rule there."""
    assert broken_rule("L", 1e-300, np.float32) is not None
    assert broken_rule("z", 1e300, np.float32) is not None
    assert broken_rule("L", 1e-300, np.float64) is None


@pytest.mark.parametrize("L, mu, g", [(3.9e157, 0.079, 9.81), (1e300, 0.079, 9.81)])
def test_float64_overflow_gives_the_representable_answer(L, mu, g):
    """solve(5, -2, L, steel) for huge L: the answer is representable, and the old code
    returned Fz = inf with status ok. Checked against mpmath on eq. (15.1)."""
    cable = Cable(mu=mu, E=100e9, A=1.2566e-5, g=g)
    sol = jaxcable.solve(5.0, -2.0, L, cable)
    assert int(sol.status) == Status.OK
    assert np.isfinite(float(sol.Fz)) and np.isfinite(float(sol.Fz_O))
    start = (float(sol.Fx) * (1 + 1e-9), float(sol.Fz) * (1 + 1e-9))
    Fx, Fz = reference_tension(5.0, -2.0, L, mu * g, 100e9 * 1.2566e-5, start, dps=60)
    assert abs(float(sol.Fz) - float(Fz)) <= 1e-10 * abs(float(Fz))
    assert abs(float(sol.Fx) - float(Fx)) <= 1e-10 * abs(float(Fx))


@pytest.mark.parametrize("mu, g", [(1e300, 9.81), (0.079, 1e200)])
def test_float64_overflow_of_the_weight_gives_the_nearest_floats(mu, g):
    """Huge mu or g (old code: Fz = inf, status ok): Fz = w L / 2 up to a correction far
    below an ulp, so the check is that eq. (15.1), evaluated in mpmath, changes sign
    within 4 ulp of the returned Fx (for x) and Fz (for z)."""
    cable = Cable(mu=mu, E=100e9, A=1.2566e-5, g=g)
    sol = jaxcable.solve(5.0, -2.0, 8.0, cable)
    assert int(sol.status) == Status.OK
    Fx, Fz, w, EA = float(sol.Fx), float(sol.Fz), mu * g, 100e9 * 1.2566e-5
    assert np.isfinite(Fz) and np.isfinite(float(sol.Fz_O))
    with mpmath.workdps(400):
        ulp_z, ulp_x = 4 * np.spacing(Fz), 4 * np.spacing(Fx)
        z_lo = forward_mp(Fx, Fz - ulp_z, 8.0, w, EA)[1] + 2
        z_hi = forward_mp(Fx, Fz + ulp_z, 8.0, w, EA)[1] + 2
        x_lo = forward_mp(Fx - ulp_x, Fz, 8.0, w, EA)[0] - 5
        x_hi = forward_mp(Fx + ulp_x, Fz, 8.0, w, EA)[0] - 5
    assert z_lo * z_hi < 0 and x_lo * x_hi < 0


def test_float64_answer_beyond_the_range_is_nan_with_overflow_status():
    """Fz ~ w L / 2 ~ 4e317 is not a float64: NaN and OVERFLOW, never ok with inf."""
    cable = Cable(mu=1e307, E=100e9, A=1.2566e-5)
    for solve in (jaxcable.solve, jax.jit(jaxcable.solve)):
        sol = solve(5.0, -2.0, 1e10, cable)
        assert int(sol.status) == Status.OVERFLOW and not bool(sol.converged)
        assert np.isnan(float(sol.Fz)) and np.isnan(float(sol.Fx))
    assert mpmath.mpf(1e307) * 9.81 * 1e10 / 2 > mpmath.mpf(np.finfo(np.float64).max)


def test_every_status_has_a_message():
    assert [int(s) for s in Status] == list(range(len(Status)))
    for s in Status:
        assert isinstance(s.message, str) and s.message


# Cables of the stated float32 domain that the old float32 code got wrong: near-vertical,
# chord == L in float32, EA >= 1e10 N (not converged, or ok with an error near 1e-3).
FLOAT32_CASES = [
    (0.0003991120611317456, 399.112060546875, 399.112060546875, 0.12978743016719818, 4677984256.0),
    (0.001904058619402349, 1904.05859375, 1904.05859375, 6.85215950012207, 4437261680640.0),
    (0.0011624856851994991, -1106.91845703125, 1106.91845703125, 0.005679848603904247, 1.72e9),
    (0.0014659723965451121, 1465.972412109375, 1465.972412109375, 25.487712860107422, 8.7e18),
    (9.688954014563933e-05, 96.88954162597656, 96.88954162597656, 0.0505532920, 2.04e15),
    (9.362503988086246e-06, 9.362504005432129, 9.362504005432129, 0.4897412061691284, 1.02e15),
]

_FLOAT32_SCRIPT = """
import json, sys, jax, numpy as np, jaxcable
assert not jax.config.jax_enable_x64
cases = np.array(json.loads(sys.argv[1]), np.float32)
x, z, L, mu, EA = cases.T
sol = jax.jit(jaxcable.solve)(x, z, L, jaxcable.Cable(mu, EA, np.float32(1.0)))
assert sol.Fx.dtype == np.float32
# Soft, heavy cables far outside the domain (eps ~ 1e6): ok only if Fx is right.
soft = jaxcable.solve(np.float32(1297.2821), np.float32(6.1239357), np.float32(1297.2966),
                      jaxcable.Cable(np.float32(53.7518), np.float32(0.0800092), np.float32(1.0)))
print(json.dumps({"x": x.tolist(), "z": z.tolist(), "L": L.tolist(), "mu": mu.tolist(),
                  "EA": EA.tolist(), "Fx": np.asarray(sol.Fx, float).tolist(),
                  "Fz": np.asarray(sol.Fz, float).tolist(),
                  "status": np.asarray(sol.status).tolist(),
                  "soft": [float(soft.Fx), int(soft.status)]}))
"""


def _x64_off(script, *args):
    env = {"JAX_ENABLE_X64": "0", "JAX_PLATFORMS": "cpu", "PATH": "", "HOME": "/tmp"}
    res = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script), *args],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    return json.loads(res.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_float32_near_vertical_taut_cables_converge_accurately():
    """x64 off: the cables above converge, with (Fx, Fz) within 2e-5 of a 40-digit mpmath
    solve of eq. (15.1) for the same float32 inputs; a soft cable whose float32 solve
    loses Fx (it underflowed to 0 with status ok) is not ok."""
    out = _x64_off(_FLOAT32_SCRIPT, json.dumps(FLOAT32_CASES))
    assert out["status"] == [0] * len(FLOAT32_CASES), out["status"]
    for i in range(len(FLOAT32_CASES)):
        x, z, L, mu, EA = (out[k][i] for k in ("x", "z", "L", "mu", "EA"))
        w = float(np.float32(mu) * np.float32(9.81))  # the float32 product, as solved
        Fx, Fz = out["Fx"][i], out["Fz"][i]
        ref_x, ref_z = reference_tension(x, z, L, w, EA, (Fx * 1.0001, Fz), dps=40)
        T = np.hypot(float(ref_x), float(ref_z))
        assert np.hypot(Fx - float(ref_x), Fz - float(ref_z)) <= 2e-5 * T, i
        assert abs(Fx - float(ref_x)) <= 2e-5 * float(ref_x), i
    soft_Fx, soft_status = out["soft"]
    assert soft_status != Status.OK or soft_Fx > 0


_FLOAT32_SWEEP = """
import json, sys, jax, numpy as np, jaxcable
n = int(sys.argv[1])
rng = np.random.default_rng(11)
L = rng.uniform(1e-3, 2e3, n)
angle = np.where(rng.uniform(size=n) < 0.5, rng.uniform(-np.pi / 2, np.pi / 2, n),
                 np.sign(rng.uniform(-1, 1, n)) * np.pi / 2)
ratio = np.where(rng.uniform(size=n) < 0.5, rng.uniform(0.9999, 1.0003, n), rng.uniform(1e-4, 1, n))
ratio[::3] = 1.0
eps = 10.0 ** rng.uniform(-14, 0, n)
w = 10.0 ** rng.uniform(-4, np.log10(3e3), n)
x = np.maximum(L * ratio * np.cos(angle), 1e-6 * L)
z = L * ratio * np.sin(angle)
f32 = [a.astype(np.float32) for a in (x, z, L, w / 9.81, w * L / (2 * eps))]
sol = jax.jit(jaxcable.solve)(*f32[:3], jaxcable.Cable(f32[3], f32[4], np.float32(1.0)))
np.savez(sys.argv[2], x=f32[0], z=f32[1], L=f32[2], mu=f32[3], EA=f32[4],
         Fx=np.asarray(sol.Fx), Fz=np.asarray(sol.Fz), status=np.asarray(sol.status))
print(json.dumps("done"))
"""


@pytest.mark.slow
def test_float32_domain_sweep_converges_and_ok_means_accurate(tmp_path):
    """x64 off, 20,000 cables of the stated float32 domain (a third of them with chord ==
    L, half near-vertical): every one converges, within 2e-5 of max(T, T_O) of a float64
    solve of the same float32 inputs (itself checked against mpmath in the float64 tests);
    the old code left 1 to 2 per 1,000 of such cables not converged."""
    path = str(tmp_path / "f32.npz")
    _x64_off(_FLOAT32_SWEEP, "20000", path)
    d = np.load(path)
    assert np.all(d["status"] == Status.OK), np.bincount(d["status"])
    args = [d[k].astype(np.float64) for k in ("x", "z", "L", "mu", "EA")]
    ref = jaxcable.solve(*args[:3], Cable(args[3], args[4], 1.0, np.float64(np.float32(9.81))))
    assert bool(jnp.all(ref.converged))
    # Relative to the larger end tension (Fz alone may cancel: Fz = Fz_O + w L).
    scale = np.maximum(np.asarray(ref.T), np.asarray(ref.T_O))
    err = np.hypot(d["Fx"] - ref.Fx, d["Fz"] - ref.Fz) / scale
    assert err.max() <= 2e-5, err.max()


def test_python_lists_under_jit():
    """A list passed through jit arrives as a list of traced scalars."""
    sol = jax.jit(jaxcable.solve)([5.0, 6.0], -2.0, 8.0, STEEL)
    ref = jaxcable.solve(np.array([5.0, 6.0]), -2.0, 8.0, STEEL)
    np.testing.assert_allclose(sol.Fx, ref.Fx, rtol=1e-14)
