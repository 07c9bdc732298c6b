"""The sensitivity of q_VA to a common star-tracker time-tag offset ([SB] Sec. 5-6).

Eqs. (A1)-(A3) are those of the measurement model of q_VA in :mod:`.alignment_model`. A common offset
δt shifts q_VA by ``+ω̄_V δt``; only the rate variation over the scan separates the two (augmented
GLS with a bound on δt). The prior σ of each head's offset enters the covariance of q_VA through
the systematic factors of :mod:`.cluster_systematics`; this module reports what the data alone
say about δt.
"""

from dataclasses import dataclass

import numpy as np

from ..attitude import dcm_from_quat, rotate
from ..errors import InputError
from .alignment_model import check_alignment_inputs, covariance_operator, tangent_model

__all__ = ["TimeTagSensitivity", "time_tag_sensitivity"]


@dataclass(frozen=True)
class TimeTagSensitivity:
    """Effect of a common star-tracker time-tag offset δt on q_VA, and whether the data resolve it.

    Attributes
    ----------
    shift_per_s : ndarray, shape (3,)
        The q_VA shift per second of offset [rad/s, V axes], estimate − truth as the rotation vector
        ``rotvec(q_est ⊗ q_true⁻¹)``: ``+ω̄_V`` (the scan-mean rate in V).
    omega_mean_V : ndarray, shape (3,)
        Scan-mean cluster rate over the transits, rotated into V [rad/s].
    rate_variation : float
        RMS over the transits of ``|ω(t_k) − ω̄| / |ω̄|`` (what could separate δt from q_VA).
    dt_s, sigma_dt_s : float
        GLS estimate of δt [s] with q_VA solved jointly (4 parameters), and its 1σ [s].
    observable : bool
        ``sigma_dt_s <= observable_sigma_s``.
    """

    shift_per_s: np.ndarray
    omega_mean_V: np.ndarray
    rate_variation: float
    dt_s: float
    sigma_dt_s: float
    observable: bool


def time_tag_sensitivity(transits, cluster, q_VA, *, errors=None, observable_sigma_s=3e-3):
    """How a tracker time-tag offset δt enters q_VA, and the data's own bound on δt.

    With ``t_reported = t_true + δt`` for every head the cluster attitude used at t is the true one
    at ``t − δt``: ``Ĉ_AI(t) = C_AI(t − δt) = (I + [ω_A(t) δt×]) C_AI(t)`` to first order, a cluster
    error ``δa_k = ω_A(t_k) δt`` (convention of Eq. (A1)). In Eq. (A2) it enters as ``G_k C_VA δa_k``:
    the constant part ``ω̄_V δt`` is a rotation about the scan axis and is *exactly* absorbed by q_VA
    (a constant-rate scan cannot tell them apart): q_VA shifts by ``+ω̄_V δt`` (estimate − truth;
    0.54" per 10 ms at 0.015°/s, measured 0.5399" on paper-acac). Only the rate variation
    ``ω(t) − ω̄`` separates them. The augmented GLS ``y = [G, g] (δ, δt)``, ``g_k = G_k C_VA ω_A(t_k)``,
    with Σ of Eq. (A3) gives the joint estimate and its Fisher bound on δt.

    Parameters
    ----------
    transits : MatchedTransits
    cluster : ClusterAttitudeModel
        Its smoother's rate ``omega(t)`` [rad/s, A axes] is the ω used. Where the true rate variation
        is below the noise of that tracker-derived rate (paper-acac: 0.05"/s true against ~0.5"/s
        rms), the regressor is mostly noise and ``sigma_dt_s`` is optimistic: a δt of 10 ms then moves
        ``dt_s`` by far less than 10 ms (measured: 0.07 ms) — not observable either way.
    q_VA : array_like, shape (4,)
        The alignment estimate.
    errors : SmoothedAttitudeErrors, optional
        Cluster error model at the usable transits' times.
    observable_sigma_s : float
        δt counts as estimated when its 1σ is at most this [s] (default 3 ms: a 10 ms offset at 3σ).

    Returns
    -------
    TimeTagSensitivity
    """
    check_alignment_inputs(transits, cluster)
    use = np.flatnonzero(transits.usable)
    if use.size < 3:
        raise InputError(f"the time-tag sensitivity needs at least 3 usable transits, got {use.size}")
    t = transits.t_s[use]
    sig = transits.sigma[use]
    q = np.asarray(q_VA, dtype=np.float64)
    C_VA = dcm_from_quat(q)
    w_A = rotate(cluster.q_AI(t), transits.u_I[use])
    p = rotate(q, w_A)
    E, G = tangent_model(p)
    y = np.einsum("kia,ki->ka", E, transits.u_V[use] - p).reshape(-1)
    omega_A = np.asarray(cluster.smoother.omega(t), dtype=np.float64)
    omega_bar = omega_A.mean(axis=0)
    g = np.einsum("kaj,ij,ki->ka", G, C_VA, omega_A).reshape(-1, 1)
    Gf = np.hstack([G.reshape(-1, 3), g])
    if errors is None:
        errors = cluster.errors(t)
    SiG = covariance_operator(G, sig, C_VA, errors).solve(Gf)
    J = Gf.T @ SiG
    x = np.linalg.lstsq(J, SiG.T @ y, rcond=None)[0]
    try:
        sigma_dt = float(np.sqrt(np.linalg.inv(J)[3, 3]))
    except np.linalg.LinAlgError:
        sigma_dt = float("inf")
    if not np.isfinite(sigma_dt):
        sigma_dt = float("inf")
    rel = np.linalg.norm(omega_A - omega_bar, axis=-1) / np.linalg.norm(omega_bar)
    return TimeTagSensitivity(
        shift_per_s=C_VA @ omega_bar,
        omega_mean_V=C_VA @ omega_bar,
        rate_variation=float(np.sqrt(np.mean(rel**2))),
        dt_s=float(x[3]),
        sigma_dt_s=sigma_dt,
        observable=bool(sigma_dt <= observable_sigma_s),
    )
