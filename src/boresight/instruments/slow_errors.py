"""Slow errors of a star-tracker head: Gauss-Markov and orbit-periodic rotations in T ([SB] Sec. 6).

A head's optional ``slow_error`` (:class:`~boresight.instruments.star_tracker.StarTrackerHead`) is a
rotation vector ``δs(t_true)`` in its frame T = {a_p, b_p, c_p}, applied before the white noise by
:func:`~boresight.instruments.star_tracker.simulate_head`: a first-order Gauss-Markov process
(:class:`GaussMarkovError`, thermo-elastic drift, drawn by :func:`gauss_markov_series`) or a
deterministic orbit-periodic one (:class:`PeriodicError`).
"""

import math
from dataclasses import dataclass

import numpy as np

from .._checks import as_float64
from ..constants import ARCSEC, DEG
from ..errors import InputError

__all__ = [
    "GaussMarkovError",
    "PeriodicError",
    "gauss_markov_series",
]


def _triple(value, name):
    """A non-negative finite 3-tuple of floats from a scalar or a 3-sequence."""
    arr = np.broadcast_to(as_float64(value, name), (3,)) if np.ndim(value) == 0 else as_float64(value, name)
    if arr.shape != (3,):
        raise InputError(
            f"expected {name} as a scalar or 3 values (a_p, b_p, c_p axes), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise InputError(f"{name} must be finite and >= 0, got {arr.tolist()}")
    return tuple(float(x) for x in arr)


def gauss_markov_series(n, dt, sigma, tau, rng):
    """Stationary first-order Gauss-Markov samples, ``x_k = φ x_{k−1} + σ √(1−φ²) w_k``, ``φ = e^{−dt/τ}``.

    Parameters
    ----------
    n : int
        Number of samples.
    dt : float
        Constant sample spacing [s], > 0.
    sigma : array_like, shape (m,)
        Stationary standard deviation of each of m independent components (any unit; returned in it).
    tau : float
        Correlation time [s], > 0.
    rng : numpy.random.Generator
        Source of the draws (``n x m`` standard normals, in row order).

    Returns
    -------
    ndarray, shape (n, m)
        ``x_0 ~ N(0, σ²)`` (stationary start), ``cov(x_k, x_{k+j}) = σ² φ^j`` exactly.
    """
    from scipy.signal import lfilter

    sigma = np.atleast_1d(as_float64(sigma, "sigma"))
    if not (dt > 0 and math.isfinite(dt)) or not (tau > 0 and math.isfinite(tau)):
        raise InputError(f"gauss_markov_series: dt and tau must be finite and > 0, got dt={dt}, tau={tau}")
    w = rng.standard_normal((int(n), sigma.size))
    if n == 0:
        return w
    phi = math.exp(-dt / tau)
    gain = math.sqrt(-math.expm1(-2.0 * dt / tau))  # √(1 − φ²), accurate for dt ≪ τ
    x = np.empty_like(w)
    x[0] = w[0]
    if n > 1:
        x[1:], _ = lfilter([gain], [1.0, -phi], w[1:], axis=0, zi=phi * w[:1])
    return x * sigma


@dataclass(frozen=True)
class GaussMarkovError:
    """Slow error of a head: first-order Gauss-Markov rotation in T axes (thermo-elastic drift model).

    Parameters
    ----------
    sigma_arcsec : float or 3 floats
        Stationary 1σ about (a_p, b_p, c_p) ["] (a scalar applies to all three).
    tau_s : float
        Correlation time [s] (e.g. a few hundred seconds for thermal effects).
    """

    sigma_arcsec: tuple = (1.0, 1.0, 1.0)
    tau_s: float = 600.0

    def __post_init__(self):
        object.__setattr__(self, "sigma_arcsec", _triple(self.sigma_arcsec, "sigma_arcsec"))
        tau = float(self.tau_s)
        if not (tau > 0 and math.isfinite(tau)):
            raise InputError(f"GaussMarkovError: tau_s must be finite and > 0, got {self.tau_s}")
        object.__setattr__(self, "tau_s", tau)

    def sample(self, t_s, dt, rng):
        """Error rotation vectors [rad] in T, shape (n, 3), at ``n`` times spaced by ``dt`` [s]."""
        n = np.shape(t_s)[0]
        return gauss_markov_series(n, dt, np.array(self.sigma_arcsec) * ARCSEC, self.tau_s, rng)


@dataclass(frozen=True)
class PeriodicError:
    """Slow error of a head: orbit-periodic rotation in T axes, ``δs_i(t) = A_i sin(2π t / P + φ_i)``.

    ``t`` is the true measurement time in seconds since the orbit epoch (models the thermal cycle of
    one orbit, or a field-of-view error swept once per orbit).

    Parameters
    ----------
    amplitude_arcsec : float or 3 floats
        Amplitudes about (a_p, b_p, c_p) ["].
    period_s : float
        Period [s] (e.g. ``orbit.period_s``).
    phase_deg : float or 3 floats
        Phases [deg].
    """

    amplitude_arcsec: tuple = (1.0, 1.0, 1.0)
    period_s: float = 5640.0
    phase_deg: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "amplitude_arcsec", _triple(self.amplitude_arcsec, "amplitude_arcsec"))
        p = np.broadcast_to(as_float64(self.phase_deg, "phase_deg"), (3,))
        if not np.all(np.isfinite(p)):
            raise InputError(f"PeriodicError: phase_deg must be finite, got {self.phase_deg}")
        object.__setattr__(self, "phase_deg", tuple(float(x) for x in p))
        period = float(self.period_s)
        if not (period > 0 and math.isfinite(period)):
            raise InputError(f"PeriodicError: period_s must be finite and > 0, got {self.period_s}")
        object.__setattr__(self, "period_s", period)

    def sample(self, t_s, dt=None, rng=None):
        """Error rotation vectors [rad] in T, shape (n, 3), at true times ``t_s`` [s] (no draws)."""
        t = as_float64(t_s, "t_s")[..., None]
        arg = 2.0 * math.pi * t / self.period_s + np.array(self.phase_deg) * DEG
        return np.array(self.amplitude_arcsec) * ARCSEC * np.sin(arg)
