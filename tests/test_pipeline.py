"""The calibration pipeline end to end: ``calibrate_run``, the report directory, robustness.

Fast tests run a SHORT scenario (200 s, one open-cover segment, synthetic faint stars to G = 11);
the acceptance tests on the reference scenario ``paper-acac`` are marked slow.
"""

import itertools
import json
import pathlib
import shutil

import numpy as np
import pytest

from boresight import cli
from boresight.attitude import compose, conj, rotvec_from_quat
from boresight.constants import ARCSEC
from boresight.errors import ParseError
from boresight.jobs.calibrate import CalibrationConfig, CalibrationOutcome, calibrate_run, read_config
from boresight.jobs.simulate import simulate_to_dir
from boresight.simulation import load_scenario, parse_scenario
from tests._scenarios import SHORT

NO_FIGURES = "[report]\nfigures = false\n"


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("short") / "run"
    simulate_to_dir(parse_scenario(SHORT), d)
    return d


@pytest.fixture(scope="module")
def no_fig_config(tmp_path_factory):
    p = tmp_path_factory.mktemp("cfg") / "calib.toml"
    p.write_text(NO_FIGURES)
    return p


def _no_figures(tmp_path):
    p = tmp_path / "no_figures.toml"
    p.write_text(NO_FIGURES)
    return p


def _copy_run(src, dst):
    shutil.copytree(src, dst)
    (dst / "truth.json").unlink()
    return dst


def _rewrite_rows(path, fn):
    lines = path.read_text().splitlines(keepends=True)
    k = next(i for i, s in enumerate(lines) if not s.startswith("#"))
    header, cols, rows = lines[:k], lines[k], fn(lines[k + 1 :])
    header = [f"# records: {len(rows)}\n" if h.startswith("# records:") else h for h in header]
    path.write_text("".join(header) + cols + "".join(rows))


def _err_sigma(outcome):
    return np.array(outcome.truth["q_VA"]["error_over_sigma"])


def test_end_to_end_short_scenario(short_run, tmp_path):
    out = calibrate_run(short_run, tmp_path / "rep", truth_path=short_run / "truth.json")
    assert isinstance(out, CalibrationOutcome)
    for name in ("result.json", "alignment.apm", "residuals.csv", "index.html"):
        assert (tmp_path / "rep" / name).is_file()
    for fig in ("window_errors", "focal_plane_residuals", "head_availability", "ccd_trace_sky"):
        assert (tmp_path / "rep" / "figures" / f"{fig}.png").is_file()
    doc = json.loads((tmp_path / "rep" / "result.json").read_text())
    assert doc["format"] == "boresight-result"
    for stream, a in doc["accounting"].items():
        assert a["in"] == a["used"] + sum(a["rejected"].values()), stream
    # never-valid heads are excluded and reported, not a crash
    assert out.heads_excluded
    assert all(r == "never_valid" for _, r in out.heads_excluded)
    assert np.all(np.abs(_err_sigma(out)) < 4.0)
    # the reported σ against the independent bound of the simulator's model (not the estimator's own
    # expression): never far below it (overconfident), and not far above (wasted information)
    ratio = np.array(out.truth["independent_crlb"]["estimates"]["direct"]["sigma_over_crlb"])
    print("direct q_VA σ/CRLB per axis", ratio)
    assert np.all(ratio > 0.8)
    assert np.all(ratio < 2.0)
    assert "estimate" in (tmp_path / "rep" / "index.html").read_text()


def test_a_truth_file_of_another_run_is_refused(short_run, tmp_path, no_fig_config):
    doc = json.loads((short_run / "truth.json").read_text())
    doc["seed"] = doc["seed"] + 1
    other = tmp_path / "other_truth.json"
    other.write_text(json.dumps(doc))
    with pytest.raises(ParseError, match="belongs to another run"):
        calibrate_run(short_run, tmp_path / "rep", config=no_fig_config, truth_path=other)


