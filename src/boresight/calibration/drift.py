"""The column drift of TDI transits as a measurement of q_VA about the line of sight ([SB] Sec. 5).

What the drift observes
-----------------------
During the accumulation ``[t_e, t_s]`` (the image crosses the N TDI stages) the charge packets move
along the columns at the matched line rate while the image follows the actual motion of V relative
to I. The drift ``x2(t_s) − x2(t_e)`` [px] is the image's displacement *across* the columns over the
accumulation (:mod:`boresight.instruments.tdi`). The motion of V is ``C_VI(t) = C_VA C_AI(t)``: the
trackers give ``C_AI(t)``, so the direction of the image motion in the focal plane is set by the
rotation of A over the accumulation mapped into V by ``C_VA``. A rotation of V about its first axis
v1 (the line of sight, up to sign) turns that direction by the same angle: the drift measures the
**roll of q_VA about the line of sight** (N · δ px per rad: 6.2e-4 px per arcsec for N = 128),
which is the weak axis of the lever-arm solve. It does not measure the roll of V relative to the
telescope frame S or the body B: neither enters the prediction.

The drift also depends on the rotation of A over the accumulation as the trackers know it. An error
``δa(t_s) − δa(t_e)`` of the smoothed cluster attitude over 1.1 s displaces the image by that angle
(0.1" of smoothed-rate error × 1.1 s is ~0.2 px against a 0.02 px drift noise), so the tracker rate
limits what the drift adds; the error model of :mod:`.attitude_errors` carries that term (rows of
the hat matrix at t_s and t_e), correlated with the position errors of the same cluster samples.

Measurement model (transit k, error conventions of :mod:`.alignment_model`)
--------------------------------------------------------------------------
    d_k − d̂_k = A_k δ + J_s,k δa(t_s,k) + J_e,k δa(t_e,k) + n_k,   n_k ~ N(0, σ_d,k²)          (D1)

with ``d̂_k`` the drift predicted from the estimates by the nominal telescope geometry
(:func:`boresight.instruments.ccd_velocity` positions at t_s and at ``t_e = t_s − L/ẋ3``, L the TDI
zone length) and the sensitivities A (to the q_VA error δ), J_s, J_e (to cluster errors at t_s and
t_e) by central differences of that prediction. The position at t_e takes the star's apparent
direction at t_e, ``u_I + u̇_I (t_e − t_s)`` (``MatchedTransits.u_I_rate``): in LEO the aberration
turns with the orbital velocity by ~0.006" over the accumulation, 0.014 px of drift, which left out
would bias the roll by ~20" (docs/accuracy.md).
"""

from dataclasses import dataclass

import numpy as np

from ..attitude import dcm_from_quat, quat_from_rotvec
from ..errors import InputError
from ..instruments import Q_VS0, ccd_velocity
from .transits import MatchedTransits

__all__ = ["DriftRows", "drift_rows"]

_STEP = 1e-6  # rad: central-difference step (the prediction is smooth; error ~ step² relative)


@dataclass(frozen=True)
class DriftRows:
    """The drift measurements of the usable transits linearised at the estimates, Eq. (D1).

    Attributes
    ----------
    residual : ndarray, shape (K,)
        ``d_k − d̂_k`` [px].
    A : ndarray, shape (K, 3)
        ∂d/∂δ [px/rad] (q_VA error, V axes).
    J_s, J_e : ndarray, shape (K, 3)
        ∂d/∂δa at t_s and t_e [px/rad] (cluster error, A axes).
    sigma : ndarray, shape (K,)
        Drift noise 1σ [px].
    t_s, t_e : ndarray, shape (K,)
        Registration time and start of the accumulation [s].
    """

    residual: np.ndarray
    A: np.ndarray
    J_s: np.ndarray
    J_e: np.ndarray
    sigma: np.ndarray
    t_s: np.ndarray
    t_e: np.ndarray


