"""Smoothing benchmarks: time-aware Savitzky-Golay, quaternion<->MRP, VectorSpline overhead."""

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from _timing import best_time, row
from boresight.attitude import mrp_from_quat, quat_from_mrp
from boresight.smoothing import VectorSpline, savgol_time


def _polyfit_loop(t, y, window, order):
    """Per-window np.polyfit reference (the literal definition), same edge rule."""
    n, h = t.size, window // 2
    out = np.empty_like(y)
    for i in range(n):
        s = min(max(i - h, 0), n - window)
        x = t[s : s + window] - t[s + h]
        out[i] = np.polynomial.polynomial.polyval(
            t[i] - t[s + h], np.polyfit(x, y[s : s + window], order)[::-1]
        )
    return out


def run(quick):
    rng = np.random.default_rng(5)
    rows = []
    n = 2000 if quick else 8000
    t = np.cumsum(rng.uniform(0.1, 0.15, n))
    y = rng.normal(size=(n, 3))
    ours = best_time(lambda: savgol_time(t, y, 51, 3), repeat=5)
    base = best_time(lambda: _polyfit_loop(t, y, 51, 3), repeat=1 if not quick else 2)
    err = np.max(np.abs(savgol_time(t, y, 51, 3) - _polyfit_loop(t, y, 51, 3)))
    rows.append(
        row(
            f"savgol_time N={n} (N,3) window 51 order 3", ours, base, "np.polyfit loop", f"max diff {err:.1e}"
        )
    )

    m = 100_000 if quick else 1_000_000
    q = rng.normal(size=(m, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    ours = best_time(lambda: quat_from_mrp(mrp_from_quat(q)), repeat=3)
    q_sl = np.roll(q, -1, axis=-1)
    base = best_time(lambda: Rotation.from_mrp(Rotation.from_quat(q_sl).as_mrp()), repeat=3)
    rows.append(
        row(f"mrp_from_quat + quat_from_mrp, {m:.0e} samples", ours, base, "scipy Rotation as_mrp/from_mrp")
    )

    n_s, n_q = (2000, 20_000) if quick else (8000, 80_000)
    ts = 0.125 * np.arange(n_s)
    ys = rng.normal(size=(n_s, 3))
    tq = rng.uniform(ts[0], ts[-1], n_q)
    ours = best_time(lambda: (lambda s: (s(tq), s(tq, 1)))(VectorSpline(ts, ys)), repeat=5)
    base = best_time(lambda: (lambda s: (s(tq), s(tq, 1)))(CubicSpline(ts, ys, axis=0)), repeat=5)
    rows.append(
        row(f"VectorSpline build+eval N={n_s}, {n_q} queries x2", ours, base, "raw scipy CubicSpline")
    )
    return rows
