"""The ACAC calibration pipeline end to end: ``boresight calibrate`` ([SB] Sec. 5-6, issue 5).

:func:`calibrate_run` reads a run directory in the documented formats (``docs/formats.md``; never
``truth.json``), runs the five stages and writes the report directory (:mod:`.pipeline_report`):

1. **Load and account** — :func:`boresight.io.readers.read_run` (``sort=True, dedupe=True``).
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
5. **Alignment** — the direct GLS solve over all transits and the paper's window route; the CCD roll
   from the column drift with the motion-induced drift subtracted (``[roll] motion_correction``,
   :func:`~boresight.calibration.ccd_roll.predict_motion_drift`); q_SA; the per-head q_TA; CRLBs;
   the sensitivity of q_VA to a tracker time-tag offset (degenerate with the scan-axis component of
   q_VA for a constant-rate scan: estimated only when the rate variation makes it observable).

``[cluster] heads`` restricts the heads used (the others are reported as ``not_selected``); A is then
the chordal mean of the used heads' body frames, so q_VA from different head sets differ by the
difference of those frames (tens of arcsec with 30" mount errors).

Every estimate carries its 3x3 covariance and, where one exists, the Cramér-Rao bound for the same
geometry and noise. Every stream is accounted (in = used + Σ rejected[reason]).
"""

import dataclasses
import time

import numpy as np

from .errors import InputError
from .pipeline_config import CalibrationConfig, read_config
from .pipeline_stages import (
    ClusterStage,
    RotationEstimate,
    matched_transits,
    nominal_geometry,
    q_TA_estimates,
    stage_alignment,
    stage_cluster,
    stage_star_id,
)

__all__ = ["CalibrationOutcome", "RotationEstimate", "calibrate_run", "read_config", "run_stages"]

STAGES = ("load", "cluster", "star_id", "windows", "alignment", "report")


@dataclasses.dataclass(frozen=True)
class CalibrationOutcome:
    """Everything :func:`calibrate_run` estimated, accounted and wrote.

    Attributes
    ----------
    q_VA : RotationEstimate
        The reported alignment (``[alignment] report``: the direct GLS solve by default).
    q_VA_direct, q_VA_windows : RotationEstimate
        Direct solve over all transits; the paper's window route (honest covariance ``T Σ Tᵀ``).
    q_VA_limited : RotationEstimate or None
        The direct solve on the paper's limited cluster attitude (two boresights, [SB] Sec. 6).
    ccd_roll : dict
        ``theta_arcsec, sigma_arcsec, crlb_arcsec, theta_uncorrected_arcsec, motion_correction, chi2, dof``.
    q_SA : RotationEstimate
    q_TA : tuple of RotationEstimate
        Per used head.
    heads_used, heads_excluded : tuple
        Head indices; ``heads_excluded`` as ``(index, reason)``.
    accounting : dict
        ``{stream: {"in", "used", "rejected"}}`` of every stream.
    star_id : dict
        Counts per reason, consensus support, rejections listed.
    windows : dict
        Moving-window summary.
    cluster : dict
        Fusion summary (full weights vs the limited case).
    warnings : tuple of str
    truth : dict or None
        The comparison with ``truth.json`` (only when a truth file was given).
    paths : tuple of str
        Files written.
    timings_s : dict
        Wall time per stage [s] (not written to result.json: it would break byte reproducibility).
    sensitivity : dict
        Effects that the data cannot resolve, reported instead: ``tracker_time_tag_offset`` (the q_VA
        shift per 10 ms of tracker time-tag offset, whether δt is observable, its estimate and σ;
        :func:`~boresight.calibration.ccd_roll.time_tag_sensitivity`).
    """

    run_dir: str
    report_dir: str
    q_VA: RotationEstimate
    q_VA_direct: RotationEstimate
    q_VA_windows: RotationEstimate
    q_VA_limited: RotationEstimate | None
    ccd_roll: dict
    q_SA: RotationEstimate
    q_TA: tuple
    heads_used: tuple
    heads_excluded: tuple
    accounting: dict
    star_id: dict
    windows: dict
    cluster: dict
    warnings: tuple
    truth: dict | None
    paths: tuple
    timings_s: dict
    sensitivity: dict


# ---------------------------------------------------------------------------------------------- entry
@dataclasses.dataclass(frozen=True)
class StageResults:
    """Intermediate results of :func:`run_stages` (for the report, tests and benchmarks)."""

    run: object
    config: CalibrationConfig
    geometry: object
    cluster: ClusterStage
    star_id: object
    transits: object
    matched_rows: np.ndarray
    windows: object
    q_VI_smoothed: np.ndarray
    estimates: dict
    roll: object
    roll_info: dict
    windows_info: dict
    q_TA: tuple
    warnings: tuple
    timings_s: dict
    sensitivity: dict


def run_stages(run_dir, *, config=None, progress=None):
    """Stages 1-5 without writing anything; returns :class:`StageResults`."""
    from .io.readers import read_run

    cfg = CalibrationConfig() if config is None else config
    if not isinstance(cfg, CalibrationConfig):
        raise InputError(f"config must be a CalibrationConfig, got {type(cfg).__name__}")
    warnings, timings = [], {}
    n = len(STAGES)

    def step(k, name):
        if progress is not None:
            progress(name, k, n)
        return time.perf_counter()

    t0 = step(0, "load")
    run = read_run(run_dir, sort=True, dedupe=True)
    geometry = nominal_geometry(run.instrument)
    t1 = step(1, "cluster")
    timings["load"] = t1 - t0
    cluster = stage_cluster(run, cfg, warnings)
    t2 = step(2, "star_id")
    timings["cluster"] = t2 - t1
    res = stage_star_id(run, geometry, cluster, cfg)
    warnings.extend(res.warnings)
    tr, rows = matched_transits(run, geometry, res)
    t3 = step(3, "alignment")
    timings["star_id"] = t3 - t2
    est, roll, roll_info, wins, q_sm, win_info, sens = stage_alignment(
        run, geometry, cluster, tr, cfg, warnings
    )
    q_TA = q_TA_estimates(cluster, run.instrument)
    t4 = time.perf_counter()
    timings["windows"] = win_info.pop("time_s")
    timings["alignment"] = t4 - t3 - timings["windows"]
    return StageResults(
        run,
        cfg,
        geometry,
        cluster,
        res,
        tr,
        rows,
        wins,
        q_sm,
        est,
        roll,
        roll_info,
        win_info,
        q_TA,
        tuple(warnings),
        timings,
        sens,
    )


def calibrate_run(run_dir, report_dir, *, config=None, truth_path=None, progress=None):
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
        ``progress(stage, k, n)`` before each stage.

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
    from .pipeline_report import write_report

    if config is not None and not isinstance(config, CalibrationConfig):
        config = read_config(config)
    st = run_stages(run_dir, config=config, progress=progress)
    if progress is not None:
        progress("report", len(STAGES) - 1, len(STAGES))
    t0 = time.perf_counter()
    outcome = write_report(st, report_dir, truth_path=truth_path)
    timings = dict(st.timings_s)
    timings["report"] = time.perf_counter() - t0
    return dataclasses.replace(outcome, timings_s=timings)
