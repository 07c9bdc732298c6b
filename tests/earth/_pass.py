"""A seeded polygon pass shared by the Earth-observation tests ([SB] Sec. 7)."""

import functools

import numpy as np

from boresight.attitude import compose, conj, quat_from_rotvec, rotate
from boresight.constants import ARCSEC, DEG
from boresight.frames import Epoch, KeplerOrbit
from boresight.instruments import TelescopeGeometry
from boresight.simulation.ground_points import polygon_reference_points, transit_time_guess
from boresight.simulation.programmed_motion import pass_under_track, polygon_program

EPOCH = Epoch.from_iso("2026-03-20T00:00:00")
LINE_PERIOD_S = 0.25e-3  # TDI line period of the Earth pass (1.07 m GSD → 4.3 km/s on the ground)
DURATION_S = 20.0
T_MID_S = 300.0
Q_OFF = quat_from_rotvec(np.array([2.0, -3.0, 1.5]) * ARCSEC)  # ACS pointing error (V axes)


class TrueAttitude:
    """True telescope attitude: the program realised with a constant V offset (ACS error + shift)."""

    def __init__(self, program, q_VS_true, q_off):
        self.program = program
        self.q_VS = q_VS_true
        self.q_off = q_off

    def q_VI(self, t):
        return compose(self.q_off, self.program.q_VI(t))

    def q_SI(self, t):
        return compose(conj(self.q_VS), self.q_VI(t))

    def omega_VI_V(self, t):
        return rotate(self.q_off, self.program.omega_VI_V(t))

    def omega_SI_S(self, t):
        return rotate(conj(self.q_VS), self.omega_VI_V(t))


@functools.cache
def polygon_pass(n_points=60, cross_track_m=2000.0):
    orbit = KeplerOrbit.circular(EPOCH, 475e3, arg_latitude_rad=40 * DEG)
    geometry = TelescopeGeometry(ccd_roll_rad=60 * ARCSEC)
    scan = pass_under_track(
        orbit, EPOCH, T_MID_S, DURATION_S, LINE_PERIOD_S, geometry, cross_track_m=cross_track_m
    )
    program = polygon_program(orbit, EPOCH, scan, geometry.nominal(), margin_s=10.0)
    rng = np.random.default_rng(7)
    points = polygon_reference_points(program, rng, n_points, half_width_m=5000.0, height_sigma_m=30.0)
    truth = TrueAttitude(program, geometry.q_VS, Q_OFF)
    t_guess = transit_time_guess(program, points.r_E())
    return orbit, geometry, scan, program, points, truth, t_guess


Q_VA_COLD = quat_from_rotvec(np.array([40.0, -95.0, 120.0]) * ARCSEC)  # true cold alignment, V vs A
SHIFT_ARCSEC = np.array([3.0, -3.5, 2.0])  # warm minus cold, V axes: |shift| ≈ 5"
Q_VA_WARM = compose(quat_from_rotvec(SHIFT_ARCSEC * ARCSEC), Q_VA_COLD)
CLUSTER_SIGMA_ARCSEC = 1.5  # fused cluster sample noise, per axis
COLD_SIGMA_ARCSEC = np.array([0.3, 0.3, 0.8])  # the ACAC calibration's 1σ (V axes)


def cluster_samples(truth, rng, t0, t1, rate_hz=8.0):
    """Noisy fused cluster attitudes q_AI at rate_hz over [t0, t1], with their covariance."""
    k = np.arange(int(np.floor((t1 - t0) * rate_hz)) + 1)
    t = t0 + k / rate_hz
    q_AI = compose(conj(Q_VA_WARM), truth.q_VI(t))
    sig = CLUSTER_SIGMA_ARCSEC * ARCSEC
    noise = rng.standard_normal((t.size, 3)) * sig
    q_meas = compose(conj(quat_from_rotvec(noise)), q_AI)
    return t, q_meas, np.eye(3) * sig**2


def cold_estimate(rng):
    """A cold calibration estimate drawn about the truth, and its covariance."""
    P = np.diag((COLD_SIGMA_ARCSEC * ARCSEC) ** 2)
    err = rng.standard_normal(3) * COLD_SIGMA_ARCSEC * ARCSEC
    return compose(conj(quat_from_rotvec(err)), Q_VA_COLD), P
