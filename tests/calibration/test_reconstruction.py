"""A-posteriori telescope attitude from the star trackers alone ([SB] Sec. 7; calibration.reconstruction).

On simulated runs (short seeded scenarios with a tracker gap) and with the TRUE corrections (q_TA,
q_VA from truth.json) to isolate the reconstruction error: line-of-sight tilt and roll errors and the
rate error against the truth, the reported covariance (mean NEES ~3), the raw single-head noise, the
ground geolocation error; refusal of times outside the data or in gaps; sign invariance. Then once
with the corrections of ``boresight calibrate`` on the same kind of run.
"""

import json

import numpy as np
import pytest

from boresight.attitude import compose, conj, dcm_from_quat, quat_from_rotvec, rotate, rotvec_from_quat
from boresight.attitude.error_angles import tilt_and_twist
from boresight.calibration.reconstruction import DeclaredErrors, query_times, reconstruct_attitude
from boresight.constants import ARCSEC
from boresight.errors import DataRangeError, InputError
from boresight.frames.geodesy import geodetic_from_itrs
from boresight.frames.orbit_csv import read_orbit_csv
from boresight.io.readers import read_instrument, read_star_trackers
from boresight.jobs.simulate import simulate_to_dir
from boresight.simulation import parse_scenario
from boresight.simulation.motion import ResidualTerms, ScanMotion
from tests import _scenarios

SCENARIO = (
    _scenarios.SMALL.replace('name = "small"', 'name = "reconstruct"')
    + """[[faults.gap]]
stream = "star_trackers"
start_s = 60.0
stop_s = 64.0
"""
)
SEEDS = range(8)


def _scan_motion(doc):
    """The exact truth motion q_BI(t), ω(t) from truth.json's ``motion`` (docs/formats.md)."""
    m = doc["motion"]
    r = m["residual"]
    axis = {"b1": 0, "b2": 1, "b3": 2}[m["axis"].lstrip("+-")]
    sign = -1.0 if m["axis"].startswith("-") else 1.0
    res = ResidualTerms(
        amplitude=np.array(r["amplitude_rad"], dtype=float),
        freq_hz=np.array(r["freq_hz"], dtype=float),
        phase=np.array(r["phase_rad"], dtype=float),
        axis=np.array(r["axis"], dtype=np.int64),
    )
    return ScanMotion(np.array(m["q_BI0"]), sign * float(m["rate_rad_s"]), axis, res)


def _true_rotations(doc):
    """True q_VS, q_SB, q_VA and each head's q_TA, in the A of truth.json (all heads' chordal mean)."""
    q_AB = np.array(doc["star_trackers"]["q_AB"])
    heads = {int(h["index"]): np.array(h["q_TB_true"]) for h in doc["star_trackers"]["heads"]}
    return {
        "q_VS": np.array(doc["telescope"]["q_VS"]),
        "q_SB": np.array(doc["telescope"]["q_SB"]),
        "q_VA": np.array(doc["alignment"]["q_VA"]),
        "q_TA": {p: compose(q_TB, conj(q_AB)) for p, q_TB in heads.items()},
    }


class Run:
    """A simulated run with its truth, ready for reconstruct_attitude with the true corrections."""

    def __init__(self, d):
        self.dir = d
        self.inst = read_instrument(d / "instrument.toml")
        self.st = read_star_trackers(d / "star_trackers.csv", instrument=self.inst, sort=True, dedupe=True)
        self.doc = json.loads((d / "truth.json").read_text())
        self.heads = [h for h in self.st.heads if h.use.any()]
        self.ids = [h.index for h in self.heads]
        self.tr = _true_rotations(self.doc)
        self.motion = _scan_motion(self.doc)
        self.q_TA = np.array([self.tr["q_TA"][p] for p in self.ids])
        self.sc = np.array([self.inst.head(p).sigma_cross_arcsec for p in self.ids]) * ARCSEC
        self.sr = np.array([self.inst.head(p).sigma_roll_arcsec for p in self.ids]) * ARCSEC

    def reconstruct(self, t_query=None, **kw):
        h = self.heads
        return reconstruct_attitude(
            [x.t_s for x in h], [x.q_TI for x in h], [x.use for x in h], self.q_TA, self.sc, self.sr,
            self.tr["q_VA"], np.zeros((3, 3)), t_query, head_ids=self.ids, **kw,
        )  # fmt: skip

    def q_VI_true(self, t):
        return compose(self.tr["q_VS"], compose(self.tr["q_SB"], self.motion.q_BI(t)))

    def omega_VI_V_true(self, t):
        return rotate(compose(self.tr["q_VS"], self.tr["q_SB"]), self.motion.omega_BI_B(t))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = []
    for seed in SEEDS:
        d = tmp_path_factory.mktemp(f"run{seed}")
        simulate_to_dir(parse_scenario(SCENARIO), d, seed=seed)
        out.append(Run(d))
    return out


