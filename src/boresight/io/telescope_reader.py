"""Validating reader of ``telescope_stars.csv`` (the telescope's TDI star registrations): stage 1 of
calibrate, "load and account".

:func:`read_telescope_stars` reads the file that :mod:`boresight.io.telemetry` writes (format:
``docs/formats.md``) and refuses anything else with one :class:`~boresight.errors.ParseError` naming
file, line, field and text (docs/reliability.md §1-3, 8, 23-24; text rules in :mod:`boresight._lexing`,
rules shared with the star-tracker reader in :mod:`boresight.io._telemetry_common`). What it accepts
is accounted: ``n_in = n_used + Σ rejected[reason]``
(:class:`~boresight.io._telemetry_common.StreamAccounting`), reordered records counted beside.

Telescope registrations (canonical order: ``t_s``, then chip, column, drift, magnitude)
---------------------------------------------------------------------------------------
Header as for the star trackers (:mod:`boresight.io.star_tracker_reader`: ``format``,
``format_version``, ``time_scale``, ``epoch``, ``records``) with ``frames`` and ``mag_band``, optional
``chip_columns`` and ``tdi_stages``. Record-level checks, each with its rejection reason
(``strict=False``; an error naming the record otherwise, :mod:`boresight.io._telemetry_common`):
``|t_s| ≤ 1e11`` (``bad_time``), finite values (``non_finite``), ``chip`` indexes ``chip_columns``
(``bad_chip``), ``column_px`` on its chip within the edge tolerance (``off_chip``),
``|drift_px| ≤ tdi_stages`` (``bad_drift``), ``mag`` in [−5, 30] (``bad_mag``).
Time tags must not decrease (two stars may register at the same time); an identical repeated record
is a ``duplicate`` (an error unless ``dedupe=True``); ``sort=True`` as for the trackers.

Chip edges
----------
A chip's pixel centres are at columns 0 … columns − 1, so its area is ``[−0.5, columns − 0.5]``.
The centroid of a star whose image straddles the edge is measured with the noise of any other
(``boresight.instruments.tdi``: the chip index is the true one, the column noisy), so a real
registration may report a column slightly past the edge. Such a record is kept, with the same σ,
when it lies within :data:`EDGE_TOLERANCE_PX` (1 px: beyond the last pixel's boundary by at most one
pixel) of the chip area, and counted in ``repaired["past_chip_edge"]`` (nothing is changed in it);
further out it is rejected as ``off_chip`` (docs/formats.md, "telescope_stars.csv").

Other layouts
-------------
:func:`read_telescope_stars_mapped` reads the file a telemetry mapping names (columns by name,
``drift_px`` and ``mag`` optional; docs/flight-data.md) with the same checks and accounting.
"""

import pathlib
import re
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from .._lexing import check_columns, stream_table
from ..frames.time import Epoch
from ._telemetry_common import (
    MAX_T_S,
    RecordDefects,
    StreamAccounting,
    check_records,
    common_header,
    frozen_array,
    order_and_dupes,
)
from .mapped_csv import TimeReference, check_mapped_records, mapped_time, read_mapped_table
from .telemetry import TELESCOPE_COLUMNS, TELESCOPE_FORMAT

__all__ = [
    "EDGE_TOLERANCE_PX",
    "TELESCOPE_FRAMES",
    "TELESCOPE_REASONS",
    "TelescopeData",
    "read_telescope_stars",
    "read_telescope_stars_mapped",
]

EDGE_TOLERANCE_PX = 1.0
"""How far past the edge of its chip (``[-0.5, columns - 0.5]``) a registration's ``column_px`` may
lie and still be kept, with the same σ [px] (module docstring)."""
TELESCOPE_REASONS = ("bad_time", "non_finite", "bad_chip", "off_chip", "bad_drift", "bad_mag")
"""Record-level rejection reasons of a telescope registration, in the order of the checks."""

