"""The linearised measurement model of the alignment q_VA ([SB] Sec. 5-6), shared by its estimators.

Measurement model (transit k; frames of ``docs/conventions.md``)
----------------------------------------------------------------
``u_V,k = C_VA C_AI(t_k) u_I,k`` + noise. With the estimates ``Ĉ_VA``, ``Ĉ_AI(t)`` and the error
convention ``C_true = (I − [δ×]) C_est`` (``δ = rotvec(compose(q_true, conj(q_est)))``), write
``w_k = Ĉ_AI(t_k) u_I,k`` (the star in A) and ``p_k = Ĉ_VA w_k`` (the prediction in V). To first order

    u_V,k − p_k = [p_k×] (δ + C_VA δa_k + n_k)                                                (A1)

δ the alignment error (V axes), δa_k the smoothed cluster-attitude error at t_k (A axes,
:mod:`.attitude_errors`), n_k the centroid error (a tangential rotation, isotropic σ_k: column
cross-scan, timing × image speed along scan). Projecting on an orthonormal tangent basis E_k ⟂ p_k:

    y_k = E_kᵀ (u_V,k − p_k) = G_k δ + G_k C_VA δa_k + e_k,   G_k = E_kᵀ [p_k×],   e_k ~ N(0, σ_k² I₂)   (A2)

Stacked over the scan, ``y = G δ + ε`` with

    Σ = Cov(ε) = diag(σ_k² I₂) + M P Mᵀ + L Lᵀ + L_m L_mᵀ,   M[(k,·), (j,·)] = h_j(t_k) G_k C_VA,
    L[(k,·), ·] = G_k C_VA S_k                                                                 (A3)

where P holds the raw cluster-sample covariances, h_j(t) the smoother's weights and S_k the
systematic factors of the cluster attitude at t_k (mount errors, tracker time tags, slow head
errors: :mod:`.cluster_systematics`). The white A term is correlated across all transits within a
smoother window (~15-50 s); the systematic one across the whole scan. ``L_m`` is the smoothing
error of a declared residual attitude motion (:mod:`.smoothing_error`), when one is declared;
it is independent of the systematic factors, so it is kept apart from L (whose columns are the
factors that the mounts share: :func:`systematic_rows`).

Used by :mod:`.alignment` (the q_VA solves), :mod:`.ccd_roll` (the time-tag sensitivity) and
:mod:`.crlb` (the bounds). :class:`TiltTwistSigmas` gives the 1σ summaries of a covariance of δ.
"""

import numpy as np
import scipy.sparse as sp

from ..attitude.error_angles import tilt_twist_sigma
from ..attitude.kinematics import skew
from ..errors import InputError
from .attitude_errors import ClusterAttitudeModel
from .smoothing_error import smoothing_error_factors
from .structured_covariance import StructuredCovariance
from .transits import MatchedTransits

__all__ = [
    "TiltTwistSigmas",
    "covariance_operator",
    "measurement_covariance",
    "motion_rows",
    "systematic_rows",
    "tangent_model",
]


class TiltTwistSigmas:
    """Mixin for a class with a 3x3 covariance ``cov`` [rad², V axes]: its tilt/twist and per-axis 1σ."""

    __slots__ = ()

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


def tangent_model(p_V):
    """Tangent basis E (K, 3, 2) ⟂ p and the sensitivity G = Eᵀ [p×] (K, 2, 3) of Eq. (A2)."""
    p = np.asarray(p_V, dtype=np.float64)
    p = p / np.linalg.norm(p, axis=-1, keepdims=True)
    # a helper axis far from p: the V axis with the smallest |p| component
    ax = np.eye(3)[np.argmin(np.abs(p), axis=-1)]
    e1 = np.cross(p, ax)
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = np.cross(p, e1)
    E = np.stack([e1, e2], axis=-1)
    G = np.swapaxes(E, -1, -2) @ skew(p)
    return E, G


def covariance_operator(G, sigma, C_VA, errors, *, drift=None, errors_e=None):
    """Σ of Eq. (A3) as a factored :class:`~.structured_covariance.StructuredCovariance` (solve,
    product, ``Hᵀ Σ⁻¹ H``, log det) in O(K) memory; the arguments of :func:`measurement_covariance`,
    the same terms."""
    return StructuredCovariance.from_model(G, sigma, C_VA, errors, drift=drift, errors_e=errors_e)


