"""Time scales and epochs, through pyerfa (IAU SOFA), leap seconds included.

An :class:`Epoch` is a two-part Julian date with a named scale. Sample times are float64 seconds
*of elapsed SI time* (TAI ≡ TT rate) since an epoch: ``epoch.jd(t_s, "TT")`` adds them in TT, so a
leap second inside a UTC interval is counted correctly and ``epoch.jd(t_s, "UTC")`` shows it.

Scales: UTC, TAI, TT, TDB, UT1. UT1 needs ``dut1_s = UT1 − UTC`` (|dut1| < 0.9 s, from IERS
Bulletin A); its documented default 0 costs up to 0.9 s of Earth rotation, i.e. up to ~13.5" of
Earth-fixed position — pass the real value for Earth-observation work. TDB uses the geocentric
``erfa.dtdb`` series (the topocentric terms, ≤ 2 µs, are ignored: ≤ 0.03 mas of scan motion).
"""

import re
from dataclasses import dataclass

import erfa
import numpy as np

from .._checks import as_float64, check_finite
from ..errors import InputError

__all__ = ["SCALES", "SECONDS_PER_DAY", "Epoch", "elapsed_times"]

SCALES = ("UTC", "TAI", "TT", "TDB", "UT1")
SECONDS_PER_DAY = 86400.0
_TT_MINUS_TAI_DAYS = 32.184 / SECONDS_PER_DAY

_ISO = re.compile(
    r"^\s*(?P<y>[+-]?\d{4})-(?P<mo>\d{2})-(?P<d>\d{2})"
    r"(?:[T ](?P<h>\d{2}):(?P<mi>\d{2})(?::(?P<s>\d{2}(?:\.\d*)?))?)?\s*(?P<z>Z)?\s*$"
)


def _check_scale(scale):
    s = str(scale).upper()
    if s not in SCALES:
        raise InputError(f"unknown time scale {scale!r}; expected one of {', '.join(SCALES)}")
    return s


def _convert(jd1, jd2, src, dst, dut1_s):
    """Two-part JD from scale ``src`` to scale ``dst`` via the UTC-TAI-TT hub."""
    if src == dst:
        return jd1, jd2
    # up the chain to TT
    if src == "UT1":
        jd1, jd2 = _tai_from_ut1(jd1, jd2, dut1_s)
        src = "TAI"
    if src == "UTC":
        jd1, jd2 = erfa.utctai(jd1, jd2)
        src = "TAI"
    if src == "TAI":
        jd1, jd2 = erfa.taitt(jd1, jd2)
    elif src == "TDB":
        jd1, jd2 = erfa.tdbtt(jd1, jd2, _dtdb(jd1, jd2))
    # TT now; down to the target
    if dst == "TT":
        return jd1, jd2
    if dst == "TDB":
        return erfa.tttdb(jd1, jd2, _dtdb(jd1, jd2))
    jd1, jd2 = erfa.tttai(jd1, jd2)
    if dst == "TAI":
        return jd1, jd2
    if dst == "UT1":
        return _ut1_from_tai(jd1, jd2, dut1_s)
    return erfa.taiutc(jd1, jd2)


def _dat_of_utc_day(utc1, utc2):
    """TAI − UTC [s] at 0h UTC of the day holding each UTC quasi-JD."""
    y, m, d, _ = erfa.jd2cal(utc1, utc2)
    return erfa.dat(y, m, d, 0.0)


def _ut1_from_tai(tai1, tai2, dut1_s):
    """UT1 = TAI + (dut1 − ΔAT), with ΔAT = TAI − UTC of the UTC day (as ``erfa.utcut1``).

    ``dut1_s`` is UT1 − UTC as tabulated for that UTC day; across a leap second the true value
    jumps by the leap (e.g. −0.4 s → +0.6 s), so callers spanning one pass per-time values.
    """
    dat = _dat_of_utc_day(*erfa.taiutc(tai1, tai2))
    return erfa.taiut1(tai1, tai2, dut1_s - dat)


