"""``boresight reconstruct`` end to end: simulate, calibrate, reconstruct; the AEM and CSV it writes.

The AEM is read back by our strict reader and by ccsds-ndm-py; the CSV agrees with it sample by
sample; reruns are byte-identical; times out of range, a bad argument set or a missing calibration
file give exit status 2 with the error on stderr and leave no output behind.
"""

import json
import pathlib

import numpy as np
import pytest

from boresight.cli import main
from boresight.constants import ARCSEC, DEG
from boresight.io.aem import aem_frame_code, read_aem
from boresight.jobs.calibrate import calibrate_run
from boresight.jobs.reconstruct import CSV_COLUMNS, read_times_file, reconstruct_run
from boresight.jobs.simulate import simulate_to_dir
from boresight.simulation import parse_scenario
from tests._html_pages import check_links_resolve, check_page_width, needs_browser, page_figures, page_tables
from tests.calibration.test_reconstruction import SCENARIO


@pytest.fixture(scope="module")
def run_and_cal(tmp_path_factory):
    base = tmp_path_factory.mktemp("recon_cli")
    run, cal = base / "run", base / "cal"
    simulate_to_dir(parse_scenario(SCENARIO), run, seed=3)
    calibrate_run(run, cal)
    return run, cal


def _read_csv(path):
    lines = path.read_text().splitlines()
    header = [ln for ln in lines if ln.startswith("#")]
    cols = lines[len(header)].split(",")
    data = np.array([[float(x) for x in ln.split(",")] for ln in lines[len(header) + 1 :]])
    return header, cols, data


def test_cli_writes_an_aem_and_a_csv_that_agree(run_and_cal, tmp_path, capsys):
    run, cal = run_and_cal
    out = tmp_path / "q_VI.aem"
    argv = ["reconstruct", str(run), "--calibration", str(cal), "-o", str(out)]
    assert main([*argv, "--start", "10", "--stop", "50", "--step", "0.5"]) == 0
    text = capsys.readouterr().out
    assert "reconstructed 81 samples" in text
    msg = read_aem(out)
    (seg,) = msg.segments
    assert (aem_frame_code(seg.ref_frame_a), aem_frame_code(seg.ref_frame_b)) == ("I", "V")
    assert seg.attitude_type == "QUATERNION/ANGVEL"
    assert seg.angvel_frame == "INSTRUMENT_1"  # the SANA name of the CCD frame (Orekit reads it)
    assert seg.time_system == "UTC"
    assert seg.t_ref == "2026-03-20T00:00:00.000000000"
    assert seg.t_s.tolist() == (10.0 + 0.5 * np.arange(81)).tolist()
    header, cols, data = _read_csv(out.with_suffix(".csv"))
    assert tuple(cols) == CSV_COLUMNS
    assert "# format: boresight-attitude-csv" in header
    assert np.array_equal(data[:, 0], seg.t_s)
    assert np.array_equal(data[:, 1:5], seg.q)
    assert np.allclose(data[:, 5:8], seg.angvel_deg_s * DEG, rtol=1e-15, atol=0)
    cov = data[:, 11:17]
    sig = np.sqrt(cov[:, [0, 3, 5]]) / ARCSEC
    assert np.allclose(data[:, 8:11], sig, rtol=1e-14, atol=0)
    assert np.all(data[:, 17] == 0)
    # the same inputs give the same bytes
    first = out.read_bytes(), out.with_suffix(".csv").read_bytes()
    assert main([*argv, "--start", "10", "--stop", "50", "--step", "0.5"]) == 0
    assert (out.read_bytes(), out.with_suffix(".csv").read_bytes()) == first


def test_ccsds_ndm_reads_the_product(run_and_cal, tmp_path):
    ccsds_ndm = pytest.importorskip("ccsds_ndm")
    run, cal = run_and_cal
    res = reconstruct_run(run, cal, tmp_path / "p.aem", start_s=70.0, stop_s=71.0, step_s=0.1)
    theirs = ccsds_ndm.Aem.from_file(res.aem_path)
    theirs.validate()
    vals = theirs.segments[0].data.attitude_states_numpy
    rec = res.reconstruction
    assert np.array_equal(vals[:, 3], rec.q_VI[:, 0])
    assert np.array_equal(vals[:, :3], rec.q_VI[:, 1:])
    assert np.allclose(np.deg2rad(vals[:, 4:]), rec.omega_VI_V, rtol=1e-15, atol=1e-22)


