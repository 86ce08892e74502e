"""Where a large cable robot can hold its platform: the wrench-feasible workspace with sag.

The 8-cable building robot of ``jaxcable.cdpr.examples`` (30 m steel cables that sag tens
of centimetres) must hold its 300 kg platform with every cable tension between 200 N and
5 kN. For each pose of a horizontal and a vertical slice, ``cdpr.wrench_feasible_workspace``
computes the exact tension distribution with sagging cables (the one closest to the middle
of the limits) and its margin to the limits, and the straight-cable closed form beside it;
the maps show the margin, where the two models disagree, and the largest tension.

    python examples/cdpr_workspace.py                    # full grids (two slices of 160 x 120)
    python examples/cdpr_workspace.py --small            # coarse grids, for CI
    python examples/cdpr_workspace.py --update-figures   # rewrite examples/images/cdpr_ws_*

Cost: about a minute of CPU time, most of it compiling; the full grids add about 40 k
inverse solves.

Figures (``cdpr_ws_slices.png``, ``cdpr_ws_tensions.png``) and ``cdpr_workspace.json``, the
numbers they and the printed table show, go to ``out/examples/`` at the repository root
(git-ignored), or to ``--out DIR``; ``--update-figures`` writes them to ``examples/images/``,
the committed copies.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxcable import Status as cdpr_status  # noqa: E402
from jaxcable import cdpr  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "examples" / "images"
WORKING = ROOT / "out" / "examples"
T_MIN, T_MAX = 200.0, 5000.0


def slices(n_x: int, n_y: int):
    """Poses of a horizontal slice (z = 8 m) and a vertical one (y = 0), zero rotation."""
    xs = np.linspace(-18.0, 18.0, n_x)
    ys = np.linspace(-13.0, 13.0, n_y)
    zs = np.linspace(1.0, 18.0, n_y)
    X, Y = np.meshgrid(xs, ys)
    horizontal = np.zeros((X.size, 6))
    horizontal[:, 0], horizontal[:, 1], horizontal[:, 2] = X.ravel(), Y.ravel(), 8.0
    X, Z = np.meshgrid(xs, zs)
    vertical = np.zeros((X.size, 6))
    vertical[:, 0], vertical[:, 2] = X.ravel(), Z.ravel()
    return (xs, ys, horizontal), (xs, zs, vertical)


def output_dir(args) -> pathlib.Path:
    if args.out is not None:
        return pathlib.Path(args.out)
    return COMMITTED if args.update_figures else WORKING


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--small", action="store_true", help="coarse grids (quick run)")
    ap.add_argument("--out", default=None, help="folder for the figures (default out/examples)")
    ap.add_argument(
        "--update-figures",
        action="store_true",
        help="write the figures to examples/images/ (the committed copies)",
    )
    args = ap.parse_args(argv)
    n_x, n_y = (48, 36) if args.small else (160, 120)
    robot = cdpr.examples.building_robot()
    results = {}
    for name, (a, b, poses) in zip(("horizontal", "vertical"), slices(n_x, n_y), strict=True):
        start = time.perf_counter()
        ws = cdpr.wrench_feasible_workspace(robot, poses, T_MIN, T_MAX)
        seconds = time.perf_counter() - start
        results[name] = dict(a=a, b=b, ws=ws, seconds=seconds)
    numbers = {
        "command": "python examples/cdpr_workspace.py"
        + (" --small" if args.small else "")
        + (" --update-figures" if args.update_figures else ""),
        "figures": ["cdpr_ws_slices.png", "cdpr_ws_tensions.png"],
        "limits_N": [T_MIN, T_MAX],
    }
    print(
        f"{'slice':<12}{'poses':>8}{'feasible sag':>14}{'straight':>10}{'differ':>8}"
        f"{'infeasible':>12}{'not conv.':>10}"
    )
    for name, r in results.items():
        ws = r["ws"]
        numbers[name] = {
            "poses": int(ws.feasible.size),
            "feasible_sag": float(ws.feasible.mean()),
            "feasible_straight": float(ws.feasible_straight.mean()),
            "differ": int((ws.feasible != ws.feasible_straight).sum()),
            "infeasible": int((ws.status == cdpr_status.OUT_OF_RANGE).sum()),
            "not_converged": int((ws.status == cdpr_status.NOT_CONVERGED).sum()),
        }
        n = numbers[name]
        print(
            f"{name:<12}{n['poses']:>8}{n['feasible_sag']:>14.3f}"
            f"{n['feasible_straight']:>10.3f}{n['differ']:>8}"
            f"{n['infeasible']:>12}{n['not_converged']:>10}"
        )
    plots(output_dir(args), results, numbers)


def plots(out, results, numbers):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    labels = {"horizontal": ("x (m)", "y (m)", "z = 8 m"), "vertical": ("x (m)", "z (m)", "y = 0")}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, (name, r) in zip(axes, results.items(), strict=True):
        shape = (len(r["b"]), len(r["a"]))
        ws = r["ws"]
        # Undecided poses (sag solve not converged) have no margin: left blank (grey).
        undecided = ws.status == cdpr_status.NOT_CONVERGED
        margin = np.where(undecided, np.nan, np.clip(ws.margin, -1000.0, None))
        extent = (r["a"][0], r["a"][-1], r["b"][0], r["b"][-1])
        im = ax.imshow(
            margin.reshape(shape), origin="lower", extent=extent, cmap="RdYlGn", aspect="auto"
        )
        ax.set_facecolor("0.8")
        for feasible, style in ((ws.feasible, "-"), (ws.feasible_straight, "--")):
            color = "k" if style == "-" else "m"
            ax.contour(
                r["a"],
                r["b"],
                feasible.reshape(shape).astype(float),
                levels=[0.5],
                colors=color,
                linewidths=1.2,
                linestyles=style,
            )
        differ = (r["ws"].feasible != r["ws"].feasible_straight).reshape(shape)
        jj, ii = np.nonzero(differ)
        ax.plot(r["a"][ii], r["b"][jj], "m.", ms=2)
        xl, yl, title = labels[name]
        ax.set(xlabel=xl, ylabel=yl, title=f"margin to [200 N, 5 kN], {title}")
        fig.colorbar(im, ax=ax, label="margin (N, clipped at -1 kN)")
    fig.suptitle(
        "building robot: feasible with sag (black), with straight cables (magenta dashed);"
        " grey: undecided (not converged)"
    )
    fig.tight_layout()
    fig.savefig(out / "cdpr_ws_slices.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, (name, r) in zip(axes, results.items(), strict=True):
        shape = (len(r["b"]), len(r["a"]))
        tmax = np.where(r["ws"].feasible, r["ws"].max_tension, np.nan).reshape(shape)
        extent = (r["a"][0], r["a"][-1], r["b"][0], r["b"][-1])
        im = ax.imshow(tmax, origin="lower", extent=extent, cmap="viridis", aspect="auto")
        xl, yl, title = labels[name]
        ax.set(xlabel=xl, ylabel=yl, title=f"largest cable tension, {title}")
        fig.colorbar(im, ax=ax, label="N (feasible poses)")
    fig.tight_layout()
    fig.savefig(out / "cdpr_ws_tensions.png", dpi=110)
    plt.close(fig)
    (out / "cdpr_workspace.json").write_text(json.dumps(numbers, indent=2) + "\n")
    print(f"plots written to {out}/cdpr_ws_*.png, numbers to {out}/cdpr_workspace.json")


if __name__ == "__main__":
    main()
