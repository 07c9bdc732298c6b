"""Cluster attitude q_AI(t) and per-head mounts ([SB] Sec. 6) on seeded synthetic tracker data.

The data are built here (not by the simulator): heads on a 60° cone about −b1, true mounts ~30" off
nominal, a 0.015 °/s pitch scan, anisotropic noise 2" cross / 20" roll (1σ) in T axes, and the
quaternions' signs randomised per sample, as a real head outputs them.
"""

import itertools

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation
from scipy.stats import chi2 as chi2_dist

from boresight.attitude import (
    canonical,
    compose,
    conj,
    dcm_from_quat,
    quat_from_dcm,
    quat_from_rotvec,
    relative_angle,
    rotvec_from_quat,
)
from boresight.calibration import (
    boresight_from_quat,
    estimate_mounts,
    estimate_mounts_gridded,
    fuse_boresights,
    fuse_heads,
    invalid_intervals,
    resample_head,
    resample_heads,
)
from boresight.constants import ARCSEC, DEG
from boresight.errors import InputError

SIG_C = 2.0 * ARCSEC
SIG_R = 20.0 * ARCSEC
RATE_HZ = 8.0
OMEGA = 0.015 * DEG  # rad/s, scan rate about the body pitch axis b2
NEES_LO, NEES_HI = 2.85, 3.15


# --------------------------------------------------------------------------------------------------
# synthetic data


def cone_layout(n, gamma=60.0 * DEG):
    """Nominal q_TB of n heads on a cone of semi-angle gamma about k = −b1 (rows of C_TB: a, b, c)."""
    k = np.array([-1.0, 0.0, 0.0])
    x_c = np.array([0.0, 1.0, 0.0])
    y_c = np.cross(k, x_c)
    q = []
    for p in range(n):
        psi = 2 * np.pi * p / n
        r = np.cos(psi) * x_c + np.sin(psi) * y_c
        a = np.cos(gamma) * k + np.sin(gamma) * r
        b = -np.sin(gamma) * k + np.cos(gamma) * r
        q.append(quat_from_dcm(np.array([a, b, np.cross(a, b)])))
    return np.array(q)


def true_mounts(rng, q_TB_nom, sigma=30.0 * ARCSEC):
    """True mounts, the true q_AB (chordal mean of q_{B_p B}) and true q_{T_p A}."""
    q_TB = compose(quat_from_rotvec(rng.normal(size=(len(q_TB_nom), 3)) * sigma), q_TB_nom)
    q_BpB = canonical(compose(conj(q_TB_nom), q_TB))
    s = q_BpB.sum(axis=0)
    q_AB = s / np.linalg.norm(s)
    return q_TB, q_AB, canonical(compose(q_TB, conj(q_AB)))


def body_attitude(rng, t, scan=True):
    """q_BI at times t: a constant-rate pitch scan from a random start, or random per sample."""
    if not scan:
        q = rng.normal(size=(len(t), 4))
        return q / np.linalg.norm(q, axis=-1, keepdims=True)
    q0 = rng.normal(size=4)
    q0 /= np.linalg.norm(q0)
    return compose(quat_from_rotvec(np.outer(t, [0.0, OMEGA, 0.0])), q0)


def measure(rng, q_TB_true, q_BI, sig_c=SIG_C, sig_r=SIG_R, flip=True):
    """Noisy q_TI (H, N, 4) with noise diag(σr², σc², σc²) in T axes (a_p first) and random signs."""
    H, N = len(q_TB_true), len(q_BI)
    q_TI = compose(q_TB_true[:, None], q_BI[None])
    noise = rng.normal(size=(H, N, 3)) * np.array([sig_r, sig_c, sig_c])
    q = compose(quat_from_rotvec(noise), q_TI)
    if flip:
        q = q * np.where(rng.random((H, N)) < 0.5, -1.0, 1.0)[..., None]
    return q


def scenario(seed, H=4, N=2000, scan=True, mount_sigma=30.0 * ARCSEC):
    rng = np.random.default_rng(seed)
    q_nom = cone_layout(H)
    q_TB, q_AB, q_TA = true_mounts(rng, q_nom, mount_sigma)
    t = np.arange(N) / RATE_HZ
    q_BI = body_attitude(rng, t, scan)
    return rng, t, q_nom, q_TB, q_AB, q_TA, q_BI, measure(rng, q_TB, q_BI)


