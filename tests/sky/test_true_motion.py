"""True star motion: the Hipparcos fit, the cross-match, the draws and the estimator's σ (sky.true_motion)."""

import dataclasses

import numpy as np
import pytest

from boresight.constants import ARCSEC, MAS
from boresight.errors import InputError
from boresight.sky import load_gaia, load_hipparcos, position_uncertainty
from boresight.sky.catalog import Catalog, unit_from_radec
from boresight.sky.true_motion import (
    HP_MINUS_G_MAG,
    MOTION_TABLE,
    SOURCE_CATALOG,
    SOURCE_DRAWN,
    SOURCE_HIPPARCOS,
    crossmatch_hipparcos,
    fit_motion_table,
    motion_at_jyear,
    motion_bin_index,
    propagate_to_jyear,
    sigma_pm_mas_yr,
    true_motion,
)


@pytest.fixture(scope="module")
def hip():
    return load_hipparcos()


def _catalog(u, mag, ids=None, epoch=2016.0, band="Gaia G", pm=None):
    n = len(mag)
    nan = np.full(n, np.nan)
    pma, pmd = (nan, nan) if pm is None else pm
    return Catalog(
        u_I=u,
        mag=np.asarray(mag, dtype=float),
        pm_ra_cosdec_mas_yr=pma,
        pm_dec_mas_yr=pmd,
        parallax_mas=nan,
        ids=np.arange(1, n + 1) if ids is None else np.asarray(ids),
        epoch_jyear=epoch,
        mag_band=band,
        name="test",
    )


def test_motion_table_is_the_fit_of_hip2(hip):
    fit = fit_motion_table(hip)
    assert len(fit) == len(MOTION_TABLE)
    for got, want in zip(fit, MOTION_TABLE, strict=True):
        for f in dataclasses.fields(want):
            assert getattr(got, f.name) == pytest.approx(getattr(want, f.name), abs=0.051), (want, f.name)


def test_hp_minus_g_is_the_median_of_the_gaia_crossmatch(hip):
    gaia = load_gaia()
    m = crossmatch_hipparcos(gaia, hip)
    assert np.unique(m.hip_rows).size == len(m)  # one-to-one
    assert 105_000 < len(m) < 112_000
    assert -np.median(m.dmag) == pytest.approx(HP_MINUS_G_MAG, abs=0.01)
    assert np.all(m.separation_arcsec <= 1.0 + 1e-9)
    # the 70 bright rows (id = -HIP) match by id
    neg = gaia.ids[m.catalog_rows] < 0
    assert neg.sum() == 70
    assert np.all(hip.ids[m.hip_rows[neg]] == -gaia.ids[m.catalog_rows[neg]])


def test_position_uncertainty_numbers_and_scaling():
    s = position_uncertainty([8.0, 9.0], 10.2)
    np.testing.assert_allclose(s, [0.7155, 0.8944], atol=1e-3)  # the numbers of docs/formats.md
    core = position_uncertainty([8.0, 9.0], 10.2, statistic="core")
    assert np.all((core > 0.1) & (core < 0.25))  # "~0.1-0.5 arcsec over 10 years"
    # σ² = σ_pm² Δt² + σ_ϖ²: the parallax floor at Δt = 0, the proper motion linear in Δt
    b = MOTION_TABLE[int(motion_bin_index(8.0))]
    assert position_uncertainty(8.0, 0.0) == pytest.approx(b.parallax_rms_mas / np.sqrt(3.0) * MAS / ARCSEC)
    s_pm = sigma_pm_mas_yr(8.0) * MAS / ARCSEC
    assert s_pm == pytest.approx(b.mu_rms_mas_yr / np.sqrt(2.0) * MAS / ARCSEC)
    big = position_uncertainty(8.0, 1000.0)
    assert big == pytest.approx(s_pm * 1000.0, rel=1e-4)
    assert position_uncertainty(8.0, -10.2) == position_uncertainty(8.0, 10.2)
    assert position_uncertainty(8.0 + HP_MINUS_G_MAG, 5.0, band="Hp") == position_uncertainty(8.0, 5.0)
    assert np.shape(position_uncertainty(np.full((2, 3), 8.0), 1.0)) == (2, 3)
    with pytest.raises(InputError, match="band"):
        position_uncertainty(8.0, 1.0, band="V")
    with pytest.raises(InputError, match="statistic"):
        position_uncertainty(8.0, 1.0, statistic="mean")
    with pytest.raises(InputError, match="non-finite"):
        position_uncertainty(np.nan, 1.0)


