"""Validating reader of ``instrument.toml``: what the ground knows of the instrument (``docs/formats.md``).

The file is TOML with unit-suffixed keys: top-level ``format`` (``boresight-instrument``),
``format_version`` (``"1"``), ``epoch`` (ISO-8601 in ``time_scale``), ``time_scale`` (UTC, TAI, TT, TDB),
``quaternion_convention`` (exactly ``scalar-first, passive, q_XY: v_X = C(q) v_Y``), then the tables
``[scan]``, ``[cover]``, ``[telescope]`` with ``[telescope.noise]``, ``[cluster]`` and one
``[[star_trackers]]`` per head; their keys are those of the dataclasses below, all mandatory except
the spec-sheet bounds added later, which older files lack and which then read as 0 (stated, not
guessed): per head ``slow_error_sigma_arcsec`` (1σ per axis of the head's slow errors) and
``time_tag_sigma_ms`` (prior 1σ of its time-tag offset), and in ``[cluster]``
``time_tag_common_sigma_ms`` (the part of that offset shared by all heads).

Rules (docs/reliability.md §2, 3, 23, 24): a key that the format does not define is an error (with the
closest known key: ``focal_length`` → ``focal_length_m``), and so is a missing key, a wrong type (an
integer key given as a float, a number as a string), a non-finite or out-of-range value, a
quaternion more than 1e-3 off unit norm (between 1e-6 and 1e-3 it is renormalised and the repair
listed in ``repairs``), a cover interval outside the scan, heads not numbered 0..n−1 or not
``n_heads`` of them, and a head name that is empty, repeated or has spaces (the telemetry header
lists heads as ``INDEX=NAME``). Each error is one :class:`~boresight.errors.ParseError` naming the
file, the line (TOML syntax errors: the parser's line), the key path and the line's text.
"""

import dataclasses
import difflib
import math
import pathlib
import re
import tomllib
from dataclasses import dataclass, fields

from .._lexing import quiet, read_text
from ..errors import InputError, ParseError
from ..frames.time import Epoch

__all__ = [
    "INSTRUMENT_FORMAT",
    "INSTRUMENT_QUATERNION_CONVENTION",
    "ClusterSpec",
    "CoverSpec",
    "HeadSpec",
    "InstrumentDescription",
    "ScanSpec",
    "TelescopeNoiseSpec",
    "TelescopeSpec",
    "read_instrument",
]

INSTRUMENT_FORMAT = "boresight-instrument"
INSTRUMENT_VERSION = "1"
INSTRUMENT_QUATERNION_CONVENTION = "scalar-first, passive, q_XY: v_X = C(q) v_Y"
_AXIS = re.compile(r"[+-]?b[123]")
_INF = math.inf


def _spec(kind, lo=-_INF, hi=_INF, *, lo_open=False):
    return {"kind": kind, "lo": lo, "hi": hi, "lo_open": lo_open}


@dataclass(frozen=True)
class ScanSpec:
    """The commanded scan: body axis (``b1``..``b3``, optional sign), rate [deg/s], duration [s].

    Optionally the attitude-control specification of the residual motion on it (``docs/formats.md``):
    band rms per axis ``residual_sigma_arcsec`` of a low-pass PSD ``∝ 1 / (1 + (f / corner)^n)``
    (``residual_corner_hz``, ``residual_exponent``) on ``[residual_f_min_hz, residual_f_max_hz]``.
    Default 0: not declared, and the smoothing error it causes is not in the covariances.
    """

    axis: str
    rate_deg_s: float
    duration_s: float
    residual_sigma_arcsec: float = 0.0
    residual_corner_hz: float = 0.0
    residual_exponent: float = 0.0
    residual_f_min_hz: float = 0.0
    residual_f_max_hz: float = 0.0


@dataclass(frozen=True)
class CoverSpec:
    """Commanded cover schedule: ``open_s`` = sorted, disjoint ``(open, close)`` intervals [s]."""

    open_s: tuple


