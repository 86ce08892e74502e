"""Matplotlib helpers (optional dependency, imported lazily inside the functions)."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import jax
import numpy as np
from jax.typing import ArrayLike

from ._cable import Cable
from ._profile import cable_state, profile

if TYPE_CHECKING:
    from matplotlib.axes import Axes


def _per_cable(value: ArrayLike, k: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, dtype=float), (k,)).copy()


@functools.partial(jax.jit, static_argnames=("options",))
def _compute(x, z, L, mu, E, A, g, t, options):
    """cable_state and the profiles of k cables at n points, in one compiled call."""
    mat = Cable(mu, E, A, g)
    st = cable_state(x, z, L, mat, **dict(options))
    col = Cable(mu[:, None], E[:, None], A[:, None], g[:, None])
    xs, zs = profile(st.Fx[:, None], st.Fz[:, None], L[:, None], col, L[:, None] * t[None, :])
    return st, xs, zs


def cable(
    ax: Axes,
    x: ArrayLike,
    z: ArrayLike,
    L: ArrayLike,
    cable: Cable,
    n: int = 200,
    *,
    colors: Sequence[Any] | None = None,
    labels: Sequence[str | None] | None = None,
    chord: bool = True,
    lowest: bool = True,
    sag: bool = False,
    arrows: bool = True,
    arrow_length: float | None = None,
    arrow_scale: float | None = None,
    annotate: bool | None = None,
    legend: bool | str = True,
    **solve_options: Any,
) -> dict[str, list]:
    """Draw one or many solved cables on a matplotlib ``Axes`` (O end at the origin, z up).

    For each cable: the strained profile (``jaxcable.profile`` at ``n`` points), the
    chord (dashed), the lowest point (marker), optionally the point of maximum sag, and the
    end tensions as arrows. An arrow shows the force the support applies to the cable,
    along the cable tangent and pointing out of the cable (the cable pulls the support the
    opposite way), labelled with its magnitude in N.

    Arguments:
        ax: matplotlib ``Axes``; its aspect is set to equal.
        x, z, L: scalars or 1-D arrays (one entry per cable), m.
        cable: ``jaxcable.Cable`` (fields scalars or 1-D arrays).
        n: points per profile.
        colors, labels: one per cable (default: the axes' colour cycle, no labels).
        chord, lowest, sag, arrows: what to draw.
        annotate: write the end tensions (N): next to the arrows for a single cable, in the
            legend labels (``T_O`` at O, ``T_end`` at ``(x, z)``) for several; ``None``
            (default) does so, ``False`` does not.
        arrow_length: drawn length of every arrow in m when ``arrow_scale`` is None
            (default 12% of the largest chord): arrows then show directions only.
        arrow_scale: m per N; arrows proportional to the tension.
        legend: add a legend for profile, chord, lowest point and end tension (a string
            is its ``loc``, default ``"best"``).
        **solve_options: passed to ``jaxcable.solve``.

    Returns:
        Dict of artist lists: ``"profile"``, ``"chord"``, ``"lowest"``, ``"sag"``,
        ``"arrows"``, ``"texts"``, ``"legend"``; and ``"state"``, the
        ``jaxcable.CableState`` of the cables drawn (NumPy arrays).

    Examples:
        Two lengths of the README's cable on one ``Axes``, 40 points per profile, written
        to a PNG without a display (the ``Agg`` backend):

        >>> import io
        >>> import matplotlib
        >>> matplotlib.use("Agg")
        >>> import matplotlib.pyplot as plt
        >>> import jaxcable
        >>> from jaxcable import plot
        >>> steel = jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)
        >>> fig, ax = plt.subplots()
        >>> art = plot.cable(ax, 5.0, -2.0, [8.0, 10.0], steel, 40, labels=["8 m", "10 m"])
        >>> len(art["profile"]), f"{art['state'].T_end[0]:.4f} N"
        (2, '2.5433 N')
        >>> fig.savefig(io.BytesIO(), format="png")  # or fig.savefig("cables.png")
        >>> plt.close(fig)
    """
    import matplotlib
    from matplotlib.lines import Line2D

    fields = [np.asarray(getattr(cable, f), dtype=float) for f in ("mu", "E", "A", "g")]
    shape = np.broadcast_shapes(*(np.shape(v) for v in (x, z, L, *fields)))
    if len(shape) > 1:
        raise ValueError(f"plot.cable: inputs must be scalars or 1-D arrays, got shape {shape}")
    k = shape[0] if shape else 1
    x, z, L = _per_cable(x, k), _per_cable(z, k), _per_cable(L, k)
    fields = [_per_cable(v, k) for v in fields]
    # Pad to a power of two (at least 4) so that a few compiled shapes serve every call.
    pad = max(4, 1 << (k - 1).bit_length())
    padded = [np.concatenate([v, np.full(pad - k, v[0])]) for v in (x, z, L, *fields)]
    t = np.linspace(0.0, 1.0, n)
    st, xs, zs = _compute(*padded, t, tuple(sorted(solve_options.items())))
    st = jax.tree_util.tree_map(lambda v: np.asarray(v)[:k], st)
    xs, zs = np.asarray(xs)[:k], np.asarray(zs)[:k]

    if colors is None:
        cycle = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
        colors = [cycle[i % len(cycle)] for i in range(k)]
    colors = list(colors)
    labels = list(labels) if labels is not None else [None] * k
    if annotate is not False and k > 1:
        T_O_, T_end_ = np.asarray(st.T_O), np.asarray(st.T_end)
        tension = [
            f"$T_O$ {a:.3g} N, $T_{{end}}$ {b:.3g} N" for a, b in zip(T_O_, T_end_, strict=True)
        ]
        labels = [
            t_ if lab is None else f"{lab}: {t_}" for lab, t_ in zip(labels, tension, strict=True)
        ]
    chord_len = np.hypot(x, z)
    length = float(arrow_length) if arrow_length is not None else 0.12 * float(np.max(chord_len))

    Fx, Fz, Fz_O = (np.asarray(v) for v in (st.Fx, st.Fz, st.Fz_O))
    T_end, T_O = np.asarray(st.T_end), np.asarray(st.T_O)
    out: dict[str, Any] = {k_: [] for k_ in ("profile", "chord", "lowest", "sag", "arrows")}
    out["texts"], out["legend"] = [], []
    out["state"] = st
    tips: list[tuple[float, float]] = []
    for i in range(k):
        c = colors[i]
        out["profile"] += ax.plot(xs[i], zs[i], color=c, lw=2.0, label=labels[i], zorder=3)
        if chord:
            out["chord"] += ax.plot([0, x[i]], [0, z[i]], color=c, lw=1.0, ls="--", alpha=0.6)
        if lowest:
            out["lowest"] += ax.plot(
                st.lowest_x[i], st.lowest_z[i], "o", ms=6, mfc="white", mec=c, mew=1.8, zorder=7
            )
        if sag:
            out["sag"] += ax.plot(st.sag_x[i], st.sag_z[i], "D", ms=4, color=c, zorder=4)
        if arrows:
            # Force of the supports on the cable: -(Fx, Fz_O) at O and +(Fx, Fz) at (x, z).
            for (px, pz), (fx, fz), T in (
                ((0.0, 0.0), (-Fx[i], -Fz_O[i]), T_O[i]),
                ((x[i], z[i]), (Fx[i], Fz[i]), T_end[i]),
            ):
                size = arrow_scale * T if arrow_scale is not None else length
                dx, dz = size * fx / T, size * fz / T
                tip = (px + dx, pz + dz)
                tips.append(tip)
                out["arrows"].append(
                    ax.annotate(
                        "",
                        xy=tip,
                        xytext=(px, pz),
                        arrowprops={"arrowstyle": "-|>", "color": c, "lw": 1.6},
                        annotation_clip=False,
                        zorder=5,
                    )
                )
                if annotate is not False and k == 1:
                    # Label beyond the tip, along the arrow, so that labels of a family of
                    # cables on the same support fan out with their arrows.
                    ux, uz = fx / T, fz / T
                    out["texts"].append(
                        ax.annotate(
                            f"{T:.3g} N",
                            xy=tip,
                            xytext=(10 * ux, 10 * uz),
                            textcoords="offset points",
                            ha="center",
                            va="center",
                            fontsize=8,
                            color=c,
                            annotation_clip=False,
                        )
                    )
    if tips:
        ax.update_datalim(np.asarray(tips))
        ax.autoscale_view()
    ax.plot([0.0], [0.0], "ks", ms=5, zorder=6)
    ax.plot(x, z, "ks", ms=5, zorder=6)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    if legend:
        grey = "0.3"
        handles = [
            Line2D([], [], color=grey, lw=2, label="cable"),
            Line2D([], [], color=grey, lw=1, ls="--", label="chord"),
            Line2D(
                [], [], color=grey, marker="o", ls="", mfc="white", mew=1.8, label="lowest point"
            ),
            Line2D([], [], color=grey, marker=r"$\rightarrow$", ms=12, ls="", label="end tension"),
        ]
        if sag:
            handles.append(Line2D([], [], color=grey, marker="D", ls="", ms=4, label="max sag"))
        named = [h for h in out["profile"] if h.get_label() and not h.get_label().startswith("_")]
        out["legend"].append(
            ax.legend(
                handles=named + handles,
                fontsize=8,
                loc=legend if isinstance(legend, str) else "best",
            )
        )
    return out
