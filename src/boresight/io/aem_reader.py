"""Strict reader of CCSDS AEM files, KVN, ADM v1 and v2 ([CCSDS-ADM]; layout: :mod:`boresight.io.aem`).

:func:`read_aem` reads the files that :func:`~boresight.io.aem_message.write_aem` writes and other
AEMs of quaternion segments into an :class:`~boresight.io.aem_message.AttitudeEphemerisMessage`. Any
malformed or inconsistent input is one :class:`~boresight.errors.ParseError` naming the file, line
and field (docs/reliability.md §23-24). The file is streamed in 1 MB blocks
(:mod:`boresight.io._kvn_stream`) and each segment's data lines gathered into arrays: memory is
bounded by the arrays returned, not by the file's text (docs/reliability.md §29).

Reader rules
------------
UTF-8 (BOM and CRLF accepted), blank lines anywhere, ``KEYWORD = value`` lines; header, then one or
more ``META_START..META_STOP`` / ``DATA_START..DATA_STOP`` pairs; COMMENT lines only at the start of
the header, of a metadata block and of a data block; every keyword known for the file's version,
given once, mandatory ones present (keyword order within a section is not enforced); conditional
keywords present exactly when their ATTITUDE_TYPE needs them. Numbers are plain decimal literals
with a bound; ``|‖q‖ − 1| ≤ 1e-6`` is kept as written, up to 1e-3 renormalised with a
:class:`~boresight.errors.DataRepairWarning`, beyond an error; epochs strictly increasing and inside
``START_TIME..STOP_TIME``; ``USEABLE_*`` inside those.

ADM v1 differences read (504.0-B-1): ``ATTITUDE_DIR`` (A2B, or B2A: the frames are swapped so that
the model still holds ``q`` of REF_FRAME_B relative to REF_FRAME_A), ``QUATERNION_TYPE`` (FIRST:
``QC Q1 Q2 Q3``; LAST: ``Q1 Q2 Q3 QC``), ``QUATERNION/RATE`` with ``RATE_FRAME``: the
``X/Y/Z_RATE`` [deg/s] are read as angular-velocity components in RATE_FRAME and the segment becomes
``QUATERNION/ANGVEL``. Because v1 left that meaning loose (Orekit reads them as Euler-angle rates
with EULER_ROT_SEQ), a QUATERNION/RATE segment with ``EULER_ROT_SEQ`` or with ``ATTITUDE_DIR = B2A``
is refused rather than guessed. Euler-angle and spin segments are refused (this reader would drop
them): convert them to quaternions first.
"""

import pathlib
import re
import warnings

import numpy as np

from .._lexing import FileLines, parse_number
from ..errors import DataRepairWarning, InputError, ParseError
from ._kvn import NORM_KEEP, NORM_MAX, STRUCT, STRUCT_LINE, store_keyword
from ._kvn_stream import KvnLines, kvn_items
from .aem_message import (
    AEM_HEADER_KEYS,
    AEM_MAX_ANGVEL_DEG_S,
    AEM_MAX_QDOT,
    AEM_NAME,
    AemSegment,
    AttitudeEphemerisMessage,
    parse_aem_epoch,
    seconds_between,
)
from .apm_message import TIME_SYSTEMS

__all__ = ["read_aem", "read_aem_with_lines"]

_N_VALUES = {"QUATERNION": 4, "QUATERNION/DERIVATIVE": 8, "QUATERNION/ANGVEL": 7, "QUATERNION/RATE": 7}
_REFUSED_TYPES = (
    "EULER_ANGLE",
    "EULER_ANGLE/DERIVATIVE",
    "EULER_ANGLE/ANGVEL",
    "EULER_ANGLE/RATE",
    "SPIN",
    "SPIN/NUTATION",
    "SPIN/NUTATION_MOM",
)

