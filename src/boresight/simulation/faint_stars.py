"""Synthetic faint stars beyond the bundled catalog's G = 10, for scenarios with a deeper telescope.

The bundled Gaia DR3 extract stops at G = 10. A telescope that detects fainter stars needs a sky
that continues; this module draws one, **clearly synthetic**: ids in a reserved range
(:data:`SYNTHETIC_ID_BASE` and up, above every Gaia DR3 ``source_id``), catalog name tagged
``+ synthetic``, no proper motion, no parallax. The simulator writes them into the run directory's
``catalog.csv`` together with the real stars, so that ``calibrate`` matches against exactly the sky
the simulator used. Real data uses a real catalog.

Star-count law
--------------
Cumulative counts per square degree brighter than m, all-sky mean, from the Tycho-2 + UCAC4 counts
tabulated by HNSKY ([HNSKY], Table 1: 9.28 deg⁻² to m = 10, 25.4 to 11, 71.7 to 12, 178 to 13, 417
to 14, 955 to 15, 2155 to 16), interpolated linearly in log N: a slope d log N / dm of 0.44 at
m = 10-12 falling to 0.36 at 15-16, the "0.4-ish" of Bahcall-Soneira-type models [BS1980].
The dependence on galactic latitude (and on extinction, and on the Galaxy's structure along the
line of sight) is taken from the real catalog: the local density ratio
``c = n_local(9 < G ≤ 10) / n_mean(9 < m ≤ 10)`` measured in the very region the synthetic stars
fill scales the law there, so the extension joins the real catalog continuously at G = 10 and is
denser towards the Galactic plane and thinner towards the poles in the measured proportion
(:func:`local_density_factor`; :func:`galactic_latitude` reports where the region lies).
Assumption (stated, not measured): the ratio measured at G = 9-10 holds to the faint limit; the
true plane-to-pole contrast grows slowly towards fainter magnitudes, so the extension is slightly
too thin in the plane and too rich at high latitude beyond G ≈ 13.

References
----------
[HNSKY] H. Nijland, "Counting stars and an empirical formula for estimating the number of stars in
an area", http://hnsky.com/star_count.htm (Tycho-2 + UCAC4 counts, Table 1).
[BS1980] J. N. Bahcall, R. M. Soneira, "The universe at faint magnitudes. I. Models for the Galaxy
and the predicted star counts", ApJS 44, 73-110 (1980).
"""

import numpy as np

from .._checks import as_float64
from ..errors import InputError
from ..sky.catalog import Catalog

__all__ = [
    "COUNTS_MAG",
    "COUNTS_PER_DEG2",
    "SYNTHETIC_ID_BASE",
    "cumulative_counts_per_deg2",
    "galactic_latitude",
    "is_synthetic",
    "local_density_factor",
    "synthetic_faint_stars",
]

SYNTHETIC_ID_BASE = 9_000_000_000_000_000_000
"""First id of the synthetic stars (Gaia DR3 source_ids are below 7e18; int64 holds up to 9.22e18)."""

COUNTS_MAG = np.arange(6.0, 17.0)
"""Magnitudes of the tabulated cumulative counts ([HNSKY] Table 1)."""
COUNTS_PER_DEG2 = np.array(
    [
        0.129105762,
        0.400043633,
        1.177102271,
        3.378542167,
        9.282355223,
        25.40624924,
        71.65420697,
        178.0897147,
        417.2815553,
        954.7861974,
        2154.900589,
    ]
)
"""All-sky mean number of stars per deg² brighter than each of :data:`COUNTS_MAG` ([HNSKY])."""

_DEG2_PER_SR = (180.0 / np.pi) ** 2


def cumulative_counts_per_deg2(mag):
    """All-sky mean star density [deg⁻²] brighter than ``mag`` (log-linear in the table, 6 ≤ m ≤ 16)."""
    m = as_float64(mag, "mag")
    if np.any((m < COUNTS_MAG[0]) | (m > COUNTS_MAG[-1])):
        raise InputError(
            f"star-count law tabulated for {COUNTS_MAG[0]:g} <= m <= {COUNTS_MAG[-1]:g}, got {mag}"
        )
    return 10.0 ** np.interp(m, COUNTS_MAG, np.log10(COUNTS_PER_DEG2))


