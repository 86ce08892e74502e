"""A chain mooring line on a seabed with friction: its profile, the tension along it, and its
exact horizontal stiffness against MoorPy's.

Usage:
    python examples/mooring_line.py [--out DIR] [--small] [--update-figures]

Writes ``mooring_line.png`` and ``mooring_line.json`` (the numbers the figure shows) to
``out/examples/`` at the repository root (git-ignored) or to ``--out DIR``;
``--update-figures`` writes them to ``examples/images/``. MoorPy (the ``bench`` extra) is used
for the comparison when it is installed. ``--small`` draws fewer points.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxcable  # noqa: E402
from jaxcable.moorpy import catenary  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "examples" / "images"
WORKING = ROOT / "out" / "examples"

# A studless chain in 200 m of water: 850 m long, 1.1 kN/m submerged, EA = 750 MN.
L, DEPTH, W, EA, FRICTION = 850.0, 200.0, 1100.0, 7.5e8, 1.0
CHAIN = jaxcable.Cable(mu=W / 9.81, E=EA, A=1.0)
SEABED = jaxcable.Seabed(friction=FRICTION)


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="output folder")
    parser.add_argument("--update-figures", action="store_true", help="write examples/images/")
    parser.add_argument("--small", action="store_true", help="quick, low-resolution figure")
    args = parser.parse_args(argv)
    out_dir = args.out if args.out is not None else (COMMITTED if args.update_figures else WORKING)
    n, dpi = (16, 50) if args.small else (200, 110)
    numbers: dict = {"command": "python examples/mooring_line.py --update-figures"}

    offsets = jnp.array([700.0, 740.0, 780.0, 810.0])
    sol = jaxcable.solve(offsets, DEPTH, L, CHAIN, seabed=SEABED)
    s = L * jnp.linspace(0.0, 1.0, n)[None, :]
    Fx, Fz = sol.Fx[:, None], sol.Fz[:, None]
    xs, zs = jaxcable.profile(Fx, Fz, L, CHAIN, s, seabed=SEABED)
    T = jaxcable.tension_along(Fx, Fz, L, CHAIN, s, seabed=SEABED)

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5), constrained_layout=True)
    ax = axes[0]
    ax.axhline(0.0, color="0.6", lw=3, label="seabed")
    for i, x in enumerate(np.asarray(offsets)):
        ax.plot(xs[i], zs[i], label=f"x = {x:.0f} m, laid {float(sol.laid_length[i]):.0f} m")
    ax.set(xlabel="x (m)", ylabel="z (m)", title="Profile (anchor at the origin)")
    ax.legend(fontsize=8)
    ax = axes[1]
    for i, x in enumerate(np.asarray(offsets)):
        ax.plot(np.asarray(s[0]), np.asarray(T[i]) / 1e3, label=f"x = {x:.0f} m")
    ax.set(
        xlabel="arc length from the anchor (m)",
        ylabel="tension (kN)",
        title=f"Tension along the line (friction {FRICTION})",
    )
    ax.legend(fontsize=8)

    # Horizontal stiffness at the fairlead over a sweep of offsets: exact vs MoorPy's.
    sweep = np.linspace(690.0, 830.0, n)
    info = catenary(sweep, DEPTH, L, EA, W, CB=FRICTION)[4]
    k_exact = np.asarray(info["stiffnessB"])[:, 0, 0]
    ax = axes[2]
    ax.plot(sweep, k_exact / 1e3, label="jaxcable (exact)")
    numbers["stiffness_exact_kN_per_m"] = {
        f"{x:.1f}": float(f"{k:.6g}")
        for x, k in zip(sweep[:: max(1, n // 8)], k_exact[:: max(1, n // 8)] / 1e3, strict=True)
    }
    try:
        from moorpy.Catenary import catenary as moorpy_catenary
    except ImportError:
        print("MoorPy is not installed: the comparison is left out (pip install jaxcable[bench])")
    else:
        k_moorpy = np.array(
            [
                moorpy_catenary(x, DEPTH, L, EA, W, CB=FRICTION, Tol=1e-10, MaxIter=200)[4][
                    "stiffnessB"
                ][0, 0]
                for x in sweep
            ]
        )
        ax.plot(sweep, k_moorpy / 1e3, "--", label="MoorPy")
        rel = np.abs(k_moorpy - k_exact) / k_exact
        numbers["moorpy_stiffness_max_relative_difference"] = float(f"{rel.max():.3g}")
        print(f"largest relative difference of MoorPy's K_xx from the exact one: {rel.max():.2g}")
    ax.set(xlabel="fairlead offset x (m)", ylabel="dHF/dXF (kN/m)", title="Horizontal stiffness")
    ax.legend(fontsize=8)

    numbers["lines"] = {
        f"x = {float(x):.0f} m": {
            "Fx_kN": float(f"{float(sol.Fx[i]) / 1e3:.6g}"),
            "Fz_kN": float(f"{float(sol.Fz[i]) / 1e3:.6g}"),
            "anchor_kN": float(f"{float(sol.T_O[i]) / 1e3:.6g}"),
            "laid_m": float(f"{float(sol.laid_length[i]):.6g}"),
        }
        for i, x in enumerate(np.asarray(offsets))
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    png = out_dir / "mooring_line.png"
    fig.savefig(png, dpi=dpi)
    numbers["figures"] = [png.name]
    (out_dir / "mooring_line.json").write_text(json.dumps(numbers, indent=1) + "\n")
    for name, row in numbers["lines"].items():
        print(f"{name}: Fx {row['Fx_kN']} kN, anchor {row['anchor_kN']} kN, laid {row['laid_m']} m")
    print(f"wrote {png}")
    return png


if __name__ == "__main__":
    main()
