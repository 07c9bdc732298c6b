"""GCRS ↔ ITRS against ERFA's c2t06a and astropy, Earth rate, velocity transport term."""

import erfa
import numpy as np
import pytest

from boresight.constants import ARCSEC, MAS
from boresight.errors import InputError
from boresight.frames import earth
from boresight.frames.geodesy import itrs_from_geodetic
from boresight.frames.time import Epoch

UAS = 1e-3 * MAS
EPOCH = Epoch.from_iso("2021-03-20T09:37:00Z")


def _angle(C1, C2):
    """Rotation angle [rad] of C1 C2ᵀ (max over the batch; small-angle form, exact to 1e-16 rad)."""
    d = np.einsum("...ij,...kj->...ik", C1, C2)
    a = d - np.swapaxes(d, -1, -2)
    return float(
        np.max(0.5 * np.linalg.norm(np.stack([a[..., 2, 1], a[..., 0, 2], a[..., 1, 0]], -1), axis=-1))
    )


def _sep(a, b):
    """Angle [rad] between direction arrays (..., 3), atan2 form."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def _reference(t_s, xp, yp, dut1):
    tt = EPOCH.jd(t_s, "TT")
    ut1 = erfa.utcut1(*EPOCH.jd(t_s, "UTC"), dut1)
    return erfa.c2t06a(*tt, *ut1, xp * ARCSEC, yp * ARCSEC)


def test_equals_erfa_c2t06a_exact_and_interpolated():
    t_s = np.linspace(0.0, 20 * 86400.0, 4001)  # dense enough that interpolation is used
    ref = _reference(t_s, 0.12, 0.35, -0.21)
    kw = {"xp_arcsec": 0.12, "yp_arcsec": 0.35, "dut1_s": -0.21}
    exact = earth.C_EI(EPOCH, t_s, cip_step_s=None, **kw)
    interp = earth.C_EI(EPOCH, t_s, **kw)
    assert _angle(exact, ref) < 1e-3 * UAS
    assert _angle(interp, ref) < 1.0 * UAS  # the documented interpolation bound


def test_shapes_and_quaternion():
    t_s = np.arange(6.0).reshape(2, 3) * 60.0
    C = earth.C_EI(EPOCH, t_s)
    assert C.shape == (2, 3, 3, 3)
    np.testing.assert_allclose(
        np.einsum("...ij,...kj->...ik", C, C), np.broadcast_to(np.eye(3), C.shape), atol=1e-15
    )
    np.testing.assert_allclose(np.linalg.det(C), 1.0, atol=1e-14)
    from boresight.attitude.quaternion import dcm_from_quat

    np.testing.assert_allclose(dcm_from_quat(earth.q_EI(EPOCH, t_s)), C, atol=1e-14)
    assert earth.C_EI(EPOCH).shape == (3, 3)


def test_ground_point_against_astropy():
    """Like with like: astropy reads polar motion and UT1 − UTC from its bundled IERS table
    (downloads disabled); we pass the same values read from that table at the same instants."""
    from astropy.utils import iers

    iers.conf.auto_download = False
    import astropy.units as u
    from astropy.coordinates import GCRS, ITRS, CartesianRepresentation
    from astropy.time import Time

    t_s = np.linspace(0.0, 2 * 86400.0, 7)
    r_E = itrs_from_geodetic(np.full(7, 0.83), np.full(7, -1.9), 350.0)
    jd1, jd2 = EPOCH.jd(t_s, "UTC")
    times = Time(jd1, jd2, format="jd", scale="utc")
    table = iers.earth_orientation_table.get()
    xp, yp = (q.to_value(u.arcsec) for q in table.pm_xy(times))
    dut1 = times.delta_ut1_utc
    itrs = ITRS(CartesianRepresentation(r_E.T * u.m), obstime=times)
    r_I_astropy = itrs.transform_to(GCRS(obstime=times)).cartesian.xyz.to_value(u.m).T
    r_I = earth.gcrs_from_itrs(EPOCH, t_s, r_E, xp_arcsec=xp, yp_arcsec=yp, dut1_s=dut1)
    assert np.max(np.linalg.norm(r_I - r_I_astropy, axis=-1)) < 1e-3  # m
    assert np.max(_sep(r_I, r_I_astropy)) < 1.0 * MAS


def test_eop_defaults_cost_what_the_docs_say():
    r_E = itrs_from_geodetic(0.0, 0.0, 0.0)
    r0 = earth.gcrs_from_itrs(EPOCH, 0.0, r_E)
    r_dut = earth.gcrs_from_itrs(EPOCH, 0.0, r_E, dut1_s=0.9)
    r_pm = earth.gcrs_from_itrs(EPOCH, 0.0, r_E, xp_arcsec=0.5)
    assert np.linalg.norm(r_dut - r0) == pytest.approx(
        0.9 * earth.EARTH_ROTATION_ANGLE_RATE_RAD_S * 6378137, rel=1e-4
    )
    assert 400 < np.linalg.norm(r_dut - r0) < 440
    assert 10 < np.linalg.norm(r_pm - r0) < 16


def test_earth_rate_vector():
    w_E = earth.omega_EI_E(EPOCH, [0.0, 3600.0], xp_arcsec=0.3, yp_arcsec=0.4)
    w_I = earth.omega_EI_I(EPOCH, [0.0, 3600.0])
    assert np.linalg.norm(w_E, axis=-1) == pytest.approx(7.292115146706979e-5, rel=1e-12)
    assert np.linalg.norm(w_I, axis=-1) == pytest.approx(7.292115146706979e-5, rel=1e-12)
    assert np.arccos(w_E[0, 2] / np.linalg.norm(w_E[0])) == pytest.approx(0.5 * ARCSEC, rel=1e-3)
    # numerical derivative: dC/dt = −[ω_E ×] C
    h = 1.0
    C = earth.C_EI(EPOCH, np.array([-h, 0.0, h]), cip_step_s=None)
    dC = (C[2] - C[0]) / (2 * h)
    W = -dC @ C[1].T
    w_num = np.array([W[2, 1], W[0, 2], W[1, 0]])
    w0 = earth.omega_EI_E(EPOCH, 0.0)
    assert np.linalg.norm(w_num - w0) < 1e-11  # rad/s: precession-nutation rates neglected
    np.testing.assert_allclose(C[1] @ earth.omega_EI_I(EPOCH, 0.0), w0, atol=1e-14)


def test_velocity_round_trip_and_ground_point():
    r_E = itrs_from_geodetic(0.3, 1.2, 100.0)
    r_I, v_I = earth.gcrs_from_itrs(EPOCH, 0.0, r_E, np.zeros(3))
    # a fixed ground point moves at ω⊕ |r| cos(geocentric lat) ≈ 444 m/s at lat 0.3 rad
    assert np.linalg.norm(v_I) == pytest.approx(
        earth.EARTH_ROTATION_ANGLE_RATE_RAD_S * np.hypot(*r_E[:2]), rel=1e-6
    )
    r_back, v_back = earth.itrs_from_gcrs(EPOCH, 0.0, r_I, v_I)
    np.testing.assert_allclose(r_back, r_E, atol=1e-8)
    np.testing.assert_allclose(v_back, 0.0, atol=1e-9)
    # velocity equals the finite difference of positions
    t = np.array([-0.5, 0.5])
    r_pm = earth.gcrs_from_itrs(EPOCH, t, np.broadcast_to(r_E, (2, 3)), cip_step_s=None)
    # (to 1e-4 m/s: precession-nutation rates, ~3e-12 rad/s x 6.4e6 m, are left out of ω)
    np.testing.assert_allclose(r_pm[1] - r_pm[0], v_I, atol=1e-4)


def test_bad_inputs():
    with pytest.raises(InputError, match="xp_arcsec"):
        earth.C_EI(EPOCH, 0.0, xp_arcsec=300.0)  # mas passed as arcsec
    with pytest.raises(InputError, match="dut1_s"):
        earth.C_EI(EPOCH, 0.0, dut1_s=-37.0)
    with pytest.raises(InputError, match="Epoch"):
        earth.C_EI(2459000.5, 0.0)
    with pytest.raises(InputError, match="non-finite"):
        earth.C_EI(EPOCH, [0.0, np.nan])
    with pytest.raises(InputError, match=r"\(\.\.\., 3\)"):
        earth.itrs_from_gcrs(EPOCH, 0.0, np.zeros((2, 4)))
    with pytest.raises(InputError, match="cip_step_s"):
        earth.C_EI(EPOCH, np.arange(100.0), cip_step_s=-1.0)
