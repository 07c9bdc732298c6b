"""Alignment of the telescope CCD frame V to the star-tracker cluster A, and the CCD roll ([SB] Sec. 5-6).

Measurement model (transit k; frames of ``docs/conventions.md``)
----------------------------------------------------------------
``u_V,k = C_VA C_AI(t_k) u_I,k`` + noise. With the estimates ``Ĉ_VA``, ``Ĉ_AI(t)`` and the error
convention ``C_true = (I − [δ×]) C_est`` (``δ = rotvec(compose(q_true, conj(q_est)))``), write
``w_k = Ĉ_AI(t_k) u_I,k`` (the star in A) and ``p_k = Ĉ_VA w_k`` (the prediction in V). To first order

    u_V,k − p_k = [p_k×] (δ + C_VA δa_k + n_k)                                                (1)

δ the alignment error (V axes), δa_k the smoothed cluster-attitude error at t_k (A axes,
:mod:`.attitude_errors`), n_k the centroid error (a tangential rotation, isotropic σ_k: column
cross-scan, timing × image speed along scan). Projecting on an orthonormal tangent basis E_k ⟂ p_k:

    y_k = E_kᵀ (u_V,k − p_k) = G_k δ + G_k C_VA δa_k + e_k,   G_k = E_kᵀ [p_k×],   e_k ~ N(0, σ_k² I₂)   (2)

Stacked over the scan, ``y = G δ + ε`` with

    Σ = Cov(ε) = diag(σ_k² I₂) + M P Mᵀ,   M[(k,·), (j,·)] = h_j(t_k) G_k C_VA                  (3)

where P holds the raw cluster-sample covariances and h_j(t) the smoother's weights. The A term is
correlated across all transits within a smoother window (~15 s) and is usually the larger one.

Estimators
----------
* :func:`solve_alignment` (direct solve over all transits, the whole ~15° base): initial q_VA from
  QUEST over all pairs (u_V,k, w_k); then Gauss-Newton with generalised least squares,
  ``δ̂ = (Gᵀ Σ⁻¹ G)⁻¹ Gᵀ Σ⁻¹ y``, ``q_VA ← compose(quat_from_rotvec(δ̂), q_VA)``; covariance
  ``(Gᵀ Σ⁻¹ G)⁻¹`` — the Cramér-Rao bound of the linear Gaussian model (3) (:mod:`.crlb`).
  ``weighting="wls"`` ignores the correlations (weights 1/σ_k²) and reports the exact sandwich
  ``A Gᵀ D⁻¹ Σ D⁻¹ G A``, ``A = (Gᵀ D⁻¹ G)⁻¹``, next to the naive ``A``.
* :func:`alignment_from_windows` (the paper's route, [SB] Sec. 6): each window gives
  ``q_VA,i = compose(q_VI(t_c,i), conj(q_AI(t_c,i)))`` (by Eq. (1) of :mod:`.windows` this is the
  Wahba solution of the window's pairs (u_V,k, w_k)); the mean on SO(3) with weights
  ``W_i = P̄ P_i⁻¹``, ``P̄ = (Σ P_i⁻¹)⁻¹``. Linearised, each window estimate is
  ``δ_i = P_i Σ_{k∈i} G_kᵀ y_k / σ_k²``, so the mean is ``δ̄ = T y`` with
  ``T_k = Σ_{i∋k} W_i P_i G_kᵀ / σ_k² = m_k P̄ G_kᵀ / σ_k²`` (m_k: windows containing star k). Its
  honest covariance is ``T Σ Tᵀ`` (shared stars and shared A errors included); the naive ``P̄``
  is n times too small. The mean is thus a WLS with weights m_k/σ_k²: nearly the WLS direct
  solve; what it lacks is the GLS handling of the correlated A errors.
* :func:`ccd_roll_from_drift` (θ of V vs S from the column drift, [SB] Sec. 5 last paragraphs):
  ``drift_k = N tan θ + N x2_k (x3_mid + θ x2_k) / f²`` + noise σ_drift(m); weighted Gauss-Newton
  in θ, ``σ_θ = (Σ a_k² / σ_k²)^(-1/2)``, ``a_k = N sec²θ + N x2_k² / f²``. The drift measures the
  angle between the CCD columns and the image motion, i.e. the roll of V about v1 relative to the
  scan axis; it is V vs S when the scan turns about s2 (S = B, [SB]).
* :func:`q_SA_from` combines: ``q_VS = compose(quat_from_rotvec((θ, 0, 0)), Q_VS0)``,
  ``q_SA = compose(conj(q_VS), q_VA)``, ``δ_SA = C_SV (δ_VA − (δθ, 0, 0))``.
"""

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..attitude import compose, conj, dcm_from_quat, quat_from_rotvec, rotate, rotvec_from_quat
from ..attitude.error_angles import tilt_twist_sigma
from ..attitude.wahba import quest
from ..errors import InputError
from ..instruments import Q_VS0
from .attitude_errors import ClusterAttitudeModel
from .windows import MatchedTransits, WindowAttitudes

