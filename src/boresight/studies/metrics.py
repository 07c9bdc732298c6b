"""Per-run metrics of a study: errors against the truth, reported σ, CRLB, NEES, counts ([SB] Fig. 3, 5).

Conventions (every column carries its unit)
-------------------------------------------
* A rotation error is ``estimate − truth``: ``err = −rotvec(compose(q_true, conj(q_est)))``,
  components in the estimated frame (V for q_VA, S for q_SA, T for q_TA); ``σ`` and ``CRLB`` are
  the square roots of the diagonals of the reported covariance and of the Cramér-Rao bound.
* ``NEES = errᵀ cov⁻¹ err`` (3 dof): χ²(3) for an honest covariance.
* δφe (``tilt``) is the angle between the estimated and true v1 (≥ 0); δφx (``twist``) the signed
  turn about v1 ([SB] Sec. 5, :func:`boresight.attitude.error_angles.tilt_and_twist`). Their σ and
  CRLB columns are ``sqrt(P22 + P33)`` (the RMS that δφe should have: both tilt axes) and
  ``sqrt(P11)``.
* Per-window columns (``win_*``) are RMS over the valid windows of the run: the QMD over runs is
  then ``sqrt(mean(win_*_qmd²))``.

Metric groups (``[study] metrics``)
-----------------------------------
``alignment``
    q_VA by the direct GLS solve over all transits, positions and column drifts (``VA_*``).
``alignment_positions``
    q_VA by the direct GLS solve over the positions alone, the lever arm (``VAp_*``).
``alignment_windows``
    q_VA by the paper's route, moving windows averaged on SO(3) (``VAw_*``).
``q_SA``
    q_SA for S declared by the nominal q_VS (``SA_*``; the star data do not observe S).
``q_TA``
    (pipeline model) per-head mounts relative to A, heads 0..7 (``TA{p}_*``).
``q_VT``
    (pipeline model) the gauge-free V relative to each head, heads 0..7 (``VT{p}_*``).

CRLB columns: the pipeline model fills them with the independent bound of the simulator's model
(:mod:`boresight.simulation.fisher`, when the study keeps ``calibration.report.independent_bound``
on); the synthetic model with the information of the estimator's own model (a formal bound).
``windows``
    [SB] Fig. 3: δφe, δφx of the moving-window attitude q_VI(t_c) vs truth, the mean reported σ
    (QUEST covariance) and the per-window CRLB (centroid noise of the window's own stars), at the
    config's window size n (``calibration.windows.n_stars``).
``inertial``
    [SB] Fig. 5: δφx of the telescope's inertial attitude from telescope data with SG smoothing of
    the window sequence (the paper's route; ``calibration.windows.sg_window``/``sg_order``), and the
    CRLB of an inertial attitude under a *known* motion over the whole measuring base
    (:func:`boresight.calibration.crlb.inertial_fisher`, centroid noise only), RMS over the window
    times; ``base_deg`` is the measuring base (first open to last close of the cover × scan rate).
``counts``
    transits, windows (valid, unusable, flagged), heads, χ²/dof of the direct solve.

Timings ``t_simulate_s``, ``t_calibrate_s``, ``t_metrics_s`` are in every row (:mod:`.runner`).
"""

import numpy as np

from ..attitude import compose, conj, dcm_from_quat, rotate, rotvec_from_quat
from ..attitude.error_angles import tilt_and_twist
from ..constants import ARCSEC, DEG

__all__ = [
    "MAX_HEADS",
    "compute_pipeline",
    "compute_synthetic",
    "metric_columns",
    "metric_groups",
    "rotation_metrics",
]

MAX_HEADS = 8
_ROT_FIELDS = (
    *(f"err{i}_arcsec" for i in (1, 2, 3)),
    *(f"sigma{i}_arcsec" for i in (1, 2, 3)),
    *(f"crlb{i}_arcsec" for i in (1, 2, 3)),
    "tilt_err_arcsec",
    "twist_err_arcsec",
    "tilt_sigma_arcsec",
    "twist_sigma_arcsec",
    "tilt_crlb_arcsec",
    "twist_crlb_arcsec",
    "nees",
)


def _rot_cols(prefix):
    return [f"{prefix}_{f}" for f in _ROT_FIELDS]


