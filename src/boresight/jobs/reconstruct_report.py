"""The report directory of ``boresight reconstruct``: the error budget over time, result.json, index.html.

The attitude products themselves (AEM, CSV) are written by :func:`boresight.jobs.reconstruct.reconstruct_run`;
this module adds what every job's report has: ``figures/attitude_error_budget.png``,
``result.json`` (format name ``boresight-reconstruct`` under the report convention header) and
``index.html``, through :mod:`boresight.io.report` and :mod:`boresight.plots`. With a truth file
(simulated runs) the error of each sample against the truth is in the figure and the numbers.
"""

import numpy as np

from ..constants import ARCSEC
from ..errors import InputError, ParseError

__all__ = [
    "REPORT_FORMAT",
    "error_budget",
    "report_body",
    "truth_errors",
    "truth_q_VI",
    "write_reconstruct_report",
]

REPORT_FORMAT = "boresight-reconstruct"


def _slerp(t_s, q, t):
    """q(t) by spherical linear interpolation of samples (NaN outside ``t_s``)."""
    from scipy.spatial.transform import Slerp

    from ..attitude.scipy_bridge import quat_from_rotation, rotation_from_quat

    t_s, t = np.asarray(t_s, dtype=float), np.asarray(t, dtype=float)
    out = np.full((t.size, 4), np.nan)
    inside = (t >= t_s[0]) & (t <= t_s[-1])
    if inside.any():
        r = Slerp(t_s, rotation_from_quat(np.asarray(q, dtype=float)))(t[inside])
        out[inside] = quat_from_rotation(r)
    return out


def truth_q_VI(doc, t):
    """True q_VI at ``t`` from a simulator's ``truth.json`` document (NaN rows where it has none).

    Inside the polygon pass's tracker span: ``polygon.attitude.q_VI`` (the warm alignment);
    elsewhere ``q_VS ∘ q_SB ∘ q_BI(t)`` from ``attitude`` (the cold one). Both are slerped between
    their samples (10 Hz or the truth's ``rate_hz``; the interpolation error is far below a mas for
    these smooth motions).
    """
    from ..attitude import compose

    att = doc["attitude"]
    q_VB = compose(np.array(doc["telescope"]["q_VS"]), np.array(doc["telescope"]["q_SB"]))
    q_BI = _slerp(att["t_s"], att["q_BI"], t)
    q = compose(q_VB, np.where(np.isnan(q_BI), 1.0, q_BI))
    q[np.isnan(q_BI[:, 0])] = np.nan
    poly = doc.get("polygon")
    if poly is not None:
        pa = poly["attitude"]
        q_p = _slerp(pa["t_s"], pa["q_VI"], t)
        have = ~np.isnan(q_p[:, 0])
        q[have] = q_p[have]
    return q


def truth_errors(truth_path, epoch, rec):
    """``rotvec(q_true ∘ conj(q_est))`` [arcsec, V axes] per sample against a truth file (NaN without truth).

    ParseError when the truth's epoch is not the run's (a truth of another run).
    """
    from ..attitude import canonical, compose, conj, rotvec_from_quat
    from .calibrate.truth import load_truth

    doc = load_truth(truth_path)
    try:
        same = abs(epoch.seconds_until(type(epoch).from_iso(doc["epoch"], doc["time_scale"]))) < 1e-6
    except (KeyError, TypeError, InputError):
        same = False
    if not same:
        raise ParseError(
            f"truth epoch {doc.get('epoch')!r} is not the run's epoch {epoch.iso(9)}: a truth of another run",
            path=truth_path,
            field="epoch",
        )
    q_true = truth_q_VI(doc, rec.t_s)
    ok = ~np.isnan(q_true[:, 0])
    e = np.full((rec.t_s.size, 3), np.nan)
    if ok.any():
        e[ok] = rotvec_from_quat(canonical(compose(q_true[ok], conj(rec.q_VI[ok])))) / ARCSEC
    return e


