"""Wahba's problem, batched over windows: QUEST, the q-method and the SVD method ([SB] Sec. 3, Eq. (2)).

Given unit vectors ``u_V`` measured in a frame V and the same directions ``u_I`` known in I, find
the attitude ``q_VI`` (``C_VI @ u_I ≈ u_V``) that minimises the paper's loss

    L(C) = ½ Σ w_i |u_V,i − C u_I,i|²                                     [SB] Eq. (2)

The optimum is the eigenvector of Davenport's K (built from B = Σ w u_V u_Iᵀ) with the largest
eigenvalue λmax [SB] Eq. (2). :func:`quest` finds λmax by Newton's method on the characteristic
polynomial of K and the eigenvector from the adjugate of (K − λmax I) (classic QUEST, [MM2000]);
:func:`q_method` takes the eigenvector from ``numpy.linalg.eigh`` and :func:`svd_wahba` uses
Markley's SVD solution; all three share the input checks, the loss, the covariance and the
validity rules, and return a :class:`WahbaResult`. Every function works on any number of leading
window axes at once; :func:`quest_ragged` takes windows of different lengths (possibly overlapping)
as index ranges into flat arrays.

References
----------
[SB] the paper, Sec. 3, Eq. (2).
[MM2000] F. L. Markley and D. Mortari, "Quaternion attitude estimation using vector observations",
    J. Astronaut. Sci. 48 (2000) 359-380.
[Shuster1981] M. D. Shuster and S. D. Oh, "Three-axis attitude determination from vector
    observations", J. Guid. Control 4 (1981) 70-77 (QUEST and its measurement model).
"""

import warnings
from dataclasses import dataclass

import numpy as np

from .._checks import as_float64, check_finite, describe_index
from ..errors import ConvergenceWarning, GeometryWarning, InputError
from .quaternion import canonical, quat_from_dcm

__all__ = [
    "DEFAULT_CONDITION_WARN",
    "SINGULAR_CONDITION",
    "WahbaResult",
    "q_method",
    "quest",
    "quest_ragged",
    "svd_wahba",
]

DEFAULT_CONDITION_WARN = 1e3
"""Default σ ratio (sqrt of largest/smallest covariance eigenvalue) above which a GeometryWarning is
issued. A 1.3° × 1.3° field of 10 stars has a twist/tilt ratio of about 100-200 and does not warn."""

SINGULAR_CONDITION = 1e6
"""σ ratio above which a window's attitude is treated as singular (valid=False): the rotation about
the weakest axis is then set to no better than ~eps·ratio² ≈ 1e-4 rad by rounding alone (e.g. all
vectors collinear)."""

_NEWTON_RTOL = 1e-13  # |Δλ| below this (λmax ≈ 1 after weight normalisation) counts as converged
_EPS = np.finfo(np.float64).eps
_MAX_REFINE = 3  # extra Rayleigh steps for windows not yet at rounding level
_RESID_DONE = 4.0  # ‖(K − λI) q‖ below this many eps/gap is at rounding level (measured: ≤ 1.3)
_GAP_RESOLVE = 0.1  # Newton's λ uncertainty must be below this fraction of the gap λmax − λ₂
_RESID_FAIL = 1e3  # the cheap check: an eigen-residual above this many eps/gap falls back to eigh


@dataclass(frozen=True)
class WahbaResult:
    """Solution of Wahba's problem for a batch of windows (shapes for batch shape ``(...)``).

    Attributes
    ----------
    q : ndarray, shape (..., 4)
        Canonical (q0 ≥ 0) attitude q_VI: ``dcm_from_quat(q) @ u_I ≈ u_V``. NaN where not ``valid``.
    loss : ndarray, shape (...)
        ``L = ½ Σ w_i |u_V,i − C(q) u_I,i|²`` [SB] Eq. (2), from the residuals (weights as given, or
        1/σ²; then L is dimensionless). NaN where not ``valid``.
    cov : ndarray, shape (..., 3, 3)
        Covariance [rad²] of the small rotation-vector error, components in V:
        ``δθ = rotvec_from_quat(compose(q_true, conj(q_est)))``, i.e. ``C_true = C(δθ) C_est``.
        NaN where not ``valid``.
    condition : ndarray, shape (...)
        sqrt(largest / smallest eigenvalue of ``cov``): the σ ratio of the worst to the best
        determined axis (inf or NaN for singular windows).
    valid : ndarray of bool, shape (...)
        False for windows with fewer than 2 usable vectors or a singular geometry (condition above
        ``SINGULAR_CONDITION``).
    n_used : ndarray of int, shape (...)
        Vectors with non-zero weight (and ``mask`` True) in each window.
    n_dropped : int
        Total number of vectors dropped for a zero weight (or infinite σ); masked padding is not
        counted.
    cov_source : str
        ``"sigma"`` (covariance from the given σ) or ``"residuals"`` (weights scaled by the
        a-posteriori unit-weight variance 2L/(2n−3)).
    method : str
        ``"quest"``, ``"q-method"`` or ``"svd"``.
    n_fallback : int
        Windows where QUEST fell back to the eigen-solution (always 0 for the other methods).
    """

    q: np.ndarray
    loss: np.ndarray
    cov: np.ndarray
    condition: np.ndarray
    valid: np.ndarray
    n_used: np.ndarray
    n_dropped: int
    cov_source: str
    method: str
    n_fallback: int

    @property
    def sigma_axes(self):
        """1σ angular errors [rad] along the principal axes of ``cov``, ascending, shape (..., 3)."""
        return np.sqrt(np.clip(np.linalg.eigvalsh(np.where(np.isfinite(self.cov), self.cov, 0.0)), 0, None))


