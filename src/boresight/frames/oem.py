"""CCSDS Orbit Ephemeris Message (OEM), KVN form, versions 2.0 and 3.0 (CCSDS 502.0-B-2/-3).

:func:`read_oem` returns an :class:`~boresight.frames.ephemeris_table.EphemerisTable` and follows
the rules shared with the orbit CSV reader (:mod:`boresight._lexing`: one
:class:`~boresight.errors.ParseError` naming file, line, field and text; BOM and CRLF accepted; plain
decimal numbers; strictly increasing time tags; a defect of one record an error with ``strict=True``,
else that record rejected and counted: :mod:`boresight.frames._orbit_records`). :func:`write_oem`
writes OEM 2.0.

Header: ``CCSDS_OEM_VERS`` (first keyword), ``CREATION_DATE``, ``ORIGINATOR``, optional ``MESSAGE_ID``,
``CLASSIFICATION``. Each segment: ``META_START`` ... ``META_STOP`` with ``OBJECT_NAME``, ``CENTER_NAME``
(must be EARTH), ``REF_FRAME``, ``TIME_SYSTEM``, ``START_TIME``, ``STOP_TIME`` mandatory and
``OBJECT_ID``, ``REF_FRAME_EPOCH``, ``USEABLE_START_TIME``, ``USEABLE_STOP_TIME``, ``INTERPOLATION``,
``INTERPOLATION_DEGREE`` optional; then data lines ``epoch x y z x_dot y_dot z_dot [x_ddot y_ddot
z_ddot]`` in km, km/s (accelerations are read and ignored), and optional
``COVARIANCE_START``/``COVARIANCE_STOP`` blocks, skipped and counted (``metadata["covariance_blocks"]``).
``COMMENT`` lines are allowed anywhere. Epochs are ``YYYY-MM-DDThh:mm:ss[.f]`` or ``YYYY-DDDThh:mm:ss[.f]``
with an optional ``Z``.

* REF_FRAME: ``GCRF`` is I. ``ICRF`` (Earth-centred) is taken as I: GCRS axes are ICRS-aligned by
  construction. ``EME2000`` (mean equator and equinox of J2000) is rotated to GCRS with the IAU 2006
  frame bias matrix (``erfa.bp06``, ~23 mas, ~0.8 m at 7000 km). Anything else is refused.
* TIME_SYSTEM: UTC, TAI, TT or TDB; the table epoch is the first record in that scale.
* Several segments are concatenated when they agree on object, centre, frame and time system;
  epochs must increase across them too; ``max_gap_s`` of the table still splits gaps.
* Every data epoch must lie within its segment's ``START_TIME`` .. ``STOP_TIME``.
"""

import calendar
import re

import numpy as np

from .._atomic import write_text_atomic
from .._lexing import MAX_VEL_M_S, TIME_SCALES, parse_number, quiet, read_lines, store_once
from ..errors import InputError, ParseError
from ._orbit_records import count_into, parse_value, screen_state_vectors
from .ephemeris_table import EphemerisTable
from .time import SECONDS_PER_DAY, Epoch

__all__ = ["read_oem", "write_oem"]

_KVN = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)\s*=\s*(.*?)\s*$")
_OEM_EPOCH = re.compile(r"^(\d{4})-(?:(\d{2})-(\d{2})|(\d{3}))T(\d{2}):(\d{2}):(\d{2}(?:\.\d{0,15})?)Z?$")
_OEM_HEADER_KEYS = {
    "CCSDS_OEM_VERS",
    "CREATION_DATE",
    "ORIGINATOR",
    "MESSAGE_ID",
    "CLASSIFICATION",
    "COMMENT",
}
_OEM_META_MANDATORY = ("OBJECT_NAME", "CENTER_NAME", "REF_FRAME", "TIME_SYSTEM", "START_TIME", "STOP_TIME")
_OEM_META_OPTIONAL = {
    "OBJECT_ID",
    "REF_FRAME_EPOCH",
    "USEABLE_START_TIME",
    "USEABLE_STOP_TIME",
    "INTERPOLATION",
    "INTERPOLATION_DEGREE",
    "COMMENT",
}
_OEM_FRAMES = ("GCRF", "ICRF", "EME2000")
_OEM_FIELDS = ("EPOCH", "X", "Y", "Z", "X_DOT", "Y_DOT", "Z_DOT", "X_DDOT", "Y_DDOT", "Z_DDOT")