__all__ = [
    "AlignmentEstimate",
    "RollEstimate",
    "TimeTagSensitivity",
    "alignment_from_windows",
    "ccd_roll_from_drift",
    "measurement_covariance",
    "predict_motion_drift",
    "q_SA_from",
    "solve_alignment",
    "tangent_model",
    "time_tag_sensitivity",
]


@dataclass(frozen=True)
class AlignmentEstimate:
    """Estimated q_VA with its covariance (V axes, rad², convention of ``docs/conventions.md``).

    Attributes
    ----------
    q_VA : ndarray, shape (4,)
    cov : ndarray, shape (3, 3)
        The honest covariance (GLS: ``(GᵀΣ⁻¹G)⁻¹``; WLS and windows: the exact sandwich).
    cov_naive : ndarray, shape (3, 3)
        What the estimator would claim ignoring correlations (WLS ``(GᵀD⁻¹G)⁻¹``, windows ``P̄``).
    method : str
        ``"gls"``, ``"wls"`` or ``"windows"``.
    chi2, dof : float, int
        ``yᵀ Σ⁻¹ y`` of the final residuals and ``2K − 3``.
    n_used : int
        Transits used.
    n_windows : int
        Windows combined (0 for the direct solve).
    iterations : int
    """

    q_VA: np.ndarray
    cov: np.ndarray
    cov_naive: np.ndarray
    method: str
    chi2: float
    dof: int
    n_used: int
    n_windows: int = 0
    iterations: int = 0

    @property
    def sigma_tilt(self):
        """1σ tilt of v1 per perpendicular axis [rad] (the RMS of the two)."""
        return float(tilt_twist_sigma(self.cov).tilt)

    @property
    def sigma_twist(self):
        """1σ turn about v1 [rad]."""
        return float(tilt_twist_sigma(self.cov).twist)

    @property
    def sigma_axes(self):
        """1σ of the three V components [rad]."""
        return np.sqrt(np.diag(self.cov))


@dataclass(frozen=True)
class RollEstimate:
    """CCD roll θ of V about v1 relative to S, from the column drift.

    Attributes
    ----------
    theta, sigma : float
        θ [rad] and its 1σ [rad].
    q_VS : ndarray, shape (4,)
        ``compose(quat_from_rotvec((θ, 0, 0)), Q_VS0)``.
    chi2, dof : float, int
    n_used : int
    """

    theta: float
    sigma: float
    q_VS: np.ndarray
    chi2: float
    dof: int
    n_used: int


def _skew(v):
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2)


def tangent_model(p_V):
    """Tangent basis E (K, 3, 2) ⟂ p and the sensitivity G = Eᵀ [p×] (K, 2, 3) of Eq. (2)."""
    p = np.asarray(p_V, dtype=np.float64)
    p = p / np.linalg.norm(p, axis=-1, keepdims=True)
    # a helper axis far from p: the V axis with the smallest |p| component
    ax = np.eye(3)[np.argmin(np.abs(p), axis=-1)]
    e1 = np.cross(p, ax)
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = np.cross(p, e1)
    E = np.stack([e1, e2], axis=-1)
    G = np.swapaxes(E, -1, -2) @ _skew(p)
    return E, G


