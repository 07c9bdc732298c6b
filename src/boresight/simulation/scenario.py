"""Scenario files: TOML with unit-suffixed keys, validated into frozen dataclasses (DESIGN §5, §7).

A scenario says everything the simulator needs: epoch and seed, orbit, the ACAC scan program and its
residual motion, the cover schedule, the telescope, the star trackers, the true misalignments, the
noise, the catalog and optional faults. :func:`load_scenario` takes a path or the name of a built-in
scenario (``paper-acac``: DESIGN §5's reference scenario, a package resource whose comments explain
the geometry; ``paper-earth-polygon``: the same calibration followed by an Earth-observation pass,
[SB] Sec. 7); :func:`parse_scenario` takes the text. The optional ``[polygon]`` section
(:class:`PolygonSpec`) adds a programmed polygon pass after the ACAC scan; without it
``Scenario.polygon`` is None.

Rules (STYLE §4, §8)
--------------------
* Every key with a physical dimension carries its unit: ``duration_s``, ``rate_deg_s``,
  ``focal_length_m``, ``sigma_cross_arcsec``. A key written without its unit (``duration = 1000``)
  is refused with "did you mean duration_s?".
* Unknown keys are refused, naming the closest known key; wrong types, wrong lengths and
  out-of-range values are refused with the allowed range. Every error is a
  :class:`~boresight.errors.ParseError` naming the file, the line where it can be found, the key path
  (``scan.duration_s``) and the fix.
* A key left out takes the default of its dataclass field; the defaults are the reference scenario.
"""

import dataclasses
import difflib
import math
import pathlib
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources

from ..errors import ParseError

__all__ = [
    "BUILTIN_SCENARIOS",
    "POLYGON_TRACKER_MARGIN_S",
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
    "Scenario",
    "ScenarioInfo",
    "SinusoidSpec",
    "StarTrackerSpec",
    "TelescopeSpec",
    "TruthSpec",
    "load_scenario",
    "parse_scenario",
]

BUILTIN_SCENARIOS = ("paper-acac", "paper-earth-polygon")
"""Names accepted by :func:`load_scenario` instead of a path (files in ``boresight/simulation/data``)."""

POLYGON_TRACKER_MARGIN_S = 20.0
"""The star trackers of a polygon pass run this long [s] before and after the programmed interval
(so that the cluster smoother's window, 121 samples = 15 s at 8 Hz, fits around every transit)."""

_UNITS = (
    "s",
    "m",
    "deg",
    "arcsec",
    "arcmin",
    "mas",
    "rad",
    "hz",
    "um",
    "mm",
    "km",
    "ms",
    "h",
    "deg_s",
    "arcsec_s",
    "px",
    "mag",
    "utc",
    "m_s",
)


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


def _table(cls):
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
    residual: ResidualSpec = _table(ResidualSpec)  # noqa: RUF009 (a dataclasses.field)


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
    """``[star_trackers]``: the cluster (heads on a cone about a body axis) and each head's design."""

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


