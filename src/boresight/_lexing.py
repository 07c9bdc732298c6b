"""The one lexer of the package's text readers (docs/reliability.md §23-24): bytes to text and lines,
numbers, ``#`` header blocks, column lines, the records of a telemetry CSV, time-tag order; each defect
one :class:`~boresight.errors.ParseError` naming the file, line, field and text.

Every validating reader uses it: the telemetry, ground-point and instrument readers (:mod:`boresight.io`),
the orbit CSV and CCSDS OEM readers (:mod:`boresight.frames`), the CCSDS APM/AEM/ACM readers, the SP3 and
IERS EOP readers and the CSV star catalog (:mod:`boresight.sky.csv_catalog`). It sits at the bottom of
the import layers (docs/architecture.md) so that ``frames`` and ``io`` share it.

Rules
-----
* A file is UTF-8; a byte-order mark at its start is stripped; lines end with ``\\n`` or ``\\r\\n``.
  A file over its reader's cap (:data:`MAX_FILE_BYTES` for telemetry, :data:`MAX_EPHEMERIS_BYTES` for
  ephemeris and KVN files), a line over :data:`MAX_LINE` characters, a NUL or a lone CR, and a last
  line without its line end (a truncated file: the cut record could parse as another number) are
  errors; so is an empty table file. A path that is not a regular file (a directory, FIFO or device)
  is named as such.
* Header lines are ``# key: value``; ``##`` lines are free comments. Keys are known per format
  (an unknown key is an error, with the known ones), given once (a repeat names the first line),
  and the mandatory ones must all precede the column line.
* The column line must be exactly the format's names in the format's order.
* Every record has exactly the format's number of comma-separated fields, no blank lines. Numbers are
  plain decimal literals (no ``nan``, ``inf``, ``_``, hex or spaces; a reader that rejects
  non-finite records one by one accepts ``nan``/``inf`` and rejects them itself); integers are at
  most 9 digits. The grammar is unambiguous so that matching is linear in the line length (no hang
  on hostile input).
* The ephemeris readers' numbers are finite, with ``|x| ≤ 1e12 m``, ``|v| ≤ 1e6 m/s`` and
  ``|t| ≤ 1e11 s`` (:func:`parse_number`).
* Time tags must be strictly increasing: a repeated or earlier epoch names both lines
  (docs/reliability.md §8). A keyword given twice names the line of its first occurrence.
* The telemetry readers stream their file (:func:`stream_table`): blocks of 1 MB, no line of text
  kept, the few lines an error quotes read back (bounded memory, docs/reliability.md §29).
"""

import io
import pathlib
import re
import warnings

import numpy as np

from ._checks import check_input_file, read_input_bytes
from .errors import ParseError

__all__ = [
    "HEADER_MAX_LINES",
    "INT",
    "MAX_EPHEMERIS_BYTES",
    "MAX_FILE_BYTES",
    "MAX_LINE",
    "MAX_POS_M",
    "MAX_T_S",
    "MAX_VEL_M_S",
    "NUM",
    "TIME_SCALES",
    "FileLines",
    "Header",
    "ascii_lines",
    "check_columns",
    "check_increasing",
    "decode_utf8",
    "parse_header",
    "parse_number",
    "parse_records",
    "quiet",
    "read_file_bytes",
    "read_lines",
    "read_text",
    "read_text_lines",
    "store_once",
    "stream_table",
]

MAX_FILE_BYTES = 1 << 30
"""Largest telemetry or table file a reader accepts [bytes] (bounded memory: ~30 M tracker records)."""
MAX_EPHEMERIS_BYTES = 1 << 28
"""Largest ephemeris or KVN file a reader accepts [bytes] (~2 M orbit records; bounded memory)."""
MAX_LINE = 10_000
"""Longest accepted line [characters]."""
TIME_SCALES = ("UTC", "TAI", "TT", "TDB")
"""Time scales the ephemeris files may use."""
MAX_POS_M = 1e12
MAX_VEL_M_S = 1e6
MAX_T_S = 1e11

NUM = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
"""A plain decimal literal (the one number grammar of the readers)."""
INT = r"\d{1,9}"
"""A non-negative integer of at most 9 digits."""
_NUM_RX = re.compile(NUM)
_INT_RX = re.compile(INT)
_NONFINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)
_BOM = b"\xef\xbb\xbf"


