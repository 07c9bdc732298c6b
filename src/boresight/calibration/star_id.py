"""Star identification of the telescope's TDI transits ([SB] Sec. 5 inputs; issue 5 stage 3).

Each registration (t_s, chip, column, magnitude) gives a measured direction ``u_V`` (nominal geometry,
readout line). With the cluster attitude q_AI(t) and the nominal alignment q_VA its inertial direction
is predicted, ``u_pred_I = C_AIᵀ(t) C_VAᵀ u_V``, and matched against the catalog's *apparent*
directions at the transit time (proper motion, deflection, aberration for Earth + spacecraft,
:func:`boresight.sky.apparent_directions_per_star`: the policy of ``docs/conventions.md``).

Algorithm
---------
1. **Wide search.** Catalog stars within ``R_i = k (σ_align,max² + σ_att,max² + σ_c,i²)^½`` of the
   prediction (``k = search_sigmas``), searched on the catalog-epoch kd-tree with ``R`` padded by
   ``aberration_pad_rad`` (annual + orbital aberration ≤ 26") and by the largest proper-motion
   displacement of the catalog between its epoch and the observation; the exact cut is then made on
   the apparent directions.
2. **Consensus.** A misalignment of several arcmin is common to all transits. In the tangent plane of
   ``u_V`` (basis ``e_cross ∥ v2``, ``e_along = e_cross × u_V ∥ v3``) the residual ``u_V − C_VA C_AI u_I``
   of every right pair is the same 2-D offset (the tilt of V) plus a small along-scan spread from the
   roll about the boresight (``≤ k σ_roll · r_field``). Each magnitude-consistent candidate pair votes
   with its 2-D residual; the residual with the most neighbours within ``ρ`` (the mode) wins, its
   neighbours (one per transit, the closest to the mode) are the inliers, and the 3-axis correction
   ``δ`` (``q_VA = compose(quat_from_rotvec(δ), q_VA_nominal)``, δ in V axes) is their weighted
   Gauss-Newton least-squares solution with the a-priori alignment as a prior. Fewer than
   ``min_consensus`` supporting transits: no correction, every transit ``no_consensus``, a warning.
3. **Gate.** With the corrected alignment, each pair's residual ``e`` (2-D, rad) gets the prediction
   covariance ``S = σ_c(m)² I + J (C_VA P_att C_VAᵀ + P_δ) Jᵀ`` with ``J = P [c×]`` (the sensitivity of
   the residual to a rotation of V), and ``χ² = eᵀ S⁻¹ e`` (2 dof) is gated at ``gate_probability``
   (χ²(2) 99.99 %: 18.42). The matched set re-solves δ and P_δ (the least-squares covariance scaled by
   the Birge ratio when above 1), and the gate is run again until the statuses stop changing
   (at most ``max_iterations``).
4. **Decisions** per transit, the first that applies:
   ``no_attitude`` (q_AI raised DataRangeError at t_s), ``no_consensus`` (the vote found no mode with
   ``min_consensus`` supporters: *every* transit is rejected, since a gate from an a-priori σ of
   arcminutes would accept wrong stars; the best candidate is still listed), ``no_candidate``
   (nothing in the wide search),
   ``gated_out`` (nothing inside the χ² gate), ``magnitude_mismatch`` (in the gate, but
   ``|m_meas − m_cat| > magnitude_gate_mag + band_mismatch_mag``), ``ambiguous`` (two or more
   candidates in both gates and the best not far more likely), ``duplicate_claim`` (one catalog star
   matched by two or more transits and the best claim not far more likely), else ``matched``.

Likelihood-ratio rule. Both hypotheses share the Gaussian ``N(0, S)``, so the likelihood ratio of the
best candidate (χ²₁) over the second (χ²₂) is ``exp((χ²₂ − χ²₁)/2)``; the best is accepted when this is at
least ``likelihood_ratio_min`` (default 1e3, i.e. χ²₂ − χ²₁ ≥ 13.8), otherwise the transit is
ambiguous. The same rule settles duplicate claims: the best claim keeps the star when its ratio over
the next claim is at least ``likelihood_ratio_min``; the others (or all) are ``duplicate_claim``.
A magnitude-inconsistent candidate does not make a transit ambiguous. A wrong acceptance needs the
true star at χ² ≥ 13.8 (probability 1e-3) *and* a second star inside the gate.

Notes
-----
* The consensus correction is a by-product for gating, **not** the calibration result.
* Processing runs in a canonical order (sorted by t_s, chip, column, magnitude), so shuffled input
  gives bit-identical results, permuted back to the input order.
* Accounting: ``n_in == n_matched + Σ counts[reason]`` (every reason in :data:`REJECTION_REASONS`
  is a key, zero counts included); every rejection is listed with its reason, 2-D residual, χ² and
  the catalog star behind it where there was one (the best candidate inside the gates; for
  ``gated_out``, the nearest in χ²).
* A scan that sees the same star twice (a full turn, ≥ 24000 s at 0.015°/s) is not supported: both
  transits would be ``duplicate_claim`` unless one is far more likely.
"""

