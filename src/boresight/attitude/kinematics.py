"""Attitude kinematics for quaternions and MRPs ([SB] Eq. (4)).

``omega`` is ``omega_BI_B``: the angular velocity of B relative to I, components in B. With the
package convention (:mod:`boresight.attitude.quaternion`):

* quaternions: ``q̇_BI = ½ q_BI ⊗ (0, ω)``;
* MRPs, direct Eq. (4): ``σ̇ = ¼ [(1 − σ²) I + 2 [σ×] + 2 σ σᵀ] ω``;
* MRPs, backward Eq. (4): ``ω = 4 [(1 − σ²) I − 2 [σ×] + 2 σ σᵀ] σ̇ / (1 + σ²)²``.

The two MRP forms are exact inverses of each other for any σ (the bracket matrix B obeys
``Bᵀ B = (1 + σ²)² I``).
"""

import numpy as np

from .._checks import as_float64, check_finite
from .quaternion import conj, quat_mul

__all__ = [
    "mrp_rate",
    "omega_from_mrp_rate",
    "omega_from_quat_rate",
    "quat_rate",
    "skew",
]


def _vec3(x, name):
    arr = as_float64(x, name, (3,))
    check_finite(arr, name)
    return arr


def mrp_rate(sigma, omega):
    """Direct [SB] Eq. (4): MRP rate σ̇ [1/s] from σ and ω [rad/s], shapes (..., 3).

    Examples
    --------
    >>> from boresight.attitude import mrp_rate
    >>> mrp_rate([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])  # at the identity, sigma_dot = omega / 4
    array([0.  , 0.  , 0.25])
    """
    s = _vec3(sigma, "sigma")
    w = _vec3(omega, "omega")
    s2 = np.sum(s * s, axis=-1, keepdims=True)
    sw = np.sum(s * w, axis=-1, keepdims=True)
    return 0.25 * ((1.0 - s2) * w + 2.0 * np.cross(s, w) + 2.0 * s * sw)  # [SB] Eq. (4), direct


def omega_from_mrp_rate(sigma, sigma_dot):
    """Backward [SB] Eq. (4): ω [rad/s] from σ and σ̇ [1/s], shapes (..., 3).

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import mrp_rate, omega_from_mrp_rate
    >>> sigma, omega = np.array([0.1, -0.2, 0.3]), np.array([1e-3, 2e-3, -5e-4])
    >>> np.allclose(omega_from_mrp_rate(sigma, mrp_rate(sigma, omega)), omega)
    True
    """
    s = _vec3(sigma, "sigma")
    sd = _vec3(sigma_dot, "sigma_dot")
    s2 = np.sum(s * s, axis=-1, keepdims=True)
    ssd = np.sum(s * sd, axis=-1, keepdims=True)
    bracket = (1.0 - s2) * sd - 2.0 * np.cross(s, sd) + 2.0 * s * ssd
    return 4.0 * bracket / (1.0 + s2) ** 2  # [SB] Eq. (4), backward


def quat_rate(q, omega):
    """Quaternion rate ``q̇ = ½ q ⊗ (0, ω)`` [1/s] for q_BI and omega_BI_B [rad/s].

    Examples
    --------
    >>> from boresight.attitude import quat_rate
    >>> quat_rate([1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 2.0])  # ½ q ⊗ (0, omega)
    array([0., 0., 0., 1.])
    """
    w = _vec3(omega, "omega")
    pure = np.concatenate([np.zeros((*w.shape[:-1], 1)), w], axis=-1)
    return 0.5 * quat_mul(q, pure)


def omega_from_quat_rate(q, q_dot):
    """omega_BI_B [rad/s] from q_BI and its rate: ``ω = 2 vec(q* ⊗ q̇) / ‖q‖²``.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import omega_from_quat_rate, quat_from_rotvec, quat_rate
    >>> q, omega = quat_from_rotvec([0.3, -0.1, 0.7]), np.array([1e-3, 2e-3, -5e-4])
    >>> np.allclose(omega_from_quat_rate(q, quat_rate(q, omega)), omega)
    True
    """
    q = as_float64(q, "q", (4,))
    prod = quat_mul(conj(q), q_dot)
    return 2.0 * prod[..., 1:] / np.sum(q * q, axis=-1, keepdims=True)


def skew(v):
    """The cross-product matrix ``[v×]`` of ``v``, shape (..., 3) → (..., 3, 3): ``skew(v) @ w = v × w``.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude.kinematics import skew
    >>> a, b = np.array([1.0, 2.0, 3.0]), np.array([4.0, 5.0, 6.0])
    >>> skew(a)
    array([[ 0., -3.,  2.],
           [ 3.,  0., -1.],
           [-2.,  1.,  0.]])
    >>> np.allclose(skew(a) @ b, np.cross(a, b))
    True
    """
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2)
