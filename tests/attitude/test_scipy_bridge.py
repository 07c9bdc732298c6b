"""The scipy bridge: each identity of docs/conventions.md about scipy's active Rotation, as a test."""

import numpy as np
from scipy.spatial.transform import Rotation

from boresight.attitude import canonical, conj, dcm_from_quat, quat_from_rotvec, relative_angle, rotate
from boresight.attitude.scipy_bridge import quat_from_align_vectors, quat_from_rotation, rotation_from_quat
from tests.attitude.cases import unit_vectors
from tests.conftest import random_quats

EPS = np.finfo(float).eps


def test_scipy_matrix_is_the_transpose(rng):
    q = random_quats(rng, 100)
    R = rotation_from_quat(q)
    np.testing.assert_allclose(R.as_matrix(), np.swapaxes(dcm_from_quat(q), -1, -2), atol=8 * EPS)
    v_B = unit_vectors(rng, 100)
    np.testing.assert_allclose(R.apply(v_B), rotate(conj(q), v_B), atol=8 * EPS)  # v_I from v_B
    np.testing.assert_allclose(quat_from_rotation(R), canonical(q), atol=4 * EPS)


def test_scipy_rotvec_has_the_opposite_sense(rng):
    phi = 0.5 * unit_vectors(rng, 20)
    # our frame rotation by phi is scipy's active rotation by phi acting on the frame axes
    np.testing.assert_allclose(
        Rotation.from_rotvec(phi).as_matrix(),
        np.swapaxes(dcm_from_quat(quat_from_rotvec(phi)), -1, -2),
        atol=8 * EPS,
    )


def test_align_vectors_returns_q_IV_and_the_bridge_returns_q_VI(rng):
    q_VI = random_quats(rng, 1)[0]
    u_I = unit_vectors(rng, 8)
    u_V = rotate(q_VI, u_I)
    raw, _ = Rotation.align_vectors(u_V, u_I)
    assert relative_angle(raw.as_quat(scalar_first=True), conj(q_VI)) < 1e-12  # q_IV
    assert relative_angle(quat_from_align_vectors(u_V, u_I), q_VI) < 1e-12


def test_reliability_3_the_convention_is_declared_never_guessed():
    # The same four numbers mean different rotations scalar-first and scalar-last; the bridge always
    # declares scalar_first=True, so it never depends on scipy's (scalar-last) default.
    q = np.array([0.9, 0.3, -0.2, 0.25])
    q /= np.linalg.norm(q)
    ours = rotation_from_quat(q).as_matrix()
    np.testing.assert_allclose(ours, dcm_from_quat(q).T, atol=8 * EPS)
    scalar_last_reading = Rotation.from_quat(q).as_matrix()
    assert np.abs(ours - scalar_last_reading).max() > 0.1
