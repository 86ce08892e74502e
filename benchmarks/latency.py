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

The timings run in rounds, each round running every one of them once in turn (anchors
included), and each row is the median over the rounds, so that a change in the machine's
load reaches a timing and its anchor alike.

Writes ``out/benchmarks/latency.md`` and ``latency.json`` (git-ignored; ``--out FOLDER``
elsewhere, ``--update-results`` the committed ``benchmarks/results/``).

    python benchmarks/latency.py                  # full run
    python benchmarks/latency.py --quick          # a smoke test (small sizes, fewer rows)
    python benchmarks/latency.py --only-big       # only the big CSV's rows/s and memory
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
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


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run(argv, env=None, ok=(0,)) -> tuple[float, str, float]:
    """Run ``argv`` to its end: (wall seconds, stdout, CPU seconds of the process); an exit
    code not in ``ok`` raises."""
    cpu = _children_cpu()
    start = time.perf_counter()
    proc = subprocess.run(argv, env=env, capture_output=True, cwd=ROOT, stdin=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    cpu = _children_cpu() - cpu
    if proc.returncode not in ok:
        raise RuntimeError(f"{argv[:4]} failed ({proc.returncode}): {proc.stderr.decode()[-2000:]}")
    return wall, proc.stdout.decode(), cpu


def _cpu_median(results) -> float | None:
    cpu = [r[2] for r in results]
    return None if None in cpu else float(np.median(cpu))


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
    p.add_argument(
        "--quick",
        action="store_true",
        help="a smoke test: small sizes, one repeat, no cold or new-shape rows, one big file",
    )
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
    anchor = "numba: import + JIT + first call"
    # Every timing below is one job; the jobs run in rounds (each round runs every job once,
    # in turn), so that a change of the machine's load reaches the anchors and the timings
    # alike. Each row is the median over the rounds.
    jobs = {}
    if "numba" not in skip and available("numba"):
        jobs["numba"] = lambda: run([PY, "-c", _NUMBA.format(here=HERE)])
    if "small" not in skip:
        if not args.quick:
            jobs["cold"] = lambda: run([PY, "-c", _FIRST_SOLVE.format(cache="")], cold_env)
        run([PY, "-c", _FIRST_SOLVE.format(cache=enable)], base)  # fills the cache
        jobs["warm"] = lambda: run([PY, "-c", _FIRST_SOLVE.format(cache=enable)], base)
        for n in () if args.quick else (37, 1000):
            # No persistent cache: the new shape's program is not on disk from an earlier run.
            code = _NEW_SHAPE.format(cache="", n=n)
            jobs[f"shape{n}"] = lambda code=code: (
                float(run([PY, "-c", code], cold_env)[1].split()[-1]),
                None,
                None,
            )
        jobs["numpy"] = lambda: run([PY, "-c", "import numpy"], base)
        jobs["jax"] = lambda: run([PY, "-c", "import jax.numpy"], base)
        jobs["help"] = lambda: run([PY, "-m", "jaxcable.cli", "--help"], base)
        small = os.path.join(work, "small.csv")
        write_csv(small, rows_small, seed=1)
        cli = [PY, "-m", "jaxcable.cli", "solve", "-i", small, *steel]
        run(cli, cli_env, ok=(0, 1))  # fills the CLI's cache
        jobs["csv"] = lambda: run(cli, cli_env, ok=(0, 1))
        if "moorpy" not in skip and available("moorpy"):
            moorpy_env = dict(base, PYTHONBREAKPOINT="0")
            code = _MOORPY.format(here=HERE, path=small)
            jobs["moorpy"] = lambda: run([PY, "-c", code], moorpy_env)
    times = {name: [] for name in jobs}
    for _ in range(repeats):
        for name, job in jobs.items():
            times[name].append(job())
    # Medians of the wall times and of the CPU times (user + system of the process, less
    # sensitive to the other load of a shared machine); None where a job was skipped.
    t = {name: (float(np.median([r[0] for r in v])), _cpu_median(v)) for name, v in times.items()}
    none = (None, None)

    def row(what, job, name, anchor_job):
        rows.append((what, *t[job], name, *t.get(anchor_job, none)))

    if "small" not in skip:
        if not args.quick:
            row("cold first solve, new interpreter", "cold", anchor, "numba")
        row("first solve, persistent cache warm", "warm", anchor, "numba")
        if not args.quick:
            row("a new shape (37 cables), warm process, no cache", "shape37", anchor, "numba")
            row(
                "a new shape above 256 (1,000 cables), warm process, no cache",
                "shape1000",
                anchor,
                "numba",
            )
        numpy_name = 'python -c "import numpy"'
        row('python -c "import jax.numpy"', "jax", numpy_name, "numpy")
        row("jaxcable --help", "help", numpy_name, "numpy")
        row(f"{rows_small:,}-row CSV through the CLI, cache warm", "csv", "MoorPy loop", "moorpy")

    big = {}
    if "big" not in skip:
        for n in (rows_big,) if args.quick else (rows_big // 4, rows_big):
            path = os.path.join(work, f"big{n}.csv")
            write_csv(path, n, seed=2)
            command = [PY, "-m", "jaxcable.cli", "solve", "-i", path, *steel[:-1], "-o", os.devnull]
            if not args.quick:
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
            "| what | jaxcable (s) | anchor | anchor (s) | ratio | CPU ratio |",
            "| --- | ---: | --- | ---: | ---: | ---: |",
        ]
    for what, wall, cpu, name, a, a_cpu in rows:
        ratio = "" if a is None else f"{wall / a:.2f}x"
        cpu_ratio = "" if cpu is None or a_cpu is None else f"{cpu / a_cpu:.2f}x"
        anchor_s = "skipped" if a is None else f"{a:.2f}"
        lines.append(f"| {what} | {wall:.2f} | {name} | {anchor_s} | {ratio} | {cpu_ratio} |")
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
            {
                "what": w,
                "seconds": t,
                "cpu_seconds": c,
                "anchor": n,
                "anchor_seconds": a,
                "anchor_cpu_seconds": a_c,
            }
            for w, t, c, n, a, a_c in rows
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
