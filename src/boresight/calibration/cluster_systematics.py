"""Systematic errors of the fused cluster attitude: mount errors, tracker time tags, slow tracker errors.

The white noise of the heads reaches the alignment through the smoothed cluster attitude and its
error model (:mod:`.attitude_errors`). Three further error sources are *common* to many samples and
cannot average down over a scan; each is written here as a set of unit-variance factors ``z``
acting on the raw fused samples,

    δa_j = D_j z,    z ~ N(0, I_r),    D_j of shape (3, r)  (A axes, error convention of
                                                             ``docs/conventions.md``)          (C1)

so that every covariance built from the cluster error model carries them (the alignment's Σ, the
window covariances, the reconstruction).

* **Mount errors.** The fused sample is the information-weighted mean of the heads' views of A,
  ``δa_j = Σ_p F_pj ε_p`` with ``F_pj = M_j⁻¹ W_p`` for the heads used at j (``W_p = R_p⁻¹``,
  ``M_j = Σ_p W_p``, :mod:`.cluster_attitude`). ``ε`` (the error of the estimated mounts, joint
  covariance :attr:`MountEstimate.cov_joint`) is the same at every sample, so the fused attitude
  inherits a bias that changes only when the set of valid heads changes.
* **Time-tag offsets.** A head whose time tags are late by δt_p reports at t the attitude of
  t − δt_p: its view of A is off by ``ω_A(t) δt_p`` (first order). Given a prior σ per head.
* **Slow head errors** (thermo-elastic, field-of-view): a rotation ``s_p(t)`` in T_p axes per head,
  modelled as a stationary process with a declared 1σ per axis and an exponential correlation
  ``exp(−|Δt|/τ)``, expanded over the data span in its Karhunen-Loève modes (eigenvectors of the
  covariance on a grid; modes kept until 99.9 % of the variance, at most 16 per axis: the
  covariance is reproduced to 2.4 % at τ = the span and < 1 % for τ ≥ 3 spans (measured in the
  tests); faster errors
  average down over the scan like white noise and belong in the heads' white σ). A head may declare
  parts of its slow error with their own spectrum instead (:class:`SlowErrorTerms`): an
  orbit-periodic (thermal) term, covariance ``σ_P² cos(2π Δt / P)`` (a sinusoid of random phase),
  and a field-of-view term, a smooth function of the head's boresight direction ``a(t)`` on the sky
  with covariance ``σ_F² exp(−|a(t) − a(t')|² / (2 L²))`` evaluated along the head's own boresight
  path; the rest of the bound keeps the exponential model. Such terms are nearly constant over a
  scan: an exponential process of the same 1σ puts too little of its variance into the scan mean,
  which is what the mounts absorb (docs/accuracy.md, the q_TA of a head that pairs with two others).

The last two perturb the heads' *data*, and the mounts are estimated from the same data: a
perturbation ``c_p(t)`` of head p's view of A (A axes) moves the linearised mount solution by
``x = −N⁺ b(c)`` (the reduced normal equations and the gauge of :mod:`.mounts`), and the fused sample
then moves by ``M_j⁻¹ Σ_p W_p (c_pj + x_p)``. A perturbation common to all heads passes unchanged; a
constant per-head bias is absorbed by the mounts except for its gauge mean (the definition of A).
:func:`head_perturbation_response` computes this linear map exactly; the tests check it against
re-solving the mounts and the fusion on perturbed data.
"""

from dataclasses import dataclass

import numpy as np

from ..attitude import dcm_from_quat
from ..errors import InputError
from .cluster_attitude import head_weights
from .mounts import gauge_jacobian, kkt_matrix, mount_normal

__all__ = [
    "ClusterSystematics",
    "SlowErrorTerms",
    "cluster_systematics",
    "fusion_weights",
    "head_perturbation_response",
    "kernel_modes",
    "kl_modes",
    "mount_factor_matrix",
    "slow_error_modes",
]

_KL_VARIANCE = 0.999  # fraction of a slow error's variance over the data span kept in its modes
_KL_MAX_MODES = 16
_KL_GRID = 200


