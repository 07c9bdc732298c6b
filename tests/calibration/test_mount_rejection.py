"""Mounts and fusion without the inconsistent samples: rounds until none is new, else a warning."""

import warnings

import numpy as np
import pytest

from boresight.attitude import compose, quat_from_rotvec
from boresight.calibration import estimate_mounts_gridded, fuse_heads
from boresight.calibration.cluster_model import FUSION_FALSE_ALARM
from boresight.calibration.mounts import mounts_without_inconsistent_samples
from boresight.constants import ARCSEC
from boresight.errors import ConvergenceWarning, InputError

from .test_cluster_attitude import SIG_C, SIG_R, scenario

BAD = np.array([100, 101, 102])


def _data(outlier):
    _, _, q_nom, _, _, _, _, q_TI = scenario(7, N=400)
    q_TI = q_TI.copy()
    if outlier:  # head 0 off by 60" at three samples: far beyond the χ² test at σ = 2"
        q_TI[0, BAD] = compose(quat_from_rotvec([0.0, 60.0 * ARCSEC, 0.0]), q_TI[0, BAD])
    return q_TI, np.ones(q_TI.shape[:2], dtype=bool), q_nom


def test_clean_data_is_one_round_and_the_plain_solve():
    q_TI, valid, q_nom = _data(outlier=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit = mounts_without_inconsistent_samples(
            q_TI, valid, q_nom, SIG_C, SIG_R, false_alarm=FUSION_FALSE_ALARM
        )
    assert fit.converged
    assert fit.n_rounds == 1
    assert not fit.inconsistent.any()
    plain = estimate_mounts_gridded(q_TI, valid, q_nom, SIG_C, SIG_R)
    np.testing.assert_array_equal(fit.mounts.q_TA, plain.q_TA)
    np.testing.assert_array_equal(fit.valid, valid)


def test_outliers_left_out_then_converged():
    q_TI, valid, q_nom = _data(outlier=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit = mounts_without_inconsistent_samples(
            q_TI, valid, q_nom, SIG_C, SIG_R, false_alarm=FUSION_FALSE_ALARM
        )
    assert fit.converged
    assert fit.n_rounds == 2
    np.testing.assert_array_equal(np.flatnonzero(fit.inconsistent), BAD)
    keep = valid & ~fit.inconsistent[None]
    np.testing.assert_array_equal(fit.valid, keep)
    mounts = estimate_mounts_gridded(q_TI, keep, q_nom, SIG_C, SIG_R)
    np.testing.assert_array_equal(fit.mounts.q_TA, mounts.q_TA)
    np.testing.assert_array_equal(fit.fused.q_AI, fuse_heads(q_TI, keep, mounts.q_TA, SIG_C, SIG_R).q_AI)


def test_unconverged_rounds_warn():
    q_TI, valid, q_nom = _data(outlier=True)
    with pytest.warns(ConvergenceWarning, match="round 1 of 1 still found 3 inconsistent"):
        fit = mounts_without_inconsistent_samples(
            q_TI, valid, q_nom, SIG_C, SIG_R, false_alarm=FUSION_FALSE_ALARM, max_rounds=1
        )
    assert not fit.converged
    assert fit.n_rounds == 1
    np.testing.assert_array_equal(np.flatnonzero(fit.inconsistent), BAD)
    assert not fit.valid[:, BAD].any()
    with pytest.raises(InputError, match="max_rounds"):
        mounts_without_inconsistent_samples(q_TI, valid, q_nom, SIG_C, SIG_R, false_alarm=1e-6, max_rounds=0)
