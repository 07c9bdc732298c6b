"""CCSDS Attitude Parameter Message (APM), KVN, ADM version 2 (CCSDS 504.0-B-2, [CCSDS-ADM]).

The calibrated fixed rotations (q_VA, q_VS, each head's q_TA, ...) are written as one APM with one
quaternion logical block per rotation (blocks may repeat, 504.0-B-2 3.2.4.4), all at one ``EPOCH``.
:func:`write_apm` writes it atomically; :func:`read_apm` is a strict reader for the files it writes
(and for other APMs that use only quaternion blocks and the frame names below): any malformed or
inconsistent input is one :class:`~boresight.errors.ParseError` naming the file, line and field.

Layout (504.0-B-2 tables 3-1 to 3-3)::

    CCSDS_APM_VERS = 2.0
    COMMENT ...                          header comments (after the version line only)
    CREATION_DATE = 2026-03-20T00:00:00  passed in explicitly: no wall-clock read
    ORIGINATOR = boresight
    [MESSAGE_ID = ...]
    OBJECT_NAME = ...                    metadata (COMMENT lines only before OBJECT_NAME)
    OBJECT_ID = ...
    [CENTER_NAME = ...]
    TIME_SYSTEM = UTC
    EPOCH = 2026-03-20T00:08:20.000000000
    QUAT_START
    COMMENT ...                          block comments, right after QUAT_START
    REF_FRAME_A = STARTRACKER_CLUSTER_A
    REF_FRAME_B = TELESCOPE_CCD_V
    Q1 = ...
    Q2 = ...
    Q3 = ...
    QC = ...
    QUAT_STOP

Quaternion convention (504.0-B-2 annex F2): the quaternion "from frame A to frame B" has the
matrix ``M_BA`` with ``X_B = M_BA X_A``; it is exactly our passive scalar-first ``q_BA``
(``docs/conventions.md``). So ``q_XY`` is written with ``REF_FRAME_A`` = Y, ``REF_FRAME_B`` = X,
``QC = q0`` and ``Q1..Q3 = q1..q3``. Components are written with ``repr`` (shortest exact float64
text), so ours → ours is bit-exact.

Frame names. The APM takes frame names from the SANA registries (504.0-B-2 annex B3); our frames
use these names (custom names, to be agreed in the ICD, 504.0-B-2 annex I, except ``GCRF`` and the
registry patterns ``SC_BODY_n`` / ``STARTRACKER_n``):

====  =========================  ==============================================================
code  APM frame name             meaning
====  =========================  ==============================================================
I     ``GCRF``                   inertial, GCRS axes
B     ``SC_BODY_1``              spacecraft body
S     ``TELESCOPE_S``            telescope optical frame, s1 = line of sight
V     ``TELESCOPE_CCD_V``        CCD frame, v1 = −s1
A     ``STARTRACKER_CLUSTER_A``  virtual star-tracker-cluster frame
Tn    ``STARTRACKER_n``          star-tracker head n (n = head index + 1: T1 is head 0)
====  =========================  ==============================================================

Covariance. ADM v2 has covariance only in the ACM (504.0-B-2 sec. 5), not in the APM, and no
keyword of the APM carries an accuracy (annex E, DC-5). We therefore write the 3x3 covariance in
``COMMENT`` lines of the block, in a fixed form that our reader parses back exactly::

    COMMENT boresight: rotation = q_VA
    COMMENT boresight: covariance_rad2_row1 = 1.2e-13 -3.1e-16 2.0e-16
    COMMENT boresight: covariance_rad2_row2 = ...
    COMMENT boresight: covariance_rad2_row3 = ...
    COMMENT boresight: sigma_arcsec = 0.071 0.065 1.93

The covariance is that of the small error rotation ``δθ = rotvec(compose(q_true, conj(q_est)))``
[rad²], components in ``REF_FRAME_B`` axes (the estimated frame X of q_XY, ``docs/conventions.md``).
``sigma_arcsec`` (its diagonal's square roots) is informative; the reader checks that it agrees.
Other tools see these lines as plain comments. Comments that do not start with ``boresight:``
are kept as free text.

Reader rules (RELIABILITY 23-24): UTF-8 (BOM and CRLF accepted), ``KEYWORD = value`` lines, blank
lines anywhere; keywords only in their section and order (header, metadata, ``EPOCH``, blocks);
mandatory keywords present, none repeated; only quaternion blocks (other blocks are refused:
the reader would otherwise drop data); plain decimal numbers; ``|‖q‖ − 1| ≤ 1e-6`` is kept as
written, up to ``1e-3`` renormalised with a :class:`~boresight.errors.DataRepairWarning`, beyond
an error; covariance finite, symmetric and positive semi-definite.
"""

