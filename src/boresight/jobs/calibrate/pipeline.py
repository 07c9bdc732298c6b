"""The ACAC calibration pipeline end to end: ``boresight calibrate`` ([SB] Sec. 5-6).

Two entries share one chain of stages. :func:`calibrate` takes the inputs in memory
(:class:`~boresight.jobs.inputs.CalibrationInputs`: arrays in frozen dataclasses, ``docs/api.md``) and
writes nothing unless given a ``report_dir``; :func:`calibrate_run` is :func:`~boresight.jobs.inputs.load_run`
(a run directory in the documented formats, ``docs/formats.md``; never ``truth.json``), then the same
stages, then the report directory (:mod:`.report`):

1. **Load and account** — :func:`boresight.io.readers.read_run` (``sort=True, dedupe=True``, and
   ``strict=False`` unless asked: a record-level defect rejects that record, counted by reason) into
   :class:`~boresight.jobs.inputs.CalibrationInputs`; for the stages, the inputs become the validated
   run again with the per-head rules of the star-tracker reader (:func:`boresight.jobs.inputs.run_data`).
2. **Cluster attitude** ([SB] Sec. 6) — the heads onto the union of their time tags
   (:func:`~boresight.calibration.resample_heads`); the heads that ever share a valid sample form
   the overlap graph, and its largest connected component is used (a head never valid, or never
   valid together with the others, is *excluded and reported*: its mount relative to the others is
   unobservable); per-head mounts relative to A (:func:`~boresight.calibration.estimate_mounts_gridded`),
   where A is the chordal mean of the **used** heads' body frames; fusion with full 3x3 weights
   (:func:`~boresight.calibration.fuse_heads`), the paper's limited two-boresight case beside it
   (:func:`~boresight.calibration.fuse_boresights`); the smoothed model
   :class:`~boresight.calibration.attitude_errors.ClusterAttitudeModel` on the segments long enough
   for its window.
3. **Star identification** — :func:`~boresight.calibration.star_id.identify_stars` with the nominal
   geometry and the nominal alignment ``q_VA0 = Q_VS0 ∘ q_SB0`` (A = B nominally).
4. **Moving windows** ([SB] Sec. 5) — :func:`~boresight.calibration.windows.moving_windows` on the
   matched transits, SG filtering of the window sequence.
5. **Alignment** — the direct GLS solve over all transits (positions and column drifts, with the
   systematic errors of the cluster attitude — mounts, declared tracker time tags and slow errors —
   in its covariance: :mod:`boresight.calibration.cluster_systematics`), the positions-only solve
   and the paper's window route; the gauge-free q_VT_p per head; q_SA for the declared q_VS; the
   per-head q_TA; the sensitivity of q_VA to a tracker time-tag offset (degenerate with the
   scan-axis component of q_VA for a constant-rate scan: its declared prior is propagated).

``[cluster] heads`` restricts the heads used (the others are reported as ``not_selected``); A is then
the chordal mean of the used heads' body frames, so q_VA from different head sets differ by the
difference of those frames (tens of arcsec with 30" mount errors).

Every estimate carries its 3x3 covariance; for a simulated run with its truth, the report adds the
independent Cramér-Rao bound of the simulator's model (:mod:`boresight.simulation.fisher`). Every
stream is accounted (in = used + Σ rejected[reason]).
"""

import dataclasses
import time

from ...errors import InputError
from ..inputs import CalibrationInputs, load_run, run_data
from .config import CalibrationConfig, read_config
from .report import outcome, result_body, write_report
from .results import StageResults
from .stages import (
    matched_transits,
    nominal_geometry,
    q_TA_estimates,
    stage_alignment,
    stage_cluster,
    stage_star_id,
)

__all__ = ["STAGES", "calibrate", "calibrate_run", "calibration_stages", "run_stages"]

STAGES = ("load", "cluster", "star_id", "windows", "alignment", "report")


def _config(config):
    if config is None:
        return CalibrationConfig()
    if not isinstance(config, CalibrationConfig):
        return read_config(config)
    return config


def run_stages(run_dir, *, config=None, progress=None, strict=False, telemetry_map=None):
    """Stages 1-5 on a run directory without writing anything; returns :class:`StageResults`.

    ``strict`` makes a record-level defect of an input file (the telemetry, the orbit table, the
    catalog) an error instead of a rejected, counted record (:func:`boresight.io.readers.read_run`).
    """
    if config is not None and not isinstance(config, CalibrationConfig):
        raise InputError(f"config must be a CalibrationConfig, got {type(config).__name__}")
    return _chain(
        lambda: run_data(load_run(run_dir, strict=strict, telemetry_map=telemetry_map)),
        _config(config),
        progress,
    )


def calibration_stages(inputs, *, config=None, progress=None):
    """Stages 1-5 on :class:`~boresight.jobs.inputs.CalibrationInputs`; returns :class:`StageResults`."""
    return _chain(lambda: run_data(inputs), _config(config), progress)


