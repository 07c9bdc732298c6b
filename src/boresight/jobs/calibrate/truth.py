"""The truth comparison of ``boresight calibrate --truth`` (simulated runs; nothing else reads truth.json).

:func:`load_truth` reads a simulator's ``truth.json`` (``docs/formats.md``); :func:`truth_rotations`
expresses the true rotations in the frames the run estimated (A as the chordal mean of the heads
actually used); :func:`truth_comparison` gives every estimate's error against the truth.
"""

import json
import pathlib

import numpy as np

from ...attitude import canonical, compose, conj, rotvec_from_quat
from ...constants import ARCSEC
from ...errors import ParseError

__all__ = ["load_truth", "truth_comparison", "truth_rotations"]


def load_truth(path):
    """The ``truth.json`` document (a dict); ParseError naming the file when it is not one."""
    path = pathlib.Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ParseError(f"cannot read the truth file: {exc.strerror or exc}", path=path) from None
    except json.JSONDecodeError as exc:
        raise ParseError(f"not valid JSON: {exc.msg}", path=path, line=exc.lineno) from None
    if not isinstance(doc, dict) or doc.get("format") != "boresight-truth":
        raise ParseError(
            "not a boresight truth file (expected format 'boresight-truth')", path=path, field="format"
        )
    return doc


def truth_rotations(doc, heads_used):
    """True q_VA, q_SA, q_TA and θ for the cluster frame realised by ``heads_used``.

    The calibrated A is the chordal mean of the *used* heads' body frames (a head that is never valid
    cannot enter it), so the truth is re-expressed in that frame: ``q_A'B = normalise(Σ_{p used}
    q_{B_p B})``, ``q_{B_p B} = conj(q_TB_nom) ∘ q_TB_true``. With all heads used this is truth.json's
    ``q_AB``.
    """
    heads = {int(h["index"]): h for h in doc["star_trackers"]["heads"]}
    q_BpB = np.array(
        [
            canonical(compose(conj(np.array(heads[p]["q_TB_nominal"])), np.array(heads[p]["q_TB_true"])))
            for p in heads_used
        ]
    )
    s = q_BpB.sum(axis=0)
    q_AB = canonical(s / np.linalg.norm(s))
    q_SB = np.array(doc["telescope"]["q_SB"])
    q_VS = np.array(doc["telescope"]["q_VS"])
    q_SA = canonical(compose(q_SB, conj(q_AB)))
    q_VA = canonical(compose(q_VS, q_SA))
    q_TA = {p: canonical(compose(np.array(heads[p]["q_TB_true"]), conj(q_AB))) for p in heads_used}
    q_AB_all = np.array(doc["star_trackers"]["q_AB"])
    return {
        "q_VA": q_VA,
        "q_SA": q_SA,
        "q_TA": q_TA,
        "q_VT": {p: canonical(compose(q_VA, conj(q_TA[p]))) for p in heads_used},
        "q_AB": q_AB,
        "theta_arcsec": float(doc["telescope"]["ccd_roll_arcsec"]),
        "frame_A_shift_arcsec": rotvec_from_quat(compose(q_AB, conj(q_AB_all))) / ARCSEC,
        "q_SB": q_SB,
        "q_VS": q_VS,
    }


def _motion(doc):
    from ...simulation.motion import ResidualTerms, ScanMotion

    m = doc["motion"]
    r = m["residual"]
    axis = {"b1": 0, "b2": 1, "b3": 2}[m["axis"].lstrip("+-")]
    sign = -1.0 if m["axis"].startswith("-") else 1.0
    res = ResidualTerms(
        amplitude=np.array(r["amplitude_rad"], dtype=float),
        freq_hz=np.array(r["freq_hz"], dtype=float),
        phase=np.array(r["phase_rad"], dtype=float),
        axis=np.array(r["axis"], dtype=np.int64),
    )
    return ScanMotion(np.array(m["q_BI0"]), sign * float(m["rate_rad_s"]), axis, res)


def _err_q(q_est, cov, q_true):
    """Error estimate − truth [arcsec, estimated frame] with err/σ and NEES (3 dof)."""
    e = -rotvec_from_quat(compose(q_true, conj(q_est)))
    sig = np.sqrt(np.diag(cov))
    return {
        "error_arcsec": (e / ARCSEC).tolist(),
        "error_over_sigma": (e / sig).tolist(),
        "nees": float(e @ np.linalg.solve(cov, e)),
        "q_true": np.asarray(q_true).tolist(),
    }


def _err(est, q_true):
    return _err_q(est.q, est.cov, q_true)