import calendar
import dataclasses
import math
import re
import warnings

import numpy as np

from .._atomic import write_text_atomic
from ..constants import ARCSEC
from ..errors import DataRepairWarning, InputError, ParseError
from ..frames._parsing import parse_number, read_lines

__all__ = [
    "APM_FRAME_NAMES",
    "ApmQuaternion",
    "AttitudeParameterMessage",
    "apm_frame_code",
    "apm_frame_name",
    "read_apm",
    "write_apm",
]

APM_VERSION = "2.0"
APM_FRAME_NAMES = {
    "I": "GCRF",
    "B": "SC_BODY_1",
    "S": "TELESCOPE_S",
    "V": "TELESCOPE_CCD_V",
    "A": "STARTRACKER_CLUSTER_A",
}
"""APM frame names of our fixed frames; heads are ``Tn`` ↔ ``STARTRACKER_n`` (n ≥ 1)."""
TIME_SYSTEMS = ("UTC", "TAI", "TT", "TDB", "UT1")
_HEAD = re.compile(r"^T([1-9]\d{0,3})$")
_HEAD_NAME = re.compile(r"^STARTRACKER_([1-9]\d{0,3})$")
_KVN = re.compile(r"^([A-Z][A-Z0-9_]*)\s*=\s*(.*?)\s*$")
_EPOCH = re.compile(r"^(\d{4})-(?:(\d{2})-(\d{2})|(\d{3}))T(\d{2}):(\d{2}):(\d{2})(\.\d{1,12})?Z?$")
_TEXT = re.compile(r"^[\x20-\x7e]*$")
_STRUCT = "boresight:"
_STRUCT_LINE = re.compile(r"^boresight:\s*([a-z0-9_]+)\s*=\s*(.*?)\s*$")
_NORM_KEEP = 1e-6
_NORM_MAX = 1e-3
_SIGMA_RTOL = 1e-9
_MAX_COV_RAD2 = 1.0e2


def apm_frame_name(code):
    """APM frame name of a frame code (``"V"`` → ``"TELESCOPE_CCD_V"``, ``"T2"`` → ``"STARTRACKER_2"``)."""
    if code in APM_FRAME_NAMES:
        return APM_FRAME_NAMES[code]
    m = _HEAD.match(str(code))
    if m is None:
        raise InputError(
            f"unknown frame code {code!r}; expected one of {sorted(APM_FRAME_NAMES)} or T1, T2, ... "
            "(head index + 1)"
        )
    return f"STARTRACKER_{m[1]}"


def apm_frame_code(name):
    """Frame code of an APM frame name (inverse of :func:`apm_frame_name`); None if unknown."""
    for code, value in APM_FRAME_NAMES.items():
        if name == value:
            return code
    m = _HEAD_NAME.match(name)
    return None if m is None else f"T{m[1]}"


