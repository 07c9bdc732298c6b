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

from .._checks import as_float64
from ..errors import ConvergenceWarning, GeometryWarning, InputError
from ._wahba_inputs import prepare_wahba_inputs, unit_into
from ._wahba_solvers import inv3_sym, lambda_max_sym3, solve_eigh, solve_quest, solve_svd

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
        """1σ angular errors [rad] along the principal axes of ``cov``, ascending, shape (..., 3).

        Examples
        --------
        >>> import numpy as np
        >>> from boresight.attitude import quest
        >>> from boresight.constants import ARCSEC
        >>> u_I = np.eye(3)
        >>> res = quest(u_I, u_I, sigma=np.full(3, 1.0 * ARCSEC))
        >>> np.round(res.sigma_axes / ARCSEC, 6)  # 1σ [arcsec] along the principal axes
        array([0.707107, 0.707107, 0.707107])
        """
        return np.sqrt(np.clip(np.linalg.eigvalsh(np.where(np.isfinite(self.cov), self.cov, 0.0)), 0, None))


# --------------------------------------------------------------------------------------------------
# shared driver


def _dcm_soa(q):
    """C(q) for unit q (4, W) as nested tuples of (W,) arrays (the formula of quaternion.dcm_from_quat)."""
    q0, q1, q2, q3 = q
    s0, s1, s2, s3 = q0 * q0, q1 * q1, q2 * q2, q3 * q3
    p12, p03, p13, p02, p23, p01 = q1 * q2, q0 * q3, q1 * q3, q0 * q2, q2 * q3, q0 * q1
    return (
        (s0 + s1 - s2 - s3, 2.0 * (p12 + p03), 2.0 * (p13 - p02)),
        (2.0 * (p12 - p03), s0 - s1 + s2 - s3, 2.0 * (p23 + p01)),
        (2.0 * (p13 + p02), 2.0 * (p23 - p01), s0 - s1 - s2 + s3),
    )


def _moments(b, r, a, unit_weights):
    """B = Σ a_i b_i r_iᵀ [SB] Eq. (2) and R = Σ a_i r_i r_iᵀ as nested tuples of (W,) entries.

    ``b`` and ``r`` are (3, W, n) (components first), ``a`` (W, n) with Σa = 1 per window. With
    unit weights (a = 1/n) the sums are scaled by 1/n once instead of weighting every term.
    """
    if unit_weights:
        inv_n = 1.0 / a.shape[1]

        def dot(x, y):
            out = np.einsum("wn,wn->w", x, y)
            out *= inv_n
            return out
    else:

        def dot(x, y):
            return np.einsum("wn,wn,wn->w", a, x, y)

    B = tuple(tuple(dot(b[i], r[j]) for j in range(3)) for i in range(3))
    R = tuple(dot(r[i], r[j]) for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)))
    return B, R


def _stack_B(B, sel=slice(None)):
    """B as a (W, 3, 3) array (of the windows ``sel``) for the eigen and SVD solvers."""
    return np.stack([np.stack([B[i][j][sel] for j in range(3)], axis=-1) for i in range(3)], axis=-2)


def _loss_sum(b, r, C, a, unit_weights, res):
    """Σ a_i |b_i − C r_i|² per window, from the residuals (not Σa − λmax, which cancels).

    ``res`` is a (W, 3, n) work array, reused from block to block.
    """
    W, n = a.shape
    Cm = np.empty((W, 3, 3))
    for i in range(3):
        for j in range(3):
            Cm[:, i, j] = C[i][j]
    np.matmul(Cm, r.transpose(1, 0, 2), out=res)  # C u_I
    np.subtract(b.transpose(1, 0, 2), res, out=res)  # u_V − C u_I
    if unit_weights:
        out = np.einsum("wkn,wkn->w", res, res)
        out *= 1.0 / n
        return out
    return np.einsum("wkn,wkn,wn->w", res, res, a)


def _covariance(C, Ginv, var, out):
    """Shuster's P = C G⁻¹ Cᵀ · var into ``out`` (W, 3, 3) (G⁻¹ as its 6 unique entries)."""
    g00, g01, g02, g11, g12, g22 = (g * var for g in Ginv)
    Gm = ((g00, g01, g02), (g01, g11, g12), (g02, g12, g22))
    M = [[C[i][0] * Gm[0][j] + C[i][1] * Gm[1][j] + C[i][2] * Gm[2][j] for j in range(3)] for i in range(3)]
    for i in range(3):
        for j in range(i, 3):
            out[:, i, j] = M[i][0] * C[j][0] + M[i][1] * C[j][1] + M[i][2] * C[j][2]
            if j != i:
                out[:, j, i] = out[:, i, j]


_BLOCK = 4096
"""Windows per block of the solver: its (W,) temporaries stay small (in cache, off the mmap path)."""

_BLOCK_VECTORS = 65536
"""At most this many vectors per block: the normalised (3, block, n) work arrays stay in cache."""


