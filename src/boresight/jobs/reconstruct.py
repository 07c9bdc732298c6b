"""``boresight reconstruct``: telescope attitude from the star trackers and a calibration ([SB] Sec. 7).

:func:`reconstruct` is the in-memory entry (``docs/api.md``): star-tracker records as
:class:`~boresight.jobs.inputs.TrackerTelemetry`, the instrument, and a calibration (a
:class:`~boresight.jobs.calibrate.CalibrationOutcome`, or q_VA, its covariance and each head's q_TA);
it writes nothing and returns the same immutable :class:`ReconstructionOutcome` (read-only arrays)
without paths. :func:`reconstruct_run` is the run-directory entry, on the same core:

:func:`reconstruct_run` reads a run directory's ``instrument.toml`` and ``star_trackers.csv``
(``docs/formats.md``; the telescope, orbit and catalog files are not needed) and a calibration report
directory (``alignment.apm``: q_VA and each head's q_TA with covariances; ``result.json``, when
present, for the cluster settings the calibration used; the smoother window is the pass's own,
:func:`pass_cluster_settings`), runs
:func:`boresight.calibration.reconstruction.reconstruct_attitude` at the requested times and writes

* ``OUT`` — a CCSDS AEM 2.0 (KVN), one segment ``GCRF`` → ``INSTRUMENT_1`` (the CCD frame V, its SANA
  name), ``ATTITUDE_TYPE = QUATERNION/ANGVEL``, ``ANGVEL_FRAME = INSTRUMENT_1`` (ω_VI_V in deg/s), epochs in
  the run's time scale (:mod:`boresight.io.aem`);
* ``OUT`` with the suffix ``.csv`` — format ``boresight-attitude-csv`` version 1: a ``#`` header (format,
  version, time scale, epoch, frames, quaternion convention, covariance convention, records), then
  ``t_s,q0,q1,q2,q3,omega_v1_rad_s,omega_v2_rad_s,omega_v3_rad_s,sigma_v1_arcsec,sigma_v2_arcsec,
  sigma_v3_arcsec,cov_11_rad2,cov_12_rad2,cov_13_rad2,cov_22_rad2,cov_23_rad2,cov_33_rad2,extrapolated``
  (the 3x3 covariance of ``δv = rotvec(compose(q_true, conj(q_est)))`` in V axes; ``extrapolated`` 0/1).

* a report directory (``report_dir``, default ``OUT`` without its suffix plus ``_report``) like the
  other jobs': ``figures/attitude_error_budget.png`` (the per-sample 1σ of the roll about the line of
  sight and of the tilt of it over time, split into its star-tracker and alignment parts, and the
  error against the truth when ``truth_path`` is given), ``result.json`` (format name
  ``boresight-reconstruct`` under the report convention header, :mod:`boresight.io.report`) and
  ``index.html`` (:func:`boresight.io.report.write_index_html`).

All files are written atomically, numbers with ``repr``; nothing reads the clock (``CREATION_DATE``
defaults to the run epoch's date and time), so the same inputs give the same bytes.

Earth orientation: q_VI is relative to the GCRS axes and does not depend on UT1 − UTC or polar
motion; no Earth-fixed frame is used here. ``eop`` (an IERS file or series) is recorded in the report
over the reconstructed period, for whoever turns q_VI into Earth-fixed pointing; without it the
report states that zero is the default and its size (:mod:`boresight.jobs.earth_orientation`).

Times: ``start_s/stop_s/step_s`` (``start + k·step``, stop included), an explicit list (``times``), or
by default every smoothed stretch of tracker data at 1 s. A time outside the data or in a gap is a
:class:`~boresight.errors.DataRangeError` unless ``extrapolate_s`` allows it. A ``--times FILE`` is a
CSV with optional ``# epoch: ...`` / ``# time_scale: ...`` header lines (checked against the run),
the column line ``t_s`` and one strictly increasing time per line.
"""

import dataclasses
import pathlib

import numpy as np

from ..constants import ARCSEC, DEG
from ..errors import InputError, ParseError
from ._frozen import freeze_fields

__all__ = [
    "PASS_SMOOTHER_WINDOW",
    "ReconstructionOutcome",
    "default_report_dir",
    "pass_cluster_settings",
    "read_calibration",
    "read_times_file",
    "reconstruct",
    "reconstruct_run",
]