_META_COMMON = (
    "OBJECT_NAME",
    "OBJECT_ID",
    "CENTER_NAME",
    "REF_FRAME_A",
    "REF_FRAME_B",
    "TIME_SYSTEM",
    "START_TIME",
    "USEABLE_START_TIME",
    "USEABLE_STOP_TIME",
    "STOP_TIME",
    "ATTITUDE_TYPE",
    "EULER_ROT_SEQ",
    "INTERPOLATION_METHOD",
    "INTERPOLATION_DEGREE",
)
_META = {
    "1.0": (*_META_COMMON, "ATTITUDE_DIR", "QUATERNION_TYPE", "RATE_FRAME"),
    "2.0": (*_META_COMMON, "ANGVEL_FRAME"),
}
_REQUIRED_V2 = (
    "OBJECT_NAME",
    "OBJECT_ID",
    "REF_FRAME_A",
    "REF_FRAME_B",
    "TIME_SYSTEM",
    "START_TIME",
    "STOP_TIME",
)
_META_REQUIRED = {
    "1.0": (*_REQUIRED_V2, "ATTITUDE_TYPE", "ATTITUDE_DIR"),
    "2.0": (*_REQUIRED_V2, "ATTITUDE_TYPE"),
}


_UNSET = object()
_CHUNK = 1024  # data lines converted to arrays at a time: the Python objects held stay this few


class _Reader:
    """The KVN items of the streamed file, one looked ahead (no line kept: docs/reliability.md §29)."""

    def __init__(self, path):
        self.path = path
        self.lines = KvnLines(path, end_markers=("DATA_STOP",))
        self._items = kvn_items(path, self.lines)
        self._next = _UNSET
        self.stream_failed = False  # the file's text is defective: that error is the answer
        self.data_lines = []  # per segment: the file line of each data line
        self.repairs = []  # DataRepairWarning messages, given once the rest of the file is known sound

    @property
    def n_lines(self):
        return self.lines.n_lines  # set once the items are exhausted, the only time it is asked

    def error(self, problem, line=None, field=None, text=None):
        return ParseError(problem, path=self.path, line=line, field=field, text=text)

    def peek(self):
        if self._next is _UNSET:
            try:
                self._next = next(self._items, None)
            except ParseError:
                self.stream_failed = True
                raise
        return self._next

    def advance(self):
        self._next = _UNSET

    def take(self):
        """:meth:`peek` and :meth:`advance` in one call (once a data line: the hot path)."""
        it, self._next = self._next, _UNSET
        if it is _UNSET:
            try:
                it = next(self._items, None)
            except ParseError:
                self.stream_failed = True
                raise
        return it

    def drain(self):
        """Read the rest of the file: a defect of its text ranks before a reader's error (as when the
        whole file was checked first)."""
        if not self.stream_failed:
            for _ in self._items:
                pass

    def end_error(self, expected):
        return self.error(f"file ends early: expected {expected}", self.n_lines or None, expected)

    def line_text(self, k):
        """The text of line ``k``, read back (for an error found after its line was passed)."""
        return FileLines(self.path, [])[int(k) - 1]


class _Rows:
    """The data lines of a segment as arrays: file line, seconds, numbers.

    Filled :data:`_CHUNK` rows at a time into arrays sized for the rows the rest of the file can
    hold (its bytes over the bytes a data line has so far), grown by a quarter when short: memory
    is that of the arrays, not of per-line Python objects (docs/reliability.md §29).
    """

    def __init__(self, n_values, lines):
        self.n, self.prev = 0, None  # rows; (line, exact Decimal seconds) of the last one
        self._lines, self._nbytes = lines, 0
        self._k, self._t, self._v = self._rows = ([], [], [])
        self._arrays = [np.empty(0, np.int64), np.empty(0), np.empty((0, n_values))]

    def add(self, k, t, vals, raw):
        self._k.append(k)
        self._t.append(float(t))
        self._v.append(vals)
        self.n += 1
        self.prev = (k, t)
        self._nbytes += len(raw) + 1
        if len(self._k) == _CHUNK:
            self._flush()

    def _flush(self, last=False):
        m = len(self._rows[0])
        a = self.n - m
        have = self._arrays[0].shape[0]
        if self.n > have:
            rest = max(self._lines.size - self._lines.offset, 0)
            rows_left = rest * self.n / self._nbytes  # the rest of the file, at this segment's line size
            cap = self.n if last else max(int(self.n + 1.02 * rows_left) + 16, int(1.25 * have))
            for i, old in enumerate(self._arrays):
                self._arrays[i] = np.empty((cap, *old.shape[1:]), old.dtype)
                self._arrays[i][:a] = old[:a]
                del old  # freed before the next array is allocated
        for arr, part in zip(self._arrays, self._rows, strict=True):
            arr[a : self.n] = part
            part.clear()

    def arrays(self):
        """``(line, t, vals)``: int64 (n,), float64 (n,), float64 (n, values a line); handed over."""
        self._flush(last=True)
        line, t, vals = (arr[: self.n] for arr in self._arrays)
        self._arrays = None
        if line.base is not None and line.base.shape[0] > self.n:  # kept by the caller: no slack
            line = line.copy()
        return line, t, vals


