"""``jaxcable solve`` and its files under bad input: nothing lost, nothing silently
wrong. Same-file guard through standard input/output, quoted line breaks, atomic outputs,
unclosed quotes, one-line errors instead of tracebacks, the SIGPIPE convention, Parquet
types of empty tables, JSON without NaN, float32 without warnings, --sanitize-formulas.

Expected values come from the written rules and from independent readers and writers (the
standard library's csv module, pyarrow), never from the command under test."""

import csv
import io
import json
import os
import stat
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import jaxcable as jc
from jaxcable.cli import main

STEEL_FLAGS = ["--mu", "0.079", "--E", "100e9", "--A", "1.2566e-5"]
RESULTS = ("Fx", "Fz", "Fx_O", "Fz_O", "T_end", "T_O", "iterations", "converged", "status")


def run(argv, capsys):
    """main(argv) in-process; (exit code, stdout, stderr)."""
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse
        rc = e.code
    out, err = capsys.readouterr()
    return rc, out, err


def csv_text(rows):
    """``rows`` as CSV by the standard library's writer (the independent writer; its
    "\\r\\n" terminator makes it quote fields with \\r or \\n)."""
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\r\n").writerows(rows)
    return buffer.getvalue()


def records(text):
    """The records of CSV ``text`` by the standard library's reader."""
    return list(csv.reader(io.StringIO(text, newline=""), strict=True))


def leftovers(directory, keep):
    """Files in ``directory`` other than ``keep`` (a temporary output left behind)."""
    return sorted(set(os.listdir(directory)) - set(keep))


GOOD = [["5", "-2", "8"], ["3", "1", "4.5"], ["7.5", "-0.5", "9"]]


def one_line_error(rc, err, fragment):
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and fragment in lines[0], err
    assert lines[0].startswith("jaxcable solve: error: "), err
    assert "Traceback" not in err


# ---------------------------------------------------------------------------------------
# 1. Same-file guard, also through standard input and output
# ---------------------------------------------------------------------------------------


def test_same_file_guard_through_stdin(tmp_path, monkeypatch, capsys):
    """`jaxcable solve -i - -o t.csv < t.csv` is refused (exit 2), t.csv untouched."""
    path = tmp_path / "t.csv"
    text = csv_text([["x", "z", "L"], *GOOD])
    path.write_bytes(text.encode())
    with open(path, encoding="utf-8") as stdin:
        monkeypatch.setattr(sys, "stdin", stdin)
        rc, out, err = run(["solve", "-q", "-i", "-", "-o", str(path), *STEEL_FLAGS], capsys)
    one_line_error(rc, err, "is the file on standard input")
    assert path.read_bytes() == text.encode() and out == ""
    assert leftovers(tmp_path, ["t.csv"]) == []


def test_same_file_guard_through_stdout(tmp_path, monkeypatch, capsys):
    """`jaxcable solve -i t.csv >> t.csv` is refused too (the input would grow forever)."""
    path = tmp_path / "t.csv"
    text = csv_text([["x", "z", "L"], *GOOD])
    path.write_bytes(text.encode())
    with open(path, "a", encoding="utf-8") as stdout:
        monkeypatch.setattr(sys, "stdout", stdout)
        rc, _, err = run(["solve", "-q", "-i", str(path), *STEEL_FLAGS], capsys)
    one_line_error(rc, err, "standard output is the input file")
    assert path.read_bytes() == text.encode()


def test_same_file_guard_through_a_link(tmp_path, capsys):
    path = tmp_path / "t.csv"
    text = csv_text([["x", "z", "L"], *GOOD])
    path.write_bytes(text.encode())
    os.link(path, tmp_path / "hard.csv")
    rc, _, err = run(
        ["solve", "-i", str(path), "-o", str(tmp_path / "hard.csv"), *STEEL_FLAGS], capsys
    )
    one_line_error(rc, err, "is the input file")
    assert path.read_bytes() == text.encode()


# ---------------------------------------------------------------------------------------
# 2. Quoted line breaks; property: any text in copied columns round-trips
# ---------------------------------------------------------------------------------------


