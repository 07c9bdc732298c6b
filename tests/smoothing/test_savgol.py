"""Savitzky-Golay filters, [SB] Sec. 3: scipy oracle, polynomial exactness, time-aware vs uniform."""

import numpy as np
import pytest
from scipy.signal import savgol_filter

from boresight.errors import InputError
from boresight.smoothing import savgol_time, savgol_uniform

EPS = np.finfo(float).eps


def _poly(rng, degree, k=3):
    """Random polynomial coefficients (degree + 1, k) for a series in scaled time."""
    return rng.normal(size=(degree + 1, k))


def _eval(coef, x, deriv=0):
    c = np.polynomial.polynomial.polyder(coef, m=deriv, axis=0) if deriv else coef
    return np.polynomial.polynomial.polyval(x, c).T


@pytest.mark.parametrize(("window", "order"), [(5, 2), (11, 3), (51, 3), (21, 5), (15, 8)])
def test_uniform_equals_scipy_savgol_filter(rng, window, order):
    """Regression guard: the wrapper passes its arguments through (the oracles are below)."""
    y = rng.normal(size=(400, 3))
    dt = 0.125
    for deriv in (0, 1, 2):
        ours = savgol_uniform(y, window, order, deriv=deriv, delta=dt)
        ref = savgol_filter(y, window, order, deriv=deriv, delta=dt, axis=0, mode="interp")
        np.testing.assert_array_equal(ours, ref)


@pytest.mark.parametrize(("window", "order"), [(5, 2), (11, 3), (51, 3), (21, 5), (9, 4)])
def test_uniform_is_exact_on_polynomials_edges_included(rng, window, order):
    """Independent of scipy: a polynomial of degree ≤ order and its derivatives come back exactly,
    at the first and last window // 2 samples too (the edge windows' own polynomial)."""
    n, dt = 200, 0.125
    t = dt * np.arange(n)
    x = (t - t.mean()) / (t.max() - t.min())
    span = t.max() - t.min()
    coef = _poly(rng, order)
    y = _eval(coef, x)
    for deriv in range(min(order, 2) + 1):
        exact = _eval(coef, x, deriv) / span**deriv
        scale = np.max(np.abs(exact))
        ours = savgol_uniform(y, window, order, deriv=deriv, delta=dt)
        # scipy fits in index units: the conditioning grows with the window, hence the margin
        np.testing.assert_allclose(ours, exact, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(ours[: window // 2], exact[: window // 2], rtol=0, atol=1e-9 * scale)


def test_uniform_coefficients_are_the_published_tables():
    """Savitzky & Golay (1964), Table I: the 5-point quadratic smoother (−3, 12, 17, 12, −3)/35 and
    the 7-point quadratic first derivative (−3, −2, −1, 0, 1, 2, 3)/28 (convolution weights)."""
    n = 21
    for window, deriv, weights in (
        (5, 0, np.array([-3.0, 12.0, 17.0, 12.0, -3.0]) / 35.0),
        (7, 1, np.arange(-3.0, 4.0) / 28.0),
    ):
        # the response at the centre sample to a unit impulse at sample j is the weight of j
        impulses = np.eye(n)
        out = savgol_uniform(impulses, window, 2, deriv=deriv, delta=1.0)
        centre = n // 2
        half = window // 2
        got = out[centre, centre - half : centre + half + 1]
        np.testing.assert_allclose(got, weights, rtol=0, atol=16 * EPS)


@pytest.mark.parametrize(("window", "order"), [(5, 2), (11, 3), (51, 3), (21, 5), (9, 4)])
def test_time_aware_equals_uniform_on_uniform_times(rng, window, order):
    y = rng.normal(size=(400, 3))
    dt = 0.125
    t = 5.0e5 + dt * np.arange(400)  # a large epoch offset: the local centring must absorb it
    for deriv in (0, 1, 2):
        ours = savgol_time(t, y, window, order, deriv=deriv)
        ref = savgol_filter(y, window, order, deriv=deriv, delta=dt, axis=0, mode="interp")
        scale = np.max(np.abs(ref)) if deriv <= order else 1.0
        np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12 * scale)


@pytest.mark.parametrize(("window", "order"), [(7, 0), (9, 1), (11, 3), (51, 3), (25, 6), (31, 9)])
def test_exact_on_polynomials_edges_included(rng, window, order):
    n = 300
    t_uni = 0.125 * np.arange(n)
    t_irr = np.cumsum(rng.uniform(0.02, 0.3, n))  # irregular sampling (docs/reliability.md §10)
    for t in (t_uni, t_irr):
        x = (t - t.mean()) / (t.max() - t.min())  # scaled time keeps the test values O(1)
        coef = _poly(rng, order)
        y = _eval(coef, x)
        scale = np.max(np.abs(y))
        np.testing.assert_allclose(savgol_time(t, y, window, order), y, rtol=0, atol=1e3 * EPS * scale)
        dy = _eval(coef, x, 1) / (t.max() - t.min())
        np.testing.assert_allclose(
            savgol_time(t, y, window, order, deriv=1),
            dy,
            rtol=0,
            atol=1e5 * EPS * max(np.max(np.abs(dy)), 1e-300),
        )
        if order <= 5 and np.allclose(np.diff(t), 0.125):
            # scipy fits in index units (|x| up to window // 2), which loses digits at high order
            np.testing.assert_allclose(savgol_uniform(y, window, order), y, rtol=0, atol=1e3 * EPS * scale)


def test_time_aware_matches_per_window_lstsq_on_irregular_times(rng):
    n, window, order = 200, 15, 3
    t = np.cumsum(rng.exponential(0.1, n)) + 1e4
    y = rng.normal(size=(n, 2))
    ours = savgol_time(t, y, window, order)
    h = window // 2
    ref = np.empty_like(y)
    for i in range(n):  # the literal definition, one window at a time
        s = min(max(i - h, 0), n - window)
        x = t[s : s + window] - t[i]
        ref[i] = np.polyfit(x, y[s : s + window], order)[-1]
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-11)


def test_scalar_series_shape_and_gap_segments(rng):
    t = np.concatenate([np.arange(100) * 0.1, 50.0 + np.arange(60) * 0.1])
    y = np.where(t < 20, 0.0, 1.0) + 0.0 * t  # a step across the gap
    out = savgol_time(t, y, 11, 2, max_gap=1.0)
    assert out.shape == y.shape
    np.testing.assert_allclose(out[:100], 0.0, atol=1e-14)  # the step does not leak across the gap
    np.testing.assert_allclose(out[100:], 1.0, atol=1e-13)
    with pytest.raises(InputError, match=r"segment 1 \(rows 100\.\.159.*60 samples"):
        savgol_time(t, y, 61, 2, max_gap=1.0)