@dataclasses.dataclass(frozen=True)
class ApmQuaternion:
    """One fixed rotation ``q_XY`` (a quaternion logical block).

    Attributes
    ----------
    frame : str
        Code of X, the frame whose attitude is given (``REF_FRAME_B``): ``V``, ``S``, ``A``, ``Tn`` ...
    relative_to : str
        Code of Y (``REF_FRAME_A``).
    q : tuple of 4 float
        ``q_XY`` scalar first, passive (``v_X = C(q) v_Y``), unit norm.
    cov_rad2 : tuple of 3 tuples of 3 float, or None
        Covariance [rad²] of ``δθ = rotvec(compose(q_true, conj(q_est)))``, X axes; symmetric PSD.
    comments : tuple of str
        Free-text block comments (without the ``COMMENT`` keyword).
    """

    frame: str
    relative_to: str
    q: tuple
    cov_rad2: tuple | None = None
    comments: tuple = ()

    def __post_init__(self):
        apm_frame_name(self.frame)
        apm_frame_name(self.relative_to)
        if self.frame == self.relative_to:
            raise InputError(f"ApmQuaternion: frame and relative_to are both {self.frame!r}")
        q = np.asarray(self.q, dtype=float)
        if q.shape != (4,) or not np.all(np.isfinite(q)):
            raise InputError(f"ApmQuaternion q_{self.name}: expected 4 finite components, got {self.q!r}")
        if abs(float(np.linalg.norm(q)) - 1.0) > _NORM_MAX:
            raise InputError(f"ApmQuaternion q_{self.name}: norm {np.linalg.norm(q)!r} is not 1")
        object.__setattr__(self, "q", tuple(float(x) for x in q))
        if self.cov_rad2 is not None:
            P = np.asarray(self.cov_rad2, dtype=float)
            problem = _cov_problem(P)
            if problem:
                raise InputError(f"ApmQuaternion q_{self.name}: covariance {problem}")
            P = 0.5 * (P + P.T)
            object.__setattr__(self, "cov_rad2", tuple(tuple(float(x) for x in row) for row in P))
        comments = tuple(str(c) for c in self.comments)
        for c in comments:
            if not _TEXT.match(c) or c != c.strip() or c.startswith(_STRUCT):
                raise InputError(
                    f"ApmQuaternion q_{self.name}: comment {c!r} must be printable ASCII on one line, "
                    f"without leading or trailing blanks, and must not start with {_STRUCT!r} (reserved)"
                )
        object.__setattr__(self, "comments", comments)

    @property
    def name(self):
        """``"VA"`` for q_VA."""
        return f"{self.frame}{self.relative_to}"

    @property
    def sigma_arcsec(self):
        """1σ per axis [arcsec] (X axes), or None."""
        if self.cov_rad2 is None:
            return None
        return tuple(math.sqrt(max(self.cov_rad2[i][i], 0.0)) / ARCSEC for i in range(3))


