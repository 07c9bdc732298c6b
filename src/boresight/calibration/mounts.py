"""Per-head star-tracker mounts relative to the cluster frame A, from tracker data alone ([SB] Sec. 6).

Definitions (frames, A as the chordal mean of the heads' body frames, error convention) are those of
:mod:`.cluster_attitude`.

Mounts (:func:`estimate_mounts_gridded`). Unknowns: left corrections x_p (A axes) of
``C_{A B_p} ← C(x_p) C_{A B_p}``; nuisance: the per-sample attitude. Linearised at the current
estimate, head p at sample k has the residual ``r_pk + x_p − δ_k``; eliminating δ_k (Schur
complement, ``M_k = Σ_{p∈S_k} W_p``) gives normal equations ``N x = −b`` with
``N_pq = Σ_k [δ_pq W_p − W_p M_k⁻¹ W_q]`` over samples where p and q are both used and
``b_p = Σ_k W_p (r_pk − M_k⁻¹ Σ_q W_q r_qk)``. N has the 3-dimensional null space of a common
rotation (absolute A is not observable from relative data); it is fixed by the linearised
definition of A, ``Σ_p vec(q_{B_p A}) = 0`` (a KKT solve), then exactly by re-referencing
``q_{B_p A} ← compose(q_{B_p A}, conj(m))``, ``m = normalise(Σ_p q_{B_p A})`` (left multiplication
commutes with the sum, so the chordal mean becomes exactly the identity). The covariance of x is
the top-left block of the inverse KKT matrix. Iterated from the nominal mounts until the step is
below ``tol``. The normal matrix is full rank (bar the gauge) iff the overlap graph of the heads is
connected: each sample with heads p, q both valid measures their relative rotation in all 3 axes.
"""

import warnings
from dataclasses import dataclass

import numpy as np

from ..attitude import (
    canonical,
    compose,
    conj,
    quat_from_rotvec,
)
from ..attitude.kinematics import skew
from ..errors import ConvergenceWarning, InputError
from .cluster_attitude import fusion_gauss_newton, fusion_inputs, head_weights
from .head_samples import resample_heads

__all__ = [
    "ConsistentFusion",
    "MountEstimate",
    "estimate_mounts",
    "estimate_mounts_gridded",
    "head_groups",
    "mounts_without_inconsistent_samples",
]

_MOUNT_TOL = 1e-12  # rad: mount step that ends the outer iterations (statistical σ is ≥ 1e-8 rad)
MAX_REJECTION_ROUNDS = 3
"""Cap on the mount-solve and fusion rounds of :func:`mounts_without_inconsistent_samples`."""


@dataclass(frozen=True)
class MountEstimate:
    """Per-head mounts relative to the cluster frame A (H heads).

    Attributes
    ----------
    q_TA : ndarray, shape (H, 4)
        ``q_{T_p A} = compose(q_TB_nominal_p, q_BA_p)``, canonical; pass to :func:`fuse_heads`.
    q_BA : ndarray, shape (H, 4)
        The corrections ``q_{B_p A}``, canonical; their chordal mean is the identity (to rounding).
    cov : ndarray, shape (H, 3, 3)
        Covariance [rad²] of the error of ``q_{A T_p} = conj(q_TA_p)`` in A axes,
        ``ε_p = rotvec(compose(q_AT_true, conj(q_AT_est)))``: the error that head p's view of A
        inherits from its mount. In T_p axes the error of q_TA is ``−C_{T_p A} ε_p``.
    cov_joint : ndarray, shape (3H, 3H)
        Joint covariance of (ε_1, ..., ε_H); rank 3H − 3 (the definition of A fixes a common rotation).
    n_overlap : ndarray of int, shape (H, H)
        Samples at which heads p and q were both used (diagonal: samples used per head).
    n_samples : int
        Samples with ≥ 2 valid heads (the only ones that carry information).
    chi2 : float
        Σ of weighted squared residuals at the solution.
    dof : int
        Σ_k 3(n_k − 1) − 3(H − 1); ``chi2/dof`` near 1 confirms the noise σ.
    n_iter : int
        Outer (relinearisation) iterations.
    """

    q_TA: np.ndarray
    q_BA: np.ndarray
    cov: np.ndarray
    cov_joint: np.ndarray
    n_overlap: np.ndarray
    n_samples: int
    chi2: float
    dof: int
    n_iter: int