import warnings
from dataclasses import dataclass, field

import numpy as np

from .._checks import as_float64
from ..attitude import compose, dcm_from_quat, quat_from_rotvec, rotvec_from_quat
from ..constants import ARCSEC, DEG
from ..errors import ConvergenceWarning, DataRangeError, GeometryWarning, InputError
from ..instruments.telescope import CentroidNoise, TelescopeGeometry, direction_V_from_pixel
from ..sky.aberration import apparent_directions_per_star
from ..sky.query import chord_from_angle

__all__ = [
    "MATCHED",
    "REJECTION_REASONS",
    "StarIdConfig",
    "StarIdRejection",
    "StarIdResult",
    "identify_stars",
]

ARCMIN = 60.0 * ARCSEC
MATCHED = "matched"
REJECTION_REASONS = (
    "no_attitude",
    "no_consensus",
    "no_candidate",
    "gated_out",
    "magnitude_mismatch",
    "ambiguous",
    "duplicate_claim",
)
"""Rejection reasons, in the order they are tested."""

_NO_ATT, _NO_CONS, _NO_CAND, _GATED, _MAG, _AMBIG, _DUP = range(len(REJECTION_REASONS))
_MATCHED = len(REJECTION_REASONS)
_STATUS_NAMES = (*REJECTION_REASONS, MATCHED)


@dataclass(frozen=True)
class StarIdConfig:
    """Tuning of :func:`identify_stars` (angles in rad, magnitudes in mag).

    Attributes
    ----------
    search_sigmas : float
        Wide-search radius in a-priori σ (4).
    aberration_pad_rad : float
        Padding of the catalog-epoch kd-tree search for aberration and deflection (30").
    magnitude_gate_mag : float
        Allowed ``|m_meas − m_cat|`` (0.5 mag) ...
    band_mismatch_mag : float
        ... plus this allowance for the telescope band against the catalog band (0.3 mag).
    gate_probability : float
        χ²(2) probability of the position gate (0.9999 → χ² ≤ 18.42).
    likelihood_ratio_min : float
        Likelihood ratio the best candidate (or claim) needs over the next one (1e3).
    consensus_radius_floor_rad : float
        Smallest vote radius ρ (5").
    min_consensus : int
        Transits that must support the consensus mode (5).
    max_iterations : int
        Cap on gate / re-solve iterations (5).
    gauss_newton_steps : int
        Relinearisations of each least-squares alignment solve (3).
    """

    search_sigmas: float = 4.0
    aberration_pad_rad: float = 30.0 * ARCSEC
    magnitude_gate_mag: float = 0.5
    band_mismatch_mag: float = 0.3
    gate_probability: float = 0.9999
    likelihood_ratio_min: float = 1.0e3
    consensus_radius_floor_rad: float = 5.0 * ARCSEC
    min_consensus: int = 5
    max_iterations: int = 5
    gauss_newton_steps: int = 3

    def __post_init__(self):
        for name in ("search_sigmas", "aberration_pad_rad", "magnitude_gate_mag", "band_mismatch_mag",
                     "consensus_radius_floor_rad"):  # fmt: skip
            v = float(getattr(self, name))
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"StarIdConfig.{name} must be finite and ≥ 0, got {v}")
            object.__setattr__(self, name, v)
        p = float(self.gate_probability)
        if not 0.0 < p < 1.0:
            raise InputError(f"StarIdConfig.gate_probability must be in (0, 1), got {p}")
        object.__setattr__(self, "gate_probability", p)
        lr = float(self.likelihood_ratio_min)
        if not (np.isfinite(lr) and lr >= 1.0):
            raise InputError(f"StarIdConfig.likelihood_ratio_min must be finite and ≥ 1, got {lr}")
        object.__setattr__(self, "likelihood_ratio_min", lr)
        for name in ("min_consensus", "max_iterations", "gauss_newton_steps"):
            v = int(getattr(self, name))
            if v < 1:
                raise InputError(f"StarIdConfig.{name} must be ≥ 1, got {v}")
            object.__setattr__(self, name, v)

    @property
    def gate_chi2(self):
        """χ²(2) gate value: ``−2 ln(1 − gate_probability)``."""
        return -2.0 * np.log1p(-self.gate_probability)

    @property
    def delta_chi2_min(self):
        """χ² margin the best candidate needs over the next: ``2 ln(likelihood_ratio_min)``."""
        return 2.0 * np.log(self.likelihood_ratio_min)


@dataclass(frozen=True)
class StarIdRejection:
    """One rejected transit: input index, time, reason, residual (cross, along) [rad], χ², catalog star."""

    transit: int
    t_s: float
    reason: str
    residual_V: tuple
    chi2: float
    catalog_index: int
    catalog_id: object


