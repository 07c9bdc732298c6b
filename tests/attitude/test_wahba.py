"""Wahba solvers: QUEST against the q-method, SVD and scipy; covariance honesty; docs/reliability.md
§5, 17, 21, 22."""

import warnings

import numpy as np
import pytest

from boresight.attitude.error_angles import tilt_and_twist, tilt_twist_sigma
from boresight.attitude.quaternion import (
    canonical,
    compose,
    conj,
    quat_from_rotvec,
    relative_angle,
    rotate,
    rotvec_from_quat,
)
from boresight.attitude.scipy_bridge import quat_from_align_vectors
from boresight.attitude.wahba import (
    DEFAULT_CONDITION_WARN,
    q_method,
    quest,
    quest_ragged,
    svd_wahba,
)
from boresight.constants import ARCSEC, DEG
from boresight.errors import ConvergenceWarning, GeometryWarning, InputError
from tests.conftest import random_quats

EPS = np.finfo(np.float64).eps
AGREE = 1e-10  # rad: QUEST vs q-method / SVD, the docs/reliability.md §5 figure
COND_AGREE = 300.0  # σ ratio up to which eps/gap ≈ eps·condition² stays below AGREE for all solvers
EXACT = 1e-12  # rad: noise-free recovery of the truth (≈ 2e-7 arcsec)
FIELD_HALF = 0.65 * DEG  # half width of the paper's 1.3° × 1.3° frame
STAR_SIGMA = 0.3 * ARCSEC  # per-axis tangential noise of a measured star direction


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def sphere(rng, shape):
    return unit(rng.normal(size=(*shape, 3)))


def field(rng, W, n, half=FIELD_HALF):
    """Star directions in I within a square field of half width ``half`` about a random boresight."""
    x = rng.uniform(-half, half, size=(W, n, 2))
    local = unit(np.concatenate([np.ones((W, n, 1)), np.tan(x)], axis=-1))
    q_FI = random_quats(rng, W)
    return rotate(conj(q_FI)[:, None, :], local)  # components in I


