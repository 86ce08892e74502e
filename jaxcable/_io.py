"""Batch files for ``jaxcable solve``: streaming CSV/Parquet readers and writers, row checks.

A table of cables is read in chunks of a fixed number of rows, each chunk is checked on the
host (NumPy) row by row, and the results are written chunk by chunk, so memory stays
bounded however long the file is. No row is ever dropped: a row that breaks a rule keeps
its place in the output with NaN forces and ``status = invalid_input``, and a message
naming its line and the rule is collected for stderr.

An output file is written atomically (``AtomicFile``): a temporary file beside it,
renamed onto it only when the run succeeds. Standard output is streamed.

CSV needs only the standard library (with the optional ``pyarrow``, well-formed parts of a
CSV file are parsed by pyarrow, ``FastCsvReader``); Parquet needs ``pyarrow``.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import os
import stat
import sys
from collections.abc import Iterator, Sequence
from typing import IO, Any

from ._lazy import LazyModule

np = LazyModule("numpy", __name__, "np")  # imported at first use: --help needs no NumPy

GEOMETRY = ("x", "z", "L")
MATERIAL = ("mu", "E", "A", "g")
INPUTS = GEOMETRY + MATERIAL
#: Optional per-row columns of mooring lines on a seabed (``Seabed(friction, depth)``): each
#: replaces its option (``--seabed-friction``, ``--seabed-depth``) row by row.
SEABED_COLUMNS = ("friction", "seabed_depth")
#: The input of the domain rule (``jaxcable._inputs``) behind a column of another name.
_RULE_OF = {"seabed_depth": "depth"}
#: The columns read as numbers (the solver inputs and the seabed columns).
NUMERIC = INPUTS + SEABED_COLUMNS
#: Inputs that must be > 0 (as in jaxcable.solve); every input must be finite. Named here
#: so that --help needs no JAX (a test checks it against jaxcable._solve.POSITIVE); the
#: checks themselves call the input layer's rule, jaxcable._inputs.broken_lanes.
POSITIVE = frozenset(("x", "L", "mu", "E", "A", "g"))
_SMALLEST_NORMAL = 2.2250738585072014e-308  # np.finfo(np.float64).smallest_normal
RESULTS = ("Fx", "Fz", "Fx_O", "Fz_O", "T_end", "T_O", "iterations", "converged", "status")
FLOAT_RESULTS = RESULTS[:6]
#: The result columns of mooring lines on a seabed (``jaxcable solve --seabed``): the laid
#: length after the end tensions (``T_O`` is then the anchor tension).
SEABED_RESULTS = (*FLOAT_RESULTS, "laid_length", *RESULTS[6:])
FORMATS = ("csv", "parquet")
_PARQUET_SUFFIXES = (".parquet", ".pq")


class UsageError(Exception):
    """A problem with the command line or with an input file as a whole (exit code 2)."""


def format_for(path: str, given: str | None) -> str:
    """The table format of ``path``: ``given`` if set, else from the suffix (default csv)."""
    if given is not None:
        return given
    return "parquet" if path.lower().endswith(_PARQUET_SUFFIXES) else "csv"


def display_name(path: str) -> str:
    return "<stdin>" if path == "-" else path


def _pyarrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise UsageError("Parquet needs pyarrow: pip install pyarrow") from None
    return pa, pq


# ---------------------------------------------------------------------------------------
# Row checks
# ---------------------------------------------------------------------------------------


def _broken_cells(name: str, values) -> np.ndarray:
    """Mask of the float64 ``values`` of column ``name`` that break its rule, the input
    layer's (``jaxcable._inputs.broken_lanes``; ``seabed_depth`` is ``Seabed``'s depth)."""
    from ._inputs import broken_lanes

    return broken_lanes(_RULE_OF.get(name, name), values, np.float64)


def broken_rule(name: str, value: float) -> str | None:
    """The rule of ``jaxcable.solve`` (``jaxcable._inputs.broken_lanes``, in float64) that
    ``value`` of input ``name`` breaks, or None: every input finite, and those in
    ``POSITIVE`` normal numbers > 0; the seabed columns finite and >= 0."""
    if not _broken_cells(name, np.float64(value)):  # the rule decides; text below
        return None
    if name in SEABED_COLUMNS:
        from ._inputs import rule

        return rule(_RULE_OF.get(name, name))
    if not math.isfinite(value):
        return "must be finite"
    if not value > 0:
        return "must be > 0"
    return f"must be a normal number (>= {_SMALLEST_NORMAL:.4g}), not subnormal"


def check_column(
    name: str, values: np.ndarray, unparsed: np.ndarray, problems: dict[int, list[str]]
) -> None:
    """Add the broken rules of column ``name`` (float64) to ``problems`` (row -> messages).

    The rules are those of ``jaxcable.solve``: finite, and normal numbers > 0 for x, L,
    mu, E, A, g; finite and >= 0 for the seabed columns (``Seabed``'s rule). Cells that
    were not numbers (``unparsed``) are already reported and skipped here.
    """
    report = _broken_cells(name, values) & ~unparsed
    for i, value in zip(np.flatnonzero(report).tolist(), values[report].tolist(), strict=True):
        problems.setdefault(i, []).append(f"{name} = {value!r} {broken_rule(name, value)}")


def parse_text_column(
    name: str, items: Sequence[str | None], problems: dict[int, list[str]]
) -> tuple[np.ndarray, np.ndarray]:
    """Parse a column of text cells as float64 (Python ``float`` syntax, surrounding blanks
    allowed). Returns ``(values, unparsed)``: NaN and True where a cell is empty or not a
    number, which is recorded in ``problems`` (row index -> messages)."""
    try:
        return np.array(list(map(float, items)), dtype=np.float64), np.zeros(len(items), bool)
    except (ValueError, TypeError):
        pass  # some cell is not a number: parse cell by cell (rare, so slow is fine)
    values = np.empty(len(items), np.float64)
    unparsed = np.zeros(len(items), bool)
    for i, item in enumerate(items):
        try:
            values[i] = float(item)  # type: ignore[arg-type]
        except (ValueError, TypeError):
            values[i] = np.nan
            unparsed[i] = True
            if item is None or not str(item).strip():
                message = f"{name} is missing"
            else:
                message = f"{name} = {item!r} is not a number"
            problems.setdefault(i, []).append(message)
    return values, unparsed


# ---------------------------------------------------------------------------------------
# Chunks
# ---------------------------------------------------------------------------------------


@dataclasses.dataclass
class Chunk:
    """A block of consecutive rows of the input table.

    Attributes:
        size: number of rows.
        lines: where each row is, for messages: the line of the file where the record
            starts (CSV, header = line 1) or the 1-based row number (Parquet).
        values: float64 arrays (NaN where a cell is missing or not a number) of the solver
            inputs found in the table.
        unparsed: True where a cell of ``values`` could not be read as a number.
        problems: row index -> list of broken rules.
        rows: the raw text fields of each row (CSV input), or None.
        batch: the pyarrow RecordBatch (Parquet input), or None.
        source: the name of the input (for messages).
        text: the text of each row as read, fields joined by ``delimiter`` with no quoting
            needed (CSV input read by ``FastCsvReader``), or None.
        delimiter: the field separator of ``text``.
    """

    size: int
    lines: list[int]
    values: dict[str, np.ndarray]
    unparsed: dict[str, np.ndarray]
    problems: dict[int, list[str]]
    rows: list[list[str]] | None = None
    batch: Any = None
    source: str = ""  #: the input's name, for messages
    text: list[str] | None = None
    delimiter: str = ","

    def field_rows(self) -> list[list[str]] | None:
        """``rows``, made from ``text`` where the fields were not split yet."""
        if self.rows is None and self.text is not None:
            self.rows = [t.split(self.delimiter) for t in self.text]
            self.text = None
        return self.rows

    @property
    def valid(self) -> np.ndarray:
        ok = np.ones(self.size, bool)
        ok[list(self.problems)] = False
        return ok


def _finish(chunk: Chunk) -> Chunk:
    for name, values in chunk.values.items():
        check_column(name, values, chunk.unparsed[name], chunk.problems)
    return chunk


class _CountingReader(io.RawIOBase):
    """Binary reader that counts the bytes read (for a progress bar in bytes)."""

    def __init__(self, raw: IO[bytes]):
        self.raw = raw
        self.count = 0

    def readable(self) -> bool:
        return True

    def readinto(self, buffer) -> int:
        n = self.raw.readinto(buffer)
        self.count += n or 0
        return n


class CsvReader:
    """Stream a delimited text table in chunks of ``chunk_size`` rows.

    The first record is the header (names stripped of blanks; a UTF-8 byte-order mark is
    ignored). Blank lines are skipped, also before the header. A record with the wrong
    number of fields is reported and padded with empty cells (or cut, the extra fields
    named in the message). Bytes that are not UTF-8 pass through unchanged
    (``surrogateescape``). Parsing is strict: a quote that is never closed, or text after
    a closing quote, is a ``UsageError`` naming the line where the quote opened.
    """

    kind = "csv"

    def __init__(
        self,
        path: str,
        *,
        delimiter: str = ",",
        chunk_size: int = 65536,
        _resume: tuple[Any, list[str], int] | None = None,
    ):
        self.name = display_name(path)
        self.chunk_size = chunk_size
        self._close = path != "-"
        self._counter: _CountingReader | None = None
        self.total_bytes: int | None = None
        #: Lines of the file before the first one this reader's csv.reader sees.
        self._offset = 0
        if _resume is not None:  # the rest of a file whose start FastCsvReader read
            self._counter, columns, self._offset = _resume
            binary = self._counter
        elif path == "-":
            binary = getattr(sys.stdin, "buffer", None)
        else:
            binary = _open_input(path)
            self.total_bytes = _size(path)
        if binary is not None:
            if self._counter is None:
                self._counter = _CountingReader(binary)
            text: IO[str] = io.TextIOWrapper(
                io.BufferedReader(self._counter, 1 << 16),
                encoding="utf-8-sig" if _resume is None else "utf-8",
                errors="surrogateescape",
                newline="",
            )
        else:  # a text stream without a binary layer (e.g. io.StringIO as sys.stdin)
            text = sys.stdin
        self._binary = binary
        self._text = text
        self._delimiter = delimiter
        #: The lines of the record being parsed (to find where an unclosed quote opened).
        self._record: list[str] = []
        self._reader = csv.reader(_recorded(text, self._record), delimiter=delimiter, strict=True)
        if _resume is not None:
            self.columns = columns
            self.ncol = len(columns)
            return
        header: list[str] | None = []
        while header == []:  # blank lines before the header are skipped
            start = self._reader.line_num + 1
            self._record.clear()
            try:
                header = next(self._reader, None)
            except csv.Error as e:
                self.close()
                line, message = self._malformed(start, e)
                raise UsageError(f"{self.name}:{line}: malformed header: {message}") from None
        if header is None:
            self.close()
            raise UsageError(f"{self.name}: empty input (no header line)")
        self.columns = [c.strip() for c in header]
        self.ncol = len(self.columns)

    @property
    def position(self) -> int | None:
        """Bytes read so far (None when unknown)."""
        return None if self._counter is None else self._counter.count

    def close(self) -> None:
        if self._close and self._binary is not None:
            self._binary.close()

    def __iter__(self) -> Iterator[Chunk]:
        index = {name: self.columns.index(name) for name in NUMERIC if name in self.columns}
        ncol, reader, size = self.ncol, self._reader, self.chunk_size
        rows: list[list[str]] = []
        lines: list[int] = []
        bad_width: dict[int, list[str]] = {}
        record = self._record
        offset = self._offset
        previous = reader.line_num + offset
        while True:
            record.clear()
            try:
                row = next(reader, None)
            except csv.Error as e:
                line, message = self._malformed(previous + 1, e)
                raise UsageError(f"{self.name}:{line}: malformed CSV: {message}") from None
            if row is None:
                break
            line, previous = previous + 1, reader.line_num + offset
            if not row:
                continue  # blank line
            if len(row) != ncol:
                message = f"expected {ncol} fields, got {len(row)}"
                if len(row) > ncol:
                    message += f" (extra: {', '.join(map(repr, row[ncol:]))})"
                    row = row[:ncol]
                else:
                    row = row + [""] * (ncol - len(row))
                bad_width[len(rows)] = [message]
            rows.append(row)
            lines.append(line)
            if len(rows) == size:
                yield self._chunk(rows, lines, bad_width, index)
                rows, lines, bad_width = [], [], {}
        if rows:
            yield self._chunk(rows, lines, bad_width, index)

    def _malformed(self, start: int, error: csv.Error) -> tuple[int, str]:
        """(line, message) for a record starting at line ``start`` that did not parse."""
        opened = _open_quote(self._record, self._delimiter)
        if opened is not None:
            return start + opened, f"this quoted field is never closed ({error})"
        return self._reader.line_num + self._offset, str(error)

    def _chunk(self, rows, lines, problems, index) -> Chunk:
        values, unparsed = {}, {}
        for name, j in index.items():
            values[name], unparsed[name] = parse_text_column(name, [r[j] for r in rows], problems)
        return _finish(
            Chunk(len(rows), lines, values, unparsed, problems, rows=rows, source=self.name)
        )


#: Bytes read and parsed at a time by FastCsvReader (the memory it holds, a few times over).
FAST_BLOCK = 1 << 22
#: A number in plain decimal notation, far from the float64 range's ends (at most 20 digits
#: each side of the point, a two-digit exponent): pyarrow's cast reads it as Python's
#: ``float`` does (both round correctly). Other cells go through ``parse_text_column``.
_PLAIN_NUMBER = r"^[+-]?(?:[0-9]{1,20}\.?[0-9]{0,20}|\.[0-9]{1,20})(?:[eE][+-]?[0-9]{1,2})?$"


class _Prepended(io.RawIOBase):
    """A binary stream: ``head`` (bytes), then what ``rest`` reads."""

    def __init__(self, head: bytes, rest: IO[bytes]):
        self._head = memoryview(head)
        self._rest = rest

    def readable(self) -> bool:
        return True

    def readinto(self, buffer) -> int:
        if self._head.nbytes:
            n = min(len(buffer), self._head.nbytes)
            buffer[:n] = self._head[:n]
            self._head = self._head[n:]
            return n
        return self._rest.readinto(buffer)


class FastCsvReader:
    """``CsvReader``'s contract, faster: blocks of whole lines parsed by pyarrow's CSV
    reader (needs pyarrow), the same chunks, values, messages and copied text.

    A block is parsed fast only when it is plainly well formed: UTF-8, every line one
    record of exactly the header's number of fields, no blank line, line breaks ``\n``
    or ``\r\n``. A block with quotes is parsed by Python's ``csv`` module under the same
    conditions. Solver cells in plain decimal notation are converted by pyarrow; any
    other cell of a column goes through ``parse_text_column`` (so its message is the
    exact reader's). At the first block that is not plainly well formed (or a header that
    is not), the rest of the input is read by ``CsvReader`` from the start of that block,
    which gives every message, line number and usage error of the exact reader. Memory
    is bounded by a few blocks (``FAST_BLOCK`` bytes) and one chunk.
    """

    kind = "csv"

    def __init__(self, path: str, *, delimiter: str = ",", chunk_size: int = 65536):
        import pyarrow.csv  # noqa: F401 (ImportError: the caller uses CsvReader)

        self.name = display_name(path)
        self.chunk_size = chunk_size
        self._path = path
        self._delimiter = delimiter
        self.total_bytes: int | None = None
        if path == "-":
            binary = getattr(sys.stdin, "buffer", None)
            if binary is None:
                raise ValueError("text-only standard input")  # the caller uses CsvReader
            self._close = False
        else:
            binary = _open_input(path)
            self.total_bytes = _size(path)
            self._close = True
        self._binary = binary
        self._counter = _CountingReader(binary)
        self._exact: CsvReader | None = None
        self._eof = False
        first = self._read_block(b"")
        body = first[3:] if first.startswith(b"\xef\xbb\xbf") else first
        end = body.find(b"\n")
        header = body if end < 0 else body[:end]
        header = header[:-1] if header.endswith(b"\r") else header
        try:
            names = header.decode("utf-8")
        except UnicodeDecodeError:
            names = None
        if not names or not names.strip() or '"' in names or "\r" in names:
            self._hand_over(first, 0, header=True)  # the exact reader reads the header
            self.columns, self.ncol = self._exact.columns, self._exact.ncol
            return
        self.columns = [c.strip() for c in names.split(delimiter)]
        self.ncol = len(self.columns)
        self._rest = b"" if end < 0 else body[end + 1 :]

    @property
    def position(self) -> int:
        """Bytes read so far."""
        return self._counter.count

    def close(self) -> None:
        if self._close:
            self._binary.close()

    def _read_block(self, carry: bytes) -> bytes:
        """``carry`` and up to ``FAST_BLOCK`` more bytes of the input."""
        parts = [carry]
        size, want = len(carry), len(carry) + FAST_BLOCK
        while size < want and not self._eof:
            data = self._counter.read(want - size)
            if not data:
                self._eof = True
                break
            parts.append(data)
            size += len(data)
        return b"".join(parts)

    def _hand_over(self, unread: bytes, lines_before: int, header: bool = False) -> None:
        """Read ``unread`` and the rest of the input with the exact ``CsvReader``."""
        stream = _CountingReader(_Prepended(unread, self._counter))
        if header:
            self._exact = _exact_from_start(
                self.name, stream, self._delimiter, self.chunk_size, self._close, self._binary
            )
            return
        self._exact = CsvReader(
            self._path,
            delimiter=self._delimiter,
            chunk_size=self.chunk_size,
            _resume=(stream, self.columns, lines_before),
        )
        self._exact.name = self.name
        self._exact._close = False

    def __iter__(self) -> Iterator[Chunk]:
        if self._exact is not None:
            yield from self._exact
            return
        pending: list[Chunk] = []
        held = 0
        line = 2  # the first record after the header
        carry = self._rest
        while True:
            block = self._read_block(carry)
            if not block:
                break
            cut = len(block) if self._eof else block.rfind(b"\n") + 1
            if cut == 0:  # a line longer than a block: read on
                carry = block
                if not self._eof:
                    continue
                cut = len(block)
            block, carry = block[:cut], block[cut:]
            parsed = self._parse(block, line)
            if parsed is None:
                yield from _rechunk(pending, self.chunk_size, final=True)
                self._hand_over(block + carry, line - 1)
                yield from self._exact
                return
            line += parsed.size
            pending.append(parsed)
            held += parsed.size
            if held >= self.chunk_size:
                yield from _rechunk(pending, self.chunk_size, final=False)
                held = sum(c.size for c in pending)
            if self._eof and not carry:
                break
        yield from _rechunk(pending, self.chunk_size, final=True)

    def _parse(self, block: bytes, first_line: int) -> Chunk | None:
        """``block`` (whole lines) as one chunk, or None if it is not plainly well formed."""
        try:
            text = block.decode("utf-8")
        except UnicodeDecodeError:
            return None
        lines = text.split("\n")
        if lines[-1] == "":
            lines.pop()
        if "\r" in text:
            if text.count("\r") != text.count("\r\n"):
                return None
            lines = [t[:-1] for t in lines]
        n = len(lines)
        d = self._delimiter
        index = {name: self.columns.index(name) for name in NUMERIC if name in self.columns}
        if '"' in text:
            return self._parse_quoted(text, lines, first_line, index)
        if text.count(d) != n * (self.ncol - 1):
            return None  # a blank line or a record with the wrong number of fields
        # (pyarrow below rejects any other record with the wrong number of fields)
        import pyarrow as pa
        import pyarrow.compute as pc
        import pyarrow.csv as pacsv

        try:
            table = pacsv.read_csv(
                pa.py_buffer(block),
                read_options=pacsv.ReadOptions(
                    column_names=[f"c{j}" for j in range(self.ncol)], block_size=len(block) + 1
                ),
                parse_options=pacsv.ParseOptions(
                    delimiter=d,
                    quote_char=False,
                    double_quote=False,
                    escape_char=False,
                    newlines_in_values=False,
                    ignore_empty_lines=False,
                ),
                convert_options=pacsv.ConvertOptions(
                    include_columns=[f"c{j}" for j in index.values()],
                    column_types={f"c{j}": pa.string() for j in index.values()},
                    strings_can_be_null=False,
                ),
            )
        except (pa.ArrowInvalid, OSError):
            return None
        if table.num_rows != n:
            return None
        problems: dict[int, list[str]] = {}
        values, unparsed = {}, {}
        for name, j in index.items():
            column = table.column(f"c{j}")
            numbers = None
            if pc.all(pc.match_substring_regex(column, _PLAIN_NUMBER)).as_py() is not False:
                try:
                    numbers = pc.cast(column, pa.float64()).to_numpy()
                except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
                    numbers = None
            if numbers is None:
                values[name], unparsed[name] = parse_text_column(name, column.to_pylist(), problems)
            else:
                values[name] = np.asarray(numbers, np.float64)
                unparsed[name] = np.zeros(n, bool)
        chunk = Chunk(n, list(range(first_line, first_line + n)), values, unparsed, problems)
        chunk.source = self.name
        chunk.text = lines
        chunk.delimiter = d
        return _finish(chunk)

    def _parse_quoted(self, text, lines, first_line, index) -> Chunk | None:
        """A block with quotes, through Python's csv module (one record per line)."""
        try:
            rows = list(csv.reader(lines, delimiter=self._delimiter, strict=True))
        except csv.Error:
            return None
        if len(rows) != len(lines) or any(len(r) != self.ncol for r in rows):
            return None
        problems: dict[int, list[str]] = {}
        values, unparsed = {}, {}
        for name, j in index.items():
            values[name], unparsed[name] = parse_text_column(name, [r[j] for r in rows], problems)
        n = len(rows)
        lines_ = list(range(first_line, first_line + n))
        return _finish(Chunk(n, lines_, values, unparsed, problems, rows=rows, source=self.name))


def _exact_from_start(name, stream, delimiter, chunk_size, close, binary) -> CsvReader:
    """A ``CsvReader`` reading ``stream`` from its start (header included)."""
    reader = CsvReader.__new__(CsvReader)
    reader.name = name
    reader.chunk_size = chunk_size
    reader._close = False
    reader._offset = 0
    reader.total_bytes = None
    reader._counter = stream
    reader._binary = None
    text = io.TextIOWrapper(
        io.BufferedReader(stream, 1 << 16),
        encoding="utf-8-sig",
        errors="surrogateescape",
        newline="",
    )
    reader._text = text
    reader._delimiter = delimiter
    reader._record = []
    reader._reader = csv.reader(_recorded(text, reader._record), delimiter=delimiter, strict=True)
    header: list[str] | None = []
    while header == []:
        start = reader._reader.line_num + 1
        reader._record.clear()
        try:
            header = next(reader._reader, None)
        except csv.Error as e:
            if close:
                binary.close()
            line, message = reader._malformed(start, e)
            raise UsageError(f"{name}:{line}: malformed header: {message}") from None
    if header is None:
        if close:
            binary.close()
        raise UsageError(f"{name}: empty input (no header line)")
    reader.columns = [c.strip() for c in header]
    reader.ncol = len(reader.columns)
    return reader


def _rechunk(pending: list[Chunk], size: int, *, final: bool) -> Iterator[Chunk]:
    """Chunks of exactly ``size`` rows cut from the chunks in ``pending`` (in place: what
    is left stays there), the last shorter one too when ``final``."""
    while pending and (final or sum(c.size for c in pending) >= size):
        parts, taken = [], 0
        while pending and taken < size:
            c = pending[0]
            if taken + c.size <= size:
                parts.append(pending.pop(0))
                taken += c.size
            else:
                head, tail = _split(c, size - taken)
                parts.append(head)
                pending[0] = tail
                taken = size
        yield parts[0] if len(parts) == 1 else _join(parts)


def _split(c: Chunk, k: int) -> tuple[Chunk, Chunk]:
    """The first ``k`` rows of ``c`` and the rest."""

    def part(lo, hi):
        out = Chunk(
            hi - lo,
            c.lines[lo:hi],
            {n: v[lo:hi] for n, v in c.values.items()},
            {n: v[lo:hi] for n, v in c.unparsed.items()},
            {i - lo: m for i, m in c.problems.items() if lo <= i < hi},
            rows=None if c.rows is None else c.rows[lo:hi],
            source=c.source,
        )
        out.text = None if c.text is None else c.text[lo:hi]
        out.delimiter = c.delimiter
        return out

    return part(0, k), part(k, c.size)


def _join(parts: list[Chunk]) -> Chunk:
    """One chunk of the rows of ``parts``, in order."""
    problems: dict[int, list[str]] = {}
    base = 0
    for c in parts:
        problems.update({base + i: m for i, m in c.problems.items()})
        base += c.size
    lines = [line for c in parts for line in c.lines]
    out = Chunk(
        base,
        lines,
        {n: np.concatenate([c.values[n] for c in parts]) for n in parts[0].values},
        {n: np.concatenate([c.unparsed[n] for c in parts]) for n in parts[0].unparsed},
        problems,
        source=parts[0].source,
    )
    out.delimiter = parts[0].delimiter
    if all(c.text is not None for c in parts):
        out.text = [t for c in parts for t in c.text]
    else:
        out.rows = [r for c in parts for r in c.field_rows()]
    return out


def _recorded(lines: Iterator[str], record: list[str]) -> Iterator[str]:
    """The lines of ``lines``, each also appended to ``record`` (cleared by the caller)."""
    for line in lines:
        record.append(line)
        yield line


def _open_quote(lines: Sequence[str], delimiter: str) -> int | None:
    """Index in ``lines`` (one CSV record) of the line where a quoted field opens and is
    never closed, or None when every quoted field is closed."""
    opened = None
    field_start = True
    for k, line in enumerate(lines):
        i, n = 0, len(line)
        while i < n:
            c = line[i]
            if opened is not None:
                if c == '"':
                    if i + 1 < n and line[i + 1] == '"':
                        i += 1  # a doubled quote inside the field
                    else:
                        opened = None
                        field_start = False
            elif c == '"' and field_start:
                opened = k
            else:
                field_start = c == delimiter or c in "\r\n"
            i += 1
    return opened


class ParquetReader:
    """Stream a Parquet table in record batches of ``chunk_size`` rows (needs pyarrow).

    Numeric solver columns are read as float64 (null = missing); text columns are parsed
    like CSV cells. Standard input is read whole first (Parquet needs to seek).
    """

    kind = "parquet"

    def __init__(self, path: str, *, chunk_size: int = 65536):
        pa, pq = _pyarrow()
        self._pa = pa
        self.name = display_name(path)
        self.chunk_size = chunk_size
        source: Any = path
        if path == "-":
            stream = getattr(sys.stdin, "buffer", None)
            if stream is None:
                raise UsageError("cannot read Parquet from a text-only standard input")
            source = io.BytesIO(stream.read())
        else:
            _open_input(path).close()
        try:
            self._file = pq.ParquetFile(source)
        except (pa.ArrowException, OSError) as e:
            raise UsageError(f"{self.name}: not a readable Parquet file ({_one_line(e)})") from None
        self.schema = self._file.schema_arrow
        self.columns = list(self.schema.names)
        duplicate = next((c for i, c in enumerate(self.columns) if c in self.columns[:i]), None)
        if duplicate is not None:
            raise UsageError(f"{self.name}: duplicate column {duplicate!r}")
        self.total_rows = self._file.metadata.num_rows
        self.total_bytes = None
        #: The solver inputs in the table -> True for a text column (parsed like CSV cells).
        self._inputs: dict[str, bool] = {}
        for name in NUMERIC:
            if name in self.columns:
                t = self.schema.field(name).type
                text = pa.types.is_string(t) or pa.types.is_large_string(t)
                if not (text or pa.types.is_integer(t) or pa.types.is_floating(t)):
                    raise UsageError(f"{self.name}: column {name!r} has type {t}, not numbers")
                self._inputs[name] = text
        self._rows_read = 0

    @property
    def position(self) -> int:
        return self._rows_read

    def close(self) -> None:
        self._file.close()

    def __iter__(self) -> Iterator[Chunk]:
        pa = self._pa
        start = 0
        batches = self._file.iter_batches(batch_size=self.chunk_size)
        while True:
            try:
                batch = next(batches, None)
            except (pa.ArrowException, OSError) as e:  # a corrupt page or row group
                raise UsageError(
                    f"{self.name}: unreadable Parquet data after row {start} ({_one_line(e)})"
                ) from None
            if batch is None:
                break
            n = batch.num_rows
            problems: dict[int, list[str]] = {}
            values, unparsed = {}, {}
            for name, text in self._inputs.items():
                column = batch.column(name)
                if text:
                    values[name], unparsed[name] = parse_text_column(
                        name, column.to_pylist(), problems
                    )
                    continue
                null = np.asarray(column.is_null().to_numpy(zero_copy_only=False), bool)
                for i in np.flatnonzero(null).tolist():
                    problems.setdefault(i, []).append(f"{name} is missing")
                data = column.cast(pa.float64(), safe=False).fill_null(math.nan)
                values[name] = np.asarray(data.to_numpy(zero_copy_only=False), np.float64)
                if pa.types.is_integer(column.type):
                    inexact = _inexact_integers(name, column, problems)
                    if inexact.any():
                        values[name] = np.where(inexact, math.nan, values[name])
                        null = null | inexact
                unparsed[name] = null
            lines = list(range(start + 1, start + n + 1))
            start += n
            self._rows_read = start
            yield _finish(Chunk(n, lines, values, unparsed, problems, batch=batch))


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split())


