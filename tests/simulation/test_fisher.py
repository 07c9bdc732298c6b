"""The independent Cramér-Rao bound (boresight.simulation.fisher): its Jacobians against the
simulator, a closed form, invariances, and the numbers of the reference scenario."""

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

from boresight.attitude import compose, conj, dcm_from_quat, quat_from_rotvec, rotvec_from_quat
from boresight.constants import ARCSEC
from boresight.instruments.slow_errors import GaussMarkovError, PeriodicError
from boresight.simulation import parse_scenario, simulate
from boresight.simulation.fisher import (
    CONFIGURATIONS,
    _information,
    _telescope_weight,
    alignment_crlb_from_truth,
    bound_from_problem,
    fisher_problem,
    usable_measurements,
)
from boresight.simulation.fisher_measurements import (
    TrackerJacobian,
    _TDIModel,
    slow_error_blocks,
    telescope_jacobian,
    tracker_jacobian,
)
from boresight.simulation.fisher_trajectory import TrajectoryBasis, motion_prior_from_residual
from boresight.sky import apparent_directions_per_star

SMALL = """
[scenario]
name = "small"
seed = 7
[scan]
duration_s = 120.0
reference_time_s = 60.0
[cover]
open_s = [[0.0, 50.0], [70.0, 120.0]]
"""

SLOW = """
[noise]
tracker_slow_error = "{kind}"
tracker_slow_sigma_arcsec = {sigma}
tracker_slow_tau_s = 300.0
"""


@pytest.fixture(scope="module")
def small():
    return simulate(parse_scenario(SMALL))


@pytest.fixture(scope="module")
def small_problem(small):
    return fisher_problem(small)


def _loewner_leq(a, b, tol):
    """a ≤ b in the Loewner order, to ``tol`` [rad²]."""
    return np.linalg.eigvalsh(b - a).min() >= -tol


# ------------------------------------------------------------------------------------- the Jacobians
def test_tdi_model_reproduces_the_simulators_registrations(small):
    model = _TDIModel(small, small.telescope_keep)
    y = model.evaluate()
    tr = small.registrations.truth
    keep = small.telescope_keep
    assert np.max(np.abs(y[:, 0] - tr.t_s[keep])) < 1e-9  # s
    assert np.max(np.abs(y[:, 1] - tr.column_px[keep])) < 1e-8  # px
    assert np.max(np.abs(y[:, 2] - tr.drift_px[keep])) < 1e-8  # px


def test_tracker_rows_match_differences_of_the_simulators_model(small):
    s = small.tracker_samples[0]
    motion = small.world.motion
    basis = TrajectoryBasis.covering(-2.0, 122.0, 2.0)
    jac = tracker_jacobian([s], motion, basis, {0: 0})
    k = np.array([5, 400, 901])
    t = s.t_true_s[k]
    q_TB = np.asarray(s.head.q_TB_true)
    h = 1e-6
    rng = np.random.default_rng(3)
    c = rng.normal(size=(basis.n_coef, 3)) * h  # a random trajectory perturbation
    m = rng.normal(size=3) * h
    dt = 2e-4

    def model(scale):
        beta = basis.design(t) @ (scale * c)
        q_BI = compose(quat_from_rotvec(beta), motion.q_BI(t - scale * dt))
        return compose(compose(quat_from_rotvec(scale * m), q_TB), q_BI)

    q0 = compose(q_TB, motion.q_BI(t))
    fd = (
        rotvec_from_quat(compose(model(1.0), conj(q0))) - rotvec_from_quat(compose(model(-1.0), conj(q0)))
    ) / 2
    rows = (3 * k[:, None] + np.arange(3)).ravel()
    lin = jac.H_beta[rows] @ c.ravel() + jac.H_mount[rows] @ m + jac.H_dt[rows].toarray()[:, 0] * dt
    assert np.max(np.abs(lin - fd.ravel())) < 1e-6 * ARCSEC


