"""IERS Earth orientation files: finals2000A and EOP 14/20 C04, read into an :class:`EarthOrientation`.

Both readers return a :class:`boresight.frames.eop.EarthOrientation` (daily UT1 − UTC and polar
motion, interpolated at UTC instants, an error outside the tabulated days). The formats
([IERS-EOP]) are described, with their sources, in ``docs/formats.md`` (section "Earth orientation
files").

* :func:`read_finals2000a`: the IERS Rapid Service / Prediction Centre file ``finals2000A.all``
  (also ``.data``, ``.daily``): fixed columns, Bulletin A values with an ``I`` (IERS) or ``P``
  (prediction) flag, and Bulletin B values where the final solution exists. By default Bulletin B
  is used where given and Bulletin A elsewhere (what astropy's ``IERS_A`` does); ``bulletin="A"``
  takes Bulletin A throughout. Predicted rows are kept and flagged (``EarthOrientation.predicted``).
  Trailing rows with a date but no values (the file's future days) are skipped and counted.
* :func:`read_eop_c04`: the IERS EOP Product Centre combined series, EOP 14 C04 (text header,
  16 columns a row) or EOP 20 C04 (``#`` header, 21 columns a row, with an hour column); the
  version is recognised from the header line ``EOP (IERS) 14 C04`` / ``EOP (IERS) 20 C04``. C04 has
  no predictions.

The celestial pole offsets dX, dY (≤ 0.5 mas) are not read: :mod:`boresight.frames.earth` uses the
IAU 2006/2000A model without them. Strict reading: ASCII text, a size cap,
plain decimal numbers within physical bounds, the MJD of every row consistent with its calendar
date, strictly increasing days; any defect is one :class:`~boresight.errors.ParseError` naming
file, line, field and text.
"""

import calendar
import pathlib
import re
from dataclasses import dataclass

import erfa
import numpy as np

from .._lexing import ascii_lines, check_increasing, parse_number, read_file_bytes
from ..errors import InputError, ParseError
from ..frames.eop import METHODS, EarthOrientation

__all__ = ["MAX_EOP_BYTES", "EopReadInfo", "read_eop_c04", "read_finals2000a"]

MAX_EOP_BYTES = 64 << 20
"""Largest EOP file accepted [bytes] (finals2000A.all is ~4 MB, the C04 series ~5 MB)."""
_MAX_PM_ARCSEC = 2.0
_MAX_DUT1_S = 1.0
_INT = re.compile(r"^[+-]?\d{1,7}$")


@dataclass(frozen=True)
class EopReadInfo:
    """What a reader found: kept as ``EarthOrientation``-side metadata for reports.

    Attributes
    ----------
    product : str
        ``"finals2000A"``, ``"EOP 14 C04"`` or ``"EOP 20 C04"``.
    n_rows, n_used : int
        Data rows in the file and rows with values.
    n_no_values : int
        Trailing rows without values (finals2000A future days).
    n_predicted : int
        Rows whose used values are predictions.
    n_bulletin_b : int
        Rows whose values come from Bulletin B (finals2000A).
    """

    product: str
    n_rows: int
    n_used: int
    n_no_values: int = 0
    n_predicted: int = 0
    n_bulletin_b: int = 0


def _lines(path):
    data = read_file_bytes(path, MAX_EOP_BYTES)  # the cap checked before reading
    if len(data) > MAX_EOP_BYTES:
        raise ParseError(f"file is larger than {MAX_EOP_BYTES} bytes (not an IERS EOP file?)", path=path)
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    out = ascii_lines(path, data, 400)
    if not any(s.strip() for s in out):
        raise ParseError("empty file (expected IERS EOP rows)", path=path)
    return out


def _int(tok, *, path, line, field, text, lo, hi):
    tok = tok.strip()
    if not _INT.match(tok) or not lo <= int(tok) <= hi:
        raise ParseError(
            f"expected an integer in [{lo}, {hi}], got {tok!r}", path=path, line=line, field=field, text=text
        )
    return int(tok)


def _check_mjd(y, m, d, mjd, *, path, line, text):
    # checked here: erfa.cal2jd on a scalar bad date raises TypeError instead of ErfaError
    if not (1 <= m <= 12 and 1 <= d <= calendar.monthrange(y, m)[1]):
        raise ParseError(f"invalid calendar date {y:04d}-{m:02d}-{d:02d}", path=path, line=line, text=text)
    j1, j2 = erfa.cal2jd(y, m, d)
    expected = float(j1 - 2400000.5 + j2)
    if abs(mjd - expected) > 1e-6:
        raise ParseError(
            f"MJD {mjd!r} does not match the date {y:04d}-{m:02d}-{d:02d} (MJD {expected:.0f})",
            path=path,
            line=line,
            field="MJD",
            text=text,
        )