_WINDOW_COLS = [
    "win_n",
    "win_count",
    "win_valid",
    "win_tilt_qmd_arcsec",
    "win_twist_qmd_arcsec",
    "win_tilt_sigma_arcsec",
    "win_twist_sigma_arcsec",
    "win_tilt_crlb_arcsec",
    "win_twist_crlb_arcsec",
    "win_nees_mean",
]
_INERTIAL_COLS = [
    "base_deg",
    "inert_sg_twist_qmd_arcsec",
    "inert_sg_tilt_qmd_arcsec",
    "inert_raw_twist_qmd_arcsec",
    "inert_crlb_twist_arcsec",
    "inert_crlb_tilt_arcsec",
    "inert_sg_unfiltered",
]
_COUNT_COLS = [
    "n_transits",
    "n_windows",
    "n_windows_valid",
    "n_windows_unusable",
    "n_windows_flagged",
    "n_heads",
    "direct_chi2_dof",
]
_GROUPS = {
    "alignment": _rot_cols("VA"),
    "alignment_positions": _rot_cols("VAp"),
    "alignment_windows": _rot_cols("VAw"),
    "q_SA": _rot_cols("SA"),
    "q_TA": [c for p in range(MAX_HEADS) for c in _rot_cols(f"TA{p}")],
    "q_VT": [c for p in range(MAX_HEADS) for c in _rot_cols(f"VT{p}")],
    "windows": _WINDOW_COLS,
    "inertial": _INERTIAL_COLS,
    "counts": _COUNT_COLS,
}
_BY_MODEL = {
    "synthetic": (
        "alignment",
        "alignment_positions",
        "alignment_windows",
        "q_SA",
        "windows",
        "inertial",
        "counts",
    ),
    "pipeline": (
        "alignment",
        "alignment_positions",
        "alignment_windows",
        "q_SA",
        "q_TA",
        "q_VT",
        "windows",
        "inertial",
        "counts",
    ),
}


def metric_groups(model):
    """``{group: columns}`` available for ``model`` ("synthetic" or "pipeline")."""
    return {g: list(_GROUPS[g]) for g in _BY_MODEL[model]}


def metric_columns(metrics):
    """The metric columns of the requested groups, in order."""
    return [c for g in metrics for c in _GROUPS[g]]


def _sq(x):
    return float(np.sqrt(max(float(x), 0.0)))


def rotation_metrics(prefix, q_true, q_est, cov, crlb=None):
    """The ``{prefix}_*`` columns of one rotation estimate (module docstring); cov/crlb in rad²."""
    e = -rotvec_from_quat(compose(np.asarray(q_true, float), conj(np.asarray(q_est, float))))
    cov = np.asarray(cov, dtype=np.float64)
    out = {}
    for i in range(3):
        out[f"{prefix}_err{i + 1}_arcsec"] = float(e[i] / ARCSEC)
        out[f"{prefix}_sigma{i + 1}_arcsec"] = _sq(cov[i, i]) / ARCSEC
        out[f"{prefix}_crlb{i + 1}_arcsec"] = np.nan if crlb is None else _sq(crlb[i, i]) / ARCSEC
    tt = tilt_and_twist(compose(np.asarray(q_est, float), conj(np.asarray(q_true, float))))
    out[f"{prefix}_tilt_err_arcsec"] = float(tt.tilt) / ARCSEC
    out[f"{prefix}_twist_err_arcsec"] = float(tt.twist) / ARCSEC
    out[f"{prefix}_tilt_sigma_arcsec"] = _sq(cov[1, 1] + cov[2, 2]) / ARCSEC
    out[f"{prefix}_twist_sigma_arcsec"] = _sq(cov[0, 0]) / ARCSEC
    out[f"{prefix}_tilt_crlb_arcsec"] = np.nan if crlb is None else _sq(crlb[1, 1] + crlb[2, 2]) / ARCSEC
    out[f"{prefix}_twist_crlb_arcsec"] = np.nan if crlb is None else _sq(crlb[0, 0]) / ARCSEC
    out[f"{prefix}_nees"] = float(e @ np.linalg.solve(cov, e))
    return out


def _rms(x):
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else np.nan


