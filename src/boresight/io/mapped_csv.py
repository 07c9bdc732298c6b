"""Streaming reader of a flight-telemetry CSV in another layout, and its time conversions.

The run-directory readers (:mod:`boresight.io.star_tracker_reader`, :mod:`boresight.io.telescope_reader`)
read their formats through :func:`boresight._lexing.stream_table`: fixed column order, a fixed
header. A file named by a mapping file (:mod:`boresight.io.telemetry_map`, ``docs/flight-data.md``)
is read here instead, into the same arrays, which the readers then check record by record as they do
their own (docs/reliability.md §26).

Rules of a mapped file
----------------------
* UTF-8 (a byte-order mark stripped), ``\\n`` or ``\\r\\n`` line ends, the last line ended; lines of
  at most :data:`~boresight._lexing.MAX_LINE` characters; no NUL or lone CR; at most
  :data:`~boresight._lexing.MAX_FILE_BYTES` bytes. Each a ParseError naming the line.
* Before the column line: blank lines and ``#`` lines, free comments except ``# records: N``,
  which, when present, must equal the number of records (a truncated file).
* The column line: comma-separated names (spaces and double quotes around a name dropped), each
  name once. The columns the reader needs are located by name in any order; the others are ignored.
  A needed column missing is one ParseError listing the columns found.
* Records: one a line, the column line's number of comma-separated fields, spaces around a field
  allowed. A field may be double-quoted (RFC 4180, ``""`` for a quote inside; a comma inside a quoted
  field does not split it), but not span lines. Needed fields are decimal numbers, non-negative
  integers of at most 9 digits or ISO-8601 date-times (below); a field of another form is a
  file-level ParseError naming the line and column (as for the run-directory formats).
* Streaming: blocks of 1 MB, no line of text kept (the few lines an error quotes are read back,
  :class:`~boresight._lexing.FileLines`): memory bounded by the output arrays
  (docs/reliability.md §29).

Times
-----
``YYYY-MM-DDThh:mm:ss[.f…]`` (``T`` or a space; up to 9 decimals; a ``Z`` allowed only in UTC),
converted without a Python loop: the label's day number and second of day, exact to the nanosecond
in integers, minus the run epoch's label in the same scale; in UTC the TAI − UTC difference of each
day (``erfa.dat``) is added so that the result is elapsed SI seconds across a leap second, and
``23:59:60.x`` is read on a leap-second day only. GPS labels are TAI labels minus 19 s. TDB labels
and seconds have the periodic TDB − TT (``erfa.dtdb`` at the geocentre, < 2 ms) of each record
taken off, relative to that of the run epoch (or the file epoch): elapsed TT seconds, as the run's.
A date-time with fields out of range (month 13, 24:00, a leap second on another day) is a
record-level defect (``bad_time``). Seconds after a file epoch are shifted by ``file epoch − run
epoch`` (elapsed SI seconds rounded to the nanosecond, as for the orbit tables: docs/formats.md).
"""

import pathlib
import re
import warnings

import erfa
import numpy as np

from .._checks import path_kind
from .._lexing import INT, MAX_FILE_BYTES, MAX_LINE, NUM, FileLines
from ..errors import ParseError
from .telemetry_map import GPS_MINUS_TAI_S, file_epoch

__all__ = [
    "MappedTable",
    "TimeReference",
    "check_mapped_records",
    "iso_seconds",
    "mapped_time",
    "read_mapped_table",
    "seconds_shift",
]

_BLOCK_BYTES = 1 << 20
_ISO = r"\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}:\d{2}(?:\.\d{1,9})?"
_PRELUDE_MAX = 10_000
_QUOTED = re.compile(r'"((?:[^"\n]|"")*)"')


class TimeReference:
    """The run epoch as a label of a mapped file's time scale, for :func:`iso_seconds`.

    Parameters
    ----------
    run_epoch : Epoch
        The run's epoch (``instrument.toml``).
    scale : str
        The file's scale: UTC, TAI, TT, GPS or TDB.
    """

    def __init__(self, run_epoch, scale):
        self.scale = scale
        self.dtdb = _dtdb_of(run_epoch.to("TDB")) if scale == "TDB" else 0.0
        if scale == "GPS":
            label = (run_epoch.to("TAI") + GPS_MINUS_TAI_S).iso(9)
        else:
            label = run_epoch.to(scale).iso(9)
        arr = np.array([label.removesuffix("Z")])
        day, sec, ns, bad = _fields(arr)
        if bad[0]:  # pragma: no cover - an Epoch always gives a valid label
            raise ParseError(f"cannot express the run epoch as a {scale} label: {label!r}")
        self.label = label
        self.day, self.sec, self.ns = int(day[0]), int(sec[0]), int(ns[0])
        self.dat = float(_dat(day)[0]) if scale == "UTC" else 0.0


