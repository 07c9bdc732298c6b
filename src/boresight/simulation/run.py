"""The scenario simulator: truth motion → star trackers and TDI telescope → a run directory (DESIGN §2).

:func:`simulate` turns a :class:`~boresight.simulation.scenario.Scenario` and a seed into a
:class:`SimulationResult` (telemetry as written, truth apart); writing the run directory is
:mod:`boresight.io.run_writer` (formats in ``docs/formats.md``), so that the simulation layer does
no file I/O.

Physics (DESIGN §3)
-------------------
* Truth attitude: :class:`~boresight.simulation.motion.ScanMotion` (scan + residual motion, exact
  rate at any t). The telescope sits in the body with the true mount ``q_SB`` (the
  ``[truth] telescope_misalignment_arcsec``); its CCD has the true roll θ.
* Sky: catalog directions (ICRS, catalog epoch; Gaia DR3 proper motions are unknown, so stars stay
  where the catalog puts them) → apparent directions with annual + orbital aberration at each
  transit's own time (:func:`boresight.sky.apparent_directions_per_star`), the policy that
  calibration uses. Only the telescope needs star directions: the trackers are modelled at attitude
  level and report the true q_TI in GCRS axes (as a tracker that itself corrects aberration), i.e.
  both sensors see the same physical sky.
* Trackers: :meth:`~boresight.instruments.cluster.StarTrackerCluster.simulate` (noise, exclusions,
  time-tag offsets). Telescope: :func:`~boresight.instruments.tdi.register_transits` for the
  catalog stars near the swept strip.

Polygon pass ([SB] Sec. 7; only when ``scenario.polygon`` is given)
-------------------------------------------------------------------
After the ACAC scan, on the same time axis (``t_s`` from the one scenario epoch; the scenario
requires the pass to start after the scan ends), :func:`_polygon_pass` simulates an
Earth-observation pass:

* the programmed motion :func:`~boresight.simulation.programmed_motion.polygon_program` over the
  strip of ``[polygon]`` (on the ground track at ``t_mid_s`` by default), with the nominal CCD
  geometry the ground software assumes;
* the body: the attitude control realises the program for the telescope *as calibrated cold*, i.e.
  ``q_BI(t) = conj(q_VB_cold) ∘ q_VI_program(t)`` with the true cold ``q_VB = q_VS ∘ q_SB`` (an ideal
  cold calibration on board; no residual motion is added during the pass);
* the telescope is warm: ``q_VB_warm = quat_from_rotvec(warm_shift) ∘ q_VB_cold``, so the true
  ``q_VA_warm = quat_from_rotvec(warm_shift) ∘ q_VA_cold`` (V axes), and the true line of sight is
  off the program by the shift;
* the star trackers of the same cluster (same true mounts, noise, exclusions, time-tag offsets)
  over the programmed interval ± :data:`~boresight.simulation.scenario.POLYGON_TRACKER_MARGIN_S`;
  their records are merged with the ACAC ones in one ``star_trackers.csv``;
* the reference points (``points_csv`` or drawn) and their TDI registrations with the true, warm
  attitude (:func:`~boresight.simulation.ground_points.register_ground_points`: light time,
  aberration, cloud, survey error);
* the residual image motion of the program ([SB] Eq. (5),
  :func:`~boresight.instruments.image_motion.residual_image_motion`) for the truth statistics.

Reproducibility: one :class:`numpy.random.SeedSequence` from the seed, a fixed child per role
(mounts, residual motion, trackers, telescope, faint stars, faults, catalog faults, then the pass's
reference points, trackers and telescope); no wall clock; all numbers written with ``repr``. The
same scenario and seed give byte-identical files; the children of the first seven roles do not
depend on the later ones, so a scenario without ``[polygon]`` gives the files it always gave.
"""

import dataclasses
import math
import pathlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..attitude import compose, conj, dcm_from_quat, quat_from_dcm, quat_from_rotvec, rotate
from ..constants import ARCSEC, DEG
from ..errors import InputError
from .faint_stars import local_density_factor, synthetic_faint_stars
from .faults import TrackerRecords, apply_catalog_faults, apply_telescope_gaps, apply_tracker_faults
from .motion import ResidualTerms, ScanMotion, coloured_noise_terms, sinusoid_terms
from .scenario import POLYGON_TRACKER_MARGIN_S, Scenario, load_scenario

