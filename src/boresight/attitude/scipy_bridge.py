"""The one bridge between boresight's convention and ``scipy.spatial.transform.Rotation``.

scipy's Rotation is *active*: ``Rotation.from_quat(q_BI, scalar_first=True)`` turns vectors, and its
matrix is ``C_BI.T``. ``Rotation.align_vectors(u_V, u_I)`` returns the rotation whose matrix is
``C_VI``; its quaternion is therefore ``q_IV``, not ``q_VI``. These functions hide that once, and
the tests check each identity.
"""

import numpy as np

from .._checks import as_float64
from .quaternion import canonical, conj, normalize

__all__ = [
    "quat_from_align_vectors",
    "quat_from_rotation",
    "rotation_from_quat",
]


def rotation_from_quat(q_BI):
    """scipy Rotation ``R`` of an attitude q_BI, with ``R.as_matrix() == C_BI.T``.

    ``R.apply(v_B)`` gives ``v_I``; ``R.inv().apply(v_I)`` gives ``v_B``.
    """
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(normalize(q_BI, name="q_BI"), scalar_first=True)


def quat_from_rotation(rotation):
    """Inverse of :func:`rotation_from_quat`: the canonical q_BI of a scipy Rotation."""
    return canonical(rotation.as_quat(scalar_first=True))


def quat_from_align_vectors(u_V, u_I, weights=None):
    """q_VI from scipy's ``Rotation.align_vectors(u_V, u_I, weights)`` (so ``C(q) @ u_I ≈ u_V``).

    A test oracle and benchmark baseline; one window at a time, as scipy does.
    """
    from scipy.spatial.transform import Rotation

    u_V = as_float64(u_V, "u_V", (3,))
    u_I = as_float64(u_I, "u_I", (3,))
    w = None if weights is None else np.asarray(weights, dtype=np.float64)
    rot, _ = Rotation.align_vectors(u_V, u_I, weights=w)
    return canonical(conj(rot.as_quat(scalar_first=True)))
