"""What users would otherwise use: Algorithm 1 in pure Python and numba, fsolve, MoorPy.

All functions take NumPy float64 arrays ``x, z, L, w, EA`` (SI units, z up; w = mu g the
weight per length, EA the axial stiffness) and return ``(Fx, Fz)`` arrays: the tension at
the (x, z) end, the convention of :func:`jaxcable.solve`. NaN marks a failure.
"""

from __future__ import annotations

import math

import numpy as np

#: Algorithm 1 constants (Sect. 15.5): basis (15.14), tolerance and iteration limit.
A_BASIS, B_BASIS, TOL, J_MAX = 2.120, 0.413, 1e-12, 25


def _f(psi, xm, zm, eps):
    """Eq. (15.8) and its derivative in psi. The z term is z_m / (eps coth psi + 1) written
    z_m sinh / (eps cosh + sinh), the same number, defined at psi = 0 where f = -1."""
    sh = math.sinh(psi)
    ch = math.cosh(psi)
    u = xm * sh / (eps + psi)
    d = eps * ch + sh
    v = zm * sh / d
    f = u * u + v * v - 1.0
    du = xm * (ch * (eps + psi) - sh) / ((eps + psi) * (eps + psi))
    dv = zm * eps / (d * d)
    return f, 2.0 * (u * du + v * dv)


def algorithm1(x, z, L, w, EA, newton=False):
    """Algorithm 1 of the chapter (Sect. 15.5) for one cable, as printed.

    Guesses (15.12)-(15.15), secant (or Newton from psi_1) on (15.8) with absolute
    tolerance 1e-12 and at most 25 updates, chi from (15.9), (Fx, Fz) from (15.4).

    Returns:
        ``(Fx, Fz, iterations, converged)``.
    """
    xm = x / L
    zm = z / L
    eps = w * L / (2.0 * EA)
    k = math.sqrt(max(1.0 - zm * zm, 0.0)) / xm  # (15.12)
    if k > 1.0:
        p0 = A_BASIS * (k - 1.0) ** B_BASIS  # (15.14)
        for _ in range(3):
            p0 = math.asinh(k * p0)  # (15.13)
        sh = math.sinh(p0)
        p1 = p0 * (1.0 + (k * p0 - sh) / (math.cosh(p0) * p0 - sh))  # (15.15)
    else:
        p0 = 0.0
        p1 = eps / math.sqrt(xm * xm + zm * zm)
    F0, _ = _f(p0, xm, zm, eps)
    F1, dF1 = _f(p1, xm, zm, eps)
    converged = False
    it = 0
    for j in range(J_MAX):
        it = j + 1
        if newton:
            pn = p1 - F1 / dF1
        else:
            denom = F1 - F0
            if denom == 0.0:
                break
            pn = p1 - F1 * (p1 - p0) / denom
        if not math.isfinite(pn):
            break
        if abs(pn - p1) < TOL:
            p1 = pn
            converged = True
            break
        p0, F0 = p1, F1
        p1 = pn
        F1, dF1 = _f(p1, xm, zm, eps)
    psi = p1
    if not (converged and psi > 0.0):
        return math.nan, math.nan, it, False
    t = zm * math.sinh(psi) / (eps * math.cosh(psi) + math.sinh(psi))  # (15.9)
    if not abs(t) < 1.0:
        return math.nan, math.nan, it, False
    chi = math.atanh(t)
    alpha, beta = chi + psi, chi - psi
    Fx = w * L / (math.sinh(alpha) - math.sinh(beta))  # (15.4)
    return Fx, Fx * math.sinh(alpha), it, True


def _batch_loop(x, z, L, w, EA, newton, solver):
    n = x.shape[0]
    Fx = np.empty(n)
    Fz = np.empty(n)
    its = np.empty(n, np.int32)
    ok = np.empty(n, np.bool_)
    for i in range(n):
        a, b, c, d = solver(x[i], z[i], L[i], w[i], EA[i], newton)
        Fx[i] = a
        Fz[i] = b
        its[i] = c
        ok[i] = d
    return Fx, Fz, its, ok


