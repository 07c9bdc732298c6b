"""The stages 2-5 of the calibration job on a read run (:mod:`boresight.jobs.calibrate.pipeline`).

Each stage is a plain function of the run data, the geometry and the config, returning a frozen
result (:mod:`.results`) that carries its warnings; :func:`~.pipeline.run_stages` chains them. Stage
descriptions: :mod:`boresight.jobs.calibrate.pipeline`.
"""

import dataclasses
import time

import numpy as np

from ...attitude import compose, conj, dcm_from_quat
from ...calibration.alignment import alignment_from_windows, head_rotations, q_SA_from, solve_alignment
from ...calibration.cluster_model import FUSION_FALSE_ALARM, cluster_attitude_model, long_runs, tracker_gaps
from ...calibration.cluster_systematics import cluster_systematics
from ...calibration.mounts import head_groups, mounts_without_inconsistent_samples
from ...calibration.time_tags import time_tag_sensitivity
from ...calibration.windows import moving_windows, smooth_window_attitudes
from ...constants import ARCSEC, DEG
from ...errors import InputError
from .results import AlignmentStage, ClusterStage, RotationEstimate

__all__ = [
    "FUSION_FALSE_ALARM",
    "MIN_TRANSITS",
    "Q_TA_BOUND_NOTE",
    "S_AXES",
    "T_AXES",
    "V_AXES",
    "identification_failed_message",
    "matched_transits",
    "nominal_geometry",
    "q_TA_estimates",
    "q_VA_nominal",
    "stage_alignment",
    "stage_cluster",
    "stage_star_id",
]

# FUSION_FALSE_ALARM (the per-sample head-consistency test of the fusion) is that of
# calibration.cluster_model, shared with every consumer of fused tracker data


V_AXES = ("v1 (roll about the line of sight)", "v2 (cross-scan tilt)", "v3 (along-scan tilt)")
S_AXES = ("s1 (roll about the line of sight)", "s2", "s3")
T_AXES = ("t1 (about the boresight)", "t2", "t3")


# -------------------------------------------------------------------------------------------- stage 2
def stage_cluster(run, cfg):
    """Stage 2: mounts, fusion (full and limited), the smoothed cluster attitude model."""
    heads, excluded, warnings = _selected_heads(run, cfg)
    specs = [run.instrument.head(h.index) for h in heads]
    t, q, v, overlap, best = _common_grid(run, cfg, heads)
    more_excluded, more_warnings = _outside_the_group(heads, best)
    excluded += more_excluded
    warnings += more_warnings
    used = tuple(heads[p].index for p in best)
    sel = list(best)
    specs_used = [specs[p] for p in sel]
    fit, limited = _mounts_and_fusions(run, [heads[p] for p in sel], specs_used, q[sel], v[sel], t)
    mounts, fused, bad_fit = fit.mounts, fit.fused, fit.inconsistent
    keep, n_short = _smoothable_samples(t, fused.valid, cfg)
    model, model_l, systematics, sys_summary = _smoothed_models(
        run, cfg, specs_used, mounts, fused, limited, t, keep
    )
    sig = _median_sigma(fused.cov, keep)
    summary = _cluster_summary(t, keep, used, mounts, fused, limited, sig, overlap, cfg, sys_summary)
    acc = _cluster_accounting(t, keep, fused, bad_fit, n_short)
    if n_short:
        warnings.append(f"{n_short} fused sample(s) in stretches shorter than the smoother window left out")
    gaps = tracker_gaps(
        model.smoother.accounting.segments,
        [(h.index, h.name, h.t_s, h.use) for h in run.star_trackers.heads],
        cfg.cluster_max_gap_s,
    )
    if gaps["cluster"]:
        warnings.append(_cluster_gap_warning(run, gaps["cluster"], cfg.cluster_max_gap_s))
    return ClusterStage(
        t=t,
        used=used,
        excluded=tuple(sorted(excluded)),
        mounts=mounts,
        fused=fused,
        limited=limited,
        model=model,
        model_limited=model_l,
        systematics=systematics,
        sigma_axes=sig,
        summary=summary,
        accounting=acc,
        warnings=tuple(warnings),
        gaps=gaps,
    )


def _selected_heads(run, cfg):
    """The heads ``[cluster] heads`` selects (all of them without it), and those it leaves out.

    Returns ``(heads, excluded, warnings)``, ``excluded`` as ``(index, "not_selected")`` pairs.
    """
    heads = run.star_trackers.heads
    excluded, warnings = [], []
    if cfg.cluster_heads:  # [cluster] heads: the others are left out and reported
        have_idx = {h.index for h in heads}
        missing = [p for p in cfg.cluster_heads if p not in have_idx]
        if missing:
            raise InputError(
                f"[cluster] heads lists head(s) {missing} that {run.star_trackers.path} does not have"
                f" (heads present: {sorted(have_idx)}); fix the calibration config"
            )
        for h in heads:
            if h.index not in cfg.cluster_heads:
                excluded.append((h.index, "not_selected"))
                warnings.append(f"head {h.index} ({h.name}) not used: not in [cluster] heads")
        heads = [h for h in heads if h.index in cfg.cluster_heads]
    return heads, excluded, warnings


