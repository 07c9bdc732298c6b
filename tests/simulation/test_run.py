"""The simulator end to end: every file with its header, byte-for-byte reproducibility, the geometry
of the reference scenario, the truth apart, and each fault class injected and recorded."""

import json

import numpy as np
import pytest

from boresight.attitude import compose, conj, relative_angle
from boresight.cli import main
from boresight.constants import ARCSEC
from boresight.frames.oem import read_oem
from boresight.frames.orbit_csv import read_orbit_csv
from boresight.io.run_writer import RUN_FILES
from boresight.io.telemetry import read_telemetry_csv
from boresight.jobs.simulate import simulate_to_dir
from boresight.simulation import parse_scenario, simulate
from boresight.sky import load_csv
from tests._scenarios import SMALL

FAULTS = """
[faults]
outlier_fraction = 0.01
outlier_size_arcsec = 600.0
sign_flip_fraction = 0.05
duplicate_fraction = 0.01
out_of_order_fraction = 0.01
time_tag_offset_ms = [0.0, 10.0, -5.0, 2.0]
catalog_removed_fraction = 0.2
catalog_spurious_count = 5
[[faults.dropout]]
head = 0
start_s = 10.0
stop_s = 20.0
[[faults.gap]]
stream = "all"
start_s = 30.0
stop_s = 35.0
"""


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    result, paths = simulate_to_dir(parse_scenario(SMALL), d)
    return result, d, paths


def test_every_file_with_valid_headers(small_run):
    result, d, paths = small_run
    names = {p.name for p in paths}
    assert set(RUN_FILES) | {"orbit.oem"} == names
    h, cols = read_telemetry_csv(d / "star_trackers.csv")
    assert h["format"] == "boresight-star-trackers-csv"
    assert h["format_version"] == "1"
    assert h["time_scale"] == "UTC"
    assert h["epoch"].startswith("2026-03-20T00:00:00")
    assert h["quaternion"] == "scalar-first, passive, q_TI: v_T = C(q) v_I"
    assert list(cols) == ["t_s", "tracker", "q0", "q1", "q2", "q3", "valid", "flags"]
    assert len(cols["t_s"]) == 4 * 120 * 8 == int(h["records"])
    assert np.array_equal(cols["valid"] == 1, cols["flags"] == 0)  # invalid samples kept, with their flag
    assert np.any(cols["valid"] == 0)
    h, cols = read_telemetry_csv(d / "telescope_stars.csv")
    assert h["format"] == "boresight-telescope-stars-csv"
    assert list(cols) == ["t_s", "chip", "column_px", "drift_px", "mag"]
    assert len(cols["t_s"]) > 0
    assert np.all(np.diff(cols["t_s"]) > 0)
    table = read_orbit_csv(d / "orbit.csv")
    assert table.t_s[0] == 0.0
    assert table.t_s[-1] == 120.0
    assert read_oem(d / "orbit.oem").t_s.size == table.t_s.size
    cat = load_csv(d / "catalog.csv")
    assert len(cat) == len(result.catalog)
    assert (d / "seed").read_text() == "7\n"
    assert (d / "scenario.toml").read_text() == SMALL


def test_instrument_file_holds_no_truth(small_run):
    import tomllib

    result, d, _ = small_run
    inst = tomllib.loads((d / "instrument.toml").read_text())
    assert inst["telescope"]["q_SB_nominal"] == [1.0, 0.0, 0.0, 0.0]
    assert len(inst["star_trackers"]) == 4
    text = (d / "instrument.toml").read_text()
    for h in result.world.cluster.heads:
        assert repr(h.q_TB_true[1]) not in text
    assert "ccd_roll" not in text
    assert "q_TB_true" not in text
    assert "q_SB =" not in text


def test_truth_file(small_run):
    result, d, _ = small_run
    truth = json.loads((d / "truth.json").read_text())
    w = result.world
    assert truth["format"] == "boresight-truth"
    assert truth["seed"] == 7
    t = np.asarray(truth["attitude"]["t_s"])
    assert t[0] == 0.0
    assert t[-1] == 120.0
    assert np.allclose(np.diff(t), 0.5)
    assert np.array_equal(np.asarray(truth["attitude"]["q_BI"]), w.motion.q_BI(t))
    assert truth["telescope"]["ccd_roll_arcsec"] == 60.0
    q_VA = np.asarray(truth["alignment"]["q_VA"])
    q_AB = np.asarray(truth["star_trackers"]["q_AB"])
    assert np.allclose(q_VA, compose(w.geometry.q_VS, compose(w.q_SB, conj(q_AB))))
    # q_VA is off its nominal by 1-3 arcmin (the [truth] of paper-acac.toml)
    assert 60.0 < truth["alignment"]["error_angle_arcsec"] < 180.0
    n_reg = len(truth["telescope_registrations"]["t_s"])
    assert n_reg == len(result.registrations)
    assert truth["faults"] == []


def test_same_seed_same_bytes_other_seed_other_bytes(small_run, tmp_path):
    _, d, paths = small_run
    simulate_to_dir(parse_scenario(SMALL), tmp_path / "again")
    for p in paths:
        assert (tmp_path / "again" / p.name).read_bytes() == p.read_bytes(), p.name
    simulate_to_dir(parse_scenario(SMALL), tmp_path / "other", seed=8)
    assert (tmp_path / "other" / "star_trackers.csv").read_bytes() != (d / "star_trackers.csv").read_bytes()
    assert (tmp_path / "other" / "seed").read_text() == "8\n"


