"""Apparent star directions seen from the spacecraft: parallax, light deflection, aberration.

Policy (docs/reliability.md §18; to be stated in ``docs/conventions.md``)
----------------------------------------------------------------
1. Catalog directions are ICRS (BCRS) unit vectors at the **catalog epoch** (Gaia DR3 J2016.0,
   Hipparcos J1991.25, user CSV as declared).
2. **Proper motion** to the epoch of observation with erfa ``pmsafe``
   (:func:`boresight.sky.propermotion.propagate`); stars without proper motion are left unmoved
   and flagged, and the count travels with the result.
3. **Parallax** from the spacecraft's barycentric position, where the parallax is known
   (Barnard's star: up to 0.55"; distant stars: nothing).
4. **Light deflection** by the Sun (erfa ``ldsun``; 4.07 mas at 90° elongation, 1.75" at the limb),
   on by default so that the result matches IAU/SOFA (and astropy's) apparent place.
5. **Aberration** for the total observer velocity: the Earth's barycentric velocity (erfa ``epv00``
   at TDB, ≤ 20.6" annual aberration) plus the spacecraft velocity in GCRS (input; ≤ v/c, ~5.1"
   in LEO), combined in one relativistic step, erfa ``ab`` with ``v = (v_E + v_sc)/c`` and
   ``bm1 = sqrt(1 − |v|²)``. This is the SOFA ``apcs``/``atciqz`` construction that astropy also
   uses; a sequential relativistic composition (Earth first, then the spacecraft boost) differs
   from it by terms of order ``|v_E||v_sc|/c² ≲ 0.5 mas``, below the accuracy goal, and would no
   longer agree with the IAU reference implementation, so the sum is used.

The result is the **apparent direction in GCRS axes** (frame letter I). Both the telescope and the
star trackers observe apparent directions, so the calibration compares apparent to apparent:
every consumer of catalog stars (tracker simulation, telescope simulation, star identification,
the estimators) takes directions from :func:`apparent_directions` (one time) or
:func:`apparent_directions_per_star` (one time per star, e.g. each TDI transit); nobody applies
aberration a second time or skips it (a 20" error either way).
"""

from dataclasses import dataclass

import numpy as np

from .._checks import as_float64, check_finite
from ..constants import MAS, SPEED_OF_LIGHT_M_S
from ..errors import InputError
from .propermotion import propagate, propagate_to

__all__ = [
    "AU_M",
    "ApparentResult",
    "ObserverState",
    "ObserverTimes",
    "aberrate",
    "apparent_directions",
    "apparent_directions_per_star",
    "apparent_from_natural",
    "observer_state",
]

AU_M = 149_597_870_700.0
"""Astronomical unit [m] (IAU 2012 Resolution B2; erfa ``DAU``)."""

_DAY_S = 86400.0


@dataclass(frozen=True)
class ObserverState:
    """Barycentric state of the observer at one or more times (shapes (..., 3) and (...)).

    Attributes
    ----------
    pos_bary_au : ndarray, shape (..., 3)
        Observer position relative to the solar-system barycentre [au], BCRS/ICRS axes.
    v_over_c : ndarray, shape (..., 3)
        Observer barycentric velocity over the speed of light (Earth + spacecraft).
    bm1 : ndarray, shape (...)
        Reciprocal Lorentz factor ``sqrt(1 − |v/c|²)``.
    sun_to_obs : ndarray, shape (..., 3)
        Unit vector from the Sun to the observer.
    sun_dist_au : ndarray, shape (...)
        Sun–observer distance [au].
    """

    pos_bary_au: np.ndarray
    v_over_c: np.ndarray
    bm1: np.ndarray
    sun_to_obs: np.ndarray
    sun_dist_au: np.ndarray

    def take(self, index):
        """The states at ``index`` (integers into the leading axis): one per star from one per time.

        Examples
        --------
        >>> from boresight.frames import Epoch
        >>> from boresight.sky import observer_state
        >>> state = observer_state(Epoch.from_iso("2026-03-20T00:00:00"), [0.0, 60.0, 120.0])
        >>> state.take([0, 2]).v_over_c.shape
        (2, 3)
        """
        return ObserverState(
            pos_bary_au=self.pos_bary_au[index],
            v_over_c=self.v_over_c[index],
            bm1=self.bm1[index],
            sun_to_obs=self.sun_to_obs[index],
            sun_dist_au=self.sun_dist_au[index],
        )


