"""The boresight orbit CSV (``docs/formats.md``), format version 1: reader and writer.

The reader returns an :class:`~boresight.frames.ephemeris_table.EphemerisTable` and follows the
rules shared with the OEM reader (:mod:`boresight._lexing`: one :class:`~boresight.errors.ParseError`
naming file, line, field and text; BOM and CRLF accepted; plain decimal numbers; strictly increasing
time tags). A defect of one record (a ``nan``/``inf`` value, a time tag, radius or speed out of range, a
repeated or out-of-order time tag: :mod:`boresight.frames._orbit_records`) is an error with
``strict=True`` (the default) and otherwise rejects that record, counted (docs/reliability.md §26).

A header block of ``# key: value`` lines, then the column line, then one record per line::

    # format: boresight-orbit-csv
    # format_version: 1
    # time_scale: UTC
    # epoch: 2026-03-20T00:00:00.000000000Z
    # frame: GCRS
    # center: EARTH
    # object_name: TELESCOPE-1
    t_s,x_I_m,y_I_m,z_I_m,vx_I_m_s,vy_I_m_s,vz_I_m_s
    0.0,6853136.6,0.0,0.0,0.0,-968.4,7560.5

Keys: ``format`` (= ``boresight-orbit-csv``), ``format_version`` (= ``1``), ``time_scale`` (UTC, TAI,
TT or TDB: the scale of ``epoch``; ``t_s`` are elapsed SI seconds after it), ``epoch`` (ISO-8601 in
that scale, ``Z`` only for UTC) and ``frame`` (= ``GCRS``) are mandatory; ``center`` (= ``EARTH``) and
``object_name`` are optional. Any other key is an error. Lines starting ``##`` are free comments
anywhere; blank lines are skipped. Columns are exactly the seven above (metres, m/s).
"""

import numpy as np

from .._atomic import write_text_atomic
from .._lexing import TIME_SCALES, check_columns, quiet, read_lines, store_once
from ..errors import InputError, ParseError
from ._orbit_records import count_into, parse_value, screen_state_vectors
from .ephemeris_table import EphemerisTable
from .time import Epoch

__all__ = ["CSV_COLUMNS", "CSV_FORMAT", "CSV_VERSION", "read_orbit_csv", "write_orbit_csv"]

CSV_COLUMNS = ("t_s", "x_I_m", "y_I_m", "z_I_m", "vx_I_m_s", "vy_I_m_s", "vz_I_m_s")
"""The column line of the orbit CSV: time [s after the epoch], position [m] and velocity [m/s] in I."""
CSV_FORMAT = "boresight-orbit-csv"
CSV_VERSION = "1"


