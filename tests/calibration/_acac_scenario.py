"""Synthetic ACAC scenario for the window / alignment / CRLB tests ([SB] Sec. 5-6, the paper-acac scenario).

* Body scan: constant pitch rate 0.015°/s about b2 for ~1000 s, S = B (q_SB = identity).
* Cover open 0-100, 450-550, 900-1000 s (the ~15° base).
* True CCD roll θ = 1 arcmin (V vs S); cluster frame A off the body by ~2 arcmin (q_AB), so the
  true ``q_VA = compose(q_VS, conj(q_AB))`` is ~2' off the nominal Q_VS0.
* Stars: random directions that cross the readout line at uniform times in the open intervals and
  uniform cross-scan positions, magnitudes uniform in [7, 9.5] (σ = 0.3" at m = 9); registered by
  :func:`boresight.instruments.register_transits` with the true geometry; u_V from the nominal one.
* Cluster samples at 8 Hz from −30 s to 1030 s with white noise σ = (3", 0.3", 0.3") about
  (a1, a2, a3) — a1 ≈ −v1 is the cone axis of the heads, the fused cluster's weak (roll) axis —
  smoothed by an AttitudeSmoother (window 121 = 15 s, order 3).
"""

from dataclasses import dataclass

import numpy as np

from boresight.attitude import compose, conj, identity_quat, quat_from_rotvec, rotate
from boresight.calibration.attitude_errors import ClusterAttitudeModel
from boresight.calibration.transits import transits_from_registrations
from boresight.constants import ARCSEC, DEG
from boresight.instruments import (
    CentroidNoise,
    TelescopeGeometry,
    direction_S_from_focal,
    focal_from_ccd,
    register_transits,
)

RATE = 0.015 * DEG
COVER = ((0.0, 100.0), (450.0, 550.0), (900.0, 1000.0))
Q_BI0 = quat_from_rotvec(np.array([0.3, -1.1, 0.7]))
SIGMA_A = np.array([3.0, 0.3, 0.3]) * ARCSEC
THETA = 60.0 * ARCSEC
Q_AB = quat_from_rotvec(np.array([70.0, -80.0, 50.0]) * ARCSEC)  # |.| = 118" ≈ 2'


def q_BI(t):
    t = np.asarray(t, dtype=float)
    return compose(quat_from_rotvec(np.multiply.outer(t, [0.0, RATE, 0.0])), Q_BI0)


def omega_BI_B(t):
    return np.broadcast_to([0.0, RATE, 0.0], (*np.shape(t), 3)).copy()


def q_AI_true(t):
    return compose(Q_AB, q_BI(t))


@dataclass
class Scenario:
    geometry: object
    transits: object
    registrations: object
    u_I_all: np.ndarray
    mag_all: np.ndarray
    t_star: np.ndarray
    cluster: object
    q_VA: np.ndarray
    q_VS: np.ndarray

    def q_VI_true(self, t):
        return compose(self.q_VS, q_BI(t))

    def p_V_true(self):
        """Noise-free directions in V at the true registration times."""
        r = self.registrations
        return rotate(self.q_VA, rotate(q_AI_true(r.truth.t_s), self.u_I_all[r.star_index]))


def stars(geometry, rng, n_per_segment, cover=COVER):
    """Inertial directions of stars crossing the readout line at uniform times and columns."""
    t_star = np.concatenate([rng.uniform(a + 2.0, b - 1.0, n_per_segment) for a, b in cover])
    half = 0.5 * geometry.line_width_m
    x2 = rng.uniform(-half, half, t_star.size)
    x = np.column_stack([x2, np.full_like(x2, geometry.readout_line_m)])
    u_S = direction_S_from_focal(geometry, focal_from_ccd(geometry, x))
    u_I = rotate(conj(q_BI(t_star)), u_S)  # S = B
    mag = rng.uniform(7.0, 9.5, t_star.size)
    return u_I, mag, t_star


def cluster_samples(rng, sigma_A=SIGMA_A, rate_hz=8.0, t0=-30.0, t1=1030.0):
    t = t0 + np.arange(round((t1 - t0) * rate_hz) + 1) / rate_hz
    d = rng.standard_normal((t.size, 3)) * sigma_A  # δa_j = rotvec(q_true ⊗ q_est⁻¹)
    q_est = compose(conj(quat_from_rotvec(d)), q_AI_true(t))
    return t, q_est, d


def build(seed=1, n_per_segment=200, star_seed=None, window=121, order=3, sigma_A=SIGMA_A, noise=None):
    """One seeded scenario (star field from ``star_seed``, noise from ``seed``)."""
    g = TelescopeGeometry(ccd_roll_rad=THETA, noise=CentroidNoise() if noise is None else noise)
    rs = np.random.default_rng(1000 + (seed if star_seed is None else star_seed))
    u_I, mag, t_star = stars(g, rs, n_per_segment)
    return realise(g, u_I, mag, t_star, seed, window=window, order=order, sigma_A=sigma_A)


def realise(g, u_I, mag, t_star, seed, *, window=121, order=3, sigma_A=SIGMA_A):
    """New noise (transits and cluster samples) on a fixed star field."""
    rng = np.random.default_rng(seed)
    reg = register_transits(
        g,
        identity_quat(),
        q_BI,
        omega_BI_B,
        lambda i, t: u_I[i],
        mag,
        np.arange(mag.size),
        t_star,
        rng=rng,
        cover_open=COVER,
    )
    tr = transits_from_registrations(reg, g.nominal(), u_I[reg.star_index])
    t, q_est, _ = cluster_samples(rng, sigma_A=sigma_A)
    P = np.diag(np.asarray(sigma_A) ** 2)
    cluster = ClusterAttitudeModel(t, q_est, P, window=window, order=order)
    q_VS = g.q_VS
    q_VA = compose(q_VS, conj(Q_AB))
    return Scenario(g, tr, reg, u_I, mag, t_star, cluster, q_VA, q_VS)