@dataclasses.dataclass(frozen=True)
class AttitudeParameterMessage:
    """An APM with quaternion blocks only, all at ``epoch``.

    Attributes
    ----------
    epoch : str
        ``EPOCH`` of the rotations, ``YYYY-MM-DDThh:mm:ss[.f]`` or ``YYYY-DDDThh:mm:ss[.f]``
        in ``time_system`` (no ``Z`` written).
    time_system : str
        One of UTC, TAI, TT, TDB, UT1.
    creation_date : str
        ``CREATION_DATE`` (UTC), same syntax; passed in so that outputs are reproducible.
    rotations : tuple of ApmQuaternion
        At least one.
    originator, object_name, object_id : str
        Header / metadata values (``UNKNOWN`` is the standard's placeholder).
    message_id, center_name : str or None
        Optional keywords.
    comments : tuple of str
        Header comments. The reader returns the comments of the header, metadata and data
        sections here, in file order (the writer puts them all in the header).
    """

    epoch: str
    time_system: str
    creation_date: str
    rotations: tuple
    originator: str = "boresight"
    object_name: str = "UNKNOWN"
    object_id: str = "UNKNOWN"
    message_id: str | None = None
    center_name: str | None = None
    comments: tuple = ()

    def __post_init__(self):
        for key in ("epoch", "creation_date"):
            value = getattr(self, key)
            if not isinstance(value, str) or _epoch_problem(value):
                raise InputError(
                    f"AttitudeParameterMessage.{key}: expected 'YYYY-MM-DDThh:mm:ss[.f]', got {value!r}"
                    + (f" ({_epoch_problem(value)})" if isinstance(value, str) else "")
                )
        if self.time_system not in TIME_SYSTEMS:
            raise InputError(
                f"AttitudeParameterMessage.time_system: expected one of {TIME_SYSTEMS}, "
                f"got {self.time_system!r}"
            )
        rotations = tuple(self.rotations)
        if not rotations or not all(isinstance(r, ApmQuaternion) for r in rotations):
            raise InputError("AttitudeParameterMessage.rotations: expected one or more ApmQuaternion")
        object.__setattr__(self, "rotations", rotations)
        for key in ("originator", "object_name", "object_id", "message_id", "center_name"):
            value = getattr(self, key)
            if value is None and key in ("message_id", "center_name"):
                continue
            if (
                not isinstance(value, str)
                or not value.strip()
                or not _TEXT.match(value)
                or value != value.strip()
            ):
                raise InputError(
                    f"AttitudeParameterMessage.{key}: expected non-empty ASCII text, got {value!r}"
                )
        comments = tuple(str(c) for c in self.comments)
        for c in comments:
            if not _TEXT.match(c) or c != c.strip():
                raise InputError(
                    f"AttitudeParameterMessage: comment {c!r} must be printable ASCII without leading or "
                    "trailing blanks"
                )
        object.__setattr__(self, "comments", comments)

    def rotation(self, frame, relative_to):
        """The block of ``q_{frame}{relative_to}``; KeyError if absent."""
        for r in self.rotations:
            if r.frame == frame and r.relative_to == relative_to:
                return r
        raise KeyError(f"no rotation q_{frame}{relative_to} in this APM")


def _cov_problem(P):
    """Why P is not a usable covariance (None if it is)."""
    if P.shape != (3, 3):
        return f"must be 3x3, got shape {P.shape}"
    if not np.all(np.isfinite(P)):
        return "has non-finite entries"
    if np.max(np.abs(P)) > _MAX_COV_RAD2:
        return f"entries above {_MAX_COV_RAD2} rad² (units bug?)"
    scale = max(float(np.max(np.abs(np.diag(P)))), 1e-300)
    if np.max(np.abs(P - P.T)) > 1e-9 * scale:
        return "is not symmetric"
    if float(np.min(np.linalg.eigvalsh(0.5 * (P + P.T)))) < -1e-12 * scale:
        return "is not positive semi-definite"
    return None


def _epoch_problem(text):
    """Why ``text`` is not an APM epoch (None if it is)."""
    m = _EPOCH.match(text)
    if m is None:
        return "expected YYYY-MM-DDThh:mm:ss[.f] or YYYY-DDDThh:mm:ss[.f]"
    y = int(m[1])
    if m[4] is not None:
        days = 366 if calendar.isleap(y) else 365
        if not 1 <= int(m[4]) <= days:
            return f"day of year {m[4]} out of range"
    else:
        mo, d = int(m[2]), int(m[3])
        if not 1 <= mo <= 12 or not 1 <= d <= calendar.monthrange(y, mo)[1]:
            return "invalid calendar date"
    if int(m[5]) > 23 or int(m[6]) > 59 or int(m[7]) > 60:
        return "hour, minute or second out of range"
    return None


def _num(x):
    return repr(float(x))


def write_apm(path, message):
    """Write an :class:`AttitudeParameterMessage` as a CCSDS APM 2.0 (KVN), atomically.

    Parameters
    ----------
    path : str or path-like
        The file to write (parent directories are created).
    message : AttitudeParameterMessage
        The rotations, epoch and header values; nothing is read from the clock.

    Returns
    -------
    pathlib.Path
        The path written. The same message always gives the same bytes.
    """
    if not isinstance(message, AttitudeParameterMessage):
        raise InputError(f"write_apm: expected an AttitudeParameterMessage, got {type(message).__name__}")
    return write_text_atomic(path, apm_text(message))


