"""Scenario schema: the section dataclasses of a scenario file and their field metadata.

Each TOML section is a frozen dataclass whose fields carry, in their metadata, the TOML kind, the
allowed range or choices and the default (:func:`_f`; nested tables :func:`table_fields`, arrays of tables
:func:`_tables`). The defaults are the reference scenario, except the keys of
:data:`REFERENCE_WORLD_KEYS` (the realistic world of ``docs/simulated_world.md``: off by default, so
that a scenario without them gives the files it always gave; on in ``paper-acac``).
:mod:`~boresight.simulation.scenario_checks` validates TOML data against this metadata;
:class:`~boresight.simulation.scenario.Scenario` holds one instance per section.
"""

from dataclasses import dataclass, field

__all__ = [
    "POLYGON_TRACKER_MARGIN_S",
    "REFERENCE_WORLD_KEYS",
    "CatalogSpec",
    "CoverSpec",
    "DropoutSpec",
    "FaultSpec",
    "GapSpec",
    "NoiseSpec",
    "OrbitSpec",
    "PolygonSpec",
    "ResidualSpec",
    "ScanSpec",
    "ScenarioInfo",
    "SinusoidSpec",
    "StarTrackerSpec",
    "TelescopeSpec",
    "TruthSpec",
    "without_reference_world",
]

REFERENCE_WORLD_KEYS = (
    "catalog.true_motion",
    "noise.tracker_thermal_amplitude_arcsec",
    "noise.tracker_fov_error_arcsec",
    "star_trackers.time_tag_sigma_ms",
    "star_trackers.time_tag_common_sigma_ms",
)
"""Keys whose default (off) differs from the reference scenario ``paper-acac`` (on): the true star
motion, the tracker thermal and field-of-view errors and the time-tag offsets."""


def without_reference_world(text):
    """Scenario TOML ``text`` with every key of :data:`REFERENCE_WORLD_KEYS` set back to its default.

    The world an estimator that models none of these terms expects (e.g. ``paper-acac`` as it was
    before them): each ``key = value`` line of those keys in its section is rewritten, and the line
    of a key that only these terms use (:data:`_REFERENCE_WORLD_ONLY`, which a scenario may not
    write once its term is off) is commented out; every other line is kept; a key that is not in the
    text already has its default.
    """
    import re

    defaults = {}
    for path in REFERENCE_WORLD_KEYS:
        section, key = path.split(".")
        cls = {"catalog": CatalogSpec, "noise": NoiseSpec, "star_trackers": StarTrackerSpec}[section]
        value = cls.__dataclass_fields__[key].default
        defaults[(section, key)] = f'"{value}"' if isinstance(value, str) else repr(float(value))
    out, section = [], ""
    for line in text.splitlines(keepends=True):
        head = re.match(r"^\s*\[\[?\s*([A-Za-z0-9_.\-]+)\s*\]\]?", line)
        if head:
            section = head.group(1)
        m = re.match(r"^(\s*)([A-Za-z0-9_]+)(\s*=\s*)([^#\n]*?)(\s*(#.*)?)(\r?\n)?$", line)
        if m and (section, m.group(2)) in defaults:
            eol = m.group(7) or ""
            line = f"{m.group(1)}{m.group(2)}{m.group(3)}{defaults[(section, m.group(2))]}{m.group(5)}{eol}"
        elif m and f"{section}.{m.group(2)}" in _REFERENCE_WORLD_ONLY:
            line = f"{m.group(1)}# {line[len(m.group(1)) :]}"
        out.append(line)
    return "".join(out)


_REFERENCE_WORLD_ONLY = (
    "noise.tracker_thermal_period_s",
    "noise.tracker_fov_correlation_deg",
    "catalog.crossmatch_radius_arcsec",
)
"""Keys used only by terms of :data:`REFERENCE_WORLD_KEYS` (off in :func:`without_reference_world`)."""


POLYGON_TRACKER_MARGIN_S = 20.0
"""The star trackers of a polygon pass run this long [s] before and after the programmed interval
(so that the cluster smoother's window, 121 samples = 15 s at 8 Hz, fits around every transit)."""


def _f(
    default, *, lo=None, hi=None, lo_open=False, hi_open=False, kind="float", choices=None, n=None, doc=""
):
    """A scenario field: its TOML kind, range and default (kept in the dataclass field metadata)."""
    meta = {
        "kind": kind,
        "lo": lo,
        "hi": hi,
        "lo_open": lo_open,
        "hi_open": hi_open,
        "choices": choices,
        "n": n,
        "doc": doc,
    }
    if isinstance(default, list):  # stored immutable: lists of lists become tuples of tuples
        default = tuple(tuple(x) if isinstance(x, list) else x for x in default)
    return field(default=default, metadata=meta)


