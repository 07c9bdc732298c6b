"""A scenario key the simulator would not use with the other keys as written is refused, naming the
key, why, and the closest key that is used; every bundled scenario and every study still loads."""

import glob
import pathlib

import pytest

from boresight.errors import ParseError
from boresight.simulation.scenario import BUILTIN_SCENARIOS, load_scenario, parse_scenario
from boresight.simulation.scenario_checks import CONDITIONAL_KEYS

STUDIES = sorted(glob.glob(str(pathlib.Path(__file__).parents[2] / "studies" / "*.toml")))


def _err(text):
    with pytest.raises(ParseError) as e:
        parse_scenario(text, source="s.toml")
    return e.value


@pytest.mark.parametrize(
    ("text", "key", "hint"),
    [
        ("[noise]\ntracker_slow_tau_s = 100.0\n", "noise.tracker_slow_tau_s", None),
        (
            '[noise]\ntracker_slow_error = "gauss-markov"\ntracker_slow_period_s = 600.0\n',
            "noise.tracker_slow_period_s",
            "noise.tracker_slow_tau_s",
        ),
        ("[noise]\ntracker_slow_sigma_arcsec = 2.0\n", "noise.tracker_slow_sigma_arcsec", None),
        ("[noise]\ntracker_thermal_period_s = 5000.0\n", "noise.tracker_thermal_period_s", None),
        ("[noise]\ntracker_fov_correlation_deg = 5.0\n", "noise.tracker_fov_correlation_deg", None),
        ('[catalog]\npath = "stars.csv"\n', "catalog.path", None),
        ("[catalog]\nfaint_mag_limit = 13.0\n", "catalog.faint_mag_limit", "catalog.mag_limit"),
        ("[catalog]\ncrossmatch_radius_arcsec = 2.0\n", "catalog.crossmatch_radius_arcsec", None),
        ("[orbit]\nraan_deg = 10.0\nltan_h = 6.0\n", "orbit.ltan_h", None),
        ("[scan]\nq_BI0 = [1.0, 0.0, 0.0, 0.0]\nroll_deg = 5.0\n", "scan.roll_deg", None),
        ('[polygon]\npoints_csv = "p.csv"\nn_points = 10\n', "polygon.n_points", None),
        (
            "[polygon]\nstart_lat_deg = 10.0\nstart_lon_deg = 20.0\nazimuth_deg = 0.0\ncross_track_m = 5.0\n",
            "polygon.cross_track_m",
            None,
        ),
    ],
)
def test_a_key_without_effect_is_refused(text, key, hint):
    e = _err(text)
    msg = str(e)
    assert e.field == key
    assert f"key {key} is not used by the simulator" in msg
    assert e.line is not None
    if hint is not None:
        assert f"did you mean {hint}?" in msg


@pytest.mark.parametrize(
    "text",
    [
        '[noise]\ntracker_slow_error = "gauss-markov"\ntracker_slow_tau_s = 100.0\n'
        "tracker_slow_sigma_arcsec = 2.0\n",
        '[noise]\ntracker_slow_error = "periodic"\ntracker_slow_period_s = 600.0\n',
        "[noise]\ntracker_thermal_amplitude_arcsec = 1.0\ntracker_thermal_period_s = 5000.0\n",
        '[catalog]\nsource = "csv"\npath = "stars.csv"\n',
        "[orbit]\nltan_h = 6.0\n",
        "[scan]\nroll_deg = 5.0\n",
    ],
)
def test_the_same_keys_where_they_are_used_are_accepted(text):
    parse_scenario(text)


def test_every_conditional_key_is_a_schema_key():
    import dataclasses

    from boresight.simulation.scenario import Scenario

    tables = {
        f.name: f.metadata["cls"] for f in dataclasses.fields(Scenario) if f.metadata.get("kind") == "table"
    }
    for table, key, _, _ in CONDITIONAL_KEYS:
        assert key in {f.name for f in dataclasses.fields(tables[table])}, (table, key)


@pytest.mark.parametrize("name", BUILTIN_SCENARIOS)
def test_every_bundled_scenario_loads(name):
    load_scenario(name)


@pytest.mark.parametrize("path", STUDIES, ids=[pathlib.Path(p).name for p in STUDIES])
def test_every_point_of_every_study_loads(path):
    """As the study worker builds it: the base scenario with the study's dotted keys set."""
    from boresight.studies.spec import load_study
    from boresight.studies.worker import _scenario_and_config

    spec = load_study(path)
    for k in range(len(spec.points())):
        _scenario_and_config(spec.task(k, 0))


@pytest.mark.parametrize("name", BUILTIN_SCENARIOS)
def test_the_bundled_scenarios_without_the_reference_world_load(name):
    from boresight.simulation.scenario_schema import without_reference_world

    sc = parse_scenario(without_reference_world(load_scenario(name).text))
    assert sc.noise.tracker_fov_error_arcsec == 0.0
    assert sc.catalog.true_motion == "none"


def test_a_study_that_switches_a_term_off_keeps_the_bases_keys():
    """A study parameter that turns the field-of-view error off leaves the base's correlation length
    without effect: no error (the study wrote the switch, not the key); a key the study itself
    sets without effect is still refused."""
    from boresight.studies.spec import parse_study
    from boresight.studies.worker import _scenario_and_config

    head = (
        '[study]\nname = "t"\nseed = 1\nruns_per_point = 1\nmodel = "pipeline"\n'
        '[base]\nscenario = "paper-acac"\n'
    )
    spec = parse_study(head + '[[axis]]\n"noise.tracker_fov_error_arcsec" = [0.0, 1.0]\n')
    for k in range(2):
        _scenario_and_config(spec.task(k, 0))
    spec = parse_study(head + '[set]\n"noise.tracker_slow_tau_s" = 100.0\n')
    with pytest.raises(ParseError, match=r"noise\.tracker_slow_tau_s is not used by the simulator"):
        _scenario_and_config(spec.task(0, 0))
