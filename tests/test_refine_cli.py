"""``boresight refine`` end to end: result.json, the warm APM, reproducibility, errors with status 2."""

import json

import numpy as np
import pytest

from boresight.cli import main
from boresight.io.apm import read_apm
from tests.earth._polygon_run import build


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
    assert "significant" in text
    # the same inputs give the same bytes (API run in the fixture, CLI run here)
    for name in ("result.json", "alignment.apm"):
        assert (out / name).read_bytes() == (ref / name).read_bytes()
    doc = json.loads((out / "result.json").read_text())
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
    for p in range(4):
        assert warm.rotation(f"T{p + 1}", "A") == cold.rotation(f"T{p + 1}", "A")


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
