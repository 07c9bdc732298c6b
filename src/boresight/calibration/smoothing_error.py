"""Smoothing error of the cluster attitude: the residual attitude motion the smoother does not follow.

The spacecraft's attitude control leaves a residual motion δ(t) on the commanded scan. The cluster
smoother (a cubic Savitzky-Golay filter over ``window`` samples, [SB] Sec. 3) follows the slow part
of it and averages out the fast part, so the smoothed attitude at a query time t is off the true one
by the motion the filter does not pass, *even with noise-free trackers*:

    e(t) = Σ_j h_j(t) δ(t_j) − δ(t)                                                              (M1)

with ``h_j(t)`` the smoother's weights (:func:`.attitude_errors.savgol_hat_rows`). A longer window
averages the trackers' noise better (and gives the drift a better rate) but follows less of the
motion: over 50 s at 8 Hz a cubic passes periods ≳ 100 s, and the motion between 10 and 100 s
enters every transit's position and, through its rate, every drift measurement.

Model
-----
Each axis of δ is taken as an independent stationary process with the one-sided power spectral
density of the attitude-control specification (:class:`MotionSpectrum`: band rms σ, a low-pass shape
``S(f) ∝ 1 / (1 + (f / f_c)^n)`` on ``[f_min, f_max]``). Axes are not distinguished (the same PSD on
each), so the model needs no frame. On a frequency grid of spacing Δf the process is

    δ_c(t) = Σ_m a_mc cos(2π f_m t) + b_mc sin(2π f_m t),   a, b ~ N(0, S(f_m) Δf)            (M2)

and a measurement row ``r = Σ_q F_q · e(t_q)`` (positions: one query, the transit; drifts: the
start and end of the accumulation) is ``Σ_mc a_mc Re B_rc(f_m) + b_mc Im B_rc(f_m)`` with

    B_r(f) = Σ_q F_q ĥ(t_q; f),    ĥ(t; f) = Σ_j h_j(t) e^{2πi f t_j} − e^{2πi f t}            (M3)

The grid's spacing Δf = 1 / (2 span) makes the represented covariance periodic with twice the data
span, so two rows at any lag within the data are correlated as the process says (its lag-``τ``
correlation is aliased only onto lags ≥ span, where the smoothing error's band-pass correlation has
long vanished). The factors ``[√Φ Re B, √Φ Im B]`` (n × 6 n_f) are compressed to the rank the rows
support (an eigen-decomposition of the smaller Gram matrix), so that the term joins the low-rank
factors of the measurement covariance.

What it is not: a fit to the telescope residuals. The spectrum is declared, as the head's slow
errors are; without it the term is zero and the direct solve's fit χ² (reported with its Birge
ratio) shows what is missing.
"""

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["MotionSpectrum", "smoothing_error_factors", "smoothing_transfer"]

_FREQ_CHUNK = 64  # grid frequencies per block: bounds the (touched samples × chunk) phase matrix
_RANK_TOL = 1e-12  # eigenvalues below this fraction of the largest are dropped (round-off level)


@dataclass(frozen=True)
class MotionSpectrum:
    """Declared residual attitude motion: per-axis band rms and a low-pass PSD shape.

    ``S(f) ∝ 1 / (1 + (f / corner_hz)**exponent)`` on ``[f_min_hz, f_max_hz]``, scaled so that its
    integral over the band is ``sigma_rad²`` (the rms of each axis).
    """

    sigma_rad: float
    corner_hz: float
    exponent: float
    f_min_hz: float
    f_max_hz: float

    def __post_init__(self):
        vals = (self.sigma_rad, self.corner_hz, self.exponent, self.f_min_hz, self.f_max_hz)
        if not all(np.isfinite(v) for v in vals):
            raise InputError(f"MotionSpectrum: every value must be finite, got {vals}")
        if self.sigma_rad < 0.0:
            raise InputError(f"MotionSpectrum: sigma must be >= 0, got {self.sigma_rad}")
        if not 0.0 < self.f_min_hz < self.f_max_hz:
            raise InputError(
                f"MotionSpectrum: need 0 < f_min < f_max, got {self.f_min_hz}, {self.f_max_hz} Hz"
            )
        if not (self.corner_hz > 0.0 and self.exponent >= 0.0):
            raise InputError(
                f"MotionSpectrum: need corner > 0 and exponent >= 0, got {self.corner_hz}, {self.exponent}"
            )

    def grid(self, span_s, f_nyquist=np.inf):
        """Grid frequencies f_m [Hz] and their variances ``Φ_m = S(f_m) Δf`` [rad²] of Eq. (M2).

        Spacing ``1 / (2 span_s)`` (midpoints), band clipped at ``f_nyquist``; ``Σ Φ_m`` is the band
        variance on the clipped band (the shape's own share of ``sigma²``).
        """
        span = float(span_s)
        if not span > 0.0:
            raise InputError(f"MotionSpectrum.grid: span must be > 0 s, got {span_s}")
        df = 0.5 / span
        hi = min(self.f_max_hz, float(f_nyquist))
        n = max(int(np.ceil((self.f_max_hz - self.f_min_hz) / df)), 1)
        f_all = self.f_min_hz + (np.arange(n) + 0.5) * (self.f_max_hz - self.f_min_hz) / n
        shape = 1.0 / (1.0 + (f_all / self.corner_hz) ** self.exponent)
        phi_all = shape * (self.sigma_rad**2 / np.sum(shape))
        keep = f_all <= hi
        return f_all[keep], phi_all[keep]


