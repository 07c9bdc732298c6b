"""``boresight catalog``: strips of a scan plan or of a run's tracker data, cones, three sources."""

import json
import pathlib

import numpy as np
import pytest

from boresight.cli import main
from boresight.constants import DEG, MAS
from boresight.errors import InputError
from boresight.jobs.catalog import cut_catalog, cut_catalog_to_file
from boresight.jobs.simulate import simulate_to_dir
from boresight.sky.catalog import radec_from_unit
from boresight.sky.csv_catalog import load_csv
from boresight.sky.gaia_repair import hipparcos_at_epoch
from boresight.sky.loaders import load_hipparcos

EXPORT = pathlib.Path(__file__).parent / "sky" / "data" / "gaia_export_dr3.csv"
POLARIS_HIP = 11767


@pytest.fixture(scope="module")
def acac_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("catalog_cli") / "run"
    simulate_to_dir("paper-acac", d)
    return d


def _ids(path):
    return set(np.asarray(load_csv(path).ids).tolist())


def test_scan_plan_strip_is_the_simulators_catalog(acac_run, tmp_path, capsys):
    assert main(["catalog", "--scenario", "paper-acac", "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "Gaia repair: 4 of 70 Hipparcos-derived rows repaired" in out
    # the same stars as the simulated catalog.csv (strip and its margin are the scenario's)
    assert _ids(tmp_path / "catalog.csv") == _ids(acac_run / "catalog.csv")
    rep = json.loads((tmp_path / "catalog_report.json").read_text())
    assert rep["format"] == "boresight-catalog-report"
    assert rep["source"] == "gaia"
    assert rep["gaia_repair"]["stale_ids"] == [-POLARIS_HIP]
    assert rep["catalog"]["mag_limit"] == 10.0
    assert rep["catalog"]["margin_deg"] == 0.5
    assert rep["pointing"]["from"] == "scenario"
    cat = load_csv(tmp_path / "catalog.csv")
    # proper motions where known (Hipparcos stars of the strip), unknown otherwise
    assert rep["n_pm_known"] == len(cat) - cat.n_pm_unknown > 0
    assert 0 < cat.n_pm_unknown < len(cat)


def test_run_strip_from_tracker_data_covers_the_catalog(acac_run, tmp_path):
    res = cut_catalog_to_file(tmp_path / "cut.csv", run_dir=acac_run, mag_limit=10.0, open_cover_only=False)
    assert res.catalog_path.endswith("cut.csv")
    assert res.report_path.endswith("cut_report.json")
    sim, cut = _ids(acac_run / "catalog.csv"), _ids(tmp_path / "cut.csv")
    # nominal mounts and alignment point within ~3' of the truth: only stars at the edge differ
    assert len(sim ^ cut) <= 0.02 * len(sim)
    assert res.pointing["from"] == "run_dir"
    assert res.pointing["segments_s"][0][0] == 0.0
    # default magnitude limit: the telescope's + 0.5
    assert cut_catalog(run_dir=acac_run, source="hipparcos").cut.mag_limit == 10.0
    # by default only while the cover is open: the three open intervals, a subset of the stars
    op = cut_catalog(run_dir=acac_run, mag_limit=10.0)
    assert len(op.pointing["segments_s"]) == 3
    assert set(op.cut.catalog.ids.tolist()) < cut


def test_run_strip_cli_whole_run(acac_run, tmp_path, capsys):
    assert (
        main(["catalog", "--run", str(acac_run), "--whole-run", "--mag-limit", "10", "-o", str(tmp_path)])
        == 0
    )
    assert "1 segment(s)" in capsys.readouterr().out


def test_strip_segments_split_at_gaps(acac_run, tmp_path):
    # the scan plan with a small max_gap_s still gives one segment (1 s steps, no gap)
    res = cut_catalog(scenario="paper-acac", max_gap_s=1.5)
    assert len(res.pointing["segments_s"]) == 1
    # a run whose tracker data have a gap: two segments, no strip bridging it
    lines = (acac_run / "star_trackers.csv").read_text().splitlines()
    head = [ln for ln in lines if ln.startswith("#")]
    body = [ln for ln in lines[len(head) + 1 :] if not (300.0 <= float(ln.split(",")[0]) < 700.0)]
    run2 = tmp_path / "run"
    run2.mkdir()
    for name in ("instrument.toml",):
        (run2 / name).write_bytes((acac_run / name).read_bytes())
    head = [f"# records: {len(body)}" if h.startswith("# records:") else h for h in head]
    (run2 / "star_trackers.csv").write_text("\n".join([*head, lines[len(head)], *body]) + "\n")
    res2 = cut_catalog(run_dir=run2, mag_limit=10.0, open_cover_only=False)
    spans = res2.pointing["segments_s"]
    assert len(spans) == 2
    assert spans[0][1] < 300.0
    assert spans[1][0] >= 700.0
    whole = cut_catalog(run_dir=acac_run, mag_limit=10.0, open_cover_only=False)
    assert res2.cut.n_selected < whole.cut.n_selected


def test_cone_from_hipparcos_has_every_proper_motion(tmp_path, capsys):
    argv = ["catalog", "--cone", "83.8", "-5.4", "3", "--source", "hipparcos", "--mag-limit", "8"]
    assert main([*argv, "-o", str(tmp_path)]) == 0
    assert "proper motion known for" in capsys.readouterr().out
    cat = load_csv(tmp_path / "catalog.csv")
    assert len(cat) > 10
    assert cat.n_pm_unknown == 0
    assert cat.epoch_jyear == 1991.25
    _ra, _dec = radec_from_unit(cat.u_I)
    c = np.array(
        [np.cos(-5.4 * DEG) * np.cos(83.8 * DEG), np.cos(-5.4 * DEG) * np.sin(83.8 * DEG), np.sin(-5.4 * DEG)]
    )
    assert np.all(np.arccos(np.clip(cat.u_I @ c, -1, 1)) <= 3.0 * DEG + 1e-12)
    assert np.all(cat.mag <= 8.0)
    rep = json.loads((tmp_path / "catalog_report.json").read_text())
    assert rep["gaia_repair"] is None
    assert rep["catalog"]["region"]["kind"] == "cone"


def test_cone_on_polaris_writes_the_repaired_position(tmp_path):
    hip = load_hipparcos()
    k = int(np.flatnonzero(hip.ids == POLARIS_HIP)[0])
    u16 = hipparcos_at_epoch(hip, 2016.0, [k])[0][0]
    ra, dec = radec_from_unit(u16)
    res = cut_catalog_to_file(tmp_path, cone=(ra / DEG, dec / DEG, 0.05))
    assert res.repaired_in_cut() == [-POLARIS_HIP]
    cat = load_csv(tmp_path / "catalog.csv")
    i = cat.index_of(-POLARIS_HIP)
    sep = np.arctan2(np.linalg.norm(np.cross(cat.u_I[i], u16)), cat.u_I[i] @ u16)
    assert sep < 0.01 * MAS  # written with repr: the repaired J2016.0 position, not J1991.25 (1.14")
    assert np.isfinite(cat.pm_ra_cosdec_mas_yr[i])
    rep = json.loads((tmp_path / "catalog_report.json").read_text())
    assert rep["repaired_ids_in_cut"] == [-POLARIS_HIP]


def test_cone_from_a_gaia_export(tmp_path, capsys):
    assert main(["catalog", "--cone", "84.0", "-1.5", "5", "--export", str(EXPORT), "-o", str(tmp_path)]) == 0
    capsys.readouterr()
    cat = load_csv(tmp_path / "catalog.csv")
    assert 0 < len(cat) <= 7  # the Orion-belt rows, not Barnard's star
    assert 4472832130942575872 not in set(cat.ids.tolist())
    rep = json.loads((tmp_path / "catalog_report.json").read_text())
    assert rep["source"] == "gaia-export"
    assert rep["source_path"] == str(EXPORT)


def test_bad_requests_exit_2_or_are_refused(tmp_path, capsys):
    assert (
        main(
            [
                "catalog",
                "--cone",
                "0",
                "0",
                "1",
                "--source",
                "hipparcos",
                "--export",
                str(EXPORT),
                "-o",
                str(tmp_path),
            ]
        )
        == 2
    )
    assert "gaia-export" in capsys.readouterr().err
    assert main(["catalog", "--cone", "0", "95", "1", "-o", str(tmp_path)]) == 2
    assert "Dec" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["catalog", "--cone", "0", "0", "1", "--scenario", "paper-acac", "-o", str(tmp_path)])
    with pytest.raises(InputError, match="exactly one region"):
        cut_catalog()
    assert main(["catalog", "--run", str(tmp_path / "nope"), "-o", str(tmp_path)]) == 2
    assert "not a run directory" in capsys.readouterr().err


HALF_CROSS_DEG = 0.6886952697472496  # paper-acac: half the CCD line's width over the focal length


def test_strip_and_cone_reports_are_pinned(acac_run, tmp_path):
    """The pointing, the region and the counts of a scenario strip, a run strip and a cone (golden)."""
    res = cut_catalog_to_file(tmp_path / "scan", scenario="paper-acac")
    rep = json.loads((tmp_path / "scan" / "catalog_report.json").read_text())
    assert rep["pointing"] == {
        "from": "scenario",
        "scenario": "builtin:paper-acac",
        "samples": 1001,
        "step_s": 1.0,
        "max_gap_s": 5.0,
        "segments_s": [[0.0, 1000.0]],
        "half_width_cross_deg": pytest.approx(HALF_CROSS_DEG, rel=1e-12),
        "half_width_along_deg": 0.65,
    }
    cat = rep["catalog"]
    assert (cat["n_selected"], cat["n_pm_unknown"], cat["mag_limit"], cat["margin_deg"]) == (
        360,
        267,
        10.0,
        0.5,
    )
    assert cat["region"] == {
        "kind": "strip",
        "samples": 1001,
        "segments": 1,
        "field": "rectangular",
        "half_width_deg": [pytest.approx(HALF_CROSS_DEG, rel=1e-12), 0.65],
    }
    assert res.catalog_path == str(tmp_path / "scan" / "catalog.csv")
    run = cut_catalog(run_dir=acac_run, margin_deg=0.3, field_along_deg=2.0)
    assert run.pointing == {
        "from": "run_dir",
        "run_dir": str(acac_run),
        "alignment": "nominal (instrument.toml)",
        "open_cover_only": True,
        "samples": 302,
        "step_s": 1.0,
        "max_gap_s": 5.0,
        "segments_s": [[0.0, 100.0], [450.0, 550.0], [900.0, 999.0]],
        "half_width_cross_deg": pytest.approx(HALF_CROSS_DEG, rel=1e-12),
        "half_width_along_deg": 1.0,
    }
    assert (run.cut.n_selected, run.cut.catalog.n_pm_unknown, run.cut.mag_limit) == (217, 165, 10.0)
    assert run.cut.margin_deg == pytest.approx(0.3, rel=1e-12)
    cone = cut_catalog(cone=(83.8, -5.4, 2.0), margin_deg=0.1)
    assert cone.pointing is None
    d = cone.cut.as_dict()
    assert d["region"] == {"kind": "cone", "ra_deg": 83.8, "dec_deg": -5.4, "radius_deg": 2.0}
    assert (d["n_selected"], d["n_pm_unknown"], d["mag_limit"]) == (261, 190, None)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"cone": (0, 0, 0), "step_s": 0}, "step_s must be a positive number of seconds, got 0"),
        ({"cone": (0, 0, 1), "step_s": 2, "max_gap_s": 1}, r"max_gap_s \(1\) must be at least step_s \(2\)"),
        ({"cone": (0, 0, 0), "source": "x"}, "catalog source must be one of gaia, hipparcos, gaia-export"),
        ({"cone": (0, 0, 0), "source": "hipparcos"}, r"cone radius must be in \(0, 180\] deg, got 0.0"),
        ({"scenario": "paper-acac", "margin_deg": 50}, r"margin_deg must be in \[0, 45\) deg, got 50.0"),
        (
            {"scenario": "paper-acac", "field_along_deg": 0},
            r"field_along_deg must be in \(0, 90\) deg, got 0.0",
        ),
        ({"run_dir": "RUN", "margin_deg": -1}, r"margin_deg must be in \[0, 45\) deg, got -1.0"),
        ({"run_dir": "RUN", "field_along_deg": 95}, r"field_along_deg must be in \(0, 90\) deg, got 95.0"),
    ],
)
def test_refusals_name_the_first_bad_argument(acac_run, kwargs, message):
    """The region and steps are checked first, then the source, then the cone or the strip's field."""
    kwargs = {"source": "hipparcos", **kwargs}
    if kwargs.get("run_dir") == "RUN":
        kwargs["run_dir"] = acac_run
    with pytest.raises(InputError, match=f"^{message}"):
        cut_catalog(**kwargs)