@dataclass(frozen=True)
class TelescopeNoiseSpec:
    """Telescope noise specification (1σ; centroid σ scales as 10^(0.2 Δm) from ``centroid_ref_mag``)."""

    centroid_sigma_arcsec: float
    centroid_ref_mag: float
    centroid_floor_arcsec: float
    drift_sigma_px: float
    magnitude_sigma_mag: float


@dataclass(frozen=True)
class TelescopeSpec:
    """Nominal telescope geometry (``boresight.instruments.telescope``); quaternions scalar first."""

    focal_length_m: float
    pixel_pitch_m: float
    chip_columns: tuple
    chip_gap_m: float
    tdi_stages: int
    line_period_s: float
    readout_line_m: float
    magnitude_limit: float
    distortion_k1: float
    q_SB_nominal: tuple
    q_VS_nominal: tuple
    noise: TelescopeNoiseSpec


@dataclass(frozen=True)
class ClusterSpec:
    """Nominal cluster layout, the definition of the frame A and the shared time-tag prior.

    ``time_tag_common_sigma_ms`` is the 1σ of the part of the heads' time-tag offsets common to all
    heads (``cov(δt_p, δt_q) = σ_common²`` for p ≠ q); optional, default 0.
    """

    n_heads: int
    cone_half_angle_deg: float
    cone_axis: str
    first_azimuth_deg: float
    frame_A: str
    time_tag_common_sigma_ms: float = 0.0


@dataclass(frozen=True)
class HeadSpec:
    """One star-tracker head: index, name, nominal mount q_TB, rate and noise specification.

    ``slow_error_sigma_arcsec`` is the spec-sheet bound of the head's slow (thermo-elastic,
    field-of-view) errors, 1σ per T axis; ``time_tag_sigma_ms`` the prior 1σ of its time-tag offset
    (``t_reported − t_true``), the common part (:class:`ClusterSpec`) included. Both optional,
    default 0 (an older file declares neither).

    Optionally the spec sheet splits that bound by spectrum (``docs/formats.md``): an orbit-periodic
    (thermal) part ``slow_error_periodic_sigma_arcsec`` (1σ per axis, i.e. amplitude/√2) with its
    ``slow_error_period_s``, and a field-of-view part ``slow_error_fov_sigma_arcsec`` with its
    correlation length on the sky ``slow_error_fov_correlation_deg``; the root sum of squares of the
    two may not exceed ``slow_error_sigma_arcsec``, whose rest keeps the exponential model.
    """

    index: int
    name: str
    q_TB_nominal: tuple
    rate_hz: float
    sigma_cross_arcsec: float
    sigma_roll_arcsec: float
    fov_half_angle_deg: float
    sun_exclusion_deg: float
    earth_exclusion_deg: float
    earth_margin_height_m: float
    moon_exclusion_deg: float
    slow_error_sigma_arcsec: float = 0.0
    time_tag_sigma_ms: float = 0.0
    slow_error_periodic_sigma_arcsec: float = 0.0
    slow_error_period_s: float = 0.0
    slow_error_fov_sigma_arcsec: float = 0.0
    slow_error_fov_correlation_deg: float = 0.0


@dataclass(frozen=True)
class InstrumentDescription:
    """A validated ``instrument.toml``; ``repairs`` lists renormalised quaternions (key paths)."""

    path: str
    format_version: str
    epoch: Epoch
    time_scale: str
    quaternion_convention: str
    scan: ScanSpec
    cover: CoverSpec
    telescope: TelescopeSpec
    cluster: ClusterSpec
    star_trackers: tuple
    repairs: tuple

    def head(self, index):
        """The :class:`HeadSpec` of head ``index``."""
        for h in self.star_trackers:
            if h.index == index:
                return h
        raise InputError(f"no head {index} in {self.path}")