def apm_text(message):
    """The KVN text that :func:`write_apm` writes."""
    out = [f"CCSDS_APM_VERS = {APM_VERSION}"]
    out += [f"COMMENT {c}".rstrip() for c in message.comments]
    out += [f"CREATION_DATE = {message.creation_date}", f"ORIGINATOR = {message.originator}"]
    if message.message_id is not None:
        out.append(f"MESSAGE_ID = {message.message_id}")
    out += ["", f"OBJECT_NAME = {message.object_name}", f"OBJECT_ID = {message.object_id}"]
    if message.center_name is not None:
        out.append(f"CENTER_NAME = {message.center_name}")
    out += [f"TIME_SYSTEM = {message.time_system}", "", f"EPOCH = {message.epoch}"]
    for r in message.rotations:
        out += ["", "QUAT_START", f"COMMENT {_STRUCT} rotation = q_{r.name}"]
        out += [f"COMMENT {c}".rstrip() for c in r.comments]
        if r.cov_rad2 is not None:
            for i, row in enumerate(r.cov_rad2, start=1):
                out.append(f"COMMENT {_STRUCT} covariance_rad2_row{i} = " + " ".join(_num(x) for x in row))
            out.append(f"COMMENT {_STRUCT} sigma_arcsec = " + " ".join(_num(s) for s in r.sigma_arcsec))
        q0, q1, q2, q3 = r.q
        out += [
            f"REF_FRAME_A = {apm_frame_name(r.relative_to)}",
            f"REF_FRAME_B = {apm_frame_name(r.frame)}",
            f"Q1 = {_num(q1)}",
            f"Q2 = {_num(q2)}",
            f"Q3 = {_num(q3)}",
            f"QC = {_num(q0)}",
            "QUAT_STOP",
        ]
    return "\n".join(out) + "\n"


# ----------------------------------------------------------------------------------------------- reader

_HEADER_KEYS = ("CREATION_DATE", "ORIGINATOR", "MESSAGE_ID", "CLASSIFICATION")
_META_KEYS = ("OBJECT_NAME", "OBJECT_ID", "CENTER_NAME", "TIME_SYSTEM")
_QUAT_KEYS = ("REF_FRAME_A", "REF_FRAME_B", "Q1", "Q2", "Q3", "QC")
_QUAT_OPTIONAL = ("Q1_DOT", "Q2_DOT", "Q3_DOT", "QC_DOT")
_OTHER_BLOCKS = ("EULER", "ANGVEL", "SPIN", "INERTIA", "MAN")


class _Reader:
    """State of one strict pass over the KVN lines."""

    def __init__(self, path):
        self.path = path

    def error(self, problem, line=None, field=None, text=None):
        return ParseError(problem, path=self.path, line=line, field=field, text=text)


def read_apm(path):
    """Read an APM written by :func:`write_apm` (or any APM 2.0 with quaternion blocks only).

    Parameters
    ----------
    path : str or path-like
        The KVN file.

    Returns
    -------
    AttitudeParameterMessage
        With each block as :class:`ApmQuaternion` (covariance from the ``boresight:`` comments).

    Raises
    ------
    ParseError
        Anything malformed or inconsistent, naming the file, line, keyword and text.
    """
    lines = read_lines(path)
    rd = _Reader(path)
    items = []  # (line number, keyword, value, raw text)
    for k, raw in enumerate(lines, start=1):
        ln = raw.strip()
        if not ln:
            continue
        if not _TEXT.match(ln):
            raise rd.error("non-ASCII or control character (KVN is ASCII)", k, text=raw)
        if ln == "COMMENT" or ln.startswith("COMMENT "):
            items.append((k, "COMMENT", ln[7:].strip(), raw))
            continue
        if re.match(r"^[A-Z_]+_(START|STOP)$", ln):
            items.append((k, ln, None, raw))
            continue
        m = _KVN.match(ln)
        if m is None:
            raise rd.error("expected 'KEYWORD = value', 'COMMENT text' or a block delimiter", k, text=raw)
        if not m[2]:
            raise rd.error("empty value", k, field=m[1], text=raw)
        items.append((k, m[1], m[2], raw))
    if not items:
        raise rd.error("empty file: expected 'CCSDS_APM_VERS = 2.0' on the first line", len(lines) or None)
    pos = _read_header_meta(rd, items)
    return _read_data(rd, items, pos, lines)