def _solve_block(
    method, b, r, a, wsum, cov_source, n_used, unit_weights, max_iter, single, out, fallbacks, work
):
    """Solve the windows of one block into ``out`` = (q (W, 4), loss, cov (W, 3, 3), condition, valid)."""
    q_out, loss_out, cov_out, cond_out, valid_out = out
    B, R = _moments(b, r, a, unit_weights)
    # information matrix in I axes, G = Σ a_i (I − r_i r_iᵀ) (Σ a_i = 1): its σ ratio and inverse
    R00, R01, R02, R11, R12, R22 = R
    G = (1.0 - R00, -R01, -R02, 1.0 - R11, -R12, 1.0 - R22)
    Gadj, detG = inv3_sym(*G)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        Ginv = tuple(c / detG for c in Gadj)
        lmax_G = lambda_max_sym3(*G)
        condition = np.sqrt(lmax_G * lambda_max_sym3(*Ginv))
    enough = n_used >= 2
    if not (detG > 0.0).all():
        condition = np.where(detG > 0.0, condition, np.inf)
    if not enough.all():
        condition = np.where(enough, condition, np.nan)
    valid = enough & (condition <= SINGULAR_CONDITION)
    cond_out[...] = condition
    valid_out[...] = valid
    if single and not valid[0]:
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
        B = tuple(tuple(np.where(valid, B[i][j], (i == j) / 3.0) for j in range(3)) for i in range(3))

    if method == "quest":
        with np.errstate(divide="ignore", invalid="ignore"):
            gap = 2.0 * lmax_G / condition**2  # 2 μmin of G, ≈ λmax − λ₂ of K
            if not all_valid:
                gap = np.where(valid, gap, 1.0)
        q, checks, step, fval, resid = solve_quest(B, max_iter, gap)
        bad = valid & ~(checks["converged"] & checks["resolved"] & checks["residual"])
        if bad.any():
            q[:, bad] = solve_eigh(_stack_B(B, bad)).T
            fallbacks.append(
                (
                    int(np.count_nonzero(bad)),
                    int(np.count_nonzero(valid & ~checks["converged"])),
                    int(np.count_nonzero(valid & checks["converged"] & ~checks["resolved"])),
                    np.max(step[bad]),
                    np.max(fval[bad]),
                    np.max(resid[bad]),
                )
            )
    elif method == "q-method":
        q = solve_eigh(_stack_B(B)).T
    else:
        q = solve_svd(_stack_B(B)).T
    q = _canonical_soa(q)

    C = _dcm_soa(q)
    loss = 0.5 * wsum * _loss_sum(b, r, C, a, unit_weights, work)  # [SB] Eq. (2)
    with np.errstate(divide="ignore", invalid="ignore"):
        var = 1.0 / wsum if cov_source == "sigma" else 2.0 * loss / ((2.0 * n_used - 3.0) * wsum)
    if not all_valid:
        var = np.where(valid, var, 0.0)  # windows without weight are invalid; their cov is NaN-filled below
    # Shuster: P = [Σ w_i (I − b_i b_iᵀ)]⁻¹ with b_i = C u_I,i, that is C G⁻¹ Cᵀ / Σw
    _covariance(C, Ginv, var, cov_out)
    q_out[...] = q.T
    loss_out[...] = loss
    if not all_valid:
        nan = ~valid
        q_out[nan] = np.nan
        loss_out[nan] = np.nan
        cov_out[nan] = np.nan


