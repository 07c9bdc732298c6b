"""Truth motion of the astronomical checking mode (ACAC): a constant-rate inertial scan ([SB] Sec. 5).

The spacecraft turns at a constant rate ω0 (≈ 0.015 °/s) about a body axis (the pitch axis b2 by
default) from an inertial start attitude ``q_BI0``; the attitude-control system leaves a residual
motion δ(t) of a few arcsec on top of it, so that the estimators face real motion inside each
telescope window and each tracker smoothing window::

    q_RI(t) = compose(quat_from_rotvec(ω0 t e_axis), q_BI0)      (programmed, "reference" frame R)
    q_BI(t) = compose(quat_from_rotvec(δ(t)), q_RI(t))

The residual δ(t) [rad, components in R ≈ B] is a sum of sinusoids,
``δ_j(t) = Σ_k A_k sin(2π f_k t + φ_k)`` over the terms k acting on axis j: deterministic terms from
the scenario (amplitude, period, phase, axis) plus *coloured noise* realised as many random-phase
sinusoids whose amplitudes follow a chosen power spectral density (:func:`coloured_noise_terms`).
Everything is analytic in t, so the attitude and its **exact** rate exist at any time (the TDI
registration solves for the crossing time by root finding and needs both there).

Rate: with ``C_BR = C(δ)`` and ``C_RI`` turning at ``ω0 e_axis`` (R components),

    omega_BI_B = J_r(δ) δ̇ + C(δ) ω0 e_axis,
    J_r(φ) = I − (1 − cos θ)/θ² [φ×] + (θ − sin θ)/θ³ [φ×]²,     θ = |φ|,

where ``J_r`` maps the rate of the rotation vector to the angular velocity of the turned frame
(the right Jacobian of SO(3) for the passive convention of ``docs/conventions.md``); tested against
finite differences of ``q_BI`` (< 1e-9 rad/s).

Notes
-----
The noise realisation is a sum of ``n`` sinusoids per axis with log-spaced frequencies (jittered
inside their bins) and uniformly random phases; its amplitudes are scaled so that the band rms
``sqrt(Σ A_k²/2)`` equals the configured σ exactly. A finite sum of sinusoids is not a Gaussian
process, but over a 1000 s scan with dozens of terms per axis its sample statistics are close to
one, and it is smooth, seeded and exactly differentiable, which a sampled Gauss-Markov sequence
would not be.
"""

from dataclasses import dataclass

import numpy as np

from .._checks import as_float64
from ..attitude import compose, dcm_from_quat, quat_from_rotvec
from ..errors import InputError

__all__ = ["ResidualTerms", "ScanMotion", "coloured_noise_terms", "sinusoid_terms"]

_TWO_PI = 2.0 * np.pi


@dataclass(frozen=True, eq=False)
class ResidualTerms:
    """Sinusoidal terms of the residual motion, ``δ_axis(t) += amplitude sin(2π freq t + phase)``.

    Attributes
    ----------
    amplitude : ndarray, shape (K,)
        Amplitudes [rad].
    freq_hz : ndarray, shape (K,)
        Frequencies [Hz] (≥ 0; 0 gives a constant offset ``amplitude sin(phase)``).
    phase : ndarray, shape (K,)
        Phases [rad].
    axis : ndarray of int, shape (K,)
        Body axis index 0, 1, 2 of each term.
    """

    amplitude: np.ndarray
    freq_hz: np.ndarray
    phase: np.ndarray
    axis: np.ndarray

    def __post_init__(self):
        a = np.atleast_1d(as_float64(self.amplitude, "amplitude"))
        f = np.atleast_1d(as_float64(self.freq_hz, "freq_hz"))
        p = np.atleast_1d(as_float64(self.phase, "phase"))
        ax = np.atleast_1d(np.asarray(self.axis))
        if not (a.ndim == 1 and a.shape == f.shape == p.shape == ax.shape):
            raise InputError(
                f"ResidualTerms: expected amplitude, freq_hz, phase, axis of one shape (K,), got "
                f"{a.shape}, {f.shape}, {p.shape}, {ax.shape}"
            )
        if ax.size and (not np.issubdtype(ax.dtype, np.integer) or ax.min() < 0 or ax.max() > 2):
            raise InputError(f"ResidualTerms: axis must be integers 0, 1 or 2, got {ax.tolist()}")
        for name, x in (("amplitude", a), ("freq_hz", f), ("phase", p)):
            if not np.all(np.isfinite(x)):
                raise InputError(f"ResidualTerms: {name} must be finite")
        if np.any(f < 0.0):
            raise InputError("ResidualTerms: freq_hz must be >= 0")
        object.__setattr__(self, "amplitude", a)
        object.__setattr__(self, "freq_hz", f)
        object.__setattr__(self, "phase", p)
        object.__setattr__(self, "axis", ax.astype(np.intp))

    @classmethod
    def empty(cls):
        """No residual motion."""
        z = np.zeros(0)
        return cls(z, z, z, np.zeros(0, dtype=np.intp))

    def __len__(self):
        return self.amplitude.size

    def __add__(self, other):
        if not isinstance(other, ResidualTerms):
            return NotImplemented
        return ResidualTerms(
            np.concatenate([self.amplitude, other.amplitude]),
            np.concatenate([self.freq_hz, other.freq_hz]),
            np.concatenate([self.phase, other.phase]),
            np.concatenate([self.axis, other.axis]),
        )

    def rms_per_axis(self):
        """Band rms ``sqrt(Σ A²/2)`` of the oscillating terms on each axis [rad], shape (3,)."""
        osc = self.freq_hz > 0.0
        return np.sqrt(np.bincount(self.axis[osc], weights=0.5 * self.amplitude[osc] ** 2, minlength=3))


