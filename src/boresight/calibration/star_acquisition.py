"""Acquisition of the telescope alignment with no usable prior (first light; step 0 of :mod:`.star_id`).

At first light the misalignment of the telescope is what the calibration is there to measure: it may be
degrees, far beyond the a-priori gate of :mod:`.star_id` (``search_sigmas · alignment_sigma``, 20' by
default). The relative geometry of the transits does not depend on it: with the cluster attitude
q_AI(t) known, a misalignment δ (a rotation of V, constant over the run) moves every transit's catalog
star, predicted with the nominal alignment, by the same rigid rotation in V. This module finds δ with
no knowledge beyond ``|δ| ≤ acquisition_radius_rad`` (a few degrees) by a coarse-to-fine consensus
search, and judges the lock against the number of matches a wrong alignment would gather by chance.

Algorithm
---------
1. **Candidates.** Every catalog star within ``R = acquisition_radius_rad`` (plus the vote radius) of
   each transit's nominal prediction, on apparent directions (:func:`.star_candidates.find_candidates`);
   only magnitude-consistent pairs vote.
2. **Roll grid.** In the tangent plane of ``u_V`` a tilt of V (about v2, v3) is a common 2-D offset of
   the right pairs' residuals to first order (the second order is ≤ ``R² r_field / 2``, 3.4" at
   R = 3°), while a roll ψ about v1 spreads them by ``ψ · r`` across the field (r ≤ r_field, the largest
   field angle of the transits). The roll is therefore searched on a grid ``ψ_k ∈ [−R, R]`` with a step
   ``ρ / r_field``: at the nearest ψ_k the spread left is ≤ ρ / 2.
3. **2-D vote** per ψ_k, as the consensus of :mod:`.star_consensus` but over the whole disc of radius R:
   each pair votes with its residual after the roll ψ_k; the mode is the residual with the most votes
   within ρ, its support the number of distinct transits there.
4. **Significance.** A wrong alignment collects votes at random: with ``m`` votes spread over the disc,
   a cell of radius ρ holds ``λ = m ρ² / R²`` of them on average (or the local density around the mode,
   counted in the annulus 3ρ-30ρ, where that is higher). Over the ``M = 4 n_ψ R² / ρ²`` cells searched
   (the factor 4 for overlapping cells) the chance that any holds ``S`` or more is at most
   ``p = M · P(Poisson(λ) ≥ S)``. The mode is *acquired* when ``p ≤ acquisition_false_lock_probability``
   (1e-9) and ``S ≥ min_consensus``; the smallest such S is reported as ``support_min``.
5. **Fine solve.** The mode's supporters (one per transit, the closest to the mode) give the 3-axis
   correction by the Gauss-Newton solve of :mod:`.star_consensus` from ``(ψ_k, 0, 0)``, with a
   prior of σ = R per axis (no information, only conditioning).

:func:`.star_id.identify_stars` then runs its ordinary a-priori pass (consensus, χ² gate, decisions)
centred on the acquired alignment with the configured ``alignment_sigma``, exactly as a run whose
nominal alignment were good; a lock whose refined pass matches fewer than ``support_min`` transits is
reported as not acquired.

Notes
-----
* The roll about the line of sight (v1) is weakly seen (a field of ±0.7°), so the grid covers it
  explicitly; a tilt about v2 is indistinguishable from a shift of the time tags by ``δ2 / ω`` (the scan
  turns about v2), which the vote absorbs like any other offset.
* A catalog rotated in I (or a wrong epoch, frame or focal length) is no rigid rotation of V over the
  scan and gathers no significant mode: such runs are reported as not acquired, never locked.
* The vote works on the pairs' residual scatter, so its cost is ``O(n_ψ · m log m)``: ~13 roll steps for
  R = 3° and ρ = 20" on a 1.4° field.
"""

import math
from dataclasses import dataclass

import numpy as np