def measurement_covariance(G, sigma, C_VA, errors):
    """Dense Σ (2K × 2K) of Eq. (3): centroid noise plus the correlated cluster-attitude term.

    Parameters
    ----------
    G : ndarray, shape (K, 2, 3)
    sigma : ndarray, shape (K,)
        Centroid 1σ [rad].
    C_VA : ndarray, shape (3, 3)
    errors : SmoothedAttitudeErrors or None
        Cluster error model at the K transit times (None: centroid noise only).
    """
    K = G.shape[0]
    Sigma = np.zeros((2 * K, 2 * K)) if errors is None else errors.projected_cov(G @ C_VA).toarray()
    Sigma[np.diag_indices(2 * K)] += np.repeat(np.asarray(sigma, dtype=np.float64) ** 2, 2)
    return Sigma


def _sym(a):
    return 0.5 * (a + a.T)


def _check_inputs(transits, cluster):
    if not isinstance(transits, MatchedTransits):
        raise InputError(f"transits must be MatchedTransits, got {type(transits).__name__}")
    if not isinstance(cluster, ClusterAttitudeModel):
        raise InputError(f"cluster must be a ClusterAttitudeModel, got {type(cluster).__name__}")


def solve_alignment(
    transits, cluster, *, q_VA0=None, weighting="gls", n_iter=3, errors=None, include_cluster_errors=True
):
    """Direct solve for q_VA over all transits of the scan (GLS on Eq. (3); module docstring).

    Parameters
    ----------
    transits : MatchedTransits
        Identified transits; ``usable = False`` ones are left out.
    cluster : ClusterAttitudeModel
        Smoothed cluster attitude and its error model.
    q_VA0 : array_like, shape (4,), optional
        Initial alignment (default: QUEST over all pairs (u_V,k, C_AI(t_k) u_I,k)).
    weighting : {"gls", "wls"}
        Full covariance (3) or per-transit weights 1/σ² with the honest sandwich covariance.
    n_iter : int
        Gauss-Newton iterations (1-10).
    errors : SmoothedAttitudeErrors, optional
        Precomputed cluster error model at the used transits' times (Monte Carlo reuse).
    include_cluster_errors : bool
        False drops the A term from Σ (for studies; the covariance is then not honest).

    Returns
    -------
    AlignmentEstimate
    """
    _check_inputs(transits, cluster)
    if weighting not in ("gls", "wls"):
        raise InputError(f"weighting must be 'gls' or 'wls', got {weighting!r}")
    if not (isinstance(n_iter, (int, np.integer)) and 1 <= n_iter <= 10):
        raise InputError(f"n_iter must be an integer in 1..10, got {n_iter!r}")
    use = np.flatnonzero(transits.usable)
    if use.size < 2:
        raise InputError(f"the alignment needs at least 2 usable transits, got {use.size}")
    t = transits.t_s[use]
    u_V = transits.u_V[use]
    sig = transits.sigma[use]
    w_A = rotate(cluster.q_AI(t), transits.u_I[use])  # C_AI(t_k) u_I,k
    if q_VA0 is None:
        q = quest(u_V, w_A, sigma=sig).q
    else:
        q = np.asarray(q_VA0, dtype=np.float64)
        q = q / np.linalg.norm(q)
    if include_cluster_errors and errors is None:
        errors = cluster.errors(t)
    elif not include_cluster_errors:
        errors = None
    K = use.size
    s2 = np.repeat(sig**2, 2)
    factor = None
    for _ in range(int(n_iter)):
        p = rotate(q, w_A)
        E, G = tangent_model(p)
        y = np.einsum("kia,ki->ka", E, u_V - p).reshape(-1)
        Gf = G.reshape(2 * K, 3)
        if weighting == "gls":
            if factor is None:  # Σ depends on the geometry only to ~1e-5: built once
                Sigma = measurement_covariance(G, sig, dcm_from_quat(q), errors)
                factor = sla.cho_factor(Sigma, lower=True)
            SiG = sla.cho_solve(factor, Gf)
            delta = np.linalg.solve(Gf.T @ SiG, SiG.T @ y)
        else:
            WG = Gf / s2[:, None]
            delta = np.linalg.solve(Gf.T @ WG, WG.T @ y)
        q = compose(quat_from_rotvec(delta), q)
    p = rotate(q, w_A)
    E, G = tangent_model(p)
    y = np.einsum("kia,ki->ka", E, u_V - p).reshape(-1)
    Gf = G.reshape(2 * K, 3)
    Sigma = measurement_covariance(G, sig, dcm_from_quat(q), errors)
    if factor is None:
        factor = sla.cho_factor(Sigma, lower=True)
    SiG = sla.cho_solve(factor, Gf)
    chi2 = float(y @ sla.cho_solve(factor, y))
    if weighting == "gls":
        cov = np.linalg.inv(Gf.T @ SiG)
        cov_naive = cov
    else:
        WG = Gf / s2[:, None]
        Ainv = np.linalg.inv(Gf.T @ WG)
        cov_naive = Ainv
        cov = Ainv @ (WG.T @ Sigma @ WG) @ Ainv
    q = q if q[0] >= 0 else -q
    return AlignmentEstimate(
        q_VA=q,
        cov=_sym(cov),
        cov_naive=_sym(cov_naive),
        method=weighting,
        chi2=chi2,
        dof=2 * K - 3,
        n_used=int(K),
        iterations=int(n_iter),
    )