def test_per_transit_trajectory_columns_equal_a_whole_trajectory_perturbation(small):
    """The per-star direction trick equals perturbing q_BI itself (what the simulator's callable takes)."""
    from boresight.instruments.tdi import image_on_ccd, solve_readout_x3

    basis = TrajectoryBasis.covering(-2.0, 122.0, 2.0)
    tel = telescope_jacobian(small, basis)
    w = small.world
    motion, g = w.motion, w.geometry
    keep = np.flatnonzero(small.telescope_keep)
    star = small.registrations.star_index[keep]
    tr = small.registrations.truth
    k = 3
    j = int(basis.first_index(tr.t_s[keep][k])[0]) + 1
    a = 1  # about the scan axis: moves the crossing time
    h = 1e-6

    def q_BI(t, s):
        beta = np.zeros((np.size(t), 3))
        beta[:, a] = s * h * basis.value_of(t, np.full(np.size(t), j))
        return compose(quat_from_rotvec(beta), motion.q_BI(t))

    def direction_I(i, t):
        r, v = w.orbit.position_velocity_I(t)
        return apparent_directions_per_star(small.sky, i, w.epoch, t, pos_I_m=r, vel_I_m_s=v).u_I

    out = []
    for s in (1.0, -1.0):

        def state(i, t, s=s):
            return image_on_ccd(g, w.q_SB, lambda tt: q_BI(tt, s), motion.omega_BI_B, direction_I, i, t)

        idx = star[k : k + 1]
        ts, _ = solve_readout_x3(
            state, idx, tr.t_s[keep][k : k + 1].copy(), g.readout_line_m, 60.0, 60.0, 1e-10, 60
        )
        te, _ = solve_readout_x3(
            state, idx, tr.t_enter_s[keep][k : k + 1].copy(), g.readout_line_m - g.tdi_length_m, 60.0, 60.0,
            1e-10, 60,
        )  # fmt: skip
        xs, _ = state(idx, ts)
        xe, _ = state(idx, te)
        out.append(np.array([ts[0], xs[0, 0] / g.pixel_pitch_m, (xs[0, 0] - xe[0, 0]) / g.pixel_pitch_m]))
    fd = (out[0] - out[1]) / (2 * h)
    col = tel.H_beta[3 * k : 3 * k + 3, 3 * j + a].toarray()[:, 0]
    scale = np.array([1.0 / motion.rate, 1.0 / (g.pixel_pitch_m / g.focal_length_m), 128.0])
    assert np.all(np.abs(col - fd) < 1e-5 * scale)
    assert np.abs(col[0]) > 0.05 / motion.rate  # the coefficient matters for this transit


# -------------------------------------------------------------------------------------- closed form
def test_known_attitude_lever_arm_is_the_direction_fisher(small, small_problem):
    """Known trajectory, t_s and column only: J = Σ (I − p pᵀ)/σ², p the star in V at t_s ([SB] Eq. (2))."""
    b = bound_from_problem(small_problem, ("lever_arm_known_attitude",))
    w = small.world
    keep = small.telescope_keep
    tr = small.registrations.truth
    t = tr.t_s[keep]
    r, v = w.orbit.position_velocity_I(t)
    u_I = apparent_directions_per_star(
        small.sky, small.registrations.star_index[keep], w.epoch, t, pos_I_m=r, vel_I_m_s=v
    ).u_I
    q_VI = compose(compose(w.geometry.q_VS, w.q_SB), w.motion.q_BI(t))
    p = np.einsum("kij,kj->ki", dcm_from_quat(q_VI), u_I)
    sig = w.geometry.noise.sigma_rad(tr.magnitude[keep])
    J = np.einsum("k,kij->ij", 1.0 / sig**2, np.eye(3) - p[:, :, None] * p[:, None, :])
    cov = np.linalg.inv(J)
    got = b.q_VA["lever_arm_known_attitude"].cov
    s_ref = np.sqrt(np.diag(cov))
    assert np.all(np.abs(np.sqrt(np.diag(got)) - s_ref) < 2e-3 * s_ref)
    assert np.max(np.abs(got - cov)) < 2e-3 * np.max(np.abs(cov))