# --------------------------------------------------------------------------------------------------
# input preparation (shared by the three solvers)


def _where(flat_index, batch_shape, n):
    """'window (i, j), vector k' for a flat index into (..., n)."""
    w, k = divmod(int(flat_index), n)
    win = describe_index(w, batch_shape).replace("row", "window").replace("index", "window")
    return (win if batch_shape else "the single window") + f", vector {k}"


def _unit(u, name):
    """u / |u| over the last axis (a contiguous copy when already unit to rounding); zero is an error."""
    n2 = u[..., 0] * u[..., 0] + u[..., 1] * u[..., 1] + u[..., 2] * u[..., 2]
    if np.abs(n2 - 1.0).max(initial=0.0) <= 4.0 * _EPS:
        return np.ascontiguousarray(u)
    if np.any(n2 == 0.0):
        first = int(np.flatnonzero(n2 == 0.0)[0])
        raise InputError(
            f"{name} has a zero vector at {_where(first, n2.shape[:-1], n2.shape[-1])}; unit directions"
            " are expected: remove or mask that vector"
        )
    return u / np.sqrt(n2)[..., None]


def _weights(weights, sigma, mask, shape, batch_shape):
    """Relative weights a (Σa = 1 per window), Σw, n_used, n_dropped and the covariance source."""
    n = shape[-1]
    W = int(np.prod(batch_shape, dtype=np.int64))
    if weights is None and sigma is None and mask is None:  # unit weights: the fast common case
        return np.full((W, n), 1.0 / n), np.full(W, float(n)), np.full(W, n), 0, "residuals"
    if sigma is not None:
        cov_source, name, raw = "sigma", "sigma", as_float64(sigma, "sigma")
        with np.errstate(invalid="ignore"):
            bad = np.isnan(raw) | (raw <= 0.0)
        rule = "each σ must be > 0 [rad] (σ = inf drops the vector)"
    else:
        cov_source, name = "residuals", "weights"
        raw = np.ones(()) if weights is None else as_float64(weights, "weights")
        with np.errstate(invalid="ignore"):
            bad = ~np.isfinite(raw) | (raw < 0.0)
        rule = "weights must be finite and ≥ 0 (0 drops the vector)"
    try:
        raw = np.broadcast_to(raw, shape)
        bad = np.broadcast_to(bad, shape)
    except ValueError:
        raise InputError(f"expected {name} of shape {shape} (..., n), got {raw.shape}") from None
    if mask is not None:
        bad = bad & mask
        raw = np.where(mask, raw, np.inf if sigma is not None else 0.0)  # padding carries no weight
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"{name} at {_where(first, batch_shape, n)} is {float(raw.reshape(-1)[first])!r}: {rule};"
            f" {int(bad.sum())} bad value(s) in all"
        )
    raw = raw.reshape(W, n)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if sigma is not None:
            smin = np.min(raw, axis=-1)
            rel = (smin[:, None] / raw) ** 2  # w / w_max without overflow for tiny σ
            wmax = 1.0 / (smin * smin)
        else:
            wmax = np.max(raw, axis=-1)
            rel = raw / wmax[:, None]
    rel = np.where(np.isfinite(rel), rel, 0.0)
    used = rel > 0.0
    n_used = np.count_nonzero(used, axis=-1)
    n_in = n * W if mask is None else int(np.count_nonzero(mask))
    n_dropped = n_in - int(n_used.sum())
    wsum_rel = rel.sum(axis=-1)
    ok = n_used > 0
    a = rel / np.where(ok, wsum_rel, 1.0)[:, None]
    wsum = np.where(ok, wmax * wsum_rel, 0.0)
    return a, wsum, n_used, n_dropped, cov_source


def _prepare(u_V, u_I, weights, sigma, mask):
    """Checked float64 unit vectors flattened to (W, n, 3), with the weights of :func:`_weights`."""
    u_V = as_float64(u_V, "u_V", (3,))
    u_I = as_float64(u_I, "u_I", (3,))
    if u_V.ndim < 2 or u_I.ndim < 2:
        raise InputError(f"expected u_V and u_I of shape (..., n, 3), got {u_V.shape} and {u_I.shape}")
    try:
        shape = np.broadcast_shapes(u_V.shape, u_I.shape)
    except ValueError:
        raise InputError(
            f"u_V of shape {u_V.shape} and u_I of shape {u_I.shape} do not broadcast to (..., n, 3)"
        ) from None
    batch_shape, n = shape[:-2], shape[-2]
    if n == 0:
        raise InputError(f"expected at least one vector per window, got u_V of shape {u_V.shape}")
    if weights is not None and sigma is not None:
        raise InputError("give either weights or sigma, not both (weights = 1/sigma²)")
    u_V = np.broadcast_to(u_V, shape)
    u_I = np.broadcast_to(u_I, shape)
    if mask is not None:
        mask = np.asarray(mask)
        if mask.dtype != bool:
            raise InputError(f"expected mask of dtype bool (True = use), got {mask.dtype}")
        try:
            mask = np.broadcast_to(mask, shape[:-1])
        except ValueError:
            raise InputError(f"expected mask of shape {shape[:-1]}, got {mask.shape}") from None
        if not mask.all():
            # masked entries are padding: their content is never used, not even checked
            u_V = np.where(mask[..., None], u_V, 1.0)
            u_I = np.where(mask[..., None], u_I, 1.0)
    check_finite(u_V, "u_V")
    check_finite(u_I, "u_I")
    b = _unit(u_V, "u_V").reshape(-1, n, 3)
    r = _unit(u_I, "u_I").reshape(-1, n, 3)
    a, wsum, n_used, n_dropped, cov_source = _weights(weights, sigma, mask, shape[:-1], batch_shape)
    return b, r, a, wsum, n_used, n_dropped, batch_shape, cov_source