def test_reference_geometry_two_heads_in_open_cover_and_heads_drop_in_and_out():
    r = simulate("paper-acac")
    info = r.info
    assert info["min_valid_heads_open_cover"] >= 2
    fr = [h["valid_fraction"] for h in info["heads"]]
    assert any(0.05 < f < 0.95 for f in fr)  # heads drop in and out
    # the telescope looks at the sky: the line of sight stays well above the Earth limb
    from boresight.frames.bodies import angle_above_earth_limb

    t = np.linspace(0.0, 1000.0, 101)
    r_I, _ = r.world.orbit.position_velocity_I(t)
    from boresight.attitude import dcm_from_quat

    los_I = dcm_from_quat(compose(r.world.q_SB, r.world.motion.q_BI(t)))[:, 0, :]
    assert np.min(angle_above_earth_limb(los_I, r_I)) > np.deg2rad(15.0)
    assert 10.0 < info["transits_per_100_s_open"] < 30.0
    # the scan sweeps 15° between the first and the last open-cover segment
    assert relative_angle(r.world.motion.q_BI(0.0), r.world.motion.q_BI(1000.0)) == pytest.approx(
        np.deg2rad(15.0), abs=60 * ARCSEC
    )


def test_each_fault_injected_and_recorded(small_run, tmp_path):
    clean, _, _ = small_run
    result, _ = simulate_to_dir(parse_scenario(SMALL + FAULTS), tmp_path / "f")
    log = {f["kind"]: f for f in result.faults}
    assert set(log) == {
        "time_tag_offset",
        "dropout",
        "outlier",
        "sign_flip",
        "gap",
        "duplicate",
        "out_of_order",
        "catalog",
    }
    _h, cols = read_telemetry_csv(tmp_path / "f" / "star_trackers.csv")
    t, trk = cols["t_s"], cols["tracker"]
    # dropout: head 0 invalid with bit 8 in [10, 20) s
    m = (trk == 0) & (t >= 10.0) & (t < 20.0)
    unique = set(zip(t[m].tolist(), trk[m].tolist(), strict=True))
    assert len(unique) == log["dropout"]["records"] > 0
    assert np.all(cols["flags"][m] & 8)
    # gap: nothing in [30, 35) s in either stream
    assert not np.any((t >= 30.0) & (t < 35.0))
    tel = read_telemetry_csv(tmp_path / "f" / "telescope_stars.csv")[1]["t_s"]
    assert not np.any((tel >= 30.0) & (tel < 35.0))
    # duplicates and out-of-order records are in the file
    keys = list(zip(t.tolist(), trk.tolist(), strict=True))
    assert len(keys) - len(set(keys)) == len(log["duplicate"]["t_s"]) > 0
    order_breaks = np.count_nonzero(np.diff(t) < 0)
    assert order_breaks >= 1
    assert len(log["out_of_order"]["pairs_t_s"]) >= 1
    # sign flips and outliers
    assert len(log["sign_flip"]["t_s"]) == round(0.05 * 3840)
    assert log["outlier"]["size_arcsec"] == 600.0
    assert len(log["outlier"]["t_s"]) == round(0.01 * 3840)
    # time-tag offsets are physics on the heads, recorded in the truth
    offsets = [h.time_tag_offset_s for h in result.world.cluster.heads]
    assert offsets == [0.0, 0.01, -0.005, 0.002]
    truth = json.loads((tmp_path / "f" / "truth.json").read_text())
    assert [h["time_tag_offset_s"] for h in truth["star_trackers"]["heads"]] == offsets
    assert truth["faults"] == json.loads(json.dumps(result.faults))
    # catalog: removed ids absent, spurious ids present; headers mention no fault
    cat = load_csv(tmp_path / "f" / "catalog.csv")
    assert not set(log["catalog"]["removed_ids"]) & set(cat.ids.tolist())
    assert set(log["catalog"]["spurious_ids"]) <= set(cat.ids.tolist())
    assert len(log["catalog"]["removed_ids"]) > 0
    header_text = "".join(
        line
        for line in (tmp_path / "f" / "star_trackers.csv").read_text().splitlines(True)
        if line.startswith("#")
    )
    assert "fault" not in header_text
    assert "8=dropout" in header_text
    # the clean streams are untouched by the fault switches (own generator children)
    assert np.array_equal(clean.registrations.truth.t_s[:3], result.registrations.truth.t_s[:3])


def test_cli_simulate(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(SMALL, encoding="utf-8")
    assert main(["simulate", str(p), "-o", str(tmp_path / "r"), "--seed", "3", "-q"]) == 0
    out = capsys.readouterr().out
    assert "transits" in out
    assert "wrote" in out
    assert (tmp_path / "r" / "seed").read_text() == "3\n"
    p.write_text("[scan]\nduration = 3\n", encoding="utf-8")
    assert main(["simulate", str(p), "-o", str(tmp_path / "r2")]) == 2
    assert "did you mean duration_s?" in capsys.readouterr().err