def test_times_file(run_and_cal, tmp_path, capsys):
    run, cal = run_and_cal
    tf = tmp_path / "times.csv"
    tf.write_text("# epoch: 2026-03-20T00:00:00Z\n# time_scale: UTC\nt_s\n5.0\n5.125\n100.0\n")
    assert read_times_file(tf).tolist() == [5.0, 5.125, 100.0]
    out = tmp_path / "t"
    assert main(["reconstruct", str(run), "--calibration", str(cal), "-o", str(out), "--times", str(tf)]) == 0
    assert read_aem(tmp_path / "t.aem").segments[0].t_s.tolist() == [5.0, 5.125, 100.0]
    capsys.readouterr()
    tf.write_text("# epoch: 2026-03-21T00:00:00Z\nt_s\n5.0\n")
    assert main(["reconstruct", str(run), "--calibration", str(cal), "-o", str(out), "--times", str(tf)]) == 2
    assert "epoch" in capsys.readouterr().err
    tf.write_text("t_s\n5.0\n4.0\n")
    assert main(["reconstruct", str(run), "--calibration", str(cal), "-o", str(out), "--times", str(tf)]) == 2
    assert f"{tf}:3: field t_s" in capsys.readouterr().err


def test_refusals_leave_no_output(run_and_cal, tmp_path, capsys):
    run, cal = run_and_cal
    out = tmp_path / "x.aem"
    base = ["reconstruct", str(run), "--calibration", str(cal), "-o", str(out)]
    assert main([*base, "--start", "100", "--stop", "121", "--step", "1"]) == 2
    assert "outside the data range" in capsys.readouterr().err
    assert main([*base, "--start", "58", "--stop", "66", "--step", "1"]) == 2
    assert "gap" in capsys.readouterr().err
    assert main([*base, "--start", "10", "--stop", "20"]) == 2
    assert "together" in capsys.readouterr().err
    assert main(["reconstruct", str(run), "--calibration", str(tmp_path), "-o", str(out)]) == 2
    assert "alignment.apm" in capsys.readouterr().err
    assert not out.exists()
    assert not out.with_suffix(".csv").exists()
    assert main([*base, "--start", "100", "--stop", "120.5", "--step", "0.5", "--extrapolate-s", "1"]) == 0
    assert "2 sample(s) extrapolated" in capsys.readouterr().out
    _, _, data = _read_csv(out.with_suffix(".csv"))
    assert data[-2:, 17].tolist() == [1.0, 1.0]


def test_default_times_cover_each_stretch(run_and_cal, tmp_path):
    run, cal = run_and_cal
    res = reconstruct_run(run, cal, tmp_path / "d.aem")
    t = res.reconstruction.t_s
    assert t[0] == 0.0
    assert not np.any((t > 59.875) & (t < 64.0))  # the tracker gap is skipped, not bridged
    # the pass takes its own 15-s window, not the calibration's 50 s
    assert res.settings["smoother_window"] == 121
    assert res.settings["calibration_smoother_window"] == 401
    assert res.settings["source"].endswith("result.json; smoother_window 121 the pass default")
    assert res.heads_excluded == ((2, "no_calibrated_mount"), (3, "no_calibrated_mount"))


def test_smoother_window_of_the_pass(run_and_cal, tmp_path, capsys):
    """``--smoother-window N`` replaces the calibration's window for this pass (recorded with its
    source); a window that is not an odd integer above the order is one line, exit 2, nothing written."""
    run, cal = run_and_cal
    res = reconstruct_run(run, cal, tmp_path / "w.aem", smoother_window=61)
    assert res.settings["smoother_window"] == 61
    assert res.settings["source"].endswith("smoother_window 61 given to this job")
    default = reconstruct_run(run, cal, tmp_path / "d.aem").reconstruction
    assert not np.array_equal(res.reconstruction.q_VI, default.q_VI)  # the window is used
    out = tmp_path / "bad.aem"
    for bad in ("60", "3"):
        argv = ["reconstruct", str(run), "--calibration", str(cal), "-o", str(out), "--smoother-window", bad]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "smoother window" in err
        assert "Traceback" not in err
    assert not out.exists()


def test_report_directory_with_the_error_budget_and_the_truth(run_and_cal, tmp_path, capsys):
    run, cal = run_and_cal
    out = tmp_path / "scan.aem"
    argv = [
        "reconstruct",
        str(run),
        "--calibration",
        str(cal),
        "-o",
        str(out),
        "--truth",
        str(run / "truth.json"),
    ]
    assert main([*argv, "--start", "10", "--stop", "50", "--step", "0.5"]) == 0
    text = capsys.readouterr().out
    rep = tmp_path / "scan_report"
    assert f"report {rep}" in text
    assert {"result.json", "figures/attitude_error_budget.png"} <= check_links_resolve(rep)
    doc = json.loads((rep / "result.json").read_text())
    assert doc["format_name"] == "boresight-reconstruct"
    assert doc["products"] == {"aem": "scan.aem", "csv": "scan.csv", "csv_format": "boresight-attitude-csv"}
    assert doc["samples"] == 81
    eb, tru = doc["error_budget"], doc["truth"]
    # the budget adds up: σ² = σ²(trackers) + σ²(alignment), per sample, so for the medians within rounding
    assert eb["sigma_tilt_arcsec"]["max"] ** 2 <= (
        eb["sigma_tilt_trackers_arcsec"]["max"] ** 2 + eb["sigma_tilt_alignment_arcsec"] ** 2
    ) * (1 + 1e-9)
    assert tru["samples_with_truth"] == 81
    # the error against the truth is of the size of the reported σ (an honest budget)
    for axis in ("roll", "tilt"):
        rms_err = tru[f"error_{axis}_arcsec"]["rms"]
        sigma = eb[f"sigma_{axis}_arcsec"]["median"]
        assert rms_err < 3.0 * sigma, (axis, rms_err, sigma)
    assert "error vs truth (rms)" in text
    assert "no EOP file given" in doc["earth_orientation"]["note"]