@dataclass(frozen=True)
class StarIdResult:
    """Star identification of the transits, arrays in the *input* order (n transits).

    Attributes
    ----------
    status : ndarray of str, shape (n,)
        ``"matched"`` or one of :data:`REJECTION_REASONS`.
    catalog_index : ndarray of int, shape (n,)
        Catalog row of the match, or of the candidate behind a rejection; −1 where there was none.
    catalog_id : ndarray of object, shape (n,)
        ``catalog.ids`` of ``catalog_index``; None where −1.
    residual_V : ndarray, shape (n, 2)
        Measured minus predicted direction in the tangent plane of u_V, (cross-scan ∥ v2,
        along-scan ∥ v3) [rad], with the consensus alignment; NaN without a candidate.
    chi2 : ndarray, shape (n,)
        ``eᵀ S⁻¹ e`` (2 dof) of that candidate; NaN without one.
    chi2_second : ndarray, shape (n,)
        χ² of the next candidate inside both gates (ambiguity margin); NaN if none.
    cov_V : ndarray, shape (n, 2, 2)
        Prediction covariance S [rad²] in the same tangent basis.
    u_V : ndarray, shape (n, 3)
        Measured directions (nominal geometry).
    u_pred_I : ndarray, shape (n, 3)
        Predicted inertial directions ``C_AIᵀ C_VAᵀ u_V`` with the consensus alignment (NaN: no attitude).
    u_star_I : ndarray, shape (n, 3)
        Apparent catalog direction at t_s of ``catalog_index`` (NaN where −1).
    q_VA_consensus : ndarray, shape (4,)
        Alignment used by the final gate: ``compose(quat_from_rotvec(delta_V), q_VA_nominal)``.
    delta_V : ndarray, shape (3,)
        The consensus correction [rad], V axes (a by-product for gating, not the calibration).
    cov_delta_V : ndarray, shape (3, 3)
        Its covariance [rad²] as used in the gate.
    consensus_support : int
        Transits that supported the 2-D vote's mode.
    consensus_ok : bool
        False when the vote had fewer than ``min_consensus`` supporters (nominal alignment kept).
    iterations : int
        Gate / re-solve passes run after the consensus.
    rejections : tuple of StarIdRejection
        Every rejected transit, in input order.
    counts : dict
        Rejections per reason (every reason a key).
    n_in, n_matched : int
        Transits given and matched: ``n_in == n_matched + sum(counts.values())``.
    warnings : tuple of str
        What went weak (no consensus, unconverged iterations, transits without attitude).
    """

    status: np.ndarray
    catalog_index: np.ndarray
    catalog_id: np.ndarray
    residual_V: np.ndarray
    chi2: np.ndarray
    chi2_second: np.ndarray
    cov_V: np.ndarray
    u_V: np.ndarray
    u_pred_I: np.ndarray
    u_star_I: np.ndarray
    q_VA_consensus: np.ndarray
    delta_V: np.ndarray
    cov_delta_V: np.ndarray
    consensus_support: int
    consensus_ok: bool
    iterations: int
    rejections: tuple
    counts: dict = field(default_factory=dict)
    n_in: int = 0
    n_matched: int = 0
    warnings: tuple = ()

    @property
    def matched(self):
        """ndarray of bool, shape (n,): True for matched transits."""
        return self.status == MATCHED


# ------------------------------------------------------------------------------------------- inputs
def _sigma_centroid(centroid_sigma, geometry, mag, n):
    src = geometry.noise if centroid_sigma is None else centroid_sigma
    if isinstance(src, CentroidNoise):
        m = np.where(np.isfinite(mag), mag, geometry.magnitude_limit)
        s = src.sigma_rad(m)
    elif callable(src):
        s = np.asarray(src(np.where(np.isfinite(mag), mag, geometry.magnitude_limit)), dtype=np.float64)
    else:
        s = as_float64(src, "centroid_sigma")
    s = np.broadcast_to(s, (n,)).astype(np.float64) if s.ndim <= 1 else s
    if s.shape != (n,) or not np.all(np.isfinite(s) & (s > 0)):
        raise InputError(f"centroid_sigma must give finite σ > 0 [rad] of shape ({n},), got {s!r}")
    return s


def _sigma_axes(sigma, name, n=None):
    s = as_float64(sigma, name)
    if s.ndim == 0:
        s = np.full(3, float(s))
    if s.shape != (3,) and not (n is not None and s.shape == (n, 3)):
        want = "a scalar or shape (3,)" + ("" if n is None else f" or ({n}, 3)")
        raise InputError(f"expected {name} as {want} [rad], got shape {s.shape}")
    if not np.all(np.isfinite(s) & (s >= 0)):
        raise InputError(f"{name} must be finite and ≥ 0 [rad], got {s!r}")
    if np.any(s > 10 * DEG):
        raise InputError(f"{name} = {s.max():.4g} rad is not small; is it in degrees, not radians?")
    return s