def read_aem(path):
    """Read a CCSDS AEM (KVN, ADM v1 or v2) of quaternion segments, strictly (rules: module docstring).

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    AttitudeEphemerisMessage
        ``version`` as in the file; segments in the model's v2 terms (see the module docstring).

    Raises
    ------
    ParseError
        Anything malformed or inconsistent, naming the file, line, keyword and text.
    """
    return read_aem_with_lines(path)[0]


def read_aem_with_lines(path):
    """:func:`read_aem`, and the file line (1-based) of each data line: one int64 array a segment.

    For readers that check an AEM's records one by one and name the line of a rejected one
    (:func:`boresight.io.star_tracker_reader.read_star_trackers_mapped`).
    """
    path = pathlib.Path(path)
    rd = _Reader(path)
    try:
        if rd.peek() is None:
            raise rd.error("empty file: expected 'CCSDS_AEM_VERS = 2.0' (or 1.0) on the first line", None)
        first_line = rd.peek()[0]
        version, header = _read_header(rd)
        segments = []
        while rd.peek() is not None:
            segments.append(_read_segment(rd, version))
        if not segments:
            raise rd.end_error("META_START")
    except ParseError as exc:
        err = exc
    else:
        err = None
    if err is not None:
        if not rd.stream_failed:
            rd.drain()  # raises a defect of the text further on, which ranks first
            _warn_repairs(rd)  # those of the segments before the error, as they were met
        raise err
    _warn_repairs(rd)
    try:
        msg = AttitudeEphemerisMessage(
            creation_date=header["CREATION_DATE"][0],
            segments=tuple(segments),
            originator=header["ORIGINATOR"][0],
            message_id=header.get("MESSAGE_ID", (None,))[0],
            classification=header.get("CLASSIFICATION", (None,))[0],
            comments=tuple(header["_comments"]),
            version=version,
        )
    except InputError as exc:  # checked above; kept as a net so that only ParseError leaves
        raise rd.error(str(exc), first_line) from None
    return msg, tuple(rd.data_lines)


def _warn_repairs(rd):
    # stacklevel 3: the caller of read_aem_with_lines (read_aem, or a reader), as when they were given
    # while the segment was built
    for message in rd.repairs:
        warnings.warn(message, DataRepairWarning, stacklevel=3)


def _read_header(rd):
    k, kind, key, value, raw = rd.peek()
    if key not in ("CCSDS_AEM_VERS",):
        raise rd.error("the first keyword must be CCSDS_AEM_VERS", k, key, raw)
    if value not in AEM_HEADER_KEYS:
        raise rd.error("unsupported AEM version (this reader reads 1.0 and 2.0)", k, key, raw)
    version = value
    rd.advance()
    seen = {"_comments": []}
    while rd.peek() is not None and rd.peek()[2] != "META_START":
        k, kind, key, value, raw = rd.peek()
        if kind == "comment":
            if len(seen) > 1:
                raise rd.error("header COMMENT lines must come right after CCSDS_AEM_VERS", k, key, raw)
            seen["_comments"].append(value)
        elif kind == "kv" and key in AEM_HEADER_KEYS[version]:
            store_keyword(rd, seen, key, value, k, raw)
        else:
            raise rd.error(
                f"not an AEM {version} header keyword (known: {AEM_HEADER_KEYS[version]})", k, key, raw
            )
        rd.advance()
    at = rd.peek()[0] if rd.peek() else rd.n_lines
    for key in ("CREATION_DATE", "ORIGINATOR"):
        if key not in seen:
            raise rd.error("mandatory header keyword missing", at, key)
    v, k, raw = seen["CREATION_DATE"]
    try:
        parse_aem_epoch(v)
    except ValueError as exc:
        raise rd.error(str(exc), k, "CREATION_DATE", raw) from None
    return version, seen


def _expect(rd, delim):
    it = rd.peek()
    if it is None:
        raise rd.end_error(delim)
    k, _, key, _, raw = it
    if key != delim:
        raise rd.error(f"expected {delim}", k, key or "data line", raw)
    rd.advance()
    return k