def test_truth_of_another_run_is_refused(run_and_cal, tmp_path, capsys):
    run, cal = run_and_cal
    other = json.loads((run / "truth.json").read_text())
    other["epoch"] = "2026-03-21T00:00:00.000000000Z"
    bad = tmp_path / "truth.json"
    bad.write_text(json.dumps(other))
    argv = [
        "reconstruct",
        str(run),
        "--calibration",
        str(cal),
        "-o",
        str(tmp_path / "x.aem"),
        "--truth",
        str(bad),
    ]
    assert main([*argv, "--start", "10", "--stop", "20", "--step", "1"]) == 2
    assert "a truth of another run" in capsys.readouterr().err
    assert not (tmp_path / "x.aem").exists()


@needs_browser
def test_reconstruct_page_fits_the_window(run_and_cal, tmp_path):
    run, cal = run_and_cal
    res = reconstruct_run(run, cal, tmp_path / "w.aem", truth_path=run / "truth.json")
    check_page_width(pathlib.Path(res.report_dir) / "index.html", tmp_path)


def test_report_page_and_paths_are_pinned(run_and_cal, tmp_path):
    """The page's facts, error-budget table and figure, and the files written, as the code gave them."""
    run, cal = run_and_cal
    kw = {"start_s": 10.0, "stop_s": 50.0, "step_s": 0.5, "truth_path": run / "truth.json"}
    res = reconstruct_run(run, cal, tmp_path / "scan.aem", **kw)
    rep = pathlib.Path(res.report_dir)
    assert [str(pathlib.Path(p).relative_to(tmp_path)) for p in res.paths] == [
        "scan.aem",
        "scan.csv",
        "scan_report/figures/attitude_error_budget.png",
        "scan_report/result.json",
        "scan_report/index.html",
    ]
    assert json.loads((rep / "result.json").read_text())["figures"] == ["figures/attitude_error_budget.png"]
    text = (rep / "index.html").read_text(encoding="utf-8")
    facts = dict(page_tables(text)[None])
    assert (facts["run directory"], facts["calibration"]) == (str(run), str(cal))
    assert facts["attitude products"] == "scan.aem (CCSDS AEM), scan.csv (CSV with covariances)"
    assert facts["samples"] == "81, t = 10.0 .. 50.0 s, 0 extrapolated"
    assert facts["heads used"] == "0, 1"
    assert facts["fusion χ²/dof"] == "0.997"
    assert facts["Earth orientation"].startswith(
        "not used by q_VI (GCRS); recorded for Earth-fixed use: no EOP file given: UT1 - UTC and polar"
    )
    assert page_tables(text)["Error budget [arcsec]"] == [
        ("quantity", "median", "rms", "max"),
        ("σ roll, in all", "18.765", "18.765", "18.765"),
        ("σ roll, star trackers", "0.248", "0.248", "0.248"),
        ("σ roll, alignment", "18.765", "18.765", "18.765"),
        ("σ tilt, in all", "0.463", "0.463", "0.463"),
        ("σ tilt, star trackers", "0.364", "0.364", "0.364"),
        ("σ tilt, alignment", "0.488", "0.488", "0.488"),
        ("|error| roll vs truth", "4.045", "4.060", "4.491"),
        ("|error| tilt vs truth", "0.344", "0.394", "0.823"),
    ]
    assert page_figures(text) == [
        (
            "Attitude error budget over time: roll and tilt of the line of sight",
            "figures/attitude_error_budget.png",
        )
    ]
    bare = reconstruct_run(run, cal, tmp_path / "bare" / "scan.aem", figures=False)
    assert [pathlib.Path(p).name for p in bare.paths] == ["scan.aem", "scan.csv", "result.json", "index.html"]
    assert json.loads((pathlib.Path(bare.report_dir) / "result.json").read_text())["figures"] == []
    text = (pathlib.Path(bare.report_dir) / "index.html").read_text(encoding="utf-8")
    assert page_figures(text) == []
    assert dict(page_tables(text)[None])["samples"] == "116, t = 0.0 .. 119.0 s, 0 extrapolated"
    assert page_tables(text)["Error budget [arcsec]"][1:] == [
        ("σ roll, in all", "18.765", "18.765", "18.774"),
        ("σ roll, star trackers", "0.248", "0.273", "0.640"),
        ("σ roll, alignment", "18.765", "18.765", "18.765"),
        ("σ tilt, in all", "0.463", "0.493", "0.984"),
        ("σ tilt, star trackers", "0.364", "0.402", "0.942"),
        ("σ tilt, alignment", "0.488", "0.488", "0.488"),
    ]