def _keep(lam):
    return lam > _RANK_TOL * max(lam[-1], 0.0)


def smoothing_transfer(t_samples, H, t_query, spectrum):
    """``√Φ_m ĥ(t_k; f_m)`` of Eq. (M3) (K × n_f, complex): the smoother's error response at the
    query times ``t_query`` (K,), ``H`` (csr, K × N) its weights there on the raw samples ``t_samples``.

    The grid is the spectrum's over the samples' span (:meth:`MotionSpectrum.grid`), so every query
    set of one cluster model shares it; no columns (K × 0) when there is nothing to propagate.
    """
    t = np.asarray(t_samples, dtype=np.float64)
    t0 = t[0]
    f_nyq = 0.5 / float(np.median(np.diff(t))) if t.size > 1 else np.inf
    freqs, phi = spectrum.grid(t[-1] - t0, f_nyq)
    K = H.shape[0]
    if freqs.size == 0 or spectrum.sigma_rad == 0.0:
        return np.zeros((K, 0), dtype=np.complex128)
    touched = np.unique(H.indices)
    Ht = H[:, touched]
    ts, tq = t[touched] - t0, np.asarray(t_query, dtype=np.float64) - t0
    out = np.empty((K, freqs.size), dtype=np.complex128)
    for a in range(0, freqs.size, _FREQ_CHUNK):
        w = 2.0 * np.pi * freqs[a : a + _FREQ_CHUNK]
        h_hat = Ht @ np.exp(1j * np.outer(ts, w)) - np.exp(1j * np.outer(tq, w))
        out[:, a : a + _FREQ_CHUNK] = h_hat * np.sqrt(phi[a : a + _FREQ_CHUNK])
    return out


def smoothing_error_factors(terms):
    """Factors L (n × r) of the smoothing error of n measurement rows, ``Cov = L Lᵀ`` (Eq. (M1)-(M3)).

    Parameters
    ----------
    terms : sequence of (T, F)
        Each row ``r`` is ``Σ_terms F[r] · e(t_r)``: ``T`` (n × n_f) the rows' transfer of
        :func:`smoothing_transfer` (one grid for all terms), ``F`` (n, 3) the rows' sensitivity to
        the attitude error (A axes).

    Returns
    -------
    ndarray, shape (n, r)
        ``r ≤ min(n, 6 n_f)``; memory O(n r + n_f²) beyond the transfers (rows are taken in blocks
        when n > 6 n_f).
    """
    n, n_f = terms[0][0].shape
    if n_f == 0:
        return np.zeros((n, 0))

    def columns(rows):
        """``[Re B, Im B]`` of Eq. (M3) for the rows ``rows`` (slice), ``B_r = Σ F_r T_r``."""
        B = sum(np.asarray(F)[rows, :, None] * T[rows, None, :] for T, F in terms)
        m = B.shape[0]
        return np.hstack([B.real.reshape(m, -1), B.imag.reshape(m, -1)])

    n_cols = 6 * n_f
    if n <= n_cols:  # few rows: the row Gram
        X = columns(slice(0, n))
        lam, U = np.linalg.eigh(X @ X.T)
        keep = _keep(lam)
        return U[:, keep] * np.sqrt(lam[keep])
    # many rows: the column Gram over blocks of rows, then the rows projected on its eigenvectors
    step = max(1, int(2e7 // n_cols))
    blocks = [slice(a, min(a + step, n)) for a in range(0, n, step)]
    G = np.zeros((n_cols, n_cols))
    for rows in blocks:
        X = columns(rows)
        G += X.T @ X
    lam, V = np.linalg.eigh(G)
    V = V[:, _keep(lam)]
    return np.vstack([columns(rows) @ V for rows in blocks])