def _oem_epoch_fields(text, *, path, line, field, raw):
    """(y, mo, d, h, mi, s) of an OEM epoch string, with calendar ranges checked."""
    m = _OEM_EPOCH.match(text.strip())
    if m is None:
        raise ParseError(
            "expected an epoch YYYY-MM-DDThh:mm:ss[.f] or YYYY-DDDThh:mm:ss[.f]",
            path=path,
            line=line,
            field=field,
            text=raw,
        )
    y = int(m[1])
    if m[4] is not None:
        doy = int(m[4])
        if not 1 <= doy <= 365 + calendar.isleap(y):
            raise ParseError(f"day of year {doy} out of range", path=path, line=line, field=field, text=raw)
        cum = np.cumsum([0] + [calendar.monthrange(y, k)[1] for k in range(1, 13)])
        mo = int(np.searchsorted(cum, doy, side="left"))
        d = doy - int(cum[mo - 1])
    else:
        mo, d = int(m[2]), int(m[3])
        if not (1 <= mo <= 12 and 1 <= d <= calendar.monthrange(y, mo)[1]):
            raise ParseError("invalid calendar date", path=path, line=line, field=field, text=raw)
    h, mi, s = int(m[5]), int(m[6]), float(m[7])
    if not (1900 <= y <= 2200 and h < 24 and mi < 60 and s < 61.0):
        raise ParseError(
            "date or time of day out of range (years 1900-2200)", path=path, line=line, field=field, text=raw
        )
    return y, mo, d, h, mi, s


def _to_tt(fields, scale, *, path, lines, texts, field):
    """Two-part TT JD arrays and scale JD of epoch field tuples; errors name the line."""
    import erfa

    cols = [np.array(c) for c in zip(*fields, strict=True)]

    def convert():
        j1, j2 = erfa.dtf2d(scale, *cols)
        if scale == "UTC":
            t1, t2 = erfa.taitt(*erfa.utctai(j1, j2))
        elif scale == "TAI":
            t1, t2 = erfa.taitt(j1, j2)
        elif scale == "TT":
            t1, t2 = j1, j2
        else:  # TDB; TT argument for dtdb is good to < 1 ns
            t1, t2 = erfa.tdbtt(j1, j2, erfa.dtdb(j1, j2, 0.0, 0.0, 0.0, 0.0))
        return j1, j2, t1, t2

    try:
        out, problems = quiet(convert)
    except (erfa.ErfaError, ValueError) as exc:
        out, problems = None, [str(exc)]
    if problems:  # locate the offending record
        for f, ln, tx in zip(fields, lines, texts, strict=True):
            try:
                _, bad = quiet(erfa.dtf2d, scale, *f)
            except (erfa.ErfaError, ValueError) as exc:
                bad = [str(exc)]
            if bad:
                raise ParseError(f"invalid {scale} epoch: {bad[0]}", path=path, line=ln, field=field, text=tx)
        raise ParseError(
            f"cannot convert {scale} epochs: {problems[0]}", path=path, line=lines[0], field=field
        )
    return tuple(np.atleast_1d(x) for x in out)


