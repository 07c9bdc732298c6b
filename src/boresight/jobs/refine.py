"""``boresight refine``: the "warm" alignment from a polygon pass and the warm-minus-cold test ([SB] Sec. 7).

:func:`refine_run` reads a run directory (``instrument.toml``, ``star_trackers.csv``, the orbit,
``ground_points.csv`` and ``ground_transits.csv``; formats in ``docs/formats.md``) and a calibration
report directory (``alignment.apm``: the cold q_VA with its covariance and each head's q_TA;
``result.json`` when present for the cluster settings the calibration used), then

1. the cluster attitude over the pass from the trackers with the **calibrated** mounts: the heads'
   samples within ``margin_s`` of the first and last ground transit, resampled onto the union of their
   tags (:func:`~boresight.calibration.resample_heads`), fused with full 3x3 weights
   (:func:`~boresight.calibration.fuse_heads`), the stretches of ≥ ``smoother_window`` fused samples
   smoothed with their error model (:class:`~boresight.calibration.attitude_errors.ClusterAttitudeModel`)
   — the steps of :func:`boresight.calibration.reconstruction.reconstruct_attitude`, which keeps no model;
2. the ground transits as matched pairs (:func:`~boresight.calibration.ground_resection.ground_transits`:
   nominal CCD geometry, apparent directions of the surveyed points with light time and aberration);
3. the backward intersection :func:`~boresight.calibration.ground_resection.ground_resection` (moving
   windows, direct GLS warm q_VA with the honest covariance, warm minus cold with χ²(3) and p-value),

and writes the report directory ``OUT_DIR``: ``figures/`` (the reference points' residuals with the
cold and the warm alignment over time, warm minus cold per axis with its σ), ``result.json`` (format
``boresight-refine`` under the report convention header, :mod:`boresight.io.report`),
``alignment.apm`` with the warm q_VA (covariance in the ``boresight:`` comments) and its companion
``alignment.acm`` with the warm q_VA and the calibration's q_TA unchanged, so that ``boresight
reconstruct RUN_DIR --calibration OUT_DIR`` restores the attitude with the warm alignment, and
``index.html`` (the report page of :func:`boresight.io.report.write_index_html`). All atomically,
numbers exact; no clock is read (``creation_date`` defaults to the run epoch).

Earth orientation: the surveyed points are Earth-fixed (ITRS), so their directions in I depend on
UT1 − UTC and polar motion. ``eop`` (an IERS finals2000A or C04 file, or an
:class:`~boresight.frames.eop.EarthOrientation`) is used for them; without it both are zero, and
``result.json`` ``earth_orientation`` and the page say so with the size of that default
(:mod:`boresight.jobs.earth_orientation`).

Notes
-----
* Only the weakly observed axis: on one pass over a ~11 km line the turn about v1 (roll) is resolved
  to several arcsec, the tilts of v1 to tenths (``sigma_arcsec`` per V axis in result.json).
  The ratio of the largest to the smallest covariance eigenvalue is reported, with a warning above
  ``condition_warn`` (docs/reliability.md §15).
* Not in the covariance (pass systematics): orbit errors, Earth orientation (zero dut1 and polar
  motion unless ``eop`` is given; the error of a given series is not modelled either), a time-tag
  offset between telescope and trackers, datum errors of the polygon.
"""

import dataclasses
import pathlib

import numpy as np

from ..constants import ARCSEC, DEG
from ..errors import InputError, ParseError
from ._frozen import freeze_fields

__all__ = ["REFINE_FORMAT", "RefineOutcome", "refine_run"]

REFINE_FORMAT = "boresight-refine"
AXES = ("v1 (roll about the line of sight)", "v2", "v3")


@dataclasses.dataclass(frozen=True)
class RefineOutcome:
    """What :func:`refine_run` computed and wrote; immutable (read-only arrays, dicts and lists).

    Attributes
    ----------
    resection : boresight.calibration.ground_resection.GroundResection
    q_VA_cold, cov_cold : ndarray
        The calibration's q_VA and covariance [rad², V axes].
    body : dict
        The ``result.json`` body.
    paths : tuple of str
        Files written.
    """

    resection: object
    q_VA_cold: np.ndarray
    cov_cold: np.ndarray
    body: dict
    paths: tuple

    def __post_init__(self):
        freeze_fields(self)