def test_line_break_in_a_quoted_field_stays_one_record(tmp_path, capsys):
    """Issue 17, item 2: `1,"two\\nlines",5,-2,8` came back as 2 records, shifted."""
    rows = [["id", "note", "x", "z", "L"], ["1", "two\nlines", *GOOD[0]], ["2", "a\rb", *GOOD[1]]]
    rows.append(["3", "crlf\r\nend", *GOOD[2]])
    src = tmp_path / "in.csv"
    src.write_bytes(csv_text(rows).encode())
    rc, out, _ = run(["solve", "-q", "-i", str(src), *STEEL_FLAGS], capsys)
    assert rc == 0
    got = records(out)
    assert len(got) == len(rows)
    assert [r[:5] for r in got] == rows
    assert got[0][5:] == list(RESULTS)


TEXT = st.text(
    alphabet=st.characters(blacklist_categories=("Cs",)),  # any Unicode text but surrogates
    max_size=12,
)
SPECIAL = st.sampled_from(['"', ",", "\n", "\r", "\r\n", '""', " ", "", "\t", "é", "\u2028"])
CELL = st.lists(st.one_of(TEXT, SPECIAL), max_size=4).map("".join)
PROPERTY_ROWS = 4  # the padded width of GOOD's 3 rows: no program of its own


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(st.tuples(CELL, CELL), min_size=1, max_size=PROPERTY_ROWS))
def test_property_copied_text_round_trips_csv_and_parquet(tmp_path, capsys, cells):
    """Random text (commas, quotes, \\n, \\r, Unicode) in copied-through columns comes back
    record for record: CSV -> CSV, CSV -> Parquet, Parquet -> CSV, Parquet -> Parquet.
    Every example has the same number of rows (filler rows after the drawn ones), so all
    are solved by one compiled program, the one of the other small files here."""
    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    cells = [*cells, *[("filler", "")] * (PROPERTY_ROWS - len(cells))]
    expect = list(cells)
    header = ["a", "x", "z", "L", "b"]
    src = tmp_path / "in.csv"
    src.write_bytes(
        csv_text([header, *([a, *GOOD[i % 3], b] for i, (a, b) in enumerate(cells))]).encode()
    )
    src_pq = tmp_path / "in.parquet"
    columns = {"a": [a for a, _ in cells], "b": [b for _, b in cells]}
    columns.update(
        {k: [float(GOOD[i % 3][j]) for i in range(len(cells))] for j, k in enumerate("xzL")}
    )
    pq.write_table(pa.table(columns), src_pq)
    for source in (src, src_pq):
        for out in (tmp_path / "o.csv", tmp_path / "o.parquet"):
            rc, _, err = run(
                ["solve", "-q", "-i", str(source), "-o", str(out), *STEEL_FLAGS], capsys
            )
            assert rc == 0, err
            if out.suffix == ".csv":
                got = records(out.read_bytes().decode())
                names = got[0]
                assert names == [*(header if source is src else columns), *RESULTS]
                ia, ib = names.index("a"), names.index("b")
                assert [(r[ia], r[ib]) for r in got[1:]] == expect
            else:
                table = pq.read_table(out)
                assert table.schema.field("a").type == pa.string()
                pairs = zip(
                    table.column("a").to_pylist(), table.column("b").to_pylist(), strict=True
                )
                assert list(pairs) == expect
            assert leftovers(tmp_path, ["in.csv", "in.parquet", "o.csv", "o.parquet"]) == []


# ---------------------------------------------------------------------------------------
# 3, 4. Atomic outputs; an unclosed quote is a malformed file, named at its line
# ---------------------------------------------------------------------------------------


def _rows(n, start=0):
    return [[str(start + i), *GOOD[i % 3]] for i in range(n)]


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_failed_run_leaves_the_old_output(tmp_path, capsys, fmt):
    """Issue 17, item 3: a malformed record after the first chunk exited 2 with the solved
    chunks written over the old file. Now the old file is untouched, no temporary left."""
    if fmt == "parquet":
        pytest.importorskip("pyarrow")
    src = tmp_path / "in.csv"
    text = csv_text([["id", "x", "z", "L"], *_rows(40)]) + '40,"5,-2,8\r\n'
    text += csv_text(_rows(3, start=41))
    src.write_bytes(text.encode())
    target = tmp_path / f"out.{fmt}"
    target.write_bytes(b"old contents\n")
    os.chmod(target, 0o640)
    # Chunks of 4 rows, 44 in all: the one program of GOOD's padded width.
    argv = ["solve", "-q", "-i", str(src), "-o", str(target), "--chunk-size", "4", *STEEL_FLAGS]
    rc, out, err = run(argv, capsys)
    one_line_error(rc, err, f"{src}:42: malformed CSV: this quoted field is never closed")
    assert target.read_bytes() == b"old contents\n"
    assert leftovers(tmp_path, ["in.csv", target.name]) == []
    # The same input without the bad record replaces the file, keeping its permissions.
    src.write_bytes(text.replace('40,"5,-2,8', "40,5,-2,8").encode())
    rc, _, err = run(argv, capsys)
    assert rc == 0, err
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o640
    if fmt == "csv":
        assert [r[0] for r in records(target.read_text())[1:]] == [str(i) for i in range(44)]
    assert leftovers(tmp_path, ["in.csv", target.name]) == []