def head_groups(adj):
    """Connected groups of heads in a boolean overlap matrix (H, H), each sorted, ordered by first head."""
    from scipy.sparse.csgraph import connected_components

    n, labels = connected_components(np.asarray(adj, dtype=bool), directed=False)
    return [np.flatnonzero(labels == k).tolist() for k in range(n)]


def gauge_jacobian(q_BA):
    """∂ vec(q_{B_p A}) / ∂x_p for C_{A B_p} ← C(x_p) C_{A B_p}: −½ (q0 I − [v×]), shape (H, 3, 3)."""
    return -0.5 * (q_BA[:, 0, None, None] * np.eye(3) - skew(q_BA[:, 1:]))


def mount_normal(use, W, r):
    """Reduced normal matrix N (3H, 3H) and gradient b (3H,) of the mount corrections."""
    H = use.shape[0]
    Wm = np.where(use[..., None, None], W[:, None], 0.0)
    Minv = np.linalg.inv(Wm.sum(axis=0))
    u = use.astype(float)
    S = np.einsum("pm,qm,mij->pqij", u, u, Minv)
    blocks = -np.einsum("pij,pqjk,qkl->pqil", W, S, W)
    blocks[np.arange(H), np.arange(H)] += u.sum(axis=1)[:, None, None] * W
    s = np.einsum("hmij,hmj->mi", Wm, r)
    t = np.einsum("mij,mj->mi", Minv, s)
    b = np.einsum("hmij,hmj->hi", Wm, r - use[..., None] * t[None])
    return blocks.transpose(0, 2, 1, 3).reshape(3 * H, 3 * H), b.reshape(3 * H)


def kkt_matrix(Nmat, G):
    H3 = Nmat.shape[0]
    K = np.zeros((H3 + 3, H3 + 3))
    K[:H3, :H3] = Nmat
    K[:H3, H3:] = G.T
    K[H3:, :H3] = G
    return K


