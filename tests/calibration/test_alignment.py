"""Alignment q_VA (direct GLS solve with and without the column drifts, the paper's window route)."""

from dataclasses import replace

import numpy as np
import pytest

from boresight.attitude import compose, conj, dcm_from_quat, rotvec_from_quat
from boresight.calibration.alignment import alignment_from_windows, q_SA_from, solve_alignment
from boresight.calibration.crlb import alignment_crlb
from boresight.calibration.drift import drift_rows
from boresight.calibration.windows import moving_windows
from boresight.constants import ARCSEC
from boresight.errors import InputError
from boresight.instruments import Q_VS0

from . import _acac_scenario as acac


@pytest.fixture(scope="module")
def scenario():
    return acac.build(seed=3)


def err(q_true, q_est):
    return rotvec_from_quat(compose(q_true, conj(q_est)))


def test_direct_solve_within_3_sigma_and_equal_to_its_own_model_information(scenario):
    sc = scenario
    a = solve_alignment(sc.transits, sc.cluster)
    e = err(sc.q_VA, a.q_VA)
    assert np.all(np.abs(e) < 3 * a.sigma_axes)
    bound = alignment_crlb(sc.p_V_true(), sc.transits.sigma, sc.q_VA, sc.cluster.errors(sc.transits.t_s))
    # the same expression as the solve (a regression guard of the algebra, not an independent check)
    np.testing.assert_allclose(a.sigma_axes, bound.sigma_axes, rtol=1e-3)
    assert a.sigma_tilt < 0.1 * ARCSEC  # tilt at hundredths of an arcsec (580 transits)
    assert 0.5 < a.chi2 / a.dof < 1.5
    # the cluster-attitude term matters: without it the claimed tilt σ is ~25 % too small
    a0 = solve_alignment(sc.transits, sc.cluster, include_cluster_errors=False)
    assert a0.sigma_tilt < 0.85 * a.sigma_tilt


def test_wls_sandwich_is_honest_and_gls_is_no_worse(scenario):
    sc = scenario
    g = solve_alignment(sc.transits, sc.cluster, weighting="gls")
    w = solve_alignment(sc.transits, sc.cluster, weighting="wls")
    assert np.all(np.abs(err(sc.q_VA, w.q_VA)) < 3 * w.sigma_axes)
    assert np.linalg.eigvalsh(w.cov - g.cov).min() > -1e-6 * np.trace(g.cov)  # GLS ⪯ sandwich
    assert np.linalg.eigvalsh(w.cov - w.cov_naive).min() > 0  # the naive WLS claim is optimistic


def test_paper_route_is_honest_and_worse_than_the_direct_solve(scenario):
    sc = scenario
    wins = moving_windows(sc.transits, sc.cluster.q_AI, 11)
    a = alignment_from_windows(wins, sc.transits, sc.cluster)
    g = solve_alignment(sc.transits, sc.cluster)
    assert np.all(np.abs(err(sc.q_VA, a.q_VA)) < 3 * a.sigma_axes)
    assert np.linalg.eigvalsh(a.cov - g.cov).min() > -1e-6 * np.trace(g.cov)
    # overlapping windows: the combination's own claim is ~sqrt(n) too small
    assert np.sqrt(a.cov[0, 0] / a.cov_naive[0, 0]) == pytest.approx(np.sqrt(11), rel=0.3)
    eq = alignment_from_windows(wins, sc.transits, sc.cluster, weighting="equal")
    assert np.all(np.abs(err(sc.q_VA, eq.q_VA)) < 3 * eq.sigma_axes)


class _ExactCluster:
    """The true cluster attitude as a ``q_AI`` callable (no smoothing, no error)."""

    q_AI = staticmethod(acac.q_AI_true)


def test_drift_prediction_matches_the_simulated_tdi_drift(scenario):
    """The drift model of the estimator (positions at t_s and t_e through the nominal geometry) against
    the simulator's TDI registration (Newton crossing of both zone edges, true geometry with the CCD
    roll): at the true q_VA and attitude the residuals are the drift noise alone."""
    sc = scenario
    dr = drift_rows(sc.transits, acac.q_AI_true, sc.geometry.nominal(), sc.q_VA)
    z = dr.residual / dr.sigma
    n = z.size
    assert abs(np.mean(z**2) - 1.0) < 3.0 * np.sqrt(2.0 / n)  # χ²/n of N(0, 1) at 3σ
    # the roll of q_VA about v1 turns the image motion: N px per radian at the field centre
    np.testing.assert_allclose(np.median(np.abs(dr.A[:, 0])), sc.geometry.tdi_stages, rtol=0.02)
    # a cluster error common to t_s and t_e moves both positions alike: it leaves the drift alone
    assert np.max(np.abs(dr.J_s + dr.J_e)) < 1e-3 * np.max(np.abs(dr.J_s))