def _tai_from_ut1(ut11, ut12, dut1_s):
    """Inverse of :func:`_ut1_from_tai`.

    ΔAT depends on the UTC day, unknown until TAI is known: both days next to the guess
    UTC ≈ UT1 − dut1 (±1.5 s) are tried and the self-consistent one is kept. With one constant
    dut1 across a leap second the UT1 of 23:59:60.x equals that of 00:00:00.x next day; this is
    resolved as physics does (and as ERFA's ``ut1utc``): before a positive leap dut1 is negative
    (the leap second is meant), after it dut1 is non-negative (the next day is meant).
    """
    dut1 = np.asarray(dut1_s, dtype=np.float64)
    guess2 = ut12 - dut1 / SECONDS_PER_DAY
    cands = []
    for shift_s in (-1.5, 1.5):
        dat = _dat_of_utc_day(ut11, guess2 + shift_s / SECONDS_PER_DAY)
        tai1, tai2 = erfa.ut1tai(ut11, ut12, dut1 - dat)
        ok = _dat_of_utc_day(*erfa.taiutc(tai1, tai2)) == dat
        cands.append((tai1, tai2, ok))
    (a1, a2, ok_a), (b1, b2, ok_b) = cands
    use_b = ~ok_a | (ok_b & (dut1 >= 0.0))
    return np.where(use_b, b1, a1), np.where(use_b, b2, a2)


