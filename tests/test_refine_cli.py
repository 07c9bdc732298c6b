"""``boresight refine`` end to end: result.json, the warm APM, reproducibility, errors with status 2."""

import json

import numpy as np
import pytest

from boresight.attitude import compose, conj, rotvec_from_quat
from boresight.cli import main
from boresight.constants import ARCSEC, EARTH_ROTATION_RATE_RAD_S, WGS84_A_M
from boresight.errors import DataRangeError
from boresight.io.apm import read_apm
from boresight.jobs.refine import refine_run
from tests._html_pages import check_links_resolve, check_page_width, needs_browser
from tests.earth._polygon_run import build


def c04_text(year, month, first_day, n_days, dut1_s, xp_arcsec=0.0, yp_arcsec=0.0):
    """A constant EOP 20 C04 series over ``n_days`` days (the layout of the IERS file, made-up values)."""
    import erfa

    rows = [
        "# EOP (IERS) 20 C04 TIME SERIES  (synthetic, for tests)",
        '# YR  MM  DD  HH       MJD        x(")        y(")  UT1-UTC(s)',
    ]
    for k in range(n_days):
        mjd = erfa.cal2jd(year, month, first_day + k)[1]
        rows.append(
            f"{year:4d}{month:4d}{first_day + k:4d}   0{mjd:10.2f}{xp_arcsec:12.6f}{yp_arcsec:12.6f}"
            f"{dut1_s:12.7f}" + "    0.000000" * 4 + "   0.0000000" + "    0.000000" * 7 + "   0.0000000"
        )
    return "\n".join(rows) + "\n"


@pytest.fixture(scope="module")
def dirs(tmp_path_factory):
    base = tmp_path_factory.mktemp("refine_cli")
    run, cal, ref, outcome = build(base)
    return run, cal, ref, outcome