def read_orbit_csv(path, *, nodes=4, max_gap_s=None, strict=True, rejected=None):
    """Read a boresight orbit CSV (format in the module docstring) into an EphemerisTable.

    Parameters
    ----------
    path : str or path-like
    nodes, max_gap_s
        Passed to :class:`~boresight.frames.ephemeris_table.EphemerisTable`. A rejected record
        leaves a step in the table like any missing one: ``max_gap_s`` splits the table there when
        the step is longer, and a query in it is a DataRangeError.
    strict : bool
        A record-level defect (:data:`~boresight.frames._orbit_records.ORBIT_REJECTION_REASONS`: a
        ``nan``/``inf`` value, a time tag, radius or speed out of range, a repeated or out-of-order
        time tag; bounds in :mod:`boresight.frames._orbit_records`) is a ParseError naming file,
        line and field (default). With False that record is rejected and counted, and the table is
        the one of the file without that line.
    rejected : dict, optional
        Filled with the rejected records by reason (every reason listed, added to what is there);
        the counts are also ``metadata["rejected"]``.

    Raises
    ------
    ParseError
        Any malformation of the file (header, columns, field count, a value that is not a number, a
        last line without its line end, fewer than 2 records kept, time tags mostly out of order),
        or with ``strict`` a record-level defect; naming file, line, field and text.
    """
    lines = read_lines(path)
    header = {}
    header_line = {}
    known = {"format", "format_version", "time_scale", "epoch", "frame", "center", "object_name"}
    rows, row_lines, row_texts = [], [], []
    columns_seen = False
    for k, ln in enumerate(lines, start=1):
        s = ln.strip()
        if not s or s.startswith("##"):
            continue
        if s.startswith("#"):
            if columns_seen:
                raise ParseError("header line after the column line", path=path, line=k, text=ln)
            key, sep, value = s[1:].partition(":")
            key, value = key.strip(), value.strip()
            if not sep or not key:
                raise ParseError(
                    "expected '# key: value' (free comments start with '##')", path=path, line=k, text=ln
                )
            if key not in known:
                raise ParseError(
                    f"unknown header key (known: {', '.join(sorted(known))})",
                    path=path,
                    line=k,
                    field=key,
                    text=ln,
                )
            store_once(header, header_line, key, value, path=path, line=k, text=ln, what="header key")
            continue
        if not columns_seen:
            check_columns(path, k, s, CSV_COLUMNS, strip=True)
            columns_seen = True
            _check_csv_header(header, header_line, path, k)
            continue
        toks = s.split(",")
        if len(toks) != len(CSV_COLUMNS):
            raise ParseError(
                f"expected {len(CSV_COLUMNS)} comma-separated values, got {len(toks)}",
                path=path,
                line=k,
                text=ln,
            )
        # values out of range are record defects, screened below (docs/reliability.md §26)
        rows.append(
            [
                parse_value(tok, path=path, line=k, field=name, text=ln)
                for tok, name in zip(toks, CSV_COLUMNS, strict=True)
            ]
        )
        row_lines.append(k)
        row_texts.append(ln)
    if not columns_seen:
        _check_csv_header(header, header_line, path, len(lines))
        raise ParseError(f"no column line {','.join(CSV_COLUMNS)}", path=path, line=len(lines))
    if len(rows) < 2:
        raise ParseError(f"need at least 2 records, got {len(rows)}", path=path, line=len(lines))
    data = np.array(rows)
    keep, counts = screen_state_vectors(
        path,
        data[:, 0],
        data[:, 1:4],
        data[:, 4:7],
        row_lines,
        strict=strict,
        fields=CSV_COLUMNS,
        texts=row_texts,
    )
    data = data[keep]
    if data.shape[0] < 2:
        raise ParseError(
            f"need at least 2 records, got {data.shape[0]} usable of {keep.size} (rejected {counts})",
            path=path,
            line=len(lines),
        )
    count_into(rejected, counts)
    epoch = _csv_epoch(header, header_line, path)
    meta = {
        "format_version": header["format_version"],
        "object_name": header.get("object_name"),
        "lines": tuple(int(k) for k in np.asarray(row_lines)[keep]),
        "rejected": counts,
    }
    return EphemerisTable(
        epoch,
        data[:, 0],
        data[:, 1:4],
        data[:, 4:7],
        nodes=nodes,
        max_gap_s=max_gap_s,
        source=str(path),
        metadata=meta,
    )


def _check_csv_header(header, header_line, path, line):
    for key in ("format", "format_version", "time_scale", "epoch", "frame"):
        if key not in header:
            raise ParseError(
                f"missing mandatory header key '# {key}: ...' before the column line",
                path=path,
                line=line,
                field=key,
            )
    checks = (
        ("format", (CSV_FORMAT,)),
        ("format_version", (CSV_VERSION,)),
        ("time_scale", TIME_SCALES),
        ("frame", ("GCRS",)),
        ("center", ("EARTH",)),
    )
    for key, allowed in checks:
        if key in header and header[key] not in allowed:
            raise ParseError(
                f"expected one of {', '.join(allowed)}, got {header[key]!r}",
                path=path,
                line=header_line[key],
                field=key,
                text=header[key],
            )
    _csv_epoch(header, header_line, path)


def _csv_epoch(header, header_line, path):
    try:
        epoch, problems = quiet(Epoch.from_iso, header["epoch"], header["time_scale"])
    except (InputError, ValueError) as exc:
        problems = [str(exc)]
    if problems:
        raise ParseError(
            f"invalid epoch: {problems[0]}",
            path=path,
            line=header_line["epoch"],
            field="epoch",
            text=header["epoch"],
        )
    return epoch


def write_orbit_csv(path, table, *, object_name=None):
    """Write an EphemerisTable as a boresight orbit CSV, atomically; exact float round trip.

    The epoch is written as ISO-8601 with 9 decimals in the table epoch's scale (UTC, TAI, TT or
    TDB); values with ``repr`` (shortest exact round trip).
    """
    scale = table.epoch.scale
    if scale not in TIME_SCALES:
        raise InputError(f"write_orbit_csv: epoch scale {scale} cannot be written; use one of {TIME_SCALES}")
    out = [
        f"# format: {CSV_FORMAT}",
        f"# format_version: {CSV_VERSION}",
        f"# time_scale: {scale}",
        f"# epoch: {table.epoch.iso(9)}",
        "# frame: GCRS",
        "# center: EARTH",
    ]
    if object_name is not None:
        out.append(f"# object_name: {object_name}")
    out.append(",".join(CSV_COLUMNS))
    data = np.column_stack([table.t_s, table.r_I, table.v_I])
    out.extend(",".join(repr(float(x)) for x in row) for row in data)
    return write_text_atomic(path, "\n".join(out) + "\n")