def test_drift_prediction_follows_the_aberration_turning_over_the_accumulation():
    """In LEO the observer's velocity turns by ~9 m/s over the 1.1-s accumulation, so each star's
    apparent direction moves by ~0.006" while its charge is collected: 0.014 px of drift, what a
    roll of ~20" would give. The simulator's TDI registration (Newton crossing of both zone edges
    with the direction evaluated at each iterate) is the oracle: with ``u_I_rate`` the drift residuals
    at the true attitude and q_VA are noise with zero mean; without, their mean is off by the
    predicted shift."""
    from boresight.attitude import identity_quat
    from boresight.calibration.transits import transits_from_registrations
    from boresight.instruments import register_transits

    g0 = acac.build(seed=3).geometry
    rng = np.random.default_rng(11)
    u_I, mag, t_star = acac.stars(g0, rng, 400)
    rate = 3.1e-8 * np.cross(u_I, [0.0, 0.0, 1.0])  # 9.3 m/s / c per 1.1 s, about the pole
    rate /= np.linalg.norm(np.cross(u_I, [0.0, 0.0, 1.0]), axis=1, keepdims=True)

    def u_at(i, t):
        return u_I[i] + rate[i] * (np.asarray(t) - t_star[i])[..., None]

    reg = register_transits(
        g0, identity_quat(), acac.q_BI, acac.omega_BI_B, u_at, mag, np.arange(mag.size), t_star,
        rng=rng, cover_open=acac.COVER,
    )  # fmt: skip
    k = reg.star_index
    u_s = u_at(k, reg.t_s)
    q_VA = compose(g0.q_VS, conj(acac.Q_AB))
    plain = transits_from_registrations(reg, g0.nominal(), u_s)
    moving = replace(plain, u_I_rate=rate[plain.star_id])  # star_id: the registration's star index
    a = drift_rows(plain, acac.q_AI_true, g0.nominal(), q_VA)
    b = drift_rows(moving, acac.q_AI_true, g0.nominal(), q_VA)
    se = b.sigma.mean() / np.sqrt(b.sigma.size)
    assert abs(np.mean(b.residual)) < 3.5 * se
    shift = np.mean(a.residual - b.residual)
    assert abs(shift) > 10 * se  # left out, the turning aberration is a roll-like drift offset
    print(f"drift offset of the turning aberration: {shift:.4f} px (noise of the mean {se:.4f} px)")


def test_drift_rows_inform_the_roll_and_stay_honest(scenario):
    sc = scenario
    pos = solve_alignment(sc.transits, sc.cluster)
    both = solve_alignment(sc.transits, sc.cluster, drift_geometry=sc.geometry.nominal())
    assert both.method == "gls+drift"
    assert np.all(np.abs(err(sc.q_VA, both.q_VA)) < 3 * both.sigma_axes)
    assert both.sigma_twist < pos.sigma_twist  # the drift adds roll information
    assert 0.5 < both.chi2 / both.dof < 1.5
    print(f'roll σ: positions {pos.sigma_twist / ARCSEC:.3f}", with drifts {both.sigma_twist / ARCSEC:.3f}"')


def test_q_SA_for_a_declared_S(scenario):
    """S is what q_VS declares: exact (σ 0) gives q_VA's error turned into S; a declared σ adds."""
    sc = scenario
    a = solve_alignment(sc.transits, sc.cluster)
    q_SA, cov = q_SA_from(a, Q_VS0, np.zeros((3, 3)))
    e = err(compose(conj(Q_VS0), sc.q_VA), q_SA)  # the truth in that definition of S
    assert np.all(np.abs(e) < 3 * np.sqrt(np.diag(cov)))
    C_SV = dcm_from_quat(Q_VS0).T
    np.testing.assert_allclose(cov, C_SV @ a.cov @ C_SV.T, atol=1e-30)
    cov_VS = np.diag([60.0, 5.0, 5.0]) ** 2 * ARCSEC**2
    _, cov2 = q_SA_from(a, Q_VS0, cov_VS)
    np.testing.assert_allclose(cov2 - cov, C_SV @ cov_VS @ C_SV.T, atol=1e-30)
    # the physical S of this scenario (CCD roll θ): a declared σ of 60" covers the 60" θ
    e_phys = err(conj(acac.Q_AB), q_SA)  # true q_SA = q_SB q_BA = conj(q_AB)
    assert np.abs(e_phys[0]) < 3 * np.sqrt(cov2[0, 0])


def test_input_checks(scenario):
    tr = scenario.transits
    usable = np.zeros(len(tr), dtype=bool)
    usable[0] = True
    with pytest.raises(InputError):
        solve_alignment(replace(tr, usable=usable), scenario.cluster)
    with pytest.raises(InputError):
        solve_alignment(tr, scenario.cluster, weighting="ols")


def monte_carlo(n_runs, n_per_segment=100, n=11):
    """NEES of the GLS (with and without drifts) and of the window route over seeded runs."""
    base = acac.build(seed=0, n_per_segment=n_per_segment)
    out = {"gls": [], "drift": [], "win": [], "tr_gls": [], "tr_win": []}
    for seed in range(1, n_runs + 1):
        sc = acac.realise(base.geometry, base.u_I_all, base.mag_all, base.t_star, seed)
        E = sc.cluster.errors(sc.transits.t_s)
        g = solve_alignment(sc.transits, sc.cluster, errors=E)
        d = solve_alignment(sc.transits, sc.cluster, errors=E, drift_geometry=sc.geometry.nominal())
        wins = moving_windows(sc.transits, sc.cluster.q_AI, n, condition_warn=None)
        w = alignment_from_windows(wins, sc.transits, sc.cluster, errors=E)
        for key, est in (("gls", g), ("drift", d), ("win", w)):
            e = err(sc.q_VA, est.q_VA)
            out[key].append(e @ np.linalg.solve(est.cov, e))
        out["tr_gls"].append(g.cov)
        out["tr_win"].append(w.cov)
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.campaign
def test_monte_carlo_nees():
    mc = monte_carlo(150)
    # mean NEES of 150 runs: 99 % interval of χ²(450)/150
    lo, hi = 2.51, 3.54
    for key in ("gls", "drift", "win"):
        assert lo <= mc[key].mean() <= hi, (key, mc[key].mean())
    ratio = np.sqrt(np.mean(mc["tr_win"][:, 0, 0]) / np.mean(mc["tr_gls"][:, 0, 0]))
    assert ratio > 1.0  # the paper route's twist σ is larger than the direct solve's
