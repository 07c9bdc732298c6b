"""Scenario validation: TOML data → section dataclasses, with errors that name the fix.

:func:`build_table` converts one TOML table into its dataclass of :mod:`~boresight.simulation.scenario_schema`
following each field's metadata (kind, range, choices), refusing unknown keys and keys without their
unit (:func:`_unknown_key_message`); :func:`cross_checks` applies the constraints between keys;
:func:`unused_key_checks` refuses a key written in the file that the simulator would not use with the
other keys as they are (:data:`CONDITIONAL_KEYS`: a slow-error time constant with no slow error, a
node time with an explicit node, pointing keys beside an explicit ``q_BI0`` ...), so that no setting
is ignored silently. Every error is a :class:`~boresight.errors.ParseError` located by
:class:`CheckContext` (file, line, key path).
"""

import dataclasses
import difflib
import math
import re

from ..errors import ParseError
from .scenario_schema import POLYGON_TRACKER_MARGIN_S

__all__ = []  # internal to :mod:`.scenario`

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


class CheckContext:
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


def build_table(ctx, cls, data, prefix):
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
            kwargs[key] = build_table(ctx, meta["cls"], value, keypath)
        elif kind == "tables":
            if not isinstance(value, list):
                raise ctx.error(keypath, f"expected an array of tables [[{keypath}]]")
            kwargs[key] = tuple(
                build_table(ctx, meta["cls"], v, f"{keypath}[{i}]") for i, v in enumerate(value)
            )
        else:
            kwargs[key] = _convert(ctx, keypath, value, meta)
    return cls(**kwargs)


def cross_checks(ctx, sc):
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


def _slow(kind):
    return lambda sc: sc.noise.tracker_slow_error not in kind


CONDITIONAL_KEYS = (
    ("noise", "tracker_slow_sigma_arcsec", _slow(("gauss-markov", "periodic")),
     'used only with noise.tracker_slow_error = "gauss-markov" or "periodic"'),
    ("noise", "tracker_slow_tau_s", _slow(("gauss-markov",)),
     'used only with noise.tracker_slow_error = "gauss-markov"'),
    ("noise", "tracker_slow_period_s", _slow(("periodic",)),
     'used only with noise.tracker_slow_error = "periodic"'),
    ("noise", "tracker_thermal_period_s", lambda sc: sc.noise.tracker_thermal_amplitude_arcsec == 0.0,
     "used only with noise.tracker_thermal_amplitude_arcsec > 0"),
    ("noise", "tracker_fov_correlation_deg", lambda sc: sc.noise.tracker_fov_error_arcsec == 0.0,
     "used only with noise.tracker_fov_error_arcsec > 0"),
    ("catalog", "path", lambda sc: sc.catalog.source != "csv", 'used only with catalog.source = "csv"'),
    ("catalog", "faint_mag_limit", lambda sc: not sc.catalog.faint_extension,
     "used only with catalog.faint_extension = true"),
    ("catalog", "crossmatch_radius_arcsec", lambda sc: sc.catalog.true_motion == "none",
     'used only with catalog.true_motion = "hipparcos"'),
    ("orbit", "ltan_h", lambda sc: sc.orbit.raan_deg is not None,
     "not used when orbit.raan_deg is given (it places the node)"),
    *(
        ("scan", key, lambda sc: sc.scan.q_BI0 is not None,
         "not used when scan.q_BI0 is given (it sets the start attitude)")
        for key in ("los_elevation_deg", "los_azimuth_deg", "roll_deg")
    ),
    ("polygon", "cross_track_m", lambda sc: sc.polygon is not None and sc.polygon.start_lat_deg is not None,
     "not used when polygon.start_lat_deg, start_lon_deg and azimuth_deg place the strip"),
    *(
        ("polygon", key, lambda sc: sc.polygon is not None and bool(sc.polygon.points_csv),
         "not used when polygon.points_csv gives the reference points")
        for key in ("n_points", "half_width_m", "height_sigma_m")
    ),
)  # fmt: skip
"""``(table, key, unused(scenario), when it is used)``: keys the simulator reads only in some settings."""


def unused_key_checks(ctx, sc, data, unused_ok=()):
    """A ParseError for the first key written in ``data`` that the simulator does not use in ``sc``.

    The message names the key, why it is not used, and the closest key of its table that is used
    (difflib, among the keys of the same unit first), e.g. ``tracker_slow_period_s`` given for a
    Gauss-Markov slow error: did you mean ``tracker_slow_tau_s``? The dotted keys of ``unused_ok``
    are let through.
    """
    for table, key, unused, when in CONDITIONAL_KEYS:
        given = data.get(table)
        if not isinstance(given, dict) or key not in given or not unused(sc) or f"{table}.{key}" in unused_ok:
            continue
        off = {k for t, k, u, _ in CONDITIONAL_KEYS if t == table and u(sc)}
        cls = type(getattr(sc, table))
        used = [
            f.name for f in dataclasses.fields(cls) if f.name not in off and f.metadata.get("kind") != "table"
        ]
        unit = key.rsplit("_", 1)[-1]  # the closest key of the same unit first
        same = [k for k in used if k.rsplit("_", 1)[-1] == unit]
        close = difflib.get_close_matches(key, same, n=1, cutoff=0.6) or difflib.get_close_matches(
            key, used, n=1, cutoff=0.6
        )
        hint = f"; did you mean {table}.{close[0]}?" if close else ""
        raise ctx.error(
            f"{table}.{key}",
            f"key {table}.{key} is not used by the simulator ({when}): remove it or change the key it"
            f" depends on{hint}",
        )