def _dtdb(jd1, jd2):
    """TDB − TT [s] at the geocentre (TT used as argument: the difference is negligible)."""
    return erfa.dtdb(jd1, jd2, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Epoch:
    """A two-part Julian date ``jd1 + jd2`` in a named time scale.

    Parameters
    ----------
    jd1, jd2 : float
        The two parts [day]; by convention ``jd1`` holds the integer-and-a-half part.
    scale : str
        One of ``SCALES``.

    Examples
    --------
    >>> from boresight.frames import Epoch
    >>> e = Epoch.from_iso("2026-03-20T12:00:00", "UTC")
    >>> e.iso(3), e.scale
    ('2026-03-20T12:00:00.000Z', 'UTC')
    >>> e.to("TT").iso(3)
    '2026-03-20T12:01:09.184'
    """

    jd1: float
    jd2: float
    scale: str = "UTC"

    def __post_init__(self):
        object.__setattr__(self, "scale", _check_scale(self.scale))
        for name in ("jd1", "jd2"):
            value = float(getattr(self, name))
            if not np.isfinite(value):
                raise InputError(f"Epoch.{name} must be finite, got {value}")
            object.__setattr__(self, name, value)

    @classmethod
    def from_iso(cls, text, scale="UTC"):
        """Parse an ISO-8601 calendar date-time ``YYYY-MM-DD[THH:MM[:SS[.fff]]][Z]``.

        Parameters
        ----------
        text : str
            The date-time; ``T`` or a space separates date and time. A trailing ``Z`` requires
            ``scale="UTC"``; other zone offsets are not accepted (convert to UTC first).
        scale : str
            Scale the text is expressed in. A leap second ``23:59:60.x`` is accepted in UTC on the
            days that end with one (ERFA's leap-second table), and nowhere else.

        Raises
        ------
        InputError
            Malformed text, out-of-range fields, a misplaced leap second or an unknown scale.

        Examples
        --------
        >>> from boresight.frames import Epoch
        >>> Epoch.from_iso("2026-03-20T00:00:00.25", "TAI").iso(3)
        '2026-03-20T00:00:00.250'
        """
        scale = _check_scale(scale)
        m = _ISO.match(str(text))
        if m is None:
            raise InputError(f"malformed ISO-8601 date-time {text!r}; expected e.g. '2026-03-20T00:00:00Z'")
        if m["z"] and scale != "UTC":
            raise InputError(f"date-time {text!r} ends in 'Z' (UTC) but scale {scale!r} was given")
        y, mo, d = int(m["y"]), int(m["mo"]), int(m["d"])
        h = int(m["h"] or 0)
        mi = int(m["mi"] or 0)
        sec = float(m["s"] or 0.0)
        if h > 23 or mi > 59:
            raise InputError(f"invalid date-time {text!r}: hour must be 00-23 and minute 00-59")
        if sec >= 60.0:
            _check_leap_second(text, scale, y, mo, d, h, mi, sec)
        try:
            # checked above, dtf2d now only fails on a bad year/month/day (its 'after end of day'
            # warning cannot occur); a 'dubious year' warning (before 1960 or far future) is kept
            jd1, jd2 = erfa.dtf2d(scale, y, mo, d, h, mi, sec)
        except (erfa.ErfaError, ValueError) as exc:
            raise InputError(f"invalid date-time {text!r}: {exc}") from None
        return cls(float(jd1), float(jd2), scale)

    def iso(self, precision=6):
        """ISO-8601 text of this epoch in its own scale (``Z`` suffix for UTC).

        Parameters
        ----------
        precision : int
            Decimal places of the seconds, 0-9 (rounded, with carries into minutes, hours and
            days handled by ERFA; a UTC leap second prints as ``23:59:60``).

        Examples
        --------
        >>> from boresight.frames import Epoch
        >>> Epoch.from_iso("2026-03-20T00:00:00").iso(0)
        '2026-03-20T00:00:00Z'
        """
        if not isinstance(precision, int | np.integer) or not 0 <= precision <= 9:
            raise InputError(f"Epoch.iso: precision must be an integer 0-9, got {precision!r}")
        # d2dtf treats every scale other than "UTC" as uniform (86400 s days)
        y, mo, d, hmsf = erfa.d2dtf(
            self.scale if self.scale == "UTC" else "TT", precision, self.jd1, self.jd2
        )
        h, mi, s, f = (int(x) for x in hmsf)
        frac = f".{f:0{precision}d}" if precision > 0 else ""
        zone = "Z" if self.scale == "UTC" else ""
        return f"{int(y):04d}-{int(mo):02d}-{int(d):02d}T{h:02d}:{mi:02d}:{s:02d}{frac}{zone}"

    def __repr__(self):
        return f"Epoch({self.iso(9)!r}, scale={self.scale!r})"

    def to(self, scale, *, dut1_s=0.0):
        """The same instant in another scale (``dut1_s`` = UT1 − UTC [s], needed for UT1).

        Examples
        --------
        >>> from boresight.frames import Epoch
        >>> Epoch.from_iso("2026-03-20T00:00:00", "UTC").to("TAI").iso(3)  # TAI − UTC = 37 s
        '2026-03-20T00:00:37.000'
        """
        scale = _check_scale(scale)
        jd1, jd2 = _convert(self.jd1, self.jd2, self.scale, scale, float(dut1_s))
        return Epoch(float(jd1), float(jd2), scale)

    def jd(self, t_s=0.0, scale=None, *, dut1_s=0.0):
        """Two-part JD ``(jd1, jd2)`` arrays of the instants ``t_s`` SI seconds after this epoch.

        Parameters
        ----------
        t_s : array_like, shape (...)
            Elapsed SI seconds since the epoch (TT rate; a UTC leap second counts as one second).
        scale : str, optional
            Scale of the returned dates (default: the epoch's own).
        dut1_s : float
            UT1 − UTC [s], used only where UT1 is the source or target scale.

        Returns
        -------
        jd1, jd2 : ndarray, shape (...)
            Two-part Julian dates [day]. The offsets are added in TT; ``jd1`` stays the epoch's large
            part, so the resolution is that of ``jd2`` (~1e-11 day ≈ 1 µs near 0.5 day).
            UTC dates are ERFA quasi-JDs (a leap-second day is 86401 s long).

        Examples
        --------
        >>> from boresight.frames import Epoch
        >>> jd1, jd2 = Epoch.from_iso("2026-03-20T00:00:00", "TT").jd(43200.0)
        >>> print(f"{jd1 + jd2:.6f}")
        2461120.000000
        """
        scale = self.scale if scale is None else _check_scale(scale)
        t = np.asarray(t_s, dtype=np.float64)
        if not np.all(np.isfinite(t)):
            raise InputError("Epoch.jd: sample times must be finite")
        tt1, tt2 = _convert(self.jd1, self.jd2, self.scale, "TT", float(dut1_s))
        jd1 = np.full(t.shape, tt1)
        jd2 = tt2 + t / SECONDS_PER_DAY
        if scale == "TT":
            return jd1, jd2
        return _convert(jd1, jd2, "TT", scale, float(dut1_s))

    def seconds_until(self, other, *, dut1_s=0.0):
        """Elapsed SI seconds from this epoch to ``other`` (any scale, compared in TT).

        ``dut1_s`` (UT1 − UTC [s]) is used only where one of the two epochs is in UT1.

        Examples
        --------
        >>> from boresight.frames import Epoch
        >>> a = Epoch.from_iso("2016-12-31T23:59:59", "UTC")
        >>> b = Epoch.from_iso("2017-01-01T00:00:00", "UTC")
        >>> print(f"{a.seconds_until(b):.6f}")  # across the leap second
        2.000000
        """
        if not isinstance(other, Epoch):
            raise InputError(f"seconds_until expects an Epoch, got {type(other).__name__}")
        a = self.to("TT", dut1_s=dut1_s)
        b = other.to("TT", dut1_s=dut1_s)
        return ((b.jd1 - a.jd1) + (b.jd2 - a.jd2)) * SECONDS_PER_DAY

    def __add__(self, seconds):
        """The epoch ``seconds`` SI seconds later, in the same scale (UT1 epochs: dut1 = 0)."""
        if isinstance(seconds, Epoch) or np.ndim(seconds) != 0:
            return NotImplemented
        jd1, jd2 = self.jd(float(seconds))
        return Epoch(float(jd1), float(jd2), self.scale)

    def __sub__(self, other):
        """``epoch - epoch`` → elapsed SI seconds [s]; ``epoch - seconds`` → an earlier epoch."""
        if isinstance(other, Epoch):
            return other.seconds_until(self)
        if np.ndim(other) != 0:
            return NotImplemented
        return self + (-float(other))


def _check_leap_second(text, scale, y, mo, d, h, mi, sec):
    """Accept ``sec`` ≥ 60 only for the inserted UTC second 23:59:60.x of a leap-second day."""
    if scale != "UTC":
        raise InputError(f"invalid date-time {text!r}: seconds >= 60 exist only in UTC (leap seconds)")
    if (h, mi) != (23, 59) or sec >= 61.0:
        raise InputError(
            f"invalid date-time {text!r}: a leap second can only be 23:59:60.x, got {h:02d}:{mi:02d}:{sec}"
        )
    step = erfa.dat(*_next_date(y, mo, d), 0.0) - erfa.dat(y, mo, d, 0.0)
    if step < 0.5:
        raise InputError(f"invalid date-time {text!r}: {y:04d}-{mo:02d}-{d:02d} has no leap second (UTC)")


def _next_date(y, mo, d):
    jd1, jd2 = erfa.cal2jd(y, mo, d)
    y2, mo2, d2, _ = erfa.jd2cal(jd1, jd2 + 1.0)
    return int(y2), int(mo2), int(d2)


def elapsed_times(epoch, t_s):
    """Check that ``epoch`` is an :class:`Epoch` and return ``t_s`` [s] as finite float64 times.

    Examples
    --------
    >>> from boresight.frames import Epoch
    >>> from boresight.frames.time import elapsed_times
    >>> epoch = Epoch.from_iso("2026-03-20T00:00:00")
    >>> elapsed_times(epoch, [0.0, 0.5, 1.0])
    array([0. , 0.5, 1. ])
    """
    if not isinstance(epoch, Epoch):
        raise InputError(f"expected epoch to be a boresight Epoch, got {type(epoch).__name__}")
    t = as_float64(t_s, "t_s")
    check_finite(t, "t_s", components=0)
    return t
