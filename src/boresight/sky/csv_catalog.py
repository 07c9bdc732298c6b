"""User star catalogs in CSV: :func:`load_csv` and :func:`write_csv` (format version 1).

A small, self-describing text format for catalogs that are not bundled (a mission's own star list,
a test field): a ``# key: value`` header naming the frame and the epoch, then one star a line with
unit-suffixed columns; the full format is in :func:`load_csv`. FK5 (J2000) input is converted to
ICRS with erfa ``fk52h`` (with proper motion) or ``fk5hz`` (without). Any defect raises
:class:`~boresight.errors.ParseError` naming file, line and field. The bundled Gaia DR3 and
Hipparcos catalogs are loaded by :mod:`boresight.sky.loaders`.
"""

import pathlib
import warnings

import numpy as np

from .._lexing import read_text
from ..constants import DEG, MAS
from ..errors import InputError, ParseError
from .catalog import Catalog, radec_from_unit, unit_from_radec

__all__ = ["CATALOG_REJECTION_REASONS", "MAX_CATALOG_BYTES", "load_csv", "write_csv"]

MAX_CATALOG_BYTES = 1 << 30
"""Largest catalog CSV read [bytes] (~10 M stars)."""

_CSV_REQUIRED = ("id", "ra_deg", "dec_deg", "mag")
_CSV_OPTIONAL = ("pm_ra_cosdec_mas_yr", "pm_dec_mas_yr", "parallax_mas", "rv_km_s")
_CSV_KEYS = ("boresight-catalog", "frame", "epoch_jyear", "mag_band", "name")


def _csv_header(path, lines):
    meta, body_start = {}, None
    for i, line in enumerate(lines):
        text = line.strip()
        if not text:
            continue
        if not text.startswith("#"):
            body_start = i
            break
        body = text[1:].strip()
        if not body:
            continue
        key, sep, value = body.partition(":")
        key, value = key.strip().lower(), value.strip()
        if not sep or key not in _CSV_KEYS:
            raise ParseError(
                f"unknown header line; expected '# key: value' with key in {_CSV_KEYS}",
                path=path,
                line=i + 1,
                text=line,
            )
        meta[key] = (value, i + 1, line)
    for key in ("boresight-catalog", "frame", "epoch_jyear"):
        if key not in meta:
            raise ParseError(f"missing header line '# {key}: ...'", path=path, line=1)

    def bad(key, problem):
        _, line, text = meta[key]
        return ParseError(problem, path=path, line=line, field=key, text=text)

    if meta["boresight-catalog"][0] != "1":
        raise bad("boresight-catalog", "unsupported format version (expected 1)")
    frame = meta["frame"][0].upper()
    if frame not in ("ICRS", "FK5"):
        raise bad("frame", "frame must be ICRS or FK5")
    try:
        epoch = float(meta["epoch_jyear"][0])
        if not np.isfinite(epoch):
            raise ValueError
    except ValueError:
        raise bad("epoch_jyear", "epoch_jyear must be a finite number (Julian year, e.g. 2016.0)") from None
    if frame == "FK5" and epoch != 2000.0:
        raise bad(
            "epoch_jyear", "FK5 input must be at epoch 2000.0 (equinox and epoch J2000); propagate it first"
        )
    if body_start is None:
        raise ParseError("no column header line after the '#' header", path=path, line=len(lines))
    info = {k: v[0] for k, v in meta.items()}
    return frame, epoch, info, body_start