def test_crossmatch_by_position_magnitude_and_id(hip):
    rows = np.array([10, 20, 30, 40])
    u16 = propagate_to_jyear(hip.select(rows), 2016.0)
    g = hip.mag[rows] - HP_MINUS_G_MAG
    # a Hipparcos star seen at 0.5" (matched), one 3 mag too faint (refused), one 2" away (refused)
    off = np.array([0.0, 0.5, 0.0, 2.0]) * ARCSEC
    e = np.cross(u16, [0.0, 0.0, 1.0])
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    u = u16 + off[:, None] * e
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    mag = g + np.array([0.0, 0.0, 3.0, 0.0])
    extra_u = unit_from_radec(np.array([1.0]), np.array([0.3]))
    cat = _catalog(
        np.vstack([u, u16[:1], extra_u]),  # a second star on HIP row 10: it may match only once
        np.r_[mag, g[0] + 0.8, 8.0],
        ids=np.r_[1, 2, 3, 4, 5, -int(hip.ids[50])],
    )
    m = crossmatch_hipparcos(cat, hip)
    by_row = dict(zip(m.catalog_rows.tolist(), m.hip_rows.tolist(), strict=True))
    assert by_row[0] == 10
    assert by_row[1] == 20
    assert 2 not in by_row
    assert 3 not in by_row
    assert 4 not in by_row  # the worse of the two candidates for HIP row 10
    assert by_row[5] == 50  # negative id = -HIP
    assert m.separation_arcsec[list(m.catalog_rows).index(1)] == pytest.approx(0.5, abs=1e-3)


def test_crossmatch_with_no_pair_in_reach_matches_nothing(hip):
    """A radius so small that no position pair qualifies: only the id matches remain (no crash)."""
    rows = np.array([10, 20])
    u16 = propagate_to_jyear(hip.select(rows), 2016.0)
    e = np.cross(u16, [0.0, 0.0, 1.0])
    u = u16 + 0.5 * ARCSEC * e / np.linalg.norm(e, axis=1, keepdims=True)
    cat = _catalog(u / np.linalg.norm(u, axis=1, keepdims=True), hip.mag[rows] - HP_MINUS_G_MAG, ids=[1, 2])
    m = crossmatch_hipparcos(cat, hip, radius_arcsec=1e-6)
    assert m.catalog_rows.size == 0
    assert m.hip_rows.size == 0


