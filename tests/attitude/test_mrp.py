"""MRPs, [SB] Eq. (3): round trips, the shadow-set rule (docs/reliability.md §7) and relative MRPs."""

import numpy as np
import pytest

from boresight.attitude import (
    canonical,
    compose,
    mrp_from_quat,
    mrp_relative,
    mrp_shadow,
    quat_from_mrp,
    quat_from_mrp_relative,
    quat_from_rotvec,
    relative_angle,
)
from boresight.errors import InputError
from tests.attitude.cases import hard_quats, hard_rotvecs, unit_vectors
from tests.conftest import random_quats

EPS = np.finfo(float).eps
ROUND_TRIP_TOL = 1e-13  # rad


def test_eq3_literal_values():
    # rotation by phi about e has sigma = tan(phi/4) e
    e = np.array([0.0, 0.6, 0.8])
    for phi in (0.1, 1.0, 3.0):
        np.testing.assert_allclose(
            mrp_from_quat(quat_from_rotvec(phi * e)), np.tan(phi / 4) * e, atol=4 * EPS
        )


def test_round_trip_on_hard_cases(rng):
    q = hard_quats(rng)
    assert relative_angle(quat_from_mrp(mrp_from_quat(q)), q).max() <= ROUND_TRIP_TOL
    # away from exactly pi (where q0 = ±0 leaves the canonical sign to round-off) the signs match too
    clear = np.abs(q[:, 0]) > 1e-8
    np.testing.assert_allclose(quat_from_mrp(mrp_from_quat(q[clear])), canonical(q[clear]), atol=4 * EPS)


def test_reliability_7_shadow_rule_keeps_norm_at_most_one(rng):
    q = hard_quats(rng)  # includes q0 < 0 and angles up to exactly pi (|sigma| = 1)
    assert np.linalg.norm(mrp_from_quat(q), axis=-1).max() <= 1.0 + 4 * EPS


def test_shadow_set_is_the_same_rotation(rng):
    sigma = mrp_from_quat(random_quats(rng, 100))
    shadow = mrp_shadow(sigma)
    assert np.all(np.linalg.norm(shadow, axis=-1) >= 1.0 - 4 * EPS)
    assert relative_angle(quat_from_mrp(shadow), quat_from_mrp(sigma)).max() <= ROUND_TRIP_TOL
    np.testing.assert_allclose(mrp_shadow(shadow), sigma, atol=8 * EPS)
    with pytest.raises(InputError, match="no shadow set"):
        mrp_shadow([0.0, 0.0, 0.0])


def test_quat_from_mrp_accepts_large_sigma():
    sigma = 7.0 * unit_vectors(np.random.default_rng(3), 5)
    q = quat_from_mrp(sigma)
    assert np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1, atol=4 * EPS)


def test_relative_mrp_round_trip_and_smallness(rng):
    q_RI = random_quats(rng, 50)
    small = quat_from_rotvec(1e-3 * unit_vectors(rng, 50))
    q_BI = compose(small, q_RI)
    sigma_BR = mrp_relative(q_BI, q_RI)
    np.testing.assert_allclose(np.linalg.norm(sigma_BR, axis=-1), 1e-3 / 4, rtol=1e-6)
    assert relative_angle(quat_from_mrp_relative(sigma_BR, q_RI), q_BI).max() <= ROUND_TRIP_TOL


def test_relative_mrp_is_sign_blind(rng):
    q_RI = random_quats(rng, 10)
    q_BI = random_quats(rng, 10)
    np.testing.assert_allclose(mrp_relative(-q_BI, q_RI), mrp_relative(q_BI, -q_RI), atol=4 * EPS)
    np.testing.assert_allclose(mrp_relative(-q_BI, q_RI), mrp_relative(q_BI, q_RI), atol=4 * EPS)


def test_nan_mrp_is_an_error():
    with pytest.raises(InputError, match=r"sigma has non-finite components at row 1"):
        quat_from_mrp([[0, 0, 0], [np.nan, 0, 0]])


def test_near_pi_mrps(rng):
    phi = hard_rotvecs(rng, n_random=0)
    near_pi = np.linalg.norm(phi, axis=-1) > np.pi - 1e-3
    q = quat_from_rotvec(phi[near_pi])
    sigma = mrp_from_quat(q)
    np.testing.assert_allclose(
        np.linalg.norm(sigma, axis=-1), np.tan(np.linalg.norm(phi[near_pi], axis=-1) / 4), atol=1e-15
    )
