"""The Earth-observation files of a run directory: ``ground_points.csv`` and ``ground_transits.csv``.

Formats in ``docs/formats.md`` (the header style of the telemetry files, :mod:`boresight.io.telemetry`):

* ``ground_points.csv`` (format ``boresight-ground-points-csv`` 1): the surveyed polygon reference
  points, ``id,height_m,lat_deg,lon_deg`` (WGS84; also the format of a scenario's
  ``[polygon] points_csv``, read here for :func:`boresight.jobs.simulate.simulate_to_dir`), header
  keys ``format``, ``format_version``, ``datum``, ``position_sigma_m`` (1σ per axis of the survey),
  ``records``.
* ``ground_transits.csv`` (format ``boresight-ground-transits-csv`` 1): the TDI registrations of the
  points, ``t_s,chip,column_px,drift_px,point_id``, header keys ``format``, ``format_version``,
  ``time_scale``, ``epoch``, ``frames``, ``centroid_sigma_arcsec``, ``drift_sigma_px``,
  ``line_period_s``, ``records``, optional ``pass_start_s``, ``pass_duration_s`` (the programmed
  interval), ``chip_columns``, ``tdi_stages``.

The writers use ``repr`` for every number (byte-identical reruns) and write atomically. The readers
(:func:`read_ground_points`, :func:`read_ground_transits`) refuse any defect with one
:class:`~boresight.errors.ParseError` naming file, line, field and text (text rules:
:mod:`boresight._lexing`; header, record and ordering rules shared with the telemetry readers:
:mod:`boresight.io._telemetry_common`). Point ids are non-negative integers of at most 9 digits,
unique in the points file; a transit's ``point_id`` must be one of them and appears at most once.
"""

import pathlib
import re
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from .._atomic import write_text_atomic
from .._lexing import NUM, check_columns, parse_header, parse_records, read_text_lines
from ..constants import ARCSEC, DEG
from ..errors import InputError, ParseError
from ..frames.time import Epoch
from ._telemetry_common import (
    StreamAccounting,
    check_records,
    check_time_range,
    common_header,
    first_index,
    frozen_array,
    order_and_dupes,
    record_error,
)
from .telemetry import TELEMETRY_VERSION, format_header

__all__ = [
    "GROUND_POINTS_COLUMNS",
    "GROUND_POINTS_FORMAT",
    "GROUND_TRANSITS_COLUMNS",
    "GROUND_TRANSITS_FORMAT",
    "GroundPointsData",
    "GroundTransitsData",
    "read_ground_points",
    "read_ground_transits",
    "write_ground_points_csv",
    "write_ground_transits_csv",
]

GROUND_POINTS_FORMAT = "boresight-ground-points-csv"
GROUND_TRANSITS_FORMAT = "boresight-ground-transits-csv"
GROUND_POINTS_COLUMNS = ("id", "height_m", "lat_deg", "lon_deg")
GROUND_TRANSITS_COLUMNS = ("t_s", "chip", "column_px", "drift_px", "point_id")
DATUM = "WGS84 geodetic (height above the ellipsoid); frame ITRS"
TRANSITS_FRAMES = "V = CCD frame (v1 = -s1; column_px along v2 within its chip, TDI transfer along +v3)"
_POINT_KEYS = ("format", "format_version", "datum", "position_sigma_m", "records")
_TRANSIT_KEYS = (
    "format",
    "format_version",
    "time_scale",
    "epoch",
    "frames",
    "centroid_sigma_arcsec",
    "drift_sigma_px",
    "line_period_s",
    "pass_start_s",
    "pass_duration_s",
    "chip_columns",
    "tdi_stages",
    "records",
)
_TRANSIT_REQUIRED = (
    "format",
    "format_version",
    "time_scale",
    "epoch",
    "frames",
    "centroid_sigma_arcsec",
    "drift_sigma_px",
    "line_period_s",
    "records",
)
_NUM = re.compile(NUM)


def _r(x):
    return repr(float(x))


# ------------------------------------------------------------------------------------------- writers
def write_ground_points_csv(path, points, *, position_sigma_m):
    """Write :class:`~boresight.simulation.ground_points.ReferencePoints` as ``ground_points.csv``.

    Parameters
    ----------
    path : path-like
    points : ReferencePoints
        Surveyed coordinates (lat, lon [rad], height [m]).
    position_sigma_m : float
        1σ per axis [m] of the survey (header).

    Returns
    -------
    pathlib.Path
    """
    n = len(points)
    out = [
        f"# format: {GROUND_POINTS_FORMAT}",
        f"# format_version: {TELEMETRY_VERSION}",
        f"# datum: {DATUM}",
        f"# position_sigma_m: {_r(position_sigma_m)}",
        f"# records: {n}",
        ",".join(GROUND_POINTS_COLUMNS),
    ]
    for i, h, b, lo in zip(
        points.id.tolist(), points.height.tolist(), (points.lat / DEG).tolist(), (points.lon / DEG).tolist(),
        strict=True,
    ):  # fmt: skip
        out.append(f"{int(i)},{_r(h)},{_r(b)},{_r(lo)}")
    return write_text_atomic(path, "\n".join(out) + "\n")


