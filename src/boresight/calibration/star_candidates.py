"""Candidate search and prediction covariance of star identification (step 1 and the gate of :mod:`.star_id`).

The wide search finds the catalog stars near each predicted direction on the catalog-epoch kd-tree
(one query for all transits; radius padded for aberration and proper motion) and makes the exact
cut on the apparent directions, with the observer state computed once per transit.
A (transit, star) pair's residual ``e`` lives in the tangent plane of ``u_V`` (``e_cross ∥ v2``,
``e_along ∥ v3``); its sensitivity to a rotation of V is ``J = P [c×]`` and its prediction covariance
``S = σ_c² I + J (C_VA P_att C_VAᵀ + P_δ) Jᵀ``, giving ``χ² = eᵀ S⁻¹ e`` (2 dof).
"""

import itertools

import numpy as np

from ..attitude import dcm_from_quat
from ..constants import ARCSEC
from ..sky.aberration import ObserverTimes
from ..sky.query import chord_from_angle

__all__ = []  # internal to :mod:`.star_id`


class _Pairs:
    """Candidate (transit, star) pairs in canonical order, with their nominal-V candidate directions."""

    def __init__(self, pi, pj, c_nom_V, mag_ok):
        self.pi, self.pj, self.c_nom_V, self.mag_ok = pi, pj, c_nom_V, mag_ok

    def take(self, sel):
        return _Pairs(self.pi[sel], self.pj[sel], self.c_nom_V[sel], self.mag_ok[sel])


def tangent_basis(u_V):
    """(e_cross ∥ v2, e_along = e_cross × u ∥ v3) at each u_V, shape (n, 2, 3)."""
    v2 = np.zeros_like(u_V)
    v2[:, 1] = 1.0
    e_c = v2 - np.sum(v2 * u_V, axis=1, keepdims=True) * u_V
    e_c /= np.linalg.norm(e_c, axis=1, keepdims=True)
    e_a = np.cross(e_c, u_V)
    return np.stack([e_c, e_a], axis=1)


def tangent_residuals(q_corr, c_nom_V, u_V, basis):
    """Residuals e (m, 2), candidate directions c (m, 3) and sensitivities J = P [c×] (m, 2, 3)."""
    c = c_nom_V @ dcm_from_quat(q_corr).T
    e = np.einsum("mkj,mj->mk", basis, u_V - c)
    cx = np.zeros((c.shape[0], 3, 3))
    cx[:, 0, 1], cx[:, 0, 2] = -c[:, 2], c[:, 1]
    cx[:, 1, 0], cx[:, 1, 2] = c[:, 2], -c[:, 0]
    cx[:, 2, 0], cx[:, 2, 1] = -c[:, 1], c[:, 0]
    return e, c, basis @ cx


def candidate_cov(J, sig_c, P_att_V, P_delta):
    """S = σ_c² I + J (P_att_V + P_δ) Jᵀ, shape (m, 2, 2)."""
    P = P_att_V + P_delta
    S = J @ P @ np.swapaxes(J, -1, -2)
    S[:, 0, 0] += sig_c**2
    S[:, 1, 1] += sig_c**2
    return S


def candidate_chi2(e, S):
    return np.einsum("mk,mk->m", e, np.linalg.solve(S, e[..., None])[..., 0])


# -------------------------------------------------------------------------------------- the search
def proper_motion_pad(catalog, epoch, t):
    """Largest proper-motion displacement [rad] between the catalog epoch and the observations."""
    known = catalog.pm_known
    if t.size == 0 or not np.any(known):
        return 0.0
    jd1, jd2 = epoch.jd(np.array([t.min(), t.max()]), "TDB")
    jy = 2000.0 + ((np.asarray(jd1) - 2451545.0) + np.asarray(jd2)) / 365.25
    dt_yr = float(np.max(np.abs(jy - catalog.epoch_jyear))) + 1.0  # +1 yr: margin
    pm = np.hypot(catalog.pm_ra_cosdec_mas_yr[known], catalog.pm_dec_mas_yr[known])
    return float(np.max(pm)) * 1e-3 * ARCSEC * dt_yr


class TransitObserver:
    """The observer state at the transit times, computed once per transit that needs it.

    :meth:`prepare` evaluates it (erfa ``dtdb`` and ``epv00``, the orbit's velocity) for a set of
    transits; :meth:`apparent` gives the apparent directions of (transit, star) pairs of those
    transits, bit for bit :func:`~boresight.sky.apparent_directions_per_star` at the pairs' times.
    """

    def __init__(self, epoch, orbit, t):
        self.epoch, self.orbit, self.t = epoch, orbit, t
        self.rows = np.zeros(0, dtype=np.intp)
        self.times = None

    def prepare(self, rows):
        """Evaluate the states of the transits ``rows`` (sorted, unique indices into t)."""
        if self.orbit is None:
            r_I = v_I = None
        else:
            # at the prepared transits only: one without attitude may lie outside the orbit table
            r_n, v_n = self.orbit.position_velocity_I(self.t[rows])
            r_I, v_I = np.asarray(r_n), np.asarray(v_n)
        self.rows = rows
        self.times = ObserverTimes(self.epoch, self.t[rows], r_I, v_I)

    def apparent(self, catalog, stars, transits):
        """Apparent GCRS directions (m, 3) of catalog rows ``stars`` seen at ``transits`` (prepared ones)."""
        if self.times is None or not np.all(np.isin(transits, self.rows)):
            self.prepare(np.union1d(self.rows, transits))
        return self.times.apparent(catalog, stars, np.searchsorted(self.rows, transits)).u_I


def find_candidates(
    catalog, epoch, orbit, t, u_V, u_pred_I, C_VI_nom, att_ok, radius, pad, mag, cfg, observer
):
    """(transit, star) pairs within the wide radius of the prediction, on apparent directions."""
    live = np.flatnonzero(att_ok)
    empty = _Pairs(
        np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp), np.zeros((0, 3)), np.zeros(0, bool)
    )
    if live.size == 0 or len(catalog) == 0:
        return empty
    r_max = float(np.max(radius[live])) + pad
    hits = catalog.kdtree.query_ball_point(
        u_pred_I[live], chord_from_angle(min(r_max, np.pi)), return_sorted=True
    )
    counts = np.fromiter((len(h) for h in hits), dtype=np.intp, count=live.size)
    total = int(counts.sum())
    if total == 0:
        return empty
    pi = np.repeat(live, counts)
    pj = np.fromiter(itertools.chain.from_iterable(hits), dtype=np.intp, count=total)
    # the observer state (time scales, Earth ephemeris, spacecraft velocity) once per transit with
    # candidates, not once per (transit, candidate) pair; the same numbers, every step is elementwise
    observer.prepare(np.unique(pi))
    u_app = observer.apparent(catalog, pj, pi)
    c_nom = np.einsum("mij,mj->mi", C_VI_nom[pi], u_app)
    ang = 2.0 * np.arcsin(np.clip(0.5 * np.linalg.norm(c_nom - u_V[pi], axis=1), 0, 1))
    keep = ang <= radius[pi]
    dm = np.abs(mag[pi] - catalog.mag[pj])
    mag_ok = ~(dm > cfg.magnitude_gate_mag + cfg.band_mismatch_mag)  # NaN magnitude: no gate
    return _Pairs(pi[keep], pj[keep], c_nom[keep], mag_ok[keep])