def errors_A(q_true, q_est):
    """δθ = rotvec(compose(q_true, conj(q_est))) [rad], A axes."""
    return rotvec_from_quat(compose(q_true, conj(q_est)))


def nees(e, P):
    return np.einsum("...i,...ij,...j->...", e, np.linalg.inv(P), e)


# --------------------------------------------------------------------------------------------------
# (a) agreement with an independent solve of the same cost (docs/reliability.md §19)


def _lsq_fuse(q_TI, q_TA, sig_c, sig_r):
    """Oracle: scipy least_squares on Σ |diag(1/σ) C_TA r_p|², r_p via scipy Rotation (passive rotvec)."""
    C_TA = [Rotation.from_quat(q, scalar_first=True).as_matrix().T for q in q_TA]
    C_TI = [Rotation.from_quat(q, scalar_first=True).as_matrix().T for q in q_TI]
    C_AIp = [ca.T @ ci for ca, ci in zip(C_TA, C_TI, strict=True)]
    C_ref = C_AIp[0]
    w = np.array([1 / sig_r, 1 / sig_c, 1 / sig_c])

    def est(z):
        return Rotation.from_rotvec(-z).as_matrix() @ C_ref  # C(z) C_ref, passive C(z) = exp(−[z×])

    def resid(z):
        C = est(z)
        out = []
        for cp, ca in zip(C_AIp, C_TA, strict=True):
            r = -Rotation.from_matrix(cp @ C.T).as_rotvec()  # passive rotvec of C_p C_estᵀ
            out.append(w * (ca @ r))
        return np.concatenate(out)

    sol = least_squares(resid, np.zeros(3), method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, diff_step=1e-4)
    return est(sol.x)


@pytest.mark.parametrize("H", [2, 3, 4])
@pytest.mark.parametrize("noise_scale", [1.0, 300.0])
def test_fusion_matches_least_squares_oracle(H, noise_scale):
    rng, _, _, q_TB, _, q_TA, q_BI, _ = scenario(11 + H, H=4, N=25, scan=False)
    heads = [0, 1, 2, 3][:H] if H != 2 else [0, 2]
    q_TI = measure(rng, q_TB[heads], q_BI, SIG_C * noise_scale, SIG_R * noise_scale)
    res = fuse_heads(q_TI, np.ones(q_TI.shape[:2], bool), q_TA[heads], SIG_C, SIG_R)
    assert res.valid.all()
    worst = 0.0
    for k in range(q_TI.shape[1]):
        C_lsq = _lsq_fuse(q_TI[:, k], q_TA[heads], SIG_C, SIG_R)
        C_ours = dcm_from_quat(res.q_AI[k])
        worst = max(worst, Rotation.from_matrix(C_lsq @ C_ours.T).magnitude())
    assert worst <= 1e-9  # rad
    # the fused covariance is (Σ R_p⁻¹)⁻¹ with R_p = C_AT diag(σ²) C_TA
    C_TA = dcm_from_quat(q_TA[heads])
    info = sum(C.T @ np.diag([SIG_R**-2, SIG_C**-2, SIG_C**-2]) @ C for C in C_TA)
    np.testing.assert_allclose(res.cov[0], np.linalg.inv(info), rtol=0, atol=1e-12 * SIG_R**2)


# --------------------------------------------------------------------------------------------------
# (b) covariance honesty and the isotropic-weighting pitfall


@pytest.mark.parametrize("heads", [(0, 1), (0, 2), (0, 1, 2, 3)])
def test_fusion_nees_and_chi2(heads):
    rng, _, _, q_TB, q_AB, q_TA, q_BI, _ = scenario(21, N=20000, scan=False)
    q_TI = measure(rng, q_TB[list(heads)], q_BI)
    res = fuse_heads(q_TI, np.ones(q_TI.shape[:2], bool), q_TA[list(heads)], SIG_C, SIG_R)
    e = errors_A(compose(q_AB, q_BI), res.q_AI)
    m = nees(e, res.cov).mean()
    assert NEES_LO <= m <= NEES_HI, m
    dof = 3 * (len(heads) - 1)
    assert abs(res.chi2.mean() / dof - 1.0) < 0.05
    assert (res.dof == dof).all()


