"""SP3-c and SP3-d precise orbits (IGS/NGS Standard Product 3) → an :class:`EphemerisTable` in I.

SP3 is the usual product of GNSS-tracked missions: Earth-fixed positions [km] (and, in ``V`` files,
velocities [dm/s]) of one or more satellites at regular epochs, in the file's time system. The
format (fixed columns, versions c and d; [SP3c], [SP3d]) is described with its sources in ``docs/formats.md``
(section "SP3 precise orbits"). :func:`read_sp3_file` reads and checks the whole file;
:func:`sp3_ephemeris` (or :func:`read_sp3`, both steps) turns one satellite into an
:class:`~boresight.frames.ephemeris_table.EphemerisTable` in I (GCRS axes, SI units).

Time
    GPS, GAL, QZS and IRN time are TAI − 19 s, BDT is TAI − 33 s (their definitions; the ns-level
    differences between the GNSS realisations are ignored); TAI and UTC are themselves; ``TT`` (not in
    the SP3-d list) is accepted too. GLO (UTC(SU) + 3 h) is refused. The table epoch is the first used
    record, in TAI for the GNSS scales and in the file's own scale otherwise; ``t_s`` are elapsed SI
    seconds (a UTC leap second inside the file is counted).
Frame
    The coordinate-system label (``IGS14``, ``IGb20``, ``ITR20``, ``WGS84`` ...) names a realisation of
    the ITRS; all are taken as E (they agree at the cm level, below this package's needs). Positions
    and velocities are rotated to I with :func:`boresight.frames.earth.gcrs_from_itrs` (IAU 2006/2000A,
    CIO based), the velocity gaining ``ω⊕ × r``. Earth orientation: the ``eop`` argument (an
    :class:`~boresight.frames.eop.EarthOrientation`, e.g. from :func:`boresight.io.eop.read_finals2000a`)
    supplies UT1 − UTC and polar motion at every epoch; without it they are 0, which costs up to 0.9 s
    of Earth rotation (~13.5", ~460 m of along-track position at 7000 km radius) and ~0.5" of polar
    motion — ``metadata["eop"]`` says which was used.
Velocities
    From the file when it is a ``V`` file (dm/s → m/s). Otherwise derived: the derivative at each
    sample of the Lagrange polynomial through the ``2 nodes + 1`` samples centred on it (shifted inward
    at segment ends), in I. Measured (tests, ``nodes=4``, positions rounded to the format's 1 mm):
    475 km circular orbit every 60 s: velocities within 1.6e-5 m/s inside the table and 3.2e-4 m/s
    at its first/last samples, interpolated positions within 0.63 mm inside and 2.6 mm at the ends;
    GNSS (26 560 km) every 900 s: 1.5e-6 m/s inside, 5.4e-5 m/s at the ends, positions 0.72 mm
    inside, 5.0 mm at the ends. The 1 mm rounding of the file dominates inside the table; a ``V``
    file's own velocities (0.1 µm/s resolution) are better. ``metadata["velocity_source"]`` says which.
Records and gaps
    A position flagged bad or absent (any coordinate ``999999.999999`` or all three ``0.000000``, as
    the format prescribes) rejects that record; so does, in a ``V`` file, a bad velocity; so does,
    unless ``strict``, a position or velocity no Earth orbit has (``implausible_radius``,
    ``implausible_speed``: docs/reliability.md §26, bounds in :mod:`boresight.frames._orbit_records`;
    ``strict`` makes those an error naming the line). Steps longer
    than ``max_gap_s`` (default 1.5 × the header's epoch interval) split the table into segments that
    are never interpolated across; a segment of one sample cannot be interpolated and is rejected
    (``isolated``). ``metadata["accounting"]`` holds the :class:`StreamAccounting` (``n_in = n_used +
    Σ rejected``); a bad clock (``999999.999999``, not used here) is counted in ``metadata``.
Strictness
    ASCII text, at most :data:`MAX_SP3_BYTES`, lines ≤ 100 characters, CRLF accepted; the header lines
    in their order with their fixed columns; line 2 (GPS week and seconds, MJD and fraction) and the
    first epoch line agree with line 1; the satellite list has the declared count; each record's
    satellite is listed, once per epoch; epochs strictly increasing; a ``V`` line after each ``P`` line
    of a ``V`` file; the number of epochs matches line 1 (``check_epoch_count=False`` relaxes this one
    check, for abridged examples); the file ends with ``EOF`` (a missing final newline after it is
    accepted). Any defect is one :class:`~boresight.errors.ParseError` naming file, line, field, text.
"""