def _attitude(q_AI, t):
    """q_AI at each t (n, 4) and a mask of the times it answered (DataRangeError → no attitude)."""
    fn = q_AI.q if hasattr(q_AI, "q") and callable(q_AI.q) else q_AI
    if not callable(fn):
        raise InputError(f"q_AI must be a callable t (n,) → (n, 4) or have .q(t), got {type(q_AI).__name__}")
    n = t.size
    ok = np.ones(n, dtype=bool)
    try:
        q = np.asarray(fn(t), dtype=np.float64)
    except DataRangeError:
        q = np.full((n, 4), np.nan)
        for k in range(n):
            try:
                q[k] = np.asarray(fn(t[k : k + 1]), dtype=np.float64).reshape(4)
            except DataRangeError:
                ok[k] = False
    if q.shape != (n, 4):
        raise InputError(f"q_AI(t) must return shape ({n}, 4), got {q.shape}")
    bad = ok & ~np.all(np.isfinite(q), axis=1)
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        raise InputError(f"q_AI(t) returned a non-finite quaternion at t_s = {t[k]!r}")
    q[ok] /= np.linalg.norm(q[ok], axis=1, keepdims=True)
    q[~ok] = (1.0, 0.0, 0.0, 0.0)
    return q, ok


def _tangent_basis(u_V):
    """(e_cross ∥ v2, e_along = e_cross × u ∥ v3) at each u_V, shape (n, 2, 3)."""
    v2 = np.zeros_like(u_V)
    v2[:, 1] = 1.0
    e_c = v2 - np.sum(v2 * u_V, axis=1, keepdims=True) * u_V
    e_c /= np.linalg.norm(e_c, axis=1, keepdims=True)
    e_a = np.cross(e_c, u_V)
    return np.stack([e_c, e_a], axis=1)


# ---------------------------------------------------------------------------------------- the maths
class _Pairs:
    """Candidate (transit, star) pairs in canonical order, with their nominal-V candidate directions."""

    def __init__(self, pi, pj, c_nom_V, mag_ok):
        self.pi, self.pj, self.c_nom_V, self.mag_ok = pi, pj, c_nom_V, mag_ok

    def take(self, sel):
        return _Pairs(self.pi[sel], self.pj[sel], self.c_nom_V[sel], self.mag_ok[sel])


def _residuals(q_corr, c_nom_V, u_V, basis):
    """Residuals e (m, 2), candidate directions c (m, 3) and sensitivities J = P [c×] (m, 2, 3)."""
    c = c_nom_V @ dcm_from_quat(q_corr).T
    e = np.einsum("mkj,mj->mk", basis, u_V - c)
    cx = np.zeros((c.shape[0], 3, 3))
    cx[:, 0, 1], cx[:, 0, 2] = -c[:, 2], c[:, 1]
    cx[:, 1, 0], cx[:, 1, 2] = c[:, 2], -c[:, 0]
    cx[:, 2, 0], cx[:, 2, 1] = -c[:, 1], c[:, 0]
    return e, c, basis @ cx


def _cov(J, sig_c, P_att_V, P_delta):
    """S = σ_c² I + J (P_att_V + P_δ) Jᵀ, shape (m, 2, 2)."""
    P = P_att_V + P_delta
    S = J @ P @ np.swapaxes(J, -1, -2)
    S[:, 0, 0] += sig_c**2
    S[:, 1, 1] += sig_c**2
    return S


def _chi2(e, S):
    return np.einsum("mk,mk->m", e, np.linalg.solve(S, e[..., None])[..., 0])


def _solve_alignment(q_corr, c_nom, u_V, basis, sig_c, P_att_V, prior_inv, steps):
    """Gauss-Newton on δ (V axes) over matched pairs, prior N(0, P0) on the total correction."""
    for _ in range(steps):
        e, _, J = _residuals(q_corr, c_nom, u_V, basis)
        W = np.linalg.inv(_cov(J, sig_c, P_att_V, np.zeros((3, 3))))
        JtW = np.swapaxes(J, -1, -2) @ W
        N = np.sum(JtW @ J, axis=0) + prior_inv
        d_tot = rotvec_from_quat(q_corr)
        b = np.sum((JtW @ e[..., None])[..., 0], axis=0) - prior_inv @ d_tot
        step = np.linalg.solve(N, b)
        q_corr = compose(quat_from_rotvec(step), q_corr)
    e, _, J = _residuals(q_corr, c_nom, u_V, basis)
    W = np.linalg.inv(_cov(J, sig_c, P_att_V, np.zeros((3, 3))))
    N = np.sum(np.swapaxes(J, -1, -2) @ W @ J, axis=0) + prior_inv
    P = np.linalg.inv(N)
    m = e.shape[0]
    if m >= 3:
        birge = float(np.sum(np.einsum("mk,mkl,ml->m", e, W, e))) / max(2 * m - 3, 1)
        P = P * max(1.0, birge)
    return q_corr, 0.5 * (P + P.T)