def test_isotropic_weighting_is_measurably_worse():
    """GRACE pitfall: weighting both heads isotropically lets the 20" roll into the cross axes."""
    rng, _, _, q_TB, q_AB, q_TA, q_BI, _ = scenario(22, N=20000, scan=False)
    heads = [0, 1]  # adjacent heads on the 60° cone: boresights 75.5° apart
    q_TI = measure(rng, q_TB[heads], q_BI)
    valid = np.ones(q_TI.shape[:2], bool)
    q_true = compose(q_AB, q_BI)
    full = fuse_heads(q_TI, valid, q_TA[heads], SIG_C, SIG_R)
    iso = fuse_heads(q_TI, valid, q_TA[heads], SIG_C, SIG_C)
    # RMS error along the principal axes of the correct covariance
    _, V = np.linalg.eigh(full.cov[0])
    rms_full = np.sqrt(np.mean((errors_A(q_true, full.q_AI) @ V) ** 2, axis=0))
    rms_iso = np.sqrt(np.mean((errors_A(q_true, iso.q_AI) @ V) ** 2, axis=0))
    ratio = rms_iso / rms_full
    print("rms full [arcsec]", rms_full / ARCSEC, "isotropic", rms_iso / ARCSEC, "ratio", ratio)
    assert ratio.max() >= 2.0
    assert (ratio >= 0.99).all()  # never better in any axis
    np.testing.assert_allclose(rms_full, np.sqrt(np.linalg.eigvalsh(full.cov[0])), rtol=0.03)


# --------------------------------------------------------------------------------------------------
# (c) mount estimation: every pair gives the same A


def _validity_with_gaps(N):
    """Heads 0 and 2 never valid together; connected through heads 1 and 3."""
    k = np.arange(N)
    v = np.ones((4, N), bool)
    v[0] = k < 0.4 * N
    v[2] = k >= 0.6 * N
    v[1] = (k < 0.2 * N) | (k >= 0.3 * N)
    v[3] = (k >= 0.1 * N) & (k < 0.85 * N)
    return v


def test_mounts_recovered_and_all_pairs_agree():
    rng, _, q_nom, q_TB, q_AB, q_TA, _q_BI, q_TI = scenario(31, N=4000)
    valid = _validity_with_gaps(4000)
    est = estimate_mounts_gridded(q_TI, valid, q_nom, SIG_C, SIG_R)
    assert est.n_overlap[0, 2] == 0
    assert est.n_iter <= 5
    # the definition of A holds: chordal mean of the corrections is the identity
    m = canonical(est.q_BA).sum(axis=0)
    assert relative_angle(m / np.linalg.norm(m), np.array([1.0, 0, 0, 0])) < 1e-14
    # the true q_{T_p A} (true q_AB definition) is recovered within the reported joint covariance
    eps = errors_A(conj(q_TA), conj(est.q_TA)).reshape(-1)  # errors of q_AT, A axes
    nees9 = eps @ np.linalg.pinv(est.cov_joint, rcond=1e-10) @ eps
    assert nees9 < chi2_dist.ppf(0.999, 9)
    assert abs(est.chi2 / est.dof - 1) < 0.05
    ev = np.linalg.eigvalsh(est.cov_joint)
    assert ev[:3].max() < 1e-9 * ev[3]  # rank 9: the common rotation is fixed by the definition of A
    print("mount errors [arcsec]", np.linalg.norm(eps.reshape(4, 3), axis=1) / ARCSEC)

    # independent validation data, all heads valid; each of the 6 pairs vs the truth q_AI
    K = 2000
    q_BI2 = body_attitude(rng, np.arange(K) / RATE_HZ)
    q_TI2 = measure(rng, q_TB, q_BI2)
    q_true = compose(q_AB, q_BI2)
    for q_mount, calibrated in ((est.q_TA, True), (q_nom, False)):
        worst = 0.0
        for p, q in itertools.combinations(range(4), 2):
            res = fuse_heads(q_TI2[[p, q]], np.ones((2, K), bool), q_mount[[p, q]], SIG_C, SIG_R)
            e = errors_A(q_true, res.q_AI)
            assert NEES_LO - 0.25 <= nees(e, res.cov).mean() <= NEES_HI + 0.25 or not calibrated
            P = res.cov[0]
            C_TA = dcm_from_quat(q_mount[[p, q]])
            W = np.einsum("hji,j,hjk->hik", C_TA, [SIG_R**-2, SIG_C**-2, SIG_C**-2], C_TA)
            L = np.concatenate([P @ W[0], P @ W[1]], axis=1)  # bias = P Σ W_p ε_p
            idx = np.r_[3 * p : 3 * p + 3, 3 * q : 3 * q + 3]
            cov_mean = P / K + L @ est.cov_joint[np.ix_(idx, idx)] @ L.T
            worst = max(worst, nees(e.mean(axis=0), cov_mean))
        print("calibrated" if calibrated else "nominal", "worst pair NEES of the mean error", worst)
        if calibrated:
            assert worst < chi2_dist.ppf(0.999, 3), worst  # every pair gives A within the combined σ
        else:
            assert worst > 1e3, worst  # nominal mounts: the pairs disagree by ~tens of arcsec


