"""The report directory of ``boresight calibrate``: figures and result files.

Order of writing (each file atomic): ``figures/*.png``, ``result.json``, ``alignment.apm``,
``residuals.csv``, ``index.html`` (which refers to the figures, so they come first). Layout and
fields: ``docs/formats.md``, "Report directory". Nothing here reads the clock: the same run and
config give byte-identical ``result.json``, ``residuals.csv`` and ``alignment.apm``.
"""

import pathlib

import numpy as np

from ...attitude import canonical, compose, conj, rotate
from ...calibration.star_acquisition import acquisition_record
from ...constants import ARCSEC
from ...errors import InputError
from .results import CalibrationOutcome
from .stages import Q_TA_BOUND_NOTE, V_AXES
from .truth import load_truth, truth_comparison, truth_rotations

__all__ = ["GAPS_NOTE", "REPORT_FILES", "gaps_line", "report_files", "result_body", "write_report"]


# ---------------------------------------------------------------------------------------------- body
def _est_dict(e):
    from ...io.report import rotation_summary

    rs = rotation_summary(e.name, e.q, e.cov, q_nominal=e.q_nominal, crlb_cov_rad2=e.crlb, axes=e.axes)
    d = {
        "name": e.name,
        "frame": e.frame,
        "relative_to": e.relative_to,
        "q": canonical(e.q),
        "q_nominal": canonical(e.q_nominal),
        "rotvec_from_nominal_arcsec": list(rs.estimate_arcsec),
        "cov_rad2": e.cov,
        "sigma_arcsec": list(rs.sigma_arcsec),
    }
    if e.crlb is not None:
        d["crlb_cov_rad2"] = e.crlb
        d["crlb_sigma_arcsec"] = list(rs.crlb_arcsec)
        d["sigma_over_crlb"] = (np.array(rs.sigma_arcsec) / np.array(rs.crlb_arcsec)).tolist()
    return d


def _accounting(st):
    acc = {}
    for k, v in st.run.accounting_dict().items():
        acc[k] = {"in": v["n_in"], "used": v["n_used"], "rejected": dict(v["rejected"])}
        acc[k]["repaired"] = dict(v["repaired"])  # renormalised, sign flips, reordered, past a chip edge
    acc.update(st.cluster.accounting)
    res = st.star_id
    acc["star_identification"] = {"in": res.n_in, "used": res.n_matched, "rejected": dict(res.counts)}
    return acc


def _residuals(st):
    """Per telescope transit: residual against the final direct alignment (used) or the star-id one."""
    res, tr, run = st.star_id, st.transits, st.run
    n = res.status.size
    cross = res.residual_V[:, 0] / ARCSEC
    along = res.residual_V[:, 1] / ARCSEC
    chi2 = res.chi2.copy()
    if len(tr):
        q = st.estimates["direct"].q
        p = rotate(q, rotate(st.cluster.model.q_AI(tr.t_s), tr.u_I))
        u = tr.u_V
        v2 = np.array([0.0, 1.0, 0.0])
        e_c = v2 - (u @ v2)[:, None] * u
        e_c /= np.linalg.norm(e_c, axis=1, keepdims=True)
        e_a = np.cross(e_c, u)
        r = u - p
        rows = st.matched_rows
        cross[rows] = np.einsum("ki,ki->k", r, e_c) / ARCSEC
        along[rows] = np.einsum("ki,ki->k", r, e_a) / ARCSEC
        chi2[rows] = ((cross[rows] ** 2 + along[rows] ** 2) * ARCSEC**2) / tr.sigma**2
    status = ["used" if s == "matched" else str(s) for s in res.status]
    ids = [None if c is None else int(c) for c in res.catalog_id]
    return {
        "t_s": run.telescope.t_s,
        "transit": np.arange(n),
        "catalog_id": ids,
        "status": status,
        "res_cross_arcsec": cross,
        "res_along_arcsec": along,
        "chi2": chi2,
        "mag": run.telescope.mag,
        "chip": run.telescope.chip,
        "column_px": run.telescope.column_px,
        "drift_px": run.telescope.drift_px,
    }


