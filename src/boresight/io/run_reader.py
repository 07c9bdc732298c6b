"""Read a whole run directory: stage 1 of calibrate, "load and account".

:func:`read_run` reads ``instrument.toml``, ``star_trackers.csv``, ``telescope_stars.csv``, the
orbit (``orbit.csv``, else ``orbit.oem``, ``orbit.sp3``, ``orbit.tle``: :mod:`boresight.io.run_orbit`,
on the run's time axis) and ``catalog.csv`` with their validating readers, checks the files against
each other (docs/reliability.md §24) and returns a frozen :class:`RunData` with the accounting of
every stream (``n_in = n_used + Σ rejected[reason]``). It never opens ``truth.json``.

Cross-file checks (each a :class:`~boresight.errors.ParseError` naming the later file, its line and
field): the two telemetry files have the epoch and time scale of ``instrument.toml``; the tracker
heads are the instrument's (indices and names); the telescope header's ``chip_columns`` and
``tdi_stages`` are the instrument's; the telescope's ``mag_band`` is the catalog's; the orbit covers the
telescope and tracker records (an orbit file with another epoch or a wider span is re-referenced and
cut, :mod:`boresight.io.run_orbit`).

Telemetry in other layouts: a mapping file (``RUN_DIR/telemetry.toml``, or ``telemetry_map=``) names
the tracker and telescope files and how they differ; those streams are read by the mapped readers
and converted on read, counted in each stream's ``repaired`` (docs/flight-data.md).

``calibrate`` reads with ``sort=True, dedupe=True``: records in canonical order whatever the order of
the file's lines (bit-identical arrays for shuffled files) and identical repeats dropped, both counted.
The defaults refuse both (docs/reliability.md §8). The defaults are also ``strict``: a record-level
defect of a telemetry file, the orbit table or the catalog is an error; ``calibrate`` reads with
``strict=False`` (unless ``--strict``), rejecting such a record and counting it by reason
(docs/reliability.md §26).
"""

import dataclasses
import pathlib
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from .._checks import path_kind
from ..errors import ParseError
from ..sky import load_csv
from ..sky.csv_catalog import CATALOG_REJECTION_REASONS
from ._telemetry_common import StreamAccounting
from .instrument_reader import InstrumentDescription, read_instrument
from .run_orbit import read_run_orbit
from .star_tracker_reader import StarTrackerData, read_star_trackers, read_star_trackers_mapped
from .telemetry_map import MAP_FILE, read_telemetry_map
from .telescope_reader import TelescopeData, read_telescope_stars, read_telescope_stars_mapped

__all__ = ["RUN_INPUTS", "RunData", "read_run", "read_run_star_trackers", "run_telemetry_map"]

RUN_INPUTS = (
    "instrument.toml",
    "star_trackers.csv",
    "telescope_stars.csv",
    "orbit.csv|orbit.oem|orbit.sp3|orbit.tle",
    "catalog.csv",
)
"""The files calibrate reads from a run directory."""


@dataclass(frozen=True)
class RunData:
    """A validated run directory.

    Attributes
    ----------
    run_dir : str
    instrument : InstrumentDescription
    star_trackers : StarTrackerData
        Per head: t_s, q_TI (sign-continuous), valid, flags, outlier, use, excluded intervals.
    telescope : TelescopeData
        TDI registrations: t_s, chip, column_px, drift_px, mag.
    orbit : boresight.frames.ephemeris_table.EphemerisTable
    orbit_path : str
    catalog : boresight.sky.catalog.Catalog
    catalog_path : str
    accounting : Mapping[str, StreamAccounting]
        ``star_trackers`` (all heads), ``star_trackers[p]`` per head, ``telescope_stars``, ``orbit``,
        ``catalog``.
    telemetry_map : str or None
        The mapping file the telemetry was read with (``docs/flight-data.md``), or None.
    """

    run_dir: str
    instrument: InstrumentDescription
    star_trackers: StarTrackerData
    telescope: TelescopeData
    orbit: object
    orbit_path: str
    catalog: object
    catalog_path: str
    accounting: MappingProxyType
    telemetry_map: str | None = None

    @property
    def epoch(self):
        """The run's epoch (that of ``instrument.toml`` and both telemetry files)."""
        return self.instrument.epoch

    def accounting_dict(self):
        """JSON-ready accounting of every stream (for the report)."""
        return {k: v.as_dict() for k, v in self.accounting.items()}


