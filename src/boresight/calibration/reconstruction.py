"""A-posteriori telescope attitude q_VI(t) and rate ω(t) from the star trackers alone ([SB] Sec. 7).

[SB] Sec. 7: once the alignment is calibrated, "the SC onboard equipment has the possibility for
operative solution of tasks on a posteriori restore of actual the VRF attitude and its angular rate
vector at any time moment ... when the measuring information only from the star tracker cluster is
applied": QUEST processing of the cluster, Savitzky-Golay filtering, vector splines, and ω from the
backward kinematic equation (4) applied to the spline derivative. Here:

1. the heads onto the union of their time tags (:func:`~boresight.calibration.resample_heads`, no
   interpolation across ``max_gap``, rate outliers flagged);
2. the cluster attitude q_AI per sample from every valid head with its full 3x3 weight and its
   **calibrated** mount q_TA (:func:`~boresight.calibration.fuse_heads`; the paper's QUEST on
   boresights is the limited case, not used here), covariance ``P_j`` in A axes;
3. the stretches of ≥ ``window`` fused samples (gaps > ``max_gap`` split them) smoothed by an
   :class:`~boresight.smoothing.AttitudeSmoother` (SG on MRPs, cubic splines, [SB] Eq. (4) for ω_AI_A);
4. ``q_VI(t) = compose(q_VA, q_AI(t))`` and ``ω_VI_V = C_VA ω_AI_A`` (V is fixed in A).

Covariance of each sample (``docs/conventions.md``: ``δv = rotvec(compose(q_true, conj(q_est)))``, V
axes). From ``C_VI = C_VA C_AI`` with small errors ``δva`` (q_VA, V axes) and ``δa`` (q_AI, A axes),
``δv = δva + C_VA δa``, so

    Cov(δv) = P_VA + C_VA (P_a(t) + P_s(t)) C_VAᵀ,      P_a(t) = Σ_j h_j(t)² P_j             (R1)

with ``h_j(t)`` the rows of the SG hat matrix (:mod:`boresight.calibration.attitude_errors`, Eq. (E1)
there: cubic-Lagrange weights between the SG outputs), and ``P_s`` the declared systematic errors of
the heads at t through the fusion weights ``F_p = M⁻¹ W_p`` of the heads used there
(:func:`~boresight.calibration.cluster_systematics.fusion_weights`):

    P_s(t) = Σ_p F_p (σ_s,p² I + σ_t,p² ω ωᵀ) F_pᵀ + σ_t,c² ω ωᵀ                               (R2)

σ_s,p the slow error of head p per axis (isotropic, so its T_p axes do not matter), σ_t,p its own
time-tag σ and σ_t,c the common one (a common time tag passes the fusion unchanged: Σ_p F_p = I), ω
the cluster rate in A axes. The slow errors are correlated over ~10³ s, far longer than the smoother
window, so smoothing leaves their variance unchanged. ``δva`` and ``δa`` are taken independent: true
for an imaging pass a few slow-error correlation times away from the calibration pass; inside the
calibration pass itself the alignment has absorbed part of the same slow errors, and the σ is then
conservative.

When the calibration's joint covariance ``J`` of the gauge-free products q_VT_p is given (per head
``e_VT_p = e_VA + C_VA ε_p``, V axes, ε_p the error of the head's calibrated view of A), the head-mount
errors enter too. The fused attitude sees V through every head, ``δv = Σ_p F'_p (e_VT_p + n_p)`` with
``F'_p = C_VA F_p C_VAᵀ`` (Σ_p F'_p = I), so ``P_VA`` is replaced by

    P_VT(t) = Σ_p Σ_q F'_p(t) J_pq F'_q(t)ᵀ                                                      (R3)

which is ``P_VA`` when the heads' mount errors do not matter and differs from it when the pass uses
the heads in other proportions than the calibration did (another subset, another geometry).

Notes
-----
* Out of range: a time outside the fused data or in a gap is a
  :class:`~boresight.errors.DataRangeError` unless ``extrapolate_s`` > 0 allows it within that many
  seconds of a segment end (docs/reliability.md §9). Extrapolated samples come from the smoother's
  spline; their hat rows are the edge window's least-squares polynomial evaluated at the query (the
  spline through the edge outputs reproduces that polynomial for ``order ≤ 3``), so P_a grows as the
  polynomial's extrapolation variance. They are flagged in :attr:`Reconstruction.extrapolated`.
* Not in the covariance: the error of ω (the rate has no covariance here; its error is measured in
  the tests); the head-mount errors when ``cov_VT_joint`` is not given (Eq. (R3)).
"""