S_DEFINITION = (
    "S is the frame the instrument file declares through telescope.q_VS_nominal (with its declared"
    " σ, 0 when none): the star data observe V and A, not S (docs/roll_observability.md)"
)


def _head_rotations_dict(st):
    """q_VT_p per used head with the joint covariance: free of the definition of A."""
    from ...io.report import rotation_summary

    hr = st.head_rotations
    heads = []
    for k, p in enumerate(hr.heads):
        rs = rotation_summary(f"q_VT head {p}", hr.q_VT[k], hr.cov[k], axes=V_AXES)
        heads.append(
            {
                "head": p,
                "name": st.run.instrument.head(p).name,
                "frame": "V",
                "relative_to": f"T{p + 1}",
                "q": canonical(hr.q_VT[k]),
                "cov_rad2": hr.cov[k],
                "sigma_arcsec": list(rs.sigma_arcsec),
                "q_TB_nominal": canonical(np.asarray(st.run.instrument.head(p).q_TB_nominal)),
            }
        )
    return {
        "heads": heads,
        "cov_joint_rad2": hr.cov_joint,
        "note": (
            "V relative to each head's own frame T_p (V axes): independent of which heads define A;"
            " compare two calibrations with 'boresight compare'"
        ),
    }


GAPS_NOTE = (
    "a gap is a step between usable tracker samples larger than [cluster] max_gap_s (threshold_s), the"
    " largest step the cluster stage interpolates across: per head between its usable samples, and"
    " for the fused cluster attitude between the segments of its smoothed model, which is never"
    " bridged; a gap of the fused attitude lists as heads those without a usable sample inside it and"
    " as heads_with_data the others (too few valid together, or in a stretch shorter than the"
    " smoother window)"
)


def _extra_tables(st):
    """The tables of index.html: the gaps of the fused attitude and per head, the repairs, the acquisition."""
    return [_gaps_table(st), _repairs_table(st), _acquisition_table(st)]


def _gaps_table(st):
    """The page's table ``(title, columns, rows)`` of the tracker gaps: the fused attitude, then per head."""
    run, g = st.run, st.cluster.gaps
    names = {h.index: h.name for h in run.star_trackers.heads}

    def heads(ps):
        return ", ".join(f"{p} ({names.get(p, '')})" for p in ps) or "–"

    def span(r):
        return f"{r['start_s']:.3f}", f"{r['end_s']:.3f}", f"{r['duration_s']:.3f}"

    rows = [
        ("fused cluster", *span(r), heads(r["heads"]), f"heads with data: {heads(r['heads_with_data'])}")
        for r in g.get("cluster", ())
    ]
    for h in g.get("heads", ()):
        rows += [
            (
                f"head {h['head']} ({h['name']})",
                *span(r),
                heads(r["heads"]),
                f"{r['records_inside']} unusable record(s) inside" if r["records_inside"] else "no records",
            )
            for r in h["gaps"]
        ]
    if not rows:
        rows = [("none", "–", "–", "–", "–", "–")]
    return (
        f"Tracker gaps (steps > {g.get('threshold_s', float('nan')):g} s)",
        ("series", "start t_s", "end t_s", "duration [s]", "heads without usable data", "inside the gap"),
        rows,
    )


def _repairs_table(st):
    """The page's table ``(title, columns, rows)`` of the records repaired and kept, per stream."""
    rep = []
    for stream, entry in _accounting(st).items():
        if "repaired" not in entry:
            continue
        done = [(r, n) for r, n in entry["repaired"].items() if n]
        rep.append((stream, sum(n for _, n in done), "; ".join(f"{r}: {n}" for r, n in done) or "none"))
    return (
        "Repairs (records changed and kept, not rejected)",
        ("stream", "records repaired", "repair: records"),
        rep or [("none", 0, "–")],
    )