@dataclass(frozen=True)
class ApparentResult:
    """Apparent directions of catalog stars.

    Attributes
    ----------
    u_I : ndarray, shape (N, 3)
        Apparent unit vectors in GCRS axes, as seen from the spacecraft.
    pm_applied : ndarray of bool, shape (N,)
        False where the star was not moved for lack of a proper motion.
    n_unmoved : int
        Count of such stars (report it).
    reason : str
        The catalog's reason for missing proper motions ("" if none).
    """

    u_I: np.ndarray
    pm_applied: np.ndarray
    n_unmoved: int
    reason: str


def _optional_vec(x, name, shape):
    if x is None:
        return np.zeros((*shape, 3))
    arr = as_float64(x, name, (3,))
    check_finite(arr, name)
    return arr


def observer_state(epoch, t_s=0.0, pos_I_m=None, vel_I_m_s=None):
    """Barycentric position and velocity of a spacecraft from erfa ``epv00`` plus its GCRS state.

    Parameters
    ----------
    epoch : boresight.frames.time.Epoch
        Reference epoch.
    t_s : float or array_like, shape (...)
        Elapsed SI seconds after ``epoch`` (TDB is used for the ephemeris).
    pos_I_m : array_like, shape (..., 3), optional
        Spacecraft position relative to the geocentre in GCRS [m] (default: the geocentre; the
        effect is a 4e-5 au shift, < 0.01 mas of deflection and parallax for LEO).
    vel_I_m_s : array_like, shape (..., 3), optional
        Spacecraft velocity in GCRS [m/s] (default 0: only annual aberration).

    Returns
    -------
    ObserverState
        Broadcast over ``t_s`` and the spacecraft state.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.frames import Epoch
    >>> from boresight.sky import observer_state
    >>> state = observer_state(Epoch.from_iso("2026-03-20T00:00:00"))
    >>> print(f"{np.linalg.norm(state.pos_bary_au):.4f} au, v/c = {np.linalg.norm(state.v_over_c):.3e}")
    0.9982 au, v/c = 9.981e-05
    """
    t = np.asarray(t_s, dtype=np.float64)
    if not np.all(np.isfinite(t)):
        raise InputError("t_s has non-finite values; pass finite seconds after the epoch")
    jd1, jd2 = epoch.jd(t, "TDB")
    return _observer_state_tdb(np.asarray(jd1, dtype=np.float64), np.asarray(jd2, dtype=np.float64), pos_I_m,
                               vel_I_m_s)  # fmt: skip


def _observer_state_tdb(jd1, jd2, pos_I_m, vel_I_m_s):
    """:func:`observer_state` at the TDB dates (jd1, jd2)."""
    import erfa

    pvh, pvb = erfa.epv00(jd1, jd2)
    t = jd1
    pos = _optional_vec(pos_I_m, "pos_I_m", t.shape)
    vel = _optional_vec(vel_I_m_s, "vel_I_m_s", t.shape)
    pos_bary = pvb["p"] + pos / AU_M
    v_c = (pvb["v"] * (AU_M / _DAY_S) + vel) / SPEED_OF_LIGHT_M_S
    v2 = np.einsum("...i,...i->...", v_c, v_c)
    if np.any(v2 >= 1.0):
        raise InputError("observer velocity reaches the speed of light; vel_I_m_s must be in m/s")
    helio = pvh["p"] + pos / AU_M
    dist = np.linalg.norm(helio, axis=-1)
    return ObserverState(
        pos_bary_au=pos_bary,
        v_over_c=v_c,
        bm1=np.sqrt(1.0 - v2),
        sun_to_obs=helio / dist[..., None],
        sun_dist_au=dist,
    )