def error_budget(rec, cov_VA, err):
    """Per-sample 1σ [arcsec] of roll (v1) and tilt (hypot of v2, v3): all, trackers, alignment."""

    def roll_tilt(cov):
        d = np.sqrt(np.clip(np.diagonal(cov, axis1=-2, axis2=-1), 0.0, None)) / ARCSEC
        return d[..., 0], np.hypot(d[..., 1], d[..., 2])

    out = {}
    out["roll"], out["tilt"] = roll_tilt(rec.cov_V)
    sys_ = np.zeros_like(rec.cov_cluster_V) if rec.cov_systematic_V is None else rec.cov_systematic_V
    out["cluster_roll"], out["cluster_tilt"] = roll_tilt(rec.cov_cluster_V + sys_)
    out["systematic_roll"], out["systematic_tilt"] = roll_tilt(sys_)
    out["alignment_roll"], out["alignment_tilt"] = (float(x) for x in roll_tilt(np.asarray(cov_VA)))
    if err is not None:
        out["err_roll"], out["err_tilt"] = np.abs(err[:, 0]), np.hypot(err[:, 1], err[:, 2])
    return out


def _stats(x):
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if not x.size:
        return None
    return {
        "median": float(np.median(x)),
        "rms": float(np.sqrt(np.mean(x**2))),
        "max": float(np.max(x)),
    }


def report_body(
    run, calibration_dir, aem_path, csv_path, rec, settings, excluded, budget, eop_info, csv_format
):
    """The ``result.json`` body of the reconstruct report (``docs/formats.md``)."""
    body = {
        "format_name": REPORT_FORMAT,
        "run_dir": str(run),
        "calibration_dir": str(calibration_dir),
        "products": {"aem": str(aem_path), "csv": str(csv_path), "csv_format": csv_format},
        "config": {
            "cluster": {
                k: settings[k] for k in ("max_gap_s", "max_rate_deg_s", "smoother_window", "smoother_order")
            },
            "cluster_settings_source": settings["source"],
            "alignment_covariance": settings.get("alignment_covariance", ""),
            "eop": eop_info["source"],
        },
        "samples": int(rec.t_s.size),
        "t_span_s": [float(rec.t_s[0]), float(rec.t_s[-1])],
        "segments_s": [list(s) for s in rec.segments],
        "extrapolated": int(rec.extrapolated.sum()),
        "heads_used": list(rec.heads_used),
        "heads_excluded": [{"head": p, "reason": r} for p, r in excluded],
        "fusion_chi2_per_dof": rec.fusion_chi2_per_dof,
        "error_budget": {
            "axes": ["roll about v1 (line of sight)", "tilt of v1 (hypot of v2, v3)"],
            "sigma_roll_arcsec": _stats(budget["roll"]),
            "sigma_tilt_arcsec": _stats(budget["tilt"]),
            "sigma_roll_trackers_arcsec": _stats(budget["cluster_roll"]),
            "sigma_tilt_trackers_arcsec": _stats(budget["cluster_tilt"]),
            "sigma_roll_tracker_systematics_arcsec": _stats(budget["systematic_roll"]),
            "sigma_tilt_tracker_systematics_arcsec": _stats(budget["systematic_tilt"]),
            "sigma_roll_alignment_arcsec": budget["alignment_roll"],
            "sigma_tilt_alignment_arcsec": budget["alignment_tilt"],
        },
        "accounting": {"cluster_samples": rec.accounting},
        "earth_orientation": eop_info,
        "warnings": [],
    }
    if "err_roll" in budget:
        n_true = int(np.count_nonzero(np.isfinite(budget["err_roll"])))
        body["truth"] = {
            "samples_with_truth": n_true,
            "error_roll_arcsec": _stats(budget["err_roll"]),
            "error_tilt_arcsec": _stats(budget["err_tilt"]),
        }
        if n_true < rec.t_s.size:
            body["warnings"].append(f"{rec.t_s.size - n_true} sample(s) outside the truth's attitude samples")
    return body