def _acquisition_table(st):
    """The page's table ``(title, columns, rows)`` of the star acquisition: the mode, and the wide search."""
    acq = acquisition_record(st.star_id)
    off = ", ".join("–" if x is None else f"{x:.2f}" for x in acq["offset_arcsec"])
    arow = [
        ("mode used", acq["mode"]),
        (
            "consensus support (transits)",
            f"{acq['consensus_support']} ({'ok' if acq['consensus_ok'] else 'failed'})",
        ),
        ("alignment offset found, V axes [arcsec]", off),
    ]
    arow += _wide_acquisition_rows(acq["acquisition"])
    return ("Star acquisition", ("item", "value"), arow)


def _wide_acquisition_rows(a):
    """The acquisition table's ``(item, value)`` rows of the wide acquisition record ``a`` (None: not run)."""
    if a is None:
        return [("wide acquisition", "not run: the a-priori pass sufficed")]
    aoff = ", ".join("–" if x is None else f"{x:.1f}" for x in a["offset_arcsec"])
    return [
        (
            "wide acquisition",
            f"ran ({a['trigger'].replace('_', ' ')}): "
            + ("acquired" if a["acquired"] else "NOT acquired: " + a["reason"]),
        ),
        ("candidate pairs that voted", str(a["n_candidates"])),
        ("best mode support / significant from", f"{a['support']} / {a['support_min']}"),
        (
            "false-lock probability",
            f"{a['false_lock_probability']:.2g}" if a["false_lock_probability"] is not None else "–",
        ),
        ("acquired offset, V axes [arcsec]", aoff),
        ("matched: a-priori pass / refined pass", f"{a['n_matched_prior']} / {a['n_matched_refined']}"),
    ]


def gaps_line(gaps):
    """One line on the tracker gaps for the summary and index.html."""
    c = gaps.get("cluster", ())
    per = [f"{h['head']} ({h['name']}) {h['n_gaps']}" for h in gaps.get("heads", ()) if h["n_gaps"]]
    if not c and not per:
        return f"none (no step > {gaps.get('threshold_s', float('nan')):g} s between usable samples)"
    text = f"{len(c)} in the fused cluster attitude ({sum(r['duration_s'] for r in c):.1f} s)"
    if c:
        text += (
            ": "
            + ", ".join(f"{r['start_s']:.1f}..{r['end_s']:.1f} s" for r in c[:5])
            + (" ..." if len(c) > 5 else "")
        )
    return text + "; per head: " + (", ".join(per) or "none") + f" (steps > {gaps['threshold_s']:g} s)"


