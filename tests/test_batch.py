"""solve_batched: chunked == unchunked bit for bit, sharded == one device, round trips."""

import functools
import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxcable as jc
from jaxcable._batch import batch_mesh, solve_batched

FIELDS = ("Fx", "Fz", "Fz_O", "psi", "chi", "iterations", "converged", "status")


def _mixed_set(n_each=40, seed=3):
    """The chapter's set and every hard regime, with per-cable material."""
    sets = jc.testsets.all_sets(n_each, seed)
    cols = {k: np.concatenate([getattr(s, k) for s in sets.values()]) for k in jc.testsets.STEEL}
    geo = {k: np.concatenate([getattr(s, k) for s in sets.values()]) for k in ("x", "z", "L")}
    return geo, jc.Cable(**cols)


_solve_jit = jax.jit(jc.solve)


@functools.cache
def _whole():
    """``_mixed_set()`` and its unchunked ``jit(solve)``, shared by the tests below (a
    cable's bits do not depend on its batch, so any prefix is the solve of that prefix)."""
    geo, cable = _mixed_set()
    return geo, cable, _solve_jit(geo["x"], geo["z"], geo["L"], cable)


def test_chunked_equals_unchunked_bit_for_bit():
    geo, cable, whole = _whole()
    # 5 chunks of 64 and 10 cables padded to 16 (the widths of the test below: one program
    # each for both tests).
    n = 5 * 64 + 10
    args = (geo["x"][:n], geo["z"][:n], geo["L"][:n])
    chunked = solve_batched(*args, jax.tree.map(lambda a: a[:n], cable), chunk_size=64)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(chunked, name), np.asarray(getattr(whole, name))[:n])
    assert isinstance(chunked.Fx, np.ndarray) and chunked.Fx.dtype == np.float64


def test_round_trip_and_shape():
    # Independent check: the forward model (15.1) maps the tension back to the geometry.
    s = jc.testsets.paper_set(240, seed=5)
    shape = (2, 120)
    x, z, L = (a.reshape(shape) for a in (s.x, s.z, s.L))
    steel = jc.Cable(0.079, 100e9, 4e-6 * np.pi)  # scalar fields: passed replicated
    sol = solve_batched(x, z, L, steel, chunk_size=120)  # two chunks: one program
    assert sol.Fx.shape == shape and sol.converged.all()
    # (15.1) jitted: one program (eager, each of its operations compiles on its own)
    xb, zb = jax.jit(jc.forward)(sol.Fx, sol.Fz, L, steel)
    np.testing.assert_allclose(np.asarray(xb), x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(np.asarray(zb), z, rtol=1e-9, atol=1e-12)


def test_last_chunk_padded_to_a_bucket(monkeypatch):
    # 2 full chunks of 64 and 10 cables left: the last chunk is padded to 64 (the small
    # bucket of 256 rows, capped at the chunk size; tests/test_pipeline.py has the rule),
    # one compiled width for the whole batch, and the results are still those of the
    # unchunked solve.
    from jaxcable._pipeline import Pipeline

    widths = []
    real = Pipeline._executable

    def spy(self, width, *rest):
        widths.append(width)
        return real(self, width, *rest)

    monkeypatch.setattr(Pipeline, "_executable", spy)
    geo, cable, whole = _whole()
    n = 2 * 64 + 10
    args = (geo["x"][:n], geo["z"][:n], geo["L"][:n])
    sol = solve_batched(*args, jax.tree.map(lambda a: a[:n], cable), chunk_size=64)
    assert widths == [64, 64, 64]
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(sol, name), np.asarray(getattr(whole, name))[:n])


