"""In-memory inputs of the calibration and reconstruction jobs: arrays in frozen dataclasses.

:class:`TrackerTelemetry` (the star-tracker records), :class:`TelescopeTransits` (the TDI star
registrations) and :class:`CalibrationInputs` (those two with the instrument, the orbit and the catalog)
are what :func:`boresight.jobs.calibrate.calibrate` and :func:`boresight.jobs.reconstruct.reconstruct`
take. :func:`load_run` builds them from a run directory (``docs/formats.md``) with the validating
readers of :mod:`boresight.io.run_reader`; any other source builds them from its own arrays.

Arrays given are copied read-only; their shapes, finiteness and units are checked on creation (an
:class:`~boresight.errors.InputError` saying what was expected and what came). The per-head rules of
the star-tracker reader apply to the arrays as they do to the file (docs/reliability.md §4, 12, 13):
each head's series is made sign-continuous, records whose jump no smooth rate explains are flagged
``outlier_rate``, flagged records are kept unused, and every record is accounted by reason.

:func:`run_data` turns the inputs into the validated run the stages of
:mod:`boresight.jobs.calibrate.stages` consume, so that the array entry and the run-directory entry
share one chain. Inputs that :func:`load_run` read keep their :class:`RunSource` (paths and the
readers' accounting, e.g. records dropped as duplicates), so that the report of the arrays is the
report of the files; build the inputs again, or pass ``source=None``, when the arrays change.
"""

import dataclasses
from types import MappingProxyType

import numpy as np

from ..errors import InputError
from ..io._telemetry_common import StreamAccounting
from ..io.run_reader import RunData, read_run
from ..io.star_tracker_reader import FLAG_ORDER, StarTrackerData, head_from_records
from ..io.telescope_reader import TELESCOPE_REASONS, TelescopeData
from ._frozen import freeze

__all__ = [
    "CalibrationInputs",
    "RunSource",
    "TelescopeTransits",
    "TrackerTelemetry",
    "load_run",
    "run_data",
    "star_tracker_data",
]

_DROPOUT = 8  # the star-tracker flag bit of an invalid record without a named cause (docs/formats.md)
_FLAG_BITS = sum(bit for bit, _ in FLAG_ORDER)
_ARRAYS = "<arrays>"


def _array(value, name, dtype, shape_tail=(), *, nan_ok=False):
    """A read-only float64/int64/bool copy of ``value`` of shape ``(n, *shape_tail)`` (``nan_ok``: NaN
    allowed, infinities not)."""
    try:
        a = np.array(value, dtype=dtype, copy=True)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected an array of {np.dtype(dtype).name}, got {exc}") from None
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != tuple(shape_tail):
        want = "(n" + "".join(f", {k}" for k in shape_tail) + ")"
        raise InputError(f"expected {name} of shape {want}, got {a.shape}")
    bad = (~np.isfinite(a) & ~(nan_ok & np.isnan(a))) if a.dtype.kind == "f" else None
    if bad is not None and np.any(bad):
        k = int(np.flatnonzero(bad.reshape(a.shape[0], -1).any(axis=1))[0])
        raise InputError(f"{name}: non-finite value in record {k}; drop the record or mark it")
    a.flags.writeable = False
    return a


def _same_length(owner, **arrays):
    n = {k: v.shape[0] for k, v in arrays.items()}
    if len(set(n.values())) > 1:
        raise InputError(f"{owner}: the arrays must have one record each, got lengths {n}")