def table_fields(cls):
    return field(default_factory=cls, metadata={"kind": "table", "cls": cls})


def _tables(cls, default=()):
    return field(default=tuple(default), metadata={"kind": "tables", "cls": cls})


# ------------------------------------------------------------------------------------------ sections
@dataclass(frozen=True)
class ScenarioInfo:
    """``[scenario]``: name, epoch (UTC) and the default seed."""

    name: str = _f("paper-acac", kind="str")
    description: str = _f("", kind="str")
    epoch_utc: str = _f("2026-03-20T00:00:00Z", kind="str")
    seed: int = _f(20260320, kind="int", lo=0, hi=2**63 - 1)


@dataclass(frozen=True)
class OrbitSpec:
    """``[orbit]``: a circular orbit (Kepler + secular J2), sun-synchronous unless an inclination is given.

    The node is placed by the local time of the ascending node ``ltan_h`` (mean Sun at the epoch) or,
    when given, by ``raan_deg``.
    """

    altitude_m: float = _f(475e3, lo=150e3, hi=40000e3)
    inclination_deg: float | None = _f(None, lo=0.0, hi=180.0)
    ltan_h: float = _f(10.5, lo=0.0, hi=24.0, hi_open=True)
    raan_deg: float | None = _f(None, lo=0.0, hi=360.0, hi_open=True)
    arg_latitude_deg: float = _f(120.0, lo=0.0, hi=360.0, hi_open=True)
    j2: bool = _f(True, kind="bool")
    sample_step_s: float = _f(10.0, lo=0.01, hi=600.0)
    write_oem: bool = _f(True, kind="bool")


@dataclass(frozen=True)
class SinusoidSpec:
    """``[[scan.residual.sinusoid]]``: one deterministic residual term on a body axis."""

    axis: str = _f("b1", kind="str", choices=("b1", "b2", "b3"))
    amplitude_arcsec: float = _f(1.0, lo=0.0, hi=3600.0)
    period_s: float = _f(100.0, lo=0.0, lo_open=True, hi=1e7)
    phase_deg: float = _f(0.0, lo=-360.0, hi=360.0)


@dataclass(frozen=True)
class ResidualSpec:
    """``[scan.residual]``: attitude-control residual motion (coloured noise plus sinusoids).

    The noise PSD is ``∝ 1 / (1 + (f / noise_corner_hz)**noise_exponent)`` over
    ``[noise_f_min_hz, noise_f_max_hz]`` with band rms ``noise_sigma_arcsec`` per body axis
    (:func:`~boresight.simulation.motion.coloured_noise_terms`). The defaults (1.5" rms, corner
    0.005 Hz, fourth-order roll-off, band to 0.2 Hz) give a residual *rate* of about 0.05"/s rms:
    slow enough for the trackers to follow, and a fraction of a pixel of smear over one TDI
    accumulation (128 lines, 1.1 s) — a jerkier residual (1"/s) would drown the drift signal of the
    CCD roll (N tan θ = 0.04 px for θ = 1').
    """

    noise_sigma_arcsec: tuple = _f([1.5, 1.5, 1.5], kind="floats", n=3, lo=0.0, hi=3600.0)
    noise_corner_hz: float = _f(0.005, lo=0.0, lo_open=True, hi=100.0)
    noise_exponent: float = _f(4.0, lo=0.0, hi=10.0)
    noise_f_min_hz: float = _f(5e-4, lo=0.0, lo_open=True, hi=100.0)
    noise_f_max_hz: float = _f(0.2, lo=0.0, lo_open=True, hi=100.0)
    noise_terms_per_axis: int = _f(40, kind="int", lo=1, hi=2000)
    sinusoid: tuple = _tables(
        SinusoidSpec,
        (
            SinusoidSpec("b1", 2.0, 180.0, 0.0),
            SinusoidSpec("b2", 1.0, 95.0, 40.0),
            SinusoidSpec("b3", 1.5, 240.0, 110.0),
        ),
    )