def _build(path, mjd, dut1, xp, yp, pred, line_no, method, bulletin, product, info):
    if len(mjd) < 2:
        raise ParseError(f"fewer than 2 rows with values ({len(mjd)}): no series to interpolate", path=path)
    mjd = np.asarray(mjd, dtype=np.float64)
    check_increasing(mjd, line_no, path, what="MJD")
    try:
        eo = EarthOrientation(
            mjd_utc=mjd,
            dut1_s=dut1,
            xp_arcsec=xp,
            yp_arcsec=yp,
            predicted=pred,
            method=method,
            source=f"{pathlib.Path(path).name} ({product})",
            bulletin=bulletin,
        )
    except InputError as exc:
        raise ParseError(str(exc), path=path) from None
    return eo, info


def _check_method(method):
    if method not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {method!r}")


# ------------------------------------------------------------------------------------ finals2000A
# (name, start, stop) of the columns read, 0-based slices of the 1-based bytes in docs/formats.md
_F_YEAR, _F_MONTH, _F_DAY, _F_MJD = (0, 2), (2, 4), (4, 6), (7, 15)
_F_PM_FLAG, _F_X_A, _F_Y_A = 16, (18, 27), (37, 46)
_F_UT_FLAG, _F_UT1_A = 57, (58, 68)
_F_X_B, _F_Y_B, _F_UT1_B = (134, 144), (144, 154), (154, 165)


def _cell(ln, cols):
    return ln[cols[0] : cols[1]].strip()


def read_finals2000a(path, *, bulletin="B", method="lagrange", with_info=False):
    """Read an IERS ``finals2000A`` file (``.all``, ``.data`` or ``.daily``).

    Parameters
    ----------
    path : path-like
        The file.
    bulletin : {"B", "A"}
        ``"B"`` (default): Bulletin B values where the row has them, Bulletin A elsewhere (as
        astropy's ``IERS_A``). ``"A"``: Bulletin A everywhere.
    method : {"lagrange", "linear"}
        Interpolation of the returned series (:mod:`boresight.frames.eop`).
    with_info : bool
        Also return an :class:`EopReadInfo` with the row counts.

    Returns
    -------
    EarthOrientation
        UT1 − UTC [s] and x_p, y_p [arcsec] at 0h UTC of each day with values; ``predicted`` True
        where the Bulletin A value used is flagged ``P``. With ``with_info``, ``(eo, info)``.

    Raises
    ------
    ParseError
        Malformed rows (file, line, field, text), rows with values after rows without, an MJD
        inconsistent with its date, days not strictly increasing.
    """
    if bulletin not in ("A", "B"):
        raise InputError(f"bulletin must be 'A' or 'B', got {bulletin!r}")
    _check_method(method)
    lines = _lines(path)
    mjd, dut1, xp, yp, pred, used_lines = [], [], [], [], [], []
    n_rows = n_empty = n_b = 0
    first_empty = None
    for k, ln in enumerate(lines, start=1):
        if not ln.strip():
            raise ParseError("blank line (finals2000A has one row per day)", path=path, line=k)
        n_rows += 1
        kw = {"path": path, "line": k, "text": ln}
        if len(ln.rstrip()) < 15:
            raise ParseError("row shorter than its date and MJD columns (1-15)", **kw)
        yy = _int(ln[0:2], field="year", lo=0, hi=99, **kw)
        mo = _int(ln[2:4], field="month", lo=1, hi=12, **kw)
        dd = _int(ln[4:6], field="day", lo=1, hi=31, **kw)
        m = parse_number(_cell(ln, _F_MJD), field="MJD", bound=1e6, **kw)
        year = yy + (1900 if m <= 51543 else 2000)
        _check_mjd(year, mo, dd, m, **kw)
        a_cells = (_cell(ln, _F_X_A), _cell(ln, _F_Y_A), _cell(ln, _F_UT1_A))
        if not any(a_cells):
            n_empty += 1
            first_empty = first_empty or k
            continue
        if first_empty is not None:
            raise ParseError(
                f"row with values after a row without (line {first_empty}); the file is not one series",
                **kw,
            )
        if not all(a_cells):
            missing = ("PM-x A", "PM-y A", "UT1-UTC A")[a_cells.index("")]
            raise ParseError(
                "Bulletin A polar motion and UT1-UTC must be given together", field=missing, **kw
            )
        flags = (ln[_F_PM_FLAG : _F_PM_FLAG + 1], ln[_F_UT_FLAG : _F_UT_FLAG + 1])
        for name, fl in zip(("PM flag", "UT1 flag"), flags, strict=True):
            if fl not in ("I", "P"):
                raise ParseError(
                    f"expected flag 'I' (IERS) or 'P' (prediction), got {fl!r}", field=name, **kw
                )
        vals = {}
        for name, cols, bound in (
            ("PM-x A", _F_X_A, _MAX_PM_ARCSEC),
            ("PM-y A", _F_Y_A, _MAX_PM_ARCSEC),
            ("UT1-UTC A", _F_UT1_A, _MAX_DUT1_S),
        ):
            vals[name] = parse_number(_cell(ln, cols), field=name, bound=bound, **kw)
        b_cells = (_cell(ln, _F_X_B), _cell(ln, _F_Y_B), _cell(ln, _F_UT1_B))
        use_b = bulletin == "B" and all(b_cells)
        if bulletin == "B" and any(b_cells) and not all(b_cells):
            missing = ("PM-x B", "PM-y B", "UT1-UTC B")[b_cells.index("")]
            raise ParseError(
                "Bulletin B polar motion and UT1-UTC must be given together", field=missing, **kw
            )
        if use_b:
            n_b += 1
            x = parse_number(b_cells[0], field="PM-x B", bound=_MAX_PM_ARCSEC, **kw)
            y = parse_number(b_cells[1], field="PM-y B", bound=_MAX_PM_ARCSEC, **kw)
            u = parse_number(b_cells[2], field="UT1-UTC B", bound=_MAX_DUT1_S, **kw)
            p = False
        else:
            x, y, u = vals["PM-x A"], vals["PM-y A"], vals["UT1-UTC A"]
            p = "P" in flags
        mjd.append(m)
        xp.append(x)
        yp.append(y)
        dut1.append(u)
        pred.append(p)
        used_lines.append(k)
    label = "Bulletin B where given, else Bulletin A" if bulletin == "B" else "Bulletin A"
    info = EopReadInfo("finals2000A", n_rows, len(mjd), n_empty, int(sum(pred)), n_b)
    eo, info = _build(path, mjd, dut1, xp, yp, pred, used_lines, method, label, "IERS finals2000A", info)
    return (eo, info) if with_info else eo


