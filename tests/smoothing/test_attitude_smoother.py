"""AttitudeSmoother ([SB] Sec. 3-4): noise reduction on a scan, kinematics, pieces, docs/reliability.md."""

import numpy as np
import pytest

from boresight.attitude import (
    compose,
    conj,
    dcm_from_quat,
    quat_from_rotvec,
    relative_angle,
    rotvec_from_quat,
)
from boresight.constants import ARCSEC, DEG
from boresight.errors import DataRangeError, InputError
from boresight.smoothing import AttitudeSmoother, savgol_time, savgol_uniform

DT = 0.125  # 8 Hz
Q0 = quat_from_rotvec(np.array([0.3, -0.2, 1.0]))
E_PITCH = np.array([0.0, 1.0, 0.0])  # boresight = body x (s1), scan about body y


def _scan(rate, t):
    """Constant-rate truth: q_BI(t) = C(rate t e_y) C_B0I; omega_BI_B = rate e_y."""
    return compose(quat_from_rotvec((rate * t)[..., None] * E_PITCH), Q0)


def _body_error(q_est, q_true):
    """Small body-frame rotation vector [rad] taking the truth to the estimate."""
    return rotvec_from_quat(compose(q_est, conj(q_true)))


def _noisy(rng, q_true, sigma_arcsec=(20.0, 2.0, 2.0)):
    noise = rng.normal(size=(q_true.shape[0], 3)) * np.array(sigma_arcsec) * ARCSEC
    return compose(quat_from_rotvec(noise), q_true)


@pytest.fixture(scope="module")
def scan():
    rng = np.random.default_rng(1111)
    t = DT * np.arange(8001)  # 1000 s; t0 + k dt from integer k
    rate = 0.015 * DEG
    q_meas = _noisy(rng, _scan(rate, t))
    return t, rate, q_meas, AttitudeSmoother(t, q_meas)


def test_noise_reduction_on_a_constant_rate_scan(scan):
    t, rate, q_meas, sm = scan
    raw = np.sqrt(np.mean(_body_error(q_meas, _scan(rate, t)) ** 2, axis=0))
    tq = np.linspace(t[0], t[-1], 16001)  # between samples too
    est = np.sqrt(np.mean(_body_error(sm.q(tq), _scan(rate, tq)) ** 2, axis=0))
    w_err = np.sqrt(np.mean(np.sum((sm.omega(tq) - rate * E_PITCH) ** 2, axis=-1)))
    print(
        f"\nscan: raw RMS roll/cross = {raw[0] / ARCSEC:.2f}/{np.hypot(raw[1], raw[2]) / ARCSEC:.2f} arcsec,"
        f" smoothed = {est[0] / ARCSEC:.2f}/{np.hypot(est[1], est[2]) / ARCSEC:.2f} arcsec,"
        f" omega error RMS = {w_err:.3e} rad/s ({w_err / rate:.3f} of the rate)"
    )
    # measured (seed 1111): ratios ~0.21 for roll and each cross axis; omega error ~0.14 of the rate
    assert est[0] < 0.35 * raw[0]
    assert est[1] < 0.35 * raw[1]
    assert est[2] < 0.35 * raw[2]
    assert w_err < 0.25 * rate
    acc = sm.accounting
    assert (acc.n_in, acc.n_used, acc.n_sign_flips) == (8001, 8001, 0)
    assert acc.n_pieces in (3, 4)  # 15 deg of scan in 5 deg pieces (noise may add a one-sample core)


def test_negating_half_the_quaternions_changes_nothing(scan):
    # docs/reliability.md §4: sign flips are counted and the output is unchanged
    t, _, q_meas, sm = scan
    flip = np.random.default_rng(4).random(t.size) < 0.5
    q_flipped = np.where(flip[:, None], -q_meas, q_meas)
    sm2 = AttitudeSmoother(t, q_flipped)
    n_changes = int(np.count_nonzero(flip[1:] != flip[:-1]))
    assert sm2.accounting.n_sign_flips == n_changes > 1000
    tq = np.linspace(t[0], t[-1], 4001)
    assert np.max(relative_angle(sm2.q(tq), sm.q(tq))) <= 1e-12
    assert np.max(np.abs(sm2.omega(tq) - sm.omega(tq))) * (t[-1] - t[0]) <= 1e-12
    assert np.max(np.abs(sm2.q(tq) - sm.q(tq))) <= 1e-12  # the same sign too, not just the rotation