def read_oem(path, *, nodes=4, max_gap_s=None, strict=True, rejected=None):
    """Read a CCSDS OEM in KVN form (rules in the module docstring) into an EphemerisTable.

    Positions and velocities are converted from km, km/s to m, m/s and, for EME2000, rotated to GCRS
    axes. ``metadata`` holds the header keys, each segment's metadata, ``covariance_blocks`` and
    ``comments`` (counts), the source ``lines`` of the records kept and ``rejected`` (counts).

    Parameters
    ----------
    path : str or path-like
    nodes, max_gap_s
        Passed to :class:`~boresight.frames.ephemeris_table.EphemerisTable`. A rejected record
        leaves a step in the table like any missing one: ``max_gap_s`` splits the table there when
        the step is longer, and a query in it is a DataRangeError.
    strict : bool
        A record-level defect (:data:`~boresight.frames._orbit_records.ORBIT_REJECTION_REASONS` but
        ``bad_time``: a ``nan``/``inf`` value, a radius or speed out of range, a repeated or
        out-of-order epoch; bounds in :mod:`boresight.frames._orbit_records`) is a ParseError naming
        file, line and field (default). With False that record is rejected and counted, and the
        table is the one of the file without that line (its epoch the first record kept). An epoch
        that is not a valid date, or lies outside its segment's START_TIME .. STOP_TIME, stays a
        file-level defect.
    rejected : dict, optional
        Filled with the rejected records by reason (every reason listed, added to what is there).

    Raises
    ------
    ParseError
        Any malformation or inconsistency of the file (fewer than 2 records kept, epochs mostly out
        of order included), or with ``strict`` a record-level defect; naming file, line, field, text.
    """
    lines = read_lines(path)
    rd = _OemLines(path)
    for k, ln in enumerate(lines, start=1):
        rd.line(k, ln)
    if rd.state != "data":
        where = {
            "header": "no META_START block",
            "meta": "missing META_STOP",
            "cov": "missing COVARIANCE_STOP",
        }
        raise ParseError(f"file ends early: {where[rd.state]}", path=path, line=len(lines))
    rd.segments.append(rd.seg)
    return _oem_table(
        rd.header,
        rd.segments,
        path,
        nodes,
        max_gap_s,
        rd.n_cov,
        rd.n_comment,
        strict=strict,
        rejected=rejected,
    )


class _OemLines:
    """The OEM as read line by line: the state ('header', 'meta', 'data', 'cov'), the header, the
    segments read so far and the current one, and the counts of covariance blocks and comments."""

    def __init__(self, path):
        self.path = path
        self.header, self.header_line = {}, {}
        self.segments = []
        self.state = "header"
        self.seg = None
        self.n_cov = 0
        self.n_comment = 0
        self.first_keyword = True

    def line(self, k, ln):
        """Read line ``k`` (text ``ln``) in the current state."""
        s = ln.strip()
        if not s:
            return
        if s.startswith("COMMENT") and (len(s) == 7 or s[7] in " \t"):
            self.n_comment += 1
        elif self.state == "cov":
            if s == "COVARIANCE_STOP":
                self.state = "data"
            elif s.split("=")[0].strip() == "EPOCH":
                self.n_cov += 1
        elif self.state == "header":
            self._header_line(k, ln, s)
        elif self.state == "meta":
            self._meta_line(k, ln, s)
        else:
            self._data_line(k, ln, s)

    def _header_line(self, k, ln, s):
        path = self.path
        if s == "META_START":
            _require(self.header, ("CCSDS_OEM_VERS", "CREATION_DATE", "ORIGINATOR"), path, k, "header")
            self.seg = _new_segment(k)
            self.state = "meta"
            return
        kv = _KVN.match(s)
        if kv is None:
            raise ParseError("expected 'KEYWORD = value' in the header", path=path, line=k, text=ln)
        key, value = kv[1], kv[2]
        if key not in _OEM_HEADER_KEYS:
            raise ParseError("unknown header keyword", path=path, line=k, field=key, text=ln)
        if self.first_keyword and key != "CCSDS_OEM_VERS":
            raise ParseError(
                "the first keyword must be CCSDS_OEM_VERS", path=path, line=k, field=key, text=ln
            )
        self.first_keyword = False
        if key == "CCSDS_OEM_VERS" and value not in ("2.0", "3.0"):
            raise ParseError(
                f"unsupported OEM version {value!r} (2.0 and 3.0 are read)",
                path=path,
                line=k,
                field=key,
                text=ln,
            )
        store_once(self.header, self.header_line, key, value, path=path, line=k, text=ln)

    def _meta_line(self, k, ln, s):
        path, seg = self.path, self.seg
        if s == "META_STOP":
            _require(seg["meta"], _OEM_META_MANDATORY, path, k, "META block")
            _check_meta(seg, self.segments, path)
            self.state = "data"
            return
        kv = _KVN.match(s)
        if kv is None:
            raise ParseError("expected 'KEYWORD = value' in the META block", path=path, line=k, text=ln)
        key, value = kv[1], kv[2]
        if key not in _OEM_META_MANDATORY and key not in _OEM_META_OPTIONAL:
            raise ParseError("unknown META keyword", path=path, line=k, field=key, text=ln)
        store_once(seg["meta"], seg["meta_line"], key, value, path=path, line=k, text=ln)

    def _data_line(self, k, ln, s):
        if s == "COVARIANCE_START":
            self.state = "cov"
        elif s == "META_START":
            self.segments.append(self.seg)
            self.seg = _new_segment(k)
            self.state = "meta"
        elif "=" in s or s in ("META_STOP", "COVARIANCE_STOP"):
            raise ParseError(
                "keyword not allowed in a data block (expected 'epoch x y z x_dot y_dot z_dot')",
                path=self.path,
                line=k,
                text=ln,
            )
        else:
            _state_vector(self.path, self.seg, k, ln, s)


