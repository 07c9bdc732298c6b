"""CCSDS Attitude Ephemeris Message (AEM), KVN: an ADM v2 writer and a strict v1/v2 reader ([CCSDS-ADM]).

The reconstructed telescope attitude q_VI(t) with its rate ([SB] Sec. 7, :mod:`boresight.reconstruct`)
is written as an AEM (CCSDS 504.0-B-2) with ``ATTITUDE_TYPE = QUATERNION/ANGVEL``. :func:`write_aem`
writes a :class:`AttitudeEphemerisMessage` atomically; :func:`read_aem` reads ADM v1 (504.0-B-1) and
v2 files of quaternion segments. Any malformed or inconsistent input is one
:class:`~boresight.errors.ParseError` naming the file, line and field (RELIABILITY 23-24).

Layout written (504.0-B-2 tables 4-2 to 4-4; keywords in the tables' order)::

    CCSDS_AEM_VERS = 2.0
    COMMENT ...
    CREATION_DATE = 2026-03-20T00:00:00       passed in: no wall-clock read
    ORIGINATOR = boresight
    META_START
    COMMENT boresight: t_s_epoch = 2026-03-20T00:00:00.000000000
    OBJECT_NAME = ...
    OBJECT_ID = ...
    REF_FRAME_A = GCRF
    REF_FRAME_B = TELESCOPE_CCD_V
    TIME_SYSTEM = UTC
    START_TIME = ...
    STOP_TIME = ...
    ATTITUDE_TYPE = QUATERNION/ANGVEL
    ANGVEL_FRAME = TELESCOPE_CCD_V
    META_STOP
    DATA_START
    2026-03-20T00:00:10.000000000 Q1 Q2 Q3 QC ANGVEL_X ANGVEL_Y ANGVEL_Z
    DATA_STOP

Conventions
-----------
* Quaternion (504.0-B-2 annex F, as in :mod:`boresight.io.apm_message`): the quaternion "from
  REF_FRAME_A to REF_FRAME_B" is our passive scalar-first ``q_BA`` (``v_B = C(q) v_A``); v2 data
  lines carry ``Q1 Q2 Q3 QC`` (vector part first; QUATERNION_TYPE was removed in v2).
* ``ANGVEL_X..Z`` [deg/s]: the angular velocity of REF_FRAME_B relative to REF_FRAME_A, components in
  ``ANGVEL_FRAME``. ``Q*_DOT`` [1/s] (QUATERNION/DERIVATIVE) are the time derivatives of the written
  components.
* Frame names are the APM's (:data:`boresight.io.apm_message.APM_FRAME_NAMES`: ``GCRF``,
  ``TELESCOPE_CCD_V`` ...); the reader accepts any registry-style name (``[A-Z0-9_]``) and
  :func:`aem_frame_code` maps ours back to frame letters.
* Time: each segment keeps its samples as ``t_s`` = elapsed SI seconds after ``t_ref`` in the
  segment's ``TIME_SYSTEM``. The writer records ``t_ref`` in the metadata comment
  ``boresight: t_s_epoch = ...``; a file without it counts from its ``START_TIME``. Epoch strings
  are built with exact decimal arithmetic from ``repr(t_s)`` (a UTC leap second inside the span is
  counted, by erfa ``dat``), so reading back gives the same float64 ``t_s``: ours → ours is bit-exact
  for every number. Epochs carry at least 9 decimals and as many more as ``repr(t_s)`` needs.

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

import dataclasses
import datetime
import decimal
import pathlib
import re
import warnings

import numpy as np

from .._atomic import write_text_atomic
from ..errors import DataRepairWarning, InputError, ParseError
from ..frames._parsing import parse_number, read_lines
from ._lexing import MAX_FILE_BYTES
from .apm_message import _NORM_MAX, _STRUCT, _TEXT, TIME_SYSTEMS, _epoch_problem, apm_frame_code
from .apm_reader import _KVN, _STRUCT_LINE

__all__ = [
    "AEM_ATTITUDE_TYPES",
    "AEM_VERSION",
    "AemSegment",
    "AttitudeEphemerisMessage",
    "aem_frame_code",
    "aem_text",
    "epoch_plus_seconds",
    "read_aem",
    "seconds_between",
    "write_aem",
]

AEM_VERSION = "2.0"
AEM_ATTITUDE_TYPES = ("QUATERNION", "QUATERNION/DERIVATIVE", "QUATERNION/ANGVEL")
"""Attitude types of the model (and of v2 files); v1 ``QUATERNION/RATE`` reads as QUATERNION/ANGVEL."""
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
_NAME = re.compile(r"^[A-Z0-9][A-Z0-9_]*$")
_EPOCH_RX = re.compile(r"^(\d{4})-(?:(\d{2})-(\d{2})|(\d{3}))T(\d{2}):(\d{2}):(\d{2})(\.\d{1,30})?Z?$")
_NORM_KEEP = 1e-6
_MAX_ANGVEL_DEG_S = 1.0e7
_MAX_QDOT = 1.0e6
_MAX_T_S = 1.0e11
_DEC = decimal.Context(prec=120, traps=[decimal.Inexact, decimal.InvalidOperation, decimal.Overflow])

_HEADER = {
    "1.0": ("CREATION_DATE", "ORIGINATOR"),
    "2.0": ("CLASSIFICATION", "CREATION_DATE", "ORIGINATOR", "MESSAGE_ID"),
}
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


def aem_frame_code(name):
    """Our frame letter of an AEM frame name (``"TELESCOPE_CCD_V"`` → ``"V"``), None if not ours."""
    return apm_frame_code(name)


# ---------------------------------------------------------------------------------------------- time
def _parse_epoch(text):
    """``(date, seconds_of_day: Decimal)`` of a CCSDS epoch; ValueError with the reason if it is not one."""
    m = _EPOCH_RX.match(text)
    problem = _epoch_problem(re.sub(r"(\.\d{1,12})\d*", r"\1", text)) if m else "expected an epoch"
    if m is None or problem:
        raise ValueError(problem or "expected YYYY-MM-DDThh:mm:ss[.f] or YYYY-DDDThh:mm:ss[.f]")
    y = int(m[1])
    if m[4] is not None:
        date = datetime.date(y, 1, 1) + datetime.timedelta(days=int(m[4]) - 1)
    else:
        date = datetime.date(y, int(m[2]), int(m[3]))
    sod = decimal.Decimal(int(m[5]) * 3600 + int(m[6]) * 60 + int(m[7]))
    if m[8]:
        sod = _DEC.add(sod, decimal.Decimal(m[8]))
    return date, sod


_DAT_CACHE = {}


def _dat(date):
    """TAI − UTC [s] at 0h UTC of ``date`` (erfa ``dat``), exact as a Decimal."""
    if date not in _DAT_CACHE:
        import erfa

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "dubious year": past the table's horizon ΔAT is kept
            _DAT_CACHE[date] = decimal.Decimal(repr(float(erfa.dat(date.year, date.month, date.day, 0.0))))
    return _DAT_CACHE[date]


def _day_length(date, scale):
    if scale != "UTC":
        return decimal.Decimal(86400)
    leap = _DEC.subtract(_dat(date + datetime.timedelta(days=1)), _dat(date))
    return _DEC.add(decimal.Decimal(86400), leap)


def seconds_between(epoch_a, epoch_b, scale):
    """Elapsed SI seconds from epoch ``a`` to epoch ``b`` (strings in ``scale``), as an exact Decimal.

    In UTC, leap seconds between the two days are counted (erfa ``dat``); other scales have 86400 s
    days. Raises ValueError for a malformed epoch.
    """
    (da, sa), (db, sb) = _parse_epoch(epoch_a), _parse_epoch(epoch_b)
    for d, sod in ((da, sa), (db, sb)):
        if sod >= 86400 and sod >= _day_length(d, scale):
            raise ValueError(f"second 60 on {d.isoformat()}: only inside a UTC leap second")
    days = (db - da).days
    out = _DEC.add(_DEC.multiply(decimal.Decimal(days), decimal.Decimal(86400)), _DEC.subtract(sb, sa))
    if scale == "UTC" and days:
        out = _DEC.add(out, _DEC.subtract(_dat(db), _dat(da)))
    return out


def epoch_plus_seconds(epoch, t_s, scale, *, min_decimals=9):
    """The epoch ``t_s`` elapsed SI seconds after ``epoch`` (exact: ``repr(t_s)`` is added as a decimal).

    Parameters
    ----------
    epoch : str
        ``YYYY-MM-DDThh:mm:ss[.f][Z]`` or the day-of-year form, in ``scale``.
    t_s : float
    scale : str
        Time system; UTC days hold their leap second (``23:59:60.x``).
    min_decimals : int
        Fewest decimals of the seconds written (more when ``repr(t_s)`` needs them).

    Returns
    -------
    str
        ``YYYY-MM-DDThh:mm:ss.f`` (no ``Z``), such that ``seconds_between(epoch, result)`` equals
        ``Decimal(repr(t_s))`` exactly.
    """
    date, sod = _parse_epoch(epoch)
    x = _DEC.add(sod, decimal.Decimal(repr(float(t_s))))
    try:
        while x < 0:
            date -= datetime.timedelta(days=1)
            x = _DEC.add(x, _day_length(date, scale))
        while x >= _day_length(date, scale):
            x = _DEC.subtract(x, _day_length(date, scale))
            date += datetime.timedelta(days=1)
    except OverflowError:
        raise InputError(f"{epoch} + {t_s!r} s is outside the years 1..9999") from None
    whole = int(x)
    h, mi, s = (23, 59, whole - 86340) if whole >= 86400 else (whole // 3600, whole // 60 % 60, whole % 60)
    frac = format(_DEC.subtract(x, decimal.Decimal(whole)), "f")
    digits = frac.partition(".")[2].rstrip("0") if "." in frac else ""
    digits = digits.ljust(min_decimals, "0")
    return f"{date.isoformat()}T{h:02d}:{mi:02d}:{s:02d}" + (f".{digits}" if digits else "")


# ---------------------------------------------------------------------------------------------- model
def _name(value, what, optional=False):
    if value is None and optional:
        return None
    if not isinstance(value, str) or not _NAME.match(value):
        raise InputError(f"{what}: expected a frame name of [A-Z0-9_] (e.g. 'GCRF'), got {value!r}")
    return value


def _text(value, what, optional=False):
    if value is None and optional:
        return None
    if not isinstance(value, str) or not value.strip() or not _TEXT.match(value) or value != value.strip():
        raise InputError(f"{what}: expected non-empty printable ASCII without outer blanks, got {value!r}")
    return value


def _comments(values, what):
    out = tuple(str(c) for c in values)
    for c in out:
        if not _TEXT.match(c) or c != c.strip() or c.startswith(_STRUCT):
            raise InputError(
                f"{what}: comment {c!r} must be printable ASCII on one line, without outer blanks, "
                f"and must not start with {_STRUCT!r} (reserved)"
            )
    return out


def _epoch_arg(value, what, optional=False):
    if value is None and optional:
        return None
    try:
        _parse_epoch(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what}: {exc}, got {value!r}") from None
    return value.rstrip("Z")


def _array(value, what, width, bound):
    a = np.array(value, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != width:
        raise InputError(f"{what}: expected shape (n, {width}), got {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(np.abs(a) > bound):
        raise InputError(f"{what}: values must be finite with |x| <= {bound:g}")
    a.setflags(write=False)
    return a


@dataclasses.dataclass(frozen=True, eq=False)
class AemSegment:
    """One segment: ``q`` of REF_FRAME_B relative to REF_FRAME_A at ``t_s``, optionally with rates.

    Attributes
    ----------
    ref_frame_a, ref_frame_b : str
        Frame names (``"GCRF"``, ``"TELESCOPE_CCD_V"``; :func:`aem_frame_code` gives our letters).
    time_system : str
        One of UTC, TAI, TT, TDB, UT1.
    t_ref : str
        Epoch (in ``time_system``) that ``t_s`` counts from, ``YYYY-MM-DDThh:mm:ss[.f]``.
    t_s : ndarray, shape (n,)
        Strictly increasing elapsed SI seconds after ``t_ref`` (n ≥ 1).
    q : ndarray, shape (n, 4)
        Scalar-first passive ``q_BA`` (B = REF_FRAME_B), unit within 1e-3; written as given.
    attitude_type : str
        One of :data:`AEM_ATTITUDE_TYPES`.
    angvel_deg_s : ndarray, shape (n, 3), or None
        QUATERNION/ANGVEL: angular velocity of B relative to A [deg/s], ``angvel_frame`` components.
    angvel_frame : str or None
        Frame name of those components (required with QUATERNION/ANGVEL only).
    q_dot : ndarray, shape (n, 4), or None
        QUATERNION/DERIVATIVE: ``dq/dt`` [1/s], scalar first.
    object_name, object_id : str
        ``UNKNOWN`` is the standard's placeholder.
    center_name, start_time, stop_time, useable_start_time, useable_stop_time : str or None
        ``start_time`` / ``stop_time`` default to the first / last sample's epoch.
    interpolation_method : str or None
    interpolation_degree : int or None
        Given together or not at all.
    comments, data_comments : tuple of str
        Free-text COMMENT lines of the metadata and of the data block.
    """

    ref_frame_a: str
    ref_frame_b: str
    time_system: str
    t_ref: str
    t_s: np.ndarray
    q: np.ndarray
    attitude_type: str = "QUATERNION"
    angvel_deg_s: np.ndarray | None = None
    angvel_frame: str | None = None
    q_dot: np.ndarray | None = None
    object_name: str = "UNKNOWN"
    object_id: str = "UNKNOWN"
    center_name: str | None = None
    start_time: str | None = None
    stop_time: str | None = None
    useable_start_time: str | None = None
    useable_stop_time: str | None = None
    interpolation_method: str | None = None
    interpolation_degree: int | None = None
    comments: tuple = ()
    data_comments: tuple = ()

    def __post_init__(self):
        setv = object.__setattr__
        _name(self.ref_frame_a, "AemSegment.ref_frame_a")
        _name(self.ref_frame_b, "AemSegment.ref_frame_b")
        if self.ref_frame_a == self.ref_frame_b:
            raise InputError(f"AemSegment: ref_frame_a and ref_frame_b are both {self.ref_frame_a!r}")
        if self.time_system not in TIME_SYSTEMS:
            raise InputError(f"AemSegment.time_system: need one of {TIME_SYSTEMS}, got {self.time_system!r}")
        setv(self, "t_ref", _epoch_arg(self.t_ref, "AemSegment.t_ref"))
        t = np.array(self.t_s, dtype=np.float64)
        if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)) or np.any(np.abs(t) > _MAX_T_S):
            raise InputError(f"AemSegment.t_s: expected shape (n,), n >= 1, finite, |t| <= {_MAX_T_S:g} s")
        if np.any(np.diff(t) <= 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise InputError(f"AemSegment.t_s: not increasing at index {k + 1} ({t[k]!r} -> {t[k + 1]!r})")
        t.setflags(write=False)
        setv(self, "t_s", t)
        q = _array(self.q, "AemSegment.q", 4, 1.0 + _NORM_MAX)
        if q.shape[0] != t.size:
            raise InputError(f"AemSegment.q: expected {t.size} rows to match t_s, got {q.shape[0]}")
        dev = np.abs(np.linalg.norm(q, axis=1) - 1.0)
        if np.any(dev > _NORM_MAX):
            k = int(np.argmax(dev))
            raise InputError(f"AemSegment.q: row {k} has norm off 1 by {dev[k]:.3g} (> {_NORM_MAX})")
        setv(self, "q", q)
        if self.attitude_type not in AEM_ATTITUDE_TYPES:
            raise InputError(
                f"AemSegment.attitude_type: not one of {AEM_ATTITUDE_TYPES}: {self.attitude_type!r}"
            )
        rates = self.attitude_type == "QUATERNION/ANGVEL"
        deriv = self.attitude_type == "QUATERNION/DERIVATIVE"
        if rates != (self.angvel_deg_s is not None) or rates != (self.angvel_frame is not None):
            raise InputError("AemSegment: angvel_deg_s and angvel_frame go with QUATERNION/ANGVEL only")
        if deriv != (self.q_dot is not None):
            raise InputError("AemSegment: q_dot is given exactly with QUATERNION/DERIVATIVE")
        if rates:
            w = _array(self.angvel_deg_s, "AemSegment.angvel_deg_s", 3, _MAX_ANGVEL_DEG_S)
            if w.shape[0] != t.size:
                raise InputError(f"AemSegment.angvel_deg_s: expected {t.size} rows, got {w.shape[0]}")
            setv(self, "angvel_deg_s", w)
            _name(self.angvel_frame, "AemSegment.angvel_frame")
        if deriv:
            qd = _array(self.q_dot, "AemSegment.q_dot", 4, _MAX_QDOT)
            if qd.shape[0] != t.size:
                raise InputError(f"AemSegment.q_dot: expected {t.size} rows, got {qd.shape[0]}")
            setv(self, "q_dot", qd)
        for key in ("object_name", "object_id"):
            _text(getattr(self, key), f"AemSegment.{key}")
        for key in ("center_name", "interpolation_method"):
            _text(getattr(self, key), f"AemSegment.{key}", optional=True)
        deg = self.interpolation_degree
        if (self.interpolation_method is None) != (deg is None):
            raise InputError("AemSegment: interpolation_method and interpolation_degree go together")
        if deg is not None and (isinstance(deg, bool) or not isinstance(deg, int) or not 0 < deg < 100):
            raise InputError(f"AemSegment.interpolation_degree: expected an integer in 1..99, got {deg!r}")
        first = epoch_plus_seconds(self.t_ref, t[0], self.time_system)
        last = epoch_plus_seconds(self.t_ref, t[-1], self.time_system)
        setv(self, "start_time", _epoch_arg(self.start_time or first, "AemSegment.start_time"))
        setv(self, "stop_time", _epoch_arg(self.stop_time or last, "AemSegment.stop_time"))
        for key in ("useable_start_time", "useable_stop_time"):
            setv(self, key, _epoch_arg(getattr(self, key), f"AemSegment.{key}", optional=True))
        problem = _span_problem(self)
        if problem:
            raise InputError(f"AemSegment: {problem}")
        setv(self, "comments", _comments(self.comments, "AemSegment.comments"))
        setv(self, "data_comments", _comments(self.data_comments, "AemSegment.data_comments"))

    def epochs(self):
        """The epoch strings of the samples (as written): ``t_ref`` + ``t_s``."""
        return tuple(epoch_plus_seconds(self.t_ref, x, self.time_system) for x in self.t_s)

    @property
    def omega_rad_s(self):
        """``angvel_deg_s`` in rad/s (None without rates)."""
        return None if self.angvel_deg_s is None else np.deg2rad(self.angvel_deg_s)

    def same_as(self, other):
        """True when every field is equal, arrays bit for bit (for round-trip tests)."""
        for f in dataclasses.fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                if a is None or b is None or a.shape != b.shape or a.tobytes() != b.tobytes():
                    return False
            elif a != b:
                return False
        return True


def _span_problem(seg):
    """Why the segment's START/STOP/USEABLE times do not bracket its samples (None if they do)."""
    s = seg.time_system
    t0 = seconds_between(seg.t_ref, seg.start_time, s)
    t1 = seconds_between(seg.t_ref, seg.stop_time, s)
    first = decimal.Decimal(repr(float(seg.t_s[0])))
    last = decimal.Decimal(repr(float(seg.t_s[-1])))
    if not (t0 <= first and last <= t1):
        return f"samples ({seg.epochs()[0]} .. {seg.epochs()[-1]}) outside START_TIME..STOP_TIME"
    u0 = None if seg.useable_start_time is None else seconds_between(seg.t_ref, seg.useable_start_time, s)
    u1 = None if seg.useable_stop_time is None else seconds_between(seg.t_ref, seg.useable_stop_time, s)
    if (u0 is not None and not t0 <= u0 <= t1) or (u1 is not None and not t0 <= u1 <= t1):
        return "USEABLE_START/STOP_TIME outside START_TIME..STOP_TIME"
    if u0 is not None and u1 is not None and u0 > u1:
        return "USEABLE_START_TIME after USEABLE_STOP_TIME"
    return None


