"""The factored measurement covariance (Eq. (S1)) against the dense Σ of Eq. (A3), its oracle.

Two levels: a synthetic structured Σ (random banded hat rows, semi-definite raw blocks, low-rank
factors), and the real pipeline output of a short simulated run, where the q_VA solves with the
factored Σ (either side of the factorisation) must give the dense solves' q_VA, covariance, χ² and
cross factors.
"""

import functools

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from boresight.attitude import compose, conj, dcm_from_quat, rotate, rotvec_from_quat
from boresight.calibration import alignment, alignment_model, time_tags
from boresight.calibration.alignment import alignment_from_windows, solve_alignment
from boresight.calibration.alignment_model import covariance_operator, measurement_covariance, tangent_model
from boresight.calibration.drift import drift_rows
from boresight.calibration.structured_covariance import StructuredCovariance
from boresight.calibration.time_tags import time_tag_sensitivity
from boresight.errors import InputError
from tests import _scenarios

EPS = np.finfo(float).eps
SIDES = ["samples", "rows", None]


def synthetic(rng, n, N, w, r):
    """d, M (hat-like rows: each spans w consecutive raw samples), P (every 7th block singular), L."""
    starts = np.sort(rng.integers(0, N - w, n))
    rows = np.repeat(np.arange(n), 3 * w)
    cols = (3 * starts[:, None] + np.arange(3 * w)).ravel()
    vals = rng.normal(size=rows.size) * (rng.random(rows.size) < 0.9)
    M = sp.csr_matrix((vals, (rows, cols)), shape=(n, 3 * N))
    A = rng.normal(size=(N, 3, 3))
    P = A @ np.swapaxes(A, 1, 2)
    P[::7, :, 0] = P[::7, 0, :] = 0.0
    L = 3.0 * rng.normal(size=(n, r))
    d = rng.uniform(0.01, 0.1, n)
    return d, M, P, L


def dense(d, M, P, L):
    Pb = sp.block_diag(list(P)).toarray()
    Md = M.toarray()
    return np.diag(d) + Md @ Pb @ Md.T + L @ L.T


@pytest.mark.parametrize("side", SIDES)
@pytest.mark.parametrize(("n", "N", "w", "r"), [(60, 400, 20, 5), (300, 200, 30, 7), (2, 10, 3, 0)])
def test_synthetic_structured_sigma_equals_dense(side, n, N, w, r):
    rng = np.random.default_rng(n + N)
    d, M, P, L = synthetic(rng, n, N, w, r)
    S = dense(d, M, P, L)
    C = StructuredCovariance(d, M, P, L, side=side)
    H = rng.normal(size=(n, 3))
    y = rng.normal(size=n)
    # rounding: the dense solve's ~cond(Σ) eps, and on the samples side the Woodbury's ~cond(C) eps
    # (C = I + Wᵀ D⁻¹ W is worse conditioned than Σ when the raw-sample term dominates D)
    lam, V = np.linalg.eigh(P)
    R = V * np.sqrt(np.clip(lam, 0, None))[:, None, :]
    Wd = (M @ sp.block_diag(list(R))).toarray() / np.sqrt(d)[:, None]
    cond = np.linalg.cond(S) + np.linalg.cond(np.eye(Wd.shape[1]) + Wd.T @ Wd)
    tol = 10 * cond * EPS
    np.testing.assert_allclose(C.toarray(), S, rtol=0, atol=1e2 * EPS * np.abs(S).max())
    ref = np.linalg.solve(S, H)
    np.testing.assert_allclose(C.solve(H), ref, rtol=0, atol=tol * np.abs(ref).max())
    np.testing.assert_allclose(C.solve(y), np.linalg.solve(S, y), rtol=0, atol=tol * np.abs(ref).max() * 10)
    Nref = H.T @ ref
    np.testing.assert_allclose(C.normal(H), Nref, rtol=0, atol=tol * np.abs(Nref).max())
    assert C.quad(y) == pytest.approx(y @ np.linalg.solve(S, y), rel=tol)
    assert C.logdet() == pytest.approx(np.linalg.slogdet(S)[1], abs=1e3 * EPS * n)
    T = rng.normal(size=(3, n))
    np.testing.assert_allclose(C.sandwich(T), T @ S @ T.T, rtol=1e-12)
    np.testing.assert_allclose(C @ H, S @ H, rtol=1e-12)


def test_diagonal_only_and_input_checks():
    d = np.array([1.0, 4.0, 9.0])
    C = StructuredCovariance(d)
    assert C.side == "diagonal"
    np.testing.assert_allclose(C.solve(np.ones(3)), 1 / d)
    assert C.logdet() == pytest.approx(np.log(36.0))
    with pytest.raises(InputError, match="> 0"):
        StructuredCovariance(np.array([1.0, 0.0]))
    with pytest.raises(InputError, match="shape"):
        C.solve(np.ones(4))
    with pytest.raises(InputError, match="side"):
        StructuredCovariance(d, sp.csr_matrix(np.ones((3, 3))), np.eye(3)[None], side="cols")


# ------------------------------------------------------------------------------ real pipeline output
SHORT = _scenarios.SHORT.replace('name = "short-test"', 'name = "short-structured"')