def test_truth_fields_only_with_truth(short_run, tmp_path, no_fig_config):
    a = calibrate_run(short_run, tmp_path / "a", config=no_fig_config)
    assert a.truth is None
    doc = json.loads((tmp_path / "a" / "result.json").read_text())
    assert "truth" not in doc
    assert "truth" not in (tmp_path / "a" / "residuals.csv").read_text()


def test_negating_half_the_tracker_quaternions_changes_nothing(short_run, tmp_path, no_fig_config):
    run = _copy_run(short_run, tmp_path / "neg" / "run")

    def negate(rows):
        out = []
        for k, r in enumerate(rows):
            f = r.rstrip("\n").split(",")
            if k % 2:
                f[2:6] = [repr(-float(x)) for x in f[2:6]]
            out.append(",".join(f) + "\n")
        return out

    _rewrite_rows(run / "star_trackers.csv", negate)
    a = calibrate_run(short_run, tmp_path / "a", config=no_fig_config)
    b = calibrate_run(run, tmp_path / "b", config=no_fig_config)
    for x, y in ((a.q_VA, b.q_VA), (a.q_SA, b.q_SA), *zip(a.q_TA, b.q_TA, strict=True)):
        assert np.linalg.norm(rotvec_from_quat(compose(x.q, conj(y.q)))) <= 1e-12


def test_shuffled_rows_give_bit_identical_results(short_run, tmp_path, no_fig_config):
    run = _copy_run(short_run, tmp_path / "shuf" / "run")
    rng = np.random.default_rng(3)
    for name in ("star_trackers.csv", "telescope_stars.csv"):
        _rewrite_rows(run / name, lambda rows: [rows[i] for i in rng.permutation(len(rows))])
    ref = _copy_run(short_run, tmp_path / "ref" / "run")
    calibrate_run(ref, tmp_path / "ref" / "rep", config=no_fig_config)
    calibrate_run(run, tmp_path / "shuf" / "rep", config=no_fig_config)
    for name in ("residuals.csv", "alignment.apm"):
        assert (tmp_path / "ref" / "rep" / name).read_bytes() == (
            tmp_path / "shuf" / "rep" / name
        ).read_bytes()
    # result.json: identical but for the counts of the records put back in order (the file's order)
    docs = [json.loads((tmp_path / d / "rep" / "result.json").read_text()) for d in ("ref", "shuf")]
    for doc in docs:
        doc.pop("run_dir", None)
        for entry in doc["accounting"].values():
            for key in ("out_of_order", "file_order_breaks"):
                entry.get("repaired", {}).pop(key, None)
    assert docs[0] == docs[1]
    assert (
        json.loads((tmp_path / "shuf" / "rep" / "result.json").read_text())["accounting"]["telescope_stars"][
            "repaired"
        ]["out_of_order"]
        > 0
    )