_POS = _spec("float", 0.0, lo_open=True)
_NONNEG = _spec("float", 0.0)
_ANGLE = _spec("float", 0.0, 180.0)
_SCHEMA = {
    ScanSpec: {
        "axis": _spec("axis"),
        "rate_deg_s": _spec("float", -10.0, 10.0),
        "duration_s": _spec("float", 0.0, 1e7, lo_open=True),
        "residual_sigma_arcsec": _spec("float", 0.0, 3600.0),
        "residual_corner_hz": _spec("float", 0.0, 100.0),
        "residual_exponent": _spec("float", 0.0, 10.0),
        "residual_f_min_hz": _spec("float", 0.0, 100.0),
        "residual_f_max_hz": _spec("float", 0.0, 100.0),
    },
    CoverSpec: {"open_s": _spec("intervals", -1e7, 1e7)},
    TelescopeNoiseSpec: {
        "centroid_sigma_arcsec": _POS,
        "centroid_ref_mag": _spec("float", -5.0, 30.0),
        "centroid_floor_arcsec": _NONNEG,
        "drift_sigma_px": _NONNEG,
        "magnitude_sigma_mag": _NONNEG,
    },
    TelescopeSpec: {
        "focal_length_m": _POS,
        "pixel_pitch_m": _POS,
        "chip_columns": _spec("ints", 1, 1_000_000),
        "chip_gap_m": _NONNEG,
        "tdi_stages": _spec("int", 1, 1_000_000),
        "line_period_s": _POS,
        "readout_line_m": _spec("float", -1.0, 1.0),
        "magnitude_limit": _spec("float", -5.0, 30.0),
        "distortion_k1": _spec("float"),
        "q_SB_nominal": _spec("quat"),
        "q_VS_nominal": _spec("quat"),
        "noise": _spec("table"),
    },
    ClusterSpec: {
        "n_heads": _spec("int", 1, 64),
        "cone_half_angle_deg": _ANGLE,
        "cone_axis": _spec("axis"),
        "first_azimuth_deg": _spec("float", -360.0, 360.0),
        "frame_A": _spec("str"),
        "time_tag_common_sigma_ms": _NONNEG,
    },
    HeadSpec: {
        "index": _spec("int", 0, 63),
        "name": _spec("name"),
        "q_TB_nominal": _spec("quat"),
        "rate_hz": _spec("float", 0.0, 1000.0, lo_open=True),
        "sigma_cross_arcsec": _POS,
        "sigma_roll_arcsec": _POS,
        "fov_half_angle_deg": _spec("float", 0.0, 90.0, lo_open=True),
        "sun_exclusion_deg": _ANGLE,
        "earth_exclusion_deg": _ANGLE,
        "earth_margin_height_m": _NONNEG,
        "moon_exclusion_deg": _ANGLE,
        "slow_error_sigma_arcsec": _NONNEG,
        "time_tag_sigma_ms": _NONNEG,
        "slow_error_periodic_sigma_arcsec": _NONNEG,
        "slow_error_period_s": _spec("float", 0.0, 1e9),
        "slow_error_fov_sigma_arcsec": _NONNEG,
        "slow_error_fov_correlation_deg": _spec("float", 0.0, 180.0),
    },
}
_TOP = (
    "format",
    "format_version",
    "epoch",
    "time_scale",
    "quaternion_convention",
    "scan",
    "cover",
    "telescope",
    "cluster",
    "star_trackers",
)
_TABLES = {"scan": ScanSpec, "cover": CoverSpec, "telescope": TelescopeSpec, "cluster": ClusterSpec}
_SUB = {"noise": TelescopeNoiseSpec}