def write_ground_transits_csv(
    path,
    epoch,
    registrations,
    *,
    centroid_sigma_arcsec,
    drift_sigma_px,
    line_period_s,
    pass_start_s=None,
    pass_duration_s=None,
    chip_columns=None,
    tdi_stages=None,
):
    """Write the measured part of :class:`~boresight.simulation.ground_points.GroundRegistrations`.

    Columns :data:`GROUND_TRANSITS_COLUMNS`, in the registrations' order (sorted by measured t_s);
    the truth is not written. Header values as in the module docstring.
    """
    r = registrations
    n = len(r)
    extra = [
        ("frames", TRANSITS_FRAMES),
        ("centroid_sigma_arcsec", _r(centroid_sigma_arcsec)),
        ("drift_sigma_px", _r(drift_sigma_px)),
        ("line_period_s", _r(line_period_s)),
    ]
    if pass_start_s is not None:
        extra.append(("pass_start_s", _r(pass_start_s)))
    if pass_duration_s is not None:
        extra.append(("pass_duration_s", _r(pass_duration_s)))
    if chip_columns is not None:
        extra.append(("chip_columns", ",".join(str(int(c)) for c in chip_columns)))
    if tdi_stages is not None:
        extra.append(("tdi_stages", str(int(tdi_stages))))
    extra.append(("records", str(n)))
    out = format_header(GROUND_TRANSITS_FORMAT, epoch, extra)
    out.append(",".join(GROUND_TRANSITS_COLUMNS))
    cols = (r.t_s.tolist(), r.chip.tolist(), r.column_px.tolist(), r.drift_px.tolist(), r.point_id.tolist())
    for t, c, col, d, pid in zip(*cols, strict=True):
        out.append(f"{_r(t)},{int(c)},{_r(col)},{_r(d)},{int(pid)}")
    return write_text_atomic(path, "\n".join(out) + "\n")


# ------------------------------------------------------------------------------------------- readers
def _header_float(header, key, lo, hi, *, required=True):
    if key not in header.values:
        if required:  # pragma: no cover (parse_header checks the mandatory keys)
            raise header.error(key, f"missing header line '# {key}: ...'")
        return None
    text = header.values[key]
    if not _NUM.fullmatch(text):
        raise header.error(key, f"expected a decimal number, got {text!r}")
    v = float(text)
    if not (np.isfinite(v) and lo <= v <= hi):
        raise header.error(key, f"value {text} out of range [{lo:g}, {hi:g}]")
    return v


@dataclass(frozen=True)
class GroundPointsData:
    """A validated ``ground_points.csv``.

    Attributes
    ----------
    path : str
    header, header_lines : Mapping
        Header values and their 1-based lines.
    position_sigma_m : float
        1σ per axis of the survey [m].
    points : ReferencePoints
        In file order.
    line : ndarray of int
        1-based line of each point.
    accounting : StreamAccounting
    """

    path: str
    header: MappingProxyType
    header_lines: MappingProxyType
    position_sigma_m: float
    points: object
    line: np.ndarray
    accounting: StreamAccounting