@dataclass(frozen=True)
class ClusterSystematics:
    """Unit-variance factors of the systematic errors of the raw fused samples, Eq. (C1).

    Attributes
    ----------
    D : ndarray, shape (N, 3, r)
        ``δa_j = D_j z``, z ~ N(0, I_r) [rad, A axes], at the N raw fused samples of the model.
    mount_factors : ndarray, shape (3H, r)
        ``ε = X z``: the same factors' effect on the errors of the estimated mounts (each head's
        view of A, :attr:`MountEstimate.cov` convention, signs consistent with ``D``): the mount
        solve's own noise, and the part of the time tags and slow errors the mounts absorb.
    groups : dict
        ``name -> slice`` of the factor columns of each source (``"mounts"``, ``"time_tags"``,
        ``"slow_errors"``); a source that is absent has an empty slice.
    """

    D: np.ndarray
    mount_factors: np.ndarray
    groups: dict

    @property
    def rank(self):
        return int(self.D.shape[-1])


def _weights(q_TA, sigma_cross, sigma_roll):
    q_TA = np.asarray(q_TA, dtype=np.float64)
    H = q_TA.shape[0]
    sc = np.broadcast_to(np.asarray(sigma_cross, dtype=np.float64), (H,))
    sr = np.broadcast_to(np.asarray(sigma_roll, dtype=np.float64), (H,))
    return head_weights(q_TA, sc, sr)


def fusion_weights(q_TA, used, sigma_cross, sigma_roll, *, boresights_only=False):
    """``F_pj = M_j⁻¹ W_p`` for the heads used at sample j (zero otherwise), shape (H, N, 3, 3).

    ``used`` (H, N) are the heads that entered each fused sample; samples with no head give zeros.
    ``boresights_only``: the paper's limited fusion (:func:`~.cluster_attitude.fuse_boresights`),
    where head p contributes only the direction of its boresight a_p: ``W_p = (I − a_p a_pᵀ)/σc²``.
    """
    used = np.asarray(used, dtype=bool)
    if boresights_only:
        a = dcm_from_quat(np.asarray(q_TA, dtype=np.float64))[:, 0, :]  # boresights in A
        sc = np.broadcast_to(np.asarray(sigma_cross, dtype=np.float64), (a.shape[0],))
        W = (np.eye(3) - a[:, :, None] * a[:, None, :]) / sc[:, None, None] ** 2
    else:
        W = _weights(q_TA, sigma_cross, sigma_roll)
    Wm = np.where(used[..., None, None], W[:, None], 0.0)
    M = Wm.sum(axis=0)
    ok = used.sum(axis=0) > 0
    Minv = np.zeros_like(M)
    Minv[ok] = np.linalg.inv(M[ok])
    return np.einsum("nij,hnjk->hnik", Minv, Wm)


def head_perturbation_response(
    q_TA, q_BA, used, sigma_cross, sigma_roll, c, *, out_used=None, boresights_only=False
):
    """Change of the fused samples when each head's view of A is perturbed by ``c`` (module Notes).

    Parameters
    ----------
    q_TA, q_BA : array_like, shape (H, 4)
        The estimated mounts (:class:`~.mounts.MountEstimate`), the linearisation point.
    used : array_like of bool, shape (H, N)
        Heads used in the mount solve and the fusion at each sample.
    sigma_cross, sigma_roll : array_like, shape (H,)
        Head noise 1σ [rad].
    c : array_like, shape (H, N, 3, r)
        r perturbations of each head's view ``q_AI^(p)`` [rad, A axes, left].
    out_used, boresights_only
        The fusion whose samples are returned (default: the full fusion of ``used``), e.g. the
        limited one (:func:`fusion_weights`); the mounts are always those of the full solve.

    Returns
    -------
    fused : ndarray, shape (N, 3, r)
        First-order change of the fused sample (A axes) after the mounts are re-solved.
    mounts : ndarray, shape (H, 3, r)
        The change of the mount corrections (the part of the perturbation they absorb).
    """
    used = np.asarray(used, dtype=bool)
    c = np.asarray(c, dtype=np.float64)
    H, N = used.shape
    if c.ndim != 4 or c.shape[:3] != (H, N, 3):
        raise InputError(f"expected c of shape ({H}, {N}, 3, r), got {c.shape}")
    W = _weights(q_TA, sigma_cross, sigma_roll)
    cols = np.flatnonzero(used.sum(axis=0) >= 2)
    use = used[:, cols]
    Nmat, _ = mount_normal(use, W, np.zeros((H, cols.size, 3)))
    G = gauge_jacobian(np.asarray(q_BA, dtype=np.float64)).transpose(1, 0, 2).reshape(3, 3 * H)
    F = fusion_weights(q_TA, used, sigma_cross, sigma_roll)  # (H, N, 3, 3)
    cc = c[:, cols]  # (H, m, 3, r)
    fused = np.einsum("hmij,hmjr->mir", F[:, cols], cc)  # weighted mean of the perturbations
    Wc = np.einsum("hij,hmjr->hmir", W, cc - fused[None])
    b = np.einsum("hm,hmir->hir", use.astype(float), Wc).reshape(3 * H, -1)
    rhs = np.concatenate([-b, np.zeros((3, b.shape[1]))])
    x = np.linalg.solve(kkt_matrix(Nmat, G), rhs)[: 3 * H].reshape(H, 3, -1)
    if out_used is not None or boresights_only:
        F = fusion_weights(q_TA, used if out_used is None else out_used, sigma_cross, sigma_roll,
                           boresights_only=boresights_only)  # fmt: skip
    return np.einsum("hnij,hnjr->nir", F, c + x[:, None]), x