def _inexact_integers(name: str, column: Any, problems: dict[int, list[str]]) -> np.ndarray:
    """True where an integer cell has no exact float64 (beyond 2**53), recorded in
    ``problems``; reading it would change the number."""
    ints = column.fill_null(0).to_numpy(zero_copy_only=False)
    big = np.flatnonzero((ints > 2**53) | (ints < -(2**53))).tolist()
    inexact = np.zeros(len(ints), bool)
    for i in big:
        value = int(ints[i])
        if float(value) != value:  # exact comparison of int and float
            inexact[i] = True
            problems.setdefault(i, []).append(f"{name} = {value} has no exact float64 value")
    return inexact


def open_reader(
    path: str, fmt: str, *, delimiter: str = ",", chunk_size: int = 65536, fast: bool = True
) -> CsvReader | FastCsvReader | ParquetReader:
    """A streaming reader for ``path`` (``-`` is standard input) in format ``fmt``; CSV
    through ``FastCsvReader`` when pyarrow is installed and ``fast`` (the same output as
    ``CsvReader``, the exact reader)."""
    if fmt == "parquet":
        return ParquetReader(path, chunk_size=chunk_size)
    if fast:
        try:
            return FastCsvReader(path, delimiter=delimiter, chunk_size=chunk_size)
        except (ImportError, ValueError):  # no pyarrow, or a text-only standard input
            pass
    return CsvReader(path, delimiter=delimiter, chunk_size=chunk_size)


