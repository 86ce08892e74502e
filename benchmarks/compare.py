"""Side by side: jaxcable against what users would otherwise write, on the same inputs.

For the chapter's set and a hard-regime set: time per cable, max and median relative error
of (Fx, Fz) against a 50-digit mpmath solve of eq. (15.1) (on a subsample), and wrong
answers (error > 1e-6 or NaN). Ratios are to batched ``jaxcable.solve`` in float64.
Peers: Algorithm 1 (Sect. 15.5) in pure Python and compiled by numba, ``scipy.optimize.fsolve``
on (15.1), MoorPy's catenary. Also the cost of ``value_and_grad`` over the batch, of the
2x2 stiffness per cable, and the latency of one jitted call for a robot's 8 cables.

    python benchmarks/compare.py --n 10000            # one core (default), a few minutes
    python benchmarks/compare.py --n 50 --quick       # smoke test
    python benchmarks/compare.py --head-to-head-only  # only the ratio to numba, as JSON

Writes ``out/benchmarks/compare.md`` (git-ignored; ``--out FILE`` elsewhere,
``--update-results`` the committed ``benchmarks/results/compare.md``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import _common  # noqa: E402
import _timing  # noqa: E402


def _parse(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=10_000, help="cables per set")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeats", type=int, default=7, help="timing repeats (median)")
    p.add_argument("--rounds", type=int, default=31, help="rounds of the head-to-head timing")
    p.add_argument("--n-ref", type=int, default=300, help="cables per set checked vs mpmath")
    p.add_argument("--n-slow", type=int, default=200, help="cables per set for MoorPy/fsolve")
    p.add_argument("--n-python", type=int, default=2000, help="cables for pure Python")
    p.add_argument("--n-single", type=int, default=1000, help="single-cable jitted calls")
    p.add_argument("--quick", action="store_true", help="tiny sizes, one repeat (smoke test)")
    p.add_argument("--all-cores", action="store_true", help="do not pin to one core")
    p.add_argument("--skip", default="", help="comma list of peers to skip: numba,moorpy,fsolve")
    _common.add_output_options(p, "compare.md")
    # Parts measured in a process of their own (JAX's CPU dispatch mode and XLA's flags are
    # fixed when its backend starts); they print JSON and write no file.
    p.add_argument("--latency-only", action="store_true", help="only the 8-cable latencies")
    p.add_argument("--seabed-only", action="store_true", help="only the seabed set (MoorPy)")
    p.add_argument("--synchronous", action="store_true", help="synchronous CPU dispatch")
    p.add_argument(
        "--head-to-head-only", action="store_true", help="only the alternated timing vs numba"
    )
    a = p.parse_args(argv)
    if a.quick:
        a.repeats = a.rounds = 1
        a.n_ref, a.n_slow, a.n_python, a.n_single = (
            min(v, a.n, 10) for v in (a.n_ref, a.n_slow, a.n_python, a.n_single)
        )
    a.n_ref = min(a.n_ref, a.n)
    a.n_slow = min(a.n_slow, a.n)
    a.n_python = min(a.n_python, a.n)
    a.n_single = min(a.n_single, a.n)
    return a


def _jax_methods(s, args):
    """jaxcable timings and answers on set ``s``: dict name -> (seconds per cable, Fx, Fz, m)
    with ``m`` the number of leading cables the answers cover."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    import jaxcable as jc

    out = {}
    n = len(s)

    def arrays(dtype):
        geo = [jnp.asarray(a, dtype) for a in (s.x, s.z, s.L)]
        cab = jc.Cable(*(jnp.asarray(a, dtype) for a in (s.mu, s.E, s.A, s.g)))
        return geo, cab

    solve = jax.jit(jc.solve)
    for dtype, name in ((jnp.float64, "float64"), (jnp.float32, "float32")):
        geo, cab = arrays(dtype)
        t = _timing.median_time(lambda geo=geo, cab=cab: solve(*geo, cab), args.repeats)
        sol = solve(*geo, cab)
        out[f"jaxcable.solve, batched, {name}"] = (t / n, np.asarray(sol.Fx), np.asarray(sol.Fz), n)

    t = _timing.median_time(lambda: jc.solve_batched(s.x, s.z, s.L, s.cable), args.repeats)
    sol = jc.solve_batched(s.x, s.z, s.L, s.cable)
    out["jaxcable.solve_batched (host in/out), float64"] = (t / n, sol.Fx, sol.Fz, n)

    m = args.n_single
    one = [
        tuple(float(getattr(s, k)[i]) for k in ("x", "z", "L", "mu", "E", "A", "g"))
        for i in range(m)
    ]
    answers = []

    def call(i):
        x, z, L, mu, E, A, g = one[i]
        r = solve(x, z, L, jc.Cable(mu, E, A, g))
        answers.append(r)
        return r

    times = _timing.per_call_times(call, m)
    answers = answers[-m:]
    out["jaxcable.solve, one jitted call per cable, float64"] = (
        float(np.median(times)),
        np.array([float(r.Fx) for r in answers]),
        np.array([float(r.Fz) for r in answers]),
        m,
    )

    # Derivatives over the batch (float64), timed against the forward solve.
    geo, cab = arrays(jnp.float64)
    vg, stiff = _derivatives()
    t = _timing.median_time(lambda: vg(*geo, cab), args.repeats)
    out["jax.value_and_grad of a scalar loss over the batch"] = (t / n, None, None, 0)
    xz = jnp.stack(geo[:2], axis=1)
    mat = (cab.mu, cab.E, cab.A, cab.g)
    t = _timing.median_time(lambda: stiff(xz, geo[2], *mat), args.repeats)
    out["2x2 stiffness d(Fx,Fz)/d(x,z) per cable (vmap of jacfwd)"] = (t / n, None, None, 0)
    return out