import calendar
import itertools
import re
from dataclasses import dataclass

import erfa
import numpy as np

from .._lexing import ascii_lines, check_increasing, parse_number, quiet, read_file_bytes
from ..errors import InputError, ParseError
from ..frames._orbit_records import screen_state_vectors
from ..frames.earth import gcrs_from_itrs
from ..frames.ephemeris_table import EphemerisTable
from ..frames.time import SECONDS_PER_DAY, Epoch
from ._telemetry_common import StreamAccounting, frozen_array

__all__ = ["BAD_VALUE", "MAX_SP3_BYTES", "SP3File", "read_sp3", "read_sp3_file", "sp3_ephemeris"]

MAX_SP3_BYTES = 256 << 20
"""Largest SP3 file accepted [bytes] (a day of 10 s LEO positions and velocities is ~7 MB)."""
BAD_VALUE = 999999.999999
"""The format's flag for a bad or absent coordinate or clock."""
_MAX_LINE = 100
_MAX_KM = 1e6
_MAX_DM_S = 1e6
_TIME_SYSTEMS = {
    "GPS": ("TAI", 19.0),
    "GAL": ("TAI", 19.0),
    "QZS": ("TAI", 19.0),
    "IRN": ("TAI", 19.0),
    "BDT": ("TAI", 33.0),
    "TAI": ("TAI", 0.0),
    "UTC": ("UTC", 0.0),
    "TT": ("TT", 0.0),
}
_SAT = re.compile(r"^[A-Z ](?: \d|\d\d)$")
_UINT = re.compile(r"^\d{1,9}$")
_MJD_GPS_ZERO = 44244  # 1980-01-06, start of GPS week 0
_REASONS = ("bad_position", "bad_velocity", "implausible_radius", "implausible_speed", "isolated")


@dataclass(frozen=True, eq=False)
class SP3File:
    """The content of an SP3-c/d file, as written (Earth-fixed, km, dm/s, file time system).

    Attributes
    ----------
    path : str
    version : str
        ``"c"`` or ``"d"``.
    has_velocity : bool
        A ``V`` file (velocity lines after the position lines).
    n_epochs_declared : int
        Number of epochs of line 1.
    data_used, coordinate_system, orbit_type, agency, file_type, time_system : str
        Header labels (line 1 and the first ``%c`` line), stripped.
    interval_s : float
        Epoch interval of line 2 [s].
    satellites : tuple of str
        The header's satellite list (``"G01"``, ``"L12"``; a blank system letter reads as ``G``).
    comments : tuple of str
        The ``/*`` comment lines (text after ``/*``).
    epoch_fields : ndarray, shape (E, 6)
        Calendar fields (year, month, day, hour, minute, second) of each epoch, file time system.
    epoch_line : ndarray of int, shape (E,)
        Line number of each epoch line.
    sat : ndarray of str, shape (R,)
        Satellite of each position record.
    epoch_index : ndarray of int, shape (R,)
        Epoch of each record (index into ``epoch_fields``).
    r_km : ndarray, shape (R, 3)
        Positions [km] as written (flags included).
    clock_us : ndarray, shape (R,)
        Clock corrections [µs] as written (``999999.999999`` = unknown).
    v_dm_s : ndarray, shape (R, 3)
        Velocities [dm/s] as written; NaN in a ``P`` file.
    line : ndarray of int, shape (R,)
        Line of each position record.
    flags : ndarray of str, shape (R,)
        Columns 75-80 of each position line (clock event ``E``, clock prediction ``P``, manoeuvre
        ``M``, orbit prediction ``P``), blank-padded.
    """

    path: str
    version: str
    has_velocity: bool
    n_epochs_declared: int
    data_used: str
    coordinate_system: str
    orbit_type: str
    agency: str
    file_type: str
    time_system: str
    interval_s: float
    satellites: tuple
    comments: tuple
    epoch_fields: np.ndarray
    epoch_line: np.ndarray
    sat: np.ndarray
    epoch_index: np.ndarray
    r_km: np.ndarray
    clock_us: np.ndarray
    v_dm_s: np.ndarray
    line: np.ndarray
    flags: np.ndarray


def _lines(path):
    data = read_file_bytes(path, MAX_SP3_BYTES)  # the cap checked before reading
    if len(data) > MAX_SP3_BYTES:
        raise ParseError(f"file is larger than {MAX_SP3_BYTES} bytes (not an SP3 orbit file?)", path=path)
    if not data.strip():
        raise ParseError("empty file (expected an SP3 header starting '#c' or '#d')", path=path)
    return ascii_lines(path, data, _MAX_LINE)


