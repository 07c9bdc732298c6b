"""Savitzky-Golay moving-window smoothing, [SB] Sec. 3 (uniform and time-aware).

[SB] Sec. 3: the samples are approximated in a moving window of ``n*`` (odd) samples by a
least-squares polynomial of small degree ``m`` (e.g. 3); each output is the value of the window's
polynomial at the window centre, except in the first and last frames, whose outputs are the
boundary windows' polynomials evaluated at the first and last half-window of samples. Vector
series are smoothed component by component.

* :func:`savgol_uniform` — uniformly sampled series; a thin wrapper of
  ``scipy.signal.savgol_filter(mode="interp")``, which implements exactly that edge rule.
* :func:`savgol_time` — arbitrary (irregular) sample times (docs/reliability.md §10): for every sample the
  local polynomial over the ``n*`` samples around it is evaluated at that sample's own time.
  On uniform times it equals :func:`savgol_uniform` to rounding.

Both are exact (to rounding) on polynomials of degree ≤ m, edges included (docs/reliability.md §20), and
check their arguments: see :func:`check_savgol_args`.
"""

import math

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from .._checks import as_float64, check_finite
from ..errors import InputError
from .segments import check_times, segment_slices

__all__ = ["check_savgol_args", "savgol_time", "savgol_uniform"]

_CHUNK_WINDOWS = 1024
"""Windows processed per block in :func:`savgol_time` (keeps the temporaries in cache)."""

_MAX_RECURRENCE_ORDER = 6
"""Above this order :func:`savgol_time` uses batched Householder QR (``numpy.linalg.qr``), slower
but free of the recurrence's loss of orthogonality near interpolation (order close to window)."""


def _is_int(v):
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def check_savgol_args(n, window, order, deriv=0, what="the series"):
    """Validate Savitzky-Golay arguments (docs/reliability.md §20); every message carries the values.

    Parameters
    ----------
    n : int
        Number of samples the window must fit in.
    window : int
        Window length ``n*`` in samples: odd, ``order < window <= n``.
    order : int
        Polynomial degree ``m >= 0``.
    deriv : int
        Derivative order ``>= 0`` (orders above ``m`` give zeros).
    what : str
        What ``n`` counts, for the message (e.g. "segment 2 (t = 10.0 .. 12.5 s)").

    Raises
    ------
    InputError

    Examples
    --------
    >>> from boresight.smoothing import check_savgol_args
    >>> check_savgol_args(100, 7, 2)  # None: the arguments are usable
    >>> check_savgol_args(5, 7, 2)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
        ...
    boresight.errors.InputError: Savitzky-Golay window = 7 samples exceeds the length of the series, ...
    """
    for name, v in (("window", window), ("order", order), ("deriv", deriv)):
        if not _is_int(v):
            raise InputError(f"Savitzky-Golay {name} must be an integer, got {name} = {v!r}")
    if window < 1 or window % 2 == 0:
        hint = f"; use window = {window + 1} or {window - 1}" if window > 1 else ""
        raise InputError(
            f"Savitzky-Golay window must be a positive odd number of samples, got window = {window}{hint}"
        )
    if order < 0:
        raise InputError(f"Savitzky-Golay order must be >= 0, got order = {order}")
    if order >= window:
        raise InputError(
            f"Savitzky-Golay order must be less than the window, got order = {order} >= window = {window};"
            " lengthen the window or lower the order"
        )
    if deriv < 0:
        raise InputError(f"Savitzky-Golay deriv must be >= 0, got deriv = {deriv}")
    if window > n:
        raise InputError(
            f"Savitzky-Golay window = {window} samples exceeds the length of {what}, which has {n} samples;"
            " use a shorter window or a longer series"
        )