def _open_input(path: str) -> IO[bytes]:
    try:
        return open(path, "rb")  # noqa: SIM115 (closed by the reader)
    except OSError as e:
        raise UsageError(f"cannot read {path!r}: {e.strerror or e}") from None


def _size(path: str) -> int | None:
    try:
        return os.path.getsize(path) or None
    except OSError:
        return None


def where(reader: CsvReader | ParquetReader, line: int) -> str:
    """``name:line`` for CSV, ``name: row N`` for Parquet (for messages)."""
    if reader.kind == "csv":
        return f"{reader.name}:{line}"
    return f"{reader.name}: row {line}"


# ---------------------------------------------------------------------------------------
# Writers
# ---------------------------------------------------------------------------------------


def _float_results(results: dict[str, np.ndarray]) -> tuple[str, ...]:
    """The float columns of ``results``, in output order."""
    return (*FLOAT_RESULTS, "laid_length") if "laid_length" in results else FLOAT_RESULTS


#: Chunks of fewer rows are formatted in Python unless pyarrow is imported already:
#: importing it costs more than it saves on them (the bytes are the same either way).
ARROW_MIN_ROWS = 20_000


def _use_arrow(rows: int) -> bool:
    """Whether to format ``rows`` result rows with pyarrow (installed, and worth it)."""
    if rows < ARROW_MIN_ROWS and "pyarrow" not in sys.modules:
        return False
    try:
        import pyarrow  # noqa: F401
        import pyarrow.compute  # noqa: F401
    except ImportError:
        return False
    return True


