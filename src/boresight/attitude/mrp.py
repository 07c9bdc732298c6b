"""Modified Rodrigues parameters (MRPs), [SB] Eq. (3).

``sigma = v / (1 + q0)``; ``q0 = (1 − σ²)/(1 + σ²)``, ``v = 2σ/(1 + σ²)``. The MRP vector of a
rotation by φ about e is ``tan(φ/4) e``.

Shadow-set rule (docs/reliability.md §7): :func:`mrp_from_quat` always returns the set with ``|σ| ≤ 1``,
i.e. it applies Eq. (3) to the canonical quaternion (q0 ≥ 0); the other set is
:func:`mrp_shadow`. Filters and splines never see a switch, because smoothing works on MRPs
*relative to a nearby reference attitude* (:func:`mrp_relative`), which stay far below 1.
"""

import numpy as np

from .._checks import as_float64, check_finite
from ..errors import InputError
from .quaternion import canonical, compose, conj

__all__ = [
    "mrp_from_quat",
    "mrp_relative",
    "mrp_shadow",
    "quat_from_mrp",
    "quat_from_mrp_relative",
]


def _mrp(sigma, name="sigma"):
    s = as_float64(sigma, name, (3,))
    check_finite(s, name)
    return s


def mrp_from_quat(q):
    """MRPs ``sigma = v / (1 + q0)`` of the canonical quaternion ([SB] Eq. (3)); ``|sigma| ≤ 1``.

    Computed as ``sign(q0) v / (‖q‖ + |q0|)``, which is Eq. (3) for ``q/‖q‖`` made canonical,
    without forming either.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import mrp_from_quat, quat_from_rotvec
    >>> np.round(mrp_from_quat(quat_from_rotvec([0.0, 0.0, np.pi / 2])), 6) + 0.0  # tan(θ/4) along the axis
    array([0.      , 0.      , 0.414214])
    """
    q = as_float64(q, "q", (4,))
    check_finite(q, "q")
    q0 = q[..., :1]
    norm = np.sqrt(np.einsum("...i,...i->...", q, q))[..., None]
    sign = np.where(q0 < 0.0, -1.0, 1.0)
    at_pi = q0 == 0.0
    if np.any(at_pi):  # exactly 180°: both sets have |σ| = 1; follow the canonical sign rule
        kept = np.all(canonical(q) == q, axis=-1, keepdims=True)
        sign = np.where(at_pi, np.where(kept, 1.0, -1.0), sign)
    return q[..., 1:] * (sign / (norm + np.abs(q0)))


def quat_from_mrp(sigma):
    """Canonical unit quaternion of MRPs ([SB] Eq. (3)); any finite ``sigma`` is accepted.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import quat_from_mrp
    >>> np.round(quat_from_mrp([0.0, 0.0, np.tan(np.pi / 8)]), 6) + 0.0
    array([0.707107, 0.      , 0.      , 0.707107])
    """
    s = _mrp(sigma)
    s2 = np.einsum("...i,...i->...", s, s)[..., None]
    q = np.empty((*s.shape[:-1], 4))
    q[..., :1] = (1.0 - s2) / (1.0 + s2)
    q[..., 1:] = (2.0 / (1.0 + s2)) * s
    shadow = s2[..., 0] >= 1.0
    if np.any(shadow):  # a shadow set gives q0 ≤ 0: return the canonical sign
        q[shadow] = canonical(q[shadow])
    return q


def mrp_shadow(sigma):
    """The shadow MRP set ``−σ/|σ|²`` of the same rotation; the identity (σ = 0) has none.

    Examples
    --------
    >>> from boresight.attitude import mrp_shadow
    >>> mrp_shadow([0.0, 0.0, 2.0]) + 0.0  # -sigma / |sigma|²
    array([ 0. ,  0. , -0.5])
    """
    s = _mrp(sigma)
    s2 = np.sum(s * s, axis=-1, keepdims=True)
    if np.any(s2 == 0.0):
        raise InputError("mrp_shadow: the identity rotation (sigma = 0) has no shadow set")
    return -s / s2


def mrp_relative(q_BI, q_RI):
    """MRPs ``sigma_BR`` of attitude B relative to a reference attitude R (both relative to I).

    ``q_BR = compose(q_BI, conj(q_RI))``; small when B stays near R, which is how smoothing keeps
    clear of the shadow-set switch and of the 360° singularity.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import mrp_relative, quat_from_rotvec
    >>> q_RI = quat_from_rotvec([0.0, 0.0, 0.3])
    >>> q_BI = quat_from_rotvec([0.0, 0.0, 0.3 + 1e-3])  # 1 mrad further about z
    >>> np.round(4.0 * mrp_relative(q_BI, q_RI) / 1e-3, 6) + 0.0  # 4 σ ≈ the rotation vector [mrad]
    array([0., 0., 1.])
    """
    return mrp_from_quat(compose(q_BI, conj(q_RI)))


def quat_from_mrp_relative(sigma_BR, q_RI):
    """Inverse of :func:`mrp_relative`: ``q_BI = compose(q(sigma_BR), q_RI)``, canonical.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import mrp_relative, quat_from_mrp_relative, quat_from_rotvec
    >>> q_RI, q_BI = quat_from_rotvec([0.1, 0.2, 0.3]), quat_from_rotvec([-0.4, 0.0, 2.0])
    >>> np.allclose(quat_from_mrp_relative(mrp_relative(q_BI, q_RI), q_RI), q_BI)
    True
    """
    return canonical(compose(quat_from_mrp(sigma_BR), q_RI))