def _dtdb(jd1, jd2):
    """TDB − TT [s] at the geocentre (``erfa.dtdb``; TDB as its argument, which it takes for TT: the
    difference is 1e-16 s)."""
    return erfa.dtdb(jd1, jd2, 0.0, 0.0, 0.0, 0.0)


def _dtdb_of(epoch):
    """TDB − TT [s] at an :class:`~boresight.frames.time.Epoch`."""
    return float(_dtdb(epoch.jd1, epoch.jd2))


def _jdn(y, mo, d):
    """Julian day number of a Gregorian date (integer arrays; Fliegel and Van Flandern)."""
    a = (14 - mo) // 12
    yy = y + 4800 - a
    mm = mo + 12 * a - 3
    return d + (153 * mm + 2) // 5 + 365 * yy + yy // 4 - yy // 100 + yy // 400 - 32045


def _ymd(jdn):
    """Gregorian (y, mo, d) of Julian day numbers (inverse of :func:`_jdn`)."""
    a = jdn + 32044
    b = (4 * a + 3) // 146097
    c = a - 146097 * b // 4
    d = (4 * c + 3) // 1461
    e = c - 1461 * d // 4
    m = (5 * e + 2) // 153
    day = e - (153 * m + 2) // 5 + 1
    mo = m + 3 - 12 * (m // 10)
    y = 100 * b + d - 4800 + m // 10
    return y, mo, day


def _dat(jdn):
    """TAI − UTC [s] at 0h UTC of each day (``erfa.dat``; unique days only)."""
    days, inv = np.unique(np.asarray(jdn, np.int64), return_inverse=True)
    y, mo, d = _ymd(days)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # erfa's "dubious year" for dates past its leap-second table
        out = erfa.dat(y.astype(np.int32), mo.astype(np.int32), d.astype(np.int32), 0.0)
    return np.asarray(out, np.float64)[inv]


def _fields(text):
    """Day number, second of day, nanoseconds and a defect mask of ISO labels ``text`` (str array,
    already matching the ISO grammar, no ``Z``)."""
    n = text.size
    width = max(int(text.dtype.itemsize // 4), 19)
    codes = np.ascontiguousarray(text.astype(f"<U{width}")).view(np.uint32).reshape(n, width)
    dig = codes.astype(np.int64) - 48

    def num(a, b):
        out = np.zeros(n, np.int64)
        for k in range(a, b):
            out = out * 10 + dig[:, k]
        return out

    y, mo, d = num(0, 4), num(5, 7), num(8, 10)
    h, mi, s = num(11, 13), num(14, 16), num(17, 19)
    ns = np.zeros(n, np.int64)
    for k in range(20, 29):
        if k < width:
            dk = dig[:, k]
            ns = ns * 10 + np.where((dk >= 0) & (dk <= 9), dk, 0)
        else:
            ns = ns * 10
    dim = np.array([31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31])
    leap_year = ((y % 4 == 0) & (y % 100 != 0)) | (y % 400 == 0)
    mdays = dim[np.clip(mo - 1, 0, 11)] + ((mo == 2) & leap_year)
    bad = (mo < 1) | (mo > 12) | (d < 1) | (d > mdays) | (h > 23) | (mi > 59) | (s > 60)
    day = _jdn(y, np.clip(mo, 1, 12), d)
    return day, h * 3600 + mi * 60 + s, ns, bad | ((s == 60) & ~((h == 23) & (mi == 59)))


def iso_seconds(text, ref):
    """Elapsed SI seconds from the run epoch of ISO-8601 labels (module docstring, "Times").

    Parameters
    ----------
    text : ndarray of str, shape (n,)
        Labels matching the ISO grammar (spaces around them and a final ``Z`` allowed).
    ref : TimeReference

    Returns
    -------
    t_s : ndarray, shape (n,)
        Seconds after the run epoch (NaN where ``bad``).
    bad : ndarray of bool, shape (n,)
        Labels with a field out of range or a leap second on a day without one.
    """
    text = np.char.strip(np.asarray(text, dtype=str))
    has_z = np.char.endswith(text, "Z")
    text = np.where(has_z, np.char.rstrip(text, "Z"), text)
    day, sec, ns, bad = _fields(text)
    if ref.scale != "UTC":
        bad = bad | has_z | (sec >= 86400)
        leap = np.zeros(day.size)
    else:
        dat = _dat(day)
        nxt = _dat(day + 1)
        bad = bad | ((sec >= 86400) & ~(nxt - dat > 0.5))
        leap = dat - ref.dat
    whole = (day - ref.day) * 86400 + (sec - ref.sec)
    t = (whole + leap) + (ns - ref.ns) * 1e-9
    if ref.scale == "TDB":  # elapsed TT: TDB labels run ahead of TT by the periodic TDB − TT (< 2 ms)
        t = t - (_dtdb(day - 0.5, (sec + ns * 1e-9) / 86400.0) - ref.dtdb)
    return np.where(bad, np.nan, t), bad


def seconds_shift(run_epoch, epoch_text, scale):
    """``file epoch − run epoch`` [s] (elapsed SI seconds, rounded to the nanosecond)."""
    if epoch_text is None:
        return 0.0
    return round(run_epoch.seconds_until(file_epoch(epoch_text, scale)) * 1e9) / 1e9


class MappedTable:
    """What :func:`read_mapped_table` read: ``columns[name]`` (ndarray or None when absent),
    ``line_no`` (1-based line of each record), ``lines`` (:class:`~boresight._lexing.FileLines`),
    ``records`` (the ``# records:`` value and line, or None), ``names`` (the column line's names),
    ``found`` (the file's name of each canonical column read), ``bad_time`` (ISO labels out of
    range, :func:`iso_seconds`)."""

    def __init__(self, path, columns, line_no, lines, records, names, found):
        self.path, self.columns, self.line_no, self.lines = path, columns, line_no, lines
        self.records, self.names, self.found = records, names, found


def _fail(path, problem, line=None, field=None, text=None):
    return ParseError(problem, path=path, line=line, field=field, text=text)


def _check_text(path, raw, first):
    """Decode a block of complete lines; line-end, NUL and length rules."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _fail(
            path, f"not UTF-8 text (byte {exc.start})", first + raw[: exc.start].count(b"\n")
        ) from None
    text = text.replace("\r\n", "\n")
    for ch, what in (("\r", "lone CR"), ("\x00", "NUL")):
        if ch in text:
            k = text[: text.index(ch)].count("\n")
            raise _fail(path, f"control character ({what}) in line", first + k, text=text.split("\n")[k][:80])
    ends = np.flatnonzero(np.frombuffer(text.encode("utf-8"), np.uint8) == 10)
    lengths = np.diff(np.concatenate([[-1], ends])) - 1
    if lengths.size and lengths.max() > MAX_LINE:
        k = int(np.argmax(lengths > MAX_LINE))
        raise _fail(path, f"line longer than {MAX_LINE} characters", first + k, text=text.split("\n")[k][:80])
    return text


def _unquote(text, comma=" "):
    """``text`` with each double-quoted field (RFC 4180: ``""`` inside is one quote) replaced by its
    content, the commas in it by ``comma``.

    The fields the reader needs (numbers, integers, date-times) hold neither commas nor quotes, so a
    quoted one reads as its content; a comma inside a quoted field the reader ignores (a free-text
    status) must not split the record. A quote left open at a line end stays as it is: a field does
    not span lines, and the record grammar refuses the record.
    """
    return _QUOTED.sub(lambda m: m[1].replace(",", comma).replace('""', '"'), text)


def _prelude(path, fh):
    """Comment lines, the ``# records:`` line and the column line; returns (head lines, records, names)."""
    head, records = [], None
    while True:
        raw = fh.readline(MAX_LINE + 3)
        if not head and raw.startswith(b"\xef\xbb\xbf"):
            raw = raw[3:]
        n = len(head) + 1
        if not raw:
            raise _fail(path, "no column line (expected the names of the columns, comma-separated)", n - 1)
        if not raw.endswith(b"\n"):
            raise _fail(
                path,
                "the last line has no line end: truncated file?",
                n,
                text=raw[:80].decode("utf-8", "replace"),
            )
        text = _check_text(path, raw, n)[:-1]
        head.append(text)
        s = text.strip()
        if not s or s.startswith("#"):
            m = re.fullmatch(r"#\s*records\s*:\s*(.*?)\s*", s)
            if m is not None:
                if records is not None:
                    raise _fail(path, f"'# records:' repeated (first at line {records[1]})", n, "records", s)
                records = (m[1], n)
            if len(head) > _PRELUDE_MAX:
                raise _fail(path, f"more than {_PRELUDE_MAX} lines before the column line", n)
            continue
        names = [c.strip().strip('"').strip() for c in _unquote(text).split(",")]
        for c in names:
            if not c:
                raise _fail(path, "empty column name in the column line", n, text=text)
            if names.count(c) > 1:
                raise _fail(path, f"column {c!r} named twice in the column line", n, c, text)
        return head, records, names


class _Columns:
    """The output arrays of :func:`read_mapped_table`, allocated once for the records the file's size
    implies (or its ``# records:`` count) and grown by a quarter when short: no per-block pieces
    kept and joined (bounded memory, like :func:`boresight._lexing.stream_table`)."""

    def __init__(self, where, size, records, ncol):
        self.where, self.size = where, size
        decl = records[0] if records is not None else ""
        most = size // (2 * ncol) + 1  # a record has at least 2 bytes a field
        self.cap = min(int(decl), most) if re.fullmatch(r"\d{1,12}", decl) else 0
        self.arrays = {
            c: np.empty(self.cap, np.int64 if k == "i" else np.float64) for c, (_, k) in where.items()
        }
        self.bad_time = np.zeros(self.cap, bool)
        self.read_bytes = 0

    def reserve(self, n, m, nbytes):
        """Room for ``m`` more records after ``n``, the block being ``nbytes`` of the file."""
        self.read_bytes += nbytes
        if n + m <= self.cap:
            return
        per_record = self.read_bytes / (n + m)  # the file so far predicts the rest
        cap = max(n + m, int(self.size / per_record * 1.02) + 16, int(1.25 * self.cap))
        for c, a in self.arrays.items():
            grown = np.empty(cap, a.dtype)
            grown[:n] = a[:n]
            self.arrays[c] = grown
        grown = np.zeros(cap, bool)
        grown[:n] = self.bad_time[:n]
        self.bad_time, self.cap = grown, cap


def read_mapped_table(path, wanted, *, time_ref=None, nonfinite=False, max_bytes=None):
    """Stream a mapped CSV (module docstring) and return the wanted columns.

    Parameters
    ----------
    path : path-like
    wanted : sequence of (str, str, str, bool)
        ``(canonical name, file column name, kind, required)``; kind ``f`` float64, ``i``
        non-negative int64, ``t`` ISO-8601 date-time (converted block by block by
        :func:`iso_seconds` with ``time_ref``: seconds after the run epoch, NaN where ``bad_time``).
        An optional column absent from the file is returned as None.
    time_ref : TimeReference, optional
        Needed for a ``t`` column.
    nonfinite : bool
        Accept ``nan``/``inf`` in float columns (the reader rejects such a record by itself).

    Returns
    -------
    MappedTable
    """
    path = pathlib.Path(path)
    kind = path_kind(path)
    if kind != "a regular file":
        what = "no such file" if kind == "missing" else f"it is {kind}, not a regular file"
        raise _fail(path, f"cannot read file: {what}")
    cap = MAX_FILE_BYTES if max_bytes is None else max_bytes
    num = f"{NUM}|[+-]?(?i:nan|inf|infinity)" if nonfinite else NUM
    pattern = {"f": num, "i": INT, "t": _ISO + "Z?"}
    try:
        size = path.stat().st_size
        if size > cap:
            raise _fail(path, f"file of {size} bytes is larger than the reader's cap of {cap} bytes")
        with open(path, "rb") as fh:
            head, records, names = _prelude(path, fh)
            col_line = len(head)
            found, where = {}, {}
            missing = []
            for canon, fname, k, required in wanted:
                if fname in names:
                    found[canon], where[canon] = fname, (names.index(fname), k)
                elif required:
                    missing.append(f"{fname!r} ({canon})" if fname != canon else repr(fname))
            if missing:
                raise _fail(
                    path,
                    f"column(s) {', '.join(missing)} not in the column line (columns: {', '.join(names)}); "
                    "name them in the telemetry mapping ([.columns], docs/flight-data.md)",
                    col_line,
                    text=head[-1],
                )
            kinds = ["x"] * len(names)
            for j, k in where.values():
                kinds[j] = k
            cell = [r"[ \t]*(?:" + pattern[k] + r")[ \t]*" if k != "x" else r"[^,]*" for k in kinds]
            rx = re.compile(",".join(cell))
            out = _Columns(where, size, records, len(names))
            n = 0
            first = col_line + 1
            rest = b""
            while True:
                block = fh.read(_BLOCK_BYTES)
                if not block:
                    break
                data = rest + block
                cut = data.rfind(b"\n") + 1
                rest = data[cut:]
                if len(rest) > MAX_LINE + 1:
                    raise _fail(path, f"line longer than {MAX_LINE} characters", first)
                if not cut:
                    continue
                text = original = _check_text(path, data[:cut], first)
                del data
                if '"' in text:
                    text = _unquote(text)
                body = text.split("\n")
                body.pop()
                if not all(map(rx.fullmatch, body)):
                    j = next(j for j, ln in enumerate(body) if rx.fullmatch(ln) is None)
                    _diagnose(path, first + j, original.split("\n")[j], names, kinds, pattern)
                del original
                cells = np.array(",".join(body).split(","), dtype=str).reshape(len(body), len(names))
                del body, text
                m = cells.shape[0]
                out.reserve(n, m, cut)
                for c, (j, k) in where.items():
                    col = cells[:, j]
                    dest = out.arrays[c][n : n + m]
                    if k == "f":
                        with np.errstate(over="ignore", invalid="ignore"):
                            dest[:] = np.char.strip(col).astype(np.float64)
                    elif k == "i":
                        dest[:] = np.char.strip(col).astype(np.int64)
                    else:
                        dest[:], out.bad_time[n : n + m] = iso_seconds(col, time_ref)
                n += cells.shape[0]
                first += cells.shape[0]
                del cells
            if rest:
                raise _fail(
                    path,
                    "the last line has no line end: truncated file?",
                    first,
                    text=rest[:80].decode("utf-8", "replace"),
                )
    except OSError as exc:
        raise _fail(path, f"cannot read file: {exc.strerror or exc}") from None
    columns = {c: None for c, *_ in wanted}
    columns.update({c: a[:n] for c, a in out.arrays.items()})
    line_no = np.arange(col_line + 1, col_line + 1 + n, dtype=np.int64)
    table = MappedTable(path, columns, line_no, FileLines(path, head), records, names, found)
    table.bad_time = out.bad_time[:n]
    return table


def _diagnose(path, line_no, text, names, kinds, pattern):
    """The ParseError that says why record ``text`` does not match the mapped record grammar."""
    if not text.strip():
        raise _fail(path, "blank line among the records", line_no)
    if text.lstrip().startswith("#"):
        raise _fail(path, "comment line among the records", line_no, text=text)
    # NUL cannot be in the text (refused before): it keeps a quoted comma until the cell is quoted back
    cells = [c.replace("\0", ",") for c in _unquote(text, "\0").split(",")]
    if len(cells) != len(names):
        spans = " (a quoted field left open: fields do not span lines)" if text.count('"') % 2 else ""
        raise _fail(
            path, f"expected {len(names)} comma-separated fields, got {len(cells)}{spans}", line_no, text=text
        )
    want = {
        "f": "a decimal number",
        "i": "a non-negative integer (at most 9 digits)",
        "t": "an ISO-8601 date-time",
    }
    for cell, name, k in zip(cells, names, kinds, strict=True):
        if k != "x" and re.fullmatch(r"[ \t]*(?:" + pattern[k] + r")[ \t]*", cell) is None:
            raise _fail(path, f"expected {want[k]}, got {cell!r}", line_no, name, text)
    raise _fail(path, "malformed record", line_no, text=text)  # pragma: no cover


def mapped_time(smap, tab, run_epoch):
    """Seconds after the run epoch of a mapped table's ``t_s`` column, and the conversions counted."""
    t = tab.columns["t_s"]
    conv = []
    if smap.time == "iso":
        conv.append("time_from_iso")
    else:
        if smap.time_scale == "TDB":  # TDB seconds from the file epoch E, as elapsed TT seconds
            e = file_epoch(smap.epoch, "TDB") if smap.epoch else run_epoch.to("TDB")
            t -= _dtdb(e.jd1, e.jd2 + t / 86400.0) - _dtdb_of(e)
        shift = seconds_shift(run_epoch, smap.epoch, smap.time_scale)
        if shift != 0.0:
            t += shift  # in place: the table's own column
            conv.append("time_shifted")
    if smap.time_scale != run_epoch.scale:
        conv.append(f"time_from_{smap.time_scale.lower()}")
    return t, conv


def check_mapped_records(tab):
    """A mapped file's ``# records:`` line, when present, must equal the number of records."""
    if tab.records is None:
        return
    decl, line = tab.records
    n = tab.line_no.size
    if not re.fullmatch(r"\d{1,12}", decl):
        raise ParseError(
            f"expected the number of records, got {decl!r}", path=tab.path, line=line, field="records"
        )
    if int(decl) != n:
        raise ParseError(
            f"the file declares {int(decl)} records, it has {n} (truncated or edited file?)",
            path=tab.path,
            line=line,
            field="records",
            text=decl,
        )