def test_estimate_mounts_from_own_time_tags():
    """Heads with their own (identical) tags and gaps: resampled exactly, same answer as gridded."""
    _, t, q_nom, _, _, _q_TA, _, q_TI = scenario(32, N=1600)
    valid = _validity_with_gaps(1600)
    est_g = estimate_mounts_gridded(q_TI, valid, q_nom, SIG_C, SIG_R)
    keep = [np.flatnonzero(valid[p] | (np.arange(1600) % 7 == 0)) for p in range(4)]
    est = estimate_mounts(
        t,
        [t[k] for k in keep],
        [q_TI[p, k] for p, k in enumerate(keep)],
        [valid[p, k] for p, k in enumerate(keep)],
        q_nom,
        SIG_C,
        SIG_R,
        max_gap=1.5 / RATE_HZ,
    )
    assert np.max(relative_angle(est.q_TA, est_g.q_TA)) < 1e-12
    np.testing.assert_allclose(est.cov_joint, est_g.cov_joint, rtol=1e-9, atol=1e-30)


@pytest.mark.slow
def test_mount_covariance_monte_carlo():
    """Mean joint NEES (9 dof) of the mount estimates over 200 seeded runs."""
    vals = []
    for run in range(200):
        _, _, q_nom, _, _, q_TA, _, q_TI = scenario(1000 + run, N=300)
        est = estimate_mounts_gridded(q_TI, np.ones((4, 300), bool), q_nom, SIG_C, SIG_R)
        eps = errors_A(conj(q_TA), conj(est.q_TA)).reshape(-1)
        vals.append(eps @ np.linalg.pinv(est.cov_joint, rcond=1e-10) @ eps)
    m = np.mean(vals) / 3.0  # per 3 dof
    print("mount NEES per 3 dof", m)
    assert NEES_LO - 0.15 <= m <= NEES_HI + 0.15  # 200 runs: 1σ of the mean ≈ 0.1 per 3 dof


def test_disconnected_overlap_graph_names_heads():
    _, _, q_nom, _, _, _, _, q_TI = scenario(33, N=400)
    valid = np.zeros((4, 400), bool)
    valid[[0, 1], :200] = True
    valid[[2, 3], 200:] = True
    with pytest.raises(InputError, match=r"heads 0, 1 \| heads 2, 3"):
        estimate_mounts_gridded(q_TI, valid, q_nom, SIG_C, SIG_R)
    valid[3] = False
    with pytest.raises(InputError, match="heads 3"):
        estimate_mounts_gridded(q_TI, valid, q_nom, SIG_C, SIG_R)


# --------------------------------------------------------------------------------------------------
# (d) the paper's limited case: two boresights through QUEST