@dataclasses.dataclass(frozen=True)
class TrackerTelemetry:
    """Star-tracker records of all heads (one row per record, any order of heads).

    Parameters
    ----------
    t_s : array_like, shape (n,)
        Time tags [s after the instrument's epoch, in its time scale]; strictly increasing per head.
    head : array_like of int, shape (n,)
        Head index of each record (as in the instrument description).
    q_TI : array_like, shape (n, 4)
        Reported attitude of the head T relative to I (scalar first, passive, ``docs/conventions.md``),
        unit within 1e-3 (renormalised and counted beyond 1e-6); any sign.
    valid : array_like of bool, shape (n,)
        The head's own validity flag.
    flags : array_like of int, shape (n,), optional
        Flag bits (1 sun, 2 earth, 4 moon, 8 dropout; 0 exactly where valid), default 0 where valid
        and 8 (dropout) where not.
    """

    t_s: np.ndarray
    head: np.ndarray
    q_TI: np.ndarray
    valid: np.ndarray
    flags: np.ndarray | None = None

    def __post_init__(self):
        t = _array(self.t_s, "t_s", np.float64)
        head = _array(self.head, "head", np.int64)
        q = _array(self.q_TI, "q_TI", np.float64, (4,))
        valid = _array(self.valid, "valid", bool)
        if self.flags is None:
            flags = np.where(valid, 0, _DROPOUT).astype(np.int64)
            flags.flags.writeable = False
        else:
            flags = _array(self.flags, "flags", np.int64)
        _same_length("TrackerTelemetry", t_s=t, head=head, q_TI=q, valid=valid, flags=flags)
        norm = np.sqrt(np.einsum("ij,ij->i", q, q))
        far = ~(np.abs(norm - 1.0) <= 1e-3)
        if np.any(far):
            k = int(np.flatnonzero(far)[0])
            raise InputError(
                f"q_TI of record {k} (t_s {float(t[k])!r}, head {int(head[k])}) has norm {float(norm[k])!r}: "
                "expected unit quaternions, scalar first (a units or convention bug)"
            )
        if np.any(flags & ~_FLAG_BITS):
            raise InputError(f"flags: unknown bits (expected a mask of {[b for b, _ in FLAG_ORDER]})")
        if np.any(valid != (flags == 0)):
            k = int(np.flatnonzero(valid != (flags == 0))[0])
            raise InputError(f"record {k}: valid must be True exactly where flags == 0")
        for name, a in (("t_s", t), ("head", head), ("q_TI", q), ("valid", valid), ("flags", flags)):
            object.__setattr__(self, name, a)

    @property
    def heads(self):
        """The head indices present, increasing."""
        return tuple(int(h) for h in np.unique(self.head))


@dataclasses.dataclass(frozen=True)
class TelescopeTransits:
    """The telescope's TDI star registrations (``telescope_stars.csv`` as arrays, ``docs/formats.md``).

    Parameters
    ----------
    t_s : array_like, shape (n,)
        Registration times [s after the instrument's epoch].
    chip : array_like of int, shape (n,)
        Chip index (into the instrument's ``chip_columns``).
    column_px : array_like, shape (n,)
        Column of the centroid on its chip [px].
    drift_px : array_like, shape (n,)
        Column drift over the TDI stages [px].
    mag : array_like, shape (n,)
        Measured magnitude in ``mag_band``; NaN where not measured (a flight file without magnitudes,
        docs/flight-data.md: no magnitude gate in star identification, σ of the magnitude limit).
    mag_band : str
        Band of ``mag`` (must be the catalog's when the catalog names one).
    """

    t_s: np.ndarray
    chip: np.ndarray
    column_px: np.ndarray
    drift_px: np.ndarray
    mag: np.ndarray
    mag_band: str = "Gaia G"

    def __post_init__(self):
        arrays = {
            "t_s": _array(self.t_s, "t_s", np.float64),
            "chip": _array(self.chip, "chip", np.int64),
            "column_px": _array(self.column_px, "column_px", np.float64),
            "drift_px": _array(self.drift_px, "drift_px", np.float64),
            "mag": _array(self.mag, "mag", np.float64, nan_ok=True),
        }
        _same_length("TelescopeTransits", **arrays)
        if np.any(arrays["chip"] < 0):
            raise InputError("chip: expected indices >= 0")
        for name, a in arrays.items():
            object.__setattr__(self, name, a)
        object.__setattr__(self, "mag_band", str(self.mag_band))


@dataclasses.dataclass(frozen=True)
class RunSource:
    """Where :func:`load_run` read the inputs: the run directory, the files, the readers' accounting.

    ``accounting`` is that of :class:`~boresight.io.run_reader.RunData` (records rejected or repaired
    while reading, which the arrays no longer show); the report of the inputs uses it.
    """

    run_dir: str
    star_trackers_path: str
    telescope_path: str
    orbit_path: str
    catalog_path: str
    accounting: MappingProxyType