def decode_utf8(path, data, *, first_line=1, strip_bom=True):
    """The text of the UTF-8 bytes ``data`` read from ``path`` (a leading byte-order mark removed).

    A ParseError ``not UTF-8 text (byte N)`` naming the line otherwise; ``first_line`` is the line
    number of the first byte of ``data`` (a block of a streamed file).
    """
    if strip_bom and data.startswith(_BOM):
        data = data[3:]
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = first_line + data[: exc.start].count(b"\n")
        raise ParseError(f"not UTF-8 text (byte {exc.start})", path=path, line=line) from None


def read_file_bytes(path, max_bytes=None):
    """The bytes of ``path``; a ParseError if it is not a regular file (a directory, FIFO or device is
    named as such), cannot be read or is larger than ``max_bytes`` (default :data:`MAX_FILE_BYTES`)."""
    return read_input_bytes(path, MAX_FILE_BYTES if max_bytes is None else max_bytes)


def read_text(path, max_bytes=None):
    """The text of the UTF-8 file ``path``: :func:`read_file_bytes` then :func:`decode_utf8`."""
    return decode_utf8(path, read_file_bytes(path, max_bytes))


def read_text_lines(path, max_bytes=None, *, end_markers=(), allow_empty=False):
    """The text lines of ``path`` (line ends removed); a ParseError for any rule of the module docstring.

    ``end_markers``: keywords that close a complete file of the format (e.g. ``DATA_STOP`` of a CCSDS
    message). A last line that is one of them needs no line end: the structure itself shows the file
    is whole (published examples, e.g. Orekit's, end without one); any other unended line is refused.
    ``allow_empty`` returns no lines for an empty file, leaving the reader to say what is missing.
    """
    path = pathlib.Path(path)
    data = read_file_bytes(path, max_bytes)
    if not allow_empty and not data.removeprefix(_BOM).strip():
        raise ParseError("empty file (expected a '#' header block, a column line and records)", path=path)
    lines = decode_utf8(path, data).split("\n")
    if lines[-1] != "" and lines[-1].strip() in end_markers:
        lines.append("")
    if lines[-1] != "":
        raise ParseError(
            "the last line has no line end: truncated file? (complete the record and end it with a newline)",
            path=path,
            line=len(lines),
            text=lines[-1],
        )
    lines.pop()  # the final newline ends the last line
    for k, ln in enumerate(lines):
        if ln.endswith("\r"):
            ln = ln[:-1]
            lines[k] = ln
        if len(ln) > MAX_LINE:
            raise ParseError(f"line longer than {MAX_LINE} characters", path=path, line=k + 1, text=ln[:80])
        if "\x00" in ln or "\r" in ln:
            raise ParseError("control character (NUL or lone CR) in line", path=path, line=k + 1, text=ln)
    return lines


def read_lines(path, *, end_markers=()):
    """The lines of an ephemeris or KVN file: :func:`read_text_lines` with the cap
    :data:`MAX_EPHEMERIS_BYTES`, an empty file giving no lines (the format's reader says what is missing)."""
    return read_text_lines(path, MAX_EPHEMERIS_BYTES, end_markers=end_markers, allow_empty=True)


def parse_number(tok, *, path, line, field, text, bound):
    """``float(tok)`` for a plain decimal literal with ``|value| ≤ bound``; else a ParseError."""
    tok = tok.strip()
    if not _NUM_RX.fullmatch(tok):
        raise ParseError(
            f"expected a decimal number, got {tok!r}", path=path, line=line, field=field, text=text
        )
    x = float(tok)
    if not np.isfinite(x) or abs(x) > bound:
        raise ParseError(
            f"number {tok!r} is out of range (|value| <= {bound:g})",
            path=path,
            line=line,
            field=field,
            text=text,
        )
    return x


