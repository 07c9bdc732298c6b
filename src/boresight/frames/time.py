"""Time scales and epochs (STYLE section 5), through pyerfa (IAU SOFA), leap seconds included.

An :class:`Epoch` is a two-part Julian date with a named scale. Sample times are float64 seconds
*of elapsed SI time* (TAI ≡ TT rate) since an epoch: ``epoch.jd(t_s, "TT")`` adds them in TT, so a
leap second inside a UTC interval is counted correctly and ``epoch.jd(t_s, "UTC")`` shows it.

Scales: UTC, TAI, TT, TDB, UT1. UT1 needs ``dut1_s = UT1 − UTC`` (|dut1| < 0.9 s, from IERS
Bulletin A); its documented default 0 costs up to 0.9 s of Earth rotation, i.e. up to ~13.5" of
Earth-fixed position — pass the real value for Earth-observation work. TDB uses the geocentric
``erfa.dtdb`` series (the topocentric terms, ≤ 2 µs, are ignored: ≤ 0.03 mas of scan motion).
"""

import re
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["SCALES", "SECONDS_PER_DAY", "Epoch"]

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


def _erfa():
    import erfa  # pyerfa is imported on first use only: `import boresight` stays cheap

    return erfa


def _convert(jd1, jd2, src, dst, dut1_s):
    """Two-part JD from scale ``src`` to scale ``dst`` via the UTC-TAI-TT hub."""
    erfa = _erfa()
    if src == dst:
        return jd1, jd2
    # up the chain to TT
    if src == "UT1":
        jd1, jd2 = erfa.ut1utc(jd1, jd2, dut1_s)
        src = "UTC"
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
    jd1, jd2 = erfa.taiutc(jd1, jd2)
    if dst == "UTC":
        return jd1, jd2
    return erfa.utcut1(jd1, jd2, dut1_s)


def _dtdb(jd1, jd2):
    """TDB − TT [s] at the geocentre (TT used as argument: the difference is negligible)."""
    return _erfa().dtdb(jd1, jd2, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Epoch:
    """A two-part Julian date ``jd1 + jd2`` in a named time scale.

    Parameters
    ----------
    jd1, jd2 : float
        The two parts [day]; by convention ``jd1`` holds the integer-and-a-half part.
    scale : str
        One of ``SCALES``.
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

        A trailing ``Z`` requires ``scale="UTC"``. A leap second (``23:59:60``) is accepted in UTC on
        the days that have one.
        """
        scale = _check_scale(scale)
        m = _ISO.match(str(text))
        if m is None:
            raise InputError(f"malformed ISO-8601 date-time {text!r}; expected e.g. '2026-03-20T00:00:00Z'")
        if m["z"] and scale != "UTC":
            raise InputError(f"date-time {text!r} ends in 'Z' (UTC) but scale {scale!r} was given")
        erfa = _erfa()
        y, mo, d = int(m["y"]), int(m["mo"]), int(m["d"])
        h = int(m["h"] or 0)
        mi = int(m["mi"] or 0)
        sec = float(m["s"] or 0.0)
        erfa_scale = "UTC" if scale == "UTC" else scale  # dtf2d treats non-UTC scales uniformly
        try:
            with warnings.catch_warnings():
                # an invalid leap second only warns in ERFA; it is checked below and raised
                warnings.simplefilter("ignore", erfa.ErfaWarning)
                jd1, jd2 = erfa.dtf2d(erfa_scale, y, mo, d, h, mi, sec)
        except (erfa.ErfaError, ValueError) as exc:
            raise InputError(f"invalid date-time {text!r}: {exc}") from None
        if sec >= 60.0 and scale == "UTC":
            # dtf2d accepts 60.x only on leap-second days; check that the minute really is one
            next_day = erfa.dat(y, mo, d, 0.999999)
            if erfa.dat(*_next_date(y, mo, d), 0.0) - next_day < 0.5:
                raise InputError(f"invalid date-time {text!r}: {y:04d}-{mo:02d}-{d:02d} has no leap second")
        elif sec >= 60.0:
            raise InputError(f"invalid date-time {text!r}: seconds ≥ 60 only exist in UTC leap seconds")
        return cls(float(jd1), float(jd2), scale)

    def iso(self, precision=6):
        """ISO-8601 text of this epoch in its own scale (``Z`` suffix for UTC)."""
        erfa = _erfa()
        y, mo, d, hmsf = erfa.d2dtf(self.scale if self.scale == "UTC" else "TT", precision, self.jd1, self.jd2)
        h, mi, s, f = (int(x) for x in hmsf)
        frac = f".{f:0{precision}d}" if precision > 0 else ""
        return f"{int(y):04d}-{int(mo):02d}-{int(d):02d}T{h:02d}:{mi:02d}:{s:02d}{frac}" + (
            "Z" if self.scale == "UTC" else ""
        )

    def to(self, scale, *, dut1_s=0.0):
        """The same instant in another scale (``dut1_s`` = UT1 − UTC [s], needed for UT1)."""
        scale = _check_scale(scale)
        jd1, jd2 = _convert(self.jd1, self.jd2, self.scale, scale, float(dut1_s))
        return Epoch(float(jd1), float(jd2), scale)

    def jd(self, t_s=0.0, scale=None, *, dut1_s=0.0):
        """Two-part JD ``(jd1, jd2)`` arrays of the instants ``t_s`` SI seconds after this epoch.

        The offsets are added in TT (uniform SI seconds), then converted to ``scale`` (default: the
        epoch's own). ``jd1`` stays the epoch's integer part so that the µs resolution is kept.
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

    def seconds_until(self, other):
        """Elapsed SI seconds from this epoch to ``other`` (any scale, via TT)."""
        a1, a2 = self.to("TT").jd1, self.to("TT").jd2
        b = other.to("TT")
        return ((b.jd1 - a1) + (b.jd2 - a2)) * SECONDS_PER_DAY

    def __add__(self, seconds):
        """The epoch ``seconds`` SI seconds later, in the same scale."""
        jd1, jd2 = self.jd(float(seconds))
        return Epoch(float(jd1), float(jd2), self.scale)


def _next_date(y, mo, d):
    erfa = _erfa()
    jd1, jd2 = erfa.cal2jd(y, mo, d)
    y2, mo2, d2, _ = erfa.jd2cal(jd1, jd2 + 1.0)
    return int(y2), int(mo2), int(d2)
