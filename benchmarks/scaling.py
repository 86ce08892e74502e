"""Cost per cable from 1e3 to 1e7 cables, peak memory, and sharding over devices.

* ``jaxcable.solve_batched`` (float64, one core, default chunk size) on the chapter's set
  tiled to n cables, for n = 1e3 ... ``--max-n``: time per cable (median of at least
  0.1 s of calls), beside unchunked ``jax.jit(solve)`` on the same NumPy input up to 1e6.
* Peak resident memory (``ru_maxrss``, in a fresh subprocess) of ``solve_batched`` on
  ``--max-n`` cables, against unchunked ``jax.jit(solve)`` on ``--max-n / 10`` cables and
  the inputs/outputs themselves.
* The same batch sharded over 1 and 2 (or ``--devices``) forced host devices
  (``XLA_FLAGS=--xla_force_host_platform_device_count=D``, all cores), in subprocesses.

    python benchmarks/scaling.py                      # up to 1e7 cables
    python benchmarks/scaling.py --max-n 2000 --quick # smoke test

Writes ``out/benchmarks/scaling.md`` (git-ignored; ``--out FILE`` elsewhere,
``--update-results`` the committed ``benchmarks/results/scaling.md``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import _common  # noqa: E402
import _timing  # noqa: E402


def _inputs(n):
    import numpy as np

    import jaxcable as jc

    s = jc.testsets.paper_set(min(n, 10_000), 0)
    reps = -(-n // len(s))
    x, z, L = (np.tile(a, reps)[:n] for a in (s.x, s.z, s.L))
    return x, z, L, jc.Cable(0.079, 100e9, 4e-6 * np.pi)


def _child(kind: str, n: int, repeats: int) -> dict:
    """Runs in a subprocess; returns a JSON-able dict."""
    import resource

    import jax

    import jaxcable as jc

    x, z, L, steel = _inputs(n)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # At least about 0.1 s of timed calls per size: 3 calls of 0.2 ms measure only noise.
    repeats = max(repeats, min(1000, 10**5 // n))
    if kind == "unchunked":
        f = jax.jit(jc.solve)
        t = _timing.median_time(lambda: f(x, z, L, steel), repeats, warmup=1)
    else:
        t = _timing.median_time(lambda: jc.solve_batched(x, z, L, steel), repeats, warmup=3)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {
        "kind": kind,
        "n": n,
        "devices": len(jax.devices()),
        "per_cable": t / n,
        "rss_before_kib": base,
        "peak_kib": peak,
    }


def _spawn(kind, n, repeats, devices=None, one_core=True) -> dict:
    cmd = [
        sys.executable,
        os.path.abspath(__file__),
        "--child",
        kind,
        "--n",
        str(n),
        "--repeats",
        str(repeats),
    ]
    if devices:
        cmd += ["--devices", str(devices)]
    if not one_core:
        cmd.append("--all-cores")
    run = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if run.returncode:
        raise RuntimeError(run.stderr[-3000:])
    return json.loads(run.stdout.strip().splitlines()[-1])


def main(argv=None) -> str:
    p = argparse.ArgumentParser(description="Scaling, memory and devices")
    p.add_argument("--max-n", type=float, default=1e7)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--devices", type=int, default=2, help="forced host devices to compare")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)
    p.add_argument("--n", type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument("--all-cores", action="store_true", help=argparse.SUPPRESS)
    _common.add_output_options(p, "scaling.md")
    a = p.parse_args(argv)
    if a.child:
        _timing.setup(one_core=not a.all_cores, devices=a.devices if a.devices > 1 else None)
        print(json.dumps(_child(a.child, a.n, a.repeats)))
        return ""
    max_n = int(a.max_n)
    reps = 1 if a.quick else a.repeats
    sizes = [n for n in (10**3, 10**4, 10**5, 10**6, 10**7) if n <= max_n and not a.quick]
    if not sizes or sizes[-1] != max_n:
        sizes.append(max_n)
    rows = []
    for n in sizes:
        r = first = _spawn("chunked", n, reps if n < 10**6 else 1)
        # The unchunked jitted solve on the same NumPy input, for reference: what the
        # call's fixed cost is at small n, and what chunking saves at large n.
        ref = _spawn("unchunked", n, reps) if n <= min(max_n, 10**6) and not a.quick else None
        rows.append(
            [
                f"{n:.0e}",
                _timing.fmt_time(r["per_cable"]),
                f"{1 / r['per_cable']:.3g}",
                _timing.fmt_time(ref["per_cable"]) if ref else "",
            ]
        )
    mem_rows = []
    io_bytes = 3 * 8 + 5 * 8 + 4 + 1 + 1  # x, z, L in; 5 float64, int32, bool, int8 out
    for kind, n in (("chunked", max_n), ("unchunked", max(1, max_n // 10))):
        # --quick: the first table's process at max_n was such a fresh process already.
        r = first if a.quick and kind == "chunked" else _spawn(kind, n, 1)
        mem_rows.append(
            [
                kind if kind == "unchunked" else "solve_batched (chunked)",
                f"{n:.0e}",
                f"{r['peak_kib'] / 1024:.0f}",
                f"{r['rss_before_kib'] / 1024:.0f}",
                f"{n * io_bytes / 2**20:.0f}",
            ]
        )
    n_dev = max_n if a.quick else min(max_n, 10**6)
    dev_rows = []
    single = None
    for d in sorted({1, a.devices}):
        # --quick: one device is the first table's process at max_n (a compilation less).
        quick_one = a.quick and d == 1
        r = first if quick_one else _spawn("chunked", n_dev, reps, devices=d, one_core=False)
        single = single or r["per_cable"]
        dev_rows.append(
            [str(r["devices"]), _timing.fmt_time(r["per_cable"]), f"{single / r['per_cable']:.2f}x"]
        )
    cmd = " ".join(["python benchmarks/scaling.py", *(argv or sys.argv[1:])])
    text = (
        "\n".join(
            [
                "# Scaling, memory and devices",
                "",
                f"Command: `{cmd}`. Chapter's set tiled to n cables, "
                "steel, float64, `jaxcable.solve_batched` with the default chunk size (65,536), "
                "subprocess per measurement, one core unless stated.",
                "",
                _timing.markdown_table(
                    ["cables", "time per cable", "cables/s", "jax.jit(solve), unchunked"], rows
                ),
                "",
                "Peak resident memory (`ru_maxrss`, MiB) of one solve, in a fresh process:",
                "",
                _timing.markdown_table(
                    [
                        "solve",
                        "cables",
                        "peak RSS MiB",
                        "RSS before the solve MiB",
                        "inputs + outputs MiB",
                    ],
                    mem_rows,
                ),
                "",
                f"Sharded over forced host devices ({n_dev:.0e} cables, all cores of the machine, "
                "`XLA_FLAGS=--xla_force_host_platform_device_count=D`):",
                "",
                _timing.markdown_table(["devices", "time per cable", "speed-up"], dev_rows),
            ]
        )
        + "\n"
    )
    return _timing.emit(text, _common.output_path(a, "scaling.md"))


if __name__ == "__main__":
    main()
