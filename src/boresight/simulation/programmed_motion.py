"""Programmed attitude of a polygon scan in the Earth-observation mode ([SB] Sec. 7).

[SB] Sec. 7: "the SC attitude control system fulfills a programmed angular motion of the telescope
in the IRF, given by a set of the vector splines. These splines are calculated from the conditions
of observing a terrestrial polygon with the given azimuth of scanning", by "the vector composition
of all elemental motions in the GRF taking into account a current observation perspective, initial
coordinates of on-earth object and a needed scanning azimuth".

The strip
---------
A polygon scan starts at the geodetic point C0 = (B0, L0, H0) and runs along the azimuth A0 (from
north towards east). The strip's centre line is the curve

    B(δ), L(δ) = spherical direct problem from (B0, L0) with azimuth A0 and angle δ,   H = H0,

(the great-circle formulas applied to geodetic latitude; for the ~100 km of a pass this differs
from an ellipsoidal geodesic by centimetres in shape, and it *is* the strip by definition). Its
ITRS points are ``G_E(δ) = itrs_from_geodetic(B(δ), L(δ), H0)``; δ ≥ 0 is the strip parameter.

Elemental motions (all in E, then to I)
---------------------------------------
At time t the footprint (the strip point on the line of sight) is ``G(δ(t))``; the spacecraft is at
``r_E(t)`` (orbit, ITRS). With ``ℓ = (G − r)/D`` (D the oblique range) and ``e = dG/dδ / |dG/dδ|``
the strip tangent:

1. **Line of sight on the strip**: ``v1 = −ℓ_app``, the apparent direction of G (light time and the
   spacecraft velocity aberration, :func:`boresight.sky.ground_direction.apparent_ground_direction_I`),
   so that the image of the footprint is on the CCD origin (the TDI zone centre).
2. **Yaw steering**: the image of a fixed ground point near the centre moves, relative to the
   footprint, by ``−Ġ⊥/D`` (the spacecraft's own motion cancels to first order, [SB] Eq. (5) at
   ỹ = z̃ = 0), with ``Ġ⊥`` the part of the footprint velocity perpendicular to ℓ. The image, inverted
   by the lens, moves along ``+v3`` (the charge-transfer direction, ``docs/conventions.md``) exactly
   when ``v3 = Ġ⊥/|Ġ⊥|``; then ``v2 = v3 × v1``.
3. **Along-column rate**: the image speed ``f |Ġ⊥| / D`` equals the line rate ``pitch / T_line``, so
   the strip parameter obeys ``δ̇ = D pitch / (f T_line |dG/dδ| |e⊥|)``, integrated by RK4 on a
   fine grid (the spacecraft position comes from a cubic spline of the orbit in E).

The programmed CCD attitude is ``C_VI = [v1; v2; v3] (in I)``, the telescope attitude
``q_SI = compose(conj(q_VS), q_VI)`` with the CCD mount ``q_VS`` the ground software assumes
(default the nominal ``Q_VS0``). These are sampled on knots every ``knot_step_s`` and carried by a
cubic :class:`~boresight.smoothing.VectorSpline` of the MRPs ``σ_SR`` relative to the attitude R at
the middle knot ([SB] Eq. (3), Sec. 4); ``omega_SI_S`` follows from the spline derivative through
the backward [SB] Eq. (4) (R is fixed in I, so ``ω_SR = ω_SI``).

Notes
-----
* The program is exact only at the knots; the spline error between knots (~1e-5" for 0.5 s knots)
  and the residual image motion off the CCD centre (perspective, Earth rotation and curvature,
  :mod:`boresight.instruments.image_motion`) are what remains; both are reported by tests.
* Earth orientation parameters (``dut1_s``, polar motion) are passed through ``eop``; the defaults 0
  are documented errors of up to ~420 m on the ground (``docs/conventions.md``).
"""

from dataclasses import dataclass

import numpy as np

from ..attitude import (
    compose,
    conj,
    make_continuous,
    mrp_relative,
    omega_from_mrp_rate,
    quat_from_dcm,
    quat_from_mrp_relative,
)
from ..constants import DEG
from ..errors import InputError
from ..frames import gcrs_from_itrs, geodetic_from_itrs, itrs_from_gcrs, itrs_from_geodetic
from ..instruments import Q_VS0, TelescopeGeometry
from ..smoothing import VectorSpline

__all__ = [
    "PolygonScan",
    "ProgrammedMotion",
    "pass_under_track",
    "polygon_program",
    "strip_geodetic",
    "strip_point_E",
]

_FD_STEP = 1.0e-7  # rad of strip angle (≈ 0.6 m): central differences of the strip curve