_DERIVATIVES = []


def _derivatives():
    """The jitted ``value_and_grad`` of a scalar loss over the batch (in x, z, L) and the
    per-cable 2x2 stiffness, built once: both sets of a run of the same size share them, so
    each is compiled once (the cable is an argument, not a constant)."""
    if not _DERIVATIVES:
        import jax
        import jax.numpy as jnp

        import jaxcable as jc

        def loss(x, z, L, cab):
            r = jc.solve(x, z, L, cab)
            return jnp.sum(jnp.hypot(r.Fx, r.Fz))

        def forces(xz, L, mu, E, A, g):
            r = jc.solve(xz[0], xz[1], L, jc.Cable(mu, E, A, g))
            return jnp.stack([r.Fx, r.Fz])

        vg = jax.jit(jax.value_and_grad(loss, argnums=(0, 1, 2)))
        _DERIVATIVES.extend([vg, jax.jit(jax.vmap(jax.jacfwd(forces)))])
    return tuple(_DERIVATIVES)


def _peer_methods(s, args):

    import _peers

    out = {}
    w, EA = s.mu * s.g, s.E * s.A
    skip = set(filter(None, args.skip.split(",")))

    def sub(m):
        return s.x[:m], s.z[:m], s.L[:m], w[:m], EA[:m]

    m = args.n_python
    _peers.algorithm1_python(*sub(1))  # warm-up (imports, caches)
    start = time.perf_counter()
    r = _peers.algorithm1_python(*sub(m))
    out["Algorithm 1, pure Python (math)"] = ((time.perf_counter() - start) / m, r[0], r[1], m)

    if "numba" not in skip and _peers.available("numba"):
        nb = _peers.algorithm1_numba()
        full = (s.x, s.z, s.L, w, EA)
        t = _timing.median_time(lambda: nb(*full), args.repeats)
        r = nb(*full)
        out["Algorithm 1, numba @njit scalar loop"] = (t / len(s), r[0], r[1], len(s))
        t = _timing.median_time(lambda: nb(*full, True), args.repeats)
        r = nb(*full, True)
        out["Algorithm 1 with Newton, numba @njit scalar loop"] = (t / len(s), r[0], r[1], len(s))

    m = args.n_slow
    if "fsolve" not in skip and _peers.available("scipy"):
        _peers.fsolve_batch(*sub(1))
        start = time.perf_counter()
        r = _peers.fsolve_batch(*sub(m))
        out["scipy.optimize.fsolve on (15.1), guess Fx = Fz = wL"] = (
            (time.perf_counter() - start) / m,
            r[0],
            r[1],
            m,
        )
    if "moorpy" not in skip and _peers.available("moorpy"):
        _peers.moorpy_batch(*sub(1))
        for tol in (1e-10, 1e-6):
            start = time.perf_counter()
            r = _peers.moorpy_batch(*sub(m), tol=tol)
            out[f"MoorPy catenary, Tol={tol:g}"] = (
                (time.perf_counter() - start) / m,
                r[0],
                r[1],
                m,
            )
    return out