@pytest.mark.parametrize("heads", [(0, 1), (1, 3), (0, 1, 2, 3)])
def test_boresight_quest_honest_and_worse_than_full(heads):
    rng, _, _, q_TB, q_AB, q_TA, q_BI, _ = scenario(41, N=20000, scan=False)
    h = list(heads)
    q_TI = measure(rng, q_TB[h], q_BI)
    res = fuse_boresights(boresight_from_quat(q_TI), boresight_from_quat(q_TA[h]), SIG_C)
    assert res.valid.all()
    assert res.method == "boresight-quest"
    e = errors_A(compose(q_AB, q_BI), res.q_AI)
    m = nees(e, res.cov).mean()
    assert NEES_LO <= m <= NEES_HI, m
    full = fuse_heads(q_TI, np.ones(q_TI.shape[:2], bool), q_TA[h], SIG_C, SIG_R)
    assert np.linalg.eigvalsh(res.cov[0] - full.cov[0]).min() > -1e-12 * ARCSEC**2
    print(heads, "σ axes boresight", np.sqrt(np.linalg.eigvalsh(res.cov[0])) / ARCSEC,
          "full", np.sqrt(np.linalg.eigvalsh(full.cov[0])) / ARCSEC)  # fmt: skip


def test_boresight_quest_flags():
    rng, _, _, q_TB, _, q_TA, q_BI, _ = scenario(42, N=10, scan=False)
    u_I = boresight_from_quat(measure(rng, q_TB, q_BI))
    valid = np.ones((4, 10), bool)
    valid[:, 0] = False
    valid[1:, 1] = False
    u_I[:, 0] = np.nan
    res = fuse_boresights(u_I, boresight_from_quat(q_TA), SIG_C, valid)
    assert not res.valid[:2].any()
    assert res.valid[2:].all()
    assert res.rejected == {"no head": 1, "one head": 1, "singular geometry": 0}
    assert np.isnan(res.q_AI[:2]).all()
    assert not res.used[:, :2].any()


# --------------------------------------------------------------------------------------------------
# (e) sign invariance (docs/reliability.md §4)


def test_half_negated_inputs_change_nothing():
    rng, t, q_nom, _, _, q_TA, _, q_TI = scenario(51, N=1000)
    q_neg = q_TI * np.where(rng.random(q_TI.shape[:2]) < 0.5, -1.0, 1.0)[..., None]
    valid = _validity_with_gaps(1000)
    a = fuse_heads(q_TI, valid, q_TA, SIG_C, SIG_R)
    b = fuse_heads(q_neg, valid, q_TA, SIG_C, SIG_R)
    assert np.max(relative_angle(a.q_AI[a.valid], b.q_AI[b.valid])) <= 1e-12
    assert np.max(np.abs(a.q_AI[a.valid] - b.q_AI[b.valid])) <= 1e-12  # same signs too
    np.testing.assert_array_equal(a.cov, b.cov)
    ma = estimate_mounts_gridded(q_TI, valid, q_nom, SIG_C, SIG_R)
    mb = estimate_mounts_gridded(q_neg, valid, q_nom, SIG_C, SIG_R)
    assert np.max(relative_angle(ma.q_TA, mb.q_TA)) <= 1e-12
    ra = resample_head(t, q_TI[1], valid[1], t[:-1] + 0.05, max_gap=0.2)
    rb = resample_head(t, q_neg[1], valid[1], t[:-1] + 0.05, max_gap=0.2)
    assert np.max(relative_angle(ra.q_TI[ra.valid], rb.q_TI[rb.valid])) <= 1e-12
    assert rb.n_sign_flips > 100
    ba = fuse_boresights(boresight_from_quat(q_TI), boresight_from_quat(q_TA), SIG_C, valid)
    bb = fuse_boresights(boresight_from_quat(q_neg), boresight_from_quat(q_TA), SIG_C, valid)
    assert np.max(relative_angle(ba.q_AI[ba.valid], bb.q_AI[bb.valid])) <= 1e-12


def test_output_is_sign_continuous():
    _, _, _, _, _, q_TA, _, q_TI = scenario(52, N=500)
    res = fuse_heads(q_TI, np.ones((4, 500), bool), q_TA, SIG_C, SIG_R)
    assert (np.sum(res.q_AI[1:] * res.q_AI[:-1], axis=-1) > 0).all()
    assert res.q_AI[0, 0] >= 0


# --------------------------------------------------------------------------------------------------
# (f) invalid flags honoured (docs/reliability.md §12)


