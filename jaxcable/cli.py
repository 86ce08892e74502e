"""The ``jaxcable`` command line: ``solve`` (one cable, or a CSV/Parquet table of cables),
``profile`` (a plot of the solved cable) and ``paper`` (the chapter's experiment).

The contract of ``jaxcable solve`` (also in ``jaxcable solve --help`` and docs/cli.md):

Every input row comes out, in order, with one status:

* ``ok``: converged; the forces meet the tolerance of the working dtype.
* ``not_converged``: ``--max-iter`` root updates did not meet the tolerance; the forces
  are those of the last iterate.
* ``invalid_input``: the row breaks a rule of ``jaxcable.solve`` (or a value is
  missing, not a number, or overflows the dtype); forces NaN, iterations 0, and a
  ``FILE:LINE`` message on stderr.
* ``overflow``: the answer leaves the working dtype's range (e.g. a huge or very soft
  cable in float32); forces NaN and a ``FILE:LINE`` message.
* (``out_of_range`` is a status of ``jaxcable.length_for_tension`` only; ``solve``
  never gives it.)

Exit codes:

* 0: every row ``ok``.
* 1: some row ``invalid_input``, ``not_converged`` or ``overflow`` (every row is still
  written).
* 2: usage error or a problem with a file as a whole (bad option, unreadable or
  malformed input such as an unclosed quote, text that Parquet cannot hold, missing or
  conflicting columns, the output is the input): one line on stderr.
* 130: interrupted by SIGINT (Ctrl-C).
* 143: terminated by SIGTERM.
* 129: hung up (SIGHUP).
* 141: standard output closed early (``| head``): the SIGPIPE convention (128 + 13),
  what a shell reports for a program that SIGPIPE killed.

An ``--output`` file is written under a temporary name in its directory and renamed onto
the target only after every row is written and ``fsync``-ed; after exit 2, 129, 130 or
143 the temporary file is removed and an existing target is left untouched. Standard
output is streamed, so what was written before an error stays written.

Example (the rows on stdout, the message on stderr, exit code 1)::

    $ printf 'x,z,L\\n5,-2,8\\n0,1,2\\n' > cables.csv
    $ jaxcable solve -i cables.csv --mu 0.079 --E 100e9 --A 1.2566e-5 -q | cut -d, -f1-4,10-
    cables.csv:3: invalid row: x = 0.0 must be > 0
    x,z,L,Fx,iterations,converged,status
    5,-2,8,1.1460759381345602,1,true,ok
    0,1,2,nan,0,false,invalid_input
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import errno
import functools
import gc
import itertools
import json
import math
import os
import signal
import stat
import sys
import time
from collections.abc import Sequence
from typing import Any

from ._io import (
    FORMATS,
    GEOMETRY,
    INPUTS,
    MATERIAL,
    POSITIVE,
    RESULTS,
    SEABED_COLUMNS,
    SEABED_RESULTS,
    UsageError,
    broken_rule,
    defuse_chunk,
    format_for,
    open_reader,
    open_writer,
    where,
)
from ._lazy import LazyModule

np = LazyModule("numpy", __name__, "np")  # imported at first use: --help needs no NumPy

# Nothing of JAX (or of the modules built on it) is imported at module level: --help,
# --version and usage errors answer at once; the solver is imported when it is needed.

#: The chapter's steel cable (section 6): the default material for one cable / profile.
STEEL = {"mu": 0.079, "E": 100e9, "A": 4e-6 * math.pi, "g": 9.81}
_UNITS = {"x": "m", "z": "m", "L": "m", "mu": "kg/m", "E": "Pa", "A": "m^2", "g": "m/s^2"}
#: The solver's option choices, for --help without importing the solver (a test checks
#: them against jaxcable._options.METHODS, ALGORITHMS and jaxcable._guess.BASES).
METHODS = ("secant", "newton")
ALGORITHMS = ("robust", "chapter")
BASES = ("power", "acosh")
_DEFAULT_CHUNK = 65536
#: Solution fields the table kernel returns (T and T_O are properties, computed there).
_TABLE_FIELDS = ("Fx", "Fz", "Fz_O", "T", "T_O", "iterations", "status")
#: The same for mooring lines on a seabed (``SeabedSolution``: its own Fx_O, laid length).
_SEABED_FIELDS = ("Fx", "Fz", "Fx_O", "Fz_O", "T", "T_O", "laid_length", "iterations", "status")
_MAX_CHUNK = 1 << 24  # a chunk is held in memory several times over


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``prog: error: ... (see 'prog --help')``), exit 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


_Formatter = argparse.RawDescriptionHelpFormatter


# ---------------------------------------------------------------------------------------
# paper
# ---------------------------------------------------------------------------------------


def _paper(args: argparse.Namespace) -> int:
    _use_dtype(args.float32, not args.no_cache)
    from ._paper import format_rows, paper_rows

    rows = paper_rows(n=args.n, seed=args.seed, repeats=args.repeats)
    print(format_rows(rows, "float32" if args.float32 else "float64"))
    return 0 if all(r["not_converged"] == 0 for r in rows[:2]) else 1


# ---------------------------------------------------------------------------------------
# shared: solver options, flag checks, compiled kernels
# ---------------------------------------------------------------------------------------


def _solve_options(args: argparse.Namespace) -> tuple[tuple[str, Any], ...]:
    """Options for jaxcable.solve, as a hashable tuple (a static key of the kernels)."""
    opts = {
        "method": args.method,
        "basis": args.basis,
        "algorithm": args.algorithm,
        "max_iter": args.max_iter,
    }
    if args.tol is not None:
        opts["tol"] = args.tol
    return tuple(sorted(opts.items()))


def _use_cache(enabled: bool) -> None:
    """JAX's persistent compilation cache (``--no-cache``: off). A cache directory already
    configured (``JAX_COMPILATION_CACHE_DIR``) is kept; else ``$JAXCABLE_CACHE_DIR``,
    ``$XDG_CACHE_HOME/jaxcable/jax`` or ``~/.cache/jaxcable/jax``."""
    import jax

    if not enabled:
        jax.config.update("jax_enable_compilation_cache", False)
        return
    from ._cache import CACHE_ENV, enable_compilation_cache, store_programs_in

    if jax.config.jax_compilation_cache_dir and not os.environ.get(CACHE_ENV):
        store_programs_in(jax.config.jax_compilation_cache_dir)
        return
    try:
        enable_compilation_cache()
    except OSError as e:  # an unwritable home: solve without the cache
        print(f"jaxcable: warning: no compilation cache ({e.strerror or e})", file=sys.stderr)


def _use_dtype(float32: bool, cache: bool = True):
    """Enable float64 unless ``float32`` (and the compilation cache unless ``cache`` is
    False); return the NumPy dtype of the computation."""
    import jax

    _use_cache(cache)
    if float32:
        return np.float32
    jax.config.update("jax_enable_x64", True)
    return np.float64


def _setup(args: argparse.Namespace):
    """Check the solver flags; enable float64 unless ``--float32`` and return the dtype."""
    from ._solve import check_tol

    if args.max_iter < 1:
        raise UsageError(f"--max-iter must be >= 1, got {args.max_iter}")
    try:
        check_tol(args.tol, "--tol")
    except ValueError as e:
        raise UsageError(str(e)) from None
    return _use_dtype(args.float32, not args.no_cache)


def _check_flag(name: str, value: float) -> None:
    """The rules of jaxcable.solve for one flag value (finite; > 0 except z)."""
    rule = broken_rule(name, value)
    if rule is not None:
        raise UsageError(f"--{name} {rule}, got {value!r}")


def _material_flags(args: argparse.Namespace) -> dict[str, float | None]:
    """The material flags (None where not given), each given value checked."""
    flags = {name: getattr(args, name) for name in MATERIAL}
    for name, value in flags.items():
        if value is not None:
            _check_flag(name, value)
    return flags


def _seabed_flags(args: argparse.Namespace) -> tuple[float, float] | None:
    """``(friction, depth)`` of ``--seabed``/``--seabed-friction``/``--seabed-depth``
    (0 where not given), checked (finite, >= 0); None without a seabed."""
    friction, depth = args.seabed_friction, args.seabed_depth
    if not (args.seabed or friction is not None or depth is not None):
        return None
    values = {
        "--seabed-friction": ("friction", friction),
        "--seabed-depth": ("seabed_depth", depth),
    }
    for flag, (column, value) in values.items():
        rule = None if value is None else broken_rule(column, value)
        if rule is not None:
            raise UsageError(f"{flag} {rule}, got {value!r}")
    return (friction or 0.0, depth or 0.0)


def _steel_default(flags: dict[str, float | None]) -> dict[str, float]:
    """The material of one cable: the flags, the chapter's steel where not given."""
    return {name: STEEL[name] if value is None else value for name, value in flags.items()}