def _jitted_solves(s):
    """Set ``s`` as device arrays ``(geo, cab)``, and jitted ``solve`` returning the whole
    ``Solution`` and only ``(Fx, Fz)``."""
    import jax
    import jax.numpy as jnp

    import jaxcable as jc

    geo = [jnp.asarray(a) for a in (s.x, s.z, s.L)]
    cab = jc.Cable(*(jnp.asarray(a) for a in (s.mu, s.E, s.A, s.g)))
    solve = jax.jit(jc.solve)
    forces = jax.jit(lambda *a: (lambda r: (r.Fx, r.Fz))(jc.solve(*a)))
    return geo, cab, solve, forces


def _realtime(args) -> dict[str, float]:
    """Median latencies (seconds) of one jitted solve of 8 cables returning the whole
    ``Solution`` or only ``(Fx, Fz)``, with the cable's 4 fields as inputs or fixed in the
    jitted function (a robot's material does not change between calls), and of trivial
    jitted calls: ``x + 1.0`` on one 8-vector, and the same work on solve's 7 input arrays
    returning 7 or 2 arrays (JAX's dispatch costs per array)."""
    import jax

    import jaxcable as jc

    s = jc.testsets.paper_set(8, args.seed)
    geo, cab, solve, forces = _jitted_solves(s)
    solve_fixed = jax.jit(lambda x, z, L: jc.solve(x, z, L, s.cable))
    forces_fixed = jax.jit(lambda x, z, L: (lambda r: (r.Fx, r.Fz))(jc.solve(x, z, L, s.cable)))
    trivial = jax.jit(lambda v: v + 1.0)
    leaves = [*geo, *jax.tree.leaves(cab)]
    trivial_io = jax.jit(lambda *a: tuple(v + 1.0 for v in a))
    trivial_io2 = jax.jit(lambda *a: (sum(a), a[0] * a[1]))
    geo0 = geo[0]
    fns = {
        "whole": lambda: solve(*geo, cab),
        "forces": lambda: forces(*geo, cab),
        "whole, cable fixed": lambda: solve_fixed(*geo),
        "forces, cable fixed": lambda: forces_fixed(*geo),
        "trivial": lambda: trivial(geo0),
        "trivial, 7 in 7 out": lambda: trivial_io(*leaves),
        "trivial, 7 in 2 out": lambda: trivial_io2(*leaves),
    }
    # In alternation, so that the machine's drifts slow every call alike.
    return _timing.interleaved_medians(fns, 2 if args.quick else 10, 100 if args.quick else 300)


def _in_subprocess(args, flags: list[str], xla_flags: str = ""):
    """The JSON that ``compare.py <flags>`` prints on its last line, run in a new process
    (with ``xla_flags`` added to ``XLA_FLAGS``), or None if that process fails."""
    import json
    import subprocess

    command = [sys.executable, os.path.abspath(__file__), *flags, "--seed", str(args.seed)]
    command += ["--n", str(args.n), "--rounds", str(args.rounds), "--skip", args.skip]
    command += (["--quick"] if args.quick else []) + (["--all-cores"] if args.all_cores else [])
    env = dict(os.environ)
    env["XLA_FLAGS"] = f"{env.get('XLA_FLAGS', '')} {xla_flags}".strip()
    run = subprocess.run(command, capture_output=True, text=True, timeout=1200, env=env)
    if run.returncode != 0:
        print(run.stderr[-2000:], file=sys.stderr)
        return None
    return json.loads(run.stdout.strip().splitlines()[-1])


#: Timed calls of each method per round of the head-to-head (after one untimed call).
_TIMED_PER_ROUND = 3