PASS_SMOOTHER_WINDOW = 121
"""Default cluster smoother window of a pass [samples]: 15 s at 8 Hz (:func:`pass_cluster_settings`)."""
CSV_FORMAT = "boresight-attitude-csv"
CSV_COLUMNS = (
    "t_s", "q0", "q1", "q2", "q3", "omega_v1_rad_s", "omega_v2_rad_s", "omega_v3_rad_s",
    "sigma_v1_arcsec", "sigma_v2_arcsec", "sigma_v3_arcsec",
    "cov_11_rad2", "cov_12_rad2", "cov_13_rad2", "cov_22_rad2", "cov_23_rad2", "cov_33_rad2", "extrapolated",
)  # fmt: skip
_COV_IJ = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


@dataclasses.dataclass(frozen=True)
class ReconstructionOutcome:
    """What :func:`reconstruct_run` (or :func:`reconstruct`) computed and wrote; immutable.

    Attributes
    ----------
    reconstruction : boresight.calibration.reconstruction.Reconstruction
    heads_excluded : tuple of (int, str)
        Heads of the run not fused, with the reason (``no_calibrated_mount``, ``never_valid``).
    settings : dict
        Cluster settings used (``max_gap_s``, ``max_rate_deg_s``, ``smoother_window``, ``smoother_order``)
        and where they came from.
    aem_path, csv_path : str
    report_dir : str
        The report directory written.
    body : dict
        Its ``result.json`` body.
    paths : tuple of str
        Every file written (AEM, CSV, figures, result.json, index.html); for :func:`reconstruct`
        the paths are empty and ``body`` is empty.
    """

    reconstruction: object
    heads_excluded: tuple
    settings: dict
    aem_path: str
    csv_path: str
    report_dir: str = ""
    body: dict = dataclasses.field(default_factory=dict)
    paths: tuple = ()

    def __post_init__(self):
        freeze_fields(self)


def _declared_systematics(inst, specs):
    """The heads' spec-sheet slow errors and time tags (``docs/formats.md``), read as calibrate reads them."""
    ms = 1e-3
    common = float(getattr(inst.cluster, "time_tag_common_sigma_ms", 0.0)) * ms
    tt = np.array([float(getattr(h, "time_tag_sigma_ms", 0.0)) for h in specs]) * ms
    return {
        "slow_error_sigma": np.array([float(getattr(h, "slow_error_sigma_arcsec", 0.0)) for h in specs])
        * ARCSEC,
        "time_tag_sigma": np.sqrt(np.clip(tt**2 - common**2, 0.0, None)),
        "time_tag_common_sigma": common,
    }


def read_calibration(report_dir):
    """q_VA, its covariance, ``{head index: q_TA}`` and the cluster settings of a report directory."""
    from ..io.apm import read_apm
    from ..io.calibration_report import read_result_cluster_settings

    report = pathlib.Path(report_dir)
    apm_path = report / "alignment.apm"
    if not apm_path.is_file():
        raise ParseError("missing alignment.apm (the calibration report's fixed rotations)", path=apm_path)
    apm = read_apm(apm_path)
    try:
        va = apm.rotation("V", "A")
    except KeyError:
        raise ParseError("no q_VA block (the CCD frame V relative to the cluster frame A)",
                         path=apm_path, field="QUAT_START") from None  # fmt: skip
    if va.cov_rad2 is None:
        raise ParseError("the q_VA block has no covariance (boresight: covariance_rad2_row* comments)",
                         path=apm_path, field="covariance_rad2_row1")  # fmt: skip
    q_TA = {
        int(r.frame[1:]) - 1: np.array(r.q)
        for r in apm.rotations
        if r.frame.startswith("T") and r.relative_to == "A"
    }
    settings = {**_cluster_settings(None), "source": "defaults (no result.json)"}
    res_path = report / "result.json"
    if res_path.exists() or res_path.is_symlink():
        settings.update(read_result_cluster_settings(res_path))
        settings["source"] = str(res_path)
    return np.array(va.q), np.array(va.cov_rad2), q_TA, settings


