"""Kinematics, [SB] Eq. (4): finite differences, direct/backward inversion, quaternion kinematics."""

import numpy as np

from boresight.attitude import (
    compose,
    mrp_from_quat,
    mrp_rate,
    omega_from_mrp_rate,
    omega_from_quat_rate,
    quat_from_mrp,
    quat_from_rotvec,
    quat_rate,
)
from boresight.constants import DEG
from tests.attitude.cases import unit_vectors
from tests.conftest import random_quats

EPS = np.finfo(float).eps


def constant_rate(q0, omega, t):
    """Exact attitude under a constant body rate: C(t) = R(ω t) C(0), i.e. q(t) = compose(exp(ω t), q0)."""
    return compose(quat_from_rotvec(np.multiply.outer(t, omega)), q0)


def test_quaternion_kinematics_against_central_differences(rng):
    h = 1e-3  # s; central difference error ~ h² |ω|³ ≈ 1e-9
    for q0, omega in zip(random_quats(rng, 20), unit_vectors(rng, 20) * 0.05, strict=True):
        q_m, q_p = constant_rate(q0, omega, np.array([-h, h]))
        fd = (q_p - q_m) / (2 * h)
        np.testing.assert_allclose(quat_rate(q0, omega), fd, atol=1e-9)
        np.testing.assert_allclose(omega_from_quat_rate(q0, fd), omega, atol=1e-9)


def test_mrp_direct_eq4_against_central_differences(rng):
    h = 1e-3
    q_all = random_quats(rng, 40)
    for q0, omega in zip(q_all, unit_vectors(rng, 40) * 0.05, strict=True):
        s_m, s_0, s_p = mrp_from_quat(constant_rate(q0, omega, np.array([-h, 0.0, h])))
        if np.linalg.norm(s_0) > 0.95:  # the short-set rule may switch between the samples near |σ| = 1
            continue
        fd = (s_p - s_m) / (2 * h)
        np.testing.assert_allclose(mrp_rate(s_0, omega), fd, atol=1e-8)
        np.testing.assert_allclose(omega_from_mrp_rate(s_0, fd), omega, atol=1e-8)


def test_direct_and_backward_eq4_invert_each_other(rng):
    sigma = unit_vectors(rng, 1000) * rng.uniform(0, 3, size=(1000, 1))  # also |σ| > 1 (shadow sets)
    omega = unit_vectors(rng, 1000) * 0.015 * DEG
    back = omega_from_mrp_rate(sigma, mrp_rate(sigma, omega))
    np.testing.assert_allclose(back, omega, rtol=0, atol=64 * EPS * 0.015 * DEG)


def test_mrp_and_quaternion_rates_agree(rng):
    # σ̇ from Eq. (4) pushed through dq/dσ must equal ½ q ⊗ (0, ω)
    sigma = 0.3 * unit_vectors(rng, 10)
    omega = 0.01 * unit_vectors(rng, 10)
    h = 1e-6
    sd = mrp_rate(sigma, omega)
    dq = (quat_from_mrp(sigma + h * sd) - quat_from_mrp(sigma - h * sd)) / (2 * h)
    np.testing.assert_allclose(dq, quat_rate(quat_from_mrp(sigma), omega), atol=1e-10)


def test_zero_rate_at_identity():
    np.testing.assert_array_equal(mrp_rate([0, 0, 0], [0, 0, 0]), [0, 0, 0])
    np.testing.assert_allclose(mrp_rate([0, 0, 0], [0.4, 0, 0]), [0.1, 0, 0])
