"""Acquisition of the telescope alignment with no prior: first light with a misalignment of degrees.

Fast tests use the synthetic transits of ``test_star_id`` (the whole Gaia catalog to G = 10 around the
strip, so the acquisition search of ±3° holds stars at the sky's density) with the *nominal* alignment
given to the identifier turned by degrees. The acceptance test (slow) runs the calibration pipeline on
``paper-acac`` runs over 20 seeds (each a different strip of sky) with the nominal telescope mount of
``instrument.toml`` turned by 0.5°, 1° or 2° about each S axis, and on runs whose catalog is turned by 5°.
"""

import dataclasses
import pathlib
import warnings

import numpy as np
import pytest

from boresight.attitude import compose, dcm_from_quat, quat_from_rotvec
from boresight.calibration.star_acquisition import StarAcquisition
from boresight.calibration.star_results import StarIdConfig
from boresight.constants import ARCSEC, DEG
from boresight.errors import GeometryWarning, InputError

from .test_star_id import Q_VA_NOM, accounting_ok, catalog, run, scenario

DURATION_S = 1500.0


def _turned(q, angle_rad, axis):
    phi = np.zeros(3)
    phi[axis] = angle_rad
    return compose(quat_from_rotvec(phi), q)


def _rotated_catalog(angle_rad, axis_I):
    C = dcm_from_quat(quat_from_rotvec(angle_rad * np.asarray(axis_I) / np.linalg.norm(axis_I)))
    cat = catalog()
    return dataclasses.replace(cat, u_I=cat.u_I @ C.T, name=cat.name + " rotated")


@pytest.fixture(scope="module")
def good():
    """Identification with a good prior (the default ~3' misalignment, no acquisition)."""
    reg, _ = scenario(duration_s=DURATION_S)
    res = run(reg)
    assert res.acquisition is None
    assert res.consensus_ok
    return reg, res


@pytest.mark.parametrize("axis", [0, 1, 2], ids=["roll v1", "tilt v2", "tilt v3"])
def test_two_degrees_off_nominal_is_acquired(good, axis):
    """The nominal alignment 2° off about one V axis: acquired; the decisions are the good prior's."""
    reg, ref = good
    res = run(reg, q_VA_nominal=_turned(Q_VA_NOM, 2.0 * DEG, axis))
    accounting_ok(res)
    a = res.acquisition
    assert isinstance(a, StarAcquisition)
    assert a.acquired, a
    # a roll of 2° barely moves the stars (≤ 90" at the field's edge): the a-priori vote locks, but on a
    # correction far outside its prior
    assert a.trigger == ("prior_inconsistent" if axis == 0 else "no_consensus")
    assert a.reason == ""
    assert a.support >= 0.9 * len(reg)
    assert a.support_min <= 12
    assert a.false_lock_probability < 1e-30
    # the acquired correction is within the vote radius of the truth; the refined one to arcsec
    np.testing.assert_array_equal(res.status, ref.status)
    np.testing.assert_array_equal(res.catalog_index, ref.catalog_index)
    assert np.all(res.catalog_index[res.matched] == reg.star_index[res.matched])
    q_ref, q = ref.q_VA_consensus, res.q_VA_consensus
    assert abs(abs(float(q_ref @ q)) - 1.0) < (1.0 * ARCSEC) ** 2
    assert np.linalg.norm(res.delta_V) == pytest.approx(2.0 * DEG, abs=0.1 * DEG)


def test_rotated_catalog_is_not_acquired(good):
    """A catalog turned by 5° (a wrong catalog, epoch or frame): reported, nothing matched."""
    reg, _ = good
    with pytest.warns(GeometryWarning, match="NOT acquired"):
        res = run(reg, cat=_rotated_catalog(5.0 * DEG, [0.3, -0.5, 0.8]))
    accounting_ok(res)
    a = res.acquisition
    assert a is not None
    assert not a.acquired
    assert a.support < a.support_min
    assert res.n_matched == 0
    assert "NOT acquired" in res.warnings[0]
    assert "alignment_sigma_arcsec" in res.warnings[0]


def test_acquisition_off_and_prior_sufficing():
    reg, _ = scenario(duration_s=DURATION_S)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GeometryWarning)
        res = run(reg, q_VA_nominal=_turned(Q_VA_NOM, 1.0 * DEG, 2), config=StarIdConfig(acquisition=False))
    assert res.acquisition is None
    assert res.n_matched == 0


def test_acquisition_config_errors():
    for kw in (
        {"acquisition_radius_rad": 0.0},
        {"acquisition_radius_rad": 30.0 * DEG},
        {"acquisition_vote_radius_rad": -1.0},
        {"acquisition_false_lock_probability": 0.0},
        {"acquisition_false_lock_probability": 1.0},
        {"acquisition_matched_fraction": 1.5},
    ):
        with pytest.raises(InputError, match=r"StarIdConfig\.acquisition"):
            StarIdConfig(**kw)