def _so3_mean(q_i, W_i, n_iter=5):
    """Weighted mean on SO(3): q̄ ← compose(quat_from_rotvec(Σ W_i δ_i), q̄), δ_i = rotvec(q_i ⊗ q̄⁻¹)."""
    q = q_i[0]
    for _ in range(n_iter):
        d = rotvec_from_quat(compose(q_i, conj(q)))
        q = compose(quat_from_rotvec(np.einsum("wij,wj->i", W_i, d)), q)
    return q


def alignment_from_windows(windows, transits, cluster, *, weighting="cov", errors=None):
    """The paper's route: window attitudes against q_AI at the same times, averaged on SO(3).

    Parameters
    ----------
    windows : WindowAttitudes
        From :func:`~boresight.calibration.windows.moving_windows` on the same transits.
    transits : MatchedTransits
    cluster : ClusterAttitudeModel
    weighting : {"cov", "equal"}
        ``W_i = P̄ P_i⁻¹`` (inverse QUEST centroid covariances ``windows.cov_centroid``) or equal
        weights ``I / n_windows``.
    errors : SmoothedAttitudeErrors, optional
        Precomputed cluster error model at the times of the usable transits.

    Returns
    -------
    AlignmentEstimate
        ``cov`` is the honest ``T Σ Tᵀ`` (module docstring), ``cov_naive`` the combination's own claim.
    """
    _check_inputs(transits, cluster)
    if not isinstance(windows, WindowAttitudes):
        raise InputError(f"windows must be WindowAttitudes, got {type(windows).__name__}")
    if weighting not in ("cov", "equal"):
        raise InputError(f"weighting must be 'cov' or 'equal', got {weighting!r}")
    ok = np.flatnonzero(windows.valid)
    if ok.size == 0:
        raise InputError("no valid window to combine (all windows unusable)")
    q_VA_i = compose(windows.q_VI[ok], conj(windows.q_AI_c[ok]))  # [SB] Sec. 6
    # the QUEST gain (centroid part): T below propagates every cluster error, the windows'
    # motion-compensation term included, so the windows' total ``cov`` must not be used here
    P_i = windows.cov_centroid[ok]
    P_inv = np.linalg.inv(P_i)
    if weighting == "cov":
        P_bar = np.linalg.inv(P_inv.sum(axis=0))
        W_i = P_bar @ P_inv
        cov_naive = P_bar
    else:
        W_i = np.broadcast_to(np.eye(3) / ok.size, (ok.size, 3, 3))
        cov_naive = np.einsum("wij,wjk,wlk->il", W_i, P_i, W_i)
    q = _so3_mean(q_VA_i, W_i)
    # linearisation: δ̄ = T y over the usable transits, T_k = Σ_{i∋k} W_i P_i G_kᵀ / σ_k²
    use = np.flatnonzero(transits.usable)
    pos = np.full(len(transits), -1)
    pos[use] = np.arange(use.size)
    t = transits.t_s[use]
    sig = transits.sigma[use]
    w_A = rotate(cluster.q_AI(t), transits.u_I[use])
    p = rotate(q, w_A)
    _, G = tangent_model(p)
    A_i = W_i @ P_i  # (nw, 3, 3)
    lengths = windows.stop[ok] - windows.start[ok]
    win = np.repeat(np.arange(ok.size), lengths)
    offs = np.concatenate([[0], np.cumsum(lengths)])
    k_of = windows.start[ok][win] + (np.arange(offs[-1]) - offs[win])
    member = pos[k_of] >= 0
    Tk = np.zeros((use.size, 3, 3))
    np.add.at(Tk, pos[k_of][member], A_i[win[member]])
    T = np.einsum("kij,kaj->kia", Tk, G) / (sig**2)[:, None, None]  # (K, 3, 2)
    Tf = T.transpose(1, 0, 2).reshape(3, 2 * use.size)
    if errors is None:
        errors = cluster.errors(t)
    Sigma = measurement_covariance(G, sig, dcm_from_quat(q), errors)
    cov = Tf @ Sigma @ Tf.T
    y = np.einsum("kia,ki->ka", tangent_model(p)[0], transits.u_V[use] - p).reshape(-1)
    chi2 = float(y @ sla.cho_solve(sla.cho_factor(Sigma, lower=True), y))
    q = q if q[0] >= 0 else -q
    return AlignmentEstimate(
        q_VA=q,
        cov=_sym(cov),
        cov_naive=_sym(cov_naive),
        method="windows",
        chi2=chi2,
        dof=2 * int(use.size) - 3,
        n_used=int(use.size),
        n_windows=int(ok.size),
    )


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
    error ``δa_k = ω_A(t_k) δt`` (convention of Eq. (1)). In Eq. (2) it enters as ``G_k C_VA δa_k``:
    the constant part ``ω̄_V δt`` is a rotation about the scan axis and is *exactly* absorbed by q_VA
    (a constant-rate scan cannot tell them apart): q_VA shifts by ``+ω̄_V δt`` (estimate − truth;
    0.54" per 10 ms at 0.015°/s, measured 0.5399" on paper-acac). Only the rate variation
    ``ω(t) − ω̄`` separates them. The augmented GLS ``y = [G, g] (δ, δt)``, ``g_k = G_k C_VA ω_A(t_k)``,
    with Σ of Eq. (3) gives the joint estimate and its Fisher bound on δt.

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
    _check_inputs(transits, cluster)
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
    factor = sla.cho_factor(measurement_covariance(G, sig, C_VA, errors), lower=True)
    SiG = sla.cho_solve(factor, Gf)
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