@functools.cache
def _state_kernel(options: tuple[tuple[str, Any], ...]):
    """``jit(cable_state)`` for one cable (scalar inputs)."""
    import jax

    from ._cable import Cable
    from ._profile import cable_state

    def run(x, z, L, mu, E, A, g):
        return cable_state(x, z, L, Cable(mu, E, A, g), **dict(options))

    return jax.jit(run)


def _one_state(values: dict[str, float], options, dtype) -> dict[str, Any]:
    """cable_state of one cable as a dict of Python scalars."""
    import jax

    from ._solution import status_word

    with np.errstate(over="ignore", under="ignore"):  # float32: inf is invalid_input
        inputs = [dtype(values[k]) for k in INPUTS]
    state = jax.device_get(_state_kernel(options)(*inputs))
    out = {
        f.name: getattr(state, f.name).item()
        for f in dataclasses.fields(state)
        if f.name != "solution" and getattr(state, f.name) is not None  # seabed-only fields
    }
    sol = state.solution
    out["iterations"] = int(sol.iterations)
    out["status"] = status_word(sol.status)
    out["converged"] = bool(sol.converged)
    return out


# ---------------------------------------------------------------------------------------
# solve: one cable
# ---------------------------------------------------------------------------------------


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _g(value: float) -> str:
    return f"{value:.7g}"