def window_metrics(wins, transits, q_VI_true):
    """``win_*`` columns: errors, reported σ, per-window CRLB and NEES of the raw window attitudes.

    The per-window bound is the centroid-noise Fisher information of the window's usable stars,
    ``J = Σ_k G_kᵀ G_k / σ_k²`` at their true directions in V (cumulative sums over the transits).
    """
    from ..calibration.alignment_model import tangent_model
    from ..calibration.windows import window_errors

    e = window_errors(wins, q_VI_true)
    ok = np.flatnonzero(wins.valid)
    out = {
        "win_n": int(wins.n),
        "win_count": len(wins),
        "win_valid": int(ok.size),
        "win_tilt_qmd_arcsec": _rms(e.tilt) / ARCSEC,
        "win_twist_qmd_arcsec": _rms(e.twist) / ARCSEC,
    }
    if ok.size == 0:
        out.update({k: np.nan for k in _WINDOW_COLS if k not in out})
        return out
    P = wins.cov[ok]
    out["win_tilt_sigma_arcsec"] = _rms(np.sqrt(P[:, 1, 1] + P[:, 2, 2])) / ARCSEC
    out["win_twist_sigma_arcsec"] = _rms(np.sqrt(P[:, 0, 0])) / ARCSEC
    p_all = rotate(np.asarray(q_VI_true(transits.t_s)), transits.u_I)
    _, G = tangent_model(p_all)
    w = np.where(transits.usable, 1.0 / transits.sigma**2, 0.0)
    M = np.einsum("kai,kaj,k->kij", G, G, w)
    cum = np.concatenate([np.zeros((1, 3, 3)), np.cumsum(M, axis=0)])
    J = cum[wins.stop[ok]] - cum[wins.start[ok]]
    det = np.linalg.det(J)
    good = np.isfinite(det) & (np.abs(det) > 0)
    C = np.full(J.shape, np.nan)
    C[good] = np.linalg.inv(J[good])
    out["win_tilt_crlb_arcsec"] = _rms(np.sqrt(C[:, 1, 1] + C[:, 2, 2])) / ARCSEC
    out["win_twist_crlb_arcsec"] = _rms(np.sqrt(C[:, 0, 0])) / ARCSEC
    d = -rotvec_from_quat(compose(np.asarray(q_VI_true(wins.t_c[ok])), conj(wins.q_VI[ok])))
    nees = np.einsum("wi,wi->w", d, np.linalg.solve(P, d[..., None])[..., 0])
    out["win_nees_mean"] = float(np.mean(nees))
    return out


def inertial_metrics(wins, q_smooth, n_unfiltered, transits, q_VI_true, cover, rate_deg_s):
    """``inert_*`` columns and ``base_deg`` ([SB] Fig. 5, module docstring)."""
    from ..calibration.alignment_model import tangent_model
    from ..calibration.windows import window_errors

    cover = np.asarray(cover, dtype=np.float64).reshape(-1, 2)
    out = {"base_deg": float((cover[:, 1].max() - cover[:, 0].min()) * rate_deg_s)}
    raw = window_errors(wins, q_VI_true)
    sm = window_errors(wins, q_VI_true, q_smooth)
    out["inert_sg_twist_qmd_arcsec"] = _rms(sm.twist) / ARCSEC
    out["inert_sg_tilt_qmd_arcsec"] = _rms(sm.tilt) / ARCSEC
    out["inert_raw_twist_qmd_arcsec"] = _rms(raw.twist) / ARCSEC
    out["inert_sg_unfiltered"] = int(n_unfiltered)
    # known-motion bound: J(t_c) = C_VI(t_c) N C_VI(t_c)ᵀ, N = Σ_k C_VI(t_k)ᵀ G_kᵀ G_k C_VI(t_k) / σ_k²
    use = np.flatnonzero(transits.usable)
    C_k = dcm_from_quat(np.asarray(q_VI_true(transits.t_s[use])))
    p = np.einsum("kij,kj->ki", C_k, transits.u_I[use])
    _, G = tangent_model(p)
    GC = G @ C_k
    Nmat = np.einsum("kai,kaj,k->ij", GC, GC, 1.0 / transits.sigma[use] ** 2)
    ok = np.flatnonzero(wins.valid)
    if ok.size == 0 or use.size < 2:
        out["inert_crlb_twist_arcsec"] = out["inert_crlb_tilt_arcsec"] = np.nan
        return out
    N_inv = np.linalg.inv(Nmat)
    C_c = dcm_from_quat(np.asarray(q_VI_true(wins.t_c[ok])))
    cov_c = C_c @ N_inv @ np.swapaxes(C_c, -1, -2)
    out["inert_crlb_twist_arcsec"] = _rms(np.sqrt(cov_c[:, 0, 0])) / ARCSEC
    out["inert_crlb_tilt_arcsec"] = _rms(np.sqrt(cov_c[:, 1, 1] + cov_c[:, 2, 2])) / ARCSEC
    return out