class Header:
    """The ``# key: value`` block of a file: ``values[key]``, ``lines[key]`` (1-based) and the column line."""

    def __init__(self, path, values, lines, column_line):
        self.path = path
        self.values = values
        self.lines = lines
        self.column_line = column_line

    def error(self, key, problem):
        """A ParseError located at the header line of ``key`` (or the column line when it is absent)."""
        line = self.lines.get(key, self.column_line)
        value = self.values.get(key)
        return ParseError(problem, path=self.path, line=line, field=key, text=value)

    def require(self, key, allowed):
        """The value of ``key``, which must be one of ``allowed``."""
        value = self.values[key]
        if value not in allowed:
            shown = " | ".join(repr(a) for a in allowed)
            raise self.error(key, f"expected {shown}, got {value!r}")
        return value


def parse_header(path, lines, known, required):
    """Parse the header block of ``lines``: a :class:`Header`, the column line being ``lines[k]``.

    Parameters
    ----------
    known : sequence of str
        Keys the format defines (any other key is an error).
    required : sequence of str
        Keys that must be present.
    """
    values, where = {}, {}
    for k, ln in enumerate(lines):
        s = ln.strip()
        if s.startswith("##"):
            continue
        if not s.startswith("#"):
            if not s:
                raise ParseError("blank line in the header block", path=path, line=k + 1)
            header = Header(path, values, where, k + 1)
            for key in required:
                if key not in values:
                    raise ParseError(
                        f"missing mandatory header line '# {key}: ...' before the column line",
                        path=path,
                        line=k + 1,
                        field=key,
                    )
            return header, k
        key, sep, value = s[1:].partition(":")
        key, value = key.strip(), value.strip()
        if not sep or not key:
            raise ParseError(
                "expected '# key: value' (free comments start with '##')", path=path, line=k + 1, text=ln
            )
        if key not in known:
            raise ParseError(
                f"unknown header key (known: {', '.join(known)})", path=path, line=k + 1, field=key, text=ln
            )
        if key in values:
            raise ParseError(
                f"header key repeated (first at line {where[key]})", path=path, line=k + 1, field=key, text=ln
            )
        values[key], where[key] = value, k + 1
    raise ParseError("no column line after the '#' header block", path=path, line=len(lines))


def _diagnose(path, line_no, text, names, kinds, nonfinite=False):
    """Raise the ParseError that says why record ``text`` does not match its grammar."""
    if not text.strip():
        raise ParseError("blank line among the records", path=path, line=line_no)
    if text.lstrip().startswith("#"):
        raise ParseError("header line after the column line", path=path, line=line_no, text=text)
    cells = text.split(",")
    if len(cells) != len(names):
        raise ParseError(
            f"expected {len(names)} comma-separated fields {','.join(names)}, got {len(cells)}",
            path=path,
            line=line_no,
            text=text,
        )
    for cell, name, kind in zip(cells, names, kinds, strict=True):
        rx = _INT_RX if kind == "i" else _NUM_RX
        if rx.fullmatch(cell) or (kind == "f" and nonfinite and _NONFINITE.fullmatch(cell)):
            continue
        if kind == "f" and _NONFINITE.fullmatch(cell.strip()):
            raise ParseError(
                f"non-finite value {cell!r} (NaN/Inf)", path=path, line=line_no, field=name, text=text
            )
        if kind == "i" and cell.isdigit():
            raise ParseError(
                f"integer {cell!r} out of range (at most 9 digits)",
                path=path,
                line=line_no,
                field=name,
                text=text,
            )
        want = "a non-negative integer" if kind == "i" else "a decimal number"
        raise ParseError(f"expected {want}, got {cell!r}", path=path, line=line_no, field=name, text=text)
    raise ParseError("malformed record", path=path, line=line_no, text=text)  # pragma: no cover