def pass_cluster_settings(settings, window=None):
    """The calibration's cluster settings with this pass's own smoother window.

    The window is the job's choice, not the calibration's: it sets the noise and the edge behaviour
    of the pass's cluster attitude, not the frame A. The calibration smooths over 50 s by default, so
    that the column drift has the rate it needs (docs/accuracy.md); a pass is often a minute of data,
    where every fit of a 50-s window is an edge fit that does not follow the motion, so it takes
    ``window`` or by default :data:`PASS_SMOOTHER_WINDOW`. ``window`` is an odd integer in
    5 .. 100001 above the smoother order. The calibration's window is kept as
    ``calibration_smoother_window``.
    """
    if window is None:
        window, why = PASS_SMOOTHER_WINDOW, "the pass default"
    else:
        why = "given to this job"
    ok = isinstance(window, (int, np.integer)) and not isinstance(window, bool)
    if not ok or window % 2 == 0 or not 5 <= window <= 100001 or window <= settings["smoother_order"]:
        raise InputError(
            f"smoother window {window!r}: expected an odd integer in 5 .. 100001 above the smoother order "
            f"{settings['smoother_order']}"
        )
    return {
        **settings,
        "smoother_window": int(window),
        "calibration_smoother_window": settings["smoother_window"],
        "source": f"{settings['source']}; smoother_window {int(window)} {why}",
    }


def read_times_file(path, epoch=None, time_scale=None):
    """Query times [s] from a times CSV (module docstring); ParseError naming file, line and field."""
    from .._lexing import check_columns, check_increasing, parse_header, parse_records, read_text_lines
    from ..frames.time import Epoch

    path = pathlib.Path(path)
    lines = read_text_lines(path)
    header, k = parse_header(path, lines, ("epoch", "time_scale"), ())
    check_columns(path, k + 1, lines[k], ("t_s",))
    if time_scale is not None and "time_scale" in header.values:
        header.require("time_scale", (time_scale,))
    if epoch is not None and "epoch" in header.values:
        try:
            other = Epoch.from_iso(header.values["epoch"], header.values.get("time_scale", epoch.scale))
        except InputError as exc:
            raise header.error("epoch", str(exc)) from None
        if abs(epoch.seconds_until(other)) > 1e-6:
            raise header.error(
                "epoch", f"not the run's epoch {epoch.iso(9)}: the times would count from another origin"
            )
    floats, _, line_no = parse_records(path, lines, k + 1, ("t_s",), "f")
    if floats.shape[0] == 0:
        raise ParseError("no times after the column line", path=path, line=k + 1, field="t_s")
    t = floats[:, 0]
    bad = ~np.isfinite(t) | (np.abs(t) > 1e11)
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        raise ParseError("time out of range (|t_s| <= 1e11)", path=path, line=int(line_no[j]), field="t_s")
    check_increasing(t, line_no, path)
    return t


def _output_paths(out_path):
    out = pathlib.Path(out_path)
    aem = out if out.suffix else out.with_suffix(".aem")
    return aem, aem.with_suffix(".csv")


def _csv_text(rec, epoch_text, time_scale):
    n = rec.t_s.size
    head = [
        f"# format: {CSV_FORMAT}",
        "# format_version: 1",
        f"# time_scale: {time_scale}",
        f"# epoch: {epoch_text}",
        "# frames: V = CCD frame (v1 = -s1), I = GCRS axes; omega_VI_V in V axes",
        "# quaternion: scalar-first, passive, q_VI: v_V = C(q) v_I",
        "# covariance: of rotvec(compose(q_true, conj(q_est))) in V axes [rad^2]",
        f"# records: {n}",
        ",".join(CSV_COLUMNS),
    ]
    sig = rec.sigma_arcsec
    cols = [rec.t_s[:, None], rec.q_VI, rec.omega_VI_V, sig] + [
        rec.cov_V[:, i, j][:, None] for i, j in _COV_IJ
    ]
    vals = np.concatenate(cols, axis=1)
    body = [
        ",".join(repr(float(x)) for x in row) + f",{int(e)}"
        for row, e in zip(vals, rec.extrapolated, strict=True)
    ]
    return "\n".join(head + body) + "\n"


def default_report_dir(out_path):
    """The report directory of an ``OUT`` AEM path: ``OUT`` without its suffix, plus ``_report``."""
    aem, _ = _output_paths(out_path)
    return aem.with_name(aem.stem + "_report")


def _cluster_settings(config):
    from .calibrate.config import CalibrationConfig

    d = CalibrationConfig() if config is None else config
    if not isinstance(d, CalibrationConfig):
        raise InputError(f"config must be a CalibrationConfig, got {type(d).__name__}")
    return {
        "max_gap_s": d.cluster_max_gap_s,
        "max_rate_deg_s": d.cluster_max_rate_deg_s,
        "smoother_window": d.smoother_window,
        "smoother_order": d.smoother_order,
    }


def _query(times, start_s, stop_s, step_s):
    from ..calibration.reconstruction import query_times

    if times is not None or start_s is not None or stop_s is not None or step_s is not None:
        return query_times(start_s, stop_s, step_s, times)
    return None