def kl_modes(t, tau, *, variance=_KL_VARIANCE, max_modes=_KL_MAX_MODES, grid=_KL_GRID):
    """Karhunen-Loève modes of a unit-variance process with correlation exp(−|Δt|/τ) at times t.

    Returns an array (N, m): ``x(t) ≈ Φ z``, z ~ N(0, I_m), with the m leading modes that hold the
    fraction ``variance`` of the process variance over [t.min(), t.max()] (at most ``max_modes``).
    """
    t = np.asarray(t, dtype=np.float64)
    if not (np.isfinite(tau) and tau > 0):
        raise InputError(f"the correlation time of a slow error must be > 0 s, got {tau!r}")
    tg = np.linspace(t.min(), t.max(), min(grid, max(2, t.size)))
    C = np.exp(-np.abs(tg[:, None] - tg[None, :]) / tau)
    lam, vec = np.linalg.eigh(C)
    lam, vec = np.clip(lam[::-1], 0.0, None), vec[:, ::-1]
    m = int(np.searchsorted(np.cumsum(lam) / lam.sum(), variance) + 1)
    m = min(m, max_modes, lam.size)
    modes = vec[:, :m] * np.sqrt(lam[:m])
    return np.stack([np.interp(t, tg, modes[:, i]) for i in range(m)], axis=-1)


@dataclass(frozen=True)
class SlowErrorTerms:
    """Parts of the heads' slow errors declared with their own spectrum (module Notes), per head (H,).

    Attributes
    ----------
    periodic_sigma : array_like, shape (H,)
        1σ per T axis [rad] of an orbit-periodic term (a sinusoid of amplitude √2 σ, random phase).
    period_s : array_like, shape (H,)
        Its period [s] (> 0 where ``periodic_sigma`` > 0).
    fov_sigma : array_like, shape (H,)
        1σ per T axis [rad] of a field-of-view term (a smooth function of the boresight direction).
    fov_correlation_rad : array_like, shape (H,)
        Its correlation length L on the sky [rad] (> 0 where ``fov_sigma`` > 0).
    boresight_I : array_like, shape (H, N, 3), optional
        Each head's boresight direction at the samples (NaN where unknown): needed for the
        field-of-view term, whose correlation follows the boresight's path, not the time.
    """

    periodic_sigma: object
    period_s: object
    fov_sigma: object
    fov_correlation_rad: object
    boresight_I: object = None

    def has_terms(self, p):
        return bool(np.asarray(self.periodic_sigma)[p] > 0 or np.asarray(self.fov_sigma)[p] > 0)


def kernel_modes(t, tg, K, *, variance=_KL_VARIANCE, max_modes=_KL_MAX_MODES):
    """Modes (N, m) [units of √K] of a covariance ``K`` given on the grid ``tg``, interpolated to ``t``:
    the leading eigenvectors holding the fraction ``variance`` of its trace (at most ``max_modes``)."""
    lam, vec = np.linalg.eigh(0.5 * (K + K.T))
    lam, vec = np.clip(lam[::-1], 0.0, None), vec[:, ::-1]
    if not lam.sum() > 0:
        return np.zeros((np.size(t), 0))
    m = int(np.searchsorted(np.cumsum(lam) / lam.sum(), variance) + 1)
    m = min(m, max_modes, lam.size)
    modes = vec[:, :m] * np.sqrt(lam[:m])
    return np.stack([np.interp(t, tg, modes[:, i]) for i in range(m)], axis=-1)