def parse_records(path, lines, start, names, kinds, *, nonfinite=False):
    """The records ``lines[start:]`` as arrays.

    Parameters
    ----------
    names : sequence of str
        Column names.
    kinds : str
        One letter a column: ``f`` float64, ``i`` non-negative int64.
    nonfinite : bool
        Accept ``nan``, ``inf`` and ``infinity`` (any case, signed) in float columns, so that the
        reader rejects such a record by itself (a record-level defect) instead of the whole file.

    Returns
    -------
    floats : ndarray, shape (n, number of f columns), float64 (may hold ±inf from huge literals)
    ints : ndarray, shape (n, number of i columns), int64
    line_no : ndarray of int64, shape (n,)
        The 1-based line of each record.
    """
    num = f"{NUM}|[+-]?(?i:nan|inf|infinity)" if nonfinite else NUM
    parts = [f"({INT})" if k == "i" else f"({num})" for k in kinds]
    rx = re.compile(",".join(parts))
    body = lines[start:]
    for j, ln in enumerate(body):
        if rx.fullmatch(ln) is None:
            _diagnose(path, start + j + 1, ln, names, kinds, nonfinite)
    cells = np.array([ln.split(",") for ln in body], dtype=str).reshape(len(body), len(names))
    fcols = [j for j, k in enumerate(kinds) if k == "f"]
    icols = [j for j, k in enumerate(kinds) if k == "i"]
    with np.errstate(over="ignore", invalid="ignore"):
        floats = cells[:, fcols].astype(np.float64)
    ints = cells[:, icols].astype(np.int64)
    line_no = np.arange(start + 1, start + 1 + len(body), dtype=np.int64)
    return floats, ints, line_no


# ------------------------------------------------------------------------------------ streaming
HEADER_MAX_LINES = 10_000
"""Most lines before the column line of a streamed table."""
_BLOCK_BYTES = 1 << 20


class FileLines:
    """The text lines of a file, read again on demand (0-based: line ``k`` of the file is ``[k - 1]``).

    A streamed table keeps no line of text in memory (bounded memory, docs/reliability.md §29): the
    few lines an error message quotes are read back from the file. Lines before the records are
    kept (``head``).
    """

    def __init__(self, path, head):
        self.path = pathlib.Path(path)
        self._cache = dict(enumerate(head))
        self._n_head = len(head)

    def __getitem__(self, k):
        k = int(k)
        if k < 0:
            raise IndexError(k)
        if k not in self._cache:
            with open(self.path, "rb") as fh:
                for i, raw in enumerate(fh):
                    if i == k:
                        text = raw.decode("utf-8", "replace").removesuffix("\n").removesuffix("\r")
                        self._cache[k] = text[:MAX_LINE]
                        break
                else:
                    raise IndexError(k)
        return self._cache[k]

    def __iter__(self):
        return iter(self._cache[i] for i in range(self._n_head))


def _line_checks(path, text, first_line):
    """The rules on line ends, NUL and length for ``text`` (complete lines, ``\\n``-ended)."""
    if "\r" in text:
        text = text.replace("\r\n", "\n")
        if "\r" in text:
            k = text[: text.index("\r")].count("\n")
            raise ParseError(
                "control character (NUL or lone CR) in line",
                path=path,
                line=first_line + k,
                text=text.split("\n")[k][:MAX_LINE],
            )
    if "\x00" in text:
        k = text[: text.index("\x00")].count("\n")
        raise ParseError(
            "control character (NUL or lone CR) in line",
            path=path,
            line=first_line + k,
            text=text.split("\n")[k],
        )
    ends = np.flatnonzero(np.frombuffer(text.encode("utf-8"), np.uint8) == 10)
    lengths = np.diff(np.concatenate([[-1], ends])) - 1
    if lengths.size and lengths.max() > MAX_LINE:
        k = int(np.argmax(lengths > MAX_LINE))
        raise ParseError(
            f"line longer than {MAX_LINE} characters",
            path=path,
            line=first_line + k,
            text=text.split("\n")[k][:80],
        )
    return text


def stream_table(path, known, required, names, kinds, header_checks, *, nonfinite=False, max_bytes=None):
    """Read a telemetry CSV (the rules of the module docstring) with memory bounded by its arrays.

    The file is read in blocks; each block's records are checked against the record grammar with
    one regular-expression match and converted by numpy; no line of text is kept (the lines that
    an error quotes are read back, :class:`FileLines`).

    ``header_checks(header, k, lines)`` is called once the header block and the column line
    (``lines[k]``) are read, before any record: a file of another format is refused by its header,
    not by its first record.

    Returns
    -------
    checked
        What ``header_checks`` returned.
    header : Header
    lines : FileLines
    floats, ints, line_no
        As for :func:`parse_records`.
    """
    path = pathlib.Path(path)
    cap = MAX_FILE_BYTES if max_bytes is None else max_bytes
    try:
        size = check_input_file(path, cap)
        with open(path, "rb") as fh:
            head = _read_head_lines(path, fh)
            header, k = parse_header(path, head, known, required)
            lines = FileLines(path, head)
            checked = header_checks(header, k, lines)
            decl = header.values.get("records", "")
            cap_rows = size // (2 * len(names)) + 1  # a record has at least 2 bytes a field
            n_alloc = min(int(decl), cap_rows) if re.fullmatch(r"\d{1,12}", decl) else 1024
            floats, ints = _read_records(path, fh, len(head) + 1, n_alloc, names, kinds, nonfinite)
    except OSError as exc:
        raise ParseError(f"cannot read file: {exc.strerror or exc}", path=path) from None
    n = floats.shape[0]
    line_no = np.arange(len(head) + 1, len(head) + 1 + n, dtype=np.int64)
    return checked, header, lines, floats, ints, line_no


