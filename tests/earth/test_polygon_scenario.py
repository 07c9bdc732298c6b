"""The [polygon] scenario section and the built-in paper-earth-polygon scenario."""

import numpy as np
import pytest

from boresight.errors import ParseError
from boresight.simulation.polygon_scenario import load_earth_scenario, parse_earth_scenario


def test_builtin_loads():
    sc, poly = load_earth_scenario("paper-earth-polygon")
    assert sc.scenario.name == "paper-earth-polygon"
    assert poly.duration_s == 20.0
    assert np.isclose(np.linalg.norm(poly.warm_shift_arcsec), 5.0, atol=0.05)


def test_unknown_and_unitless_keys_refused():
    with pytest.raises(ParseError, match=r"polygon\.duration"):
        parse_earth_scenario("[polygon]\nduration = 20.0\n")
    with pytest.raises(ParseError, match="together"):
        parse_earth_scenario("[polygon]\nstart_lat_deg = 10.0\n")