def _declared_sigma_VS(st):
    return np.any(np.asarray(getattr(st.run.instrument.telescope, "q_VS_sigma_arcsec", (0.0,))) > 0)


def q_SA_in_definition(st, tr):
    """The true q_SA in the product's definition of S.

    With no σ declared for q_VS, S *is* the declared frame (``conj(q_VS declared) ∘ q_VA``); with a
    σ, the declared q_VS is a measurement of the physical S, so the truth is the physical q_SA.
    """
    if _declared_sigma_VS(st):
        return tr["q_SA"]
    q_VS = np.asarray(st.run.instrument.telescope.q_VS_nominal, dtype=np.float64)
    return canonical(compose(conj(q_VS), tr["q_VA"]))


def check_truth_matches_run(doc, run_dir):
    """Refuse a truth file written for another run (scenario name, seed and epoch must agree)."""
    run_dir = pathlib.Path(run_dir)
    problems = []
    seed_file = run_dir / "seed"
    if seed_file.is_file():
        try:
            seed = int(seed_file.read_text(encoding="utf-8").split()[0])
        except (ValueError, IndexError, OSError):
            seed = None
        if seed is not None and doc.get("seed") != seed:
            problems.append(f"seed {doc.get('seed')} vs the run's {seed}")
    sc = run_dir / "scenario.toml"
    if sc.is_file():
        import tomllib

        try:
            name = tomllib.loads(sc.read_text(encoding="utf-8")).get("scenario", {}).get("name")
        except (tomllib.TOMLDecodeError, OSError, UnicodeDecodeError):
            name = None
        if name is not None and doc.get("scenario") != name:
            problems.append(f"scenario {doc.get('scenario')!r} vs the run's {name!r}")
    if problems:
        raise ParseError(
            "this truth file belongs to another run (" + "; ".join(problems) + "); give the truth.json"
            " written with this run directory",
            field="seed",
        )


def truth_comparison(st, doc):
    """Errors of every estimate against the truth document ``doc`` (estimate − truth, arcsec, per axis)."""
    from ...attitude.error_angles import tilt_and_twist
    from ...calibration.windows import window_errors

    check_truth_matches_run(doc, st.run.run_dir)
    tr = truth_rotations(doc, st.cluster.used)
    est = st.estimates
    hr = st.head_rotations
    out = {
        "frame_A": "chordal mean of the used heads' body frames",
        "frame_A_vs_all_heads_arcsec": tr["frame_A_shift_arcsec"].tolist(),
        "q_VA": _err(est["direct"], tr["q_VA"]),
        "q_VA_direct": _err(est["direct"], tr["q_VA"]),
        "q_VA_positions_only": _err(est["positions_only"], tr["q_VA"]),
        "q_VA_windows": _err(est["windows"], tr["q_VA"]),
        "q_SA": _err(est["q_SA"], q_SA_in_definition(st, tr)),
        "q_TA": [_err(e, tr["q_TA"][p]) for e, p in zip(st.q_TA, st.cluster.used, strict=True)],
        "q_VT": [_err_q(hr.q_VT[k], hr.cov[k], tr["q_VT"][p]) for k, p in enumerate(hr.heads)],
    }
    if est["limited"] is not None:
        out["q_VA_limited"] = _err(est["limited"], tr["q_VA"])
    tt = tilt_and_twist(compose(tr["q_VA"], conj(est["direct"].q)))
    out["q_VA"]["tilt_arcsec"] = float(tt.tilt) / ARCSEC
    out["q_VA"]["twist_arcsec"] = -float(tt.twist) / ARCSEC  # estimate − truth
    out["q_SA"]["S_definition"] = "declared q_VS" if not _declared_sigma_VS(st) else "physical S"
    motion = _motion(doc)

    def q_VI_true(t):
        return compose(tr["q_VS"], compose(tr["q_SB"], motion.q_BI(t)))

    raw = window_errors(st.windows, q_VI_true)
    smooth = window_errors(st.windows, q_VI_true, st.q_VI_smoothed)

    def rms(x):
        x = x[np.isfinite(x)]
        return float(np.sqrt(np.mean(x**2))) / ARCSEC if x.size else None

    out["windows"] = {
        "t_s": st.windows.t_c.tolist(),
        "tilt_arcsec": np.nan_to_num(raw.tilt / ARCSEC, nan=-1.0).tolist(),
        "twist_arcsec": np.nan_to_num(raw.twist / ARCSEC, nan=0.0).tolist(),
        "rms_tilt_arcsec": rms(raw.tilt),
        "rms_twist_arcsec": rms(raw.twist),
        "rms_tilt_smoothed_arcsec": rms(smooth.tilt),
        "rms_twist_smoothed_arcsec": rms(smooth.twist),
    }
    reg = doc.get("telescope_registrations")
    if reg is not None:
        ids = np.array(reg["catalog_id"], dtype=object)[np.array(reg["written"], dtype=bool)]
        if ids.size == st.star_id.status.size:
            m = st.star_id.matched
            got = st.star_id.catalog_id
            wrong = [int(k) for k in np.flatnonzero(m) if got[k] is None or int(got[k]) != int(ids[k])]
            out["star_id"] = {
                "n_matched": int(m.sum()),
                "n_misidentified": len(wrong),
                "misidentified": wrong,
            }
    if st.config.report_independent_bound:
        out["independent_crlb"] = independent_bounds(st, doc)
    out["_q_VI_true"] = q_VI_true
    return out


