"""Compile time per program: what a user pays before the first answer of each new shape.

For each program (``jaxcable.solve`` on a scalar, on 8 cables, on arrays of several sizes,
in float32, its Jacobian, ``cable_state`` and ``length_for_tension``), the CPU seconds of
tracing + lowering and of XLA's compilation, and the size of the optimised program
(instructions and fusions, a proxy for what LLVM compiles). The persistent compilation
cache is off, so every program is compiled here. Then eager calls (no ``jit`` of the
caller's: the scalar and 37 cables, both padded to the one small bucket of 256, 1,000
cables, padded to 1,024, the building robot's ``cdpr.inverse_kinetostatics`` at one pose and
a tilted pulley's ``cdpr.pulley_geometry``), the CPU seconds of their first call,
compilation included; and for the functions built on ``solve``, the first eager call and
what a call on a new array length then costs (CPU seconds and programs compiled). CPU seconds
(``time.process_time``) rather than wall time, so that other load on the machine matters
less; the anchor timed in the same run is ``jnp.sin`` on one array (the smallest program
XLA compiles).

    python benchmarks/compile.py
    python benchmarks/compile.py --quick --repeats 3   # medians of 3 compilations each

Writes ``out/benchmarks/compile.md`` (git-ignored; ``--out FILE`` elsewhere,
``--update-results`` the committed ``benchmarks/results/compile.md``).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import _common  # noqa: E402


def _programs(quick: bool):
    import jax
    import jax.numpy as jnp

    import jaxcable as jc

    steel = jc.Cable(mu=0.079, E=100e9, A=1.2566e-5)

    def sized(n, dtype=jnp.float64):
        return (jnp.linspace(4.0, 6.0, n, dtype=dtype),)

    def forces(x):
        sol = jc.solve(x, -2.0, 8.0, steel)
        return sol.Fx, sol.Fz, sol.status

    def _fxfz(sol):
        return sol.Fx, sol.Fz

    programs = {
        "solve, scalar": (forces, (jnp.float64(5.0),)),
        "solve, 8 cables (a robot)": (forces, sized(8)),
        "solve, 37 cables": (forces, sized(37)),
        "solve, 1,000 cables": (forces, sized(1000)),
    }
    if not quick:
        programs |= {
            "solve, 100,000 cables (chunked)": (forces, sized(100_000)),
            "solve, 1,000 cables, float32": (forces, sized(1000, jnp.float32)),
            "jacobian of (Fx, Fz) in (x, z, L), scalar": (
                jax.jacfwd(lambda v: jnp.stack(_fxfz(jc.solve(v[0], v[1], v[2], steel)))),
                (jnp.array([5.0, -2.0, 8.0]),),
            ),
            "cable_state, scalar": (
                lambda x: jc.cable_state(x, -2.0, 8.0, steel).T_max,
                (jnp.float64(5.0),),
            ),
            "length_for_tension, scalar": (
                lambda T: jc.length_for_tension(5.0, -2.0, T, steel),
                (jnp.float64(30.0),),
            ),
        }
    return programs


def _eager_calls():
    """First eager calls, each a thunk that blocks on its answer."""
    import numpy as np

    import jaxcable as jc
    from jaxcable import cdpr

    steel = jc.Cable(mu=0.079, E=100e9, A=1.2566e-5)

    def fx(x):
        return lambda: jc.solve(x, -2.0, 8.0, steel).Fx.block_until_ready()

    robot = cdpr.examples.building_robot()
    pose = np.array([2.0, 1.0, 8.0, 0.02, -0.01, 0.03])
    wire = jc.Cable(mu=0.25, E=100e9, A=2.5e-5)
    A, B, L = np.array([[0.0, 0.0, 20.0]]), np.array([[20.0, 0.0, 8.0]]), np.array([23.45])
    tilted = cdpr.Pulleys(radius=np.array([0.1]), axis=np.array([[0.0, 0.6, 0.8]]))

    def inverse():
        cdpr.inverse_kinetostatics(robot, pose, 200.0, 5000.0).lengths.block_until_ready()

    def pulley():
        cdpr.pulley_geometry(A, B, L, wire, tilted).wrap.block_until_ready()

    chain = jc.Cable(mu=100.0, E=1e9, A=1e-2)

    def seabed(x):
        return lambda: jc.solve(x, 40.0, 100.0, chain, seabed=jc.Seabed()).Fx.block_until_ready()

    def length():
        jc.length_for_tension(5.0, -2.0, 300.0, steel).block_until_ready()

    def catenary():
        jc.moorpy.catenary(400.0, 200.0, 500.0, 1e9, 500.0, CB=0.3)[0].block_until_ready()

    return {
        "solve, scalar (bucket of 256)": fx(5.0),
        "solve, 37 cables (bucket of 256)": fx(np.linspace(4.0, 6.0, 37)),
        "solve, 1,000 cables (bucket of 1,024)": fx(np.linspace(4.0, 6.0, 1000)),
        "cdpr.inverse_kinetostatics, building robot, one pose": inverse,
        "cdpr.pulley_geometry, one cable, tilted axis": pulley,
        "solve with a seabed, one line": seabed(80.0),
        "solve with a seabed, 37 lines (bucket of 256)": seabed(np.linspace(70.0, 90.0, 37)),
        "length_for_tension, one end": length,
        "moorpy.catenary, one line": catenary,
    }


def _new_lengths():
    """Eager calls of ``n`` cables of the functions built on ``solve``, ``n -> thunk``."""
    import numpy as np

    import jaxcable as jc

    steel = jc.Cable(mu=0.079, E=100e9, A=1.2566e-5)
    chain = jc.Cable(mu=100.0, E=1e9, A=1e-2)
    sea = jc.Seabed(friction=0.5)

    def x(n):
        return np.linspace(4.0, 6.0, n)

    def points(n):
        return np.stack([x(n), np.zeros(n), np.full(n, -2.0)], axis=-1)

    calls = {
        "solve": lambda n: jc.solve(x(n), -2.0, 8.0, steel).Fx,
        "cable_state": lambda n: jc.cable_state(x(n), -2.0, 8.0, steel).T_max,
        "stiffness": lambda n: jc.stiffness(x(n), -2.0, 8.0, steel),
        "cable_forces_3d": lambda n: jc.cable_forces_3d(points(n), np.zeros(3), 8.0, steel)[0],
        "stiffness_3d": lambda n: jc.stiffness_3d(points(n), np.zeros(3), 8.0, steel),
        "min_tension": lambda n: jc.min_tension(x(n), -2.0, steel)[0],
        "length_for_tension": lambda n: jc.length_for_tension(x(n), -2.0, 30.0, steel),
        "solve with a seabed": lambda n: jc.solve(16 * x(n), 40.0, 100.0, chain, seabed=sea).Fx,
        "stiffness with a seabed": lambda n: jc.stiffness(
            16 * x(n), 40.0, 100.0, chain, seabed=sea
        ),
        "cable_state with a seabed": lambda n: (
            jc.cable_state(16 * x(n), 40.0, 100.0, chain, seabed=sea).T_max
        ),
    }
    return {name: (lambda n, f=f: f(n).block_until_ready()) for name, f in calls.items()}


#: Backend compilations seen since ``_new_length`` last started counting (None: not counting).
_COMPILED: list | None = None


def _count(event, duration, **kwargs):
    if _COMPILED is not None and event.endswith("backend_compile_duration"):
        _COMPILED.append(duration)


def _new_length(call) -> tuple[float, float, int]:
    """CPU seconds of ``call(3)`` with nothing compiled, then the CPU seconds and the
    programs compiled of ``call(5)`` (``_count`` registered as a listener of JAX's compile
    events)."""
    global _COMPILED
    import jax

    jax.clear_caches()
    c0 = time.process_time()
    call(3)
    first = time.process_time() - c0
    _COMPILED = []
    try:
        c0 = time.process_time()
        call(5)
        return first, time.process_time() - c0, len(_COMPILED)
    finally:
        _COMPILED = None


def _first_call(thunk, repeats=1):
    import jax

    times = []
    for _ in range(repeats):
        jax.clear_caches()  # compiled again each time
        c0 = time.process_time()
        thunk()
        times.append(time.process_time() - c0)
    return sorted(times)[len(times) // 2]


def _measure(fn, args, repeats=1):
    runs = sorted((_measure_once(fn, args) for _ in range(repeats)), key=lambda r: r[0] + r[1])
    return runs[len(runs) // 2]


def _measure_once(fn, args):
    import jax

    jax.clear_caches()  # compiled again each time
    c0 = time.process_time()
    lowered = jax.jit(fn).lower(*args)
    c1 = time.process_time()
    compiled = lowered.compile()
    c2 = time.process_time()
    text = compiled.as_text() or ""
    instructions = sum(1 for line in text.splitlines() if " = " in line)
    fusions = text.count("\nfused_computation") + text.count("\n%fused_computation")
    return c1 - c0, c2 - c1, instructions, fusions


def main(argv=None) -> str:
    p = argparse.ArgumentParser(description="Compile time per program (CPU seconds)")
    p.add_argument("--quick", action="store_true", help="four programs only")
    p.add_argument("--repeats", type=int, default=1, help="compilations per program (median)")
    _common.add_output_options(p, "compile.md")
    a = p.parse_args(argv)
    os.environ.pop("JAX_COMPILATION_CACHE_DIR", None)
    import jax

    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_enable_compilation_cache", False)
    import jax.numpy as jnp

    anchor = _measure(jnp.sin, (jnp.ones(1000),))
    rows = []
    for name, (fn, args) in _programs(a.quick).items():
        lower, comp, instructions, fusions = _measure(fn, args, a.repeats)
        rows.append((name, lower, comp, instructions, fusions))
        print(f"{name}: lower {lower:.2f} CPU-s, compile {comp:.2f} CPU-s", flush=True)
    first = []
    for name, thunk in _eager_calls().items():
        first.append((name, _first_call(thunk, a.repeats)))
        print(f"eager {name}: first call {first[-1][1]:.2f} CPU-s", flush=True)
    from jax import monitoring

    monitoring.register_event_duration_secs_listener(_count)
    lengths = []
    for name, call in _new_lengths().items():
        lengths.append((name, _new_length(call)))
        first_call, seconds, programs = lengths[-1][1]
        print(f"{name}: first {first_call:.2f} CPU-s, new length {seconds:.2f} ({programs})")
    lines = [
        "# Compile time per program",
        "",
        f"`python benchmarks/compile.py{' --quick' if a.quick else ''}"
        f"{f' --repeats {a.repeats}' if a.repeats > 1 else ''}` on "
        f"{platform.processor() or platform.machine()}, JAX {jax.__version__}, "
        f"{jax.default_backend()} backend. CPU seconds; the anchor, `jnp.sin` on 1,000 "
        f"numbers, compiled in {anchor[0] + anchor[1]:.2f} CPU-s in the same run"
        f"{f'; medians of {a.repeats} compilations' if a.repeats > 1 else ''}.",
        "",
        "| program | trace + lower (CPU-s) | XLA compile (CPU-s) | total / anchor "
        "| instructions | fusions |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, lower, comp, instructions, fusions in rows:
        ratio = (lower + comp) / (anchor[0] + anchor[1])
        lines.append(
            f"| {name} | {lower:.2f} | {comp:.2f} | {ratio:.0f}x | {instructions} | {fusions} |"
        )
    lines += [
        "",
        "Eager calls (`jaxcable.solve` on NumPy input, padded to a size bucket; two robot "
        "functions, whose Newton loops compile once per shape; the mooring solve, "
        "`length_for_tension` and the MoorPy drop-in, whose scalar calls run a scalar "
        "program): the first call's CPU seconds, tracing and compilation included.",
        "",
        "| eager call | first call (CPU-s) | / anchor |",
        "| --- | ---: | ---: |",
    ]
    for name, seconds in first:
        lines.append(f"| {name} | {seconds:.2f} | {seconds / (anchor[0] + anchor[1]):.0f}x |")
    lines += [
        "",
        "The functions built on `solve`, eager calls (NumPy input): the CPU seconds of a "
        "first call on 3 cables (with nothing compiled), then of a call on 5 cables (a new "
        "array length) and the programs that second call compiled.",
        "",
        "| eager call | first call, 3 cables (CPU-s) | then 5 cables (CPU-s) | programs compiled |",
        "| --- | ---: | ---: | ---: |",
    ]
    for name, (first_call, seconds, programs) in lengths:
        lines.append(f"| {name} | {first_call:.2f} | {seconds:.2f} | {programs} |")
    text = "\n".join(lines) + "\n"
    path = _common.output_path(a, "compile.md")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        f.write(text)
    print(text)
    return text


if __name__ == "__main__":
    main()