def _common_grid(run, cfg, heads):
    """The heads resampled onto the union of their tags, and the group of them the cluster uses.

    Returns ``(t, q, v, overlap, best)``: the grid, each head's q_TI and validity on it, the samples
    each pair of heads shares, and the positions in ``heads`` of the largest group of heads linked by
    shared samples (ties: the most samples with two of them valid).
    """
    from ...calibration import resample_heads

    have = [h for h in heads if np.any(h.use)]
    if len(have) < 2:
        raise InputError(
            f"{run.star_trackers.path}: only {len(have)} head(s) with a usable sample; the cluster "
            "attitude needs at least 2 heads valid at the same time"
        )
    t = np.unique(np.concatenate([h.t_s for h in have]))
    q, v, _ = resample_heads(
        [h.t_s for h in heads],
        [h.q_TI for h in heads],
        [h.use for h in heads],
        t,
        max_gap=cfg.cluster_max_gap_s,
        max_rate=cfg.cluster_max_rate_deg_s * DEG,
    )
    vi = v.astype(np.int64)
    overlap = vi @ vi.T
    adj = (overlap > 0) & ~np.eye(len(heads), dtype=bool)
    comps = [c for c in head_groups(adj) if len(c) >= 2]
    if not comps:
        raise InputError(f"{run.star_trackers.path}: no two heads are ever valid at the same time")
    best = max(comps, key=lambda c: (len(c), int(np.sum(v[c].sum(axis=0) >= 2))))
    return t, q, v, overlap, best


def _outside_the_group(heads, best):
    """The heads not in the group ``best`` with the reason, and the warnings that name them."""
    excluded, warnings = [], []
    for p, h in enumerate(heads):
        if p in best:
            continue
        reason = "never_valid" if not np.any(h.use) else "no_overlap_with_used_heads"
        excluded.append((h.index, reason))
        warnings.append(
            f"head {h.index} ({h.name}) excluded from the mount solve and the fusion:"
            f" {reason.replace('_', ' ')};"
            " A is the chordal mean of the used heads' body frames"
        )
    return excluded, warnings


def _mounts_and_fusions(run, heads, specs, q, v, t):
    """The mounts of the used heads, their full fusion and the paper's limited (boresight) fusion.

    ``heads``, ``specs``, ``q`` and ``v`` are those of the used group. Returns ``(fit, limited)``:
    ``fit`` of :func:`~boresight.calibration.mounts.mounts_without_inconsistent_samples` (mounts, full
    fusion, samples kept, inconsistent samples), ``limited`` the fusion of the kept samples' boresights.
    """
    from ...calibration import boresight_from_quat, fuse_boresights

    sc = np.array([s.sigma_cross_arcsec for s in specs]) * ARCSEC
    sr = np.array([s.sigma_roll_arcsec for s in specs]) * ARCSEC
    q_TB = np.array([s.q_TB_nominal for s in specs])
    # docs/reliability.md §13/16: a sample whose heads disagree beyond χ²(3(n − 1)) at FUSION_FALSE_ALARM (an
    # outlier the reader's spike test missed, e.g. next to a validity edge) is left out of the mount
    # solve and the fusion, and counted; the mounts are then solved again without it
    fit = mounts_without_inconsistent_samples(
        q, v, q_TB, sc, sr, false_alarm=FUSION_FALSE_ALARM,
        before_round=lambda vs, bad: _check_overlap(run, heads, vs, v, t, bad),
    )  # fmt: skip
    vs = fit.valid
    u_I = boresight_from_quat(np.where(vs[..., None], q, np.array([1.0, 0.0, 0.0, 0.0])))
    limited = fuse_boresights(u_I, boresight_from_quat(fit.mounts.q_TA), sc, vs, condition_warn=None)
    return fit, limited


def _smoothable_samples(t, valid, cfg):
    """The fused samples in stretches the smoother can take (≥ ``smoother_window``), and how many not."""
    window, gap = cfg.smoother_window, cfg.cluster_max_gap_s
    keep = long_runs(t, valid, gap, window)
    n_short = int(np.sum(valid & ~keep))
    if not keep.any():
        raise InputError(
            f"no stretch of ≥ {window} samples with ≥ 2 valid heads: the smoother cannot run (a shorter "
            "run takes a shorter [cluster] smoother_window in --config; docs/accuracy.md)"
        )
    return keep, n_short


def _smoothed_models(run, cfg, specs, mounts, fused, limited, t, keep):
    """The smoothed cluster models of the full and (where it can run) the limited fusion.

    Each carries the systematic factors (mounts, time tags, slow errors) at its samples. Returns
    ``(model, model_limited or None, systematics at keep, systematics summary)``.
    """
    window, order, gap = cfg.smoother_window, cfg.smoother_order, cfg.cluster_max_gap_s
    model = cluster_attitude_model(t, fused.q_AI, fused.cov, keep, window=window, order=order, max_gap=gap)
    keep_l = long_runs(t, limited.valid, gap, window)
    # the factors need the full model's rate, so the model is built first and given them after
    sys_all, sys_summary = _systematics(run, cfg, specs, mounts, fused, t, model)
    systematics = _at(sys_all["full"], keep)
    motion = _declared_motion(run.instrument.scan)
    sys_summary.update(_motion_summary(motion))
    model = model.with_systematics(systematics).with_motion(motion)
    model_l = None
    if keep_l.any():
        model_l = (
            cluster_attitude_model(
                t, limited.q_AI, limited.cov, keep_l, window=window, order=order, max_gap=gap
            )
            .with_systematics(_at(_systematics_limited(sys_all, limited), keep_l))
            .with_motion(motion)
        )
    return model, model_l, systematics, sys_summary