def load_csv(path, *, strict=True, rejected=None):
    """Load a user catalog from CSV.

    Format (UTF-8, optional BOM, LF or CRLF)::

        # boresight-catalog: 1
        # frame: ICRS              (or FK5: equinox and epoch J2000, converted with erfa fk52h/fk5hz)
        # epoch_jyear: 2016.0      (Julian year, TDB, of positions and proper motions)
        # mag_band: V              (optional)
        # name: my catalog         (optional)
        id,ra_deg,dec_deg,mag,pm_ra_cosdec_mas_yr,pm_dec_mas_yr,parallax_mas,rv_km_s
        1,10.684708,41.268750,3.44,-9.4,4.1,12.5,

    ``id, ra_deg, dec_deg, mag`` are required, the others optional (any order). An empty optional
    cell means unknown (proper motion and parallax NaN, radial velocity 0); μα* includes cos δ.
    Integer ids stay integers, otherwise strings. Any defect (unknown column or header key, wrong
    field count, non-numeric or non-finite value, RA outside [0, 360), |Dec| > 90, one pm component
    without the other, duplicate id) raises :class:`ParseError` with file, line and field.

    With ``strict=False`` and a dict ``rejected``, a record-level defect (wrong field count, empty id,
    a non-finite or out-of-range value, one proper-motion component alone:
    :data:`CATALOG_REJECTION_REASONS`) drops that star and counts it in ``rejected[reason]``; a
    file-level defect (header, columns, encoding, truncation, a duplicate id) still raises.

    Returns
    -------
    Catalog
        ICRS at the declared epoch.
    """
    path = pathlib.Path(path)
    text = read_text(path, MAX_CATALOG_BYTES)
    lines = text.splitlines()
    if text and not text.endswith("\n"):
        raise ParseError(
            "the last line has no line end: truncated file? (complete the record and end it with a newline)",
            path=path,
            line=len(lines),
            text=lines[-1][:80] if lines else "",
        )
    frame, epoch, info, start = _csv_header(path, lines)
    names = [c.strip() for c in lines[start].split(",")]
    for c in names:
        if c not in _CSV_REQUIRED + _CSV_OPTIONAL:
            raise ParseError(
                f"unknown column (known: {_CSV_REQUIRED + _CSV_OPTIONAL})",
                path=path,
                line=start + 1,
                field=c,
                text=lines[start],
            )
    for c in _CSV_REQUIRED:
        if c not in names:
            raise ParseError("missing required column", path=path, line=start + 1, field=c, text=lines[start])
    if len(set(names)) != len(names):
        raise ParseError("duplicate column", path=path, line=start + 1, text=lines[start])
    if ("pm_ra_cosdec_mas_yr" in names) != ("pm_dec_mas_yr" in names):
        raise ParseError(
            "give both proper-motion columns or neither", path=path, line=start + 1, text=lines[start]
        )
    cols = {c: [] for c in names}
    line_of = []
    for i in range(start + 1, len(lines)):
        line = lines[i]
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            values = _csv_record(path, names, i + 1, line)
        except _RecordDefect as defect:
            if strict or rejected is None:
                raise defect.error from None
            rejected[defect.reason] = rejected.get(defect.reason, 0) + 1
            continue
        for c, v in zip(names, values, strict=True):
            cols[c].append(v)
        line_of.append(i + 1)
    ids = _csv_ids(path, cols["id"], line_of)
    n = len(ids)
    get = {
        c: np.asarray(cols[c], dtype=np.float64) if c in cols else np.full(n, np.nan) for c in _CSV_OPTIONAL
    }
    ra, dec = (
        np.asarray(cols["ra_deg"], dtype=np.float64) * DEG,
        np.asarray(cols["dec_deg"], dtype=np.float64) * DEG,
    )
    pm_ra, pm_dec, px = get["pm_ra_cosdec_mas_yr"], get["pm_dec_mas_yr"], get["parallax_mas"]
    rv = np.nan_to_num(get["rv_km_s"], nan=0.0)
    if frame == "FK5":
        ra, dec, pm_ra, pm_dec = _fk5_to_icrs(ra, dec, pm_ra, pm_dec, px, rv)
    return Catalog(
        u_I=unit_from_radec(ra, dec).reshape(n, 3),
        mag=np.asarray(cols["mag"], dtype=np.float64),
        pm_ra_cosdec_mas_yr=pm_ra,
        pm_dec_mas_yr=pm_dec,
        parallax_mas=px,
        ids=ids,
        epoch_jyear=epoch,
        mag_band=info.get("mag_band", ""),
        name=info.get("name", path.name),
        pm_reason="" if np.all(np.isfinite(pm_ra)) else "no proper motion given in the CSV file",
        rv_km_s=rv,
    )


CATALOG_REJECTION_REASONS = ("bad_field_count", "empty_id", "non_finite", "out_of_range", "pm_incomplete")
"""Why :func:`load_csv` with ``strict=False`` rejects a record (the reasons of its accounting)."""


class _RecordDefect(Exception):
    def __init__(self, reason, error):
        super().__init__(str(error))
        self.reason, self.error = reason, error


