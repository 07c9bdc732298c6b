"""GCRS ↔ ITRS for 10⁵ times: ours (interpolated CIP and exact per-time series) vs astropy."""

import numpy as np

from _timing import best_time, row
from boresight.frames.earth import C_EI, itrs_from_gcrs
from boresight.frames.time import Epoch

EPOCH = Epoch.from_iso("2024-03-20T00:00:00Z")


def _astropy_itrs(t_s, r_I):
    from astropy.utils import iers

    iers.conf.auto_download = False
    import astropy.units as u
    from astropy.coordinates import GCRS, ITRS, CartesianRepresentation
    from astropy.time import Time

    times = Time(*EPOCH.jd(t_s, "UTC"), format="jd", scale="utc")
    gcrs = GCRS(CartesianRepresentation(r_I.T * u.m), obstime=times)
    return gcrs.transform_to(ITRS(obstime=times)).cartesian.xyz.to_value(u.m).T


def run(quick):
    n = 10_000 if quick else 100_000
    repeat = 1 if quick else 3
    t_s = np.arange(n) * 0.1  # 10 Hz telemetry, t0 + k dt
    r_I = np.broadcast_to([7.0e6, 0.0, 0.0], (n, 3))
    rows = []
    ours = best_time(lambda: itrs_from_gcrs(EPOCH, t_s, r_I), repeat=repeat)
    exact = best_time(lambda: C_EI(EPOCH, t_s, cip_step_s=None), repeat=1)
    try:
        base = best_time(lambda: _astropy_itrs(t_s, r_I), repeat=1)
    except ImportError:
        base = None
    rows.append(
        row(f"frames: GCRS->ITRS position, {n} times", ours, base, "astropy GCRS->ITRS", "CIP interp 1 h")
    )
    rows.append(row(f"frames: C_EI exact IAU 2006/2000A, {n} times", exact, base, "astropy GCRS->ITRS"))
    return rows
