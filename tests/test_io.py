"""The CSV readers: the fast path (pyarrow) gives the exact reader's chunks, messages and
output bytes, on well-formed files and on files with bad rows (no solving here)."""

import numpy as np
import pytest

from jaxcable import _io
from jaxcable._io import CsvReader, CsvWriter, UsageError, open_reader

pytest.importorskip("pyarrow")


def _results(chunk):
    """Stand-in results that depend on the parsed values (NaN where a row is invalid)."""
    x = np.where(chunk.valid, chunk.values["x"], np.nan)
    n = chunk.size
    return {
        "Fx": x,
        "Fz": chunk.values["z"] * 2,
        "Fx_O": x,
        "Fz_O": chunk.values["L"],
        "T_end": x,
        "T_O": x,
        "iterations": np.arange(n, dtype=np.int32),
        "converged": chunk.valid,
        "status": np.array(["ok"] * n, dtype=object),
    }


def _through(path, out, fast, chunk_size, sanitize=False):
    """Read ``path`` with one reader, write every chunk; (messages, chunk sizes, error)."""
    messages, sizes = [], []
    try:
        reader = open_reader(str(path), "csv", chunk_size=chunk_size, fast=fast)
    except UsageError as e:
        return str(e), None, None
    assert isinstance(reader, _io.FastCsvReader if fast else CsvReader)
    writer = CsvWriter(str(out), reader.columns)
    try:
        for chunk in reader:
            sizes.append(chunk.size)
            for i, problems in sorted(chunk.problems.items()):
                messages.append(f"{chunk.lines[i]}: {'; '.join(problems)}")
            if sanitize:
                _io.defuse_chunk(chunk)
            writer.write(chunk, _results(chunk))
    except UsageError as e:
        writer.abort()
        return str(e), sizes, None
    finally:
        reader.close()
    writer.close()
    return messages, sizes, out.read_bytes()


GOOD = (
    b"x,z,L,name,note\n"
    + b"".join(b"%d.5,-%d,%de1,cable %d,n%d\n" % (i + 1, i, i + 2, i, i) for i in range(40))
    + b'5,-2,8,"quoted, with comma","say ""hi"""\n'
    + b"".join(b"%d,-1,9,=A%d,+x\n" % (i + 1, i) for i in range(30))
)
# Well formed, but with values that break the rules: these stay on the fast path.
BAD_VALUES = (
    b"x,z,L,name\n5,-2,8,a\n0,1,2,b\n5e-324,-2,8,c\nnan,1,2,d\n5,abc,8,e\n1e400,1,2,f\n"
    + b"-3,-2,8,g\n1e-300,-2,8,h\n5, -2 ,8,i\n5,-2,-8e0,j\n+5,-.5,8.,k\n"
)
BAD_ROWS = (
    b"x,z,L,name\n5,-2,8,a\n0,1,2,b\n5,abc,8,c\n7,,9\n\n1e400,1,2,d,extra\n"
    + b"".join(b"%d,-1,9,r%d\n" % (i + 1, i) for i in range(30))
    + b'1,2,3,caf\xe9\n4,-1,7," x "\n'
)


@pytest.mark.parametrize(
    "content",
    [
        GOOD,
        GOOD.replace(b"\n", b"\r\n"),
        b"\xef\xbb\xbf" + GOOD,
        GOOD.rstrip(b"\n"),
        BAD_VALUES,
        BAD_ROWS,
        b"\n\nx,z,L\n1,2,3\n",
        b'x,z,L\n1,2,3\n4,"5\n6,7\n',  # an unclosed quote: a usage error naming its line
        b"x,z,L\n" + b"1,2,3\n" * 50 + b'4,"5"x,6\n',
        b"",
    ],
    ids=[
        "good",
        "crlf",
        "bom",
        "no-final-newline",
        "bad-values",
        "bad-rows",
        "blank-header",
        "unclosed",
        "text-after-quote",
        "empty",
    ],
)
@pytest.mark.parametrize("block", [32, 1 << 22])
def test_fast_reader_gives_the_exact_readers_bytes_and_messages(
    tmp_path, monkeypatch, content, block
):
    monkeypatch.setattr(_io, "FAST_BLOCK", block)  # small blocks: a hand-over mid-file
    path = tmp_path / "in.csv"
    path.write_bytes(content)
    for chunk_size in (7, 1000):
        exact = _through(path, tmp_path / "exact.csv", False, chunk_size)
        fast = _through(path, tmp_path / "fast.csv", True, chunk_size)
        assert fast[0] == exact[0]  # messages (or the usage error), with their lines
        assert fast[2] == exact[2]  # output bytes
        if exact[2] is not None:  # (after a usage error the output is discarded)
            assert sum(fast[1]) == sum(exact[1])
            assert all(s <= chunk_size for s in fast[1])


def test_fast_reader_sanitizes_like_the_exact_reader(tmp_path):
    path = tmp_path / "in.csv"
    path.write_bytes(GOOD)
    exact = _through(path, tmp_path / "exact.csv", False, 16, sanitize=True)
    fast = _through(path, tmp_path / "fast.csv", True, 16, sanitize=True)
    assert fast[2] == exact[2] and b"'=A3" in fast[2]


