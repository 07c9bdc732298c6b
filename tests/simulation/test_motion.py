"""Truth motion: exact rate against finite differences, spectrum normalisation, shapes."""

import numpy as np
import pytest

from boresight.attitude import omega_from_quat_rate, quat_from_rotvec, relative_angle
from boresight.constants import ARCSEC, DEG
from boresight.errors import InputError
from boresight.simulation.motion import ResidualTerms, ScanMotion, coloured_noise_terms, sinusoid_terms


def _motion(scale=1.0, seed=3):
    rng = np.random.default_rng(seed)
    noise = coloured_noise_terms(
        rng, 1.5 * ARCSEC * scale, corner_hz=0.005, f_min_hz=5e-4, f_max_hz=0.2, n_per_axis=40, exponent=4.0
    )
    det = sinusoid_terms(
        np.array([2.0, 1.0, 1.5]) * ARCSEC * scale, [180.0, 95.0, 2.0], [0.0, 0.7, 1.9], [0, 1, 2]
    )
    return ScanMotion(quat_from_rotvec([0.3, -1.0, 2.0]), 0.015 * DEG, 1, det + noise)


@pytest.mark.parametrize("scale", [1.0, 1e4])  # arcsec-level residuals, and ~0.5 rad to exercise J_r fully
def test_omega_matches_finite_differences_of_q(scale):
    m = _motion(scale)
    t = np.linspace(0.0, 1000.0, 2001)
    h = 1e-4
    q = m.q_BI(t)
    q_dot = (m.q_BI(t + h) - m.q_BI(t - h)) / (2 * h)
    w_fd = omega_from_quat_rate(q, q_dot)
    assert np.max(np.abs(w_fd - m.omega_BI_B(t))) < (1e-9 if scale == 1.0 else 5e-7)


def test_without_residual_is_constant_rate_scan():
    q0 = quat_from_rotvec([0.1, 0.2, 0.3])
    m = ScanMotion(q0, 0.015 * DEG, 1)
    t = np.array([0.0, 250.0, 1000.0])
    assert np.allclose(m.omega_BI_B(t), [0.0, 0.015 * DEG, 0.0], atol=1e-18)
    assert relative_angle(m.q_BI(1000.0), q0) == pytest.approx(15.0 * DEG, rel=1e-12)


def test_shapes_broadcast():
    m = _motion()
    assert m.q_BI(np.zeros((2, 3))).shape == (2, 3, 4)
    assert m.omega_BI_B(0.5).shape == (3,)


def test_coloured_noise_band_rms_is_exact_and_seeded():
    a = coloured_noise_terms(
        np.random.default_rng(1), [1.0, 2.0, 0.0], corner_hz=0.01, f_min_hz=1e-3, f_max_hz=1.0, n_per_axis=30
    )
    b = coloured_noise_terms(
        np.random.default_rng(1), [1.0, 2.0, 0.0], corner_hz=0.01, f_min_hz=1e-3, f_max_hz=1.0, n_per_axis=30
    )
    assert np.allclose(a.rms_per_axis(), [1.0, 2.0, 0.0], rtol=1e-12)
    assert np.array_equal(a.amplitude, b.amplitude)
    assert np.array_equal(a.phase, b.phase)
    assert np.all((a.freq_hz >= 1e-3) & (a.freq_hz <= 1.0))


def test_sample_rms_near_band_rms():
    m = ScanMotion(
        [1.0, 0, 0, 0],
        0.0,
        1,
        coloured_noise_terms(
            np.random.default_rng(7),
            2.0 * ARCSEC,
            corner_hz=0.05,
            f_min_hz=1e-3,
            f_max_hz=0.5,
            n_per_axis=200,
        ),
    )
    d = m.delta(np.arange(0.0, 20000.0, 0.5))
    assert np.std(d, axis=0) / ARCSEC == pytest.approx([2.0, 2.0, 2.0], rel=0.15)


def test_bad_inputs():
    with pytest.raises(InputError, match="unit quaternion"):
        ScanMotion([1.0, 1.0, 0.0, 0.0], 0.01)
    with pytest.raises(InputError, match="axis"):
        ScanMotion([1.0, 0, 0, 0], 0.01, axis=3)
    with pytest.raises(InputError, match="period_s"):
        sinusoid_terms([1.0], [0.0], [0.0], [0])
    with pytest.raises(InputError, match="f_min_hz < f_max_hz"):
        coloured_noise_terms(
            np.random.default_rng(0), 1.0, corner_hz=1.0, f_min_hz=1.0, f_max_hz=0.5, n_per_axis=3
        )
    assert len(ResidualTerms.empty()) == 0