def _json_safe(value: Any) -> Any:
    """``value`` with NaN and infinities as None (``null``): JSON has no such numbers."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _solve_one(args: argparse.Namespace) -> int:
    geometry = {name: getattr(args, name) for name in GEOMETRY}
    for name, value in geometry.items():
        _check_flag(name, value)
    material = _steel_default(_material_flags(args))
    dtype = _setup(args)
    values = {**geometry, **material}
    st = _one_state(values, _solve_options(args), dtype)
    if args.json:
        record = {"input": values, **st, "dtype": dtype.__name__}
        print(json.dumps(_json_safe(record), indent=2, allow_nan=False))
        return 0 if st["status"] == "ok" else 1

    deg = 180.0 / math.pi
    w, EA = material["mu"] * material["g"], material["E"] * material["A"]
    given = (
        ""
        if any(getattr(args, n) is not None for n in ("mu", "E", "A"))
        else ("  (default: the chapter's steel cable)")
    )
    if st["lowest_interior"]:
        low_where = "interior"
    elif st["lowest_s"] == 0:
        low_where = "at the O end"
    else:
        low_where = "at the (x, z) end"
    max_end = "(x, z) end" if st["T_max_s"] > 0 else "O end"
    stretch = st["strained_length"] - geometry["L"]
    lines = [
        f"cable:    x = {_g(geometry['x'])} m, z = {_g(geometry['z'])} m, "
        f"L = {_g(geometry['L'])} m  (O end at the origin, z up)",
        f"material: mu = {_g(material['mu'])} kg/m, E = {_g(material['E'])} Pa, "
        f"A = {_g(material['A'])} m^2, g = {_g(material['g'])} m/s^2{given}",
        f"          w = {_g(w)} N/m, EA = {_g(EA)} N",
        f"status:   {st['status']} ({_count(st['iterations'], 'iteration')}, {dtype.__name__})",
        "",
        f"{'end tension':<14}{'Fx (N)':>16}{'Fz (N)':>16}{'|T| (N)':>16}{'angle (deg)':>14}",
        f"{'at (x, z)':<14}{_g(st['Fx']):>16}{_g(st['Fz']):>16}{_g(st['T_end']):>16}"
        f"{st['angle_end'] * deg:>14.4f}",
        f"{'at O':<14}{_g(st['Fx_O']):>16}{_g(st['Fz_O']):>16}{_g(st['T_O']):>16}"
        f"{st['angle_O'] * deg:>14.4f}",
        "  (tension of the cable, angle of its tangent above the horizontal; the cable pulls",
        "   the (x, z) support with -(Fx, Fz) and the O support with +(Fx_O, Fz_O))",
        "",
        f"lowest point:    x = {_g(st['lowest_x'])} m, z = {_g(st['lowest_z'])} m, "
        f"s = {_g(st['lowest_s'])} m from O ({low_where})",
        f"max sag:         {_g(st['sag'])} m below the chord, at x = {_g(st['sag_x'])} m, "
        f"z = {_g(st['sag_z'])} m (s = {_g(st['sag_s'])} m)",
        f"strained length: {_g(st['strained_length'])} m (stretch {_g(stretch)} m, "
        f"{100 * stretch / geometry['L']:.4g} %)",
        f"max tension:     {_g(st['T_max'])} N at the {max_end}",
    ]
    print("\n".join(lines))
    if st["status"] != "ok":
        print(f"jaxcable solve: warning: {st['status']}", file=sys.stderr)
        return 1
    return 0


# ---------------------------------------------------------------------------------------
# solve: a table
# ---------------------------------------------------------------------------------------


def _check_columns(
    columns: list[str],
    name: str,
    material_flags: dict[str, float | None],
    results: Sequence[str] = RESULTS,
):
    """Usage errors for the header; returns the material values given by (checked) flags."""
    seen = set()
    for c in columns:
        if c in seen:
            raise UsageError(f"{name}: duplicate column {c!r}")
        seen.add(c)
    missing = [c for c in GEOMETRY if c not in seen]
    if missing:
        raise UsageError(
            f"{name}: missing column{'s' if len(missing) > 1 else ''} "
            f"{', '.join(map(repr, missing))} (columns: {', '.join(columns) or 'none'})"
        )
    clash = [c for c in results if c in seen]
    if clash:
        raise UsageError(
            f"{name}: column {clash[0]!r} is also an output column; rename it in the input"
        )
    constants = {}
    for m in MATERIAL:
        flag = material_flags[m]
        if m in seen and flag is not None:
            raise UsageError(f"{name}: {m!r} is both a column and --{m}; give only one")
        if m not in seen:
            if flag is None:
                if m != "g":
                    raise UsageError(f"{name}: no {m!r} column and no --{m} option")
                flag = STEEL["g"]
            constants[m] = flag
    return constants


def _file_id(path: str, stream) -> tuple[int, int] | None:
    """(st_dev, st_ino) of the regular file at ``path`` (``-``: the file ``stream``'s
    descriptor is open on), or None (no such file, a pipe, a terminal, no descriptor)."""
    try:
        st = os.fstat(stream.fileno()) if path == "-" else os.stat(path)
    except (OSError, ValueError, AttributeError):
        return None
    return (st.st_dev, st.st_ino) if stat.S_ISREG(st.st_mode) else None


#: CSV files of fewer bytes skip the pyarrow reader (the same rows and messages either way).
_FAST_CSV_BYTES = 1 << 20


def _file_size(path: str) -> int:
    """The size of regular file ``path`` in bytes; -1 for standard input, another kind of
    file or an error (left to the reader to report)."""
    if path == "-":
        return -1
    try:
        info = os.stat(path)
    except OSError:
        return -1
    return info.st_size if stat.S_ISREG(info.st_mode) else -1


def _check_not_same_file(in_path: str, out_path: str) -> None:
    """Refuse an output that is the input file, also behind ``-`` (`< t.csv`, `>> t.csv`):
    the input would be read while it is replaced."""
    source = _file_id(in_path, sys.stdin)
    if source is None or source != _file_id(out_path, sys.stdout):
        return
    if out_path == "-":
        raise UsageError("standard output is the input file; write to another file")
    if in_path == "-":
        raise UsageError(
            f"--output {out_path!r} is the file on standard input; choose another path"
        )
    raise UsageError(f"--output {out_path!r} is the input file; choose another path")


class _Progress:
    """tqdm bar on stderr (bytes for a CSV file, rows otherwise), or nothing."""

    def __init__(self, wanted: bool | None, reader):
        self.bar = None
        self.bytes = False
        if wanted is False or (wanted is None and not _isatty(sys.stderr)):
            return
        try:
            from tqdm import tqdm
        except ImportError:
            if wanted:
                print("jaxcable solve: no progress bar: pip install tqdm", file=sys.stderr)
            return
        common = {"file": sys.stderr, "desc": "jaxcable solve", "leave": False}
        if reader.kind == "csv" and reader.total_bytes:
            self.bytes = True
            total = reader.total_bytes
            self.bar = tqdm(total=total, unit="B", unit_scale=True, unit_divisor=1024, **common)
        else:
            total = getattr(reader, "total_rows", None)
            self.bar = tqdm(total=total, unit=" rows", unit_scale=True, **common)

    def update(self, reader, rows: int) -> None:
        if self.bar is not None:
            self.bar.update(reader.position - self.bar.n if self.bytes else rows)

    def say(self, message: str) -> None:
        if self.bar is not None:
            self.bar.write(message, file=sys.stderr)
        else:
            print(message, file=sys.stderr)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _isatty(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def _solve_table(args: argparse.Namespace) -> int:
    if args.chunk_size < 1:
        raise UsageError(f"--chunk-size must be >= 1, got {args.chunk_size}")
    if args.chunk_size > _MAX_CHUNK:
        raise UsageError(f"--chunk-size must be <= {_MAX_CHUNK}, got {args.chunk_size}")
    if len(args.delimiter) != 1 or args.delimiter.isalnum() or args.delimiter in '.+-_"\r\n':
        raise UsageError(
            f"--delimiter must be one character other than a letter, digit, "
            f"'.', '+', '-', '_', '\"' or a line break; got {args.delimiter!r}"
        )
    out_path = "-" if args.output is None else args.output
    in_fmt = format_for(args.input, args.input_format)
    out_fmt = format_for(out_path, args.output_format)
    _check_not_same_file(args.input, out_path)
    flags = _material_flags(args)
    seabed = _seabed_flags(args)
    chunk_size = args.chunk_size
    # A small CSV file is read by the exact reader: importing pyarrow costs more there.
    fast = not (0 <= _file_size(args.input) < _FAST_CSV_BYTES)
    reader = open_reader(
        args.input, in_fmt, delimiter=args.delimiter, chunk_size=chunk_size, fast=fast
    )
    writer = progress = None
    try:
        # Per-row seabed columns replace their options (and, like them, imply a seabed).
        seabed, sea_columns = _seabed_columns(reader.columns, reader.name, args, seabed)
        names = RESULTS if seabed is None else SEABED_RESULTS
        constants = _check_columns(reader.columns, reader.name, flags, names)
        dtype = _setup(args)
        from ._pipeline import Pipeline, batch_mesh
        from ._solution import Status

        words_of = np.array([s.word for s in Status], dtype=object)  # indexed by code
        # Material given by flags goes in as one replicated number; columns as arrays.
        scalar = tuple(name in constants for name in INPUTS)
        fields = _TABLE_FIELDS
        if seabed is not None:  # friction and depth: one replicated number, or a column
            scalar = (*scalar, *(name not in sea_columns for name in SEABED_COLUMNS))
            fields = _SEABED_FIELDS
        pipeline = Pipeline(batch_mesh(), _solve_options(args), dtype, scalar, fields, chunk_size)
        with np.errstate(over="ignore", under="ignore"):  # float32: inf is invalid_input
            fixed = {name: np.asarray(value, dtype) for name, value in constants.items()}
            sea = [] if seabed is None else [np.asarray(v, dtype) for v in seabed]
        # Read the first chunk and compile for it before the output file is made.
        chunks = iter(reader)
        first = next(chunks, None)
        if first is not None:
            pipeline.prepare(first.size)
        _resume_gc()
        writer = open_writer(
            out_path,
            out_fmt,
            reader.columns,
            delimiter=args.delimiter,
            float_type=np.dtype(dtype).name,
            schema=getattr(reader, "schema", None),
            results=names,
        )
        progress = _Progress(False if args.quiet else args.progress, reader)
        counts = np.zeros(len(Status), np.int64)  # rows per status code
        start, compiled_before = time.perf_counter(), pipeline.compile_seconds

        # The inputs given by options (one number each; no seabed ones when dry).
        given = {**fixed, **dict(zip(SEABED_COLUMNS[: len(sea)], sea, strict=True))}
        given = {name: value for name, value in given.items() if name not in sea_columns}

        def columns(chunk):
            # Rows that broke a rule on the host are NaN: solve flags them invalid_input.
            valid = chunk.valid
            out = []
            for name in (*INPUTS, *SEABED_COLUMNS[: len(sea)]):
                if name in given:
                    out.append(given[name])
                    continue
                with np.errstate(over="ignore", under="ignore"):  # float32: inf, reported
                    out.append(np.where(valid, chunk.values[name], np.nan).astype(dtype))
            return out

        def finish(chunk, *outputs):
            if seabed is None:
                Fx, Fz, Fz_O, T, T_O, iterations, status = outputs
                Fx_O, laid = Fx, None
            else:
                Fx, Fz, Fx_O, Fz_O, T, T_O, laid, iterations, status = outputs
            invalid = status == Status.INVALID_INPUT
            iterations = np.where(invalid, 0, iterations).astype(np.int32)
            results = {
                "Fx": Fx,
                "Fz": Fz,
                "Fx_O": Fx_O,
                "Fz_O": Fz_O,
                "T_end": T,
                "T_O": T_O,
                "iterations": iterations,
                "converged": status == Status.OK,
                "status": words_of[status.astype(np.intp)],
            }
            if laid is not None:
                results["laid_length"] = laid
            for i in np.flatnonzero(status != 0).tolist():
                here = where(reader, chunk.lines[i])
                if i in chunk.problems:
                    message = f"invalid row: {'; '.join(chunk.problems[i])}"
                elif invalid[i] and seabed is not None and _below_seabed(chunk, i, seabed):
                    bottom = 0.0 - _row_depth(chunk, i, seabed)
                    message = (
                        f"invalid row: z = {float(chunk.values['z'][i])!r} must be >= "
                        f"{bottom!r} (the (x, z) end above the seabed)"
                    )
                elif invalid[i]:
                    message = f"invalid row: a value is out of the range of {dtype.__name__}"
                elif status[i] == Status.OVERFLOW:
                    message = f"overflow: the answer is out of the range of {dtype.__name__}"
                else:
                    message = (
                        f"not converged after {_count(int(iterations[i]), 'iteration')} "
                        "(forces are the last iterate)"
                    )
                progress.say(f"{here}: {message}")
            counts[:] += np.bincount(status.astype(np.intp), minlength=len(Status))
            if args.sanitize_formulas:
                defuse_chunk(chunk)
            writer.write(chunk, results)
            progress.update(reader, chunk.size)
            _check_signals()

        # The reader yields chunks of --chunk-size rows; the pipeline launches each one
        # before the previous one's results are written.
        stream = itertools.chain([] if first is None else [first], chunks)
        for chunk, *outputs in pipeline.run((chunk, columns(chunk)) for chunk in stream):
            finish(chunk, *outputs)
        _check_signals()
        compile_seconds = pipeline.compile_seconds
        progress.close()
        progress = None
        writer.close()  # a file is renamed onto --output only now, complete
    except BaseException:  # an error, Ctrl-C, SIGTERM, a closed pipe: no partial file
        if writer is not None:
            with _signals_held():  # a second Ctrl-C must not leave the temporary file
                writer.abort()
        raise
    finally:
        if progress is not None:
            progress.close()
        reader.close()
    total = int(counts.sum())
    if not args.quiet:
        # Solving and I/O only: compilation during the run is left out.
        seconds = time.perf_counter() - start - (compile_seconds - compiled_before)
        summary = ", ".join(
            f"{v} {s.word}"
            for s, v in zip(Status, counts.tolist(), strict=True)
            if v or s == Status.OK
        )
        print(
            f"jaxcable solve: {total} rows: {summary} ({seconds:.2f} s, "
            f"{total / max(seconds, 1e-9):,.0f} rows/s; compilation {compile_seconds:.1f} s)",
            file=sys.stderr,
        )
    return 0 if counts[Status.OK] == total else 1


def _row_depth(chunk, i: int, seabed: tuple[float, float]) -> float:
    """The seabed depth of row ``i``: its ``seabed_depth`` cell, else the option's."""
    column = chunk.values.get("seabed_depth")
    return seabed[1] if column is None else float(column[i])