class _Ctx:
    """Error locations: the line of a key path (``telescope.noise.drift_sigma_px``,
    ``star_trackers[2].name``).

    Best effort: a key set in an inline table or a dotted key is located at its table's header line.
    """

    _TABLE = re.compile(r"^\[(\[)?\s*([A-Za-z0-9_.\-]+)\s*\]")

    def __init__(self, path, text):
        self.path = path
        self.lines = text.splitlines()
        self.repairs = []

    def line_of(self, keypath):
        parts = keypath.split(".")
        m = re.fullmatch(r"(\w+)\[(\d+)\]", parts[0])
        table, nth = (m[1], int(m[2])) if m else (".".join(parts[:-1]), None)
        key = parts[-1] if len(parts) > 1 else parts[0]
        if m and len(parts) == 1:
            key = None
        key_rx = None if key is None else re.compile(re.escape(re.sub(r"\[\d+\]$", "", key)) + r"\s*=")
        table_line, current, count = None, "", -1
        for i, raw in enumerate(self.lines):
            s = raw.strip()
            t = self._TABLE.match(s)
            if t:
                current = t[2]
                if current == table:
                    count += 1
                    if nth is None or count == nth:
                        table_line = i + 1
                continue
            in_table = current == table and (nth is None or count == nth)
            if key_rx is not None and in_table and key_rx.match(s):
                return i + 1
        return table_line

    def error(self, keypath, problem):
        line = self.line_of(keypath)
        text = self.lines[line - 1].strip() if line else None
        return ParseError(problem, path=self.path, line=line, field=keypath, text=text)


def _unknown(key, known):
    stems = [k for k in known if k.startswith(key + "_")]
    if stems:
        return f"key {key!r} has no unit; did you mean {stems[0]}?"
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    return f"unknown key {key!r}" + (
        f"; did you mean {close[0]}?" if close else f"; known keys: {', '.join(known)}"
    )


def _number(ctx, keypath, v, spec, integer=False):
    if isinstance(v, bool) or not isinstance(v, int | float) or (integer and not isinstance(v, int)):
        want = "an integer" if integer else "a number"
        raise ctx.error(keypath, f"expected {want}, got {type(v).__name__} {v!r}")
    x = int(v) if integer else float(v)
    if not math.isfinite(x):
        raise ctx.error(keypath, f"expected a finite number, got {v!r}")
    lo, hi = spec["lo"], spec["hi"]
    if x < lo or x > hi or (spec["lo_open"] and x == lo):
        left = "(" if spec["lo_open"] else "["
        raise ctx.error(keypath, f"value {x!r} out of range {left}{lo:g}, {hi:g}]")
    return x


def _value(ctx, keypath, v, spec):
    kind = spec["kind"]
    if kind in ("float", "int"):
        return _number(ctx, keypath, v, spec, integer=kind == "int")
    if kind in ("str", "axis", "name"):
        if not isinstance(v, str):
            raise ctx.error(keypath, f"expected a string, got {type(v).__name__} {v!r}")
        if kind == "axis" and not _AXIS.fullmatch(v):
            raise ctx.error(keypath, f"expected a body axis such as 'b2' or '-b1', got {v!r}")
        if kind == "name" and not re.fullmatch(r"\S{1,64}", v):
            raise ctx.error(keypath, f"expected a head name of 1-64 characters without spaces, got {v!r}")
        return v
    if kind == "ints":
        if not isinstance(v, list) or not v:
            raise ctx.error(keypath, f"expected a non-empty list of integers, got {v!r}")
        return tuple(_number(ctx, keypath, x, spec, integer=True) for x in v)
    if kind == "quat":
        if not isinstance(v, list) or len(v) != 4:
            raise ctx.error(keypath, f"expected a quaternion [q0, q1, q2, q3] (scalar first), got {v!r}")
        q = [_number(ctx, keypath, x, _spec("float", -2.0, 2.0)) for x in v]
        norm = math.sqrt(math.fsum(x * x for x in q))
        if abs(norm - 1.0) > 1e-3:
            raise ctx.error(keypath, f"quaternion norm {norm!r} differs from 1 by more than 1e-3")
        if abs(norm - 1.0) > 1e-6:
            ctx.repairs.append(f"{keypath}: renormalised (norm {norm!r})")
            q = [x / norm for x in q]
        return tuple(q)
    if kind == "intervals":
        if not isinstance(v, list) or not all(isinstance(p, list) and len(p) == 2 for p in v):
            raise ctx.error(keypath, "expected a list of [start_s, stop_s] pairs, e.g. [[0.0, 100.0]]")
        out = []
        for a, b in v:
            a, b = _number(ctx, keypath, a, spec), _number(ctx, keypath, b, spec)
            if b <= a or (out and a < out[-1][1]):
                raise ctx.error(
                    keypath, f"intervals must be sorted, disjoint, each stop > start; got [{a!r}, {b!r}]"
                )
            out.append((a, b))
        return tuple(out)
    raise AssertionError(kind)  # pragma: no cover