def _csv_record(path, names, line_no, line):
    """One star's values in the order of ``names`` (id a string, the rest floats, NaN for an empty
    optional cell); a defect raises :class:`_RecordDefect` with its reason and the ParseError."""

    def defect(reason, problem, field=None):
        return _RecordDefect(reason, ParseError(problem, path=path, line=line_no, field=field, text=line))

    cells = [c.strip() for c in line.split(",")]
    if len(cells) != len(names):
        raise defect("bad_field_count", f"expected {len(names)} fields, got {len(cells)}")
    out = []
    for c, cell in zip(names, cells, strict=True):
        if c == "id":
            if not cell:
                raise defect("empty_id", "empty id", c)
            out.append(cell)
            continue
        if not cell and c in _CSV_OPTIONAL:
            out.append(np.nan)
            continue
        try:
            v = float(cell)
        except ValueError:
            v = np.nan
        if not np.isfinite(v) or len(cell) > 40:
            raise defect("non_finite", "expected a finite number", c)
        if (c == "ra_deg" and not 0.0 <= v < 360.0) or (c == "dec_deg" and abs(v) > 90.0):
            raise defect("out_of_range", "angle out of range (ra_deg in [0, 360), dec_deg in [-90, 90])", c)
        out.append(v)
    pm = {c: v for c, v in zip(names, out, strict=True) if c.startswith("pm_")}
    if pm and np.isnan(pm["pm_ra_cosdec_mas_yr"]) != np.isnan(pm["pm_dec_mas_yr"]):
        raise defect("pm_incomplete", "one proper-motion component without the other")
    return out


def _csv_ids(path, ids, line_of):
    try:
        out = np.array([int(s) for s in ids], dtype=np.int64)
    except (ValueError, OverflowError):
        out = np.array(ids, dtype=str)
    _, first, counts = np.unique(out, return_index=True, return_counts=True)
    if np.any(counts > 1):
        k = int(first[np.flatnonzero(counts > 1)[0]])
        dup = np.flatnonzero(out == out[k])
        raise ParseError(
            f"duplicate id {ids[k]!r} (also on line {line_of[dup[1]]})",
            path=path,
            line=line_of[k],
            field="id",
        )
    return out


def _fk5_to_icrs(ra, dec, pm_ra, pm_dec, px_mas, rv):
    import erfa

    known = np.isfinite(pm_ra)
    ra_h, dec_h = np.empty_like(ra), np.empty_like(dec)
    pa_h, pd_h = np.full_like(ra, np.nan), np.full_like(ra, np.nan)
    px = np.where(np.isfinite(px_mas) & (px_mas > 0.0), px_mas, 0.0) / 1000.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", erfa.ErfaWarning)  # distance overridden for px = 0 (distant)
        k = np.flatnonzero(known)
        r, d, dr, dd, _, _ = erfa.fk52h(
            ra[k], dec[k], pm_ra[k] * MAS / np.cos(dec[k]), pm_dec[k] * MAS, px[k], rv[k]
        )
        ra_h[k], dec_h[k] = r, d
        pa_h[k], pd_h[k] = dr * np.cos(d) / MAS, dd / MAS
        u = np.flatnonzero(~known)
        ra_h[u], dec_h[u] = erfa.fk5hz(ra[u], dec[u], 2451545.0, 0.0)
    return ra_h, dec_h, pa_h, pd_h


def write_csv(path, catalog, *, name=None):
    """Write ``catalog`` in the CSV format of :func:`load_csv` (ICRS, atomically); returns the path."""
    from .._atomic import write_text_atomic

    if len(catalog) and catalog.ids.dtype.kind in "US" and any("," in s for s in catalog.ids):
        raise InputError("string ids must not contain commas")
    ra, dec = radec_from_unit(catalog.u_I)
    out = [
        "# boresight-catalog: 1",
        "# frame: ICRS",
        f"# epoch_jyear: {catalog.epoch_jyear!r}",
        f"# mag_band: {catalog.mag_band}",
        f"# name: {name or catalog.name}",
        "id,ra_deg,dec_deg,mag," + ",".join(_CSV_OPTIONAL),
    ]

    def fmt(x):
        return "" if not np.isfinite(x) else repr(float(x))

    for i in range(len(catalog)):
        cells = [
            str(catalog.ids[i]),
            repr(float(ra[i] / DEG)),
            repr(float(dec[i] / DEG)),
            repr(float(catalog.mag[i])),
        ]
        cells += [
            fmt(catalog.pm_ra_cosdec_mas_yr[i]),
            fmt(catalog.pm_dec_mas_yr[i]),
            fmt(catalog.parallax_mas[i]),
        ]
        cells.append(repr(float(catalog.rv_km_s[i])))
        out.append(",".join(cells))
    return write_text_atomic(path, "\n".join(out) + "\n")