def _errors(run, rec):
    q_true = run.q_VI_true(rec.t_s)
    d = rotvec_from_quat(compose(q_true, conj(rec.q_VI)))  # δv, V axes (docs/conventions.md)
    nees = np.einsum("ka,kab,kb->k", d, np.linalg.inv(rec.cov_V), d)
    tt = tilt_and_twist(compose(rec.q_VI, conj(q_true)))  # about v1 = the line of sight
    dw = rec.omega_VI_V - run.omega_VI_V_true(rec.t_s)
    return d, nees, tt, dw


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_errors_match_the_reported_covariance_and_beat_a_single_head(runs):
    nees_runs, tilt, twist, rate, raw_tilt, raw_twist, raw_rate, sig_tilt = [], [], [], [], [], [], [], []
    for run in runs:
        rec = run.reconstruct(default_step_s=0.25)
        assert rec.segments == ((0.0, 59.875), (64.0, 119.875))  # the gap splits the data
        assert not rec.extrapolated.any()
        _, nees, tt, dw = _errors(run, rec)
        nees_runs.append(nees.mean())
        tilt.append(_rms(tt.tilt))
        twist.append(_rms(tt.twist))
        rate.append(_rms(dw))
        sig_tilt.append(float(np.sqrt(np.mean(rec.cov_V[:, 1, 1] + rec.cov_V[:, 2, 2]))))
        # raw single head (head ids[0]) through the same corrections, at its own samples
        h = run.heads[0]
        t, q = h.t_s[h.use], h.q_TI[h.use]
        q_raw = compose(run.tr["q_VA"], compose(conj(run.q_TA[0]), q))
        tt_raw = tilt_and_twist(compose(q_raw, conj(run.q_VI_true(t))))
        raw_tilt.append(_rms(tt_raw.tilt))
        raw_twist.append(_rms(tt_raw.twist))
        dt = np.diff(t)
        ok = dt < 0.2
        w_raw = rotvec_from_quat(compose(q_raw[1:], conj(q_raw[:-1])))[ok] / dt[ok, None]  # V axes
        raw_rate.append(_rms(w_raw - run.omega_VI_V_true(0.5 * (t[1:] + t[:-1]))[ok]))
    mean_nees = float(np.mean(nees_runs))
    print(
        f"\nreconstruction vs truth, {len(runs)} runs x 120 s (true q_TA, q_VA): mean NEES {mean_nees:.3f}"
        f' (per run {np.round(nees_runs, 2).tolist()}); rms tilt {np.mean(tilt) / ARCSEC:.3f}"'
        f' (reported {np.mean(sig_tilt) / ARCSEC:.3f}"), rms roll {np.mean(twist) / ARCSEC:.3f}",'
        f' rate error rms {np.mean(rate) / ARCSEC:.3f}"/s per axis;'
        f' raw single head: tilt {np.mean(raw_tilt) / ARCSEC:.2f}",'
        f' roll {np.mean(raw_twist) / ARCSEC:.2f}",'
        f' rate (finite difference) {np.mean(raw_rate) / ARCSEC:.1f}"/s'
    )
    # 8 runs x ~8 independent smoother windows x 3 dof: the mean's sd is ~0.16
    assert 2.5 <= mean_nees <= 3.5
    assert 0.8 * np.mean(sig_tilt) <= np.mean(tilt) <= 1.25 * np.mean(sig_tilt)
    assert np.mean(tilt) < 0.6 * ARCSEC
    assert np.mean(twist) < 0.5 * ARCSEC
    assert np.mean(tilt) < np.mean(raw_tilt) / 3
    assert np.mean(twist) < np.mean(raw_twist) / 20
    assert np.mean(rate) < 0.5 * ARCSEC  # per axis, against 54"/s of scan rate
    assert np.mean(rate) < np.mean(raw_rate) / 100