@dataclasses.dataclass(frozen=True)
class CalibrationInputs:
    """Everything a calibration needs, in memory.

    Parameters
    ----------
    trackers : TrackerTelemetry
    telescope : TelescopeTransits
    instrument : boresight.io.instrument_reader.InstrumentDescription
        The instrument (``instrument.toml``, :func:`boresight.io.readers.read_instrument`): epoch and
        time scale of every ``t_s``, heads with their nominal mounts and noise, telescope geometry.
    orbit : boresight.frames.orbit.Orbit
        The spacecraft orbit on the epoch of the instrument, e.g. an ephemeris from arrays:
        :class:`boresight.frames.ephemeris_table.EphemerisTable` ``(epoch, t_s, r_I, v_I)``.
    catalog : boresight.sky.catalog.Catalog
        The star catalog (column arrays).
    source : RunSource, optional
        Set by :func:`load_run`; None for inputs built from arrays.
    """

    trackers: TrackerTelemetry
    telescope: TelescopeTransits
    instrument: object
    orbit: object
    catalog: object
    source: RunSource | None = None

    def __post_init__(self):
        for name, cls in (("trackers", TrackerTelemetry), ("telescope", TelescopeTransits)):
            if not isinstance(getattr(self, name), cls):
                raise InputError(f"{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}")
        if not hasattr(self.instrument, "star_trackers") or not hasattr(self.instrument, "epoch"):
            raise InputError(
                "instrument must be an InstrumentDescription (boresight.io.readers.read_instrument), "
                f"got {type(self.instrument).__name__}"
            )
        if not hasattr(self.orbit, "position_velocity_I"):
            raise InputError(f"orbit must be an Orbit (an EphemerisTable), got {type(self.orbit).__name__}")
        if not hasattr(self.catalog, "u_I"):
            raise InputError(f"catalog must be a boresight.sky Catalog, got {type(self.catalog).__name__}")
        ep = getattr(self.orbit, "epoch", None)
        if ep is not None and abs(self.instrument.epoch.seconds_until(ep)) > 1e-9:
            raise InputError(
                f"orbit epoch {ep.iso(9)} differs from the instrument's {self.instrument.epoch.iso(9)}: "
                "give the orbit's t_s after the instrument's epoch"
            )


# ------------------------------------------------------------------------------------------ run dir
def load_run(run_dir, *, strict=False, eop=None, telemetry_map=None):
    """Read a run directory into :class:`CalibrationInputs` (as ``boresight calibrate`` reads it).

    :func:`boresight.io.run_reader.read_run` with ``sort=True, dedupe=True``; ``strict`` makes a
    record-level defect of an input file (the telemetry, the orbit table, the catalog) an error
    instead of a rejected, counted record; ``eop``
    as there (an ``orbit.sp3`` or ``orbit.tle``); ``telemetry_map`` a telemetry mapping file
    (docs/flight-data.md). ``truth.json`` is never read.
    """
    run = read_run(run_dir, sort=True, dedupe=True, strict=strict, eop=eop, telemetry_map=telemetry_map)
    return inputs_from_run_data(run)


def inputs_from_run_data(run):
    """The :class:`CalibrationInputs` of a read run (:class:`~boresight.io.run_reader.RunData`)."""
    heads = run.star_trackers.heads
    trackers = TrackerTelemetry(
        t_s=np.concatenate([h.t_s for h in heads]),
        head=np.concatenate([np.full(h.t_s.size, h.index, np.int64) for h in heads]),
        q_TI=np.concatenate([h.q_TI for h in heads]).reshape(-1, 4),
        valid=np.concatenate([h.valid for h in heads]),
        flags=np.concatenate([h.flags for h in heads]),
    )
    tel = run.telescope
    telescope = TelescopeTransits(tel.t_s, tel.chip, tel.column_px, tel.drift_px, tel.mag, tel.mag_band)
    source = RunSource(
        run_dir=run.run_dir,
        star_trackers_path=run.star_trackers.path,
        telescope_path=tel.path,
        orbit_path=run.orbit_path,
        catalog_path=run.catalog_path,
        accounting=run.accounting,
    )
    return CalibrationInputs(trackers, telescope, run.instrument, run.orbit, run.catalog, source)


# ---------------------------------------------------------------------------------- to the stages
def _head(index, name, t, q, valid, flags, noise, where, rows):
    """One head's :class:`HeadData` from its records (the star-tracker reader's per-head rules)."""
    order = np.argsort(t, kind="stable")
    t, q, valid, flags, rows = t[order], q[order], valid[order], flags[order], rows[order]
    if np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise InputError(
            f"{where}: head {index} has the time tag {float(t[k])!r} twice (records {int(rows[k])} and "
            f"{int(rows[k + 1])}); drop the repeat"
        )
    norm = np.sqrt(np.einsum("ij,ij->i", q, q))
    renorm = np.abs(norm - 1.0) > 1e-6
    if np.any(renorm):
        q = q.copy()
        q[renorm] /= norm[renorm, None]
    return head_from_records(index, name, t, q, valid, flags, renorm, rows, noise=noise)