def _head_to_head(s, args):
    """The target's ratio, jaxcable against numba's Algorithm 1, timed in alternation.

    Returns ``{name: seconds per cable}`` for batched ``jaxcable.solve`` (float64, the whole
    ``Solution`` and only ``(Fx, Fz)``) and the numba scalar loop, or None without numba.
    """
    import _peers

    if "numba" in set(args.skip.split(",")) or not _peers.available("numba"):
        return None
    geo, cab, solve, forces = _jitted_solves(s)
    nb = _peers.algorithm1_numba()
    full = (s.x, s.z, s.L, s.mu * s.g, s.E * s.A)
    fns = {
        "jaxcable.solve, batched, float64, whole Solution": lambda: solve(*geo, cab),
        "jaxcable.solve, batched, float64, only (Fx, Fz)": lambda: forces(*geo, cab),
        "Algorithm 1, numba @njit scalar loop": lambda: nb(*full),
    }
    medians = _timing.interleaved_medians(fns, args.rounds, _TIMED_PER_ROUND)
    return {name: t / len(s) for name, t in medians.items()}


def main(argv=None) -> str:
    args = _parse(argv)
    _timing.setup(one_core=not args.all_cores)
    if args.synchronous:
        import jax

        jax.config.update("jax_cpu_enable_async_dispatch", False)
    if args.seabed_only:
        import seabed_set

        head = (
            "# jaxcable against MoorPy on mooring lines\n\n"
            f"Machine: {_timing.machine()}.\n"
            f"Command: `python benchmarks/compare.py {' '.join(argv or sys.argv[1:])}`.\n\n"
        )
        text = head + seabed_set.run(args)
        return _timing.emit(text, _common.output_path(args, "compare_seabed.md"))
    if args.latency_only or args.head_to_head_only:
        import json

        if args.latency_only:
            print(json.dumps(_realtime(args)))
        else:
            sets = _common.chapter_and_hard(args.n, args.seed)
            print(json.dumps({name: _head_to_head(s, args) for name, s in sets.items()}))
        return ""
    import numpy as np

    sets = _common.chapter_and_hard(args.n, args.seed)
    rows_by_set = {}
    for set_name, s in sets.items():
        methods = _jax_methods(s, args)
        methods.update(_peer_methods(s, args))
        base = methods["jaxcable.solve, batched, float64"]
        idx = np.arange(args.n_ref)
        nb = methods.get("Algorithm 1, numba @njit scalar loop")
        ref_fx, ref_fz = _common.references(
            s,
            idx,
            base[1][idx],
            base[2][idx],
            fallback=None if nb is None else (nb[1][idx], nb[2][idx]),
        )
        rows = []
        for name, (t, Fx, Fz, m) in methods.items():
            if Fx is None:
                errs = ("", "", "")
            else:
                k = min(m, args.n_ref)
                e = _common.rel_errors(Fx[:k], Fz[:k], ref_fx[:k], ref_fz[:k])
                mx, md, wrong, checked = _common.error_summary(e)
                errs = (_common.fmt_err(mx), _common.fmt_err(md), f"{wrong} / {checked}")
            rows.append([name, _timing.fmt_time(t), f"{t / base[0]:.3g}x", *errs])
        rows_by_set[set_name] = (rows, int(np.isnan(ref_fx).sum()), _head_to_head(s, args))

    wide = None
    if _timing.has_avx512() and all(duel for *_, duel in rows_by_set.values()):
        wide = _in_subprocess(args, ["--head-to-head-only"], _timing.WIDE_VECTORS_XLA)
    latencies = {"JAX's default (asynchronous)": _realtime(args)}
    synchronous = _in_subprocess(args, ["--latency-only", "--synchronous"])
    if synchronous is not None:
        latencies["synchronous (`jax_cpu_enable_async_dispatch=False`)"] = synchronous
    header = [
        "method",
        "time per cable",
        "ratio to jaxcable",
        "max rel. error",
        "median rel. error",
        "wrong (>1e-6 or NaN) / checked",
    ]
    parts = [
        "# jaxcable against the alternatives",
        "",
        f"Machine: {_timing.machine()}.",
        f"Command: `python benchmarks/compare.py {' '.join(argv or sys.argv[1:])}`"
        + (" (all cores)" if args.all_cores else " (pinned to one core)")
        + ".",
        "",
        f"Times are medians of {args.repeats} runs after compilation; errors are the relative "
        "error of (Fx, Fz) against a 50-digit mpmath solve of eq. (15.1) on the first "
        f"{args.n_ref} cables of each set. MoorPy and fsolve are timed on the first "
        f"{args.n_slow} cables, pure Python on the first {args.n_python}, single jitted calls on "
        f"the first {args.n_single} (median per call).",
    ]
    for set_name, (rows, missing, duel) in rows_by_set.items():
        label = (
            "the chapter's set (section 6)"
            if set_name == "chapter"
            else ("the hard set (all regimes of `jaxcable.testsets.regime_sets`, interleaved)")
        )
        parts += ["", f"## {args.n} cables, {label}", "", _timing.markdown_table(header, rows)]
        if missing:
            parts.append(f"\n{missing} cables had no mpmath reference and are left out.")
        if duel:
            duels = {"JAX's default flags": duel}
            if wide and wide.get(set_name):
                duels[f"`XLA_FLAGS={_timing.WIDE_VECTORS_XLA}`"] = wide[set_name]
            parts += ["", _head_to_head_text(duels, args.rounds)]
    parts += ["", "## Real-time latency", "", _latency_text(latencies)]
    import seabed_set

    parts += ["", seabed_set.run(args)]
    text = "\n".join(parts) + "\n"
    return _timing.emit(text, _common.output_path(args, "compare.md"))