def test_geolocation_error_at_the_scenario_altitude(runs):
    run = runs[0]
    rec = run.reconstruct(default_step_s=0.25)
    _, _, tt, _ = _errors(run, rec)
    orbit = read_orbit_csv(run.dir / "orbit.csv")
    r, _ = orbit.position_velocity_I(rec.t_s)
    height = geodetic_from_itrs(r).height  # GCRS ≈ ITRS for the height (≤ m)
    ground = tt.tilt * height  # nadir: slant range = height; the tilt moves the ground point
    sigma = np.sqrt(rec.cov_V[:, 1, 1] + rec.cov_V[:, 2, 2]) * height
    print(
        f"\ngeolocation (nadir, h = {np.mean(height) / 1e3:.1f} km): rms {_rms(ground):.2f} m, 95% "
        f"{np.quantile(ground, 0.95):.2f} m, max {ground.max():.2f} m;"
        f" reported 1-sigma radius rms {_rms(sigma):.2f} m"
    )
    assert 400e3 < np.mean(height) < 550e3
    assert _rms(ground) < 1.5  # m: 0.4" at 475 km is 0.9 m
    assert 0.6 < _rms(ground) / _rms(sigma) < 1.5


def test_refuses_times_outside_the_data_or_in_a_gap(runs):
    run = runs[0]
    for t in ([-0.5], [120.0], [62.0], [10.0, 62.0]):
        with pytest.raises(DataRangeError, match=r"outside|gap"):
            run.reconstruct(t)
    rec = run.reconstruct([-0.5, 10.0, 60.4, 63.5, 120.4], extrapolate_s=0.6)
    assert rec.extrapolated.tolist() == [True, False, True, True, True]
    sig = rec.sigma_arcsec
    assert np.all(sig[[0, 2, 3, 4], 1] > sig[1, 1])  # extrapolation widens the covariance
    _, nees, _, _ = _errors(run, rec)
    assert np.all(nees < 16.3)  # χ²(3) 99.9 %: the widened covariance still covers the error
    with pytest.raises(DataRangeError, match="lies in the data gap"):
        run.reconstruct([62.0], extrapolate_s=0.6)  # mid-gap: 2 s from either side


def test_query_times():
    assert query_times(10.0, 11.0, 0.25).tolist() == [10.0, 10.25, 10.5, 10.75, 11.0]
    assert query_times(0.0, 0.3, 0.1)[-1] == 0.30000000000000004  # k·step, stop included on the grid
    assert query_times(times_s=[1.0, 2.0]).tolist() == [1.0, 2.0]
    with pytest.raises(InputError, match="increasing"):
        query_times(times_s=[1.0, 1.0])
    with pytest.raises(InputError, match="together"):
        query_times(0.0, 1.0)
    with pytest.raises(InputError, match="expected finite start <= stop and step > 0"):
        query_times(1.0, 0.0, 0.1)


def test_output_independent_of_input_quaternion_signs(runs):
    run = runs[1]
    rec = run.reconstruct(default_step_s=1.0)
    flipped = [
        np.where((np.arange(h.t_s.size) % 2 == 1)[:, None], -h.q_TI, h.q_TI) for h in run.heads
    ]  # fmt: skip
    h = run.heads
    rec2 = reconstruct_attitude(
        [x.t_s for x in h], flipped, [x.use for x in h], run.q_TA, run.sc, run.sr, run.tr["q_VA"],
        np.zeros((3, 3)), None, head_ids=run.ids, default_step_s=1.0,
    )  # fmt: skip
    err = rotvec_from_quat(compose(rec2.q_VI, conj(rec.q_VI)))
    assert np.max(np.abs(err)) <= 1e-12
    assert np.max(np.abs(rec2.omega_VI_V - rec.omega_VI_V)) <= 1e-15
    assert np.allclose(rec2.cov_V, rec.cov_V, rtol=1e-12, atol=0)