def _coning(t, w1=0.02, w2=0.05):
    """q_BI = C(w1 t e_x) C(w2 t e_z); omega_BI_B = w1 e_x + C(w1 t e_x) w2 e_z (a coning rate)."""
    qa = quat_from_rotvec((w1 * t)[..., None] * np.array([1.0, 0, 0]))
    qb = quat_from_rotvec((w2 * t)[..., None] * np.array([0, 0, 1.0]))
    omega = w1 * np.array([1.0, 0, 0]) + dcm_from_quat(qa) @ np.array([0, 0, w2])
    return compose(qa, compose(qb, Q0)), omega


def test_kinematic_consistency_on_coning_motion():
    t = DT * np.arange(2401)
    q_true, _ = _coning(t)
    sm = AttitudeSmoother(t, q_true, window=21, order=3)
    tq = np.linspace(t[0], t[-1], 5001)
    q_ref, w_ref = _coning(tq)
    att = np.max(relative_angle(sm.q(tq), q_ref))
    w_err = np.max(np.linalg.norm(sm.omega(tq) - w_ref, axis=-1))
    print(f"\nconing: max attitude error {att / ARCSEC:.2e} arcsec, max omega error {w_err:.2e} rad/s")
    # measured: 2.5e-3 arcsec and 2.3e-6 of the rate (the cubic's truncation over a 2.6 s window)
    assert att < 1e-2 * ARCSEC
    assert w_err < 1e-5 * np.max(np.linalg.norm(w_ref, axis=-1))


def test_piecewise_references_on_a_long_arc():
    # docs/reliability.md §7: three full turns at 1 deg/s; |sigma| stays small, no jump at piece boundaries
    piece_angle = 5 * DEG
    rng = np.random.default_rng(77)
    rate = 1.0 * DEG
    t = DT * np.arange(int(1080 / DT) + 1)
    q_true = _scan(rate, t)
    q_meas = _noisy(rng, q_true)
    sm = AttitudeSmoother(t, q_meas, piece_angle=piece_angle)
    acc = sm.accounting
    assert acc.n_pieces >= 200  # 1080 deg in 5 deg pieces
    overlap_turn = (51 + 8) * DT * rate  # default overlap: window + 8 samples beyond the core
    assert acc.max_abs_sigma <= np.tan((piece_angle + overlap_turn + 0.01 * DEG) / 4)  # ~0.1, far below 1
    t_b = np.array([p.t_core_start for p in sm.pieces[1:]])
    eps = 1e-6
    before, after = sm.q(t_b - eps), sm.q(t_b + eps)
    jump = relative_angle(after, before) - rate * 2 * eps  # minus the true motion over 2 eps
    w_jump = np.linalg.norm(sm.omega(t_b + eps) - sm.omega(t_b - eps), axis=-1)
    print(
        f"\nlong arc: {acc.n_pieces} pieces, max|sigma| {acc.max_abs_sigma:.3f}, max boundary jump"
        f" {np.max(np.abs(jump)) / ARCSEC:.2e} arcsec, {np.max(w_jump):.2e} rad/s"
    )
    # measured 1.0e-3 arcsec (a |sigma| x noise term: 6e-3 arcsec with 20 deg pieces); noise-free 4e-5
    assert np.max(np.abs(jump)) < 5e-3 * ARCSEC
    assert np.max(w_jump) < 1e-5 * rate  # measured 4.8e-8 rad/s, vs ~4e-5 rad/s of omega noise
    err = _body_error(sm.q(t), q_true)
    assert np.sqrt(np.mean(err[:, 0] ** 2)) < 0.35 * 20 * ARCSEC
    assert np.max(np.abs(np.diff(sm.q(t), axis=0))) < 2 * rate * DT  # sign-continuous output


def test_too_fast_for_the_sampling_is_an_error():
    # docs/reliability.md §7: a piece whose samples would turn > 90 deg from its reference is refused
    t = DT * np.arange(400)
    q = _scan(40 * DEG, t)  # 5 deg per sample: 59 samples of overlap span far more than 90 deg
    with pytest.raises(InputError, match=r"turn more than 90° .*\|sigma\| = "):
        AttitudeSmoother(t, q, window=51)


def test_time_tags_out_of_order_name_both_records():
    # docs/reliability.md §8
    t = DT * np.arange(200)
    t[120], t[121] = t[121], t[120]
    with pytest.raises(
        InputError, match=r"records 120 \(t = 15\.125000 s\) and 121 \(t = 15\.000000 s\) are out of order"
    ):
        AttitudeSmoother(t, _scan(0.015 * DEG, t), window=11)
    t2 = DT * np.arange(200)
    t2[51] = t2[50]
    with pytest.raises(
        InputError, match=r"records 50 \(t = 6\.250000 s\) and 51 \(t = 6\.250000 s\) are duplicate"
    ):
        savgol_time(t2, np.zeros((200, 3)), 11, 3)


