"""The seabed set of ``compare.py``: mooring lines resting on a seabed with friction.

jaxcable's ``jaxcable.moorpy.catenary`` (batched, one compiled call, forces and exact stiffness
matrices) against MoorPy's ``catenary`` (one line per call): time per line, wrong answers
against an mpmath solve of the original equations (the reach and height of a line with a laid
part, in the horizontal and vertical tension), and the error of the horizontal stiffness
``dHF/dXF`` against high-precision central differences of those mpmath solves.

    python benchmarks/compare.py --seabed-only --n 20000 --n-slow 300 --n-ref 60

Used by ``compare.py`` (``--seabed-only`` writes ``out/benchmarks/compare_seabed.md``).
"""

from __future__ import annotations

import time

import _timing  # noqa: F401  (sets up JAX as compare.py does)
import numpy as np


def lines(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Random mooring lines with the anchor on the seabed, all with some of their length on
    it: chains, wires and soft synthetic ropes, friction 0 to 3, from slack (fairlead right
    above the laid part) to the touchdown switch."""
    rng = np.random.default_rng(seed)
    m = 2 * n  # drawn, then the first n whose fairlead is high enough for a switch are kept
    L = rng.uniform(200.0, 1500.0, m)
    z = rng.uniform(0.05, 0.6, m) * L
    w = rng.uniform(50.0, 2000.0, m)
    EA = 10.0 ** rng.uniform(6.5, 10.0, m)
    CB = rng.choice([0.0, 0.3, 1.0, 3.0], m)
    hanging = 2 * z / (1 + np.sqrt(1 + 2 * w * z / EA))  # vertical part: V/w (1 + V/(2 EA)) = z
    W, s = w * L, w * (z - w * L**2 / (2 * EA))
    with np.errstate(invalid="ignore", divide="ignore"):
        H = (W**2 - s**2) / (2 * s)  # the touchdown switch, V = w L (closed form)
        x_switch = (H / w) * np.arcsinh(W / H) + H * L / EA
    x = (L - hanging) + rng.uniform(0.02, 0.98, m) * (x_switch - (L - hanging))
    keep = np.flatnonzero((s > 0) & (x > 0))[:n]
    return {k: v[keep] for k, v in dict(XF=x, ZF=z, L=L, EA=EA, W=w, CB=CB).items()}


def mp_reference(XF, ZF, L, EA, W, CB, start, dps=40):
    """(HF, VF) of a line with its anchor on the seabed from the original equations."""
    import mpmath as mp

    mp.mp.dps = dps
    x, z, L, EA, w, c = (
        v if isinstance(v, mp.mpf) else mp.mpf(float(v)) for v in (XF, ZF, L, EA, W, CB)
    )

    def equations(H, V):
        LB = L - V / w
        t = min(LB, H / (c * w)) if c > 0 else LB  # length of the laid part under tension
        laid = H * t - c * w * t**2 / 2  # integral of max(H - c w (LB - s), 0) over it
        reach = LB + (H / w) * mp.asinh(V / H) + (H * V / w + laid) / EA
        height = (H / w) * (mp.sqrt(1 + (V / H) ** 2) - 1) + V**2 / (2 * EA * w)
        return [reach - x, height - z]

    return mp.findroot(equations, [mp.mpf(float(v)) for v in start])


def run(args) -> str:
    import jax
    import jax.numpy as jnp

    from jaxcable.moorpy import catenary

    s = lines(args.n, args.seed)
    arrays = {k: jnp.asarray(v) for k, v in s.items()}
    fn = jax.jit(lambda a: catenary(a["XF"], a["ZF"], a["L"], a["EA"], a["W"], CB=a["CB"]))
    two_nodes = jax.jit(
        lambda a: catenary(a["XF"], a["ZF"], a["L"], a["EA"], a["W"], CB=a["CB"], nNodes=2)
    )
    import jaxcable

    native = jax.jit(
        lambda a: jaxcable.solve(
            a["XF"],
            a["ZF"],
            a["L"],
            jaxcable.Cable(mu=a["W"], E=a["EA"], A=1.0, g=1.0),
            seabed=jaxcable.Seabed(friction=a["CB"]),
        )
    )
    out = jax.block_until_ready(fn(arrays))
    t_native = _timing.median_time(lambda: native(arrays), args.repeats) / args.n
    native_out = native(arrays)
    HF_native = np.asarray(native_out.Fx)
    updates = float(np.mean(np.asarray(native_out.iterations)))
    t_full = _timing.median_time(lambda: fn(arrays), args.repeats) / args.n
    t_forces = _timing.median_time(lambda: two_nodes(arrays), args.repeats) / args.n
    HF = np.asarray(out[4]["HF"])
    KB = np.asarray(out[4]["stiffnessB"])[:, 0, 0]
    status = np.asarray(out[4]["status"])

    rows, notes = [], []
    try:
        if "moorpy" in getattr(args, "skip", "").split(","):
            raise ImportError
        from moorpy.Catenary import catenary as moorpy_catenary
    except ImportError:
        moorpy_catenary = None
        notes.append("MoorPy skipped or not installed (jaxcable[bench]): its rows are left out.")
    m = min(args.n_slow, args.n)
    moorpy = {}
    if moorpy_catenary is not None:
        for tol in (1e-6, 1e-10):
            hf, kb = np.full(m, np.nan), np.full(m, np.nan)
            start = time.perf_counter()
            for i in range(m):
                try:
                    r = moorpy_catenary(
                        *(s[k][i] for k in ("XF", "ZF", "L", "EA", "W")),
                        CB=s["CB"][i],
                        Tol=tol,
                        MaxIter=100,
                    )
                    hf[i], kb[i] = -r[2], r[4]["stiffnessB"][0, 0]
                except Exception:  # MoorPy raises on lines it cannot solve
                    pass
            moorpy[tol] = ((time.perf_counter() - start) / m, hf, kb)

    k = min(args.n_ref, args.n)
    ref_h, ref_k = np.full(k, np.nan), np.full(k, np.nan)
    for i in range(k):
        p = [s[n][i] for n in ("XF", "ZF", "L", "EA", "W", "CB")]
        start = (1.05 * HF[i], 0.95 * float(np.asarray(out[4]["VF"])[i]))
        try:
            ref_h[i] = float(mp_reference(*p, start)[0])
            import mpmath as mp

            x0 = mp.mpf(float(p[0]))
            step = x0 * mp.mpf("1e-12")  # in mpmath: the perturbed XF is exact
            plus = mp_reference(x0 + step, *p[1:], start)[0]
            minus = mp_reference(x0 - step, *p[1:], start)[0]
            ref_k[i] = float((plus - minus) / (2 * step))
        except Exception:
            pass
    checked = np.isfinite(ref_h)

    def summary(hf, kb, t, name):
        n_chk = min(len(hf), k)
        sel = checked[:n_chk]
        err = np.abs(hf[:n_chk][sel] - ref_h[:n_chk][sel]) / ref_h[:n_chk][sel]
        kerr = np.abs(kb[:n_chk][sel] - ref_k[:n_chk][sel]) / np.abs(ref_k[:n_chk][sel])
        wrong = int(np.sum(~(err <= 1e-6)))
        return [
            name,
            _timing.fmt_time(t),
            f"{moorpy[1e-6][0] / t:.3g}x" if moorpy else "",
            f"{wrong} / {int(sel.sum())}",
            f"{np.nanmax(err):.2g}",
            f"{np.nanmax(kerr):.2g}",
            f"{int(np.sum(~(kerr <= 1e-8)))} / {int(sel.sum())}",
        ]

    rows.append(
        summary(HF, KB, t_full, "jaxcable.moorpy.catenary, batched (all outputs, 20 nodes)")
    )
    rows.append(
        summary(HF, KB, t_forces, "jaxcable.moorpy.catenary, batched (all outputs, 2 nodes)")
    )
    rows.append(
        summary(HF_native, KB, t_native, "jaxcable.solve(..., seabed=), batched (forces only)")
    )
    rows[-1][-2:] = ["", ""]
    for tol, (t, hf, kb) in moorpy.items():
        rows.append(summary(hf, kb, t, f"MoorPy catenary, Tol={tol:g}, one line per call"))
    header = [
        "method",
        "time per line",
        "speed-up over MoorPy (Tol=1e-6)",
        "wrong HF (>1e-6 or NaN) / checked",
        "max rel. error HF",
        "max rel. error dHF/dXF",
        "stiffness off by >1e-8 / checked",
    ]
    parts = [
        "## Seabed set: mooring lines with seabed contact and friction",
        "",
        f"{args.n} lines (`benchmarks/seabed_set.py`: chains, wires, soft ropes; friction 0, "
        "0.3, 1, 3; from slack to the touchdown switch), every one with some length on the "
        f"seabed. jaxcable non-converged: {int(np.sum(status != 0))} / {args.n}; seabed-root "
        f"updates per line: {updates:.2f} on average. MoorPy timed "
        f"on the first {m} lines; errors on the first {k} against mpmath (40 digits) on the "
        "original equations, stiffness against its central differences (step 1e-12 XF).",
        "",
        _timing.markdown_table(header, rows),
    ]
    if notes:
        parts += ["", *notes]
    return "\n".join(parts) + "\n"