def test_alignment_covariance_adds_in_V_axes(runs):
    run = runs[2]
    P_VA = np.diag([10.0, 0.2, 0.1]) ** 2 * ARCSEC**2
    h = run.heads
    rec = reconstruct_attitude(
        [x.t_s for x in h], [x.q_TI for x in h], [x.use for x in h], run.q_TA, run.sc, run.sr, run.tr["q_VA"],
        P_VA, [30.0, 90.0], head_ids=run.ids,
    )  # fmt: skip
    assert np.allclose(rec.cov_V - rec.cov_cluster_V, P_VA, rtol=0, atol=1e-24)
    assert rec.heads_used == tuple(run.ids)
    assert rec.accounting["in"] == rec.accounting["used"] + sum(rec.accounting["rejected"].values())


def test_declared_slow_errors_and_time_tags_enter_through_the_actual_fusion(runs):
    """Eq. (R2) against the reconstruction's own response: each head's data turned by a constant small
    rotation about each of its axes, reconstructed again, the change of q_VI measured (R_p: T_p axes →
    V axes). The declared covariance must equal Σ_p σ² R_p R_pᵀ; a head's time tag offset δt turns its
    data by ω_T δt (ω_T = C_TA ω_A), so its term is σ_t² (R_p ω_T)(R_p ω_T)ᵀ."""
    run = runs[3]
    h = run.heads
    t_q = np.array([20.0, 45.0, 80.0, 110.0])
    step = 2.0 * ARCSEC

    def rec(q_TI=None, **kw):
        q = [x.q_TI for x in h] if q_TI is None else q_TI
        declared = DeclaredErrors(**kw)
        return reconstruct_attitude(
            [x.t_s for x in h], q, [x.use for x in h], run.q_TA, run.sc, run.sr, run.tr["q_VA"],
            np.zeros((3, 3)), t_q, head_ids=run.ids, declared=declared,
        )  # fmt: skip

    base = rec()
    omega_A = base.omega_VI_V @ dcm_from_quat(run.tr["q_VA"])  # C_AV ω_V, row-wise
    slow = np.array([1.5, 0.7, 2.0][: len(h)]) * ARCSEC
    tt = np.array([1.0, 3.0, 2.0][: len(h)]) * 1e-3
    want_slow = np.zeros((t_q.size, 3, 3))
    want_tt = np.zeros((t_q.size, 3, 3))
    for p in range(len(h)):
        R = np.empty((t_q.size, 3, 3))
        for a in range(3):
            e = np.zeros(3)
            e[a] = step
            q = [x.q_TI for x in h]
            q[p] = compose(quat_from_rotvec(e), q[p])
            R[:, :, a] = rotvec_from_quat(compose(rec(q_TI=q).q_VI, conj(base.q_VI))) / step
        want_slow += slow[p] ** 2 * R @ np.swapaxes(R, 1, 2)
        r = np.einsum("kab,bc,kc->ka", R, dcm_from_quat(run.q_TA[p]), omega_A)
        want_tt += tt[p] ** 2 * r[:, :, None] * r[:, None, :]
    for got, want in ((rec(slow_error_sigma=slow), want_slow), (rec(time_tag_sigma=tt), want_tt)):
        scale = np.trace(want, axis1=1, axis2=2)[:, None, None]
        assert np.all(np.abs(got.cov_systematic_V - want) <= 2e-3 * scale)
    # the common time tag passes the fusion unchanged: (ω δt)(ω δt)ᵀ
    full = rec(time_tag_common_sigma=1e-3)
    w = full.omega_VI_V * 1e-3
    assert np.allclose(full.cov_systematic_V, w[:, :, None] * w[:, None, :], rtol=1e-9, atol=0)
    assert np.allclose(full.cov_V, full.cov_cluster_V + full.cov_systematic_V, rtol=0, atol=1e-24)


