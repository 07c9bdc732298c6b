"""Ground reference points of a polygon and their TDI registration on the telescope CCD ([SB] Sec. 7).

[SB] Sec. 7: the alignment found on the "cold" sky is checked on "warm" Earth passes over polygons
"with some well-known (strong) points", by "the precise tie to the time moments t_s appearing at the
electronic images of the polygon's reference points on the electronic photo-frame".

Reference-point files
---------------------
The surveyed points of a run are the file ``ground_points.csv`` (WGS84 geodetic ``id,height_m,lat_deg,
lon_deg``; docs/formats.md), written and read by :mod:`boresight.io.ground_files` only: the run writer
writes :class:`ReferencePoints`; a scenario's ``[polygon] points_csv`` (a file of that format) is read
by :func:`boresight.jobs.simulate.simulate_to_dir` and handed to the simulation
(:func:`boresight.simulation.run.simulate`, ``points=``). This module holds no file code.

Apparent direction of a ground point (the one model, used by the program and by the estimators)
---------------------------------------------------------------------------------------------------
At reception time t the spacecraft is at ``r(t)``, ``v(t)`` (GCRS). The point's GCRS position and
velocity are ``X_I = C_EIᵀ X_E``, ``Ẋ_I = C_EIᵀ (ω⊕ × X_E)``. Light time: ``τ = |X_I(t − τ) − r(t)| / c``
with ``X_I(t − τ) ≈ X_I(t) − τ Ẋ_I`` (error ~ ω⊕² τ² R ≈ 1e-7 m), two fixed-point steps
(τ ≈ 1.6 ms at 475 km: the point moves ~0.7 m, ~0.3"). Then the relativistic aberration of the
spacecraft velocity relative to the GCRS (erfa ``ab`` through :func:`boresight.sky.aberration.aberrate`,
v/c ≈ 2.5e-5, up to ~5.2", ~12 m on the ground at 475 km). The Earth's barycentric velocity does
*not* enter: the points are given in the geocentric frame and the light path is computed there.

TDI registration
----------------
As for stars (:func:`boresight.instruments.register_transits`, whose Newton crossing solver is
reused): t_s is when the image reaches the readout line. The image of a ground point moves because
the telescope turns *and* because the direction to the point turns in I at ``ω_los = u × u̇``
(~0.8°/s); both are one effective rate ``ω_S − C_SI ω_los`` in
:func:`~boresight.instruments.ccd_velocity` (since ``u̇_S = u_S × (ω_S − ω_los,S)``). The exact
position comes from the exact apparent direction at each iterate, so the solved crossing is exact
to ``tol_s``; the rate only steers the iteration. The drift across columns over the accumulation is
the residual cross-column image motion (:mod:`boresight.instruments.image_motion`).

Losses, in order: ``cloud`` (a point under cloud, probability ``cloud_fraction``), ``no_crossing``,
``off_chip``, ``gap``. Noise: centroid σ (1σ per axis) as column noise ``σ f / pitch`` px and timing
noise ``σ f / ẋ3`` s; drift noise ``drift_sigma_px``; the point's true position differs from its
surveyed coordinates by an isotropic ``position_sigma_m``. Draws have a fixed layout over all
candidates (cloud uniform, then 3 × n normals, then 3 × n position normals).
"""

from dataclasses import dataclass, field

import numpy as np

from .._checks import as_float64, check_finite
from ..attitude import rotate
from ..constants import ARCSEC, DEG
from ..errors import InputError
from ..frames import itrs_from_geodetic
from ..instruments import IN_GAP, OFF_CHIP, ON_CHIP, TelescopeGeometry, ccd_velocity, pixel_from_ccd
from ..instruments.tdi import solve_readout_x3
from ..sky.ground_direction import ground_line_of_sight_I

__all__ = [
    "GROUND_LOSS_REASONS",
    "GroundRegistrations",
    "GroundTruth",
    "ReferencePoints",
    "polygon_reference_points",
    "register_ground_points",
    "transit_time_guess",
]

GROUND_LOSS_REASONS = ("cloud", "no_crossing", "off_chip", "gap")
"""Reasons a reference point is not registered, in the order they are tested."""