@dataclass(frozen=True)
class NoiseSpec:
    """``[noise]``: measurement noise of the telescope and the trackers (1σ)."""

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
    """

    source: str = _f("gaia-dr3", kind="str", choices=("gaia-dr3", "csv"))
    path: str = _f("", kind="str")
    mag_limit: float = _f(10.0, lo=-2.0, hi=30.0)
    strip_margin_deg: float = _f(0.5, lo=0.0, hi=10.0)
    faint_extension: bool = _f(False, kind="bool")
    faint_mag_limit: float = _f(12.0, lo=10.0, hi=21.0)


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
    (:func:`~boresight.simulation.ground_points.read_reference_points_csv`, relative to the scenario
    file) or are drawn from the seed (``n_points`` over ±``half_width_m``). ``warm_shift_arcsec`` is
    the true warm-minus-cold rotation of q_VA (V axes). The star trackers run over the programmed
    interval widened by :data:`POLYGON_TRACKER_MARGIN_S` on each side, which must start after the
    ACAC scan ends (``t_s`` counts from the one scenario epoch for both).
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


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: one frozen dataclass per TOML section, plus where it came from.

    ``polygon`` is None unless the file has a ``[polygon]`` section (an Earth-observation pass).
    ``text`` is the TOML text as read (copied into the run directory) and ``source`` the file
    path or ``builtin:NAME``.
    """

    scenario: ScenarioInfo = _table(ScenarioInfo)  # noqa: RUF009 (a dataclasses.field)
    orbit: OrbitSpec = _table(OrbitSpec)  # noqa: RUF009 (a dataclasses.field)
    scan: ScanSpec = _table(ScanSpec)  # noqa: RUF009 (a dataclasses.field)
    cover: CoverSpec = _table(CoverSpec)  # noqa: RUF009 (a dataclasses.field)
    telescope: TelescopeSpec = _table(TelescopeSpec)  # noqa: RUF009 (a dataclasses.field)
    star_trackers: StarTrackerSpec = _table(StarTrackerSpec)  # noqa: RUF009 (a dataclasses.field)
    noise: NoiseSpec = _table(NoiseSpec)  # noqa: RUF009 (a dataclasses.field)
    truth: TruthSpec = _table(TruthSpec)  # noqa: RUF009 (a dataclasses.field)
    catalog: CatalogSpec = _table(CatalogSpec)  # noqa: RUF009 (a dataclasses.field)
    faults: FaultSpec = _table(FaultSpec)  # noqa: RUF009 (a dataclasses.field)
    polygon: PolygonSpec | None = field(default=None, metadata={"kind": "table", "cls": PolygonSpec})
    text: str = field(default="", metadata={"kind": "internal"})
    source: str = field(default="", metadata={"kind": "internal"})

    @property
    def seed(self):
        """The scenario's default seed (``[scenario] seed``)."""
        return self.scenario.seed

    @property
    def reference_time_s(self):
        """Time [s] at which the programmed pointing is specified (default: mid-scan)."""
        t = self.scan.reference_time_s
        return 0.5 * self.scan.duration_s if t is None else t


# ------------------------------------------------------------------------------------------- parsing
class _Ctx:
    def __init__(self, path, text):
        self.path = path
        self.lines = text.splitlines()

    def line_of(self, keypath):
        """Best-effort line number of ``keypath`` (its last key inside its table), or None."""
        parts = keypath.split(".")
        key = re.sub(r"\[\d+\]", "", parts[-1])
        tables = [re.sub(r"\[\d+\]", "", p) for p in parts[:-1]]
        section = ".".join(tables)
        current = ""
        for i, raw in enumerate(self.lines):
            s = raw.strip()
            m = re.match(r"^\[\[?\s*([A-Za-z0-9_.\-]+)\s*\]\]?", s)
            if m:
                current = m.group(1)
                if not parts[:-1] and current == key:
                    return i + 1
                continue
            if re.match(rf"^{re.escape(key)}\s*=", s) and (current == section or current.endswith(section)):
                return i + 1
        return None

    def error(self, keypath, problem):
        line = self.line_of(keypath)
        text = self.lines[line - 1].strip() if line else None
        return ParseError(problem, path=self.path, line=line, field=keypath, text=text)


def _describe_range(meta):
    lo, hi = meta["lo"], meta["hi"]
    left = "(" if meta["lo_open"] else "["
    right = ")" if meta["hi_open"] else "]"
    return f"{left}{lo:g}, {hi:g}{right}"


def _check_number(ctx, keypath, value, meta, *, integer=False):
    if isinstance(value, bool) or not isinstance(value, int | float):
        want = "an integer" if integer else "a number"
        raise ctx.error(keypath, f"expected {want}, got {type(value).__name__} {value!r}")
    if integer and not isinstance(value, int):
        raise ctx.error(keypath, f"expected an integer, got {value!r}")
    if not math.isfinite(value):
        raise ctx.error(keypath, f"expected a finite number, got {value!r}")
    lo, hi = meta["lo"], meta["hi"]
    bad = (lo is not None and (value < lo or (meta["lo_open"] and value == lo))) or (
        hi is not None and (value > hi or (meta["hi_open"] and value == hi))
    )
    if bad:
        raise ctx.error(keypath, f"value {value!r} is out of range; allowed {_describe_range(meta)}")
    return int(value) if integer else float(value)


