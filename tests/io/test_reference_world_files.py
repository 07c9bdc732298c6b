"""The realistic world in the run directory: instrument.toml declares the spec-sheet bounds, truth.json
records the realised terms, catalog.csv stays the catalog the user has."""

import json

import numpy as np
import pytest

from boresight.errors import ParseError
from boresight.io.instrument_reader import read_instrument
from boresight.io.run_writer import write_run
from boresight.simulation import parse_scenario
from boresight.simulation.run import simulate
from boresight.sky import load_csv
from tests._scenarios import SMALL

WORLD = """
[noise]
tracker_thermal_amplitude_arcsec = 1.5
tracker_fov_error_arcsec = 1.0
[star_trackers]
time_tag_sigma_ms = 0.2
time_tag_common_sigma_ms = 1.0
[catalog]
true_motion = "hipparcos"
"""


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("world")
    plain, rich = simulate(parse_scenario(SMALL)), simulate(parse_scenario(SMALL + WORLD))
    write_run(plain, d / "plain")
    write_run(rich, d / "rich")
    return plain, rich, d


def test_instrument_declares_the_bounds_and_old_files_read_as_zero(runs, tmp_path):
    *_, d = runs
    inst = read_instrument(d / "rich" / "instrument.toml")
    truth = json.loads((d / "rich" / "truth.json").read_text())["star_trackers"]["slow_errors"]
    for h, t in zip(inst.star_trackers, truth, strict=True):
        assert h.slow_error_sigma_arcsec == pytest.approx(np.hypot(1.5 / np.sqrt(2.0), 1.0))
        assert h.time_tag_sigma_ms == pytest.approx(np.hypot(0.2, 1.0))
        # the spec sheet's split of the bound: the thermal term at its period, the field-of-view term
        # over its correlation length (the scenario's values, as truth.json records them)
        assert h.slow_error_periodic_sigma_arcsec == pytest.approx(1.5 / np.sqrt(2.0))
        assert h.slow_error_period_s == t["thermal"]["period_s"]
        assert (h.slow_error_fov_sigma_arcsec, h.slow_error_fov_correlation_deg) == (
            1.0,
            t["fov"]["correlation_deg"],
        )
    assert inst.cluster.time_tag_common_sigma_ms == 1.0
    # a file without the keys (as written before them, and as written when they are 0) reads 0
    text = (d / "plain" / "instrument.toml").read_text()
    for key in ("slow_error_sigma_arcsec", "time_tag_sigma_ms", "time_tag_common_sigma_ms"):
        assert key not in text
    plain = read_instrument(d / "plain" / "instrument.toml")
    assert {(h.slow_error_sigma_arcsec, h.time_tag_sigma_ms) for h in plain.star_trackers} == {(0.0, 0.0)}
    assert plain.cluster.time_tag_common_sigma_ms == 0.0
    # the keys are validated like any other
    bad = tmp_path / "instrument.toml"
    text = (d / "rich" / "instrument.toml").read_text()
    bad.write_text(text.replace("\ntime_tag_sigma_ms = 1.0", "\ntime_tag_sigma_ms = -1.0", 1))

    with pytest.raises(ParseError, match="out of range") as exc:
        read_instrument(bad)
    assert exc.value.field == "star_trackers[0].time_tag_sigma_ms"


def test_truth_records_the_realised_terms(runs):
    _, rich, d = runs
    truth = json.loads((d / "rich" / "truth.json").read_text())
    st = truth["star_trackers"]
    assert st["time_tag_model"] == {"sigma_ms": 0.2, "common_sigma_ms": 1.0, "explicit_offset_ms": []}
    offsets = [h["time_tag_offset_s"] for h in st["heads"]]
    assert offsets == [h.time_tag_offset_s for h in rich.world.cluster.heads]
    assert len(set(offsets)) == 4
    for entry, s in zip(st["slow_errors"], rich.tracker_samples, strict=True):
        assert entry["model"] == ["PeriodicError", "FieldOfViewError"]
        rms = np.sqrt(np.mean((s.slow_error_T / np.deg2rad(1 / 3600)) ** 2, axis=0))
        np.testing.assert_allclose(entry["rms_T_arcsec"], rms, rtol=1e-12)
        assert 0.0 < entry["rms_arcsec"] < 5.0
        assert entry["thermal"]["period_s"] == pytest.approx(rich.world.orbit.period_s)
    tm = truth["true_motion"]
    n = len(rich.sky)
    assert tm["n_stars"] == n == len(tm["catalog_id"]) == len(tm["displacement_arcsec"])
    assert tm["n_hipparcos"] + tm["n_drawn"] == n
    assert 0.0 < tm["all"]["fraction_hipparcos"] < 1.0
    assert tm["dt_yr"] == pytest.approx(10.21, abs=0.01)
    assert 0.05 < tm["all"]["median_displacement_arcsec"] < 1.0
    assert len(tm["sha256"]) == 64
    # the plain run has none of it
    plain = json.loads((d / "plain" / "truth.json").read_text())
    assert "true_motion" not in plain
    assert "slow_errors" not in plain["star_trackers"]
    assert "time_tag_model" not in plain["star_trackers"]