# --------------------------------------------------------------------------------------------------
# small batched linear algebra, components first: each matrix entry is an array over the W windows


def _inv3_sym(g00, g01, g02, g11, g12, g22):
    """Adjugate entries (c00, c01, c02, c11, c12, c22) and determinant of symmetric 3x3 matrices."""
    c00 = g11 * g22 - g12 * g12
    c01 = g02 * g12 - g01 * g22
    c02 = g01 * g12 - g02 * g11
    c11 = g00 * g22 - g02 * g02
    c12 = g01 * g02 - g00 * g12
    c22 = g00 * g11 - g01 * g01
    det = g00 * c00 + g01 * c01 + g02 * c02
    return (c00, c01, c02, c11, c12, c22), det


def _lambda_max_sym3(g00, g01, g02, g11, g12, g22):
    """Largest eigenvalue of symmetric 3x3 matrices (trigonometric closed form; accurate for the largest)."""
    m = (g00 + g11 + g22) / 3.0
    d0, d1, d2 = g00 - m, g11 - m, g22 - m
    off = g01 * g01 + g02 * g02 + g12 * g12
    p2 = (d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * off) / 6.0
    p = np.sqrt(p2)
    det = d0 * (d1 * d2 - g12 * g12) - g01 * (g01 * d2 - g12 * g02) + g02 * (g01 * g12 - d1 * g02)
    pos = p2 > 0.0
    rr = det / (2.0 * np.where(pos, p * p2, 1.0))
    phi = np.arccos(np.clip(np.where(pos, rr, 0.0), -1.0, 1.0)) / 3.0
    return m + 2.0 * p * np.cos(phi)


def _K(B):
    """Davenport's K, shape (W, 4, 4), scalar first [SB] Eq. (2)."""
    sig = np.trace(B, axis1=-2, axis2=-1)  # [SB] Eq. (2): tr B
    z = np.stack([B[:, 1, 2] - B[:, 2, 1], B[:, 2, 0] - B[:, 0, 2], B[:, 0, 1] - B[:, 1, 0]], axis=-1)
    K = np.empty((B.shape[0], 4, 4))
    K[:, 0, 0] = sig
    K[:, 0, 1:] = z
    K[:, 1:, 0] = z
    K[:, 1:, 1:] = B + np.swapaxes(B, -1, -2) - sig[:, None, None] * np.eye(3)  # [SB] Eq. (2)
    return K


class _Davenport:
    """Components of K from B (W, 3, 3): σ = tr B, z = Σ a b × r, S = B + Bᵀ [SB] Eq. (2)."""

    def __init__(self, B=None):
        if B is None:
            return
        Bs = np.ascontiguousarray(B.transpose(1, 2, 0))
        self.sig = Bs[0, 0] + Bs[1, 1] + Bs[2, 2]  # [SB] Eq. (2): tr B
        self.z = (Bs[1, 2] - Bs[2, 1], Bs[2, 0] - Bs[0, 2], Bs[0, 1] - Bs[1, 0])  # [SB] Eq. (2): z
        s00, s11, s22 = 2.0 * Bs[0, 0], 2.0 * Bs[1, 1], 2.0 * Bs[2, 2]  # [SB] Eq. (2): S = B + Bᵀ
        s01, s02, s12 = Bs[0, 1] + Bs[1, 0], Bs[0, 2] + Bs[2, 0], Bs[1, 2] + Bs[2, 1]
        self.S = (s00, s01, s02, s11, s12, s22)

    def subset(self, idx):
        out = _Davenport()
        out.sig = self.sig[idx]
        out.z = tuple(c[idx] for c in self.z)
        out.S = tuple(c[idx] for c in self.S)
        return out

    def adjugate_column(self, lam):
        """The largest-diagonal column of adj(K − λI), normalised, shape (4, W).

        At λ = λmax, adj(K − λI) = Π_{k≠max}(λ_k − λ) v vᵀ, so every column is ∝ v; the one with the
        largest diagonal is the best conditioned (as in Shepperd's method), at every angle incl. 180°.
        """
        sig = self.sig
        a01, a02, a03 = self.z
        s00, a12, a13, s11, a23, s22 = self.S
        a00 = sig - lam
        spl = sig + lam
        a11, a22, a33 = s00 - spl, s11 - spl, s22 - spl
        # 2x2 minors of rows (0, 1) and of rows (2, 3): Laplace expansion of the symmetric 4x4
        s0 = a00 * a11 - a01 * a01
        s1 = a00 * a12 - a01 * a02
        s2 = a00 * a13 - a01 * a03
        s3 = a01 * a12 - a11 * a02
        s4 = a01 * a13 - a11 * a03
        s5 = a02 * a13 - a12 * a03
        c5 = a22 * a33 - a23 * a23
        c4 = a12 * a33 - a13 * a23
        c3 = a12 * a23 - a13 * a22
        c2 = a02 * a33 - a03 * a23
        c1 = a02 * a23 - a03 * a22
        b00 = a11 * c5 - a12 * c4 + a13 * c3
        b01 = -a01 * c5 + a02 * c4 - a03 * c3
        b02 = a13 * s5 - a23 * s4 + a33 * s3
        b03 = -a12 * s5 + a22 * s4 - a23 * s3
        b11 = a00 * c5 - a02 * c2 + a03 * c1
        b12 = -a03 * s5 + a23 * s2 - a33 * s1
        b13 = a02 * s5 - a22 * s2 + a23 * s1
        b22 = a03 * s4 - a13 * s2 + a33 * s0
        b23 = -a02 * s4 + a12 * s2 - a23 * s0
        b33 = a02 * s3 - a12 * s1 + a22 * s0
        adj = np.array(
            [[b00, b01, b02, b03], [b01, b11, b12, b13], [b02, b12, b22, b23], [b03, b13, b23, b33]]
        )
        j = np.argmax(np.abs(np.array([b00, b11, b22, b33])), axis=0)
        col = np.take_along_axis(adj, j[None, None, :], axis=1)[:, 0, :]
        return col / np.sqrt(col[0] * col[0] + col[1] * col[1] + col[2] * col[2] + col[3] * col[3])

    def rayleigh(self, q):
        """Rayleigh quotient λ = qᵀKq and eigen-residual ‖(K − λI) q‖ for unit q of shape (4, W)."""
        q0, q1, q2, q3 = q
        z1, z2, z3 = self.z
        s00, s01, s02, s11, s12, s22 = self.S
        sig = self.sig
        k0 = sig * q0 + z1 * q1 + z2 * q2 + z3 * q3
        k1 = z1 * q0 + (s00 - sig) * q1 + s01 * q2 + s02 * q3
        k2 = z2 * q0 + s01 * q1 + (s11 - sig) * q2 + s12 * q3
        k3 = z3 * q0 + s02 * q1 + s12 * q2 + (s22 - sig) * q3
        lam = q0 * k0 + q1 * k1 + q2 * k2 + q3 * k3
        e0, e1, e2, e3 = k0 - lam * q0, k1 - lam * q1, k2 - lam * q2, k3 - lam * q3
        return lam, np.sqrt(e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3)


