"""A sagging cable leaving swivelling pulleys with tilted axes: how far the wheel swivels and
how much it wraps, from a taut cable to a slack one.

Usage:
    python examples/cdpr_pulleys.py [--out DIR] [--small] [--update-figures]

Writes ``cdpr_pulleys.png`` and ``cdpr_pulleys.json`` (the numbers the figure shows) to
``out/examples/`` at the repository root (git-ignored) or to ``--out DIR``;
``--update-figures`` writes them to ``examples/images/``. ``--small`` draws fewer points.

A straight cable leaves a swivelling pulley in the plane through the swivel axis and the
platform point B, whatever the axis. A sagging cable leaves it along its catenary's end
tangent, which lies in the vertical plane through the exit point and B: with a vertical axis
the two planes agree, with a tilted one the wheel swivels out of the straight plane, the
more the slacker the cable (``jaxcable.cdpr.pulley_geometry``).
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
from jaxcable import cdpr  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "examples" / "images"
WORKING = ROOT / "out" / "examples"

# A 0.1 m pulley 20 m up, a platform point 20 m away and 12 m lower, an 8 mm steel cable.
A = np.array([0.0, 0.0, 20.0])
B = np.array([20.0, 0.0, 8.0])
RADIUS = 0.1
STEEL = jaxcable.Cable(mu=0.25, E=100e9, A=2.5e-5)
TILTS_DEG = (0.0, 15.0, 30.0)  # swivel axis tilted sideways (about the line from A to B)


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="output folder")
    parser.add_argument("--update-figures", action="store_true", help="write examples/images/")
    parser.add_argument("--small", action="store_true", help="quick, low-resolution figure")
    args = parser.parse_args(argv)
    out_dir = args.out if args.out is not None else (COMMITTED if args.update_figures else WORKING)
    n, dpi = (8, 50) if args.small else (60, 110)
    numbers: dict = {"command": "python examples/cdpr_pulleys.py --update-figures"}

    # Commanded lengths from nearly taut to 3 % slack, for each tilt: one batched call.
    chord = float(np.linalg.norm(B - A))
    lengths = chord * np.linspace(1.0005, 1.03, n)
    tilts = np.radians(TILTS_DEG)
    axes = np.stack([np.zeros_like(tilts), np.sin(tilts), np.cos(tilts)], axis=1)
    axis = np.repeat(axes, n, axis=0)
    L = np.tile(lengths, len(tilts))
    m = L.size
    g = cdpr.pulley_geometry(
        jnp.broadcast_to(A, (m, 3)),
        jnp.broadcast_to(B, (m, 3)),
        jnp.asarray(L),
        STEEL,
        cdpr.Pulleys(radius=jnp.full(m, RADIUS), axis=jnp.asarray(axis)),
    )
    if not bool(np.all(g.converged)):
        raise SystemExit("a pulley solve did not converge")
    swivel = np.degrees(np.asarray(g.swivel)).reshape(len(tilts), n)
    wrap = np.degrees(np.asarray(g.wrap)).reshape(len(tilts), n)
    tension = np.linalg.norm(np.asarray(g.f_on_B), axis=1).reshape(len(tilts), n)

    fig, panels = plt.subplots(1, 3, figsize=(15, 4.5), constrained_layout=True)
    slack = 100.0 * (lengths / chord - 1.0)
    for i, tilt in enumerate(TILTS_DEG):
        label = f"axis tilted {tilt:.0f} deg"
        panels[0].plot(slack, swivel[i], label=label)
        panels[1].plot(slack, wrap[i], label=label)
        panels[2].semilogy(slack, tension[i] / 1e3, label=label)
    straight_wrap = np.degrees(np.arctan2(B[0] - A[0], A[2] - B[2]))
    panels[1].axhline(straight_wrap, color="0.5", ls="--", label="straight cable, vertical axis")
    panels[0].set(
        xlabel="slack (L / chord - 1, %)",
        ylabel="swivel out of the straight plane (deg)",
        title="How far sag swivels the wheel",
    )
    panels[1].set(xlabel="slack (%)", ylabel="wrap angle (deg)", title="Wrap on the wheel")
    panels[2].set(xlabel="slack (%)", ylabel="tension at B (kN)", title="Cable tension")
    for panel in panels:
        panel.legend(fontsize=8)

    every = max(1, n // 4)
    numbers["swivel_deg"] = {
        f"tilt {tilt:.0f} deg": {
            f"slack {s:.2f} %": float(f"{v:.4g}")
            for s, v in zip(slack[::every], swivel[i, ::every], strict=True)
        }
        for i, tilt in enumerate(TILTS_DEG)
    }
    numbers["largest_swivel_deg"] = float(f"{np.abs(swivel).max():.4g}")
    out_dir.mkdir(parents=True, exist_ok=True)
    png = out_dir / "cdpr_pulleys.png"
    fig.savefig(png, dpi=dpi)
    numbers["figures"] = [png.name]
    (out_dir / "cdpr_pulleys.json").write_text(json.dumps(numbers, indent=1) + "\n")
    for i, tilt in enumerate(TILTS_DEG):
        print(
            f"tilt {tilt:.0f} deg: swivel {swivel[i, 0]:.3g} deg (taut) to "
            f"{swivel[i, -1]:.3g} deg (3 % slack)"
        )
    print(f"wrote {png}")
    return png


if __name__ == "__main__":
    main()