@dataclass(frozen=True)
class ReferencePoints:
    """Surveyed polygon reference points (WGS84), arrays of shape (n,).

    Attributes
    ----------
    id : ndarray of int
    lat, lon : ndarray
        Geodetic latitude and east longitude [rad].
    height : ndarray
        Height above the ellipsoid [m].
    """

    id: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    height: np.ndarray

    def __post_init__(self):
        ids = np.atleast_1d(np.asarray(self.id))
        arrs = [np.atleast_1d(as_float64(getattr(self, n), n)) for n in ("lat", "lon", "height")]
        if not (ids.ndim == 1 and all(a.shape == ids.shape for a in arrs)):
            raise InputError(
                f"ReferencePoints: id, lat, lon, height must share one shape (n,), got {ids.shape},"
                f" {[a.shape for a in arrs]}"
            )
        if ids.size and not np.issubdtype(ids.dtype, np.integer):
            raise InputError(f"ReferencePoints: ids must be integers, got dtype {ids.dtype}")
        if np.unique(ids).size != ids.size:
            raise InputError("ReferencePoints: ids must be unique")
        for n, a in zip(("lat", "lon", "height"), arrs, strict=True):
            check_finite(a, n, components=0)
        if np.any(np.abs(arrs[0]) > 90.0 * DEG):
            raise InputError("ReferencePoints: latitudes must be in [-pi/2, pi/2] rad (use constants.DEG)")
        object.__setattr__(self, "id", ids.astype(np.int64))
        for n, a in zip(("lat", "lon", "height"), arrs, strict=True):
            object.__setattr__(self, n, a)

    def __len__(self):
        return int(self.id.size)

    def r_E(self):
        """ITRS positions [m], shape (n, 3)."""
        return itrs_from_geodetic(self.lat, self.lon, self.height)


# --- reference points of a programmed pass ----------------------------------------------------------
def polygon_reference_points(program, rng, n, *, half_width_m, height_sigma_m=0.0, first_id=1):
    """Seeded random reference points over the strip of a programmed pass.

    Points are spread uniformly in time of the programmed interval (along the strip) and uniformly
    in ``[−half_width_m, half_width_m]`` across it (east-north tangent plane of the footprint),
    at the strip height plus ``height_sigma_m`` Gaussian relief.

    Returns
    -------
    ReferencePoints
    """
    from ..frames import C_HE, geodetic_from_itrs

    scan = program.scan
    t = scan.t_start_s + rng.uniform(0.05, 0.95, n) * scan.duration_s
    cross = rng.uniform(-1.0, 1.0, n) * float(half_width_m)
    dh = rng.standard_normal(n) * float(height_sigma_m)
    G = program.target_E(t)
    G2 = program.target_E(t + 1e-3)
    g = geodetic_from_itrs(G)
    H = C_HE(g.lat, g.lon)  # rows up, east, north
    along = G2 - G
    along -= np.einsum("ni,ni->n", along, H[:, 0])[:, None] * H[:, 0]
    along /= np.linalg.norm(along, axis=-1, keepdims=True)
    side = np.cross(H[:, 0], along)
    P = G + cross[:, None] * side
    gp = geodetic_from_itrs(P)
    return ReferencePoints(
        id=first_id + np.arange(n, dtype=np.int64), lat=gp.lat, lon=gp.lon, height=scan.height + dh
    )


def transit_time_guess(program, X_E, *, n_grid=None):
    """Approximate time [s] at which each point is nearest the programmed footprint, shape (n,).

    The footprint track is sampled at the program knots; the nearest knot is refined by a parabola
    through its neighbours. Good to a fraction of a second: a start for the crossing solver.
    """
    t = program.t_knots if n_grid is None else np.linspace(*program.t_range, int(n_grid))
    G = program.target_E(t)
    X = np.asarray(X_E, dtype=np.float64)
    d2 = np.sum((X[:, None, :] - G[None, :, :]) ** 2, axis=-1)
    k = np.clip(np.argmin(d2, axis=1), 1, t.size - 2)
    rows = np.arange(X.shape[0])
    a, b, c = d2[rows, k - 1], d2[rows, k], d2[rows, k + 1]
    denom = a - 2 * b + c
    shift = np.where(denom > 0, 0.5 * (a - c) / np.where(denom > 0, denom, 1.0), 0.0)
    return t[k] + np.clip(shift, -1.0, 1.0) * (t[1] - t[0])