def _roll_model(theta, x2, N, f, x3_mid):
    """drift [px] and ∂drift/∂θ: N tan θ + N x2 (x3_mid + θ x2) / f² (tdi module)."""
    d = N * np.tan(theta) + N * x2 * (x3_mid + theta * x2) / f**2
    a = N / np.cos(theta) ** 2 + N * x2**2 / f**2
    return d, a


def predict_motion_drift(transits, geometry, q_VA, omega_AI_A, omega_mean_A):
    """Column drift [px] that the residual attitude motion adds to each transit's accumulation.

    The constant-rate drift model of :func:`ccd_roll_from_drift` takes the image motion of a rotation
    fixed in V. The real rate ``ω(t)`` wanders about its scan mean (attitude-control residuals), and
    the part ``δω = ω(t) − ω̄`` moves the image across the columns during the accumulation:

        drift_motion,k ≈ T ẋ2(u_S,k, C_SV C_VA δω_A(t_k − T/2)) / pitch,    T = N · line_period

    with ẋ2 the cross-column image velocity of :func:`boresight.instruments.ccd_velocity` (linear in
    the rate) for the measured direction. The mean rate ω̄ is left to the constant-rate model (its
    direction relative to the columns *is* the roll θ).

    Parameters
    ----------
    transits : MatchedTransits
    geometry : TelescopeGeometry
        The nominal geometry (its ``C_VS``, line period, TDI stages, pitch).
    q_VA : array_like, shape (4,)
        The alignment estimate.
    omega_AI_A : callable
        ``t (K,) → (K, 3)`` the cluster rate [rad/s] in A (e.g. ``AttitudeSmoother.omega``).
    omega_mean_A : array_like, shape (3,)
        The scan-mean cluster rate [rad/s] in A.

    Returns
    -------
    ndarray, shape (K,)
        Predicted motion-induced drift [px]; subtract it from the measured drift
        (``ccd_roll_from_drift(..., motion_drift_px=...)``).
    """
    from ..errors import DataRangeError
    from ..instruments import ccd_velocity

    if not isinstance(transits, MatchedTransits):
        raise InputError(f"transits must be MatchedTransits, got {type(transits).__name__}")
    T = geometry.tdi_stages * geometry.line_period_s
    t_mid = transits.t_s - 0.5 * T
    try:
        w = np.asarray(omega_AI_A(t_mid), dtype=np.float64)
    except DataRangeError:  # an accumulation that starts before the attitude data: rate at t_s
        w = np.empty((t_mid.size, 3))
        for k in range(t_mid.size):
            try:
                w[k] = omega_AI_A(t_mid[k : k + 1])[0]
            except DataRangeError:
                w[k] = omega_AI_A(transits.t_s[k : k + 1])[0]
    d_omega_V = (w - np.asarray(omega_mean_A, dtype=np.float64)) @ dcm_from_quat(q_VA).T
    C_SV = geometry.C_VS.T
    _, x_dot = ccd_velocity(geometry, transits.u_V @ C_SV.T, d_omega_V @ C_SV.T)
    return x_dot[..., 0] * T / geometry.pixel_pitch_m