def _head_rotations_block(head_rotations, ids):
    """The (3n, 3n) block of the q_VT joint covariance ``(heads, J)`` for the heads ``ids``, or None
    when there is none or a head is missing from it."""
    if head_rotations is None:
        return None
    heads, J = head_rotations
    heads = [int(h) for h in heads]
    if not all(i in heads for i in ids):
        return None
    rows = np.concatenate([np.arange(3) + 3 * heads.index(i) for i in ids])
    return np.asarray(J, dtype=np.float64)[np.ix_(rows, rows)]


def _report_head_rotations(calibration_dir, q_VA):
    """``(heads, J)`` of a calibration report's result.json when its q_VT_p belong to the q_VA read
    (a calibrate report of the direct solve); None otherwise (no result.json, refine's, windows route)."""
    from ..io.calibration_report import read_result_head_rotations

    path = pathlib.Path(calibration_dir) / "result.json"
    found = read_result_head_rotations(path) if path.is_file() else None
    if found is None:
        return None
    heads, J, q_direct = found
    d = np.asarray(q_direct, dtype=np.float64)
    if min(np.max(np.abs(d - q_VA)), np.max(np.abs(d + q_VA))) > 1e-12:
        return None
    return heads, J


def _reconstruct_heads(
    heads, inst, q_VA, cov_VA, q_TA, settings, t_query, extrapolate_s, head_rotations=None
):
    """The reconstruction from validated heads (:class:`~boresight.io.readers.HeadData`); the exclusions."""
    from ..calibration.reconstruction import DeclaredErrors, reconstruct_attitude

    use, excluded = [], []
    for h in heads:
        if h.index not in q_TA:
            excluded.append((h.index, "no_calibrated_mount"))
        elif not np.any(h.use):
            excluded.append((h.index, "never_valid"))
        else:
            use.append(h)
    if len(use) < 2:
        raise InputError(
            f"{len(use)} head(s) with data and a calibrated mount (excluded: {excluded}); the cluster "
            "attitude needs two"
        )
    specs = [inst.head(h.index) for h in use]
    J = _head_rotations_block(head_rotations, [h.index for h in use])
    settings["alignment_covariance"] = (
        "q_VA alone (no q_VT joint covariance for these heads: head-mount errors not included)"
        if J is None
        else "q_VT_p joint covariance through the fusion weights (head-mount errors included)"
    )
    rec = reconstruct_attitude(
        [h.t_s for h in use],
        [h.q_TI for h in use],
        [h.use for h in use],
        np.array([q_TA[h.index] for h in use]),
        np.array([s.sigma_cross_arcsec for s in specs]) * ARCSEC,
        np.array([s.sigma_roll_arcsec for s in specs]) * ARCSEC,
        q_VA,
        cov_VA,
        t_query,
        head_ids=[h.index for h in use],
        head_names=[h.name for h in use],
        extrapolate_s=extrapolate_s,
        max_gap=settings["max_gap_s"],
        max_rate=settings["max_rate_deg_s"] * DEG,
        window=int(settings["smoother_window"]),
        order=int(settings["smoother_order"]),
        declared=DeclaredErrors(**_declared_systematics(inst, specs), cov_VT_joint=J),
    )
    return rec, tuple(excluded)