def _read_head_lines(path, fh):
    """The lines of the '#' header block and the column line of the open binary file ``fh``."""
    head = []
    seen_text = False
    while True:  # the header block and the column line, one line at a time
        raw = fh.readline(MAX_LINE + 3)
        if not head and raw.startswith(_BOM):
            raw = raw[3:]
        if not raw:
            if not seen_text:
                raise ParseError(
                    "empty file (expected a '#' header block, a column line and records)", path=path
                )
            raise ParseError("no column line after the '#' header block", path=path, line=len(head))
        n = len(head) + 1
        if not raw.endswith(b"\n"):
            _unended_head_line(path, fh, raw, n, seen_text)
        text = _line_checks(path, decode_utf8(path, raw, first_line=n, strip_bom=False), n)[:-1]
        seen_text = seen_text or bool(text.strip())
        head.append(text)
        s = text.strip()
        if s and not s.startswith("#"):
            return head
        if len(head) > HEADER_MAX_LINES:
            raise ParseError(f"more than {HEADER_MAX_LINES} header lines", path=path, line=n)


def _unended_head_line(path, fh, raw, n, seen_text):
    """Raise the ParseError for header line ``n`` read without its line end: too long, or the last."""
    if len(raw) > MAX_LINE + 1:
        raise ParseError(f"line longer than {MAX_LINE} characters", path=path, line=n)
    if not seen_text and not raw.strip() and not fh.read(1):
        raise ParseError("empty file (expected a '#' header block, a column line and records)", path=path)
    raise ParseError(
        "the last line has no line end: truncated file? (complete the record and end it with a newline)",
        path=path,
        line=n,
        text=decode_utf8(path, raw, first_line=n, strip_bom=False)[:MAX_LINE],
    )


def _read_records(path, fh, first, n_alloc, names, kinds, nonfinite):
    """The float and integer columns of the records of ``fh`` from line ``first`` on, block by block.

    Arrays are allocated for ``n_alloc`` records and grown if there are more.
    """
    num = f"{NUM}|[+-]?(?i:nan|inf|infinity)" if nonfinite else NUM
    rx = re.compile(",".join(f"(?:{INT})" if c == "i" else f"(?:{num})" for c in kinds))
    fcols = [j for j, c in enumerate(kinds) if c == "f"]
    icols = [j for j, c in enumerate(kinds) if c == "i"]
    floats = np.empty((n_alloc, len(fcols)))
    ints = np.empty((n_alloc, len(icols)), np.int64)
    n = 0
    rest = b""
    while block := fh.read(_BLOCK_BYTES):
        data = rest + block
        cut = data.rfind(b"\n") + 1
        rest = data[cut:]
        if len(rest) > MAX_LINE + 1:
            raise ParseError(
                f"line longer than {MAX_LINE} characters",
                path=path,
                line=first,
                text=decode_utf8(path, rest[:80], first_line=first, strip_bom=False)[:80],
            )
        if not cut:
            continue
        text = _line_checks(path, decode_utf8(path, data[:cut], first_line=first, strip_bom=False), first)
        del data
        n_lines = text.count("\n")
        arr = _block_values(path, text, first, rx, names, kinds, nonfinite)
        del text
        if n + n_lines > floats.shape[0]:  # more records than declared: grow (an error later)
            grow = max(n + n_lines, 2 * floats.shape[0])
            floats = np.concatenate([floats[:n], np.empty((grow - n, len(fcols)))])
            ints = np.concatenate([ints[:n], np.empty((grow - n, len(icols)), np.int64)])
        floats[n : n + n_lines] = arr[:, fcols]
        ints[n : n + n_lines] = arr[:, icols]
        n += n_lines
        first += n_lines
        del arr
    if rest:
        raise ParseError(
            "the last line has no line end: truncated file? (complete the record and end it with a newline)",
            path=path,
            line=first,
            text=decode_utf8(path, rest, first_line=first, strip_bom=False)[:MAX_LINE],
        )
    return floats[:n], ints[:n]


