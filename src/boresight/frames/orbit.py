"""Orbits of the spacecraft mass centre: the :class:`Orbit` interface, Kepler + J2 and TLE ([SB] Sec. 2).

[SB] takes "the known coordinates of the SC mass centre orbital motion" as given; this module gives
them. Every source is an :class:`Orbit`: an object with an ``epoch`` (:class:`~boresight.frames.time.Epoch`)
and ``position_velocity_I(t_s) -> (r_I, v_I)``, geocentric position [m] and velocity [m/s] in the
inertial frame I (GCRS axes) at ``t_s`` elapsed SI seconds after the epoch, arrays ``(..., 3)`` for
``t_s`` of shape ``(...)``.

Sources
-------
:class:`KeplerOrbit`
    Scenario generator: a Keplerian (or circular) orbit with the first-order secular J2 drift of the
    node, perigee and mean anomaly [Vallado2013, Sec. 9.6]; :func:`sun_synchronous_inclination`.
:class:`TLEOrbit`
    A two-line element set through ``sgp4`` [Vallado2006], rotated from TEME to GCRS.
:class:`~boresight.frames.ephemeris_table.EphemerisTable`
    Tabulated positions and velocities (:mod:`boresight.frames.ephemeris_table`), read from files by
    :mod:`boresight.frames.orbit_csv` and :mod:`boresight.frames.oem`.

References
----------
[Vallado2013] D. A. Vallado, *Fundamentals of Astrodynamics and Applications*, 4th ed., Microcosm,
2013 (Sec. 9.6, Eq. 9-41: secular J2 rates; Sec. 3.7: TEME).
[Vallado2006] D. A. Vallado, P. Crawford, R. Hujsak, T. S. Kelso, *Revisiting Spacetrack Report #3*,
AIAA 2006-6753 (Appendix C: TEME → PEF by GMST 1982).
[IERS2010] G. Petit, B. Luzum (eds.), *IERS Conventions (2010)*, IERS Technical Note 36, Table 1.1.
"""

import warnings
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from .._checks import as_float64
from ..errors import ConvergenceWarning, DataRangeError, InputError
from .time import SECONDS_PER_DAY, Epoch

__all__ = [
    "GM_EARTH_M3_S2",
    "J2_EARTH",
    "R_EQ_EARTH_M",
    "SSO_RAAN_RATE_RAD_S",
    "KeplerOrbit",
    "Orbit",
    "TLEOrbit",
    "j2_secular_rates",
    "solve_kepler",
    "sun_synchronous_inclination",
    "teme_to_gcrs_matrix",
]

GM_EARTH_M3_S2 = 3.986004418e14
"""Geocentric gravitational constant [m³/s²] (TT-compatible value, [IERS2010] Table 1.1)."""

J2_EARTH = 1.0826359e-3
"""Dynamical form factor J2 of the Earth (dimensionless, [IERS2010] Table 1.1)."""

R_EQ_EARTH_M = 6378136.6
"""Equatorial radius of the Earth [m] ([IERS2010] Table 1.1; WGS84 uses 6378137.0)."""

SSO_RAAN_RATE_RAD_S = 2.0 * np.pi / (365.2422 * SECONDS_PER_DAY)
"""Node rate of a sun-synchronous orbit: 360° per tropical year of 365.2422 days [rad/s]."""


@runtime_checkable
class Orbit(Protocol):
    """What every orbit source provides.

    Attributes
    ----------
    epoch : Epoch
        Time origin of the sample times ``t_s``.
    """

    epoch: Epoch

    def position_velocity_I(self, t_s):
        """Geocentric ``(r_I [m], v_I [m/s])``, each ``(..., 3)``, at ``t_s`` (shape ``(...)``) [s]."""
        ...


# ----------------------------------------------------------------------------------------------
# Kepler + J2 secular scenario generator