def _build(ctx, cls, data, prefix):
    if not isinstance(data, dict):
        raise ctx.error(prefix, f"expected a table [{prefix}], got {type(data).__name__}")
    schema = _SCHEMA[cls]
    for key in data:
        if key not in schema:
            raise ctx.error(f"{prefix}.{key}", _unknown(key, list(schema)))
    kwargs = {}
    for f in fields(cls):
        keypath = f"{prefix}.{f.name}"
        if f.name not in data:
            if f.default is not dataclasses.MISSING:  # an optional key: its documented default
                kwargs[f.name] = f.default
                continue
            raise ctx.error(keypath, f"missing key {f.name!r} in [{prefix}]")
        spec = schema[f.name]
        if spec["kind"] == "table":
            kwargs[f.name] = _build(ctx, _SUB[f.name], data[f.name], keypath)
        else:
            kwargs[f.name] = _value(ctx, keypath, data[f.name], spec)
    return cls(**kwargs)


def _load_toml(path):
    text = read_text(path)
    if not text.strip():
        raise ParseError("empty file (expected the instrument description)", path=path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"at line (\d+), column (\d+)", str(exc))
        line = int(m[1]) if m else None
        lines = text.splitlines()
        shown = lines[line - 1] if line and line <= len(lines) else None
        field = f"column {m[2]}" if m else None
        raise ParseError(f"not valid TOML: {exc}", path=path, line=line, field=field, text=shown) from None
    except (ValueError, RecursionError) as exc:  # e.g. an integer of > 4300 digits, absurd nesting
        raise ParseError(f"not valid TOML: {type(exc).__name__}: {str(exc)[:200]}", path=path) from None
    return text, data


def _check_slow_split(ctx, i, h):
    """The spectral split of a head's slow-error bound: each part with its scale, inside the bound."""
    for sig, scale in (
        ("slow_error_periodic_sigma_arcsec", "slow_error_period_s"),
        ("slow_error_fov_sigma_arcsec", "slow_error_fov_correlation_deg"),
    ):
        if getattr(h, sig) > 0 and not getattr(h, scale) > 0:
            raise ctx.error(f"star_trackers[{i}].{scale}", f"{sig} > 0 needs {scale} > 0")
    split = math.hypot(h.slow_error_periodic_sigma_arcsec, h.slow_error_fov_sigma_arcsec)
    if split > h.slow_error_sigma_arcsec * (1.0 + 1e-9) + 1e-12:
        raise ctx.error(
            f"star_trackers[{i}].slow_error_sigma_arcsec",
            f'the periodic and field-of-view parts ({split:.6g}" together) exceed the bound'
            f' slow_error_sigma_arcsec = {h.slow_error_sigma_arcsec:g}"',
        )


