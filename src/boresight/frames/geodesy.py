"""WGS84 geodetic coordinates ↔ ITRS, and the horizon frame H of a ground point ([SB] Sec. 2).

[SB] Sec. 2 defines the horizon reference frame HRF ``E_e^h`` (``C X_c^h Y_c^h Z_c^h``) with origin at
the ground point C of ellipsoidal geodetic altitude ``H_c``, latitude ``B_c`` and longitude ``L_c``,
without naming its axes. Here (frame letter H):

* ``x_H`` = up, the outward ellipsoid normal at C (geodetic vertical),
* ``y_H`` = east,
* ``z_H`` = north (along the local meridian, towards the pole),

i.e. Up-East-North, a cyclic permutation of East-North-Up, so right-handed (``x × y = z``).
Reason: in [SB] Eq. (5) the range factor ``q^i = 1 − (c̃21 ỹ + c̃31 z̃)/c̃11`` uses the first column of
the SRF-from-HRF matrix C̃ as the normal of the plane the telescope looks at; the ground plane's
normal is the local vertical, so the first HRF axis is the vertical. With x up, the nadir-looking
telescope has ``c̃11 = s1 · x_H = −1`` and its focal-plane axes lie in the horizon plane.

``C_HE(lat, lon)`` has as rows the H axes in ITRS components: ``v_H = C_HE @ v_E``. It depends on the
geodetic latitude and longitude only (not on the height).

Geodetic ↔ Cartesian uses ERFA ``gd2gc``/``gc2gd`` (ellipsoid 1 = WGS84; ``gc2gd`` is Fukushima's
2006 closed-form method, refined by two Newton steps because it loses ~1 mm at GEO heights;
round trip < 1e-9 m (a few ulp of |r| above 1e7 m), tested over a grid including the poles,
negative heights and 3.6e7 m. Angles are radians, lengths metres.
"""

from typing import NamedTuple

import erfa
import numpy as np

from .._checks import as_float64, check_finite
from ..constants import WGS84_A_M, WGS84_F
from ..errors import InputError

__all__ = ["C_HE", "Geodetic", "geodetic_from_itrs", "itrs_from_geodetic", "up_east_north_E"]

_WGS84 = 1  # ERFA ellipsoid identifier


class Geodetic(NamedTuple):
    """WGS84 geodetic coordinates; each field an ndarray of the same shape (...)."""

    lat: np.ndarray
    """Geodetic latitude B [rad], in [−π/2, π/2]."""
    lon: np.ndarray
    """East longitude L [rad], in (−π, π]."""
    height: np.ndarray
    """Height H above the ellipsoid [m]."""


def _lat_lon(lat, lon):
    lat = as_float64(lat, "lat")
    lon = as_float64(lon, "lon")
    check_finite(lat, "lat", components=0)
    check_finite(lon, "lon", components=0)
    if np.any(np.abs(lat) > np.pi / 2 * (1 + 1e-15)):
        raise InputError(
            f"geodetic latitude must be in [-pi/2, pi/2] rad, got max |lat| = {np.max(np.abs(lat)):.6g};"
            " convert degrees with constants.DEG"
        )
    return lat, lon


def itrs_from_geodetic(lat, lon, height=0.0):
    """ITRS position of a WGS84 geodetic point.

    Parameters
    ----------
    lat : array_like, shape (...)
        Geodetic latitude B [rad].
    lon : array_like, shape (...)
        East longitude L [rad].
    height : array_like, shape (...)
        Height H above the WGS84 ellipsoid [m]; must exceed −6.3e6 m (ERFA's validity limit).

    Returns
    -------
    ndarray, shape (..., 3)
        ``r_E`` [m], broadcast over the three inputs.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.frames import itrs_from_geodetic
    >>> np.round(itrs_from_geodetic(0.0, 0.0, 0.0), 3) + 0.0  # the equatorial radius on x [m]
    array([6378137.,       0.,       0.])
    >>> print(f"{itrs_from_geodetic(np.pi / 2, 0.0)[2]:.3f}")  # the polar radius [m]
    6356752.314
    """
    lat, lon = _lat_lon(lat, lon)
    h = as_float64(height, "height")
    check_finite(h, "height", components=0)
    try:
        lat, lon, h = np.broadcast_arrays(lat, lon, h)
    except ValueError:
        raise InputError(f"lat {lat.shape}, lon {lon.shape} and height {h.shape} must broadcast") from None
    try:
        return erfa.gd2gc(_WGS84, lon, lat, h)
    except erfa.ErfaError as exc:
        raise InputError(f"itrs_from_geodetic: {exc} (height must be > -6.3e6 m)") from None