def _result_text(results: dict[str, np.ndarray]) -> list[list[str]]:
    """Result columns as text; floats in the shortest text that reads back to the same
    number of their dtype (``repr`` for float64)."""
    if _use_arrow(len(results["status"])):
        return [column.to_pylist() for column in _result_arrays(results)]
    floats = _float_results(results)
    text = {}
    for name in floats:
        if name == "Fx_O" and results["Fx_O"] is results["Fx"]:
            text[name] = text["Fx"]  # the same numbers: format once
        elif results[name].dtype == np.float32:
            text[name] = results[name].astype(str).tolist()  # shortest float32 repr
        else:
            # float.__repr__ is repr for floats, without the builtin's dispatch per value.
            text[name] = list(map(float.__repr__, results[name].astype(np.float64).tolist()))
    columns = [text[name] for name in floats]
    columns.append(list(map(int.__repr__, results["iterations"].tolist())))
    columns.append(np.where(results["converged"], "true", "false").tolist())
    columns.append(list(results["status"]))
    return columns


def _result_arrays(results: dict[str, np.ndarray]) -> list[Any]:
    """``_result_text``'s columns as pyarrow ``large_string`` arrays (needs pyarrow)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    large = pa.large_string()
    text = {}
    floats = _float_results(results)
    for name in floats:
        if name == "Fx_O" and results["Fx_O"] is results["Fx"]:
            text[name] = text["Fx"]  # the same numbers: format once
        elif results[name].dtype == np.float32:
            text[name] = pa.array(results[name].astype(str), large)  # shortest float32 repr
        else:
            text[name] = _repr_array(results[name].astype(np.float64))
    columns = [text[name] for name in floats]
    columns.append(pc.cast(pa.array(np.asarray(results["iterations"], np.int64)), large))
    true, false = pa.scalar("true", large), pa.scalar("false", large)
    columns.append(pc.if_else(pa.array(np.asarray(results["converged"], bool)), true, false))
    columns.append(pa.array(np.asarray(results["status"], object), large))
    return columns


def _repr_array(values: np.ndarray) -> Any:
    """``repr`` of each float64 of ``values`` as a pyarrow ``large_string`` array: its cast
    to text (the same shortest digits) serves the values that ``repr`` writes in plain
    notation with a fraction (finite, not whole, ``1e-4 <= |v| < 1e16``) where pyarrow wrote
    them without an exponent too; ``repr`` itself writes the others (exponents, ``.0``,
    ``inf``, ``nan``)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    large = pa.large_string()
    cast = pc.cast(pa.array(values), large)
    with np.errstate(invalid="ignore"):
        magnitude = np.abs(values)
        plain = (magnitude >= 1e-4) & (magnitude < 1e16) & (values != np.floor(values))
    # pyarrow writes some of those with an exponent too (its rule is not repr's).
    plain &= ~pc.match_substring(cast, "e").to_numpy(zero_copy_only=False)
    others = np.flatnonzero(~plain)
    if others.size == 0:
        return cast
    fixed = pa.array(list(map(float.__repr__, values[others].tolist())), large)
    return pc.replace_with_mask(cast, pa.array(~plain), fixed)