def _read_header_meta(rd, items):
    """Parse the header and metadata; returns (position after them, dict of values)."""
    k, key, value, raw = items[0]
    if key != "CCSDS_APM_VERS":
        raise rd.error("the first keyword must be CCSDS_APM_VERS", k, field=key, text=raw)
    if value != APM_VERSION:
        raise rd.error(f"unsupported APM version (this reader reads {APM_VERSION})", k, field=key, text=raw)
    vals = {"header_comments": [], "meta_comments": []}
    i = 1
    section = "header"
    seen = {}
    while i < len(items):
        k, key, value, raw = items[i]
        if key == "COMMENT":
            if section == "header" and seen:
                _require(rd, seen, ("CREATION_DATE", "ORIGINATOR"), k, "header")
                section = "meta"  # a comment after the header keywords opens the metadata
            if section == "meta" and "OBJECT_NAME" in seen:
                break  # metadata comments come before OBJECT_NAME: this one opens the data section
            vals[f"{section}_comments"].append(value)
        elif key in _HEADER_KEYS and section == "header":
            _store(rd, seen, key, value, k, raw)
        elif key in _META_KEYS:
            if section == "header":
                _require(rd, seen, ("CREATION_DATE", "ORIGINATOR"), k, "header")
                section = "meta"
            _store(rd, seen, key, value, k, raw)
        elif key == "EPOCH" or key.endswith("_START"):
            break
        else:
            where = "header" if section == "header" else "metadata"
            raise rd.error(f"keyword not allowed in the APM {where}", k, key, raw)
        i += 1
    end = items[i][0] if i < len(items) else items[-1][0]
    _require(rd, seen, ("CREATION_DATE", "ORIGINATOR"), end, "header")
    _require(rd, seen, ("OBJECT_NAME", "OBJECT_ID", "TIME_SYSTEM"), end, "metadata")
    meta_order = [key for key in seen if key in _META_KEYS]
    if meta_order[0] != "OBJECT_NAME":
        _, kk, raw = seen[meta_order[0]]
        raise rd.error("OBJECT_NAME must be the first metadata keyword", kk, meta_order[0], raw)
    for key in ("CREATION_DATE",):
        v, kk, raw = seen[key]
        problem = _epoch_problem(v)
        if problem:
            raise rd.error(problem, kk, key, raw)
    v, kk, raw = seen["TIME_SYSTEM"]
    if v not in TIME_SYSTEMS:
        raise rd.error(f"time system must be one of {TIME_SYSTEMS}", kk, "TIME_SYSTEM", raw)
    vals.update({key: v for key, (v, _, _) in seen.items()})
    return i, vals


def _store(rd, seen, key, value, k, raw):
    if key in seen:
        raise rd.error(f"keyword given twice (first on line {seen[key][1]})", k, key, raw)
    seen[key] = (value, k, raw)


def _require(rd, seen, keys, k, where):
    for key in keys:
        if key not in seen:
            raise rd.error(f"mandatory keyword missing from the APM {where}", k, key)