def _group_best(pi, key, mask, n):
    """Per transit: pair index of the smallest key among masked pairs and of the next (−1 if none)."""
    best = np.full(n, -1)
    second = np.full(n, -1)
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return best, second
    order = idx[np.lexsort((key[idx], pi[idx]))]
    g = pi[order]
    first = np.r_[True, g[1:] != g[:-1]]
    best[g[first]] = order[first]
    nxt = np.flatnonzero(first[:-1] & ~first[1:]) + 1 if order.size > 1 else np.zeros(0, dtype=int)
    second[g[nxt]] = order[nxt]
    return best, second


def _classify(pairs, chi2, n, att_ok, cfg):
    """Statuses (codes), the reported pair per transit and the second pair inside both gates."""
    status = np.where(att_ok, _NO_CAND, _NO_ATT)
    has = np.zeros(n, dtype=bool)
    has[pairs.pi] = True
    pos = chi2 <= cfg.gate_chi2
    both = pos & pairs.mag_ok
    best_any, _ = _group_best(pairs.pi, chi2, np.ones(chi2.shape, dtype=bool), n)
    best_pos, _ = _group_best(pairs.pi, chi2, pos, n)
    best_both, second = _group_best(pairs.pi, chi2, both, n)
    report = np.where(best_both >= 0, best_both, np.where(best_pos >= 0, best_pos, best_any))
    status = np.where(has, _GATED, status)
    status = np.where(best_pos >= 0, _MAG, status)
    status = np.where(best_both >= 0, _MATCHED, status)
    ok2 = second >= 0
    c1 = np.where(best_both >= 0, chi2[np.maximum(best_both, 0)], np.nan)
    c2 = np.where(ok2, chi2[np.maximum(second, 0)], np.nan)
    ambiguous = ok2 & (c2 - c1 < cfg.delta_chi2_min)
    status = np.where(ambiguous, _AMBIG, status)
    # duplicate claims: one star matched by several transits
    tm = np.flatnonzero(status == _MATCHED)
    if tm.size > 1:
        star = pairs.pj[report[tm]]
        order = tm[np.lexsort((c1[tm], star))]
        s = pairs.pj[report[order]]
        start = np.r_[True, s[1:] != s[:-1]]
        grp = np.cumsum(start) - 1
        size = np.bincount(grp)
        dup = size[grp] > 1
        if np.any(dup):
            first_pos = np.flatnonzero(start)
            lead = order[first_pos]
            nxt_c = np.full(first_pos.size, np.inf)
            multi = size > 1
            nxt_c[multi] = c1[order[first_pos[multi] + 1]]
            keep_lead = multi & (nxt_c - c1[lead] >= cfg.delta_chi2_min)
            is_lead = np.zeros(order.size, dtype=bool)
            is_lead[first_pos] = True
            reject = dup & ~(is_lead & keep_lead[grp])
            status[order[reject]] = _DUP
    return status, report, np.where(ok2, second, -1)