def reconstruct(
    trackers,
    instrument,
    calibration=None,
    *,
    q_VA=None,
    cov_VA=None,
    q_TA=None,
    config=None,
    times=None,
    start_s=None,
    stop_s=None,
    step_s=None,
    extrapolate_s=0.0,
    smoother_window=None,
):
    """Reconstruct q_VI(t), ω_VI_V(t) and their covariance from arrays; nothing is written.

    Parameters
    ----------
    trackers : TrackerTelemetry
        The star-tracker records (:mod:`boresight.jobs.inputs`; the reader's per-head rules apply).
    instrument : boresight.io.instrument_reader.InstrumentDescription
        Heads (noise) and the epoch of every ``t_s``.
    calibration : CalibrationOutcome, optional
        The calibration to use (its q_VA with covariance, and the q_TA of the heads it used); or give
    q_VA : array_like, shape (4,)
        V relative to the cluster frame A (scalar first, passive),
    cov_VA : array_like, shape (3, 3)
        its covariance [rad², V axes],
    q_TA : Mapping[int, array_like of shape (4,)]
        and each calibrated head's q_TA by head index.
    config : CalibrationConfig, optional
        The cluster settings (gap, rate, smoother order) the calibration used; default the defaults.
    times, start_s, stop_s, step_s, extrapolate_s, smoother_window
        As for :func:`reconstruct_run`.

    Returns
    -------
    ReconstructionOutcome
        Immutable; ``aem_path``, ``csv_path``, ``report_dir`` empty, ``paths`` and ``body`` empty.
    """
    from .inputs import TrackerTelemetry, star_tracker_data

    head_rotations = None
    if not isinstance(trackers, TrackerTelemetry):
        raise InputError(f"trackers must be a TrackerTelemetry, got {type(trackers).__name__}")
    if calibration is not None:
        if q_VA is not None or cov_VA is not None or q_TA is not None:
            raise InputError("reconstruct: give either calibration or q_VA, cov_VA and q_TA, not both")
        q_VA, cov_VA = calibration.q_VA.q, calibration.q_VA.cov
        q_TA = {p: e.q for p, e in zip(calibration.heads_used, calibration.q_TA, strict=True)}
        if np.array_equal(calibration.q_VA.q, calibration.q_VA_direct.q):  # the q_VT_p's solve
            head_rotations = (calibration.q_VT.heads, calibration.q_VT.cov_joint)
    elif q_VA is None or cov_VA is None or q_TA is None:
        raise InputError("reconstruct: give calibration=, or all of q_VA, cov_VA and q_TA")
    q_VA = np.array(q_VA, dtype=np.float64)
    cov_VA = np.array(cov_VA, dtype=np.float64)
    if q_VA.shape != (4,) or cov_VA.shape != (3, 3):
        raise InputError(
            f"expected q_VA of shape (4,) and cov_VA (3, 3), got {q_VA.shape} and {cov_VA.shape}"
        )
    q_TA = {int(k): np.array(v, dtype=np.float64) for k, v in dict(q_TA).items()}
    settings = pass_cluster_settings({**_cluster_settings(config), "source": "config"}, smoother_window)
    st = star_tracker_data(trackers, instrument, "<arrays> trackers")
    t_query = _query(times, start_s, stop_s, step_s)
    rec, excluded = _reconstruct_heads(
        st.heads, instrument, q_VA, cov_VA, q_TA, settings, t_query, extrapolate_s, head_rotations
    )
    return ReconstructionOutcome(rec, excluded, settings, "", "")


def _read_run_trackers(run_dir, telemetry_map):
    """The run directory's path, its instrument and its star-tracker records (sorted, deduplicated)."""
    from ..io.readers import read_instrument
    from ..io.run_reader import read_run_star_trackers, run_telemetry_map

    run = pathlib.Path(run_dir)
    if not run.is_dir():
        raise ParseError("not a run directory", path=run)
    inst = read_instrument(run / "instrument.toml")
    tmap = run_telemetry_map(run, telemetry_map)
    return run, inst, read_run_star_trackers(run, inst, tmap, sort=True, dedupe=True)


def _attitude_message(rec, time_scale, epoch_text, extrapolate_s, creation_date):
    """The AEM of a reconstruction: one segment GCRF → the CCD frame V, quaternion and rate, with the
    heads used, the extrapolated samples and the reconstruction's warnings in its comments."""
    from ..io.aem import AemSegment, AttitudeEphemerisMessage
    from ..io.aem_message import aem_frame_name

    t_ref = epoch_text.rstrip("Z")
    n_ext = int(rec.extrapolated.sum())
    comments = [f"q_VI from star trackers {list(rec.heads_used)} with the calibrated q_VA and q_TA"]
    comments.append("per-sample 3x3 covariance (V axes) in the CSV beside this file")
    if n_ext:
        comments.append(f"{n_ext} sample(s) extrapolated beyond the tracker data (bound {extrapolate_s} s)")
    comments += list(rec.warnings)  # fused samples left out because the heads disagree
    seg = AemSegment(
        ref_frame_a="GCRF",
        ref_frame_b=aem_frame_name("V"),
        time_system=time_scale,
        t_ref=t_ref,
        t_s=rec.t_s,
        q=rec.q_VI,
        attitude_type="QUATERNION/ANGVEL",
        angvel_deg_s=rec.omega_VI_V / DEG,
        angvel_frame=aem_frame_name("V"),
        comments=tuple(comments),
    )
    return AttitudeEphemerisMessage(
        creation_date=creation_date or t_ref.split(".")[0],
        segments=(seg,),
        comments=("boresight reconstruct: telescope CCD frame attitude and rate",),
    )