def _read_data(rd, items, pos, lines):
    i, vals = pos
    data_comments = []
    while i < len(items) and items[i][1] == "COMMENT":
        data_comments.append(items[i][2])
        i += 1
    if i >= len(items) or items[i][1] != "EPOCH":
        k, raw = (items[i][0], items[i][3]) if i < len(items) else (len(lines), None)
        raise rd.error("expected EPOCH at the start of the APM data", k, "EPOCH", raw)
    k, _, epoch, raw = items[i]
    problem = _epoch_problem(epoch)
    if problem:
        raise rd.error(problem, k, "EPOCH", raw)
    i += 1
    rotations = []
    while i < len(items):
        k, key, _, raw = items[i]
        if key == "QUAT_START":
            rot, i = _read_quat_block(rd, items, i + 1, lines)
            if any(r.frame == rot.frame and r.relative_to == rot.relative_to for r in rotations):
                raise rd.error(f"a second block for q_{rot.name}", k, "QUAT_START", raw)
            rotations.append(rot)
            continue
        if key.endswith("_START") and key[:-6] in _OTHER_BLOCKS:
            raise rd.error("only quaternion blocks are read (this block would be dropped)", k, key, raw)
        raise rd.error("expected QUAT_START", k, key, raw)
    if not rotations:
        raise rd.error("no quaternion block (QUAT_START ... QUAT_STOP)", len(lines), "QUAT_START")
    try:
        return AttitudeParameterMessage(
            epoch=epoch,
            time_system=vals["TIME_SYSTEM"],
            creation_date=vals["CREATION_DATE"],
            rotations=tuple(rotations),
            originator=vals["ORIGINATOR"],
            object_name=vals["OBJECT_NAME"],
            object_id=vals["OBJECT_ID"],
            message_id=vals.get("MESSAGE_ID"),
            center_name=vals.get("CENTER_NAME"),
            comments=tuple(vals["header_comments"] + vals["meta_comments"] + data_comments),
        )
    except InputError as exc:  # a value the message refuses (already checked above; kept as a net)
        raise rd.error(str(exc), items[0][0]) from None


def _read_quat_block(rd, items, i, lines):
    """Parse one block from items[i] (after QUAT_START); returns (ApmQuaternion, next index)."""
    start_line = items[i - 1][0]
    seen = {}
    comments = []
    struct = {}
    while True:
        if i >= len(items):
            raise rd.error("file ends inside a quaternion block (QUAT_STOP missing)", len(lines), "QUAT_STOP")
        k, key, value, raw = items[i]
        i += 1
        if key == "QUAT_STOP":
            break
        if key == "COMMENT":
            if seen:
                raise rd.error("block COMMENT lines must come right after QUAT_START", k, key, raw)
            if value.startswith(_STRUCT):
                m = _STRUCT_LINE.match(value)
                if m is None:
                    raise rd.error("expected 'COMMENT boresight: name = value'", k, key, raw)
                if m[1] in struct:
                    raise rd.error(f"'{m[1]}' given twice (first on line {struct[m[1]][1]})", k, m[1], raw)
                struct[m[1]] = (m[2], k, raw)
            else:
                comments.append(value)
            continue
        if key not in _QUAT_KEYS + _QUAT_OPTIONAL:
            raise rd.error("keyword not allowed in a quaternion block", k, key, raw)
        _store(rd, seen, key, value, k, raw)
    _require(rd, seen, _QUAT_KEYS, items[i - 1][0], f"quaternion block of line {start_line}")
    frames = {}
    for key in ("REF_FRAME_A", "REF_FRAME_B"):
        v, k, raw = seen[key]
        code = apm_frame_code(v)
        if code is None:
            raise rd.error(
                f"unknown frame name; expected one of {sorted(APM_FRAME_NAMES.values())} or STARTRACKER_n",
                k,
                key,
                raw,
            )
        frames[key] = code
    if frames["REF_FRAME_A"] == frames["REF_FRAME_B"]:
        v, k, raw = seen["REF_FRAME_B"]
        raise rd.error("REF_FRAME_B equals REF_FRAME_A", k, "REF_FRAME_B", raw)
    comp = {}
    for key in ("QC", "Q1", "Q2", "Q3", *(c for c in _QUAT_OPTIONAL if c in seen)):
        v, k, raw = seen[key]
        comp[key] = parse_number(v, path=rd.path, line=k, field=key, text=raw, bound=1.0 + _NORM_MAX)
    q = np.array([comp["QC"], comp["Q1"], comp["Q2"], comp["Q3"]])
    dev = abs(float(np.linalg.norm(q)) - 1.0)
    if dev > _NORM_MAX:
        v, k, raw = seen["QC"]
        problem = f"quaternion norm off 1 by {dev:.3g} (> {_NORM_MAX}): not a unit quaternion"
        raise rd.error(problem, k, "QC", raw)
    if dev > _NORM_KEEP:
        warnings.warn(
            f"{rd.path}:{start_line}: quaternion block renormalised (norm off 1 by {dev:.3g})",
            DataRepairWarning,
            stacklevel=4,
        )
        q = q / np.linalg.norm(q)
    cov = _read_struct(rd, struct, start_line)
    try:
        rot = ApmQuaternion(
            frame=frames["REF_FRAME_B"],
            relative_to=frames["REF_FRAME_A"],
            q=tuple(float(x) for x in q),
            cov_rad2=cov,
            comments=tuple(comments),
        )
    except InputError as exc:  # checked above; kept as a net so that only ParseError leaves
        raise rd.error(str(exc), start_line, "QUAT_START") from None
    if "rotation" in struct:
        v, k, raw = struct["rotation"]
        if v != f"q_{rot.name}":
            problem = f"rotation name disagrees with the frames (expected q_{rot.name})"
            raise rd.error(problem, k, "rotation", raw)
    return rot, i