def test_bad_input_exits_2_naming_file_and_line(short_run, tmp_path, capsys):
    run = _copy_run(short_run, tmp_path / "bad" / "run")
    _rewrite_rows(run / "telescope_stars.csv", lambda rows: [rows[0], "1.0,0,abc,0.1,9.0\n", *rows[1:]])
    assert cli.main(["calibrate", str(run), "-o", str(tmp_path / "rep"), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "telescope_stars.csv:" in err[0]
    assert "column_px" in err[0]


def test_config_is_validated_with_file_line_and_key(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[windows]\nn_stars = 11\nsg_window = 10\n")
    with pytest.raises(ParseError) as exc:
        read_config(p)
    assert exc.value.line == 3
    assert exc.value.field == "windows.sg_window"
    p.write_text("[star_id]\nalignment_sigma = 300.0\n")
    with pytest.raises(ParseError, match="alignment_sigma_arcsec") as exc:
        read_config(p)
    assert exc.value.line == 2
    p.write_text("[alignment]\nuse_drift = false\n[windows]\nn_stars = 7\n")
    cfg = read_config(p)
    assert not cfg.alignment_use_drift
    assert cfg.window_stars == 7
    p.write_text("[roll]\nmotion_correction = true\n")  # the table of the former CCD-roll fit
    with pytest.raises(ParseError, match=r"unknown table \[roll\]"):
        read_config(p)


def test_cli_calibrate_prints_summary(short_run, tmp_path, capsys, no_fig_config):
    rc = cli.main(
        [
            "calibrate",
            str(short_run),
            "-o",
            str(tmp_path / "rep"),
            "--config",
            str(no_fig_config),
            "--truth",
            str(short_run / "truth.json"),
        ]
    )
    assert rc == 0
    cap = capsys.readouterr()
    assert "q_VA (direct GLS: positions and drifts)" in cap.out
    assert "q_VT head 0" in cap.out
    assert "CRLB" in cap.out
    assert "star_identification" in cap.out
    assert "calibrate [" in cap.err


# ------------------------------------------------------------------------------ reference acceptance
def _modelled_text():
    """paper-acac in the world this estimator models: the realistic-world terms (true star motion,
    tracker slow errors, time tags; docs/simulated_world.md) off, everything else as built in."""
    from boresight.simulation.scenario_schema import without_reference_world

    return without_reference_world(load_scenario("paper-acac").text)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("ref")
    simulate_to_dir(parse_scenario(_modelled_text()), d / "run")
    # in this world the catalog is the sky: a user with such a catalog declares no epoch uncertainty
    (d / "exact_catalog.toml").write_text("[systematics]\ncatalog_epoch_uncertainty = false\n")
    out = calibrate_run(
        d / "run", d / "rep", config=d / "exact_catalog.toml", truth_path=d / "run" / "truth.json"
    )
    return d / "run", out


def _sigma_over_crlb(out, key="direct"):
    return np.array(out.truth["independent_crlb"]["estimates"][key]["sigma_over_crlb"])


@pytest.mark.slow
def test_reference_acceptance(reference):
    _, out = reference
    z = _err_sigma(out)
    assert np.all(np.abs(z) < 3.0), z
    # σ against the independent bound of the simulator's model: ≤ 1.25 on every axis (and not below it)
    ratio = _sigma_over_crlb(out)
    print("modelled world: direct q_VA σ/CRLB", ratio)
    assert np.all(ratio <= 1.25), ratio
    assert np.all(ratio >= 0.9), ratio
    assert np.all(out.q_VA.sigma_arcsec[1:] < 0.5)  # tilts: tenths of an arcsec or better
    assert out.truth["star_id"]["n_misidentified"] == 0
    assert (2, "never_valid") in out.heads_excluded  # ST3 is always on the Earth in paper-acac


@pytest.fixture(scope="module")
def richer(tmp_path_factory):
    d = tmp_path_factory.mktemp("richer")
    simulate_to_dir(load_scenario("paper-acac"), d / "run")
    return calibrate_run(d / "run", d / "rep", truth_path=d / "run" / "truth.json")


@pytest.mark.slow
def test_reference_acceptance_in_the_richer_world(richer):
    """The reference world: true star motion, tracker slow errors and time tags (docs/simulated_world.md)."""
    out = richer
    for key in ("q_VA_direct", "q_VA_positions_only", "q_VA_windows", "q_SA"):
        z = np.array(out.truth[key]["error_over_sigma"])
        assert np.all(np.abs(z) < 3.0), (key, z)
    for t in (*out.truth["q_TA"], *out.truth["q_VT"]):
        assert np.all(np.abs(t["error_over_sigma"]) < 3.5), t
    ratio = _sigma_over_crlb(out)
    print(
        "richer world: direct q_VA σ/CRLB", ratio, "positions only", _sigma_over_crlb(out, "positions_only")
    )
    assert np.all(ratio[1:] <= 1.25), ratio  # the tilts
    assert np.all(_sigma_over_crlb(out, "positions_only") <= 1.25)  # the lever-arm solve reaches its bound


@pytest.mark.slow
def test_roll_with_drift_reaches_its_bound_in_the_richer_world(richer):
    """With the default cluster smoother of 50 s the tracker-derived rate is good enough for the
    drift's roll information: σ/CRLB ≤ 1.25 on every axis (measured 1.15 / 1.02 / 1.01 with the
    residual motion's smoothing error in Σ, 1.07 without it; with a 15-s smoother and the slow errors
    declared as one exponential process the roll's was 1.38). The σ of this setting holds over 200
    seeds (docs/accuracy.md)."""
    assert CalibrationConfig().smoother_window == 401
    ratio = _sigma_over_crlb(richer)
    print("richer world: direct q_VA σ/CRLB with the drift", ratio)
    assert np.all(ratio <= 1.25), ratio


def _variant(extra, tmp_path, name):
    text = _modelled_text() + "\n" + extra
    d = tmp_path / name
    simulate_to_dir(parse_scenario(text), d / "run")
    return d / "run", calibrate_run(d / "run", d / "rep", truth_path=d / "run" / "truth.json")


@pytest.mark.slow
def test_head_dropping_out_mid_scan(tmp_path):
    # ST2 (head 1) drops out inside the second open-cover segment: ST1 + ST4 are not both valid there
    _, out = _variant("[[faults.dropout]]\nhead = 0\nstart_s = 470.0\nstop_s = 520.0\n", tmp_path, "drop")
    assert out.accounting["star_trackers[0]"]["rejected"]["dropout"] == 400
    assert out.accounting["star_identification"]["rejected"]["no_attitude"] > 0
    assert np.all(np.abs(_err_sigma(out)) < 3.0)


def _mask_records(run, bad):
    """Mark the star-tracker records ``(t_s repr, tracker)`` in ``bad`` as dropouts (valid 0, flag 8)."""

    def mask(rows):
        out = []
        for r in rows:
            f = r.rstrip("\n").split(",")
            if (repr(float(f[0])), f[1]) in bad:
                f[6], f[7] = "0", "8"
            out.append(",".join(f) + "\n")
        return out

    _rewrite_rows(run / "star_trackers.csv", mask)


@pytest.mark.slow
def test_injected_faults_are_reported_and_do_not_shift_q_VA(reference, tmp_path):
    # 5 % tracker outliers (300") and 5 % of the registered stars removed from the catalog (their
    # transits are then unidentifiable or would be misidentified). The shift is measured against the
    # clean run given the same information (the same tracker records and transits left out): what
    # remains is the effect of the faults themselves, not of the 5 % fewer measurements.
    ref_run, clean = reference
    faults = "outlier_fraction = 0.05\ncatalog_removed_fraction = 0.05\ncatalog_spurious_count = 200\n"
    text = _modelled_text().replace("[faults]\n", "[faults]\n" + faults)
    d = tmp_path / "faults"
    simulate_to_dir(parse_scenario(text), d / "run")
    out = calibrate_run(d / "run", d / "rep", truth_path=d / "run" / "truth.json")
    truth = json.loads((d / "run" / "truth.json").read_text())
    bad = set()
    for f in truth["faults"]:
        if f["kind"] == "outlier":
            bad |= {(repr(float(t)), str(k)) for t, k in zip(f["t_s"], f["tracker"], strict=True)}
    acc = out.accounting
    n_flagged = sum(acc[f"star_trackers[{p}]"]["rejected"]["outlier_rate"] for p in range(4))
    n_flagged += acc["cluster_samples"]["rejected"]["fusion_chi2"]
    assert n_flagged > 0.4 * len(bad)  # about half of the outliers fall on samples already invalid
    # every transit of a removed star is rejected with a reason; nothing is misidentified
    sid = out.star_id
    assert sid["n_in"] - sid["n_matched"] == len(sid["rejections"]) > 0
    assert out.truth["star_id"]["n_misidentified"] == 0
    matched = _copy_run(ref_run, tmp_path / "matched" / "run")
    _mask_records(matched, bad)
    drop = {r["transit"] for r in sid["rejections"]}
    _rewrite_rows(
        matched / "telescope_stars.csv", lambda rows: [r for k, r in enumerate(rows) if k not in drop]
    )
    same_info = calibrate_run(matched, tmp_path / "matched" / "rep")
    sigma = np.sqrt(np.diag(same_info.q_VA.cov))
    shift = rotvec_from_quat(compose(out.q_VA.q, conj(same_info.q_VA.q)))
    raw = rotvec_from_quat(compose(out.q_VA.q, conj(clean.q_VA.q)))
    print(
        f"q_VA shift / σ: vs same-information clean run {shift / sigma}, vs the full clean run {raw / sigma}"
    )
    assert np.all(np.abs(shift) < 0.1 * sigma), shift / sigma


def test_cluster_heads_config_is_validated(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[cluster]\nheads = [3, 0]\n")
    assert read_config(p).cluster_heads == (0, 3)
    for bad, msg in (
        ("[1]", "at least 2"),
        ("[0, 0]", "distinct"),
        ("[0, 99]", "in \\[0, 15\\]"),
        ('"all"', "list"),
    ):
        p.write_text(f"[cluster]\nsmoother_window = 121\nheads = {bad}\n")
        with pytest.raises(ParseError, match=msg) as exc:
            read_config(p)
        assert exc.value.line == 3
        assert exc.value.field == "cluster.heads"


@pytest.mark.slow
def test_tracker_time_tag_offset_is_reported(reference, tmp_path):
    """A 10 ms offset of every tracker shifts q_VA by ω_scan·δt about v2, as result.json reports.

    Measured on paper-acac: shift (+0.0005, +0.5399, −0.0001)" = 8.2σ on v2 against the clean run;
    reported sensitivity (+0.0006, +0.5399, −0.0000)" per 10 ms; δt not observable (the scan has no
    rate variation beyond the tracker-rate noise).
    """
    _, clean = reference
    sens = clean.sensitivity["tracker_time_tag_offset"]
    assert not sens["observable"]
    assert sens["shift_arcsec_per_10ms_magnitude"] == pytest.approx(0.015 * 3600 * 0.01, rel=0.01)
    assert "arcsec per 10 ms" in sens["note"]
    doc = json.loads((pathlib.Path(clean.report_dir) / "result.json").read_text())
    assert doc["sensitivity"]["tracker_time_tag_offset"]["note"] == sens["note"]
    text = _modelled_text()
    assert "[faults]\n" in text
    text = text.replace("[faults]\n", "[faults]\ntime_tag_offset_ms = [10.0, 10.0, 10.0, 10.0]\n")
    d = tmp_path / "tt"
    simulate_to_dir(parse_scenario(text), d / "run")
    # the reference's settings (its exact catalog), so that the offset is the only difference
    cfg = tmp_path / "exact_catalog.toml"
    cfg.write_text(
        NO_FIGURES + "independent_bound = false\n[systematics]\ncatalog_epoch_uncertainty = false\n"
    )
    out = calibrate_run(d / "run", d / "rep", config=cfg)
    shift = rotvec_from_quat(compose(out.q_VA.q, conj(clean.q_VA.q))) / ARCSEC
    np.testing.assert_allclose(shift, sens["shift_arcsec_per_10ms"], atol=0.005)
    assert abs(shift[1]) > 5 * clean.q_VA.sigma_arcsec[1]  # a real bias: 8σ on the v2 tilt


ALL_HEADS = (
    ('cone_axis = "-b1"', 'cone_axis = "b2"'),  # the cone about the zenith-pointing pitch axis
    ("first_azimuth_deg = -15.0", "first_azimuth_deg = 0.0"),
)


def _gls_gain(st):
    """GLS gain K (3 × 2) per transit, keyed by (t_s, star id): δ̂ = Σ_k K_k y_k."""
    import scipy.linalg as sla

    from boresight.attitude import dcm_from_quat, rotate
    from boresight.calibration.alignment_model import measurement_covariance, tangent_model

    tr, m, e = st.transits, st.cluster.model, st.estimates["direct"]
    _, G = tangent_model(rotate(e.q, rotate(m.q_AI(tr.t_s), tr.u_I)))
    S = measurement_covariance(G, tr.sigma, dcm_from_quat(e.q), m.errors(tr.t_s))
    K = e.cov @ sla.cho_solve(sla.cho_factor(S, lower=True), G.reshape(-1, 3)).T
    return {
        (round(float(t), 6), int(s)): (K[:, 2 * i : 2 * i + 2], tr.sigma[i])
        for i, (t, s) in enumerate(zip(tr.t_s, tr.star_id, strict=True))
    }


@pytest.mark.slow
def test_all_six_head_pairs_agree(tmp_path):
    """With the cone about b2 every head is valid 83-100 % of the open-cover time and every pair
    shares ≥ 67 % of it; each pair alone calibrates q_VA consistently.

    A is the chordal mean of the *used* heads, so the pairs' frames differ (up to 18" here): each
    estimate is compared through its error against the truth in its own A. Estimates from the same
    telescope transits are positively correlated; the comparisons account for it:

    * each pair against the truth in its own A (above). The earlier pair-vs-all comparison with
      Var(d) = Σ_pair − Σ_all no longer holds: each head set's covariance carries its own mount and
      slow-error factors (its own A), so the four-head estimate is not an efficient superset.
    * disjoint pairs ((0,1)-(2,3), (0,2)-(1,3), (0,3)-(1,2)): independent cluster errors, the shared
      centroid noise removed, Var(d) = Σ_a + Σ_b − K_a D K_bᵀ − K_b D K_aᵀ. Measured max |z| 2.28.
    """
    from boresight.jobs.calibrate import CalibrationConfig, run_stages
    from boresight.jobs.calibrate.truth import load_truth, truth_rotations

    text = _modelled_text()
    for a, b in ALL_HEADS:
        assert a in text
        text = text.replace(a, b)
    d = tmp_path / "heads"
    simulate_to_dir(parse_scenario(text), d / "run")
    doc = load_truth(d / "run" / "truth.json")
    res = {}
    for heads in [(), *itertools.combinations(range(4), 2)]:
        st = run_stages(d / "run", config=CalibrationConfig(cluster_heads=heads, report_figures=False))
        assert st.cluster.used == (heads or (0, 1, 2, 3))
        e = st.estimates["direct"]
        err = rotvec_from_quat(compose(e.q, conj(truth_rotations(doc, st.cluster.used)["q_VA"])))
        assert np.all(np.abs(err / np.sqrt(np.diag(e.cov))) < 3.0), (heads, err / ARCSEC)
        res[heads] = (e.cov, err, _gls_gain(st))

    def cross(a, b):
        ga, gb = res[a][2], res[b][2]
        return sum(ga[k][0] @ gb[k][0].T * ga[k][1] ** 2 for k in set(ga) & set(gb))

    z_disjoint = {}
    for a in ((0, 1), (0, 2), (0, 3)):
        b = tuple(sorted(set(range(4)) - set(a)))
        C = res[a][0] + res[b][0] - cross(a, b) - cross(a, b).T
        z_disjoint[a, b] = (res[a][1] - res[b][1]) / np.sqrt(np.diag(C))
    print("disjoint pairs z:", {k: np.round(v, 2).tolist() for k, v in z_disjoint.items()})
    assert all(np.all(np.abs(z) < 3.0) for z in z_disjoint.values())