def _declared_motion(scan):
    """The instrument file's residual-motion spectrum (``[scan] residual_*``), or None if not declared."""
    from ...calibration.smoothing_error import MotionSpectrum

    if not getattr(scan, "residual_sigma_arcsec", 0.0) > 0.0:
        return None
    return MotionSpectrum(
        scan.residual_sigma_arcsec * ARCSEC,
        corner_hz=scan.residual_corner_hz,
        exponent=scan.residual_exponent,
        f_min_hz=scan.residual_f_min_hz,
        f_max_hz=scan.residual_f_max_hz,
    )


def _motion_summary(motion):
    """result.json ``cluster.systematics``: the residual motion whose smoothing error Σ carries."""
    if motion is None:
        return {
            "residual_motion": None,
            "residual_motion_note": "no residual-motion spectrum declared ([scan] residual_sigma_arcsec):"
            " the smoother's error on the attitude motion is not in the covariances",
        }
    return {
        "residual_motion": {
            "sigma_arcsec": motion.sigma_rad / ARCSEC,
            "corner_hz": motion.corner_hz,
            "exponent": motion.exponent,
            "f_min_hz": motion.f_min_hz,
            "f_max_hz": motion.f_max_hz,
        }
    }


def _median_sigma(cov, valid):
    """Per axis, the median over the samples ``valid`` of the 1σ of a (n, 3, 3) covariance [rad]."""
    return np.sqrt(np.median(np.diagonal(cov[valid], axis1=1, axis2=2), axis=0))


def _cluster_summary(t, keep, used, mounts, fused, limited, sig, overlap, cfg, sys_summary):
    """The stage's summary (``result.json`` ``cluster``); ``sig`` the full fusion's median σ [rad]."""
    from ...attitude import rotvec_from_quat

    both = fused.valid & limited.valid
    d = rotvec_from_quat(compose(limited.q_AI[both], conj(fused.q_AI[both])))
    sig_l = _median_sigma(limited.cov, limited.valid)
    return {
        "grid_samples": int(t.size),
        "samples_fused": int(keep.sum()),
        "heads_used": list(used),
        "median_sigma_full_arcsec": (sig / ARCSEC).tolist(),
        "median_sigma_limited_arcsec": (sig_l / ARCSEC).tolist(),
        "limited_minus_full_rms_arcsec": (np.sqrt(np.mean(d**2, axis=0)) / ARCSEC).tolist()
        if d.size
        else None,
        "fusion_chi2_per_dof": float(np.nansum(fused.chi2) / max(1, int(np.sum(fused.dof)))),
        "mount_chi2_per_dof": float(mounts.chi2 / max(1, mounts.dof)),
        "n_overlap": overlap.tolist(),
        "smoother_window": cfg.smoother_window,
        "smoother_order": cfg.smoother_order,
        "systematics": sys_summary,
    }


def _cluster_accounting(t, keep, fused, bad_fit, n_short):
    """The grid samples in, used, and rejected by reason (``bad_fit``: failed the consistency test)."""
    rejected = {k.replace(" ", "_"): int(n) for k, n in fused.rejected.items()}
    # an inconsistent sample is left out of the fusion, which then sees no head there: it is counted
    # as fusion_chi2, not as no_head
    rejected["no_head"] -= int(np.sum(bad_fit & (fused.n_heads == 0)))
    rejected["fusion_chi2"] = int(bad_fit.sum())
    rejected["short_segment"] = n_short
    return {"cluster_samples": {"in": int(t.size), "used": int(keep.sum()), "rejected": rejected}}


def _cluster_gap_warning(run, cluster_gaps, gap):
    """The warning about the gaps of the fused cluster attitude: their number, total and longest."""
    g = max(cluster_gaps, key=lambda r: r["duration_s"])
    return (
        f"{len(cluster_gaps)} gap(s) in the fused cluster attitude (steps > {gap:g} s, not bridged),"
        f" {sum(r['duration_s'] for r in cluster_gaps):.1f} s in all; the longest"
        f" {g['duration_s']:.1f} s from t = {g['start_s']:.3f} s to {g['end_s']:.3f} s"
        " (heads without data: "
        + (", ".join(_head_label(run, p) for p in g["heads"]) or "none")
        + "); see gaps in result.json"
    )


def _head_label(run, index):
    """``"1 (ST2)"``: a head by its index and name."""
    h = [x for x in run.star_trackers.heads if x.index == index]
    return f"{index} ({h[0].name})" if h and h[0].name else str(index)


def _check_overlap(run, heads, vs, v, t, bad_fit):
    """An InputError naming the heads (index and name) and the cause when the overlap graph of the
    samples left for the mount solve is not connected (their relative mounts are unobservable)."""
    from ...calibration.mounts import head_groups

    def groups(valid):
        cols = valid.sum(axis=0) >= 2
        use = valid[:, cols].astype(np.int64)
        return head_groups((use @ use.T) > 0)

    now = groups(vs)
    if len(now) < 2:
        return
    names = " | ".join("heads " + ", ".join(_head_label(run, heads[p].index) for p in g) for g in now)
    if len(groups(v)) > 1:
        cause = "they are never valid at the same time"
        fix = "add data where heads of different groups are valid together"
    else:
        bad = np.flatnonzero(bad_fit)
        span = f" (t = {t[bad[0]]:.3f} s to {t[bad[-1]]:.3f} s)" if bad.size else ""
        cause = (
            f"every sample they share fails the head-consistency test: {bad.size} fused sample(s){span}"
            " where the heads disagree beyond the fusion χ² limit (docs/reliability.md §13); the usual"
            " cause is a jump of one head's time tags (a clock fault"
        )
        acc = run.accounting_dict().get("star_trackers", {}).get("repaired", {})
        n_order = int(acc.get("file_order_breaks", 0)) + int(acc.get("out_of_order", 0))
        cause += f": {n_order} record(s) of {run.star_trackers.path} out of time order)" if n_order else ")"
        fix = "check the time tags of the heads named, or leave the faulty head out with [cluster] heads"
    raise InputError(
        f"{run.star_trackers.path}: the mounts of the star-tracker heads cannot be solved: groups {names}"
        f" never have a consistent valid sample in common ({cause}), so their relative mounts are"
        f" unobservable; {fix}"
    )