@dataclasses.dataclass(frozen=True, eq=False)
class AttitudeEphemerisMessage:
    """An AEM: header values and one or more :class:`AemSegment`.

    Attributes
    ----------
    creation_date : str
        ``CREATION_DATE`` (UTC), passed in so that outputs are reproducible.
    segments : tuple of AemSegment
    originator : str
    message_id, classification : str or None
        v2 header keywords.
    comments : tuple of str
        Header comments.
    version : str
        ``"2.0"`` (what :func:`write_aem` writes) or, from :func:`read_aem`, the file's version.
    """

    creation_date: str
    segments: tuple
    originator: str = "boresight"
    message_id: str | None = None
    classification: str | None = None
    comments: tuple = ()
    version: str = AEM_VERSION

    def __post_init__(self):
        _epoch_arg(self.creation_date, "AttitudeEphemerisMessage.creation_date")
        segs = tuple(self.segments)
        if not segs or not all(isinstance(s, AemSegment) for s in segs):
            raise InputError("AttitudeEphemerisMessage.segments: expected one or more AemSegment")
        object.__setattr__(self, "segments", segs)
        _text(self.originator, "AttitudeEphemerisMessage.originator")
        _text(self.message_id, "AttitudeEphemerisMessage.message_id", optional=True)
        _text(self.classification, "AttitudeEphemerisMessage.classification", optional=True)
        object.__setattr__(self, "comments", _comments(self.comments, "AttitudeEphemerisMessage.comments"))
        if self.version not in _HEADER:
            raise InputError(f"AttitudeEphemerisMessage.version: not '1.0' or '2.0': {self.version!r}")


