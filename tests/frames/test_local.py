"""The orbital frame O = (r°, τ°, n°): orthonormal, right-handed, its axes' meaning and rate."""

import numpy as np
import pytest

from boresight.attitude.quaternion import dcm_from_quat
from boresight.errors import InputError
from boresight.frames.local import C_OI, omega_OI_O, orbital_axes_I, q_OI


def _states(rng, n):
    r = rng.normal(size=(n, 3)) * 7.0e6
    v = rng.normal(size=(n, 3)) * 7.5e3
    return r, v


def test_orthonormal_right_handed(rng):
    r, v = _states(rng, 1000)
    C = C_OI(r, v)
    np.testing.assert_allclose(C @ np.swapaxes(C, -1, -2), np.broadcast_to(np.eye(3), C.shape), atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(C), 1.0, atol=1e-15)
    np.testing.assert_allclose(np.cross(C[:, 0], C[:, 1]), C[:, 2], atol=1e-15)  # r° × τ° = n°
    np.testing.assert_allclose(dcm_from_quat(q_OI(r, v)), C, atol=1e-14)


def test_axes_meaning(rng):
    r, v = _states(rng, 50)
    r_hat, tau_hat, n_hat = orbital_axes_I(r, v)
    np.testing.assert_allclose(np.einsum("ij,ij->i", r_hat, r), np.linalg.norm(r, axis=-1), rtol=1e-15)
    assert np.all(np.einsum("ij,ij->i", tau_hat, v) > 0)  # τ° points along the motion
    np.testing.assert_allclose(np.einsum("ij,ij->i", n_hat, v), 0.0, atol=1e-9)
    C = C_OI(r, v)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", C, r)[:, 1:], 0.0, atol=1e-8)  # r = (|r|, 0, 0)_O


def test_circular_orbit_rate():
    r0, w = 7.0e6, 1.1e-3
    r = np.array([r0, 0.0, 0.0])
    v = np.array([0.0, r0 * w, 0.0])
    np.testing.assert_allclose(C_OI(r, v), np.eye(3), atol=1e-15)
    np.testing.assert_allclose(omega_OI_O(r, v), [0.0, 0.0, w], rtol=1e-14)


def test_degenerate_states_name_the_record():
    r = np.array([[7e6, 0, 0], [7e6, 0, 0]])
    v = np.array([[0, 7e3, 0], [1e3, 0, 0]])  # the second is purely radial
    with pytest.raises(InputError, match=r"row 1"):
        C_OI(r, v)
    with pytest.raises(InputError, match=r"\(\.\.\., 3\)"):
        C_OI(np.zeros((2, 2)), np.zeros((2, 2)))
    with pytest.raises(InputError, match="non-finite"):
        C_OI([np.nan, 0, 0], [0, 1, 0])