def result_body(st, truth):
    est = st.estimates
    primary = est["direct"] if st.config.alignment_report == "direct" else est["windows"]
    d, w = est["direct"], est["windows"]
    ratio = (w.sigma_arcsec / d.sigma_arcsec).tolist()
    res = st.star_id
    body = {
        "run_dir": str(pathlib.Path(st.run.run_dir).name),
        "config": st.config.as_toml_dict(),
        "estimates": {
            "q_VA": {**_est_dict(primary), "method": st.config.alignment_report},
            "q_VA_direct": _est_dict(d),
            "q_VA_windows": _est_dict(w),
            "q_VA_positions_only": _est_dict(est["positions_only"]),
            "q_VA_limited": None if est["limited"] is None else _est_dict(est["limited"]),
            "q_SA": {**_est_dict(est["q_SA"]), "S_definition": S_DEFINITION},
            "q_TA": [
                {"head": p, **_est_dict(e), "bound": Q_TA_BOUND_NOTE}
                for p, e in zip(st.cluster.used, st.q_TA, strict=True)
            ],
            "q_VT": _head_rotations_dict(st),
            "drift": st.drift_info,
        },
        "sensitivity": st.sensitivity,
        "comparison": {
            "windows_over_direct_sigma": ratio,
            "better": "direct" if np.prod(ratio) >= 1.0 else "windows",
        },
        "cluster": {
            **st.cluster.summary,
            "heads_excluded": [{"head": p, "reason": r} for p, r in st.cluster.excluded],
        },
        "star_id": {
            "n_in": res.n_in,
            "n_matched": res.n_matched,
            "counts": dict(res.counts),
            "consensus_ok": bool(res.consensus_ok),
            "consensus_support": int(res.consensus_support),
            "consensus_delta_V_arcsec": (res.delta_V / ARCSEC).tolist(),
            "acquisition": acquisition_record(res),
            "rejections": [
                {
                    "transit": r.transit,
                    "t_s": r.t_s,
                    "reason": r.reason,
                    "catalog_id": None if r.catalog_id is None else int(r.catalog_id),
                    "residual_arcsec": None
                    if not np.all(np.isfinite(r.residual_V))
                    else (np.asarray(r.residual_V) / ARCSEC).tolist(),
                    "chi2": None if not np.isfinite(r.chi2) else float(r.chi2),
                }
                for r in res.rejections
            ],
        },
        "windows": st.windows_info,
        "gaps": {**st.cluster.gaps, "note": GAPS_NOTE},
        "accounting": _accounting(st),
        "warnings": list(st.warnings),
    }
    if st.earth_orientation is not None:
        body["earth_orientation"] = st.earth_orientation
    if truth is not None:
        body["truth"] = {k: v for k, v in truth.items() if not k.startswith("_")}
    return body


# --------------------------------------------------------------------------------------------- figures
def _figures(st, fig_dir, truth):
    """``[(caption, path relative to the report)]`` of the figures written into ``fig_dir``."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    cover = st.run.instrument.cover.open_s
    out = _window_errors_figure(st, fig_dir, truth, cover)
    out.append(_focal_plane_figure(st, fig_dir))
    out.append(_head_availability_figure(st, fig_dir, cover))
    out.append(_ccd_trace_figure(st, fig_dir, cover))
    return [(c, f"figures/{pathlib.Path(p).name}") for c, p in out]


def _window_errors_figure(st, fig_dir, truth, cover):
    """``[(caption, path)]`` of the moving-window errors figure, empty when no window is valid."""
    from ...attitude.error_angles import tilt_and_twist, tilt_twist_sigma
    from ...plots import plot_window_errors, save_figure

    wins = st.windows
    ok = wins.valid
    q_pred = compose(st.estimates["direct"].q, wins.q_AI_c)  # the cluster prediction C_VA q_AI at t_c
    tt = tilt_and_twist(compose(np.where(ok[:, None], wins.q_VI, q_pred), conj(q_pred)))
    sg = tilt_twist_sigma(np.where(ok[:, None, None], wins.cov, np.eye(3) * 1e-20))
    kw = {}
    if truth is not None:
        kw = {
            "truth_tilt_arcsec": truth["windows"]["tilt_arcsec"],
            "truth_twist_arcsec": truth["windows"]["twist_arcsec"],
        }
    sel = np.flatnonzero(ok)
    if not sel.size:
        return []
    kw = {k: np.asarray(v)[sel] for k, v in kw.items()}
    fig = plot_window_errors(
        wins.t_c[sel],
        tt.tilt[sel] / ARCSEC,
        tt.twist[sel] / ARCSEC,
        sigma_tilt_arcsec=np.sqrt(2.0) * sg.tilt[sel] / ARCSEC,
        sigma_twist_arcsec=sg.twist[sel] / ARCSEC,
        label="window estimate vs the star-tracker prediction",
        cover_open_s=cover,
        **kw,
    )
    return [
        ("Moving-window errors over the scan (δφe, δφx)", save_figure(fig, fig_dir / "window_errors.png"))
    ]


def _focal_plane_figure(st, fig_dir):
    """``(caption, path)`` of the transit residuals drawn on the focal plane."""
    from ...instruments import ccd_from_pixel
    from ...plots import plot_focal_plane_residuals, save_figure

    resid = _residuals(st)
    tel, g = st.run.telescope, st.geometry
    x = ccd_from_pixel(g, tel.chip, tel.column_px) * 1e3
    edges = sorted({float(e) * 1e3 for e in (*g.chip_starts_m, *g.chip_ends_m)})
    fig = plot_focal_plane_residuals(
        x[:, 0],
        x[:, 1],
        np.nan_to_num(resid["res_cross_arcsec"]),
        np.nan_to_num(resid["res_along_arcsec"]),
        outlier=np.array([s != "used" for s in resid["status"]]),
        chip_edges_mm=edges,
    )
    return "Transit residuals on the focal plane", save_figure(fig, fig_dir / "focal_plane_residuals.png")


def _head_availability_figure(st, fig_dir, cover):
    """``(caption, path)`` of the star-tracker heads' availability over time."""
    from ...plots import plot_head_availability, save_figure

    heads = st.run.star_trackers.heads
    fig = plot_head_availability(
        [h.t_s for h in heads],
        [np.where(h.outlier & (h.flags == 0), 8, h.flags) for h in heads],
        head_names=[h.name or f"T{h.index + 1}" for h in heads],
        cover_open_s=cover,
    )
    return "Star-tracker head availability", save_figure(fig, fig_dir / "head_availability.png")