class _Line:
    """One line with its number, giving fields by 1-based inclusive columns."""

    def __init__(self, path, k, text):
        self.path, self.k, self.text = path, k, text

    def err(self, problem, field=None):
        return ParseError(problem, path=self.path, line=self.k, field=field, text=self.text)

    def col(self, a, b):
        return self.text[a - 1 : b]

    def num(self, a, b, field, bound):
        cell = self.col(a, b)
        if not cell.strip():
            raise self.err(f"missing value in columns {a}-{b}", field)
        return parse_number(cell, path=self.path, line=self.k, field=field, text=self.text, bound=bound)

    def uint(self, a, b, field, lo=0, hi=10**9):
        cell = self.col(a, b).strip()
        if not _UINT.match(cell) or not lo <= int(cell) <= hi:
            raise self.err(f"expected an integer in [{lo}, {hi}] in columns {a}-{b}, got {cell!r}", field)
        return int(cell)

    def label(self, a, b):
        return self.col(a, b).strip()


def _sat_id(cell, ln, field):
    if not _SAT.match(cell):
        raise ln.err(f"expected a satellite id (system letter and 2 digits), got {cell!r}", field)
    letter = cell[0] if cell[0] != " " else "G"
    return f"{letter}{int(cell[1:]):02d}"


def _calendar(ln, field, time_system):
    """(y, mo, d, h, mi, s) of the date in columns 4-31 (line 1 and epoch lines)."""
    y = ln.uint(4, 7, f"{field} year", 1900, 2200)
    mo = ln.uint(9, 10, f"{field} month", 1, 12)
    d = ln.uint(12, 13, f"{field} day", 1, 31)
    h = ln.uint(15, 16, f"{field} hour", 0, 23)
    mi = ln.uint(18, 19, f"{field} minute", 0, 59)
    s = ln.num(20, 31, f"{field} second", 61.0)
    if d > calendar.monthrange(y, mo)[1]:  # before any erfa call: erfa raises TypeError on scalars
        raise ln.err(f"invalid calendar date {y:04d}-{mo:02d}-{d:02d}", f"{field} day")
    if s < 0.0 or s >= (61.0 if time_system == "UTC" else 60.0):
        raise ln.err(f"second {s!r} out of range", f"{field} second")
    return y, mo, d, h, mi, s


def _mjd_of(y, mo, d):
    j1, j2 = erfa.cal2jd(y, mo, d)  # a valid date (checked by _calendar)
    return round(float(j1 - 2400000.5 + j2))


def _header(path, lines):
    if len(lines) < 2 or lines[0][:2] not in ("#c", "#d"):
        raise ParseError(
            "not an SP3-c/d file: line 1 must start with '#c' or '#d'", path=path, line=1, text=lines[0]
        )
    l1 = _Line(path, 1, lines[0])
    head = _line_1(l1)
    l2 = _Line(path, 2, lines[1])
    week, sow, mjd, frac = _line_2(l2, head)
    plus, k = _plus_lines(path, lines, head["version"])
    sats = _satellite_list(plus)
    n_pp = 0
    while k < len(lines) and lines[k][:2] == "++":
        n_pp += 1
        k += 1
    if n_pp != len(plus):
        raise ParseError(
            f"expected {len(plus)} '++' accuracy lines (one per '+ ' line), got {n_pp}", path=path, line=k + 1
        )
    k = _descriptor_lines(path, lines, k, head)
    comments = []
    while k < len(lines) and lines[k][:2] == "/*":
        comments.append(lines[k][2:].strip())
        k += 1
    head["satellites"], head["comments"] = tuple(sats), tuple(comments)
    head["start"] = _start_of_lines_1_2(l1, l2, head["time_system"], week, sow, mjd, frac)
    return head, k


def _line_1(l1):
    """Version, P/V flag, epoch count and the labels of line 1, as the start of the header dict."""
    version = l1.text[1]
    pv = l1.col(3, 3)
    if pv not in ("P", "V"):
        raise l1.err(f"expected 'P' or 'V' (position/velocity flag) in column 3, got {pv!r}", "P/V flag")
    head = {"version": version, "has_velocity": pv == "V"}
    head["n_epochs"] = l1.uint(33, 39, "number of epochs", 1, 10**7)
    head["data_used"], head["coordinate_system"] = l1.label(41, 45), l1.label(47, 51)
    head["orbit_type"], head["agency"] = l1.label(53, 55), l1.label(57, 60)
    if not head["coordinate_system"]:
        raise l1.err("missing coordinate system (columns 47-51)", "coordinate system")
    return head