# --- registration -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class GroundTruth:
    """Exact values behind the ground registrations (same order).

    ``t_s``, ``t_enter_s`` [s], ``column_px``, ``drift_px``, ``x_V_m`` (n, 2) [m], ``range_m`` and the
    true ITRS positions ``X_E`` (n, 3) [m] of the registered points.
    """

    t_s: np.ndarray
    t_enter_s: np.ndarray
    column_px: np.ndarray
    drift_px: np.ndarray
    x_V_m: np.ndarray
    range_m: np.ndarray
    X_E: np.ndarray


@dataclass(frozen=True)
class GroundRegistrations:
    """Measured registrations of reference points, sorted by measured t_s, truth kept apart.

    Attributes
    ----------
    point_index : ndarray of int, shape (n,)
        Index into the :class:`ReferencePoints` given.
    point_id : ndarray of int, shape (n,)
        The points' ids.
    t_s, chip, column_px, drift_px : ndarray, shape (n,)
        Measured registration time [s], chip index, column and drift [px], as for stars.
    sigma_rad : float
        Centroid noise used (1σ per axis) [rad].
    truth : GroundTruth
    lost : dict
        Candidates lost per reason (:data:`GROUND_LOSS_REASONS`).
    n_candidates : int
        ``n_candidates == len(self) + sum(lost.values())``.
    """

    point_index: np.ndarray
    point_id: np.ndarray
    t_s: np.ndarray
    chip: np.ndarray
    column_px: np.ndarray
    drift_px: np.ndarray
    sigma_rad: float
    truth: GroundTruth
    lost: dict = field(default_factory=dict)
    n_candidates: int = 0

    def __len__(self):
        return int(self.point_index.size)


def _ground_state(geometry, q_SI, omega_SI_S, orbit, epoch, X_E, eop):
    """state(i, t) → (x_V (n, 2), ẋ_V (n, 2), range (n,)) of points i at times t."""

    def state(i, t, with_range=False):
        t = np.asarray(t, dtype=np.float64)
        r_I, v_I = orbit.position_velocity_I(t)
        u_I, ud_I, D = ground_line_of_sight_I(epoch, t, X_E[i], r_I, v_I, eop=eop)
        q = q_SI(t)
        u_S = rotate(q, u_I)
        w_los_S = rotate(q, np.cross(u_I, ud_I))
        x, xd = ccd_velocity(geometry, u_S, np.asarray(omega_SI_S(t)) - w_los_S)
        return (x, xd, D) if with_range else (x, xd)

    return state