TELESCOPE_FRAMES = "V = CCD frame (v1 = -s1; column_px along v2 within its chip, TDI transfer along +v3)"
_TEL_KEYS = (
    "format",
    "format_version",
    "time_scale",
    "epoch",
    "frames",
    "mag_band",
    "records",
    "chip_columns",
    "tdi_stages",
)
_TEL_REQUIRED = ("format", "format_version", "time_scale", "epoch", "frames", "mag_band", "records")


@dataclass(frozen=True)
class TelescopeData:
    """A validated ``telescope_stars.csv`` in canonical order (arrays of shape (n,))."""

    path: str
    epoch: Epoch
    header: MappingProxyType
    header_lines: MappingProxyType
    mag_band: str
    chip_columns: tuple | None
    tdi_stages: int | None
    t_s: np.ndarray
    chip: np.ndarray
    column_px: np.ndarray
    drift_px: np.ndarray
    mag: np.ndarray
    line: np.ndarray
    accounting: StreamAccounting
    drift_measured: bool = True
    mag_measured: bool = True


def _chip_columns(header, given):
    if "chip_columns" in header.values:
        decl = header.values["chip_columns"]
        if not re.fullmatch(r"\d{1,6}(,\d{1,6}){0,99}", decl):
            raise header.error("chip_columns", f"expected comma-separated column counts, got {decl!r}")
        cols = tuple(int(x) for x in decl.split(","))
        if min(cols) < 1:
            raise header.error("chip_columns", "every chip must have at least one column")
        if given is not None and tuple(given) != cols:
            raise header.error(
                "chip_columns", f"inconsistent with the instrument's chip_columns {list(given)}"
            )
        return cols
    return None if given is None else tuple(given)


def _tdi_stages(header, given):
    if "tdi_stages" in header.values:
        decl = header.values["tdi_stages"]
        if not re.fullmatch(r"\d{1,6}", decl) or int(decl) < 1:
            raise header.error("tdi_stages", f"expected a positive integer, got {decl!r}")
        if given is not None and int(decl) != given:
            raise header.error("tdi_stages", f"inconsistent with the instrument's tdi_stages {given}")
        return int(decl)
    return given


def read_telescope_stars(
    path,
    *,
    sort=False,
    dedupe=False,
    chip_columns=None,
    tdi_stages=None,
    strict=True,
    edge_tolerance_px=EDGE_TOLERANCE_PX,
):
    """Read and validate ``telescope_stars.csv`` (rules: module docstring).

    Parameters
    ----------
    path : path-like
    sort, dedupe : bool
        As for :func:`~boresight.io.star_tracker_reader.read_star_trackers`.
    strict : bool
        A record-level defect is a ParseError (default); with False the record is rejected and
        counted by reason (:data:`TELESCOPE_REASONS`).
    edge_tolerance_px : float
        How far past its chip's edge column ``column_px`` may lie and be kept [px] (module docstring).
    chip_columns : sequence of int, optional
        Columns per chip from the instrument; checked against the header's, used for the ranges.
    tdi_stages : int, optional
        From the instrument; checked against the header's.

    Returns
    -------
    TelescopeData
    """
    path = pathlib.Path(path)

    def header_checks(header, k, lines):  # before any record is read
        epoch = common_header(header, TELESCOPE_FORMAT, TELESCOPE_FRAMES)
        if not header.values["mag_band"]:
            raise header.error("mag_band", "empty magnitude band")
        cols = _chip_columns(header, chip_columns)
        stages = _tdi_stages(header, tdi_stages)
        check_columns(path, k + 1, lines[k], TELESCOPE_COLUMNS)
        return epoch, cols, stages

    (epoch, cols, stages), header, lines, floats, ints, line_no = stream_table(
        path, _TEL_KEYS, _TEL_REQUIRED, TELESCOPE_COLUMNS, "fifff", header_checks, nonfinite=not strict
    )
    check_records(header, line_no.size)
    t, col, drift, mag = floats.T
    return _validate(
        path,
        lines,
        line_no,
        t,
        ints[:, 0],
        col,
        drift,
        mag,
        epoch,
        header.values,
        header.lines,
        header.values["mag_band"],
        cols,
        stages,
        _ReadOptions(sort, dedupe, strict, edge_tolerance_px),
    )