def _joined_lines(text: list[str], results: dict[str, np.ndarray], delimiter: str) -> Any:
    """Each line of ``text`` (fields joined by ``delimiter``, no quoting needed), the
    delimiter and its result cells, each line ended by ``\n``, as UTF-8 bytes (a
    buffer): whole columns joined by pyarrow when installed."""
    if not _use_arrow(len(text)):
        lines = map(delimiter.join, zip(text, *_result_text(results), strict=True))
        return ("\n".join(lines) + "\n").encode("utf-8", "surrogateescape")
    import pyarrow as pa
    import pyarrow.compute as pc

    large = pa.large_string()
    columns = [pa.array(text, large), *_result_arrays(results)]
    rows = pc.binary_join_element_wise(*columns, pa.scalar(delimiter, large))
    del columns
    ended = pc.binary_join_element_wise(rows, pa.scalar("", large), pa.scalar("\n", large))
    if ended.null_count:  # none expected: every cell is text
        raise AssertionError("a null output cell")
    offsets = np.frombuffer(ended.buffers()[1], np.int64)[ended.offset :]
    start, end = int(offsets[0]), int(offsets[len(ended)])
    return memoryview(ended.buffers()[2])[start:end]


def _cell_text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


class AtomicFile:
    """A file written under a temporary name beside ``path`` and renamed onto ``path`` by
    ``commit`` (after ``fsync``), so that ``path`` holds either its old contents (or
    nothing) or the complete new file, never a part. ``discard`` removes the temporary
    file. A path that is not a regular file (``/dev/null``, a FIFO) is written in place.
    """

    def __init__(self, path: str, *, binary: bool):
        self.path = os.path.realpath(path)  # a symbolic link keeps pointing at the result
        self.temp: str | None = None
        try:
            st: os.stat_result | None = os.stat(self.path)
        except FileNotFoundError:
            st = None
        except OSError as e:
            raise UsageError(f"cannot write {path!r}: {e.strerror or e}") from None
        mode = "wb" if binary else "w"
        text = {} if binary else {"encoding": "utf-8", "errors": "surrogateescape", "newline": ""}
        try:
            if st is not None and stat.S_ISDIR(st.st_mode):
                raise IsADirectoryError(21, "Is a directory")
            if st is not None and not stat.S_ISREG(st.st_mode):
                self.file = open(path, mode, **text)  # noqa: SIM115 (a device or FIFO)
                return
            import tempfile

            directory, base = os.path.split(self.path)
            fd, self.temp = tempfile.mkstemp(prefix=f".{base}.", suffix=".tmp", dir=directory)
        except OSError as e:
            raise UsageError(f"cannot write {path!r}: {e.strerror or e}") from None
        if st is not None:
            permissions = stat.S_IMODE(st.st_mode)
        else:
            umask = os.umask(0)
            os.umask(umask)
            permissions = 0o666 & ~umask
        os.fchmod(fd, permissions)  # mkstemp makes 0600; keep the usual permissions
        self.file = os.fdopen(fd, mode, **text)

    def commit(self) -> None:
        """Flush, fsync and rename the temporary file onto the target."""
        self.file.flush()
        if self.temp is None:
            self.file.close()
            return
        os.fsync(self.file.fileno())
        self.file.close()
        os.replace(self.temp, self.path)
        self.temp = None
        try:  # make the rename itself durable
            fd = os.open(os.path.dirname(self.path), os.O_RDONLY)
        except OSError:
            return
        try:
            os.fsync(fd)
        except OSError:
            pass
        finally:
            os.close(fd)

    def discard(self) -> None:
        """Close and remove the temporary file; the target is left as it was."""
        try:
            self.file.close()
        except OSError:
            pass
        if self.temp is not None:
            try:
                os.unlink(self.temp)
            except FileNotFoundError:
                pass
            self.temp = None