def read_ground_points(path):
    """Read and validate ``ground_points.csv`` (module docstring); a :class:`GroundPointsData`."""
    from ..simulation.ground_points import ReferencePoints

    path = pathlib.Path(path)
    lines = read_text_lines(path)
    header, k = parse_header(path, lines, _POINT_KEYS, _POINT_KEYS)
    header.require("format", (GROUND_POINTS_FORMAT,))
    header.require("format_version", (TELEMETRY_VERSION,))
    header.require("datum", (DATUM,))
    sigma = _header_float(header, "position_sigma_m", 0.0, 1e4)
    check_columns(path, k + 1, lines[k], GROUND_POINTS_COLUMNS)
    floats, ints, line_no = parse_records(path, lines, k + 1, GROUND_POINTS_COLUMNS, "ifff")
    check_records(header, line_no.size)
    h, lat, lon = floats.T
    ids = ints[:, 0]

    def check(mask, field, problem):
        if np.any(mask):
            raise record_error(path, line_no, None, first_index(mask), field, problem, lines)

    check(~((h > -1e4) & (h < 1e5)), "height_m", "height out of range (-1e4, 1e5) m")
    check(~((lat >= -90.0) & (lat <= 90.0)), "lat_deg", "latitude out of range [-90, 90] deg")
    check(~((lon >= -180.0) & (lon < 360.0)), "lon_deg", "longitude out of range [-180, 360) deg")
    order = np.argsort(ids, kind="stable")
    rep = np.zeros(ids.size, dtype=bool)
    rep[order[1:]] = ids[order[1:]] == ids[order[:-1]]
    check(rep, "id", "repeated point id (ids must be unique)")
    pts = ReferencePoints(id=ids, lat=lat * DEG, lon=lon * DEG, height=h)
    n = int(ids.size)
    return GroundPointsData(
        path=str(path),
        header=MappingProxyType(dict(header.values)),
        header_lines=MappingProxyType(dict(header.lines)),
        position_sigma_m=sigma,
        points=pts,
        line=frozen_array(line_no),
        accounting=StreamAccounting("ground_points", n, n, {}, {}),
    )


@dataclass(frozen=True)
class GroundTransitsData:
    """A validated ``ground_transits.csv`` (arrays of shape (n,), sorted by t_s).

    Attributes
    ----------
    path : str
    epoch : Epoch
    header, header_lines : Mapping
    centroid_sigma_arcsec, drift_sigma_px, line_period_s : float
    pass_start_s, pass_duration_s : float or None
    chip_columns : tuple or None
    tdi_stages : int or None
    t_s, chip, column_px, drift_px, point_id, line : ndarray
    accounting : StreamAccounting
    """

    path: str
    epoch: Epoch
    header: MappingProxyType
    header_lines: MappingProxyType
    centroid_sigma_arcsec: float
    drift_sigma_px: float
    line_period_s: float
    pass_start_s: float | None
    pass_duration_s: float | None
    chip_columns: tuple | None
    tdi_stages: int | None
    t_s: np.ndarray
    chip: np.ndarray
    column_px: np.ndarray
    drift_px: np.ndarray
    point_id: np.ndarray
    line: np.ndarray
    accounting: StreamAccounting

    def __len__(self):
        return int(self.t_s.size)

    def registrations(self, points):
        """The :class:`~boresight.simulation.ground_points.GroundRegistrations` against ``points``.

        ``points`` is a :class:`GroundPointsData` or ``ReferencePoints``; a ``point_id`` not among
        them is a ParseError naming the transit's line. The result has no truth (``truth=None``).
        """
        from ..simulation.ground_points import GroundRegistrations, ReferencePoints

        pts = points.points if isinstance(points, GroundPointsData) else points
        if not isinstance(pts, ReferencePoints):
            raise InputError(f"expected GroundPointsData or ReferencePoints, got {type(points).__name__}")
        order = np.argsort(pts.id, kind="stable")
        pos = np.searchsorted(pts.id[order], self.point_id)
        if pts.id.size == 0:
            ok = np.zeros(self.point_id.size, dtype=bool)
        else:
            pos = np.minimum(pos, pts.id.size - 1)
            ok = pts.id[order][pos] == self.point_id
        if not np.all(ok):
            j = first_index(~ok)
            raise ParseError(
                f"point_id {int(self.point_id[j])} is not in the reference points",
                path=self.path,
                line=int(self.line[j]),
                field="point_id",
            )
        return GroundRegistrations(
            point_index=order[pos],
            point_id=np.array(self.point_id),
            t_s=np.array(self.t_s),
            chip=np.array(self.chip),
            column_px=np.array(self.column_px),
            drift_px=np.array(self.drift_px),
            sigma_rad=self.centroid_sigma_arcsec * ARCSEC,
            truth=None,
            lost={},
            n_candidates=len(self),
        )


def _chip_header(header, given):
    cols = given
    if "chip_columns" in header.values:
        decl = header.values["chip_columns"]
        if not re.fullmatch(r"\d{1,6}(,\d{1,6}){0,99}", decl) or min(int(x) for x in decl.split(",")) < 1:
            raise header.error("chip_columns", f"expected positive column counts, got {decl!r}")
        cols = tuple(int(x) for x in decl.split(","))
        if given is not None and tuple(given) != cols:
            raise header.error("chip_columns", f"inconsistent with the instrument's {list(given)}")
    stages = None
    if "tdi_stages" in header.values:
        decl = header.values["tdi_stages"]
        if not re.fullmatch(r"\d{1,6}", decl) or int(decl) < 1:
            raise header.error("tdi_stages", f"expected a positive integer, got {decl!r}")
        stages = int(decl)
    return (None if cols is None else tuple(cols)), stages