def solve_kepler(mean_anomaly_rad, e, *, tol_rad=1e-13, max_iter=50):
    """Eccentric anomaly E from Kepler's equation ``M = E − e sin E`` (elliptic, 0 ≤ e < 1).

    Safeguarded Newton iteration: E stays inside the bracket ``[M − e, M + e]`` (``|E − M| ≤ e``)
    and a step leaving it is replaced by bisection, so it converges for every ``e < 1``.

    Parameters
    ----------
    mean_anomaly_rad : array_like, shape (...)
        Mean anomaly M [rad], any range.
    e : float or array_like broadcastable to M
        Eccentricity, ``0 ≤ e < 1``.
    tol_rad : float
        Convergence on ``|M − (E − e sin E)|`` [rad] (default 1e-13).
    max_iter : int
        Iteration cap; on reaching it a :class:`~boresight.errors.ConvergenceWarning` gives the residual.

    Returns
    -------
    ndarray, shape (...)
        E [rad], in the same 2π turn as M (``E − M`` in ``[−e, e]``).
    """
    M, e = np.broadcast_arrays(as_float64(mean_anomaly_rad, "mean_anomaly_rad"), as_float64(e, "e"))
    if np.any(~np.isfinite(M)):
        raise InputError("solve_kepler: mean anomaly must be finite")
    if np.any(~(e >= 0.0) | ~(e < 1.0)):
        raise InputError(f"solve_kepler: eccentricity must satisfy 0 <= e < 1, got {np.unique(e)[:5]}")
    turns = np.round(M / (2.0 * np.pi))
    Mr = M - 2.0 * np.pi * turns  # in [-π, π]
    lo, hi = Mr - e, Mr + e
    E = np.where(
        e > 0.8, np.where(Mr >= 0, np.minimum(np.pi, hi), np.maximum(-np.pi, lo)), Mr + e * np.sin(Mr)
    )
    for _ in range(max_iter):
        f = E - e * np.sin(E) - Mr
        if np.all(np.abs(f) <= tol_rad):
            break
        lo = np.where(f < 0, E, lo)
        hi = np.where(f > 0, E, hi)
        E_new = E - f / (1.0 - e * np.cos(E))
        outside = (E_new <= lo) | (E_new >= hi)
        E = np.where(outside, 0.5 * (lo + hi), E_new)
    E = E - (E - e * np.sin(E) - Mr) / (1.0 - e * np.cos(E))  # one more step: quadratic, to round-off
    f = E - e * np.sin(E) - Mr
    worst = float(np.max(np.abs(f), initial=0.0))
    if worst > tol_rad:
        warnings.warn(
            f"solve_kepler: {max_iter} iterations left a residual of {worst:.3e} rad "
            f"(tolerance {tol_rad:.1e})",
            ConvergenceWarning,
            stacklevel=2,
        )
    return E + 2.0 * np.pi * turns


def j2_secular_rates(a_m, e, i_rad, *, gm=GM_EARTH_M3_S2, j2=J2_EARTH, r_eq_m=R_EQ_EARTH_M):
    """First-order secular J2 rates of the node, the perigee and the mean anomaly.

    [Vallado2013] Eq. (9-41) (Brouwer 1959, first order), with ``p = a (1 − e²)`` and the two-body
    mean motion ``n = √(μ/a³)``::

        dΩ/dt = −3/2 n J2 (R/p)² cos i
        dω/dt =  3/4 n J2 (R/p)² (4 − 5 sin² i)
        dM/dt =  n [1 + 3/4 J2 (R/p)² √(1 − e²) (2 − 3 sin² i)]

    Parameters
    ----------
    a_m : float or array_like
        Mean semi-major axis [m].
    e : float or array_like
        Mean eccentricity.
    i_rad : float or array_like
        Mean inclination to the equator of I [rad].
    gm, j2, r_eq_m : float
        Gravity constants (default [IERS2010]).

    Returns
    -------
    raan_dot, argp_dot, m_dot : ndarray
        [rad/s], broadcast shape of the inputs.
    """
    a = np.asarray(a_m, dtype=np.float64)
    e = np.asarray(e, dtype=np.float64)
    i = np.asarray(i_rad, dtype=np.float64)
    n = np.sqrt(gm / a**3)
    p = a * (1.0 - e**2)
    k = n * j2 * (r_eq_m / p) ** 2
    s2 = np.sin(i) ** 2
    raan_dot = -1.5 * k * np.cos(i)
    argp_dot = 0.75 * k * (4.0 - 5.0 * s2)
    m_dot = n + 0.75 * k * np.sqrt(1.0 - e**2) * (2.0 - 3.0 * s2)
    return raan_dot, argp_dot, m_dot


