"""The [polygon] section in the scenario schema and the simulation of a polygon pass into a run directory."""

import json
import re

import numpy as np
import pytest

from boresight.attitude import compose, conj, rotvec_from_quat
from boresight.constants import ARCSEC
from boresight.errors import InputError, ParseError
from boresight.io.ground_files import read_ground_points, read_ground_transits
from boresight.io.run_writer import POLYGON_FILES, write_run
from boresight.jobs.simulate import simulate_to_dir
from boresight.simulation import load_scenario, parse_scenario
from boresight.simulation.run import simulate
from boresight.simulation.scenario import BUILTIN_SCENARIOS
from boresight.simulation.scenario_schema import POLYGON_TRACKER_MARGIN_S


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("poly_sim")
    poly, acac = simulate("paper-earth-polygon"), simulate("paper-acac")
    write_run(poly, base / "poly")
    write_run(acac, base / "acac")
    return poly, acac, base


def test_polygon_is_part_of_the_schema():
    assert "paper-earth-polygon" in BUILTIN_SCENARIOS
    assert load_scenario("paper-acac").polygon is None
    sc = load_scenario("paper-earth-polygon")
    assert sc.polygon.duration_s == 20.0
    assert sc.polygon.t_mid_s == 3800.0
    assert np.isclose(np.linalg.norm(sc.polygon.warm_shift_arcsec), 5.0, atol=0.05)
    with pytest.raises(ParseError, match=r"did you mean duration_s") as err:
        parse_scenario("[polygon]\nduration = 20.0\n")
    assert err.value.line == 2
    with pytest.raises(ParseError, match="together"):
        parse_scenario("[polygon]\nstart_lat_deg = 10.0\n")
    with pytest.raises(ParseError, match="after the ACAC scan"):
        parse_scenario("[polygon]\nt_mid_s = 1020.0\n")
    with pytest.raises(ParseError, match="≥ 3 reference points"):
        parse_scenario("[polygon]\nn_points = 2\n")


def test_acac_part_unchanged_by_the_pass(runs):
    poly, acac, _ = runs
    rp, ra = poly.tracker_records, acac.tracker_records
    first = rp.t_s < 1000.0 + 1e-9
    for name in ("t_s", "tracker", "q_TI", "valid", "flags"):
        assert np.array_equal(getattr(rp, name)[first], getattr(ra, name))
    assert np.array_equal(poly.registrations.t_s, acac.registrations.t_s)
    t0, t1 = poly.polygon.t_trackers_s
    assert t0 == 3790.0 - POLYGON_TRACKER_MARGIN_S
    assert t1 == 3810.0 + POLYGON_TRACKER_MARGIN_S
    assert np.all((rp.t_s[~first] >= t0) & (rp.t_s[~first] < t1))
    assert acac.polygon is None


def test_pass_truth_and_warm_shift(runs):
    poly, _, base = runs
    p = poly.polygon
    d = rotvec_from_quat(compose(p.q_VA_warm, conj(p.q_VA_cold))) / ARCSEC
    assert np.allclose(d, [3.0, -3.5, 2.0], atol=1e-9)
    truth = json.loads((base / "poly" / "truth.json").read_text())
    assert list(truth)[-1] == "polygon"
    tp = truth["polygon"]
    assert tp["warm_minus_cold_V_arcsec"] == d.tolist()
    assert np.allclose(tp["q_VA_cold"], truth["alignment"]["q_VA"], rtol=0, atol=1e-15)
    n = len(p.registrations)
    assert len(tp["registrations"]["t_s"]) == n
    assert n + sum(tp["lost"].values()) == tp["n_candidates"]
    t = np.array(tp["attitude"]["t_s"])
    assert t[0] == p.t_trackers_s[0]
    assert np.allclose(np.diff(t), 0.1)
    # the truth of the ACAC files is the acac one
    assert "polygon" not in json.loads((base / "acac" / "truth.json").read_text())


def test_ground_files_round_trip(runs):
    poly, _, base = runs
    run = base / "poly"
    assert all((run / f).is_file() for f in POLYGON_FILES)
    assert not any((base / "acac" / f).exists() for f in POLYGON_FILES)
    pts = read_ground_points(run / "ground_points.csv")
    truth = poly.polygon.points
    for name in ("id", "lat", "lon", "height"):
        assert np.allclose(getattr(pts.points, name), getattr(truth, name), rtol=1e-15, atol=0)
    assert pts.position_sigma_m == 0.3
    gt = read_ground_transits(run / "ground_transits.csv", chip_columns=(2048,) * 5, tdi_stages=128)
    reg = poly.polygon.registrations
    for name in ("t_s", "chip", "column_px", "drift_px", "point_id"):
        assert np.array_equal(getattr(gt, name), getattr(reg, name))
    assert (gt.centroid_sigma_arcsec, gt.drift_sigma_px, gt.line_period_s) == (0.3, 0.02, 0.00025)
    r2 = gt.registrations(pts)
    assert np.array_equal(r2.point_index, reg.point_index)
    # the orbit tables run on to the end of the pass
    last = (run / "orbit.csv").read_text().splitlines()[-1]
    assert float(last.split(",")[0]) == poly.polygon.t_trackers_s[1]


def test_points_csv_is_read_by_the_io_layer(runs, tmp_path):
    """A scenario's ``points_csv`` (a run's ground_points.csv) is read by io and simulated as given."""
    poly, _, base = runs
    text = load_scenario("paper-earth-polygon").text
    assert text.count("[polygon]\n") == 1
    text = text.replace(
        "[polygon]\n", f"[polygon]\npoints_csv = {str(base / 'poly' / 'ground_points.csv')!r}\n"
    )
    # the keys that draw the points are refused beside points_csv (the simulator would not use them)
    text = re.sub(r"(?m)^(n_points|half_width_m|height_sigma_m) = .*\n", "", text)
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    result, _ = simulate_to_dir(path, tmp_path / "run")
    got, truth = result.polygon.points, poly.polygon.points
    assert np.array_equal(got.id, truth.id)
    for name in ("lat", "lon", "height"):
        assert np.allclose(getattr(got, name), getattr(truth, name), rtol=1e-15, atol=0)
    with pytest.raises(InputError, match="points_csv"):
        simulate(path)