def read_ground_transits(path, *, chip_columns=None, tdi_stages=None, sort=False):
    """Read and validate ``ground_transits.csv`` (module docstring).

    Parameters
    ----------
    path : path-like
    chip_columns : sequence of int, optional
        From the instrument; checked against the header's and used for the column ranges.
    tdi_stages : int, optional
        From the instrument; checked against the header's.
    sort : bool
        Accept records out of time order (reordered and counted); default: an error.

    Returns
    -------
    GroundTransitsData
    """
    path = pathlib.Path(path)
    lines = read_text_lines(path)
    header, k = parse_header(path, lines, _TRANSIT_KEYS, _TRANSIT_REQUIRED)
    epoch = common_header(header, GROUND_TRANSITS_FORMAT, TRANSITS_FRAMES)
    sig = _header_float(header, "centroid_sigma_arcsec", 0.0, 3600.0)
    if sig <= 0.0:
        raise header.error("centroid_sigma_arcsec", "must be > 0 (the weights of the intersection)")
    dsig = _header_float(header, "drift_sigma_px", 0.0, 1e3)
    T_line = _header_float(header, "line_period_s", 0.0, 1.0)
    start = _header_float(header, "pass_start_s", -1e11, 1e11, required=False)
    dur = _header_float(header, "pass_duration_s", 0.0, 1e5, required=False)
    cols, stages = _chip_header(header, chip_columns)
    if tdi_stages is not None and stages is not None and stages != int(tdi_stages):
        raise header.error("tdi_stages", f"inconsistent with the instrument's tdi_stages {int(tdi_stages)}")
    stages = stages if stages is not None else tdi_stages
    check_columns(path, k + 1, lines[k], GROUND_TRANSITS_COLUMNS)
    floats, ints, line_no = parse_records(path, lines, k + 1, GROUND_TRANSITS_COLUMNS, "fiffi")
    check_records(header, line_no.size)
    t, col, drift = floats.T
    chip, pid = ints.T

    def check(mask, field, problem):
        if np.any(mask):
            raise record_error(path, line_no, t, first_index(mask), field, problem, lines)

    check_time_range(path, line_no, t, lines)
    if cols is not None:
        check(chip >= len(cols), "chip", f"chip index beyond the {len(cols)} chips of chip_columns")
        width = np.asarray(cols, dtype=np.float64)[np.minimum(chip, len(cols) - 1)]
        check(~((col >= -0.5) & (col <= width - 0.5)), "column_px", "column outside its chip")
    else:
        check(~(np.abs(col) <= 1e6), "column_px", "column out of range (|column_px| <= 1e6)")
    lim = float(stages) if stages is not None else 1e6
    check(~(np.abs(drift) <= lim), "drift_px", f"drift out of range (|drift_px| <= {lim:g})")
    order_p = np.argsort(pid, kind="stable")
    rep = np.zeros(pid.size, dtype=bool)
    rep[order_p[1:]] = pid[order_p[1:]] == pid[order_p[:-1]]
    check(rep, "point_id", "point registered twice (each reference point crosses the readout line once)")
    n = t.size
    n_reord = int(np.count_nonzero(np.diff(t) < 0))
    if sort:
        sel = np.argsort(t, kind="stable")
    else:  # the shared rule: decreasing time tags are an error naming both records
        order_and_dupes(
            path, lines, t, line_no, lambda i, j: np.zeros(np.size(i), bool),
            sort=False, dedupe=False, what="", strict=False,
        )  # fmt: skip
        sel = np.arange(n)
    acc = StreamAccounting("ground_transits", n, int(sel.size), {}, {"out_of_order": n_reord})
    return GroundTransitsData(
        path=str(path),
        epoch=epoch,
        header=MappingProxyType(dict(header.values)),
        header_lines=MappingProxyType(dict(header.lines)),
        centroid_sigma_arcsec=sig,
        drift_sigma_px=dsig,
        line_period_s=T_line,
        pass_start_s=start,
        pass_duration_s=dur,
        chip_columns=cols,
        tdi_stages=stages,
        t_s=frozen_array(t[sel]),
        chip=frozen_array(chip[sel]),
        column_px=frozen_array(col[sel]),
        drift_px=frozen_array(drift[sel]),
        point_id=frozen_array(pid[sel]),
        line=frozen_array(line_no[sel]),
        accounting=acc,
    )