def test_gaps_split_segments_and_gap_queries_raise():
    # docs/reliability.md §9
    rate = 0.015 * DEG
    t = np.concatenate([DT * np.arange(400), 100.0 + DT * np.arange(400)])
    q = _scan(rate, t)
    q[400:] = compose(quat_from_rotvec(np.array([0.0, 0.0, 1e-3])), q[400:])  # an attitude jump in the gap
    sm = AttitudeSmoother(t, q, window=21, max_gap=1.0)
    assert [s[:2] for s in sm.accounting.segments] == [(0, 400), (400, 800)]
    with pytest.raises(
        DataRangeError, match=r"data gap \(49\.875000, 100\.000000\) s between segments 0 and 1"
    ):
        sm.q(60.0)
    with pytest.raises(DataRangeError, match=r"outside the data range \[0\.000000, 149\.875000\] s"):
        sm.omega(-0.5)
    # the jump does not leak into the first segment
    assert np.max(relative_angle(sm.q(t[:400]), q[:400])) < 1e-6 * ARCSEC
    ext = AttitudeSmoother(t, q, window=21, max_gap=1.0, extrapolate_s=0.5)
    assert relative_angle(ext.q(-0.4), _scan(rate, np.array(-0.4))) < 1e-3 * ARCSEC
    with pytest.raises(DataRangeError, match=r"extrapolation bound 0\.5 s"):
        ext.q(150.5)


def test_irregular_sampling_uses_the_time_aware_filter(rng):
    # docs/reliability.md §10: on jittered tags the time-aware filter stays exact; an index-based one does not
    t = np.cumsum(rng.uniform(0.05, 0.2, 500))
    y = np.stack([t**2, t**3 / 100, np.ones_like(t)], axis=-1)
    err_time = np.max(np.abs(savgol_time(t, y, 21, 3) - y))
    err_index = np.max(np.abs(savgol_uniform(y, 21, 3) - y))
    assert err_time < 1e-9 * np.max(np.abs(y))
    assert err_index > 1e3 * err_time
    q_true = _scan(0.015 * DEG, t)
    sm = AttitudeSmoother(t, q_true, window=21)
    assert np.max(relative_angle(sm.q(t), q_true)) < 1e-6 * ARCSEC


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"window": 20}, r"odd number of samples, got window = 20; use window = 21 or 19"),
        ({"window": 5, "order": 5}, r"order = 5 >= window = 5"),
        ({"window": 5, "order": -1}, r"order must be >= 0, got order = -1"),
        ({"window": 301}, r"window = 301 samples exceeds .* 200 samples"),
    ],
)
def test_savgol_argument_errors(kwargs, message):
    # docs/reliability.md §20: error type and the values in the message
    t = DT * np.arange(200)
    q = _scan(0.015 * DEG, t)
    with pytest.raises(InputError, match=message):
        AttitudeSmoother(t, q, **kwargs)
    window, order = kwargs.get("window", 51), kwargs.get("order", 3)
    with pytest.raises(InputError, match=message):
        savgol_time(t, np.zeros((200, 3)), window, order)
    with pytest.raises(InputError, match=message):
        savgol_uniform(np.zeros((200, 3)), window, order)


def test_nan_sample_is_named():
    t = DT * np.arange(200)
    y = np.zeros((200, 3))
    y[37, 1] = np.nan
    with pytest.raises(InputError, match=r"row 37 \(t = 4\.625000 s\)"):
        savgol_time(t, y, 11, 3)
    q = _scan(0.015 * DEG, t)
    q[37, 2] = np.nan
    with pytest.raises(InputError, match=r"q_BI has non-finite components at row 37 \(t = 4\.625000 s\)"):
        AttitudeSmoother(t, q)


def test_short_segment_is_named():
    t = np.concatenate([DT * np.arange(200), 100.0 + DT * np.arange(30)])
    with pytest.raises(InputError, match=r"segment 1 \(rows 200\.\.229.* 30 samples"):
        AttitudeSmoother(t, _scan(0.015 * DEG, t), max_gap=1.0)


def test_renormalisation_counted_and_results_immutable():
    t = DT * np.arange(200)
    q = _scan(0.015 * DEG, t)
    q[10] *= 1.0 + 1e-4
    q[20] *= 1.0 - 2e-5
    sm = AttitudeSmoother(t, q, window=21)
    assert sm.accounting.n_renormalized == 2
    with pytest.raises(AttributeError, match="immutable"):
        sm.window = 3
    with pytest.raises(AttributeError, match="cannot assign to field 'n_in'"):
        sm.accounting.n_in = 0
    with pytest.raises(ValueError, match="read-only"):
        sm.pieces[0].q_RI[0] = 1.0
