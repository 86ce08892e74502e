"""Time to the first answer, measured from fresh processes, as ratios to anchors timed in
the same run.

Every row starts new Python interpreters (wall time of the whole process, import
included) and divides by an anchor timed in the same run on the same machine:

* cold first solve (``import jaxcable; solve(5, -2, 8, steel)``, no compilation cache)
  against numba's import + JIT + first call of the chapter's Algorithm 1 loop
  (``_peers.algorithm1_numba``; skipped without numba);
* the same first solve with JAX's persistent compilation cache warm
  (``jaxcable.enable_compilation_cache``), against the same anchor;
* a new array shape in a warm process (37 cables, which eager calls pad to the one small
  bucket of 256 lanes, and 1,000 cables, a bucket of its own), with no persistent cache
  (so no earlier run's program is loaded), against the same anchor;
* ``python -c "import jax.numpy"`` (what every first answer pays before jaxcable runs)
  against ``python -c "import numpy"``;
* ``jaxcable --help`` (``python -m jaxcable.cli --help``) against
  ``python -c "import numpy"``;
* a 1,000-row CSV through ``jaxcable solve`` (cache warm) against a MoorPy script
  looping over the same rows (skipped without MoorPy);
* rows/s of ``jaxcable solve`` on a big well-formed CSV (cache warm), with the peak
  resident memory for that file and for one a quarter of its size (flat memory: the
  two peaks are close).

Writes ``out/benchmarks/latency.md`` and ``latency.json`` (git-ignored; ``--out FOLDER``
elsewhere, ``--update-results`` the committed ``benchmarks/results/``).

    python benchmarks/latency.py                  # full run
    python benchmarks/latency.py --quick          # small sizes, a smoke test
    python benchmarks/latency.py --only-big       # only the big CSV's rows/s and memory
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _common import add_output_options, output_path  # noqa: E402
from _peers import available  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PY = sys.executable

_STEEL = "jaxcable.Cable(mu=0.079, E=100e9, A=1.2566e-5)"
_FIRST_SOLVE = (
    "import jax; jax.config.update('jax_enable_x64', True)\n"
    "import jaxcable\n{cache}"
    f"s = jaxcable.solve(5.0, -2.0, 8.0, {_STEEL}); float(s.Fx)\n"
)
_NEW_SHAPE = (
    _FIRST_SOLVE + "import time, numpy as np\n"
    "x = np.linspace(4.0, 6.0, {n})\n"
    "t = time.perf_counter()\n"
    f"s = jaxcable.solve(x, -2.0, 8.0, {_STEEL}); s.Fx.block_until_ready()\n"
    "print(time.perf_counter() - t)\n"
)
_NUMBA = (
    "import sys; sys.path.insert(0, {here!r})\n"
    "import numpy as np\n"
    "from _peers import algorithm1_numba\n"
    "f = algorithm1_numba()\n"
    "a = lambda v: np.array([v])\n"
    "f(a(5.0), a(-2.0), a(8.0), a(0.079 * 9.81), a(100e9 * 1.2566e-5))\n"
)
_MOORPY = (
    "import sys; sys.path.insert(0, {here!r})\n"
    "import numpy as np\n"
    "from _peers import moorpy_batch\n"
    "d = np.loadtxt({path!r}, delimiter=',', skiprows=1, ndmin=2)\n"
    "moorpy_batch(d[:, 0], d[:, 1], d[:, 2], np.full(len(d), 0.079 * 9.81),\n"
    "             np.full(len(d), 100e9 * 1.2566e-5))\n"
)


def run(argv, env=None, ok=(0,)) -> tuple[float, str]:
    """Run ``argv`` to its end: (wall seconds, stdout); an exit code not in ``ok`` raises."""
    start = time.perf_counter()
    proc = subprocess.run(argv, env=env, capture_output=True, cwd=ROOT, stdin=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    if proc.returncode not in ok:
        raise RuntimeError(f"{argv[:4]} failed ({proc.returncode}): {proc.stderr.decode()[-2000:]}")
    return wall, proc.stdout.decode()


def run_peak(argv, env=None) -> tuple[float, float, str]:
    """Run ``argv`` to its end: (wall seconds, peak resident MiB of that process, stderr)."""
    start = time.perf_counter()
    with open(os.devnull, "wb") as sink:
        proc = subprocess.Popen(argv, env=env, stdout=sink, stderr=subprocess.PIPE, cwd=ROOT)
        err = proc.stderr.read()
        _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - start
    if proc.returncode not in (0, 1):
        raise RuntimeError(f"{argv[:4]} failed ({proc.returncode}): {err.decode()[-2000:]}")
    return wall, usage.ru_maxrss / 1024, err.decode()


def median(fn, repeats: int) -> float:
    return float(np.median([fn() for _ in range(repeats)]))


def write_csv(path: str, n: int, seed: int = 0) -> None:
    """``n`` well-formed rows of the chapter's set (x, z, L) as shortest-repr text."""
    sys.path.insert(0, ROOT)
    from jaxcable.testsets import paper_set

    s = paper_set(n, seed=seed)
    with open(path, "w") as f:
        f.write("x,z,L\n")
        for lo in range(0, n, 100_000):
            hi = min(lo + 100_000, n)
            rows = zip(s.x[lo:hi].tolist(), s.z[lo:hi].tolist(), s.L[lo:hi].tolist(), strict=True)
            f.write("".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in rows))


