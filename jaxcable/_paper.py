"""``jaxcable paper``: the chapter's experiment (Sect. 15.6) in one short table."""

from __future__ import annotations

import time
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ._model import forward
from ._solve import solve
from .testsets import paper_set

VARIANTS = (
    ("jaxcable (robust, secant)", {"method": "secant"}),
    ("jaxcable (robust, newton)", {"method": "newton"}),
    ("chapter Algorithm 1 (secant)", {"method": "secant", "algorithm": "chapter"}),
    ("chapter Algorithm 1 (newton)", {"method": "newton", "algorithm": "chapter"}),
)


def _median_time(fn, repeats: int) -> float:
    jax.block_until_ready(fn())  # compile and warm up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def paper_rows(n: int = 10_000, seed: int = 0, repeats: int = 5, dtype=None) -> list[dict]:
    """Solve the chapter's seeded test set with each variant; one dict of figures per row.

    Round-trip error is ``max(|x' - x|, |z' - z|) / L`` with ``(x', z') = forward(solve(x, z))``
    (eq. 15.1); throughput is cables per second of one batched jitted call (median of
    ``repeats``, after compilation).
    """
    data = paper_set(n, seed)
    dtype = dtype or jnp.result_type(float)
    x, z, L = (jnp.asarray(a, dtype) for a in (data.x, data.z, data.L))
    cable = jax.tree_util.tree_map(lambda a: jnp.asarray(a, dtype), data.cable)
    rows = []
    for name, options in VARIANTS:
        fn = jax.jit(lambda x, z, L, c, o=options: solve(x, z, L, c, **o))
        sol = fn(x, z, L, cable)
        xr, zr = forward(sol.Fx, sol.Fz, L, cable)
        err = np.asarray(jnp.maximum(jnp.abs(xr - x), jnp.abs(zr - z)) / L, float)
        err = np.where(np.asarray(sol.converged), err, np.nan)
        iterations = np.asarray(sol.iterations)
        seconds = _median_time(lambda fn=fn: fn(x, z, L, cable), repeats)
        rows.append(
            {
                "variant": name,
                "n": n,
                "not_converged": int((~np.asarray(sol.converged)).sum()),
                "max_err": float(np.nanmax(err)) if np.isfinite(err).any() else float("nan"),
                "median_err": float(np.nanmedian(err)) if np.isfinite(err).any() else float("nan"),
                "mean_iterations": float(iterations.mean()),
                "max_iterations": int(iterations.max()),
                "histogram": np.bincount(iterations, minlength=26).tolist(),
                "cables_per_s": n / seconds,
                "us_per_cable": 1e6 * seconds / n,
            }
        )
    return rows


def format_rows(rows: Sequence[dict], dtype_name: str) -> str:
    """The rows of :func:`paper_rows` as a plain-text table plus iteration histograms."""
    head = (
        f"{'variant':30s} {'not conv.':>9s} {'max err':>9s} {'median err':>10s} "
        f"{'mean it':>7s} {'max it':>6s} {'cables/s':>10s} {'us/cable':>8s}"
    )
    lines = [f"chapter test set (Sect. 15.6), n = {rows[0]['n']}, {dtype_name}", head]
    for r in rows:
        lines.append(
            f"{r['variant']:30s} {r['not_converged']:9d} {r['max_err']:9.1e} "
            f"{r['median_err']:10.1e} {r['mean_iterations']:7.2f} {r['max_iterations']:6d} "
            f"{r['cables_per_s']:10.3g} {r['us_per_cable']:8.3f}"
        )
    lines.append("")
    lines.append("iteration histogram (root updates: count of cables)")
    for r in rows:
        hist = r["histogram"]
        used = [f"{i}:{c}" for i, c in enumerate(hist) if c]
        lines.append(f"  {r['variant']:30s} " + " ".join(used))
    lines.append("")
    lines.append(
        "err = max(|x' - x|, |z' - z|) / L for (x', z') = forward(solve(x, z)), eq. (15.1)"
    )
    return "\n".join(lines)