# --------------------------------------------------------------------------------------------- writer
def _num(x):
    return repr(float(x))


def aem_text(message):
    """The KVN text that :func:`write_aem` writes (always ADM v2)."""
    out = [f"CCSDS_AEM_VERS = {AEM_VERSION}"]
    out += [f"COMMENT {c}" for c in message.comments]
    if message.classification is not None:
        out.append(f"CLASSIFICATION = {message.classification}")
    out += [f"CREATION_DATE = {message.creation_date}", f"ORIGINATOR = {message.originator}"]
    if message.message_id is not None:
        out.append(f"MESSAGE_ID = {message.message_id}")
    for seg in message.segments:
        out += ["", "META_START", f"COMMENT {_STRUCT} t_s_epoch = {seg.t_ref}"]
        out += [f"COMMENT {c}" for c in seg.comments]
        meta = [
            ("OBJECT_NAME", seg.object_name),
            ("OBJECT_ID", seg.object_id),
            ("CENTER_NAME", seg.center_name),
            ("REF_FRAME_A", seg.ref_frame_a),
            ("REF_FRAME_B", seg.ref_frame_b),
            ("TIME_SYSTEM", seg.time_system),
            ("START_TIME", seg.start_time),
            ("USEABLE_START_TIME", seg.useable_start_time),
            ("USEABLE_STOP_TIME", seg.useable_stop_time),
            ("STOP_TIME", seg.stop_time),
            ("ATTITUDE_TYPE", seg.attitude_type),
            ("ANGVEL_FRAME", seg.angvel_frame),
            ("INTERPOLATION_METHOD", seg.interpolation_method),
            ("INTERPOLATION_DEGREE", seg.interpolation_degree),
        ]
        out += [f"{k} = {v}" for k, v in meta if v is not None]
        out += ["META_STOP", "", "DATA_START"]
        out += [f"COMMENT {c}" for c in seg.data_comments]
        cols = [seg.q[:, 1:], seg.q[:, :1]]  # Q1 Q2 Q3 QC
        if seg.q_dot is not None:
            cols += [seg.q_dot[:, 1:], seg.q_dot[:, :1]]
        if seg.angvel_deg_s is not None:
            cols.append(seg.angvel_deg_s)
        values = np.concatenate(cols, axis=1)
        for ep, row in zip(seg.epochs(), values, strict=True):
            out.append(ep + " " + " ".join(_num(x) for x in row))
        out.append("DATA_STOP")
    return "\n".join(out) + "\n"


