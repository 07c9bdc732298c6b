"""Cluster attitude ([SB] Sec. 6): fusing 4 heads over 1000 s at 8 Hz, the two-boresight QUEST case,
the mount calibration and the resampling, each in one vectorised call.

Baseline for the fusion: the same full-weight Gauss-Newton written as a Python loop over samples
(3x3 numpy per sample), timed on a slice and scaled to all samples.
"""

import numpy as np

from _timing import best_time, row
from boresight.attitude import compose, conj, dcm_from_quat, quat_from_dcm, quat_from_rotvec, rotvec_from_quat
from boresight.calibration import (
    boresight_from_quat,
    estimate_mounts_gridded,
    fuse_boresights,
    fuse_heads,
    resample_heads,
)
from boresight.constants import ARCSEC, DEG

SIG_C, SIG_R = 2.0 * ARCSEC, 20.0 * ARCSEC


def _data(rng, H, N, rate_hz=8.0):
    """H heads on a 60° cone about −b1, mounts 30" off, a 0.015 °/s pitch scan, random signs."""
    k = np.array([-1.0, 0.0, 0.0])
    x_c, y_c = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, -1.0])
    C_TB = []
    for p in range(H):
        r = np.cos(2 * np.pi * p / H) * x_c + np.sin(2 * np.pi * p / H) * y_c
        a = 0.5 * k + np.sqrt(0.75) * r
        b = -np.sqrt(0.75) * k + 0.5 * r
        C_TB.append([a, b, np.cross(a, b)])
    q_TB = quat_from_dcm(np.array(C_TB))
    q_TB = compose(quat_from_rotvec(rng.normal(size=(H, 3)) * 30 * ARCSEC), q_TB)
    t = np.arange(N) / rate_hz
    q_BI = compose(quat_from_rotvec(np.outer(t, [0.0, 0.015 * DEG, 0.0])), np.array([1.0, 0, 0, 0]))
    noise = rng.normal(size=(H, N, 3)) * np.array([SIG_R, SIG_C, SIG_C])
    q_TI = compose(quat_from_rotvec(noise), compose(q_TB[:, None], q_BI[None]))
    return t, q_TB, q_TI * np.where(rng.random((H, N)) < 0.5, -1.0, 1.0)[..., None]


def _loop_fuse(q_TI, q_TA):
    C_TA = dcm_from_quat(q_TA)
    W = [C.T @ np.diag([SIG_R**-2, SIG_C**-2, SIG_C**-2]) @ C for C in C_TA]
    out = []
    for k in range(q_TI.shape[1]):
        q_p = compose(conj(q_TA), q_TI[:, k])
        q = q_p[0]
        for _ in range(3):
            r = rotvec_from_quat(compose(q_p, conj(q)))
            step = np.linalg.solve(sum(W), sum(w @ x for w, x in zip(W, r, strict=True)))
            q = compose(quat_from_rotvec(step), q)
        out.append(q)
    return np.array(out)


def run(quick):
    rng = np.random.default_rng(2026)
    H, N = 4, (2000 if quick else 8000)
    repeat = 3 if quick else 5
    t, q_TA, q_TI = _data(rng, H, N)
    valid = rng.random((H, N)) > 0.1
    rows = []
    t_f = best_time(lambda: fuse_heads(q_TI, valid, q_TA, SIG_C, SIG_R), repeat=repeat)
    n_loop = 200
    t_loop = best_time(lambda: _loop_fuse(q_TI[:, :n_loop], q_TA), repeat=2) * N / n_loop
    rows.append(row(f"fuse_heads H={H} N={N}", t_f, t_loop, "per-sample Python loop (scaled)"))
    u_I, u_A = boresight_from_quat(q_TI), boresight_from_quat(q_TA)
    t_b = best_time(lambda: fuse_boresights(u_I, u_A, SIG_C, valid), repeat=repeat)
    rows.append(row(f"fuse_boresights (QUEST) H={H} N={N}", t_b, t_f, "fuse_heads"))
    t_m = best_time(
        lambda: estimate_mounts_gridded(q_TI, valid, q_TA, SIG_C, SIG_R), repeat=max(2, repeat // 2)
    )
    rows.append(row(f"estimate_mounts_gridded H={H} N={N}", t_m))
    t_out = t[:-1] + 0.05
    heads = ([t] * H, list(q_TI), list(valid))
    t_r = best_time(lambda: resample_heads(*heads, t_out, max_gap=0.2), repeat=repeat)
    rows.append(row(f"resample_heads H={H} N={N}", t_r))
    rows.append(_error_model_row(rng, N, repeat))
    return rows


def _error_model_row(rng, N, repeat):
    """Correlated cluster-error model: covariance of 1000 transits from N samples (was < 2 s, ~0.2 s)."""
    from boresight.calibration.attitude_errors import ClusterAttitudeModel

    t = np.arange(N) / 8.0
    q = quat_from_rotvec(np.outer(t, [0.0, 0.015 * DEG, 0.0]))
    model = ClusterAttitudeModel(t, q, np.diag(np.array([3.0, 0.3, 0.3]) ** 2) * ARCSEC**2)
    tq = np.sort(rng.uniform(t[0] + 10.0, t[-1] - 10.0, 1000))
    F = rng.normal(size=(1000, 2, 3))
    t_e = best_time(lambda: model.errors(tq).projected_cov(F), repeat=repeat)
    return row(f"cluster error model: 1000 transits x {N} samples (2000x2000 cov)", t_e)