def _csv_line(writer: Any, buffer: io.StringIO, row: Sequence[str]) -> str:
    """``row`` as one CSV record, quoted where needed, without the line terminator."""
    buffer.seek(0)
    buffer.truncate()
    writer.writerow(row)
    return buffer.getvalue()[:-2]  # the "\r\n" terminator: it makes \r and \n quoted too


class CsvWriter:
    """Write the input columns (CSV text as read; Parquet values as text) then the results.

    ``-`` is standard output (streamed); a file is written atomically (``AtomicFile``).
    Fields with the delimiter, a quote, ``\\n`` or ``\\r`` are quoted, so every record
    reads back as it was.
    """

    def __init__(
        self,
        path: str,
        columns: Sequence[str],
        *,
        delimiter: str = ",",
        results: Sequence[str] = RESULTS,
    ):
        self._file: AtomicFile | None = None
        stream: Any
        if path == "-":
            binary = getattr(sys.stdout, "buffer", None)
            sys.stdout.flush()
            stream = sys.stdout if binary is None else _Utf8(binary)
        else:
            self._file = AtomicFile(path, binary=False)
            stream = self._file.file
        self._stream = stream
        self._delimiter = delimiter
        self._width = len(columns) - 1  # delimiters in the input part of a plain line
        self._buffer = io.StringIO()
        self._quoting = csv.writer(self._buffer, delimiter=delimiter, lineterminator="\r\n")
        stream.write(_csv_line(self._quoting, self._buffer, [*columns, *results]) + "\n")

    def write(self, chunk: Chunk, results: dict[str, np.ndarray]) -> None:
        d = self._delimiter
        if chunk.text is not None and chunk.delimiter == d:
            # Rows read as plain text lines: the line is the row's CSV record as is.
            # One join per row over the input line and the result cells, one for the chunk.
            if chunk.text:
                self._write_bytes(_joined_lines(chunk.text, results, d))
            return
        if chunk.field_rows() is not None:
            rows: Any = chunk.rows
        else:
            table = chunk.batch.to_pydict()
            rows = zip(*([_cell_text(v) for v in col] for col in table.values()), strict=True)
        d, width = self._delimiter, self._width
        text = [d.join(res) for res in zip(*_result_text(results), strict=True)]
        lines = []
        for row, res in zip(rows, text, strict=True):
            # Joining is much faster than csv.writer; fields that need quotes (a delimiter,
            # quote or line break inside) are rare and go through csv.writer.
            line = d.join(row)
            if line.count(d) != width or '"' in line or "\n" in line or "\r" in line:
                line = _csv_line(self._quoting, self._buffer, row)
            lines.append(f"{line}{d}{res}\n")
        self._stream.write("".join(lines))

    def _write_bytes(self, data: Any) -> None:
        """Write UTF-8 ``data`` to the binary stream under the text one where there is."""
        stream = self._stream
        binary = stream._binary if isinstance(stream, _Utf8) else getattr(stream, "buffer", None)
        if binary is None:
            stream.write(bytes(data).decode("utf-8", "surrogateescape"))
            return
        stream.flush()  # what the text layer holds goes first
        binary.write(data)

    def close(self) -> None:
        """Finish the output: flush (standard output) or commit the file."""
        if self._file is not None:
            self._file.commit()
            return
        self._stream.flush()

    def abort(self) -> None:
        """Stop after a failure: remove the unfinished file (standard output: stop)."""
        if self._file is not None:
            self._file.discard()


