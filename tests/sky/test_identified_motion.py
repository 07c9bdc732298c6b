"""The position error of identified stars, Eq. (G2) of boresight.sky.identified_motion.

The oracle is a direct simulation of the identification gate, written here from its definition: true
displacements drawn from the Hipparcos stars of the bin with a uniform position angle and a random
Earth direction for the parallax, a Gaussian rest of the residual, the χ² gate applied; the accepted
stars' per-axis sample variance. It shares nothing with the module but the Hipparcos file.
"""

import numpy as np
import pytest

from boresight.constants import ARCSEC, MAS
from boresight.errors import InputError
from boresight.sky import identified_position_uncertainty, load_hipparcos, position_uncertainty
from boresight.sky.true_motion import HP_MINUS_G_MAG, MOTION_BINS

GATE = -2.0 * np.log1p(-0.9999)  # χ²(2) at the default gate probability: 18.42


@pytest.fixture(scope="module")
def hip():
    return load_hipparcos()


def _simulated_gate_sigma(hip, g_mag, dt, s_arcsec, gate, n, rng):
    """Per-axis σ ["] of the accepted displacements, by drawing stars and applying the gate."""
    hp = g_mag + HP_MINUS_G_MAG
    lo = max(b for b in MOTION_BINS if b <= hp)
    hi = min(b for b in MOTION_BINS if b > hp)
    mu_ra, mu_de = hip.pm_ra_cosdec_mas_yr, hip.pm_dec_mas_yr
    ok = (hip.mag >= lo) & (hip.mag < hi) & np.isfinite(mu_ra) & np.isfinite(mu_de)
    rows = rng.choice(np.flatnonzero(ok), size=n)
    mu = np.hypot(mu_ra[rows], mu_de[rows]) * MAS / ARCSEC  # "/yr
    px = np.where(hip.parallax_known[rows], hip.parallax_mas[rows], 0.0)
    px = np.where(np.isfinite(px), px, 0.0) * MAS / ARCSEC
    ang = rng.uniform(0, 2 * np.pi, n)
    d = (mu * dt)[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    # parallax: the tangential part of the Earth's direction (random, isotropic) times ϖ
    e = rng.normal(size=(n, 3))
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    d = d + px[:, None] * e[:, :2]
    r = d + rng.normal(scale=s_arcsec, size=(n, 2))
    accepted = np.sum(r**2, axis=1) / s_arcsec**2 <= gate
    return float(np.sqrt(np.mean(d[accepted] ** 2))), float(np.mean(~accepted))


@pytest.mark.parametrize(("g_mag", "s"), [(7.5, 0.4), (8.5, 1.0), (9.0, 0.25)])
def test_agrees_with_a_simulation_of_the_gate(hip, g_mag, s):
    rng = np.random.default_rng(20261218)
    sim, refused = _simulated_gate_sigma(hip, g_mag, 10.2, s, GATE, 400_000, rng)
    got = float(identified_position_uncertainty(g_mag, 10.2, s, GATE))
    # 400 000 draws: the sample σ of this heavy-tailed (but gated) variable is good to ~1 %
    assert got == pytest.approx(sim, rel=0.03)
    assert refused > 0.001  # the gate does refuse the fast stars here: the test is not the RMS case


def test_without_a_gate_it_is_the_rms(hip):
    mags = np.array([6.5, 8.0, 9.0])
    wide = identified_position_uncertainty(mags, 10.2, 1.0, 1e12)
    assert wide == pytest.approx(position_uncertainty(mags, 10.2), rel=2e-3)  # table rounding
    no_gate = identified_position_uncertainty(mags, 10.2, 1.0, np.inf)
    assert np.all(no_gate == position_uncertainty(mags, 10.2))


def test_gate_shrinks_the_error_and_a_wider_gate_admits_more(hip):
    s = np.array([0.2, 0.5, 1.0, 3.0])
    sig = identified_position_uncertainty(np.full(4, 8.0), 10.2, s, GATE)
    assert np.all(np.diff(sig) > 0)
    assert np.all(sig < position_uncertainty(8.0, 10.2))
    # at Δt = 0 only the parallax is left, far inside any gate
    assert identified_position_uncertainty(8.0, 0.0, 1.0, GATE) == pytest.approx(
        position_uncertainty(8.0, 0.0), rel=0.02
    )


def test_refuses_bad_gates():
    with pytest.raises(InputError, match="gate_chi2"):
        identified_position_uncertainty(8.0, 10.0, 1.0, 0.0)
    with pytest.raises(InputError, match="gate_sigma_arcsec"):
        identified_position_uncertainty([8.0, 9.0], 10.0, [1.0, np.nan], GATE)