def _series(y, n=None, t=None):
    y = as_float64(y, "y")
    if y.ndim not in (1, 2) or (n is not None and y.shape[0] != n):
        want = "(N,) or (N, k)" if n is None else f"({n},) or ({n}, k)"
        raise InputError(f"expected y of shape {want}, got {y.shape}")
    check_finite(y, "y", t=t, components=y.ndim - 1)
    return y


def savgol_uniform(y, window, order, *, deriv=0, delta=1.0):
    """Savitzky-Golay smoothing of a uniformly sampled series ([SB] Sec. 3).

    Parameters
    ----------
    y : array_like, shape (N,) or (N, k)
        Samples, time along axis 0; columns are smoothed independently.
    window : int
        Window length ``n*`` in samples (odd, ``order < window <= N``).
    order : int
        Polynomial degree m.
    deriv : int
        Derivative order; the result is in ``[y] / [delta]^deriv``.
    delta : float
        Sample spacing (e.g. [s]); only used when ``deriv > 0``.

    Returns
    -------
    ndarray, same shape as ``y``

    Notes
    -----
    Equivalent to ``scipy.signal.savgol_filter(y, window, order, deriv, delta, axis=0,
    mode="interp")``, which it calls: interior samples get the centre value of their own window's
    least-squares polynomial (a convolution), and the first and last ``window // 2`` samples the
    value of the first and last window's polynomial at their positions — the paper's edge rule.
    Irregularly sampled data must use :func:`savgol_time` instead (docs/reliability.md §10).

    scipy fits in index units (abscissae up to ``window // 2``), so at high orders (m ≳ 6) its
    polynomial exactness degrades (≈1e-8 relative for m = 6, n* = 25); :func:`savgol_time`
    scales to ``[-1, 1]`` and stays exact there.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.smoothing import savgol_uniform
    >>> y = np.arange(10.0) ** 2
    >>> savgol_uniform(y, 5, 2)[:4].round(6)  # a quadratic is reproduced
    array([0., 1., 4., 9.])
    >>> savgol_uniform(y, 5, 2, deriv=1, delta=0.5)[:3].round(6) + 0.0  # dy/dt, samples 0.5 s apart
    array([0., 4., 8.])
    """
    y = _series(y)
    check_savgol_args(y.shape[0], window, order, deriv)
    delta = float(delta)
    if not (np.isfinite(delta) and delta > 0.0):
        raise InputError(f"delta must be a positive sample spacing, got delta = {delta!r}")
    from scipy.signal import savgol_filter  # on first use: scipy.signal takes ~0.5 s to import

    return savgol_filter(y, int(window), int(order), deriv=int(deriv), delta=delta, axis=0, mode="interp")


def _stieltjes_block(tw, yv, al, be, nr, z, cen, inv, P, tmp):
    """Discrete orthogonal polynomials of a block of windows (Stieltjes / Lanczos recurrence).

    ``tw`` (C, n*) window times and ``yv`` (C, k, n*) window samples (views); fills the recurrence
    coefficients ``al``, ``be`` (C, p), squared norms ``nr`` (C, p), projections ``z`` (C, p, k)
    and the centring ``cen`` and ``inv`` = 1/scale (C,) of each window. ``P`` (p, C', n*) and
    ``tmp`` (C', n*), C' >= C, are work buffers.
    """
    n_win, m = tw.shape
    p = al.shape[1]
    P = P[:, :n_win]
    u, tmp = tmp[0, :n_win], tmp[1, :n_win]
    cen[:] = 0.5 * (tw[:, 0] + tw[:, -1])
    inv[:] = 2.0 / (tw[:, -1] - tw[:, 0]) if m > 1 else 1.0
    np.subtract(tw, cen[:, None], out=u)
    u *= inv[:, None]  # centred, scaled time u = (t - c) / s in [-1, 1]
    P[0] = 1.0
    nr[:, 0] = m
    if p > 1:
        al[:, 0] = u.sum(axis=1) / m
        np.subtract(u, al[:, :1], out=P[1])
    for j in range(1, p):
        pj = P[j]
        nr[:, j] = np.einsum("cn,cn->c", pj, pj)
        be[:, j] = nr[:, j] / nr[:, j - 1]
        if j + 1 < p:
            w = P[j + 1]
            np.multiply(u, pj, out=w)
            al[:, j] = np.einsum("cn,cn->c", w, pj) / nr[:, j]
            w -= np.multiply(pj, al[:, j, None], out=tmp)  # pi_{j+1} = (u - alpha_j) pi_j - beta_j pi_{j-1}
            w -= np.multiply(P[j - 1], be[:, j, None], out=tmp)
    z[:] = np.matmul(yv, P.transpose(1, 2, 0)).transpose(0, 2, 1)  # Qᵀ y (unnormalised columns)