def slow_error_modes(
    t,
    sigma_exp,
    tau,
    *,
    periodic_sigma=0.0,
    period_s=None,
    fov_sigma=0.0,
    fov_correlation_rad=None,
    boresight_I=None,
    grid=_KL_GRID,
):
    """Modes (N, m) [rad] of one head-axis slow error: exponential + periodic + field-of-view (Notes).

    ``sigma_exp``, ``periodic_sigma``, ``fov_sigma`` are 1σ [rad]; ``boresight_I`` (N, 3) the head's
    boresight at ``t`` (NaN where unknown; needed when ``fov_sigma`` > 0).
    """
    t = np.asarray(t, dtype=np.float64)
    tg = np.linspace(t.min(), t.max(), min(grid, max(2, t.size)))
    dt = tg[:, None] - tg[None, :]
    K = np.zeros((tg.size, tg.size))
    if sigma_exp > 0:
        if not (np.isfinite(tau) and tau > 0):
            raise InputError(f"the correlation time of a slow error must be > 0 s, got {tau!r}")
        K += sigma_exp**2 * np.exp(-np.abs(dt) / tau)
    if periodic_sigma > 0:
        if not (period_s is not None and np.isfinite(period_s) and period_s > 0):
            raise InputError(f"a periodic slow error needs a period > 0 s, got {period_s!r}")
        K += periodic_sigma**2 * np.cos(2.0 * np.pi * dt / period_s)
    if fov_sigma > 0:
        L = fov_correlation_rad
        if not (L is not None and np.isfinite(L) and L > 0):
            raise InputError(f"a field-of-view slow error needs a correlation length > 0, got {L!r}")
        a = None if boresight_I is None else np.asarray(boresight_I, dtype=np.float64)
        ok = np.zeros(t.size, bool) if a is None else np.all(np.isfinite(a), axis=-1)
        if ok.sum() < 2:
            raise InputError("a field-of-view slow error needs the head's boresight at two samples or more")
        ag = np.stack([np.interp(tg, t[ok], a[ok, i]) for i in range(3)], axis=-1)
        ag /= np.linalg.norm(ag, axis=-1, keepdims=True)
        d2 = np.sum((ag[:, None, :] - ag[None, :, :]) ** 2, axis=-1)
        K += fov_sigma**2 * np.exp(-d2 / (2.0 * L**2))
    return kernel_modes(t, tg, K)


def mount_factor_matrix(mounts):
    """``L_m`` (3H × 3H) with ``ε = L_m z``, z ~ N(0, I): a square root of ``mounts.cov_joint``."""
    cov = mounts.cov_joint
    w, v = np.linalg.eigh(0.5 * (cov + cov.T))
    return v * np.sqrt(np.clip(w, 0.0, None))