def _pass_cluster(st, inst, q_TA, settings, t_lo, t_hi):
    """Smoothed cluster model over [t_lo, t_hi] from the heads with a calibrated mount."""
    from ..calibration.cluster_model import cluster_attitude_model, fuse_calibrated_heads

    use, excluded, t_h, q_h, v_h = [], [], [], [], []
    for h in st.heads:
        sel = (h.t_s >= t_lo) & (h.t_s <= t_hi)
        if h.index not in q_TA:
            excluded.append((h.index, "no_calibrated_mount"))
        elif not np.any(h.use[sel]):
            excluded.append((h.index, "never_valid_in_pass"))
        else:
            use.append(h)
            t_h.append(h.t_s[sel])
            q_h.append(h.q_TI[sel])
            v_h.append(h.use[sel])
    if len(use) < 2:
        raise InputError(
            f"{len(use)} head(s) valid during the pass with a calibrated mount (excluded: {excluded}); "
            "the cluster attitude needs two"
        )
    specs = [inst.head(h.index) for h in use]
    gap, window, order = (
        settings["max_gap_s"],
        int(settings["smoother_window"]),
        int(settings["smoother_order"]),
    )
    fh = fuse_calibrated_heads(
        t_h,
        q_h,
        v_h,
        np.array([q_TA[h.index] for h in use]),
        np.array([s.sigma_cross_arcsec for s in specs]) * ARCSEC,
        np.array([s.sigma_roll_arcsec for s in specs]) * ARCSEC,
        max_gap=gap,
        max_rate=settings["max_rate_deg_s"] * DEG,
        window=window,
    )
    t, fused, keep = fh.t, fh.fused, fh.keep
    if not keep.any():
        raise InputError(
            f"no stretch of >= {window} fused samples around the pass (t = {t_lo:g} .. {t_hi:g} s): "
            "the cluster smoother cannot run"
        )
    model = cluster_attitude_model(t, fused.q_AI, fused.cov, keep, window=window, order=order, max_gap=gap)
    info = {
        "heads_used": [h.index for h in use],
        "heads_excluded": [{"head": p, "reason": r} for p, r in excluded],
        "samples_in": int(t.size),
        "samples_fused": int(keep.sum()),
        "t_span_s": [float(t[keep][0]), float(t[keep][-1])],
        "fusion_chi2_per_dof": float(np.nansum(fused.chi2) / max(1, int(np.sum(fused.dof)))),
    }
    return model, info


def ground_residuals_arcsec(tr, model, q_VA):
    """Cross-scan and along-scan residuals [arcsec] of matched ground transits for one q_VA.

    ``u_V − C_VA C_AI(t) u_I`` on the tangent axes of ``u_V``: cross-scan along the CCD column
    direction (v2 projected), along-scan completing the triad (the axes of ``residuals.csv``).
    """
    from ..attitude import rotate

    p = rotate(q_VA, rotate(model.q_AI(tr.t_s), tr.u_I))
    u = tr.u_V
    v2 = np.array([0.0, 1.0, 0.0])
    e_c = v2 - (u @ v2)[:, None] * u
    e_c /= np.linalg.norm(e_c, axis=1, keepdims=True)
    e_a = np.cross(e_c, u)
    r = u - p
    return np.einsum("ki,ki->k", r, e_c) / ARCSEC, np.einsum("ki,ki->k", r, e_a) / ARCSEC


