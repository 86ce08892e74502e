"""Draw several solved cables (slack, taut, upward, soft) with jaxcable.plot.cable.

Usage:
    python examples/profile.py [--out PATH] [--small]

Writes a PNG (default ``examples/images/profile.png``). ``--small`` draws fewer points
at a lower resolution, for a quick check in CI.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxcable  # noqa: E402
from jaxcable import plot  # noqa: E402

STEEL = jaxcable.Cable(mu=0.079, E=100e9, A=4e-6 * np.pi)  # the chapter's cable (section 6)


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=Path(__file__).parent / "images" / "profile.png"
    )
    parser.add_argument("--small", action="store_true", help="quick, low-resolution figure")
    args = parser.parse_args(argv)
    n, dpi = (40, 50) if args.small else (300, 110)

    fig, axes = plt.subplots(2, 2, figsize=(11, 8.5), constrained_layout=True)

    # (a) Slack: one call draws a family of cables between the same supports.
    ax = axes[0, 0]
    Ls = np.array([8.6, 9.5, 11.0, 13.0])
    art = plot.cable(ax, 8.0, -2.0, Ls, STEEL, n, labels=[f"L = {v:g} m" for v in Ls], legend=False)
    ax.legend(handles=art["profile"], loc="lower right", fontsize=8)  # keys: see the other panels
    ax.set_aspect("equal", adjustable="box")  # fixed limits, with room for the legend
    ax.set(xlim=(-1.0, 18.0), ylim=(-6.3, 1.5))
    ax.set_title("slack: same supports, four lengths (one call)")

    # (b) Taut: chord within 0.1 % of L; the sag is millimetres, tensions are kN. The inset
    # shows the distance of the cable below its chord along the cable.
    ax = axes[0, 1]
    x, z, L = 9.0, 3.0, 9.48
    art = plot.cable(
        ax, x, z, L, STEEL, n, sag=True, colors=["tab:red"], labels=[f"L = {L:g} m"],
        legend="upper left",
    )  # fmt: skip
    ax.set_title("taut: chord / L = %.4f" % (np.hypot(x, z) / L))
    st = art["state"]  # the CableState of the cables drawn
    xs, zs = art["profile"][0].get_data()
    s = L * np.linspace(0.0, 1.0, n)
    below = 1e3 * (xs * z - zs * x) / np.hypot(x, z)
    inset = ax.inset_axes([0.5, 0.1, 0.46, 0.36])
    inset.plot(s, below, color="tab:red", lw=1.5)
    inset.plot(st.sag_s[0], 1e3 * st.sag[0], "D", color="tab:red", ms=4)
    inset.set_xlabel("s (m)", fontsize=8, labelpad=1)
    inset.set_ylabel("below chord (mm)", fontsize=8)
    inset.tick_params(labelsize=7)
    inset.set_title(
        f"max sag {1e3 * st.sag[0]:.2f} mm at s = {st.sag_s[0]:.2f} m;"
        f" stretched {st.strained_length[0]:.4f} m",
        fontsize=8,
    )
    inset.grid(True, lw=0.4, alpha=0.5)

    # (c) Upward: the far end (a pulley, say) above the O end.
    ax = axes[1, 0]
    Ls = np.array([6.6, 8.0, 10.0])
    plot.cable(ax, 4.0, 5.0, Ls, STEEL, n, labels=[f"L = {v:g} m" for v in Ls])
    ax.set_title("upward: lowest point interior or at the O end")

    # (d) Soft: a rubber cord (EA = 20 N) stretches visibly; a steel one of the same L does not.
    ax = axes[1, 1]
    soft = jaxcable.Cable(mu=np.array([0.2, 0.2]), E=np.array([20.0, 1.0e9]), A=1.0)
    art = plot.cable(ax, 5.0, -1.0, 6.0, soft, n, colors=["tab:purple", "tab:gray"], legend=False)
    st = art["state"]
    names = ("EA = 20 N", "EA = 1 GN")
    for line, name, ls, t0, t1 in zip(
        art["profile"], names, st.strained_length, st.T_O, st.T_end, strict=True
    ):
        line.set_label(f"{name}, stretched {ls:.2f} m: $T_O$ {t0:.3g} N, $T_{{end}}$ {t1:.3g} N")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title("soft: unstrained L = 6 m, w = 1.96 N/m")

    for ax in axes.flat:
        ax.grid(True, lw=0.4, alpha=0.5)
    fig.suptitle("jaxcable: solved cable profiles (arrows: support forces on the cable)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=dpi)
    plt.close(fig)
    print(f"wrote {args.out}")
    return args.out


if __name__ == "__main__":
    main()
