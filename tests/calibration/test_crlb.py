"""Cramér-Rao bounds of the alignment and the roll observability ([SB] Sec. 5, docs/roll_observability.md)."""

import numpy as np
import pytest

from boresight.attitude import compose, conj, dcm_from_quat, quat_from_rotvec, rotate
from boresight.calibration.alignment_model import tangent_model
from boresight.calibration.crlb import alignment_crlb, alignment_fisher, inertial_fisher
from boresight.constants import ARCSEC

from . import _acac_scenario as acac


@pytest.fixture(scope="module")
def scenario():
    return acac.build(seed=3)


def test_fisher_matches_a_finite_difference_jacobian(scenario):
    """J = Gᵀ D⁻¹ G with G from Eq. (2) equals the information of the exact model u_V(q_VA)."""
    sc = scenario
    r = sc.registrations
    w_A = rotate(acac.q_AI_true(r.truth.t_s), sc.u_I_all[r.star_index])
    p = rotate(sc.q_VA, w_A)
    E, _ = tangent_model(p)
    h = 1e-7
    cols = []
    for i in range(3):
        d = np.zeros(3)
        d[i] = h
        up = rotate(compose(quat_from_rotvec(d), sc.q_VA), w_A)
        um = rotate(compose(quat_from_rotvec(-d), sc.q_VA), w_A)
        cols.append(np.einsum("kia,ki->ka", E, (up - um) / (2 * h)).reshape(-1))
    Gn = np.stack(cols, axis=-1)
    s2 = np.repeat(sc.transits.sigma**2, 2)
    J_num = Gn.T @ (Gn / s2[:, None])
    J = alignment_fisher(p, sc.transits.sigma, sc.q_VA)
    np.testing.assert_allclose(J, J_num, rtol=1e-6, atol=1e-9 * np.abs(J).max())


def test_twist_over_tilt_is_the_inverse_lever_arm(scenario):
    """Per window and for the whole scan: σ_twist/σ_tilt ≈ 1/ρ_rms (ρ: off-axis angle in the field)."""
    sc = scenario
    p = sc.p_V_true()
    sig = sc.transits.sigma
    b = alignment_crlb(p, sig, sc.q_VA)
    w = 1 / sig**2
    rho_rms = np.sqrt(np.sum(w * (p[:, 1] ** 2 + p[:, 2] ** 2)) / np.sum(w))
    assert b.sigma_twist / b.sigma_tilt == pytest.approx(1 / rho_rms, rel=0.05)  # ≈ 150 for 1.3°
    assert 120 < b.sigma_twist / b.sigma_tilt < 190


def test_long_base_helps_the_inertial_attitude_not_the_body_fixed_alignment(scenario):
    """Body-fixed q_VA: the information depends on p_V only (no scan angle in it); an inertially
    fixed error at t_ref (known motion) sees v1(t_ref) tilted at the other segments."""
    sc = scenario
    r = sc.registrations
    p = sc.p_V_true()
    sig = sc.transits.sigma
    t_ref = 500.0
    C = dcm_from_quat(sc.q_VI_true(r.truth.t_s))
    R = C @ dcm_from_quat(sc.q_VI_true(t_ref)).T
    J_body = inertial_fisher(p, sig, np.broadcast_to(np.eye(3), R.shape))
    J_inert = inertial_fisher(p, sig, R)
    np.testing.assert_allclose(J_body, alignment_fisher(p, sig, sc.q_VA), rtol=1e-12)
    twist_body = np.sqrt(np.linalg.inv(J_body)[0, 0])
    twist_inert = np.sqrt(np.linalg.inv(J_inert)[0, 0])
    assert twist_inert < twist_body / 10  # measured ≈ 1.07" vs 0.066"
    # one 100-s segment alone: the inertial roll is no better than the body-fixed one (no base)
    mid = (r.truth.t_s > 400) & (r.truth.t_s < 600)
    J_mid = inertial_fisher(p[mid], sig[mid], R[mid])
    J_mid_body = inertial_fisher(p[mid], sig[mid], np.broadcast_to(np.eye(3), R[mid].shape))
    assert np.sqrt(np.linalg.inv(J_mid)[0, 0]) > 0.5 * np.sqrt(np.linalg.inv(J_mid_body)[0, 0])


def test_paper_claim_of_one_arcsec_roll_with_the_15_degree_base():
    """[SB] Fig. 5: δφx ≤ 1" with the 15° base. With a G ≤ 9.5-like density (≈ 7 stars per 100-s
    segment) and 0.3" centroids, it holds for the inertial attitude under a known motion, not for
    the body-fixed q_VA (which needs ~2000 transits at this noise)."""
    sc = acac.build(seed=11, n_per_segment=7)
    r = sc.registrations
    p, sig = sc.p_V_true(), sc.transits.sigma
    R = dcm_from_quat(sc.q_VI_true(r.truth.t_s)) @ dcm_from_quat(sc.q_VI_true(500.0)).T
    inert = np.sqrt(np.linalg.inv(inertial_fisher(p, sig, R))[0, 0])
    body = alignment_crlb(p, sig, sc.q_VA, sc.cluster.errors(sc.transits.t_s)).sigma_twist
    assert inert < 1.0 * ARCSEC < body
    assert body > 5 * ARCSEC


def test_crlb_uses_the_cluster_term(scenario):
    sc = scenario
    E = sc.cluster.errors(sc.transits.t_s)
    with_a = alignment_crlb(sc.p_V_true(), sc.transits.sigma, sc.q_VA, E)
    without = alignment_crlb(sc.p_V_true(), sc.transits.sigma, sc.q_VA)
    assert with_a.sigma_tilt > 1.1 * without.sigma_tilt
    assert np.all(np.linalg.eigvalsh(with_a.cov - without.cov) > -1e-30)
    assert conj(sc.q_VA).shape == (4,)