def test_new_output_has_the_usual_permissions(tmp_path, capsys):
    src = tmp_path / "in.csv"
    src.write_bytes(csv_text([["x", "z", "L"], *GOOD]).encode())
    old = os.umask(0o027)
    try:
        rc, _, err = run(
            ["solve", "-q", "-i", str(src), "-o", str(tmp_path / "o.csv"), *STEEL_FLAGS], capsys
        )
    finally:
        os.umask(old)
    assert rc == 0, err
    assert stat.S_IMODE(os.stat(tmp_path / "o.csv").st_mode) == 0o640  # 0o666 & ~umask


def test_unclosed_quote_names_the_line_where_it_opened(tmp_path, capsys):
    """Issue 17, item 4: one unclosed quote merged the following rows (up to 128 KiB) into
    one invalid record; 502 rows gave 2. Now: exit 2, the line of the quote, no output."""
    lines = ["id,x,z,L,note", "1,5,-2,8,ok", '2,5,-2,8,"never closed']
    lines += [f"{i},5,-2,8,row {i}" for i in range(3, 503)]
    src = tmp_path / "in.csv"
    src.write_bytes(("\n".join(lines) + "\n").encode())
    target = tmp_path / "out.csv"
    rc, out, err = run(["solve", "-i", str(src), "-o", str(target), *STEEL_FLAGS], capsys)
    one_line_error(rc, err, f"{src}:3: malformed CSV: this quoted field is never closed")
    assert not target.exists() and leftovers(tmp_path, ["in.csv"]) == []
    # A closed multi-line field before it in the same record: the line of the open quote.
    lines[2] = '2,5,-2,"8\n",note,"open'
    src.write_bytes(("id,x,z,L,note,more\n" + "\n".join(lines[1:]) + "\n").encode())
    rc, _, err = run(["solve", "-i", str(src), "-o", str(target), *STEEL_FLAGS], capsys)
    one_line_error(rc, err, f"{src}:4: malformed CSV: this quoted field is never closed")
    # Past csv's field size limit (128 KiB), before the end of the file.
    lines = ["id,x,z,L,note", "1,5,-2,8,ok", '2,5,-2,8,"never closed']
    lines += [f"{i},5,-2,8,{'y' * 100}" for i in range(3, 3000)]
    src.write_bytes(("\n".join(lines) + "\n").encode())
    rc, _, err = run(["solve", "-i", str(src), "-o", str(target), *STEEL_FLAGS], capsys)
    one_line_error(rc, err, f"{src}:3: malformed CSV: this quoted field is never closed")
    # In the header; and a text after a closing quote (strict parsing).
    src.write_bytes(b'x,"z,L\n5,-2,8\n')
    rc, _, err = run(["solve", "-i", str(src), *STEEL_FLAGS], capsys)
    one_line_error(rc, err, f"{src}:1: malformed header: this quoted field is never closed")
    src.write_bytes(b'x,z,L,n\n5,-2,8,ok\n5,-2,8,"a"b\n')
    rc, _, err = run(["solve", "-i", str(src), *STEEL_FLAGS], capsys)
    one_line_error(rc, err, f"{src}:3: malformed CSV: ',' expected after '\"'")


# ---------------------------------------------------------------------------------------
# 9. Tracebacks that are now a row's invalid_input or one line (exit 2)
# ---------------------------------------------------------------------------------------