def _below_seabed(chunk, i: int, seabed: tuple[float, float]) -> bool:
    """True where row ``i``'s ``(x, z)`` end lies below the seabed (``z < -depth``)."""
    return bool(chunk.values["z"][i] < -_row_depth(chunk, i, seabed))


def _seabed_columns(columns, name: str, args: argparse.Namespace, seabed):
    """``(seabed, present)``: the seabed columns in the table (``SEABED_COLUMNS``) and the
    options' ``(friction, depth)``, a seabed (all zero) where only columns ask for one.
    A column and its option together are a usage error (give only one)."""
    present = tuple(c for c in SEABED_COLUMNS if c in columns)
    flags = {"friction": "--seabed-friction", "seabed_depth": "--seabed-depth"}
    given = {"friction": args.seabed_friction, "seabed_depth": args.seabed_depth}
    for column in present:
        if given[column] is not None:
            raise UsageError(
                f"{name}: {column!r} is both a column and {flags[column]}; give only one"
            )
    if present and seabed is None:
        seabed = (0.0, 0.0)
    return seabed, present


def _solve(args: argparse.Namespace) -> int:
    one = [f"--{n}" for n in GEOMETRY if getattr(args, n) is not None]
    if args.input is None and _seabed_flags(args) is not None:
        raise UsageError("--seabed options are for a table (--input); one line: jaxcable.solve")
    if args.input is None:
        if len(one) < 3:
            raise UsageError("give --x, --z and --L for one cable, or --input FILE for a table")
        if args.output is not None:
            raise UsageError("--output needs --input (one cable is printed)")
        return _solve_one(args)
    if one:
        raise UsageError(f"{one[0]} describes one cable; with --input, geometry comes from columns")
    if args.json:
        raise UsageError("--json is for one cable; with --input, write CSV or Parquet")
    return _solve_table(args)