def aberrate(u_I, v_over_c, sun_dist_au=1.0):
    """Relativistic aberration of natural directions (erfa ``ab``).

    Parameters
    ----------
    u_I : array_like, shape (..., 3)
        Natural (BCRS) unit vectors.
    v_over_c : array_like, shape (..., 3)
        Observer barycentric velocity over c; broadcasts against ``u_I``.
    sun_dist_au : float or array_like, shape (...)
        Sun–observer distance [au] for ``ab``'s solar-potential term (≤ 0.4 µas).

    Returns
    -------
    ndarray, shape (..., 3)
        Apparent (proper) unit vectors.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.constants import ARCSEC
    >>> from boresight.sky import aberrate
    >>> u = aberrate([1.0, 0.0, 0.0], [0.0, 1e-4, 0.0])  # light from x, observer moving along y
    >>> print(f"{np.arcsin(u[1]) / ARCSEC:.4f} arcsec toward the motion")
    20.6265 arcsec toward the motion
    """
    import erfa

    u = as_float64(u_I, "u_I", (3,))
    v = as_float64(v_over_c, "v_over_c", (3,))
    bm1 = np.sqrt(1.0 - np.einsum("...i,...i->...", v, v))
    return erfa.ab(u, v, np.asarray(sun_dist_au, dtype=np.float64), bm1)


def apparent_from_natural(u_I, state, parallax_mas=None, *, deflection=True):
    """Apply parallax, solar light deflection and aberration to BCRS directions.

    Parameters
    ----------
    u_I : array_like, shape (N, 3)
        Barycentric unit vectors at the observation epoch (after proper motion).
    state : ObserverState
        Observer state, broadcastable to (N,) (one time, or one per star).
    parallax_mas : array_like, shape (N,), optional
        Parallax [mas]; 0 or NaN for distant stars (no parallax shift).
    deflection : bool
        Include the Sun's light deflection (erfa ``ldsun``; default True, see module Notes).

    Returns
    -------
    ndarray, shape (N, 3)
        Apparent unit vectors in GCRS axes.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.frames import Epoch
    >>> from boresight.sky import apparent_from_natural, observer_state
    >>> state = observer_state(Epoch.from_iso("2026-03-20T00:00:00"))
    >>> u = apparent_from_natural(np.array([[0.0, 0.0, 1.0]]), state)
    >>> print(f"{np.degrees(np.arccos(u[0, 2])) * 3600:.3f} arcsec from the natural direction")
    18.891 arcsec from the natural direction
    """
    import erfa

    p = as_float64(u_I, "u_I", (3,))
    if parallax_mas is not None:
        px = np.asarray(parallax_mas, dtype=np.float64)
        px = np.where(np.isfinite(px) & (px > 0.0), px, 0.0) * MAS
        p = p - px[..., None] * state.pos_bary_au
        p = p / np.linalg.norm(p, axis=-1, keepdims=True)
    if deflection:
        p = erfa.ldsun(p, state.sun_to_obs, state.sun_dist_au)
    return erfa.ab(p, state.v_over_c, state.sun_dist_au, state.bm1)