def _ccd_trace_figure(st, fig_dir, cover):
    """``(caption, path)`` of the trace of the CCD line's ends on the sky, with the transits' stars."""
    from ...instruments import direction_V_from_pixel
    from ...plots import ccd_trace_I, plot_ccd_trace_sky, save_figure

    model, g = st.cluster.model, st.geometry
    t = np.clip(np.arange(model.t[0], model.t[-1], 5.0), model.t[0], model.t[-1])
    try:
        q_VI = compose(st.estimates["direct"].q, model.q_AI(t))
    except InputError:  # gaps in the cluster attitude: only the samples it answers
        t = model.t[:: max(1, round(5.0 / float(np.median(np.diff(model.t)))))]
        q_VI = compose(st.estimates["direct"].q, model.q_AI(t))
    ends = direction_V_from_pixel(
        g, np.array([0, len(g.chip_columns) - 1]), np.array([0.0, g.chip_columns[-1] - 1.0])
    )
    tr_I = ccd_trace_I(q_VI, ends)
    stars = st.star_id.u_star_I
    have = np.all(np.isfinite(stars), axis=1)
    fig = plot_ccd_trace_sky(
        tr_I[:, 0],
        tr_I[:, 1],
        t_s=t,
        cover_open_s=cover,
        stars_u_I=stars[have] if have.any() else None,
        star_used=st.star_id.matched[have] if have.any() else None,
    )
    return "Trace of the CCD line on the sky ([SB] Fig. 4)", save_figure(fig, fig_dir / "ccd_trace_sky.png")