def _at(systematics, keep):
    """The factors at the samples ``keep`` of the grid."""
    return dataclasses.replace(systematics, D=systematics.D[keep])


def _systematics(run, cfg, specs, mounts, fused, t, model):
    """Systematic factors of the fused samples (mounts, declared time tags and slow errors), summary.

    Computed on the whole grid ``t`` (the mount solve's samples), for the full fusion; the priors come
    from the instrument file's spec-sheet keys (``docs/formats.md``): per head ``time_tag_sigma_ms``
    and ``slow_error_sigma_arcsec``, and ``[cluster] time_tag_common_sigma_ms`` (0 where a file does
    not declare them, which the summary states). Returns ``({"full": factors, "args": ...}, summary)``.
    """
    ms = 1e-3
    tt = np.array([float(getattr(h, "time_tag_sigma_ms", 0.0)) for h in specs]) * ms
    common = float(getattr(run.instrument.cluster, "time_tag_common_sigma_ms", 0.0)) * ms
    tt_own = np.sqrt(np.clip(tt**2 - common**2, 0.0, None))
    slow = np.array([float(getattr(h, "slow_error_sigma_arcsec", 0.0)) for h in specs]) * ARCSEC
    terms, slow_exp = _slow_error_terms(specs, mounts, fused, slow)
    sc = np.array([h.sigma_cross_arcsec for h in specs]) * ARCSEC
    sr = np.array([h.sigma_roll_arcsec for h in specs]) * ARCSEC
    w = model.smoother.omega(model.t)  # the rate, carried to the whole grid (used where valid only)
    omega = np.stack([np.interp(t, model.t, w[:, i]) for i in range(3)], axis=-1)
    args = {
        "t": t,
        "mounts": mounts,
        "used": fused.used,
        "sigma_cross": sc,
        "sigma_roll": sr,
        "omega_A": omega,
        "time_tag_sigma_s": tt_own,
        "time_tag_common_sigma_s": common,
        "slow_sigma_T": np.repeat(slow_exp[:, None], 3, axis=1),
        "slow_tau_s": np.full(len(specs), cfg.slow_error_correlation_s),
        "slow_terms": terms,
    }
    sys_ = cluster_systematics(**args)
    summary = {
        "factors": {k: int(v.stop - v.start) for k, v in sys_.groups.items()},
        "time_tag_sigma_ms": (tt / ms).tolist(),
        "time_tag_common_sigma_ms": common / ms,
        "slow_error_sigma_arcsec": (slow / ARCSEC).tolist(),
        "slow_error_correlation_s": cfg.slow_error_correlation_s,
        **_slow_split_summary(terms, slow_exp),
        "note": (
            "the covariances of q_VA and of every product built on the cluster attitude include the"
            " mount errors and the declared tracker time-tag and slow-error priors"
            + ("" if np.any(tt > 0) else "; no time-tag prior declared: offsets taken as exactly 0")
            + ("" if np.any(slow > 0) else "; no slow-error bound declared: slow errors taken as 0")
        ),
    }
    return {"full": sys_, "args": args}, summary


def _slow_error_terms(specs, mounts, fused, slow):
    """The heads' declared periodic and field-of-view slow-error parts (None when no head declares
    any) and the rest of each bound [rad], which keeps the exponential model (docs/formats.md)."""
    from ...calibration.cluster_systematics import SlowErrorTerms

    def col(key, unit):
        return np.array([float(getattr(h, key, 0.0)) for h in specs]) * unit

    per, fov = col("slow_error_periodic_sigma_arcsec", ARCSEC), col("slow_error_fov_sigma_arcsec", ARCSEC)
    if not (np.any(per > 0) or np.any(fov > 0)):
        return None, slow
    rest = np.sqrt(np.clip(slow**2 - per**2 - fov**2, 0.0, None))
    rest = np.where(rest > 1e-6 * slow, rest, 0.0)  # a bound split in full (to rounding) has no rest
    bore = None
    if np.any(fov > 0):  # each head's boresight on the sky, from the fused attitude and its mount
        C_AI = dcm_from_quat(np.where(fused.valid[:, None], fused.q_AI, np.array([1.0, 0.0, 0.0, 0.0])))
        a_A = dcm_from_quat(mounts.q_TA)[:, 0, :]  # boresights in A
        bore = np.einsum("hj,njk->hnk", a_A, C_AI)
        bore[:, ~fused.valid] = np.nan
    terms = SlowErrorTerms(
        per, col("slow_error_period_s", 1.0), fov, col("slow_error_fov_correlation_deg", DEG), bore
    )
    return terms, rest