def _evaluate(ut, al, be, nr, z, deriv):
    """Σ_j π_j^(deriv)(u) z_j / ‖π_j‖² at the targets: the LS polynomial's derivative in u."""
    p = al.shape[1]
    zeros = np.zeros_like(ut)
    prev = [zeros] * (deriv + 1)
    cur = [np.ones_like(ut)] + [zeros] * deriv
    out = z[:, 0] * (cur[deriv] / nr[:, 0])[:, None]
    for j in range(1, p):
        a, b = al[:, j - 1], be[:, j - 1]
        ua = ut - a
        new = [ua * cur[0] - b * prev[0]]
        new += [e * cur[e - 1] + ua * cur[e] - b * prev[e] for e in range(1, deriv + 1)]
        prev, cur = cur, new
        out = out + z[:, j] * (cur[deriv] / nr[:, j])[:, None]
    return out


def _savgol_time_segment_qr(t, y2, window, order, deriv):
    """High-order path: batched Householder QR of the local Vandermonde matrices in u."""
    n = t.size
    h = window // 2
    tw = sliding_window_view(t, window)
    cen = 0.5 * (tw[:, 0] + tw[:, -1])
    inv = 2.0 / (tw[:, -1] - tw[:, 0])
    u = (tw - cen[:, None]) * inv[:, None]
    V = u[..., None] ** np.arange(order + 1)  # (W, n*, p)
    Q, R = np.linalg.qr(V)
    coef = np.linalg.solve(
        R, Q.transpose(0, 2, 1) @ sliding_window_view(y2, window, axis=0).transpose(0, 2, 1)
    )
    wi = np.clip(np.arange(n) - h, 0, tw.shape[0] - 1)
    ut = (t - cen[wi]) * inv[wi]
    p = order + 1
    factor = np.array([math.perm(j, deriv) for j in range(p)], dtype=np.float64)
    c = coef[wi] * factor[None, :, None]  # d^deriv/du^deriv of Σ c_j u^j, shifted below
    out = np.zeros((n, y2.shape[1]))
    for j in range(p - 1, deriv - 1, -1):  # Horner in u
        out = out * ut[:, None] + c[:, j]
    return out * (inv[wi] ** deriv)[:, None]


def _savgol_time_segment(t, y2, window, order, deriv):
    if order > _MAX_RECURRENCE_ORDER:
        return _savgol_time_segment_qr(t, y2, window, order, deriv)
    n = t.size
    h = window // 2
    n_win = n - window + 1
    p = order + 1
    k = y2.shape[1]
    tw = sliding_window_view(t, window)
    yv = sliding_window_view(y2, window, axis=0)
    al = np.zeros((n_win, p))
    be = np.zeros((n_win, p))
    nr = np.empty((n_win, p))
    z = np.empty((n_win, p, k))
    cen = np.empty(n_win)
    inv = np.empty(n_win)
    chunk = min(n_win, _CHUNK_WINDOWS)
    P = np.empty((p, chunk, window))
    tmp = np.empty((2, chunk, window))
    for a in range(0, n_win, chunk):
        s = slice(a, min(n_win, a + chunk))
        _stieltjes_block(tw[s], yv[s], al[s], be[s], nr[s], z[s], cen[s], inv[s], P, tmp)
    # Each sample uses the window centred on it; the first/last h samples use the first/last
    # window ([SB] Sec. 3 edge rule).
    wi = np.clip(np.arange(n) - h, 0, n_win - 1)
    ut = (t - cen[wi]) * inv[wi]
    out = _evaluate(ut, al[wi], be[wi], nr[wi], z[wi], deriv)
    if deriv:
        out *= (inv[wi] ** deriv)[:, None]  # d/du -> d/dt
    return out