def _check_residual_spec(ctx, scan):
    """A declared residual-motion spectrum needs its shape and a band."""
    if scan.residual_sigma_arcsec == 0.0:
        return
    for key in ("residual_corner_hz", "residual_f_max_hz"):
        if not getattr(scan, key) > 0.0:
            raise ctx.error(f"scan.{key}", f"residual_sigma_arcsec > 0 needs {key} > 0")
    if not 0.0 < scan.residual_f_min_hz < scan.residual_f_max_hz:
        raise ctx.error(
            "scan.residual_f_min_hz",
            f"need 0 < residual_f_min_hz < residual_f_max_hz, got {scan.residual_f_min_hz:g}"
            f" and {scan.residual_f_max_hz:g} Hz",
        )


def read_instrument(path):
    """Read and validate ``instrument.toml`` (rules: module docstring).

    Returns
    -------
    InstrumentDescription

    Raises
    ------
    ParseError
        Naming file, line, key path and text.
    """
    path = pathlib.Path(path)
    text, data = _load_toml(path)
    ctx = _Ctx(path, text)
    for key in data:
        if key not in _TOP:
            raise ctx.error(key, _unknown(key, list(_TOP)))
    for key in _TOP:
        if key not in data:
            raise ParseError(f"missing top-level key {key!r}", path=path, line=1, field=key)
    for key, want in (
        ("format", INSTRUMENT_FORMAT),
        ("format_version", INSTRUMENT_VERSION),
        ("quaternion_convention", INSTRUMENT_QUATERNION_CONVENTION),
    ):
        if data[key] != want:
            raise ctx.error(
                key, f"expected {want!r}, got {data[key]!r} (the convention is declared, never guessed)"
            )
    scale = data["time_scale"]
    if scale not in ("UTC", "TAI", "TT", "TDB"):
        raise ctx.error("time_scale", f"expected UTC, TAI, TT or TDB, got {scale!r}")
    if not isinstance(data["epoch"], str):
        raise ctx.error("epoch", f"expected an ISO-8601 string, got {data['epoch']!r}")
    try:
        epoch, problems = quiet(Epoch.from_iso, data["epoch"], scale)
    except (InputError, ValueError) as exc:
        problems = [str(exc)]
    if problems:
        raise ctx.error("epoch", f"invalid epoch: {problems[0]}")
    parts = {name: _build(ctx, cls, data[name], name) for name, cls in _TABLES.items()}
    heads_raw = data["star_trackers"]
    if not isinstance(heads_raw, list) or not heads_raw:
        raise ctx.error("star_trackers", "expected one [[star_trackers]] table per head")
    heads = tuple(_build(ctx, HeadSpec, h, f"star_trackers[{i}]") for i, h in enumerate(heads_raw))
    scan, cover, cluster = parts["scan"], parts["cover"], parts["cluster"]
    _check_residual_spec(ctx, scan)
    for a, b in cover.open_s:
        if a < 0.0 or b > scan.duration_s:
            raise ctx.error(
                "cover.open_s", f"interval [{a:g}, {b:g}] s lies outside the scan [0, {scan.duration_s:g}] s"
            )
    if cluster.n_heads != len(heads):
        raise ctx.error(
            "cluster.n_heads", f"n_heads = {cluster.n_heads} but {len(heads)} [[star_trackers]] tables"
        )
    names = set()
    for i, h in enumerate(heads):
        if h.index != i:
            raise ctx.error(
                f"star_trackers[{i}].index", f"heads must be numbered 0..n-1 in order; got {h.index}"
            )
        if h.name in names:
            raise ctx.error(f"star_trackers[{i}].name", f"head name {h.name!r} repeated")
        names.add(h.name)
        _check_slow_split(ctx, i, h)
    return InstrumentDescription(
        path=str(path),
        format_version=data["format_version"],
        epoch=epoch,
        time_scale=scale,
        quaternion_convention=data["quaternion_convention"],
        scan=scan,
        cover=cover,
        telescope=parts["telescope"],
        cluster=cluster,
        star_trackers=heads,
        repairs=tuple(ctx.repairs),
    )