from dataclasses import dataclass

import numpy as np

from .._checks import as_float64, check_finite
from ..attitude import compose, dcm_from_quat, rotate
from ..constants import ARCSEC, DEG
from ..errors import DataRangeError, InputError
from ..smoothing import AttitudeSmoother
from ..smoothing.segments import check_extrapolate, locate, segment_slices
from .attitude_errors import SmoothedAttitudeErrors, local_hat, savgol_hat_rows
from .cluster_model import FUSION_FALSE_ALARM, fuse_calibrated_heads
from .cluster_systematics import fusion_weights

__all__ = ["DeclaredErrors", "Reconstruction", "query_times", "reconstruct_attitude"]


@dataclass(frozen=True)
class Reconstruction:
    """Telescope attitude and rate at the query times (K samples).

    Attributes
    ----------
    t_s : ndarray, shape (K,)
        Query times [s after the run epoch].
    q_VI : ndarray, shape (K, 4)
        Attitude of V relative to I (scalar first, passive), sign-continuous along time.
    omega_VI_V : ndarray, shape (K, 3)
        Angular velocity of V relative to I, V components [rad/s].
    cov_V : ndarray, shape (K, 3, 3)
        Covariance [rad²] of δv (V axes), Eq. (R1) of the module.
    cov_cluster_V : ndarray, shape (K, 3, 3)
        Its cluster white-noise part ``C_VA P_a C_VAᵀ`` alone.
    extrapolated : ndarray of bool, shape (K,)
        Samples outside the fused data (within ``extrapolate_s``).
    heads_used : tuple of int
        Indices of the heads fused.
    segments : tuple of (float, float)
        First and last time [s] of each smoothed stretch of fused samples.
    accounting : dict
        ``{"in": grid samples, "used": smoothed samples, "rejected": {reason: n}}``.
    warnings : tuple of str
        One per run of fused samples left out because the heads disagree (docs/reliability.md §13),
        naming the interval, the heads (index and name) and the cause.
    fusion_chi2_per_dof : float
        Σχ² / Σdof of the fusion (≈ 1 when the head noise and mounts are right).
    cov_systematic_V : ndarray, shape (K, 3, 3)
        The declared systematic part ``C_VA P_s C_VAᵀ`` of ``cov_V``, Eq. (R2).
    """

    t_s: np.ndarray
    q_VI: np.ndarray
    omega_VI_V: np.ndarray
    cov_V: np.ndarray
    cov_cluster_V: np.ndarray
    extrapolated: np.ndarray
    heads_used: tuple
    segments: tuple
    accounting: dict
    fusion_chi2_per_dof: float
    warnings: tuple = ()
    cov_systematic_V: np.ndarray | None = None

    @property
    def sigma_arcsec(self):
        """1σ per V axis [arcsec], shape (K, 3)."""
        return np.sqrt(np.clip(np.diagonal(self.cov_V, axis1=1, axis2=2), 0.0, None)) / ARCSEC