def _figures(fig_dir, tr, model, q_VA_cold, q_VA_warm, difference):
    from ..plots import plot_ground_residuals, plot_warm_minus_cold, save_figure

    fig_dir.mkdir(parents=True, exist_ok=True)
    cc, ca = ground_residuals_arcsec(tr, model, q_VA_cold)
    wc, wa = ground_residuals_arcsec(tr, model, q_VA_warm)
    out = [
        (
            "Reference-point residuals with the cold and the warm alignment",
            save_figure(plot_ground_residuals(tr.t_s, cc, ca, wc, wa), fig_dir / "ground_residuals.png"),
        )
    ]
    if difference is not None:
        fig = plot_warm_minus_cold(
            difference.delta_arcsec, difference.sigma_arcsec, axes=AXES, significant=difference.significant
        )
        out.append(
            ("Warm minus cold per V axis, ±1σ and ±3σ", save_figure(fig, fig_dir / "warm_minus_cold.png"))
        )
    return [(c, f"figures/{pathlib.Path(p).name}") for c, p in out]


def _page(out, header, body, figures):
    from ..io.report import write_index_html
    from .calibrate.report import report_files

    d = body["warm_minus_cold"]
    w, c = body["estimates"]["q_VA_warm"], body["estimates"]["q_VA_cold"]
    rows = [
        (a, f"{x:.3f}", f"{s:.3f}", f"{x / s:.2f}" if s else "–", f"{sw:.3f}", f"{sc:.3f}")
        for a, x, s, sw, sc in zip(
            AXES, d["delta_V_arcsec"], d["sigma_arcsec"], w["sigma_arcsec"], c["sigma_arcsec"], strict=True
        )
    ]
    verdict = "significant" if d["significant"] else "not significant"
    facts = [
        ("run directory", body["run_dir"]),
        ("calibration", body["calibration_dir"]),
        (
            "reference points",
            f"{body['counts']['transits_used']} registrations of {body['counts']['reference_points']}",
        ),
        ("heads used", ", ".join(str(p) for p in body["cluster"]["heads_used"])),
        (
            "warm − cold",
            f"|δ| = {d['angle_arcsec']:.3f} arcsec, χ² = {d['chi2']:.2f} ({d['dof']} dof), "
            f"p = {d['p_value']:.3g}: {verdict} at α = {d['alpha']:g}",
        ),
        ("Earth orientation", body["earth_orientation"]["note"]),
    ]
    tables = [
        (
            "Warm minus cold (V axes)",
            (
                "axis",
                "warm − cold [arcsec]",
                "σ [arcsec]",
                "(warm − cold) / σ",
                "warm σ [arcsec]",
                "cold σ [arcsec]",
            ),
            rows,
        )
    ]
    return write_index_html(
        out / "index.html",
        header=header,
        title="boresight refine report",
        accounting={
            k: {"in": v["n_in"], "used": v["n_used"], "rejected": dict(v["rejected"])}
            for k, v in body["accounting"].items()
        },
        warnings=body["warnings"],
        figures=figures,
        facts=facts,
        files=report_files(out),
        tables=tables,
    )


def _estimate(q, cov, q_ref=None):
    from ..attitude import canonical, compose, conj, rotvec_from_quat

    out = {
        "q": canonical(np.asarray(q)).tolist(),
        "cov_rad2": np.asarray(cov).tolist(),
        "sigma_arcsec": (np.sqrt(np.diag(cov)) / ARCSEC).tolist(),
        "axes": list(AXES),
    }
    if q_ref is not None:
        out["rotvec_from_cold_arcsec"] = (rotvec_from_quat(compose(q, conj(q_ref))) / ARCSEC).tolist()
    return out