def test_broadcast_shapes_and_python_scalars_follow_solve():
    # Shapes broadcast as in solve(); Python floats are weakly typed (float32 stays
    # float32); lists count as their arrays.
    s = jc.testsets.paper_set(12, seed=4)
    x = s.x[:12].reshape(4, 3)[:, :1].astype(np.float32)  # (4, 1)
    z = list(s.z[:3].astype(np.float32))  # (3,) as a list of NumPy float32
    L = s.L[:12].reshape(4, 3).astype(np.float32) * 1.5
    cable = jc.Cable(0.079, 100e9, 4e-6 * float(np.pi))
    sol = solve_batched(x, z, L, cable)
    ref = jc.solve(x, np.asarray(z), L, cable)
    assert sol.Fx.shape == (4, 3) and sol.Fx.dtype == np.float32 == ref.Fx.dtype
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(sol, name), np.asarray(getattr(ref, name)))
    # So is a weakly typed jax.Array.
    weak = jc.Cable(0.079, 100e9, 4e-6 * float(np.pi), jnp.asarray(9.81))
    assert solve_batched(x, z, L, weak).Fx.dtype == np.float32
    assert jc.solve(x, np.asarray(z), L, weak).Fx.dtype == np.float32
    # A NumPy float64 is strongly typed, though a subclass of float: it promotes.
    cable64 = jc.Cable(0.079, 100e9, 4e-6 * float(np.pi), np.float64(9.81))
    sol = solve_batched(x, z, L, cable64)
    assert sol.Fx.dtype == np.float64 == jc.solve(x, np.asarray(z), L, cable64).Fx.dtype


def test_float32_follows_inputs():
    s = jc.testsets.paper_set(50, seed=1)
    f32 = [a.astype(np.float32) for a in (s.x, s.z, s.L, s.mu, s.E, s.A)]
    sol = solve_batched(*f32[:3], jc.Cable(*f32[3:], g=np.float32(9.81)), chunk_size=25)
    assert sol.Fx.dtype == np.float32
    ref = solve_batched(s.x, s.z, s.L, s.cable)
    np.testing.assert_allclose(sol.Fx, ref.Fx, rtol=1e-4)


def test_options_and_errors():
    # Two full chunks of 8: one program per method; the bad inputs reuse the secant one
    # (solve_batched names a bad lane after solving, from solve's own eager checks).
    s = jc.testsets.paper_set(16, seed=2)
    newton = solve_batched(s.x, s.z, s.L, s.cable, method="newton", chunk_size=8)
    secant = solve_batched(s.x, s.z, s.L, s.cable, chunk_size=8)
    np.testing.assert_allclose(newton.Fx, secant.Fx, rtol=1e-10)
    bad = s.x.copy()
    bad[13] = -1.0
    with pytest.raises(ValueError, match=r"x must be finite and > 0.*\(at index \(13,\)\)"):
        solve_batched(bad, s.z, s.L, s.cable, chunk_size=8)
    E = np.array(s.E, float)
    E[5] = -1.0
    with pytest.raises(ValueError, match=r"E must be finite and > 0.*\(at index \(5,\)\)"):
        solve_batched(s.x, s.z, s.L, jc.Cable(s.mu, E, s.A, s.g), chunk_size=8)
    with pytest.raises(ValueError, match="chunk_size"):
        solve_batched(s.x, s.z, s.L, s.cable, chunk_size=0)
    with pytest.raises(ValueError, match="method"):
        solve_batched(s.x, s.z, s.L, s.cable, method="bisect")
    with pytest.raises(TypeError, match="unexpected"):
        solve_batched(s.x, s.z, s.L, s.cable, chunks=3)


_TWO_DEVICES = textwrap.dedent(
    """
    import jax, numpy as np
    jax.config.update("jax_enable_x64", True)
    import jaxcable as jc
    from jaxcable._batch import batch_mesh, solve_batched
    from jaxcable._pipeline import SOLUTION_FIELDS, kernel
    assert len(jax.devices()) == 2, jax.devices()
    sets = jc.testsets.all_sets(30, 7)
    cat = {k: np.concatenate([getattr(s, k) for s in sets.values()])
           for k in ("x", "z", "L", "mu", "E", "A", "g")}
    cable = jc.Cable(cat["mu"], cat["E"], cat["A"], cat["g"])
    args = (cat["x"], cat["z"], cat["L"], cable)
    two = solve_batched(*args, chunk_size=100)
    one = solve_batched(*args, chunk_size=100, devices=jax.devices()[:1])
    for k in ("Fx", "Fz", "Fz_O", "psi", "chi", "iterations", "converged", "status"):
        assert np.array_equal(getattr(two, k), getattr(one, k), equal_nan=True), k
    # The chunk really is split over both devices.
    mesh = batch_mesh()
    out = kernel(mesh, (), (False,) * 7, SOLUTION_FIELDS)(*(
        np.ascontiguousarray(a[:100])
        for a in (cat["x"], cat["z"], cat["L"], cat["mu"], cat["E"], cat["A"], cat["g"])))
    assert len(out[0].sharding.device_set) == 2
    assert len(out[0].addressable_shards) == 2
    print("OK", len(two.Fx), int((~two.converged).sum()))
    """
)


