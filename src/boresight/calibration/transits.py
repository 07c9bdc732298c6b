"""Identified telescope transits, the input of the window and alignment estimators ([SB] Sec. 5-6).

A :class:`MatchedTransits` holds, per transit k sorted by time, the measured direction ``u_V,k`` in the
CCD frame V, the apparent catalog direction ``u_I,k`` in I, the centroid noise σ_k and the column
drift with its noise (frames of ``docs/conventions.md``). :func:`transits_from_registrations` builds it
from TDI registrations with the nominal telescope geometry (what the ground software assumes).
Consumers: :mod:`.windows` (moving-window attitudes), :mod:`.alignment` (q_VA) and :mod:`.ccd_roll`.
"""

from dataclasses import dataclass

import numpy as np

from .._checks import as_float64, check_finite
from ..errors import InputError
from ..instruments import ccd_from_pixel, direction_V_from_pixel

__all__ = [
    "MatchedTransits",
    "transits_from_registrations",
]


@dataclass(frozen=True)
class MatchedTransits:
    """Identified telescope transits, sorted by time (ties by ``star_id``), shapes (K, ...).

    Attributes
    ----------
    t_s : ndarray, shape (K,)
        Measured registration times [s].
    u_V : ndarray, shape (K, 3)
        Measured unit directions in V (from chip and column at the readout line).
    u_I : ndarray, shape (K, 3)
        Apparent catalog directions in I at ``t_s`` (unit).
    sigma : ndarray, shape (K,)
        Centroid noise [rad], 1σ per tangential axis (column cross-scan, timing along scan).
    drift_px, drift_sigma_px : ndarray, shape (K,)
        Measured column drift over the accumulation [px] and its 1σ [px].
    x2_m : ndarray, shape (K,)
        Cross-scan CCD coordinate of the image at the readout line [m] (from chip and column).
    star_id : ndarray of int, shape (K,)
        Catalog ids (for the reports).
    usable : ndarray of bool, shape (K,)
        False for transits to leave out (rejected upstream); they keep their place in the windows.
    u_I_rate : ndarray, shape (K, 3), optional
        Rate of change of the apparent direction at ``t_s`` [1/s] (the aberration turns with the
        observer's velocity: ~9 m/s over a 1.1-s accumulation in LEO, 0.006", a drift of 0.014 px);
        :mod:`.drift` predicts the image at the start of the accumulation with it. Default zero.
    """

    t_s: np.ndarray
    u_V: np.ndarray
    u_I: np.ndarray
    sigma: np.ndarray
    drift_px: np.ndarray
    drift_sigma_px: np.ndarray
    x2_m: np.ndarray
    star_id: np.ndarray
    usable: np.ndarray
    u_I_rate: np.ndarray | None = None

    def __post_init__(self):
        t = as_float64(self.t_s, "t_s")
        if t.ndim != 1:
            raise InputError(f"expected t_s of shape (K,), got {t.shape}")
        K = t.size
        arrays = {"t_s": t}
        for name, trailing in (("u_V", (3,)), ("u_I", (3,))):
            a = as_float64(getattr(self, name), name, trailing)
            if a.shape != (K, 3):
                raise InputError(f"expected {name} of shape ({K}, 3), got {a.shape}")
            check_finite(a, name, t=t)
            n2 = np.sum(a * a, axis=-1, keepdims=True)
            if np.any(n2 == 0):
                raise InputError(f"{name} has a zero vector (row {int(np.flatnonzero(n2 == 0)[0])})")
            # renormalise only what is not unit to rounding, so that the operation is idempotent
            arrays[name] = np.where(np.abs(n2 - 1.0) > 8 * np.finfo(float).eps, a / np.sqrt(n2), a)
        for name in ("sigma", "drift_px", "drift_sigma_px", "x2_m"):
            a = as_float64(getattr(self, name), name)
            a = np.broadcast_to(a, (K,)).copy()
            arrays[name] = a
        rate = np.zeros((K, 3)) if self.u_I_rate is None else as_float64(self.u_I_rate, "u_I_rate", (3,))
        if rate.shape != (K, 3):
            raise InputError(f"expected u_I_rate of shape ({K}, 3), got {rate.shape}")
        check_finite(rate, "u_I_rate", t=t)
        arrays["u_I_rate"] = rate
        check_finite(t, "t_s", components=0)
        for name in ("drift_px", "x2_m"):
            check_finite(arrays[name], name, components=0)
        for name in ("sigma", "drift_sigma_px"):
            a = arrays[name]
            if np.any(np.isnan(a) | (a <= 0)):
                k = int(np.flatnonzero(np.isnan(a) | (a <= 0))[0])
                raise InputError(
                    f"{name}[{k}] = {a[k]!r} (t = {t[k]:.6f} s): every 1σ must be > 0 [rad]/[px]"
                )
        sid = np.broadcast_to(np.asarray(self.star_id), (K,)).copy()
        use = np.broadcast_to(np.asarray(self.usable, dtype=bool), (K,)).copy()
        use &= np.isfinite(arrays["sigma"])
        order = np.lexsort((sid, t))  # by time, ties by star id: shuffled input gives identical output
        for name, a in arrays.items():
            object.__setattr__(self, name, a[order])
        object.__setattr__(self, "star_id", sid[order])
        object.__setattr__(self, "usable", use[order])

    def __len__(self):
        return int(self.t_s.size)


def transits_from_registrations(registrations, geometry_nominal, u_I, *, star_id=None, usable=True):
    """:class:`MatchedTransits` from TDI registrations and their matched apparent directions.

    Parameters
    ----------
    registrations : TDIRegistrations
        Measured registrations (truth not used).
    geometry_nominal : TelescopeGeometry
        The geometry the ground software assumes (``geometry.nominal()``); its noise model gives σ(m)
        at the measured magnitude.
    u_I : array_like, shape (K, 3)
        Apparent catalog direction of each registration at its measured time (same order).
    """
    r = registrations
    g = geometry_nominal
    u_V = direction_V_from_pixel(g, r.chip, r.column_px)  # readout line, row 0
    x2 = ccd_from_pixel(g, r.chip, r.column_px)[..., 0]
    return MatchedTransits(
        t_s=r.t_s,
        u_V=u_V,
        u_I=u_I,
        sigma=g.noise.sigma_rad(r.magnitude),
        drift_px=r.drift_px,
        drift_sigma_px=g.noise.drift_sigma_px(r.magnitude),
        x2_m=x2,
        star_id=r.star_index if star_id is None else star_id,
        usable=usable,
    )
