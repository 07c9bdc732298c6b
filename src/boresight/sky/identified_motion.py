"""The position error of an *identified* star of a catalog used without proper motion.

Why the plain second moment is wrong for the calibration
---------------------------------------------------------
:func:`~boresight.sky.true_motion.position_uncertainty` gives the RMS position error of a star of
magnitude m after Δt years: the second moment of the Hipparcos 2 motion distribution of its bin.
That distribution is heavy-tailed: for Hp = 7-9 and Δt = 10 yr, the 0.3-0.8 % of stars displaced by
more than 5" carry 55-60 % of the second moment. Those stars never reach the alignment: the star
identification's χ² gate (:mod:`boresight.calibration.star_id`) refuses a transit whose residual is
far outside its prediction covariance. The stars that are used are a sample *conditioned on passing
the gate*, and their position error has a much smaller second moment (measured on the reference
scenario: the catalog share of the roll variance was 0.35 of what the RMS σ predicted, and the
positions-only χ²/dof 0.42).

Model
-----
A star whose true position is displaced by ``d`` (2-D, isotropic direction) from the catalog's is
accepted when ``χ² = (d + n)ᵀ S⁻¹ (d + n) ≤ g`` with ``n ~ N(0, S)`` the rest of the residual (the
gate's own prediction covariance, which holds no catalog term) and ``g`` the gate. With ``S``
replaced by ``s² I`` (``s² = tr S / 2``; the gates of a TDI telescope are near-isotropic), the
acceptance probability is the non-central χ² distribution function

    a(|d|) = P(χ²₂(λ = |d|²/s²) ≤ g)                                                           (G1)

and the per-axis error variance of an accepted star of bin b is

    σ²(b, Δt, s) = E_b[ |d|²/2 · a(|d|) ] / E_b[ a(|d|) ],   |d|² = |μ|² Δt² + ⅔ ϖ²              (G2)

the expectation taken over the Hipparcos 2 stars of the bin (the distribution the simulated sky
draws from, :mod:`boresight.sky.true_motion`; ``⅔ ϖ²`` is the mean square parallax displacement
seen from 1 au, as there). Without a gate (``g → ∞``) Eq. (G2) is the RMS of
``position_uncertainty``. Eq. (G2) is the variance of the accepted stars' errors, still
heavy-tailed: it makes the Gaussian error model of the alignment honest in the mean (NEES, χ²),
not its tails.

For speed, each bin's ``|d|`` is histogrammed in 256 log-spaced classes and Eq. (G2) is evaluated on
a log-spaced grid of ``s`` and interpolated in ``log s`` (the histogram and grid change σ by < 1 %,
a test compares with the exact sum).
"""

import functools

import numpy as np

from .._checks import as_float64
from ..constants import ARCSEC, MAS
from ..errors import InputError
from .true_motion import MOTION_BINS, motion_bin_index

__all__ = ["identified_position_uncertainty", "identified_variance_exact"]

_D_EDGES_ARCSEC = np.geomspace(1e-4, 1e4, 257)
_S_GRID_ARCSEC = np.geomspace(1e-3, 1e3, 121)


def _members(hip):
    """Per Hp bin: (|μ| [mas/yr], ϖ [mas]) of the Hipparcos stars with a known motion."""
    mu = np.hypot(hip.pm_ra_cosdec_mas_yr, hip.pm_dec_mas_yr)
    px = np.where(hip.parallax_known, hip.parallax_mas, 0.0)
    px = np.where(np.isfinite(px), px, 0.0)
    b = motion_bin_index(hip.mag, "Hp")
    ok = np.isfinite(mu)
    return tuple((mu[(b == k) & ok], px[(b == k) & ok]) for k in range(len(MOTION_BINS) - 1))


def _displacement_arcsec(mu, px, dt):
    return np.sqrt((mu * dt) ** 2 + (2.0 / 3.0) * px**2) * (MAS / ARCSEC)


def identified_variance_exact(d_arcsec, s_arcsec, gate_chi2):
    """Eq. (G2) over a sample of displacements ``d`` ["] (1-D), for gate σ ``s`` ["]: per-axis σ² ["²]."""
    from scipy.special import chndtr

    d = np.asarray(d_arcsec, dtype=np.float64)
    a = chndtr(float(gate_chi2), 2.0, (d / float(s_arcsec)) ** 2)
    return float(np.sum(0.5 * d**2 * a) / np.sum(a))


@functools.lru_cache(maxsize=8)
def _variance_table(dt_years, gate_chi2):
    """(bins, len(_S_GRID)) per-axis σ² ["²] of Eq. (G2) from the histogrammed bins."""
    from scipy.special import chndtr

    from .loaders import load_hipparcos

    centres = np.sqrt(_D_EDGES_ARCSEC[1:] * _D_EDGES_ARCSEC[:-1])
    lam = (centres[None, :] / _S_GRID_ARCSEC[:, None]) ** 2  # (grid, classes)
    a = chndtr(gate_chi2, 2.0, lam)
    out = []
    for mu, px in _members(load_hipparcos()):
        d = _displacement_arcsec(mu, px, dt_years)
        # the mean square per class, so that the histogram keeps the second moment exactly
        k = np.clip(np.searchsorted(_D_EDGES_ARCSEC, d) - 1, 0, centres.size - 1)
        n = np.bincount(k, minlength=centres.size).astype(np.float64)
        d2 = np.bincount(k, weights=d**2, minlength=centres.size)
        out.append((a @ (0.5 * d2)) / np.maximum(a @ n, 1e-300))
    return np.array(out)


def identified_position_uncertainty(mag, dt_years, gate_sigma_arcsec, gate_chi2, band="Gaia G"):
    """Per-axis 1σ position error ["] of stars that passed the identification gate, Eq. (G2).

    Parameters
    ----------
    mag : array_like, shape (K,)
        Catalog magnitudes in ``band``.
    dt_years : float
        Observation epoch minus catalog epoch [Julian years] (sign irrelevant).
    gate_sigma_arcsec : array_like, shape (K,)
        Per star, ``s = sqrt(tr S / 2)`` of the gate's prediction covariance S ["].
    gate_chi2 : float
        The gate (χ² with 2 dof), e.g. ``StarIdConfig.gate_chi2``; ``inf``: no gate (the RMS).
    band : str
        ``"Gaia G"`` or ``"Hp"``.

    Returns
    -------
    ndarray, shape (K,)
    """
    from .true_motion import position_uncertainty

    mag = as_float64(mag, "mag")
    s = np.broadcast_to(as_float64(gate_sigma_arcsec, "gate_sigma_arcsec"), mag.shape)
    dt = abs(float(dt_years))
    g = float(gate_chi2)
    if not g > 0:
        raise InputError(f"gate_chi2 must be > 0, got {g}")
    if not np.isfinite(g):
        return position_uncertainty(mag, dt, band)
    if np.any(~(s > 0)) or np.any(~np.isfinite(s)):
        raise InputError("gate_sigma_arcsec must be finite and > 0 for every star")
    table = _variance_table(round(dt, 6), g)
    b = motion_bin_index(mag, band)
    x = np.log(np.clip(s, _S_GRID_ARCSEC[0], _S_GRID_ARCSEC[-1]))
    xg = np.log(_S_GRID_ARCSEC)
    var = np.array([np.interp(xi, xg, table[bi]) for xi, bi in zip(x.ravel(), b.ravel(), strict=True)])
    return np.sqrt(var).reshape(mag.shape)
