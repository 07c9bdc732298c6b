"""Star identification of the telescope's TDI transits ([SB] Sec. 5 inputs).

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
   ``no_attitude`` (q_AI raised DataRangeError at t_s: no cluster attitude there), ``no_consensus``
   (the vote found no mode with
   ``min_consensus`` supporters: *every* transit is rejected, since a gate from an a-priori σ of
   arcminutes would accept wrong stars; the best candidate is still listed), ``no_candidate``
   (nothing in the wide search),
   ``gated_out`` (nothing inside the χ² gate), ``magnitude_mismatch`` (in the gate, but
   ``|m_meas − m_cat| > magnitude_gate_mag + band_mismatch_mag``), ``ambiguous`` (two or more
   candidates in both gates and the best not far more likely), ``duplicate_claim`` (one catalog star
   matched by two or more transits and the best claim not far more likely), else ``matched``.

5. **Acquisition** (:mod:`.star_acquisition`), when the a-priori pass finds too few stars: no consensus,
   fewer than ``min_consensus`` or ``acquisition_matched_fraction`` of the transits matched, or a
   consensus correction outside the a-priori gate (χ²(3) at ``gate_probability``: the wide search was
   cut). The alignment is searched with no prior within ``acquisition_radius_rad`` (3°), judged against
   the support a wrong alignment would gather by chance, and steps 1-4 are run again around the acquired
   alignment with the same ``alignment_sigma``: the decisions are then those of a run whose nominal
   alignment were good. The refined pass is kept only when it matches at least the significant support
   and no fewer transits than the a-priori pass; otherwise the a-priori result stands and the failed
   acquisition is the first warning. ``result.acquisition`` says what was done; ``delta_V`` is always
   relative to the configured nominal alignment.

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
* Layout: :mod:`.star_results` holds the tuning, the result records, the decisions and the accounting;
  :mod:`.star_candidates` the wide search and the prediction covariance; :mod:`.star_consensus` the
  vote, the alignment correction and the gate / re-solve loop; :mod:`.star_acquisition` the search with
  no prior. This module validates the inputs and drives the steps.
"""

import warnings
from dataclasses import dataclass

import numpy as np

from .._checks import as_float64
from ..attitude import compose, dcm_from_quat, rotvec_from_quat
from ..constants import ARCSEC, DEG
from ..errors import ConvergenceWarning, DataRangeError, GeometryWarning, InputError
from ..instruments.projection import direction_V_from_pixel
from ..instruments.telescope import CentroidNoise, TelescopeGeometry
from .star_acquisition import StarAcquisition, acquire
from .star_candidates import TransitObserver, find_candidates, proper_motion_pad, tangent_basis
from .star_consensus import consensus_correction, gate_until_stable
from .star_results import MATCHED_CODE, StarIdConfig, star_id_result

__all__ = ["identify_stars"]

ARCMIN = 60.0 * ARCSEC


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
    basis = tangent_basis(u_V)
    q_AI_t, att_ok = _attitude(q_AI, t) if n else (np.zeros((0, 4)), np.zeros(0, dtype=bool))
    ctx = _Context(t, u_V, basis, dcm_from_quat(q_AI_t), att_ok, sig_att, sig_c, mag, catalog, epoch, orbit,
                   proper_motion_pad(catalog, epoch, t),
                   float(np.max(np.arccos(np.clip(-u_V[:, 0], -1, 1)))) if n else 0.0)  # fmt: skip

    # 1.-4. the a-priori pass around the nominal alignment
    ps = _prior_pass(ctx, q_VA_nom, sig_al, cfg)
    acq = None
    n_live = int(np.count_nonzero(att_ok))
    trigger = _acquisition_trigger(ps, sig_al, n_live, cfg) if cfg.acquisition else None
    if trigger is not None:
        ps, acq = _acquire_and_refine(ctx, q_VA_nom, sig_al, cfg, ps, trigger)

    warn = []
    if acq is not None:
        warn.append(acq.summary())
    if not ps.consensus_ok:
        warn.append(
            f"consensus: only {ps.support} transit(s) support the vote's mode (need {cfg.min_consensus});"
            " every transit is rejected (no_consensus); is the misalignment beyond the search radius"
            " (alignment_sigma · search_sigmas) or the catalog/epoch/frames wrong?"
        )
    if not ps.converged:
        warn.append(f"star identification: statuses still changing after {cfg.max_iterations} passes")
    n_no_att = int(np.count_nonzero(~att_ok))
    if n_no_att:
        warn.append(f"{n_no_att} transit(s) outside the cluster attitude's data (no_attitude)")
    failed = acq is not None and not acq.acquired
    if not ps.consensus_ok:  # one warning: the failed acquisition, then the a-priori pass
        msg = warn[int(acq is not None)]
        warnings.warn(f"{warn[0]}; {msg}" if failed else msg, GeometryWarning, stacklevel=2)
    elif failed:
        warnings.warn(warn[0], GeometryWarning, stacklevel=2)
    elif not ps.converged:
        warnings.warn(warn[-1 - bool(n_no_att)], ConvergenceWarning, stacklevel=2)
    # the correction reported relative to the *configured* nominal alignment
    q_corr = compose(ps.q_corr, ps.q_rel)
    C_VI_nom = dcm_from_quat(q_VA_nom) @ ctx.C_AI
    return star_id_result(ps.state, ps.pairs, order, n, t, u_V, C_VI_nom, q_corr, q_VA_nom, ps.P_delta,
                          ps.support, ps.consensus_ok, ps.iterations, catalog, ps.observer, att_ok, warn, cfg,
                          acq)  # fmt: skip