# ------------------------------------------------------------------------------------------ synthetic
def compute_synthetic(run, cfg, metrics, timer):
    """Run the in-memory stages on a :class:`~.fastsim.SyntheticRun` and compute the requested groups.

    ``timer(label)`` marks the end of the estimation ("calibrate") before the truth comparison.
    """
    from ..calibration.alignment import alignment_from_windows, q_SA_from, solve_alignment
    from ..calibration.crlb import alignment_crlb
    from ..calibration.windows import moving_windows, smooth_window_attitudes
    from ..instruments import Q_VS0

    tr, model, g = run.transits, run.cluster, run.geometry
    if len(tr) < 3:
        from ..errors import InputError

        raise InputError(f"only {len(tr)} transit(s) registered: the alignment needs at least 3")
    need = set(metrics)
    est = {}
    # the cluster error model at the transits: only the alignment products and their bound use it
    uses_errors = need & {"alignment", "alignment_positions", "alignment_windows", "q_SA", "counts"}
    errors = model.errors(tr.t_s[tr.usable]) if uses_errors else None

    def windows_with(q_AI):
        return moving_windows(tr, q_AI, cfg.window_stars, max_gap_s=cfg.window_max_gap_s,
                              alpha=cfg.window_alpha,
                              condition_warn=None)  # fmt: skip

    if need & {"alignment_windows", "counts"} or run.params.window_motion == "cluster":
        est["wins"] = windows_with(model.q_AI)
    if need & {"windows", "inertial"}:
        est["wins_t"] = est["wins"] if run.params.window_motion == "cluster" else windows_with(run.q_AI_true)
    if "inertial" in need:
        est["q_sm"], est["n_unf"] = smooth_window_attitudes(
            est["wins_t"],
            window=cfg.window_sg_window,
            order=cfg.window_sg_order,
            max_gap_s=cfg.window_max_gap_s,
        )
    kw = {"weighting": "gls", "n_iter": cfg.alignment_n_iter, "errors": errors}
    if need & {"alignment_positions"} or (
        need & {"alignment", "q_SA", "counts"} and not cfg.alignment_use_drift
    ):
        est["positions"] = solve_alignment(tr, model, **kw)
    if need & {"alignment", "q_SA", "counts"}:
        est["direct"] = (
            solve_alignment(tr, model, drift_geometry=g.nominal(), **kw)
            if cfg.alignment_use_drift
            else est["positions"]
        )
    if "alignment_windows" in need:
        est["route"] = alignment_from_windows(est["wins"], tr, model, errors=errors)
    if "q_SA" in need:
        est["q_SA"] = q_SA_from(est["direct"], Q_VS0, np.zeros((3, 3)))
    timer("calibrate")

    out = {}
    use = tr.usable
    p_V = rotate(run.q_VA, rotate(run.q_AI_true(tr.t_s[use]), tr.u_I[use]))
    bound = None
    if need & {"alignment", "alignment_positions", "alignment_windows", "q_SA"}:
        bound = alignment_crlb(p_V, tr.sigma[use], run.q_VA, errors)  # formal: positions only
    if "alignment" in need:
        d = est["direct"]
        out.update(rotation_metrics("VA", run.q_VA, d.q_VA, d.cov, bound.cov))
    if "alignment_positions" in need:
        d = est["positions"]
        out.update(rotation_metrics("VAp", run.q_VA, d.q_VA, d.cov, bound.cov))
    if "alignment_windows" in need:
        r = est["route"]
        out.update(rotation_metrics("VAw", run.q_VA, r.q_VA, r.cov, bound.cov))
    if "q_SA" in need:
        q_SA, cov_SA = est["q_SA"]
        q_SA_true = compose(conj(Q_VS0), run.q_VA)  # S as declared: the nominal q_VS
        C_SV = dcm_from_quat(Q_VS0).T
        out.update(rotation_metrics("SA", q_SA_true, q_SA, cov_SA, C_SV @ bound.cov @ C_SV.T))
    if "windows" in need:
        out.update(window_metrics(est["wins_t"], tr, run.q_VI_true))
    if "inertial" in need:
        out.update(
            inertial_metrics(
                est["wins_t"], est["q_sm"], est["n_unf"], tr, run.q_VI_true, run.cover, run.rate / DEG
            )
        )
    if "counts" in need:
        w = est["wins"]
        d = est["direct"]
        out.update(
            {
                "n_transits": int(use.sum()),
                "n_windows": len(w),
                "n_windows_valid": int(w.valid.sum()),
                "n_windows_unusable": len(w.unusable),
                "n_windows_flagged": len(w.flagged),
                "n_heads": None,
                "direct_chi2_dof": d.chi2 / d.dof if d.dof > 0 else np.nan,
            }
        )
    return out