from ..attitude import quat_from_rotvec, rotvec_from_quat
from ..constants import ARCSEC
from .star_candidates import tangent_residuals
from .star_consensus import solve_alignment

__all__ = ["StarAcquisition", "acquisition_record"]

_BACKGROUND_ANNULUS = (3.0, 30.0)  # inner and outer radius of the local-density annulus, in ρ
_CELL_OVERLAP = 4.0  # overlapping cells of the scan statistic per independent cell
_TOP_MODES = 8  # vote peaks per roll whose distinct-transit support is counted


@dataclass(frozen=True)
class StarAcquisition:
    """What the acquisition did (:attr:`.star_results.StarIdResult.acquisition`).

    Attributes
    ----------
    trigger : str
        Why it ran: ``"no_consensus"`` (the a-priori vote found no mode), ``"too_few_matched"`` (fewer
        than ``min_consensus`` or ``acquisition_matched_fraction`` of the transits matched) or
        ``"prior_inconsistent"`` (the a-priori consensus correction lies beyond the gate of the
        a-priori alignment σ: the wide search was cut).
    acquired : bool
        True when the lock is significant and its refined pass confirmed it; the result's
        identifications then come from that pass. False: the result is the a-priori pass's.
    reason : str
        Why not acquired ("" when acquired).
    support : int
        Distinct transits in the best mode.
    support_min : int
        Smallest support that is significant (``p ≤ acquisition_false_lock_probability``) and
        ``≥ min_consensus``.
    expected_random : float
        λ: votes a cell of radius ρ holds by chance (the mean a wrong alignment would gather).
    n_cells : float
        M: cells searched (roll steps × disc area / cell area × overlap).
    false_lock_probability : float
        ``M · P(Poisson(λ) ≥ support)``, capped at 1: the chance that a wrong alignment gathers this
        support somewhere in the search.
    radius_rad, vote_radius_rad : float
        R and ρ [rad].
    n_roll : int
        Roll hypotheses searched.
    n_votes : int
        Magnitude-consistent (transit, star) pairs that voted.
    delta_V : ndarray, shape (3,)
        Acquired correction [rad], V axes: ``q_VA_acquired = compose(quat_from_rotvec(delta_V),
        q_VA_nominal)``; NaN where no mode was found.
    n_matched_prior : int
        Transits the a-priori pass matched.
    n_matched_refined : int
        Transits the refined pass around the acquired alignment matched (0 when not run).
    """

    trigger: str
    acquired: bool
    reason: str
    support: int
    support_min: int
    expected_random: float
    n_cells: float
    false_lock_probability: float
    radius_rad: float
    vote_radius_rad: float
    n_roll: int
    n_votes: int
    delta_V: np.ndarray
    n_matched_prior: int
    n_matched_refined: int = 0

    def summary(self):
        """One line for the warnings of the result."""
        d = np.asarray(self.delta_V) / ARCSEC
        head = (
            f"acquisition ({self.trigger.replace('_', ' ')}): best mode {self.support} transit(s)"
            f" (significant from {self.support_min}; {self.expected_random:.3g} expected by chance per"
            f" cell, {self.n_cells:.3g} cells, false-lock probability {self.false_lock_probability:.2g})"
        )
        if self.acquired:
            return (
                f'{head}; acquired δ_V = ({d[0]:.1f}, {d[1]:.1f}, {d[2]:.1f})", {self.n_matched_refined}'
                f" transit(s) matched around it (a-priori pass: {self.n_matched_prior})"
            )
        return (
            f"{head}; NOT acquired: {self.reason}; the a-priori result is kept. Check the catalog, epoch"
            " and frames, the focal length and pixel pitch of instrument.toml, or widen"
            " [star_id] alignment_sigma_arcsec if the misalignment exceeds the acquisition radius"
            f" ({self.radius_rad / ARCSEC / 3600.0:.3g}°)"
        )


def _finite_or_none(x):
    x = float(x)
    return x if math.isfinite(x) else None


