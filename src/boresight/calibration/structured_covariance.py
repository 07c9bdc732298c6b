"""The measurement covariance Σ of Eq. (A3) as a factored operator, linear in the number of transits.

Σ of :mod:`.alignment_model` (positions and, optionally, the drift rows of :mod:`.drift`) is

    Σ = D + M P Mᵀ + L Lᵀ = D + W Wᵀ + L Lᵀ,    W = M R,  R R ᵀ = P                           (S1)

with ``D`` diagonal (centroid and drift noise), ``M`` the sparse hat rows of the smoothed cluster
attitude (each row touches the ``window + 3`` raw samples around its time), ``P`` the block-diagonal
raw-sample covariance (``R`` its per-sample 3x3 square root, so a semi-definite ``P_j`` is allowed)
and ``L`` the dense n × r systematic factors. Nothing here is dropped or approximated: the operator
is Σ, every term, and :func:`~.alignment_model.measurement_covariance` (dense) is its test oracle.

Factorisation
-------------
``B = D + W Wᵀ`` is factored once, on whichever side is cheaper for a banded Cholesky (LAPACK
``pbtrf``; cost ≈ size × bandwidth²):

* **samples** (many transits): Woodbury on the raw samples,
  ``B⁻¹ = D⁻¹ − D⁻¹ W C⁻¹ Wᵀ D⁻¹``, ``C = I + Wᵀ D⁻¹ W`` (m × m, m the raw-sample components that
  any row touches). The raw samples are in time order and each row spans a window of them, so C is
  banded with a bandwidth set by the smoother window, not by K: O(K) to build, O(m w²) to factor.
* **rows** (few transits): B itself, rows sorted by the first raw sample they touch, which makes it
  banded with a bandwidth of the rows sharing a smoother window.

Then Woodbury again for the low rank: ``Σ⁻¹ = B⁻¹ − B⁻¹ L (I + Lᵀ B⁻¹ L)⁻¹ Lᵀ B⁻¹`` (r solves with B
at set-up). ``log det Σ = log det B + log det (I + Lᵀ B⁻¹ L)`` (matrix determinant lemma), with
``log det B = log det D + log det C`` on the samples side. A product ``Σ X`` needs no factor at all.

Memory is O(nnz(M) + n r + m w), time O((nnz(M) + n r) per right-hand side + m w²) where
``docs/performance.md`` has the measured scaling; the dense Σ was (2K)² doubles (12.8 GB at K = 20 000).
"""

import itertools

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ..errors import InputError

__all__ = ["StructuredCovariance"]


def _banded_lower(A, bw):
    """Lower band storage (bw + 1, m) of the symmetric sparse A (LAPACK ``pbtrf`` layout)."""
    T = sp.tril(A, format="coo")
    ab = np.zeros((bw + 1, A.shape[0]))
    ab[T.row - T.col, T.col] = T.data
    return ab


