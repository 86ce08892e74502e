"""Tests of paper_fit/: the chapter's guess constants (15.14) and its objective J (Sect. 15.4).

Expected values come from the chapter's printed constants and from independent quadratures
(scipy's QUADPACK in the variable k, mpmath's tanh-sinh), never from the code under test.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import jax
import mpmath
import numpy as np
import pytest
import scipy.integrate

jax.config.update("jax_enable_x64", True)

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import jax.numpy as jnp  # noqa: E402

from paper_fit import _objective as obj  # noqa: E402
from paper_fit import figure_15_2, fit_guess_constants  # noqa: E402

CHAPTER = {"power": (2.120, 0.413), "acosh": (1.666,)}


# --- an independent transcription of the chapter's objective, in the variable k ---------------


def _psi0_np(k: float, params: tuple[float, ...], basis: str) -> float:
    phi = params[0] * (k - 1.0) ** params[1] if basis == "power" else params[0] * math.acosh(k)
    for _ in range(3):
        phi = math.asinh(k * phi)
    return phi


def _integrand_k_np(k: float, params: tuple[float, ...], basis: str) -> float:
    p = _psi0_np(k, params, basis)
    return ((p - math.asinh(k * p)) / k) ** 2


def _integrand_k_mp(k, params, basis):
    a = mpmath.mpf(params[0])
    phi = a * (k - 1) ** mpmath.mpf(params[1]) if basis == "power" else a * mpmath.acosh(k)
    for _ in range(3):
        phi = mpmath.asinh(k * phi)
    return ((phi - mpmath.asinh(k * phi)) / k) ** 2


def _J_scipy(params: tuple[float, ...], basis: str) -> float:
    f = lambda k: _integrand_k_np(k, params, basis)  # noqa: E731
    opts = dict(epsabs=0.0, epsrel=1e-12, limit=400)
    pieces = [(1.0, 1.1), (1.1, 2.0), (2.0, 10.0), (10.0, 1e3)]
    total = sum(scipy.integrate.quad(f, lo, hi, **opts)[0] for lo, hi in pieces)
    return total + scipy.integrate.quad(f, 1e3, np.inf, **opts)[0]


def _J_mpmath(params: tuple[float, ...], basis: str, dps: int = 25) -> mpmath.mpf:
    with mpmath.workdps(dps):
        pts = [1, mpmath.mpf("1.1"), 2, 10, 1000, 10**6, mpmath.inf]
        return mpmath.quad(lambda k: _integrand_k_mp(k, params, basis), pts)


# --- the quadrature --------------------------------------------------------------------------


@pytest.mark.parametrize("basis", ["power", "acosh"])
def test_quadrature_matches_independent_adaptive_quadrature(basis):
    params = CHAPTER[basis]
    ours = float(obj.objective(jnp.asarray(params), basis))
    ref_mp = float(_J_mpmath(params, basis))
    ref_sp = _J_scipy(params, basis)
    assert ours == pytest.approx(ref_mp, rel=1e-8, abs=0.0)
    assert ours == pytest.approx(ref_sp, rel=1e-8, abs=0.0)


@pytest.mark.parametrize("basis", ["power", "acosh"])
def test_quadrature_converged_under_node_doubling(basis):
    p = jnp.asarray(CHAPTER[basis])
    j1 = float(obj.objective(p, basis, 48))
    j2 = float(obj.objective(p, basis, 96))
    assert j2 == pytest.approx(j1, rel=1e-12)


@pytest.mark.parametrize("basis", ["power", "acosh"])
def test_truncated_tails_are_negligible_and_estimated(basis):
    """The parts of J outside [U_LO, U_HI] (mpmath) are tiny and match the asymptotic estimates."""
    params = CHAPTER[basis]
    with mpmath.workdps(30):
        J = _J_mpmath(params, basis, dps=30)
        k_lo = 1 + mpmath.exp(obj.U_LO)
        k_hi = 1 + mpmath.exp(obj.U_HI)
        f = lambda k: _integrand_k_mp(k, params, basis)  # noqa: E731
        left = mpmath.quad(f, [1, 1 + (k_lo - 1) / 2, k_lo])
        right = mpmath.quad(f, [k_hi, 10 * k_hi, mpmath.inf])
    est_left, est_right = obj.tail_estimates(jnp.asarray(params), basis)
    assert float(left / J) < 1e-15 and float(right / J) < 1e-15
    assert float(left) == pytest.approx(est_left, rel=0.1)  # exp(lam u) law
    assert float(right) <= est_right <= 2 * float(right)  # bound from the exp(-u)/u^m law


def test_gradient_matches_finite_differences():
    p = np.array([2.0, 0.45])
    # jitted whole: two programs (eager, each piece of the objective compiles on its own)
    g = np.asarray(jax.jit(jax.grad(obj.objective), static_argnums=1)(p, "power"))
    objective = jax.jit(jax.vmap(obj.objective, in_axes=(0, None)), static_argnums=1)
    h = 1e-6
    steps = h * np.eye(2)
    values = np.asarray(objective(np.concatenate([p + steps, p - steps]), "power"))
    for i in range(2):
        fd = (values[i] - values[2 + i]) / (2 * h)
        assert float(g[i]) == pytest.approx(float(fd), rel=1e-6)


@pytest.mark.parametrize("basis", ["power", "acosh"])
def test_initial_guess_is_the_chapter_formula(basis):
    """(15.14) against a 30-digit transcription, including the near-taut end k - 1 = 1e-9."""
    deltas = np.array([1e-9, 0.3, 2.0, 1e4, 1e12])
    got = obj.initial_guess(jnp.asarray(deltas), jnp.asarray(CHAPTER[basis]), basis)
    with mpmath.workdps(30):
        a = mpmath.mpf(CHAPTER[basis][0])
        want = []
        for d in deltas:
            k = 1 + mpmath.mpf(d)
            phi = (
                a * mpmath.mpf(d) ** mpmath.mpf(CHAPTER[basis][-1])
                if basis == "power"
                else a * mpmath.acosh(k)
            )
            for _ in range(3):
                phi = mpmath.asinh(k * phi)
            want.append(float(phi))
    np.testing.assert_allclose(np.asarray(got), want, rtol=1e-14)


# --- the fit ---------------------------------------------------------------------------------


@pytest.mark.slow
def test_fit_reproduces_chapter_constants_at_reduced_cost():
    """Short L-BFGS fits from a neutral start, coarse rule: the chapter's 3-decimal values."""
    power = fit_guess_constants.fit("power", nodes=24, steps=0, lbfgs_steps=40, check=False,
                                    verbose=False)  # fmt: skip
    acosh = fit_guess_constants.fit("acosh", nodes=24, steps=0, lbfgs_steps=40, check=True,
                                    verbose=False)  # fmt: skip
    assert abs(power.params["a"] - 2.120) <= 0.002
    assert abs(power.params["b"] - 0.413) <= 0.002
    assert abs(acosh.params["a"] - 1.666) <= 0.001
    assert acosh.params_check is not None  # the 2x-nodes optimum does not move at 4 decimals
    assert abs(acosh.params_check["a"] - acosh.params["a"]) < 5e-5
    # the fit is at least as good as the chapter's constants, by the independent quadrature
    for res in (power, acosh):
        fitted = tuple(res.params.values())
        assert _J_scipy(fitted, res.basis) <= _J_scipy(CHAPTER[res.basis], res.basis) * (1 + 1e-9)