def _line_2(l2, head):
    """GPS week, seconds of week, MJD and fraction of day of line 2; its epoch interval into ``head``."""
    if l2.col(1, 2) != "##":
        raise l2.err("line 2 must start with '##'")
    week = l2.uint(4, 7, "GPS week", 0, 9999)
    sow = l2.num(9, 23, "seconds of week", 1e7)
    head["interval_s"] = l2.num(25, 38, "epoch interval", 1e7)
    if not head["interval_s"] > 0.0:
        raise l2.err("epoch interval must be positive", "epoch interval")
    mjd = l2.uint(40, 44, "MJD", 0, 99999)
    frac = l2.num(46, 60, "fractional day", 1.0)
    return week, sow, mjd, frac


def _plus_lines(path, lines, version):
    """The '+ ' satellite-list lines after line 2, and the index of the line after them."""
    k = 2
    plus = []
    while k < len(lines) and lines[k][:2] == "+ ":
        plus.append(_Line(path, k + 1, lines[k]))
        k += 1
    if not plus:
        raise ParseError("expected the '+ ' satellite-list lines after line 2", path=path, line=k + 1)
    if version == "c" and len(plus) != 5:
        raise plus[-1].err(f"SP3-c has exactly 5 '+ ' lines, got {len(plus)}")
    if len(plus) < 5:
        raise plus[-1].err(f"at least 5 '+ ' lines expected, got {len(plus)}")
    return plus, k


def _satellite_list(plus):
    """The satellite ids of the '+ ' lines, in order; the unused cells must be empty or zero."""
    n_sat = plus[0].uint(4, 6, "number of satellites", 1, 17 * len(plus))
    sats = []
    for pl in plus:
        for j in range(17):
            cell = pl.col(10 + 3 * j, 12 + 3 * j).ljust(3)
            if len(sats) < n_sat:
                sid = _sat_id(cell, pl, "satellite list")
                if sid in sats:
                    raise pl.err(f"satellite {sid} listed twice", "satellite list")
                sats.append(sid)
            elif cell.strip() not in ("0", "00", ""):
                raise pl.err(f"more satellites listed than the declared {n_sat}", "satellite list")
    return sats


def _descriptor_lines(path, lines, k, head):
    """The '%c', '%f', '%i' lines from ``lines[k]``: file type and time system into ``head``."""
    first_c = k  # the first %c line: file type and time system
    for prefix in ("%c", "%c", "%f", "%f", "%i", "%i"):
        if k >= len(lines) or lines[k][:2] != prefix:
            raise ParseError(
                f"expected a '{prefix}' header line",
                path=path,
                line=k + 1,
                text=lines[k] if k < len(lines) else None,
            )
        if k == first_c:
            lc = _Line(path, k + 1, lines[k])
            head["file_type"] = lc.label(4, 5)
            ts = lc.label(10, 12)
            if ts not in _TIME_SYSTEMS:
                why = " (GLONASS time is not supported)" if ts == "GLO" else ""
                raise lc.err(
                    f"unsupported time system {ts!r}{why}; expected one of {', '.join(_TIME_SYSTEMS)}",
                    "time system",
                )
            head["time_system"] = ts
        k += 1
    return k


def _start_of_lines_1_2(l1, l2, time_system, week, sow, mjd, frac):
    """The start (y, mo, d, h, mi, s) of line 1, checked against the MJD and GPS week of line 2."""
    start = _calendar(l1, "start", time_system)
    # line 2 states the same start as line 1: MJD + fraction, GPS week + seconds (calendar identities)
    mjd_date = _mjd_of(*start[:3])
    sod = start[3] * 3600.0 + start[4] * 60.0 + start[5]
    if mjd != mjd_date or abs(frac - sod / SECONDS_PER_DAY) > 1e-8:
        raise l2.err(f"MJD {mjd} + {frac!r} does not match the start of line 1", "MJD")
    if abs(week * 604800.0 + sow - ((mjd_date - _MJD_GPS_ZERO) * SECONDS_PER_DAY + sod)) > 1e-6:
        raise l2.err(f"GPS week {week} and seconds {sow!r} do not match the start of line 1", "GPS week")
    return start


