"""Smoke tests of the benchmark scripts at tiny sizes (no timing is asserted).

Each script runs in a subprocess, as a user runs it, and must exit 0 and write its
Markdown table. numba (compile time) and MoorPy are skipped here; their wrappers are checked
against jaxcable directly below when installed.
"""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from helpers import smoke_xla_flags

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BENCH = os.path.join(ROOT, "benchmarks")


def _run(script, *args, tmp_path, optimised=False):
    """Run a benchmark script as a user does; ``optimised=False`` compiles with
    ``helpers.smoke_xla_flags`` (for smoke runs that assert no number the compiled programs
    compute)."""
    env = dict(os.environ, PYTHONBREAKPOINT="0", MPLBACKEND="Agg")
    if not optimised:
        env["XLA_FLAGS"] = smoke_xla_flags(env)
    run = subprocess.run(
        [sys.executable, os.path.join(BENCH, script), *args],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
        cwd=tmp_path,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    return run.stdout


@pytest.mark.slow
def test_compare_smoke(tmp_path):
    out = tmp_path / "compare.md"
    text = _run(
        "compare.py",
        "--n",
        "8",  # the size of its real-time latency section: one program serves both
        "--quick",
        "--skip",
        "numba,moorpy",
        "--n-ref",
        "4",
        "--out",
        str(out),
        tmp_path=tmp_path,
    )
    md = out.read_text()
    assert md == text.rstrip("\n") + "\n" or md.strip() in text
    assert "| jaxcable.solve, batched, float64 |" in md and "Real-time latency" in md
    assert "Algorithm 1, pure Python" in md


@pytest.mark.slow
def test_paper_smoke(tmp_path):
    _run("paper.py", "--n", "16", "--quick", "--out", str(tmp_path), tmp_path=tmp_path)
    assert "cables/s" in (tmp_path / "paper.md").read_text()
    assert (tmp_path / "paper_times.png").stat().st_size > 1000
    numbers = json.loads((tmp_path / "paper_times.json").read_text())
    assert numbers["n_single"] == 16 and numbers["figures"] == ["paper_times.png"]
    # the speed-up it quotes is the chapter's time over the median it quotes
    secant = numbers["methods"]["secant"]
    assert secant["speed_up"] == pytest.approx(250.0 / secant["median_us"])


def test_default_output_is_git_ignored(tmp_path):
    """Without --out a benchmark writes into out/benchmarks/, which git ignores, and leaves
    the committed results alone."""
    sys.path.insert(0, BENCH)
    import argparse

    import _common

    p = argparse.ArgumentParser()
    _common.add_output_options(p, "compare.md")
    default = _common.output_path(p.parse_args([]), "compare.md")
    assert default == os.path.join(ROOT, "out", "benchmarks", "compare.md")
    committed = _common.output_path(p.parse_args(["--update-results"]), "compare.md")
    assert committed == os.path.join(BENCH, "results", "compare.md")
    assert _common.output_path(p.parse_args(["--out", "x.md"]), "compare.md") == "x.md"
    if shutil.which("git") and os.path.exists(os.path.join(ROOT, ".git")):
        check = subprocess.run(
            ["git", "check-ignore", "-q", default], cwd=ROOT, capture_output=True
        )
        assert check.returncode == 0, "out/benchmarks/ is not git-ignored"


@pytest.mark.slow
def test_iterations_smoke(tmp_path):
    out = tmp_path / "it.md"
    _run(
        "iterations.py", "--n", "6", "--quick", "--n-ref", "2", "--out", str(out), tmp_path=tmp_path
    )
    md = out.read_text()
    for name in ("chapter", "taut", "mooring", "robust secant", "chapter newton"):
        assert name in md


@pytest.mark.slow
def test_scaling_smoke(tmp_path):
    out = tmp_path / "sc.md"
    _run("scaling.py", "--max-n", "300", "--quick", "--out", str(out), tmp_path=tmp_path)
    assert "peak RSS" in out.read_text()


# The peers are compared with an independent solution: the mpmath reference of (15.1).
sys.path.insert(0, BENCH)


def _cases(n=6):
    import jaxcable as jc

    s = jc.testsets.paper_set(n, seed=11)
    return s.x, s.z, s.L, s.mu * s.g, s.E * s.A


def _reference(x, z, L, w, EA):
    import _peers

    from jaxcable.reference import reference_tension

    out = []
    for i in range(len(x)):
        # Start from the pure-Python answer perturbed by 1e-4: mpmath must do the work.
        fx, fz, _, _ = _peers.algorithm1(x[i], z[i], L[i], w[i], EA[i])
        ref = reference_tension(x[i], z[i], L[i], w[i], EA[i], (fx * 1.0001, fz * 0.9999))
        out.append([float(v) for v in ref])
    return np.array(out).T


def test_peers_match_reference():
    import _peers

    args = _cases()
    ref = _reference(*args)
    fx, fz, its, ok = _peers.algorithm1_python(*args)
    assert ok.all()
    np.testing.assert_allclose(fx, ref[0], rtol=1e-9)
    np.testing.assert_allclose(fz, ref[1], rtol=1e-9)
    fx, fz, _, ok = _peers.algorithm1_python(*args, newton=True)
    np.testing.assert_allclose(fz, ref[1], rtol=1e-9)
    # The printed eq. (15.1) of the fsolve peer maps the reference back to the geometry.
    xb, zb = _peers.forward_np(ref[0], ref[1], args[2], args[3], args[4])
    np.testing.assert_allclose(xb, args[0], rtol=1e-9)
    np.testing.assert_allclose(zb, args[1], rtol=1e-9, atol=1e-12)


def test_moorpy_sign_convention():
    pytest.importorskip("moorpy")
    import _peers

    args = _cases(3)
    ref = _reference(*args)
    os.environ.setdefault("PYTHONBREAKPOINT", "0")
    fx, fz = _peers.moorpy_batch(*args, tol=1e-10)
    np.testing.assert_allclose(fx, ref[0], rtol=1e-8)
    np.testing.assert_allclose(fz, ref[1], rtol=1e-8)


@pytest.mark.slow
def test_domain_smoke(tmp_path):
    import jaxcable

    out = tmp_path / "domain.md"
    # With XLA's default optimisation: the counts asserted below are the compiled code's.
    _run(
        "domain.py",
        *("--n", "2000", "--n32", "50", "--out", str(out)),
        tmp_path=tmp_path,
        optimised=True,
    )
    text = out.read_text()
    # every random cable of the domain converges, in float64 and float32
    assert "| secant | 0 |" in text and "| newton | 0 |" in text
    assert text.count("| 50 / 50 | 50 |") == len(jaxcable.testsets.all_sets(2))