def test_schur_complement_equals_the_dense_inverse(small_problem):
    J, lay, n = _information(small_problem, "full")
    T = sp.block_diag(
        [sp.identity(lay["mounts"][0]), sp.csr_matrix(small_problem.null_T), sp.identity(n - lay["dt"][0])]
    ).toarray()
    dense = np.linalg.inv(T.T @ J.toarray() @ T)
    o = lay["x"][0]
    b = bound_from_problem(small_problem, ("full",))
    assert np.allclose(b.q_VA["full"].cov, dense[o : o + 3, o : o + 3], rtol=1e-6, atol=1e-9 * ARCSEC**2)


# ------------------------------------------------------------------------------------- invariances
def test_more_measurements_never_raise_the_bound(small_problem):
    b = bound_from_problem(small_problem)
    va = {k: v.cov for k, v in b.q_VA.items()}
    tol = 1e-8 * ARCSEC**2
    assert _loewner_leq(va["full"], va["lever_arm"], tol)  # the drift adds rows
    assert _loewner_leq(va["drift_known_attitude"], va["full"], tol)  # knowing the trajectory
    assert _loewner_leq(va["lever_arm_known_attitude"], va["lever_arm"], tol)
    assert _loewner_leq(va["drift_known_attitude"], va["lever_arm_known_attitude"], tol)


def test_a_vanishing_prior_equals_no_constraint(small_problem):
    configs = ("full",)
    free = bound_from_problem(dataclasses.replace(small_problem, time_tag_sigma_s=np.inf), configs)
    loose = bound_from_problem(dataclasses.replace(small_problem, time_tag_sigma_s=1e6), configs)
    assert np.allclose(free.q_VA["full"].cov, loose.q_VA["full"].cov, rtol=1e-6, atol=1e-6 * ARCSEC**2)
    none = bound_from_problem(small_problem, configs)
    wide = bound_from_problem(dataclasses.replace(small_problem, mount_prior_sigma=1e9 * ARCSEC), configs)
    assert np.allclose(none.q_VA["full"].cov, wide.q_VA["full"].cov, rtol=1e-6, atol=1e-8 * ARCSEC**2)
    # a catalog error: growing σ never lowers the bound, and σ = ∞ is the limit of the weights
    K = small_problem.catalog_var.size
    prev = none.q_VA["full"].cov
    for s in (0.1, 1.0, 10.0):
        b = bound_from_problem(
            dataclasses.replace(small_problem, catalog_var=np.full(K, (s * ARCSEC) ** 2)), configs
        )
        assert _loewner_leq(prev, b.q_VA["full"].cov, 1e-8 * ARCSEC**2)
        prev = b.q_VA["full"].cov
    tel = small_problem.telescope
    W_inf, _ = _telescope_weight(tel, (0, 1, 2), np.full(K, np.inf))
    W_big, _ = _telescope_weight(tel, (0, 1, 2), np.full(K, (1e4 * ARCSEC) ** 2))
    assert np.allclose(W_inf.toarray(), W_big.toarray(), rtol=1e-5, atol=1e-6 * np.abs(W_big).max())


def test_time_tag_prior_adds_the_scan_rate_term(small_problem):
    """A common δt moves the cluster by ω δt about the scan axis (v2): σ² grows by (ω0 σ_δt)²."""
    fixed = bound_from_problem(dataclasses.replace(small_problem, time_tag_sigma_s=0.0), ("full",))
    one_ms = bound_from_problem(dataclasses.replace(small_problem, time_tag_sigma_s=1e-3), ("full",))
    w0 = 0.015 * np.pi / 180.0
    grown = np.sqrt(fixed.q_VA["full"].sigma_arcsec[1] ** 2 + (w0 * 1e-3 / ARCSEC) ** 2)
    assert abs(one_ms.q_VA["full"].sigma_arcsec[1] - grown) < 0.05 * (w0 * 1e-3 / ARCSEC)