# --------------------------------------------------------------------------------------------------
# the three solvers on B (W, 3, 3); each returns q (W, 4), not yet canonical


def _solve_eigh(B):
    _, vecs = np.linalg.eigh(_K(B))
    return vecs[..., :, -1]


def _solve_svd(B):
    U, _, Vt = np.linalg.svd(B)
    d = np.linalg.det(U) * np.linalg.det(Vt)
    U = U.copy()
    U[..., :, 2] *= d[..., None]
    return quat_from_dcm(U @ Vt)


def _solve_quest(B, max_iter, gap):
    """Classic QUEST [MM2000]: Newton on the characteristic polynomial of K, then the adjugate.

    ``gap`` (W,) estimates the smallest eigenvalue gap λmax − λ₂ of K (twice the smallest eigenvalue
    of Σ a (I − r rᵀ)); the adjugate's rounding leaves an eigen-residual ‖(K − λI) q‖ of about
    eps/gap, and an angle error of the same order, as eigh has. Returns q (W, 4), the mask of
    windows that passed, and diagnostics (last |Δλ|, |f(λ)|, eigen-residual).
    """
    dav = _Davenport(B)
    sig = dav.sig
    z1, z2, z3 = dav.z
    s00, s01, s02, s11, s12, s22 = dav.S
    # characteristic polynomial f(λ) = λ⁴ − (a+b)λ² − cλ + (ab + cσ − d) (Shuster's form, [MM2000])
    m00, m11, m22 = s11 * s22 - s12 * s12, s00 * s22 - s02 * s02, s00 * s11 - s01 * s01
    kappa = m00 + m11 + m22  # tr adj S
    delta = s00 * m00 - s01 * (s01 * s22 - s12 * s02) + s02 * (s01 * s12 - s11 * s02)  # det S
    sz1 = s00 * z1 + s01 * z2 + s02 * z3
    sz2 = s01 * z1 + s11 * z2 + s12 * z3
    sz3 = s02 * z1 + s12 * z2 + s22 * z3
    ca = sig * sig - kappa
    cb = sig * sig + (z1 * z1 + z2 * z2 + z3 * z3)
    cc = delta + (z1 * sz1 + z2 * sz2 + z3 * sz3)
    cd = sz1 * sz1 + sz2 * sz2 + sz3 * sz3
    c2 = ca + cb
    c0 = ca * cb + cc * sig - cd
    fbound = 64.0 * _EPS * (1.0 + np.abs(c2) + np.abs(cc) + np.abs(ca * cb) + np.abs(cc * sig) + np.abs(cd))
    lam = np.ones_like(sig)  # λmax ≤ Σa = 1: Newton from above converges monotonically
    converged = np.zeros(sig.shape, dtype=bool)
    step = np.full_like(sig, np.inf)
    fval = np.full_like(sig, np.inf)
    for _ in range(max_iter):
        lam2 = lam * lam
        f = (lam2 - c2) * lam2 - cc * lam + c0
        fp = 4.0 * lam2 * lam - 2.0 * c2 * lam - cc
        ok = ~converged & (fp > 0.0)
        st = np.where(ok, f / np.where(ok, fp, 1.0), 0.0)
        step = np.where(converged, step, np.where(ok, np.abs(st), np.inf))
        fval = np.where(converged, fval, np.abs(f))
        lam = lam - st
        converged |= ok & ((np.abs(st) <= _NEWTON_RTOL) | (np.abs(f) <= fbound))
        if converged.all():
            break
    # λmax must be resolved from λ₂: Newton's rounding-level uncertainty fbound/f'(λ) against the gap
    lam2 = lam * lam
    fp = np.abs(4.0 * lam2 * lam - 2.0 * c2 * lam - cc)
    resolved = fbound <= _GAP_RESOLVE * gap * fp
    q = dav.adjugate_column(lam)
    # Rayleigh-quotient refinement: the Newton λ is good to ~eps/f'(λ) only, which would leave the
    # weakest axis wrong by ~eps/gap²; one Rayleigh step brings that to ~eps/gap, as eigh has.
    lam_r, resid = dav.rayleigh(q)
    q = dav.adjugate_column(lam_r)
    lam_r, resid = dav.rayleigh(q)
    floor = _EPS * (1.0 + 1.0 / gap)  # rounding level of the eigen-residual
    for _ in range(_MAX_REFINE):  # only the windows not yet at rounding level (poor geometry)
        todo = np.flatnonzero(resid > _RESID_DONE * floor)
        if todo.size == 0:
            break
        sub = dav.subset(todo)
        qs = sub.adjugate_column(lam_r[todo])
        lr, rs = sub.rayleigh(qs)
        better = rs < resid[todo]
        take = todo[better]
        q[:, take] = qs[:, better]
        lam_r[take], resid[take] = lr[better], rs[better]
        if not better.any():
            break
    finite = np.isfinite(q).all(axis=0)
    resid = np.where(finite, resid, np.inf)
    # the cheap check: an eigenvector at rounding level, and of λmax (not of λ₂ ≈ λmax − gap)
    ok = (resid <= _RESID_FAIL * floor) & (lam_r >= lam - 0.5 * gap)
    checks = {"converged": converged, "resolved": resolved, "residual": ok}
    return np.ascontiguousarray(q.T), checks, step, fval, resid


