"""The ``jaxcable`` command: batch round trips (bit for bit against jit(solve)), bad rows kept
and flagged, exit codes and one-line messages, stdin/stdout piping, Parquet, one cable, plot."""

import csv
import gc
import io
import json
import math
import os
import subprocess
import sys

import jax
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxcable as jc
from jaxcable.cli import main

try:
    import pyarrow  # noqa: F401

    PARQUET_ERROR = "not a readable Parquet file"
except ImportError:  # without the optional dependency, Parquet is a usage error too
    PARQUET_ERROR = "Parquet needs pyarrow"

RESULTS = ("Fx", "Fz", "Fx_O", "Fz_O", "T_end", "T_O", "iterations", "converged", "status")
STEEL = ("0.079", "100e9", "1.2566e-5")
STEEL_FLAGS = ["--mu", STEEL[0], "--E", STEEL[1], "--A", STEEL[2]]


@jax.jit
def _ref_kernel(x, z, L, mu, E, A, g):
    s = jc.solve(x, z, L, jc.Cable(mu, E, A, g))
    return s.Fx, s.Fz, s.Fz_O, s.T, s.T_O, s.iterations, s.status


def reference(x, z, L, mu, E, A, g=9.81):
    """jit(jaxcable.solve) on one cable: the independent reference, float64 (solve's
    per-cable results do not depend on the batch around the cable)."""
    out = _ref_kernel(*(np.full((1,), v, np.float64) for v in (x, z, L, mu, E, A, g)))
    Fx, Fz, Fz_O, T, T_O, it, status = (np.asarray(v)[0].item() for v in out)
    return {
        "Fx": Fx,
        "Fz": Fz,
        "Fx_O": Fx,
        "Fz_O": Fz_O,
        "T_end": T,
        "T_O": T_O,
        "iterations": it,
        "status": jc.status_word(status),
    }


def run(argv, capsys):
    """main(argv) in-process; (exit code, stdout, stderr)."""
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse: --help, bad flag syntax
        rc = e.code
    out, err = capsys.readouterr()
    return rc, out, err


def read_table(text):
    return list(csv.DictReader(io.StringIO(text)))


