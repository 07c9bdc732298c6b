"""Consensus alignment correction of star identification (steps 2-3 of :mod:`.star_id`).

A misalignment of several arcmin is common to all transits, so the magnitude-consistent candidate pairs
vote with their 2-D residuals; the mode's supporters (one per transit) give the 3-axis correction
``δ`` (V axes) by weighted Gauss-Newton with the a-priori alignment as a prior, its covariance scaled
by the Birge ratio when above 1. The χ² gate is then run and δ re-solved from the matched set until the
statuses stop changing. The correction is a by-product for gating, **not** the calibration result.
"""

import numpy as np

from ..attitude import compose, quat_from_rotvec, rotvec_from_quat
from ..constants import ARCSEC
from .star_candidates import candidate_chi2, candidate_cov, tangent_residuals
from .star_results import MATCHED_CODE, NO_CONSENSUS_CODE, classify_pairs

__all__ = []  # internal to :mod:`.star_id` and :mod:`.star_acquisition`


def _densest_block(pts, rho):
    """Points of the densest 3 × 3 block of a ``rho`` grid over the 2-D residuals (O(K log K))."""
    cell = np.floor(pts / rho).astype(np.int64)
    cell -= cell.min(axis=0)
    width = int(cell[:, 1].max()) + 3
    key = (cell[:, 0] + 1) * width + (cell[:, 1] + 1)  # a margin of one cell on every side
    keys, counts = np.unique(key, return_counts=True)
    block = np.zeros(keys.size, dtype=np.int64)
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            nb = keys + dx * width + dy
            j = np.minimum(np.searchsorted(keys, nb), keys.size - 1)
            block += np.where(keys[j] == nb, counts[j], 0)
    b = keys[int(np.argmax(block))]  # first maximum in key order: deterministic
    bx, by = divmod(int(b), width)
    kx, ky = np.divmod(key, width)
    return np.flatnonzero((np.abs(kx - bx) <= 1) & (np.abs(ky - by) <= 1))


def _vote(e0, pairs, rho, max_shifts=20):
    """Inlier pair indices of the 2-D residual mode: one per transit, the closest to the mode.

    The mode is found in time linear in the pairs (a dense cluster of K true pairs made a count of
    every point's neighbours cost K²): the densest block of a ``rho`` grid gives a start, then the
    median of the points within ``rho`` of the centre is taken until that set stops changing (a
    median shift, robust to the uniformly spread wrong pairs).
    """
    cand = np.flatnonzero(pairs.mag_ok)
    if cand.size == 0:
        return cand
    from scipy.spatial import cKDTree

    pts = e0[cand]
    tree = cKDTree(pts)
    near = _densest_block(pts, rho)
    for _ in range(max_shifts):
        center = np.median(pts[near], axis=0)
        new = np.asarray(tree.query_ball_point(center, rho, return_sorted=True), dtype=np.intp)
        if new.size == 0 or np.array_equal(new, near):
            break
        near = new
    center = np.median(pts[near], axis=0)
    d = np.linalg.norm(pts[near] - center, axis=1)
    sel = cand[near]
    o = np.lexsort((d, pairs.pi[sel]))
    sel = sel[o]
    first = np.r_[True, pairs.pi[sel][1:] != pairs.pi[sel][:-1]]
    return np.sort(sel[first])


def solve_alignment(q_corr, c_nom, u_V, basis, sig_c, P_att_V, prior_inv, steps):
    """Gauss-Newton on δ (V axes) over matched pairs, prior N(0, P0) on the total correction."""
    for _ in range(steps):
        e, _, J = tangent_residuals(q_corr, c_nom, u_V, basis)
        W = np.linalg.inv(candidate_cov(J, sig_c, P_att_V, np.zeros((3, 3))))
        JtW = np.swapaxes(J, -1, -2) @ W
        N = np.sum(JtW @ J, axis=0) + prior_inv
        d_tot = rotvec_from_quat(q_corr)
        b = np.sum((JtW @ e[..., None])[..., 0], axis=0) - prior_inv @ d_tot
        step = np.linalg.solve(N, b)
        q_corr = compose(quat_from_rotvec(step), q_corr)
    e, _, J = tangent_residuals(q_corr, c_nom, u_V, basis)
    W = np.linalg.inv(candidate_cov(J, sig_c, P_att_V, np.zeros((3, 3))))
    N = np.sum(np.swapaxes(J, -1, -2) @ W @ J, axis=0) + prior_inv
    P = np.linalg.inv(N)
    m = e.shape[0]
    if m >= 3:
        birge = float(np.sum(np.einsum("mk,mkl,ml->m", e, W, e))) / max(2 * m - 3, 1)
        P = P * max(1.0, birge)
    return q_corr, 0.5 * (P + P.T)