def _need(path):
    kind = path_kind(path)
    if kind == "missing":
        raise ParseError("missing file of the run directory", path=path)
    if kind != "a regular file":
        raise ParseError(f"expected a regular file of the run directory, got {kind}", path=path)
    return path


def _same_epoch(data, inst, what):
    if data.epoch != inst.epoch:
        raise ParseError(
            f"{what} epoch {data.epoch.iso(9)} {data.epoch.scale} differs from {inst.path}'s "
            f"{inst.epoch.iso(9)} {inst.epoch.scale}",
            path=data.path,
            line=data.header_lines.get("epoch"),
            field="epoch",
            text=data.header.get("epoch"),
        )


def run_telemetry_map(run_dir, telemetry_map=None):
    """The :class:`~boresight.io.telemetry_map.TelemetryMap` of a run: ``telemetry_map`` (a path) when
    given, else ``RUN_DIR/telemetry.toml`` when present, else None (the run-directory formats)."""
    run = pathlib.Path(run_dir)
    if telemetry_map is None:
        if path_kind(run / MAP_FILE) == "missing":
            return None
        telemetry_map = run / MAP_FILE
    path = pathlib.Path(telemetry_map)
    kind = path_kind(path)
    if kind != "a regular file":
        what = "no such file" if kind == "missing" else f"expected a regular file, got {kind}"
        raise ParseError(f"telemetry mapping: {what} (docs/flight-data.md)", path=path)
    return read_telemetry_map(path, run)


def read_run_star_trackers(run_dir, inst, tmap=None, **kw):
    """The star-tracker stream of a run: ``star_trackers.csv``, or as the mapping ``tmap`` says."""
    run = pathlib.Path(run_dir)
    if tmap is not None and tmap.star_trackers is not None:
        return read_star_trackers_mapped(tmap.star_trackers, inst, **kw)
    return read_star_trackers(_need(run / "star_trackers.csv"), instrument=inst, **kw)


