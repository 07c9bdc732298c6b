"""Polynomial least squares, [SB] Eq. (1): agreement with the literal normal equations, stability."""

import numpy as np
import pytest

from boresight.errors import InputError
from boresight.smoothing import polyfit, polyfit_normal_equations

EPS = np.finfo(float).eps


def test_agrees_with_normal_equations_where_well_conditioned(rng):
    x = np.linspace(-1.0, 1.0, 40)
    y = rng.normal(size=(40, 3))
    for degree in range(4):
        fit = polyfit(x, y, degree)
        a = polyfit_normal_equations(x, y, degree)
        np.testing.assert_allclose(fit.power_coefficients(), a, rtol=0, atol=1e3 * EPS)
        np.testing.assert_allclose(fit(x), np.polynomial.polynomial.polyval(x, a).T, rtol=0, atol=1e3 * EPS)


def test_minimises_the_residual_of_eq_1(rng):
    x = np.sort(rng.uniform(0.0, 5.0, 30))
    y = np.sin(x)
    fit = polyfit(x, y, 3)
    res = np.sum((fit(x) - y) ** 2)
    for _ in range(20):  # any perturbation of the coefficients increases the sum of squares
        pert = fit.coef + 1e-6 * rng.normal(size=4)
        u = (x - fit.center) / fit.scale
        assert np.sum((np.polynomial.polynomial.polyval(u, pert) - y) ** 2) > res


def test_stable_for_large_abscissae_where_normal_equations_fail():
    # Time tags near 1e6 s: [SB] Eq. (1) as written has cond(C) ~ 1e36 for m = 3.
    offsets = np.linspace(0.0, 10.0, 50)
    x = 1e6 + offsets
    p_true = np.array([0.3, -1.2, 0.05, 2e-3])  # in powers of (x - 1e6)
    y = np.polynomial.polynomial.polyval(x - 1e6, p_true)
    fit = polyfit(x, y, 3)
    err_ours = np.max(np.abs(fit(x) - y))
    assert err_ours < 1e3 * EPS * np.max(np.abs(y))
    d_true = np.polynomial.polynomial.polyval(x - 1e6, np.polynomial.polynomial.polyder(p_true))
    np.testing.assert_allclose(fit(x, deriv=1), d_true, rtol=0, atol=1e-9 * np.max(np.abs(d_true)))
    with np.errstate(all="ignore"):
        try:
            a = polyfit_normal_equations(x, y, 3)
            err_normal = np.max(np.abs(np.polynomial.polynomial.polyval(x, a) - y))
        except np.linalg.LinAlgError:
            err_normal = np.inf
    assert err_normal > 1e6 * err_ours


def test_weights_and_derivatives(rng):
    x = np.linspace(0.0, 2.0, 25)
    y = 1.0 + 2.0 * x - x**2 + 0.5 * x**3
    w = rng.uniform(0.5, 2.0, 25)
    fit = polyfit(x, y, 3, w=w)
    np.testing.assert_allclose(fit(x), y, atol=1e2 * EPS * 5)
    np.testing.assert_allclose(fit(x, 1), 2.0 - 2 * x + 1.5 * x**2, atol=1e3 * EPS * 5)
    np.testing.assert_allclose(fit(x, 2), -2 + 3.0 * x, atol=1e4 * EPS * 5)
    np.testing.assert_allclose(fit(x, 4), 0.0, atol=0)
    # weighted fit equals the unweighted fit of the sqrt(w)-scaled problem
    noisy = y + rng.normal(size=25)
    fw = polyfit(x, noisy, 2, w=w)
    V = np.vander(x, 3, increasing=True)
    a = np.linalg.lstsq(V * np.sqrt(w)[:, None], noisy * np.sqrt(w), rcond=None)[0]
    np.testing.assert_allclose(fw.power_coefficients(), a, atol=1e3 * EPS * 10)


def test_bad_input_named():
    x = np.linspace(0, 1, 5)
    with pytest.raises(InputError, match=r"w\[2\] = -1"):
        polyfit(x, x, 1, w=[1, 1, -1, 1, 1])
    with pytest.raises(InputError, match="at least 4 samples, got 3"):
        polyfit(x[:3], x[:3], 3)
    with pytest.raises(InputError, match="rank"):
        polyfit(x, x, 2, w=[1, 0, 0, 0, 1])
    with pytest.raises(InputError, match="row 1"):
        polyfit(x, [0, np.nan, 0, 0, 0], 1)