def test_parquet_integers_beyond_2_53_are_invalid_rows(tmp_path, capsys):
    """ArrowInvalid traceback before. A solver input with no exact float64 is the row's
    invalid_input; a copied-through integer column is kept exactly."""
    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    big = 2**53 + 1  # the first integer with no float64
    table = pa.table(
        {
            "id": pa.array([2**63 - 1, 1, 2, 3], pa.int64()),
            "x": pa.array([5, big, 2**60, 3], pa.int64()),  # 2**60 is exact: valid
            "z": pa.array([-2, 1, 1, 1], pa.int64()),
            "L": pa.array([8, 8, 2**61, 2**64 - 1], pa.uint64()),
        }
    )
    pq.write_table(table, tmp_path / "t.parquet")
    rc, out, err = run(["solve", "-i", str(tmp_path / "t.parquet"), *STEEL_FLAGS, "-q"], capsys)
    assert rc == 1 and "Traceback" not in err
    rows = list(csv.DictReader(io.StringIO(out)))
    assert [r["id"] for r in rows] == [str(2**63 - 1), "1", "2", "3"]
    assert rows[0]["status"] == "ok"
    assert rows[1]["status"] == "invalid_input" and rows[3]["status"] == "invalid_input"
    assert rows[2]["status"] != "invalid_input"
    assert f"t.parquet: row 2: invalid row: x = {big} has no exact float64 value" in err
    assert f"t.parquet: row 4: invalid row: L = {2**64 - 1} has no exact float64 value" in err
    assert len(err.strip().splitlines()) == 2


def test_duplicate_parquet_columns_are_one_line(tmp_path, capsys):
    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    table = pa.Table.from_arrays(
        [pa.array([5.0]), pa.array([-2.0]), pa.array([8.0]), pa.array([1.0])],
        names=["x", "z", "L", "x"],
    )
    pq.write_table(table, tmp_path / "d.parquet")
    rc, _, err = run(["solve", "-i", str(tmp_path / "d.parquet"), *STEEL_FLAGS], capsys)
    one_line_error(rc, err, "duplicate column 'x'")
    table = pa.Table.from_arrays(
        [pa.array([5.0]), pa.array([-2.0]), pa.array([8.0]), pa.array(["a"]), pa.array(["b"])],
        names=["x", "z", "L", "n", "n"],
    )
    pq.write_table(table, tmp_path / "d.parquet")
    rc, _, err = run(["solve", "-i", str(tmp_path / "d.parquet"), *STEEL_FLAGS], capsys)
    one_line_error(rc, err, "duplicate column 'n'")  # to_pydict() would merge them


def test_latin1_text_into_parquet_is_one_line_and_no_file(tmp_path, capsys):
    pq = pytest.importorskip("pyarrow.parquet")
    src = tmp_path / "in.csv"
    # 4 rows (GOOD's padded width, no program of its own).
    src.write_bytes(b"x,z,L,note\n" + b"5,-2,8,ok\n" * 3 + b"5,-2,8,caf\xe9\n")
    target = tmp_path / "out.parquet"
    rc, _, err = run(["solve", "-i", str(src), "-o", str(target), *STEEL_FLAGS], capsys)
    one_line_error(rc, err, f"{src}:5: column 'note' is not UTF-8 text")
    assert not target.exists() and leftovers(tmp_path, ["in.csv"]) == []
    # After four written chunks of 4, over an existing file: the file is untouched.
    src.write_bytes(b"x,z,L,note\n" + b"5,-2,8,ok\n" * 19 + b"5,-2,8,caf\xe9\n")
    target.write_bytes(b"old")
    rc, _, err = run(
        ["solve", "-i", str(src), "-o", str(target), "--chunk-size", "4", *STEEL_FLAGS], capsys
    )
    one_line_error(rc, err, f"{src}:21: column 'note' is not UTF-8 text")
    assert target.read_bytes() == b"old" and leftovers(tmp_path, ["in.csv", target.name]) == []
    # CSV keeps the bytes as they are.
    src.write_bytes(b"x,z,L,note\n" + b"5,-2,8,ok\n" * 3 + b"5,-2,8,caf\xe9\n")
    rc, _, err = run(
        ["solve", "-q", "-i", str(src), "-o", str(tmp_path / "o.csv"), *STEEL_FLAGS], capsys
    )
    assert rc == 0 and b"caf\xe9," in (tmp_path / "o.csv").read_bytes()
    del pq