class _Utf8:
    """Text written to a binary stream (standard output) as UTF-8, the bytes of a
    non-UTF-8 input passed through (``surrogateescape``); the stream stays open."""

    def __init__(self, binary: IO[bytes]):
        self._binary = binary

    def write(self, text: str) -> None:
        self._binary.write(text.encode("utf-8", "surrogateescape"))

    def flush(self) -> None:
        self._binary.flush()


class ParquetWriter:
    """Write a Parquet table: the input columns, then the results (float64 forces, int32
    iterations, bool converged, string status). Input columns keep their Parquet types
    (``schema``, that of a Parquet input); from CSV, solver inputs become float64 (null
    where a cell was not a number) and other columns strings, also when there are no rows.
    A file is written atomically (``AtomicFile``); ``-`` is standard output."""

    def __init__(
        self,
        path: str,
        columns: Sequence[str],
        *,
        float_type: str = "float64",
        schema: Any = None,
        results: Sequence[str] = RESULTS,
    ):
        pa, pq = _pyarrow()
        self._pa, self._pq = pa, pq
        self._columns = list(columns)
        self._schema = schema
        float_ = pa.float32() if float_type == "float32" else pa.float64()
        #: (name, Arrow type) of the result columns, in the order of ``results``.
        types = {"iterations": pa.int32(), "converged": pa.bool_(), "status": pa.string()}
        self._results = [(name, types.get(name, float_)) for name in results]
        self._file: AtomicFile | None = None
        if path == "-":
            stream = getattr(sys.stdout, "buffer", None)
            if stream is None:
                raise UsageError("cannot write Parquet to a text-only standard output")
            sys.stdout.flush()
        else:
            self._file = AtomicFile(path, binary=True)
            stream = self._file.file
        self._sink = _Sink(stream)
        self._writer = None

    def write(self, chunk: Chunk, results: dict[str, np.ndarray]) -> None:
        pa = self._pa
        if chunk.batch is not None:
            arrays = list(chunk.batch.columns)
            names = list(chunk.batch.schema.names)
        else:
            arrays, names = [], self._columns
            for j, name in enumerate(names):
                if name in chunk.values:
                    arrays.append(pa.array(chunk.values[name], mask=chunk.unparsed[name]))
                else:
                    cells = [r[j] for r in chunk.field_rows()]
                    arrays.append(_utf8_column(pa, name, cells, chunk))
        arrays += [pa.array(results[name], type_) for name, type_ in self._results]
        table = pa.Table.from_arrays(arrays, names=[*names, *(n for n, _ in self._results)])
        if self._writer is None:
            self._writer = self._pq.ParquetWriter(self._sink, table.schema)
        self._writer.write_table(table)

    def close(self) -> None:
        """Finish the output: write the footer, flush (standard output) or commit."""
        if self._writer is None:  # no rows: still write a valid (empty) file
            pa = self._pa
            if self._schema is not None:
                fields = list(self._schema)
            else:
                fields = [
                    pa.field(c, pa.float64() if c in NUMERIC else pa.string())
                    for c in self._columns
                ]
            fields += [pa.field(name, type_) for name, type_ in self._results]
            self._writer = self._pq.ParquetWriter(self._sink, pa.schema(fields))
        self._writer.close()
        if self._file is not None:
            self._file.commit()
        else:
            self._sink.flush()

    def abort(self) -> None:
        """Stop after a failure: remove the unfinished file; standard output gets no
        footer, so what was written is not a valid (shorter) Parquet file."""
        self._sink.dead = True
        if self._writer is not None:
            try:
                self._writer.close()  # the footer goes nowhere
            except Exception:  # noqa: BLE001 (already failing: the first error is reported)
                pass
        if self._file is not None:
            self._file.discard()


