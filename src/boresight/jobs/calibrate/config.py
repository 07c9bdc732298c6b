"""The calibration configuration of ``boresight calibrate --config FILE``.

A TOML file with unit-suffixed keys, every key optional (the defaults below are the documented ones).
Unknown tables or keys, wrong types and out-of-range values are one
:class:`~boresight.errors.ParseError` naming the file, line and key path (docs/reliability.md §23)::

    [cluster]
    max_gap_s = 1.0              # largest tracker sample step interpolated across [s]
    max_rate_deg_s = 1.0         # a head sample implying a faster turn is an outlier [deg/s]
    smoother_window = 401        # Savitzky-Golay window of the cluster attitude [samples, odd]:
                                 # 50 s at 8 Hz, for the rate the column drift needs (docs/accuracy.md)
    smoother_order = 3           # its degree ([SB] Sec. 3)
    heads = []                   # head indices (0-based) the calibration may use; [] : all heads

    [star_id]
    alignment_sigma_arcsec = 300.0   # a-priori 1σ of q_VA about nominal, per axis
    search_sigmas = 4.0
    gate_probability = 0.9999
    likelihood_ratio_min = 1000.0
    magnitude_gate_mag = 0.5
    band_mismatch_mag = 0.3
    min_consensus = 5

    [windows]
    n_stars = 11                 # stars per moving window (odd, >= 3; [SB] Sec. 5)
    max_gap_s = 30.0             # a window never spans a larger step between transits [s]
    alpha = 0.001                # false-alarm probability of the per-window chi-square test
    sg_window = 11               # Savitzky-Golay window of the window-attitude sequence [windows]
    sg_order = 2

    [alignment]
    report = "direct"            # which q_VA is "the" result: "direct" (GLS, all transits) or "windows"
    n_iter = 10                  # cap on the Gauss-Newton iterations of the direct solve
    use_drift = true             # solve the column drifts with the positions (roll about the line of sight)

    [systematics]
    slow_error_correlation_s = 1000.0  # correlation time of the heads' declared slow errors [s]
    catalog_epoch_uncertainty = true   # add the position error of a catalog without proper motion

    [report]
    figures = true
    independent_bound = true     # with --truth: the independent Cramér-Rao bound (a few seconds)
    creation_date = ""           # "" : none written (no wall-clock read); else YYYY-MM-DDThh:mm:ss
"""

import dataclasses
import pathlib
import re

from ..._checks import read_input_bytes
from ...errors import ParseError

__all__ = ["CalibrationConfig", "read_config"]


@dataclasses.dataclass(frozen=True)
class CalibrationConfig:
    """Settings of :func:`boresight.jobs.calibrate.calibrate_run` (keys and defaults: module docstring)."""

    cluster_max_gap_s: float = 1.0
    cluster_max_rate_deg_s: float = 1.0
    smoother_window: int = 401
    smoother_order: int = 3
    cluster_heads: tuple = ()
    star_id_alignment_sigma_arcsec: float = 300.0
    star_id_search_sigmas: float = 4.0
    star_id_gate_probability: float = 0.9999
    star_id_likelihood_ratio_min: float = 1000.0
    star_id_magnitude_gate_mag: float = 0.5
    star_id_band_mismatch_mag: float = 0.3
    star_id_min_consensus: int = 5
    window_stars: int = 11
    window_max_gap_s: float = 30.0
    window_alpha: float = 0.001
    window_sg_window: int = 11
    window_sg_order: int = 2
    alignment_report: str = "direct"
    alignment_n_iter: int = 10
    alignment_use_drift: bool = True
    slow_error_correlation_s: float = 1000.0
    catalog_epoch_uncertainty: bool = True
    report_figures: bool = True
    report_independent_bound: bool = True
    report_creation_date: str = ""

    def as_toml_dict(self):
        """The settings as ``{table: {key: value}}`` (the file's layout, for the report)."""
        out = {}
        for (table, key), name in _KEYS.items():
            value = getattr(self, name)
            out.setdefault(table, {})[key] = list(value) if isinstance(value, tuple) else value
        return out