def estimate_mounts_gridded(
    q_TI, valid, q_TB_nominal, sigma_cross, sigma_roll, *, max_iter=10, tol=_MOUNT_TOL
):
    """Per-head corrections q_{B_p A} from tracker data on common samples (see module Notes).

    Parameters
    ----------
    q_TI : array_like, shape (H, N, 4)
        Head attitudes q_{T_p I} at common times (any signs; NaN allowed where not valid).
    valid : array_like of bool, shape (H, N)
        Head validity; only samples with ≥ 2 valid heads carry information.
    q_TB_nominal : array_like, shape (H, 4)
        Nominal mounts q_{T_p B}^nom (the linearisation starts there).
    sigma_cross, sigma_roll : float or array_like, shape (H,)
        Head noise 1σ [rad] (cross-boresight, about the boresight); the covariance assumes white noise.
    max_iter : int
        Cap on relinearisations (docs/reliability.md §21).
    tol : float
        Largest correction step [rad] that ends the iteration.

    Returns
    -------
    MountEstimate

    Raises
    ------
    InputError
        Bad inputs, or an overlap graph that is not connected (the message lists the groups of heads
        that never share a valid sample with each other: their relative mounts are unobservable).

    Warns
    -----
    ConvergenceWarning
        If the step is still above ``tol`` after ``max_iter`` relinearisations.
    """
    q, v, q_TB, sc, sr, _ = fusion_inputs(q_TI, valid, q_TB_nominal, sigma_cross, sigma_roll, "q_TB_nominal")
    H = v.shape[0]
    if H < 2:
        raise InputError(f"estimate_mounts needs at least 2 heads, got {H}")
    cols = np.flatnonzero(v.sum(axis=0) >= 2)
    use = v[:, cols]
    n_overlap = use.astype(np.int64) @ use.T.astype(np.int64)
    groups = head_groups(n_overlap > 0)
    if len(groups) > 1:
        raise InputError(
            "the heads' overlap graph is not connected: groups "
            + " | ".join("heads " + ", ".join(str(p) for p in g) for g in groups)
            + " never have a valid sample in common, so their relative mounts are unobservable;"
            " add data where heads of different groups are valid together"
        )
    q_BpI = compose(conj(q_TB)[:, None], q[:, cols])
    q_BA = np.tile([1.0, 0.0, 0.0, 0.0], (H, 1))
    n_iter, step = 0, np.inf
    for n_iter in range(1, max_iter + 1):  # noqa: B007
        q_TA = compose(q_TB, q_BA)
        W = head_weights(q_TA, sc, sr)
        _, r, _ = fusion_gauss_newton(compose(conj(q_BA)[:, None], q_BpI), use, W)
        Nmat, b = mount_normal(use, W, r)
        G = gauge_jacobian(q_BA).transpose(1, 0, 2).reshape(3, 3 * H)
        x = np.linalg.solve(kkt_matrix(Nmat, G), np.concatenate([-b, np.zeros(3)]))[: 3 * H].reshape(H, 3)
        q_AB = compose(quat_from_rotvec(x), conj(q_BA))
        q_BA = canonical(conj(q_AB))
        m = q_BA.sum(axis=0)
        q_BA = canonical(compose(q_BA, conj(m / np.linalg.norm(m))))
        step = float(np.max(np.linalg.norm(x, axis=-1)))
        if step <= tol:
            break
    else:
        warnings.warn(
            f"estimate_mounts: correction step {step:.3g} rad after {max_iter} iterations (tol {tol:g});"
            " check the nominal mounts and the noise σ",
            ConvergenceWarning,
            stacklevel=2,
        )
    q_TA = canonical(compose(q_TB, q_BA))
    W = head_weights(q_TA, sc, sr)
    _, r, _ = fusion_gauss_newton(compose(conj(q_BA)[:, None], q_BpI), use, W)
    Nmat, _ = mount_normal(use, W, r)
    G = gauge_jacobian(q_BA).transpose(1, 0, 2).reshape(3, 3 * H)
    cov_joint = np.linalg.inv(kkt_matrix(Nmat, G))[: 3 * H, : 3 * H]
    cov_joint = 0.5 * (cov_joint + cov_joint.T)
    Wm = np.where(use[..., None, None], W[:, None], 0.0)
    chi2 = float(np.einsum("hmi,hmij,hmj->", r, Wm, r))
    blocks = cov_joint.reshape(H, 3, H, 3)[np.arange(H), :, np.arange(H), :]
    return MountEstimate(
        q_TA=q_TA,
        q_BA=q_BA,
        cov=blocks,
        cov_joint=cov_joint,
        n_overlap=n_overlap,
        n_samples=int(cols.size),
        chi2=chi2,
        dof=int(3 * (use.sum() - cols.size) - 3 * (H - 1)),
        n_iter=n_iter,
    )


def estimate_mounts(
    t, t_heads, q_TI_heads, valid_heads, q_TB_nominal, sigma_cross, sigma_roll, *, max_gap, max_rate=None
):
    """Per-head corrections q_{B_p A} from each head's own series: resample onto ``t``, then solve.

    Parameters
    ----------
    t : array_like, shape (N,)
        Common sample times [s] at which the heads are compared (ideally the heads' own tags, so
        that no interpolation enters).
    t_heads, q_TI_heads, valid_heads : sequences of length H
        Per head: time tags [s] (K_p,), q_{T_p I} (K_p, 4), validity flags (K_p,).
    q_TB_nominal : array_like, shape (H, 4)
        Nominal mounts.
    sigma_cross, sigma_roll : float or array_like, shape (H,)
        Head noise 1σ [rad].
    max_gap, max_rate
        Passed to :func:`resample_heads`.

    Returns
    -------
    MountEstimate
        See :func:`estimate_mounts_gridded`.
    """
    q, v, _ = resample_heads(t_heads, q_TI_heads, valid_heads, t, max_gap=max_gap, max_rate=max_rate)
    return estimate_mounts_gridded(q, v, q_TB_nominal, sigma_cross, sigma_roll)