def _slow_split_summary(terms, slow_exp):
    """result.json ``cluster.systematics``: the declared spectral split of the slow errors, if any."""
    if terms is None:
        return {}
    return {
        "slow_error_periodic_sigma_arcsec": (np.asarray(terms.periodic_sigma) / ARCSEC).tolist(),
        "slow_error_period_s": np.asarray(terms.period_s).tolist(),
        "slow_error_fov_sigma_arcsec": (np.asarray(terms.fov_sigma) / ARCSEC).tolist(),
        "slow_error_fov_correlation_deg": (np.asarray(terms.fov_correlation_rad) / DEG).tolist(),
        "slow_error_exponential_sigma_arcsec": (np.asarray(slow_exp) / ARCSEC).tolist(),
    }


def _systematics_limited(sys_all, limited):
    """The same sources for the paper's limited fusion (boresights only, its own samples)."""
    return cluster_systematics(**sys_all["args"], out_used=limited.used, boresights_only=True)


# -------------------------------------------------------------------------------------------- stage 3
def nominal_geometry(inst):
    """The ground's :class:`~boresight.instruments.TelescopeGeometry` from ``instrument.toml``."""
    from ...instruments import Q_VS0, CentroidNoise, TelescopeGeometry

    ts, n = inst.telescope, inst.telescope.noise
    q_VS = np.asarray(ts.q_VS_nominal)
    if min(np.linalg.norm(q_VS - Q_VS0), np.linalg.norm(q_VS + Q_VS0)) > 1e-9:
        raise InputError(f"{inst.path}: q_VS_nominal {tuple(q_VS)} is not Q_VS0 = (0, 0, 1, 0); unsupported")
    noise = CentroidNoise(
        sigma_ref_arcsec=n.centroid_sigma_arcsec,
        ref_magnitude=n.centroid_ref_mag,
        sigma_floor_arcsec=n.centroid_floor_arcsec,
        drift_sigma_ref_px=n.drift_sigma_px,
        magnitude_sigma_mag=n.magnitude_sigma_mag,
    )
    return TelescopeGeometry(
        focal_length_m=ts.focal_length_m,
        pixel_pitch_m=ts.pixel_pitch_m,
        chip_columns=tuple(ts.chip_columns),
        chip_gap_m=ts.chip_gap_m,
        tdi_stages=ts.tdi_stages,
        scan_rate_rad_s=abs(inst.scan.rate_deg_s) * DEG,
        line_period_s=ts.line_period_s,
        readout_line_m=ts.readout_line_m,
        magnitude_limit=ts.magnitude_limit,
        distortion_k1=ts.distortion_k1,
        noise=noise,
    )


def q_VA_nominal(inst):
    """``Q_VS0 ∘ q_SB0`` (A = B nominally: the chordal mean of the nominal-mount body frames is B)."""
    q = compose(np.asarray(inst.telescope.q_VS_nominal), np.asarray(inst.telescope.q_SB_nominal))
    return q if q[0] >= 0 else -q


def _attitude_over_accumulation(q_AI, geometry):
    """q_AI(t) answering only where the cluster data also cover the accumulation before t.

    A transit's drift row needs the cluster attitude at the start of its accumulation, ``t_e ≈ t_s −
    N · line period`` (:mod:`boresight.calibration.drift`); a transit registered within that time
    of the first tracker sample (or of a gap's end) is rejected by the identification as
    ``no_attitude`` (counted) instead of stopping the drift stage. The margin of 2 % covers the
    along-column speed's departure from the line rate (below 1 % on a scan matched to it).
    """
    lead = 1.02 * geometry.tdi_stages * geometry.line_period_s

    def q(t):
        t = np.asarray(t, dtype=np.float64)
        q_AI(t - lead)  # DataRangeError when the accumulation starts outside the data
        return q_AI(t)

    return q


def stage_star_id(run, geometry, cluster, cfg):
    from ...calibration.star_id import identify_stars
    from ...calibration.star_results import StarIdConfig

    tel = run.telescope
    sid_cfg = StarIdConfig(
        search_sigmas=cfg.star_id_search_sigmas,
        magnitude_gate_mag=cfg.star_id_magnitude_gate_mag,
        band_mismatch_mag=cfg.star_id_band_mismatch_mag,
        gate_probability=cfg.star_id_gate_probability,
        likelihood_ratio_min=cfg.star_id_likelihood_ratio_min,
        min_consensus=cfg.star_id_min_consensus,
    )
    import warnings as _w

    with _w.catch_warnings():
        _w.simplefilter("ignore")  # its warnings are in res.warnings, carried into the report
        res = identify_stars(
            tel.t_s,
            tel.chip,
            tel.column_px,
            tel.mag,
            geometry=geometry,
            q_AI=_attitude_over_accumulation(cluster.model.q_AI, geometry),
            attitude_sigma=cluster.sigma_axes,
            q_VA_nominal=q_VA_nominal(run.instrument),
            catalog=run.catalog,
            epoch=run.epoch,
            orbit=run.orbit,
            alignment_sigma=cfg.star_id_alignment_sigma_arcsec * ARCSEC,
            config=sid_cfg,
        )
    if res.n_matched < MIN_TRANSITS:
        raise InputError(identification_failed_message(run, geometry, res, cfg))
    return res


MIN_TRANSITS = 3
"""Fewest identified transits the alignment solves with."""