# ---------------------------------------------------------------------------------------
# profile
# ---------------------------------------------------------------------------------------


def _profile(args: argparse.Namespace) -> int:
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise UsageError("profile needs matplotlib: pip install 'jaxcable[plot]'") from None
    for name in GEOMETRY:
        for value in getattr(args, name):
            _check_flag(name, value)
    try:
        x, z, L = np.broadcast_arrays(*(np.asarray(getattr(args, n), float) for n in GEOMETRY))
    except ValueError:
        raise UsageError(
            "--x, --z, --L must have the same number of values (or one value each)"
        ) from None
    if args.n < 2:
        raise UsageError(f"--n must be >= 2, got {args.n}")
    material = _steel_default(_material_flags(args))
    _setup(args)
    from . import plot
    from ._cable import Cable
    from ._solution import status_word

    fig = Figure(figsize=(args.width, args.height), layout="constrained")
    ax = fig.subplots()
    k = x.size
    labels = None if k == 1 else [f"L = {c:g} m" for c in L.tolist()]
    drawn = plot.cable(
        ax,
        x if k > 1 else x.item(),
        z if k > 1 else z.item(),
        L if k > 1 else L.item(),
        Cable(material["mu"], material["E"], material["A"], material["g"]),
        args.n,
        labels=labels,
        sag=args.sag,
        arrows=not args.no_arrows,
        **dict(_solve_options(args)),
    )
    if args.title is not None:
        ax.set_title(args.title)
    elif k == 1:
        ax.set_title(f"x = {x.item():g} m, z = {z.item():g} m, L = {L.item():g} m")
    try:
        fig.savefig(args.out, dpi=args.dpi)
    except ValueError as e:  # unknown image format
        raise UsageError(f"cannot write {args.out!r}: {e}") from None
    st = drawn["state"]  # the CableState of the cables drawn, NumPy arrays
    status = [status_word(code) for code in st.solution.status.tolist()]
    for i, (T_O, T_end, sag) in enumerate(
        zip(st.T_O.tolist(), st.T_end.tolist(), st.sag.tolist(), strict=True)
    ):
        print(
            f"cable {i + 1}: x = {x[i]:g} m, z = {z[i]:g} m, L = {L[i]:g} m: "
            f"T_O = {_g(T_O)} N, T_end = {_g(T_end)} N, sag = {_g(sag)} m, {status[i]}"
        )
    print(f"wrote {args.out}")
    return 0 if all(word == "ok" for word in status) else 1


# ---------------------------------------------------------------------------------------
# parser
# ---------------------------------------------------------------------------------------