def _read_segment(rd, version):
    start_line = _expect(rd, "META_START")
    seen, comments, struct = {}, [], {}
    while True:
        it = rd.peek()
        if it is None:
            raise rd.end_error("META_STOP")
        k, kind, key, value, raw = it
        rd.advance()
        if key == "META_STOP":
            break
        if kind == "comment":
            if seen:
                raise rd.error("metadata COMMENT lines must come right after META_START", k, key, raw)
            if value.startswith(STRUCT):
                m = STRUCT_LINE.match(value)
                if m is None or m[1] != "t_s_epoch":
                    raise rd.error("unknown boresight comment (known: 't_s_epoch = EPOCH')", k, key, raw)
                store_keyword(rd, struct, m[1], m[2], k, raw)
            else:
                comments.append(value)
            continue
        if kind != "kv" or key not in _META[version]:
            raise rd.error(f"not an AEM {version} metadata keyword", k, key or "data line", raw)
        store_keyword(rd, seen, key, value, k, raw)
    for key in _META_REQUIRED[version]:
        if key not in seen:
            raise rd.error(f"mandatory metadata keyword missing (block of line {start_line})", k, key)
    meta = _check_meta(rd, version, seen, struct, k)
    data_comments, rows = _read_data(rd, meta)
    return _build_segment(rd, meta, seen, comments, data_comments, rows, start_line)


def _check_meta(rd, version, seen, struct, stop_line):
    def bad(key, problem):
        _, k, raw = seen.get(key, (None, stop_line, None))
        return rd.error(problem, k, key, raw)

    scale = _check_frames_and_epochs(rd, bad, seen, struct)
    att = _check_attitude_type(bad, version, seen)
    meta = {"scale": scale, "type": att, "first": False, "swap": False, "rate_frame": None}
    if version == "1.0":
        _quaternion_meta_v1(bad, seen, att, meta)
    else:
        _angvel_meta_v2(bad, seen, att, meta)
    if "EULER_ROT_SEQ" in seen:
        raise bad("EULER_ROT_SEQ", "only with Euler-angle attitude types, which this reader does not read")
    _check_interpolation(bad, seen)
    t_ref = struct.get("t_s_epoch", seen["START_TIME"])[0]
    meta["t_ref"] = t_ref
    return meta


def _check_frames_and_epochs(rd, bad, seen, struct):
    """Check the frame names, the time system and every epoch; returns the time system."""
    for key in ("REF_FRAME_A", "REF_FRAME_B", "ANGVEL_FRAME"):
        if key in seen and not AEM_NAME.match(seen[key][0]):
            raise bad(key, "expected a frame name of A-Z, 0-9, '_' and '-'")
    if seen["REF_FRAME_A"][0] == seen["REF_FRAME_B"][0]:
        raise bad("REF_FRAME_B", "REF_FRAME_B equals REF_FRAME_A")
    scale = seen["TIME_SYSTEM"][0]
    if scale not in TIME_SYSTEMS:
        raise bad("TIME_SYSTEM", f"time system must be one of {TIME_SYSTEMS}")
    for key in ("START_TIME", "STOP_TIME", "USEABLE_START_TIME", "USEABLE_STOP_TIME"):
        if key in seen:
            try:
                parse_aem_epoch(seen[key][0])
            except ValueError as exc:
                raise bad(key, str(exc)) from None
    if "t_s_epoch" in struct:
        v, k, raw = struct["t_s_epoch"]
        try:
            parse_aem_epoch(v)
        except ValueError as exc:
            raise rd.error(str(exc), k, "t_s_epoch", raw) from None
    return scale


def _check_attitude_type(bad, version, seen):
    """The ATTITUDE_TYPE, refused unless it is one of the quaternion types this reader reads."""
    att = seen["ATTITUDE_TYPE"][0]
    rate_type = "QUATERNION/RATE" if version == "1.0" else "QUATERNION/ANGVEL"
    allowed = ("QUATERNION", "QUATERNION/DERIVATIVE", rate_type)
    if att not in allowed:
        why = "not read (convert the segment to quaternions)" if att in _REFUSED_TYPES else "unknown"
        raise bad("ATTITUDE_TYPE", f"attitude type {why}; read are {', '.join(allowed)} (AEM {version})")
    return att