def _convert(ctx, keypath, value, meta):
    kind = meta["kind"]
    if kind == "float":
        return _check_number(ctx, keypath, value, meta)
    if kind == "int":
        return _check_number(ctx, keypath, value, meta, integer=True)
    if kind == "bool":
        if not isinstance(value, bool):
            raise ctx.error(keypath, f"expected true or false, got {value!r}")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise ctx.error(keypath, f"expected a string, got {type(value).__name__} {value!r}")
        if meta["choices"] and value not in meta["choices"]:
            close = difflib.get_close_matches(value, meta["choices"], n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ctx.error(keypath, f"expected one of {list(meta['choices'])}, got {value!r}{hint}")
        return value
    if kind in ("floats", "ints"):
        if not isinstance(value, list):
            raise ctx.error(keypath, f"expected a list of numbers, got {type(value).__name__} {value!r}")
        if meta["n"] is not None and len(value) != meta["n"]:
            raise ctx.error(keypath, f"expected {meta['n']} values, got {len(value)}")
        return tuple(
            _check_number(ctx, f"{keypath}[{i}]", v, meta, integer=kind == "ints")
            for i, v in enumerate(value)
        )
    if kind == "vectors":
        if not isinstance(value, list) or not all(isinstance(v, list) and len(v) == 3 for v in value):
            raise ctx.error(keypath, "expected a list of [x, y, z] rotation vectors in arcsec, one per head")
        vmeta = dict(meta, lo=-36000.0, hi=36000.0)
        return tuple(
            tuple(_check_number(ctx, f"{keypath}[{i}]", x, vmeta) for x in v) for i, v in enumerate(value)
        )
    if kind == "intervals":
        if not isinstance(value, list) or not all(isinstance(v, list) and len(v) == 2 for v in value):
            raise ctx.error(keypath, "expected a list of [start_s, stop_s] pairs, e.g. [[0.0, 100.0]]")
        out = []
        imeta = dict(meta, lo=-1e7, hi=1e7)
        for i, (a, b) in enumerate(value):
            a = _check_number(ctx, f"{keypath}[{i}]", a, imeta)
            b = _check_number(ctx, f"{keypath}[{i}]", b, imeta)
            if b <= a:
                raise ctx.error(f"{keypath}[{i}]", f"interval [{a:g}, {b:g}] must have stop_s > start_s")
            if out and a < out[-1][1]:
                raise ctx.error(f"{keypath}[{i}]", "intervals must be sorted and must not overlap")
            out.append((a, b))
        return tuple(out)
    raise AssertionError(kind)  # pragma: no cover


def _unknown_key_message(key, known):
    """'unknown key' with the fix: the unit-suffixed form, or the closest known key."""
    with_unit = [k for k in known if k.startswith(key + "_") and k[len(key) + 1 :] in _UNITS]
    if with_unit:
        return f"key {key!r} has no unit; did you mean {with_unit[0]}?"
    # a key with a wrong unit: same stem, other suffix
    stem = re.sub(r"_(" + "|".join(sorted(_UNITS, key=len, reverse=True)) + r")$", "", key)
    same_stem = [k for k in known if stem != key and k.startswith(stem + "_")]
    if same_stem:
        return f"unknown key {key!r} (wrong unit?); did you mean {same_stem[0]}?"
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]}?" if close else f"; known keys: {', '.join(known)}"
    return f"unknown key {key!r}{hint}"