def apparent_directions(
    catalog, epoch, t_s=0.0, *, pos_I_m=None, vel_I_m_s=None, indices=None, deflection=True
):
    """The whole chain for many stars at one time: proper motion, parallax, deflection, aberration.

    Parameters
    ----------
    catalog : Catalog
        Star catalog (ICRS, catalog epoch).
    epoch : boresight.frames.time.Epoch
        Reference epoch.
    t_s : float
        Observation time, SI seconds after ``epoch``.
    pos_I_m, vel_I_m_s : array_like, shape (3,), optional
        Spacecraft GCRS position [m] and velocity [m/s] at that time (default: geocentre at rest).
    indices : array_like of int, shape (N,), optional
        Catalog rows (default: all).
    deflection : bool
        Include solar light deflection (default True).

    Returns
    -------
    ApparentResult
        Apparent GCRS unit vectors ``(N, 3)`` plus the proper-motion flags and count.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.frames import Epoch
    >>> from boresight.sky import Catalog, apparent_directions
    >>> cat = Catalog(u_I=np.array([[0.0, 0.0, 1.0]]), mag=np.array([5.0]), pm_ra_cosdec_mas_yr=np.zeros(1),
    ...            pm_dec_mas_yr=np.zeros(1), parallax_mas=np.zeros(1), ids=np.array([1]), epoch_jyear=2016.0)
    >>> res = apparent_directions(cat, Epoch.from_iso("2026-03-20T00:00:00"))
    >>> res.u_I.shape
    (1, 3)
    >>> print(f"{np.degrees(np.arccos(res.u_I[0, 2])) * 3600:.3f} arcsec from the catalog direction")
    18.891 arcsec from the catalog direction
    """
    if np.ndim(t_s) != 0:
        raise InputError(
            f"expected a scalar t_s, got shape {np.shape(t_s)}; use apparent_directions_per_star"
        )
    for name, x in (("pos_I_m", pos_I_m), ("vel_I_m_s", vel_I_m_s)):
        if x is not None and np.shape(x) != (3,):
            raise InputError(f"expected {name} of shape (3,), got {np.shape(x)}")
    pm = propagate(catalog, epoch, t_s, indices=indices)
    state = observer_state(epoch, t_s, pos_I_m, vel_I_m_s)
    u = apparent_from_natural(pm.u_I, state, pm.parallax_mas, deflection=deflection)
    return ApparentResult(u_I=u, pm_applied=pm.pm_applied, n_unmoved=pm.n_unmoved, reason=pm.reason)


def apparent_directions_per_star(
    catalog, indices, epoch, t_s, *, pos_I_m=None, vel_I_m_s=None, deflection=True, time_index=None
):
    """The whole chain with one observation time per star (e.g. each TDI transit), vectorised.

    Parameters
    ----------
    catalog : Catalog
        Star catalog.
    indices : array_like of int, shape (N,)
        Catalog rows; a star may appear several times (several transits).
    epoch : boresight.frames.time.Epoch
        Reference epoch.
    t_s : array_like, shape (N,), or (T,) with ``time_index``
        Observation time of each entry [s after ``epoch``].
    pos_I_m, vel_I_m_s : array_like, shape (N, 3), or (T, 3) with ``time_index``, optional
        Spacecraft GCRS position [m] and velocity [m/s] at each entry's time.
    deflection : bool
        Include solar light deflection (default True).
    time_index : array_like of int, shape (N,), optional
        Entry k is seen at ``t_s[time_index[k]]`` from the spacecraft state of that row: ``t_s``,
        ``pos_I_m`` and ``vel_I_m_s`` then hold one row per observation time (e.g. per transit,
        with several candidate stars each), and the time scales (erfa ``dtdb``), the Earth's
        ephemeris (erfa ``epv00``) and the observer state are computed once per time instead of
        once per entry. Every step is elementwise, so the result is bit for bit that of passing
        the per-entry times and states.

    Returns
    -------
    ApparentResult
        Apparent GCRS unit vectors ``(N, 3)``, flags and count.

    Examples
    --------
    >>> import numpy as np
    >>> from boresight.frames import Epoch
    >>> from boresight.sky import Catalog, apparent_directions_per_star
    >>> cat = Catalog(u_I=np.array([[0.0, 0.0, 1.0]]), mag=np.array([5.0]), pm_ra_cosdec_mas_yr=np.zeros(1),
    ...            pm_dec_mas_yr=np.zeros(1), parallax_mas=np.zeros(1), ids=np.array([1]), epoch_jyear=2016.0)
    >>> epoch = Epoch.from_iso("2026-03-20T00:00:00")
    >>> res = apparent_directions_per_star(cat, [0, 0], epoch, [0.0, 3600.0])  # one star seen twice
    >>> print(f"{np.degrees(np.arccos(res.u_I[0] @ res.u_I[1])) * 3600:.4f} arcsec in an hour")
    0.0151 arcsec in an hour
    """
    idx = np.asarray(indices, dtype=np.intp)
    if idx.ndim != 1:
        raise InputError(f"expected indices of shape (N,), got {idx.shape}")
    t = as_float64(t_s, "t_s")
    if time_index is None:
        ti, n_t = None, idx.size
    else:
        ti = np.asarray(time_index)
        if ti.shape != idx.shape or not (ti.size == 0 or np.issubdtype(ti.dtype, np.integer)):
            raise InputError(f"expected integer time_index of shape {idx.shape}, got {ti.dtype} {ti.shape}")
        ti = ti.astype(np.intp, copy=False)
        if t.ndim != 1:
            raise InputError(f"expected t_s of shape (T,) with time_index, got {t.shape}")
        n_t = t.size
        if ti.size and (ti.min() < 0 or ti.max() >= n_t):
            raise InputError(
                f"time_index must index the {n_t} times in t_s, got values in [{ti.min()}, {ti.max()}]"
            )
    if t.shape != (n_t,):
        raise InputError(f"expected t_s of shape {(n_t,)}, got {t.shape}")
    for name, x in (("pos_I_m", pos_I_m), ("vel_I_m_s", vel_I_m_s)):
        if x is not None and np.shape(x) != (n_t, 3):
            raise InputError(f"expected {name} of shape ({n_t}, 3), got {np.shape(x)}")
    if ti is None:
        pm = propagate(catalog, epoch, t, indices=idx)
        state = observer_state(epoch, t, pos_I_m, vel_I_m_s)
        u = apparent_from_natural(pm.u_I, state, pm.parallax_mas, deflection=deflection)
        return ApparentResult(u_I=u, pm_applied=pm.pm_applied, n_unmoved=pm.n_unmoved, reason=pm.reason)
    return ObserverTimes(epoch, t, pos_I_m, vel_I_m_s).apparent(catalog, idx, ti, deflection=deflection)