_MAIN_EPILOG = """\
examples:
  jaxcable solve --x 5 --z -2 --L 8 --mu 0.079 --E 100e9 --A 1.2566e-5
  jaxcable solve --input cables.csv --output tensions.csv
  jaxcable solve -i geometry.csv --mu 0.079 --E 100e9 --A 1.2566e-5 > tensions.csv
  jaxcable profile --x 8 --z -2 --L 9.5 --out cable.png
  jaxcable paper --n 10000

Sign convention: the O end of the cable is at the origin, the other end at (x, z), z up.
"""

_SOLVE_DESCRIPTION = """\
Solve the Irvine model (eq. 15.1) for the end tensions of elastic sagging cables.

One cable: --x, --z, --L (and the material, by default the chapter's steel cable)
print the end tensions (components, magnitudes, angles), the lowest point, the maximum
sag and the strained length, with units.

A table: --input FILE (CSV, or Parquet by its .parquet/.pq suffix or --input-format;
'-' is standard input) with a header naming the columns x, z, L (m) and, for the
material, either columns mu (kg/m), E (Pa), A (m^2), g (m/s^2; default 9.81) or the
options --mu/--E/--A/--g for every row. A material field given both as a column and as
an option is an error. Other columns are copied to the output unchanged. The output
(--output, default standard output) has every input row, in order, with its input
columns, then:
  Fx, Fz        tension at the (x, z) end, N (the cable pulls that support with -(Fx, Fz))
  Fx_O, Fz_O    tension at the O end, N (Fx_O = Fx, Fz_O = Fz - w L)
  T_end, T_O    tension magnitudes at the two ends, N
  iterations    root updates used (0 for an invalid row)
  converged     true / false
  status        ok, not_converged (forces of the last iterate) or invalid_input (NaN)
Floats are written in shortest round-trip precision, so the file reads back exactly.
A row with a missing value, text where a number belongs, or a value breaking a rule
of jaxcable.solve ({RULE}) is reported on stderr
as FILE:LINE and the rule, is kept in the output with status invalid_input, and the
other rows are solved (a Parquet integer beyond 2**53, which has no exact float64, is
invalid too).
Rows stream in chunks of --chunk-size (bounded memory); a progress bar (tqdm) is shown
on stderr when it is a terminal. A chunk is the set of rows solved by one compiled
call: --chunk-size rows (the last one padded to one of a few widths by repeating its
last row); results do not depend on the chunk size. The solver is compiled once per
machine: compiled programs are kept in a per-user cache (--no-cache to turn it off).
""".replace(
    "{RULE}",
    f"{', '.join(n for n in INPUTS if n in POSITIVE)} finite and > 0 (normal numbers); "
    f"{', '.join(n for n in INPUTS if n not in POSITIVE)} finite",
)

_SOLVE_EPILOG = """\
status (column 'status' of a table; 'status:' line or "status" key of one cable):
  ok             converged: the forces meet the tolerance (--tol) of the dtype
  not_converged  --max-iter root updates without meeting the tolerance; the forces
                 are those of the last iterate, not an answer
  invalid_input  the row breaks a rule (or a value overflows the dtype): forces
                 NaN, iterations 0, a FILE:LINE message on stderr
  overflow       the answer leaves the dtype's range (e.g. float32 for a huge or
                 very soft cable): forces NaN, a FILE:LINE message on stderr
  (out_of_range is a status of jaxcable.length_for_tension only, never of solve)

exit status:
  0    every cable (row) has status ok
  1    some row is invalid_input, not_converged or overflow (every row is still
       written)
  2    usage error or a problem with a file as a whole: bad option value, unreadable,
       malformed (e.g. an unclosed quote) or non-UTF-8-for-Parquet input, missing or
       conflicting columns, output is the input; one line on stderr, no output file
  130  interrupted by SIGINT (Ctrl-C): no output file
  143  terminated by SIGTERM: no output file
  129  hung up (SIGHUP): no output file
  141  standard output was closed early (e.g. '| head'), as if killed by SIGPIPE
An --output file is written to a temporary file beside it and renamed onto it only
when every row is written: after exit 2, 130, 143 or 129 an existing file is
untouched and no new one is made. Standard output is streamed: rows already written
before such an error stay written.

--sanitize-formulas: a spreadsheet (Excel, LibreOffice, Google Sheets) runs a cell
starting with =, +, -, @, tab or CR as a formula, which can fetch URLs or run commands
("CSV injection"). With this flag such copied text cells get a leading single quote
('=A1 -> '=A1), so they open as text; numbers such as -2.5 are never changed.

examples:
  jaxcable solve --x 5 --z -2 --L 8 --mu 0.079 --E 100e9 --A 1.2566e-5
  jaxcable solve --input examples/data/cables.csv --output tensions.csv
  cat geometry.csv | jaxcable solve -i - --mu 0.079 --E 100e9 --A 1.2566e-5 | head
  jaxcable solve -i survey.parquet -o tensions.parquet
"""


def _add_solver_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("solver")
    g.add_argument(
        "--method",
        choices=METHODS,
        default="secant",
        help="root update (default %(default)s)",
    )
    g.add_argument(
        "--basis",
        choices=tuple(BASES),
        default="power",
        help="initial guess (15.14) (default %(default)s)",
    )
    g.add_argument(
        "--algorithm",
        choices=ALGORITHMS,
        default="robust",
        help="bracketed robust solver, or the chapter's Algorithm 1 as printed "
        "(default %(default)s)",
    )
    g.add_argument(
        "--tol", type=float, default=None, help="tolerance on psi (default eps_machine**0.75)"
    )
    g.add_argument(
        "--max-iter", type=int, default=25, help="most root updates per cable (default %(default)s)"
    )
    g.add_argument("--float32", action="store_true", help="compute in float32 (default float64)")
    _add_cache_option(g)