# ----------------------------------------------------------------------------------------------- write
def _apm(st, path):
    """``alignment.apm`` (q_VA alone: one attitude per APM, as Orekit reads it) and beside it
    ``alignment.acm`` (every fixed rotation with its 3x3 covariance, :mod:`boresight.io.acm`), which
    the APM names as its companion; returns both paths (ACM first, as written)."""
    from ...io.acm import write_acm
    from ...io.apm import ApmQuaternion, AttitudeParameterMessage, write_apm

    est = st.estimates
    primary = est["direct"] if st.config.alignment_report == "direct" else est["windows"]
    rot = [
        ApmQuaternion("V", "A", tuple(canonical(primary.q)), primary.cov, (f"{primary.name}",)),
        ApmQuaternion(
            "S", "A", tuple(canonical(est["q_SA"].q)), est["q_SA"].cov, ("q_SA = conj(q_VS declared) o q_VA",)
        ),
    ]
    for p, e in zip(st.cluster.used, st.q_TA, strict=True):
        rot.append(ApmQuaternion(f"T{p + 1}", "A", tuple(canonical(e.q)), e.cov, (f"mount of head {p}",)))
    ep = st.run.epoch.iso(9).rstrip("Z")
    cd = st.config.report_creation_date or ep.split(".")[0]
    acm = pathlib.Path(path).with_suffix(".acm")
    write_acm(
        acm,
        rot,
        epoch=ep,
        time_system=st.run.instrument.time_scale,
        creation_date=cd,
        comments=("boresight calibrate: fixed rotations, covariances of the rotation-vector errors",),
    )
    msg = AttitudeParameterMessage(
        epoch=ep,
        time_system=st.run.instrument.time_scale,
        creation_date=cd,
        rotations=(rot[0],),
        comments=("boresight calibrate: the alignment q_VA; all fixed rotations in the companion ACM",),
        companion_acm=acm.name,
    )
    return str(acm), str(write_apm(path, msg))


REPORT_FILES = (
    ("result.json", "the estimates with their covariances and σ, the accounting, the warnings (JSON)"),
    ("alignment.apm", "the fixed rotations as a CCSDS APM"),
    ("alignment.acm", "the fixed rotations with their covariances as a CCSDS ACM"),
    ("residuals.csv", "one row per telescope registration, used or rejected with the reason"),
)
"""The files ``index.html`` links when they are in the report directory (name, what it holds)."""


def report_files(report_dir):
    """``(label, name)`` of the :data:`REPORT_FILES` present in ``report_dir``, for ``index.html``."""
    d = pathlib.Path(report_dir)
    return [(label, name) for name, label in REPORT_FILES if (d / name).is_file()]


def write_report(st, report_dir, *, truth_path=None):
    """Write the report directory for :class:`~.results.StageResults`; returns the outcome.

    The directory is built beside ``report_dir`` and swapped in (:func:`boresight._atomic.atomic_directory`):
    it is the complete old report or the complete new one, and a failure names the file.
    """
    import dataclasses

    from ..._atomic import atomic_directory

    final = pathlib.Path(report_dir)
    with atomic_directory(final, marker="result.json") as build:
        outcome = _write_report_files(st, build.path, truth_path=truth_path)
    paths = tuple(str(final / pathlib.Path(p).relative_to(build.path)) for p in outcome.paths)
    return dataclasses.replace(outcome, report_dir=str(final), paths=paths)


def _write_report_files(st, report_dir, *, truth_path=None):
    """The files of the report, written into ``report_dir`` (the directory being built)."""
    from ...io.report import ReportHeader, write_index_html, write_residuals_csv, write_result_json

    out = pathlib.Path(report_dir)
    out.mkdir(parents=True, exist_ok=True)
    truth = None if truth_path is None else truth_comparison(st, load_truth(truth_path))
    header = ReportHeader(
        epoch=st.run.epoch.iso(9),
        time_scale=st.run.instrument.time_scale,
        creation_date=st.config.report_creation_date or None,
    )
    paths = []
    figures = _figures(st, out / "figures", truth) if st.config.report_figures else []
    paths += [str(out / p) for _, p in figures]
    body = result_body(st, truth)
    paths.append(str(write_result_json(out / "result.json", body, header=header)))
    paths.extend(_apm(st, out / "alignment.apm"))
    paths.append(str(write_residuals_csv(out / "residuals.csv", _residuals(st), header=header)))
    paths.append(
        str(
            write_index_html(
                out / "index.html",
                header=header,
                rotations=_rotation_rows(st, truth, truth_path),
                accounting=body["accounting"],
                warnings=st.warnings,
                figures=figures,
                facts=_page_facts(st),
                files=report_files(out),
                tables=_extra_tables(st),
            )
        )
    )
    return outcome(st, body, report_dir=out, truth=truth, paths=paths)