def test_well_formed_blocks_take_the_pyarrow_path(tmp_path, monkeypatch):
    # The fast path really parses plain blocks with pyarrow (no hand-over to CsvReader).
    path = tmp_path / "in.csv"
    path.write_bytes(b"x,z,L\n" + b"1.5,-2,3e0\n" * 100)
    reader = open_reader(str(path), "csv", chunk_size=64)
    chunks = list(reader)
    reader.close()
    assert [c.size for c in chunks] == [64, 36]
    assert reader._exact is None and chunks[0].text is not None
    # Bad values in a well-formed file: still the fast path, with the exact messages.
    path.write_bytes(BAD_VALUES)
    reader = open_reader(str(path), "csv", chunk_size=64)
    (chunk,) = list(reader)
    reader.close()
    assert reader._exact is None and chunk.text is not None
    assert chunk.problems[1] == ["x = 0.0 must be > 0"]
    assert chunk.problems[4] == ["z = 'abc' is not a number"]
    assert chunks[0].lines[:2] == [2, 3] and chunks[1].lines[-1] == 101
    np.testing.assert_array_equal(chunks[1].values["L"], np.full(36, 3.0))


_SPECIAL = [
    0.0,
    -0.0,
    1.0,
    100.0,
    1e15,
    1e16,
    1.5e17,
    1e-4,
    1e-5,
    0.1,
    2.5e-5,
    5e-324,
    1.7976931348623157e308,
    float("inf"),
    float("-inf"),
    float("nan"),
    12345.678,
]


@pytest.mark.parametrize("float_type", [np.float64, np.float32])
def test_writer_text_is_the_shortest_repr_rule(tmp_path, float_type):
    """Every result cell is written by the rule: the input line as read, then the floats
    as the shortest text reading back to the same number of their dtype (Python's
    ``repr`` of the float64, or of the float32 value's shortest decimal), iterations as
    an int, ``true``/``false``, the status word; each row ends with one newline."""
    rng = np.random.default_rng(3)
    n = 200
    values = np.concatenate(
        [
            _SPECIAL,
            rng.standard_normal(n - len(_SPECIAL))
            * 10.0 ** rng.uniform(-30, 30, n - len(_SPECIAL)),
        ]
    )
    src = tmp_path / "in.csv"
    src.write_bytes(b"x,z,L\n" + b"".join(b"%d,-1,%d\n" % (i + 1, i + 2) for i in range(n)))
    reader = open_reader(str(src), "csv", chunk_size=64)
    out = tmp_path / "out.csv"
    writer = CsvWriter(str(out), reader.columns)
    with np.errstate(over="ignore"):  # the largest values overflow to inf: cells too
        cols = {k: (values * (j + 1)).astype(float_type) for j, k in enumerate(_io.FLOAT_RESULTS)}
    expected = [b"x,z,L," + ",".join(_io.RESULTS).encode()]
    start = 0
    for chunk in reader:
        sl = slice(start, start + chunk.size)
        res = {k: v[sl] for k, v in cols.items()}
        res["iterations"] = np.arange(chunk.size, dtype=np.int32) + start
        res["converged"] = np.arange(chunk.size) % 3 == 0
        res["status"] = np.array(["ok", "not_converged", "overflow"] * 64, object)[: chunk.size]
        writer.write(chunk, res)
        for i in range(chunk.size):
            k = start + i
            if float_type is np.float64:
                cells = [repr(float(cols[c][k])) for c in _io.FLOAT_RESULTS]
            else:  # the shortest decimal that rounds back to the float32 (numpy's repr)
                cells = [str(np.float32(cols[c][k])) for c in _io.FLOAT_RESULTS]
            line = f"{k + 1},-1,{k + 2}," + ",".join(cells)
            line += f",{k},{'true' if i % 3 == 0 else 'false'},"
            line += ["ok", "not_converged", "overflow"][i % 3]
            expected.append(line.encode())
        start += chunk.size
    reader.close()
    writer.close()
    assert out.read_bytes() == b"\n".join(expected) + b"\n"


def test_fast_writer_bytes_are_the_same_on_standard_output(tmp_path, capsysbinary):
    """The whole-chunk path writes UTF-8 bytes under the text layer: to a file and to
    standard output the same bytes, the header first and non-ASCII text as it was read."""
    path = tmp_path / "in.csv"
    lines = [f"{i + 1}.25,-2,9,câble {i}" for i in range(50)]
    path.write_bytes(("x,z,L,name\n" + "\n".join(lines) + "\n").encode())
    outputs = []
    for out in (str(tmp_path / "out.csv"), "-"):
        reader = open_reader(str(path), "csv", chunk_size=16)
        writer = CsvWriter(out, reader.columns)
        for chunk in reader:
            assert chunk.text is not None  # the whole-chunk path
            writer.write(chunk, _results(chunk))
        reader.close()
        writer.close()
        outputs.append((tmp_path / "out.csv").read_bytes() if out != "-" else None)
    outputs[1] = capsysbinary.readouterr().out
    # The written rule: the line as read, then the result cells (repr of each float).
    expected = ["x,z,L,name," + ",".join(_io.RESULTS)]
    for i, line in enumerate(lines):
        x, z, L = float(f"{i + 1}.25"), -2.0, 9.0
        cells = [x, 2 * z, x, L, x, x]
        expected.append(f"{line},{','.join(map(repr, cells))},{i % 16},true,ok")
    assert outputs[0] == outputs[1] == ("\n".join(expected) + "\n").encode()
