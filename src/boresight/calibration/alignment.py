"""Alignment of the telescope CCD frame V to the star-tracker cluster A ([SB] Sec. 5-6).

The measurement model (Eqs. (A1)-(A3) of :mod:`.alignment_model`: ``y = G δ + ε``, ``Σ = diag(σ_k² I₂)
+ M P Mᵀ + L Lᵀ``) holds the centroid noise, the white error of the smoothed cluster attitude and
its systematic errors (head mounts, time tags, slow head errors: :mod:`.cluster_systematics`). The
column drifts add rows of Eq. (D1) of :mod:`.drift`.

Estimators
----------
* :func:`solve_alignment` (direct solve over all transits, the whole ~15° base): initial q_VA from
  QUEST over all pairs (u_V,k, w_k); then Gauss-Newton with generalised least squares,
  ``δ̂ = (Gᵀ Σ⁻¹ G)⁻¹ Gᵀ Σ⁻¹ y``, ``q_VA ← compose(quat_from_rotvec(δ̂), q_VA)``, until the step is
  below a tolerance; covariance ``(Gᵀ Σ⁻¹ G)⁻¹``. With ``drift_geometry`` the drifts are solved
  with the positions (they inform the roll about the line of sight). ``weighting="wls"`` ignores
  the correlations (weights 1/σ_k²) and reports the exact sandwich ``A Gᵀ D⁻¹ Σ D⁻¹ G A``,
  ``A = (Gᵀ D⁻¹ G)⁻¹``, next to the naive ``A``.
* :func:`alignment_from_windows` (the paper's route, [SB] Sec. 6): each window gives
  ``q_VA,i = compose(q_VI(t_c,i), conj(q_AI(t_c,i)))`` (by Eq. (W1) of :mod:`.windows` this is the
  Wahba solution of the window's pairs (u_V,k, w_k)); the mean on SO(3) with weights
  ``W_i = P̄ P_i⁻¹``, ``P̄ = (Σ P_i⁻¹)⁻¹``. Linearised, each window estimate is
  ``δ_i = P_i Σ_{k∈i} G_kᵀ y_k / σ_k²``, so the mean is ``δ̄ = T y`` with
  ``T_k = Σ_{i∋k} W_i P_i G_kᵀ / σ_k² = m_k P̄ G_kᵀ / σ_k²`` (m_k: windows containing star k). Its
  honest covariance is ``T Σ Tᵀ`` (shared stars and shared A errors included); the naive ``P̄``
  is n times too small.
* :func:`head_rotations`: the gauge-free ``q_VT_p`` (V relative to each head) with their joint
  covariance, from the direct solve and the mounts.
* :func:`q_SA_from`: the telescope frame S relative to A, for an S *declared* through q_VS with its
  σ (the star data observe V and A, not S: ``docs/roll_observability.md``).
"""

from dataclasses import dataclass

import numpy as np

from ..attitude import canonical, compose, conj, dcm_from_quat, quat_from_rotvec, rotate, rotvec_from_quat
from ..attitude.wahba import quest
from ..errors import InputError
from .alignment_model import (
    TiltTwistSigmas,
    check_alignment_inputs,
    covariance_operator,
    symmetrize,
    systematic_rows,
    tangent_model,
)
from .windows import WindowAttitudes

__all__ = [
    "AlignmentEstimate",
    "HeadRotations",
    "alignment_from_windows",
    "head_rotations",
    "q_SA_from",
    "solve_alignment",
]


@dataclass(frozen=True)
class AlignmentEstimate(TiltTwistSigmas):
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
    cross_factors : ndarray, shape (3, r) or None
        ``Cov(e, z)`` of the estimate's error ``e`` (V axes) with the cluster model's systematic
        factors z (:mod:`.cluster_systematics`; columns in its ``groups``): what ties q_VA to the
        errors of the head mounts, for the gauge-free products q_VT_p. None for the windows route.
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
    cross_factors: np.ndarray | None = None