def _rotation_rows(st, truth, truth_path):
    """The page's rotation table: every q_VA estimate and q_SA, each head's q_TA and q_VT, with the
    truth where ``truth_path`` is given (``truth`` its comparison)."""
    from ...io.report import rotation_summary

    est = st.estimates
    rows = []
    tr = None if truth is None else truth_rotations(load_truth(truth_path), st.cluster.used)
    for key in ("direct", "positions_only", "windows", "limited", "q_SA"):
        e = est[key]
        if e is None:
            continue
        q_true = None if tr is None else (np.array(truth["q_SA"]["q_true"]) if key == "q_SA" else tr["q_VA"])
        rows.append(
            rotation_summary(
                e.name, e.q, e.cov, q_nominal=e.q_nominal, crlb_cov_rad2=e.crlb, q_true=q_true, axes=e.axes
            )
        )
    for p, e in zip(st.cluster.used, st.q_TA, strict=True):
        rows.append(
            rotation_summary(
                e.name,
                e.q,
                e.cov,
                q_nominal=e.q_nominal,
                crlb_cov_rad2=e.crlb,
                q_true=None if tr is None else tr["q_TA"][p],
                axes=e.axes,
            )
        )
    hr = st.head_rotations
    for k, p in enumerate(hr.heads):
        rows.append(
            rotation_summary(
                f"q_VT head {p} (V relative to the head, free of A)",
                hr.q_VT[k],
                hr.cov[k],
                q_true=None if tr is None else tr["q_VT"][p],
                axes=V_AXES,
            )
        )
    return rows


def _page_facts(st):
    """The page's facts: run, roll σ with and without the drifts, the fit, heads, transits, gaps, notes."""
    di = st.drift_info
    return [
        ("run directory", str(st.run.run_dir)),
        (
            "roll about the line of sight, 1σ [arcsec]",
            f"{di['roll_sigma_with_drift_arcsec']:.3f} with the column drifts,"
            f" {di['roll_sigma_positions_only_arcsec']:.3f} from the positions alone",
        ),
        (
            "direct-solve fit",
            f"χ² = {di['fit_chi2']:.1f} for {di['fit_dof']} dof (p = {di['fit_p_value']:.3g})",
        ),
        ("heads used", ", ".join(str(p) for p in st.cluster.used)),
        ("transits identified", f"{st.star_id.n_matched} of {st.star_id.n_in}"),
        ("tracker gaps", gaps_line(st.cluster.gaps)),
        ("systematic errors in σ", st.cluster.summary["systematics"]["note"]),
        ("tracker time-tag offset", st.sensitivity["tracker_time_tag_offset"]["note"]),
        ("frame S", S_DEFINITION),
    ]


def outcome(st, body, *, report_dir="", truth=None, paths=()):
    """The :class:`CalibrationOutcome` of the stages and their result body (one constructor for both
    entries: with a report directory written, or from arrays with nothing written)."""
    est = st.estimates
    return CalibrationOutcome(
        run_dir=str(st.run.run_dir),
        report_dir=str(report_dir),
        q_VA=est["direct"] if st.config.alignment_report == "direct" else est["windows"],
        q_VA_direct=est["direct"],
        q_VA_windows=est["windows"],
        q_VA_positions_only=est["positions_only"],
        q_VA_limited=est["limited"],
        drift=dict(st.drift_info),
        q_SA=est["q_SA"],
        q_TA=st.q_TA,
        q_VT=st.head_rotations,
        heads_used=st.cluster.used,
        heads_excluded=st.cluster.excluded,
        accounting=body["accounting"],
        star_id=body["star_id"],
        windows=dict(st.windows_info),
        cluster=body["cluster"],
        warnings=tuple(st.warnings),
        truth=None if truth is None else body["truth"],
        paths=tuple(paths),
        timings_s=dict(st.timings_s),
        sensitivity=st.sensitivity,
        gaps=body["gaps"],
    )
