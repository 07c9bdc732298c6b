"""WGS84 geodetic ↔ ITRS round trips and the horizon frame H (Up, East, North)."""

import numpy as np
import pytest

from boresight.constants import DEG, WGS84_A_M, WGS84_F
from boresight.errors import InputError
from boresight.frames.geodesy import C_HE, geodetic_from_itrs, itrs_from_geodetic, up_east_north_E

NM = 1e-9  # m


def _grid():
    lat = np.array([-90.0, -89.999999, -60.0, -1e-7, 0.0, 12.5, 45.0, 89.9999, 90.0]) * DEG
    lon = np.array([-179.999, -90.0, 0.0, 33.3, 180.0]) * DEG
    h = np.array([-5000.0, -430.0, 0.0, 1.0, 8848.0, 5.0e5, 3.6e7])
    return (a.ravel() for a in np.meshgrid(lat, lon, h, indexing="ij"))


def test_round_trip_grid_incl_poles_and_heights():
    lat, lon, h = _grid()
    r_E = itrs_from_geodetic(lat, lon, h)
    g = geodetic_from_itrs(r_E)
    back = itrs_from_geodetic(g.lat, g.lon, g.height)
    # 1e-9 m, or 4 ulp of |r| where that is larger (|r| > 1e7 m: ~4e-9 m at GEO)
    tol = np.maximum(NM, 4 * np.finfo(float).eps * np.linalg.norm(r_E, axis=-1))
    assert np.all(np.linalg.norm(back - r_E, axis=-1) < tol)
    assert np.all(np.abs(g.height - h) < tol)
    off_pole = np.abs(lat) < 89.99 * DEG
    # latitude error times radius, in metres
    assert np.max(np.abs(g.lat - lat) * 6.4e6) < NM
    dlon = np.angle(np.exp(1j * (g.lon - lon)))[off_pole]
    assert np.max(np.abs(dlon) * 6.4e6) < NM


def test_wgs84_reference_values():
    r_eq = itrs_from_geodetic(0.0, 0.0, 0.0)
    np.testing.assert_allclose(r_eq, [WGS84_A_M, 0.0, 0.0], atol=NM)
    r_pole = itrs_from_geodetic(np.pi / 2, 0.7, 0.0)
    b = WGS84_A_M * (1 - WGS84_F)  # 6356752.314245 m (NIMA TR8350.2 Table 3.3)
    np.testing.assert_allclose(r_pole, [0.0, 0.0, b], atol=1e-6)
    assert b == pytest.approx(6356752.3142, abs=1e-4)


def test_horizon_frame_orthonormal_right_handed(rng):
    lat = rng.uniform(-np.pi / 2, np.pi / 2, 500)
    lon = rng.uniform(-np.pi, np.pi, 500)
    lat[:2] = [np.pi / 2, -np.pi / 2]
    C = C_HE(lat, lon)
    assert C.shape == (500, 3, 3)
    np.testing.assert_allclose(C @ np.swapaxes(C, -1, -2), np.broadcast_to(np.eye(3), C.shape), atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(C), 1.0, atol=1e-15)


def test_horizon_axes_meaning():
    lat, lon = 0.6, -1.1
    up, east, north = up_east_north_E(lat, lon)
    # up is the ellipsoid normal: a small height step moves along it
    dr = itrs_from_geodetic(lat, lon, 1.0) - itrs_from_geodetic(lat, lon, 0.0)
    np.testing.assert_allclose(dr, up, atol=1e-9)
    # north is the direction of increasing latitude, east of increasing longitude
    d_n = itrs_from_geodetic(lat + 1e-7, lon, 0.0) - itrs_from_geodetic(lat - 1e-7, lon, 0.0)
    d_e = itrs_from_geodetic(lat, lon + 1e-7, 0.0) - itrs_from_geodetic(lat, lon - 1e-7, 0.0)
    np.testing.assert_allclose(d_n / np.linalg.norm(d_n), north, atol=1e-8)
    np.testing.assert_allclose(d_e / np.linalg.norm(d_e), east, atol=1e-8)
    C = C_HE(lat, lon)
    np.testing.assert_allclose(C @ up, [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(np.cross(C[0], C[1]), C[2], atol=1e-15)  # x × y = z
    # C_HE = R2(−B) R3(L), passive elementary rotations
    R3 = np.array([[np.cos(lon), np.sin(lon), 0], [-np.sin(lon), np.cos(lon), 0], [0, 0, 1]])
    th = -lat
    R2 = np.array([[np.cos(th), 0, -np.sin(th)], [0, 1, 0], [np.sin(th), 0, np.cos(th)]])
    np.testing.assert_allclose(C, R2 @ R3, atol=1e-15)


def test_bad_inputs():
    with pytest.raises(InputError, match="latitude"):
        itrs_from_geodetic(100.0, 0.0, 0.0)  # degrees passed as radians
    with pytest.raises(InputError, match="geocentre"):
        geodetic_from_itrs([0.0, 0.0, 0.0])
    with pytest.raises(InputError, match=r"\(\.\.\., 3\)"):
        geodetic_from_itrs(np.zeros((4, 2)))
    with pytest.raises(InputError, match="non-finite"):
        itrs_from_geodetic([0.1, np.nan], 0.0, 0.0)
    with pytest.raises(InputError, match="broadcast"):
        itrs_from_geodetic(np.zeros(3), np.zeros(4), 0.0)