def test_time_tags_per_head(small, small_problem):
    per = fisher_problem(small, time_tag_per_head=True)
    b = bound_from_problem(per, ("full",))
    assert np.shape(b.sigma_time_tag_s) == (2,)
    assert np.all(np.abs(b.sigma_time_tag_s - 1e-3) < 1e-5)  # not observable: the prior
    fixed = bound_from_problem(dataclasses.replace(per, time_tag_sigma_s=0.0), ("full",))
    common = bound_from_problem(dataclasses.replace(small_problem, time_tag_sigma_s=0.0), ("full",))
    assert np.allclose(fixed.q_VA["full"].cov, common.q_VA["full"].cov, rtol=1e-9, atol=0.0)
    # independent offsets partly average out in A: the scan-axis (v2) term is below a common one's
    one = bound_from_problem(small_problem, ("full",))
    v2 = [x.q_VA["full"].sigma_arcsec[1] for x in (fixed, b, one)]
    assert v2[0] < v2[1] < v2[2]


def test_bound_does_not_depend_on_the_knot_spacing_once_it_resolves_the_motion(small, small_problem):
    coarse = bound_from_problem(small_problem, ("full", "lever_arm"))
    fine = alignment_crlb_from_truth(small, knot_spacing_s=1.0, configurations=("full", "lever_arm"))
    for c in ("full", "lever_arm"):
        a, b = coarse.q_VA[c].sigma_arcsec, fine.q_VA[c].sigma_arcsec
        assert np.all(np.abs(a - b) < 0.02 * b), (c, a, b)


def test_motion_prior_matches_the_residual_spectrum():
    from boresight.simulation import coloured_noise_terms
    from boresight.simulation.scenario import load_scenario

    res = load_scenario("paper-acac").scan.residual
    prior = motion_prior_from_residual(res)
    assert prior.order == 2
    # the realised noise's curvature power E[β''²] = ∫ (2π f)^4 S(f) df against the prior's: its white
    # β'' (one-sided level 2q) under the same spectral shape, 2q ∫ x^4/(1 + x^4) df, x = f/f_c
    terms = coloured_noise_terms(
        np.random.default_rng(5), np.asarray(res.noise_sigma_arcsec) * ARCSEC, corner_hz=res.noise_corner_hz,
        f_min_hz=res.noise_f_min_hz, f_max_hz=res.noise_f_max_hz, n_per_axis=400, exponent=res.noise_exponent,
    )  # fmt: skip
    osc = terms.axis == 0
    acc2 = 0.5 * np.sum((terms.amplitude[osc] * (2 * np.pi * terms.freq_hz[osc]) ** 2) ** 2)
    f1, fc = res.noise_f_max_hz, res.noise_corner_hz
    band = f1 - fc * np.pi / (2 * np.sqrt(2))  # ∫_0^f1 x^4/(1 + x^4) df, x = f/f_c
    assert 0.7 < acc2 / (2 * prior.q[0] * band) < 1.3


def test_q_VT_does_not_depend_on_the_definition_of_A(small, small_problem):
    both = bound_from_problem(small_problem, ("full",))
    assert both.frame_heads == (0, 1)
    for heads in ((0,), (1,)):
        one = bound_from_problem(fisher_problem(small, frame_heads=heads), ("full",))
        for p in (0, 1):  # equal to the first order of the linearisation (mount errors ~30" = 1.5e-4 rad)
            a, b = one.q_VT[p].cov, both.q_VT[p].cov
            assert np.max(np.abs(a - b)) < 1e-4 * np.max(np.abs(b))
        # A is then head p's own body frame: its mount relative to A is the (known) nominal one
        p = heads[0]
        assert np.allclose(one.q_VA["full"].cov, one.q_VT[p].cov, rtol=1e-6, atol=1e-8 * ARCSEC**2)
        assert np.all(one.q_TA[p].sigma_arcsec < 1e-6)


