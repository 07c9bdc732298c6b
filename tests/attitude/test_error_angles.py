"""Tilt (δφe) and twist (δφx) of an error rotation about the optical axis ([SB] Sec. 5)."""

import numpy as np
import pytest

from boresight.attitude.error_angles import tilt_and_twist, tilt_twist_sigma
from boresight.attitude.quaternion import compose, dcm_from_quat, quat_from_rotvec
from boresight.constants import ARCSEC
from boresight.errors import InputError
from tests.conftest import random_quats

EPS = np.finfo(np.float64).eps
TOL = 64 * EPS  # rad
X = np.array([1.0, 0.0, 0.0])


def _perp(rng, n, axis):
    v = np.cross(rng.normal(size=(n, 3)), axis)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_pure_tilt_and_pure_twist(rng):
    angles = np.concatenate([[0.0, 1e-12, 0.3 * ARCSEC, 0.1, 3.0, np.pi]], axis=0)
    tilt_axes = _perp(rng, angles.size, X)
    r = tilt_and_twist(quat_from_rotvec(angles[:, None] * tilt_axes))
    np.testing.assert_allclose(r.tilt, angles, rtol=0, atol=TOL)
    np.testing.assert_allclose(r.twist, 0.0, atol=TOL)
    signed = np.array([-np.pi + 1e-9, -1.0, -1e-10, 0.0, 2e-7, 2.5])
    r = tilt_and_twist(quat_from_rotvec(signed[:, None] * X))
    np.testing.assert_allclose(r.twist, signed, rtol=0, atol=TOL)
    np.testing.assert_allclose(r.tilt, 0.0, atol=TOL)


def test_combination_reconstructs_q_err_and_tilt_is_the_axis_deviation(rng):
    n = 5000
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    tilt = rng.uniform(0.0, np.pi, n) * np.where(rng.random(n) < 0.5, 1e-6, 1.0)
    twist = rng.uniform(-np.pi, np.pi, n)
    tilt_vec = tilt[:, None] * _perp(rng, n, axis)
    q_err = compose(quat_from_rotvec(twist[:, None] * axis), quat_from_rotvec(tilt_vec))
    q_err[::2] *= -1.0  # sign-blind
    r = tilt_and_twist(q_err, axis)
    np.testing.assert_allclose(r.tilt, tilt, rtol=0, atol=4 * TOL)
    # near a tilt of π the twist is undefined: its rounding sensitivity grows as 1/cos(tilt/2)
    assert np.all(np.abs(r.twist - twist) <= 4 * TOL / np.cos(tilt / 2))
    dv = np.linalg.norm(r.tilt_vector - tilt_vec, axis=-1)
    assert np.all(dv <= 8 * TOL / np.cos(tilt / 2))
    # the tilt is the angle between the axis and C_err @ axis (the optical axis' deviation)
    moved = np.einsum("nij,nj->ni", dcm_from_quat(q_err), axis)
    ang = np.arctan2(np.linalg.norm(np.cross(axis, moved), axis=-1), np.sum(axis * moved, axis=-1))
    np.testing.assert_allclose(r.tilt, ang, rtol=0, atol=4 * TOL)
    # random rotations: recompose exactly
    q = random_quats(rng, 1000)
    r = tilt_and_twist(q)
    back = compose(quat_from_rotvec(r.twist[:, None] * X), quat_from_rotvec(r.tilt_vector))
    dots = np.abs(np.sum(back * q, axis=-1))
    np.testing.assert_allclose(dots, 1.0, atol=4 * TOL)
    assert np.all(np.abs(r.tilt_vector[:, 0]) <= 4 * TOL)


def test_tilt_twist_sigma_on_a_diagonal_cov():
    cov = np.diag([4.0, 1.0, 9.0]) * ARCSEC**2
    s = tilt_twist_sigma(cov)
    np.testing.assert_allclose(s.twist, 2.0 * ARCSEC, rtol=1e-15)
    np.testing.assert_allclose(s.tilt, np.sqrt(5.0) * ARCSEC, rtol=1e-15)
    s = tilt_twist_sigma(np.stack([cov, 4 * cov]), axis=[0.0, 0.0, 2.0])
    np.testing.assert_allclose(s.twist, [3.0 * ARCSEC, 6.0 * ARCSEC], rtol=1e-15)


def test_bad_axis_is_an_error():
    with pytest.raises(InputError, match="non-zero vector"):
        tilt_and_twist([1.0, 0.0, 0.0, 0.0], axis=[0.0, 0.0, 0.0])
    with pytest.raises(InputError, match="do not broadcast"):
        tilt_and_twist(np.tile([1.0, 0.0, 0.0, 0.0], (3, 1)), axis=np.tile(X, (2, 1)))