@dataclass(frozen=True, eq=False)
class ConsistentFusion:
    """Mounts and fusion with the inconsistent samples left out (:func:`mounts_without_inconsistent_samples`).

    Attributes
    ----------
    mounts : MountEstimate
        The mounts of the last round.
    fused : ClusterAttitude
        The fusion with those mounts, of the last round.
    valid : ndarray of bool, shape (H, N)
        The input validity less every inconsistent sample found.
    inconsistent : ndarray of bool, shape (N,)
        The samples left out (all rounds).
    n_rounds : int
        Rounds taken.
    converged : bool
        True when the last round found no new inconsistent sample.
    """

    mounts: MountEstimate
    fused: object
    valid: np.ndarray
    inconsistent: np.ndarray
    n_rounds: int
    converged: bool


def mounts_without_inconsistent_samples(
    q_TI,
    valid,
    q_TB_nominal,
    sigma_cross,
    sigma_roll,
    *,
    false_alarm,
    max_rounds=MAX_REJECTION_ROUNDS,
    before_round=None,
):
    """Solve the mounts and fuse; leave out the samples whose heads disagree, solve again until none is new.

    A fused sample whose heads disagree beyond χ²(3(n − 1)) at ``false_alarm``
    (:func:`~.cluster_model.inconsistent_samples`: an outlier the reader's spike test missed, e.g.
    next to a validity edge) is left out of the mount solve and the fusion, and the mounts are solved
    again without it (docs/reliability.md §13). The rounds stop when a round finds no new
    inconsistent sample (converged), or after ``max_rounds``.

    Parameters
    ----------
    q_TI, valid, q_TB_nominal, sigma_cross, sigma_roll
        As for :func:`estimate_mounts_gridded`.
    false_alarm : float
        False-alarm probability of the head-consistency test.
    max_rounds : int
        Cap on the rounds (docs/reliability.md §21).
    before_round : callable, optional
        ``before_round(valid, inconsistent)`` before each solve, e.g. to refuse samples whose heads
        no longer overlap (it raises to stop).

    Returns
    -------
    ConsistentFusion

    Warns
    -----
    ConvergenceWarning
        If round ``max_rounds`` still finds new inconsistent samples: they are left out of ``valid``
        (and counted in ``inconsistent``), but the returned mounts and fusion were solved with them.
    """
    from .cluster_attitude import fuse_heads
    from .cluster_model import inconsistent_samples

    if int(max_rounds) < 1:
        raise InputError(f"max_rounds must be ≥ 1, got {max_rounds}")
    vs = np.asarray(valid, dtype=bool)
    bad = np.zeros(vs.shape[-1], dtype=bool)
    converged, n_rounds, n_new = False, 0, 0
    for n_rounds in range(1, int(max_rounds) + 1):  # noqa: B007
        if before_round is not None:
            before_round(vs, bad)
        mounts = estimate_mounts_gridded(q_TI, vs, q_TB_nominal, sigma_cross, sigma_roll)
        fused = fuse_heads(q_TI, vs, mounts.q_TA, sigma_cross, sigma_roll)
        new = inconsistent_samples(fused, false_alarm)
        n_new = int(new.sum())
        if not n_new:
            converged = True
            break
        bad |= new
        vs = vs & ~bad[None]
    if not converged:
        warnings.warn(
            f"head-consistency rejection: round {n_rounds} of {n_rounds} still found {n_new} inconsistent"
            " sample(s); they are left out, but the mounts and the fusion were solved with them"
            " (check the heads' mounts, noise σ and invalid flags)",
            ConvergenceWarning,
            stacklevel=2,
        )
    return ConsistentFusion(
        mounts=mounts, fused=fused, valid=vs, inconsistent=bad, n_rounds=n_rounds, converged=converged
    )