def main(argv=None) -> str:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="small sizes, one repeat")
    p.add_argument("--repeats", type=int, default=3, help="runs per timing (median)")
    p.add_argument("--rows", type=int, default=1_000_000, help="rows of the big CSV")
    p.add_argument("--skip", default="", help="comma-separated: numba,moorpy,big")
    p.add_argument("--only-big", action="store_true", help="only the rows/s of the big CSV")
    add_output_options(p, "latency.md", folder=True)
    args = p.parse_args(argv)
    skip = set(filter(None, args.skip.split(",")))
    repeats = 1 if args.quick else args.repeats
    rows_big = min(args.rows, 20_000) if args.quick else args.rows
    rows_small = 100 if args.quick else 1000
    folder = output_path(args, "latency.md", folder=True)
    os.makedirs(folder, exist_ok=True)

    work = tempfile.mkdtemp(prefix="jaxcable-latency-")
    cache = os.path.join(work, "cache")
    base = {k: v for k, v in os.environ.items() if not k.startswith("JAX_COMPILATION_CACHE")}
    base["JAX_PLATFORMS"] = base.get("JAX_PLATFORMS", "cpu")
    cold_env = dict(base, JAX_ENABLE_COMPILATION_CACHE="false")
    cli_env = dict(base, JAXCABLE_CACHE_DIR=cache)
    enable = (
        "from jaxcable._cache import enable_compilation_cache\n"
        f"enable_compilation_cache({cache!r})\n"
    )
    rows = []  # (what, seconds, anchor, anchor seconds)
    steel = ["--mu", "0.079", "--E", "100e9", "--A", "1.2566e-5", "-q"]

    if args.only_big:
        skip |= {"numba", "moorpy", "small"}
    numba = None
    if "numba" not in skip and available("numba"):
        numba = median(lambda: run([PY, "-c", _NUMBA.format(here=HERE)])[0], repeats)
    anchor = "numba: import + JIT + first call"

    if "small" not in skip:
        cold = median(lambda: run([PY, "-c", _FIRST_SOLVE.format(cache="")], cold_env)[0], repeats)
        rows.append(("cold first solve, new interpreter", cold, anchor, numba))
        run([PY, "-c", _FIRST_SOLVE.format(cache=enable)], base)  # fills the cache
        warm = median(lambda: run([PY, "-c", _FIRST_SOLVE.format(cache=enable)], base)[0], repeats)
        rows.append(("first solve, persistent cache warm", warm, anchor, numba))
        for n, what in (
            (37, "a new shape (37 cables)"),
            (1000, "a new shape above 256 (1,000 cables)"),
        ):
            # No persistent cache: the new shape's program is not on disk from an earlier run.
            code = _NEW_SHAPE.format(cache="", n=n)
            shape = median(
                lambda code=code: float(run([PY, "-c", code], cold_env)[1].split()[-1]), repeats
            )
            rows.append((f"{what}, warm process, no cache", shape, anchor, numba))

        numpy_import = median(lambda: run([PY, "-c", "import numpy"], base)[0], repeats)
        jax_import = median(lambda: run([PY, "-c", "import jax.numpy"], base)[0], repeats)
        rows.append(
            ('python -c "import jax.numpy"', jax_import, 'python -c "import numpy"', numpy_import)
        )
        helptime = median(lambda: run([PY, "-m", "jaxcable.cli", "--help"], base)[0], repeats)
        rows.append(("jaxcable --help", helptime, 'python -c "import numpy"', numpy_import))

        small = os.path.join(work, "small.csv")
        write_csv(small, rows_small, seed=1)
        cli = [PY, "-m", "jaxcable.cli", "solve", "-i", small, *steel]
        run(cli, cli_env, ok=(0, 1))  # fills the CLI's cache
        csv_time = median(lambda: run(cli, cli_env, ok=(0, 1))[0], repeats)
        moorpy = None
        if "moorpy" not in skip and available("moorpy"):
            moorpy_env = dict(base, PYTHONBREAKPOINT="0")
            code = _MOORPY.format(here=HERE, path=small)
            moorpy = median(lambda: run([PY, "-c", code], moorpy_env)[0], repeats)
        rows.append(
            (f"{rows_small:,}-row CSV through the CLI, cache warm", csv_time, "MoorPy loop", moorpy)
        )

    big = {}
    if "big" not in skip:
        for n in (rows_big // 4, rows_big):
            path = os.path.join(work, f"big{n}.csv")
            write_csv(path, n, seed=2)
            command = [PY, "-m", "jaxcable.cli", "solve", "-i", path, *steel[:-1], "-o", os.devnull]
            run_peak(command, cli_env)  # compiles the widths of this file
            wall, rss, err = run_peak(command, cli_env)
            rate = float(err.split("s, ")[1].split(" rows/s")[0].replace(",", ""))
            big[n] = {"wall_s": wall, "rows_per_s_wall": n / wall, "rows_per_s": rate, "rss": rss}
            os.unlink(path)

    lines = [
        "# Time to the first answer (fresh processes)",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}; medians of {repeats} runs. Command: "
        f"`python benchmarks/latency.py {' '.join(argv if argv is not None else sys.argv[1:])}`.",
        "",
    ]
    if rows:
        lines += [
            "| what | jaxcable (s) | anchor | anchor (s) | ratio |",
            "| --- | ---: | --- | ---: | ---: |",
        ]
    for what, t, name, a in rows:
        ratio = "" if a is None else f"{t / a:.2f}x"
        anchor_s = "skipped" if a is None else f"{a:.2f}"
        lines.append(f"| {what} | {t:.2f} | {name} | {anchor_s} | {ratio} |")
    if big:
        lines += [
            "",
            "| rows (well-formed CSV, cache warm) | wall (s) | rows/s (wall) "
            "| rows/s (solve + I/O, the CLI's count) | peak memory (MiB) |",
            "| ---: | ---: | ---: | ---: | ---: |",
        ]
        for n, b in big.items():
            lines.append(
                f"| {n:,} | {b['wall_s']:.2f} | {b['rows_per_s_wall']:,.0f} "
                f"| {b['rows_per_s']:,.0f} | {b['rss']:.0f} |"
            )
    text = "\n".join(lines) + "\n"
    with open(os.path.join(folder, "latency.md"), "w") as f:
        f.write(text)
    record = {
        "rows": [
            {"what": w, "seconds": t, "anchor": n, "anchor_seconds": a} for w, t, n, a in rows
        ],
        "big_csv": {str(k): v for k, v in big.items()},
        "quick": args.quick,
        "repeats": repeats,
    }
    with open(os.path.join(folder, "latency.json"), "w") as f:
        json.dump(record, f, indent=2)
    print(text, end="")
    return text


if __name__ == "__main__":
    main()