def _build(ctx, cls, data, prefix):
    if not isinstance(data, dict):
        raise ctx.error(prefix, f"expected a table [{prefix}], got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.metadata.get("kind") != "internal"}
    kwargs = {}
    for key, value in data.items():
        keypath = f"{prefix}.{key}" if prefix else key
        if key not in fields:
            raise ctx.error(keypath, _unknown_key_message(key, list(fields)))
        meta = fields[key].metadata
        kind = meta["kind"]
        if kind == "table":
            kwargs[key] = _build(ctx, meta["cls"], value, keypath)
        elif kind == "tables":
            if not isinstance(value, list):
                raise ctx.error(keypath, f"expected an array of tables [[{keypath}]]")
            kwargs[key] = tuple(_build(ctx, meta["cls"], v, f"{keypath}[{i}]") for i, v in enumerate(value))
        else:
            kwargs[key] = _convert(ctx, keypath, value, meta)
    return cls(**kwargs)


def _cross_checks(ctx, sc):
    """Constraints between keys (the cover within the scan, noise band order, head counts, ...)."""
    T = sc.scan.duration_s
    for i, (a, b) in enumerate(sc.cover.open_s):
        if a < 0.0 or b > T:
            raise ctx.error(
                f"cover.open_s[{i}]", f"interval [{a:g}, {b:g}] s lies outside the scan [0, {T:g}] s"
            )
    r = sc.scan.residual
    if not r.noise_f_min_hz < r.noise_f_max_hz:
        raise ctx.error("scan.residual.noise_f_max_hz", "noise_f_max_hz must be larger than noise_f_min_hz")
    if sc.scan.q_BI0 is not None and abs(math.fsum(x * x for x in sc.scan.q_BI0) - 1.0) > 1e-6:
        raise ctx.error("scan.q_BI0", "q_BI0 must be a unit quaternion (scalar first)")
    n = sc.star_trackers.n_heads
    errs = sc.truth.tracker_mount_errors_arcsec
    if errs is not None and len(errs) != n:
        raise ctx.error(
            "truth.tracker_mount_errors_arcsec",
            f"expected {n} rotation vectors (one per head), got {len(errs)}",
        )
    if sc.faults.time_tag_offset_ms and len(sc.faults.time_tag_offset_ms) != n:
        raise ctx.error(
            "faults.time_tag_offset_ms",
            f"expected {n} values (one per head), got {len(sc.faults.time_tag_offset_ms)}",
        )
    for name in ("dropout", "gap"):
        for i, item in enumerate(getattr(sc.faults, name)):
            if item.stop_s <= item.start_s:
                raise ctx.error(f"faults.{name}[{i}].stop_s", "stop_s must be larger than start_s")
            if name == "dropout" and item.head >= n:
                raise ctx.error(f"faults.{name}[{i}].head", f"head must be 0..{n - 1} (0-based)")
    if sc.catalog.source == "csv" and not sc.catalog.path:
        raise ctx.error("catalog.path", 'source = "csv" needs path = "FILE.csv"')
    if sc.polygon is not None:
        _polygon_checks(ctx, sc)


def _polygon_checks(ctx, sc):
    """Constraints of ``[polygon]``: explicit start all or none, enough points, after the ACAC scan."""
    p = sc.polygon
    explicit = [p.start_lat_deg, p.start_lon_deg, p.azimuth_deg]
    if any(v is not None for v in explicit) and not all(v is not None for v in explicit):
        raise ctx.error("polygon.start_lat_deg", "give start_lat_deg, start_lon_deg and azimuth_deg together")
    if not p.points_csv and p.n_points < 3:
        raise ctx.error("polygon.n_points", "the backward intersection needs ≥ 3 reference points")
    start = p.t_mid_s - 0.5 * p.duration_s - POLYGON_TRACKER_MARGIN_S
    if start < sc.scan.duration_s:
        raise ctx.error(
            "polygon.t_mid_s",
            f"the pass (trackers from t = {start:g} s, {POLYGON_TRACKER_MARGIN_S:g} s before the programmed"
            f" interval) must start after the ACAC scan ends at {sc.scan.duration_s:g} s; raise t_mid_s",
        )


def parse_scenario(text, *, source="<string>"):
    """Parse and validate scenario TOML ``text`` (rules: module docstring).

    Parameters
    ----------
    text : str
        The TOML text.
    source : str
        Name used in error messages (a path, or ``builtin:NAME``).

    Returns
    -------
    Scenario
    """
    ctx = _Ctx(source, text)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        line = int(m.group(1)) if m else None
        shown = ctx.lines[line - 1] if line and line <= len(ctx.lines) else None
        raise ParseError(f"not valid TOML: {exc}", path=source, line=line, text=shown) from None
    sc = _build(ctx, Scenario, data, "")
    _cross_checks(ctx, sc)
    return dataclasses.replace(sc, text=text, source=str(source))


def load_scenario(path_or_name):
    """Load a scenario from a TOML file, or a built-in one by name (:data:`BUILTIN_SCENARIOS`).

    Parameters
    ----------
    path_or_name : str or path-like
        ``"paper-acac"`` (DESIGN §5) or the path of a ``.toml`` file.

    Returns
    -------
    Scenario
    """
    name = str(path_or_name)
    if name in BUILTIN_SCENARIOS:
        text = resources.files("boresight.simulation").joinpath("data", f"{name}.toml").read_text("utf-8")
        return parse_scenario(text, source=f"builtin:{name}")
    path = pathlib.Path(name)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        hint = f" (built-in scenarios: {', '.join(BUILTIN_SCENARIOS)})" if not path.suffix else ""
        raise ParseError(f"cannot read scenario: {exc.strerror}{hint}", path=path) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ParseError(f"not UTF-8 text (byte {exc.start})", path=path) from None
    return parse_scenario(text, source=str(path))