def read_sp3_file(path, *, check_epoch_count=True):
    """Read and check a whole SP3-c or SP3-d file (rules in the module docstring).

    Parameters
    ----------
    path : path-like
        The file.
    check_epoch_count : bool
        Require the number of epoch lines to equal line 1's count (default True).

    Returns
    -------
    SP3File
        Values as written (km, dm/s, µs, Earth-fixed, file time system).

    Raises
    ------
    ParseError
        Any malformation or inconsistency, naming file, line, field and text.
    """
    lines = _lines(path)
    head, body = _header(path, lines)
    rec, eof = _read_records(path, lines, body, head)
    if eof is None:
        raise ParseError("no 'EOF' line: truncated file?", path=path, line=len(lines), text=lines[-1])
    if not rec.ep_line:
        raise ParseError("no epoch lines", path=path, line=eof)
    if check_epoch_count and len(rec.ep_line) != head["n_epochs"]:
        raise ParseError(
            f"line 1 declares {head['n_epochs']} epochs, the file has {len(rec.ep_line)}",
            path=path,
            line=1,
            field="number of epochs",
        )
    if tuple(rec.ep_fields[0]) != tuple(head["start"]):
        raise ParseError(
            "the first epoch differs from the start time of line 1",
            path=path,
            line=rec.ep_line[0],
            text=lines[rec.ep_line[0] - 1],
        )
    return _sp3_file(path, head, rec)


class _Records:
    """The epoch lines and P/V records of an SP3 body as read so far, one list entry each."""

    def __init__(self, head):
        self.time_system = head["time_system"]
        self.satellites = set(head["satellites"])
        self.has_velocity = head["has_velocity"]
        self.ep_fields, self.ep_line = [], []
        self.sat, self.ep_idx, self.r, self.clk, self.v, self.line, self.flags = [], [], [], [], [], [], []
        self.seen = set()  # the satellites of the current epoch
        self.expect_v = False  # a V line is due (V files)


def _read_records(path, lines, body, head):
    """The records from ``lines[body]`` on; returns them and the line number of 'EOF' (None if none)."""
    rec = _Records(head)
    last_kind = None
    eof = None
    for k in range(body, len(lines)):
        ln = _Line(path, k + 1, lines[k])
        t = ln.text
        if eof is not None:
            if t.strip():
                raise ln.err(f"text after the EOF line (line {eof})")
            continue
        if t.rstrip() == "EOF":
            eof = k + 1
            continue
        kind = t[:2] if t[:2] in ("EP", "EV") else t[:1]
        if kind not in ("V", "EP") and rec.expect_v:
            raise ln.err(
                f"expected the velocity line 'V{rec.sat[-1]}' after the position line {rec.line[-1]}"
            )
        _record(ln, kind, last_kind, rec)
        last_kind = kind
    if rec.expect_v:
        raise ParseError("the last position line has no velocity line", path=path, line=rec.line[-1])
    return rec, eof


def _record(ln, kind, last_kind, rec):
    """Read one body line of kind '*', 'P', 'V', 'EP' or 'EV' into ``rec``."""
    if kind == "*":
        if ln.text[:3] != "*  ":
            raise ln.err("an epoch line starts with '*  '")
        rec.ep_fields.append(_calendar(ln, "epoch", rec.time_system))
        rec.ep_line.append(ln.k)
        rec.seen = set()
    elif kind == "P":
        _position_record(ln, rec)
    elif kind == "V":
        _velocity_record(ln, rec)
    elif kind == "EP":
        if last_kind != "P":
            raise ln.err("'EP' correlation line not directly after a position line")
    elif kind == "EV":
        if last_kind != "V":
            raise ln.err("'EV' correlation line not directly after a velocity line")
    else:
        raise ln.err("unknown record: expected '*', 'P', 'EP', 'V', 'EV' or 'EOF'")


def _position_record(ln, rec):
    t = ln.text
    if not rec.ep_line:
        raise ln.err("position record before the first epoch line")
    if len(t.rstrip()) < 60:
        raise ln.err("position record shorter than its clock field (columns 47-60)")
    sid = _sat_id(t[1:4], ln, "satellite")
    if sid not in rec.satellites:
        raise ln.err(f"satellite {sid} is not in the header's list", "satellite")
    if sid in rec.seen:
        raise ln.err(f"satellite {sid} given twice in the epoch of line {rec.ep_line[-1]}", "satellite")
    rec.seen.add(sid)
    rec.sat.append(sid)
    rec.ep_idx.append(len(rec.ep_line) - 1)
    rec.r.append([ln.num(a, a + 13, f"{c} (km)", _MAX_KM) for a, c in ((5, "x"), (19, "y"), (33, "z"))])
    rec.clk.append(ln.num(47, 60, "clock (us)", _MAX_KM))
    rec.flags.append(t[74:80].ljust(6))
    rec.line.append(ln.k)
    rec.v.append([np.nan] * 3)
    rec.expect_v = rec.has_velocity