# ------------------------------------------------------------------------------------------- C04
_C04 = {
    "14": {"tokens": 16, "hour": False, "x": 4, "y": 5, "ut1": 6, "mjd": 3},
    "20": {"tokens": 21, "hour": True, "x": 5, "y": 6, "ut1": 7, "mjd": 4},
}
_C04_MARK = re.compile(r"EOP \(IERS\) (14|20) C04")


def read_eop_c04(path, *, method="lagrange", with_info=False):
    """Read an IERS EOP 14 C04 or EOP 20 C04 series (one file, daily at 0h UTC).

    Parameters
    ----------
    path : path-like
        The file (e.g. ``eopc04.1962-now`` or ``EOP_14_C04_IAU2000A_one_file_1962-now.txt``).
    method : {"lagrange", "linear"}
        Interpolation of the returned series.
    with_info : bool
        Also return an :class:`EopReadInfo`.

    Returns
    -------
    EarthOrientation
        UT1 − UTC [s], x_p, y_p [arcsec]; nothing is predicted in C04.

    Raises
    ------
    ParseError
        No ``EOP (IERS) 14 C04`` / ``20 C04`` line in the header, a row with the wrong number of
        fields, a non-numeric or out-of-range value, an MJD inconsistent with its date, an hour
        other than 0 (20 C04), days not strictly increasing.
    """
    _check_method(method)
    lines = _lines(path)
    version, start = None, None
    for k, ln in enumerate(lines):
        s = ln.strip()
        if s[:1].isdigit():
            start = k
            break
        hit = _C04_MARK.search(ln)
        if hit and version is None:
            version = hit.group(1)
    if version is None:
        raise ParseError(
            "no 'EOP (IERS) 14 C04' or 'EOP (IERS) 20 C04' line in the header: not an IERS C04 series",
            path=path,
            line=1,
        )
    if start is None:
        raise ParseError("no data rows after the header", path=path, line=len(lines))
    spec = _C04[version]
    mjd, dut1, xp, yp, used_lines = [], [], [], [], []
    for k in range(start, len(lines)):
        ln = lines[k]
        kw = {"path": path, "line": k + 1, "text": ln}
        tok = ln.split()
        if len(tok) != spec["tokens"]:
            raise ParseError(f"expected {spec['tokens']} fields (EOP {version} C04), got {len(tok)}", **kw)
        y = _int(tok[0], field="year", lo=1960, hi=2200, **kw)
        mo = _int(tok[1], field="month", lo=1, hi=12, **kw)
        d = _int(tok[2], field="day", lo=1, hi=31, **kw)
        if spec["hour"]:
            _int(tok[3], field="hour", lo=0, hi=0, **kw)
        m = parse_number(tok[spec["mjd"]], field="MJD", bound=1e6, **kw)
        _check_mjd(y, mo, d, m, **kw)
        for j in range(spec["mjd"] + 1, spec["tokens"]):
            parse_number(tok[j], field=f"column {j + 1}", bound=1e3, **kw)
        xp.append(parse_number(tok[spec["x"]], field="x", bound=_MAX_PM_ARCSEC, **kw))
        yp.append(parse_number(tok[spec["y"]], field="y", bound=_MAX_PM_ARCSEC, **kw))
        dut1.append(parse_number(tok[spec["ut1"]], field="UT1-UTC", bound=_MAX_DUT1_S, **kw))
        mjd.append(m)
        used_lines.append(k + 1)
    product = f"EOP {version} C04"
    info = EopReadInfo(product, len(mjd), len(mjd))
    eo, info = _build(
        path,
        mjd,
        dut1,
        xp,
        yp,
        None,
        used_lines,
        method,
        f"IERS {product} (combined, final)",
        f"IERS {product}",
        info,
    )
    return (eo, info) if with_info else eo