def write_aem(path, message):
    """Write an :class:`AttitudeEphemerisMessage` as a CCSDS AEM 2.0 (KVN), atomically; returns the path.

    The same message always gives the same bytes (nothing is read from the clock).
    """
    if not isinstance(message, AttitudeEphemerisMessage):
        raise InputError(f"write_aem: expected an AttitudeEphemerisMessage, got {type(message).__name__}")
    return write_text_atomic(path, aem_text(message))


# --------------------------------------------------------------------------------------------- reader
class _Reader:
    def __init__(self, path, items, n_lines):
        self.path, self.items, self.n_lines, self.i = path, items, n_lines, 0

    def error(self, problem, line=None, field=None, text=None):
        return ParseError(problem, path=self.path, line=line, field=field, text=text)

    def peek(self):
        return self.items[self.i] if self.i < len(self.items) else None

    def end_error(self, expected):
        return self.error(f"file ends early: expected {expected}", self.n_lines or None, expected)


def _lex(path, lines):
    """``(line, kind, keyword, value, raw)``: kind ``kv``, ``comment``, ``delim`` or ``data``."""
    items = []
    in_data = False
    for k, raw in enumerate(lines, start=1):
        ln = raw.strip()
        if not ln:
            continue
        if not _TEXT.match(ln.replace("\t", " ")):
            raise ParseError("non-ASCII or control character (KVN is ASCII)", path=path, line=k, text=raw)
        if ln == "COMMENT" or ln.startswith(("COMMENT ", "COMMENT\t")):
            items.append((k, "comment", "COMMENT", ln[7:].strip(), raw))
        elif ln in ("META_START", "META_STOP", "DATA_START", "DATA_STOP"):
            in_data = ln == "DATA_START"
            items.append((k, "delim", ln, None, raw))
        elif in_data and "=" not in ln:
            items.append((k, "data", None, ln, raw))
        else:
            m = _KVN.match(ln)
            if m is None:
                what = "a data line, COMMENT or DATA_STOP" if in_data else "'KEYWORD = value' or COMMENT"
                raise ParseError(f"expected {what}", path=path, line=k, text=raw)
            if not m[2]:
                raise ParseError("empty value", path=path, line=k, field=m[1], text=raw)
            items.append((k, "kv", m[1], m[2], raw))
    return items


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
    path = pathlib.Path(path)
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise ParseError(f"cannot read file: {exc.strerror or exc}", path=path) from None
    if size > MAX_FILE_BYTES:
        raise ParseError(f"file is larger than {MAX_FILE_BYTES} bytes", path=path)
    lines = read_lines(path)
    rd = _Reader(path, _lex(path, lines), len(lines))
    if not rd.items:
        raise rd.error("empty file: expected 'CCSDS_AEM_VERS = 2.0' (or 1.0) on the first line", None)
    version, header = _read_header(rd)
    segments = []
    while rd.peek() is not None:
        segments.append(_read_segment(rd, version))
    if not segments:
        raise rd.end_error("META_START")
    try:
        return AttitudeEphemerisMessage(
            creation_date=header["CREATION_DATE"][0],
            segments=tuple(segments),
            originator=header["ORIGINATOR"][0],
            message_id=header.get("MESSAGE_ID", (None,))[0],
            classification=header.get("CLASSIFICATION", (None,))[0],
            comments=tuple(header["_comments"]),
            version=version,
        )
    except InputError as exc:  # checked above; kept as a net so that only ParseError leaves
        raise rd.error(str(exc), rd.items[0][0]) from None