def reconstruct_run(
    run_dir,
    calibration_dir,
    out_path,
    *,
    times=None,
    start_s=None,
    stop_s=None,
    step_s=None,
    extrapolate_s=0.0,
    creation_date=None,
    report_dir=None,
    truth_path=None,
    eop=None,
    figures=True,
    telemetry_map=None,
    smoother_window=None,
):
    """Reconstruct q_VI(t), ω_VI_V(t) and their covariance; write the AEM and the CSV (module docstring).

    Parameters
    ----------
    run_dir : path-like
        Run directory (``instrument.toml``, ``star_trackers.csv``).
    calibration_dir : path-like
        Calibration report directory (``alignment.apm``, optionally ``result.json``).
    out_path : path-like
        The AEM to write (``.aem`` added when there is no suffix); the CSV goes beside it.
    times : array_like, optional
        Explicit query times [s after the run epoch]; or ``start_s``, ``stop_s``, ``step_s``; default
        every smoothed stretch of data at 1 s.
    extrapolate_s : float
        How far [s] beyond the data a time may lie (default 0: refused).
    creation_date : str, optional
        ``CREATION_DATE`` of the AEM (default: the run epoch to the second).
    report_dir : path-like, optional
        The report directory (default :func:`default_report_dir` of ``out_path``).
    truth_path : path-like, optional
        A simulator's ``truth.json`` of this run: the report then holds the error against it.
    eop : EarthOrientation or path-like, optional
        Earth orientation to record for the period (an IERS finals2000A / C04 file or a series);
        q_VI does not depend on it.
    figures : bool
        Write the error-budget figure (default True).
    telemetry_map : path-like, optional
        Telemetry mapping file (default ``RUN_DIR/telemetry.toml`` when present; docs/flight-data.md).
    smoother_window : int, optional
        The cluster smoother's window [samples] for this pass (default :data:`PASS_SMOOTHER_WINDOW`,
        whatever the calibration's; :func:`pass_cluster_settings`).

    Returns
    -------
    ReconstructionOutcome

    Raises
    ------
    ParseError
        A missing, malformed or inconsistent input file.
    DataRangeError
        A time outside the data or in a gap (beyond ``extrapolate_s``).
    InputError
        Other unusable input (fewer than two calibrated heads with data ...).
    """
    from .._atomic import write_text_atomic
    from ..frames.eop import EarthOrientation
    from ..io.aem import aem_text
    from ..io.report import ReportHeader
    from .earth_orientation import eop_record, read_eop_file
    from .reconstruct_report import error_budget, report_body, truth_errors, write_reconstruct_report

    if eop is not None and not isinstance(eop, EarthOrientation):
        eop = read_eop_file(eop)
    run, inst, st = _read_run_trackers(run_dir, telemetry_map)
    q_VA, cov_VA, q_TA, settings = read_calibration(calibration_dir)
    settings = pass_cluster_settings(settings, smoother_window)
    rec, excluded = _reconstruct_heads(
        st.heads, inst, q_VA, cov_VA, q_TA, settings, _query(times, start_s, stop_s, step_s), extrapolate_s,
        _report_head_rotations(calibration_dir, q_VA),
    )  # fmt: skip
    epoch_text = st.header["epoch"]
    msg = _attitude_message(rec, inst.time_scale, epoch_text, extrapolate_s, creation_date)
    aem_path, csv_path = _output_paths(out_path)
    # the truth file and the EOP series are checked before the first file is written, so that a
    # refusal there writes nothing
    err = None if truth_path is None else truth_errors(truth_path, inst.epoch, rec)
    eop_info = eop_record(eop, inst.epoch, float(rec.t_s[0]), float(rec.t_s[-1]))
    write_text_atomic(aem_path, aem_text(msg))
    write_text_atomic(csv_path, _csv_text(rec, epoch_text, inst.time_scale))
    budget = error_budget(rec, cov_VA, err)
    rep = pathlib.Path(default_report_dir(out_path) if report_dir is None else report_dir)
    body = report_body(
        run,
        calibration_dir,
        aem_path.name,
        csv_path.name,
        rec,
        settings,
        excluded,
        budget,
        eop_info,
        CSV_FORMAT,
    )
    header = ReportHeader(epoch=inst.epoch.iso(9), time_scale=inst.time_scale)
    paths = [str(aem_path), str(csv_path), *write_reconstruct_report(rep, header, body, rec, budget, figures)]
    return ReconstructionOutcome(
        rec, tuple(excluded), settings, str(aem_path), str(csv_path), str(rep), body, tuple(paths)
    )
