"""Moving-window telescope attitudes ([SB] Sec. 5, Fig. 3; docs/reliability.md §14, 16)."""

from dataclasses import replace

import numpy as np
import pytest

from boresight.attitude import compose, conj, dcm_from_quat, relative_angle, rotate, rotvec_from_quat
from boresight.attitude.wahba import quest
from boresight.calibration.transits import MatchedTransits
from boresight.calibration.windows import (
    motion_compensation_cov,
    moving_windows,
    smooth_window_attitudes,
    window_errors,
)
from boresight.constants import ARCSEC
from boresight.errors import InputError

from . import _acac_scenario as acac


@pytest.fixture(scope="module")
def scenario():
    return acac.build(seed=3)


def rms(x):
    return float(np.sqrt(np.nanmean(np.asarray(x) ** 2)))


def test_window_error_falls_with_n_and_twist_dominates(scenario):
    """[SB] Fig. 3, qualitatively: δφe ~ 1/√n, δφx a hundred times δφe (1.3° field)."""
    sc = scenario
    tilt, twist = {}, {}
    for n in (5, 11, 21):
        w = moving_windows(sc.transits, sc.cluster.q_AI, n, condition_warn=None)
        assert w.unusable == ()
        e = window_errors(w, sc.q_VI_true)
        tilt[n], twist[n] = rms(e.tilt), rms(e.twist)
        # the reported QUEST covariance matches the realised errors (δφe² = sum of two tilt axes)
        cov_tilt = np.mean(np.trace(w.cov, axis1=1, axis2=2) - w.cov[:, 0, 0])
        assert tilt[n] == pytest.approx(np.sqrt(cov_tilt), rel=0.25)
        assert twist[n] == pytest.approx(np.sqrt(np.mean(w.cov[:, 0, 0])), rel=0.25)
        assert twist[n] > 30 * tilt[n]
    assert tilt[5] / tilt[21] == pytest.approx(np.sqrt(21 / 5), rel=0.25)
    assert tilt[11] < 0.15 * ARCSEC  # "tenths of arcsec" with ~10 stars (measured 0.10")


def test_motion_compensation_gives_the_window_wahba_solution(scenario):
    """q_VI(t_c) ⊗ q_AI(t_c)⁻¹ equals the Wahba solution of (u_V, C_AI(t_k) u_I): t_c drops out."""
    sc = scenario
    tr = sc.transits
    w = moving_windows(tr, sc.cluster.q_AI, 11)
    w_A = rotate(sc.cluster.q_AI(tr.t_s), tr.u_I)
    for i in (0, 100, 300):
        s = slice(w.start[i], w.stop[i])
        q_direct = quest(tr.u_V[s], w_A[s], sigma=tr.sigma[s]).q
        q_win = compose(w.q_VI[i], conj(w.q_AI_c[i]))
        assert relative_angle(q_win, q_direct) < 1e-6 * ARCSEC
    # without compensation (all stars at t_c) the window is off by the scan motion
    i = 200
    s = slice(w.start[i], w.stop[i])
    u_wrong = rotate(conj(w.q_AI_c[i]), w_A[s] * 0 + rotate(w.q_AI_c[i], tr.u_I[s]))
    q_bad = quest(tr.u_V[s], u_wrong, sigma=tr.sigma[s]).q
    assert relative_angle(q_bad, w.q_VI[i]) > 10 * ARCSEC


def test_unusable_windows_are_reported_with_their_id(scenario):
    tr = scenario.transits
    usable = np.ones(len(tr), dtype=bool)
    usable[100:110] = False  # ten rejected transits in a row
    tr2 = replace(tr, usable=usable)
    # 2-star windows are near-degenerate for QUEST's Newton step (it falls back, with a warning): SVD
    w = moving_windows(tr2, scenario.cluster.q_AI, 5, condition_warn=None, method="svd")
    bad = np.flatnonzero((w.start >= 96) & (w.stop <= 114))
    expected = [i for i in range(len(w)) if np.count_nonzero(usable[w.start[i] : w.stop[i]]) < 2]
    assert list(w.unusable) == expected
    assert len(expected) > 0
    assert set(w.unusable) <= set(bad.tolist())
    assert np.all(np.isnan(w.q_VI[list(w.unusable)]))
    assert np.all(w.n_used[list(w.unusable)] < 2)


def test_short_runs_give_one_window_and_gaps_are_not_spanned():
    t = np.array([0.0, 1.0, 2.0, 100.0, 101.0, 200.0, 201.0, 202.0, 203.0, 204.0])
    rng = np.random.default_rng(5)
    u = rng.normal(size=(10, 3)) * 0.01 + [-1.0, 0.0, 0.0]
    tr = MatchedTransits(t, u, u, 1e-6, 0.0, 1.0, 0.0, np.arange(10), True)
    w = moving_windows(tr, lambda tt: np.tile([1.0, 0, 0, 0], (np.size(tt), 1)), 3, max_gap_s=30.0)
    assert [(a, b) for a, b in zip(w.start, w.stop, strict=True)] == [(0, 3), (3, 5), (5, 8), (6, 9), (7, 10)]
    assert np.all(w.valid)
    tr1 = MatchedTransits(t[:1], u[:1], u[:1], 1e-6, 0.0, 1.0, 0.0, [0], True)
    w1 = moving_windows(tr1, lambda tt: np.tile([1.0, 0, 0, 0], (np.size(tt), 1)), 3)
    assert w1.unusable == (0,)