@dataclass(frozen=True)
class ScanSpec:
    """``[scan]``: the ACAC scan, a constant rate about a body axis from a start attitude.

    The TDI columns run along s3 (images must move along +v3), so the scan turns about the pitch
    axis b2 with a positive rate; ``axis`` accepts only ``"b2"`` and is kept for explicitness.

    The programmed attitude at ``reference_time_s`` (default: mid-scan) is given in the orbital
    frame O = {r°, τ°, n°} at that time: the line of sight b1 at elevation ``los_elevation_deg`` above
    the local horizontal and azimuth ``los_azimuth_deg`` from τ° (along-track) towards n° (orbit
    normal); ``roll_deg`` turns b2 about b1 from the local up direction (projected ⟂ b1). An explicit
    ``q_BI0`` (scalar first, passive, at t = 0) overrides the pointing keys.
    """

    duration_s: float = _f(1000.0, lo=0.0, lo_open=True, hi=86400.0)
    rate_deg_s: float = _f(0.015, lo=0.0, lo_open=True, hi=1.0)
    axis: str = _f("b2", kind="str", choices=("b2",))
    reference_time_s: float | None = _f(None, lo=-1e6, hi=1e6)
    los_elevation_deg: float = _f(5.0, lo=-90.0, hi=90.0)
    los_azimuth_deg: float = _f(90.0, lo=-360.0, hi=360.0)
    roll_deg: float = _f(0.0, lo=-360.0, hi=360.0)
    q_BI0: tuple | None = _f(None, kind="floats", n=4, lo=-1.0, hi=1.0)
    residual: ResidualSpec = table_fields(ResidualSpec)  # noqa: RUF009 (a dataclasses.field)


@dataclass(frozen=True)
class CoverSpec:
    """``[cover]``: the telescope cover's open intervals ``[[open_s, close_s], ...]`` [s]."""

    open_s: tuple = _f([[0.0, 100.0], [450.0, 550.0], [900.0, 1000.0]], kind="intervals")


@dataclass(frozen=True)
class TelescopeSpec:
    """``[telescope]``: telescope and TDI CCD design (nominal; the true placement is in ``[truth]``)."""

    focal_length_m: float = _f(4.0, lo=0.0, lo_open=True, hi=100.0)
    pixel_pitch_um: float = _f(9.0, lo=0.0, lo_open=True, hi=1000.0)
    chip_columns: tuple = _f([2048, 2048, 2048, 2048, 2048], kind="ints", lo=1, hi=1_000_000)
    chip_gap_mm: float = _f(1.0, lo=0.0, hi=1000.0)
    tdi_stages: int = _f(128, kind="int", lo=1, hi=100_000)
    field_along_deg: float = _f(1.3, lo=0.0, lo_open=True, hi=20.0)
    mag_limit: float = _f(9.5, lo=-2.0, hi=30.0)
    distortion_k1: float = _f(0.0, lo=-1.0, hi=1.0)


@dataclass(frozen=True)
class StarTrackerSpec:
    """``[star_trackers]``: the cluster (heads on a cone about a body axis) and each head's design.

    ``time_tag_sigma_ms`` (each head, independent) and ``time_tag_common_sigma_ms`` (one offset shared
    by all heads) draw true time-tag offsets from the seed, added to ``[faults] time_tag_offset_ms``
    (:mod:`~boresight.simulation.tracker_realism`); 0 (the default) draws none.
    """

    n_heads: int = _f(4, kind="int", lo=1, hi=16)
    cone_half_angle_deg: float = _f(60.0, lo=0.0, hi=180.0)
    cone_axis: str = _f("-b1", kind="str", choices=("b1", "-b1", "b2", "-b2", "b3", "-b3"))
    first_azimuth_deg: float = _f(-15.0, lo=-360.0, hi=360.0)
    rate_hz: float = _f(8.0, lo=0.0, lo_open=True, hi=1000.0)
    fov_half_angle_deg: float = _f(10.0, lo=0.0, lo_open=True, hi=90.0)
    sun_exclusion_deg: float = _f(30.0, lo=0.0, hi=180.0)
    earth_exclusion_deg: float = _f(20.0, lo=-90.0, hi=180.0)
    earth_margin_height_m: float = _f(100e3, lo=0.0, hi=1e6)
    moon_exclusion_deg: float = _f(10.0, lo=0.0, hi=180.0)
    time_tag_sigma_ms: float = _f(0.0, lo=0.0, hi=10000.0)
    time_tag_common_sigma_ms: float = _f(0.0, lo=0.0, hi=10000.0)


