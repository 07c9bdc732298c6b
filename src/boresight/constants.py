"""Units and physical constants, each with its source.

Inside the package every unsuffixed float is SI (rad, rad/s, s, m). Convert at the boundaries
with these factors: ``angle_rad = angle_arcsec * ARCSEC``, ``angle_arcsec = angle_rad / ARCSEC``.
"""

import math

__all__ = [
    "ARCMIN",
    "ARCSEC",
    "DEG",
    "EARTH_ROTATION_RATE_RAD_S",
    "MAS",
    "SPEED_OF_LIGHT_M_S",
    "WGS84_A_M",
    "WGS84_F",
]

DEG = math.pi / 180.0
"""One degree in radians."""

ARCMIN = DEG / 60.0
"""One arcminute in radians."""

ARCSEC = DEG / 3600.0
"""One arcsecond in radians (4.848e-6 rad)."""

MAS = ARCSEC / 1000.0
"""One milliarcsecond in radians."""

SPEED_OF_LIGHT_M_S = 299_792_458.0
"""Speed of light in vacuum, m/s (exact by the SI definition of the metre, BIPM 2019)."""

WGS84_A_M = 6_378_137.0
"""WGS84 ellipsoid semi-major (equatorial) axis, m (NIMA TR8350.2, 3rd ed. 2000, Table 3.1;
the value ERFA's ``gd2gc(1, ...)`` uses)."""

WGS84_F = 1.0 / 298.257223563
"""WGS84 ellipsoid flattening (NIMA TR8350.2, 3rd ed. 2000, Table 3.1)."""

EARTH_ROTATION_RATE_RAD_S = 7.292115e-5
"""Nominal mean angular velocity of the Earth, rad/s (WGS84, NIMA TR8350.2 Table 3.1; IERS
Conventions 2010 Table 1.1). ``boresight.frames.earth`` uses the Earth-rotation-angle rate
2π·1.00273781191135448/86400 = 7.2921150e-5 rad/s (IERS Conventions 2010 Eq. 5.15) instead."""
