"""The star acquisition as result.json records it (calibration.star_acquisition.acquisition_record)."""

import json
from types import SimpleNamespace

import numpy as np

from boresight.calibration.star_acquisition import StarAcquisition, acquisition_record
from boresight.constants import ARCSEC, DEG


def _result(acq, delta_arcsec=(10.0, -20.0, 30.0)):
    return SimpleNamespace(
        acquisition=acq,
        consensus_ok=acq is None or acq.acquired,
        consensus_support=12,
        delta_V=np.array(delta_arcsec) * ARCSEC,
    )


def _acq(acquired, delta=(3600.0, -1800.0, 900.0)):
    return StarAcquisition(
        trigger="no_consensus",
        acquired=acquired,
        reason="" if acquired else "no significant mode",
        support=14 if acquired else 3,
        support_min=7,
        expected_random=0.02,
        n_cells=1.5e5,
        false_lock_probability=1e-20 if acquired else 1.0,
        radius_rad=3.0 * DEG,
        vote_radius_rad=20.0 * ARCSEC,
        n_roll=13,
        n_votes=4210,
        delta_V=np.array(delta) * ARCSEC if acquired else np.full(3, np.nan),
        n_matched_prior=0,
        n_matched_refined=15 if acquired else 0,
    )


def test_a_priori_pass_only():
    rec = acquisition_record(_result(None))
    assert rec["mode"] == "a_priori"
    assert rec["ran"] is False
    assert rec["acquisition"] is None
    assert np.allclose(rec["offset_arcsec"], [10.0, -20.0, 30.0])
    json.dumps(rec, allow_nan=False)


def test_acquired():
    rec = acquisition_record(_result(_acq(True)))
    assert (rec["mode"], rec["ran"]) == ("acquisition", True)
    a = rec["acquisition"]
    assert (a["n_candidates"], a["support"], a["support_min"], a["n_matched_refined"]) == (4210, 14, 7, 15)
    assert np.allclose(a["offset_arcsec"], [3600.0, -1800.0, 900.0])
    assert np.isclose(a["radius_deg"], 3.0)
    assert np.isclose(a["vote_radius_arcsec"], 20.0)
    json.dumps(rec, allow_nan=False)


def test_not_acquired_has_no_nan():
    rec = acquisition_record(_result(_acq(False), delta_arcsec=(np.nan, np.nan, np.nan)))
    assert rec["mode"] == "a_priori"
    assert rec["acquisition"]["acquired"] is False
    assert rec["acquisition"]["offset_arcsec"] == [None, None, None]
    assert rec["offset_arcsec"] == [None, None, None]
    json.dumps(rec, allow_nan=False)