def test_corrupt_parquet_row_group_leaves_the_old_output(tmp_path, capsys):
    """Exit 2 with the rows of the good row groups written before; now nothing."""
    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    n = 12  # 3 row groups of 4 rows, read in chunks of 4 (GOOD's padded width)
    table = pa.table({"x": [5.0 + i / n for i in range(n)], "z": [-2.0] * n, "L": [8.0] * n})
    path = tmp_path / "in.parquet"
    pq.write_table(table, path, row_group_size=4, compression="none")
    data = bytearray(path.read_bytes())
    start = pq.ParquetFile(path).metadata.row_group(2).column(0).data_page_offset
    data[start : start + 24] = b"\xff" * 24  # the page header of the last row group
    path.write_bytes(bytes(data))
    target = tmp_path / "out.parquet"
    target.write_bytes(b"old")
    argv = ["solve", "-i", str(path), "-o", str(target), "--chunk-size", "4", *STEEL_FLAGS]
    rc, _, err = run(argv, capsys)
    one_line_error(rc, err, "in.parquet: unreadable Parquet data after row 8")
    assert (
        target.read_bytes() == b"old" and leftovers(tmp_path, ["in.parquet", "out.parquet"]) == []
    )


def test_huge_chunk_size_is_a_usage_error(tmp_path, capsys):
    src = tmp_path / "in.csv"
    src.write_bytes(csv_text([["x", "z", "L"], *GOOD]).encode())
    rc, _, err = run(
        ["solve", "-i", str(src), "--chunk-size", "100000000000", *STEEL_FLAGS], capsys
    )
    one_line_error(rc, err, "--chunk-size must be <= 16777216, got 100000000000")


# ---------------------------------------------------------------------------------------
# 10. `-o - | head -1`: the SIGPIPE convention, exit 141
# ---------------------------------------------------------------------------------------


def test_closed_stdout_exits_141_without_a_traceback(tmp_path, monkeypatch, capsys):
    """Exit 1 before (documented as "some row invalid"). The reader of the pipe has gone,
    so writes fail with EPIPE (Python ignores SIGPIPE): 128 + SIGPIPE, nothing printed."""
    src = tmp_path / "in.csv"
    src.write_bytes(csv_text([["id", "x", "z", "L"], *_rows(3000)]).encode())
    read, write = os.pipe()
    os.close(read)
    stdout = open(write, "w", encoding="utf-8")  # noqa: SIM115
    monkeypatch.setattr(sys, "stdout", stdout)
    try:
        # Chunks of 4 rows (GOOD's padded width); the output fills the buffer long before.
        argv = ["solve", "-i", str(src), "-o", "-", "--chunk-size", "4", *STEEL_FLAGS]
        rc, _, err = run(argv, capsys)
    finally:
        monkeypatch.undo()
        try:
            stdout.close()
        except OSError:
            pass
    assert rc == 141 and err == ""


# ---------------------------------------------------------------------------------------
# 11. Leading blank lines, typed empty Parquet, JSON, float32 warnings
# ---------------------------------------------------------------------------------------


def test_blank_lines_before_the_header(tmp_path, capsys):
    """Reported as "empty input" before."""
    src = tmp_path / "in.csv"
    src.write_bytes(b"\n\r\n\nx,z,L\n5,-2,8\n0,1,2\n5,-2,8\n3,1,4.5\n")  # 4 rows: GOOD's width
    rc, out, err = run(["solve", "-q", "-i", str(src), *STEEL_FLAGS], capsys)
    assert rc == 1
    statuses = [r["status"] for r in csv.DictReader(io.StringIO(out))]
    assert statuses == ["ok", "invalid_input", "ok", "ok"]
    assert err.strip() == f"{src}:6: invalid row: x = 0.0 must be > 0"


