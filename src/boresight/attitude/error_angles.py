"""Tilt and twist of an attitude error about an axis: the paper's δφe and δφx ([SB] Sec. 5).

[SB] Sec. 5 describes the deviation of the VRF from its true position by the angle δφe, the
deviation of the unit v1 = −s1 (the optical axis) from its true direction, and δφx, the turn about
the optical axis: "the two positions are combined by two rotations on the angles δφe and δφx,
moreover the first rotation combines units on the optical axis". So the error is a tilt (swing)
first, about an axis perpendicular to the optical axis, then a twist about it:

    q_err = compose(q_twist, q_tilt),   C_err = C_twist @ C_tilt

with ``q_err = compose(q_est, conj(q_true))`` the attitude of the estimated frame relative to the
true one (both attitudes of V relative to the same frame, e.g. q_VI). This is the swing-twist
decomposition ``q_err = q_tilt ⊗ q_twist`` (Hamilton product).
"""

from typing import NamedTuple

import numpy as np

from .._checks import as_float64, check_finite
from ..errors import InputError
from .quaternion import normalize

__all__ = ["TiltTwist", "TiltTwistSigma", "tilt_and_twist", "tilt_twist_sigma"]

V1_AXIS = (1.0, 0.0, 0.0)
"""Default axis: v1 = −s1, the first axis of the CCD frame V (the optical axis)."""


class TiltTwist(NamedTuple):
    """Tilt and twist of an error rotation [rad] (shapes for batch shape ``(...)``).

    Attributes
    ----------
    tilt : ndarray, shape (...)
        δφe ≥ 0 [rad]: the angle between the axis and its image, i.e. between the true and the
        estimated optical axis (in [0, π]).
    twist : ndarray, shape (...)
        δφx [rad], signed, in [−π, π]: the turn of the frame about the axis after the tilt
        (positive as ``quat_from_rotvec(twist * axis)``). 0 by convention when the tilt is exactly π.
    tilt_vector : ndarray, shape (..., 3)
        Rotation vector [rad] of the tilt, perpendicular to the axis, ``|tilt_vector| = tilt``; its
        components are the same in the true and the estimated frame (it is the rotation's own axis).
    """

    tilt: np.ndarray
    twist: np.ndarray
    tilt_vector: np.ndarray


class TiltTwistSigma(NamedTuple):
    """1σ of the tilt (per axis perpendicular to the axis) and of the twist [rad], shapes (...)."""

    tilt: np.ndarray
    twist: np.ndarray


def _axis(axis):
    a = as_float64(axis, "axis", (3,))
    check_finite(a, "axis")
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    if np.any(n == 0.0):
        raise InputError("axis must be a non-zero vector, e.g. (1, 0, 0) for v1 = −s1")
    return a / n


def tilt_and_twist(q_err, axis=V1_AXIS):
    """Split an error rotation into the tilt of ``axis`` (δφe) and the twist about it (δφx).

    ``q_err = compose(q_twist, q_tilt)``: first a tilt about an axis perpendicular to ``axis``,
    then a twist about ``axis`` ([SB] Sec. 5). Exact at all angles (atan2 forms, no arccos).

    Parameters
    ----------
    q_err : array_like, shape (..., 4)
        Error rotation, scalar first: the attitude of the estimated frame relative to the true one,
        ``q_err = compose(q_est, conj(q_true))`` for two attitudes q_VI of the same frame V.
        Sign-blind (q and −q give the same result).
    axis : array_like, shape (..., 3)
        The axis (normalised here), components in V; default ``(1, 0, 0)`` = v1 = −s1, the
        optical axis. Broadcast against ``q_err``.

    Returns
    -------
    TiltTwist
        ``tilt`` [rad] in [0, π], ``twist`` [rad] in [−π, π] and the tilt rotation vector [rad].

    Notes
    -----
    With ``p = q_v · a`` the twist quaternion is ``(q0, p a)/hypot(q0, p)`` and the tilt
    quaternion ``q_err ⊗ conj(q_twist)``; so ``twist = 2 atan2(p, q0)`` (sign chosen with q0 ≥ 0)
    and ``tilt = 2 atan2(|q_v × a|, hypot(q0, p))``. The tilt equals the angle between ``axis``
    and ``C_err @ axis`` (the twist leaves the axis fixed).
    """
    q = normalize(q_err, name="q_err")
    a = _axis(axis)
    try:
        shape = np.broadcast_shapes(q.shape[:-1], a.shape[:-1])
    except ValueError:
        raise InputError(f"q_err of shape {q.shape} and axis of shape {a.shape} do not broadcast") from None
    q = np.broadcast_to(q, (*shape, 4))
    a = np.broadcast_to(a, (*shape, 3))
    q0 = q[..., 0]
    v = q[..., 1:]
    p = np.sum(v * a, axis=-1)
    flip = np.where(q0 < 0.0, -1.0, 1.0)  # the sign of q that has q0 ≥ 0
    q0, p, v = q0 * flip, p * flip, v * flip[..., None]
    twist = 2.0 * np.arctan2(p, q0)
    h = np.hypot(q0, p)
    # tilt quaternion s = q ⊗ conj(t), t = (q0, p a)/h: s0 = h, s_v = (q0 v − p q0 a − p v × a)/h
    t0 = q0 / np.where(h > 0, h, 1.0)
    tp = p / np.where(h > 0, h, 1.0)
    t0 = np.where(h > 0, t0, 1.0)  # tilt of exactly π: twist undefined, taken as 0
    s_v = t0[..., None] * v - tp[..., None] * q0[..., None] * a - tp[..., None] * np.cross(v, a)
    s_v = s_v - np.sum(s_v * a, axis=-1, keepdims=True) * a  # exactly perpendicular (rounding)
    sv_norm = np.linalg.norm(s_v, axis=-1)
    s0 = np.where(h > 0, h, 0.0)
    tilt = 2.0 * np.arctan2(sv_norm, s0)
    scale = np.where(sv_norm > 0, tilt / np.where(sv_norm > 0, sv_norm, 1.0), 2.0)
    return TiltTwist(tilt=tilt, twist=twist, tilt_vector=scale[..., None] * s_v)


def tilt_twist_sigma(cov, axis=V1_AXIS):
    """1σ tilt (per perpendicular axis) and twist [rad] from a small-angle covariance.

    Parameters
    ----------
    cov : array_like, shape (..., 3, 3)
        Covariance [rad²] of a small rotation-vector error, components in the frame of ``axis``
        (e.g. ``WahbaResult.cov``, in V).
    axis : array_like, shape (..., 3)
        The axis (normalised here); default ``(1, 0, 0)`` = v1.

    Returns
    -------
    TiltTwistSigma
        ``twist = sqrt(aᵀ P a)`` and ``tilt = sqrt((tr P − aᵀ P a) / 2)``, the RMS of the two
        variances perpendicular to the axis (so the RMS tilt angle is ``sqrt(2) * tilt``).
    """
    P = as_float64(cov, "cov", (3, 3))
    a = _axis(axis)
    apa = np.einsum("...i,...ij,...j->...", a, P, a)
    tr = np.trace(P, axis1=-2, axis2=-1)
    return TiltTwistSigma(
        tilt=np.sqrt(np.clip(0.5 * (tr - apa), 0.0, None)), twist=np.sqrt(np.clip(apa, 0.0, None))
    )