def _quaternion_meta_v1(bad, seen, att, meta):
    """AEM 1.0: ATTITUDE_DIR, QUATERNION_TYPE and, with QUATERNION/RATE, RATE_FRAME into ``meta``."""
    direction = seen["ATTITUDE_DIR"][0]
    if direction not in ("A2B", "B2A"):
        raise bad("ATTITUDE_DIR", "expected A2B or B2A")
    if "QUATERNION_TYPE" not in seen:
        raise bad("QUATERNION_TYPE", "mandatory with a quaternion ATTITUDE_TYPE in AEM 1.0")
    if seen["QUATERNION_TYPE"][0] not in ("FIRST", "LAST"):
        raise bad("QUATERNION_TYPE", "expected FIRST or LAST")
    meta["first"] = seen["QUATERNION_TYPE"][0] == "FIRST"
    meta["swap"] = direction == "B2A"
    if att == "QUATERNION/RATE":
        meta["rate_frame"] = _rate_frame_v1(bad, seen, meta["swap"])
    elif "RATE_FRAME" in seen:
        raise bad("RATE_FRAME", "only with QUATERNION/RATE")


def _rate_frame_v1(bad, seen, swap):
    """AEM 1.0 QUATERNION/RATE: the name of the frame whose components the rates are."""
    if "RATE_FRAME" not in seen:
        raise bad("RATE_FRAME", "mandatory with QUATERNION/RATE")
    if seen["RATE_FRAME"][0] not in ("REF_FRAME_A", "REF_FRAME_B"):
        raise bad("RATE_FRAME", "expected REF_FRAME_A or REF_FRAME_B")
    if "EULER_ROT_SEQ" in seen:
        raise bad(
            "EULER_ROT_SEQ",
            "QUATERNION/RATE rates may then be Euler-angle rates: refused, not guessed",
        )
    if swap:
        raise bad("ATTITUDE_DIR", "B2A with QUATERNION/RATE leaves the rate's sense open: refused")
    return seen[seen["RATE_FRAME"][0]][0]


def _angvel_meta_v2(bad, seen, att, meta):
    """AEM 2.0: ANGVEL_FRAME, given exactly with QUATERNION/ANGVEL, into ``meta``."""
    if att == "QUATERNION/ANGVEL" and "ANGVEL_FRAME" not in seen:
        raise bad("ANGVEL_FRAME", "mandatory with QUATERNION/ANGVEL")
    if att != "QUATERNION/ANGVEL" and "ANGVEL_FRAME" in seen:
        raise bad("ANGVEL_FRAME", "only with QUATERNION/ANGVEL")
    meta["rate_frame"] = seen.get("ANGVEL_FRAME", (None,))[0]


def _check_interpolation(bad, seen):
    if ("INTERPOLATION_METHOD" in seen) != ("INTERPOLATION_DEGREE" in seen):
        key = "INTERPOLATION_DEGREE" if "INTERPOLATION_METHOD" in seen else "INTERPOLATION_METHOD"
        raise bad(key, "INTERPOLATION_METHOD and INTERPOLATION_DEGREE go together")
    if "INTERPOLATION_DEGREE" in seen and not re.fullmatch(r"[1-9]\d?", seen["INTERPOLATION_DEGREE"][0]):
        raise bad("INTERPOLATION_DEGREE", "expected an integer in 1..99")


def _read_data(rd, meta):
    _expect(rd, "DATA_START")
    n = _N_VALUES[meta["type"]]
    names = _value_names(meta)
    comments, rows = [], _Rows(n, rd.lines)
    while True:
        it = rd.take()
        if it is None:
            raise rd.end_error("DATA_STOP")
        k, kind, key, value, raw = it
        if key == "DATA_STOP":
            break
        if kind == "comment":
            if rows.n:
                raise rd.error("data COMMENT lines must come right after DATA_START", k, key, raw)
            comments.append(value)
            continue
        if kind != "data":
            raise rd.error("expected a data line or DATA_STOP", k, key, raw)
        toks = value.split()
        if len(toks) != n + 1:
            problem = f"expected an epoch and {n} numbers for {meta['type']}, got {len(toks)} fields"
            raise rd.error(problem, k, "data line", raw)
        try:
            t = seconds_between(meta["t_ref"], toks[0], meta["scale"])
        except ValueError as exc:
            raise rd.error(str(exc), k, "epoch", raw) from None
        vals = [_value(rd, tok, name, k, raw) for tok, name in zip(toks[1:], names, strict=True)]
        if rows.n and not t > rows.prev[1]:  # exact Decimal seconds
            what = "repeats" if t == rows.prev[1] else "is earlier than"
            problem = f"epoch {what} the previous data line (line {rows.prev[0]}); epochs must increase"
            raise rd.error(problem, k, "epoch", raw)
        rows.add(k, t, vals, raw)
    if not rows.n:
        raise rd.error("no data lines between DATA_START and DATA_STOP", k, "DATA_STOP")
    return comments, rows