def test_header_only_csv_to_parquet_types_solver_columns_as_numbers(tmp_path, capsys):
    """A header-only CSV gave string x, z, L; with rows they are float64."""
    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    src = tmp_path / "in.csv"
    src.write_bytes(b"id,x,z,L\n")
    rc, _, err = run(
        ["solve", "-q", "-i", str(src), "-o", str(tmp_path / "e.pq"), *STEEL_FLAGS], capsys
    )
    assert rc == 0, err
    src.write_bytes(b"id,x,z,L\n1,5,-2,8\n2,3,1,4.5\n3,5,-2,8\n")  # GOOD's padded width
    rc, _, err = run(
        ["solve", "-q", "-i", str(src), "-o", str(tmp_path / "f.pq"), *STEEL_FLAGS], capsys
    )
    assert rc == 0, err
    empty, full = pq.read_schema(tmp_path / "e.pq"), pq.read_schema(tmp_path / "f.pq")
    assert empty.field("x").type == pa.float64() and empty.field("id").type == pa.string()
    assert [f.type for f in empty] == [f.type for f in full]
    # A typed Parquet input without rows keeps its types.
    typed = pa.table(
        {
            "id": pa.array([], pa.int64()),
            "x": pa.array([], pa.float32()),
            "z": pa.array([], pa.int32()),
            "L": pa.array([], pa.float64()),
        }
    )
    pq.write_table(typed, tmp_path / "t.pq")
    rc, _, err = run(
        ["solve", "-q", "-i", str(tmp_path / "t.pq"), "-o", str(tmp_path / "g.pq"), *STEEL_FLAGS],
        capsys,
    )
    assert rc == 0, err
    out = pq.read_schema(tmp_path / "g.pq")
    assert [f.type for f in out][:4] == [pa.int64(), pa.float32(), pa.int32(), pa.float64()]


def test_json_has_no_nan_or_infinity(capsys):
    """`--json` printed NaN (not JSON); non-finite numbers are null now. In float32,
    L = 1e300 overflows: invalid_input, forces NaN, and no NumPy warning."""
    argv = ["solve", "--x", "5", "--z", "-2", "--L", "1e300", "--float32", "--json"]
    rc, out, err = run(argv, capsys)

    def reject(name):
        raise ValueError(f"not JSON: {name}")

    record = json.loads(out, parse_constant=reject)
    assert rc == 1 and record["status"] == "invalid_input"
    assert record["Fx"] is None and record["T_end"] is None and err == ""
    assert record["input"]["L"] == 1e300


def test_float32_overflow_is_a_row_message_not_a_warning(tmp_path, capsys):
    src = tmp_path / "in.csv"
    src.write_bytes(b"x,z,L\n5,-2,8\n5,-2,1e300\n")
    rc, out, err = run(["solve", "-q", "--float32", "-i", str(src), *STEEL_FLAGS], capsys)
    assert rc == 1
    assert err.strip().splitlines() == [
        f"{src}:3: invalid row: a value is out of the range of float32"
    ]
    assert [r["status"] for r in csv.DictReader(io.StringIO(out))] == ["ok", "invalid_input"]


# ---------------------------------------------------------------------------------------
# 12. --sanitize-formulas
# ---------------------------------------------------------------------------------------

FORMULAS = ["=1+2", "+A1", "-A1", "@SUM(A1)", "\tTAB", "\rCR", '=HYPERLINK("x")', "-"]
SAFE = ["-2.5", "+3", "-1e-3", "plain", "", " =spaced", "a=b", "+7e2"]
# 16 rows in chunks of 4: the one program of GOOD's padded width.
CHUNK_4 = ["--chunk-size", "4"]


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_sanitize_formulas(tmp_path, capsys, fmt):
    """OWASP's rule: a cell starting with = + - @ tab CR gets a leading ' unless it is a
    number; solver inputs (-2 here) never change; without the flag nothing changes."""
    if fmt == "parquet":
        pytest.importorskip("pyarrow")
    cells = FORMULAS + SAFE
    rows = [[c, *GOOD[i % 3]] for i, c in enumerate(cells)]
    src = tmp_path / "in.csv"
    src.write_bytes(csv_text([["note", "x", "z", "L"], *rows]).encode())
    expect = ["'" + c for c in FORMULAS] + SAFE
    for flag, want in (([], cells), (["--sanitize-formulas"], expect)):
        out = tmp_path / f"o.{fmt}"
        rc, _, err = run(
            ["solve", "-q", "-i", str(src), "-o", str(out), *flag, *CHUNK_4, *STEEL_FLAGS],
            capsys,
        )
        assert rc == 0, err
        if fmt == "csv":
            got = records(out.read_bytes().decode())[1:]
            assert [r[0] for r in got] == want
            assert [r[1:4] for r in got] == [r[1:4] for r in rows]
        else:
            import pyarrow.parquet as pq

            t = pq.read_table(out)
            assert t.column("note").to_pylist() == want
            assert t.column("z").to_pylist() == [float(r[2]) for r in rows]