def _block_values(path, text, first, rx, names, kinds, nonfinite):
    """The (lines, columns) float array of the complete record lines ``text`` starting at line ``first``,
    each checked against the record grammar ``rx`` first."""
    body = text.split("\n")
    body.pop()
    if not all(map(rx.fullmatch, body)):
        j = next(j for j, ln in enumerate(body) if rx.fullmatch(ln) is None)
        _diagnose(path, first + j, body[j], names, kinds, nonfinite)
    del body
    with np.errstate(over="ignore", invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.loadtxt(io.StringIO(text), delimiter=",", comments=None, ndmin=2)


def ascii_lines(path, data, max_line):
    """Lines of a fixed-column ASCII product (SP3, IERS EOP) from its bytes ``data``.

    ``\\n`` or ``\\r\\n`` endings; one ParseError naming the line for non-ASCII bytes, a line longer
    than ``max_line`` characters, or a CR, NUL or TAB inside a line.
    """
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise ParseError(f"not ASCII text (byte {exc.start})", path=path, line=line) from None
    lines = text.split("\n")
    if lines[-1] == "":
        lines.pop()
    out = []
    for k, ln in enumerate(lines, start=1):
        ln = ln.removesuffix("\r")
        if len(ln) > max_line:
            raise ParseError(f"line longer than {max_line} characters", path=path, line=k, text=ln[:80])
        if any(c in ln for c in "\r\x00\t"):
            raise ParseError("control character (CR, NUL or TAB) in line", path=path, line=k, text=ln)
        out.append(ln)
    return out


# ------------------------------------------------------------------------------------ column lines, order
def check_columns(path, line_no, text, expected, *, strip=False):
    """The column line ``text`` (line ``line_no``) must be exactly ``expected``, in order.

    ``strip`` ignores blanks around the names.
    """
    got = [c.strip() for c in text.split(",")] if strip else text.split(",")
    if len(got) != len(expected):
        raise ParseError(
            f"expected {len(expected)} columns {','.join(expected)}, got {len(got)}",
            path=path,
            line=line_no,
            text=text,
        )
    for j, (g, e) in enumerate(zip(got, expected, strict=True), start=1):
        if g != e:
            raise ParseError(
                f"expected column {j} named {e!r} (names carry units; order is fixed), got {g!r}",
                path=path,
                line=line_no,
                field=f"column {j}",
                text=text,
            )


def check_increasing(t, lines, path, what="t_s"):
    """Strictly increasing times ``t`` (records at ``lines``); else a ParseError naming both lines."""
    dt = np.diff(t)
    if np.any(~(dt > 0)):
        k = int(np.flatnonzero(~(dt > 0))[0])
        kind = "duplicates" if dt[k] == 0 else "is earlier than"
        raise ParseError(
            f"time tag {kind} the previous record at line {lines[k]} ({what} must be strictly increasing)",
            path=path,
            line=lines[k + 1],
            field=what,
        )


def store_once(values, value_lines, key, value, *, path, line, text, what="keyword"):
    """Set ``values[key] = value`` (and its line); a ParseError if ``key`` was given before."""
    if key in values:
        raise ParseError(
            f"{what} repeated (first at line {value_lines[key]})", path=path, line=line, field=key, text=text
        )
    values[key], value_lines[key] = value, line


def quiet(fn, *args):
    """Call ``fn``, returning ``(result, messages)`` of the warnings it raised, ERFA's 'dubious year'
    (leap seconds after the installed table's horizon are assumed unchanged) excepted."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = fn(*args)
    return out, [str(w.message) for w in caught if "dubious year" not in str(w.message)]