def _state_vector(path, seg, k, ln, s):
    """Append the data line ``k`` (epoch, position, velocity, optional acceleration) to ``seg``."""
    toks = s.split()
    if len(toks) not in (7, 10):
        raise ParseError(
            f"expected 7 values (epoch, x y z [km], x_dot y_dot z_dot [km/s]) or 10, got {len(toks)}",
            path=path,
            line=k,
            text=ln,
        )
    ep = _oem_epoch_fields(toks[0], path=path, line=k, field="EPOCH", raw=ln)
    # position and velocity out of range are record defects, screened with the table
    vals = [
        parse_value(tok, path=path, line=k, field=name, text=ln)
        for tok, name in zip(toks[1:7], _OEM_FIELDS[1:7], strict=True)
    ]
    for tok, name in zip(toks[7:], _OEM_FIELDS[7:], strict=False):  # accelerations: read and ignored
        parse_number(tok, path=path, line=k, field=name, text=ln, bound=MAX_VEL_M_S / 1e3)
    seg["rows"].append((ep, vals))
    seg["lines"].append(k)
    seg["texts"].append(ln)


def _new_segment(line):
    """An empty segment whose META block starts at ``line``."""
    return {"meta": {}, "meta_line": {}, "start_line": line, "rows": [], "lines": [], "texts": []}


def _require(d, keys, path, line, where):
    for key in keys:
        if key not in d:
            raise ParseError(f"mandatory keyword missing from the {where}", path=path, line=line, field=key)


def _check_meta(seg, segments, path):
    meta, ml = seg["meta"], seg["meta_line"]

    def bad(key, problem):
        raise ParseError(problem, path=path, line=ml[key], field=key, text=meta[key])

    if meta["CENTER_NAME"].upper() != "EARTH":
        bad("CENTER_NAME", "only geocentric ephemerides are read (CENTER_NAME = EARTH)")
    if meta["REF_FRAME"].upper() not in _OEM_FRAMES:
        bad("REF_FRAME", f"unsupported reference frame (read: {', '.join(_OEM_FRAMES)})")
    if meta["TIME_SYSTEM"].upper() not in TIME_SCALES:
        bad("TIME_SYSTEM", f"unsupported time system (read: {', '.join(TIME_SCALES)})")
    if segments:
        first = segments[0]["meta"]
        for key in ("OBJECT_NAME", "CENTER_NAME", "REF_FRAME", "TIME_SYSTEM"):
            if meta[key].upper() != first[key].upper():
                bad(key, f"differs from the first segment ({first[key]!r}); one file, one object and frame")
    scale = meta["TIME_SYSTEM"].upper()
    times = {}
    for key in ("START_TIME", "STOP_TIME", "USEABLE_START_TIME", "USEABLE_STOP_TIME"):
        if key in meta:
            f = _oem_epoch_fields(meta[key], path=path, line=ml[key], field=key, raw=meta[key])
            tt = _to_tt([f], scale, path=path, lines=[ml[key]], texts=[meta[key]], field=key)
            times[key] = (tt[2][0] - 2451545.0 + tt[3][0]) * SECONDS_PER_DAY
    if times["STOP_TIME"] < times["START_TIME"]:
        bad("STOP_TIME", "STOP_TIME is before START_TIME")
    for key in ("USEABLE_START_TIME", "USEABLE_STOP_TIME"):
        if key in times and not times["START_TIME"] - 1e-6 <= times[key] <= times["STOP_TIME"] + 1e-6:
            bad(key, "useable time outside START_TIME .. STOP_TIME")
    seg["span_tt_s"] = (times["START_TIME"], times["STOP_TIME"])