def _head_to_head_text(duels: dict[str, dict[str, float]], rounds: int) -> str:
    """The target's ratio to numba, a row per XLA configuration."""
    fmt = _timing.fmt_time
    numba_name = "Algorithm 1, numba @njit scalar loop"
    rows = []
    for config, times in duels.items():
        numba = times[numba_name]
        ours = {name: t for name, t in times.items() if name != numba_name}
        ratios = [f"{fmt(t)} (**{t / numba:.2f}x**)" for t in ours.values()]
        rows.append([config, fmt(numba), *ratios])
    header = ["XLA", "numba's Algorithm 1", *(n.replace(", batched, float64", "") for n in ours)]
    text = (
        f"Head to head, timed in alternation ({rounds} rounds; in each, every method is called "
        f"once untimed and then timed {_TIMED_PER_ROUND} times; medians), batched float64, "
        "and in bold the ratio to numba (the target is <= 0.25x)."
    )
    if len(duels) > 1:
        text += (
            " XLA's CPU code uses 256-bit vectors by default; on this AVX-512 machine the "
            "second row asks for 512 (measured in a process of its own; same bits)."
        )
    return "\n".join([text, "", _timing.markdown_table(header, rows)])


def _latency_text(latencies: dict[str, dict[str, float]]) -> str:
    """The real-time section: a table with a row per CPU dispatch mode and cable input."""
    fmt = _timing.fmt_time
    rows = []
    for mode, t in latencies.items():
        trivial = t["trivial"]
        variants = (("4 input arrays", ""), ("fixed in the jitted function", ", cable fixed"))
        for cable, suffix in variants:
            whole, forces = t["whole" + suffix], t["forces" + suffix]
            rows.append(
                [
                    mode,
                    cable,
                    f"{fmt(whole)} (**{whole / trivial:.2f}x**)",
                    f"{fmt(forces)} (**{forces / trivial:.2f}x**)",
                    fmt(trivial),
                ]
            )
    header = [
        "dispatch",
        "cable",
        "8 cables, whole `Solution`",
        "8 cables, only `(Fx, Fz)`",
        "trivial `x + 1.0`",
    ]
    io = "; ".join(
        f"{mode}: {fmt(t['trivial, 7 in 7 out'])} and {fmt(t['trivial, 7 in 2 out'])}"
        for mode, t in latencies.items()
    )
    return "\n".join(
        [
            "One jitted `solve` of a robot's 8 cables, median latency, and in bold its ratio to "
            "a trivial jitted `x + 1.0` on the same 8-vector (target <= 4x).",
            "",
            "By default JAX on CPU hands a computation that is not trivially cheap to a "
            "worker thread and returns at once; a caller that waits for the result pays the "
            "hand-over. Real-time loops avoid it by setting "
            '`jax.config.update("jax_cpu_enable_async_dispatch", False)` before the first '
            "computation (measured in a process of its own).",
            "",
            _timing.markdown_table(header, rows),
            "",
            "JAX's dispatch costs per array: the trivial work on solve's 7 input arrays, "
            f"returning 7 or 2 arrays, takes {io}.",
        ]
    )


if __name__ == "__main__":
    main()