def _add_cache_option(group) -> None:
    group.add_argument(
        "--no-cache",
        action="store_true",
        help="do not use the persistent compilation cache (default: on, in "
        "$JAXCABLE_CACHE_DIR, else $XDG_CACHE_HOME/jaxcable/jax or ~/.cache/jaxcable/jax; "
        "a JAX_COMPILATION_CACHE_DIR already set is used as it is)",
    )


def _add_material_options(p: argparse.ArgumentParser, default_note: str) -> None:
    g = p.add_argument_group("material", default_note)
    g.add_argument("--mu", type=float, metavar="KG_PER_M", help="mass per unstrained length (kg/m)")
    g.add_argument("--E", type=float, metavar="PA", help="Young's modulus (Pa)")
    g.add_argument("--A", type=float, metavar="M2", help="cross-section area (m^2)")
    g.add_argument("--g", type=float, metavar="M_PER_S2", help="gravity (m/s^2, default 9.81)")


def _add_geometry_options(group, **kwargs: Any) -> None:
    """--x, --z, --L (m); ``kwargs`` (e.g. ``nargs``, ``required``) apply to each."""
    for name, help_ in (
        ("x", "horizontal distance O -> end (m), > 0"),
        ("z", "height of the end above O (m)"),
        ("L", "unstrained length (m), > 0"),
    ):
        group.add_argument(f"--{name}", type=float, metavar="M", help=help_, **kwargs)


def _version() -> str:
    """The installed distribution's version (without importing the package's solver)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("jaxcable")
    except PackageNotFoundError:
        return "0+unknown"


class _VersionAction(argparse.Action):
    """argparse's ``version`` action, the version looked up only when asked for (reading
    the installed packages' metadata is slow)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, **kwargs):
        kwargs.setdefault("help", "show program's version number and exit")
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        parser._print_message(f"{parser.prog} {_version()}\n", sys.stdout)
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="jaxcable",
        description="Tension of suspended elastic sagging cables (Irvine model), in JAX.",
        epilog=_MAIN_EPILOG,
        formatter_class=_Formatter,
    )
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    paper = sub.add_parser(
        "paper",
        help="solve the chapter's seeded test set and print accuracy, iterations, throughput",
        description=(
            "Build the chapter's test set (Sect. 15.6: x in [0.01, 10] m, z in [-10, -0.1] m, "
            "L in [0.01, 50] m, k > 0.95, steel), solve it with jaxcable and with the "
            "chapter's Algorithm 1, and print round-trip errors, iteration histograms and "
            "throughput. Exit code 1 if jaxcable leaves any cable unconverged."
        ),
    )
    paper.add_argument("--n", type=int, default=10_000, help="number of cables (default 10000)")
    paper.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    paper.add_argument("--repeats", type=int, default=5, help="timing repeats (default 5)")
    paper.add_argument("--float32", action="store_true", help="run in float32 (default float64)")
    _add_cache_option(paper)
    paper.set_defaults(func=_paper)

    solve = sub.add_parser(
        "solve",
        help="end tensions of one cable (--x --z --L) or of a CSV/Parquet table (--input)",
        description=_SOLVE_DESCRIPTION,
        epilog=_SOLVE_EPILOG,
        formatter_class=_Formatter,
    )
    one = solve.add_argument_group("one cable (printed)")
    _add_geometry_options(one)
    one.add_argument(
        "--json",
        action="store_true",
        help="print all results as JSON (NaN and infinities as null)",
    )
    table = solve.add_argument_group("a table of cables")
    table.add_argument("-i", "--input", metavar="FILE", help="CSV or Parquet table, '-' = stdin")
    table.add_argument(
        "-o", "--output", metavar="FILE", help="output table, '-' = stdout (default stdout)"
    )
    table.add_argument("--input-format", choices=FORMATS, help="default: from the suffix, csv")
    table.add_argument("--output-format", choices=FORMATS, help="default: from the suffix, csv")
    table.add_argument(
        "--delimiter",
        default=",",
        help="CSV field separator, input and output (default '%(default)s')",
    )
    table.add_argument(
        "--chunk-size",
        type=int,
        default=_DEFAULT_CHUNK,
        help=f"rows solved per compiled call, at most {_MAX_CHUNK} (default %(default)s)",
    )
    table.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar on stderr (default: when stderr is a terminal)",
    )
    table.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary line")
    table.add_argument(
        "--sanitize-formulas",
        action="store_true",
        help="prefix copied text cells that a spreadsheet would run as a formula with ' "
        "(see below)",
    )
    _add_material_options(
        solve,
        "one cable: default the chapter's steel cable (mu 0.079 kg/m, E 100 GPa,\n"
        "A 1.2566e-5 m^2); a table: columns or these options (required)",
    )
    sea = solve.add_argument_group(
        "seabed (mooring lines, a table)",
        "a horizontal seabed --seabed-depth below the O end (the anchor), with friction;\n"
        "or per row: columns friction, seabed_depth (each instead of its option; a column\n"
        "implies a seabed); adds the column laid_length (T_O is then the anchor tension)",
    )
    sea.add_argument("--seabed", action="store_true", help="a seabed through the O end")
    sea.add_argument(
        "--seabed-friction",
        type=float,
        metavar="CB",
        help="friction coefficient of the seabed, >= 0 (default 0; implies --seabed)",
    )
    sea.add_argument(
        "--seabed-depth",
        type=float,
        metavar="M",
        help="depth of the seabed below the O end, m, >= 0 (default 0; implies --seabed)",
    )
    _add_solver_options(solve)
    solve.set_defaults(func=_solve)

    profile = sub.add_parser(
        "profile",
        help="plot solved cables (shape, chord, lowest point, end tensions) to an image",
        description=(
            "Solve one cable, or a family (several values for --x, --z or --L), and draw\n"
            "the strained profile, its chord, the lowest point and the end tensions\n"
            "(jaxcable.plot.cable) to an image file; print the end tensions and sag.\n"
            "Exit code 1 if a cable did not converge, 2 for a usage error."
        ),
        epilog="example:\n  jaxcable profile --x 8 --z -2 --L 8.6 9.5 11 --out family.png\n",
        formatter_class=_Formatter,
    )
    geo = profile.add_argument_group("geometry (one value each, or several for a family)")
    _add_geometry_options(geo, nargs="+", required=True)
    fig = profile.add_argument_group("figure")
    fig.add_argument(
        "-o", "--out", required=True, metavar="FILE", help="image file (.png, .pdf, .svg)"
    )
    fig.add_argument("--n", type=int, default=200, help="points per profile (default %(default)s)")
    fig.add_argument("--sag", action="store_true", help="mark the point of maximum sag")
    fig.add_argument("--no-arrows", action="store_true", help="do not draw the end tensions")
    fig.add_argument("--title", help="axes title (default: the geometry of one cable)")
    fig.add_argument(
        "--dpi", type=float, default=120, help="resolution of raster images (default %(default)s)"
    )
    fig.add_argument(
        "--width", type=float, default=7.0, help="figure width, inches (default %(default)s)"
    )
    fig.add_argument(
        "--height", type=float, default=5.0, help="figure height, inches (default %(default)s)"
    )
    _add_material_options(
        profile, "default: the chapter's steel cable (mu 0.079 kg/m, E 100 GPa,\nA 1.2566e-5 m^2)"
    )
    _add_solver_options(profile)
    profile.set_defaults(func=_profile)
    return parser