def write_reconstruct_report(out, header, body, rec, budget, figures=True):
    """Write ``figures/``, ``result.json`` and ``index.html`` into ``out``; returns the paths."""
    from ..io.report import write_index_html, write_result_json

    out.mkdir(parents=True, exist_ok=True)
    figs = _budget_figure(out, rec, budget) if figures and rec.t_s.size else []
    body["figures"] = [p for _, p in figs]
    paths = [str(out / p) for _, p in figs]
    paths.append(str(write_result_json(out / "result.json", body, header=header)))
    paths.append(
        str(
            write_index_html(
                out / "index.html",
                header=header,
                title="boresight reconstruct report",
                accounting=body["accounting"],
                warnings=body["warnings"],
                figures=figs,
                facts=_page_facts(body),
                files=[("this report's numbers (JSON)", "result.json")],
                tables=[("Error budget [arcsec]", ("quantity", "median", "rms", "max"), _budget_rows(body))],
            )
        )
    )
    return paths


def _budget_figure(out, rec, budget):
    """``[(caption, path relative to out)]`` of the error-budget figure, written into ``out/figures``."""
    from ..plots import plot_attitude_error_budget, save_figure

    (out / "figures").mkdir(exist_ok=True)
    fig = plot_attitude_error_budget(
        rec.t_s,
        budget["roll"],
        budget["tilt"],
        cluster_roll_arcsec=budget["cluster_roll"],
        cluster_tilt_arcsec=budget["cluster_tilt"],
        alignment_roll_arcsec=budget["alignment_roll"],
        alignment_tilt_arcsec=budget["alignment_tilt"],
        truth_roll_arcsec=budget.get("err_roll"),
        truth_tilt_arcsec=budget.get("err_tilt"),
        extrapolated=rec.extrapolated,
    )
    save_figure(fig, out / "figures" / "attitude_error_budget.png")
    return [
        (
            "Attitude error budget over time: roll and tilt of the line of sight",
            "figures/attitude_error_budget.png",
        )
    ]


def _budget_rows(body):
    """The page's error-budget rows ``(quantity, median, rms, max)`` of ``body``, with the truth's errors."""
    eb = body["error_budget"]

    def row(name, key):
        # the alignment's σ is one number for the whole span: the same in every column
        st = eb[key] if isinstance(eb[key], dict) else {"median": eb[key], "rms": eb[key], "max": eb[key]}
        return (name, f"{st['median']:.3f}", f"{st['rms']:.3f}", f"{st['max']:.3f}")

    rows = [
        row("σ roll, in all", "sigma_roll_arcsec"),
        row("σ roll, star trackers", "sigma_roll_trackers_arcsec"),
        row("σ roll, alignment", "sigma_roll_alignment_arcsec"),
        row("σ tilt, in all", "sigma_tilt_arcsec"),
        row("σ tilt, star trackers", "sigma_tilt_trackers_arcsec"),
        row("σ tilt, alignment", "sigma_tilt_alignment_arcsec"),
    ]
    tru = body.get("truth")
    if tru is not None:
        for name, key in (
            ("|error| roll vs truth", "error_roll_arcsec"),
            ("|error| tilt vs truth", "error_tilt_arcsec"),
        ):
            st = tru[key]
            if st is not None:
                rows.append((name, f"{st['median']:.3f}", f"{st['rms']:.3f}", f"{st['max']:.3f}"))
    return rows


def _page_facts(body):
    """The page's facts ``(label, value)`` of ``body``: run, calibration, products, samples, heads, EOP."""
    return [
        ("run directory", body["run_dir"]),
        ("calibration", body["calibration_dir"]),
        (
            "attitude products",
            f"{body['products']['aem']} (CCSDS AEM), {body['products']['csv']} (CSV with covariances)",
        ),
        (
            "samples",
            f"{body['samples']}, t = {body['t_span_s'][0]!r} .. {body['t_span_s'][1]!r} s, "
            f"{body['extrapolated']} extrapolated",
        ),
        ("heads used", ", ".join(str(p) for p in body["heads_used"])),
        ("fusion χ²/dof", f"{body['fusion_chi2_per_dof']:.3f}"),
        (
            "Earth orientation",
            "not used by q_VI (GCRS); recorded for Earth-fixed use: " + body["earth_orientation"]["note"],
        ),
    ]