@dataclass(frozen=True)
class PolygonScan:
    """A polygon scan request ([SB] Sec. 7).

    Attributes
    ----------
    lat, lon : float
        Geodetic latitude and east longitude of the strip start C0 [rad].
    height : float
        Height of the strip above the WGS84 ellipsoid [m].
    azimuth : float
        Scan azimuth at C0, from north towards east [rad].
    t_start_s : float
        Time [s since the epoch] at which the line of sight is on C0.
    duration_s : float
        Length of the programmed interval [s].
    line_period_s : float
        TDI line period [s] the image motion must match along the columns.
    """

    lat: float
    lon: float
    height: float
    azimuth: float
    t_start_s: float
    duration_s: float
    line_period_s: float

    def __post_init__(self):
        for name in ("lat", "lon", "height", "azimuth", "t_start_s", "duration_s", "line_period_s"):
            v = float(getattr(self, name))
            if not np.isfinite(v):
                raise InputError(f"PolygonScan.{name} must be finite, got {v}")
            object.__setattr__(self, name, v)
        if abs(self.lat) > 90.0 * DEG:
            raise InputError(
                f"PolygonScan.lat must be in [-pi/2, pi/2] rad, got {self.lat}; use constants.DEG"
            )
        if not (self.duration_s > 0 and self.line_period_s > 0):
            raise InputError(
                f"PolygonScan needs duration_s > 0 and line_period_s > 0, got {self.duration_s},"
                f" {self.line_period_s}"
            )


def _strip_geodetic(scan, delta):
    """Spherical direct problem on geodetic (B, L): latitude and longitude at strip angle δ [rad]."""
    b0, a0 = scan.lat, scan.azimuth
    sb = np.sin(b0) * np.cos(delta) + np.cos(b0) * np.sin(delta) * np.cos(a0)
    lat = np.arcsin(np.clip(sb, -1.0, 1.0))
    dlon = np.arctan2(np.sin(a0) * np.sin(delta) * np.cos(b0), np.cos(delta) - np.sin(b0) * sb)
    return lat, scan.lon + dlon


def strip_point_E(scan, delta):
    """Strip centre-line point ``G_E(δ)`` [m] and its derivative ``dG_E/dδ`` [m/rad], shapes (..., 3).

    Parameters
    ----------
    scan : PolygonScan
    delta : array_like, shape (...)
        Strip angle δ [rad] from the start point (module docstring).
    """
    d = np.asarray(delta, dtype=np.float64)

    def point(x):
        lat, lon = _strip_geodetic(scan, x)
        return itrs_from_geodetic(lat, lon, scan.height)

    G = point(d)
    dG = (point(d + _FD_STEP) - point(d - _FD_STEP)) / (2.0 * _FD_STEP)
    return G, dG