def measurement_covariance(G, sigma, C_VA, errors, *, drift=None, errors_e=None):
    """Dense Σ of Eq. (A3) (2K × 2K), or of the positions and drifts together (3K × 3K).

    O(K²) memory: for small K and as the oracle of :func:`covariance_operator` (which the solves use).

    Parameters
    ----------
    G : ndarray, shape (K, 2, 3)
    sigma : ndarray, shape (K,)
        Centroid 1σ [rad].
    C_VA : ndarray, shape (3, 3)
    errors : SmoothedAttitudeErrors or None
        Cluster error model at the K transit times (None: centroid and drift noise only).
    drift : DriftRows, optional
        The drift rows of the same transits (:mod:`.drift`, Eq. (D1)): appended after the 2K position
        rows, their cluster terms correlated with the positions' through the same raw samples.
    errors_e : SmoothedAttitudeErrors, optional
        Cluster error model at the starts of the accumulations ``drift.t_e`` (with ``drift``).
    """
    GC = G @ C_VA
    diag = np.repeat(np.asarray(sigma, dtype=np.float64) ** 2, 2)
    if drift is not None:
        diag = np.concatenate([diag, np.asarray(drift.sigma, dtype=np.float64) ** 2])
    n = diag.size
    if errors is None:
        Sigma = np.zeros((n, n))
    else:
        M = errors.operator(GC)
        if drift is not None:
            Js, Je = drift.J_s[:, None, :], drift.J_e[:, None, :]
            M = sp.vstack([M, errors.operator(Js) + errors_e.operator(Je)]).tocsr()
        L = np.hstack([systematic_rows(G, C_VA, errors, drift=drift, errors_e=errors_e),
                       motion_rows(G, C_VA, errors, drift=drift, errors_e=errors_e)])  # fmt: skip
        Sigma = (M @ errors.raw_cov() @ M.T).toarray() + L @ L.T
    Sigma[np.diag_indices(n)] += diag
    return Sigma


def systematic_rows(G, C_VA, errors, *, drift=None, errors_e=None):
    """Systematic factors of the measurement rows (n × r): the ``L`` of Eq. (A3), ``Σ ⊇ L Lᵀ``.

    The rows of the positions (2K) and, with ``drift``, of the drifts (K), as in
    :func:`measurement_covariance`; the columns are the cluster model's systematic factors
    (:class:`~.cluster_systematics.ClusterSystematics`, in its ``groups``).
    """
    L = errors.systematic_factors(G @ C_VA)  # mount errors, time tags, slow head errors
    if drift is not None:
        Js, Je = drift.J_s[:, None, :], drift.J_e[:, None, :]
        L = np.vstack([L, errors.systematic_factors(Js) + errors_e.systematic_factors(Je)])
    return L


def motion_rows(G, C_VA, errors, *, drift=None, errors_e=None):
    """Factors (n × r_m) of the smoothing error of the declared residual motion, ``Σ ⊇ L_m L_mᵀ``.

    The rows as in :func:`systematic_rows`; no columns (n × 0) when ``errors.motion`` is None.
    Positions and drifts are factored together: they see the same motion.
    """
    GC = G @ C_VA
    K = GC.shape[0]
    n = 2 * K + (0 if drift is None else K)
    if errors.motion is None:
        return np.zeros((n, 0))
    T = errors.motion_transfer
    T2, F = np.repeat(T, 2, axis=0), GC.reshape(2 * K, 3)  # the two tangent rows of each transit
    terms = [(T2, F)]
    if drift is not None:  # the drift rows: J_s e(t_k) + J_e e(t_e)
        terms = [
            (np.vstack([T2, T]), np.vstack([F, drift.J_s])),
            (
                np.vstack([np.zeros_like(T2), errors_e.motion_transfer]),
                np.vstack([np.zeros_like(F), drift.J_e]),
            ),
        ]
    return smoothing_error_factors(terms)


def symmetrize(a):
    return 0.5 * (a + a.T)


def check_alignment_inputs(transits, cluster):
    if not isinstance(transits, MatchedTransits):
        raise InputError(f"transits must be MatchedTransits, got {type(transits).__name__}")
    if not isinstance(cluster, ClusterAttitudeModel):
        raise InputError(f"cluster must be a ClusterAttitudeModel, got {type(cluster).__name__}")