def ccd_roll_from_drift(
    transits, *, tdi_stages, focal_length_m, x3_mid_m=0.0, n_iter=3, motion_drift_px=None
):
    """CCD roll θ (V about v1 vs S) from the column drift by weighted least squares.

    Parameters
    ----------
    transits : MatchedTransits
        ``drift_px``, ``drift_sigma_px`` and ``x2_m`` are used.
    tdi_stages : int
        N.
    focal_length_m : float
        f [m].
    x3_mid_m : float
        x3 of the TDI zone centre in V [m] (0 when the zone is centred on the CCD origin).
    n_iter : int
        Gauss-Newton steps (the model is nearly linear; 3 reach rounding).
    motion_drift_px : array_like, shape (K,), optional
        Drift induced by the residual attitude motion (:func:`predict_motion_drift`), subtracted from
        the measured drift before the fit (default: none, the constant-rate model alone).
    """
    if not isinstance(transits, MatchedTransits):
        raise InputError(f"transits must be MatchedTransits, got {type(transits).__name__}")
    use = np.flatnonzero(transits.usable)
    if use.size < 1:
        raise InputError("the CCD roll needs at least one usable transit")
    d = transits.drift_px[use]
    if motion_drift_px is not None:
        md = np.broadcast_to(np.asarray(motion_drift_px, dtype=np.float64), transits.drift_px.shape)
        if not np.all(np.isfinite(md)):
            raise InputError("motion_drift_px must be finite")
        d = d - md[use]
    s = transits.drift_sigma_px[use]
    x2 = transits.x2_m[use]
    N, f = float(tdi_stages), float(focal_length_m)
    theta = 0.0
    for _ in range(int(n_iter)):
        pred, a = _roll_model(theta, x2, N, f, x3_mid_m)
        w = 1.0 / s**2
        theta += float(np.sum(w * a * (d - pred)) / np.sum(w * a * a))
    pred, a = _roll_model(theta, x2, N, f, x3_mid_m)
    sigma = float(1.0 / np.sqrt(np.sum(a * a / s**2)))
    chi2 = float(np.sum(((d - pred) / s) ** 2))
    q_VS = compose(quat_from_rotvec(np.array([theta, 0.0, 0.0])), Q_VS0)
    return RollEstimate(
        theta=theta, sigma=sigma, q_VS=q_VS, chi2=chi2, dof=int(use.size) - 1, n_used=int(use.size)
    )


def q_SA_from(alignment, roll):
    """``q_SA = compose(conj(q_VS), q_VA)`` and its covariance [rad², S axes].

    ``δ_SA = C_SV (δ_VA − (δθ, 0, 0))``; the drift noise is independent of the positions, so
    ``cov_SA = C_SV (cov_VA + diag(σ_θ², 0, 0)) C_SVᵀ``.
    """
    if not isinstance(alignment, AlignmentEstimate) or not isinstance(roll, RollEstimate):
        raise InputError("q_SA_from needs an AlignmentEstimate and a RollEstimate")
    q_SA = compose(conj(roll.q_VS), alignment.q_VA)
    q_SA = q_SA if q_SA[0] >= 0 else -q_SA
    C_SV = dcm_from_quat(roll.q_VS).T
    cov = C_SV @ (alignment.cov + np.diag([roll.sigma**2, 0.0, 0.0])) @ C_SV.T
    return q_SA, _sym(cov)