@pytest.mark.slow
def test_script_writes_json_and_png(tmp_path, capsys):
    out, png = tmp_path / "fit.json", tmp_path / "loss.png"
    rc = fit_guess_constants.main(
        ["--nodes", "16", "--steps", "5", "--lbfgs-steps", "30", "--no-check",
         "--json", str(out), "--png", str(png)]
    )  # fmt: skip
    assert rc == 0
    data = json.loads(out.read_text())
    assert set(data) == {"power", "acosh"}
    assert set(data["power"]) == {"a", "b", "J", "J_paper"}
    assert set(data["acosh"]) == {"a", "J", "J_paper"}
    assert abs(data["power"]["a"] - 2.120) <= 0.002 and abs(data["acosh"]["a"] - 1.666) <= 0.001
    assert data["power"]["J_paper"] == pytest.approx(_J_scipy(CHAPTER["power"], "power"), rel=1e-5)
    assert png.stat().st_size > 1000
    printed = capsys.readouterr().out
    assert "power basis:" in printed and "acosh basis:" in printed and "J(chapter)" in printed


# --- Figure 15.2 -----------------------------------------------------------------------------


@pytest.mark.parametrize("k", [1.0 + 1e-10, math.sinh(1.0), 50.0, 1e9])
def test_exact_fixed_point_solves_15_12(k):
    psi = figure_15_2.exact_fixed_point(k - 1.0)
    with mpmath.workdps(30):
        k_mp = 1 + mpmath.mpf(k - 1.0)
        resid = mpmath.sinh(psi) / psi / k_mp - 1
    # psi is float64-rounded, so the residual is ~ ulp * d/dpsi log(sinh psi / psi) * psi
    assert abs(float(resid)) < 1e-14 * max(1.0, psi)