def _chain(load, cfg, progress):
    """The stages after ``load()`` (the run to calibrate, :func:`boresight.jobs.inputs.run_data`)."""
    timings = {}
    n = len(STAGES)

    def step(k, name):
        if progress is not None:
            progress(name, k, n)
        return time.perf_counter()

    t0 = step(0, "load")
    run = load()
    if run.accounting["telescope_stars"].repaired.get("drift_absent"):  # docs/flight-data.md
        cfg = dataclasses.replace(cfg, alignment_use_drift=False)  # no drift column: positions only
    geometry = nominal_geometry(run.instrument)
    t1 = step(1, "cluster")
    timings["load"] = t1 - t0
    cluster = stage_cluster(run, cfg)
    _check_transits_inside(run, cluster)
    t2 = step(2, "star_id")
    timings["cluster"] = t2 - t1
    res = stage_star_id(run, geometry, cluster, cfg)
    tr, rows = matched_transits(run, geometry, res, cfg)
    t3 = step(3, "alignment")
    timings["star_id"] = t3 - t2
    al = stage_alignment(run, geometry, cluster, tr, cfg)
    q_TA = q_TA_estimates(cluster, run.instrument)
    t4 = time.perf_counter()
    timings["windows"] = al.windows_time_s
    timings["alignment"] = t4 - t3 - timings["windows"]
    return StageResults(
        run=run,
        config=cfg,
        geometry=geometry,
        cluster=cluster,
        star_id=res,
        transits=tr,
        matched_rows=rows,
        windows=al.windows,
        q_VI_smoothed=al.q_VI_smoothed,
        estimates=al.estimates,
        head_rotations=al.head_rotations,
        drift_info=al.drift_info,
        windows_info=al.windows_info,
        q_TA=q_TA,
        warnings=(*cluster.warnings, *res.warnings, *al.warnings),
        timings_s=timings,
        sensitivity=al.sensitivity,
    )


def _check_transits_inside(run, cluster):
    """An InputError when no telescope registration lies inside a segment of the cluster model."""
    import numpy as np

    tel = run.telescope
    segs = cluster.model.smoother.accounting.segments
    inside = np.zeros(tel.t_s.size, bool)
    for _, _, a, b in segs:
        inside |= (tel.t_s >= a) & (tel.t_s <= b)
    if not np.any(inside):
        span = ", ".join(f"{a:.3f}..{b:.3f}" for _, _, a, b in segs[:4]) + (" ..." if len(segs) > 4 else "")
        tel_span = f"{tel.t_s.min():.3f}..{tel.t_s.max():.3f} s" if tel.t_s.size else "none"
        raise InputError(
            f"none of the {tel.t_s.size} telescope registrations of {tel.path} (t_s {tel_span}) lies "
            f"inside the fused star-tracker data (t_s {span} s): the files are not of the same run "
            "or their time tags differ; nothing to calibrate"
        )


def _outcome(st):
    """The :class:`CalibrationOutcome` of the stages when no report is written (nothing touches the disk)."""
    return outcome(st, result_body(st, None))


def calibrate(
    inputs=None,
    *,
    trackers=None,
    telescope=None,
    instrument=None,
    orbit=None,
    catalog=None,
    config=None,
    report_dir=None,
    truth_path=None,
    progress=None,
):
    """Calibrate from arrays: the in-memory entry of the job (``docs/api.md``).

    Parameters
    ----------
    inputs : CalibrationInputs, optional
        All inputs at once (e.g. from :func:`boresight.jobs.inputs.load_run`); otherwise give the parts:
    trackers : TrackerTelemetry
    telescope : TelescopeTransits
    instrument : boresight.io.instrument_reader.InstrumentDescription
    orbit : boresight.frames.orbit.Orbit
        E.g. :class:`boresight.frames.ephemeris_table.EphemerisTable` from arrays, on the instrument's epoch.
    catalog : boresight.sky.catalog.Catalog
    config : CalibrationConfig or path-like, optional
        Settings (default :class:`CalibrationConfig`).
    report_dir : path-like, optional
        Write the report directory there (as :func:`calibrate_run` does); default: nothing is written.
    truth_path : path-like, optional
        A simulator's ``truth.json`` for the report (only with ``report_dir``).
    progress : callable, optional
        ``progress(stage, k, n)`` as for :func:`calibrate_run`.

    Returns
    -------
    CalibrationOutcome
        Immutable: read-only arrays, read-only dicts, frozen dataclasses. Without ``report_dir`` its
        ``report_dir`` is ``""`` and ``paths`` is empty.

    Raises
    ------
    InputError
        Inputs of the wrong kind or shape, or data that cannot be calibrated.
    """
    parts = {"trackers": trackers, "telescope": telescope, "instrument": instrument, "orbit": orbit,
             "catalog": catalog}  # fmt: skip
    if inputs is None:
        missing = [k for k, v in parts.items() if v is None]
        if missing:
            raise InputError(f"calibrate: give inputs=CalibrationInputs(...) or all parts; missing {missing}")
        inputs = CalibrationInputs(**parts)
    elif any(v is not None for v in parts.values()):
        raise InputError("calibrate: give either inputs or its parts (trackers=..., ...), not both")
    if truth_path is not None and report_dir is None:
        raise InputError("calibrate: truth_path goes into the report; give report_dir too")
    st = _chain(lambda: run_data(inputs), _config(config), progress)
    st = dataclasses.replace(st, earth_orientation=_earth_orientation(None, st.run))  # orbit given in GCRS
    return _finish(st, report_dir, truth_path, progress)