def test_invalid_entries_are_ignored():
    rng, _, _, _, _, q_TA, _, q_TI = scenario(61, N=300)
    valid = rng.random((4, 300)) < 0.6
    clean = fuse_heads(q_TI, valid, q_TA, SIG_C, SIG_R)
    garbage = q_TI.copy()
    junk = rng.normal(size=(4, 300, 4))
    garbage[~valid] = junk[~valid] / np.linalg.norm(junk[~valid], axis=-1, keepdims=True)
    garbage[~valid & (rng.random((4, 300)) < 0.5)] = np.nan
    res = fuse_heads(garbage, valid, q_TA, SIG_C, SIG_R)
    np.testing.assert_array_equal(res.q_AI, clean.q_AI)
    np.testing.assert_array_equal(res.used, valid & res.valid[None])
    np.testing.assert_array_equal(res.n_heads, valid.sum(axis=0))
    assert res.valid.sum() + res.rejected["no head"] + res.rejected["one head"] == 300
    # the same samples with the invalid heads removed explicitly
    k = int(np.flatnonzero(valid.sum(axis=0) == 2)[0])
    h = np.flatnonzero(valid[:, k])
    alone = fuse_heads(q_TI[h][:, [k]], np.ones((2, 1), bool), q_TA[h], SIG_C, SIG_R)
    assert relative_angle(alone.q_AI[0], res.q_AI[k]) < 1e-15


def test_single_head_policy():
    _, _, _, _, _q_AB, q_TA, _q_BI, q_TI = scenario(62, N=20)
    valid = np.zeros((4, 20), bool)
    valid[2, :10] = True
    valid[:, 10:] = True
    res = fuse_heads(q_TI, valid, q_TA, SIG_C, SIG_R)
    assert not res.valid[:10].any()
    assert res.valid[10:].all()
    assert res.rejected["one head"] == 10
    assert np.isnan(res.q_AI[:10]).all()
    assert np.isnan(res.cov[:10]).all()
    one = fuse_heads(q_TI, valid, q_TA, SIG_C, SIG_R, allow_single_head=True)
    assert one.valid.all()
    assert (one.dof[:10] == 0).all()
    q_AI_2 = compose(conj(q_TA[2]), q_TI[2, :10])
    assert np.max(relative_angle(one.q_AI[:10], q_AI_2)) < 1e-15
    C = dcm_from_quat(q_TA[2])
    np.testing.assert_allclose(one.cov[0], C.T @ np.diag([SIG_R**2, SIG_C**2, SIG_C**2]) @ C, rtol=1e-12)
    assert np.max(relative_angle(one.q_AI[10:], res.q_AI[10:])) == 0.0


# --------------------------------------------------------------------------------------------------
# (g) bad inputs


def test_bad_inputs():
    _, _, _, _, _, q_TA, _, q_TI = scenario(71, N=10)
    v = np.ones((4, 10), bool)
    with pytest.raises(InputError, match=r"shape \(H, N, 4\)"):
        fuse_heads(q_TI[0], v[0], q_TA, SIG_C, SIG_R)
    with pytest.raises(InputError, match=r"valid of shape \(4, 10\)"):
        fuse_heads(q_TI, v[:, :5], q_TA, SIG_C, SIG_R)
    with pytest.raises(InputError, match=r"q_TA of shape \(4, 4\)"):
        fuse_heads(q_TI, v, q_TA[:3], SIG_C, SIG_R)
    bad = q_TI.copy()
    bad[2, 7, 1] = np.nan
    with pytest.raises(InputError, match="head 2, sample 7"):
        fuse_heads(bad, v, q_TA, SIG_C, SIG_R)
    bad[2, 7] = q_TI[2, 7] * 1.01
    with pytest.raises(InputError, match="norm"):
        fuse_heads(bad, v, q_TA, SIG_C, SIG_R)
    for s in (-1.0, 0.0, np.nan, np.ones(3)):
        with pytest.raises(InputError, match="sigma_roll"):
            fuse_heads(q_TI, v, q_TA, SIG_C, s)
    with pytest.raises(InputError, match="booleans"):
        fuse_heads(q_TI, v * 2.5, q_TA, SIG_C, SIG_R)
    renorm = fuse_heads(q_TI * (1 + 1e-5), v, q_TA, SIG_C, SIG_R)
    assert renorm.n_renormalized == 40
    u = boresight_from_quat(q_TI)
    u[1, 3] = np.inf
    with pytest.raises(InputError, match="head 1, sample 3"):
        fuse_boresights(u, boresight_from_quat(q_TA), SIG_C)
    with pytest.raises(InputError, match="at least 2 heads"):
        estimate_mounts_gridded(q_TI[:1], v[:1], q_TA[:1], SIG_C, SIG_R)