def _read_polygon_pass(run_dir):
    """The run's data, ground points, ground transits and their registrations, checked to agree.

    Returns ``(run, data, points, transits, registrations)``; ``run`` is the run directory's path.
    """
    from ..io.ground_files import read_ground_points, read_ground_transits
    from ..io.run_reader import read_run

    run = pathlib.Path(run_dir)
    if not run.is_dir():
        raise ParseError("not a run directory", path=run)
    for name in ("ground_points.csv", "ground_transits.csv"):
        if not (run / name).is_file():
            raise ParseError(
                "missing file of a polygon pass (simulate a scenario with [polygon])", path=run / name
            )
    data = read_run(run, sort=True, dedupe=True)
    inst = data.instrument
    points = read_ground_points(run / "ground_points.csv")
    gt = read_ground_transits(
        run / "ground_transits.csv",
        chip_columns=inst.telescope.chip_columns,
        tdi_stages=inst.telescope.tdi_stages,
        sort=True,
    )
    if gt.epoch != inst.epoch:
        raise ParseError(
            f"epoch {gt.epoch.iso(9)} differs from {inst.path}'s {inst.epoch.iso(9)}",
            path=gt.path,
            line=gt.header_lines.get("epoch"),
            field="epoch",
        )
    if len(gt) == 0:
        raise InputError(f"{gt.path}: no ground registrations (all points lost?): nothing to intersect")
    return run, data, points, gt, gt.registrations(points)


def _ground_directions(data, points, gt, reg, eop):
    """The registrations as matched pairs: nominal CCD directions and the points' apparent directions."""
    from ..calibration.ground_resection import ground_transits
    from .calibrate.stages import nominal_geometry

    inst = data.instrument
    return ground_transits(
        reg,
        nominal_geometry(inst).nominal(),
        points.points,
        data.orbit,
        inst.epoch,
        drift_sigma_px=gt.drift_sigma_px,
        position_sigma_m=points.position_sigma_m,
        eop=None if eop is None else {"eop": eop},
    )


def _condition_warnings(cov_warm, condition_warn):
    """The warm covariance's eigenvalue ratio and, above ``condition_warn``, the warning that says so."""
    ev = np.linalg.eigvalsh(cov_warm)
    ratio = float(ev[-1] / ev[0]) if ev[0] > 0 else float("inf")
    warnings = []
    if not ratio <= condition_warn:  # `not <=` so that a NaN ratio warns too
        warnings.append(
            f"warm q_VA: covariance eigenvalue ratio {ratio:.3g} > {condition_warn:g} (one pass resolves "
            "the turn about v1 weakly); check sigma_arcsec per axis before using that component"
        )
    return ratio, warnings


def _config_record(n_window, method, alpha, margin_s, condition_warn, settings, eop_info):
    """``result.json`` ``config``: the refine options, the cluster settings used and their source."""
    return {
        "n_window": int(n_window),
        "method": method,
        "alpha": float(alpha),
        "margin_s": float(margin_s),
        "condition_warn": float(condition_warn),
        "cluster": {
            k: settings[k] for k in ("max_gap_s", "max_rate_deg_s", "smoother_window", "smoother_order")
        },
        "cluster_settings_source": settings["source"],
        "eop": eop_info["source"],
    }


def _estimates_record(res, q_VA_cold, cov_cold):
    """``result.json`` ``estimates`` (warm, warm from the windows, cold) and ``warm_minus_cold``."""
    warm, d = res.warm, res.difference
    estimates = {
        "q_VA_warm": _estimate(warm.q_VA, warm.cov, q_VA_cold)
        | {"method": warm.method, "chi2": float(warm.chi2), "dof": int(warm.dof)},
        "q_VA_warm_windows": None
        if res.warm_windows is None
        else _estimate(res.warm_windows.q_VA, res.warm_windows.cov, q_VA_cold),
        "q_VA_cold": _estimate(q_VA_cold, cov_cold),
    }
    difference = {
        "delta_V_arcsec": d.delta_arcsec.tolist(),
        "sigma_arcsec": d.sigma_arcsec.tolist(),
        "cov_rad2": d.cov.tolist(),
        "angle_arcsec": d.angle_arcsec,
        "chi2": float(d.chi2),
        "dof": int(d.dof),
        "p_value": float(d.p_value),
        "alpha": float(d.alpha),
        "significant": d.significant,
    }
    return estimates, difference


def _counts_record(points, gt, res):
    """``result.json`` ``counts``: reference points, transits read and used, windows and valid windows."""
    return {
        "reference_points": len(points.points),
        "transits_in": len(gt),
        "transits_used": int(res.n_points),
        "windows": len(res.windows),
        "windows_valid": int(np.count_nonzero(res.windows.valid)),
    }