def consensus_correction(pairs, u_V, basis, sig_c, P_att_V, sig_al, sig_att, r_field, cfg):
    """Step 2: the 2-D vote and the least-squares correction from its supporters.

    Returns the correction q_corr (4,), its covariance P_delta (3, 3) [rad²], the prior's information
    prior_inv (3, 3), the support and whether it reached ``min_consensus`` (if not: identity
    correction and the a-priori covariance).
    """
    P0 = np.diag(sig_al**2)
    prior_inv = np.diag(1.0 / np.maximum(sig_al, 1e-3 * ARCSEC) ** 2)
    q_corr = np.array([1.0, 0.0, 0.0, 0.0])
    P_delta = P0
    e0, _, _ = tangent_residuals(q_corr, pairs.c_nom_V, u_V[pairs.pi], basis[pairs.pi])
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
        q_corr, P_delta = solve_alignment(q_corr, sub.c_nom_V, u_V[sub.pi], basis[sub.pi], sig_c[sub.pi],
                                           P_att_V[sub.pi], prior_inv, cfg.gauss_newton_steps)  # fmt: skip
    return q_corr, P_delta, prior_inv, support, consensus_ok


def _gate(pairs, q_corr, P_delta, n, u_V, basis, sig_c, P_att_V, att_ok, consensus_ok, cfg):
    """One χ² gate and decision pass: (status, report, second, e, chi2, S)."""
    e, _, J = tangent_residuals(q_corr, pairs.c_nom_V, u_V[pairs.pi], basis[pairs.pi])
    S = candidate_cov(J, sig_c[pairs.pi], P_att_V[pairs.pi], P_delta)
    chi2 = candidate_chi2(e, S)
    status, report, second = classify_pairs(pairs, chi2, n, att_ok, cfg)
    if not consensus_ok:
        status = np.where(att_ok, NO_CONSENSUS_CODE, status)
    return status, report, second, e, chi2, S


def gate_until_stable(pairs, q_corr, P_delta, prior_inv, n, u_V, basis, sig_c, P_att_V, att_ok, consensus_ok,
                       cfg):  # fmt: skip
    """Steps 3-4: gate, decide, re-solve δ from the matched set until the statuses stop changing.

    Returns the last gate state, q_corr, P_delta, the passes run and whether the statuses converged
    (True without a consensus, where no re-solve is made).
    """
    state = _gate(pairs, q_corr, P_delta, n, u_V, basis, sig_c, P_att_V, att_ok, consensus_ok, cfg)
    iterations, converged = 1, not consensus_ok
    if consensus_ok:
        for _ in range(cfg.max_iterations):
            sel = state[1][state[0] == MATCHED_CODE]
            if sel.size < cfg.min_consensus:
                break
            sub = pairs.take(sel)
            q_new, P_new = solve_alignment(q_corr, sub.c_nom_V, u_V[sub.pi], basis[sub.pi], sig_c[sub.pi],
                                            P_att_V[sub.pi], prior_inv, cfg.gauss_newton_steps)  # fmt: skip
            new = _gate(pairs, q_new, P_new, n, u_V, basis, sig_c, P_att_V, att_ok, consensus_ok, cfg)
            iterations += 1
            q_corr, P_delta = q_new, P_new
            same = np.array_equal(new[0], state[0]) and np.array_equal(new[1], state[1])
            state = new
            if same:
                converged = True
                break
    return state, q_corr, P_delta, iterations, converged