def sinusoid_terms(amplitude_rad, period_s, phase_rad, axis):
    """Deterministic residual terms from amplitude [rad], period [s] (> 0), phase [rad], axis (0-2)."""
    period = np.atleast_1d(as_float64(period_s, "period_s"))
    if np.any(~(period > 0.0)):
        raise InputError(f"sinusoid_terms: period_s must be > 0, got {period.tolist()}")
    return ResidualTerms(amplitude_rad, 1.0 / period, phase_rad, np.atleast_1d(np.asarray(axis)))


def coloured_noise_terms(rng, sigma_rad, *, corner_hz, f_min_hz, f_max_hz, n_per_axis, exponent=2.0):
    """Coloured noise as random-phase sinusoids following a low-pass power spectral density.

    The one-sided PSD is ``S(f) ∝ 1 / (1 + (f / corner_hz)**exponent)`` (exponent 2: a first-order
    Gauss-Markov process, the usual model of attitude-control jitter). For each axis the band
    ``[f_min_hz, f_max_hz]`` is split into ``n_per_axis`` log-spaced bins; each bin gets one term at
    a log-uniform random frequency inside it, amplitude ``sqrt(2 S(f_k) Δf_k)`` and a uniform random
    phase; the amplitudes are then scaled so that the band rms is exactly ``sigma_rad``.

    Parameters
    ----------
    rng : numpy.random.Generator
        Seeded generator (the only source of randomness).
    sigma_rad : float or array_like, shape (3,)
        Band rms per axis [rad] (one value: the same on all axes); 0 gives no terms on that axis.
    corner_hz, f_min_hz, f_max_hz : float
        Corner frequency and band edges [Hz], ``0 < f_min_hz < f_max_hz``.
    n_per_axis : int
        Number of sinusoids per axis (≥ 1).
    exponent : float
        Roll-off exponent of the PSD above the corner.

    Returns
    -------
    ResidualTerms
    """
    sigma = np.broadcast_to(as_float64(sigma_rad, "sigma_rad"), (3,))
    if np.any(~(sigma >= 0.0)):
        raise InputError(f"coloured_noise_terms: sigma must be >= 0, got {sigma.tolist()}")
    if not 0.0 < f_min_hz < f_max_hz:
        raise InputError(f"coloured_noise_terms: need 0 < f_min_hz < f_max_hz, got {f_min_hz}, {f_max_hz}")
    if not corner_hz > 0.0:
        raise InputError(f"coloured_noise_terms: corner_hz must be > 0, got {corner_hz}")
    n = int(n_per_axis)
    if n < 1:
        raise InputError(f"coloured_noise_terms: n_per_axis must be >= 1, got {n_per_axis}")
    edges = np.geomspace(f_min_hz, f_max_hz, n + 1)
    amp, freq, phase, axis = [], [], [], []
    for j in range(3):
        # draw for every axis (even a silent one) so that changing one σ leaves the others' draws alone
        u = rng.uniform(size=n)
        ph = rng.uniform(0.0, _TWO_PI, size=n)
        if sigma[j] == 0.0:
            continue
        f = edges[:-1] * (edges[1:] / edges[:-1]) ** u
        psd = 1.0 / (1.0 + (f / corner_hz) ** exponent)
        a = np.sqrt(2.0 * psd * np.diff(edges))
        a *= sigma[j] / np.sqrt(0.5 * np.sum(a * a))
        amp.append(a)
        freq.append(f)
        phase.append(ph)
        axis.append(np.full(n, j, dtype=np.intp))
    if not amp:
        return ResidualTerms.empty()
    return ResidualTerms(
        np.concatenate(amp), np.concatenate(freq), np.concatenate(phase), np.concatenate(axis)
    )