@dataclass(frozen=True)
class NoiseSpec:
    """``[noise]``: measurement noise of the telescope and the trackers (1σ).

    ``tracker_slow_error`` adds one slow-error term common to all heads. On top of it, per head and
    drawn from the seed (:mod:`~boresight.simulation.tracker_realism`): an orbit-periodic thermal term
    of amplitude ``tracker_thermal_amplitude_arcsec`` per T axis (period ``tracker_thermal_period_s``,
    default the orbit's, random phases) and a field-of-view-dependent term of RMS
    ``tracker_fov_error_arcsec`` per axis, correlated over ``tracker_fov_correlation_deg`` of boresight
    motion (:class:`~boresight.instruments.fov_error.FieldOfViewError`). 0 (the default) is off.
    """

    centroid_sigma_arcsec: float = _f(0.3, lo=0.0, hi=3600.0)
    centroid_ref_mag: float = _f(9.0, lo=-2.0, hi=30.0)
    centroid_floor_arcsec: float = _f(0.0, lo=0.0, hi=3600.0)
    drift_sigma_px: float = _f(0.02, lo=0.0, hi=1000.0)
    magnitude_sigma_mag: float = _f(0.05, lo=0.0, hi=10.0)
    tracker_sigma_cross_arcsec: float = _f(2.0, lo=0.0, hi=3600.0)
    tracker_sigma_roll_arcsec: float = _f(20.0, lo=0.0, hi=3600.0)
    tracker_slow_error: str = _f("none", kind="str", choices=("none", "gauss-markov", "periodic"))
    tracker_slow_sigma_arcsec: float = _f(1.0, lo=0.0, hi=3600.0)
    tracker_slow_tau_s: float = _f(600.0, lo=0.0, lo_open=True, hi=1e7)
    tracker_slow_period_s: float = _f(5640.0, lo=0.0, lo_open=True, hi=1e7)
    tracker_thermal_amplitude_arcsec: float = _f(0.0, lo=0.0, hi=3600.0)
    tracker_thermal_period_s: float | None = _f(None, lo=0.0, lo_open=True, hi=1e7)
    tracker_fov_error_arcsec: float = _f(0.0, lo=0.0, hi=3600.0)
    tracker_fov_correlation_deg: float = _f(10.0, lo=0.0, lo_open=True, hi=180.0)


@dataclass(frozen=True)
class TruthSpec:
    """``[truth]``: the true misalignments (what calibration must find) and the truth file's sampling.

    ``telescope_misalignment_arcsec`` is the rotation vector (S axes) of the true telescope mount:
    ``q_SB = quat_from_rotvec(φ)`` (nominal S = B). ``ccd_roll_arcsec`` is θ, the CCD roll about v1.
    Tracker mounts: explicit rotation vectors per head (T axes) in ``tracker_mount_errors_arcsec``,
    else drawn with 1σ ``tracker_mount_sigma_arcsec`` per axis from the seed.
    """

    telescope_misalignment_arcsec: tuple = _f(
        [40.0, -95.0, 120.0], kind="floats", n=3, lo=-36000.0, hi=36000.0
    )
    ccd_roll_arcsec: float = _f(60.0, lo=-20000.0, hi=20000.0)
    ccd_tilt_arcsec: tuple = _f([0.0, 0.0], kind="floats", n=2, lo=-20000.0, hi=20000.0)
    ccd_offset_um: tuple = _f([0.0, 0.0], kind="floats", n=2, lo=-1e5, hi=1e5)
    tracker_mount_sigma_arcsec: float = _f(30.0, lo=0.0, hi=3600.0)
    tracker_mount_errors_arcsec: tuple | None = _f(None, kind="vectors")
    attitude_rate_hz: float = _f(1.0, lo=0.0, lo_open=True, hi=100.0)


@dataclass(frozen=True)
class CatalogSpec:
    """``[catalog]``: the star catalog the sky is made of, and the optional synthetic faint stars.

    ``source = "gaia-dr3"`` is the bundled Gaia DR3 to G = 10 (positions only); ``"csv"`` reads
    ``path`` (boresight catalog CSV, relative to the scenario file). The run directory's
    ``catalog.csv`` holds the stars of the swept strip (plus ``strip_margin_deg``) to ``mag_limit``.

    ``true_motion = "hipparcos"`` moves the *true* sky from the catalog epoch to the observation epoch
    (the telescope sees it; ``catalog.csv`` stays the catalog): Hipparcos 2 proper motion and
    parallax for the stars cross-matched within ``crossmatch_radius_arcsec``, values drawn from the
    Hipparcos stars of the same magnitude for the others (:mod:`boresight.sky.true_motion`);
    ``"none"`` (the default) leaves the stars where the catalog puts them.
    """

    source: str = _f("gaia-dr3", kind="str", choices=("gaia-dr3", "csv"))
    path: str = _f("", kind="str")
    mag_limit: float = _f(10.0, lo=-2.0, hi=30.0)
    strip_margin_deg: float = _f(0.5, lo=0.0, hi=10.0)
    faint_extension: bool = _f(False, kind="bool")
    faint_mag_limit: float = _f(12.0, lo=10.0, hi=21.0)
    true_motion: str = _f("none", kind="str", choices=("none", "hipparcos"))
    crossmatch_radius_arcsec: float = _f(1.0, lo=0.0, lo_open=True, hi=60.0)