def _velocity_record(ln, rec):
    t = ln.text
    if not (rec.has_velocity and rec.expect_v):
        raise ln.err("velocity line without its position line (or in a 'P' file)")
    if len(t.rstrip()) < 46:
        raise ln.err("velocity record shorter than its z field (columns 33-46)")
    if _sat_id(t[1:4], ln, "satellite") != rec.sat[-1]:
        raise ln.err(f"velocity line for another satellite than the position line {rec.line[-1]}")
    rec.v[-1] = [ln.num(a, a + 13, f"v{c} (dm/s)", _MAX_DM_S) for a, c in ((5, "x"), (19, "y"), (33, "z"))]
    rec.expect_v = False


def _sp3_file(path, head, rec):
    r_arr = np.array(rec.r, dtype=np.float64).reshape(-1, 3)
    return SP3File(
        path=str(path),
        version=head["version"],
        has_velocity=head["has_velocity"],
        n_epochs_declared=head["n_epochs"],
        data_used=head["data_used"],
        coordinate_system=head["coordinate_system"],
        orbit_type=head["orbit_type"],
        agency=head["agency"],
        file_type=head["file_type"],
        time_system=head["time_system"],
        interval_s=head["interval_s"],
        satellites=head["satellites"],
        comments=head["comments"],
        epoch_fields=frozen_array(np.array(rec.ep_fields, dtype=np.float64).reshape(-1, 6)),
        epoch_line=frozen_array(np.array(rec.ep_line, dtype=np.int64)),
        sat=frozen_array(np.array(rec.sat, dtype="<U3")),
        epoch_index=frozen_array(np.array(rec.ep_idx, dtype=np.int64)),
        r_km=frozen_array(r_arr),
        clock_us=frozen_array(np.array(rec.clk, dtype=np.float64)),
        v_dm_s=frozen_array(np.array(rec.v, dtype=np.float64).reshape(-1, 3)),
        line=frozen_array(np.array(rec.line, dtype=np.int64)),
        flags=frozen_array(np.array(rec.flags, dtype="<U6")),
    )


def _epochs_tt(sp3):
    """Two-part TT JDs (E,) of the epoch lines, and the table scale and its offset from the calendar."""
    scale, offset_s = _TIME_SYSTEMS[sp3.time_system]
    t1, t2 = np.empty(len(sp3.epoch_line)), np.empty(len(sp3.epoch_line))
    for j, f in enumerate(sp3.epoch_fields):
        y, mo, d, h, mi = (int(x) for x in f[:5])
        try:
            (j1, j2), bad = quiet(erfa.dtf2d, scale, y, mo, d, h, mi, float(f[5]))
        except (erfa.ErfaError, ValueError, TypeError) as exc:  # TypeError: erfa on bad scalars
            bad = [str(exc)]
        if bad:
            raise ParseError(
                f"invalid {sp3.time_system} epoch: {bad[0]}", path=sp3.path, line=int(sp3.epoch_line[j])
            )
        j2 = j2 + offset_s / SECONDS_PER_DAY
        if scale == "UTC":
            j1, j2 = erfa.utctai(j1, j2)
        if scale in ("UTC", "TAI"):
            j1, j2 = erfa.taitt(j1, j2)
        t1[j], t2[j] = j1, j2
    return t1, t2, scale, offset_s


