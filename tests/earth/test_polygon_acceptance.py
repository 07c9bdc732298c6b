"""Acceptance of the Earth-observation mode on paper-earth-polygon ([SB] Sec. 7).

simulate → calibrate (the ACAC stars) → refine (ground points of the pass) → reconstruct over the pass,
against truth.json. Measured (seed 20260320, 44 of 60 points registered, 14 under cloud, 2 in a chip gap):

* warm − cold, V axes: estimated (2.18, −3.60, 2.05)" ± (11.97, 0.129, 0.128)" against the true
  (3.0, −3.5, 2.0)": z = (−0.07, −0.79, 0.43); χ² = 1045 (3 dof). The tilts of v1 (v2, v3) are
  resolved to 0.13"; the turn about v1 only to 12" (one pass over a 1.38° line).
* reconstructed line of sight over the 20 s pass (201 samples at 10 Hz, warm q_VA): tilt error rms
  0.22" (reported σ 0.29"), roll 3.3" (σ 10.5"); one raw head mapped to V: tilt 16.7", roll 10.6".
* rate error rms (0.185, 0.186, 0.204)"/s against the derived bound (0.178, 0.195, 0.195)"/s
  (the smoother's impulse response on the reported cluster σ); raw head finite differences 54-173"/s.
* geolocation at 475.4 km slant range: rms 0.50 m, max 0.85 m (σ 0.67 m).
* residual image motion of the program: along ≤ 2.7e-4, across ≤ 1.34e-3 px per TDI stage; smear
  ≤ 0.175 px over 128 stages.
"""

import numpy as np
import pytest

from ._polygon_run import build, measure

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    base = tmp_path_factory.mktemp("polygon")
    run, _cal, ref, _ = build(base)
    return measure(run, ref, base / "pass.aem")


def test_warm_shift_recovered_within_3_sigma(figures):
    f = figures
    assert np.all(np.abs(f["shift_z"]) < 3.0)
    assert np.all(np.abs(f["warm_z"]) < 3.0)
    sig = np.array(f["shift_sigma_arcsec"])
    assert np.all(sig[1:] < 0.3)  # the tilts of v1 are resolved
    assert sig[0] > 3.0  # the roll about v1 is weak on one pass
    assert f["p_value"] < 1e-6
    assert f["n_points"] >= 35


def test_reconstructed_line_of_sight_and_rate(figures):
    f = figures
    assert f["samples"] == 201
    assert f["tilt_rms_arcsec"] < 2.0 * f["tilt_sigma_arcsec"]
    assert f["roll_rms_arcsec"] < 2.0 * f["roll_sigma_arcsec"]
    assert f["tilt_rms_arcsec"] < 0.05 * f["raw_tilt_rms_arcsec"]
    rate, bound = np.array(f["rate_rms_arcsec_s"]), np.array(f["rate_bound_arcsec_s"])
    assert np.all(rate < 1.5 * bound)
    assert np.all(rate > 0.5 * bound)
    assert np.all(rate < 0.01 * np.array(f["raw_rate_rms_arcsec_s"]))


def test_geolocation_and_residual_image_motion(figures):
    f = figures
    assert 470e3 < f["slant_range_m"] < 480e3
    assert f["geolocation_rms_m"] < 2.0 * f["geolocation_sigma_m"]
    assert f["geolocation_max_m"] < 2.0
    im = f["image_motion"]
    assert im["max_abs_along_px_per_stage"] < 1e-3
    assert im["max_abs_across_px_per_stage"] < 3e-3
    assert im["max_smear_px_per_accumulation"] < 0.3