def test_catalog_stays_the_users_while_the_telescope_sees_the_moved_sky(runs):
    plain, rich, d = runs
    a, b = (d / "plain" / "catalog.csv").read_bytes(), (d / "rich" / "catalog.csv").read_bytes()
    assert a == b
    cat = load_csv(d / "rich" / "catalog.csv")
    assert cat.n_pm_unknown == len(cat)
    assert rich.sky.n_pm_unknown == 0  # the true sky moves
    np.testing.assert_array_equal(rich.sky.u_I, plain.sky.u_I)
    # same stars registered; each star's true image lies where its true motion put it: the true
    # x_V positions differ by the star's displacement (a fraction of an arcsec, never more)
    pr, rr = plain.registrations, rich.registrations
    tm = rich.true_motion
    d_arcsec = tm.displacement_arcsec(plain.sky, 2026.2136)
    f = rich.world.geometry.focal_length_m
    moved = 0
    for k, star in enumerate(rr.star_index):
        j = np.flatnonzero(pr.star_index == star)
        if j.size != 1 or np.count_nonzero(rr.star_index == star) != 1:
            continue
        dx = np.linalg.norm(rr.truth.x_V_m[k] - pr.truth.x_V_m[j[0]]) / f / np.deg2rad(1 / 3600)
        assert dx < d_arcsec[star] + 0.05, (star, dx, d_arcsec[star])
        moved += dx > 1e-3
    assert moved > 0


def test_instrument_may_split_the_slow_error_bound_by_spectrum(runs, tmp_path):
    """Optional per-head keys: the periodic and field-of-view parts of the bound, each with its scale."""

    *_, d = runs
    # the file as a user without the split would write it: the bound alone
    text = "".join(
        ln
        for ln in (d / "rich" / "instrument.toml").read_text().splitlines(keepends=True)
        if not ln.startswith(("slow_error_period", "slow_error_fov"))
    )
    f = tmp_path / "instrument.toml"
    f.write_text(text)
    assert read_instrument(f).star_trackers[0].slow_error_period_s == 0.0
    # a part without its scale, or parts beyond the bound, are refused
    f.write_text(
        text.replace(
            "\nslow_error_sigma_arcsec", "\nslow_error_fov_sigma_arcsec = 1.0\nslow_error_sigma_arcsec", 1
        )
    )
    with pytest.raises(ParseError, match="needs slow_error_fov_correlation_deg"):
        read_instrument(f)
    f.write_text(
        text.replace(
            "\nslow_error_sigma_arcsec",
            "\nslow_error_periodic_sigma_arcsec = 2.0\nslow_error_period_s = 5653.0\nslow_error_sigma_arcsec",
            1,
        )
    )
    with pytest.raises(ParseError, match="exceed the bound") as exc:
        read_instrument(f)
    assert exc.value.field == "star_trackers[0].slow_error_sigma_arcsec"


def test_instrument_declares_the_residual_motion_spectrum(runs, tmp_path):
    plain, _, d = runs
    res = plain.world.scenario.scan.residual
    scan = read_instrument(d / "plain" / "instrument.toml").scan
    assert scan.residual_sigma_arcsec == max(res.noise_sigma_arcsec)
    assert (scan.residual_corner_hz, scan.residual_exponent) == (res.noise_corner_hz, res.noise_exponent)
    assert (scan.residual_f_min_hz, scan.residual_f_max_hz) == (res.noise_f_min_hz, res.noise_f_max_hz)
    # without the keys (a file written before them) nothing is declared
    text = (d / "plain" / "instrument.toml").read_text()
    f = tmp_path / "instrument.toml"
    f.write_text("".join(ln for ln in text.splitlines(keepends=True) if not ln.startswith("residual_")))
    assert read_instrument(f).scan.residual_sigma_arcsec == 0.0
    # an rms without its band, or a band upside down, is refused on its line
    f.write_text(text.replace("residual_f_max_hz = ", "residual_f_max_hz = 0.0 # ", 1))
    with pytest.raises(ParseError, match="needs residual_f_max_hz > 0") as exc:
        read_instrument(f)
    assert exc.value.field == "scan.residual_f_max_hz"
    f.write_text(text.replace("residual_f_min_hz = ", "residual_f_min_hz = 5.0 # ", 1))
    with pytest.raises(ParseError, match="residual_f_min_hz < residual_f_max_hz"):
        read_instrument(f)