def _finish(st, report_dir, truth_path, progress):
    if progress is not None:
        progress("report", len(STAGES) - 1, len(STAGES))
    t0 = time.perf_counter()
    outcome = _outcome(st) if report_dir is None else write_report(st, report_dir, truth_path=truth_path)
    timings = dict(st.timings_s)
    timings["report"] = time.perf_counter() - t0
    if progress is not None:
        progress("done", len(STAGES), len(STAGES))
    return dataclasses.replace(outcome, timings_s=timings)


def _earth_orientation(eop, run):
    """What result.json says of the Earth orientation: used only to put an SP3 (Earth-fixed) orbit in
    GCRS and for a TLE's UT1; star directions and a GCRS orbit (csv, OEM) do not depend on it."""
    from ..earth_orientation import eop_record

    source = (getattr(run.orbit, "metadata", None) or {}).get("orbit_source")
    t = run.telescope.t_s
    used = source in ("sp3", "tle")
    if not used:
        return {
            "used": False,
            "source": None if eop is None else eop.describe(),
            "note": "not used: the orbit is inertial (GCRS) and the star directions do not depend on the "
            "Earth's orientation",
        }
    rec = eop_record(eop, run.instrument.epoch, float(t.min()), float(t.max()))
    if eop is None:  # what zero EOP costs here: the orbit's position, not the star directions
        rec["note"] = (
            f"no EOP file given: UT1 - UTC and polar motion taken as zero for the {source} orbit's "
            f"rotation into GCRS; its position errs by up to {rec['max_equator_shift_m']:.0f} m, which "
            "changes the orbital aberration by < 0.001 arcsec (give --eop FILE to remove it)"
        )
    return {"used": True, **rec}


def calibrate_run(
    run_dir,
    report_dir,
    *,
    config=None,
    truth_path=None,
    progress=None,
    strict=False,
    telemetry_map=None,
    eop=None,
):
    """Calibrate a run directory and write the report directory.

    Parameters
    ----------
    run_dir : path-like
        A run directory in the formats of ``docs/formats.md`` (``truth.json`` is never read from it).
    report_dir : path-like
        Created if needed; receives ``figures/*.png``, ``result.json``, ``alignment.apm``,
        ``residuals.csv`` and ``index.html`` (in that order, each atomically).
    config : CalibrationConfig or path-like, optional
        Settings (a config TOML path is read with :func:`read_config`); default :class:`CalibrationConfig`.
    truth_path : path-like, optional
        A ``truth.json``: the report then holds the errors against it (and nothing of it otherwise).
    progress : callable, optional
        ``progress(stage, k, n)`` with ``k`` the stages done of ``n = len(STAGES)``: before each
        stage, and ``progress("done", n, n)`` after the report.
    strict : bool
        A record-level defect of an input file (the telemetry, the orbit table, the catalog) is an
        error (default: the record is rejected and counted by reason in the accounting).
    telemetry_map : path-like, optional
        Telemetry mapping file (default ``RUN_DIR/telemetry.toml`` when present; docs/flight-data.md).
    eop : EarthOrientation or path-like, optional
        IERS Earth orientation (finals2000A or EOP C04 file) for an ``orbit.sp3`` (ITRS → GCRS) or
        ``orbit.tle`` (UT1 − UTC); default zero, stated in result.json ``earth_orientation``.

    Returns
    -------
    CalibrationOutcome

    Raises
    ------
    ParseError
        A malformed or inconsistent input file (file, line, field named).
    InputError
        Data that cannot be calibrated (fewer than 2 heads together, too few identified transits).
    """
    from ...frames.eop import EarthOrientation
    from ..earth_orientation import read_eop_file

    if eop is not None and not isinstance(eop, EarthOrientation):
        eop = read_eop_file(eop)
    st = _chain(
        lambda: run_data(load_run(run_dir, strict=strict, eop=eop, telemetry_map=telemetry_map)),
        _config(config),
        progress,
    )
    st = dataclasses.replace(st, earth_orientation=_earth_orientation(eop, st.run))
    return _finish(st, report_dir, truth_path, progress)