def _numbers(rd, entry, field, n, bound):
    v, k, raw = entry
    toks = v.split()
    if len(toks) != n:
        raise rd.error(f"expected {n} numbers, got {len(toks)}", k, field, raw)
    return [parse_number(t, path=rd.path, line=k, field=field, text=raw, bound=bound) for t in toks]


def _read_struct(rd, struct, start_line):
    """Covariance (or None) from the ``boresight:`` comments of one block, checked."""
    rows = [f"covariance_rad2_row{j}" for j in (1, 2, 3)]
    known = {"rotation", "sigma_arcsec", *rows}
    for name, (_, k, raw) in struct.items():
        if name not in known:
            raise rd.error(f"unknown boresight comment field (expected one of {sorted(known)})", k, name, raw)
    rows = [f"covariance_rad2_row{j}" for j in (1, 2, 3)]
    present = [r in struct for r in rows]
    if not any(present):
        if "sigma_arcsec" in struct:
            _, k, raw = struct["sigma_arcsec"]
            raise rd.error("sigma_arcsec without the covariance rows", k, "sigma_arcsec", raw)
        return None
    if not all(present):
        missing = rows[present.index(False)]
        raise rd.error("covariance rows incomplete", start_line, missing)
    P = np.array([_numbers(rd, struct[r], r, 3, _MAX_COV_RAD2) for r in rows])
    problem = _cov_problem(P)
    if problem:
        _, k, raw = struct[rows[0]]
        raise rd.error(f"covariance {problem}", k, rows[0], raw)
    if "sigma_arcsec" in struct:
        sig = np.array(_numbers(rd, struct["sigma_arcsec"], "sigma_arcsec", 3, 1e12))
        expect = np.sqrt(np.clip(np.diag(P), 0.0, None)) / ARCSEC
        if np.any(np.abs(sig - expect) > _SIGMA_RTOL * np.maximum(expect, 1e-300) + 1e-300):
            _, k, raw = struct["sigma_arcsec"]
            raise rd.error(
                f"sigma_arcsec disagrees with the covariance diagonal (expected {expect.tolist()})",
                k,
                "sigma_arcsec",
                raw,
            )
    return tuple(tuple(float(x) for x in row) for row in P)
