"""Cubic vector splines over segmented time series, [SB] Sec. 4.

[SB] Sec. 4 interpolate the (smoothed) MRP vector σ(t) and the rate ω(t) between samples by
3-degree vector splines and differentiate the spline analytically. :class:`VectorSpline` does this
with ``scipy.interpolate.CubicSpline`` (one per segment, all components at once) and adds what
telemetry needs (docs/reliability.md §8-9):

* strictly increasing sample times (never a zero Δt into a spline);
* with ``max_gap``, one spline per segment; a query inside a gap is an error: segments are never
  bridged;
* a query outside the data is a :class:`~boresight.errors.DataRangeError` naming the time and the
  valid range — scipy would extrapolate silently — unless an explicit bound ``extrapolate_s`` [s]
  beyond a segment's ends is given.
"""

import numpy as np

from .._checks import as_float64, check_finite
from ..errors import InputError
from .segments import check_extrapolate, check_times, locate, segment_slices

__all__ = ["VectorSpline"]


class VectorSpline:
    """Piecewise-cubic interpolant of a vector time series, split into segments at gaps.

    Parameters
    ----------
    t : array_like, shape (N,)
        Strictly increasing sample times [s].
    y : array_like, shape (N,) or (N, k)
        Samples (``k = 3`` for MRP or rate vectors); any unit.
    bc_type : str or tuple
        End conditions, passed to ``scipy.interpolate.CubicSpline`` for every segment
        (default ``"not-a-knot"``; ``"natural"``, ``"clamped"`` or explicit tuples also work).
    max_gap : float, optional
        Largest step [s] inside one segment; larger steps split the data, and each segment gets
        its own spline. ``None``: one segment.
    extrapolate_s : float
        How far [s] beyond each segment's first and last sample a query may be evaluated from
        that segment's end polynomial (default 0: no extrapolation at all).

    Raises
    ------
    InputError
        Bad shapes, non-finite samples (naming the row and time), duplicate or out-of-order times
        (naming both records), or a segment with a single sample (naming it).

    Notes
    -----
    Values, first and second derivatives come from ``CubicSpline.__call__(t, nu)``; queries are
    routed to segments with ``searchsorted`` and evaluated per segment (no loop over samples).
    An instance is immutable.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.smoothing import VectorSpline
    >>> t = np.array([0.0, 1.0, 2.0, 3.0, 10.0, 11.0, 12.0, 13.0])
    >>> sp = VectorSpline(t, np.stack([t, t**2], axis=-1), max_gap=2.0)
    >>> sp.segments  # split at the 7 s gap
    ((0.0, 3.0), (10.0, 13.0))
    >>> sp(np.array([1.5, 11.5])).round(6)
    array([[  1.5 ,   2.25],
           [ 11.5 , 132.25]])
    """

    __slots__ = ("_ends", "_extrapolate_s", "_splines", "_starts", "_vector")

    def __init__(self, t, y, *, bc_type="not-a-knot", max_gap=None, extrapolate_s=0.0):
        t = check_times(t)
        y = as_float64(y, "y")
        if y.ndim not in (1, 2) or y.shape[0] != t.size:
            raise InputError(f"expected y of shape ({t.size},) or ({t.size}, k), got {y.shape}")
        check_finite(y, "y", t=t, components=y.ndim - 1)
        if t.size < 2:
            raise InputError(f"a spline needs at least 2 samples, got {t.size}")
        extrapolate_s = check_extrapolate(extrapolate_s)
        slices = segment_slices(t, max_gap)
        splines = []
        for i, sl in enumerate(slices):
            if sl.stop - sl.start < 2:
                raise InputError(
                    f"segment {i} (row {sl.start}, t = {t[sl.start]:.6f} s) has a single sample between"
                    f" gaps larger than max_gap = {max_gap} s; a spline needs 2 or more: drop the isolated"
                    " sample (and count it) or raise max_gap"
                )
            try:
                splines.append(_cubic_spline()(t[sl], y[sl], axis=0, bc_type=bc_type, extrapolate=True))
            except ValueError as exc:
                raise InputError(
                    f"cannot build the spline of segment {i} with bc_type={bc_type!r}: {exc}"
                ) from None
        object.__setattr__(self, "_splines", tuple(splines))
        object.__setattr__(self, "_starts", np.array([t[sl.start] for sl in slices]))
        object.__setattr__(self, "_ends", np.array([t[sl.stop - 1] for sl in slices]))
        object.__setattr__(self, "_extrapolate_s", extrapolate_s)
        object.__setattr__(self, "_vector", y.ndim == 2)
        self._starts.setflags(write=False)
        self._ends.setflags(write=False)

    def __setattr__(self, name, value):
        raise AttributeError(f"VectorSpline is immutable; cannot set {name!r}")

    @property
    def segments(self):
        """``((t_first, t_last), ...)`` [s] of each segment, in time order."""
        return tuple((float(a), float(b)) for a, b in zip(self._starts, self._ends, strict=True))

    @property
    def extrapolate_s(self):
        """The extrapolation bound [s] beyond each segment's ends (0: none)."""
        return self._extrapolate_s

    @property
    def splines(self):
        """The underlying ``scipy.interpolate.CubicSpline`` objects, one per segment."""
        return self._splines

    def __call__(self, t, nu=0):
        """Value (``nu = 0``) or ``nu``-th time derivative at ``t``.

        Parameters
        ----------
        t : array_like, shape (...)
            Query times [s].
        nu : int
            Derivative order, 0 to 3; units ``[y] / s^nu``.

        Returns
        -------
        ndarray, shape ``t.shape + (k,)`` (or ``t.shape`` for scalar-valued samples)

        Raises
        ------
        DataRangeError
            A query outside the data or inside a gap, beyond ``extrapolate_s``.
        """
        if not isinstance(nu, (int, np.integer)) or not 0 <= nu <= 3:
            raise InputError(f"nu must be an integer derivative order 0..3, got nu = {nu!r}")
        tq = as_float64(t, "t")
        check_finite(tq, "t", components=0)
        flat = tq.ravel()
        seg = locate(flat, self._starts, self._ends, self._extrapolate_s)
        if len(self._splines) == 1:
            out = self._splines[0](flat, nu)
        else:
            out = np.empty((flat.size, *self._splines[0].c.shape[2:]))
            order = np.argsort(seg, kind="stable")
            bounds = np.searchsorted(seg[order], np.arange(len(self._splines) + 1))
            for j, spl in enumerate(self._splines):
                if bounds[j + 1] > bounds[j]:
                    idx = order[bounds[j] : bounds[j + 1]]
                    out[idx] = spl(flat[idx], nu)
        return out.reshape(*tq.shape, *out.shape[1:])

    def derivative(self, t, nu=1):
        """Shorthand for ``self(t, nu)``: the ``nu``-th time derivative [[y]/s^nu].

        Examples
        --------
        >>> import numpy as np
        >>> from boresight.smoothing import VectorSpline
        >>> t = np.linspace(0.0, 4.0, 9)
        >>> VectorSpline(t, t**2).derivative(np.array([1.0, 2.0])).round(6)
        array([2., 4.])
        """
        return self(t, nu)

    def __repr__(self):
        k = self._splines[0].c.shape[2:] if self._vector else ()
        return (
            f"VectorSpline(segments={len(self._splines)},"
            f" range=[{self._starts[0]:.6f}, {self._ends[-1]:.6f}] s,"
            f" components={k[0] if k else 1}, extrapolate_s={self._extrapolate_s:g})"
        )


def _cubic_spline():
    from scipy.interpolate import CubicSpline  # on first use: scipy.interpolate is slow to import

    return CubicSpline