def query_times(start_s=None, stop_s=None, step_s=None, times_s=None):
    """Query times: either ``start + k·step`` for integer k up to ``stop`` (included), or a list.

    Parameters
    ----------
    start_s, stop_s, step_s : float, optional
        A regular grid (all three, ``step > 0``, ``stop ≥ start``); ``stop`` is included when it lies
        on the grid to 1e-9 of a step. Built from integer k, never by a running sum.
    times_s : array_like, shape (K,), optional
        Explicit times [s], strictly increasing.

    Returns
    -------
    ndarray, shape (K,)
    """
    grid = (start_s, stop_s, step_s)
    if times_s is not None:
        if any(g is not None for g in grid):
            raise InputError("give either start/stop/step or a list of times, not both")
        t = as_float64(times_s, "times_s")
        if t.ndim != 1 or t.size == 0:
            raise InputError(f"expected times_s of shape (K,), K >= 1, got {t.shape}")
        check_finite(t, "times_s", components=0)
        if np.any(np.diff(t) <= 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise InputError(
                f"times_s must be strictly increasing: entries {k} and {k + 1} ({t[k]!r}, {t[k + 1]!r})"
            )
        return t
    if any(g is None for g in grid):
        raise InputError("give start_s, stop_s and step_s together (or a list of times)")
    start, stop, step = (float(g) for g in grid)
    if not all(np.isfinite(g) for g in (start, stop, step)) or step <= 0 or stop < start:
        raise InputError(f"expected finite start <= stop and step > 0 [s], got {start!r}, {stop!r}, {step!r}")
    n = int(np.floor((stop - start) / step + 1e-9)) + 1
    if n > 10_000_000:
        raise InputError(f"{n} query times requested (more than 10^7): use a larger step")
    return start + np.arange(n) * step


def _cluster_cov(t, P, window, order, max_gap, tq, seg_of_query, slices, extrapolated):
    """P_a (K, 3, 3) in A axes from the SG hat rows (extrapolated queries: the edge polynomial)."""
    out = np.empty((tq.size, 3, 3))
    inside = ~extrapolated
    if inside.any():
        H = savgol_hat_rows(t, window, order, tq[inside], max_gap=max_gap)
        out[inside] = SmoothedAttitudeErrors(t_query=tq[inside], H=H, P=P).marginal_cov()
    for k in np.flatnonzero(extrapolated):
        sl = slices[seg_of_query[k]]
        idx = (
            np.arange(sl.start, sl.start + window)
            if tq[k] < t[sl.start]
            else np.arange(sl.stop - window, sl.stop)
        )
        h = local_hat(t[idx][None, :], np.array([tq[k]]), order)[0]
        out[k] = np.einsum("j,jab->ab", h**2, P[idx])
    return out


@dataclass(frozen=True)
class DeclaredErrors:
    """What the reconstruction is told about the heads beyond their white noise.

    Attributes
    ----------
    slow_error_sigma, time_tag_sigma : float or array_like, shape (H,)
        Declared 1σ per head of the slow errors [rad, per axis] and of the head's own time-tag
        offset [s], Eq. (R2) (0: not declared).
    time_tag_common_sigma : float
        Declared 1σ [s] of a time-tag offset common to all heads.
    cov_VT_joint : array_like, shape (3H, 3H), optional
        The calibration's joint covariance of the q_VT_p of the heads, in their order [rad², V axes]
        (:class:`~boresight.calibration.alignment.HeadRotations`): the head-mount errors enter by
        Eq. (R3), which replaces ``cov_VA``.
    """

    slow_error_sigma: object = 0.0
    time_tag_sigma: object = 0.0
    time_tag_common_sigma: float = 0.0
    cov_VT_joint: object = None


def _systematic_cov(F, omega_A, slow_sigma, tt_sigma, tt_common_sigma):
    """P_s (K, 3, 3) of Eq. (R2) from the fusion weights F (H, K, 3, 3) and the rate ω (K, 3) [A axes]."""
    H = F.shape[0]
    slow = np.broadcast_to(as_float64(slow_sigma, "slow_error_sigma"), (H,))
    tt = np.broadcast_to(as_float64(tt_sigma, "time_tag_sigma"), (H,))
    common = float(tt_common_sigma)
    if np.any(~(slow >= 0)) or np.any(~(tt >= 0)) or not common >= 0:
        raise InputError("the declared slow-error and time-tag σ must be finite and >= 0")
    oo = omega_A[:, :, None] * omega_A[:, None, :]
    per_head = slow[:, None, None, None] ** 2 * np.eye(3) + tt[:, None, None, None] ** 2 * oo[None]
    P = np.einsum("hkab,hkbc,hkdc->kad", F, per_head, F)
    return P + common**2 * oo


def _mount_cov(F, C_VA, cov_VT_joint):
    """P_VT (K, 3, 3) of Eq. (R3) from the fusion weights F (H, K, 3, 3) [A axes] and J (3H, 3H)."""
    H = F.shape[0]
    J = as_float64(cov_VT_joint, "cov_VT_joint")
    if J.shape != (3 * H, 3 * H):
        raise InputError(f"expected cov_VT_joint of shape ({3 * H}, {3 * H}) for {H} heads, got {J.shape}")
    check_finite(J.reshape(1, -1), "cov_VT_joint")
    Fv = np.einsum("ab,hkbc,dc->hkad", C_VA, F, C_VA)  # F'_p = C_VA F_p C_VAᵀ
    Jb = J.reshape(H, 3, H, 3).transpose(0, 2, 1, 3)  # (p, q, 3, 3)
    P = np.einsum("pkab,pqbc,qkdc->kad", Fv, Jb, Fv)
    return 0.5 * (P + np.swapaxes(P, 1, 2))


def reconstruct_attitude(
    t_heads,
    q_TI_heads,
    valid_heads,
    q_TA,
    sigma_cross,
    sigma_roll,
    q_VA,
    cov_VA,
    t_query,
    *,
    head_ids=None,
    head_names=None,
    extrapolate_s=0.0,
    max_gap=1.0,
    max_rate=1.0 * DEG,
    window=121,
    order=3,
    default_step_s=1.0,
    declared=None,
):
    """Telescope attitude q_VI(t), rate ω_VI_V(t) and a 3x3 covariance per sample (module docstring).

    Parameters
    ----------
    t_heads, q_TI_heads, valid_heads : sequences of length H
        Per head: time tags [s] (K_p,), reported q_{T_p I} (K_p, 4), usable flags (K_p,).
    q_TA : array_like, shape (H, 4)
        Calibrated mount of each head relative to the cluster frame A.
    sigma_cross, sigma_roll : float or array_like, shape (H,)
        Head noise 1σ [rad] about the cross-boresight axes and about the boresight.
    q_VA : array_like, shape (4,)
        Calibrated alignment of the CCD frame V relative to A.
    cov_VA : array_like, shape (3, 3)
        Its covariance [rad²], V axes.
    t_query : array_like, shape (K,), or None
        Requested times [s] (:func:`query_times`). None: every smoothed stretch of data on its own
        grid ``first + k·default_step_s`` (gaps skipped).
    head_ids : sequence of int, optional
        Head indices for the report (default 0..H-1).
    head_names : sequence of str, optional
        Head names for the messages.
    extrapolate_s : float
        How far [s] beyond the fused data a query may lie (default 0: none; docs/reliability.md §9).
    max_gap : float
        Largest tracker step [s] interpolated across; larger steps split the data (default 1 s).
    max_rate : float
        Head samples implying a faster turn [rad/s] are outliers (default 1°/s).
    window, order : int
        Savitzky-Golay window [samples, odd] and degree of the cluster smoother (the calibration's).
    default_step_s : float
        Grid step [s] when ``t_query`` is None.
    declared : DeclaredErrors, optional
        The heads' declared slow errors and time tags (Eq. (R2)) and the calibration's q_VT_p joint
        covariance (Eq. (R3)); default none of them.

    Returns
    -------
    Reconstruction

    Raises
    ------
    DataRangeError
        A query outside the fused data or in a gap, beyond ``extrapolate_s``; a query where the
        fused samples were left out because the heads disagree says so, with the heads.
    InputError
        Bad shapes or values; fewer than two heads; no stretch of ``window`` fused samples.
    """
    H = len(t_heads)
    ids = tuple(range(H)) if head_ids is None else tuple(int(i) for i in head_ids)
    if H < 2 or len(ids) != H:
        raise InputError(f"expected at least 2 heads (and one id per head), got {H} heads, {len(ids)} ids")
    q_TA = as_float64(q_TA, "q_TA", (4,))
    if q_TA.shape != (H, 4):
        raise InputError(f"expected q_TA of shape ({H}, 4), got {q_TA.shape}")
    q_VA = as_float64(q_VA, "q_VA", (4,))
    cov_VA = as_float64(cov_VA, "cov_VA", (3, 3))
    if q_VA.shape != (4,) or cov_VA.shape != (3, 3):
        raise InputError(
            f"expected q_VA of shape (4,) and cov_VA of shape (3, 3), got {q_VA.shape}, {cov_VA.shape}"
        )
    check_finite(cov_VA.reshape(1, 9), "cov_VA")
    tq = None if t_query is None else query_times(times_s=t_query)
    extrapolate_s = check_extrapolate(extrapolate_s)
    have = [p for p in range(H) if np.any(np.asarray(valid_heads[p], dtype=bool))]
    if len(have) < 2:
        raise InputError(f"only {len(have)} head(s) with a usable sample: the cluster attitude needs two")
    fh = fuse_calibrated_heads(
        t_heads, q_TI_heads, valid_heads, q_TA, sigma_cross, sigma_roll,
        max_gap=max_gap, max_rate=max_rate, window=window,
    )  # fmt: skip
    t, fused, keep = fh.t, fh.fused, fh.keep
    names = [None] * H if head_names is None else list(head_names)
    notes = tuple(_inconsistency_note(run, ids, names) for run in fh.inconsistent_runs)
    if not keep.any():
        why = f"; {notes[0]}" if notes else ""
        raise InputError(
            f"no stretch of >= {window} samples with >= 2 valid, mutually consistent heads: the smoother "
            f"cannot run{why}"
        )
    tk, P = t[keep], fused.cov[keep]
    smoother = AttitudeSmoother(
        tk, fused.q_AI[keep], window=window, order=order, max_gap=max_gap, extrapolate_s=extrapolate_s
    )
    slices = segment_slices(tk, max_gap)
    starts = np.array([tk[s.start] for s in slices])
    ends = np.array([tk[s.stop - 1] for s in slices])
    if tq is None:
        tq = np.concatenate([query_times(a, b, default_step_s) for a, b in zip(starts, ends, strict=True)])
    try:
        seg = locate(tq, starts, ends, extrapolate_s)  # DataRangeError outside / in gaps
    except DataRangeError as exc:
        for run, note in zip(fh.inconsistent_runs, notes, strict=True):
            hit = (tq >= run[0] - max_gap) & (tq <= run[1] + max_gap)
            if np.any(hit):
                raise DataRangeError(
                    f"query time t = {float(tq[np.argmax(hit)]):.6f} s (and {int(hit.sum()) - 1} more) "
                    f"falls where no fused sample is output: {note}"
                ) from None
        raise exc from None
    extrapolated = (tq < starts[seg]) | (tq > ends[seg])
    q_AI = smoother.q(tq)
    omega_AI_A = smoother.omega(tq)  # [SB] Eq. (4), backward
    P_a = _cluster_cov(tk, P, window, order, max_gap, tq, seg, slices, extrapolated)
    C_VA = dcm_from_quat(q_VA)
    cov_cluster = C_VA @ P_a @ C_VA.T
    nearest = np.clip(np.searchsorted(tk, tq), 0, tk.size - 1)  # the heads used at each query
    F = fusion_weights(q_TA, fused.used[:, keep][:, nearest], sigma_cross, sigma_roll)
    dec = DeclaredErrors() if declared is None else declared
    P_s = _systematic_cov(F, omega_AI_A, dec.slow_error_sigma, dec.time_tag_sigma, dec.time_tag_common_sigma)
    cov_systematic = C_VA @ P_s @ C_VA.T
    P_align = cov_VA[None] if dec.cov_VT_joint is None else _mount_cov(F, C_VA, dec.cov_VT_joint)
    cov_V = P_align + cov_cluster + cov_systematic
    cov_V = 0.5 * (cov_V + np.swapaxes(cov_V, 1, 2))
    rejected = {k.replace(" ", "_"): int(n) for k, n in fused.rejected.items()}
    rejected["heads_disagree"] = int(fh.inconsistent.sum())
    rejected["short_segment"] = int(np.sum(fused.valid & ~fh.inconsistent & ~keep))
    return Reconstruction(
        t_s=tq,
        q_VI=compose(q_VA, q_AI),
        omega_VI_V=rotate(q_VA, omega_AI_A),
        cov_V=cov_V,
        cov_cluster_V=cov_cluster,
        extrapolated=extrapolated,
        heads_used=tuple(ids[p] for p in range(H) if np.any(fused.used[p])),
        segments=tuple((float(a), float(b)) for a, b in zip(starts, ends, strict=True)),
        accounting={"in": int(t.size), "used": int(keep.sum()), "rejected": rejected},
        fusion_chi2_per_dof=float(np.nansum(fused.chi2) / max(1, int(np.sum(fused.dof)))),
        warnings=notes,
        cov_systematic_V=cov_systematic,
    )


def _inconsistency_note(run, ids, names):
    """The message of one run of samples whose heads disagree (index and name of each head)."""
    a, b, n, heads = run
    who = ", ".join(f"{ids[p]} ({names[p]})" if names[p] else f"{ids[p]}" for p in heads)
    return (
        f"the heads {who} disagree beyond the head-consistency test (chi2 at false alarm "
        f"{FUSION_FALSE_ALARM:g}) on {n} fused sample(s) at t = {a:.3f}..{b:.3f} s: their attitudes are "
        "inconsistent (a time-tag jump or offset, a wrong mount or an outlier); those samples are not used"
    )
