"""Linear error model of the smoothed cluster attitude q_AI(t) ([SB] Sec. 3-4, 6).

The cluster attitude reaches the alignment as raw fused samples ``(t_j, q_AI_j, P_j)`` (``P_j`` the
3x3 covariance [rad²] of the sample error in A axes) smoothed by an
:class:`~boresight.smoothing.AttitudeSmoother` (time-aware Savitzky-Golay on MRPs relative to a
reference, then cubic splines). The smoothed error is *correlated in time*: every output averages
a window of raw samples (``window / rate`` ≈ 10-20 s), so all telescope transits within that span
share most of it. For the alignment this term dominates the telescope centroid noise, and the
covariance of any estimate that uses q_AI(t) must carry it.

Model
-----
Error convention of ``docs/conventions.md``: ``δa = rotvec(compose(q_true, conj(q_est)))`` in A axes.
The smoother works on ``σ_BR = mrp(q_AI ⊗ conj(q_RI))``; a small error δa changes σ_BR by
``δσ = ¼ G(σ) δa``, ``G(σ) = (1 − σ²) I + 2 [σ×] + 2 σ σᵀ`` ([SB] Eq. (4)). The SG filter is linear,
``σ̂(t_i) = Σ_j H_ij σ_j``, and the output error is ``δa(t) = 4 G(σ(t))⁻¹ Σ_j h_j(t) ¼ G(σ_j) δa_j``.
Within one SG window σ changes by ``ω T / 4`` (0.015°/s × 15 s → 1e-3) and A turns by 0.2°, so
``G(σ(t))⁻¹ G(σ_j) = I + O(1e-3)`` and we use

    δa(t_k) = Σ_j h_j(t_k) δa_j,      Cov(δa(t_k), δa(t_l)) = Σ_j h_j(t_k) P_j h_j(t_l)       (E1)

with scalar weights ``h_j(t)``: the rows of the SG hat matrix (time-aware: the least-squares
polynomial of the ``window`` samples centred on sample i evaluated at ``t_i``; the first/last half
window use the first/last full window, [SB] Sec. 3). **Approximation:** between SG outputs the
smoother interpolates with a cubic spline; here the hat rows of the four SG outputs around the
query are combined with cubic *Lagrange* weights instead (local, sparse). At the sample times the
model is exact (1e-5 relative); between them it reproduces the smoother's actual error to 0.7 %
rms (linear interpolation: 1.4 %), measured on 8 Hz white noise with a 121-sample window.

The weights are sparse (each query touches ``window + 3`` samples): ``H`` is a CSR matrix (K × N).
For a linear map ``F_k`` (r × 3) applied to each query's error (e.g. the 2x3 tangent-plane
sensitivity of a telescope transit), :meth:`SmoothedAttitudeErrors.projected_cov` returns the
sparse ``(rK × rK)`` covariance ``M P Mᵀ``, ``M[(k, a), (j, c)] = h_j(t_k) F_k[a, c]``, in
O(K · window) operations: ~10³ transits × 8000 samples take milliseconds.
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from .._checks import as_float64, check_finite
from ..errors import DataRangeError, InputError
from ..smoothing import AttitudeSmoother
from ..smoothing.savgol import check_savgol_args
from ..smoothing.segments import check_times, segment_slices
from .smoothing_error import MotionSpectrum, smoothing_transfer

__all__ = ["ClusterAttitudeModel", "SmoothedAttitudeErrors", "local_hat", "savgol_hat_rows"]


def local_hat(tw, t_eval, order):
    """Hat rows h (M, w): LS polynomial of degree ``order`` through times tw (M, w), evaluated at t_eval."""
    cen = 0.5 * (tw[:, 0] + tw[:, -1])
    inv = 2.0 / (tw[:, -1] - tw[:, 0])
    u = (tw - cen[:, None]) * inv[:, None]
    p = order + 1
    V = u[..., None] ** np.arange(p)  # (M, w, p)
    Q, R = np.linalg.qr(V)  # V = Q R
    ue = (t_eval - cen) * inv
    v = ue[:, None] ** np.arange(p)  # (M, p)
    # h = v R⁻¹ Qᵀ  (the fitted polynomial at ue is h · y)
    z = np.linalg.solve(np.swapaxes(R, -1, -2), v[..., None])[..., 0]  # Rᵀ z = v
    return np.einsum("mwp,mp->mw", Q, z)


def savgol_hat_rows(t, window, order, t_query, *, max_gap=None):
    """Sparse weights ``h_j(t_query)`` of the time-aware SG smoother, with linear interpolation.

    Parameters
    ----------
    t : array_like, shape (N,)
        Strictly increasing raw sample times [s].
    window, order : int
        Savitzky-Golay window (odd, samples) and degree, as in the smoother.
    t_query : array_like, shape (K,)
        Output times [s], inside the data (not in a gap).
    max_gap : float, optional
        Gap splitting as in :class:`~boresight.smoothing.AttitudeSmoother`.

    Returns
    -------
    scipy.sparse.csr_matrix, shape (K, N)
        ``H[k, j] = h_j(t_query[k])``: the smoothed value at ``t_query[k]`` is ``H @ y``. Each row
        sums to 1 (the filter is exact on constants).

    Raises
    ------
    DataRangeError
        A query outside the data or in a gap.
    """
    t = check_times(t)
    tq = as_float64(t_query, "t_query")
    if tq.ndim != 1:
        raise InputError(f"expected t_query of shape (K,), got {tq.shape}")
    check_finite(tq, "t_query", components=0)
    window, order = int(window), int(order)
    check_savgol_args(t.size, window, order)
    h = window // 2
    rows, cols, vals = [], [], []
    done = np.zeros(tq.size, dtype=bool)
    for sl in segment_slices(t, max_gap):
        ts = t[sl]
        n = ts.size
        sel = np.flatnonzero((tq >= ts[0]) & (tq <= ts[-1]))
        if sel.size == 0:
            continue
        check_savgol_args(n, window, order, what=f"segment t = {ts[0]:.6f} .. {ts[-1]:.6f} s")
        # cubic Lagrange interpolation of the SG outputs at the 4 samples around each query
        # (a stand-in for the smoother's cubic spline; linear at segments of < 4 samples)
        n_nodes = min(4, n)
        i0 = np.searchsorted(ts, tq[sel], side="right") - 1
        first = np.clip(i0 - (n_nodes // 2 - 1), 0, n - n_nodes)
        nodes = first[:, None] + np.arange(n_nodes)  # (k, n_nodes)
        tn = ts[nodes]
        lag = np.ones(nodes.shape)
        for a in range(n_nodes):
            for b in range(n_nodes):
                if a != b:
                    lag[:, a] *= (tq[sel] - tn[:, b]) / (tn[:, a] - tn[:, b])
        for a in range(n_nodes):
            i_out = nodes[:, a]
            s = np.clip(i_out - h, 0, n - window)  # window start (edge rule of [SB] Sec. 3)
            idx = s[:, None] + np.arange(window)
            hat = local_hat(ts[idx], ts[i_out], order)
            rows.append(np.repeat(sel, window))
            cols.append((idx + sl.start).ravel())
            vals.append((hat * lag[:, a : a + 1]).ravel())
        done[sel] = True
    if not done.all():
        k = int(np.flatnonzero(~done)[0])
        raise DataRangeError(
            f"t_query[{k}] = {tq[k]:.6f} s lies outside the cluster-attitude samples"
            f" ({t[0]:.6f} .. {t[-1]:.6f} s) or inside a gap; the smoothed attitude is undefined there"
        )
    H = sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(tq.size, t.size)
    ).tocsr()
    H.sum_duplicates()
    return H


@dataclass(frozen=True)
class SmoothedAttitudeErrors:
    """Errors of the smoothed cluster attitude at K query times, as linear functions of the raw ones.

    Attributes
    ----------
    t_query : ndarray, shape (K,)
        Query times [s].
    H : scipy.sparse.csr_matrix, shape (K, N)
        Weights of Eq. (E1): ``δa(t_k) = Σ_j H[k, j] δa_j``.
    P : ndarray, shape (N, 3, 3)
        Raw sample covariances [rad²], A axes.
    S : ndarray, shape (K, 3, r) or None
        Systematic factors at the queries, ``δa_sys(t_k) = S_k z``, z ~ N(0, I_r)
        (:mod:`.cluster_systematics`: mount errors, time tags, slow head errors); None: none.
    t_samples : ndarray, shape (N,) or None
        Raw sample times [s] (with ``motion``).
    motion : MotionSpectrum or None
        Declared residual attitude motion, whose smoothing error (:mod:`.smoothing_error`) the
        measurement covariances add; None: not modelled.
    """

    t_query: np.ndarray
    H: sp.csr_matrix
    P: np.ndarray
    S: np.ndarray | None = None
    t_samples: np.ndarray | None = None
    motion: MotionSpectrum | None = None

    @cached_property
    def motion_transfer(self):
        """The smoother's error response to the declared motion at the queries (K × n_f, complex;
        :func:`~.smoothing_error.smoothing_transfer`), computed once for every covariance built on
        these queries; None without ``motion``."""
        if self.motion is None:
            return None
        return smoothing_transfer(self.t_samples, self.H, self.t_query, self.motion)

    def raw_cov(self):
        """Sparse block-diagonal (3N × 3N) covariance of the raw sample errors (white part)."""
        N = self.P.shape[0]
        return sp.bsr_matrix((self.P, np.arange(N), np.arange(N + 1)), shape=(3 * N, 3 * N)).tocsr()

    def operator(self, F=None):
        """Sparse M (rK × 3N): ``F_k δa(t_k)`` stacked, as a function of the raw errors (3N,).

        ``F`` of shape (K, r, 3); default the identity (r = 3).
        """
        H = self.H.tocoo()
        K = self.H.shape[0]
        N = self.H.shape[1]
        if F is None:
            F = np.broadcast_to(np.eye(3), (K, 3, 3))
        F = np.asarray(F, dtype=np.float64)
        if F.ndim != 3 or F.shape[0] != K or F.shape[2] != 3:
            raise InputError(f"expected F of shape ({K}, r, 3), got {F.shape}")
        r = F.shape[1]
        data = H.data[:, None, None] * F[H.row]  # (nnz, r, 3)
        rr = (H.row[:, None, None] * r + np.arange(r)[None, :, None]) + np.zeros((1, 1, 3), dtype=np.int64)
        cc = (H.col[:, None, None] * 3 + np.arange(3)[None, None, :]) + np.zeros((1, r, 1), dtype=np.int64)
        return sp.csr_matrix((data.ravel(), (rr.ravel(), cc.ravel())), shape=(r * K, 3 * N))

    def projected_cov(self, F=None):
        """Sparse covariance (rK × rK) of the white part of ``F_k δa(t_k)``: ``M P Mᵀ`` of Eq. (E1).

        The systematic part is low-rank and dense: :meth:`systematic_factors`.
        """
        M = self.operator(F)
        return (M @ self.raw_cov() @ M.T).tocsr()

    def systematic_factors(self, F=None):
        """Dense (rK × r_s): ``F_k S_k`` stacked, so that the systematic covariance is ``L Lᵀ``.

        Zero columns when the model has no systematic factors.
        """
        K = self.H.shape[0]
        F = np.broadcast_to(np.eye(3), (K, 3, 3)) if F is None else np.asarray(F, dtype=np.float64)
        if self.S is None:
            return np.zeros((K * F.shape[1], 0))
        return np.einsum("kac,kcr->kar", F, self.S).reshape(K * F.shape[1], -1)

    def cov(self):
        """Dense (K, K, 3, 3) total covariance ``Cov(δa(t_k), δa(t_l))`` [rad²] (small K only)."""
        K = self.H.shape[0]
        L = self.systematic_factors()
        C = self.projected_cov().toarray() + L @ L.T
        return C.reshape(K, 3, K, 3).transpose(0, 2, 1, 3)

    def marginal_cov(self):
        """(K, 3, 3) total covariance of each query's own error [rad²] (white and systematic)."""
        H = self.H.tocsr()
        H2 = H.multiply(H).tocsr()  # h_kj²
        out = np.empty((H.shape[0], 3, 3))
        Pf = self.P.reshape(-1, 9)
        out[:] = (H2 @ Pf).reshape(-1, 3, 3)
        if self.S is not None:
            out += np.einsum("kar,kbr->kab", self.S, self.S)
        return out