def geodetic_from_itrs(r_E):
    """WGS84 geodetic coordinates of ITRS positions.

    Parameters
    ----------
    r_E : array_like, shape (..., 3)
        Position in E [m]; not the geocentre.

    Returns
    -------
    Geodetic
        ``(lat, lon, height)``, each shape (...), in rad, rad and m.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.frames import geodetic_from_itrs, itrs_from_geodetic
    >>> g = geodetic_from_itrs(itrs_from_geodetic(np.radians(45.0), np.radians(10.0), 500.0))
    >>> print(f"{np.degrees(g.lat):.9f} {np.degrees(g.lon):.9f} {g.height:.6f}")
    45.000000000 10.000000000 500.000000
    """
    r = as_float64(r_E, "r_E", trailing=(3,))
    check_finite(r, "r_E")
    if np.any(np.linalg.norm(r, axis=-1) < 1.0):
        raise InputError(
            "geodetic_from_itrs: r_E at (or within 1 m of) the geocentre has no geodetic latitude"
        )
    try:
        lon, lat, h = erfa.gc2gd(_WGS84, r)
    except erfa.ErfaError as exc:
        raise InputError(f"geodetic_from_itrs: {exc}") from None
    lat, h = _refine(r, np.asarray(lat), np.asarray(lon), np.asarray(h))
    return Geodetic(lat, np.asarray(lon), h)


def _refine(r, lat, lon, h, passes=2):
    """Newton steps on (lat, height) from ERFA's closed form (which loses ~1 mm at GEO heights).

    The residual ``r − r(lat, lon, h)`` is projected on the local north and up axes; a latitude step
    is the north residual over the meridian radius of curvature M plus the height.
    """
    e2 = WGS84_F * (2.0 - WGS84_F)
    for _ in range(passes):
        up, _, north = up_east_north_E(np.clip(lat, -np.pi / 2, np.pi / 2), lon)
        dr = r - erfa.gd2gc(_WGS84, lon, lat, h)
        sb2 = np.sin(lat) ** 2
        M = WGS84_A_M * (1.0 - e2) / (1.0 - e2 * sb2) ** 1.5
        lat = np.clip(lat + np.einsum("...i,...i->...", dr, north) / (M + h), -np.pi / 2, np.pi / 2)
        h = h + np.einsum("...i,...i->...", dr, up)
    return lat, h


def up_east_north_E(lat, lon):
    """Unit vectors up, east and north of the horizon frame, in E components.

    Parameters
    ----------
    lat, lon : array_like, broadcastable to (...)
        Geodetic latitude and east longitude [rad].

    Returns
    -------
    up, east, north : ndarray, shape (..., 3)
        Ellipsoid normal, local east and local north (towards the pole along the meridian).
        At the poles east and north follow the given longitude (a valid right-handed frame).

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.frames import up_east_north_E
    >>> up, east, north = up_east_north_E(0.0, np.pi / 2)
    >>> np.round(np.stack([up, east, north]), 12) + 0.0
    array([[ 0.,  1.,  0.],
           [-1.,  0.,  0.],
           [ 0.,  0.,  1.]])
    """
    lat, lon = _lat_lon(lat, lon)
    lat, lon = np.broadcast_arrays(lat, lon)
    cb, sb = np.cos(lat), np.sin(lat)
    cl, sl = np.cos(lon), np.sin(lon)
    zero = np.zeros_like(lat)
    up = np.stack([cb * cl, cb * sl, sb], axis=-1)
    east = np.stack([-sl, cl, zero], axis=-1)
    north = np.stack([-sb * cl, -sb * sl, cb], axis=-1)
    return up, east, north


def C_HE(lat, lon):
    """Horizon-frame-from-ITRS matrix, ``v_H = C_HE @ v_E`` (H = Up, East, North; module notes).

    Parameters
    ----------
    lat, lon : array_like, broadcastable to (...)
        Geodetic latitude B_c and east longitude L_c [rad] of the ground point C.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Rows: ``x_H`` = up, ``y_H`` = east, ``z_H`` = north, in E components. Orthonormal, det +1.
        Equivalently ``C_HE = R2(−B) R3(L)`` (passive elementary rotations).

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.frames import C_HE
    >>> np.round(C_HE(0.0, 0.0), 12) + 0.0  # at (0°, 0°): H = (up, east, north) = E axes (x, y, z)
    array([[1., 0., 0.],
           [0., 1., 0.],
           [0., 0., 1.]])
    """
    up, east, north = up_east_north_E(lat, lon)
    return np.stack([up, east, north], axis=-2)