def algorithm1_python(x, z, L, w, EA, newton=False):
    """:func:`algorithm1` over a batch in a Python loop: ``(Fx, Fz, iterations, ok)``."""
    return _batch_loop(x, z, L, w, EA, newton, algorithm1)


_NUMBA = {}


def algorithm1_numba():
    """The same code compiled by numba (``@njit(cache=False)``), the batch loop included:
    returns ``fn(x, z, L, w, EA, newton) -> (Fx, Fz, iterations, ok)``. First call compiles."""
    if "batch" not in _NUMBA:
        import numba

        f = numba.njit(cache=False)(_f)
        # Rebind the helpers the scalar code calls to their compiled versions.
        scalar_src = algorithm1.__code__
        glb = dict(globals(), _f=f)
        scalar = numba.njit(cache=False)(type(algorithm1)(scalar_src, glb, "algorithm1"))
        loop = type(_batch_loop)(_batch_loop.__code__, dict(globals(), np=np), "_batch_loop")
        compiled = numba.njit(cache=False)(loop)

        def batch(x, z, L, w, EA, newton=False):
            return compiled(x, z, L, w, EA, newton, scalar)

        _NUMBA["batch"] = batch
    return _NUMBA["batch"]


def forward_np(Fx, Fz, L, w, EA):
    """Eq. (15.1) as printed, NumPy: end position (x, z)."""
    V0 = Fz - w * L
    x = Fx * (L / EA + (np.arcsinh(Fz / Fx) - np.arcsinh(V0 / Fx)) / w)
    z = Fz * L / EA - w * L * L / (2 * EA) + (np.hypot(Fx, Fz) - np.hypot(Fx, V0)) / w
    return x, z


def fsolve_one(x, z, L, w, EA):
    """``scipy.optimize.fsolve`` on eq. (15.1) from the simple guess Fx = Fz = w L."""
    from scipy.optimize import fsolve

    def res(F):
        xx, zz = forward_np(F[0], F[1], L, w, EA)
        return [xx - x, zz - z]

    with np.errstate(all="ignore"):
        sol, info, ier, _ = fsolve(res, [w * L, w * L], full_output=True, xtol=1e-12)
    if ier != 1 or not sol[0] > 0:
        return math.nan, math.nan
    return float(sol[0]), float(sol[1])


def fsolve_batch(x, z, L, w, EA):
    """:func:`fsolve_one` over a batch: ``(Fx, Fz)``."""
    out = np.array([fsolve_one(*args) for args in zip(x, z, L, w, EA, strict=True)])
    return out[:, 0], out[:, 1]


def moorpy_one(x, z, L, w, EA, tol=1e-10):
    """MoorPy's catenary for a fully suspended line (``CB=-1e9``: no seabed contact).

    ``catenary`` returns ``(FxA, FzA, FxB, FzB, info)``, forces on the two ends with z up;
    end B is our (x, z) end, and the tension there is ``(Fx, Fz) = (-FxB, -FzB)``
    (checked against :func:`jaxcable.solve` to 1e-12 on the chapter's set).
    Run with ``PYTHONBREAKPOINT=0``: MoorPy calls ``breakpoint()`` on some failures.
    """
    import contextlib
    import io
    import warnings

    from moorpy.Catenary import catenary

    try:
        # MoorPy prints every iteration of a failed solve: keep stdout clean.
        with (
            warnings.catch_warnings(),
            np.errstate(all="ignore"),
            contextlib.redirect_stdout(io.StringIO()),
        ):
            warnings.simplefilter("ignore")
            out = catenary(x, z, L, EA, w, CB=-1e9, Tol=tol)
    except Exception:  # noqa: BLE001 - any MoorPy failure is a wrong answer here
        return math.nan, math.nan
    return float(-out[2]), float(-out[3])


def moorpy_batch(x, z, L, w, EA, tol=1e-10):
    """:func:`moorpy_one` over a batch: ``(Fx, Fz)``."""
    out = np.array([moorpy_one(*args, tol=tol) for args in zip(x, z, L, w, EA, strict=True)])
    return out[:, 0], out[:, 1]


def available(module: str) -> bool:
    """Whether an optional peer can be imported."""
    import importlib.util

    return importlib.util.find_spec(module) is not None