def _oem_table(header, segments, path, nodes, max_gap_s, n_cov, n_comment, *, strict, rejected):
    import erfa

    meta0 = segments[0]["meta"]
    scale = meta0["TIME_SYSTEM"].upper()
    fields, vals, lines, texts, seg_of = [], [], [], [], []
    for j, seg in enumerate(segments):
        for (ep, v), ln, tx in zip(seg["rows"], seg["lines"], seg["texts"], strict=True):
            fields.append(ep)
            vals.append(v)
            lines.append(ln)
            texts.append(tx)
            seg_of.append(j)
    if len(fields) < 2:
        raise ParseError(
            f"need at least 2 ephemeris records, got {len(fields)}",
            path=path,
            line=segments[-1]["start_line"],
        )
    j1, j2, t1, t2 = _to_tt(fields, scale, path=path, lines=lines, texts=texts, field="EPOCH")
    t_j2000 = (t1 - 2451545.0 + t2) * SECONDS_PER_DAY  # only for the START/STOP check (µs-level)
    for k, j in enumerate(seg_of):
        lo, hi = segments[j]["span_tt_s"]
        if not lo - 1e-6 <= t_j2000[k] <= hi + 1e-6:
            raise ParseError(
                f"epoch outside the segment's START_TIME .. STOP_TIME (META block at line "
                f"{segments[j]['start_line']})",
                path=path,
                line=lines[k],
                field="EPOCH",
                text=texts[k],
            )
    t_all = ((t1 - t1[0]) + (t2 - t2[0])) * SECONDS_PER_DAY
    data = np.array(vals) * 1e3
    keep, counts = screen_state_vectors(
        path,
        t_all,
        data[:, :3],
        data[:, 3:],
        lines,
        strict=strict,
        fields=_OEM_FIELDS[:7],
        texts=texts,
        check_time=False,
    )
    if np.count_nonzero(keep) < 2:
        raise ParseError(
            f"need at least 2 ephemeris records, got {int(np.count_nonzero(keep))} usable of {keep.size} "
            f"(rejected {counts})",
            path=path,
            line=segments[-1]["start_line"],
        )
    count_into(rejected, counts)
    # the table starts at the first record kept: the same table as the file without the rejected lines
    j1, j2, t1, t2 = j1[keep], j2[keep], t1[keep], t2[keep]
    t_s = ((t1 - t1[0]) + (t2 - t2[0])) * SECONDS_PER_DAY
    r, v = data[keep, :3], data[keep, 3:]
    lines = [ln for ln, k in zip(lines, keep, strict=True) if k]
    frame = meta0["REF_FRAME"].upper()
    if frame == "EME2000":
        rb = erfa.bp06(2451545.0, 0.0)[0]  # r_EME2000 = rb @ r_GCRS; rb is constant
        r, v = r @ rb, v @ rb
    epoch = Epoch(float(j1[0]), float(j2[0]), scale)
    meta = {
        "header": dict(header),
        "segments": [dict(s["meta"]) for s in segments],
        "covariance_blocks": n_cov,
        "comments": n_comment,
        "lines": tuple(lines),
        "ref_frame": frame,
        "rejected": counts,
    }
    return EphemerisTable(epoch, t_s, r, v, nodes=nodes, max_gap_s=max_gap_s, source=str(path), metadata=meta)