def _store(rd, seen, key, value, k, raw):
    if key in seen:
        raise rd.error(f"keyword given twice (first on line {seen[key][1]})", k, key, raw)
    seen[key] = (value, k, raw)


def _read_header(rd):
    k, kind, key, value, raw = rd.items[0]
    if key not in ("CCSDS_AEM_VERS",):
        raise rd.error("the first keyword must be CCSDS_AEM_VERS", k, key, raw)
    if value not in _HEADER:
        raise rd.error("unsupported AEM version (this reader reads 1.0 and 2.0)", k, key, raw)
    version = value
    rd.i = 1
    seen = {"_comments": []}
    while rd.peek() is not None and rd.peek()[2] != "META_START":
        k, kind, key, value, raw = rd.peek()
        if kind == "comment":
            if len(seen) > 1:
                raise rd.error("header COMMENT lines must come right after CCSDS_AEM_VERS", k, key, raw)
            seen["_comments"].append(value)
        elif kind == "kv" and key in _HEADER[version]:
            _store(rd, seen, key, value, k, raw)
        else:
            raise rd.error(f"not an AEM {version} header keyword (known: {_HEADER[version]})", k, key, raw)
        rd.i += 1
    at = rd.peek()[0] if rd.peek() else rd.n_lines
    for key in ("CREATION_DATE", "ORIGINATOR"):
        if key not in seen:
            raise rd.error("mandatory header keyword missing", at, key)
    v, k, raw = seen["CREATION_DATE"]
    try:
        _parse_epoch(v)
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
    rd.i += 1
    return k