# ------------------------------------------------------------------------------------ acceptance
ANGLES_ARCSEC = (1800.0, 3600.0, 7200.0)
SEEDS = range(1000, 1020)


def _first_light(tmp_path, seeds, cases, decoy_every):
    """Each seed's strip with the nominal mount off by its case (angle, axis): acquired with 0 wrong
    stars, the same identifications and the same q_VA (to 0.1σ) as the run with its true nominal;
    every ``decoy_every``-th run with the catalog turned by 5° is not acquired. Returns the rows and
    the decoys."""
    from tests.calibration._acquisition_runs import (
        calibrate,
        misidentified,
        offset_nominal_copy,
        q_VA_difference_sigma,
        simulate,
        widen_catalog,
    )

    from .acquisition_campaign import DAYS_PER_SEED, decoy

    rng = np.random.default_rng(3)
    rows, decoys = [], []
    for k, seed in enumerate(seeds):
        angle, axis = cases[k % len(cases)]
        d = simulate(seed, tmp_path / f"run_{seed}", day=DAYS_PER_SEED * (seed % 100))
        widen_catalog(d)
        ref = calibrate(d)
        st = calibrate(offset_nominal_copy(d, tmp_path / f"off_{seed}", angle, axis))
        a = st.star_id.acquisition
        assert a is not None, (seed, angle, axis)
        assert a.acquired, (seed, angle, axis, a)
        assert misidentified(d, st) == 0
        np.testing.assert_array_equal(st.star_id.status, ref.star_id.status)
        np.testing.assert_array_equal(st.star_id.catalog_index, ref.star_id.catalog_index)
        dq = q_VA_difference_sigma(st, ref)
        assert max(dq.values()) <= 0.1, (seed, angle, axis, dq)
        rows.append(
            (seed, angle, axis, st.star_id.n_matched, a.support, a.support_min, st.timings_s["star_id"])
        )
        if k % decoy_every == 0:
            dec = decoy(seed, tmp_path, True, rng.normal(size=3))
            assert dec["acquisition_ran"], dec
            assert not dec["acquired"], dec
            assert dec["matched"] == 0, dec
            decoys.append(dec)
    return rows, decoys


@pytest.mark.slow
def test_first_light_one_seed_per_angle(tmp_path):
    """0.5° about s1, 1° about s2, 2° about s3 on three strips, and one decoy (the campaign below runs
    every case on 20 strips)."""
    cases = [(ANGLES_ARCSEC[0], 0), (ANGLES_ARCSEC[1], 1), (ANGLES_ARCSEC[2], 2)]
    rows, decoys = _first_light(tmp_path, SEEDS[:3], cases, decoy_every=3)
    assert len(rows) == 3
    assert len(decoys) == 1


@pytest.mark.campaign
def test_first_light_acceptance(tmp_path, capsys):
    """20 seeds (20 strips of sky), the nominal mount 0.5°/1°/2° off about s1/s2/s3 in turn (every case
    on ≥ 2 seeds), the rules of :func:`_first_light`, a decoy every 4th seed."""
    cases = [(a, x) for a in ANGLES_ARCSEC for x in (0, 1, 2)]
    rows, decoys = _first_light(tmp_path, SEEDS, cases, decoy_every=4)
    with capsys.disabled():
        t = np.array([r[-1] for r in rows])
        print(
            f"\n[acquisition] {len(rows)} seeds acquired, 0 wrong stars; star-id stage {np.median(t):.2f} s"
            f" median (max {t.max():.2f} s); decoys not acquired: {len(decoys)}/{len(decoys)}, best support"
            f" {max(d['support'] for d in decoys)} (significant from {min(d['support_min'] for d in decoys)})"
        )


def test_campaign_script_exists():
    assert (pathlib.Path(__file__).parent / "acquisition_campaign.py").is_file()


@pytest.mark.slow
@pytest.mark.parametrize(
    "misalignment_arcsec", [(7200.0, 0.0, 0.0), (0.0, 1800.0, 0.0)], ids=["2° roll about s1", "0.5° about s2"]
)
def test_scenario_misalignment_calibrates(tmp_path, misalignment_arcsec):
    """``[truth] telescope_misalignment_arcsec`` of degrees (where the simulator's candidate band still
    holds the telescope's view): the default config acquires, 0 wrong stars, q_VA within 3σ of the truth
    (re-expressed in the cluster frame of the heads used)."""
    from boresight.jobs.calibrate.truth import load_truth, truth_comparison
    from tests.calibration._acquisition_runs import calibrate, misidentified, simulate

    d = simulate(7, tmp_path / "run", misalignment_arcsec=misalignment_arcsec)
    st = calibrate(d)
    a = st.star_id.acquisition
    assert a is not None
    assert a.acquired, a
    assert st.star_id.n_matched == st.star_id.n_in
    assert misidentified(d, st) == 0
    err = truth_comparison(st, load_truth(d / "truth.json"))["q_VA"]
    assert np.all(np.abs(err["error_over_sigma"]) <= 3.0), err