def savgol_time(t, y, window, order, *, deriv=0, max_gap=None):
    """Time-aware Savitzky-Golay smoothing of an irregularly sampled series ([SB] Sec. 3).

    For each sample ``i`` the least-squares polynomial of degree ``order`` over the ``window``
    samples centred on it is evaluated at ``t[i]``; the first and last ``window // 2`` samples of
    a segment use the first and last full window (the paper's edge rule).

    Parameters
    ----------
    t : array_like, shape (N,)
        Strictly increasing sample times [s], any spacing.
    y : array_like, shape (N,) or (N, k)
        Samples; columns are smoothed independently (``k = 3`` for MRP vectors).
    window : int
        Window length ``n*`` in samples (odd, ``order < window``, no longer than any segment).
    order : int
        Polynomial degree m (e.g. 3).
    deriv : int
        0 for smoothed values, ``d > 0`` for the d-th time derivative in ``[y] / s^d``.
    max_gap : float, optional
        Largest step [s] between samples of one segment. Larger steps split the series; each
        segment is smoothed on its own and no window ever spans a gap (docs/reliability.md §9).

    Returns
    -------
    ndarray, same shape as ``y``

    Raises
    ------
    InputError
        Bad arguments (values in the message); NaN/Inf samples (naming the row and time);
        duplicate or out-of-order times (naming both records); a segment with fewer samples than
        the window (naming the segment, its size and its time span).

    Notes
    -----
    Vectorised over windows: in each window the time is centred and scaled to ``u ∈ [-1, 1]``,
    and the local Vandermonde matrix is factorised implicitly (``V = Q R`` with ``Q``'s columns
    the discrete orthogonal polynomials of the window's points, built by the Stieltjes/Lanczos
    three-term recurrence for all windows at once; cf. "Vandermonde with Arnoldi", Brubeck,
    Nakatsukasa & Trefethen 2021). The fit is the projection ``Q Qᵀ y``; values and derivatives
    at the sample times follow from the same recurrence. No normal equations are formed and
    there is no Python loop over samples. On uniform times the result equals
    :func:`savgol_uniform` (the same least-squares problem) to rounding.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.smoothing import savgol_time
    >>> t = np.array([0.0, 1.0, 2.5, 3.0, 4.0, 6.0, 7.0])
    >>> savgol_time(t, 3.0 * t + 1.0, 5, 1).round(6)  # a line on uneven times is reproduced
    array([ 1. ,  4. ,  8.5, 10. , 13. , 19. , 22. ])
    """
    t = check_times(t)
    y = _series(y, n=t.size, t=t)
    check_savgol_args(t.size, window, order, deriv)
    y2 = y.reshape(t.size, -1)
    slices = segment_slices(t, max_gap)
    out = np.empty_like(y2)
    for i, sl in enumerate(slices):
        n_seg = sl.stop - sl.start
        if len(slices) > 1:
            span = f"t = {t[sl.start]:.6f} .. {t[sl.stop - 1]:.6f} s"
            what = f"segment {i} (rows {sl.start}..{sl.stop - 1}, {span})"
            check_savgol_args(n_seg, window, order, deriv, what=what)
        out[sl] = _savgol_time_segment(t[sl], y2[sl], int(window), int(order), int(deriv))
    return out.reshape(y.shape)