class ClusterAttitudeModel:
    """Smoothed cluster attitude q_AI(t) with its linear error model.

    Parameters
    ----------
    t : array_like, shape (N,)
        Raw fused sample times [s], strictly increasing.
    q_AI : array_like, shape (N, 4)
        Raw fused cluster attitudes.
    P : array_like, shape (N, 3, 3) or (3, 3)
        Covariance [rad²] of each raw sample's error δa_j (A axes), e.g. the fusion's 3x3.
    window, order : int
        AttitudeSmoother Savitzky-Golay window (samples, odd) and degree.
    max_gap : float, optional
        Gap splitting [s], as in the smoother.

    systematics : ClusterSystematics, optional
        Systematic factors of the raw samples (:mod:`.cluster_systematics`: mount errors, time
        tags, slow head errors), carried into every :meth:`errors` query.

    Notes
    -----
    The white part of the raw sample errors is independent between samples; the systematic part
    is common to many samples and enters as the low-rank factors of Eq. (C1) of
    :mod:`.cluster_systematics`, smoothed by the same hat rows.
    """

    def __init__(self, t, q_AI, P, *, window=121, order=3, max_gap=None, systematics=None):
        t = check_times(t)
        P = as_float64(P, "P", (3, 3))
        P = np.broadcast_to(P, (t.size, 3, 3)).copy()
        check_finite(P.reshape(t.size, 9), "P", t=t)
        if np.any(np.linalg.eigvalsh(0.5 * (P + np.swapaxes(P, -1, -2)))[:, 0] < 0):
            raise InputError("every raw-sample covariance P_j must be positive semi-definite")
        self.t = t
        self.P = P
        self.window = int(window)
        self.order = int(order)
        self.max_gap = max_gap
        self.smoother = AttitudeSmoother(t, q_AI, window=window, order=order, max_gap=max_gap)
        self.systematics = None
        if systematics is not None:
            self._set_systematics(systematics)
        self.motion = None  # declared residual motion (:meth:`with_motion`)

    def _set_systematics(self, systematics):
        D = np.asarray(systematics.D, dtype=np.float64)
        if D.ndim != 3 or D.shape[:2] != (self.t.size, 3):
            raise InputError(f"expected systematic factors of shape ({self.t.size}, 3, r), got {D.shape}")
        self.systematics = systematics

    def _copy(self):
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        return new

    def with_systematics(self, systematics):
        """A copy sharing the smoother, with the systematic factors of the raw samples attached."""
        new = self._copy()
        new._set_systematics(systematics)
        return new

    def with_motion(self, motion):
        """A copy sharing the smoother, with the declared residual motion attached (None: none)."""
        if motion is not None and not isinstance(motion, MotionSpectrum):
            raise InputError(f"motion must be a MotionSpectrum, got {type(motion).__name__}")
        new = self._copy()
        new.motion = motion
        return new

    def q_AI(self, t):
        """Smoothed q_AI at times t [s], shape ``t.shape + (4,)``."""
        return self.smoother.q(t)

    def errors(self, t_query):
        """:class:`SmoothedAttitudeErrors` at the query times (Eq. (E1))."""
        tq = as_float64(t_query, "t_query")
        H = savgol_hat_rows(self.t, self.window, self.order, tq, max_gap=self.max_gap)
        S = None
        if self.systematics is not None and self.systematics.rank:
            D = self.systematics.D
            S = (H @ D.reshape(D.shape[0], -1)).reshape(tq.size, 3, -1)
        return SmoothedAttitudeErrors(t_query=tq, H=H, P=self.P, S=S, t_samples=self.t, motion=self.motion)
