"""The orbital reference frame O = {r°, τ°, n°} of [SB] Sec. 2, from position and velocity in I.

* ``r° = r / |r|``: radial, away from the Earth centre (zenith at the spacecraft),
* ``n° = (r × v) / |r × v|``: orbit normal, along the orbital angular momentum,
* ``τ° = n° × r°``: in-plane transverse, in the direction of motion (along v for a circular orbit).

``(r°, τ°, n°)`` is right-handed: ``r° × τ° = n°``. ``C_OI`` has these unit vectors, in I
components, as its rows: ``v_O = C_OI @ v_I``. The frame turns relative to I with
``omega_OI_O = (0, 0, |r × v| / |r|²)`` plus a component along r° driven by out-of-plane
acceleration (perturbations), which needs the acceleration and is not computed here.

Where ``r × v`` vanishes (radial motion or zero velocity) the frame is undefined: an ``InputError``
names the record.
"""

import numpy as np

from .._checks import as_float64, check_finite, describe_index
from ..attitude.quaternion import quat_from_dcm
from ..errors import InputError

__all__ = ["C_OI", "omega_OI_O", "orbital_axes_I", "q_OI"]

_MIN_SIN = 1e-9  # |r × v| / (|r| |v|) below this: the orbit normal is not defined (1e-9 rad)


def _rv(r_I, v_I):
    r = as_float64(r_I, "r_I", trailing=(3,))
    v = as_float64(v_I, "v_I", trailing=(3,))
    check_finite(r, "r_I")
    check_finite(v, "v_I")
    try:
        r, v = np.broadcast_arrays(r, v)
    except ValueError:
        raise InputError(f"r_I {r.shape} and v_I {v.shape} must broadcast (shape (..., 3))") from None
    return r, v


def orbital_axes_I(r_I, v_I):
    """Unit vectors r°, τ°, n° of the orbital frame in I components.

    Parameters
    ----------
    r_I : array_like, shape (..., 3)
        Spacecraft position relative to the Earth centre, in I [m].
    v_I : array_like, shape (..., 3)
        Spacecraft velocity relative to I, in I [m/s].

    Returns
    -------
    r_hat, tau_hat, n_hat : ndarray, shape (..., 3)
        Radial, transverse and normal unit vectors.

    Raises
    ------
    InputError
        A record with ``r = 0`` or ``r ∥ v`` (orbit normal undefined); the message gives its index.
    """
    r, v = _rv(r_I, v_I)
    h = np.cross(r, v)
    r_norm = np.linalg.norm(r, axis=-1)
    h_norm = np.linalg.norm(h, axis=-1)
    scale = r_norm * np.linalg.norm(v, axis=-1)
    bad = ~(h_norm > _MIN_SIN * scale) | (r_norm == 0.0)
    if np.any(bad):
        first = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"orbital frame undefined at {describe_index(first, bad.shape)}: r × v is zero "
            f"(position at the geocentre, zero velocity or purely radial motion); {int(bad.sum())} record(s)"
        )
    r_hat = r / r_norm[..., None]
    n_hat = h / h_norm[..., None]
    tau_hat = np.cross(n_hat, r_hat)
    return r_hat, tau_hat, n_hat


def C_OI(r_I, v_I):
    """Orbital-frame-from-inertial matrix, ``v_O = C_OI @ v_I``.

    Parameters
    ----------
    r_I : array_like, shape (..., 3)
        Spacecraft position in I [m].
    v_I : array_like, shape (..., 3)
        Spacecraft velocity relative to I, in I [m/s].

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Rows r°, τ°, n° (in I components); orthonormal with det +1.
    """
    return np.stack(orbital_axes_I(r_I, v_I), axis=-2)


def q_OI(r_I, v_I):
    """Quaternion of :func:`C_OI` (scalar first, passive, canonical q0 ≥ 0), shape (..., 4)."""
    return quat_from_dcm(C_OI(r_I, v_I))


def omega_OI_O(r_I, v_I):
    """In-plane rotation rate of the orbital frame relative to I, in O components [rad/s].

    Returns ``(0, 0, |r × v| / |r|²)``, shape (..., 3): the exact rate of r° about n°. The
    component along r° (rotation of the orbit plane, from out-of-plane accelerations such as J2)
    is not included; from J2 in low Earth orbit it reaches ~1e-3 of the orbital rate (~1.5e-6 rad/s).
    """
    r, v = _rv(r_I, v_I)
    h_norm = np.linalg.norm(np.cross(r, v), axis=-1)
    r2 = np.einsum("...i,...i->...", r, r)
    if np.any(r2 == 0.0):
        raise InputError("omega_OI_O: a position at the geocentre has no orbital frame")
    out = np.zeros(r.shape)
    out[..., 2] = h_norm / r2
    return out