# ------------------------------------------------------------------------------------------ the passes
@dataclass(frozen=True)
class _Context:
    """What does not depend on the alignment: the transits in canonical order and their inputs."""

    t: np.ndarray
    u_V: np.ndarray
    basis: np.ndarray
    C_AI: np.ndarray
    att_ok: np.ndarray
    sig_att: np.ndarray
    sig_c: np.ndarray
    mag: np.ndarray
    catalog: object
    epoch: object
    orbit: object
    pm_pad: float
    r_field: float

    def frames(self, q_VA):
        """C_VI (n, 3, 3) and the attitude covariance in V axes (n, 3, 3) with the alignment q_VA."""
        C_VA = dcm_from_quat(q_VA)
        P_att_V = C_VA @ (self.sig_att[:, :, None] ** 2 * np.eye(3)) @ C_VA.T
        return C_VA @ self.C_AI, P_att_V

    def candidates(self, C_VI, radius, cfg):
        """The wide search of step 1 around the predictions of C_VI, radius (n,) [rad]."""
        u_pred_I = np.einsum("nji,nj->ni", C_VI, self.u_V)
        observer = TransitObserver(self.epoch, self.orbit, self.t)  # the observer state, once per transit
        pairs = find_candidates(self.catalog, self.epoch, self.orbit, self.t, self.u_V, u_pred_I, C_VI,
                                self.att_ok, radius, cfg.aberration_pad_rad + self.pm_pad, self.mag, cfg,
                                observer)  # fmt: skip
        return pairs, observer


@dataclass(frozen=True)
class _Pass:
    """One a-priori pass (steps 1-4) around ``compose(q_rel, q_VA_nominal)``."""

    q_rel: np.ndarray
    pairs: object
    observer: object
    state: tuple
    q_corr: np.ndarray
    P_delta: np.ndarray
    support: int
    consensus_ok: bool
    iterations: int
    converged: bool

    @property
    def n_matched(self):
        return int(np.count_nonzero(self.state[0] == MATCHED_CODE))


def _prior_pass(ctx, q_VA_nom, sig_al, cfg, q_rel=None):
    """Steps 1-4 around ``compose(q_rel, q_VA_nom)`` with the a-priori σ ``sig_al`` (3,) [rad]."""
    q_rel = np.array([1.0, 0.0, 0.0, 0.0]) if q_rel is None else q_rel
    n = ctx.t.size
    C_VI, P_att_V = ctx.frames(compose(q_rel, q_VA_nom))
    # 1. wide search around the prediction
    radius = cfg.search_sigmas * np.sqrt(sig_al.max() ** 2 + ctx.sig_att.max(initial=0.0) ** 2 + ctx.sig_c**2)
    pairs, observer = ctx.candidates(C_VI, radius, cfg)
    # 2. consensus by a 2-D vote
    q_corr, P_delta, prior_inv, support, consensus_ok = consensus_correction(
        pairs, ctx.u_V, ctx.basis, ctx.sig_c, P_att_V, sig_al, ctx.sig_att, ctx.r_field, cfg
    )
    # 3.-4. gate, decide, re-solve until the statuses stop changing
    state, q_corr, P_delta, iterations, converged = gate_until_stable(
        pairs, q_corr, P_delta, prior_inv, n, ctx.u_V, ctx.basis, ctx.sig_c, P_att_V, ctx.att_ok,
        consensus_ok, cfg,
    )  # fmt: skip
    return _Pass(q_rel, pairs, observer, state, q_corr, P_delta, support, consensus_ok, iterations, converged)


def _acquisition_trigger(ps, sig_al, n_live, cfg):
    """Why the a-priori pass found too few stars (None: it sufficed)."""
    if n_live == 0:
        return None
    if not ps.consensus_ok:
        return "no_consensus"
    if ps.n_matched < max(cfg.min_consensus, cfg.acquisition_matched_fraction * n_live):
        return "too_few_matched"
    # a correction beyond the a-priori gate: the wide search was cut and the prior pulls the solve
    from scipy.special import gammaincinv

    d = rotvec_from_quat(ps.q_corr) / np.maximum(sig_al, 1e-3 * ARCSEC)
    if float(d @ d) > 2.0 * float(gammaincinv(1.5, cfg.gate_probability)):  # χ²(3) at gate_probability
        return "prior_inconsistent"
    return None


def _acquire_and_refine(ctx, q_VA_nom, sig_al, cfg, prior, trigger):
    """Step 0: acquire with no prior, then the a-priori pass around the acquired alignment."""
    R = cfg.acquisition_radius_rad
    C_VI, P_att_V = ctx.frames(q_VA_nom)
    radius = np.full(ctx.t.size, R + cfg.acquisition_vote_radius_rad) + cfg.search_sigmas * ctx.sig_c
    pairs, _ = ctx.candidates(C_VI, radius, cfg)
    q_acq, info = acquire(pairs, ctx.u_V, ctx.basis, ctx.sig_c, P_att_V, ctx.sig_att, ctx.r_field, cfg)
    refined, n_refined = None, 0
    if q_acq is not None:
        refined = _prior_pass(ctx, q_VA_nom, sig_al, cfg, q_rel=q_acq)
        n_refined = refined.n_matched
        if not refined.consensus_ok or refined.n_matched < info["support_min"]:
            info["reason"] = (
                f"the refined pass around the acquired alignment matched {refined.n_matched} transit(s),"
                f" fewer than the {info['support_min']} needed"
            )
            refined = None
        elif refined.n_matched < prior.n_matched:
            info["reason"] = (
                f"the refined pass matched {refined.n_matched} transit(s), the a-priori pass"
                f" {prior.n_matched}"
            )
            refined = None
    acq = StarAcquisition(trigger=trigger, acquired=refined is not None, n_matched_prior=prior.n_matched,
                          n_matched_refined=n_refined, **info)  # fmt: skip
    return (prior if refined is None else refined), acq