def test_exact_fixed_point_known_value():
    assert figure_15_2.exact_fixed_point(math.sinh(1.0) - 1.0) == pytest.approx(1.0, rel=1e-14)


def test_figure_curves_and_png(tmp_path):
    deltas = np.geomspace(1e-8, 1e6, 15)
    data = figure_15_2.curves(deltas)
    rel = {b: np.abs(data[b] - data["exact"]) / data["exact"] for b in ("power", "acosh")}
    # near-taut: the power basis overshoots (a delta^b >> sqrt(6 delta)), acosh ~ sqrt(2 delta)
    assert rel["power"][0] > 1.0
    assert rel["acosh"][0] == pytest.approx(1 - 1.666 * math.sqrt(2 / 6), rel=0.05)
    assert np.all(rel["acosh"][deltas >= 1.0] < 2e-3)
    png = tmp_path / "fig.png"
    figure_15_2.plot(deltas, data, png)
    assert png.stat().st_size > 1000


# --- output paths of the scripts and the `jaxcable paper` command ----------------------------


def test_scripts_default_to_ignored_output(tmp_path):
    """Without --png the figures go to out/paper_fit/ (git-ignored), not over the committed
    copies; --update-figures names the committed ones."""
    for module, name in ((figure_15_2, "figure_15_2.png"), (fit_guess_constants, "fit_loss.png")):
        assert module.DEFAULT_PNG == ROOT / "out" / "paper_fit" / name
        assert module.COMMITTED_PNG == ROOT / "paper_fit" / name
    text = (ROOT / ".gitignore").read_text().split()
    assert {"out/", "/out/"} & set(text)  # out/ at the root (or at any level) is ignored


def test_compare_bases_markdown_table():
    """The README table's rows come from the statistics in the run's results."""
    from paper_fit import compare_bases

    stats = {"n": 10, "n_k_gt_1": 9, "mean": 1.5, "mean_k_gt_1": 1.5, "median": 1.0}
    stats |= {"max": 3, "gt5": 0, "not_converged": 0}
    results = {"chapter/robust/secant": {"power": stats, "acosh": dict(stats, max=4)}}
    table = compare_bases.markdown_table(results).splitlines()
    assert table[2] == "| robust (default) | secant | power | 1.500 | 1 | 3 | 0 | 0 |"
    assert table[3].endswith("| acosh | 1.500 | 1 | 4 | 0 | 0 |")


@pytest.mark.slow
def test_paper_command_explains_itself():
    """`jaxcable paper` says what it does before the (long) run starts, and explains the
    words of its table: "the chapter", "Sect. 15.6", "robust"."""
    from jaxcable import _paper

    lines = []
    rows = _paper.paper_rows(n=8, seed=0, repeats=1, progress=lines.append)
    assert lines[0].startswith("jaxcable paper: the chapter's experiment (Sect. 15.6), 8 cables")
    assert len(lines) == 1 + len(_paper.VARIANTS)  # one line per variant as it starts
    text = _paper.format_rows(rows, "float64")
    terms = text.split("Terms:")[1]
    for word in ("the chapter:", "Sect. 15.6:", "robust:", "chapter Algorithm 1:"):
        assert word in terms
    assert "A Real-Time Algorithm for Computing the Tension Force" in terms