def _result_body(run, calibration_dir, config, res, cold, points, gt, cl_info, eop_info, condition_warn):
    """The ``result.json`` body (without ``figures``, which the writer adds); ``cold`` is (q_VA, cov)."""
    q_VA_cold, cov_cold = cold
    ratio, warnings = _condition_warnings(res.warm.cov, condition_warn)
    estimates, difference = _estimates_record(res, q_VA_cold, cov_cold)
    return {
        "format_name": REFINE_FORMAT,
        "run_dir": str(run),
        "calibration_dir": str(calibration_dir),
        "config": config,
        "estimates": estimates,
        "warm_minus_cold": difference,
        "covariance_eigenvalue_ratio": ratio,
        "counts": _counts_record(points, gt, res),
        "cluster": cl_info,
        "accounting": {
            "ground_points": points.accounting.as_dict(),
            "ground_transits": gt.accounting.as_dict(),
        },
        "earth_orientation": eop_info,
        "warnings": warnings,
    }


def _alignment_messages(warm, n_points, inst, calibration_dir, creation_date):
    """The warm APM and the companion ACM's rotations (warm q_VA, the calibration's q_TA unchanged).

    Returns ``(rotations, apm, epoch_text, creation_date)``, the last two for the ACM's header.
    """
    from ..attitude import canonical
    from ..io.apm import ApmQuaternion, AttitudeParameterMessage, read_apm

    cold_apm = read_apm(pathlib.Path(calibration_dir) / "alignment.apm")
    rot = [
        ApmQuaternion(
            "V", "A", tuple(canonical(warm.q_VA)), warm.cov,
            (f"warm q_VA from {n_points} ground points ({warm.method})",),
        )
    ]  # fmt: skip
    rot += [r for r in cold_apm.rotations if r.frame.startswith("T") and r.relative_to == "A"]
    ep = inst.epoch.iso(9).rstrip("Z")
    cd = creation_date or ep.split(".")[0]
    # as calibrate's: a one-attitude APM (q_VA) naming the ACM that holds every fixed rotation, so
    # that CCSDS tools (one attitude per APM) and `boresight reconstruct` both read it
    msg = AttitudeParameterMessage(
        epoch=ep,
        time_system=inst.time_scale,
        creation_date=cd,
        rotations=(rot[0],),
        comments=("boresight refine: warm q_VA from a polygon pass; the head mounts in the companion ACM",),
        companion_acm="alignment.acm",
    )
    return rot, msg, ep, cd


def _write_report(out, header, body, messages, time_scale, figure_inputs):
    """Write the report directory atomically; ``body`` gains ``figures``. Returns the paths written.

    ``figure_inputs`` is ``(transits, model, q_VA_cold, q_VA_warm, difference)``, or None for no figures.
    """
    from .._atomic import atomic_directory
    from ..io.acm import write_acm
    from ..io.apm import write_apm
    from ..io.report import write_result_json

    rot, msg, ep, cd = messages
    with atomic_directory(out, marker="result.json") as build:  # the complete old or new directory
        figs = _figures(build.path / "figures", *figure_inputs) if figure_inputs is not None else []
        body["figures"] = [p for _, p in figs]
        write_result_json(build.path / "result.json", body, header=header)
        write_acm(
            build.path / "alignment.acm", rot, epoch=ep, time_system=time_scale, creation_date=cd,
            comments=("boresight refine: warm q_VA; head mounts from the calibration",),
        )  # fmt: skip
        write_apm(build.path / "alignment.apm", msg)
        _page(build.path, header, body, figs)
    paths = [str(out / p) for p in body["figures"]]
    paths += [str(out / name) for name in ("result.json", "alignment.acm", "alignment.apm", "index.html")]
    return paths