@dataclass(frozen=True)
class DropoutSpec:
    """``[[faults.dropout]]``: head ``head`` (0-based) reports no attitude in ``[start_s, stop_s)``."""

    head: int = _f(0, kind="int", lo=0, hi=15)
    start_s: float = _f(0.0, lo=-1e6, hi=1e6)
    stop_s: float = _f(0.0, lo=-1e6, hi=1e6)


@dataclass(frozen=True)
class GapSpec:
    """``[[faults.gap]]``: records of ``stream`` in ``[start_s, stop_s)`` are missing from the files."""

    stream: str = _f("star_trackers", kind="str", choices=("star_trackers", "telescope", "all"))
    start_s: float = _f(0.0, lo=-1e6, hi=1e6)
    stop_s: float = _f(0.0, lo=-1e6, hi=1e6)


@dataclass(frozen=True)
class FaultSpec:
    """``[faults]``: faults injected on request (all off by default); each is recorded in truth.json."""

    outlier_fraction: float = _f(0.0, lo=0.0, hi=1.0)
    outlier_size_arcsec: float = _f(300.0, lo=0.0, hi=648000.0)
    sign_flip_fraction: float = _f(0.0, lo=0.0, hi=1.0)
    duplicate_fraction: float = _f(0.0, lo=0.0, hi=1.0)
    out_of_order_fraction: float = _f(0.0, lo=0.0, hi=1.0)
    time_tag_offset_ms: tuple = _f([], kind="floats", lo=-10000.0, hi=10000.0)
    catalog_removed_fraction: float = _f(0.0, lo=0.0, hi=1.0)
    catalog_spurious_count: int = _f(0, kind="int", lo=0, hi=100000)
    dropout: tuple = _tables(DropoutSpec)
    gap: tuple = _tables(GapSpec)


@dataclass(frozen=True)
class PolygonSpec:
    """``[polygon]``: an Earth-observation pass after the ACAC scan ([SB] Sec. 7), optional.

    The strip is centred on the ground track at ``t_mid_s``
    (:func:`~boresight.simulation.programmed_motion.pass_under_track`), offset ``cross_track_m``,
    unless ``start_lat_deg``/``start_lon_deg``/``azimuth_deg`` give it explicitly (then
    ``t_mid_s − duration_s/2`` is the start time). Reference points come from ``points_csv``
    (a ``ground_points.csv``, docs/formats.md, relative to the scenario file, read by
    :func:`boresight.jobs.simulate.scenario_points`) or are drawn from the seed (``n_points`` over
    ±``half_width_m``). ``warm_shift_arcsec`` is the true warm-minus-cold rotation of q_VA (V axes).
    The star trackers run over the programmed interval widened by :data:`POLYGON_TRACKER_MARGIN_S` on
    each side, which must start after the ACAC scan ends (``t_s`` counts from the one scenario epoch
    for both).
    """

    t_mid_s: float = _f(3800.0, lo=-1e7, hi=1e7)
    duration_s: float = _f(20.0, lo=0.0, lo_open=True, hi=600.0)
    line_period_ms: float = _f(0.25, lo=0.0, lo_open=True, hi=100.0)
    cross_track_m: float = _f(2000.0, lo=-1e6, hi=1e6)
    start_lat_deg: float | None = _f(None, lo=-90.0, hi=90.0)
    start_lon_deg: float | None = _f(None, lo=-360.0, hi=360.0)
    azimuth_deg: float | None = _f(None, lo=-360.0, hi=360.0)
    height_m: float = _f(0.0, lo=-1e4, hi=1e5)
    knot_step_s: float = _f(0.5, lo=0.0, lo_open=True, hi=10.0)
    points_csv: str = _f("", kind="str")
    n_points: int = _f(60, kind="int", lo=0, hi=100000)
    half_width_m: float = _f(5000.0, lo=0.0, hi=1e5)
    height_sigma_m: float = _f(30.0, lo=0.0, hi=1e4)
    cloud_fraction: float = _f(0.2, lo=0.0, hi=1.0)
    centroid_sigma_arcsec: float = _f(0.3, lo=0.0, hi=3600.0)
    position_sigma_m: float = _f(0.3, lo=0.0, hi=1e4)
    warm_shift_arcsec: tuple = _f([3.0, -3.5, 2.0], kind="floats", n=3, lo=-3600.0, hi=3600.0)