def _unit_hints(run, geometry):
    """What in instrument.toml looks like a wrong unit: the focal length against the TDI synchronism.

    A TDI CCD clocks its lines at the speed of the image, ``line_period_s = pixel_pitch_m / (f ω)``
    (:func:`~boresight.instruments.telescope.matched_line_period`), so the scan rate, the line period
    and the pixel pitch of the file give the focal length they imply; a declared one 1000 times
    larger is in mm.
    """
    from ...instruments.telescope import matched_line_period

    ts = run.instrument.telescope
    w = geometry.scan_rate_rad_s
    if not (w > 0 and ts.line_period_s > 0 and ts.focal_length_m > 0 and ts.pixel_pitch_m > 0):
        return []
    f_tdi = ts.focal_length_m * matched_line_period(ts.focal_length_m, ts.pixel_pitch_m, w) / ts.line_period_s
    ratio = ts.focal_length_m / f_tdi
    if 0.9 < ratio < 1.1:
        return []
    path, f = run.instrument.path, ts.focal_length_m
    if 900.0 < ratio < 1100.0:
        return [
            f"the units of {path}: [telescope] focal_length_m = {f:g} looks like mm, not m (the pixel"
            f" pitch, line period and scan rate imply {f_tdi:.4g} m); write it in metres"
        ]
    if 9e-4 < ratio < 1.1e-3:
        return [
            f"the units of {path}: [telescope] focal_length_m = {f:g} is 1000 times smaller than the"
            f" {f_tdi:.4g} m its pixel pitch, line period and scan rate imply: km instead of m, or"
            f" pixel_pitch_m = {ts.pixel_pitch_m:g} in mm"
        ]
    return [
        f"the units of {path}: [telescope] focal_length_m = {f:g} m disagrees with the {f_tdi:.4g} m that"
        " its pixel_pitch_m, line_period_s and [scan] rate_deg_s imply (TDI synchronism); check their units"
    ]


def identification_failed_message(run, geometry, res, cfg):
    """The one-line error when star identification leaves too few transits: counts, the most likely
    causes (units of the instrument file, the alignment prior) and the config key to change."""
    sig = cfg.star_id_alignment_sigma_arcsec
    reach = sig * cfg.star_id_search_sigmas
    causes = _unit_hints(run, geometry)
    causes.append(
        f"the alignment prior: the true misalignment is beyond [star_id] alignment_sigma_arcsec = {sig:g}"
        f' (× search_sigmas {cfg.star_id_search_sigmas:g} = {reach:g}" of search); raise'
        " [star_id] alignment_sigma_arcsec in the calibration config (--config)"
    )
    causes.append("a catalog, epoch or orbit that is not the run's")
    acq = res.acquisition
    tried = (
        ""
        if acq is None
        else f"; the wide acquisition ran and {'locked' if acq.acquired else 'found no lock'}"
    )
    counts = ", ".join(f"{k} {v}" for k, v in res.counts.items() if v) or "none"
    return (
        f"star identification failed: only {res.n_matched} of {res.n_in} telescope transit(s) identified"
        f" (need {MIN_TRANSITS}; consensus support {res.consensus_support}, need {cfg.star_id_min_consensus}"
        f"{tried}; rejected: {counts}); most likely causes: "
        + "; ".join(f"({k}) {c}" for k, c in enumerate(causes, 1))
    )


def catalog_position_sigma_arcsec(run, res, rows, cfg):
    """Per-star 1σ position error ["] of the catalog at the run epoch, for the transits ``rows`` that
    the identification ``res`` matched: the error of a star that passed the identification gate where
    the catalog has no proper motion (:func:`boresight.sky.identified_position_uncertainty`,
    ``docs/accuracy.md``), 0 where it has one."""
    from ...sky import identified_position_uncertainty

    idx = res.catalog_index[rows]
    epoch_jyear = 2000.0 + (run.epoch.jd1 + run.epoch.jd2 - 2451545.0) / 365.25
    dt = epoch_jyear - run.catalog.epoch_jyear
    gate_sigma = np.sqrt(0.5 * np.trace(res.cov_V[rows], axis1=-2, axis2=-1)) / ARCSEC
    gate_chi2 = -2.0 * np.log1p(-cfg.star_id_gate_probability)
    sig = identified_position_uncertainty(
        run.catalog.mag[idx], dt, gate_sigma, gate_chi2, band=run.catalog.mag_band or "Gaia G"
    )
    return np.where(np.asarray(run.catalog.pm_known[idx], dtype=bool), 0.0, sig)


def matched_transits(run, geometry, res, cfg):
    """Stage 4 input: :class:`~boresight.calibration.transits.MatchedTransits` of the matched rows."""
    from ...calibration.transits import MatchedTransits
    from ...instruments import ccd_from_pixel, direction_V_from_pixel

    tel = run.telescope
    m = np.flatnonzero(res.matched)
    chip, col, mag = tel.chip[m], tel.column_px[m], tel.mag[m]
    mag_s = np.where(np.isfinite(mag), mag, geometry.magnitude_limit)
    sigma = geometry.noise.sigma_rad(mag_s)
    if cfg.catalog_epoch_uncertainty:  # the star's position error adds to its centroid error
        cat = catalog_position_sigma_arcsec(run, res, m, cfg) * ARCSEC
        sigma = np.hypot(sigma, cat)
    return MatchedTransits(
        t_s=tel.t_s[m],
        u_V=direction_V_from_pixel(geometry, chip, col),
        u_I=res.u_star_I[m],  # apparent at t_s: boresight.sky.apparent_directions_per_star
        sigma=sigma,
        drift_px=tel.drift_px[m],
        drift_sigma_px=geometry.noise.drift_sigma_px(mag_s),
        x2_m=ccd_from_pixel(geometry, chip, col)[..., 0],
        star_id=np.array([int(x) for x in res.catalog_id[m]], dtype=np.int64),
        usable=True,
        u_I_rate=_apparent_direction_rate(run, geometry, res, m),
    ), m


