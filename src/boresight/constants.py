"""Units and physical constants, each with its source.

Inside the package every unsuffixed float is SI (rad, rad/s, s, m). Convert at the boundaries
with these factors: ``angle_rad = angle_arcsec * ARCSEC``, ``angle_arcsec = angle_rad / ARCSEC``.
"""

import math

__all__ = [
    "ARCMIN",
    "ARCSEC",
    "DEG",
    "MAS",
    "SPEED_OF_LIGHT_M_S",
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