# --------------------------------------------------------------------------------------- slow errors
def _with_slow_error(pb, err):
    """The problem with every estimated head given the slow error ``err`` (Jacobians unchanged)."""
    trk = pb.tracker
    slow = []
    for p in np.unique(trk.head):
        k = np.flatnonzero(trk.head == p)
        rows = (3 * k[:, None] + np.arange(3)).ravel()
        slow.append((int(p), rows, trk.t_s[k], err))
    trk = dataclasses.replace(trk, slow=tuple(slow))
    banded, dense = slow_error_blocks(trk)
    return dataclasses.replace(pb, tracker=trk, slow_banded=banded, slow_dense=dense)


@pytest.mark.parametrize("kind", ["gauss-markov", "periodic"])
def test_slow_error_nuisance_vanishes_with_its_sigma_and_never_helps(small_problem, kind):
    def err(sigma):
        if kind == "gauss-markov":
            return GaussMarkovError(sigma_arcsec=sigma, tau_s=300.0)
        return PeriodicError(amplitude_arcsec=sigma, period_s=600.0)

    base = bound_from_problem(small_problem, ("full",)).q_VA["full"]
    tiny = bound_from_problem(_with_slow_error(small_problem, err(1e-4)), ("full",)).q_VA["full"]
    big = bound_from_problem(_with_slow_error(small_problem, err(3.0)), ("full",)).q_VA["full"]
    s0 = base.sigma_arcsec
    assert np.all(np.abs(tiny.sigma_arcsec - s0) < 1e-3 * s0)  # σ → 0: no nuisance
    assert _loewner_leq(base.cov, big.cov, 1e-8 * ARCSEC**2)
    assert np.any(big.sigma_arcsec > 1.05 * s0)


def test_gauss_markov_prior_is_the_processes_inverse_covariance():
    t = np.array([0.0, 0.125, 0.25, 1.0, 1.125, 7.0])
    sig, tau = 2.0, 3.0
    err = GaussMarkovError(sigma_arcsec=(0.0, sig, 0.0), tau_s=tau)
    trk = TrackerJacobian(
        H_beta=None, H_mount=None, H_dt=None, sigma=np.ones(3 * t.size), head=np.zeros(t.size, dtype=int),
        t_s=t, slow=((0, np.arange(3 * t.size), t, err),),
    )  # fmt: skip
    (H, P), _ = slow_error_blocks(trk)
    cov = (sig * ARCSEC) ** 2 * np.exp(-np.abs(t[:, None] - t[None, :]) / tau)
    assert H.shape == (3 * t.size, t.size)
    assert np.allclose(np.linalg.inv(P.toarray()), cov, rtol=1e-9, atol=0.0)


@pytest.mark.slow
def test_slow_errors_end_to_end():
    sim = simulate(parse_scenario(SMALL + SLOW.format(kind="gauss-markov", sigma=1.0)))
    b = alignment_crlb_from_truth(sim, configurations=("full",))
    assert b.settings["n_slow_error_states"] > 0
    assert np.all(np.isfinite(b.q_VA["full"].sigma_arcsec))


# ----------------------------------------------------------------------------------------- faults
def test_faults_remove_what_they_remove(small_problem):
    faults = """
[faults]
outlier_fraction = 0.01
duplicate_fraction = 0.01
[[faults.gap]]
stream = "star_trackers"
start_s = 20.0
stop_s = 60.0
[[faults.dropout]]
head = 1
start_s = 80.0
stop_s = 100.0
"""
    sim = simulate(parse_scenario(SMALL + faults))
    masks, keep = usable_measurements(sim)
    for s, m in zip(sim.tracker_samples, masks, strict=True):
        assert not np.any(m & (s.t_s >= 20.0) & (s.t_s < 60.0))
        if s.head.index == 1:
            assert not np.any(m & (s.t_s >= 80.0) & (s.t_s < 100.0))
    n_out = sum(len(e["t_s"]) for e in sim.faults if e["kind"] == "outlier")
    n_clean = sum(int(s.valid.sum()) for s in sim.tracker_samples)
    n_gap = sum(int((s.valid & (s.t_s >= 20.0) & (s.t_s < 60.0)).sum()) for s in sim.tracker_samples)
    assert n_out > 0
    assert sum(int(m.sum()) for m in masks) <= n_clean - n_gap - 160
    assert keep.sum() == sim.telescope_keep.sum()
    b = bound_from_problem(fisher_problem(sim), ("full",))
    clean = bound_from_problem(small_problem, ("full",))
    assert _loewner_leq(clean.q_VA["full"].cov, b.q_VA["full"].cov, 1e-8 * ARCSEC**2)
    assert b.q_VA["full"].sigma_arcsec[2] > 1.05 * clean.q_VA["full"].sigma_arcsec[2]