@dataclass(frozen=True)
class _ReadOptions:
    """The reader's keyword options, as :func:`read_telescope_stars` documents them."""

    sort: bool
    dedupe: bool
    strict: bool
    edge_tolerance_px: float


def _validate(
    path,
    lines,
    line_no,
    t,
    chip,
    col,
    drift,
    mag,
    epoch,
    header,
    header_lines,
    mag_band,
    cols,
    stages,
    opts,
    *,
    bad_time=None,
    conversions=(),
    fields=None,
):
    """The record-level checks, order, repeats and accounting of one telescope file (module docstring);
    ``drift`` or ``mag`` None: the column is absent (a mapped file); ``opts`` a :class:`_ReadOptions`."""
    sort, dedupe, strict, edge_tolerance_px = opts.sort, opts.dedupe, opts.strict, opts.edge_tolerance_px
    bad = RecordDefects(path, lines, line_no, t, TELESCOPE_REASONS, strict=strict, fields=fields)
    if bad_time is not None:
        bad.check(bad_time, "bad_time", "t_s", "invalid date-time (a field out of range)", with_time=False)
    bad.check(
        ~(np.abs(t) <= MAX_T_S),
        "bad_time",
        "t_s",
        f"time tag out of range (|t_s| <= {MAX_T_S:g})",
        with_time=False,
    )
    measured = [("column_px", col)]
    measured += [] if drift is None else [("drift_px", drift)]
    measured += [] if mag is None else [("mag", mag)]
    for name, v in measured:
        bad.check(~np.isfinite(v), "non_finite", name, "non-finite value")
    past_edge = np.zeros(t.size, bool)
    if cols is not None:
        bad.check(
            chip >= len(cols), "bad_chip", "chip", f"chip index beyond the {len(cols)} chips of chip_columns"
        )
        width = np.asarray(cols, dtype=np.float64)[np.minimum(chip, len(cols) - 1)]
        tol = float(edge_tolerance_px)
        bad.check(
            ~((col >= -0.5 - tol) & (col <= width - 0.5 + tol)),
            "off_chip",
            "column_px",
            f"column outside its chip [-0.5, columns - 0.5] by more than the edge tolerance {tol:g} px",
        )
        past_edge = bad.ok & ~((col >= -0.5) & (col <= width - 0.5))
    else:
        bad.check(~(np.abs(col) <= 1e6), "off_chip", "column_px", "column out of range (|column_px| <= 1e6)")
    lim = float(stages) if stages is not None else 1e6
    if drift is not None:
        bad.check(
            ~(np.abs(drift) <= lim), "bad_drift", "drift_px", f"drift out of range (|drift_px| <= {lim:g})"
        )
    if mag is not None:
        bad.check(~((mag >= -5.0) & (mag <= 30.0)), "bad_mag", "mag", "magnitude out of range [-5, 30]")
    drift_measured, mag_measured = drift is not None, mag is not None
    if drift is None:  # no drift rows in the alignment (docs/flight-data.md)
        drift = np.zeros(t.size)
    if mag is None:  # no magnitude gate in star identification, sigma at the magnitude limit
        mag = np.full(t.size, np.nan)
    good = np.flatnonzero(bad.ok)
    n_in = t.size
    t, chip, col, drift, mag, line_no = (a[good] for a in (t, chip, col, drift, mag, line_no))
    n = t.size

    def same(i, j):
        return (
            (t[i] == t[j])
            & (chip[i] == chip[j])
            & (col[i] == col[j])
            & (drift[i] == drift[j])
            & ((mag[i] == mag[j]) | (np.isnan(mag[i]) & np.isnan(mag[j])))
        )

    pre = np.lexsort((np.arange(n), mag, drift, col, chip, t)) if sort else np.arange(n)
    order, keep, n_reord, n_dup, _ = order_and_dupes(
        path,
        lines,
        t[pre],
        line_no[pre],
        lambda i, j: same(pre[i], pre[j]),
        sort=False,
        dedupe=dedupe,
        what="",
        strict=False,
    )
    if sort:
        n_reord = int(np.count_nonzero(np.diff(t) < 0))
    sel = pre[order[keep]]
    acc = StreamAccounting(
        "telescope_stars",
        n_in,
        int(sel.size),
        {"duplicate": n_dup, **bad.counts()},
        {
            "out_of_order": n_reord,
            "past_chip_edge": int(past_edge[good[sel]].sum()),
            **dict.fromkeys(conversions, n_in),
        },
    )
    return TelescopeData(
        path=str(path),
        epoch=epoch,
        header=MappingProxyType(dict(header)),
        header_lines=MappingProxyType(dict(header_lines)),
        mag_band=mag_band,
        chip_columns=cols,
        tdi_stages=stages,
        t_s=frozen_array(t[sel]),
        chip=frozen_array(chip[sel]),
        column_px=frozen_array(col[sel]),
        drift_px=frozen_array(drift[sel]),
        mag=frozen_array(mag[sel]),
        line=frozen_array(line_no[sel]),
        accounting=acc,
        drift_measured=drift_measured,
        mag_measured=mag_measured,
    )