# ---------------------------------------------------------------------------------------- the entry
def identify_stars(
    t_s,
    chip,
    column_px,
    magnitude,
    *,
    geometry,
    q_AI,
    attitude_sigma,
    q_VA_nominal,
    catalog,
    epoch,
    orbit=None,
    alignment_sigma=5.0 * ARCMIN,
    centroid_sigma=None,
    config=None,
):
    """Match TDI transits to catalog stars with a consensus alignment and a χ² gate.

    Parameters
    ----------
    t_s, chip, column_px, magnitude : array_like, shape (n,)
        Registrations in any order: time [s after ``epoch``], chip index, column [px], measured
        magnitude (NaN: no magnitude gate for that transit).
    geometry : TelescopeGeometry
        The *nominal* geometry (``geometry.nominal()``): what the ground uses for u_V.
    q_AI : callable or AttitudeSmoother
        ``t (n,) → (n, 4)`` cluster attitude (or an object with ``.q(t)``); DataRangeError at a time
        marks that transit ``no_attitude``.
    attitude_sigma : float or array_like, shape (3,) or (n, 3)
        1σ error of q_AI [rad] per A axis (constant or per transit).
    q_VA_nominal : array_like, shape (4,)
        Nominal alignment of V relative to A.
    catalog : Catalog
        Star catalog (catalog-epoch ICRS directions).
    epoch : boresight.frames.time.Epoch
        Epoch of t_s.
    orbit : object with ``position_velocity_I(t_s)``, optional
        Spacecraft orbit for the orbital aberration; None: geocentric observer.
    alignment_sigma : float or array_like, shape (3,)
        A-priori 1σ of q_VA about nominal [rad] per V axis (default 5 arcmin).
    centroid_sigma : CentroidNoise, callable, float or array_like (n,), optional
        Centroid noise [rad] per axis: a model of magnitude, or per-transit values; default
        ``geometry.noise``.
    config : StarIdConfig, optional

    Returns
    -------
    StarIdResult
    """
    cfg = StarIdConfig() if config is None else config
    if not isinstance(cfg, StarIdConfig):
        raise InputError(f"config must be a StarIdConfig, got {type(cfg).__name__}")
    if not isinstance(geometry, TelescopeGeometry):
        raise InputError(f"geometry must be a TelescopeGeometry, got {type(geometry).__name__}")
    t_in = as_float64(t_s, "t_s")
    col_in = as_float64(column_px, "column_px")
    mag_in = as_float64(magnitude, "magnitude")
    chip_in = np.asarray(chip)
    n = t_in.size
    if t_in.ndim != 1 or col_in.shape != (n,) or mag_in.shape != (n,) or chip_in.shape != (n,):
        raise InputError(
            f"expected t_s, chip, column_px and magnitude of one shape (n,), got {t_in.shape},"
            f" {chip_in.shape}, {col_in.shape} and {mag_in.shape}"
        )
    for name, a in (("t_s", t_in), ("column_px", col_in)):
        if not np.all(np.isfinite(a)):
            k = int(np.flatnonzero(~np.isfinite(a))[0])
            raise InputError(f"{name} of transit {k} is {a[k]!r}; expected a finite value")
    if n and not np.issubdtype(chip_in.dtype, np.integer):
        raise InputError(f"chip must be integer indices, got dtype {chip_in.dtype}")
    q_VA_nom = as_float64(q_VA_nominal, "q_VA_nominal", (4,)).reshape(4)
    if not (np.all(np.isfinite(q_VA_nom)) and abs(np.linalg.norm(q_VA_nom) - 1.0) < 1e-6):
        raise InputError(f"q_VA_nominal must be a unit quaternion, got {q_VA_nom!r}")
    sig_al = _sigma_axes(alignment_sigma, "alignment_sigma")
    sig_att_in = _sigma_axes(attitude_sigma, "attitude_sigma", n)

    # canonical order: results do not depend on the input row order
    mag_key = np.where(np.isfinite(mag_in), mag_in, np.inf)
    order = np.lexsort((mag_key, col_in, chip_in, t_in))
    t, chip_c, col, mag = t_in[order], chip_in[order], col_in[order], mag_in[order]
    sig_att = sig_att_in[order] if sig_att_in.ndim == 2 else np.broadcast_to(sig_att_in, (n, 3))
    sig_c = _sigma_centroid(centroid_sigma, geometry, mag, n)

    u_V = direction_V_from_pixel(geometry, chip_c, col) if n else np.zeros((0, 3))
    basis = _tangent_basis(u_V)
    q_AI_t, att_ok = _attitude(q_AI, t) if n else (np.zeros((0, 4)), np.zeros(0, dtype=bool))
    C_VA_nom = dcm_from_quat(q_VA_nom)
    C_VI_nom = C_VA_nom @ dcm_from_quat(q_AI_t)  # (n, 3, 3)
    C_AV = C_VA_nom.T
    P_att_V = C_VA_nom @ (sig_att[:, :, None] ** 2 * np.eye(3)) @ C_AV  # (n, 3, 3), V axes

    # 1. wide search around the nominal prediction
    r_field = float(np.max(np.arccos(np.clip(-u_V[:, 0], -1, 1)))) if n else 0.0
    radius = cfg.search_sigmas * np.sqrt(sig_al.max() ** 2 + sig_att.max(initial=0.0) ** 2 + sig_c**2)
    pm_pad = _proper_motion_pad(catalog, epoch, t)
    u_pred_nom_I = np.einsum("nji,nj->ni", C_VI_nom, u_V)
    pairs = _candidates(catalog, epoch, orbit, t, u_V, u_pred_nom_I, C_VI_nom, att_ok, radius,
                        cfg.aberration_pad_rad + pm_pad, mag, cfg)  # fmt: skip

    # 2. consensus by a 2-D vote
    warn = []
    P0 = np.diag(sig_al**2)
    prior_inv = np.diag(1.0 / np.maximum(sig_al, 1e-3 * ARCSEC) ** 2)
    q_corr = np.array([1.0, 0.0, 0.0, 0.0])
    P_delta = P0
    e0, _, _ = _residuals(q_corr, pairs.c_nom_V, u_V[pairs.pi], basis[pairs.pi])
    rho = max(
        cfg.consensus_radius_floor_rad,
        cfg.search_sigmas
        * float(
            np.sqrt(sig_att.max(initial=0.0) ** 2 + sig_c.max(initial=0.0) ** 2 + (sig_al[0] * r_field) ** 2)
        ),
    )
    inl = _vote(e0, pairs, rho)
    support = int(np.unique(pairs.pi[inl]).size)
    consensus_ok = support >= cfg.min_consensus
    if consensus_ok:
        sub = pairs.take(inl)
        q_corr, P_delta = _solve_alignment(q_corr, sub.c_nom_V, u_V[sub.pi], basis[sub.pi], sig_c[sub.pi],
                                           P_att_V[sub.pi], prior_inv, cfg.gauss_newton_steps)  # fmt: skip
    else:
        warn.append(
            f"consensus: only {support} transit(s) support the vote's mode (need {cfg.min_consensus});"
            " every transit is rejected (no_consensus); is the misalignment beyond the search radius"
            " (alignment_sigma · search_sigmas) or the catalog/epoch/frames wrong?"
        )

    # 3.-4. gate, decide, re-solve until the statuses stop changing
    def run_gate(q_corr, P_delta):
        e, _, J = _residuals(q_corr, pairs.c_nom_V, u_V[pairs.pi], basis[pairs.pi])
        S = _cov(J, sig_c[pairs.pi], P_att_V[pairs.pi], P_delta)
        chi2 = _chi2(e, S)
        status, report, second = _classify(pairs, chi2, n, att_ok, cfg)
        if not consensus_ok:
            status = np.where(att_ok, _NO_CONS, status)
        return status, report, second, e, chi2, S

    state = run_gate(q_corr, P_delta)
    iterations, converged = 1, not consensus_ok
    if consensus_ok:
        for _ in range(cfg.max_iterations):
            sel = state[1][state[0] == _MATCHED]
            if sel.size < cfg.min_consensus:
                break
            sub = pairs.take(sel)
            q_new, P_new = _solve_alignment(q_corr, sub.c_nom_V, u_V[sub.pi], basis[sub.pi], sig_c[sub.pi],
                                            P_att_V[sub.pi], prior_inv, cfg.gauss_newton_steps)  # fmt: skip
            new = run_gate(q_new, P_new)
            iterations += 1
            q_corr, P_delta = q_new, P_new
            same = np.array_equal(new[0], state[0]) and np.array_equal(new[1], state[1])
            state = new
            if same:
                converged = True
                break
        if not converged:
            warn.append(f"star identification: statuses still changing after {cfg.max_iterations} passes")
    n_no_att = int(np.count_nonzero(~att_ok))
    if n_no_att:
        warn.append(f"{n_no_att} transit(s) outside the cluster attitude's data (no_attitude)")
    if not consensus_ok:
        warnings.warn(warn[0], GeometryWarning, stacklevel=2)
    elif not converged:
        warnings.warn(warn[-1 - bool(n_no_att)], ConvergenceWarning, stacklevel=2)
    return _result(state, pairs, order, n, t, u_V, C_VI_nom, q_corr, q_VA_nom, P_delta, support, consensus_ok,
                   iterations, catalog, epoch, orbit, att_ok, warn, cfg)  # fmt: skip