def _right_jacobian_apply(phi, phi_dot):
    """``J_r(φ) φ̇`` for rotation vectors ``phi`` (..., 3), with series near θ = 0."""
    theta2 = np.sum(phi * phi, axis=-1)
    theta = np.sqrt(theta2)
    small = theta < 1e-3
    ts = np.where(small, 1.0, theta)
    c1 = np.where(small, 0.5 - theta2 / 24.0 + theta2**2 / 720.0, (1.0 - np.cos(ts)) / ts**2)
    c2 = np.where(small, 1.0 / 6.0 - theta2 / 120.0 + theta2**2 / 5040.0, (ts - np.sin(ts)) / ts**3)
    x1 = np.cross(phi, phi_dot)
    x2 = np.cross(phi, x1)
    return phi_dot - c1[..., None] * x1 + c2[..., None] * x2


@dataclass(frozen=True, eq=False)
class ScanMotion:
    """The ACAC truth attitude: constant-rate scan plus analytic residual motion.

    Parameters
    ----------
    q_BI0 : array_like, shape (4,)
        Programmed attitude at t = 0 (scalar first, passive).
    rate : float
        Scan rate ω0 [rad/s] about body axis ``axis`` (signed).
    axis : int
        Body axis of the scan, 0, 1 or 2 (default 1: the pitch axis b2).
    residual : ResidualTerms, optional
        Residual attitude-control motion (default none).

    Notes
    -----
    ``q_BI`` and ``omega_BI_B`` take times ``t_s`` of any shape (...) [s after the scenario epoch]
    and return ``(..., 4)`` and ``(..., 3)``; no Python loop over samples.
    """

    q_BI0: np.ndarray
    rate: float
    axis: int = 1
    residual: ResidualTerms | None = None

    def __post_init__(self):
        q = as_float64(self.q_BI0, "q_BI0", (4,))
        if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(np.linalg.norm(q) - 1.0) > 1e-9:
            raise InputError(f"ScanMotion: q_BI0 must be a finite unit quaternion of shape (4,), got {q}")
        object.__setattr__(self, "q_BI0", q / np.linalg.norm(q))
        if not np.isfinite(float(self.rate)):
            raise InputError(f"ScanMotion: rate must be finite, got {self.rate}")
        object.__setattr__(self, "rate", float(self.rate))
        if self.axis not in (0, 1, 2):
            raise InputError(f"ScanMotion: axis must be 0, 1 or 2, got {self.axis!r}")
        res = ResidualTerms.empty() if self.residual is None else self.residual
        object.__setattr__(self, "residual", res)
        amat = np.zeros((len(res), 3))
        amat[np.arange(len(res)), res.axis] = res.amplitude
        object.__setattr__(self, "_amat", amat)
        e = np.zeros(3)
        e[self.axis] = 1.0
        object.__setattr__(self, "_e_axis", e)

    # -- pieces ------------------------------------------------------------------------------------
    def _times(self, t_s):
        t = as_float64(t_s, "t_s")
        if not np.all(np.isfinite(t)):
            raise InputError("ScanMotion: t_s must be finite")
        return t

    def delta(self, t_s):
        """Residual rotation vector δ(t) [rad], shape (..., 3) (B ≈ R components)."""
        t = self._times(t_s)
        arg = _TWO_PI * t[..., None] * self.residual.freq_hz + self.residual.phase
        return np.sin(arg) @ self._amat

    def delta_rate(self, t_s):
        """dδ/dt [rad/s], shape (..., 3)."""
        t = self._times(t_s)
        w = _TWO_PI * self.residual.freq_hz
        arg = w * t[..., None] + self.residual.phase
        return (w * np.cos(arg)) @ self._amat

    def q_RI(self, t_s):
        """Programmed attitude (scan without residual motion), shape (..., 4)."""
        t = self._times(t_s)
        phi = (self.rate * t)[..., None] * self._e_axis
        return compose(quat_from_rotvec(phi), self.q_BI0)

    # -- the truth -----------------------------------------------------------------------------------
    def q_BI(self, t_s):
        """True attitude q_BI(t), shape (..., 4), sign-continuous (q0 > 0 relative to the scan)."""
        t = self._times(t_s)
        return compose(quat_from_rotvec(self.delta(t)), self.q_RI(t))

    def omega_BI_B(self, t_s):
        """Exact angular velocity of B relative to I, B components [rad/s], shape (..., 3)."""
        t = self._times(t_s)
        d = self.delta(t)
        d_dot = self.delta_rate(t)
        C_BR = dcm_from_quat(quat_from_rotvec(d))
        programmed = C_BR @ (self.rate * self._e_axis)
        return _right_jacobian_apply(d, d_dot) + programmed

    def residual_rms(self):
        """Band rms of the residual motion per axis [rad], shape (3,)."""
        return self.residual.rms_per_axis()