def _apparent_direction_rate(run, geometry, res, rows):
    """d u_I / dt [1/s] of the matched stars ``rows`` over their accumulation: the apparent direction
    one accumulation time earlier (same aberration model as at t_s) differenced with the one at t_s."""
    from ...sky import apparent_directions_per_star

    T = geometry.tdi_stages * geometry.line_period_s
    t = run.telescope.t_s[rows] - T
    r, v = run.orbit.position_velocity_I(t)
    before = apparent_directions_per_star(
        run.catalog, res.catalog_index[rows], run.epoch, t, pos_I_m=r, vel_I_m_s=v
    ).u_I
    return (res.u_star_I[rows] - before) / T


# -------------------------------------------------------------------------------------------- stage 5
def _window_stage(tr, model, cfg):
    """Moving windows and their SG filtering: ``(windows, q_VI smoothed, n unfiltered, seconds)``."""
    t0 = time.perf_counter()
    wins = moving_windows(
        tr,
        model.q_AI,
        cfg.window_stars,
        max_gap_s=cfg.window_max_gap_s,
        alpha=cfg.window_alpha,
        condition_warn=None,
    )
    q_sm, n_unf = smooth_window_attitudes(
        wins, window=cfg.window_sg_window, order=cfg.window_sg_order, max_gap_s=cfg.window_max_gap_s
    )
    return wins, q_sm, n_unf, time.perf_counter() - t0


def _limited_estimate(tr, cluster, cfg, q_nom):
    """q_VA on the paper's limited cluster attitude: ``(estimate or None, warning or None)``."""
    if cluster.model_limited is None:
        return None, None
    try:
        lim = solve_alignment(tr, cluster.model_limited, weighting="gls", n_iter=cfg.alignment_n_iter)
    except InputError as exc:  # a transit outside the limited case's segments
        return None, f"limited-case alignment not computed: {exc}"
    est = RotationEstimate(
        "q_VA (limited cluster: boresights only)", "V", "A", lim.q_VA, lim.cov, None, q_nom, V_AXES
    )
    return est, None


def _drift_summary(direct, lever, cfg):
    """What the column drifts added to the roll about the line of sight, and the fit diagnostic."""
    from scipy.special import chdtrc

    s_dir = float(np.sqrt(direct.cov[0, 0]))
    s_lev = float(np.sqrt(lever.cov[0, 0]))
    p = float(chdtrc(direct.dof, direct.chi2)) if direct.dof > 0 else float("nan")
    return {
        "used": bool(cfg.alignment_use_drift),
        "roll_sigma_positions_only_arcsec": s_lev / ARCSEC,
        "roll_sigma_with_drift_arcsec": s_dir / ARCSEC,
        "roll_gain": s_lev / s_dir,
        "fit_chi2": direct.chi2,
        "fit_dof": direct.dof,
        "fit_birge_ratio": float(np.sqrt(direct.chi2 / direct.dof)) if direct.dof > 0 else None,
        "fit_p_value": p,
        "note": (
            "the column drift measures the roll of V about the line of sight relative to the rotation"
            " of A over each accumulation (docs/roll_observability.md); it is solved with the"
            " positions, its σ limited by the tracker-derived rate"
        ),
    }


def _fit_warnings(direct, lever):
    """Model-fit diagnostics: a warning when χ² is outside its 99.9 % interval (σ is not rescaled)."""
    from scipy.special import chdtrc

    out = []
    for name, est in (("direct solve (positions and drifts)", direct), ("positions-only solve", lever)):
        if est.dof <= 0:
            continue
        p = float(chdtrc(est.dof, est.chi2))
        if p < 5e-4 or p > 1 - 5e-4:
            out.append(
                f"model-fit diagnostic: {name} χ² = {est.chi2:.1f} for {est.dof} dof (Birge ratio"
                f" {np.sqrt(est.chi2 / est.dof):.2f}, p = {p:.2g}): the noise model does not fit the"
                " data; σ is reported as propagated, not rescaled — check the instrument's noise keys"
            )
    return out


def _q_SA_estimate(run, direct):
    """q_SA for S defined by the instrument's declared q_VS (and its declared σ, 0 by default)."""
    ts = run.instrument.telescope
    q_VS = np.asarray(ts.q_VS_nominal, dtype=np.float64)
    sig_VS = np.asarray(getattr(ts, "q_VS_sigma_arcsec", (0.0, 0.0, 0.0)), dtype=np.float64) * ARCSEC
    q_SA, cov_SA = q_SA_from(direct, q_VS, np.diag(sig_VS**2))
    q_SA_nom = np.asarray(ts.q_SB_nominal)
    return RotationEstimate(
        "q_SA (telescope S as declared by q_VS, vs cluster A)",
        "S",
        "A",
        q_SA,
        cov_SA,
        None,
        q_SA_nom if q_SA_nom[0] >= 0 else -q_SA_nom,
        S_AXES,
    )