class ObserverTimes:
    """TDB dates and observer states at T times, each computed once (erfa ``dtdb`` and ``epv00`` per time).

    :meth:`apparent` gives the apparent directions of stars seen at any of these times, bit for bit
    those of :func:`apparent_directions_per_star` with the per-star times (every step is elementwise).
    """

    def __init__(self, epoch, t_s, pos_I_m=None, vel_I_m_s=None):
        t = np.asarray(t_s, dtype=np.float64)
        if not np.all(np.isfinite(t)):
            raise InputError("t_s has non-finite values; pass finite seconds after the epoch")
        jd1, jd2 = epoch.jd(t, "TDB")
        self.jd1, self.jd2 = np.asarray(jd1, dtype=np.float64), np.asarray(jd2, dtype=np.float64)
        self.state = _observer_state_tdb(self.jd1, self.jd2, pos_I_m, vel_I_m_s)

    def apparent(self, catalog, indices, time_index, *, deflection=True):
        """Apparent directions of catalog rows ``indices`` (N,), row k seen at time ``time_index[k]``.

        Examples
        --------
        >>> import numpy as np
        >>> from boresight.frames import Epoch
        >>> from boresight.sky import Catalog, apparent_directions_per_star
        >>> from boresight.sky.aberration import ObserverTimes
        >>> cat = Catalog(u_I=np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]), mag=np.array([5.0, 6.0]),
        ...            pm_ra_cosdec_mas_yr=np.zeros(2), pm_dec_mas_yr=np.zeros(2), parallax_mas=np.zeros(2),
        ...            ids=np.array([1, 2]), epoch_jyear=2016.0)
        >>> epoch = Epoch.from_iso("2026-03-20T00:00:00")
        >>> u = ObserverTimes(epoch, [0.0, 60.0]).apparent(cat, np.array([0, 1, 1]), np.array([0, 0, 1])).u_I
        >>> ref = apparent_directions_per_star(cat, [0, 1, 1], epoch, [0.0, 0.0, 60.0]).u_I
        >>> bool(np.array_equal(u, ref))
        True
        """
        ti = time_index
        pm = propagate_to(catalog, indices, lambda k: (self.jd1[ti[k]], self.jd2[ti[k]]))
        u = apparent_from_natural(pm.u_I, self.state.take(ti), pm.parallax_mas, deflection=deflection)
        return ApparentResult(u_I=u, pm_applied=pm.pm_applied, n_unmoved=pm.n_unmoved, reason=pm.reason)