# --------------------------------------------------------------------------------------------------
# shared driver


def _dcm_soa(q):
    """C(q) for unit q (W, 4) as a (3, 3, W) array (the formula of quaternion.dcm_from_quat)."""
    q0, q1, q2, q3 = q.T
    return np.array(
        [
            [q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2.0 * (q1 * q2 + q0 * q3), 2.0 * (q1 * q3 - q0 * q2)],
            [2.0 * (q1 * q2 - q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2.0 * (q2 * q3 + q0 * q1)],
            [2.0 * (q1 * q3 + q0 * q2), 2.0 * (q2 * q3 - q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3],
        ]
    )


def _solve(method, u_V, u_I, weights, sigma, mask, max_iter, condition_warn):
    b, r, a, wsum, n_used, n_dropped, batch_shape, cov_source = _prepare(u_V, u_I, weights, sigma, mask)
    W = b.shape[0]
    aw = a[:, None, :]
    B = np.matmul(np.swapaxes(b, -1, -2) * aw, r)  # [SB] Eq. (2): B = Σ a_i b_i r_iᵀ
    R = np.matmul(np.swapaxes(r, -1, -2) * aw, r)  # Σ a_i r_i r_iᵀ
    # information matrix in I axes, G = Σ a_i (I − r_i r_iᵀ) (Σ a_i = 1): its σ ratio and inverse
    G = (1.0 - R[:, 0, 0], -R[:, 0, 1], -R[:, 0, 2], 1.0 - R[:, 1, 1], -R[:, 1, 2], 1.0 - R[:, 2, 2])
    Gadj, detG = _inv3_sym(*G)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        Ginv = tuple(c / detG for c in Gadj)
        lmax_G = _lambda_max_sym3(*G)
        condition = np.sqrt(lmax_G * _lambda_max_sym3(*Ginv))
    condition = np.where(detG > 0.0, condition, np.inf)
    condition = np.where(n_used >= 2, condition, np.nan)
    valid = (n_used >= 2) & (condition <= SINGULAR_CONDITION)
    if not batch_shape and not valid[0]:
        if n_used[0] < 2:
            why = f"has {n_used[0]} usable vector(s) (non-zero weight); at least 2 non-collinear are needed"
        else:
            why = (
                f"is singular: the vectors are (near-)collinear, σ ratio {condition[0]:.3g} >"
                f" {SINGULAR_CONDITION:g}; the rotation about their common direction is undetermined."
                " Add a vector in another direction"
            )
        raise InputError(f"Wahba problem: the single window {why}")
    all_valid = bool(valid.all())
    if not all_valid:  # windows that cannot be solved get a harmless stand-in, NaN-filled below
        B = np.where(valid[:, None, None], B, np.eye(3) / 3.0)

    n_fallback = 0
    if method == "quest":
        with np.errstate(divide="ignore", invalid="ignore"):
            gap = np.where(valid, 2.0 * lmax_G / condition**2, 1.0)  # 2 μmin of G, ≈ λmax − λ₂ of K
        q, checks, step, fval, resid = _solve_quest(B, max_iter, gap)
        bad = valid & ~(checks["converged"] & checks["resolved"] & checks["residual"])
        n_fallback = int(np.count_nonzero(bad))
        if n_fallback:
            q[bad] = _solve_eigh(B[bad])
            n_conv = int(np.count_nonzero(valid & ~checks["converged"]))
            n_res = int(np.count_nonzero(valid & checks["converged"] & ~checks["resolved"]))
            warnings.warn(
                f"QUEST fell back to the eigen-solution of K (q-method) for {n_fallback} of {W} window(s):"
                f" {n_conv} where Newton on λmax did not converge in max_iter={max_iter} iteration(s)"
                f" (largest last |Δλ| = {np.max(step[bad]):.3g}, residual |f(λ)| = {np.max(fval[bad]):.3g}),"
                f" {n_res} where λmax is not resolved from the next eigenvalue (near-degenerate: poor"
                f" geometry), {n_fallback - n_conv - n_res} that failed the eigenvector check"
                f" (largest ‖(K − λI)q‖ = {np.max(resid[bad]):.3g})",
                ConvergenceWarning,
                stacklevel=3,
            )
    elif method == "q-method":
        q = _solve_eigh(B)
    else:
        q = _solve_svd(B)
    q = canonical(q) + 0.0  # + 0.0 clears negative zeros

    Cs = _dcm_soa(q)  # (3, 3, W)
    res = b - np.matmul(r, np.ascontiguousarray(Cs.transpose(2, 1, 0)))  # u_V − C u_I
    loss = 0.5 * wsum * np.einsum("wn,wn->w", a, np.einsum("wnk,wnk->wn", res, res))  # [SB] Eq. (2)
    with np.errstate(divide="ignore", invalid="ignore"):
        var = 1.0 / wsum if cov_source == "sigma" else 2.0 * loss / ((2.0 * n_used - 3.0) * wsum)
    var = np.where(valid, var, 0.0)  # windows without weight are invalid; their cov is NaN-filled below
    # Shuster: P = [Σ w_i (I − b_i b_iᵀ)]⁻¹ with b_i = C u_I,i, that is C G⁻¹ Cᵀ / Σw
    g00, g01, g02, g11, g12, g22 = Ginv
    Gi = np.array([[g00, g01, g02], [g01, g11, g12], [g02, g12, g22]]) * var
    C = np.ascontiguousarray(Cs.transpose(2, 0, 1))
    cov = np.matmul(np.matmul(C, np.ascontiguousarray(Gi.transpose(2, 0, 1))), np.swapaxes(C, -1, -2))
    if not all_valid:
        nan = ~valid
        q = np.where(nan[:, None], np.nan, q)
        loss = np.where(nan, np.nan, loss)
        cov = np.where(nan[:, None, None], np.nan, cov)
    if condition_warn is not None:
        poor = valid & (condition > condition_warn)
        if poor.any():
            warnings.warn(
                f"poor geometry in {int(poor.sum())} of {W} window(s): σ ratio (sqrt of largest/smallest"
                f" covariance eigenvalue) up to {np.max(condition[poor]):.3g} > condition_warn="
                f"{condition_warn:g}; the rotation about the weakest axis (e.g. twist about a small field's"
                " axis) is poorly determined. See result.condition; pass condition_warn=None to silence",
                GeometryWarning,
                stacklevel=3,
            )
    return WahbaResult(
        q=q.reshape(*batch_shape, 4),
        loss=loss.reshape(batch_shape),
        cov=cov.reshape(*batch_shape, 3, 3),
        condition=condition.reshape(batch_shape),
        valid=valid.reshape(batch_shape),
        n_used=n_used.reshape(batch_shape),
        n_dropped=n_dropped,
        cov_source=cov_source,
        method=method,
        n_fallback=n_fallback,
    )


def quest(
    u_V, u_I, weights=None, sigma=None, *, mask=None, max_iter=50, condition_warn=DEFAULT_CONDITION_WARN
):
    """Attitude q_VI from vector pairs by QUEST, batched over windows ([SB] Eq. (2), [MM2000]).

    λmax of Davenport's K is found by Newton's method on its characteristic polynomial, started at
    λ = Σa = 1 (an upper bound, so the iteration is monotone), for at most ``max_iter`` steps;
    the quaternion is the largest-diagonal column of adj(K − λmax I), refined once with the
    Rayleigh quotient. This is exact at every rotation angle, 180° included (unlike the Gibbs-vector
    form of QUEST). Windows whose Newton iteration does not converge (or whose eigenvector fails
    the residual check) are solved by ``numpy.linalg.eigh`` instead, with a ConvergenceWarning.

    Parameters
    ----------
    u_V : array_like, shape (..., n, 3)
        Measured unit directions, components in V (normalised here; float32 is upcast).
    u_I : array_like, shape (..., n, 3)
        The same directions known in I (catalog), components in I; broadcast against ``u_V``.
    weights : array_like, shape (..., n), optional
        Non-negative weights a_i of [SB] Eq. (2) (any unit; only ratios matter for q). Zero drops
        the vector (counted in ``n_dropped``). Default: unit weights. Exclusive with ``sigma``.
    sigma : array_like, shape (..., n), optional
        Per-vector 1σ angular noise [rad] (per tangential axis); weights = 1/σ². ``inf`` drops the
        vector. With ``sigma`` the covariance is ``cov_source="sigma"``; otherwise it is scaled by
        the residuals (``"residuals"``).
    mask : array_like of bool, shape (..., n), optional
        False marks padding: those entries are ignored entirely (not checked, not counted as dropped).
    condition_warn : float or None
        σ ratio (``WahbaResult.condition``) above which one GeometryWarning is issued for the call;
        None disables it. Default ``DEFAULT_CONDITION_WARN`` = 1e3.
    max_iter : int
        Cap on the Newton iterations (RELIABILITY 21). ``max_iter=0`` takes no step, so every window
        falls back to the eigen-solution.

    Returns
    -------
    WahbaResult
        q_VI (canonical), loss, covariance [rad²] of δθ in V, condition, validity and counts.

    Raises
    ------
    InputError
        Bad shapes, non-finite or zero vectors, negative/NaN weights or non-positive/NaN σ (naming
        the window and vector), both ``weights`` and ``sigma``; for a single window (no batch axes)
        also fewer than 2 usable vectors or a singular (collinear) geometry.

    Warns
    -----
    GeometryWarning
        Once per call, when some valid window has ``condition > condition_warn``.
    ConvergenceWarning
        Once per call, naming how many windows fell back and the last Newton step and residual.

    Notes
    -----
    Covariance (Shuster's QUEST measurement model [Shuster1981]): each measured direction is the
    true one plus a small noise perpendicular to it, isotropic in the tangent plane with 1σ = σ_i
    per axis, independent between vectors, and the reference directions u_I are exact. Then
    ``cov = [Σ (1/σ_i²)(I − b_i b_iᵀ)]⁻¹`` to first order in σ, with b_i the estimated V
    directions ``C(q) u_I,i``. ``cov`` is the covariance of
    ``δθ = rotvec_from_quat(compose(q_true, conj(q_est)))`` (components in V, [rad]), i.e.
    ``C_true = C(δθ) C_est``. Without ``sigma``, the weights are taken as 1/σ² up to one common
    unknown factor, estimated from the residuals as the a-posteriori unit-weight variance
    ``2 L / (2 n_used − 3)`` (2 n_used measured components, 3 attitude parameters).

    Validity: a window needs at least 2 usable vectors and ``condition ≤ SINGULAR_CONDITION``
    (near-collinear vectors make the rotation about their direction undetermined); invalid
    windows have q, loss and cov NaN, and are not solved. The loss is computed from the residuals
    with the final q, not as Σw − λmax (which cancels catastrophically for small residuals).
    """
    if int(max_iter) < 0:
        raise InputError(f"max_iter must be ≥ 0, got {max_iter}")
    return _solve("quest", u_V, u_I, weights, sigma, mask, int(max_iter), condition_warn)


def q_method(u_V, u_I, weights=None, sigma=None, *, mask=None, condition_warn=DEFAULT_CONDITION_WARN):
    """Attitude q_VI as the top eigenvector of Davenport's K by ``numpy.linalg.eigh`` (batched).

    Davenport's q-method [MM2000], [SB] Eq. (2): a cross-check for :func:`quest`, same contract.

    Parameters
    ----------
    u_V : array_like, shape (..., n, 3)
        Measured unit directions, components in V (normalised here; float32 is upcast).
    u_I : array_like, shape (..., n, 3)
        The same directions known in I (catalog), components in I; broadcast against ``u_V``.
    weights : array_like, shape (..., n), optional
        Non-negative weights a_i of [SB] Eq. (2) (any unit; only ratios matter for q). Zero drops
        the vector (counted in ``n_dropped``). Default: unit weights. Exclusive with ``sigma``.
    sigma : array_like, shape (..., n), optional
        Per-vector 1σ angular noise [rad] (per tangential axis); weights = 1/σ². ``inf`` drops the
        vector. With ``sigma`` the covariance is ``cov_source="sigma"``; otherwise it is scaled by
        the residuals (``"residuals"``).
    mask : array_like of bool, shape (..., n), optional
        False marks padding: those entries are ignored entirely (not checked, not counted as dropped).
    condition_warn : float or None
        σ ratio (``WahbaResult.condition``) above which one GeometryWarning is issued for the call;
        None disables it. Default ``DEFAULT_CONDITION_WARN`` = 1e3.

    Returns
    -------
    WahbaResult
        q_VI (canonical), loss, covariance [rad²] of δθ in V, condition, validity and counts.

    Raises
    ------
    InputError
        Bad shapes, non-finite or zero vectors, negative/NaN weights or non-positive/NaN σ (naming
        the window and vector), both ``weights`` and ``sigma``; for a single window (no batch axes)
        also fewer than 2 usable vectors or a singular (collinear) geometry.

    Warns
    -----
    GeometryWarning
        Once per call, when some valid window has ``condition > condition_warn``.

    Notes
    -----
    Covariance (Shuster's QUEST measurement model [Shuster1981]): each measured direction is the
    true one plus a small noise perpendicular to it, isotropic in the tangent plane with 1σ = σ_i
    per axis, independent between vectors, and the reference directions u_I are exact. Then
    ``cov = [Σ (1/σ_i²)(I − b_i b_iᵀ)]⁻¹`` to first order in σ, with b_i the estimated V
    directions ``C(q) u_I,i``. ``cov`` is the covariance of
    ``δθ = rotvec_from_quat(compose(q_true, conj(q_est)))`` (components in V, [rad]), i.e.
    ``C_true = C(δθ) C_est``. Without ``sigma``, the weights are taken as 1/σ² up to one common
    unknown factor, estimated from the residuals as the a-posteriori unit-weight variance
    ``2 L / (2 n_used − 3)`` (2 n_used measured components, 3 attitude parameters).

    Validity: a window needs at least 2 usable vectors and ``condition ≤ SINGULAR_CONDITION``
    (near-collinear vectors make the rotation about their direction undetermined); invalid
    windows have q, loss and cov NaN, and are not solved. The loss is computed from the residuals
    with the final q, not as Σw − λmax (which cancels catastrophically for small residuals).
    """
    return _solve("q-method", u_V, u_I, weights, sigma, mask, 0, condition_warn)


def svd_wahba(u_V, u_I, weights=None, sigma=None, *, mask=None, condition_warn=DEFAULT_CONDITION_WARN):
    """Attitude q_VI by Markley's SVD method (batched): ``B = U S Vᵀ``, ``C = U diag(1, 1, det U det V) Vᵀ``.

    A cross-check for :func:`quest` [MM2000], same contract; the DCM is turned into a quaternion by
    :func:`~boresight.attitude.quaternion.quat_from_dcm`.

    Parameters
    ----------
    u_V : array_like, shape (..., n, 3)
        Measured unit directions, components in V (normalised here; float32 is upcast).
    u_I : array_like, shape (..., n, 3)
        The same directions known in I (catalog), components in I; broadcast against ``u_V``.
    weights : array_like, shape (..., n), optional
        Non-negative weights a_i of [SB] Eq. (2) (any unit; only ratios matter for q). Zero drops
        the vector (counted in ``n_dropped``). Default: unit weights. Exclusive with ``sigma``.
    sigma : array_like, shape (..., n), optional
        Per-vector 1σ angular noise [rad] (per tangential axis); weights = 1/σ². ``inf`` drops the
        vector. With ``sigma`` the covariance is ``cov_source="sigma"``; otherwise it is scaled by
        the residuals (``"residuals"``).
    mask : array_like of bool, shape (..., n), optional
        False marks padding: those entries are ignored entirely (not checked, not counted as dropped).
    condition_warn : float or None
        σ ratio (``WahbaResult.condition``) above which one GeometryWarning is issued for the call;
        None disables it. Default ``DEFAULT_CONDITION_WARN`` = 1e3.

    Returns
    -------
    WahbaResult
        q_VI (canonical), loss, covariance [rad²] of δθ in V, condition, validity and counts.

    Raises
    ------
    InputError
        Bad shapes, non-finite or zero vectors, negative/NaN weights or non-positive/NaN σ (naming
        the window and vector), both ``weights`` and ``sigma``; for a single window (no batch axes)
        also fewer than 2 usable vectors or a singular (collinear) geometry.

    Warns
    -----
    GeometryWarning
        Once per call, when some valid window has ``condition > condition_warn``.

    Notes
    -----
    Covariance (Shuster's QUEST measurement model [Shuster1981]): each measured direction is the
    true one plus a small noise perpendicular to it, isotropic in the tangent plane with 1σ = σ_i
    per axis, independent between vectors, and the reference directions u_I are exact. Then
    ``cov = [Σ (1/σ_i²)(I − b_i b_iᵀ)]⁻¹`` to first order in σ, with b_i the estimated V
    directions ``C(q) u_I,i``. ``cov`` is the covariance of
    ``δθ = rotvec_from_quat(compose(q_true, conj(q_est)))`` (components in V, [rad]), i.e.
    ``C_true = C(δθ) C_est``. Without ``sigma``, the weights are taken as 1/σ² up to one common
    unknown factor, estimated from the residuals as the a-posteriori unit-weight variance
    ``2 L / (2 n_used − 3)`` (2 n_used measured components, 3 attitude parameters).

    Validity: a window needs at least 2 usable vectors and ``condition ≤ SINGULAR_CONDITION``
    (near-collinear vectors make the rotation about their direction undetermined); invalid
    windows have q, loss and cov NaN, and are not solved. The loss is computed from the residuals
    with the final q, not as Σw − λmax (which cancels catastrophically for small residuals).
    """
    return _solve("svd", u_V, u_I, weights, sigma, mask, 0, condition_warn)


def quest_ragged(
    u_V,
    u_I,
    starts,
    stops,
    weights=None,
    sigma=None,
    *,
    method="quest",
    max_iter=50,
    condition_warn=DEFAULT_CONDITION_WARN,
):
    """Wahba solutions for windows of different lengths, given as index ranges into flat arrays.

    Window k uses the vectors ``starts[k] <= i < stops[k]``; windows may overlap (e.g. moving
    windows over consecutive stars). The windows are gathered into a zero-padded ``(K, n_max, 3)``
    batch with a ``mask``, so the result equals the padded batched call exactly (no cumulative-sum
    differences, which lose precision).

    Parameters
    ----------
    u_V, u_I : array_like, shape (N, 3)
        Measured (V) and reference (I) unit directions, one row per vector.
    starts, stops : array_like of int, shape (K,)
        Half-open index ranges of the windows, ``0 <= starts[k] <= stops[k] <= N``.
    weights, sigma : array_like, shape (N,), optional
        As in :func:`quest` (exclusive): weights, or 1σ angular noise [rad].
    method : {"quest", "q-method", "svd"}
        The solver.
    max_iter : int
        Newton cap for ``method="quest"``.
    condition_warn : float or None
        As in :func:`quest`.

    Returns
    -------
    WahbaResult
        Batch shape ``(K,)``. Windows with fewer than 2 usable vectors are ``valid=False``.
        ``n_dropped`` counts zero-weight entries once per window that contains them.
    """
    u_V = as_float64(u_V, "u_V", (3,))
    u_I = as_float64(u_I, "u_I", (3,))
    if u_V.ndim != 2 or u_V.shape != u_I.shape:
        raise InputError(
            f"expected flat u_V and u_I of the same shape (N, 3), got {u_V.shape} and {u_I.shape}"
        )
    N = u_V.shape[0]
    starts = np.asarray(starts)
    stops = np.asarray(stops)
    if starts.ndim != 1 or starts.shape != stops.shape or not np.issubdtype(starts.dtype, np.integer):
        raise InputError(
            f"expected integer starts and stops of the same shape (K,), got {starts.dtype} {starts.shape}"
            f" and {stops.dtype} {stops.shape}"
        )
    if not np.issubdtype(stops.dtype, np.integer):
        raise InputError(f"expected integer stops, got {stops.dtype}")
    bad = (starts < 0) | (stops > N) | (stops < starts)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"window {k} has the range [{starts[k]}, {stops[k]}) outside 0 ≤ start ≤ stop ≤ N = {N}"
        )
    if method not in ("quest", "q-method", "svd"):
        raise InputError(f"method must be 'quest', 'q-method' or 'svd', got {method!r}")
    n_max = max(int((stops - starts).max(initial=0)), 1)
    idx = starts[:, None] + np.arange(n_max)
    mask = idx < stops[:, None]
    idx = np.where(mask, idx, 0) if N else np.zeros_like(idx)
    if N == 0:
        u_V = u_I = np.ones((1, 3))
    gathered = {}
    for name, val in (("weights", weights), ("sigma", sigma)):
        if val is not None:
            val = as_float64(val, name)
            if val.shape != (N,):
                raise InputError(f"expected {name} of shape ({N},), got {val.shape}")
            gathered[name] = val[idx] if N else np.ones(idx.shape)
    args = (u_V[idx], u_I[idx], gathered.get("weights"), gathered.get("sigma"), mask)
    return _solve(method, *args, int(max_iter), condition_warn)