def acquisition_record(result):
    """The star acquisition of a :class:`~.star_results.StarIdResult` as a plain dict (result.json).

    ``mode`` says where the identifications come from: ``"a_priori"`` (the pass around the nominal
    alignment; the acquisition did not run, or ran and did not lock) or ``"acquisition"`` (the pass
    around the acquired alignment). ``offset_arcsec`` is the alignment correction found (V axes,
    relative to the nominal alignment) by the pass used; ``consensus_support`` the transits behind its
    vote. When the acquisition ran, ``acquisition`` holds what it did (:class:`StarAcquisition`: the
    trigger, the candidate pairs that voted, the best mode's support against the significance limit,
    the offset it found), else None.
    """
    acq = result.acquisition
    used = acq is not None and bool(acq.acquired)
    rec = {
        "mode": "acquisition" if used else "a_priori",
        "ran": acq is not None,
        "consensus_ok": bool(result.consensus_ok),
        "consensus_support": int(result.consensus_support),
        "offset_arcsec": [_finite_or_none(x) for x in np.asarray(result.delta_V) / ARCSEC],
        "acquisition": None,
    }
    if acq is not None:
        rec["acquisition"] = {
            "trigger": acq.trigger,
            "acquired": bool(acq.acquired),
            "reason": acq.reason,
            "n_candidates": int(acq.n_votes),
            "n_roll": int(acq.n_roll),
            "support": int(acq.support),
            "support_min": int(acq.support_min),
            "expected_random": _finite_or_none(acq.expected_random),
            "n_cells": _finite_or_none(acq.n_cells),
            "false_lock_probability": _finite_or_none(acq.false_lock_probability),
            "radius_deg": float(acq.radius_rad) / ARCSEC / 3600.0,
            "vote_radius_arcsec": float(acq.vote_radius_rad) / ARCSEC,
            "offset_arcsec": [_finite_or_none(x) for x in np.asarray(acq.delta_V) / ARCSEC],
            "n_matched_prior": int(acq.n_matched_prior),
            "n_matched_refined": int(acq.n_matched_refined),
        }
    return rec


def _poisson_sf(k, lam):
    """P(X ≥ k) for X ~ Poisson(λ), k ≥ 0 integer."""
    if k <= 0:
        return 1.0
    from scipy.special import gammainc

    return float(gammainc(k, lam))


def _support_min(lam, n_cells, p_max, floor):
    k = max(int(floor), 1)
    while n_cells * _poisson_sf(k, lam) > p_max and k < 10_000:
        k += 1
    return k


def _best_mode(e, pi, rho):
    """Best 2-D mode of residuals e (m, 2): (distinct support, member indices, centre)."""
    from scipy.spatial import cKDTree

    tree = cKDTree(e)
    count = tree.query_ball_point(e, rho, return_length=True)
    top = np.argsort(-count, kind="stable")[:_TOP_MODES]
    best = (0, np.zeros(0, dtype=np.intp), np.zeros(2))
    for k in top:
        near = np.asarray(tree.query_ball_point(e[k], rho, return_sorted=True), dtype=np.intp)
        center = np.median(e[near], axis=0)
        near = np.asarray(tree.query_ball_point(center, rho, return_sorted=True), dtype=np.intp)
        if near.size == 0:
            continue
        s = int(np.unique(pi[near]).size)
        if s > best[0]:
            best = (s, near, center)
    return best


def _one_per_transit(near, e, center, pi):
    d = np.linalg.norm(e[near] - center, axis=1)
    o = np.lexsort((d, pi[near]))
    sel = near[o]
    first = np.r_[True, pi[sel][1:] != pi[sel][:-1]]
    return np.sort(sel[first])