def tangential_noise(rng, u, sigma):
    """u plus isotropic Gaussian noise of 1σ = sigma per axis in the plane perpendicular to u."""
    helper = np.where(np.abs(u[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    e1 = unit(np.cross(u, helper))
    e2 = np.cross(u, e1)
    sig = np.asarray(sigma)[..., None]
    n1, n2 = rng.normal(size=u.shape[:-1])[..., None], rng.normal(size=u.shape[:-1])[..., None]
    return unit(u + sig * (n1 * e1 + n2 * e2))


def solve_all(u_V, u_I, weights=None):
    """QUEST, q-method and SVD with warnings recorded (not raised); returns results and warnings."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rq = quest(u_V, u_I, weights, condition_warn=DEFAULT_CONDITION_WARN)
        rm = q_method(u_V, u_I, weights, condition_warn=None)
        rs = svd_wahba(u_V, u_I, weights, condition_warn=None)
    return rq, rm, rs, caught


# ------------------------------------------------------------------------------------------------
# exactness and the big agreement campaign


def test_noise_free_recovers_truth_and_is_canonical(rng):
    W, n = 500, 6
    q_true = random_quats(rng, W)
    u_I = sphere(rng, (W, n))
    u_V = rotate(q_true[:, None, :], u_I)
    for solver in (quest, q_method, svd_wahba):
        res = solver(u_V, u_I)
        assert res.q.dtype == np.float64
        assert np.all(res.q[:, 0] >= 0.0)
        np.testing.assert_array_equal(res.q, canonical(res.q))
        assert relative_angle(res.q, q_true).max() <= EXACT
        assert res.valid.all()
        assert res.loss.max() <= 0.5 * n * EXACT**2  # L = ½ Σ |residual|², residual ≤ EXACT
    res = quest(u_V[0], u_I[0])  # a single window: no batch axes
    assert res.q.shape == (4,)
    assert res.cov.shape == (3, 3)
    assert res.valid.shape == ()
    assert relative_angle(res.q, q_true[0]) <= EXACT


def _campaign(rng):
    """≥ 10⁴ seeded windows: (name, u_V, u_I, weights) batches."""
    batches = []
    for n in (2, 3, 4, 6, 10, 20, 50):  # random geometry, noisy, log-uniform weight ratios up to 1e8
        W = 900
        u_I = sphere(rng, (W, n))
        q = random_quats(rng, W)
        w = 10.0 ** rng.uniform(0.0, 8.0, size=(W, n))
        u_V = tangential_noise(rng, rotate(q[:, None, :], u_I), 1e-4)
        batches.append((f"sphere n={n} ratio≤1e8", u_V, u_I, w))
    for n in (3, 5, 10, 20, 50):  # 1.3° windows, the telescope's frame
        W = 500
        u_I = field(rng, W, n)
        q = random_quats(rng, W)
        u_V = tangential_noise(rng, rotate(q[:, None, :], u_I), STAR_SIGMA)
        batches.append((f"1.3deg n={n}", u_V, u_I, None))
    # exact 180° rotations about coordinate axes and random axes (v1 = −s1 is one), noisy and exact
    axes = np.concatenate([np.eye(3), -np.eye(3), unit(np.ones((1, 3))), sphere(rng, (993,))])
    q180 = quat_from_rotvec(np.pi * axes)
    for noise in (0.0, 1e-6):
        u_I = sphere(rng, (axes.shape[0], 5))
        u_V = rotate(q180[:, None, :], u_I)
        if noise:
            u_V = tangential_noise(rng, u_V, noise)
        batches.append((f"180deg noise={noise}", u_V, u_I, None))
    u_I = sphere(rng, (1000, 2))  # identity with two vectors
    batches.append(("identity n=2", u_I.copy(), u_I, None))
    return batches


def test_quest_agrees_with_q_method_and_svd_on_10k_cases(rng):
    total = flagged = 0
    beyond = [0, 0]
    for name, u_V, u_I, w in _campaign(rng):
        rq, rm, rs, caught = solve_all(u_V, u_I, w)
        kinds = {type(c.message) for c in caught}
        assert kinds <= {GeometryWarning, ConvergenceWarning}, name
        assert rq.valid.all(), name
        err = np.maximum(relative_angle(rq.q, rm.q), relative_angle(rq.q, rs.q))
        poor = rq.condition > DEFAULT_CONDITION_WARN  # reported: GeometryWarning for the call
        assert (GeometryWarning in kinds) == bool(poor.any()), name
        if rq.n_fallback:
            assert ConvergenceWarning in kinds, name
        # windows with a σ ratio ≤ 300 agree to 1e-10 rad; the rest agree to their conditioning
        # limit ~eps·condition² (the q-method and SVD differ from each other by as much), and above
        # condition_warn they are flagged by the GeometryWarning: no gross error, no silent failure
        good = rq.condition <= COND_AGREE
        assert np.all(err[good] <= AGREE), (name, err[good].max())
        assert np.all(err <= np.maximum(AGREE, 64 * EPS * rq.condition**2)), name
        total += err.size
        beyond[0] += int(np.count_nonzero((err > AGREE) & ~poor))
        beyond[1] += int(np.count_nonzero((err > AGREE) & poor))
        flagged += int(poor.sum())
    assert total >= 10_000
    assert flagged <= 0.05 * total
    assert beyond[0] <= 0.005 * total  # unflagged windows beyond 1e-10 rad: 300 < condition ≤ 1e3 only


def test_quest_agrees_with_scipy_align_vectors(rng):
    W, n = 200, 7
    u_I = sphere(rng, (W, n))
    q = random_quats(rng, W)
    w = 10.0 ** rng.uniform(0.0, 3.0, size=(W, n))
    u_V = tangential_noise(rng, rotate(q[:, None, :], u_I), 1e-3)
    res = quest(u_V, u_I, w)
    q_sp = np.array([quat_from_align_vectors(u_V[k], u_I[k], w[k]) for k in range(W)])
    assert relative_angle(res.q, q_sp).max() <= AGREE


# ------------------------------------------------------------------------------------------------
# covariance honesty


def test_covariance_nees_and_twist_tilt_ratio(rng):
    T, n = 4000, 10  # mean NEES of χ²(3) over 4000 trials has 1σ = sqrt(6/4000) = 0.039
    u_I = field(rng, T, n)
    q_true = random_quats(rng, T)
    u_V = tangential_noise(rng, rotate(q_true[:, None, :], u_I), STAR_SIGMA)
    res = quest(u_V, u_I, sigma=np.full((T, n), STAR_SIGMA))
    assert res.cov_source == "sigma"
    assert res.valid.all()
    d_theta = rotvec_from_quat(compose(q_true, conj(res.q)))  # the documented error definition
    nees = np.einsum("ti,tij,tj->t", d_theta, np.linalg.inv(res.cov), d_theta)
    assert 2.85 <= nees.mean() <= 3.15
    err = tilt_and_twist(compose(res.q, conj(q_true)))  # v1 = (1, 0, 0) is not the boresight here
    # the field's axis in V: the mean measured direction; tilt/twist about it
    axis = unit(u_V.mean(axis=1))
    err = tilt_and_twist(compose(res.q, conj(q_true)), axis)
    mc_ratio = np.sqrt(np.mean(err.twist**2)) / np.sqrt(np.mean(err.tilt**2) / 2.0)
    sig = tilt_twist_sigma(res.cov, axis)
    reported = np.sqrt(np.mean(sig.twist**2)) / np.sqrt(np.mean(sig.tilt**2))
    assert 30.0 <= mc_ratio <= 300.0  # a small field: twist far worse than tilt ([SB] Sec. 5)
    assert abs(reported / mc_ratio - 1.0) <= 0.10
    # the loss with weights 1/σ² is χ²(2n − 3)/2: the unit-weight variance averages to 1
    unit_var = 2.0 * res.loss / (2 * n - 3)
    assert abs(unit_var.mean() - 1.0) <= 4 * np.sqrt(2.0 / (2 * n - 3) / T)
    # without σ the covariance comes from the residuals and matches the σ one on average
    res_w = quest(u_V, u_I, weights=np.full((T, n), STAR_SIGMA**-2))
    assert res_w.cov_source == "residuals"
    ratio = np.trace(res_w.cov, axis1=1, axis2=2) / np.trace(res.cov, axis1=1, axis2=2)
    np.testing.assert_allclose(ratio, unit_var, rtol=1e-9)


def test_default_condition_warn_is_quiet_for_a_normal_field(rng):
    W = 2000
    u_I = field(rng, W, 10)
    q = random_quats(rng, W)
    u_V = tangential_noise(rng, rotate(q[:, None, :], u_I), STAR_SIGMA)
    res = quest(u_V, u_I)  # warnings are errors in this suite
    assert 30.0 <= np.median(res.condition) <= 300.0
    assert res.condition.max() < DEFAULT_CONDITION_WARN


# ------------------------------------------------------------------------------------------------
# ragged windows, mask


def test_ragged_moving_windows_equal_padded_batch(rng):
    N = 80
    u_I = field(rng, 1, N, half=2 * DEG)[0]
    q = random_quats(rng, 1)[0]
    u_V = tangential_noise(rng, rotate(q, u_I), STAR_SIGMA)
    sigma = STAR_SIGMA * rng.uniform(0.5, 2.0, size=N)
    starts = np.arange(0, 70)
    stops = np.minimum(starts + 6 + (starts % 5), N)  # overlapping, lengths 6..10
    res = quest_ragged(u_V, u_I, starts, stops, sigma=sigma, condition_warn=None)
    n_max = int((stops - starts).max())
    idx = np.minimum(starts[:, None] + np.arange(n_max), N - 1)
    mask = np.arange(n_max) < (stops - starts)[:, None]
    pad = quest(u_V[idx], u_I[idx], sigma=sigma[idx], mask=mask, condition_warn=None)
    for field_name in ("q", "loss", "cov", "condition", "n_used"):
        np.testing.assert_array_equal(getattr(res, field_name), getattr(pad, field_name))
    assert res.n_dropped == 0
    for k in (0, 13, 69):  # and each window equals its own unpadded solve
        one = quest(u_V[starts[k] : stops[k]], u_I[starts[k] : stops[k]], sigma=sigma[starts[k] : stops[k]])
        assert relative_angle(res.q[k], one.q) <= 64 * EPS * one.condition**2  # summation order only
        np.testing.assert_allclose(res.cov[k], one.cov, rtol=1e-12)
    for method in ("q-method", "svd"):
        other = quest_ragged(u_V, u_I, starts, stops, sigma=sigma, method=method, condition_warn=None)
        assert other.method == method
        assert relative_angle(other.q, res.q).max() <= AGREE


def test_mask_entries_are_padding_not_data(rng):
    u_I = sphere(rng, (4, 6))
    q = random_quats(rng, 4)
    u_V = rotate(q[:, None, :], u_I)
    mask = np.ones((4, 6), dtype=bool)
    mask[:, 4:] = False
    u_V[:, 4:] = np.nan  # never looked at
    res = quest(u_V, u_I, mask=mask)
    assert res.n_dropped == 0
    assert np.all(res.n_used == 4)
    assert relative_angle(res.q, q).max() <= EXACT


# ------------------------------------------------------------------------------------------------
# docs/reliability.md §5: 180°, identity with two vectors, near-collinear


def test_reliability_5_exact_180_identity_and_collinear(rng):
    u_I = sphere(rng, (6, 4))
    q180 = quat_from_rotvec(
        np.pi * np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0], [1, 1, 0], [1, 2, 3]])
    )
    q180 = q180 / np.linalg.norm(q180, axis=-1, keepdims=True)
    u_V = rotate(q180[:, None, :], u_I)
    res = quest(u_V, u_I)
    assert relative_angle(res.q, q180).max() <= EXACT
    assert relative_angle(res.q, q_method(u_V, u_I).q).max() <= EXACT
    two = sphere(rng, (2,))
    ident = quest(two, two)  # identity with 2 vectors: no crash, exact
    assert relative_angle(ident.q, [1.0, 0.0, 0.0, 0.0]) <= EXACT
    # collinear vectors: the single window is an error, a batch flags the window
    v = sphere(rng, (1,))
    coll = np.concatenate([v, v, -v])
    with pytest.raises(InputError, match="collinear"):
        quest(coll, coll)
    batch_I = np.stack([coll, sphere(rng, (3,))])
    out = quest(batch_I, batch_I)
    np.testing.assert_array_equal(out.valid, [False, True])
    assert np.isnan(out.q[0]).all()
    assert np.isnan(out.cov[0]).all()
    assert np.isfinite(out.q[1]).all()
    # near-collinear (1e-5 rad apart): valid, reported as poor geometry, agrees with the q-method
    near = unit(np.stack([v[0], v[0] + 1e-5 * unit(np.cross(v[0], [0.0, 0.0, 1.0])), v[0] * 0 + [0, 0, 1.0]]))
    near_I = np.stack([near[:2], near[:2]])
    with (
        pytest.warns(GeometryWarning, match=r"poor geometry in 2 of 2 window"),
        pytest.warns(ConvergenceWarning, match=r"2 where λmax is not resolved from the next eigenvalue"),
    ):
        res_near = quest(near_I, near_I)
    assert res_near.n_fallback == 2
    assert res_near.valid.all()
    assert relative_angle(res_near.q, [1.0, 0.0, 0.0, 0.0]).max() <= 64 * EPS * res_near.condition.max() ** 2


def test_single_window_with_too_few_vectors_is_an_error(rng):
    u = sphere(rng, (3,))
    with pytest.raises(InputError, match=r"1 usable vector"):
        quest(u, u, weights=[1.0, 0.0, 0.0])
    batch = np.stack([u, u])
    res = quest(batch, batch, weights=[[1.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    np.testing.assert_array_equal(res.valid, [False, True])
    np.testing.assert_array_equal(res.n_used, [1, 3])
    assert res.n_dropped == 2


# ------------------------------------------------------------------------------------------------
# docs/reliability.md §17: weights


def test_reliability_17_weights(rng):
    u_I = sphere(rng, (2, 5))
    q = random_quats(rng, 2)
    u_V = tangential_noise(rng, rotate(q[:, None, :], u_I), 1e-4)
    w = np.ones((2, 5))
    w[1, 3] = -1.0
    with pytest.raises(
        InputError, match=r"weights at window 1, vector 3 is -1\.0: weights must be finite and ≥ 0"
    ):
        quest(u_V, u_I, w)
    w[1, 3] = np.nan
    with pytest.raises(InputError, match=r"window 1, vector 3 is nan"):
        quest(u_V, u_I, w)
    with pytest.raises(InputError, match=r"sigma at window 0, vector 0 is 0\.0: each σ must be > 0"):
        quest(u_V, u_I, sigma=np.where(np.eye(5, dtype=bool)[:1], 0.0, 1.0) * np.ones((2, 5)))
    with pytest.raises(InputError, match="either weights or sigma"):
        quest(u_V, u_I, w, sigma=w)
    # zero weight: dropped and counted, same as leaving the vector out
    w = np.ones((2, 5))
    w[0, 2] = 0.0
    res = quest(u_V, u_I, w)
    assert res.n_dropped == 1
    np.testing.assert_array_equal(res.n_used, [4, 5])
    keep = [0, 1, 3, 4]
    alone = quest(u_V[0, keep], u_I[0, keep])
    assert relative_angle(res.q[0], alone.q) <= 64 * EPS
    # ratios of 1e8: accurate (noise-free: exact; noisy: the q-method's answer)
    u_I = sphere(rng, (300, 6))
    q = random_quats(rng, 300)
    w = np.array([1e8, 1e8, 1e4, 1.0, 1.0, 1.0])
    exact = quest(rotate(q[:, None, :], u_I), u_I, w)
    assert relative_angle(exact.q, q).max() <= EXACT
    noisy_V = tangential_noise(rng, rotate(q[:, None, :], u_I), 1e-4 * np.sqrt(1e8 / w))
    rq = quest(noisy_V, u_I, w, condition_warn=None)
    assert relative_angle(rq.q, q_method(noisy_V, u_I, w, condition_warn=None).q).max() <= AGREE


# ------------------------------------------------------------------------------------------------
# docs/reliability.md §21: Newton cap; 22: float32 upcast; shapes


@pytest.mark.parametrize("max_iter", [0, 1])
def test_reliability_21_newton_cap_falls_back_to_eigen_solution(rng, max_iter):
    W = 50
    u_I = sphere(rng, (W, 8))
    q = random_quats(rng, W)
    u_V = tangential_noise(rng, rotate(q[:, None, :], u_I), 0.05)  # far from λ = 1: Newton needs steps
    with pytest.warns(ConvergenceWarning, match=rf"max_iter={max_iter} iteration.*\|Δλ\| = .*\|f\(λ\)\| = "):
        res = quest(u_V, u_I, max_iter=max_iter)
    assert res.n_fallback >= (W if max_iter == 0 else 1)
    ref = q_method(u_V, u_I)
    assert relative_angle(res.q, ref.q).max() <= 64 * EPS
    np.testing.assert_allclose(res.loss, ref.loss, rtol=1e-12)
    assert quest(u_V, u_I).n_fallback == 0  # the default cap converges
    with pytest.raises(InputError, match="max_iter"):
        quest(u_V, u_I, max_iter=-1)


def test_reliability_22_float32_upcast(rng):
    u_I = sphere(rng, (10, 5)).astype(np.float32)
    q = random_quats(rng, 10)
    u_V = rotate(q[:, None, :], u_I).astype(np.float32)
    res = quest(u_V, u_I, weights=np.ones((10, 5), dtype=np.float32))
    for arr in (res.q, res.loss, res.cov, res.condition):
        assert arr.dtype == np.float64
    ref = quest(u_V.astype(np.float64), u_I.astype(np.float64))
    assert relative_angle(res.q, ref.q).max() <= 64 * EPS


def test_shape_and_value_errors_name_the_problem(rng):
    u = sphere(rng, (4,))
    with pytest.raises(InputError, match=r"expected u_I of shape \(\.\.\., 3\), got \(4, 2\)"):
        quest(u, u[:, :2])
    with pytest.raises(InputError, match=r"expected weights of shape \(4,\)"):
        quest(u, u, weights=np.ones(3))
    bad = u.copy()
    bad[2] = np.nan
    with pytest.raises(InputError, match="u_V has non-finite components at row 2"):
        quest(bad, u)
    with pytest.raises(InputError, match="zero vector"):
        quest(np.zeros((4, 3)), u)
    with pytest.raises(InputError, match=r"window 1 has the range \[5, 3\)"):
        quest_ragged(u, u, [0, 5], [3, 3])


def test_fully_masked_window_is_invalid_without_warnings(rng):
    u = sphere(rng, (3, 4))
    mask = np.ones((3, 4), dtype=bool)
    mask[1] = False
    for kwargs in ({"sigma": np.full((3, 4), 1e-5)}, {}):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            res = quest(u, u, mask=mask, **kwargs)
        np.testing.assert_array_equal(res.valid, [True, False, True])
        assert np.isnan(res.q[1]).all()
        assert np.isnan(res.cov[1]).all()
        assert res.n_dropped == 0  # masked entries are padding, not dropped data
