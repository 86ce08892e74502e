"""Timing helpers shared by the benchmark scripts.

Methodology: every timed function is jitted and warmed up (compilation excluded), each call
ends with ``block_until_ready``, and the figure reported is the median of ``repeats`` runs.
"One core" means the process is pinned to CPU 0 (``os.sched_setaffinity``, the same as
``taskset -c 0``) before JAX or numba start their thread pools, with XLA's Eigen thread pool
off (``XLA_FLAGS=--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1``) and
``NUMBA_NUM_THREADS=1``. :func:`setup` must therefore run before ``import jax``.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Callable

ONE_CORE_XLA = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
#: XLA's CPU code uses 256-bit vectors by default; on AVX-512 machines this asks for 512.
WIDE_VECTORS_XLA = "--xla_cpu_prefer_vector_width=512"


def has_avx512() -> bool:
    """True if this CPU has AVX-512F (from /proc/cpuinfo; False where that is unreadable)."""
    try:
        with open("/proc/cpuinfo") as fh:
            return any(line.startswith("flags") and " avx512f" in line for line in fh)
    except OSError:
        return False


def setup(one_core: bool = True, x64: bool = True, devices: int | None = None) -> None:
    """Pin the process and configure XLA before JAX is imported; then enable x64."""
    flags = os.environ.get("XLA_FLAGS", "")
    if one_core:
        if hasattr(os, "sched_setaffinity"):
            os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
        # Added once: a child of a pinned process inherits them, and JAX's cache key hashes
        # the flags as listed, so a repeated flag would make every program a cache miss.
        flags += "".join(f" {f}" for f in ONE_CORE_XLA.split() if f not in flags.split())
        os.environ["NUMBA_NUM_THREADS"] = "1"
        os.environ.setdefault("OMP_NUM_THREADS", "1")
    if devices:
        flags += f" --xla_force_host_platform_device_count={devices}"
    os.environ["XLA_FLAGS"] = flags.strip()
    if devices:
        os.environ.setdefault("JAX_PLATFORMS", "cpu")  # forced host devices are CPU devices
    os.environ.setdefault("PYTHONBREAKPOINT", "0")  # MoorPy calls breakpoint() on failures
    import jax

    jax.config.update("jax_enable_x64", x64)


def block(tree):
    """``block_until_ready`` on every array leaf of a pytree (NumPy leaves pass through)."""
    import jax

    return jax.block_until_ready(tree)


def median_time(fn: Callable[[], object], repeats: int = 5, warmup: int = 3) -> float:
    """Median wall time in seconds of ``fn()`` (blocked until ready) over ``repeats`` runs."""
    for _ in range(warmup):
        block(fn())
    times = []
    for _ in range(max(1, repeats)):
        start = time.perf_counter()
        block(fn())
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def interleaved_medians(
    fns: dict[str, Callable[[], object]], rounds: int, per_round: int = 3
) -> dict[str, float]:
    """Median wall time in seconds of each ``fn()`` over ``rounds`` rounds that call every
    function in turn, so that a machine whose speed drifts during the run slows all of them
    alike and their ratios stay meaningful. In each round a function is called once untimed
    and then timed ``per_round`` times: each is measured warm, as a loop calling only it
    would run (the first call after another method's is up to 20 % slower here, its data
    and code evicted from the caches)."""
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(max(1, rounds)):
        for name, fn in fns.items():
            block(fn())
            for _ in range(per_round):
                start = time.perf_counter()
                block(fn())
                times[name].append(time.perf_counter() - start)
    return {name: statistics.median(t) for name, t in times.items()}


def per_call_times(fn: Callable[[int], object], n: int, warmup: int = 3) -> list[float]:
    """Wall time in seconds of each call ``fn(i)``, i = 0..n-1 (blocked), after warm-up."""
    for i in range(min(warmup, n)):
        block(fn(i))
    out = []
    for i in range(n):
        start = time.perf_counter()
        block(fn(i))
        out.append(time.perf_counter() - start)
    return out


def machine() -> str:
    """One line naming the CPU, the cores this process may use, and the JAX backend."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import jax

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return (
        f"{cpu}; {cores} core(s) used of {os.cpu_count()}; JAX {jax.__version__} "
        f"on {jax.devices()[0].platform} x{len(jax.devices())}; Python {platform.python_version()}"
    )


def fmt_time(seconds: float) -> str:
    """A time per item with a unit that keeps 3 significant digits."""
    if seconds != seconds:
        return "n/a"
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6), ("ns", 1e-9)):
        if seconds >= scale:
            return f"{seconds / scale:.3g} {unit}"
    return f"{seconds / 1e-9:.3g} ns"


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A GitHub Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def emit(text: str, out: str | None) -> str:
    """Print a report and, if ``out`` is given, write it there (creating the folder)."""
    print(text)
    if out:
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        with open(out, "w") as fh:
            fh.write(text)
    return text