def _oem_epochs(table, scale):
    import erfa

    jd1, jd2 = table.epoch.jd(table.t_s, scale)
    jd1, jd2 = np.broadcast_arrays(jd1, jd2)
    y, mo, d, hmsf = erfa.d2dtf(scale, 9, jd1, jd2)
    return [
        f"{a:04d}-{b:02d}-{c:02d}T{h[0]:02d}:{h[1]:02d}:{h[2]:02d}.{h[3]:09d}"
        for a, b, c, h in zip(y, mo, d, hmsf, strict=True)
    ]


def write_oem(
    path,
    table,
    *,
    creation_date,
    object_name="SPACECRAFT",
    object_id="UNKNOWN",
    originator="boresight",
    time_system=None,
):
    """Write an EphemerisTable as a CCSDS OEM 2.0 (KVN), GCRF, km and km/s, atomically.

    Parameters
    ----------
    path : str or path-like
        The file to write.
    table : EphemerisTable
        Geocentric positions and velocities in I (GCRS axes).
    creation_date : str
        The ``CREATION_DATE`` stamp, UTC, ISO-8601 ``YYYY-MM-DDThh:mm:ss[.f]`` (or day-of-year
        ``YYYY-DDDThh:mm:ss[.f]``), optional ``Z``; required, so that the same inputs always give the
        same bytes (no wall-clock read).
    object_name, object_id, originator : str
        Header and metadata values.
    time_system : str, optional
        Scale of the written epochs, one of UTC, TAI, TT, TDB (default the table epoch's scale).

    Returns
    -------
    pathlib.Path
        The path written.

    Notes
    -----
    Epochs are written to 1 ns and values with 17 significant digits, so that reading back
    reproduces positions to a few ulp and times to ≤ 1 ns.
    """
    scale = (time_system or table.epoch.scale).upper()
    if scale not in TIME_SCALES:
        raise InputError(f"write_oem: time system {scale} cannot be written; use one of {TIME_SCALES}")
    _check_creation_date(creation_date)
    epochs = _oem_epochs(table, scale)
    out = [
        "CCSDS_OEM_VERS = 2.0",
        f"CREATION_DATE = {creation_date}",
        f"ORIGINATOR = {originator}",
        "",
        "META_START",
        f"OBJECT_NAME = {object_name}",
        f"OBJECT_ID = {object_id}",
        "CENTER_NAME = EARTH",
        "REF_FRAME = GCRF",
        f"TIME_SYSTEM = {scale}",
        f"START_TIME = {epochs[0]}",
        f"STOP_TIME = {epochs[-1]}",
        "META_STOP",
        "",
    ]
    km = np.column_stack([table.r_I, table.v_I]) / 1e3
    out.extend(f"{ep} " + " ".join(f"{x:.17g}" for x in row) for ep, row in zip(epochs, km, strict=True))
    return write_text_atomic(path, "\n".join(out) + "\n")


def _check_creation_date(creation_date):
    """An InputError unless ``creation_date`` is an OEM epoch string (ISO-8601, UTC)."""
    if not isinstance(creation_date, str):
        raise InputError(
            f"write_oem: creation_date must be an ISO-8601 UTC string such as '2026-03-20T00:00:00Z', "
            f"got {type(creation_date).__name__}"
        )
    try:
        _oem_epoch_fields(creation_date, path=None, line=None, field="CREATION_DATE", raw=creation_date)
    except ParseError as exc:
        raise InputError(
            f"write_oem: creation_date must be an ISO-8601 UTC string such as '2026-03-20T00:00:00Z', "
            f"got {creation_date!r} ({exc.problem})"
        ) from None