def _read_segment(rd, version):
    start_line = _expect(rd, "META_START")
    seen, comments, struct = {}, [], {}
    while True:
        it = rd.peek()
        if it is None:
            raise rd.end_error("META_STOP")
        k, kind, key, value, raw = it
        rd.i += 1
        if key == "META_STOP":
            break
        if kind == "comment":
            if seen:
                raise rd.error("metadata COMMENT lines must come right after META_START", k, key, raw)
            if value.startswith(_STRUCT):
                m = _STRUCT_LINE.match(value)
                if m is None or m[1] != "t_s_epoch":
                    raise rd.error("unknown boresight comment (known: 't_s_epoch = EPOCH')", k, key, raw)
                _store(rd, struct, m[1], m[2], k, raw)
            else:
                comments.append(value)
            continue
        if kind != "kv" or key not in _META[version]:
            raise rd.error(f"not an AEM {version} metadata keyword", k, key or "data line", raw)
        _store(rd, seen, key, value, k, raw)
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

    for key in ("REF_FRAME_A", "REF_FRAME_B", "ANGVEL_FRAME"):
        if key in seen and not _NAME.match(seen[key][0]):
            raise bad(key, "expected a frame name of A-Z, 0-9 and '_'")
    if seen["REF_FRAME_A"][0] == seen["REF_FRAME_B"][0]:
        raise bad("REF_FRAME_B", "REF_FRAME_B equals REF_FRAME_A")
    scale = seen["TIME_SYSTEM"][0]
    if scale not in TIME_SYSTEMS:
        raise bad("TIME_SYSTEM", f"time system must be one of {TIME_SYSTEMS}")
    for key in ("START_TIME", "STOP_TIME", "USEABLE_START_TIME", "USEABLE_STOP_TIME"):
        if key in seen:
            try:
                _parse_epoch(seen[key][0])
            except ValueError as exc:
                raise bad(key, str(exc)) from None
    if "t_s_epoch" in struct:
        v, k, raw = struct["t_s_epoch"]
        try:
            _parse_epoch(v)
        except ValueError as exc:
            raise rd.error(str(exc), k, "t_s_epoch", raw) from None
    att = seen["ATTITUDE_TYPE"][0]
    rate_type = "QUATERNION/RATE" if version == "1.0" else "QUATERNION/ANGVEL"
    allowed = ("QUATERNION", "QUATERNION/DERIVATIVE", rate_type)
    if att not in allowed:
        why = "not read (convert the segment to quaternions)" if att in _REFUSED_TYPES else "unknown"
        raise bad("ATTITUDE_TYPE", f"attitude type {why}; read are {', '.join(allowed)} (AEM {version})")
    meta = {"scale": scale, "type": att, "first": False, "swap": False, "rate_frame": None}
    if version == "1.0":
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
            if "RATE_FRAME" not in seen:
                raise bad("RATE_FRAME", "mandatory with QUATERNION/RATE")
            if seen["RATE_FRAME"][0] not in ("REF_FRAME_A", "REF_FRAME_B"):
                raise bad("RATE_FRAME", "expected REF_FRAME_A or REF_FRAME_B")
            if "EULER_ROT_SEQ" in seen:
                raise bad(
                    "EULER_ROT_SEQ",
                    "QUATERNION/RATE rates may then be Euler-angle rates: refused, not guessed",
                )
            if meta["swap"]:
                raise bad("ATTITUDE_DIR", "B2A with QUATERNION/RATE leaves the rate's sense open: refused")
            meta["rate_frame"] = seen[seen["RATE_FRAME"][0]][0]
        elif "RATE_FRAME" in seen:
            raise bad("RATE_FRAME", "only with QUATERNION/RATE")
    else:
        if att == "QUATERNION/ANGVEL" and "ANGVEL_FRAME" not in seen:
            raise bad("ANGVEL_FRAME", "mandatory with QUATERNION/ANGVEL")
        if att != "QUATERNION/ANGVEL" and "ANGVEL_FRAME" in seen:
            raise bad("ANGVEL_FRAME", "only with QUATERNION/ANGVEL")
        meta["rate_frame"] = seen.get("ANGVEL_FRAME", (None,))[0]
    if "EULER_ROT_SEQ" in seen:
        raise bad("EULER_ROT_SEQ", "only with Euler-angle attitude types, which this reader does not read")
    if ("INTERPOLATION_METHOD" in seen) != ("INTERPOLATION_DEGREE" in seen):
        key = "INTERPOLATION_DEGREE" if "INTERPOLATION_METHOD" in seen else "INTERPOLATION_METHOD"
        raise bad(key, "INTERPOLATION_METHOD and INTERPOLATION_DEGREE go together")
    if "INTERPOLATION_DEGREE" in seen and not re.fullmatch(r"[1-9]\d?", seen["INTERPOLATION_DEGREE"][0]):
        raise bad("INTERPOLATION_DEGREE", "expected an integer in 1..99")
    t_ref = struct.get("t_s_epoch", seen["START_TIME"])[0]
    meta["t_ref"] = t_ref
    return meta