def read_run(
    run_dir,
    *,
    sort=False,
    dedupe=False,
    outlier_sigma=8.0,
    max_gap_s=None,
    strict=True,
    eop=None,
    telemetry_map=None,
):
    """Read, validate and account a run directory (module docstring).

    Parameters
    ----------
    run_dir : path-like
    sort, dedupe, outlier_sigma, max_gap_s
        Passed to :func:`~boresight.io.star_tracker_reader.read_star_trackers` (``sort`` and ``dedupe``
        also to :func:`~boresight.io.telescope_reader.read_telescope_stars`).
    strict : bool
        Passed to both telemetry readers, the orbit's reader and the catalog's: a record-level defect
        is a ParseError (default); with False it rejects that record, counted by reason in the
        stream's accounting. The orbit's accounting counts the records of the file (``in``) and those
        the reader kept (``used``, before the cut to the run's span).
    eop : EarthOrientation, optional
        Earth orientation for an ``orbit.sp3`` (ITRS → GCRS) or an ``orbit.tle`` (UT1 − UTC); default
        zero (:mod:`boresight.io.run_orbit`).
    telemetry_map : path-like, optional
        A telemetry mapping file (``docs/flight-data.md``); default ``RUN_DIR/telemetry.toml`` when
        present. The streams it names are read in their layout and converted (counted in each
        stream's ``repaired``); the others in the formats of ``docs/formats.md``.

    Returns
    -------
    RunData

    Raises
    ------
    ParseError
        A missing, malformed or inconsistent file, naming file, line and field.
    """
    run = pathlib.Path(run_dir)
    if not run.is_dir():
        raise ParseError("not a run directory", path=run)
    inst = read_instrument(_need(run / "instrument.toml"))
    tmap = run_telemetry_map(run, telemetry_map)
    st = read_run_star_trackers(
        run,
        inst,
        tmap,
        sort=sort,
        dedupe=dedupe,
        outlier_sigma=outlier_sigma,
        max_gap_s=max_gap_s,
        strict=strict,
    )
    _same_epoch(st, inst, "star-tracker")
    for h in st.heads:
        if h.accounting.n_in == 0:
            raise ParseError(
                f"head {h.index} ({h.name}) is declared in {inst.path} but has no records in this file: "
                "give its records, or remove the head from instrument.toml",
                path=st.path,
                field="tracker",
            )
    tel_kw = {
        "sort": sort,
        "dedupe": dedupe,
        "chip_columns": inst.telescope.chip_columns,
        "tdi_stages": inst.telescope.tdi_stages,
        "strict": strict,
    }
    if tmap is not None and tmap.telescope_stars is not None:
        tel = read_telescope_stars_mapped(tmap.telescope_stars, inst.epoch, **tel_kw)
    else:
        tel = read_telescope_stars(_need(run / "telescope_stars.csv"), **tel_kw)
    _same_epoch(tel, inst, "telescope")
    tracker_ends = np.concatenate([np.asarray(h.t_s)[[0, -1]] for h in st.heads if len(h.t_s)] or [[]])
    # a registration outside the tracker data has no attitude (the identification rejects it, counted
    # as no_attitude): the orbit need not cover it
    tel_t = np.asarray(tel.t_s)
    if tracker_ends.size:
        tel_t = tel_t[(tel_t >= tracker_ends.min()) & (tel_t <= tracker_ends.max())]
    orb_rejected = {}
    orbit, orbit_path = read_run_orbit(
        run,
        inst.epoch,
        telescope_t_s=tel_t,
        tracker_t_s=tracker_ends,
        eop=eop,
        strict=strict,
        rejected=orb_rejected,
    )
    cat_path = _need(run / "catalog.csv")
    cat_rejected = dict.fromkeys(CATALOG_REJECTION_REASONS, 0)
    catalog = load_csv(cat_path, strict=strict, rejected=cat_rejected)
    if not tel.mag_band:  # a mapped file without a declared band: the catalog's (docs/flight-data.md)
        tel = dataclasses.replace(tel, mag_band=catalog.mag_band or "")
    if catalog.mag_band and catalog.mag_band != tel.mag_band:
        raise ParseError(
            f"catalog magnitude band {catalog.mag_band!r} differs from the telescope's {tel.mag_band!r} "
            f"({tel.path})",
            path=cat_path,
            field="mag_band",
        )
    acc = {"star_trackers": st.accounting}
    acc.update({h.accounting.stream: h.accounting for h in st.heads})
    acc["telescope_stars"] = tel.accounting
    # in: the records of the file; used: those the reader kept (the cut to the run's span, which
    # drops no record for a defect, is metadata["samples_used"])
    n_orb = int(orbit.metadata["samples_in_file"])
    acc["orbit"] = StreamAccounting("orbit", n_orb + sum(orb_rejected.values()), n_orb, orb_rejected, {})
    n_cat = len(catalog.ids)
    acc["catalog"] = StreamAccounting("catalog", n_cat + sum(cat_rejected.values()), n_cat, cat_rejected, {})
    return RunData(
        run_dir=str(run),
        instrument=inst,
        star_trackers=st,
        telescope=tel,
        orbit=orbit,
        orbit_path=str(orbit_path),
        catalog=catalog,
        catalog_path=str(cat_path),
        accounting=MappingProxyType(acc),
        telemetry_map=None if tmap is None else tmap.path,
    )
