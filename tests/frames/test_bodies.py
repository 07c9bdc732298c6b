"""Sun, Moon and Earth-limb geometry from the spacecraft, against astropy (downloads disabled).

astropy's built-in ephemeris also rests on ERFA (epv00 for the Earth, moon98 for the Moon), so these
comparisons check our wiring (time scales, units, frames, parallax, what is left out) rather than
the ephemerides: the Sun agrees to mas once the aberration we deliberately leave out is applied,
the Moon to mas once its 1.3 s light time is applied.
"""

import erfa
import numpy as np
import pytest

from boresight.constants import ARCSEC, DEG, MAS, SPEED_OF_LIGHT_M_S, WGS84_A_M
from boresight.errors import InputError
from boresight.frames import bodies
from boresight.frames.time import Epoch

EPOCH = Epoch.from_iso("2021-06-01T00:00:00Z")
T_S = np.linspace(0.0, 365.0 * 86400.0, 25)


def _sep(a, b):
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


@pytest.fixture(scope="module")
def astropy_times():
    from astropy.utils import iers

    iers.conf.auto_download = False
    from astropy.time import Time

    return Time(*EPOCH.jd(T_S, "UTC"), format="jd", scale="utc")


def test_sun_against_astropy_get_sun(astropy_times):
    import astropy.units as u
    from astropy.coordinates import get_sun

    theirs = _unit(get_sun(astropy_times).cartesian.xyz.to_value(u.m).T)
    ours = bodies.sun_direction_I(EPOCH, T_S)
    # geometric vs apparent: the annual aberration (≤ 20.6") is the whole difference
    assert np.all(_sep(ours, theirs) < 21.0 * ARCSEC)
    assert np.all(_sep(ours, theirs) > 20.0 * ARCSEC)
    pvh, pvb = erfa.epv00(*EPOCH.jd(T_S, "TDB"))
    beta = pvb["v"] * erfa.DAU / 86400.0 / SPEED_OF_LIGHT_M_S
    apparent = erfa.ab(ours, beta, np.linalg.norm(pvh["p"], axis=-1), np.sqrt(1 - np.sum(beta**2, -1)))
    # left: light time (Sun's barycentric motion over 8.3 min, ≤ ~10 mas)
    assert np.max(_sep(apparent, theirs)) < 10 * MAS


def test_moon_against_astropy_get_body(astropy_times):
    import astropy.units as u
    from astropy.coordinates import get_body

    theirs = _unit(get_body("moon", astropy_times).cartesian.xyz.to_value(u.m).T)
    ours = bodies.moon_direction_I(EPOCH, T_S)
    # light time 1.3 s × Moon's apparent motion ≤ 0.6"/s: below ~1"
    assert np.max(_sep(ours, theirs)) < 1.0 * ARCSEC
    lt = np.linalg.norm(bodies.moon_position_I(EPOCH, T_S), axis=-1) / SPEED_OF_LIGHT_M_S
    retarded = _unit(bodies.moon_position_I(EPOCH, T_S - lt))
    assert np.max(_sep(retarded, theirs)) < 10 * MAS


def test_moon_distance_and_parallax():
    d = np.linalg.norm(bodies.moon_position_I(EPOCH, T_S), axis=-1)
    assert np.all((d > 356_000e3) & (d < 407_000e3))
    # a spacecraft 7000 km from the centre, perpendicular to the Moon direction: parallax ≈ r/d
    m = bodies.moon_position_I(EPOCH, 0.0)
    perp = _unit(np.cross(m, [0.0, 0.0, 1.0])) * 7.0e6
    shift = _sep(bodies.moon_direction_I(EPOCH, 0.0, perp), _unit(m))
    assert shift == pytest.approx(np.arctan(7.0e6 / np.linalg.norm(m)), rel=1e-9)
    assert shift > 0.9 * DEG
    # Sun parallax from LEO is tiny
    sun_shift = _sep(bodies.sun_direction_I(EPOCH, 0.0, perp), bodies.sun_direction_I(EPOCH, 0.0))
    assert sun_shift < 10 * ARCSEC


def test_sun_distance_is_one_au():
    d = np.linalg.norm(bodies.sun_position_I(EPOCH, T_S), axis=-1) / erfa.DAU
    assert np.all((d > 0.983) & (d < 1.0168))


def test_earth_direction_and_limb():
    r = np.array([[WGS84_A_M + 500e3, 0.0, 0.0], [0.0, 0.0, 2 * WGS84_A_M]])
    np.testing.assert_allclose(bodies.earth_direction_I(r), [[-1, 0, 0], [0, 0, -1]], atol=0)
    rho = bodies.earth_angular_radius(r)
    np.testing.assert_allclose(rho[1], np.pi / 6, rtol=1e-15)  # sin ρ = 1/2
    assert np.all(bodies.earth_angular_radius(r, margin_height=100e3) > rho)
    # a line of sight grazing the limb is at 0; straight down at −ρ; straight up at π − ρ
    up = bodies.angle_above_earth_limb([[1.0, 0, 0], [0, 0, -1.0]], r)
    np.testing.assert_allclose(up, [np.pi - rho[0], -rho[1]], atol=1e-15)
    graze = np.array([-np.cos(rho[0]), np.sin(rho[0]), 0.0])
    assert abs(bodies.angle_above_earth_limb(graze, r[0])) < 1e-15


def test_bad_inputs():
    with pytest.raises(InputError, match="inside the Earth"):
        bodies.earth_angular_radius([6.0e6, 0.0, 0.0])
    with pytest.raises(InputError, match="geocentre"):
        bodies.earth_direction_I([0.0, 0.0, 0.0])
    with pytest.raises(InputError, match="Epoch"):
        bodies.sun_direction_I(2459000.5)
    with pytest.raises(InputError, match="zero vector"):
        bodies.angle_above_earth_limb([0.0, 0.0, 0.0], [7e6, 0, 0])
    with pytest.raises(InputError, match="broadcast"):
        bodies.moon_direction_I(EPOCH, np.zeros(3), np.zeros((2, 3)))