def test_chi2_flags_a_misidentified_star(scenario):
    sc = scenario
    tr = sc.transits
    w = moving_windows(tr, sc.cluster.q_AI, 11)
    assert len(w.flagged) <= 3  # clean: alpha = 1e-3 over ~550 correlated windows
    u_V = tr.u_V.copy()
    k = 250
    u_V[k] = rotate(np.array([np.cos(1e-4), 0.0, np.sin(1e-4), 0.0]), u_V[k])  # a 41" error
    wb = moving_windows(replace(tr, u_V=u_V), sc.cluster.q_AI, 11)
    containing = np.flatnonzero((wb.start <= k) & (wb.stop > k))
    assert set(containing.tolist()) <= set(wb.flagged)


def test_sg_filter_of_the_window_sequence(scenario):
    sc = scenario
    w = moving_windows(sc.transits, sc.cluster.q_AI, 5, condition_warn=None)
    q_s, n_unf = smooth_window_attitudes(w, window=11, order=2)
    assert n_unf == 0
    raw, filt = window_errors(w, sc.q_VI_true), window_errors(w, sc.q_VI_true, q_s)
    assert rms(filt.tilt) < rms(raw.tilt)  # measured 0.168" -> 0.136"
    assert rms(filt.twist) < rms(raw.twist)


def test_shuffled_input_gives_identical_windows(scenario):
    tr = scenario.transits
    perm = np.random.default_rng(2).permutation(len(tr))
    tr2 = MatchedTransits(*(getattr(tr, f)[perm] for f in tr.__dataclass_fields__))
    a = moving_windows(tr, scenario.cluster.q_AI, 11)
    b = moving_windows(tr2, scenario.cluster.q_AI, 11)
    np.testing.assert_array_equal(a.q_VI, b.q_VI)


@pytest.mark.parametrize("n", [4, 1, 2.0])
def test_bad_window_size(scenario, n):
    with pytest.raises(InputError, match="window size n must be an odd integer ≥ 3"):
        moving_windows(scenario.transits, scenario.cluster.q_AI, n)


# ------------------------------------------------------------------ motion-compensation covariance
SIGMA_A_FUSED = np.array([1.8, 1.8, 1.8]) * ARCSEC  # median fused 8 Hz σ of paper-acac's cluster


def test_window_nees_with_realistic_cluster_noise():
    """Window NEES ≈ 3 once the relative cluster error over the window (Eq. (2)) is in cov.

    Sparse stars (20 per 100-s segment: 11-star windows span ~50 s) and the fused cluster noise of
    paper-acac; 8 seeded runs. Measured: NEES 2.87 with the term (per axis z² 1.01, 0.97, 0.95),
    33 with QUEST's centroid covariance alone.
    """
    nees, nees_c, z2 = [], [], []
    for seed in range(8):
        sc = acac.build(seed=seed, n_per_segment=20, sigma_A=SIGMA_A_FUSED)
        w = moving_windows(sc.transits, sc.cluster, 11, condition_warn=None)
        ok = w.valid
        d = rotvec_from_quat(compose(sc.q_VI_true(w.t_c[ok]), conj(w.q_VI[ok])))
        for P, acc in ((w.cov[ok], nees), (w.cov_centroid[ok], nees_c)):
            acc.append(np.einsum("wi,wi->w", d, np.linalg.solve(P, d[..., None])[..., 0]))
        z2.append(d**2 / np.diagonal(w.cov[ok], axis1=1, axis2=2))
    assert 2.4 < np.mean(np.concatenate(nees)) < 3.6
    assert np.mean(np.concatenate(nees_c)) > 10.0
    assert np.all(np.abs(np.concatenate(z2).mean(axis=0) - 1.0) < 0.3)


def test_motion_compensation_cov_against_the_dense_propagation():
    """Eq. (2) against P_i (Σ_kl B_k Cov(Δ_k, Δ_l) B_lᵀ) P_i from the dense Cov(δa(t_k), δa(t_l))."""
    sc = acac.build(seed=4, n_per_segment=10, sigma_A=SIGMA_A_FUSED)
    tr = sc.transits
    w = moving_windows(tr, sc.cluster, 5, condition_warn=None)
    errors = sc.cluster.errors(tr.t_s)
    got = motion_compensation_cov(tr, w, errors)
    C = errors.cov()  # (K, K, 3, 3)
    assert w.valid.sum() >= 5
    for i in np.flatnonzero(w.valid):
        c = w.center[i]
        ks = range(w.start[i], w.stop[i])
        C_VA = dcm_from_quat(compose(w.q_VI[i], conj(w.q_AI_c[i])))
        B = {k: (np.eye(3) - np.outer(tr.u_V[k], tr.u_V[k])) @ C_VA / tr.sigma[k] ** 2 for k in ks}
        X = np.zeros((3, 3))
        for k in ks:
            for m in ks:
                cov_d = C[k, m] - C[k, c] - C[c, m] + C[c, c]  # Cov(δa_k − δa_c, δa_m − δa_c)
                X += B[k] @ cov_d @ B[m].T
        P = w.cov_centroid[i]
        np.testing.assert_allclose(got[i], P @ X @ P, rtol=1e-8, atol=1e-6 * ARCSEC**2)
    ok = w.valid
    np.testing.assert_allclose(w.cov[ok], w.cov_centroid[ok] + got[ok], rtol=1e-12)
    plain = moving_windows(tr, sc.cluster.q_AI, 5, condition_warn=None, cluster_errors=None)
    np.testing.assert_array_equal(plain.cov, plain.cov_centroid)