@pytest.fixture(scope="module")
def stages(tmp_path_factory):
    from boresight.jobs.calibrate import CalibrationConfig
    from boresight.jobs.calibrate.pipeline import run_stages
    from boresight.jobs.simulate import simulate_to_dir
    from boresight.simulation import parse_scenario

    d = tmp_path_factory.mktemp("structured") / "run"
    simulate_to_dir(parse_scenario(SHORT), d)
    return run_stages(d, config=CalibrationConfig(report_figures=False))


class _Dense:
    """The dense oracle behind the operator's interface: Σ of Eq. (A3) and its Cholesky factor."""

    def __init__(self, S):
        self.S = S
        self.factor = sla.cho_factor(S, lower=True)

    def solve(self, X):
        return sla.cho_solve(self.factor, X)

    def quad(self, y):
        return float(y @ self.solve(y))

    def matvec(self, X):
        return self.S @ X

    def sandwich(self, T):
        return T @ self.S @ T.T


def _dense_operator(*args, **kw):
    return _Dense(measurement_covariance(*args, **kw))


def _solves(st):
    tr, m = st.transits, st.cluster.model
    return {
        "gls": solve_alignment(tr, m),
        "wls": solve_alignment(tr, m, weighting="wls"),
        "gls+drift": solve_alignment(tr, m, drift_geometry=st.geometry),
        "windows": alignment_from_windows(st.windows, tr, m),
        "time_tags": time_tag_sensitivity(tr, m, st.estimates["direct"].q),
    }


def _with_operator(monkeypatch, op):
    monkeypatch.setattr(alignment, "covariance_operator", op)
    monkeypatch.setattr(time_tags, "covariance_operator", op)


@pytest.mark.parametrize("side", SIDES)
def test_pipeline_solves_equal_the_dense_solves(stages, monkeypatch, side):
    with monkeypatch.context() as mp:
        _with_operator(mp, _dense_operator)
        ref = _solves(stages)
    op = functools.partial(StructuredCovariance.from_model, side=side)
    with monkeypatch.context() as mp:
        _with_operator(mp, op if side else covariance_operator)
        got = _solves(stages)
    assert stages.cluster.model.systematics.rank > 0  # the low-rank term is exercised
    for key in ("gls", "wls", "gls+drift", "windows"):
        a, b = got[key], ref[key]
        assert np.linalg.norm(rotvec_from_quat(compose(a.q_VA, conj(b.q_VA)))) < 1e-10  # rad
        # gls+drift: the drift rows are central differences (drift.py), whose rounding at a
        # linearisation point 1e-12 rad away moves the covariance at 1e-9; the rest agree to rounding
        # (relative to σ_i σ_j: an off-diagonal element 1e-4 of that scale need not agree to its own
        # 1e-7, its correlation does)
        rtol = 1e-7 if key == "gls+drift" else 1e-11
        for x, y in ((a.cov, b.cov), (a.cov_naive, b.cov_naive)):
            sig = np.sqrt(np.diag(y))
            np.testing.assert_array_less(np.abs(x - y), rtol * np.outer(sig, sig) + 1e-300)
        assert a.chi2 == pytest.approx(b.chi2, rel=rtol)
        assert a.iterations == b.iterations
        if b.cross_factors is not None:
            scale = np.abs(b.cross_factors).max()
            np.testing.assert_allclose(a.cross_factors, b.cross_factors, rtol=0, atol=rtol * scale)
    np.testing.assert_allclose(got["time_tags"].dt_s, ref["time_tags"].dt_s, rtol=1e-9)
    # rounding: the Woodbury step over the low-rank factors (mounts, time tags, slow errors and the
    # residual motion's smoothing error, 85-92 more columns here) loses a few more digits than the
    # dense solve
    np.testing.assert_allclose(got["time_tags"].sigma_dt_s, ref["time_tags"].sigma_dt_s, rtol=5e-11)


@pytest.mark.parametrize("side", ["samples", "rows"])
def test_pipeline_sigma_with_drift_rows_equals_dense(stages, side):
    """Σ of the positions and drifts at one linearisation point: operator against the dense matrix."""
    tr, m = stages.transits, stages.cluster.model
    q = stages.estimates["direct"].q
    use = np.flatnonzero(tr.usable)
    _, G = tangent_model(rotate(q, rotate(m.q_AI(tr.t_s[use]), tr.u_I[use])))
    dr = drift_rows(tr, m.q_AI, stages.geometry, q)
    errors, errors_e = m.errors(tr.t_s[use]), m.errors(dr.t_e)
    args = (G, tr.sigma[use], dcm_from_quat(q), errors)
    S = alignment_model.measurement_covariance(*args, drift=dr, errors_e=errors_e)
    C = StructuredCovariance.from_model(*args, drift=dr, errors_e=errors_e, side=side)
    assert C.n == S.shape[0] == 3 * use.size
    np.testing.assert_allclose(C.toarray(), S, rtol=0, atol=1e3 * EPS * np.abs(S).max())
    Gf = np.vstack([G.reshape(-1, 3), dr.A])
    Nref = Gf.T @ sla.cho_solve(sla.cho_factor(S, lower=True), Gf)
    np.testing.assert_allclose(C.normal(Gf), Nref, rtol=1e-10 * np.abs(Nref).max() / np.abs(Nref).min())
    np.testing.assert_allclose(np.linalg.inv(C.normal(Gf)), np.linalg.inv(Nref), rtol=1e-9)
    assert C.logdet() == pytest.approx(np.linalg.slogdet(S)[1], abs=1e-8 * S.shape[0])