class _Sink:
    """A binary stream for pyarrow that can be cut off (``dead``): later writes are
    dropped, so a failed run never ends a Parquet output with a valid footer."""

    def __init__(self, stream: IO[bytes]):
        self._stream = stream
        self._written = 0
        self.dead = False
        self.closed = False

    def write(self, data) -> int:
        n = len(memoryview(data))
        if not self.dead:
            self._stream.write(data)
        self._written += n
        return n

    def tell(self) -> int:
        return self._written

    def flush(self) -> None:
        if not self.dead:
            self._stream.flush()

    def close(self) -> None:
        self.closed = True


def _utf8_column(pa: Any, name: str, cells: list[str], chunk: Chunk) -> Any:
    """A string array of ``cells``; a cell that is not UTF-8 text (bytes kept from a CSV
    input) is a usage error naming its line: Parquet strings are UTF-8."""
    try:
        return pa.array(cells, pa.string())
    except UnicodeEncodeError:
        for i, cell in enumerate(cells):
            try:
                cell.encode("utf-8")
            except UnicodeEncodeError:
                raise UsageError(
                    f"{chunk.source}:{chunk.lines[i]}: column {name!r} is not UTF-8 text, which "
                    "Parquet needs (write CSV to keep the bytes as they are)"
                ) from None
        raise


def open_writer(
    path: str,
    fmt: str,
    columns: Sequence[str],
    *,
    delimiter: str = ",",
    float_type: str = "float64",
    schema: Any = None,
    results: Sequence[str] = RESULTS,
) -> CsvWriter | ParquetWriter:
    """A writer of ``columns`` + ``results`` (``RESULTS``, or ``SEABED_RESULTS``) to
    ``path`` (``-`` is standard output); ``schema`` is the Arrow schema of a Parquet input
    (types of the copied columns)."""
    if fmt == "parquet":
        return ParquetWriter(path, columns, float_type=float_type, schema=schema, results=results)
    return CsvWriter(path, columns, delimiter=delimiter, results=results)


# ---------------------------------------------------------------------------------------
# Formulas in copied text (--sanitize-formulas)
# ---------------------------------------------------------------------------------------

#: First characters that make a spreadsheet read a cell as a formula (OWASP's list).
FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def defuse(cell: str) -> str:
    """``cell`` with a single quote in front when a spreadsheet would run it as a formula
    (it starts with one of ``FORMULA_START`` and is not a number such as ``-2.5``)."""
    if not cell.startswith(FORMULA_START):
        return cell
    try:
        float(cell)
    except ValueError:
        return "'" + cell
    return cell


def defuse_chunk(chunk: Chunk) -> None:
    """Apply ``defuse`` to every text cell of ``chunk`` (in place); numbers and
    numeric Parquet columns are left alone, so solver inputs never change."""
    if chunk.field_rows() is not None:
        for row in chunk.rows:
            for j, cell in enumerate(row):
                if cell.startswith(FORMULA_START):
                    row[j] = defuse(cell)
        return
    import pyarrow as pa

    batch = chunk.batch
    arrays = list(batch.columns)
    for j, field in enumerate(batch.schema):
        if pa.types.is_string(field.type) or pa.types.is_large_string(field.type):
            cells = arrays[j].to_pylist()
            arrays[j] = pa.array([None if c is None else defuse(c) for c in cells], field.type)
    chunk.batch = pa.RecordBatch.from_arrays(arrays, schema=batch.schema)