def sun_synchronous_inclination(altitude_m, e=0.0, *, gm=GM_EARTH_M3_S2, j2=J2_EARTH, r_eq_m=R_EQ_EARTH_M):
    """Inclination [rad] whose J2 node drift is 360° per tropical year (365.2422 days).

    Parameters
    ----------
    altitude_m : float or array_like
        Mean semi-major axis minus the equatorial radius ``r_eq_m`` [m].
    e : float or array_like
        Mean eccentricity.

    Returns
    -------
    ndarray or float
        Inclination [rad] (retrograde, > 90°); 475 km circular gives 97.31°.

    Raises
    ------
    InputError
        No sun-synchronous inclination exists (``|cos i| > 1``, e.g. above ~5970 km altitude).
    """
    a = r_eq_m + np.asarray(altitude_m, dtype=np.float64)
    if np.any(~(a > r_eq_m * 0.5)):
        raise InputError(f"sun_synchronous_inclination: implausible altitude {altitude_m!r} m")
    e = np.asarray(e, dtype=np.float64)
    n = np.sqrt(gm / a**3)
    k = 1.5 * n * j2 * (r_eq_m / (a * (1.0 - e**2))) ** 2
    cos_i = -SSO_RAAN_RATE_RAD_S / k
    if np.any(np.abs(cos_i) > 1.0):
        raise InputError(
            f"no sun-synchronous orbit at altitude {altitude_m!r} m, e = {e!r}: J2 drift too weak "
            "(|cos i| would exceed 1)"
        )
    out = np.arccos(cos_i)
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class KeplerOrbit:
    """Keplerian orbit with first-order secular J2 drift (the scenario generator).

    The elements are *mean* elements referred to the equator and x axis of I (GCRS axes, treated as
    inertial). Ω, ω and M drift linearly at :func:`j2_secular_rates` (``j2=False``: fixed ellipse,
    ``dM/dt = n``). Short-period J2 terms (a few km in LEO), drag, other harmonics and third bodies
    are not modelled: this is a scenario generator, not an orbit determination.

    Parameters
    ----------
    epoch : Epoch
        Time of the elements; ``t_s`` counts SI seconds from it.
    a_m : float
        Semi-major axis [m].
    e : float
        Eccentricity, ``0 ≤ e < 1`` (0: circular; then ω = 0 and ``m0_rad`` is the argument of latitude).
    i_rad, raan_rad, argp_rad, m0_rad : float
        Inclination, right ascension of the ascending node, argument of perigee, mean anomaly at
        the epoch [rad].
    j2 : bool
        Apply the secular J2 rates (default True).

    Notes
    -----
    ``position_velocity_I`` returns the exact time derivative of the position model as the velocity,
    drift terms included (``ṙ`` and ``r u̇`` with ``u̇ = dν/dt + dω/dt`` in the orbit plane, plus
    ``Ω̇ ẑ × r`` for the turning plane): it differs from the two-body velocity of the osculating
    ellipse by relative O(J2) ~ 1e-3, and it is what finite differences of the positions give.

    GCRS axes are used as if they were a fixed "mean of J2000" frame: the two differ by the 23 mas
    frame bias, irrelevant for a synthetic scenario; precession of the real equator (50"/yr) is not
    applied to the orbit plane.
    """

    epoch: Epoch
    a_m: float
    e: float = 0.0
    i_rad: float = 0.0
    raan_rad: float = 0.0
    argp_rad: float = 0.0
    m0_rad: float = 0.0
    j2: bool = True
    gm: float = GM_EARTH_M3_S2
    j2_coefficient: float = J2_EARTH
    r_eq_m: float = R_EQ_EARTH_M
    _rates: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if not isinstance(self.epoch, Epoch):
            raise InputError(f"KeplerOrbit: epoch must be an Epoch, got {type(self.epoch).__name__}")
        for name in ("a_m", "e", "i_rad", "raan_rad", "argp_rad", "m0_rad"):
            v = float(getattr(self, name))
            if not np.isfinite(v):
                raise InputError(f"KeplerOrbit: {name} must be finite, got {v}")
            object.__setattr__(self, name, v)
        if not 0.0 <= self.e < 1.0:
            raise InputError(f"KeplerOrbit: eccentricity must satisfy 0 <= e < 1, got {self.e}")
        if self.a_m * (1.0 - self.e) <= 0.5 * self.r_eq_m:
            raise InputError(
                f"KeplerOrbit: perigee radius {self.a_m * (1 - self.e):.1f} m is inside the Earth"
            )
        n = np.sqrt(self.gm / self.a_m**3)
        if self.j2:
            rates = tuple(
                float(x)
                for x in j2_secular_rates(
                    self.a_m, self.e, self.i_rad, gm=self.gm, j2=self.j2_coefficient, r_eq_m=self.r_eq_m
                )
            )
        else:
            rates = (0.0, 0.0, float(n))
        object.__setattr__(self, "_rates", rates)

    @classmethod
    def circular(cls, epoch, altitude_m, *, i_rad=None, raan_rad=0.0, arg_latitude_rad=0.0, j2=True):
        """Circular orbit at ``altitude_m`` above the equatorial radius; ``i_rad=None``: sun-synchronous."""
        if i_rad is None:
            i_rad = sun_synchronous_inclination(altitude_m)
        return cls(
            epoch, R_EQ_EARTH_M + float(altitude_m), 0.0, i_rad, raan_rad, 0.0, arg_latitude_rad, j2=j2
        )

    @property
    def raan_rate_rad_s(self):
        """dΩ/dt [rad/s]."""
        return self._rates[0]

    @property
    def argp_rate_rad_s(self):
        """dω/dt [rad/s]."""
        return self._rates[1]

    @property
    def mean_anomaly_rate_rad_s(self):
        """dM/dt [rad/s] (the anomalistic mean motion)."""
        return self._rates[2]

    @property
    def period_s(self):
        """Nodal period 2π / (dM/dt + dω/dt) [s]."""
        return 2.0 * np.pi / (self._rates[2] + self._rates[1])

    def position_velocity_I(self, t_s):
        """Position [m] and velocity [m/s] in I (GCRS axes), each ``(..., 3)``, at ``t_s`` (...) [s]."""
        t = as_float64(t_s, "t_s")
        if np.any(~np.isfinite(t)):
            raise InputError("KeplerOrbit: t_s must be finite")
        raan_dot, argp_dot, m_dot = self._rates
        a, e = self.a_m, self.e
        raan = self.raan_rad + raan_dot * t
        argp = self.argp_rad + argp_dot * t
        E = solve_kepler(self.m0_rad + m_dot * t, e)
        cos_E, sin_E = np.cos(E), np.sin(E)
        one_m_ecos = 1.0 - e * cos_E
        r = a * one_m_ecos
        sq = np.sqrt(1.0 - e * e)
        nu = np.arctan2(sq * sin_E, cos_E - e)  # true anomaly
        r_dot = a * e * sin_E * m_dot / one_m_ecos
        nu_dot = m_dot * sq / one_m_ecos**2  # dν/dM = √(1−e²)/(1 − e cos E)²
        u = argp + nu
        u_dot = argp_dot + nu_dot
        cu, su = np.cos(u), np.sin(u)
        cO, sO = np.cos(raan), np.sin(raan)
        ci, si = np.cos(self.i_rad), np.sin(self.i_rad)
        # unit vectors of the node line and of the in-plane normal to it, in I
        p_hat = np.stack([cO, sO, np.zeros_like(cO)], axis=-1)
        q_hat = np.stack([-sO * ci, cO * ci, np.broadcast_to(si, cO.shape)], axis=-1)
        e_r = cu[..., None] * p_hat + su[..., None] * q_hat
        e_t = -su[..., None] * p_hat + cu[..., None] * q_hat
        r_I = r[..., None] * e_r
        v_I = r_dot[..., None] * e_r + (r * u_dot)[..., None] * e_t
        # turning of the orbit plane about z: Ω̇ ẑ × r
        v_I = v_I + raan_dot * np.stack([-r_I[..., 1], r_I[..., 0], np.zeros_like(r)], axis=-1)
        return r_I, v_I