def acquire(pairs, u_V, basis, sig_c, P_att_V, sig_att, r_field, cfg):
    """Steps 2-5: the roll grid, the 2-D votes, the significance and the fine solve.

    Parameters
    ----------
    pairs : candidate pairs of :func:`.star_candidates.find_candidates` around the nominal prediction
        within ``acquisition_radius_rad`` (+ ρ).
    u_V, basis, sig_c, P_att_V, sig_att : as in :mod:`.star_consensus` (canonical order).
    r_field : float
        Largest field angle of the transits from −v1 [rad].
    cfg : StarIdConfig

    Returns
    -------
    q_corr : ndarray, shape (4,) or None
        Acquired correction (V axes) when the mode is significant, else None.
    info : dict
        The :class:`StarAcquisition` fields of the vote (support, support_min, expected_random,
        n_cells, false_lock_probability, radius_rad, vote_radius_rad, n_roll, n_votes, delta_V, reason).
    """
    R = cfg.acquisition_radius_rad
    rho = max(
        cfg.acquisition_vote_radius_rad,
        cfg.search_sigmas * float(np.sqrt(sig_att.max(initial=0.0) ** 2 + sig_c.max(initial=0.0) ** 2)),
    )
    step = rho / max(r_field, rho / R, 1e-6)
    n_half = math.ceil(R / step)
    psis = np.linspace(-R, R, 2 * n_half + 1) if n_half else np.zeros(1)
    cand = np.flatnonzero(pairs.mag_ok)
    pi = pairs.pi[cand]
    m = int(cand.size)
    n_cells = _CELL_OVERLAP * psis.size * (R + rho) ** 2 / rho**2
    lam_global = m * rho**2 / (R + rho) ** 2
    p_max = cfg.acquisition_false_lock_probability
    info = {
        "support": 0,
        "support_min": _support_min(lam_global, n_cells, p_max, cfg.min_consensus),
        "expected_random": lam_global,
        "n_cells": n_cells,
        "false_lock_probability": 1.0,
        "radius_rad": R,
        "vote_radius_rad": rho,
        "n_roll": int(psis.size),
        "n_votes": m,
        "delta_V": np.full(3, np.nan),
        "reason": "no magnitude-consistent candidate within the acquisition radius",
    }
    if m == 0:
        return None, info
    c_nom, uu, bb = pairs.c_nom_V[cand], u_V[pi], basis[pi]
    best = None
    for psi in psis:
        q_psi = quat_from_rotvec(np.array([psi, 0.0, 0.0]))
        e, _, _ = tangent_residuals(q_psi, c_nom, uu, bb)
        s, near, center = _best_mode(e, pi, rho)
        if best is None or s > best[0]:
            best = (s, near, center, q_psi, e)
    support, near, center, q_psi, e = best
    # local background around the mode (a crowded patch of sky can beat the mean density)
    d_all = np.linalg.norm(e - center, axis=1)
    a_in, a_out = _BACKGROUND_ANNULUS
    ring = np.count_nonzero((d_all >= a_in * rho) & (d_all <= a_out * rho))
    lam = max(lam_global, ring / (a_out**2 - a_in**2))
    p = min(1.0, n_cells * _poisson_sf(support, lam))
    s_min = _support_min(lam, n_cells, cfg.acquisition_false_lock_probability, cfg.min_consensus)
    info.update(support=support, support_min=s_min, expected_random=lam, false_lock_probability=p)
    if support < s_min:
        info["reason"] = (
            f"the best mode has {support} transit(s), fewer than the {s_min} a wrong alignment would"
            f" reach with probability ≤ {cfg.acquisition_false_lock_probability:.2g}"
        )
        return None, info
    inl = cand[_one_per_transit(near, e, center, pi)]
    sub = pairs.take(inl)
    prior_inv = np.eye(3) / R**2
    q_corr, _ = solve_alignment(q_psi, sub.c_nom_V, u_V[sub.pi], basis[sub.pi], sig_c[sub.pi],
                                P_att_V[sub.pi], prior_inv, cfg.gauss_newton_steps + 3)  # fmt: skip
    q_corr = q_corr if q_corr[0] >= 0 else -q_corr
    info.update(delta_V=rotvec_from_quat(q_corr), reason="")
    return q_corr, info