def good_geometry(n, seed):
    """Cables from the chapter's set and every hard regime, as repr text."""
    sets = jc.testsets.all_sets(max(1, n // 9), seed)
    sets["paper"] = jc.testsets.paper_set(max(1, n // 9), seed)
    rows = []
    for s in sets.values():
        mat = {
            k: np.broadcast_to(np.asarray(getattr(s, k), float), s.x.shape)
            for k in "mu E A g".split()
        }
        for i in range(s.x.size):
            rows.append([repr(float(v[i])) for v in (s.x, s.z, s.L, *mat.values())])
    return rows[:n]


def assert_row_matches_reference(row, columns=("x", "z", "L", "mu", "E", "A", "g"), fixed=None):
    values = {**(fixed or {}), **{c: float(row[c]) for c in columns if c in row}}
    ref = reference(**values)
    for name in RESULTS[:6]:
        got = float(row[name])
        # Bit for bit: the CSV carries shortest round-trip reprs.
        assert got == ref[name] or (math.isnan(got) and math.isnan(ref[name])), (name, row)
    assert int(row["iterations"]) == ref["iterations"]
    assert row["status"] == ref["status"] == "ok"
    assert row["converged"] == "true"


# ---------------------------------------------------------------------------------------
# Round trip with good and bad rows
# ---------------------------------------------------------------------------------------

BAD_ROWS = [  # (cells x, z, L, E; expected fragment of the message)
    (["", "-1", "5", "100e9"], "x is missing"),
    (["abc", "-1", "5", "100e9"], "x = 'abc' is not a number"),
    (["-2", "-1", "5", "100e9"], "x = -2.0 must be > 0"),
    (["0", "-1", "5", "100e9"], "x = 0.0 must be > 0"),
    (["3", "inf", "5", "100e9"], "z = inf must be finite"),
    (["3", "-1", "nan", "100e9"], "L = nan must be finite"),
    (["3", "-1", "-5", "100e9"], "L = -5.0 must be > 0"),
    (["3", "-1", "5", "0"], "E = 0.0 must be > 0"),
    (["3", "-1", "1e400", "100e9"], "L = inf must be finite"),
]


def _mixed_table(tmp_path):
    """A CSV of good rows (all regimes, per-row material) and bad rows, with a blank line,
    a quoted text column and rows of the wrong width. Returns (path, rows, expected)."""
    good = good_geometry(30, seed=5)
    header = ["id", "x", "z", "L", "mu", "E", "A", "g", "note"]
    lines = [",".join(header)]
    expected = []  # per data row: (id, None | message fragment)
    k = 0
    for i, cells in enumerate(good):
        note = '"a, ""quoted"" note"' if i == 3 else f"good {i}"
        lines.append(",".join([str(k), *cells, note]))
        expected.append((str(k), None, len(lines)))
        k += 1
        if i == 10:
            lines.append("")  # a blank line is not a row
        if i % 4 == 1 and BAD_ROWS:
            (x, z, L, E), msg = BAD_ROWS[(i // 4) % len(BAD_ROWS)]
            lines.append(",".join([str(k), x, z, L, "0.079", E, "1.2566e-5", "9.81", "bad"]))
            expected.append((str(k), msg, len(lines)))
            k += 1
    for (x, z, L, E), msg in BAD_ROWS:
        lines.append(",".join([str(k), x, z, L, "0.079", E, "1.2566e-5", "9.81", "bad"]))
        expected.append((str(k), msg, len(lines)))
        k += 1
    lines.append(f"{k},5,-2,8,0.079")  # too few fields
    expected.append((str(k), "expected 9 fields, got 5", len(lines)))
    k += 1
    lines.append(f"{k},5,-2,8,0.079,100e9,1.2566e-5,9.81,x,extra")  # too many
    expected.append((str(k), "expected 9 fields, got 10 (extra: 'extra')", len(lines)))
    path = tmp_path / "cables.csv"
    path.write_text("\n".join(lines) + "\n")
    return path, expected


def test_round_trip_good_and_bad_rows(tmp_path, capsys):
    path, expected = _mixed_table(tmp_path)
    out_path = tmp_path / "tensions.csv"
    rc, out, err = run(["solve", "--input", str(path), "--output", str(out_path), "-q"], capsys)
    assert rc == 1 and out == ""
    table = read_table(out_path.read_text())
    assert list(table[0]) == ["id", "x", "z", "L", "mu", "E", "A", "g", "note", *RESULTS]
    assert [r["id"] for r in table] == [e[0] for e in expected]  # every row, in order
    source = list(csv.reader(io.StringIO(path.read_text())))
    source = [r for r in source[1:] if r]
    err_lines = err.strip().splitlines()
    n_bad = 0
    for row, src, (_, message, line) in zip(table, source, expected, strict=True):
        # The input cells are copied as they were (quotes and all).
        assert list(row.values())[:9] == (src + [""] * 9)[:9]
        if message is None:
            assert_row_matches_reference(row)
            assert not any(e.startswith(f"{path}:{line}:") for e in err_lines)
        else:
            n_bad += 1
            assert row["status"] == "invalid_input" and row["converged"] == "false"
            assert row["iterations"] == "0"
            assert all(row[name] == "nan" for name in RESULTS[:6])
            hits = [e for e in err_lines if e.startswith(f"{path}:{line}: invalid row: ")]
            assert len(hits) == 1 and message in hits[0], (line, message, err_lines)
    assert len(err_lines) == n_bad  # -q: no summary line, only the rows
    assert sum(r["note"] == 'a, "quoted" note' for r in table) == 1


@pytest.mark.slow
def test_chunk_size_changes_no_bit_of_the_output(tmp_path, capsys):
    """--chunk-size 64 and 1000 (full chunks, a padded last chunk, one padded chunk) give
    the bits of jit(jaxcable.solve) on all the rows at once, hard regimes included."""
    sets = jc.testsets.all_sets(25, 11)
    names = ("x", "z", "L", "mu", "E", "A", "g")
    cols = {k: np.concatenate([getattr(s, k) for s in sets.values()]) for k in names}
    n = cols["x"].size
    assert n % 64 and n < 1000
    path = tmp_path / "hard.csv"
    lines = (",".join(repr(float(cols[k][i])) for k in names) for i in range(n))
    path.write_text(",".join(names) + "\n" + "\n".join(lines) + "\n")
    ref = _ref_kernel(*(cols[k] for k in names))
    Fx, Fz, Fz_O, T, T_O, iterations, status = (np.asarray(v) for v in ref)
    expected = {"Fx": Fx, "Fz": Fz, "Fx_O": Fx, "Fz_O": Fz_O, "T_end": T, "T_O": T_O}
    outputs = []
    for chunk in ("64", "1000"):
        rc, out, _ = run(["solve", "-i", str(path), "-q", "--chunk-size", chunk], capsys)
        assert rc in (0, 1)
        got = read_table(out)
        for name, want in expected.items():
            have = np.array([float(r[name]) for r in got])
            np.testing.assert_array_equal(have, want, err_msg=f"{name}, chunk {chunk}")
        assert [int(r["iterations"]) for r in got] == np.where(
            status == jc.Status.INVALID_INPUT, 0, iterations
        ).tolist()
        assert [r["status"] for r in got] == [jc.status_word(c) for c in status.tolist()]
        outputs.append(out)
    assert outputs[0] == outputs[1]


def test_batch_agrees_with_eager_solve(tmp_path, capsys):
    """Eager jaxcable.solve (op by op) differs from jit(solve) by XLA's rewrites, by at
    most a few ulp; the command equals jit(solve) exactly (tested above). 40 rows: the
    program of 64 rows that the round trip above compiled."""
    rows = good_geometry(40, seed=7)
    path = tmp_path / "c.csv"
    path.write_text("x,z,L,mu,E,A,g\n" + "\n".join(",".join(r) for r in rows) + "\n")
    rc, out, _ = run(["solve", "-i", str(path), "-q"], capsys)
    assert rc == 0
    got = read_table(out)
    cols = {
        k: np.array([float(r[j]) for r in rows]) for j, k in enumerate("x z L mu E A g".split())
    }
    sol = jc.solve(
        cols["x"], cols["z"], cols["L"], jc.Cable(cols["mu"], cols["E"], cols["A"], cols["g"])
    )
    for name, ref in (("Fx", sol.Fx), ("Fz", sol.Fz), ("Fz_O", sol.Fz_O), ("T_end", sol.T)):
        np.testing.assert_allclose([float(r[name]) for r in got], ref, rtol=1e-13, atol=0)


@settings(max_examples=20, deadline=None)
@given(
    st.lists(
        st.lists(
            st.sampled_from(["good", "", "abc", "-1", "0", "nan", "inf", "-inf", "1e-3", " 2 "]),
            min_size=3,
            max_size=3,
        ),
        min_size=0,
        max_size=150,
    ),
    st.randoms(use_true_random=False),
)
def test_property_rows_kept_in_order_and_flagged_by_the_rules(cells, rnd):
    """Random tables over a small alphabet of cells, in chunks of 4 rows: each row is in
    the output in order, invalid exactly when a cell breaks the rule of its column (x, L > 0;
    all finite; numbers), and good rows are jit(solve) bit for bit. Good rows after the drawn
    ones make whole chunks, so every example runs the one program of 4 rows."""
    base = [5.0, -2.0, 8.0]
    cells = [*cells, *[["good"] * 3] * (-len(cells) % 4)]
    lines = ["id,x,z,L"]
    expect = []
    for i, row in enumerate(cells):
        text, bad = [], False
        for j, cell in enumerate(row):
            if cell == "good":
                cell = repr(base[j] * (1 + 0.5 * rnd.random()))
            text.append(cell)
            try:
                v = float(cell)
            except ValueError:
                bad = True
                continue
            bad |= not math.isfinite(v) or (j != 1 and v <= 0)
        lines.append(",".join([str(i), *text]))
        expect.append(bad)
    stdin = io.TextIOWrapper(io.BytesIO(("\n".join(lines) + "\n").encode()))
    out, err = io.StringIO(), io.StringIO()
    old = sys.stdin, sys.stdout, sys.stderr
    sys.stdin, sys.stdout, sys.stderr = stdin, out, err
    try:
        rc = main(["solve", "-i", "-", "--chunk-size", "4", *STEEL_FLAGS])
    finally:
        sys.stdin, sys.stdout, sys.stderr = old
    table = read_table(out.getvalue())
    assert [int(r["id"]) for r in table] == list(range(len(cells)))
    assert rc == (1 if any(expect) else 0)
    flagged = {int(e.split(":")[1]) - 2 for e in err.getvalue().splitlines() if "invalid row" in e}
    assert flagged == {i for i, b in enumerate(expect) if b}
    fixed = dict(zip(("mu", "E", "A"), map(float, STEEL), strict=True))
    for row, bad in zip(table, expect, strict=True):
        if bad:
            assert row["status"] == "invalid_input" and row["Fx"] == "nan"
        else:
            assert_row_matches_reference(row, ("x", "z", "L"), fixed)


def test_not_converged_rows_are_reported(tmp_path, capsys):
    rows = good_geometry(27, seed=2)
    path = tmp_path / "c.csv"
    path.write_text("x,z,L,mu,E,A,g\n" + "\n".join(",".join(r) for r in rows) + "\n")
    rc, out, err = run(["solve", "-i", str(path), "--max-iter", "1"], capsys)
    table = read_table(out)
    unconverged = [i for i, r in enumerate(table) if r["status"] == "not_converged"]
    assert unconverged and rc == 1
    for i in unconverged:
        assert table[i]["converged"] == "false" and table[i]["iterations"] == "1"
        assert f"{path}:{i + 2}: not converged after 1 iteration " in err
    assert all(r["status"] in ("ok", "not_converged") for r in table)
    assert f"{len(rows)} rows: {len(rows) - len(unconverged)} ok" in err.splitlines()[-1]


# ---------------------------------------------------------------------------------------
# Material from options, stdin/stdout, subprocess
# ---------------------------------------------------------------------------------------


def _geometry_csv(n=12, seed=11, g_column=False):
    rows = good_geometry(n, seed)
    header = "x,z,L" + (",g" if g_column else "")
    body = [",".join(r[:3] + ([r[6]] if g_column else [])) for r in rows]
    return header + "\n" + "\n".join(body) + "\n"


def test_stdin_stdout_and_material_options(monkeypatch, capsys):
    text = _geometry_csv(g_column=True)
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(text.encode())))
    rc, out, err = run(["solve", "-i", "-", *STEEL_FLAGS], capsys)
    assert rc == 0
    assert f"{len(text.splitlines()) - 1} rows: {len(text.splitlines()) - 1} ok" in err
    table = read_table(out)
    fixed = dict(zip(("mu", "E", "A"), map(float, STEEL), strict=True))
    assert len(table) == len(text.splitlines()) - 1
    for row in table:
        assert_row_matches_reference(row, ("x", "z", "L", "g"), fixed)


@pytest.mark.slow
def test_console_module_pipes_stdin_to_stdout(tmp_path, capsys):
    """``python -m jaxcable.cli`` in a subprocess writes the same bytes as in-process."""
    text = _geometry_csv(n=9, seed=4) + "-1,2,3\n"
    path = tmp_path / "c.csv"
    path.write_text(text)
    rc_in, out_in, _ = run(["solve", "-i", str(path), *STEEL_FLAGS, "-q"], capsys)
    cache = tmp_path / "cache"
    proc = subprocess.run(
        [sys.executable, "-m", "jaxcable.cli", "solve", "-i", "-", *STEEL_FLAGS],
        input=text.encode(),
        capture_output=True,
        timeout=300,
        env={**os.environ, "JAX_PLATFORMS": "cpu", "JAXCABLE_CACHE_DIR": str(cache)},
    )
    assert proc.returncode == rc_in == 1
    assert proc.stdout.decode() == out_in
    err = proc.stderr.decode()
    assert "<stdin>:11: invalid row: x = -1.0 must be > 0" in err
    assert "Traceback" not in err
    # The persistent compilation cache is on by default: the kernel was stored.
    assert any(cache.iterdir())


def test_console_script_runs_main_and_freezes_the_heap_for_exit(monkeypatch, tmp_path, capsys):
    """The installed ``jaxcable`` script is ``cli.run``: ``main`` on ``sys.argv``, its exit
    code, then the live objects frozen (the exit's garbage collection skips them); ``main``
    itself, for callers whose process goes on, freezes nothing."""
    from importlib.metadata import entry_points

    from jaxcable import cli

    (script,) = entry_points(group="console_scripts", name="jaxcable")
    assert script.value == "jaxcable.cli:run"
    path = tmp_path / "c.csv"
    path.write_text("x,z,L\n5,-2,8\n-1,2,3\n")
    argv = ["solve", "-i", str(path), *STEEL_FLAGS, "-q", "--no-cache"]
    assert cli.main(argv) == 1
    expected = capsys.readouterr().out
    assert gc.get_freeze_count() == 0
    monkeypatch.setattr(sys, "argv", ["jaxcable", *argv])
    try:
        assert cli.run() == 1
        frozen = gc.get_freeze_count()
    finally:
        gc.unfreeze()
    assert frozen > 0
    assert capsys.readouterr().out == expected


_NO_JAX = """
import contextlib, io, pathlib, sys, types
# The package's own __init__ imports the solver; this checks the command line module.
pkg = types.ModuleType("jaxcable")
pkg.__path__ = [str(pathlib.Path(sys.argv[1]))]
sys.modules["jaxcable"] = pkg
from jaxcable.cli import main
for argv in (["--help"], ["--version"], ["solve", "--help"], ["solve", "--bogus"],
             ["solve", "--x", "1"], ["solve", "-i", "f.csv", "--chunk-size", "0"]):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as e:
            rc = e.code
    print(" ".join(argv), rc, "jax" in sys.modules, len(out.getvalue()) > 0,
          "numpy" in sys.modules)
"""


def test_help_version_and_usage_errors_import_no_jax():
    package = os.path.dirname(jc.cli.__file__)
    proc = subprocess.run(
        [sys.executable, "-c", _NO_JAX, package], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines == [
        "--help 0 False True False",
        "--version 0 False True False",
        "solve --help 0 False True False",
        "solve --bogus 2 False False False",
        "solve --x 1 2 False False False",
        "solve -i f.csv --chunk-size 0 2 False False False",
    ]


def test_option_choices_are_the_solvers():
    from jaxcable import _guess, _options, _solve, cli
    from jaxcable._io import POSITIVE

    assert cli.METHODS == _options.METHODS and cli.ALGORITHMS == _options.ALGORITHMS
    assert cli.BASES == tuple(_guess.BASES)
    assert frozenset(_solve.POSITIVE) == POSITIVE


def test_cache_flags(monkeypatch, tmp_path):
    from jaxcable.cli import _use_cache

    before = (jax.config.jax_compilation_cache_dir, jax.config.jax_enable_compilation_cache)
    try:
        # A cache directory configured already (here the test suite's) is kept ...
        _use_cache(True)
        assert jax.config.jax_compilation_cache_dir == before[0]
        # ... unless JAXCABLE_CACHE_DIR names one; --no-cache turns the cache off.
        monkeypatch.setenv("JAXCABLE_CACHE_DIR", str(tmp_path / "c"))
        _use_cache(True)
        assert jax.config.jax_compilation_cache_dir == str(tmp_path / "c")
        assert (tmp_path / "c").is_dir()
        _use_cache(False)
        assert jax.config.jax_enable_compilation_cache is False
    finally:
        jax.config.update("jax_compilation_cache_dir", before[0])
        jax.config.update("jax_enable_compilation_cache", before[1])


# ---------------------------------------------------------------------------------------
# Usage errors: exit 2, one line, no traceback
# ---------------------------------------------------------------------------------------


def _usage_cases(tmp_path):
    good = tmp_path / "good.csv"
    good.write_text("x,z,L,mu,E,A\n5,-2,8,0.079,100e9,1.2566e-5\n")
    geo = tmp_path / "geo.csv"
    geo.write_text("x,z,L\n5,-2,8\n")
    (tmp_path / "noL.csv").write_text("x,z,length\n5,-2,8\n")
    (tmp_path / "dup.csv").write_text("x,z,L,x\n5,-2,8,5\n")
    (tmp_path / "clash.csv").write_text("x,z,L,Fx\n5,-2,8,1\n")
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "fake.parquet").write_text("x,z,L\n")
    g, d = str(good), str(geo)
    return [
        (["solve", "-i", str(tmp_path / "missing.csv")], "cannot read"),
        (["solve", "-i", str(tmp_path / "noL.csv"), *STEEL_FLAGS], "missing column 'L'"),
        (["solve", "-i", str(tmp_path / "dup.csv"), *STEEL_FLAGS], "duplicate column 'x'"),
        (["solve", "-i", str(tmp_path / "clash.csv"), *STEEL_FLAGS], "'Fx' is also an output"),
        (["solve", "-i", str(tmp_path / "empty.csv")], "empty input"),
        (["solve", "-i", str(tmp_path / "fake.parquet")], PARQUET_ERROR),
        (["solve", "-i", g, "--mu", "0.1"], "'mu' is both a column and --mu"),
        (["solve", "-i", d, "--mu", "0.1", "--E", "1e9"], "no 'A' column and no --A"),
        (["solve", "-i", d, *STEEL_FLAGS, "--g", "-9.81"], "--g must be > 0"),
        (["solve", "-i", g, "-o", g], "is the input file"),
        (["solve", "-i", g, "-o", str(tmp_path)], "cannot write"),
        (["solve", "-i", g, "--chunk-size", "0"], "--chunk-size must be >= 1"),
        (["solve", "-i", g, "--delimiter", "::"], "--delimiter must be one character"),
        (["solve", "-i", g, "--x", "5"], "--x describes one cable"),
        (["solve", "--x", "5", "--z", "1"], "give --x, --z and --L"),
        (["solve", "--x", "0", "--z", "1", "--L", "2"], "--x must be > 0, got 0.0"),
        (["solve", "--x", "1", "--z", "nan", "--L", "2"], "--z must be finite"),
        (["solve", "--x", "abc"], "argument --x: invalid float value: 'abc'"),
        (["solve", "--x", "1", "--z", "1", "--L", "2", "--max-iter", "0"], "--max-iter"),
        (["solve", "-i", g, "--method", "bisect"], "invalid choice: 'bisect'"),
        (
            ["profile", "--x", "1", "2", "3", "--z", "1", "2", "--L", "3", "--out", "a.png"],
            "same number of values",
        ),
        (["profile", "--x", "1", "--z", "1", "--L", "3"], "the following arguments are required"),
        (["frobnicate"], "invalid choice"),
    ]


def test_usage_errors_exit_2_with_one_line(tmp_path, capsys):
    for argv, fragment in _usage_cases(tmp_path):
        rc, out, err = run(argv, capsys)
        assert rc == 2, (argv, err)
        assert out == "", argv
        lines = err.splitlines()
        assert len(lines) == 1 and fragment in lines[0], (argv, err)
        assert lines[0].startswith("jaxcable"), lines[0]


def test_usage_error_in_subprocess_has_no_traceback(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "jaxcable.cli", "solve", "-i", str(tmp_path / "none.csv")],
        capture_output=True,
        timeout=120,
        env={**os.environ, "JAX_PLATFORMS": "cpu"},
    )
    assert proc.returncode == 2
    assert proc.stderr.decode().strip().splitlines() == [
        f"jaxcable solve: error: cannot read {str(tmp_path / 'none.csv')!r}: "
        "No such file or directory"
    ]


def test_help_is_complete(capsys):
    rc, out, _ = run(["--help"], capsys)
    assert rc == 0 and all(c in out for c in ("solve", "profile", "paper", "examples:"))
    rc, out, _ = run(["solve", "--help"], capsys)
    assert rc == 0
    for word in (
        "--input",
        "--output",
        "--mu",
        "--chunk-size",
        "--float32",
        "exit status",
        "invalid_input",
        "not_converged",
        "Fx_O",
        "Parquet",
        "stdin",
    ):
        assert word in out, word
    rc, out, _ = run(["profile", "--help"], capsys)
    assert rc == 0 and "--out" in out and "--sag" in out
    rc, out, _ = run(["paper", "--help"], capsys)
    assert rc == 0 and "--repeats" in out


# ---------------------------------------------------------------------------------------
# Large file, progress bar, Parquet
# ---------------------------------------------------------------------------------------


def test_1e5_rows_stream_in_chunks(tmp_path, capsys):
    n = 100_000
    s = jc.testsets.paper_set(n, seed=3)
    bad = {17: "abc", 65535: "-1", 65536: "", n - 1: "0"}  # around the chunk boundary
    path = tmp_path / "big.csv"
    with path.open("w") as f:
        f.write("id,x,z,L\n")
        for i, (x, z, L) in enumerate(zip(s.x.tolist(), s.z.tolist(), s.L.tolist(), strict=True)):
            f.write(f"{i},{bad.get(i, repr(x))},{z!r},{L!r}\n")
    out_path = tmp_path / "out.csv"
    rc, _, err = run(["solve", "-i", str(path), "-o", str(out_path), *STEEL_FLAGS], capsys)
    assert rc == 1
    assert f"{n} rows: {n - len(bad)} ok, {len(bad)} invalid_input" in err
    with out_path.open() as f:
        table = list(csv.DictReader(f))
    assert len(table) == n
    assert all(int(r["id"]) == i for i, r in enumerate(table))
    status = [r["status"] for r in table]
    assert {i for i, w in enumerate(status) if w != "ok"} == set(bad)
    fixed = dict(zip(("mu", "E", "A"), map(float, STEEL), strict=True))
    sample = np.random.default_rng(0).choice(n, 150, replace=False).tolist()
    for i in sorted(set(sample + [0, 65534, 65537, n - 2]) - set(bad)):
        assert_row_matches_reference(table[i], ("x", "z", "L"), fixed)


def test_forced_progress_bar(tmp_path, capsys):
    path = tmp_path / "c.csv"
    text = _geometry_csv(n=12)  # 10 rows: the program of 16 rows the Parquet test runs
    path.write_text(text)
    rc, out, err = run(["solve", "-i", str(path), "--progress", *STEEL_FLAGS], capsys)
    assert rc == 0 and len(read_table(out)) == len(text.splitlines()) - 1 == 10
    assert "%|" in err  # the tqdm bar (the summary line has no "%|")


def test_parquet_round_trips(tmp_path, capsys):
    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    src = tmp_path / "c.csv"
    src.write_text(
        "name,x,z,L\n"
        + "".join(f"c{i},{r[0]},{r[1]},{r[2]}\n" for i, r in enumerate(good_geometry(10, seed=9)))
        + "bad,abc,1,2\nbad2,1,,2\n"
    )
    rc_csv, out_csv, _ = run(["solve", "-i", str(src), *STEEL_FLAGS, "-q"], capsys)
    pq_path = tmp_path / "t.parquet"
    rc, _, err = run(["solve", "-i", str(src), "-o", str(pq_path), *STEEL_FLAGS, "-q"], capsys)
    assert rc == rc_csv == 1 and "c.csv:12: invalid row: x = 'abc' is not a number" in err
    t = pq.read_table(pq_path)
    assert t.column_names == ["name", "x", "z", "L", *RESULTS]
    assert t.schema.field("x").type == pa.float64() and t.schema.field("name").type == pa.string()
    assert t.column("x").null_count == 1 and t.column("z").null_count == 1
    csv_table = read_table(out_csv)
    for name in RESULTS[:6]:
        np.testing.assert_array_equal(
            t.column(name).to_numpy(), [float(r[name]) for r in csv_table]
        )
    assert t.column("status").to_pylist() == [r["status"] for r in csv_table]
    # Parquet in (typed columns, a null), CSV out; then Parquet out again.
    typed = pa.table(
        {
            "id": pa.array(range(4), pa.int64()),
            "x": pa.array([5.0, None, 3.0, -1.0]),
            "z": pa.array([-2.0, 1.0, 0.5, 1.0]),
            "L": pa.array([8.0, 3.0, 4.0, 3.0]),
        }
    )
    pq.write_table(typed, tmp_path / "typed.parquet")
    rc, out, err = run(["solve", "-i", str(tmp_path / "typed.parquet"), *STEEL_FLAGS, "-q"], capsys)
    assert rc == 1
    assert "typed.parquet: row 2: invalid row: x is missing" in err
    assert "typed.parquet: row 4: invalid row: x = -1.0 must be > 0" in err
    rows = read_table(out)
    assert [r["id"] for r in rows] == ["0", "1", "2", "3"] and rows[1]["x"] == ""
    assert [r["status"] for r in rows] == ["ok", "invalid_input", "ok", "invalid_input"]
    fixed = dict(zip(("mu", "E", "A"), map(float, STEEL), strict=True))
    assert_row_matches_reference(rows[0], ("x", "z", "L"), fixed)
    assert_row_matches_reference(rows[2], ("x", "z", "L"), fixed)
    out_pq = tmp_path / "typed_out.pq"
    rc, _, _ = run(
        ["solve", "-i", str(tmp_path / "typed.parquet"), "-o", str(out_pq), *STEEL_FLAGS, "-q"],
        capsys,
    )
    back = pq.read_table(out_pq)
    assert back.schema.field("id").type == pa.int64()
    assert back.column("T_end").to_pylist()[2] == float(rows[2]["T_end"])


# ---------------------------------------------------------------------------------------
# One cable, profile
# ---------------------------------------------------------------------------------------


def test_one_cable_summary(capsys):
    argv = ["solve", "--x", "5", "--z", "-2", "--L", "8", *STEEL_FLAGS]
    rc, out, _ = run([*argv, "--json"], capsys)
    assert rc == 0
    record = json.loads(out)
    # jitted whole: one program (eager, each of its operations compiles on its own)
    state = jax.jit(jc.cable_state)(5.0, -2.0, 8.0, jc.Cable(*map(float, STEEL)))
    for name in (
        "Fx",
        "Fz",
        "Fz_O",
        "T_end",
        "T_O",
        "sag",
        "lowest_x",
        "lowest_z",
        "strained_length",
        "angle_end",
        "angle_O",
    ):
        np.testing.assert_allclose(record[name], float(getattr(state, name)), rtol=1e-12)
    assert record["status"] == "ok" and record["input"]["mu"] == 0.079
    rc, text, _ = run(argv, capsys)
    assert rc == 0
    deg = 180 / math.pi
    at_end = next(line for line in text.splitlines() if line.startswith("at (x, z)")).split()[3:]
    at_O = next(line for line in text.splitlines() if line.startswith("at O")).split()[2:]
    assert [float(v) for v in at_end] == pytest.approx(
        [record["Fx"], record["Fz"], record["T_end"], record["angle_end"] * deg], rel=1e-6
    )
    assert [float(v) for v in at_O] == pytest.approx(
        [record["Fx"], record["Fz_O"], record["T_O"], record["angle_O"] * deg], rel=1e-6
    )
    for fragment in (
        "Fx (N)",
        "angle (deg)",
        "lowest point:",
        "max sag:",
        "strained length:",
        f"{record['sag']:.7g} m below the chord",
        "kg/m",
        "status:   ok",
    ):
        assert fragment in text, fragment


def test_profile_writes_an_image(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out = tmp_path / "cable.png"
    rc, text, _ = run(
        [
            "profile",
            "--x",
            "8",
            "--z",
            "-2",
            "--L",
            "9.5",
            "--out",
            str(out),
            "--n",
            "30",
            "--dpi",
            "30",
        ],
        capsys,
    )
    assert rc == 0 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"wrote {out}" in text and "T_end" in text


SEABED_RESULTS = (*RESULTS[:6], "laid_length", *RESULTS[6:])


def test_table_with_a_seabed_is_solve_with_seabed_bit_for_bit(tmp_path, capsys):
    """``--seabed-friction``/``--seabed-depth``: every row is ``jaxcable.solve(...,
    seabed=Seabed(friction, depth))`` of that row, bit for bit (repr round trip), with the
    laid length and the anchor tension; a row whose end is below the seabed is
    invalid_input with its line number, the others go on."""
    rows = [(80.0, 40.0, 100.0), (50.0, 40.0, 100.0), (99.0, 40.0, 100.0), (90.0, -5.0, 100.0)]
    rows += [(60.0 + 3 * i, 10.0 + i, 100.0) for i in range(8)]
    path = tmp_path / "lines.csv"
    path.write_text(
        "x,z,L,id\n" + "".join(f"{x!r},{z!r},{L!r},r{i}\n" for i, (x, z, L) in enumerate(rows))
    )
    flags = ["--mu", "100", "--E", "1e9", "--A", "1e-2", "--g", "1", "--no-cache", "-q"]
    for friction, depth in ((0.5, 0.0), (0.0, 3.0)):
        argv = ["solve", "-i", str(path), *flags, "--seabed-friction", repr(friction)]
        argv += ["--seabed-depth", repr(depth)]
        rc, out, err = run(argv, capsys)
        assert rc == 1
        table = read_table(out)
        assert list(table[0]) == ["x", "z", "L", "id", *SEABED_RESULTS]
        x, z, L = (np.array(c) for c in zip(*rows, strict=True))
        for i, row in enumerate(table):
            if z[i] < -depth:
                assert row["status"] == "invalid_input" and row["Fx"] == "nan"
                assert f"lines.csv:{i + 2}: invalid row: z = -5.0 must be >= " in err
                continue
            one = jc.solve(
                x[i],
                z[i],
                L[i],
                jc.Cable(mu=100.0, E=1e9, A=1e-2, g=1.0),
                seabed=jc.Seabed(friction=friction, depth=depth),
            )
            expected = {
                "Fx": one.Fx,
                "Fz": one.Fz,
                "Fx_O": one.Fx_O,
                "Fz_O": one.Fz_O,
                "T_end": one.T,
                "T_O": one.T_O,
                "laid_length": one.laid_length,
            }
            for name, value in expected.items():
                assert row[name] == repr(float(value)), (i, name)
            assert row["status"] == "ok" and row["converged"] == "true"
            assert int(row["iterations"]) == int(one.iterations)
        assert float(table[1]["laid_length"]) > 0  # the slack line rests on the seabed


def test_seabed_flags_are_checked(tmp_path, capsys):
    path = tmp_path / "c.csv"
    path.write_text("x,z,L\n80,40,100\n")
    flags = ["--mu", "100", "--E", "1e9", "--A", "1e-2"]
    rc, _, err = run(["solve", "-i", str(path), *flags, "--seabed-friction", "-1"], capsys)
    assert rc == 2 and "--seabed-friction must be finite and >= 0, got -1.0" in err
    rc, _, err = run(["solve", "-i", str(path), *flags, "--seabed-depth", "nan"], capsys)
    assert rc == 2 and "--seabed-depth must be finite and >= 0" in err
    rc, _, err = run(["solve", "--x", "8", "--z", "1", "--L", "9", "--seabed"], capsys)
    assert rc == 2 and "--seabed options are for a table" in err


def test_seabed_columns_give_friction_and_depth_per_row(tmp_path, capsys):
    """Columns ``friction`` and ``seabed_depth`` give each row its own seabed (no option
    needed): every good row is ``solve(..., seabed=Seabed(friction_i, depth_i))`` of that
    row, bit for bit; a bad cell makes only its row invalid_input, with its FILE:LINE
    message; a column together with its option is a usage error."""
    rows = [
        ("80.0", "40.0", "0.5", "0.0"),
        ("80.0", "40.0", "0.0", "3.0"),
        ("50.0", "40.0", "3.0", "0.0"),
        ("80.0", "40.0", "-1.0", "0.0"),  # friction < 0
        ("80.0", "40.0", "0.0", "abc"),  # depth not a number
        ("80.0", "-5.0", "0.0", "4.0"),  # the end below this row's seabed
    ]
    path = tmp_path / "sea.csv"
    path.write_text(
        "x,z,L,friction,seabed_depth\n" + "".join(f"{x},{z},100,{c},{d}\n" for x, z, c, d in rows)
    )
    flags = ["--mu", "100", "--E", "1e9", "--A", "1e-2", "--g", "1", "--no-cache", "-q"]
    rc, out, err = run(["solve", "-i", str(path), *flags], capsys)
    assert rc == 1
    table = read_table(out)
    assert list(table[0]) == ["x", "z", "L", "friction", "seabed_depth", *SEABED_RESULTS]
    assert "sea.csv:5: invalid row: friction = -1.0 must be finite and >= 0" in err
    assert "sea.csv:6: invalid row: seabed_depth = 'abc' is not a number" in err
    assert "sea.csv:7: invalid row: z = -5.0 must be >= -4.0" in err
    material = jc.Cable(mu=100.0, E=1e9, A=1e-2, g=1.0)
    for i, (x, z, c, d) in enumerate(rows):
        row = table[i]
        if i >= 3:
            assert row["status"] == "invalid_input" and row["Fx"] == "nan"
            continue
        sea = jc.Seabed(friction=float(c), depth=float(d))
        one = jc.solve(float(x), float(z), 100.0, material, seabed=sea)
        for name, value in (("Fx", one.Fx), ("Fx_O", one.Fx_O), ("laid_length", one.laid_length)):
            assert row[name] == repr(float(value)), (i, name)
        assert row["status"] == "ok"
    assert table[0]["Fx_O"] != table[0]["Fx"]  # this row's friction acted
    rc, _, err = run(["solve", "-i", str(path), *flags, "--seabed-friction", "0.5"], capsys)
    assert rc == 2 and "'friction' is both a column and --seabed-friction" in err