# (table, key) -> (field, kind, lo, hi)
_SCHEMA = {
    ("cluster", "max_gap_s"): ("cluster_max_gap_s", "float", 1e-6, 1e4),
    ("cluster", "max_rate_deg_s"): ("cluster_max_rate_deg_s", "float", 1e-6, 1e3),
    ("cluster", "smoother_window"): ("smoother_window", "odd", 5, 100001),
    ("cluster", "smoother_order"): ("smoother_order", "int", 1, 7),
    ("cluster", "heads"): ("cluster_heads", "heads", 0, 15),
    ("star_id", "alignment_sigma_arcsec"): ("star_id_alignment_sigma_arcsec", "float", 1e-3, 36000.0),
    ("star_id", "search_sigmas"): ("star_id_search_sigmas", "float", 1.0, 100.0),
    ("star_id", "gate_probability"): ("star_id_gate_probability", "float", 0.5, 1.0 - 1e-15),
    ("star_id", "likelihood_ratio_min"): ("star_id_likelihood_ratio_min", "float", 1.0, 1e30),
    ("star_id", "magnitude_gate_mag"): ("star_id_magnitude_gate_mag", "float", 0.0, 30.0),
    ("star_id", "band_mismatch_mag"): ("star_id_band_mismatch_mag", "float", 0.0, 30.0),
    ("star_id", "min_consensus"): ("star_id_min_consensus", "int", 2, 100000),
    ("windows", "n_stars"): ("window_stars", "odd", 3, 100001),
    ("windows", "max_gap_s"): ("window_max_gap_s", "float", 1e-6, 1e7),
    ("windows", "alpha"): ("window_alpha", "float", 1e-15, 0.5),
    ("windows", "sg_window"): ("window_sg_window", "odd", 3, 100001),
    ("windows", "sg_order"): ("window_sg_order", "int", 0, 7),
    ("alignment", "report"): ("alignment_report", ("direct", "windows"), None, None),
    ("alignment", "n_iter"): ("alignment_n_iter", "int", 1, 20),
    ("alignment", "use_drift"): ("alignment_use_drift", "bool", None, None),
    ("systematics", "slow_error_correlation_s"): ("slow_error_correlation_s", "float", 1.0, 1e9),
    ("systematics", "catalog_epoch_uncertainty"): ("catalog_epoch_uncertainty", "bool", None, None),
    ("report", "figures"): ("report_figures", "bool", None, None),
    ("report", "independent_bound"): ("report_independent_bound", "bool", None, None),
    ("report", "creation_date"): ("report_creation_date", "date", None, None),
}
_KEYS = {k: v[0] for k, v in _SCHEMA.items()}
_TABLES = tuple(dict.fromkeys(t for t, _ in _SCHEMA))
_DATE = re.compile(r"^(\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2}(\.\d+)?)?$")


def _line_of(lines, table, key=None):
    current, table_line = None, None
    for i, raw in enumerate(lines, start=1):
        s = raw.strip()
        m = re.match(r"^\[\s*([A-Za-z0-9_.\-]+)\s*\]", s)
        if m:
            current = m[1]
            if current == table:
                table_line = i
            continue
        if key is not None and current == table and re.match(re.escape(key) + r"\s*=", s):
            return i
    return table_line


def _error(path, lines, table, key, problem):
    line = _line_of(lines, table, key)
    text = lines[line - 1].strip() if line else None
    field = table if key is None else f"{table}.{key}"
    return ParseError(problem, path=path, line=line, field=field, text=text)


