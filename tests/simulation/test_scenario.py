"""Scenario TOML: the built-in reference loads with paper-acac.toml's numbers; every error class is clear."""

import pytest

from boresight.errors import ParseError
from boresight.simulation.scenario import Scenario, load_scenario, parse_scenario


def test_paper_acac_has_the_design_table():
    sc = load_scenario("paper-acac")
    assert sc.source == "builtin:paper-acac"
    assert sc.scenario.epoch_utc == "2026-03-20T00:00:00Z"
    assert sc.orbit.altitude_m == 475e3
    assert sc.orbit.inclination_deg is None
    assert (sc.scan.rate_deg_s, sc.scan.duration_s, sc.scan.axis) == (0.015, 1000.0, "b2")
    assert sc.cover.open_s == ((0.0, 100.0), (450.0, 550.0), (900.0, 1000.0))
    t = sc.telescope
    assert (t.focal_length_m, t.pixel_pitch_um, t.tdi_stages, t.mag_limit) == (4.0, 9.0, 128, 9.5)
    assert sc.noise.centroid_sigma_arcsec == 0.3
    st = sc.star_trackers
    assert (st.n_heads, st.cone_half_angle_deg, st.cone_axis, st.rate_hz) == (4, 60.0, "-b1", 8.0)
    assert (sc.noise.tracker_sigma_cross_arcsec, sc.noise.tracker_sigma_roll_arcsec) == (2.0, 20.0)
    assert sc.truth.ccd_roll_arcsec == 60.0
    assert sc.truth.tracker_mount_sigma_arcsec == 30.0
    assert sc.reference_time_s == 500.0
    assert "[scan]" in sc.text


def test_defaults_are_the_reference_scenario():
    """Except the realistic-world keys: off by default (the files of a scenario without them do not
    change), on in the reference (docs/simulated_world.md)."""
    import dataclasses

    from boresight.simulation.scenario_schema import REFERENCE_WORLD_KEYS

    sc = parse_scenario("")
    ref = load_scenario("paper-acac")
    off = {}
    for path in REFERENCE_WORLD_KEYS:
        section, key = path.split(".")
        assert getattr(getattr(ref, section), key) != getattr(getattr(sc, section), key), path
        off.setdefault(section, {})[key] = getattr(getattr(sc, section), key)
    ref = dataclasses.replace(ref, **{s: dataclasses.replace(getattr(ref, s), **kv) for s, kv in off.items()})
    for section in (
        "orbit",
        "scan",
        "cover",
        "telescope",
        "star_trackers",
        "noise",
        "truth",
        "catalog",
        "faults",
    ):
        assert getattr(sc, section) == getattr(ref, section), section
    assert isinstance(sc, Scenario)


def _err(text):
    with pytest.raises(ParseError) as info:
        parse_scenario(text, source="bad.toml")
    return info.value


def test_missing_unit_says_which_key_was_meant():
    e = _err("[scan]\nrate_deg_s = 0.015\nduration = 1000\n")
    assert "did you mean duration_s?" in str(e)
    assert e.field == "scan.duration"
    assert e.line == 3
    assert e.path == "bad.toml"


def test_wrong_unit_suggests_the_right_one():
    e = _err("[telescope]\nfocal_length_mm = 4000.0\n")
    assert "focal_length_m" in str(e)


def test_unknown_key_suggests_closest():
    e = _err("[star_trackers]\nnheads = 4\n")
    assert "unknown key 'nheads'" in str(e)
    assert "n_heads" in str(e)


def test_unknown_section():
    e = _err("[telescop]\nfocal_length_m = 4.0\n")
    assert "telescope" in str(e)
    assert e.line == 1


def test_wrong_type():
    e = _err('[scan]\nduration_s = "1000"\n')
    assert "expected a number" in str(e)
    assert e.field == "scan.duration_s"
    e = _err("[star_trackers]\nn_heads = 4.5\n")
    assert "expected an integer" in str(e)
    e = _err("[orbit]\nj2 = 1\n")
    assert "true or false" in str(e)


def test_out_of_range_names_the_allowed_interval():
    e = _err("[scan]\nduration_s = -5.0\n")
    assert "out of range" in str(e)
    assert "(0, 86400]" in str(e)
    e = _err("[noise]\ncentroid_sigma_arcsec = -0.3\n")
    assert "[0, 3600]" in str(e)


def test_bad_choice():
    e = _err('[noise]\ntracker_slow_error = "gauss_markov"\n')
    assert "did you mean 'gauss-markov'" in str(e)


def test_wrong_length():
    e = _err("[truth]\ntelescope_misalignment_arcsec = [1.0, 2.0]\n")
    assert "expected 3 values" in str(e)


def test_toml_syntax_error_has_line():
    e = _err("[scan]\nduration_s = = 3\n")
    assert "not valid TOML" in str(e)
    assert e.line == 2


def test_cross_checks():
    e = _err("[scan]\nduration_s = 120.0\n")  # default cover reaches 1000 s
    assert "outside the scan" in str(e)
    assert e.field == "cover.open_s[1]"
    e = _err("[cover]\nopen_s = [[0.0, 100.0], [50.0, 200.0]]\n")
    assert "must not overlap" in str(e)
    e = _err("[faults]\ntime_tag_offset_ms = [1.0, 2.0]\n")
    assert "one per head" in str(e)
    e = _err("[[faults.dropout]]\nhead = 7\nstart_s = 1.0\nstop_s = 2.0\n")
    assert "head must be 0..3" in str(e)
    e = _err("[scan]\nq_BI0 = [1.0, 1.0, 0.0, 0.0]\n")
    assert "unit quaternion" in str(e)


def test_array_of_tables_and_nested_tables():
    sc = parse_scenario(
        '[[scan.residual.sinusoid]]\naxis = "b3"\namplitude_arcsec = 3.0\nperiod_s = 50.0\n'
        '[[faults.gap]]\nstream = "all"\nstart_s = 10.0\nstop_s = 20.0\n'
    )
    assert sc.scan.residual.sinusoid[0].axis == "b3"
    assert sc.faults.gap[0].stream == "all"
    e = _err('[[scan.residual.sinusoid]]\naxis = "b4"\n')
    assert e.field == "scan.residual.sinusoid[0].axis"


def test_missing_file(tmp_path):
    with pytest.raises(ParseError, match="cannot read scenario"):
        load_scenario(tmp_path / "none.toml")
    p = tmp_path / "s.toml"
    p.write_text("[scan]\nduration = 5\n", encoding="utf-8")
    with pytest.raises(ParseError, match=r"s\.toml:2: field scan\.duration"):
        load_scenario(p)