def star_tracker_data(trackers, instrument, where="<arrays> trackers"):
    """The validated star-tracker data (:class:`~boresight.io.readers.StarTrackerData`) of the records.

    Per head of ``instrument`` (a head without records gets an empty series), the star-tracker
    reader's rules (module docstring); ``where`` names the records in messages.
    """
    if not isinstance(trackers, TrackerTelemetry):
        raise InputError(f"trackers must be a TrackerTelemetry, got {type(trackers).__name__}")
    tr, inst = trackers, instrument
    known = {h.index: h for h in inst.star_trackers}
    unknown = sorted(set(tr.heads) - set(known))
    if unknown:
        raise InputError(f"{where}: head(s) {unknown} not in the instrument (heads {sorted(known)})")
    heads = []
    for index in sorted(known):
        rows = np.flatnonzero(tr.head == index)
        spec = known[index]  # a head without records is excluded by the cluster stage, and reported
        noise = (spec.sigma_cross_arcsec, spec.sigma_roll_arcsec, spec.rate_hz)
        records = (tr.t_s[rows], tr.q_TI[rows], tr.valid[rows], tr.flags[rows])
        heads.append(_head(index, spec.name, *records, noise, where, rows))
    total = StreamAccounting.total("star_trackers", [h.accounting for h in heads])
    header = MappingProxyType({"epoch": inst.epoch.iso(9), "time_scale": inst.time_scale})
    return StarTrackerData(where, inst.epoch, header, MappingProxyType({}), tuple(heads), total)


def _telescope(inputs, where):
    tel, inst = inputs.telescope, inputs.instrument
    cols, stages = inst.telescope.chip_columns, inst.telescope.tdi_stages
    if cols is not None and np.any(tel.chip >= len(cols)):
        raise InputError(f"{where}: chip index beyond the {len(cols)} chips of the instrument")
    cat_band = getattr(inputs.catalog, "mag_band", "")
    if cat_band and cat_band != tel.mag_band:
        raise InputError(f"telescope magnitude band {tel.mag_band!r} differs from the catalog's {cat_band!r}")
    order = np.lexsort((np.arange(tel.t_s.size), tel.mag, tel.drift_px, tel.column_px, tel.chip, tel.t_s))
    n = int(tel.t_s.size)
    acc = StreamAccounting(
        "telescope_stars", n, n, {"duplicate": 0, **dict.fromkeys(TELESCOPE_REASONS, 0)}, {"out_of_order": 0}
    )
    header = MappingProxyType({"epoch": inst.epoch.iso(9), "time_scale": inst.time_scale})
    return TelescopeData(
        path=where,
        epoch=inst.epoch,
        header=header,
        header_lines=MappingProxyType({}),
        mag_band=tel.mag_band,
        chip_columns=cols,
        tdi_stages=stages,
        t_s=freeze(tel.t_s[order]),
        chip=freeze(tel.chip[order]),
        column_px=freeze(tel.column_px[order]),
        drift_px=freeze(tel.drift_px[order]),
        mag=freeze(tel.mag[order]),
        line=freeze(order),
        accounting=acc,
    )


def run_data(inputs):
    """The validated run (:class:`~boresight.io.run_reader.RunData`) that the stages consume."""
    if not isinstance(inputs, CalibrationInputs):
        raise InputError(f"expected CalibrationInputs, got {type(inputs).__name__}")
    src = inputs.source
    st = star_tracker_data(
        inputs.trackers, inputs.instrument, _ARRAYS + " trackers" if src is None else src.star_trackers_path
    )
    tel = _telescope(inputs, _ARRAYS + " telescope" if src is None else src.telescope_path)
    if src is None:
        acc = {"star_trackers": st.accounting}
        acc.update({h.accounting.stream: h.accounting for h in st.heads})
        acc["telescope_stars"] = tel.accounting
        n_orb = int(getattr(getattr(inputs.orbit, "t_s", None), "size", 0))
        acc["orbit"] = StreamAccounting("orbit", n_orb, n_orb, {}, {})
        n_cat = len(inputs.catalog.ids)
        acc["catalog"] = StreamAccounting("catalog", n_cat, n_cat, {}, {})
        accounting = MappingProxyType(acc)
    else:
        accounting = src.accounting
        got = {"star_trackers": st.accounting.n_used, "telescope_stars": tel.accounting.n_used}
        read = {k: accounting[k].n_used for k in got}
        if got != read:
            raise InputError(
                f"the arrays no longer match the files of {src.run_dir} they were read from (records used "
                f"{got}, read {read}): pass source=None with changed arrays"
            )
    return RunData(
        run_dir="" if src is None else src.run_dir,
        instrument=inputs.instrument,
        star_trackers=st,
        telescope=tel,
        orbit=inputs.orbit,
        orbit_path=_ARRAYS + " orbit" if src is None else src.orbit_path,
        catalog=inputs.catalog,
        catalog_path=_ARRAYS + " catalog" if src is None else src.catalog_path,
        accounting=accounting,
    )