def _lagrange_derivative(t, f, m):
    """Derivative at each sample of the Lagrange polynomial through ``m`` samples centred on it.

    ``t`` (N,) strictly increasing, ``f`` (N, 3); the stencil is shifted inward at the ends. With the
    nodes ``x_q`` relative to the sample ``x_s = 0``: ``L_s'(0) = Σ_{q≠s} 1/(0 − x_q)`` and, for
    ``j ≠ s``, ``L_j'(0) = Π_{q≠j,s} (0 − x_q) / Π_{q≠j} (x_j − x_q)``.
    """
    n = t.size
    m = min(m, n)
    s0 = np.clip(np.arange(n) - m // 2, 0, n - m)
    idx = s0[:, None] + np.arange(m)
    x = (t[idx] - t[:, None]) / (t[idx[:, -1]] - t[idx[:, 0]])[:, None]  # scaled for conditioning
    scale = t[idx[:, -1]] - t[idx[:, 0]]
    i_self = np.arange(n) - s0
    out = np.zeros((n, 3))
    for j in range(m):
        is_self = i_self == j
        acc = np.zeros(n)
        num = np.ones(n)
        den = np.ones(n)
        for q in range(m):
            if q == j:
                continue
            acc += 1.0 / np.where(is_self, -x[:, q], 1.0)
            num *= np.where(i_self == q, 1.0, -x[:, q])
            den *= x[:, j] - x[:, q]
        w = np.where(is_self, acc, num / den)
        out += w[:, None] * f[idx[:, j]]
    return out / scale[:, None]


def _screen(sp3, rows, strict, counts):
    """The records ``rows`` whose position (and velocity) an Earth orbit can have; the others counted
    in ``counts`` (``strict``: the ParseError of the first; bounds in
    :mod:`boresight.frames._orbit_records`)."""
    r_m = sp3.r_km[rows] * 1000.0
    v_m_s = sp3.v_dm_s[rows] * 0.1 if sp3.has_velocity else None
    fields = ("epoch", "x (km)", "y (km)", "z (km)", "vx (dm/s)", "vy (dm/s)", "vz (dm/s)")
    # the epoch order is the file's (checked on the records kept), the values are bounded by the parser
    ok, found = screen_state_vectors(
        sp3.path,
        np.zeros(rows.size),
        r_m,
        v_m_s,
        sp3.line[rows],
        strict=strict,
        fields=fields,
        check_time=False,
        time_order=False,
    )
    counts["implausible_radius"] = found["implausible_radius"]
    counts["implausible_speed"] = found["implausible_speed"]
    return rows[ok]


def sp3_ephemeris(sp3, satellite, *, eop=None, nodes=4, max_gap_s=None, strict=True, rejected=None):
    """One satellite of an :class:`SP3File` as an :class:`EphemerisTable` in I (GCRS axes, m, m/s).

    Parameters
    ----------
    sp3 : SP3File
        From :func:`read_sp3_file`.
    satellite : str
        Satellite id as in the header (``"L01"``, ``"G05"``).
    eop : EarthOrientation, optional
        UT1 − UTC and polar motion for the ITRS → GCRS rotation (module docstring); default zero.
    nodes : int
        Stencil of the table's Hermite interpolation (and ``2 nodes + 1`` points for derived
        velocities).
    max_gap_s : float, optional
        Longer steps split the table (default 1.5 × the header's epoch interval; ``numpy.inf``: never).
    strict : bool
        A position (or a ``V`` file's velocity) no Earth orbit has (``implausible_radius``,
        ``implausible_speed``: the bounds of :mod:`boresight.frames._orbit_records`) is a ParseError
        naming the line (default); with False that record is rejected and counted. The format's
        own flags for a bad or absent value (``bad_position``, ``bad_velocity``) and lone samples
        between gaps (``isolated``) are rejected either way: the file declares them unusable.
    rejected : dict, optional
        Filled with the rejected records by reason (every reason listed, added to what is there).

    Returns
    -------
    EphemerisTable
        ``metadata``: header labels, ``satellite``, ``time_system``, ``eop``, ``velocity_source``,
        ``accounting`` (:class:`StreamAccounting`), ``clock_unknown``, ``manoeuvre_flags``,
        ``orbit_predicted``, ``lines`` (source line of each sample).

    Raises
    ------
    ParseError
        The satellite is not in the file, or fewer than 2 of its records are usable.
    """
    sid = str(satellite).strip().upper()
    if sid not in sp3.satellites:
        raise ParseError(
            f"satellite {sid!r} is not in the file (it has {', '.join(sp3.satellites[:20])}"
            f"{' ...' if len(sp3.satellites) > 20 else ''})",
            path=sp3.path,
            line=3,
            field="satellite",
        )
    nodes = int(nodes)
    if nodes < 2:
        raise InputError(f"nodes must be >= 2, got {nodes}")
    gap = 1.5 * sp3.interval_s if max_gap_s is None else float(max_gap_s)
    rows = np.flatnonzero(sp3.sat == sid)
    n_in = rows.size
    r = sp3.r_km[rows]
    bad_r = np.any(np.abs(r) == BAD_VALUE, axis=1) | np.all(r == 0.0, axis=1)
    bad_v = np.zeros(n_in, dtype=bool)
    if sp3.has_velocity:
        v = sp3.v_dm_s[rows]
        bad_v = ~bad_r & (np.any(np.abs(v) == BAD_VALUE, axis=1) | np.all(v == 0.0, axis=1))
    counts = dict.fromkeys(_REASONS, 0)
    counts.update(bad_position=int(bad_r.sum()), bad_velocity=int(bad_v.sum()))
    keep = rows[~bad_r & ~bad_v]
    keep = _screen(sp3, keep, strict, counts)
    t1, t2, scale, offset_s = _epochs_tt(sp3)
    e = sp3.epoch_index[keep]
    if keep.size:
        t_rel = ((t1[e] - t1[e[0]]) + (t2[e] - t2[e[0]])) * SECONDS_PER_DAY
        check_increasing(t_rel, sp3.line[keep], sp3.path, what="epoch")
        # lone samples between gaps cannot be interpolated
        seg_break = np.concatenate([[True], np.diff(t_rel) > gap, [True]])
        lone = seg_break[:-1] & seg_break[1:]
        counts["isolated"] = int(lone.sum())
        keep, e = keep[~lone], e[~lone]
    if keep.size < 2:
        raise ParseError(
            f"satellite {sid}: {keep.size} usable records of {n_in} (rejected {counts}); need at least 2",
            path=sp3.path,
            line=int(sp3.line[rows[0]]) if n_in else 3,
            field="satellite",
        )
    f0 = sp3.epoch_fields[e[0]]
    (j1, j2), _ = quiet(erfa.dtf2d, scale, *(int(x) for x in f0[:5]), float(f0[5]))
    epoch = Epoch(float(j1), float(j2) + offset_s / SECONDS_PER_DAY, scale)
    t_s = ((t1[e] - t1[e[0]]) + (t2[e] - t2[e[0]])) * SECONDS_PER_DAY
    r_E = sp3.r_km[keep] * 1000.0
    if sp3.has_velocity:
        v_E = sp3.v_dm_s[keep] * 0.1
        r_I, v_I = gcrs_from_itrs(epoch, t_s, r_E, v_E, eop=eop)
        v_source = "file (dm/s), rotated to I with the Earth-rotation term ω⊕ × r"
    else:
        r_I = gcrs_from_itrs(epoch, t_s, r_E, eop=eop)
        v_I = np.empty_like(r_I)
        breaks = np.concatenate([[0], np.flatnonzero(np.diff(t_s) > gap) + 1, [t_s.size]])
        for a, b in itertools.pairwise(breaks):
            v_I[a:b] = _lagrange_derivative(t_s[a:b], r_I[a:b], 2 * nodes + 1)
        v_source = (
            f"derived: derivative of the {2 * nodes + 1}-point Lagrange polynomial of the positions in I"
        )
    n_used = int(keep.size)
    accounting = StreamAccounting("orbit", n_in, n_used, counts, {})
    if rejected is not None:
        for reason, n in counts.items():
            rejected[reason] = rejected.get(reason, 0) + n
    clock_unknown = int(np.count_nonzero(np.abs(sp3.clock_us[keep]) == BAD_VALUE))
    fl = sp3.flags[keep]
    metadata = {
        "format": f"SP3-{sp3.version}",
        "satellite": sid,
        "time_system": sp3.time_system,
        "coordinate_system": sp3.coordinate_system,
        "orbit_type": sp3.orbit_type,
        "agency": sp3.agency,
        "data_used": sp3.data_used,
        "interval_s": sp3.interval_s,
        "eop": eop.describe()
        if eop is not None
        else "none: UT1-UTC = 0 and x_p = y_p = 0 (up to 0.9 s of Earth rotation, ~460 m at 7000 km)",
        "velocity_source": v_source,
        "accounting": accounting,
        "clock_unknown": clock_unknown,
        "manoeuvre_flags": sum(f[4] == "M" for f in fl),
        "orbit_predicted": sum(f[5] == "P" for f in fl),
        "lines": frozen_array(sp3.line[keep]),
    }
    return EphemerisTable(
        epoch, t_s, r_I, v_I, nodes=nodes, max_gap_s=gap, source=sp3.path, metadata=metadata
    )


def read_sp3(
    path, satellite, *, eop=None, nodes=4, max_gap_s=None, check_epoch_count=True, strict=True, rejected=None
):
    """Read one satellite of an SP3-c/d file into an :class:`EphemerisTable` in I.

    :func:`read_sp3_file` then :func:`sp3_ephemeris`; see them for the parameters. Raises only
    :class:`~boresight.errors.ParseError` for anything wrong with the file.
    """
    return sp3_ephemeris(
        read_sp3_file(path, check_epoch_count=check_epoch_count),
        satellite,
        eop=eop,
        nodes=nodes,
        max_gap_s=max_gap_s,
        strict=strict,
        rejected=rejected,
    )