def test_head_mount_errors_enter_through_the_fusion_weights(runs):
    """Eq. (R3): a joint q_VT covariance whose blocks are all P (the heads' mount errors fully
    correlated, i.e. only the q_VA error) gives back P_VA = P, since Σ_p F'_p = I; a covariance on
    one head alone gives F'_p J_pp F'_pᵀ with the weights Eq. (R2) was checked with."""
    run = runs[1]
    h = run.heads
    H = len(h)
    t_q = np.array([25.0, 95.0])
    P = np.diag([9.0, 0.5, 0.3]) ** 2 * ARCSEC**2

    def rec(J):
        return reconstruct_attitude(
            [x.t_s for x in h], [x.q_TI for x in h], [x.use for x in h], run.q_TA, run.sc, run.sr,
            run.tr["q_VA"], np.zeros((3, 3)), t_q, head_ids=run.ids, declared=DeclaredErrors(cov_VT_joint=J),
        )  # fmt: skip

    same = rec(np.kron(np.ones((H, H)), P))
    assert np.allclose(same.cov_V - same.cov_cluster_V, P, rtol=1e-9, atol=1e-12 * P.max())
    J = np.zeros((3 * H, 3 * H))
    J[:3, :3] = P
    one = rec(J)
    head0 = DeclaredErrors(slow_error_sigma=[1.0] + [0.0] * (H - 1))
    slow = reconstruct_attitude(
        [x.t_s for x in h], [x.q_TI for x in h], [x.use for x in h], run.q_TA, run.sc, run.sr,
        run.tr["q_VA"], np.zeros((3, 3)), t_q, head_ids=run.ids, declared=head0,
    )  # fmt: skip
    # head 0's isotropic unit slow error gives C_VA F_0 F_0ᵀ C_VAᵀ: the same F'_0, so traces agree
    # when J_00 is isotropic too
    iso = rec(np.kron(np.eye(H)[:1].T @ np.eye(H)[:1], np.eye(3)))
    assert np.allclose(
        iso.cov_V - iso.cov_cluster_V, slow.cov_systematic_V, rtol=1e-9, atol=1e-12 * ARCSEC**2
    )
    assert np.all(np.linalg.eigvalsh(one.cov_V - one.cov_cluster_V) > -1e-24)
    with pytest.raises(InputError, match="cov_VT_joint"):
        rec(np.eye(3))


def test_with_the_calibrated_corrections(tmp_path):
    """The same chain with q_VA, q_TA from ``calibrate_run`` (its errors are then a bias over the run)."""
    from boresight.io.apm import read_apm
    from boresight.jobs.calibrate import calibrate_run

    d = tmp_path / "run"
    simulate_to_dir(parse_scenario(SCENARIO), d, seed=11)
    run = Run(d)
    calibrate_run(d, tmp_path / "cal")
    apm = read_apm(tmp_path / "cal" / "alignment.apm")
    va = apm.rotation("V", "A")
    q_TA = np.array([apm.rotation(f"T{p + 1}", "A").q for p in run.ids])
    h = run.heads
    rec = reconstruct_attitude(
        [x.t_s for x in h], [x.q_TI for x in h], [x.use for x in h], q_TA, run.sc, run.sr, va.q,
        np.array(va.cov_rad2), None, head_ids=run.ids,
    )  # fmt: skip
    # truth of q_VI does not depend on the frame A: compare against the true telescope attitude
    q_true = run.q_VI_true(rec.t_s)
    d_ = rotvec_from_quat(compose(q_true, conj(rec.q_VI)))
    z = d_ / np.sqrt(np.diagonal(rec.cov_V, axis1=1, axis2=2))
    tt = tilt_and_twist(compose(rec.q_VI, conj(q_true)))
    print(
        f'\ncalibrated corrections (seed 11): rms tilt {_rms(tt.tilt) / ARCSEC:.2f}", rms roll '
        f'{_rms(tt.twist) / ARCSEC:.2f}";'
        f' reported sigma median {np.median(rec.sigma_arcsec, axis=0).round(2)}"'
        f"; |error|/sigma max {np.abs(z).max(axis=0).round(2)}"
    )
    assert np.all(np.abs(z) < 4.0)