def _proper_motion_pad(catalog, epoch, t):
    """Largest proper-motion displacement [rad] between the catalog epoch and the observations."""
    known = catalog.pm_known
    if t.size == 0 or not np.any(known):
        return 0.0
    jd1, jd2 = epoch.jd(np.array([t.min(), t.max()]), "TDB")
    jy = 2000.0 + ((np.asarray(jd1) - 2451545.0) + np.asarray(jd2)) / 365.25
    dt_yr = float(np.max(np.abs(jy - catalog.epoch_jyear))) + 1.0  # +1 yr: margin
    pm = np.hypot(catalog.pm_ra_cosdec_mas_yr[known], catalog.pm_dec_mas_yr[known])
    return float(np.max(pm)) * 1e-3 * ARCSEC * dt_yr


def _candidates(catalog, epoch, orbit, t, u_V, u_pred_I, C_VI_nom, att_ok, radius, pad, mag, cfg):
    """(transit, star) pairs within the wide radius of the prediction, on apparent directions."""
    n = t.size
    live = np.flatnonzero(att_ok)
    empty = _Pairs(
        np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp), np.zeros((0, 3)), np.zeros(0, bool)
    )
    if live.size == 0 or len(catalog) == 0:
        return empty
    r_max = float(np.max(radius[live])) + pad
    hits = catalog.kdtree.query_ball_point(
        u_pred_I[live], chord_from_angle(min(r_max, np.pi)), return_sorted=True
    )
    counts = np.fromiter((len(h) for h in hits), dtype=np.intp, count=live.size)
    if counts.sum() == 0:
        return empty
    pi = np.repeat(live, counts)
    pj = np.concatenate([np.asarray(h, dtype=np.intp) for h in hits if len(h)])
    if orbit is None:
        r_I = v_I = None
    else:
        r_n, v_n = orbit.position_velocity_I(t)
        r_I, v_I = np.asarray(r_n)[pi], np.asarray(v_n)[pi]
    u_app = apparent_directions_per_star(catalog, pj, epoch, t[pi], pos_I_m=r_I, vel_I_m_s=v_I).u_I
    c_nom = np.einsum("mij,mj->mi", C_VI_nom[pi], u_app)
    ang = 2.0 * np.arcsin(np.clip(0.5 * np.linalg.norm(c_nom - u_V[pi], axis=1), 0, 1))
    keep = ang <= radius[pi]
    dm = np.abs(mag[pi] - catalog.mag[pj])
    mag_ok = ~(dm > cfg.magnitude_gate_mag + cfg.band_mismatch_mag)  # NaN magnitude: no gate
    del n
    return _Pairs(pi[keep], pj[keep], c_nom[keep], mag_ok[keep])