# --------------------------------------------------------------------------------------------------
# resampling


def test_resample_exact_and_interpolated():
    rng, t, _, q_TB, _, _, q_BI, _ = scenario(81, H=1, N=200)
    q_TI = compose(q_TB[0], q_BI)  # noise-free: a constant-rate rotation, which slerp reproduces
    q_in = q_TI * np.where(rng.random(200) < 0.5, -1.0, 1.0)[:, None]
    valid = np.ones(200, bool)
    valid[50] = False
    t_out = np.concatenate([t[:100], t[100:199] + 0.3 / RATE_HZ, [t[-1], t[-1] + 0.01, -1.0]])
    r = resample_head(t, q_in, valid, t_out, max_gap=1.5 / RATE_HZ)
    assert r.n_exact == 100
    assert not r.valid[50]
    assert not r.valid[-2:].any()
    assert r.rejected == {"outside data": 2, "gap": 0, "invalid neighbour": 1}
    t_true = np.concatenate([t[:100], t[100:199] + 0.3 / RATE_HZ, [t[-1]]])
    ok = r.valid[: t_true.size]
    q_ref = compose(q_TB[0], compose(quat_from_rotvec(np.outer(t_true, [0, OMEGA, 0])), q_BI[0]))
    assert np.max(relative_angle(r.q_TI[: t_true.size][ok], q_ref[ok])) < 1e-13
    assert (np.sum(r.q_TI[r.valid][1:] * r.q_TI[r.valid][:-1], axis=-1) > 0).all()
    # a wider step than max_gap is never interpolated across; neighbours of an invalid sample neither
    mid = (t[49] + t[50]) / 2
    r2 = resample_head(np.delete(t, 50), np.delete(q_in, 50, 0), np.ones(199, bool), [mid], max_gap=0.2)
    assert not r2.valid[0]
    assert r2.rejected["gap"] == 1
    r3 = resample_head(t, q_in, valid, [mid], max_gap=0.2)
    assert not r3.valid[0]
    assert r3.rejected["invalid neighbour"] == 1
    with pytest.raises(InputError, match="max_gap"):
        resample_head(t, q_in, valid, t_out, max_gap=None)


def test_resample_flags_rate_outliers_and_allows_nan_when_invalid():
    _rng, t, _, q_TB, _, _, q_BI, _ = scenario(82, H=1, N=100)
    q = compose(q_TB[0], q_BI)
    q[40] = compose(quat_from_rotvec([0.0, 0.0, 1.0 * DEG]), q[40])  # a 1° jump in 0.125 s
    q[60] = np.nan
    valid = np.ones(100, bool)
    valid[60] = False
    r = resample_head(t, q, valid, t, max_gap=0.2, max_rate=1.0 * DEG)
    assert r.n_rate_outliers == 1
    assert not r.valid[40]
    assert not r.valid[60]
    assert r.valid.sum() == 98
    with pytest.raises(InputError, match="sample 60"):
        resample_head(t, q, np.ones(100, bool), t, max_gap=0.2)
    q2, v2, reps = resample_heads([t, t[::2]], [q, q[::2]], [valid, valid[::2]], t[:50], max_gap=0.3)
    assert q2.shape == (2, 50, 4)
    assert v2.shape == (2, 50)
    assert len(reps) == 2
    with pytest.raises(InputError, match="head 1"):
        resample_heads([t, t[::-1]], [q, q], [valid, valid], t, max_gap=0.3)


def test_invalid_intervals():
    t = np.arange(10.0)
    v = np.array([1, 0, 0, 1, 1, 0, 1, 1, 1, 0], bool)
    np.testing.assert_array_equal(invalid_intervals(t, v), [[1, 2], [5, 5], [9, 9]])
    assert invalid_intervals(t, np.ones(10, bool)).shape == (0, 2)