def refine_run(
    run_dir,
    calibration_dir,
    out_dir,
    *,
    n_window=5,
    method="gls",
    alpha=0.01,
    margin_s=30.0,
    condition_warn=1.0e3,
    creation_date=None,
    eop=None,
    figures=True,
    smoother_window=None,
):
    """Warm q_VA from the run's polygon pass and the calibration's cold q_VA (module docstring).

    Parameters
    ----------
    run_dir : path-like
        Run directory with ``ground_points.csv`` and ``ground_transits.csv``.
    calibration_dir : path-like
        Report of ``boresight calibrate`` (``alignment.apm``, optionally ``result.json``).
    out_dir : path-like
        Directory to write (created).
    n_window : int
        Reference points per moving window (odd, ≥ 3).
    method : {"gls", "wls", "windows"}
        Warm estimator (:func:`~boresight.calibration.ground_resection.ground_resection`).
    alpha : float
        Significance level of the warm-minus-cold test.
    margin_s : float
        Tracker data used this far [s] before the first and after the last ground transit.
    condition_warn : float
        Warn when the warm covariance's eigenvalue ratio exceeds this.
    creation_date : str, optional
        ``CREATION_DATE`` of the APM (default: the run epoch to the second).
    eop : EarthOrientation or path-like, optional
        Earth orientation for the ground points: a series, or an IERS finals2000A / EOP C04 file
        (:func:`~boresight.jobs.earth_orientation.read_eop_file`). Default: zero UT1 − UTC and
        polar motion, stated in the report with its size.
    figures : bool
        Write ``figures/`` and show them on the page (default True).
    smoother_window : int, optional
        The cluster smoother's window [samples] for the pass (default
        :data:`~boresight.jobs.reconstruct.PASS_SMOOTHER_WINDOW`, whatever the calibration's;
        :func:`boresight.jobs.reconstruct.pass_cluster_settings`).

    Returns
    -------
    RefineOutcome

    Raises
    ------
    ParseError
        A missing, malformed or inconsistent input file.
    InputError
        Unusable input (fewer than 3 registered points, fewer than two heads during the pass ...).
    DataRangeError
        The pass is outside the EOP series.
    """
    from ..calibration.ground_resection import ground_resection
    from ..frames.eop import EarthOrientation
    from ..io.report import ReportHeader
    from .earth_orientation import eop_record, read_eop_file
    from .reconstruct import pass_cluster_settings, read_calibration

    if eop is not None and not isinstance(eop, EarthOrientation):
        eop = read_eop_file(eop)
    run, data, points, gt, reg = _read_polygon_pass(run_dir)
    inst = data.instrument
    q_VA_cold, cov_cold, q_TA, settings = read_calibration(calibration_dir)
    settings = pass_cluster_settings(settings, smoother_window)
    # the cold pass: the cluster attitude over the pass with the calibrated (cold) head mounts
    t_lo, t_hi = float(gt.t_s[0]) - float(margin_s), float(gt.t_s[-1]) + float(margin_s)
    model, cl_info = _pass_cluster(data.star_trackers, inst, q_TA, settings, t_lo, t_hi)
    tr = _ground_directions(data, points, gt, reg, eop)
    eop_info = eop_record(eop, inst.epoch, float(gt.t_s[0]), float(gt.t_s[-1]))
    res = ground_resection(
        tr, model, q_VA_cold=q_VA_cold, cov_cold=cov_cold, n_window=n_window, method=method, alpha=alpha,
        condition_warn=None,  # the report words its own warning (_condition_warnings)
    )  # fmt: skip
    config = _config_record(n_window, method, alpha, margin_s, condition_warn, settings, eop_info)
    cold = (q_VA_cold, cov_cold)
    body = _result_body(
        run, calibration_dir, config, res, cold, points, gt, cl_info, eop_info, condition_warn
    )
    out = pathlib.Path(out_dir)
    header = ReportHeader(epoch=inst.epoch.iso(9), time_scale=inst.time_scale)
    messages = _alignment_messages(res.warm, res.n_points, inst, calibration_dir, creation_date)
    figure_inputs = (tr, model, q_VA_cold, res.warm.q_VA, res.difference) if figures else None
    paths = _write_report(out, header, body, messages, inst.time_scale, figure_inputs)
    return RefineOutcome(res, q_VA_cold, cov_cold, body, tuple(paths))