def _vote(e0, pairs, rho):
    """Inlier pair indices of the 2-D residual mode: one per transit, the closest to the mode."""
    cand = np.flatnonzero(pairs.mag_ok)
    if cand.size == 0:
        return cand
    from scipy.spatial import cKDTree

    pts = e0[cand]
    tree = cKDTree(pts)
    count = tree.query_ball_point(pts, rho, return_length=True)
    k = int(np.argmax(count))  # first maximum in canonical order
    near = np.asarray(tree.query_ball_point(pts[k], rho, return_sorted=True), dtype=np.intp)
    center = np.median(pts[near], axis=0)
    d = np.linalg.norm(pts[near] - center, axis=1)
    sel = cand[near]
    o = np.lexsort((d, pairs.pi[sel]))
    sel = sel[o]
    first = np.r_[True, pairs.pi[sel][1:] != pairs.pi[sel][:-1]]
    return np.sort(sel[first])


def _result(state, pairs, order, n, t, u_V, C_VI_nom, q_corr, q_VA_nom, P_delta, support, consensus_ok,
            iterations, catalog, epoch, orbit, att_ok, warn, cfg):  # fmt: skip
    status_c, report, second, e, chi2, S = state
    has = report >= 0
    rp = np.maximum(report, 0)
    cat_c = np.where(has, pairs.pj[rp] if pairs.pj.size else -1, -1)
    res_c = np.where(has[:, None], e[rp] if e.size else np.nan, np.nan)
    chi2_c = np.where(has, chi2[rp] if chi2.size else np.nan, np.nan)
    chi2_2 = np.where(second >= 0, chi2[np.maximum(second, 0)] if chi2.size else np.nan, np.nan)
    cov_c = np.where(has[:, None, None], S[rp] if S.size else np.nan, np.nan)
    C_corr = dcm_from_quat(q_corr)
    C_VI = C_corr @ C_VI_nom
    u_pred = np.einsum("nji,nj->ni", C_VI, u_V)
    u_pred[~att_ok] = np.nan
    u_star = np.full((n, 3), np.nan)
    if np.any(has):
        k = np.flatnonzero(has)
        if orbit is None:
            r_I = v_I = None
        else:
            r_I, v_I = (np.asarray(a) for a in orbit.position_velocity_I(t[k]))
        u_star[k] = apparent_directions_per_star(
            catalog, cat_c[k], epoch, t[k], pos_I_m=r_I, vel_I_m_s=v_I
        ).u_I

    inv = np.empty(n, dtype=np.intp)
    inv[order] = np.arange(n)

    def back(a):
        return a[inv]

    names = np.array(_STATUS_NAMES)
    status = back(names[status_c])
    cat_idx = back(cat_c)
    ids = np.empty(n, dtype=object)
    ids[:] = [None if j < 0 else catalog.ids[j].item() if hasattr(catalog.ids[j], "item") else catalog.ids[j]
              for j in cat_idx]  # fmt: skip
    res = back(res_c)
    chi2_in = back(chi2_c)
    t_in = back(t)
    rej = tuple(
        StarIdRejection(
            int(k),
            float(t_in[k]),
            str(status[k]),
            (float(res[k, 0]), float(res[k, 1])),
            float(chi2_in[k]),
            int(cat_idx[k]),
            ids[k],
        )
        for k in np.flatnonzero(status != MATCHED)
    )
    counts = {r: int(np.count_nonzero(status == r)) for r in REJECTION_REASONS}
    q_VA = compose(q_corr, q_VA_nom)
    q_VA = q_VA if q_VA[0] >= 0 else -q_VA
    return StarIdResult(
        status=status,
        catalog_index=cat_idx,
        catalog_id=ids,
        residual_V=res,
        chi2=chi2_in,
        chi2_second=back(chi2_2),
        cov_V=back(cov_c),
        u_V=back(u_V),
        u_pred_I=back(u_pred),
        u_star_I=back(u_star),
        q_VA_consensus=q_VA,
        delta_V=rotvec_from_quat(q_corr),
        cov_delta_V=P_delta,
        consensus_support=support,
        consensus_ok=consensus_ok,
        iterations=iterations,
        rejections=rej,
        counts=counts,
        n_in=n,
        n_matched=int(np.count_nonzero(status == MATCHED)),
        warnings=tuple(warn),
    )