class _Signal(BaseException):
    """A termination signal (SIGTERM, SIGHUP) raised where the program is, like Ctrl-C's
    KeyboardInterrupt, so that an unfinished output file is removed on the way out."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


#: Signals that end the program through ``_Signal`` (SIGHUP where there is one).
_TERMINATING = tuple(
    getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name)
)


@contextlib.contextmanager
def _signals_held():
    """Delay SIGINT, SIGTERM and SIGHUP (where the platform can) until the block is done."""
    try:
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, *_TERMINATING})
    except (AttributeError, OSError, ValueError):
        yield
        return
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


#: Signals received during this run, newest last (see ``_check_signals``).
_RECEIVED: list[int] = []


def _raise_signal(signum, frame):
    _RECEIVED.append(signum)
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise _Signal(signum)


def _check_signals() -> None:
    """Raise again for a signal whose exception was swallowed: Python ignores exceptions
    raised inside a garbage-collector callback (JAX has one), where a handler can run."""
    if _RECEIVED:
        signum = _RECEIVED[-1]
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise _Signal(signum)


def _catch_signals() -> dict[int, Any]:
    """Turn SIGINT into KeyboardInterrupt and SIGTERM and SIGHUP into ``_Signal``, each
    also recorded for ``_check_signals``; returns the handlers to restore."""
    _RECEIVED.clear()
    previous = {}
    for signum in (signal.SIGINT, *_TERMINATING):
        try:
            previous[signum] = signal.signal(signum, _raise_signal)
        except (ValueError, OSError):  # not the main thread: leave the signals alone
            pass
    return previous


def _is_broken_pipe(e: BaseException) -> bool:
    return isinstance(e, BrokenPipeError) or (isinstance(e, OSError) and e.errno == errno.EPIPE)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``jaxcable`` command on ``argv`` (``sys.argv[1:]`` when None); returns the
    exit code (the table in the module docstring and ``jaxcable solve --help``). The
    console script calls it through ``run``.

    Usage errors (bad option values, unreadable or malformed files, missing or conflicting
    columns) print one line on stderr and return 2; problems with single rows are data
    (status column, stderr message, exit code 1).
    """
    args = build_parser().parse_args(argv)
    previous = _catch_signals()
    # Start-up (importing JAX, loading programs) allocates much and frees little: no
    # cyclic garbage collection until the first chunk is ready (_resume_gc).
    collecting = gc.isenabled()
    gc.disable()
    _GC_HELD[:] = [collecting]
    try:
        return args.func(args)
    except UsageError as e:
        print(f"jaxcable {args.command}: error: {e}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, _Signal) as e:
        signum = e.signum if isinstance(e, _Signal) else signal.SIGINT
        name = signal.Signals(signum).name
        print(f"jaxcable {args.command}: interrupted ({name})", file=sys.stderr)
        return 128 + signum
    except MemoryError:
        print(
            f"jaxcable {args.command}: error: out of memory (try a smaller --chunk-size)",
            file=sys.stderr,
        )
        return 2
    except OSError as e:
        if _is_broken_pipe(e):  # e.g. `jaxcable solve -i big.csv | head`: as if SIGPIPE
            _silence_stdout()
            return 128 + getattr(signal, "SIGPIPE", 13)
        name = f" {e.filename!r}" if e.filename else ""
        print(f"jaxcable {args.command}: error:{name} {e.strerror or e}", file=sys.stderr)
        return 2
    finally:
        _resume_gc()
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def run() -> int:
    """Entry point of the ``jaxcable`` console script and of ``python -m jaxcable.cli``:
    ``main`` on ``sys.argv``, then its exit code, for a process that ends next.

    Before the process ends, the objects alive are frozen (``gc.freeze``), so that Python's
    shutdown frees them by their reference counts without first searching all of JAX's
    objects for reference cycles, the largest part of a short run's exit. Call ``main``
    instead to run the command inside a process that goes on.

    Example (a shell; ``jaxcable`` is this function)::

        $ jaxcable solve -i cables.csv -o forces.csv --mu 0.079 --E 100e9 --A 1.2566e-5
    """
    code = main()
    gc.freeze()
    return code


#: Whether the cyclic garbage collector was on when ``main`` paused it (empty: not paused).
_GC_HELD: list[bool] = []


def _resume_gc() -> None:
    """Turn the garbage collector back on if ``main`` turned it off (once)."""
    if _GC_HELD and _GC_HELD.pop():
        gc.enable()


def _silence_stdout() -> None:
    # Python would report the broken pipe again when flushing stdout at exit.
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    sys.exit(run())