def _solve(method, u_V, u_I, weights, sigma, mask, max_iter, condition_warn):
    vectors, a, wsum, n_used, n_dropped, batch_shape, cov_source = prepare_wahba_inputs(
        u_V, u_I, weights, sigma, mask
    )
    (u_V, n2_V, unit_V), (u_I, n2_I, unit_I) = vectors
    W, n, _ = u_V.shape
    unit_weights = weights is None and sigma is None and mask is None
    q, loss, cov = np.empty((W, 4)), np.empty(W), np.empty((W, 3, 3))
    condition, valid = np.empty(W), np.empty(W, dtype=bool)
    fallbacks = []
    block = max(1, min(_BLOCK, _BLOCK_VECTORS // n))
    m = min(W, block)
    b_blk, r_blk, work = np.empty((3, m, n)), np.empty((3, m, n)), np.empty((m, 3, n))  # reused per block
    for start in range(0, W, block):
        blk = slice(start, min(start + block, W))
        k = blk.stop - blk.start
        b, r = b_blk[:, :k], r_blk[:, :k]
        unit_into(b, u_V[blk], n2_V[blk], unit_V)
        unit_into(r, u_I[blk], n2_I[blk], unit_I)
        _solve_block(method, b, r, a[blk], wsum[blk], cov_source, n_used[blk], unit_weights, max_iter,
                     not batch_shape, (q[blk], loss[blk], cov[blk], condition[blk], valid[blk]), fallbacks,
                     work[:k])  # fmt: skip
    n_fallback = sum(f[0] for f in fallbacks)
    if n_fallback:
        n_conv, n_res = sum(f[1] for f in fallbacks), sum(f[2] for f in fallbacks)
        step, fval, resid = (max(f[k] for f in fallbacks) for k in (3, 4, 5))
        warnings.warn(
            f"QUEST fell back to the eigen-solution of K (q-method) for {n_fallback} of {W} window(s):"
            f" {n_conv} where Newton on λmax did not converge in max_iter={max_iter} iteration(s)"
            f" (largest last |Δλ| = {step:.3g}, residual |f(λ)| = {fval:.3g}),"
            f" {n_res} where λmax is not resolved from the next eigenvalue (near-degenerate: poor"
            f" geometry), {n_fallback - n_conv - n_res} that failed the eigenvector check"
            f" (largest ‖(K − λI)q‖ = {resid:.3g})",
            ConvergenceWarning,
            stacklevel=3,
        )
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


def _canonical_soa(q):
    """:func:`~boresight.attitude.quaternion.canonical` for q (4, W), returned as a (W, 4) array's transpose.

    q0 > 0, or when q0 = 0 the first non-zero component > 0; ``+ 0.0`` clears negative zeros.
    """
    lead = q[0]
    if not lead.all():  # exactly 180°: the first non-zero vector component decides
        lead = lead.copy()
        for k in (1, 2, 3):
            lead = np.where(lead == 0.0, q[k], lead)
    out = np.empty((q.shape[1], 4)).T
    neg = lead < 0.0
    if neg.any():
        np.multiply(q, np.where(neg, -1.0, 1.0), out=out)
        out += 0.0
    else:
        np.add(q, 0.0, out=out)
    return out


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
        Cap on the Newton iterations (docs/reliability.md §21). ``max_iter=0`` takes no step, so every window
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

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import dcm_from_quat, quat_from_rotvec, quest
    >>> q_VI = quat_from_rotvec([0.1, -0.2, 0.3])
    >>> u_I = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.6, 0.8, 0.0]])
    >>> u_V = u_I @ dcm_from_quat(q_VI).T  # u_V = C_VI u_I
    >>> res = quest(u_V, u_I)
    >>> np.allclose(res.q, q_VI), bool(res.valid)
    (True, True)
    """
    if int(max_iter) < 0:
        raise InputError(f"max_iter must be ≥ 0, got {max_iter}")
    return _solve("quest", u_V, u_I, weights, sigma, mask, int(max_iter), condition_warn)


def q_method(u_V, u_I, weights=None, sigma=None, *, mask=None, condition_warn=DEFAULT_CONDITION_WARN):
    """Attitude q_VI as the top eigenvector of Davenport's K by ``numpy.linalg.eigh`` (batched).

    Davenport's q-method [MM2000], [SB] Eq. (2): a cross-check for :func:`quest` with the same
    contract — parameters (less ``max_iter``), result, errors, warnings, covariance model and
    validity rules are those documented there.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import dcm_from_quat, q_method, quat_from_rotvec
    >>> q_VI = quat_from_rotvec([0.1, -0.2, 0.3])
    >>> u_I = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.6, 0.0, 0.8]])
    >>> np.allclose(q_method(u_I @ dcm_from_quat(q_VI).T, u_I).q, q_VI)
    True
    """
    return _solve("q-method", u_V, u_I, weights, sigma, mask, 0, condition_warn)


def svd_wahba(u_V, u_I, weights=None, sigma=None, *, mask=None, condition_warn=DEFAULT_CONDITION_WARN):
    """Attitude q_VI by Markley's SVD method (batched): ``B = U S Vᵀ``, ``C = U diag(1, 1, det U det V) Vᵀ``.

    A cross-check for :func:`quest` [MM2000] with the same contract (parameters less ``max_iter``,
    result, errors, warnings, covariance and validity as documented there); the DCM is turned into
    a quaternion by :func:`~boresight.attitude.quaternion.quat_from_dcm`.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import dcm_from_quat, quat_from_rotvec, svd_wahba
    >>> q_VI = quat_from_rotvec([0.1, -0.2, 0.3])
    >>> u_I = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.6, 0.0, 0.8]])
    >>> np.allclose(svd_wahba(u_I @ dcm_from_quat(q_VI).T, u_I).q, q_VI)
    True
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

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.attitude import dcm_from_quat, quat_from_rotvec, quest_ragged
    >>> q_VI = quat_from_rotvec([0.1, -0.2, 0.3])
    >>> u_I = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.6, 0.0, 0.8], [0.0, 0.6, 0.8], [0.0, 0.0, 1.0]])
    >>> res = quest_ragged(u_I @ dcm_from_quat(q_VI).T, u_I, starts=[0, 1], stops=[3, 5])
    >>> res.q.shape, bool(np.allclose(res.q, q_VI))
    ((2, 4), True)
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