@pytest.mark.slow
def test_sharded_over_two_devices_equals_one_device():
    env = dict(os.environ)
    env["XLA_FLAGS"] = (
        env.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2"
    ).strip()
    env["JAX_PLATFORMS"] = "cpu"
    run = subprocess.run(
        [sys.executable, "-c", _TWO_DEVICES], env=env, capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, run.stderr[-3000:]
    assert run.stdout.startswith("OK")


def test_batch_mesh():
    mesh = batch_mesh()
    assert mesh.axis_names == ("batch",) and mesh.devices.size == len(jax.devices())
    with pytest.raises(ValueError):
        batch_mesh([])


_WIDE_VECTORS = textwrap.dedent(
    """
    import sys
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    import jaxcable as jc
    sets = jc.testsets.all_sets(300, 5)
    cat = {k: np.concatenate([getattr(s, k) for s in sets.values()]) for k in jc.testsets.STEEL}
    geo = [np.concatenate([getattr(s, k) for s in sets.values()]) for k in ("x", "z", "L")]
    sol = jc.solve(*geo, jc.Cable(**cat))
    np.savez(sys.argv[1], **{f: np.asarray(getattr(sol, f)) for f in sys.argv[2:]})
    """
)


@pytest.mark.slow
def test_wide_vectors_give_the_same_bits(tmp_path):
    """The README's tip for AVX-512 CPUs, XLA_FLAGS=--xla_cpu_prefer_vector_width=512, only
    changes the speed: a chunked mixed batch solves to the same bits as with JAX's default
    flags (on a CPU without AVX-512 the flag has nothing to change)."""
    env = dict(os.environ)
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + " --xla_cpu_prefer_vector_width=512").strip()
    out = tmp_path / "wide.npz"
    run = subprocess.run(
        [sys.executable, "-c", _WIDE_VECTORS, str(out), *FIELDS],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    wide = np.load(out)
    geo, cable = _mixed_set(300, 5)  # the snippet's batch
    assert len(geo["x"]) > jc._lanes.CHUNK
    here = _solve_jit(geo["x"], geo["z"], geo["L"], cable)
    for field in FIELDS:
        np.testing.assert_array_equal(wide[field], np.asarray(getattr(here, field)), err_msg=field)


_PROCESS = textwrap.dedent(
    """
    import sys
    import jax
    jax.config.update("jax_enable_x64", True)
    port, pid = sys.argv[1], int(sys.argv[2])
    jax.distributed.initialize(f"127.0.0.1:{port}", num_processes=2, process_id=pid)
    import numpy as np
    import jaxcable as jc
    from jaxcable._batch import solve_batched
    assert jax.process_count() == 2 and len(jax.devices()) == 2
    # Each process has its own rows (a different number of them).
    s = jc.testsets.paper_set(50 + 7 * pid, seed=pid)
    sol = solve_batched(s.x, s.z, s.L, s.cable, chunk_size=16)
    ref = jax.jit(jc.solve)(s.x, s.z, s.L, s.cable)
    for k in ("Fx", "Fz", "Fz_O", "psi", "chi", "iterations", "status"):
        assert np.array_equal(getattr(sol, k), np.asarray(getattr(ref, k))), k
    # A mesh over both processes' devices is refused with the reason.
    try:
        solve_batched(s.x, s.z, s.L, s.cable, devices=jax.devices())
    except ValueError as e:
        assert "other processes" in str(e), e
    else:
        raise AssertionError("a global mesh was accepted")
    print("OK", pid, sol.Fx.shape[0], flush=True)
    jax.distributed.shutdown()
    """
)


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_two_processes_each_solve_their_own_rows():
    """Multi-controller JAX (jax.distributed, 2 CPU processes on 127.0.0.1): each process
    passes its own host rows and gets its own results, bit-identical to jit(solve)."""
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    port = str(_free_port())
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _PROCESS, port, str(i)],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    outs = []
    for p in procs:
        try:
            outs.append(p.communicate(timeout=600))
        except subprocess.TimeoutExpired:
            for q in procs:
                q.kill()
            raise
    for i, (p, (out, err)) in enumerate(zip(procs, outs, strict=True)):
        assert p.returncode == 0, err[-3000:]
        assert out.split() == ["OK", str(i), str(50 + 7 * i)]