def _inverse_counts(n_per_deg2):
    return np.interp(np.log10(n_per_deg2), np.log10(COUNTS_PER_DEG2), COUNTS_MAG)


def galactic_latitude(u_I):
    """Galactic latitude [rad] of ICRS unit vectors, shape (...,) (erfa ``icrs2g``)."""
    import erfa

    u = as_float64(u_I, "u_I", (3,))
    ra = np.arctan2(u[..., 1], u[..., 0])
    dec = np.arcsin(np.clip(u[..., 2] / np.linalg.norm(u, axis=-1), -1.0, 1.0))
    _, b = erfa.icrs2g(ra, dec)
    return b


def local_density_factor(n_real_9_10, area_deg2):
    """Local-to-mean density ratio ``c`` from the real stars with 9 < G ≤ 10 in a region of ``area_deg2``.

    The mean density in that magnitude bin is 5.90 deg⁻² ([HNSKY]). With no real star in the region
    (a tiny region, or a catalog hole) ``c`` is taken as 1/2 of a star over the region's expectation,
    never zero, so the law still gives a sky.
    """
    if not area_deg2 > 0:
        raise InputError(f"local_density_factor: area_deg2 must be > 0, got {area_deg2}")
    mean = float(cumulative_counts_per_deg2(10.0) - cumulative_counts_per_deg2(9.0))
    return max(float(n_real_9_10), 0.5) / (mean * area_deg2)


def is_synthetic(ids):
    """True where a catalog id lies in the synthetic range (integer ids ≥ :data:`SYNTHETIC_ID_BASE`)."""
    ids = np.asarray(ids)
    if ids.dtype.kind not in "iu":
        return np.zeros(ids.shape, dtype=bool)
    return ids >= SYNTHETIC_ID_BASE


def synthetic_faint_stars(
    rng,
    sample_direction,
    area_sr,
    density_factor,
    *,
    mag_min=10.0,
    mag_max=12.0,
    epoch_jyear=2016.0,
    mag_band="Gaia G",
    first_id=SYNTHETIC_ID_BASE,
):
    """Draw synthetic stars with mag_min < m ≤ mag_max following the star-count law in a region.

    Parameters
    ----------
    rng : numpy.random.Generator
        Seeded generator: one Poisson draw for the count, then uniforms for magnitudes, then the
        positions from ``sample_direction``.
    sample_direction : callable
        ``(rng, n) -> u_I (n, 3)``: n directions uniform over the region (by area).
    area_sr : float
        Area of the region [sr].
    density_factor : float
        Local-to-mean density ratio (:func:`local_density_factor`).
    mag_min, mag_max : float
        Magnitude range (10 ≤ mag_min < mag_max ≤ 16).
    epoch_jyear, mag_band : float, str
        Catalog epoch and band (those of the real catalog they extend).
    first_id : int
        Id of the first synthetic star.

    Returns
    -------
    Catalog
        The synthetic stars (``name`` ends in ``synthetic``), proper motion and parallax unknown.
    expected : float
        The expected number (the Poisson mean) for the record.
    """
    if not mag_min < mag_max:
        raise InputError(f"synthetic_faint_stars: need mag_min < mag_max, got {mag_min}, {mag_max}")
    n_lo, n_hi = cumulative_counts_per_deg2([mag_min, mag_max])
    expected = float(density_factor * (n_hi - n_lo) * area_sr * _DEG2_PER_SR)
    n = int(rng.poisson(expected))
    # magnitudes by inverting the cumulative law between the limits
    x = rng.uniform(size=n)
    mag = _inverse_counts(n_lo + x * (n_hi - n_lo))
    u = np.asarray(sample_direction(rng, n), dtype=np.float64).reshape(n, 3)
    nan = np.full(n, np.nan)
    cat = Catalog(
        u_I=u,
        mag=mag,
        pm_ra_cosdec_mas_yr=nan,
        pm_dec_mas_yr=nan,
        parallax_mas=nan,
        ids=np.arange(n, dtype=np.int64) + np.int64(first_id),
        epoch_jyear=epoch_jyear,
        mag_band=mag_band,
        name="synthetic",
        pm_reason="synthetic stars have no proper motion",
    )
    return cat, expected