BOUND_OF = {"direct": "full", "positions_only": "lever_arm", "windows": "full"}
"""Which configuration of the independent bound each q_VA estimate is measured against."""


def independent_bounds(st, doc):
    """The independent Cramér-Rao bounds of a simulated run, next to the reported σ.

    The run is simulated again from its ``scenario.toml`` and seed (byte-identical by design) and
    :func:`boresight.simulation.fisher.alignment_crlb_from_truth` evaluates the Fisher information of
    the simulator's own measurement model at the truth, with the priors the calibration declared
    (time tags per head, the catalog's epoch uncertainty). It shares no code with the estimators.
    Returns ``{estimate: {crlb_sigma_arcsec, sigma_over_crlb, configuration}}`` plus the per-head
    q_VT_p and the configurations' table (lever arm only; with drift; with the attitude known).
    """
    from ...simulation import load_scenario, simulate
    from ...simulation.fisher import alignment_crlb_from_truth
    from ..simulate import scenario_points

    run_dir = pathlib.Path(st.run.run_dir)
    sc = load_scenario(run_dir / "scenario.toml")
    sim = simulate(sc, int(doc["seed"]), points=scenario_points(sc))
    syst = st.cluster.summary["systematics"]
    tt = np.asarray(syst["time_tag_sigma_ms"], dtype=float) * 1e-3
    per_head = bool(np.any(tt > 0)) and syst["time_tag_common_sigma_ms"] == 0.0
    tt_sigma = float(tt.max()) if tt.size else 0.0
    if not per_head:
        tt_sigma = syst["time_tag_common_sigma_ms"] * 1e-3
    cat = 0.0
    if st.config.catalog_epoch_uncertainty:
        from .stages import catalog_position_sigma_arcsec

        # one value for all transits (the bound takes a scalar or one per written registration): the
        # RMS of the per-star σ the calibration used for the stars it identified
        sig = catalog_position_sigma_arcsec(st.run, st.star_id, st.matched_rows, st.config)
        cat = float(np.sqrt(np.mean(sig**2))) if sig.size else 0.0
    bound = alignment_crlb_from_truth(
        sim,
        time_tag_sigma_s=tt_sigma,
        time_tag_per_head=per_head,
        catalog_sigma_arcsec=cat,
        frame_heads=tuple(st.cluster.used),
    )
    out = {"configurations": {}, "estimates": {}, "q_VT": []}
    for name, block in bound.q_VA.items():
        out["configurations"][name] = (np.sqrt(np.diag(block.cov)) / ARCSEC).tolist()
    for key, conf in BOUND_OF.items():
        e = st.estimates[key]
        crlb = np.sqrt(np.diag(bound.q_VA[conf].cov))
        out["estimates"][key] = {
            "configuration": conf,
            "crlb_sigma_arcsec": (crlb / ARCSEC).tolist(),
            "sigma_over_crlb": (np.sqrt(np.diag(e.cov)) / crlb).tolist(),
        }
    hr = st.head_rotations
    for k, p in enumerate(hr.heads):
        if p in bound.q_VT:
            crlb = np.sqrt(np.diag(bound.q_VT[p].cov))
            out["q_VT"].append(
                {
                    "head": p,
                    "crlb_sigma_arcsec": (crlb / ARCSEC).tolist(),
                    "sigma_over_crlb": (np.sqrt(np.diag(hr.cov[k])) / crlb).tolist(),
                }
            )
    out["note"] = (
        "Fisher information of the simulator's measurement model at the true parameters (every"
        " tracker sample, every transit's time, column and drift; trajectory, mounts, time tags,"
        " catalog and slow errors as nuisances), independent of the estimator: docs/independent_crlb.md"
    )
    return out