def _value_names(meta):
    """Field names of the numbers of a data line, in file order."""
    q = ("QC", "Q1", "Q2", "Q3") if meta["first"] else ("Q1", "Q2", "Q3", "QC")
    extra = {
        "QUATERNION": (),
        "QUATERNION/DERIVATIVE": tuple(f"{c}_DOT" for c in q),
        "QUATERNION/ANGVEL": ("ANGVEL_X", "ANGVEL_Y", "ANGVEL_Z"),
        "QUATERNION/RATE": ("X_RATE", "Y_RATE", "Z_RATE"),
    }[meta["type"]]
    return q + extra


def _value(rd, tok, name, k, raw):
    bound = (
        1.0 + NORM_MAX
        if len(name) == 2
        else (AEM_MAX_QDOT if name.endswith("_DOT") else AEM_MAX_ANGVEL_DEG_S)
    )
    return parse_number(tok, path=rd.path, line=k, field=name, text=raw, bound=bound)


def _build_segment(rd, meta, seen, comments, data_comments, rows, start_line):
    line_no, t, vals = rows.arrays()
    rd.data_lines.append(line_no)
    first = meta["first"]

    def quat(block):  # -> scalar first
        return block.copy() if first else block[:, [3, 0, 1, 2]]

    q = quat(vals[:, :4])
    kw = {}
    att = meta["type"]
    if att == "QUATERNION/DERIVATIVE":
        kw["q_dot"] = quat(vals[:, 4:8])
    elif att in ("QUATERNION/ANGVEL", "QUATERNION/RATE"):
        kw["angvel_deg_s"] = vals[:, 4:7].copy()
        kw["angvel_frame"] = meta["rate_frame"]
        att = "QUATERNION/ANGVEL"
    del vals  # all its numbers are now in q and kw: freed before the checks and AemSegment's copies
    dev = np.abs(np.linalg.norm(q, axis=1) - 1.0)
    if np.any(dev > NORM_MAX):
        j = int(np.argmax(dev > NORM_MAX))
        k = int(line_no[j])
        raise rd.error(f"quaternion norm off 1 by {dev[j]:.3g} (> {NORM_MAX})", k, "QC", rd.line_text(k))
    if np.any(dev > NORM_KEEP):
        rd.repairs.append(
            f"{rd.path}:{start_line}: {int(np.sum(dev > NORM_KEEP))} quaternion(s) renormalised"
            f" (norm off 1 by up to {dev.max():.3g})"
        )
        fix = dev > NORM_KEEP
        q[fix] /= np.linalg.norm(q[fix], axis=1, keepdims=True)
    a, b = seen["REF_FRAME_A"][0], seen["REF_FRAME_B"][0]
    if meta["swap"]:
        a, b = b, a
    opt = {key.lower(): seen[key][0] for key in ("CENTER_NAME", "USEABLE_START_TIME", "USEABLE_STOP_TIME",
                                                  "INTERPOLATION_METHOD") if key in seen}  # fmt: skip
    if "INTERPOLATION_DEGREE" in seen:
        opt["interpolation_degree"] = int(seen["INTERPOLATION_DEGREE"][0])
    try:
        seg = AemSegment(
            ref_frame_a=a,
            ref_frame_b=b,
            time_system=meta["scale"],
            t_ref=meta["t_ref"],
            t_s=t,
            q=q,
            attitude_type=att,
            object_name=seen["OBJECT_NAME"][0],
            object_id=seen["OBJECT_ID"][0],
            start_time=seen["START_TIME"][0],
            stop_time=seen["STOP_TIME"][0],
            comments=tuple(comments),
            data_comments=tuple(data_comments),
            **kw,
            **opt,
        )
    except InputError as exc:
        msg = str(exc)
        key = "START_TIME" if "START" in msg or "STOP" in msg else "META_START"
        _, k, raw = seen.get(key, (None, start_line, None))
        raise rd.error(msg.replace("AemSegment: ", ""), k, key, raw) from None
    return seg