def cluster_systematics(
    t,
    mounts,
    used,
    sigma_cross,
    sigma_roll,
    *,
    omega_A=None,
    time_tag_sigma_s=None,
    time_tag_common_sigma_s=0.0,
    slow_sigma_T=None,
    slow_tau_s=None,
    slow_terms=None,
    out_used=None,
    boresights_only=False,
):
    """The factors D of Eq. (C1) at the raw fused samples.

    Parameters
    ----------
    t : array_like, shape (N,)
        Fused sample times [s].
    mounts : MountEstimate
        Estimated mounts of the H used heads (their ``cov_joint`` gives the mount factors).
    used : array_like of bool, shape (H, N)
        Heads in each fused sample.
    sigma_cross, sigma_roll : array_like, shape (H,)
        Head white-noise 1σ [rad].
    omega_A : array_like, shape (N, 3), optional
        Cluster rate [rad/s, A axes] at the samples (needed with ``time_tag_sigma_s``).
    time_tag_sigma_s : array_like, shape (H,), optional
        Prior 1σ of each head's own time-tag offset [s] (independent between heads).
    time_tag_common_sigma_s : float
        Prior 1σ of an offset common to all heads [s] (e.g. a shared time-stamping unit): it passes
        the mount solve unchanged and shifts A itself.
    slow_sigma_T : array_like, shape (H, 3), optional
        1σ of each head's slow error per T axis [rad].
    slow_tau_s : array_like, shape (H,), optional
        Correlation time of each head's slow error [s].
    slow_terms : SlowErrorTerms, optional
        Parts of the slow errors with their own spectrum (periodic, field-of-view), on top of the
        exponential part ``slow_sigma_T``; a head without them keeps the exponential modes only.
    out_used, boresights_only
        The fusion the factors are for (default: the full fusion of ``used``; the paper's limited
        one with ``boresights_only`` and its own ``out_used``): :func:`head_perturbation_response`.

    Returns
    -------
    ClusterSystematics
    """
    t = np.asarray(t, dtype=np.float64)
    used = np.asarray(used, dtype=bool)
    H, N = used.shape
    F = fusion_weights(
        mounts.q_TA, used if out_used is None else out_used, sigma_cross, sigma_roll,
        boresights_only=boresights_only,
    )  # fmt: skip
    blocks, groups, k = [], {}, 0
    L = mount_factor_matrix(mounts).reshape(H, 3, -1)  # ε = L z
    blocks.append(np.einsum("hnij,hjr->nir", F, L))
    mount_blocks = [L.reshape(3 * H, -1)]
    groups["mounts"] = slice(k, k + L.shape[-1])
    k += L.shape[-1]
    perturb = []  # per-head data perturbations c (H, N, 3, r_i), through the mount response
    names = []
    own = time_tag_sigma_s is not None and np.any(np.asarray(time_tag_sigma_s) > 0)
    if own or time_tag_common_sigma_s > 0:
        if omega_A is None:
            raise InputError("time-tag factors need the cluster rate omega_A at the samples")
        w = np.asarray(omega_A, dtype=np.float64)
        s = np.broadcast_to(np.asarray(0.0 if not own else time_tag_sigma_s, dtype=np.float64), (H,))
        c = np.zeros((H, N, 3, H + 1))
        for p in range(H):
            c[p, :, :, p] = w * s[p]
        c[:, :, :, H] = w * float(time_tag_common_sigma_s)  # one offset shared by every head
        keep = np.flatnonzero(np.r_[s, time_tag_common_sigma_s] > 0)
        perturb.append(c[..., keep])
        names.append("time_tags")
    extra = slow_terms is not None and any(slow_terms.has_terms(p) for p in range(H))
    if extra or (slow_sigma_T is not None and np.any(np.asarray(slow_sigma_T) > 0)):
        sig = np.broadcast_to(
            np.asarray(0.0 if slow_sigma_T is None else slow_sigma_T, dtype=np.float64), (H, 3)
        )
        tau = np.broadcast_to(np.asarray(1.0 if slow_tau_s is None else slow_tau_s, dtype=np.float64), (H,))
        C_AT = np.swapaxes(dcm_from_quat(mounts.q_TA), -1, -2)
        cols = []
        modes = {}  # one exponential expansion per τ
        for p in range(H):
            own = extra and slow_terms.has_terms(p)
            for a in range(3):
                if own:  # the head's declared spectrum: exponential part + periodic + field of view
                    g = {
                        k: float(np.asarray(getattr(slow_terms, k))[p])
                        for k in ("periodic_sigma", "period_s", "fov_sigma", "fov_correlation_rad")
                    }
                    b = None if slow_terms.boresight_I is None else np.asarray(slow_terms.boresight_I)[p]
                    phi = slow_error_modes(t, sig[p, a], float(tau[p]), boresight_I=b, **g)
                elif sig[p, a] > 0:
                    if float(tau[p]) not in modes:
                        modes[float(tau[p])] = kl_modes(t, float(tau[p]))
                    phi = sig[p, a] * modes[float(tau[p])]  # (N, m)
                else:
                    continue
                cp = np.zeros((H, N, 3, phi.shape[1]))
                cp[p] = C_AT[p][None, :, a, None] * phi[:, None, :]
                cols.append(cp)
        perturb.append(np.concatenate(cols, axis=-1))
        names.append("slow_errors")
    for name in ("time_tags", "slow_errors"):
        groups.setdefault(name, slice(k, k))
    for name, c in zip(names, perturb, strict=True):
        fused, x = head_perturbation_response(
            mounts.q_TA, mounts.q_BA, used, sigma_cross, sigma_roll, c,
            out_used=out_used, boresights_only=boresights_only,
        )  # fmt: skip
        blocks.append(fused)
        mount_blocks.append(x.reshape(3 * H, -1))
        groups[name] = slice(k, k + c.shape[-1])
        k += c.shape[-1]
    return ClusterSystematics(
        D=np.concatenate(blocks, axis=-1), mount_factors=np.concatenate(mount_blocks, axis=-1), groups=groups
    )