def solve_alignment(
    transits,
    cluster,
    *,
    q_VA0=None,
    weighting="gls",
    n_iter=10,
    errors=None,
    include_cluster_errors=True,
    drift_geometry=None,
    tol=1e-10,
):
    """Direct solve for q_VA over all transits of the scan (GLS on Eq. (A3) of :mod:`.alignment_model`).

    Parameters
    ----------
    transits : MatchedTransits
        Identified transits; ``usable = False`` ones are left out.
    cluster : ClusterAttitudeModel
        Smoothed cluster attitude and its error model (systematic factors included).
    q_VA0 : array_like, shape (4,), optional
        Initial alignment (default: QUEST over all pairs (u_V,k, C_AI(t_k) u_I,k)).
    weighting : {"gls", "wls"}
        Full covariance (A3) or per-transit weights 1/σ² with the honest sandwich covariance.
    n_iter : int
        Cap on the Gauss-Newton iterations (1-20); the loop ends when the step is below ``tol``
        and warns (:class:`~boresight.errors.ConvergenceWarning`) if the cap is reached first.
    errors : SmoothedAttitudeErrors, optional
        Precomputed cluster error model at the used transits' times (Monte Carlo reuse).
    include_cluster_errors : bool
        False drops the A term from Σ (for studies; the covariance is then not honest).
    drift_geometry : TelescopeGeometry, optional
        With the nominal geometry, the column drifts are solved with the positions (Eq. (D1) of
        :mod:`.drift`): they add information on the roll about the line of sight. Default: positions
        only (the lever arm of the scan).
    tol : float
        Gauss-Newton step [rad] that counts as converged.

    Returns
    -------
    AlignmentEstimate
        ``method`` is ``"gls"``, ``"wls"`` or ``"gls+drift"``; ``chi2``/``dof`` over all rows used.
    """
    import warnings

    from ..errors import ConvergenceWarning
    from .drift import drift_rows

    check_alignment_inputs(transits, cluster)
    if weighting not in ("gls", "wls"):
        raise InputError(f"weighting must be 'gls' or 'wls', got {weighting!r}")
    if not (isinstance(n_iter, (int, np.integer)) and 1 <= n_iter <= 20):
        raise InputError(f"n_iter must be an integer in 1..20, got {n_iter!r}")
    if drift_geometry is not None and weighting != "gls":
        raise InputError("the drift rows are solved by GLS only (weighting='gls')")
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
    factor, errors_e, step = None, None, np.inf

    def linearise(q):
        p = rotate(q, w_A)
        E, G = tangent_model(p)
        y = np.einsum("kia,ki->ka", E, u_V - p).reshape(-1)
        Gf = G.reshape(2 * K, 3)
        dr = None
        if drift_geometry is not None:
            dr = drift_rows(transits, cluster.q_AI, drift_geometry, q)
            y = np.concatenate([y, dr.residual])
            Gf = np.vstack([Gf, dr.A])
        return G, y, Gf, dr

    def covariance(G, q, dr):
        nonlocal errors_e
        if dr is not None and errors is not None and errors_e is None:
            errors_e = cluster.errors(dr.t_e)
        return covariance_operator(G, sig, dcm_from_quat(q), errors, drift=dr, errors_e=errors_e)

    iterations = 0
    for iterations in range(1, int(n_iter) + 1):  # noqa: B007
        G, y, Gf, dr = linearise(q)
        if weighting == "gls":
            if factor is None:  # Σ depends on the geometry only to ~1e-5: built once
                factor = covariance(G, q, dr)
            SiG = factor.solve(Gf)
            delta = np.linalg.solve(Gf.T @ SiG, SiG.T @ y)
        else:
            WG = Gf / s2[:, None]
            delta = np.linalg.solve(Gf.T @ WG, WG.T @ y)
        q = compose(quat_from_rotvec(delta), q)
        step = float(np.linalg.norm(delta))
        if step <= tol:
            break
    else:
        warnings.warn(
            f"solve_alignment: Gauss-Newton step {step:.3g} rad after {n_iter} iterations (tol {tol:g});"
            " the estimate may be off: check the identified transits",
            ConvergenceWarning,
            stacklevel=2,
        )
    G, y, Gf, dr = linearise(q)
    if factor is None:  # WLS: Σ at the final geometry, for the sandwich and χ²
        factor = covariance(G, q, dr)
    SiG = factor.solve(Gf)
    chi2 = factor.quad(y)
    if weighting == "gls":
        cov = np.linalg.inv(Gf.T @ SiG)
        cov_naive = cov
        gain = cov @ SiG.T  # δ̂ = gain y
    else:
        WG = Gf / s2[:, None]
        Ainv = np.linalg.inv(Gf.T @ WG)
        cov_naive = Ainv
        cov = Ainv @ (WG.T @ factor.matvec(WG)) @ Ainv
        gain = Ainv @ WG.T
    cross = None
    if errors is not None:  # error = truth − estimate = −gain (L z + n): Cov(e, z) = −gain L
        cross = -gain @ systematic_rows(G, dcm_from_quat(q), errors, drift=dr, errors_e=errors_e)
    q = q if q[0] >= 0 else -q
    return AlignmentEstimate(
        q_VA=q,
        cov=symmetrize(cov),
        cov_naive=symmetrize(cov_naive),
        method="gls+drift" if dr is not None else weighting,
        chi2=chi2,
        dof=y.size - 3,
        n_used=int(K),
        iterations=int(iterations),
        cross_factors=cross,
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
    check_alignment_inputs(transits, cluster)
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
    Sigma = covariance_operator(G, sig, dcm_from_quat(q), errors)
    cov = Sigma.sandwich(Tf)
    y = np.einsum("kia,ki->ka", tangent_model(p)[0], transits.u_V[use] - p).reshape(-1)
    chi2 = Sigma.quad(y)
    q = q if q[0] >= 0 else -q
    return AlignmentEstimate(
        q_VA=q,
        cov=symmetrize(cov),
        cov_naive=symmetrize(cov_naive),
        method="windows",
        chi2=chi2,
        dof=2 * int(use.size) - 3,
        n_used=int(use.size),
        n_windows=int(ok.size),
    )


def q_SA_from(alignment, q_VS, cov_VS):
    """``q_SA = compose(conj(q_VS), q_VA)`` with S defined by a declared q_VS, and its covariance.

    The star data do not observe S (only V and A); S enters through ``q_VS`` — e.g. the ground
    calibration of the CCD in the telescope — with its declared covariance ``cov_VS`` [rad², V
    axes]. ``δ_SA = C_SV (δ_VA − δ_VS)``, so ``cov_SA = C_SV (cov_VA + cov_VS) C_SVᵀ`` [rad², S axes].
    """
    if not isinstance(alignment, AlignmentEstimate):
        raise InputError("q_SA_from needs an AlignmentEstimate")
    q_VS = np.asarray(q_VS, dtype=np.float64)
    q_SA = compose(conj(q_VS), alignment.q_VA)
    q_SA = q_SA if q_SA[0] >= 0 else -q_SA
    C_SV = dcm_from_quat(q_VS).T
    cov = C_SV @ (alignment.cov + np.asarray(cov_VS, dtype=np.float64)) @ C_SV.T
    return q_SA, symmetrize(cov)


@dataclass(frozen=True)
class HeadRotations:
    """The gauge-free products ``q_VT_p = compose(q_VA, conj(q_TA_p))``: the CCD frame V relative to
    each head's frame T_p, free of the definition of A (which heads were used, how A is averaged).

    Attributes
    ----------
    heads : tuple of int
        Head indices, in the order of the arrays.
    q_VT : ndarray, shape (H, 4)
    cov : ndarray, shape (H, 3, 3)
        Covariance [rad², V axes] of each ``e_VT_p = e_VA + C_VA ε_p`` (ε_p the error of the
        head's view of A: the mount solve's noise and the time-tag and slow-error parts it absorbed).
    cov_joint : ndarray, shape (3H, 3H)
        Joint covariance of (e_VT_1, ..., e_VT_H): correlated through q_VA and the mount solve.
    """

    heads: tuple
    q_VT: np.ndarray
    cov: np.ndarray
    cov_joint: np.ndarray


def head_rotations(alignment, mounts, heads, systematics):
    """q_VT_p of every used head with the joint covariance (class :class:`HeadRotations`).

    Parameters
    ----------
    alignment : AlignmentEstimate
        A direct solve whose cluster model carried the systematic factors (``cross_factors``).
    mounts : MountEstimate
        The mounts of the same heads, in the same order.
    heads : sequence of int
        Head indices (for the report).
    systematics : ClusterSystematics
        The factors of that cluster model (``mount_factors``: ε = X z, every source).
    """
    if alignment.cross_factors is None:
        raise InputError("head_rotations needs a direct alignment solved with the systematic factors")
    H = len(heads)
    C_VA = dcm_from_quat(alignment.q_VA)
    q_VT = canonical(compose(alignment.q_VA[None], conj(mounts.q_TA)))
    X_m = systematics.mount_factors  # ε = X_m z: the mount errors, every source
    X = alignment.cross_factors @ X_m.T  # Cov(e_VA, ε) (3, 3H)
    Cb = np.kron(np.eye(H), C_VA)  # ε (A axes) → V axes, head by head
    J = np.tile(np.eye(3), (H, 1))  # each e_VT_p carries e_VA
    cov_joint = J @ alignment.cov @ J.T + Cb @ (X_m @ X_m.T) @ Cb.T + J @ X @ Cb.T + Cb @ X.T @ J.T
    cov_joint = symmetrize(cov_joint)
    blocks = cov_joint.reshape(H, 3, H, 3)[np.arange(H), :, np.arange(H), :]
    return HeadRotations(heads=tuple(int(h) for h in heads), q_VT=q_VT, cov=blocks, cov_joint=cov_joint)