def _x(geometry, C_VA, C_AI, u_I):
    """CCD coordinates (K, 2) [m] of the stars u_I (K, 3) seen through C_VA C_AI (K, 3, 3)."""
    u_V = np.einsum("ij,kjl,kl->ki", C_VA, C_AI, u_I)
    u_S = u_V @ dcm_from_quat(Q_VS0)  # C_SV u_V
    x, x_dot = ccd_velocity(geometry, u_S, np.zeros_like(u_S))
    return x, x_dot


def _rot(e):
    return dcm_from_quat(quat_from_rotvec(e))


def drift_rows(transits, q_AI, geometry, q_VA):
    """Drift residuals and sensitivities of the usable transits (Eq. (D1)).

    Parameters
    ----------
    transits : MatchedTransits
    q_AI : callable
        ``t (n,) → (n, 4)``: the smoothed cluster attitude.
    geometry : TelescopeGeometry
        The nominal geometry (what the ground assumes: pinhole, V = S turned by Q_VS0).
    q_VA : array_like, shape (4,)
        The alignment estimate (the linearisation point).

    Returns
    -------
    DriftRows
    """
    if not isinstance(transits, MatchedTransits):
        raise InputError(f"transits must be MatchedTransits, got {type(transits).__name__}")
    use = np.flatnonzero(transits.usable)
    t_s = transits.t_s[use]
    u_I = transits.u_I[use]
    C_VA = dcm_from_quat(np.asarray(q_VA, dtype=np.float64))
    C_s = dcm_from_quat(q_AI(t_s))
    # t_e: the image crosses the TDI zone (length L) at its along-column speed; the speed comes from
    # the attitude change over the nominal accumulation time
    T = geometry.tdi_stages * geometry.line_period_s
    x_s, _ = _x(geometry, C_VA, C_s, u_I)
    x_T, _ = _x(geometry, C_VA, dcm_from_quat(q_AI(t_s - T)), u_I)
    speed = (x_s[:, 1] - x_T[:, 1]) / T
    if np.any(~(speed > 0)):
        k = int(np.flatnonzero(~(speed > 0))[0])
        raise InputError(
            f"transit at t = {t_s[k]:.6f} s: the predicted image does not move along +v3 (speed"
            f" {speed[k]:.3g} m/s); the cluster attitude or q_VA is inconsistent with a TDI scan"
        )
    t_e = t_s - geometry.tdi_length_m / speed
    C_e = dcm_from_quat(q_AI(t_e))
    p = geometry.pixel_pitch_m
    # the star's apparent direction at t_e: the aberration turns with the observer's velocity over the
    # accumulation (0.014 px of drift in LEO, i.e. ~20" of roll if left out)
    u_e = u_I + transits.u_I_rate[use] * (t_e - t_s)[:, None]
    u_e /= np.linalg.norm(u_e, axis=1, keepdims=True)

    def drift(C_VA_, C_s_, C_e_):
        return (_x(geometry, C_VA_, C_s_, u_I)[0][:, 0] - _x(geometry, C_VA_, C_e_, u_e)[0][:, 0]) / p

    d_hat = drift(C_VA, C_s, C_e)
    A = np.empty((t_s.size, 3))
    J_s = np.empty((t_s.size, 3))
    J_e = np.empty((t_s.size, 3))
    for i in range(3):
        e = np.zeros(3)
        e[i] = _STEP
        Rp, Rm = _rot(e), _rot(-e)
        A[:, i] = (drift(Rp @ C_VA, C_s, C_e) - drift(Rm @ C_VA, C_s, C_e)) / (2 * _STEP)
        J_s[:, i] = (drift(C_VA, Rp @ C_s, C_e) - drift(C_VA, Rm @ C_s, C_e)) / (2 * _STEP)
        J_e[:, i] = (drift(C_VA, C_s, Rp @ C_e) - drift(C_VA, C_s, Rm @ C_e)) / (2 * _STEP)
    return DriftRows(
        residual=transits.drift_px[use] - d_hat,
        A=A,
        J_s=J_s,
        J_e=J_e,
        sigma=transits.drift_sigma_px[use],
        t_s=t_s,
        t_e=t_e,
    )