def _check(path, lines, table, key, value, kind, lo, hi):
    def err(problem):
        return _error(path, lines, table, key, problem)

    if kind == "bool":
        if not isinstance(value, bool):
            raise err(f"expected true or false, got {value!r}")
        return value
    if kind == "date":
        if not isinstance(value, str) or not _DATE.match(value):
            raise err(f"expected '' or 'YYYY-MM-DDThh:mm:ss', got {value!r}")
        return value
    if kind == "heads":
        ok = isinstance(value, list) and all(isinstance(x, int) and not isinstance(x, bool) for x in value)
        if not ok:
            raise err(f"expected a list of head indices (integers), got {value!r}")
        if any(not (lo <= x <= hi) for x in value):
            raise err(f"head indices must be in [{lo}, {hi}], got {value!r}")
        if len(set(value)) != len(value):
            raise err(f"head indices must be distinct, got {value!r}")
        if len(value) == 1:
            raise err(f"the cluster attitude needs at least 2 heads; got {value!r} ([] : all heads)")
        return tuple(sorted(value))
    if isinstance(kind, tuple):
        if value not in kind:
            raise err(f"expected one of {', '.join(map(repr, kind))}, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise err(f"expected a number, got {type(value).__name__} {value!r}")
    if kind in ("int", "odd"):
        if not isinstance(value, int):
            raise err(f"expected an integer, got {value!r}")
        if kind == "odd" and value % 2 == 0:
            raise err(f"expected an odd integer, got {value!r}")
    x = value if kind in ("int", "odd") else float(value)
    if not (lo <= x <= hi):
        raise err(f"value {x!r} out of range [{lo:g}, {hi:g}]")
    return x


def read_config(path):
    """Read and validate a calibration config TOML; returns :class:`CalibrationConfig`.

    Raises
    ------
    ParseError
        Naming file, line and key path: a syntax error, an unknown table or key (with the known
        ones), a wrong type or a value out of range; also a cross-key rule (the moving-window SG
        order must be below its window).
    """
    import tomllib

    path = pathlib.Path(path)
    try:
        text = read_input_bytes(path, 1 << 22).decode("utf-8-sig")
    except ParseError as exc:
        raise ParseError(f"the config file: {exc.problem}", path=path) from None
    except UnicodeDecodeError as exc:
        raise ParseError(f"not UTF-8 text (byte {exc.start})", path=path) from None
    lines = text.splitlines()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"at line (\d+), column (\d+)", str(exc))
        line = int(m[1]) if m else None
        shown = lines[line - 1] if line and line <= len(lines) else None
        raise ParseError(f"not valid TOML: {exc}", path=path, line=line, text=shown) from None
    kwargs = {}
    for table, entries in data.items():
        if table not in _TABLES:
            raise ParseError(
                f"unknown table [{table}]; known tables: {', '.join(_TABLES)}",
                path=path,
                line=_line_of(lines, table),
                field=table,
            )
        if not isinstance(entries, dict):
            raise ParseError(
                f"expected a table [{table}]", path=path, line=_line_of(lines, table), field=table
            )
        known = [k for t, k in _SCHEMA if t == table]
        for key, value in entries.items():
            if (table, key) not in _SCHEMA:
                stems = [k for k in known if k.startswith(key + "_")]
                hint = (
                    f"key {key!r} has no unit; did you mean {stems[0]}?" if stems else f"unknown key {key!r}"
                )
                raise _error(path, lines, table, key, f"{hint}; known keys of [{table}]: {', '.join(known)}")
            name, kind, lo, hi = _SCHEMA[(table, key)]
            kwargs[name] = _check(path, lines, table, key, value, kind, lo, hi)
    cfg = CalibrationConfig(**kwargs)
    if cfg.window_sg_order >= cfg.window_sg_window:
        raise _error(path, lines, "windows", "sg_order", "sg_order must be below sg_window")
    if cfg.smoother_order >= cfg.smoother_window:
        raise _error(path, lines, "cluster", "smoother_order", "smoother_order must be below smoother_window")
    return cfg