# ----------------------------------------------------------------------------------------------
# TLE / SGP4


def _rot3(angle):
    """Passive rotation about z, ``(..., 3, 3)``: ``v_new = R3(angle) @ v_old``."""
    c, s = np.cos(angle), np.sin(angle)
    z, o = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([c, s, z], -1), np.stack([-s, c, z], -1), np.stack([z, z, o], -1)], -2)


def teme_to_gcrs_matrix(epoch, t_s, *, dut1_s=0.0):
    """Rotation ``C_IT`` with ``r_GCRS = C_IT @ r_TEME`` at ``t_s`` after ``epoch``, ``(..., 3, 3)``.

    TEME → pseudo-Earth-fixed by GMST 1982 [Vallado2006] App. C (the sgp4 convention), then
    Earth-fixed → GCRS by the IAU 2006/2000A CIO-based chain (``erfa.c2i06a``, ``erfa.era00``).
    Polar motion cancels exactly between the two legs, which leaves
    ``C_IT = C_CIRS→GCRS @ R3(GMST82 − ERA)``: the same result as astropy's ``TEME → ITRS → GCRS``.

    Parameters
    ----------
    epoch : Epoch
    t_s : array_like, shape (...)
        Seconds after ``epoch``.
    dut1_s : float
        UT1 − UTC [s]; enters only through the slow drift of GMST82 − ERA (precession in right
        ascension, 1.5e-12 rad/s), so the default 0 costs < 1e-12 rad.

    Notes
    -----
    The TEME z axis is the true pole of IAU 1980 nutation as sgp4 approximates it; measuring its x
    axis from the CIO-based chain differs from the classical IAU 1976/1980 route (equation of the
    equinoxes, nutation, precession, frame bias) by tens of mas (~1 m at 7000 km), far below SGP4's
    own km-level model error. The slow rotation of ``C_IT`` itself (< 1e-11 rad/s) is not added to
    the velocity (< 1e-4 m/s).
    """
    import erfa

    tt1, tt2 = epoch.jd(t_s, "TT")
    ut1, ut2 = epoch.jd(t_s, "UT1", dut1_s=dut1_s)
    angle = erfa.gmst82(ut1, ut2) - erfa.era00(ut1, ut2)
    c2i = erfa.c2i06a(tt1, tt2)  # r_CIRS = c2i @ r_GCRS
    return np.swapaxes(c2i, -1, -2) @ _rot3(angle)