class ProgrammedMotion:
    """The programmed attitude q_SI(t) and rate ω(t) of a polygon scan, carried by vector splines.

    Built by :func:`polygon_program`; all methods take times [s since the epoch], shape (...).

    Attributes
    ----------
    scan : PolygonScan
    t_knots : ndarray, shape (M,)
        Knot times [s].
    delta_knots : ndarray, shape (M,)
        Strip angle δ of the footprint at the knots [rad].
    q_SI_knots, q_VI_knots : ndarray, shape (M, 4)
        Exact programmed attitudes at the knots (the spline interpolates these).
    q_RI : ndarray, shape (4,)
        Reference attitude of the MRP spline (the middle knot).
    q_VS : ndarray, shape (4,)
        The CCD mount the program assumes.
    """

    def __init__(self, scan, t_knots, delta_knots, q_SI_knots, q_VS, delta_spline):
        self.scan = scan
        self.t_knots = t_knots
        self.delta_knots = delta_knots
        self.q_SI_knots = make_continuous(q_SI_knots)
        self.q_VS = np.asarray(q_VS, dtype=np.float64)
        self.q_VI_knots = compose(self.q_VS, self.q_SI_knots)
        self.q_RI = self.q_SI_knots[t_knots.size // 2]
        sigma = mrp_relative(self.q_SI_knots, self.q_RI)  # [SB] Eq. (3), relative to a fixed R
        self._sigma = VectorSpline(t_knots, sigma)
        self._delta = delta_spline

    def q_SI(self, t):
        """Programmed telescope attitude, shape ``t.shape + (4,)``."""
        return quat_from_mrp_relative(self._sigma(t), self.q_RI)

    def q_VI(self, t):
        """Programmed CCD attitude ``compose(q_VS, q_SI)``, shape ``t.shape + (4,)``."""
        return compose(self.q_VS, self.q_SI(t))

    def omega_SI_S(self, t):
        """Programmed rate of S relative to I, S components [rad/s]: backward [SB] Eq. (4)."""
        return omega_from_mrp_rate(self._sigma(t), self._sigma(t, 1))

    def omega_VI_V(self, t):
        """Programmed rate of V relative to I, V components [rad/s]."""
        from ..attitude import rotate

        return rotate(self.q_VS, self.omega_SI_S(t))

    def exact_q_SI(self, t):
        """The programmed attitude computed directly (no attitude spline) at times t: for tests."""
        t = np.asarray(t, dtype=np.float64)
        return self._frames(t, self.delta(t))

    def delta(self, t):
        """Strip angle δ(t) of the footprint [rad] (cubic spline of the integrated δ)."""
        return self._delta(t)

    def target_E(self, t):
        """Footprint (strip point on the line of sight) in ITRS [m], shape ``t.shape + (3,)``."""
        return strip_point_E(self.scan, self.delta(t))[0]

    @property
    def t_range(self):
        """(first, last) knot time [s]."""
        return float(self.t_knots[0]), float(self.t_knots[-1])

    def __repr__(self):
        a, b = self.t_range
        return f"ProgrammedMotion(t = {a:.3f} .. {b:.3f} s, knots = {self.t_knots.size})"


def _rk4(f, t, y0):
    y = np.empty(t.size)
    y[0] = y0
    for k in range(t.size - 1):
        h = t[k + 1] - t[k]
        k1 = f(t[k], y[k])
        k2 = f(t[k] + 0.5 * h, y[k] + 0.5 * h * k1)
        k3 = f(t[k] + 0.5 * h, y[k] + 0.5 * h * k2)
        k4 = f(t[k + 1], y[k] + h * k3)
        y[k + 1] = y[k] + h * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
    return y


def polygon_program(
    orbit,
    epoch,
    scan,
    geometry,
    *,
    q_VS=Q_VS0,
    knot_step_s=0.5,
    margin_s=2.0,
    substeps=4,
    apparent=True,
    eop=None,
):
    """Programmed attitude of a polygon scan: elemental motions composed in E ([SB] Sec. 7).

    Parameters
    ----------
    orbit : Orbit
        Anything with ``position_velocity_I(t_s)`` [m, m/s, GCRS].
    epoch : Epoch
        Epoch of the sample times.
    scan : PolygonScan
        Start point, azimuth, start time, duration and TDI line period.
    geometry : TelescopeGeometry
        Focal length and pixel pitch (the line rate comes from ``scan.line_period_s``).
    q_VS : array_like, shape (4,)
        The CCD mount assumed by the program (nominal ``Q_VS0``, or the calibrated one with its roll).
    knot_step_s : float
        Spline knot spacing [s].
    margin_s : float
        Knots extend this far before the start and after the end [s] (δ < 0 before the start).
    substeps : int
        RK4 steps per knot interval for δ(t).
    apparent : bool
        Point v1 at the apparent footprint (light time + aberration, default) or the geometric one.
    eop : dict, optional
        ``xp_arcsec``, ``yp_arcsec``, ``dut1_s`` for the ITRS ↔ GCRS transformations.

    Returns
    -------
    ProgrammedMotion
    """
    from ..sky.ground_direction import apparent_ground_direction_I  # the one light-time/aberration model

    if not isinstance(scan, PolygonScan):
        raise InputError(f"scan must be a PolygonScan, got {type(scan).__name__}")
    if not isinstance(geometry, TelescopeGeometry):
        raise InputError(f"geometry must be a TelescopeGeometry, got {type(geometry).__name__}")
    eop = {} if eop is None else dict(eop)
    step = float(knot_step_s)
    if not (step > 0 and int(substeps) >= 1):
        raise InputError(f"knot_step_s must be > 0 and substeps ≥ 1, got {knot_step_s}, {substeps}")
    t0 = scan.t_start_s
    k_lo = -int(np.ceil(margin_s / step))
    k_hi = int(np.ceil((scan.duration_s + margin_s) / step))
    t_knots = t0 + step * np.arange(k_lo, k_hi + 1)
    t_fine = t0 + (step / substeps) * np.arange(k_lo * substeps, k_hi * substeps + 1)
    t_half = t0 + (0.5 * step / substeps) * np.arange(2 * k_lo * substeps, 2 * k_hi * substeps + 1)
    r_I, _v_I = orbit.position_velocity_I(t_half)
    r_E = itrs_from_gcrs(epoch, t_half, r_I, **eop)
    from scipy.interpolate import CubicSpline

    r_E_of = CubicSpline(t_half, r_E, axis=0)
    ratio = geometry.pixel_pitch_m / (geometry.focal_length_m * scan.line_period_s)

    def rate(t, delta):  # δ̇ = D pitch / (f T_line |dG/dδ| |e⊥|)
        G, dG = strip_point_E(scan, delta)
        rho = G - r_E_of(t)
        D = np.linalg.norm(rho)
        ell = rho / D
        n_dG = np.linalg.norm(dG)
        e = dG / n_dG
        e_perp = np.linalg.norm(e - (e @ ell) * ell)
        return D * ratio / (n_dG * e_perp)

    # integrate forward from the start (δ = 0 at t0) and backward into the leading margin
    i0 = -k_lo * substeps
    fwd = _rk4(rate, t_fine[i0:], 0.0)
    bwd = _rk4(rate, t_fine[: i0 + 1][::-1], 0.0)[::-1]
    delta_fine = np.concatenate([bwd[:-1], fwd])
    delta_spline = VectorSpline(t_fine, delta_fine)
    delta_k = delta_fine[::substeps]

    def frames(t, delta):  # the exact programmed q_SI at times t with footprint δ
        G_E, dG_E = strip_point_E(scan, delta)
        r_It, v_It = orbit.position_velocity_I(t)
        if apparent:
            ell = apparent_ground_direction_I(epoch, t, G_E, r_It, v_It, eop=eop)
        else:
            rho = gcrs_from_itrs(epoch, t, G_E, **eop) - r_It
            ell = rho / np.linalg.norm(rho, axis=-1, keepdims=True)
        e_I = gcrs_from_itrs(epoch, t, dG_E, **eop)  # a direction: rotation only
        v3 = e_I - np.sum(e_I * ell, axis=-1, keepdims=True) * ell
        v3 /= np.linalg.norm(v3, axis=-1, keepdims=True)
        v1 = -ell
        v2 = np.cross(v3, v1)
        q_VI = quat_from_dcm(np.stack([v1, v2, v3], axis=-2))
        return compose(conj(np.asarray(q_VS, dtype=np.float64)), q_VI)

    q_SI = frames(t_knots, delta_k)
    motion = ProgrammedMotion(scan, t_knots, delta_k, q_SI, q_VS, delta_spline)
    object.__setattr__(motion, "_frames", frames)
    return motion


def strip_geodetic(scan, delta):
    """Geodetic latitude, longitude [rad] of the strip centre line at δ (for reports)."""
    g = geodetic_from_itrs(strip_point_E(scan, delta)[0])
    return g.lat, g.lon


def pass_under_track(
    orbit, epoch, t_mid_s, duration_s, line_period_s, geometry, *, cross_track_m=0.0, eop=None
):
    """A :class:`PolygonScan` whose strip is centred on the ground track at ``t_mid_s``.

    The strip runs along the ground-track heading (azimuth of the nadir's velocity relative to the
    Earth), offset ``cross_track_m`` to the right of the track, and starts half the strip length
    (``duration_s`` × the nadir ground speed ``GSD / T_line``) before the nadir point, so that the line
    of sight looks ahead at the start and behind at the end (a "slow-down" scan).
    """
    from ..frames import up_east_north_E

    eop = {} if eop is None else dict(eop)
    r_I, v_I = orbit.position_velocity_I(np.array([float(t_mid_s)]))
    r_E, v_E = itrs_from_gcrs(epoch, np.array([float(t_mid_s)]), r_I, v_I, **eop)
    g = geodetic_from_itrs(r_E[0])
    _up, east, north = up_east_north_E(g.lat, g.lon)
    az = float(np.arctan2(v_E[0] @ east, v_E[0] @ north))
    gsd = float(g.height) * geometry.pixel_pitch_m / geometry.focal_length_m
    half = 0.5 * float(duration_s) * gsd / float(line_period_s)
    nadir = PolygonScan(float(g.lat), float(g.lon), 0.0, az + np.pi, 0.0, 1.0, 1.0)
    R = float(np.linalg.norm(r_E[0]) - g.height)
    lat0, lon0 = _strip_geodetic(nadir, half / R)
    if cross_track_m:
        side = PolygonScan(float(lat0), float(lon0), 0.0, az + np.pi / 2, 0.0, 1.0, 1.0)
        lat0, lon0 = _strip_geodetic(side, float(cross_track_m) / R)
    # azimuth at the start point towards the nadir point (the back azimuth of the reverse problem)
    b1, l1 = float(lat0), float(lon0)
    b2, l2 = float(g.lat), float(g.lon)
    az0 = np.arctan2(
        np.sin(l2 - l1) * np.cos(b2), np.cos(b1) * np.sin(b2) - np.sin(b1) * np.cos(b2) * np.cos(l2 - l1)
    )
    return PolygonScan(
        lat=b1,
        lon=l1,
        height=0.0,
        azimuth=float(az0),
        t_start_s=float(t_mid_s) - 0.5 * float(duration_s),
        duration_s=float(duration_s),
        line_period_s=float(line_period_s),
    )
