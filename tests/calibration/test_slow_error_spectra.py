"""Slow head errors declared with their own spectrum (periodic, field-of-view) in the mount covariance.

The reference world's slow errors (docs/simulated_world.md) are an orbit-periodic term and a smooth
function of the boresight direction: over a 1000-s scan both are nearly constant, so more of their
variance lies in the scan mean (which the mounts absorb) than an exponential process of the same 1σ
and τ = 1000 s puts there. On the paper-acac pattern of validity (head 0 always, paired first with
head 1, then with head 2) that made q_TA of head 0 ~9 % too confident. The oracle here is exact:
a sinusoid of random phase is two unit-variance factors (sin, cos) per axis.
"""

import numpy as np
import pytest

from boresight.attitude import dcm_from_quat
from boresight.calibration import estimate_mounts_gridded, fuse_heads
from boresight.calibration.cluster_systematics import (
    SlowErrorTerms,
    cluster_systematics,
    head_perturbation_response,
    slow_error_modes,
)
from boresight.constants import ARCSEC, DEG

from .test_cluster_attitude import SIG_C, SIG_R, scenario

N = 8000  # 1000 s at 8 Hz
PERIOD = 5653.0
SIG_P = 1.5 / np.sqrt(2.0) * ARCSEC


@pytest.fixture(scope="module")
def acac_like():
    """3 heads: head 0 valid throughout, head 1 for the first 67 %, head 2 from 78 % on."""
    _, t, q_nom, _q_TB, _q_AB, _q_TA, _q_BI, q_TI = scenario(11, H=3, N=N)
    k = np.arange(N)
    valid = np.ones((3, N), bool)
    valid[1] = k < 0.674 * N
    valid[2] = k >= 0.78 * N
    mounts = estimate_mounts_gridded(q_TI, valid, q_nom, SIG_C, SIG_R)
    fused = fuse_heads(q_TI, valid, mounts.q_TA, SIG_C, SIG_R)
    return t, q_TI, valid, mounts, fused


def _mount_cov_T(mounts, X):
    H = mounts.q_TA.shape[0]
    XT = np.einsum("hij,hjr->hir", dcm_from_quat(mounts.q_TA), X.reshape(H, 3, -1))
    return np.einsum("hir,hjr->hij", XT, XT)


def _slow_part(sys_, mounts):
    return _mount_cov_T(mounts, sys_.mount_factors[:, sys_.groups["slow_errors"]])


def test_periodic_term_gives_the_exact_mount_covariance(acac_like):
    t, _, _, mounts, fused = acac_like
    H = 3
    terms = SlowErrorTerms(np.full(H, SIG_P), np.full(H, PERIOD), np.zeros(H), np.zeros(H))
    got = _slow_part(cluster_systematics(t, mounts, fused.used, SIG_C, SIG_R, slow_terms=terms), mounts)
    # exact: σ√2 sin(ωt + φ), φ uniform = σ sin(ωt) z1 + σ cos(ωt) z2 with unit-variance z1, z2
    w = 2.0 * np.pi * t / PERIOD
    C_AT = np.swapaxes(dcm_from_quat(mounts.q_TA), -1, -2)
    c = np.zeros((H, N, 3, 6 * H))
    for p in range(H):
        for a in range(3):
            for j, f in enumerate((np.sin(w), np.cos(w))):
                c[p, :, :, 6 * p + 2 * a + j] = C_AT[p][None, :, a] * (SIG_P * f)[:, None]
    _, x = head_perturbation_response(mounts.q_TA, mounts.q_BA, fused.used, SIG_C, SIG_R, c)
    exact = _mount_cov_T(mounts, x.reshape(3 * H, -1))
    s_got, s_exact = (
        np.sqrt(np.diagonal(got, axis1=1, axis2=2)),
        np.sqrt(np.diagonal(exact, axis1=1, axis2=2)),
    )
    print(
        'σ ["] periodic term, modes:',
        (s_got / ARCSEC).round(4).tolist(),
        "exact:",
        (s_exact / ARCSEC).round(4).tolist(),
    )
    np.testing.assert_allclose(s_got, s_exact, rtol=2e-3)
    # the exponential model of the same 1σ (τ = 1000 s) misses it on the head that pairs with both
    expo = _slow_part(
        cluster_systematics(
            t,
            mounts,
            fused.used,
            SIG_C,
            SIG_R,
            slow_sigma_T=np.full((H, 3), SIG_P),
            slow_tau_s=np.full(H, 1000.0),
        ),
        mounts,
    )
    s_expo = np.sqrt(np.diagonal(expo, axis1=1, axis2=2))
    print("exponential τ = 1000 s:", (s_expo / ARCSEC).round(4).tolist())
    assert np.all(s_exact[0] > 1.05 * s_expo[0])


def test_field_of_view_modes_reproduce_the_covariance_along_the_boresight_path(acac_like):
    t, q_TI, _, _, _ = acac_like
    a = dcm_from_quat(q_TI[0])[:, 0, :]  # head 0's boresight in I (noise 2" ≪ L)
    L, sig = 10.0 * DEG, 1.0 * ARCSEC
    phi = slow_error_modes(t, 0.0, 1000.0, fov_sigma=sig, fov_correlation_rad=L, boresight_I=a)
    k = np.arange(0, N, 40)
    d2 = np.sum((a[k, None] - a[None, k]) ** 2, axis=-1)
    exact = sig**2 * np.exp(-d2 / (2.0 * L**2))
    err = np.abs(phi[k] @ phi[k].T - exact).max() / sig**2
    span = np.degrees(np.arccos(np.clip(a[0] @ a[-1], -1, 1)))
    print(f"boresight moves {span:.1f}°; {phi.shape[1]} modes; max covariance error {err:.1e} σ²")
    assert err < 1e-2
    # and the sum of terms is the sum of the covariances
    both = slow_error_modes(
        t,
        0.5 * ARCSEC,
        1000.0,
        periodic_sigma=SIG_P,
        period_s=PERIOD,
        fov_sigma=sig,
        fov_correlation_rad=L,
        boresight_I=a,
    )
    dt = t[k, None] - t[None, k]
    exact2 = (
        exact
        + SIG_P**2 * np.cos(2 * np.pi * dt / PERIOD)
        + (0.5 * ARCSEC) ** 2 * np.exp(-np.abs(dt) / 1000.0)
    )
    assert np.abs(both[k] @ both[k].T - exact2).max() / exact2.max() < 0.03


def test_without_terms_the_exponential_factors_are_unchanged(acac_like):
    t, _, _, mounts, fused = acac_like
    H = 3
    kw = {"slow_sigma_T": np.full((H, 3), 1.4 * ARCSEC), "slow_tau_s": np.full(H, 1000.0)}
    a = cluster_systematics(t, mounts, fused.used, SIG_C, SIG_R, **kw)
    none = SlowErrorTerms(np.zeros(H), np.zeros(H), np.zeros(H), np.zeros(H))
    b = cluster_systematics(t, mounts, fused.used, SIG_C, SIG_R, slow_terms=none, **kw)
    np.testing.assert_array_equal(a.mount_factors, b.mount_factors)
    np.testing.assert_array_equal(a.D, b.D)


def test_field_of_view_term_needs_the_boresight():
    from boresight.errors import InputError

    t = np.linspace(0.0, 100.0, 50)
    with pytest.raises(InputError, match="boresight"):
        slow_error_modes(t, 0.0, 1000.0, fov_sigma=1e-6, fov_correlation_rad=0.1)
    with pytest.raises(InputError, match="period"):
        slow_error_modes(t, 0.0, 1000.0, periodic_sigma=1e-6)