def _time_tag_summary(tr, model, q_VA, errors, systematics):
    """The q_VA shift per tracker time-tag offset and, where observable, the offset's estimate."""
    tts = time_tag_sensitivity(tr, model, q_VA, errors=errors)
    per_10ms = tts.shift_per_s * 0.01 / ARCSEC
    rate = float(np.linalg.norm(tts.omega_mean_V))
    sens = {
        "tracker_time_tag_offset": {
            "observable": tts.observable,
            "shift_arcsec_per_10ms": per_10ms.tolist(),
            "shift_arcsec_per_10ms_magnitude": float(np.linalg.norm(per_10ms)),
            "scan_rate_deg_s": rate / DEG,
            "scan_axis_V": (tts.omega_mean_V / rate).tolist(),
            "rate_variation_rms": tts.rate_variation,
            "dt_estimate_ms": tts.dt_s * 1e3,
            "dt_sigma_ms": tts.sigma_dt_s * 1e3,
            "note": (
                f"a tracker time-tag offset δt shifts q_VA by ω_scan·δt about the scan axis:"
                f" {np.linalg.norm(per_10ms):.3f} arcsec per 10 ms ("
                + ", ".join(f"{x:+.3f}" for x in per_10ms)
                + " arcsec on v1, v2, v3); "
                + (
                    f"estimated δt = {tts.dt_s * 1e3:.2f} ± {tts.sigma_dt_s * 1e3:.2f} ms"
                    if tts.observable
                    else f"not observable (degenerate with q_VA for a constant-rate scan; the"
                    f" tracker-derived rate varies by {100 * tts.rate_variation:.2f} % rms, mostly noise,"
                    f" joint σ(δt) ≈ {tts.sigma_dt_s * 1e3:.3g} ms at best); q_VA is not corrected;"
                    " its σ carries the declared prior per head ("
                    + ", ".join(f"{x:g}" for x in systematics["time_tag_sigma_ms"])
                    + " ms)"
                )
            ),
        }
    }
    return sens


def _windows_summary(wins, n_unf, route, direct):
    """The moving-window summary of result.json."""
    win_info = {
        "n_stars": wins.n,
        "n_windows": len(wins),
        "n_valid": int(wins.valid.sum()),
        "unusable": list(wins.unusable),
        "flagged": list(wins.flagged),
        "n_unfiltered": n_unf,
        "alignment_chi2": route.chi2,
        "direct_chi2": direct.chi2,
        "direct_dof": direct.dof,
        "cov_naive_windows_sigma_arcsec": (np.sqrt(np.diag(route.cov_naive)) / ARCSEC).tolist(),
    }
    return win_info


def stage_alignment(run, geometry, cluster, tr, cfg):
    """Stage 4-5: windows, the alignment routes, q_VT_p, q_SA; drift and time-tag summaries."""
    model = cluster.model
    q_nom = q_VA_nominal(run.instrument)
    if len(tr) < MIN_TRANSITS:
        raise InputError(f"only {len(tr)} identified transit(s): the alignment needs at least {MIN_TRANSITS}")
    wins, q_sm, n_unf, t_win = _window_stage(tr, model, cfg)
    errors = model.errors(tr.t_s)
    kw = {"weighting": "gls", "n_iter": cfg.alignment_n_iter, "errors": errors}
    lever = solve_alignment(tr, model, **kw)
    direct = solve_alignment(tr, model, drift_geometry=geometry, **kw) if cfg.alignment_use_drift else lever
    route = alignment_from_windows(wins, tr, model, errors=errors)
    limited, note = _limited_estimate(tr, cluster, cfg, q_nom)
    heads = head_rotations(direct, cluster.mounts, cluster.used, cluster.systematics)
    est = {
        "direct": RotationEstimate(
            "q_VA (direct GLS: positions and drifts)", "V", "A", direct.q_VA, direct.cov, None, q_nom, V_AXES
        ),
        "positions_only": RotationEstimate(
            "q_VA (direct GLS: positions only, the lever arm)",
            "V",
            "A",
            lever.q_VA,
            lever.cov,
            None,
            q_nom,
            V_AXES,
        ),
        "windows": RotationEstimate(
            "q_VA (paper route: moving windows)", "V", "A", route.q_VA, route.cov, None, q_nom, V_AXES
        ),
        "limited": limited,
        "q_SA": _q_SA_estimate(run, direct),
    }
    return AlignmentStage(
        estimates=est,
        head_rotations=heads,
        drift_info=_drift_summary(direct, lever, cfg),
        windows=wins,
        q_VI_smoothed=q_sm,
        windows_info=_windows_summary(wins, n_unf, route, direct),
        sensitivity=_time_tag_summary(tr, model, direct.q_VA, errors, cluster.summary["systematics"]),
        windows_time_s=t_win,
        warnings=(*(() if note is None else (note,)), *_fit_warnings(direct, lever)),
    )


Q_TA_BOUND_NOTE = (
    "covariance of the mount solve with the declared time-tag and slow-error priors (the independent"
    " bound of q_TA is in docs/independent_crlb.md, not in this report)"
)


def q_TA_estimates(cluster, inst):
    """Per used head: q_TA with its covariance (T axes): the mount solve's noise and the part of the
    declared time-tag and slow-error priors the mounts absorb; ``crlb`` None."""
    out = []
    for k, idx in enumerate(cluster.used):
        q_TA = cluster.mounts.q_TA[k]
        C_TA = dcm_from_quat(q_TA)
        X = cluster.systematics.mount_factors[3 * k : 3 * k + 3]  # noise, time tags, slow errors
        cov_T = C_TA @ (X @ X.T) @ C_TA.T
        q_nom = np.asarray(inst.head(idx).q_TB_nominal)
        name = inst.head(idx).name
        out.append(
            RotationEstimate(
                f"q_TA head {idx} ({name})",
                f"T{idx + 1}",
                "A",
                q_TA,
                cov_T,
                None,  # no independent bound: the mount solve's own covariance is all there is
                q_nom if q_nom[0] >= 0 else -q_nom,
                T_AXES,
            )
        )
    return tuple(out)