def register_ground_points(
    geometry,
    q_SI,
    omega_SI_S,
    orbit,
    epoch,
    points,
    t_guess,
    *,
    rng,
    sigma_arcsec=0.3,
    drift_sigma_px=0.02,
    cloud_fraction=0.0,
    position_sigma_m=0.0,
    eop=None,
    search_halfwidth_s=5.0,
    tol_s=1.0e-9,
    max_iter=40,
):
    """Simulate the TDI registrations of ground reference points (vectorised over points).

    Parameters
    ----------
    geometry : TelescopeGeometry
        The *true* geometry (CCD placement, distortion); ``line_period_s`` is not used here.
    q_SI, omega_SI_S : callable
        ``t (n,) → (n, 4)`` the true telescope attitude and ``t (n,) → (n, 3)`` its rate [rad/s, S].
    orbit : Orbit
        True spacecraft orbit (``position_velocity_I``).
    epoch : Epoch
    points : ReferencePoints
        Surveyed coordinates (the truth differs by ``position_sigma_m``).
    t_guess : array_like, shape (n,)
        Approximate crossing times [s] (:func:`transit_time_guess`).
    rng : numpy.random.Generator
    sigma_arcsec : float
        Centroid noise of a reference point's image, 1σ per axis [arcsec].
    drift_sigma_px : float
        Drift measurement noise [px].
    cloud_fraction : float
        Probability that a point is hidden by cloud, in [0, 1].
    position_sigma_m : float
        1σ per axis [m] of the truth about the surveyed coordinates.
    eop : dict, optional
        Earth orientation (the truth; the estimator's eop may differ).
    search_halfwidth_s, tol_s, max_iter
        Crossing solver settings, as in :func:`boresight.instruments.register_transits`.

    Returns
    -------
    GroundRegistrations
    """
    if not isinstance(geometry, TelescopeGeometry):
        raise InputError(f"geometry must be a TelescopeGeometry, got {type(geometry).__name__}")
    if not isinstance(points, ReferencePoints):
        raise InputError(f"points must be ReferencePoints, got {type(points).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise InputError("rng must be a seeded numpy.random.Generator (np.random.default_rng(seed))")
    if not 0.0 <= float(cloud_fraction) <= 1.0:
        raise InputError(f"cloud_fraction must be in [0, 1], got {cloud_fraction}")
    n = len(points)
    t0 = as_float64(t_guess, "t_guess")
    if t0.shape != (n,):
        raise InputError(f"expected t_guess of shape ({n},), got {t0.shape}")
    check_finite(t0, "t_guess", components=0)
    eop = {} if eop is None else dict(eop)
    cloud_draw = rng.random(n)
    draws = rng.standard_normal((3, n))  # fixed layout: time, column, drift
    pos_draws = rng.standard_normal((n, 3))
    X_E = points.r_E() + float(position_sigma_m) * pos_draws
    state = _ground_state(geometry, q_SI, omega_SI_S, orbit, epoch, X_E, eop)
    p = geometry.pixel_pitch_m
    f = geometry.focal_length_m
    z_read = geometry.readout_line_m
    z_enter = z_read - geometry.tdi_length_m
    hw = float(search_halfwidth_s)
    idx = np.arange(n)

    reason = np.full(n, -1)
    reason[cloud_draw < float(cloud_fraction)] = 0
    live = np.flatnonzero(reason < 0)
    t_s, ok = solve_readout_x3(state, idx[live], t0[live], z_read, hw, max(hw, 1.0), tol_s, max_iter)
    t_all = np.full(n, np.nan)
    t_all[live] = t_s
    reason[live[~ok]] = 1
    live = np.flatnonzero(reason < 0)
    if live.size:
        x_s, xd_s, D_s = state(idx[live], t_all[live], with_range=True)
    else:
        x_s, xd_s, D_s = np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0)
    pix = pixel_from_ccd(geometry, x_s)
    reason[live[pix.status == OFF_CHIP]] = 2
    reason[live[pix.status == IN_GAP]] = 3
    keep = pix.status == ON_CHIP
    live, x_s, xd_s, D_s = live[keep], x_s[keep], xd_s[keep], D_s[keep]
    chip, col = pix.chip[keep], pix.column_px[keep]
    t_e0 = t_all[live] - geometry.tdi_length_m / xd_s[:, 1]
    t_e, ok_e = solve_readout_x3(state, idx[live], t_e0, z_enter, hw, max(hw, 1.0), tol_s, max_iter)
    reason[live[~ok_e]] = 1
    sel = ok_e
    live, x_s, xd_s, D_s, chip, col, t_e = (a[sel] for a in (live, x_s, xd_s, D_s, chip, col, t_e))
    drift = (x_s[:, 0] - state(idx[live], t_e)[0][:, 0]) / p if live.size else np.zeros(0)

    sigma = float(sigma_arcsec) * ARCSEC
    t_true = t_all[live]
    t_meas = t_true + draws[0, live] * sigma * f / xd_s[:, 1]
    col_meas = col + draws[1, live] * sigma * f / p
    drift_meas = drift + draws[2, live] * float(drift_sigma_px)
    order = np.argsort(t_meas, kind="stable")
    truth = GroundTruth(
        t_s=t_true[order],
        t_enter_s=t_e[order],
        column_px=col[order],
        drift_px=drift[order],
        x_V_m=x_s[order],
        range_m=D_s[order],
        X_E=X_E[live][order],
    )
    lost = {name: int(np.count_nonzero(reason == k)) for k, name in enumerate(GROUND_LOSS_REASONS)}
    return GroundRegistrations(
        point_index=live[order],
        point_id=points.id[live][order],
        t_s=t_meas[order],
        chip=chip[order].astype(np.int64),
        column_px=col_meas[order],
        drift_px=drift_meas[order],
        sigma_rad=sigma,
        truth=truth,
        lost=lost,
        n_candidates=n,
    )