__all__ = [
    "CONE_AXES",
    "PolygonPass",
    "SimulationResult",
    "World",
    "build_world",
    "geometry_from_scenario",
    "simulate",
]

_ROLES = (
    "mounts",
    "residual",
    "trackers",
    "telescope",
    "faint",
    "faults",
    "catalog_faults",
    "pass_points",
    "pass_trackers",
    "pass_telescope",
)
_AXES = {"b1": 0, "b2": 1, "b3": 2}
CONE_AXES = {
    "b1": (1, 0, 0),
    "-b1": (-1, 0, 0),
    "b2": (0, 1, 0),
    "-b2": (0, -1, 0),
    "b3": (0, 0, 1),
    "-b3": (0, 0, -1),
}
_SYNTH_TAG = "+ synthetic faint stars (ids >= 9000000000000000000)"


@dataclass(frozen=True, eq=False)
class World:
    """The simulated spacecraft and its instruments (truth included), before any telemetry."""

    scenario: Scenario
    seed: int
    epoch: object
    orbit: object
    motion: ScanMotion
    q_SB: np.ndarray
    geometry: object
    cluster: object
    mount_errors_T: np.ndarray
    rngs: dict


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Telemetry as it will be written, the truth apart, and figures of the run.

    Attributes
    ----------
    world : World
    tracker_samples : tuple of StarTrackerSamples
        Clean per-head output (truth inside).
    tracker_records : TrackerRecords
        The records to write (faults applied).
    registrations : TDIRegistrations
        Clean telescope registrations (truth inside); ``telescope_keep`` masks the written ones.
    telescope_keep : ndarray of bool
    sky : Catalog
        The physical sky (real stars of the strip + synthetic ones) the telescope saw.
    catalog : Catalog
        The catalog written to ``catalog.csv`` (catalog faults applied).
    faults : list of dict
        Injected faults (truth.json).
    info : dict
        Catalog and statistics figures (truth.json ``statistics``).
    polygon : PolygonPass or None
        The Earth-observation pass (``scenario.polygon``), None without one. Its tracker samples are
        in ``tracker_records`` too; ``tracker_samples`` holds the ACAC scan's only.
    """

    world: World
    tracker_samples: tuple
    tracker_records: TrackerRecords
    registrations: object
    telescope_keep: np.ndarray
    sky: object
    catalog: object
    faults: list
    info: dict
    polygon: object = None


@dataclass(frozen=True, eq=False)
class PolygonPass:
    """A simulated polygon pass (module docstring), truth inside.

    Attributes
    ----------
    scan : PolygonScan
        The strip request (start point, azimuth, programmed interval, line period).
    program : ProgrammedMotion
        The programmed CCD attitude q_VI(t) (nominal CCD mount).
    points : ReferencePoints
        Surveyed reference points (what ``ground_points.csv`` holds).
    registrations : GroundRegistrations
        Their TDI registrations (``ground_transits.csv``), truth inside.
    tracker_samples : tuple of StarTrackerSamples
        Per head over ``t_trackers_s``.
    t_trackers_s : (float, float)
        Interval of the pass's tracker samples [s].
    q_VB_cold, q_VB_warm : ndarray, shape (4,)
        True telescope CCD frame in the body before (ACAC) and during the pass.
    q_VA_cold, q_VA_warm : ndarray, shape (4,)
        The true alignments calibrate and refine estimate.
    image_motion : dict
        :meth:`~boresight.instruments.image_motion.ResidualImageMotion.summary` of the program.
    """

    scan: object
    program: object
    points: object
    registrations: object
    tracker_samples: tuple
    t_trackers_s: tuple
    q_VB_cold: np.ndarray
    q_VB_warm: np.ndarray
    q_VA_cold: np.ndarray
    q_VA_warm: np.ndarray
    image_motion: dict

    def q_BI(self, t):
        """True body attitude during the pass, shape ``t.shape + (4,)``."""
        return compose(conj(self.q_VB_cold), self.program.q_VI(t))

    def omega_BI_B(self, t):
        """True body rate [rad/s], B axes."""
        return rotate(conj(self.q_VB_cold), self.program.omega_VI_V(t))

    def q_VI(self, t):
        """True (warm) CCD attitude q_VI(t)."""
        return compose(self.q_VB_warm, self.q_BI(t))

    def omega_VI_V(self, t):
        """True CCD rate [rad/s], V axes."""
        return rotate(self.q_VB_warm, self.omega_BI_B(t))


# ------------------------------------------------------------------------------------------ building
def _generators(seed):
    children = np.random.SeedSequence(int(seed)).spawn(len(_ROLES))
    return {role: np.random.Generator(np.random.PCG64(c)) for role, c in zip(_ROLES, children, strict=True)}


def _orbit(sc, epoch):
    from ..frames.bodies import sun_direction_I
    from ..frames.orbit import KeplerOrbit

    o = sc.orbit
    if o.raan_deg is not None:
        raan = o.raan_deg * DEG
    else:
        s = sun_direction_I(epoch, 0.0)
        raan = math.atan2(s[1], s[0]) + (o.ltan_h - 12.0) * 15.0 * DEG
    raan = raan % (2.0 * math.pi)
    i_rad = None if o.inclination_deg is None else o.inclination_deg * DEG
    return KeplerOrbit.circular(
        epoch, o.altitude_m, i_rad=i_rad, raan_rad=raan, arg_latitude_rad=o.arg_latitude_deg * DEG, j2=o.j2
    )


def _pointing_q_BI(sc, orbit):
    """Programmed attitude at the reference time from elevation, azimuth and roll in the orbital frame."""
    from ..frames.local import orbital_axes_I

    s = sc.scan
    r, v = orbit.position_velocity_I(sc.reference_time_s)
    r_hat, tau_hat, n_hat = orbital_axes_I(r, v)
    el, az, roll = s.los_elevation_deg * DEG, s.los_azimuth_deg * DEG, s.roll_deg * DEG
    b1 = math.cos(el) * (math.cos(az) * tau_hat + math.sin(az) * n_hat) + math.sin(el) * r_hat
    up = r_hat - (r_hat @ b1) * b1
    if np.linalg.norm(up) < 1e-9:
        raise InputError(
            "scan: the line of sight is vertical, so roll_deg is undefined; lower los_elevation_deg"
        )
    up /= np.linalg.norm(up)
    b2 = math.cos(roll) * up + math.sin(roll) * np.cross(b1, up)
    b3 = np.cross(b1, b2)
    return quat_from_dcm(np.stack([b1, b2, b3]))


def _motion(sc, orbit, rng):
    s = sc.scan
    axis = _AXES[s.axis]
    rate = s.rate_deg_s * DEG
    if s.q_BI0 is not None:
        q0 = np.asarray(s.q_BI0, dtype=np.float64)
        q0 = q0 / np.linalg.norm(q0)
    else:
        e = np.zeros(3)
        e[axis] = 1.0
        q0 = compose(quat_from_rotvec(-rate * sc.reference_time_s * e), _pointing_q_BI(sc, orbit))
    r = s.residual
    terms = coloured_noise_terms(
        rng,
        np.asarray(r.noise_sigma_arcsec) * ARCSEC,
        corner_hz=r.noise_corner_hz,
        f_min_hz=r.noise_f_min_hz,
        f_max_hz=r.noise_f_max_hz,
        n_per_axis=r.noise_terms_per_axis,
        exponent=r.noise_exponent,
    )
    if r.sinusoid:
        det = sinusoid_terms(
            [x.amplitude_arcsec * ARCSEC for x in r.sinusoid],
            [x.period_s for x in r.sinusoid],
            [x.phase_deg * DEG for x in r.sinusoid],
            [_AXES[x.axis] for x in r.sinusoid],
        )
        terms = det + terms
    return ScanMotion(q0, rate, axis, terms if len(terms) else ResidualTerms.empty())


def geometry_from_scenario(sc):
    """The true TelescopeGeometry of a scenario: placement errors from ``[truth]``, noise from ``[noise]``."""
    from ..instruments.telescope import CentroidNoise, TelescopeGeometry

    t, n, tr = sc.telescope, sc.noise, sc.truth
    noise = CentroidNoise(
        sigma_ref_arcsec=n.centroid_sigma_arcsec,
        ref_magnitude=n.centroid_ref_mag,
        sigma_floor_arcsec=n.centroid_floor_arcsec,
        drift_sigma_ref_px=n.drift_sigma_px,
        magnitude_sigma_mag=n.magnitude_sigma_mag,
    )
    return TelescopeGeometry(
        focal_length_m=t.focal_length_m,
        pixel_pitch_m=t.pixel_pitch_um * 1e-6,
        chip_columns=tuple(t.chip_columns),
        chip_gap_m=t.chip_gap_mm * 1e-3,
        tdi_stages=t.tdi_stages,
        scan_rate_rad_s=sc.scan.rate_deg_s * DEG,
        magnitude_limit=t.mag_limit,
        distortion_k1=t.distortion_k1,
        ccd_roll_rad=tr.ccd_roll_arcsec * ARCSEC,
        ccd_tilt_rad=tuple(x * ARCSEC for x in tr.ccd_tilt_arcsec),
        ccd_offset_m=tuple(x * 1e-6 for x in tr.ccd_offset_um),
        noise=noise,
    )


def _slow_error(n):
    from ..instruments.star_tracker import GaussMarkovError, PeriodicError

    if n.tracker_slow_error == "gauss-markov":
        return GaussMarkovError(sigma_arcsec=n.tracker_slow_sigma_arcsec, tau_s=n.tracker_slow_tau_s)
    if n.tracker_slow_error == "periodic":
        return PeriodicError(amplitude_arcsec=n.tracker_slow_sigma_arcsec, period_s=n.tracker_slow_period_s)
    return None


def _cluster(sc, rng):
    from ..instruments.cluster import cluster_layout, make_cluster

    st, n, tr, f = sc.star_trackers, sc.noise, sc.truth, sc.faults
    axis = CONE_AXES[st.cone_axis]
    q_nom = cluster_layout(st.n_heads, st.cone_half_angle_deg, axis, st.first_azimuth_deg)
    if tr.tracker_mount_errors_arcsec is not None:
        delta = np.asarray(tr.tracker_mount_errors_arcsec, dtype=np.float64) * ARCSEC
    else:
        delta = rng.standard_normal((st.n_heads, 3)) * tr.tracker_mount_sigma_arcsec * ARCSEC
    q_true = compose(quat_from_rotvec(delta), q_nom)
    offsets = [x * 1e-3 for x in f.time_tag_offset_ms] if f.time_tag_offset_ms else 0.0
    cluster = make_cluster(
        st.n_heads,
        cone_half_angle_deg=st.cone_half_angle_deg,
        cone_axis_B=axis,
        first_azimuth_deg=st.first_azimuth_deg,
        q_TB_true=q_true,
        rate_hz=st.rate_hz,
        time_tag_offset_s=list(offsets) if isinstance(offsets, list) else offsets,
        sigma_cross_arcsec=n.tracker_sigma_cross_arcsec,
        sigma_roll_arcsec=n.tracker_sigma_roll_arcsec,
        slow_error=_slow_error(n),
        fov_half_angle_deg=st.fov_half_angle_deg,
        sun_exclusion_deg=st.sun_exclusion_deg,
        earth_exclusion_deg=st.earth_exclusion_deg,
        earth_margin_height_m=st.earth_margin_height_m,
        moon_exclusion_deg=st.moon_exclusion_deg,
    )
    return cluster, delta


def build_world(scenario, seed=None):
    """Epoch, orbit, truth motion, telescope and cluster of a scenario (``seed`` default: the scenario's)."""
    from ..frames.time import Epoch

    if not isinstance(scenario, Scenario):
        raise InputError(f"build_world: expected a Scenario, got {type(scenario).__name__}")
    seed = scenario.seed if seed is None else int(seed)
    if seed < 0:
        raise InputError(f"seed must be >= 0, got {seed}")
    rngs = _generators(seed)
    epoch = Epoch.from_iso(scenario.scenario.epoch_utc, "UTC")
    orbit = _orbit(scenario, epoch)
    motion = _motion(scenario, orbit, rngs["residual"])
    q_SB = quat_from_rotvec(np.asarray(scenario.truth.telescope_misalignment_arcsec) * ARCSEC)
    cluster, delta = _cluster(scenario, rngs["mounts"])
    return World(
        scenario, seed, epoch, orbit, motion, q_SB, geometry_from_scenario(scenario), cluster, delta, rngs
    )


# ------------------------------------------------------------------------------------------ the sky
class _Band:
    """The strip the line of sight sweeps: along-scan angle α (from b1 at t = 0 towards −b3) and
    cross-scan angle β (towards b2), for the programmed scan about b2."""

    def __init__(self, world, half_cross, margin):
        sc = world.scenario
        C0 = dcm_from_quat(world.motion.q_BI0)
        self.e1, self.e2, self.e3 = C0[0], C0[1], -C0[2]  # LOS(t) = cos(ωt) e1 + sin(ωt) e3
        self.rate = world.motion.rate
        half_along = 0.5 * sc.telescope.field_along_deg * DEG
        self.a0 = -half_along - margin
        self.a1 = self.rate * sc.scan.duration_s + half_along + margin
        self.half = half_cross + margin

    def coords(self, u):
        alpha = np.arctan2(u @ self.e3, u @ self.e1)
        beta = np.arcsin(np.clip(u @ self.e2, -1.0, 1.0))
        return alpha, beta

    def contains(self, u):
        a, b = self.coords(u)
        return (a >= self.a0) & (a <= self.a1) & (np.abs(b) <= self.half)

    @property
    def area_sr(self):
        return (self.a1 - self.a0) * 2.0 * math.sin(self.half)

    def sample(self, rng, n):
        a = rng.uniform(self.a0, self.a1, size=n)
        sb = rng.uniform(-math.sin(self.half), math.sin(self.half), size=n)
        cb = np.sqrt(1.0 - sb * sb)
        return (
            (cb * np.cos(a))[:, None] * self.e1 + (cb * np.sin(a))[:, None] * self.e3 + sb[:, None] * self.e2
        )


def _source_catalog(sc):
    from ..sky import load_csv, load_default_catalog

    if sc.catalog.source == "csv":
        path = pathlib.Path(sc.catalog.path)
        if not path.is_absolute() and not sc.source.startswith("builtin:"):
            path = pathlib.Path(sc.source).parent / path
        return load_csv(path)
    return load_default_catalog()


def _concat(cats, name):
    from ..sky.catalog import Catalog

    first = cats[0]
    return Catalog(
        u_I=np.concatenate([c.u_I for c in cats]),
        mag=np.concatenate([c.mag for c in cats]),
        pm_ra_cosdec_mas_yr=np.concatenate([c.pm_ra_cosdec_mas_yr for c in cats]),
        pm_dec_mas_yr=np.concatenate([c.pm_dec_mas_yr for c in cats]),
        parallax_mas=np.concatenate([c.parallax_mas for c in cats]),
        ids=np.concatenate([np.asarray(c.ids, dtype=np.int64) for c in cats]),
        epoch_jyear=first.epoch_jyear,
        mag_band=first.mag_band,
        name=name,
        pm_reason=first.pm_reason,
        rv_km_s=np.concatenate([c.rv_km_s for c in cats]),
    )


def _sky(world):
    """The physical sky of the run: real stars of the strip to the catalog limit, plus synthetic ones."""
    sc = world.scenario
    geo = world.geometry
    half_cross = 0.5 * geo.line_width_m / geo.focal_length_m
    band = _Band(world, half_cross, sc.catalog.strip_margin_deg * DEG)
    src = _source_catalog(sc)
    rows = np.flatnonzero(band.contains(src.u_I) & (src.mag <= sc.catalog.mag_limit))
    real = src.select(rows)
    info = {"catalog_source": src.name, "n_real": len(real), "strip_area_deg2": band.area_sr / DEG**2}
    if not sc.catalog.faint_extension:
        return real, band, info
    if src.ids.dtype.kind not in "iu":
        raise InputError("catalog.faint_extension needs a catalog with integer ids")
    area_deg2 = band.area_sr / DEG**2
    n_9_10 = int(np.count_nonzero((real.mag > 9.0) & (real.mag <= 10.0)))
    factor = local_density_factor(n_9_10, area_deg2)
    lo = max(10.0, float(sc.catalog.mag_limit)) if sc.catalog.mag_limit > 10.0 else 10.0
    synth, expected = synthetic_faint_stars(
        world.rngs["faint"],
        band.sample,
        band.area_sr,
        factor,
        mag_min=lo,
        mag_max=sc.catalog.faint_mag_limit,
        epoch_jyear=real.epoch_jyear,
        mag_band=real.mag_band,
    )
    info.update(
        {
            "n_synthetic": len(synth),
            "synthetic_expected": expected,
            "density_factor": factor,
            "synthetic_mag_range": [lo, sc.catalog.faint_mag_limit],
        }
    )
    sky = _concat([real, synth], f"{real.name} {_SYNTH_TAG}")
    return sky, band, info


# ------------------------------------------------------------------------------------------ simulate
def _telescope(world, sky, band):
    from ..instruments.tdi import register_transits
    from ..sky import apparent_directions_per_star

    sc = world.scenario
    geo = world.geometry
    a, b = band.coords(sky.u_I)
    half_cross = 0.5 * geo.line_width_m / geo.focal_length_m + 0.1 * DEG
    t_guess = a / band.rate
    T = sc.scan.duration_s
    cand = np.flatnonzero(
        (np.abs(b) <= half_cross)
        & (t_guess >= -30.0)
        & (t_guess <= T + 30.0)
        & (sky.mag <= geo.magnitude_limit)
    )
    epoch, orbit = world.epoch, world.orbit

    def direction_I(idx, t):
        t = np.asarray(t, dtype=np.float64)
        r, v = orbit.position_velocity_I(t)
        return apparent_directions_per_star(sky, np.asarray(idx), epoch, t, pos_I_m=r, vel_I_m_s=v).u_I

    reg = register_transits(
        geo,
        world.q_SB,
        world.motion.q_BI,
        world.motion.omega_BI_B,
        direction_I,
        sky.mag[cand],
        cand,
        t_guess[cand],
        rng=world.rngs["telescope"],
        cover_open=[list(x) for x in sc.cover.open_s],
    )
    return reg


def _tracker_records(samples):
    t = np.concatenate([s.t_s for s in samples])
    trk = np.concatenate([np.full(len(s), s.head.index, dtype=np.int64) for s in samples])
    order = np.lexsort((trk, t))
    return TrackerRecords(
        t_s=t[order],
        tracker=trk[order],
        q_TI=np.concatenate([s.q_TI for s in samples])[order],
        valid=np.concatenate([s.valid for s in samples])[order],
        flags=np.concatenate([s.flags for s in samples]).astype(np.int64)[order],
    )


def _statistics(world, samples, reg, keep):
    sc = world.scenario
    cover = np.asarray(sc.cover.open_s, dtype=np.float64).reshape(-1, 2)
    open_time = float(np.sum(cover[:, 1] - cover[:, 0]))
    heads = []
    grid = samples[0].t_s
    in_open = np.zeros(grid.shape, dtype=bool)
    for a0, a1 in cover:
        in_open |= (grid >= a0) & (grid < a1)
    n_valid = np.zeros(grid.shape, dtype=np.int64)
    for s in samples:
        heads.append(
            {
                "name": s.head.name,
                "valid_fraction": float(np.mean(s.valid)) if len(s) else 0.0,
                "valid_fraction_open_cover": float(np.mean(s.valid[in_open[: len(s)]]))
                if in_open.any()
                else 0.0,
                **s.flag_counts(),
            }
        )
        if len(s) == grid.size:
            n_valid += s.valid
    return {
        "transits": int(keep.sum()),
        "transits_per_100_s_open": 100.0 * float(keep.sum()) / open_time if open_time else 0.0,
        "open_cover_s": open_time,
        "lost": dict(reg.lost),
        "n_candidates": int(reg.n_candidates),
        "heads": heads,
        "min_valid_heads_open_cover": int(n_valid[in_open].min()) if in_open.any() else 0,
        "min_valid_heads": int(n_valid.min()) if n_valid.size else 0,
    }


# ------------------------------------------------------------------------------------- polygon pass
def _polygon_scan(world):
    from .programmed_motion import PolygonScan, pass_under_track

    p = world.scenario.polygon
    T_line = p.line_period_ms * 1e-3
    if p.start_lat_deg is None:
        scan = pass_under_track(
            world.orbit,
            world.epoch,
            p.t_mid_s,
            p.duration_s,
            T_line,
            world.geometry.nominal(),
            cross_track_m=p.cross_track_m,
        )
        return dataclasses.replace(scan, height=p.height_m)
    return PolygonScan(
        lat=p.start_lat_deg * DEG,
        lon=p.start_lon_deg * DEG,
        height=p.height_m,
        azimuth=p.azimuth_deg * DEG,
        t_start_s=p.t_mid_s - 0.5 * p.duration_s,
        duration_s=p.duration_s,
        line_period_s=T_line,
    )


def _polygon_points(world, program):
    from .ground_points import polygon_reference_points, read_reference_points_csv

    sc = world.scenario
    p = sc.polygon
    if p.points_csv:
        path = pathlib.Path(p.points_csv)
        if not path.is_absolute() and not sc.source.startswith("builtin:"):
            path = pathlib.Path(sc.source).parent / path
        return read_reference_points_csv(path)
    return polygon_reference_points(
        program,
        world.rngs["pass_points"],
        p.n_points,
        half_width_m=p.half_width_m,
        height_sigma_m=p.height_sigma_m,
    )


def _polygon_pass(world):
    """The Earth-observation pass of ``scenario.polygon`` (module docstring), or None."""
    from ..instruments.image_motion import residual_image_motion
    from .ground_points import register_ground_points, transit_time_guess
    from .programmed_motion import polygon_program

    sc = world.scenario
    p = sc.polygon
    if p is None:
        return None
    geo = world.geometry
    scan = _polygon_scan(world)
    margin = POLYGON_TRACKER_MARGIN_S
    program = polygon_program(
        world.orbit, world.epoch, scan, geo.nominal(), knot_step_s=p.knot_step_s, margin_s=margin + 2.0
    )
    points = _polygon_points(world, program)
    q_VB_cold = compose(geo.q_VS, world.q_SB)
    q_VB_warm = compose(quat_from_rotvec(np.asarray(p.warm_shift_arcsec) * ARCSEC), q_VB_cold)
    q_AB = world.cluster.true_q_AB()
    t0, t1 = scan.t_start_s - margin, scan.t_start_s + scan.duration_s + margin

    def q_BI(t):
        return compose(conj(q_VB_cold), program.q_VI(t))

    samples = world.cluster.simulate(q_BI, t0, t1, world.orbit, world.rngs["pass_trackers"])
    q_SV = conj(geo.q_VS)

    def q_SI(t):
        return compose(q_SV, compose(q_VB_warm, q_BI(t)))

    def omega_SI_S(t):
        w_B = rotate(conj(q_VB_cold), program.omega_VI_V(t))
        return rotate(compose(q_SV, q_VB_warm), w_B)

    reg = register_ground_points(
        geo,
        q_SI,
        omega_SI_S,
        world.orbit,
        world.epoch,
        points,
        transit_time_guess(program, points.r_E()),
        rng=world.rngs["pass_telescope"],
        sigma_arcsec=p.centroid_sigma_arcsec,
        drift_sigma_px=sc.noise.drift_sigma_px,
        cloud_fraction=p.cloud_fraction,
        position_sigma_m=p.position_sigma_m,
    )
    t_im = scan.t_start_s + np.linspace(0.0, scan.duration_s, 21)
    im = residual_image_motion(
        geo.nominal(), world.epoch, t_im, program.q_SI, program.omega_SI_S, world.orbit, scan.line_period_s,
        height=scan.height,
    )  # fmt: skip
    return PolygonPass(
        scan=scan,
        program=program,
        points=points,
        registrations=reg,
        tracker_samples=samples,
        t_trackers_s=(float(t0), float(t1)),
        q_VB_cold=q_VB_cold,
        q_VB_warm=q_VB_warm,
        q_VA_cold=compose(q_VB_cold, conj(q_AB)),
        q_VA_warm=compose(q_VB_warm, conj(q_AB)),
        image_motion=im.summary(),
    )


def simulate(scenario, seed=None, *, progress: Callable | None = None):
    """Simulate a scenario: telemetry with faults, the truth apart (no files written).

    Parameters
    ----------
    scenario : Scenario or str or path-like
        A scenario, a TOML path or a built-in name (``"paper-acac"``).
    seed : int, optional
        Overrides ``[scenario] seed``.
    progress : callable, optional
        ``progress(stage: str, k: int, n: int)`` is called before each stage (k of n = 6; the sixth,
        writing, is reported by :func:`boresight.io.run_writer.simulate_to_dir`).

    Returns
    -------
    SimulationResult
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    stages = ("instruments", "star trackers", "sky", "telescope", "faults", "writing")

    def step(k):
        if progress is not None:
            progress(stages[k], k + 1, len(stages))

    step(0)
    world = build_world(sc, seed)
    step(1)
    samples = world.cluster.simulate(
        world.motion.q_BI, 0.0, sc.scan.duration_s, world.orbit, world.rngs["trackers"]
    )
    poly = _polygon_pass(world)
    step(2)
    sky, band, info = _sky(world)
    step(3)
    reg = _telescope(world, sky, band)
    step(4)
    all_samples = samples if poly is None else tuple(samples) + tuple(poly.tracker_samples)
    records, log = apply_tracker_faults(_tracker_records(all_samples), sc.faults, world.rngs["faults"])
    keep, gap_log = apply_telescope_gaps(reg.t_s, sc.faults)
    if gap_log:
        log.append(gap_log)
    catalog = sky
    f = sc.faults
    if f.catalog_removed_fraction or f.catalog_spurious_count:
        removed, u_sp, mag_sp = apply_catalog_faults(
            len(sky),
            reg.star_index[keep],
            f,
            world.rngs["catalog_faults"],
            band.sample,
            (sc.telescope.mag_limit - 2.0, sc.telescope.mag_limit),
        )
        keep_rows = np.setdiff1d(np.arange(len(sky)), removed)
        parts = [sky.select(keep_rows)]
        spurious_ids = []
        if len(mag_sp):
            from ..sky.catalog import Catalog

            base = 8_000_000_000_000_000_000
            spurious_ids = (np.arange(len(mag_sp), dtype=np.int64) + np.int64(base)).tolist()
            nan = np.full(len(mag_sp), np.nan)
            parts.append(
                Catalog(
                    u_I=u_sp,
                    mag=mag_sp,
                    pm_ra_cosdec_mas_yr=nan,
                    pm_dec_mas_yr=nan,
                    parallax_mas=nan,
                    ids=np.asarray(spurious_ids, dtype=np.int64),
                    epoch_jyear=sky.epoch_jyear,
                    mag_band=sky.mag_band,
                    name="spurious",
                )
            )
        catalog = _concat(parts, sky.name) if len(parts) > 1 else parts[0]
        log.append(
            {
                "kind": "catalog",
                "removed_ids": [int(x) for x in sky.ids[removed]],
                "removed_registrations": int(np.isin(reg.star_index[keep], removed).sum()),
                "spurious_ids": spurious_ids,
                "spurious_mag": mag_sp.tolist(),
            }
        )
    if f.time_tag_offset_ms:
        log.insert(0, {"kind": "time_tag_offset", "offset_ms": list(f.time_tag_offset_ms)})
    info.update(_statistics(world, samples, reg, keep))
    return SimulationResult(world, samples, records, reg, keep, sky, catalog, log, info, poly)