# ------------------------------------------------------------------------------- the reference scan
def _modelled_acac():
    """paper-acac without the realistic-world terms (docs/simulated_world.md): the world of the
    numbers in docs/independent_crlb.md."""
    from boresight.simulation import load_scenario
    from boresight.simulation.scenario_schema import without_reference_world

    return parse_scenario(without_reference_world(load_scenario("paper-acac").text))


def test_paper_acac_bounds_printed(capsys):
    sim = simulate(_modelled_acac(), 20260320)
    b = alignment_crlb_from_truth(sim)
    with capsys.disabled():
        print("\npaper-acac (modelled world) seed 20260320, independent CRLB of q_VA (V axes):")
        print(b.table())
        for p in b.q_VT:
            ta, vt = b.q_TA[p].sigma_arcsec.round(3), b.q_VT[p].sigma_arcsec.round(3)
            print(f'  head {p}: q_TA σ {ta}"  q_VT σ {vt}"')
        print(f"  σ(δt) {b.sigma_time_tag_s * 1e3:.3f} ms; runtime {b.settings['runtime_s']:.1f} s")
    va = {k: v.sigma_arcsec for k, v in b.q_VA.items()}
    assert set(va) == set(CONFIGURATIONS)
    # roll about the line of sight: lever arm alone ≥ with the drift (known rate best); tilts ≪ roll
    assert va["drift_known_attitude"][0] < va["full"][0] <= va["lever_arm"][0] < 10.0
    assert np.all(va["full"][1:] < 0.05 * va["full"][0])
    assert b.frame_heads == (0, 1, 3)  # ST3 is never valid on paper-acac
    assert np.allclose(b.q_VA["full"].sigma_ratio(b.q_VA["lever_arm"].cov), va["lever_arm"] / va["full"])


def test_paper_acac_richer_world_bound(capsys):
    """The reference world (star motion, tracker thermal and field-of-view errors, time tags) with the
    catalog σ a user must assume (``boresight.sky.position_uncertainty``): every nuisance widens it."""
    from boresight.sky import position_uncertainty
    from boresight.sky.propermotion import jyear_from_jd

    rich = simulate("paper-acac", 20260320)
    modelled = alignment_crlb_from_truth(simulate(_modelled_acac(), 20260320), configurations=("full",))
    _, keep = usable_measurements(rich)
    mag = rich.sky.mag[rich.registrations.star_index[keep]]
    dt_yr = jyear_from_jd(*rich.world.epoch.jd(500.0, "TDB")) - rich.sky.epoch_jyear  # 10.21 yr
    sigma_cat = position_uncertainty(mag, dt_yr)
    b = alignment_crlb_from_truth(rich, catalog_sigma_arcsec=sigma_cat, configurations=("full",))
    with capsys.disabled():
        print("\npaper-acac (reference world) seed 20260320, independent CRLB of q_VA (V axes):")
        print(b.table())
    assert b.settings["n_slow_error_states"] > 0
    s, s0 = b.q_VA["full"].sigma_arcsec, modelled.q_VA["full"].sigma_arcsec
    assert np.all(s > s0)  # the slow errors dominate the tilts, the star motion the roll
    assert np.all(s[1:] > 3.0 * s0[1:])