class TLEOrbit:
    """Orbit from a two-line element set through ``sgp4``, in GCRS axes.

    Parameters
    ----------
    line1, line2 : str
        The TLE lines.
    epoch : Epoch, optional
        Time origin of ``t_s``; default the TLE epoch (UTC).
    dut1_s : float
        UT1 − UTC [s] (see :func:`teme_to_gcrs_matrix`; the default 0 is harmless).

    Notes
    -----
    sgp4 is run with the WGS72 constants and "improved" operation mode (the library default, which
    reproduces its published verification vectors), on UTC Julian dates (``sgp4_array``). Its
    TEME output is rotated by :func:`teme_to_gcrs_matrix`. A TLE carries km-level errors after a day
    or so; the frame conversion adds < 1 m.
    """

    def __init__(self, line1, line2, *, epoch=None, dut1_s=0.0):
        from sgp4.api import Satrec

        try:
            self._sat = Satrec.twoline2rv(str(line1), str(line2))
        except (ValueError, IndexError) as exc:
            raise InputError(f"TLEOrbit: malformed TLE: {exc}") from None
        if self._sat.error:
            raise InputError(f"TLEOrbit: sgp4 rejected the TLE (error {self._sat.error})")
        self.line1, self.line2 = str(line1), str(line2)
        self.tle_epoch = Epoch(self._sat.jdsatepoch, self._sat.jdsatepochF, "UTC")
        self.epoch = self.tle_epoch if epoch is None else epoch
        self.dut1_s = float(dut1_s)

    def position_velocity_TEME(self, t_s):
        """sgp4's TEME position [m] and velocity [m/s], each ``(..., 3)``, at ``t_s`` (...) [s].

        Raises
        ------
        DataRangeError
            sgp4 reports an error (decayed, eccentricity out of range ...) at some time: the first one
            is named with its time.
        """
        from sgp4.api import SGP4_ERRORS

        t = as_float64(t_s, "t_s")
        jd1, jd2 = self.epoch.jd(t, "UTC")
        jd1, jd2 = np.broadcast_arrays(np.asarray(jd1, dtype=np.float64), np.asarray(jd2, dtype=np.float64))
        flat1, flat2 = np.ascontiguousarray(jd1.ravel()), np.ascontiguousarray(jd2.ravel())
        err, r, v = self._sat.sgp4_array(flat1, flat2)
        if np.any(err):
            k = int(np.flatnonzero(err)[0])
            code = int(err[k])
            when = Epoch(float(flat1[k]), float(flat2[k]), "UTC").iso(3)
            raise DataRangeError(
                f"TLE {self._sat.satnum_str}: sgp4 error {code} at t = {float(t.ravel()[k]):.3f} s ({when}): "
                f"{SGP4_ERRORS.get(code, 'unknown error')}; {int(np.count_nonzero(err))} of {err.size} "
                "times failed - use a TLE with an epoch closer to these times"
            )
        shape = (*t.shape, 3)
        return r.reshape(shape) * 1e3, v.reshape(shape) * 1e3

    def position_velocity_I(self, t_s):
        """Position [m] and velocity [m/s] in I (GCRS axes), each ``(..., 3)``, at ``t_s`` (...) [s]."""
        r_T, v_T = self.position_velocity_TEME(t_s)
        C_IT = teme_to_gcrs_matrix(self.epoch, t_s, dut1_s=self.dut1_s)
        return (C_IT @ r_T[..., None])[..., 0], (C_IT @ v_T[..., None])[..., 0]