def read_telescope_stars_mapped(
    smap,
    epoch,
    *,
    sort=False,
    dedupe=False,
    chip_columns=None,
    tdi_stages=None,
    strict=True,
    edge_tolerance_px=EDGE_TOLERANCE_PX,
):
    """Read telescope registrations in another layout, as a mapping file describes it.

    Columns by name (:func:`boresight.io.mapped_csv.read_mapped_table`), ``drift_px`` and ``mag``
    optional, the ``# records:`` line optional; times converted to seconds after ``epoch``; then
    checked and accounted as by :func:`read_telescope_stars`, the conversions counted in
    ``repaired``. An absent ``drift_px`` reads as 0 with ``drift_measured`` False (calibrate then
    solves without drift rows), an absent ``mag`` as NaN with ``mag_measured`` False (no magnitude
    gate in star identification; the centroid σ of the magnitude limit): ``docs/flight-data.md``.

    Parameters
    ----------
    smap : boresight.io.telemetry_map.StreamMap
        The ``[telescope_stars]`` table of the mapping.
    epoch : boresight.frames.time.Epoch
        The run epoch.
    sort, dedupe, chip_columns, tdi_stages, strict, edge_tolerance_px
        As for :func:`read_telescope_stars`.

    Returns
    -------
    TelescopeData
    """
    iso = smap.time == "iso"
    c = smap.columns
    wanted = [("t_s", c["t_s"], "t" if iso else "f", True), ("chip", c["chip"], "i", True)]
    wanted.append(("column_px", c["column_px"], "f", True))
    wanted += [(k, c[k], "f", k in smap.explicit) for k in ("drift_px", "mag")]
    path = smap.files[0][1]
    ref = TimeReference(epoch, smap.time_scale) if iso else None
    tab = read_mapped_table(path, wanted, time_ref=ref, nonfinite=not strict)
    check_mapped_records(tab)
    t, conv = mapped_time(smap, tab, epoch)
    drift, mag = tab.columns["drift_px"], tab.columns["mag"]
    conv += (["drift_absent"] if drift is None else []) + (["mag_absent"] if mag is None else [])
    cols = None if chip_columns is None else tuple(chip_columns)
    header = {
        "mapping": smap.source,
        "files": str(path),
        "time_scale": epoch.scale,
        "epoch": epoch.iso(9),
        "converted": smap.describe(),
    }
    return _validate(
        pathlib.Path(path),
        tab.lines,
        tab.line_no,
        t,
        tab.columns["chip"],
        tab.columns["column_px"],
        drift,
        mag,
        epoch,
        header,
        {},
        smap.mag_band or "",
        cols,
        tdi_stages,
        _ReadOptions(sort, dedupe, strict, edge_tolerance_px),
        bad_time=tab.bad_time if iso else None,
        conversions=tuple(conv),
        fields=dict(c),
    )