def _gram_banded(W, d, lo, bw):
    """``Wᵀ D⁻¹ W`` (m × m) in lower band storage (bw + 1, m), from dense blocks of rows, never sparse-sparse.

    The rows are grouped by the first column they touch (in steps of ``q`` columns); a group's rows
    are dense on ``[s, s + width)``, ``width ≤ bw + q``, so each group adds one BLAS product
    ``B_gᵀ B_g`` to the band: O(nnz(W) · bw) flops in all, linear in the number of rows.
    """
    m = W.shape[1]
    ab = np.zeros((bw + 1, m))
    q = max(3, (bw + 1) // 8)
    order = np.argsort(lo, kind="stable")
    keep = order[lo[order] >= 0]  # empty rows add nothing
    Wp = W[keep].tocsr()
    Wp.sort_indices()
    scale = 1.0 / np.sqrt(d[keep])
    key = lo[keep] // q
    cuts = np.flatnonzero(np.diff(key)) + 1
    bounds = np.concatenate([[0], cuts, [keep.size]])
    row_of = np.repeat(np.arange(keep.size), np.diff(Wp.indptr))
    for a, b in itertools.pairwise(bounds):
        p0, p1 = Wp.indptr[a], Wp.indptr[b]
        cols = Wp.indices[p0:p1]
        s = int(cols.min())
        width = int(cols.max()) - s + 1
        blk = np.zeros((b - a, width))
        blk[row_of[p0:p1] - a, cols - s] = Wp.data[p0:p1] * scale[row_of[p0:p1]]
        nb = min(bw + 1, width)
        A = np.zeros((width + nb, width))  # zero rows below: the skewed view never leaves the buffer
        np.matmul(blk.T, blk, out=A[:width])
        # band element (o, j) of the block is A[j + o, j] = A.flat[o·width + j·(width + 1)]
        st = A.strides
        skew = np.lib.stride_tricks.as_strided(A, shape=(nb, width), strides=(st[0], st[0] + st[1]))
        ab[:nb, s : s + width] += skew
    return ab


def _band_block(m, bw):
    """Block size of :class:`_BandCholesky`: ``bw + 1``, or one dense block when the band is most of it."""
    return m if m <= 3 * (bw + 1) else bw + 1


def _chol_flops(m, bw):
    """Flops of :class:`_BandCholesky` for size m and bandwidth bw (the side choice of Eq. (S1))."""
    b = _band_block(m, bw)
    return m**3 / 3.0 if b == m else 2.3 * m * b**2


class _BandCholesky:
    """Cholesky factor of an SPD band matrix given in lower band storage (bw + 1, m).

    Block tridiagonal with blocks of ``b = bw + 1`` (so that only neighbouring blocks couple; one dense
    block when ``m ≤ 3 b``): each
    step is a dense Cholesky, a triangular solve and a product of b × b blocks (BLAS 3), ~2.3 m b²
    flops in all; LAPACK's ``pbtrf`` does the same arithmetic an order of magnitude slower here.
    """

    def __init__(self, ab):
        bw = ab.shape[0] - 1
        m = ab.shape[1]
        b = _band_block(m, bw)
        nb = -(-m // b)
        NB = nb * b
        big = np.zeros((3 * b, NB))  # band rows at [b, b + bw], zeros above and below
        big[b : b + bw + 1, :m] = ab
        big[b, m:] = 1.0  # identity on the padding
        # element (r, c) of diagonal block i is big[b + r − c, i b + c] (zero above the diagonal), of
        # the block below it big[2b + r − c, i b + c]: strided views, no gather
        flat = big.reshape(-1)
        st = flat.strides[0]
        view = np.lib.stride_tricks.as_strided
        D = view(flat[b * NB :], shape=(nb, b, b), strides=(b * st, NB * st, (1 - NB) * st))
        E = view(flat[2 * b * NB :], shape=(nb - 1, b, b), strides=(b * st, NB * st, (1 - NB) * st))
        self.m, self.b, self.nb = m, b, nb
        self.Ld = np.empty((nb, b, b))
        self.Ls = np.empty((max(nb - 1, 0), b, b))
        for i in range(nb):
            Di = D[i] if i == 0 else D[i] - self.Ls[i - 1] @ self.Ls[i - 1].T  # lower triangle used
            self.Ld[i] = sla.cholesky(Di, lower=True, check_finite=False)
            if i < nb - 1:
                self.Ls[i] = sla.solve_triangular(self.Ld[i], E[i].T, lower=True, check_finite=False).T
        self.logdet = float(2.0 * np.sum(np.log(np.diagonal(self.Ld, axis1=1, axis2=2))))

    def solve(self, Y):
        """x with (L Lᵀ) x = Y, Y of shape (m,) or (m, k)."""
        b, nb = self.b, self.nb
        vec = Y.ndim == 1
        Y2 = Y.reshape(Y.shape[0], -1)
        z = np.zeros((nb * b, Y2.shape[1]))
        z[: self.m] = Y2
        z = z.reshape(nb, b, -1)
        for i in range(nb):
            if i:
                z[i] -= self.Ls[i - 1] @ z[i - 1]
            z[i] = sla.solve_triangular(self.Ld[i], z[i], lower=True, check_finite=False)
        for i in range(nb - 1, -1, -1):
            if i < nb - 1:
                z[i] -= self.Ls[i].T @ z[i + 1]
            z[i] = sla.solve_triangular(self.Ld[i], z[i], lower=True, trans="T", check_finite=False)
        x = z.reshape(nb * b, -1)[: self.m]
        return x[:, 0] if vec else x


def _row_spans(W):
    """First and last column that each row of the CSR ``W`` touches (empty rows: distinct negatives)."""
    n = W.shape[0]
    nnz_row = np.diff(W.indptr)
    lo = np.empty(n, dtype=np.int64)
    hi = np.empty(n, dtype=np.int64)
    full = nnz_row > 0
    starts = W.indptr[:-1][full]
    ends = W.indptr[1:][full] - 1
    lo[full] = W.indices[starts]
    hi[full] = W.indices[ends]
    empty = np.flatnonzero(~full)
    lo[empty] = hi[empty] = -(empty + 1) - n  # below every column, and no two equal
    return lo, hi


def _sqrt_blocks(P):
    """Per-block square roots R_j (N, 3, 3) with R_j R_jᵀ = P_j (semi-definite P_j allowed)."""
    P = 0.5 * (P + np.swapaxes(P, -1, -2))
    lam, V = np.linalg.eigh(P)
    if np.any(lam < -1e-12 * np.maximum(lam[:, -1:], np.finfo(float).tiny)):
        raise InputError("every raw-sample covariance P_j must be positive semi-definite")
    return V * np.sqrt(np.clip(lam, 0.0, None))[:, None, :]


class StructuredCovariance:
    """Σ = diag(d) + M P Mᵀ + L Lᵀ of Eq. (S1), factored once; never a dense n × n matrix.

    Parameters
    ----------
    d : array_like, shape (n,)
        Diagonal (independent) variances, all > 0 (rad² for positions, px² for drifts).
    M : scipy.sparse matrix, shape (n, 3N), optional
        Sparse map from the raw sample errors to the rows (the hat rows of :mod:`.attitude_errors`).
    P : array_like, shape (N, 3, 3), optional
        Raw sample covariances (with ``M``), semi-definite.
    L : array_like, shape (n, r), optional
        Systematic factors (``Σ ⊇ L Lᵀ``).
    side : {"samples", "rows"}, optional
        Force the side of the banded factorisation (default: the cheaper one; tests use both).

    Notes
    -----
    The raw-sample columns of ``M`` must be in time order (as :func:`~.attitude_errors.savgol_hat_rows`
    gives them) for the samples side to be banded; any order is correct, only slower.
    """

    def __init__(self, d, M=None, P=None, L=None, *, side=None):
        d = np.asarray(d, dtype=np.float64)
        if d.ndim != 1:
            raise InputError(f"expected d of shape (n,), got {d.shape}")
        if not np.all(np.isfinite(d) & (d > 0)):
            raise InputError("every diagonal variance d must be finite and > 0")
        self.n = n = d.size
        self.d = d
        self.W = None
        if M is not None:
            if P is None:
                raise InputError("M needs its raw-sample covariances P")
            M = sp.csr_matrix(M)
            P = np.asarray(P, dtype=np.float64)
            if M.shape[0] != n or P.ndim != 3 or P.shape[1:] != (3, 3) or M.shape[1] != 3 * P.shape[0]:
                raise InputError(
                    f"expected M of shape ({n}, 3N) and P of shape (N, 3, 3), got {M.shape} and {P.shape}"
                )
            R = _sqrt_blocks(P)
            Rs = sp.bsr_matrix((R, np.arange(R.shape[0]), np.arange(R.shape[0] + 1)), shape=M.shape[1:] * 2)
            W = (M @ Rs.tocsr()).tocsc()
            W.eliminate_zeros()
            used = np.flatnonzero(np.diff(W.indptr))  # raw-sample components any row touches
            self.W = W[:, used].tocsr()
            self.W.sort_indices()
        self.L = None
        if L is not None:
            L = np.asarray(L, dtype=np.float64)
            if L.ndim != 2 or L.shape[0] != n:
                raise InputError(f"expected L of shape ({n}, r), got {L.shape}")
            if L.shape[1]:
                self.L = L
        self.side = self._factor_white(side)
        self._factor_low_rank()

    # ------------------------------------------------------------------------ construction
    @classmethod
    def from_model(cls, G, sigma, C_VA, errors, *, drift=None, errors_e=None, side=None):
        """Σ of Eq. (A3) (with ``drift``: positions then drifts), the same terms as the dense
        :func:`~.alignment_model.measurement_covariance`, which takes the same arguments."""
        from .alignment_model import motion_rows, systematic_rows

        GC = G @ C_VA
        d = np.repeat(np.asarray(sigma, dtype=np.float64) ** 2, 2)
        if drift is not None:
            d = np.concatenate([d, np.asarray(drift.sigma, dtype=np.float64) ** 2])
        if errors is None:
            return cls(d, side=side)
        M = errors.operator(GC)
        if drift is not None:
            if errors_e is None or errors_e.P.shape != errors.P.shape:
                raise InputError("the drift rows need errors_e on the same raw samples as errors")
            Js, Je = drift.J_s[:, None, :], drift.J_e[:, None, :]
            M = sp.vstack([M, errors.operator(Js) + errors_e.operator(Je)]).tocsr()
        L = np.hstack([systematic_rows(G, C_VA, errors, drift=drift, errors_e=errors_e),
                       motion_rows(G, C_VA, errors, drift=drift, errors_e=errors_e)])  # fmt: skip
        return cls(d, M, errors.P, L, side=side)

    def _factor_white(self, side):
        self._perm = None
        if self.W is None:
            self._logdet_white = float(np.sum(np.log(self.d)))
            return "diagonal"
        W, n = self.W, self.n
        m = W.shape[1]
        lo, hi = _row_spans(W)
        bw_samples = int(np.max(hi - lo, initial=0))
        order = np.argsort(lo, kind="stable")
        lo_s, hi_s = lo[order], np.maximum.accumulate(hi[order])
        bw_rows = int(np.max(np.searchsorted(lo_s, hi_s, side="right") - 1 - np.arange(n), initial=0))
        if side is None:  # flops; the sparse products (W Wᵀ, W x) weighted as ~20x slower than BLAS
            r = 0 if self.L is None else self.L.shape[1]
            nnz_col = np.bincount(W.indices, minlength=m).astype(np.float64)
            cost_rows = 20.0 * float(nnz_col @ nnz_col) + _chol_flops(n, bw_rows) + 4.0 * r * n * bw_rows
            cost_samples = (
                1.2 * W.nnz * (bw_samples + 1.0)
                + _chol_flops(m, bw_samples)
                + r * (4.0 * m * bw_samples + 40.0 * W.nnz)
            )
            side = "samples" if cost_samples < cost_rows else "rows"
        if side == "samples":
            ab = _gram_banded(W, self.d, lo, min(bw_samples, m - 1))
            ab[0] += 1.0  # C = I + Wᵀ D⁻¹ W
            self._chol = _BandCholesky(ab)
            self._logdet_white = float(np.sum(np.log(self.d)) + self._chol.logdet)
        elif side == "rows":
            Wp = W[order]
            B = (Wp @ Wp.T + sp.diags(self.d[order])).tocsr()
            self._perm = order
            self._chol = _BandCholesky(_banded_lower(B, min(bw_rows, n - 1)))
            self._logdet_white = self._chol.logdet
        else:
            raise InputError(f"side must be 'samples' or 'rows', got {side!r}")
        return side

    def _factor_low_rank(self):
        self._BiL = None
        self._logdet_cap = 0.0
        if self.L is None:
            return
        self._BiL = self._solve_white(self.L)
        cap = np.eye(self.L.shape[1]) + self.L.T @ self._BiL
        self._cap = sla.cho_factor(cap, lower=True)
        self._logdet_cap = float(2.0 * np.sum(np.log(np.diag(self._cap[0]))))

    # ------------------------------------------------------------------------ operations
    def _solve_white(self, X):
        """B⁻¹ X, B = D + W Wᵀ."""
        Xd = X / self.d.reshape((-1,) + (1,) * (X.ndim - 1))
        if self.side == "diagonal":
            return Xd
        if self.side == "samples":
            z = self._chol.solve(self.W.T @ Xd)
            dz = self.W @ z
            return Xd - dz / self.d.reshape((-1,) + (1,) * (X.ndim - 1))
        out = np.empty_like(Xd)
        out[self._perm] = self._chol.solve(X[self._perm])
        return out

    def _check(self, X):
        X = np.asarray(X, dtype=np.float64)
        if X.ndim not in (1, 2) or X.shape[0] != self.n:
            raise InputError(f"expected an array of shape ({self.n},) or ({self.n}, k), got {X.shape}")
        return X

    def solve(self, X):
        """Σ⁻¹ X for X of shape (n,) or (n, k)."""
        X = self._check(X)
        BiX = self._solve_white(X)
        if self._BiL is None:
            return BiX
        return BiX - self._BiL @ sla.cho_solve(self._cap, self.L.T @ BiX)

    def matvec(self, X):
        """Σ X for X of shape (n,) or (n, k) (no factor used)."""
        X = self._check(X)
        out = X * self.d.reshape((-1,) + (1,) * (X.ndim - 1))
        if self.W is not None:
            out = out + self.W @ (self.W.T @ X)
        if self.L is not None:
            out = out + self.L @ (self.L.T @ X)
        return out

    def __matmul__(self, X):
        return self.matvec(X)

    def normal(self, H):
        """The GLS normal matrix ``Hᵀ Σ⁻¹ H`` (k × k) of H (n × k)."""
        H = self._check(H)
        return H.T @ self.solve(H)

    def quad(self, y):
        """``yᵀ Σ⁻¹ y`` (the χ² of residuals y)."""
        y = self._check(y)
        return float(y @ self.solve(y))

    def sandwich(self, T):
        """``T Σ Tᵀ`` for T of shape (k, n): the covariance of the linear estimate T y."""
        T = np.asarray(T, dtype=np.float64)
        return T @ self.matvec(T.T)

    def logdet(self):
        """``log det Σ``."""
        return self._logdet_white + self._logdet_cap

    def toarray(self):
        """The dense Σ (n × n): for tests at small n only."""
        return self.matvec(np.eye(self.n))