# ------------------------------------------------------------------------------------------- pipeline
def _rot_from_estimate(prefix, q, cov, truth_err, crlb_sigma_arcsec=None):
    """Columns from an estimate (q, cov) and its truth comparison (``q_true``); CRLB σ per axis ["]."""
    crlb = None if crlb_sigma_arcsec is None else np.diag((np.asarray(crlb_sigma_arcsec) * ARCSEC) ** 2)
    return rotation_metrics(prefix, np.asarray(truth_err["q_true"], dtype=np.float64), q, cov, crlb)


def _independent(tru, key):
    ic = tru.get("independent_crlb")
    if ic is None:
        return None
    if key.startswith("VT"):
        rows = [r for r in ic["q_VT"] if r["head"] == int(key[2:])]
        return rows[0]["crlb_sigma_arcsec"] if rows else None
    e = ic["estimates"].get(key)
    return None if e is None else e["crlb_sigma_arcsec"]


def compute_pipeline(st, outcome, metrics, sim_info):
    """Columns from :func:`boresight.jobs.calibrate.run_stages` results and the written report's outcome.

    ``outcome.truth`` (truth.json comparison) must be present; ``sim_info`` holds the scenario's
    ``cover_open_s`` and ``rate_deg_s`` (for the measuring base) and ``q_VI_true`` (a callable, from
    :func:`boresight.jobs.calibrate.truth.truth_comparison`).
    """
    tru = outcome.truth
    need = set(metrics)
    out = {}
    for group, prefix, est, key, crlb_key in (
        ("alignment", "VA", outcome.q_VA_direct, "q_VA_direct", "direct"),
        ("alignment_positions", "VAp", outcome.q_VA_positions_only, "q_VA_positions_only", "positions_only"),
        ("alignment_windows", "VAw", outcome.q_VA_windows, "q_VA_windows", "windows"),
        ("q_SA", "SA", outcome.q_SA, "q_SA", None),
    ):
        if group in need:
            crlb = None if crlb_key is None else _independent(tru, crlb_key)
            out.update(_rot_from_estimate(prefix, est.q, est.cov, tru[key], crlb))
    if "q_TA" in need:
        for est, err in zip(outcome.q_TA, tru["q_TA"], strict=True):
            p = int(est.frame[1:]) - 1
            if p < MAX_HEADS:
                out.update(_rot_from_estimate(f"TA{p}", est.q, est.cov, err))
    if "q_VT" in need:
        hr = outcome.q_VT
        for k, p in enumerate(hr.heads):
            if p < MAX_HEADS:
                crlb = _independent(tru, f"VT{p}")
                out.update(_rot_from_estimate(f"VT{p}", hr.q_VT[k], hr.cov[k], tru["q_VT"][k], crlb))
    q_VI_true = sim_info["q_VI_true"]
    if "windows" in need:
        out.update(window_metrics(st.windows, st.transits, q_VI_true))
    if "inertial" in need:
        cover, rate_deg_s = sim_info["cover_open_s"], sim_info["rate_deg_s"]
        out.update(
            inertial_metrics(
                st.windows,
                st.q_VI_smoothed,
                outcome.windows.get("n_unfiltered", 0),
                st.transits,
                q_VI_true,
                cover,
                rate_deg_s,
            )
        )
    if "counts" in need:
        w = outcome.windows
        out.update(
            {
                "n_transits": len(st.transits),
                "n_windows": w["n_windows"],
                "n_windows_valid": w["n_valid"],
                "n_windows_unusable": len(w["unusable"]),
                "n_windows_flagged": len(w["flagged"]),
                "n_heads": len(outcome.heads_used),
                "direct_chi2_dof": w["direct_chi2"] / w["direct_dof"] if w["direct_dof"] else np.nan,
            }
        )
    return out