def test_sanitize_formulas_in_a_parquet_input(tmp_path, capsys):
    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    n = len(FORMULAS + SAFE)
    pq.write_table(
        pa.table(
            {
                "note": FORMULAS + SAFE,
                "x": [5.0] * n,
                "z": [-2.0] * n,
                "L": [8.0] * n,
                "k": [-1] * n,
            }
        ),
        tmp_path / "in.pq",
    )
    rc, out, err = run(
        [
            "solve",
            "-q",
            "-i",
            str(tmp_path / "in.pq"),
            "--sanitize-formulas",
            *CHUNK_4,
            *STEEL_FLAGS,
        ],
        capsys,
    )
    assert rc == 0, err
    got = list(csv.DictReader(io.StringIO(out)))
    assert [r["note"] for r in got] == ["'" + c for c in FORMULAS] + SAFE
    assert {r["k"] for r in got} == {"-1"} and {r["z"] for r in got} == {"-2.0"}


# ---------------------------------------------------------------------------------------
# The contract: --help and the module docstring name every exit code and status
# ---------------------------------------------------------------------------------------


def test_help_and_docstring_state_every_exit_code_and_status(capsys):
    import jaxcable.cli as cli

    rc, out, _ = run(["solve", "--help"], capsys)
    assert rc == 0
    for text in (out, cli.__doc__):
        for status in jc.Status:
            assert status.word in text, status
        for code in ("0", "1", "2", "129", "130", "141", "143"):
            assert f"\n  {code} " in text or f"\n* {code}: " in text, code
        for word in ("SIGPIPE", "SIGINT", "SIGTERM", "temporary", "renamed"):
            assert word in text, word
    assert "--sanitize-formulas" in out and "formula" in out


def test_subnormal_values_are_invalid_rows_as_in_solve(tmp_path, capsys):
    """Issue 17, item 8: a subnormal x (5e-324) was solved as ok by the CLI while eager
    ``solve`` rejected it; the one domain rule (positive normal numbers) now holds for both."""
    src = tmp_path / "in.csv"
    src.write_text("x,z,L\n5e-324,-2,8\n5,-2,8\n1e-300,-2,8\n")
    rc, out, err = run(["solve", "-q", "-i", str(src), *STEEL_FLAGS], capsys)
    assert rc == 1
    statuses = [r["status"] for r in csv.DictReader(io.StringIO(out))]
    assert statuses == ["invalid_input", "ok", "ok"]  # tiny normal x is a vertical cable
    assert err.strip() == f"{src}:2: invalid row: x = 5e-324 must be a normal number " + (
        "(>= 2.225e-308), not subnormal"
    )
    with pytest.raises(ValueError, match="x"):
        jc.solve(5e-324, -2.0, 8.0, jc.Cable(0.079, 100e9, 1.2566e-5))


@pytest.mark.parametrize("tol", ["0", "-1", "nan", "inf", "1", "100"])
def test_tol_flag_follows_the_api_rule(tol, tmp_path, capsys):
    """``--tol 100`` was accepted by the CLI while ``solve(tol=100)`` is rejected."""
    rc, _, err = run(["solve", "--x", "5", "--z", "-2", "--L", "8", "--tol", tol], capsys)
    assert rc == 2
    assert "--tol must be" in err and len(err.strip().splitlines()) == 1


def test_float_cells_through_pyarrow_are_python_repr():
    """The writer's fast float text (pyarrow's cast where it agrees with ``repr``'s plain
    notation) is Python's ``repr`` of every float64: across magnitudes, at the edges of
    ``repr``'s plain notation (1e-4, 1e16), where pyarrow switches to an exponent itself
    (many digits above 1e10), whole numbers, short decimals and special values."""
    import numpy as np

    pytest.importorskip("pyarrow")
    from jaxcable import _io

    rng = np.random.default_rng(11)
    powers = 10.0 ** np.arange(-330, 309)
    values = np.concatenate(
        [
            rng.standard_normal(20_000) * 10.0 ** rng.uniform(-12, 20, 20_000),
            rng.uniform(1e10, 1e16, 5_000),
            np.round(rng.uniform(0, 1e6, 5_000), 3),
            np.floor(rng.uniform(0, 1e17, 1_000)),
            powers,
            np.nextafter(powers, 0.0),
            np.nextafter(powers, np.inf),
            [0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, 1e-4, -1e-4, 1e16, 9999999999999998.0],
        ]
    )
    assert _io._repr_array(values).to_pylist() == [repr(v) for v in values.tolist()]
