"""The scenario simulator: truth motion → star trackers and TDI telescope → a run directory.

:func:`simulate` turns a :class:`~boresight.simulation.scenario.Scenario` and a seed into a
:class:`SimulationResult` (telemetry as written, truth apart); writing the run directory is
:mod:`boresight.io.run_writer` (formats in ``docs/formats.md``), so that the simulation layer does
no file I/O.

Physics
-------------------
* Truth attitude: :class:`~boresight.simulation.motion.ScanMotion` (scan + residual motion, exact
  rate at any t). The telescope sits in the body with the true mount ``q_SB`` (the
  ``[truth] telescope_misalignment_arcsec``); its CCD has the true roll θ.
* Sky: catalog directions (ICRS, catalog epoch; Gaia DR3 proper motions are unknown, so by default
  stars stay where the catalog puts them; with ``[catalog] true_motion = "hipparcos"`` the true sky
  moves, :mod:`~boresight.simulation.true_sky`, while ``catalog`` stays the catalog the user has)
  → apparent directions with annual + orbital aberration at each transit's own time
  (:func:`boresight.sky.apparent_directions_per_star`), the policy that calibration uses. Only the
  telescope needs star directions: the trackers are modelled at attitude level and report the true
  q_TI in GCRS axes (as a tracker that itself corrects aberration), i.e. both sensors see the same
  physical sky.
* Trackers: :meth:`~boresight.instruments.cluster.StarTrackerCluster.simulate` (noise, exclusions,
  time-tag offsets). Telescope: :func:`~boresight.instruments.tdi.register_transits` for the
  catalog stars near the swept strip.

After the ACAC scan, when ``scenario.polygon`` is given, the Earth-observation pass of
:mod:`~boresight.simulation.polygon_pass` ([SB] Sec. 7) follows on the same time axis; its tracker
records are merged with the ACAC ones. The world the run starts from (epoch, orbit, truth motion,
telescope, cluster, Generators) is :func:`~boresight.simulation.world.build_world`.

Reproducibility: one :class:`numpy.random.SeedSequence` from the seed, a fixed child per role
(mounts, residual motion, trackers, telescope, faint stars, faults, catalog faults, then the pass's
reference points, trackers and telescope, then the realistic world's true star motion, tracker slow
errors and time tags); no wall clock; all numbers written with ``repr``. The same scenario and seed
give byte-identical files; a child does not depend on the roles after it, so a scenario without
``[polygon]`` or without the realistic-world keys gives the files it always gave.
"""

import math
import pathlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..attitude import dcm_from_quat
from ..constants import DEG
from ..errors import InputError
from .faint_stars import local_density_factor, synthetic_faint_stars
from .faults import TrackerRecords, apply_catalog_faults, apply_telescope_gaps, apply_tracker_faults
from .polygon_pass import simulate_polygon_pass
from .scenario import Scenario, load_scenario
from .world import World, build_world

__all__ = ["SimulationResult", "simulate"]

_SYNTH_TAG = "+ synthetic faint stars (ids >= 9000000000000000000)"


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
        The physical sky (real stars of the strip + synthetic ones) the telescope saw: with
        ``true_motion`` it carries the true proper motions and parallaxes.
    catalog : Catalog
        The catalog written to ``catalog.csv`` (catalog faults applied).
    faults : list of dict
        Injected faults (truth.json).
    info : dict
        Catalog and statistics figures (truth.json ``statistics``).
    polygon : PolygonPass or None
        The Earth-observation pass (``scenario.polygon``), None without one. Its tracker samples are
        in ``tracker_records`` too; ``tracker_samples`` holds the ACAC scan's only.
    true_motion : TrueMotion or None
        The per-star true motion of ``sky`` (:mod:`boresight.sky.true_motion`) when
        ``[catalog] true_motion`` is on, else None.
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
    true_motion: object = None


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


def simulate(scenario, seed=None, *, points=None, progress: Callable | None = None):
    """Simulate a scenario: telemetry with faults, the truth apart (no files written).

    Parameters
    ----------
    scenario : Scenario or str or path-like
        A scenario, a TOML path or a built-in name (``"paper-acac"``).
    seed : int, optional
        Overrides ``[scenario] seed``.
    points : ReferencePoints, optional
        The surveyed points of ``[polygon] points_csv``, read by the io layer
        (:func:`boresight.io.ground_files.read_ground_points`); required with ``points_csv``, refused
        without it.
    progress : callable, optional
        ``progress(stage: str, k: int, n: int)`` is called before each stage (k of n = 6; the sixth,
        writing, is reported by :func:`boresight.jobs.simulate.simulate_to_dir`).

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
    poly = simulate_polygon_pass(world, points)
    step(2)
    sky, band, info = _sky(world)
    seen, motion = sky, None
    if sc.catalog.true_motion == "hipparcos":
        from .true_sky import true_sky

        seen, motion = true_sky(
            sky, world.rngs["true_motion"], radius_arcsec=sc.catalog.crossmatch_radius_arcsec
        )
    step(3)
    reg = _telescope(world, seen, band)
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
    return SimulationResult(world, samples, records, reg, keep, seen, catalog, log, info, poly, motion)