def test_cli_writes_result_and_apm(dirs, tmp_path, capsys):
    run, cal, ref, _ = dirs
    out = tmp_path / "ref"
    assert main(["refine", str(run), "--calibration", str(cal), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "warm minus cold" in text
    doc = json.loads((out / "result.json").read_text())
    assert doc["warm_minus_cold"]["significant"] is True  # the scenario's 4.7" warm shift, χ² ~ 1e3
    assert f"at alpha = {doc['warm_minus_cold']['alpha']:g}" in text
    assert ": significant at alpha" in text
    assert "not significant" not in text
    # the same inputs give the same bytes (API run in the fixture, CLI run here)
    for name in ("result.json", "alignment.apm", "index.html", "figures/ground_residuals.png"):
        assert (out / name).read_bytes() == (ref / name).read_bytes()
    assert doc["format"] == "boresight-result"
    assert doc["format_name"] == "boresight-refine"
    d = doc["warm_minus_cold"]
    assert set(d) >= {"delta_V_arcsec", "sigma_arcsec", "chi2", "p_value", "significant"}
    assert doc["counts"]["transits_in"] == doc["counts"]["transits_used"]
    assert set(doc["config"]["cluster"]) == {
        "max_gap_s",
        "max_rate_deg_s",
        "smoother_window",
        "smoother_order",
    }
    warm = read_apm(out / "alignment.apm")
    cold = read_apm(cal / "alignment.apm")
    va = warm.rotation("V", "A")
    assert np.allclose(va.q, doc["estimates"]["q_VA_warm"]["q"], rtol=0, atol=0)
    assert np.allclose(va.cov_rad2, doc["estimates"]["q_VA_warm"]["cov_rad2"], rtol=1e-15, atol=0)
    for p in range(4):  # the mounts pass through unchanged (the ACM's principal-axes covariance: rounding)
        w, c = warm.rotation(f"T{p + 1}", "A"), cold.rotation(f"T{p + 1}", "A")
        assert w.q == c.q
        np.testing.assert_allclose(w.cov_rad2, c.cov_rad2, rtol=1e-12, atol=1e-12 * np.max(c.cov_rad2))


def test_reconstruct_accepts_the_refined_directory(dirs, tmp_path, capsys):
    run, _, ref, _ = dirs
    out = tmp_path / "pass.aem"
    argv = ["reconstruct", str(run), "--calibration", str(ref), "-o", str(out)]
    assert main([*argv, "--start", "3790", "--stop", "3810", "--step", "0.5"]) == 0
    assert "reconstructed 41 samples" in capsys.readouterr().out


def test_errors_exit_2(dirs, tmp_path, capsys):
    run, cal, _, _ = dirs
    acac = tmp_path / "acac"
    main(["simulate", "paper-acac", "-o", str(acac), "-q"])
    capsys.readouterr()
    assert main(["refine", str(acac), "--calibration", str(cal), "-o", str(tmp_path / "x")]) == 2
    assert "ground_points.csv" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    assert main(["refine", str(run), "--calibration", str(tmp_path), "-o", str(tmp_path / "y")]) == 2
    assert "alignment.apm" in capsys.readouterr().err


def test_refine_report_directory(dirs, tmp_path):
    _, _, ref, outcome = dirs
    for name in ("result.json", "alignment.apm", "index.html", "figures/ground_residuals.png",
                 "figures/warm_minus_cold.png"):  # fmt: skip
        assert (ref / name).is_file(), name
    linked = check_links_resolve(ref)
    assert {
        "result.json",
        "alignment.apm",
        "figures/ground_residuals.png",
        "figures/warm_minus_cold.png",
    } <= linked
    page = (ref / "index.html").read_text()
    assert "Warm minus cold (V axes)" in page
    eo = outcome.body["earth_orientation"]
    assert eo["dut1_s"] == [0.0, 0.0]
    assert eo["max_earth_rotation_arcsec"] == pytest.approx(13.5, abs=0.05)
    assert "no EOP file given" in page
    assert "13.5 arcsec of Earth rotation" in page


@needs_browser
def test_refine_page_fits_the_window(dirs, tmp_path):
    check_page_width(dirs[2] / "index.html", tmp_path)


def test_eop_turns_the_ground_points_by_the_earth_rotation(dirs, tmp_path, capsys):
    """UT1 − UTC = 0.3 s rotates the polygon by ω⊕·0.3 s about the pole: 139 m east at the equator,
    60" at the pass's 475 km range; the warm q_VA follows it (tilt), the roll about v1 hardly."""
    run, cal, _, outcome = dirs
    eop = tmp_path / "eopc04.txt"
    eop.write_text(c04_text(2026, 3, 17, 6, 0.3))
    out = tmp_path / "ref_eop"
    assert main(["refine", str(run), "--calibration", str(cal), "-o", str(out), "--eop", str(eop)]) == 0
    assert "UT1 - UTC = 0.3000 s (4.51 arcsec of Earth rotation)" in capsys.readouterr().out
    doc = json.loads((out / "result.json").read_text())
    assert doc["earth_orientation"]["dut1_s"] == pytest.approx([0.3, 0.3], abs=1e-12)
    truth = json.loads((run / "truth.json").read_text())["polygon"]
    rng = np.mean(truth["registrations"]["range_m"])
    expected = (
        0.3 * EARTH_ROTATION_RATE_RAD_S * WGS84_A_M * np.cos(np.radians(truth["scan"]["lat_deg"])) / rng
    )
    q_with = np.array(doc["estimates"]["q_VA_warm"]["q"])
    d = rotvec_from_quat(compose(q_with, conj(outcome.resection.warm.q_VA)))
    assert np.hypot(d[1], d[2]) == pytest.approx(expected, rel=0.02)
    assert abs(d[0]) < 0.05 * expected
    eop.write_text(c04_text(2026, 3, 1, 5, 0.3))
    with pytest.raises(DataRangeError, match="outside"):
        refine_run(run, cal, tmp_path / "x", eop=eop, figures=False)
    assert expected / ARCSEC == pytest.approx(60.5, abs=0.5)
