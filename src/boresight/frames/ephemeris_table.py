"""Tabulated orbits: geocentric positions and velocities in I, Lagrange-Hermite interpolated.

An :class:`EphemerisTable` is an :class:`~boresight.frames.orbit.Orbit` built from samples: times
``t_s`` after an :class:`~boresight.frames.time.Epoch`, positions ``r_I`` [m] and velocities ``v_I``
[m/s] in I (GCRS axes). Between samples it evaluates the Hermite polynomial that matches the
positions and velocities at the ``nodes`` samples nearest the query (a moving stencil), never across
a gap longer than ``max_gap_s``. :func:`tabulate` samples any orbit into a table, e.g. to write it
with :mod:`boresight.frames.orbit_csv` or :mod:`boresight.frames.oem`, whose readers return one.
"""

import numpy as np

from .._checks import as_float64
from ..errors import DataRangeError, InputError
from .time import Epoch

__all__ = ["EphemerisTable", "tabulate"]


class EphemerisTable:
    """Tabulated geocentric positions and velocities in I, Lagrange-Hermite interpolated.

    Parameters
    ----------
    epoch : Epoch
        Time origin of ``t_s``.
    t_s : array_like, shape (N,)
        Strictly increasing sample times [s after ``epoch``], N ≥ 2.
    r_I : array_like, shape (N, 3)
        Positions [m], GCRS axes, geocentric.
    v_I : array_like, shape (N, 3)
        Velocities [m/s].
    nodes : int
        Stencil size k (default 4): the interpolant is the degree 2k − 1 polynomial matching the
        positions and velocities at the k samples nearest the query. k = 2 is piecewise cubic
        Hermite. Measured on a 60 s LEO table: k = 4 gives 7e-8 m (circular 475 km) to 8e-7 m
        (e = 0.05); k = 2 gives 0.35-0.47 m.
    max_gap_s : float, optional
        Steps longer than this split the table into segments that are never interpolated across;
        a query inside such a gap is a :class:`DataRangeError`. Default: no splitting.
    source : str, optional
        Where the table came from (file name), for messages.
    metadata : dict, optional
        Free-form description kept as ``.metadata`` (the readers put header keywords and counts there).

    Notes
    -----
    The velocity returned is the derivative of the position interpolant (consistent with it).
    Near the ends of a segment the stencil is shifted inward rather than shrunk.
    """

    def __init__(self, epoch, t_s, r_I, v_I, *, nodes=4, max_gap_s=None, source=None, metadata=None):
        if not isinstance(epoch, Epoch):
            raise InputError(f"EphemerisTable: epoch must be an Epoch, got {type(epoch).__name__}")
        t = as_float64(t_s, "t_s")
        r = as_float64(r_I, "r_I", (3,))
        v = as_float64(v_I, "v_I", (3,))
        if t.ndim != 1 or r.shape != (t.size, 3) or v.shape != (t.size, 3):
            raise InputError(
                f"EphemerisTable: expected t_s (N,), r_I and v_I (N, 3); got {t.shape}, {r.shape}, {v.shape}"
            )
        if t.size < 2:
            raise InputError(f"EphemerisTable: need at least 2 samples, got {t.size}")
        for name, arr in (("t_s", t), ("r_I", r), ("v_I", v)):
            if not np.all(np.isfinite(arr)):
                raise InputError(f"EphemerisTable: {name} has non-finite values")
        dt = np.diff(t)
        if np.any(dt <= 0):
            k = int(np.flatnonzero(dt <= 0)[0])
            raise InputError(
                f"EphemerisTable: times must be strictly increasing; rows {k} and {k + 1} have "
                f"t_s = {float(t[k])!r} and {float(t[k + 1])!r}"
            )
        nodes = int(nodes)
        if nodes < 2:
            raise InputError(f"EphemerisTable: nodes must be >= 2, got {nodes}")
        self.epoch = epoch
        self.t_s, self.r_I, self.v_I = t, r, v
        self.nodes = nodes
        self.max_gap_s = None if max_gap_s is None else float(max_gap_s)
        self.source = source
        self.metadata = dict(metadata or {})
        breaks = np.flatnonzero(dt > self.max_gap_s) + 1 if self.max_gap_s is not None else np.array([], int)
        starts = np.concatenate([[0], breaks])
        stops = np.concatenate([breaks, [t.size]])  # exclusive
        self._seg_start = starts
        self._seg_stop = stops
        self._seg_id = np.repeat(np.arange(starts.size), stops - starts)
        for name in ("t_s", "r_I", "v_I"):
            getattr(self, name).setflags(write=False)

    @property
    def span_s(self):
        """``(first, last)`` sample time [s]."""
        return float(self.t_s[0]), float(self.t_s[-1])

    def _where(self):
        return f" of {self.source}" if self.source else ""

    def position_velocity_I(self, t_s):
        """Interpolated position [m] and velocity [m/s] in I, each ``(..., 3)``, at ``t_s`` (...) [s].

        Raises
        ------
        DataRangeError
            A query before the first or after the last sample, or inside a gap.
        """
        tq = as_float64(t_s, "t_s")
        flat = tq.ravel()
        t = self.t_s
        bad = ~np.isfinite(flat) | (flat < t[0]) | (flat > t[-1])
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise DataRangeError(
                f"ephemeris query at t = {float(flat[k])!r} s is outside the table{self._where()} "
                f"(t_s {float(t[0])!r} .. {float(t[-1])!r} s after {self.epoch.iso(3)} {self.epoch.scale}); "
                "supply an ephemeris covering the whole interval"
            )
        i = np.clip(np.searchsorted(t, flat, side="right") - 1, 0, t.size - 2)  # interval [i, i+1]
        seg = self._seg_id[i]
        if self._seg_start.size > 1:
            gap = self._seg_id[i + 1] != seg
            if np.any(gap):
                k = int(np.flatnonzero(gap)[0])
                raise DataRangeError(
                    f"ephemeris query at t = {float(flat[k])!r} s falls in a gap{self._where()} "
                    f"between samples at {float(t[i[k]])!r} and {float(t[i[k] + 1])!r} s "
                    f"(max_gap_s = {self.max_gap_s})"
                )
        lo, hi = self._seg_start[seg], self._seg_stop[seg]
        k_eff = np.minimum(self.nodes, hi - lo)
        r_out = np.empty((flat.size, 3))
        v_out = np.empty((flat.size, 3))
        for k in np.unique(k_eff):
            sel = np.flatnonzero(k_eff == k)
            s0 = np.clip(i[sel] - (k // 2 - 1), lo[sel], hi[sel] - k)
            idx = s0[:, None] + np.arange(k)
            r_out[sel], v_out[sel] = _hermite(t[idx], self.r_I[idx], self.v_I[idx], flat[sel])
        shape = (*tq.shape, 3)
        return r_out.reshape(shape), v_out.reshape(shape)


def _hermite(tn, fn, dn, tq):
    """Hermite interpolation: value and derivative at ``tq`` (Q,) from nodes ``tn`` (Q, k).

    ``fn``, ``dn`` (Q, k, 3) are values and derivatives at the nodes. Times are centred and scaled
    to the stencil for conditioning.
    """
    t0 = tn[:, :1]
    h = tn[:, -1:] - t0
    x = (tn - t0) / h  # nodes in [0, 1]
    xq = ((tq[:, None] - t0) / h)[:, 0]
    dn = dn * h[..., None]  # derivatives per unit x
    k = x.shape[1]
    f = np.zeros((tq.size, 3))
    fd = np.zeros((tq.size, 3))
    for j in range(k):
        L = np.ones(tq.size)  # L_j(xq)
        dL = np.zeros(tq.size)  # L_j'(xq)
        c = np.zeros(tq.size)  # L_j'(x_j) = Σ 1/(x_j − x_m)
        for m in range(k):
            if m == j:
                continue
            den = x[:, j] - x[:, m]
            dL = (dL * (xq - x[:, m]) + L) / den
            L = L * (xq - x[:, m]) / den
            c = c + 1.0 / den
        w = xq - x[:, j]
        L2 = L * L
        dL2 = 2.0 * L * dL
        a = (1.0 - 2.0 * w * c) * L2  # basis for the value
        da = -2.0 * c * L2 + (1.0 - 2.0 * w * c) * dL2
        b = w * L2  # basis for the derivative
        db = L2 + w * dL2
        f += a[:, None] * fn[:, j] + b[:, None] * dn[:, j]
        fd += da[:, None] * fn[:, j] + db[:, None] * dn[:, j]
    return f, fd / h


def tabulate(orbit, t_s, *, nodes=4, max_gap_s=None):
    """Sample any orbit at ``t_s`` into an :class:`EphemerisTable` (e.g. to write it to a file).

    Parameters
    ----------
    orbit : Orbit
        Any :class:`~boresight.frames.orbit.Orbit`; its epoch becomes the table's.
    t_s : array_like, shape (N,)
        Strictly increasing sample times [s after ``orbit.epoch``].
    nodes, max_gap_s
        Passed to :class:`EphemerisTable`.
    """
    t = as_float64(t_s, "t_s")
    r, v = orbit.position_velocity_I(t)
    return EphemerisTable(orbit.epoch, t, r, v, nodes=nodes, max_gap_s=max_gap_s)
