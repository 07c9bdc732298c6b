"""The smoothing error of a declared residual motion, against the real smoother on simulated motion.

The oracle does not use the model's frequency grid or hat rows: the motion is a sum of sinusoids at
random frequencies (log-uniform inside log-spaced bins, as the simulator draws them) with random
phases, the cluster attitude is ``quat_from_rotvec(δ(t_j))`` sampled at 8 Hz, and the error is that
of :class:`~boresight.smoothing.AttitudeSmoother` (its spline, its edge rule) at the query times.
"""

import numpy as np
import pytest

from boresight.attitude import compose, conj, quat_from_rotvec, rotvec_from_quat
from boresight.calibration.attitude_errors import ClusterAttitudeModel, savgol_hat_rows
from boresight.calibration.smoothing_error import MotionSpectrum, smoothing_error_factors, smoothing_transfer
from boresight.constants import ARCSEC
from boresight.errors import InputError
from boresight.smoothing import AttitudeSmoother

RATE_HZ = 8.0
SPAN_S = 200.0
WINDOW = 401
SPEC = MotionSpectrum(1.5 * ARCSEC, corner_hz=0.005, exponent=4.0, f_min_hz=0.0005, f_max_hz=0.2)


def _factors(t, H, tq, spec=SPEC, per_query=3):
    """Factors of ``per_query`` rows per query, the unit axes (or e1 alone with per_query = 1)."""
    T = np.repeat(smoothing_transfer(t, H, tq, spec), per_query, axis=0)
    F = np.tile(np.eye(3)[:per_query], (tq.size, 1))
    return smoothing_error_factors([(T, F)])


def _draw_motion(rng, n_terms=60):
    """Random-phase sinusoids per axis with amplitudes from SPEC's PSD (band rms exact)."""
    edges = np.geomspace(SPEC.f_min_hz, SPEC.f_max_hz, n_terms + 1)
    out = []
    for _ in range(3):
        f = edges[:-1] * (edges[1:] / edges[:-1]) ** rng.uniform(size=n_terms)
        a = np.sqrt(2.0 * np.diff(edges) / (1.0 + (f / SPEC.corner_hz) ** SPEC.exponent))
        a *= SPEC.sigma_rad / np.sqrt(0.5 * np.sum(a * a))
        out.append((a, f, rng.uniform(0.0, 2.0 * np.pi, n_terms)))
    return lambda t: np.stack([np.sin(np.outer(t, 2 * np.pi * f) + p) @ a for a, f, p in out], axis=-1)


def test_factors_match_the_real_smoother_error_on_simulated_motion():
    rng = np.random.default_rng(20261218)
    t = np.arange(0.0, SPAN_S, 1.0 / RATE_HZ)
    tq = np.array([3.1, 40.0, 40.6, 100.05, 101.2, 150.0, 196.9])  # edges, neighbours, mid-samples
    H = savgol_hat_rows(t, WINDOW, 3, tq)
    n = 3 * tq.size
    L = _factors(t, H, tq)
    model = L @ L.T

    runs = 300
    err = np.empty((runs, n))
    for r in range(runs):
        delta = _draw_motion(rng)
        sm = AttitudeSmoother(t, quat_from_rotvec(delta(t)), window=WINDOW, order=3)
        err[r] = rotvec_from_quat(compose(sm.q(tq), conj(quat_from_rotvec(delta(tq))))).ravel()
    emp = err.T @ err / runs  # zero-mean process

    var_m, var_e = np.diag(model), np.diag(emp)
    assert np.all(var_m > 0)
    # per row: 300 runs give a variance to ~8 % (1σ); the edge rows are where a model slip would show
    np.testing.assert_array_less(np.abs(var_e / var_m - 1.0), 0.3)
    assert abs(var_e.sum() / var_m.sum() - 1.0) < 0.12
    # neighbours 0.6 s apart are almost fully correlated, rows 50 s apart nearly not; a correlation
    # from 300 runs is good to ~0.06 (1σ), so the strong ones are held to 0.12 and the rest to 0.25
    sd_m, sd_e = np.sqrt(var_m), np.sqrt(var_e)
    rho_m, rho_e = model / np.outer(sd_m, sd_m), emp / np.outer(sd_e, sd_e)
    strong = np.abs(rho_m) > 0.3
    assert np.sum(strong) > n  # the neighbours and the edges give real off-diagonal structure
    np.testing.assert_allclose(rho_e[strong], rho_m[strong], atol=0.12)
    np.testing.assert_allclose(rho_e[~strong], rho_m[~strong], atol=0.25)


def test_smoothing_error_grows_with_the_window_and_vanishes_without_motion():
    t = np.arange(0.0, 600.0, 1.0 / RATE_HZ)
    tq = np.array([300.0])
    rms = []
    for w in (121, 401, 801):
        L = _factors(t, savgol_hat_rows(t, w, 3, tq), tq, per_query=1)
        rms.append(float(np.sqrt((L @ L.T)[0, 0])) / ARCSEC)
    assert rms[0] < rms[1] < rms[2]
    # the cubic's error on this spectrum (1.5" rms, 0.005 Hz corner): ~0.01", 0.08", 0.2"
    np.testing.assert_array_less([0.005, 0.05, 0.15], rms)
    np.testing.assert_array_less(rms, [0.03, 0.12, 0.3])
    still = MotionSpectrum(0.0, 0.005, 4.0, 0.0005, 0.2)
    assert _factors(t, savgol_hat_rows(t, 401, 3, tq), tq, still, per_query=1).shape == (1, 0)


def test_the_cluster_model_carries_the_declared_motion_to_its_errors():
    t = np.arange(0.0, 120.0, 1.0 / RATE_HZ)
    q = quat_from_rotvec(np.zeros((t.size, 3)))
    model = ClusterAttitudeModel(t, q, np.eye(3) * ARCSEC**2, window=121)
    assert model.errors([60.0]).motion is None
    e = model.with_motion(SPEC).errors([60.0])
    assert e.motion is SPEC
    assert e.t_samples is model.t
    with pytest.raises(InputError, match="MotionSpectrum"):
        model.with_motion("1.5 arcsec")


@pytest.mark.parametrize(
    "args",
    [(-1.0, 0.005, 4.0, 0.0005, 0.2), (1.0, 0.0, 4.0, 0.0005, 0.2), (1.0, 0.005, 4.0, 0.2, 0.1),
     (1.0, 0.005, float("nan"), 0.0005, 0.2)],
)  # fmt: skip
def test_a_spectrum_out_of_range_is_refused(args):
    with pytest.raises(InputError, match="MotionSpectrum"):
        MotionSpectrum(*args)


def test_many_rows_give_the_same_covariance_as_few():
    """More rows than grid columns take the column-Gram path; its covariance equals the row-Gram one."""
    t = np.arange(0.0, 20.0, 1.0 / RATE_HZ)  # 20 s: 8 grid frequencies, 48 columns
    tq = np.linspace(2.0, 18.0, 40)

    def cov(q):
        L = _factors(t, savgol_hat_rows(t, 41, 3, q), q)
        return L @ L.T, L.shape

    many, shape = cov(tq)
    few, _ = cov(tq[:3])
    assert shape[0] > 6 * 8  # the column-Gram path
    np.testing.assert_allclose(many[:9, :9], few, rtol=1e-9, atol=1e-12 * np.abs(few).max())