def test_true_motion_hipparcos_values_draws_and_seeding(hip):
    rng = np.random.default_rng(1)
    n = 20000
    ra, dec = rng.uniform(0, 2 * np.pi, n), np.arcsin(rng.uniform(-1, 1, n))
    hip_rows = np.arange(100, 130)
    u = np.vstack([propagate_to_jyear(hip.select(hip_rows), 2016.0), unit_from_radec(ra, dec)])
    mag = np.r_[hip.mag[hip_rows] - HP_MINUS_G_MAG, np.full(n, 8.5 - HP_MINUS_G_MAG)]
    known = np.full(u.shape[0], np.nan)
    known[-1] = 5.0  # a star whose catalog motion is known keeps it
    cat = _catalog(u, mag, pm=(known, known))
    tm = true_motion(cat, hip, np.random.default_rng(7))
    assert tm.source[-1] == SOURCE_CATALOG
    assert tm.pm_ra_cosdec_mas_yr[-1] == 5.0
    k = len(hip_rows)
    assert np.all(tm.source[:k] == SOURCE_HIPPARCOS)
    pma16, pmd16, px16, rv16 = motion_at_jyear(hip, hip_rows, 2016.0)
    np.testing.assert_array_equal(tm.rv_km_s[:k], rv16)
    np.testing.assert_array_equal(tm.pm_ra_cosdec_mas_yr[:k], pma16)
    np.testing.assert_array_equal(tm.pm_dec_mas_yr[:k], pmd16)
    np.testing.assert_array_equal(tm.parallax_mas[:k], px16)
    np.testing.assert_allclose(tm.pm_ra_cosdec_mas_yr[:k], hip.pm_ra_cosdec_mas_yr[hip_rows], atol=0.5)
    np.testing.assert_array_equal(tm.hip_id[:k], hip.ids[hip_rows])
    drawn = tm.source == SOURCE_DRAWN
    assert drawn.sum() == n - 1
    b = MOTION_TABLE[5]  # Hp 8-9
    mu = np.hypot(tm.pm_ra_cosdec_mas_yr[drawn], tm.pm_dec_mas_yr[drawn])
    assert np.median(mu) == pytest.approx(b.mu_median_mas_yr, rel=0.05)
    assert np.quantile(mu, 0.95) == pytest.approx(b.mu_q95_mas_yr, rel=0.1)
    # isotropic position angle: mean motion ~ 0 against its spread
    assert abs(np.mean(tm.pm_ra_cosdec_mas_yr[drawn])) < 4 * b.mu_rms_mas_yr / np.sqrt(2 * n)
    # the drawn values are those of a Hipparcos star of the bin, |mu| and parallax together
    row = {int(h): i for i, h in enumerate(hip.ids)}
    j = np.array([row[int(h)] for h in tm.hip_id[drawn][:50]])
    np.testing.assert_allclose(mu[:50], np.hypot(hip.pm_ra_cosdec_mas_yr[j], hip.pm_dec_mas_yr[j]))
    assert np.all((hip.mag[j] >= 8.0) & (hip.mag[j] < 9.0))
    again = true_motion(cat, hip, np.random.default_rng(7))
    np.testing.assert_array_equal(again.pm_ra_cosdec_mas_yr, tm.pm_ra_cosdec_mas_yr)
    assert tm.fraction_hipparcos == pytest.approx(k / u.shape[0])
    with pytest.raises(InputError, match="Generator"):
        true_motion(cat, hip, 7)


def test_displacement_is_the_motion_times_the_interval():
    u = unit_from_radec(np.array([0.5, 2.0]), np.array([0.2, -1.0]))
    cat = _catalog(u, [8.0, 8.0])
    from boresight.sky.true_motion import HipparcosMatch, TrueMotion

    empty = HipparcosMatch(np.zeros(0, int), np.zeros(0, int), np.zeros(0), np.zeros(0))
    tm = TrueMotion(
        np.array([60.0, 0.0]), np.array([80.0, -30.0]), np.array([0.0, 0.0]),
        np.array([SOURCE_DRAWN] * 2, dtype=np.uint8), np.array([-1, -1]), empty,
    )  # fmt: skip
    d = tm.displacement_arcsec(cat, 2026.0)
    np.testing.assert_allclose(d, [1.0, 0.3], rtol=1e-6)
    moved = tm.apply(cat)
    assert moved.n_pm_unknown == 0
    assert moved.pm_reason == ""
    np.testing.assert_array_equal(moved.u_I, cat.u_I)


def test_motion_at_the_catalog_epoch_propagates_back_to_hipparcos(hip):
    """Barnard's star (HIP 87937, 10.4"/yr at 1.8 pc) moved to J2016.0 and back with the motion
    there returns to its Hipparcos position (to 1 µas)."""
    row = int(np.flatnonzero(hip.ids == 87937)[0])
    one = hip.select([row])
    u16 = propagate_to_jyear(one, 2016.0)
    pma, pmd, px, rv = motion_at_jyear(one, [0], 2016.0)
    assert abs(pmd[0] - one.pm_dec_mas_yr[0]) > 1e-3  # the components turn along the path
    back = Catalog(
        u_I=u16, mag=one.mag, pm_ra_cosdec_mas_yr=pma, pm_dec_mas_yr=pmd, parallax_mas=px,
        ids=one.ids, epoch_jyear=2016.0, mag_band="Hp", rv_km_s=rv,
    )  # fmt: skip
    u91 = propagate_to_jyear(back, 1991.25)
    assert np.linalg.norm(u91 - one.u_I) < 1e-3 * MAS