def _read_data(rd, meta):
    _expect(rd, "DATA_START")
    n = _N_VALUES[meta["type"]]
    names = _value_names(meta)
    comments, rows = [], []
    while True:
        it = rd.peek()
        if it is None:
            raise rd.end_error("DATA_STOP")
        k, kind, key, value, raw = it
        rd.i += 1
        if key == "DATA_STOP":
            break
        if kind == "comment":
            if rows:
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
        if rows and not t > rows[-1][1]:
            what = "repeats" if t == rows[-1][1] else "is earlier than"
            problem = f"epoch {what} the previous data line (line {rows[-1][0]}); epochs must increase"
            raise rd.error(problem, k, "epoch", raw)
        rows.append((k, t, vals, raw))
    if not rows:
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
    bound = 1.0 + _NORM_MAX if len(name) == 2 else (_MAX_QDOT if name.endswith("_DOT") else _MAX_ANGVEL_DEG_S)
    return parse_number(tok, path=rd.path, line=k, field=name, text=raw, bound=bound)


def _build_segment(rd, meta, seen, comments, data_comments, rows, start_line):
    vals = np.array([r[2] for r in rows], dtype=np.float64)
    t = np.array([float(r[1]) for r in rows])
    first = meta["first"]

    def quat(block):  # -> scalar first
        return block.copy() if first else block[:, [3, 0, 1, 2]]

    q = quat(vals[:, :4])
    dev = np.abs(np.linalg.norm(q, axis=1) - 1.0)
    if np.any(dev > _NORM_MAX):
        j = int(np.argmax(dev > _NORM_MAX))
        k, raw = rows[j][0], rows[j][3]
        raise rd.error(f"quaternion norm off 1 by {dev[j]:.3g} (> {_NORM_MAX})", k, "QC", raw)
    if np.any(dev > _NORM_KEEP):
        warnings.warn(
            f"{rd.path}:{start_line}: {int(np.sum(dev > _NORM_KEEP))} quaternion(s) renormalised"
            f" (norm off 1 by up to {dev.max():.3g})",
            DataRepairWarning,
            stacklevel=4,
        )
        fix = dev > _NORM_KEEP
        q[fix] /= np.linalg.norm(q[fix], axis=1, keepdims=True)
    kw = {}
    att = meta["type"]
    if att == "QUATERNION/DERIVATIVE":
        kw["q_dot"] = quat(vals[:, 4:8])
    elif att in ("QUATERNION/ANGVEL", "QUATERNION/RATE"):
        kw["angvel_deg_s"] = vals[:, 4:7]
        kw["angvel_frame"] = meta["rate_frame"]
        att = "QUATERNION/ANGVEL"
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
