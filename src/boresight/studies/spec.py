"""Study files: a base scenario, a grid and random dispersions over dotted keys (DESIGN §1 job 5).

A study TOML (unit-suffixed keys, like every boresight config)::

    [study]
    name = "paper-fig3"
    description = "..."
    seed = 20260320                  # every run's seed derives from it and the run id
    runs_per_point = 40
    model = "synthetic"              # "synthetic" (in-memory stages, fast) or "pipeline"
    metrics = ["windows", "alignment"]
    common_random_numbers = false    # true: run r has the same seed at every grid point

    [base]
    scenario = "paper-acac"          # a built-in name, or a path relative to this file
    # or, instead of `scenario`, a whole scenario inline: [base.inline.scan] duration_s = ...

    [set]                            # fixed overrides of every run (dotted keys)
    "synthetic.star_density_deg2" = 100.0

    [[axis]]                         # one grid dimension; the keys of one axis vary together
    "calibration.windows.n_stars" = [3, 5, 7]

    [[dispersion]]                   # a random draw per run, from the run's seed
    key = "noise.centroid_sigma_arcsec"
    dist = "uniform"                 # uniform (low, high), normal (mean, sigma),
    low = 0.2                        # loguniform (low, high), choice (values)
    high = 0.4

Keys are dotted paths in three namespaces:

* scenario keys, exactly as in a scenario file: ``noise.centroid_sigma_arcsec``, ``cover.open_s``,
  ``scan.duration_s``, ``star_trackers.n_heads``, ``scan.residual.sinusoid[0].amplitude_arcsec``;
* ``calibration.TABLE.KEY``: the calibration config of :mod:`boresight.pipeline_config`
  (``calibration.windows.n_stars`` is the window size n);
* ``synthetic.KEY``: the parameters of the fast in-memory model (:mod:`.fastsim`), e.g.
  ``synthetic.star_density_deg2``.

The study file is validated as a whole when it is read (unknown tables and keys with the closest
known one, wrong types, axes of unequal length, bad distributions: one
:class:`~boresight.errors.ParseError` naming file, line and key). The *values* of scenario and
calibration keys are validated per run, by the scenario and config parsers: an out-of-range
dispersion value fails that run (recorded with its error), not the study.

Run identity and seeds
----------------------
Grid points are numbered in row-major order of the axes (the first axis varies slowest); run ``r``
of point ``p`` has the id ``pPPPP-rRRRR`` and the seed
``SeedSequence(study_seed, spawn_key=(p, r)).generate_state(1, uint64) >> 1`` (with
``common_random_numbers``, ``spawn_key=(r,)``): any run can be replayed alone from the study file.
"""

import dataclasses
import difflib
import hashlib
import itertools
import json
import math
import pathlib
import re
import tomllib
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ..errors import ParseError
from ..pipeline_config import CalibrationConfig
from ..simulation.scenario import BUILTIN_SCENARIOS, Scenario

__all__ = [
    "DISTRIBUTIONS",
    "MODELS",
    "Dispersion",
    "RunTask",
    "StudySpec",
    "dump_toml",
    "load_study",
    "parse_study",
    "run_seed",
    "scenario_key_kind",
    "set_dotted",
]

MODELS = ("synthetic", "pipeline")
DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "loguniform": ("low", "high"),
    "normal": ("mean", "sigma"),
    "choice": ("values",),
}
_TOP = ("study", "base", "set", "axis", "dispersion")
_STUDY_KEYS = ("name", "description", "seed", "runs_per_point", "model", "metrics", "common_random_numbers")
_INDEXED = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


# ---------------------------------------------------------------------------------------- TOML out
def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as TOML")


def _is_table_array(v):
    return isinstance(v, list | tuple) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def dump_toml(data):
    """TOML text of a nested mapping (tables, arrays of tables, scalars and lists): enough for scenarios."""
    out = []

    def emit(d, prefix):
        for k, v in d.items():
            if not isinstance(v, dict) and not _is_table_array(v):
                out.append(
                    f"{json.dumps(k) if not re.match(r'^[A-Za-z0-9_-]+$', k) else k} = {_toml_value(v)}"
                )
        for k, v in d.items():
            name = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                out.append(f"\n[{name}]")
                emit(v, name)
            elif _is_table_array(v):
                for item in v:
                    out.append(f"\n[[{name}]]")
                    emit(item, name)

    emit(data, "")
    return "\n".join(out).lstrip("\n") + "\n"


# ----------------------------------------------------------------------------------- dotted keys
def _parts(key):
    parts = []
    for p in key.split("."):
        m = _INDEXED.match(p)
        if not m:
            raise ValueError(f"bad key component {p!r} in {key!r}")
        parts.append((m[1], None if m[2] is None else int(m[2])))
    return parts


def set_dotted(data, key, value):
    """Set ``data[a][b]...`` for the dotted ``key`` (``a.b[0].c`` indexes an array of tables)."""
    parts = _parts(key)
    d = data
    for name, idx in parts[:-1]:
        if idx is None:
            d = d.setdefault(name, {})
        else:
            arr = d.setdefault(name, [])
            while len(arr) <= idx:
                arr.append({})
            d = arr[idx]
    name, idx = parts[-1]
    if idx is None:
        d[name] = value
    else:
        arr = d.setdefault(name, [])
        while len(arr) <= idx:
            arr.append(None)
        arr[idx] = value


def scenario_key_kind(key):
    """The field kind of a scenario key (``"float"``, ``"intervals"`` ...); ValueError with a hint."""
    cls = Scenario
    path = []
    for i, (name, idx) in enumerate(_parts(key)):
        fields = {f.name: f for f in dataclasses.fields(cls) if f.metadata.get("kind") != "internal"}
        if name not in fields:
            close = difflib.get_close_matches(name, list(fields), n=1, cutoff=0.5)
            where = ".".join(path) or "the scenario"
            hint = (
                f"; did you mean {'.'.join([*path, close[0]])}?" if close else f"; known: {', '.join(fields)}"
            )
            raise ValueError(f"{where} has no key {name!r}{hint}")
        meta = fields[name].metadata
        kind = meta["kind"]
        path.append(name)
        last = i == len(_parts(key)) - 1
        if kind == "table":
            if idx is not None:
                raise ValueError(f"{'.'.join(path)} is a table, not an array of tables: drop [{idx}]")
            if last:
                raise ValueError(f"{key} is a whole table; give one of its keys ({key}.KEY)")
            cls = meta["cls"]
        elif kind == "tables":
            if last:
                if idx is not None:
                    raise ValueError(f"{key}: give a key of the table ({key}.KEY)")
                return "tables"
            if idx is None:
                raise ValueError(f"{'.'.join(path)} is an array of tables: index it, {'.'.join(path)}[0].KEY")
            cls = meta["cls"]
        else:
            if not last:
                raise ValueError(f"{'.'.join(path)} is a value, not a table")
            if idx is not None:
                raise ValueError(f"{key}: an index is only allowed on arrays of tables")
            return kind
    raise ValueError(f"empty key {key!r}")  # pragma: no cover


def _calibration_keys():
    return {f"{t}.{k}" for t, keys in CalibrationConfig().as_toml_dict().items() for k in keys}


def check_key(key):
    """Validate a dotted study key (any namespace); returns the namespace. ValueError with the fix."""
    if not isinstance(key, str) or not key:
        raise ValueError(f"a key must be a non-empty dotted string, got {key!r}")
    head, _, rest = key.partition(".")
    if head == "calibration":
        known = sorted(_calibration_keys())
        if rest not in known:
            close = difflib.get_close_matches(rest, known, n=1, cutoff=0.5)
            hint = f"; did you mean calibration.{close[0]}?" if close else f"; known: {', '.join(known)}"
            raise ValueError(f"unknown calibration key {key!r}{hint}")
        return "calibration"
    if head == "synthetic":
        from .fastsim import SyntheticParams

        known = [f.name for f in dataclasses.fields(SyntheticParams)]
        if rest not in known:
            close = difflib.get_close_matches(rest, known, n=1, cutoff=0.5)
            hint = f"; did you mean synthetic.{close[0]}?" if close else f"; known: {', '.join(known)}"
            raise ValueError(f"unknown synthetic-model key {key!r}{hint}")
        return "synthetic"
    if head == "scenario" and rest in ("seed",):
        raise ValueError("scenario.seed is set per run from the study seed; do not vary it")
    scenario_key_kind(key)
    return "scenario"


def _flatten(d, prefix=""):
    """``{"a": {"b": 1}}`` → ``{"a.b": 1}`` (quoted dotted keys pass through unchanged)."""
    out = {}
    for k, v in d.items():
        name = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            out.update(_flatten(v, name))
        else:
            out[name] = v
    return out


def _plain(v):
    """TOML values made hashable-free plain Python (tuples → lists) for JSON and re-dumping."""
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    return v


# -------------------------------------------------------------------------------------- the spec
@dataclass(frozen=True)
class Dispersion:
    """One random dispersion: ``key`` drawn per run from ``dist`` with ``args`` (see module docstring)."""

    key: str
    dist: str
    args: dict

    def draw(self, rng):
        a = self.args
        if self.dist == "uniform":
            return float(rng.uniform(a["low"], a["high"]))
        if self.dist == "loguniform":
            return float(math.exp(rng.uniform(math.log(a["low"]), math.log(a["high"]))))
        if self.dist == "normal":
            return float(rng.normal(a["mean"], a["sigma"]))
        values = a["values"]
        return _plain(values[int(rng.integers(len(values)))])


@dataclass(frozen=True)
class RunTask:
    """Everything a worker needs for one run (picklable; no open files, no executor state)."""

    run_id: str
    point_id: int
    rep: int
    seed: int
    params: dict
    model: str
    metrics: tuple
    base: dict
    base_source: str


def run_seed(study_seed, point_id, rep, *, common_random_numbers=False):
    """The seed of run ``rep`` of point ``point_id`` (module docstring), an int in [0, 2**63)."""
    key = (int(rep),) if common_random_numbers else (int(point_id), int(rep))
    ss = np.random.SeedSequence(int(study_seed), spawn_key=key)
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


@dataclass(frozen=True)
class StudySpec:
    """A validated study (module docstring). ``digest`` identifies it (resume refuses another study)."""

    name: str
    description: str
    seed: int
    runs_per_point: int
    model: str
    metrics: tuple
    common_random_numbers: bool
    base: dict
    base_source: str
    fixed: dict
    axes: tuple
    dispersions: tuple
    text: str
    source: str

    @property
    def digest(self):
        doc = {
            "seed": self.seed,
            "runs_per_point": self.runs_per_point,
            "model": self.model,
            "metrics": list(self.metrics),
            "crn": self.common_random_numbers,
            "base": self.base,
            "fixed": self.fixed,
            "axes": [list(map(list, ax)) for ax in self.axes],
            "dispersions": [dataclasses.asdict(d) for d in self.dispersions],
        }
        blob = json.dumps(doc, sort_keys=True, default=str).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    @property
    def varied_keys(self):
        """Keys that change between runs (grid axes, then dispersions), in order."""
        keys = [k for ax in self.axes for k, _ in ax]
        keys += [d.key for d in self.dispersions if d.key not in keys]
        return tuple(keys)

    @property
    def param_keys(self):
        """Every key set by the study (fixed, grid, dispersion), in a stable order."""
        keys = list(self.fixed)
        keys += [k for k in self.varied_keys if k not in keys]
        return tuple(keys)

    def points(self):
        """Grid points: a list of ``{key: value}`` (one empty point when there is no axis)."""
        if not self.axes:
            return [{}]
        pts = []
        for combo in itertools.product(*[range(len(ax[0][1])) for ax in self.axes]):
            p = {}
            for ax, i in zip(self.axes, combo, strict=True):
                for k, values in ax:
                    p[k] = _plain(values[i])
            pts.append(p)
        return pts

    @property
    def n_runs(self):
        return len(self.points()) * self.runs_per_point

    def task(self, point_id, rep, points=None):
        pts = self.points() if points is None else points
        seed = run_seed(self.seed, point_id, rep, common_random_numbers=self.common_random_numbers)
        params = dict(self.fixed)
        params.update(pts[point_id])
        if self.dispersions:
            rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(7,)))
            for d in self.dispersions:
                params[d.key] = d.draw(rng)
        return RunTask(
            run_id=f"p{point_id:04d}-r{rep:04d}",
            point_id=point_id,
            rep=rep,
            seed=seed,
            params=params,
            model=self.model,
            metrics=self.metrics,
            base=self.base,
            base_source=self.base_source,
        )

    def tasks(self):
        pts = self.points()
        return [self.task(p, r, pts) for p in range(len(pts)) for r in range(self.runs_per_point)]

    def task_by_id(self, run_id):
        m = re.match(r"^p(\d+)-r(\d+)$", str(run_id))
        if not m:
            raise ParseError(f"run id {run_id!r} is not of the form pPPPP-rRRRR", path=self.source)
        p, r = int(m[1]), int(m[2])
        if p >= len(self.points()) or r >= self.runs_per_point:
            raise ParseError(
                f"run id {run_id!r} is outside this study ({len(self.points())} points x "
                f"{self.runs_per_point} runs)",
                path=self.source,
            )
        return self.task(p, r)


# ----------------------------------------------------------------------------------------- parsing
def _line_of(lines, needle):
    pat = re.compile(r"^\s*\"?" + re.escape(needle) + r"\"?\s*=")
    for i, raw in enumerate(lines, start=1):
        if pat.match(raw) or raw.strip() in (f"[{needle}]", f"[[{needle}]]"):
            return i
    return None


class _Ctx:
    def __init__(self, source, text):
        self.source = source
        self.lines = text.splitlines()

    def error(self, field, problem, needle=None):
        needle = needle or field.split(".")[-1]
        line = _line_of(self.lines, needle)
        shown = self.lines[line - 1].strip() if line else None
        return ParseError(problem, path=self.source, line=line, field=field, text=shown)


def _base_scenario(ctx, base, directory):
    if not isinstance(base, dict):
        raise ctx.error("base", "expected a table [base] with scenario = NAME|PATH or [base.inline]")
    unknown = set(base) - {"scenario", "inline"}
    if unknown:
        raise ctx.error(f"base.{sorted(unknown)[0]}", "unknown key; [base] takes scenario or [base.inline]")
    if ("scenario" in base) == ("inline" in base):
        raise ctx.error("base", "give exactly one of scenario = NAME|PATH and [base.inline]")
    from ..simulation.scenario import parse_scenario

    if "inline" in base:
        data, source = base["inline"], f"{ctx.source} [base.inline]"
        if not isinstance(data, dict):
            raise ctx.error("base.inline", "expected a table [base.inline] holding a scenario")
        text = dump_toml(data)
    else:
        name = base["scenario"]
        if not isinstance(name, str):
            raise ctx.error("base.scenario", f"expected a string, got {name!r}")
        if name in BUILTIN_SCENARIOS:
            text = resources.files("boresight.simulation").joinpath("data", f"{name}.toml").read_text("utf-8")
            source = f"builtin:{name}"
        else:
            path = pathlib.Path(name)
            if not path.is_absolute():
                path = directory / path
            try:
                text = path.read_bytes().decode("utf-8-sig")
            except OSError as exc:
                raise ctx.error(
                    "base.scenario",
                    f"cannot read {path}: {exc.strerror}; built-in scenarios: {', '.join(BUILTIN_SCENARIOS)}",
                ) from None
            source = str(path)
        data = tomllib.loads(text)
    parse_scenario(text, source=source)  # the base itself must be valid
    return _plain(data), source


def _check_values(ctx, field, key, values):
    try:
        check_key(key)
    except ValueError as exc:
        raise ctx.error(field, str(exc), needle=key) from None
    return values


def parse_study(text, *, source="<string>", directory="."):
    """Parse and validate study TOML ``text`` (module docstring); returns :class:`StudySpec`.

    ``directory`` resolves a relative ``[base] scenario`` path (the study file's folder).
    """
    ctx = _Ctx(source, text)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        line = int(m[1]) if m else None
        shown = ctx.lines[line - 1] if line and line <= len(ctx.lines) else None
        raise ParseError(f"not valid TOML: {exc}", path=source, line=line, text=shown) from None
    for k in data:
        if k not in _TOP:
            close = difflib.get_close_matches(k, _TOP, n=1)
            hint = f"; did you mean [{close[0]}]?" if close else f"; known tables: {', '.join(_TOP)}"
            raise ctx.error(k, f"unknown table {k!r}{hint}")
    st = data.get("study")
    if not isinstance(st, dict):
        raise ctx.error("study", "a study needs a [study] table (name, seed, runs_per_point, model, metrics)")
    for k in st:
        if k not in _STUDY_KEYS:
            close = difflib.get_close_matches(k, _STUDY_KEYS, n=1)
            hint = f"; did you mean {close[0]}?" if close else f"; known keys: {', '.join(_STUDY_KEYS)}"
            raise ctx.error(f"study.{k}", f"unknown key{hint}")
    name = st.get("name", pathlib.Path(str(source)).stem)
    if not isinstance(name, str) or not re.match(r"^[A-Za-z0-9_.\-]+$", name):
        raise ctx.error("study.name", f"expected a name of letters, digits, '_', '-', '.', got {name!r}")
    description = st.get("description", "")
    if not isinstance(description, str):
        raise ctx.error("study.description", "expected a string")
    seed = st.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise ctx.error("study.seed", f"expected an integer in [0, 2**63), got {seed!r}")
    rpp = st.get("runs_per_point")
    if isinstance(rpp, bool) or not isinstance(rpp, int) or not 1 <= rpp <= 9999:
        raise ctx.error("study.runs_per_point", f"expected an integer in [1, 9999], got {rpp!r}")
    model = st.get("model", "synthetic")
    if model not in MODELS:
        raise ctx.error("study.model", f"expected one of {', '.join(MODELS)}, got {model!r}")
    from .metrics import metric_groups

    groups = metric_groups(model)
    metrics = st.get("metrics", list(groups))
    if not isinstance(metrics, list) or not metrics or not all(isinstance(m, str) for m in metrics):
        raise ctx.error("study.metrics", f"expected a non-empty list of names from {', '.join(groups)}")
    for m in metrics:
        if m not in groups:
            close = difflib.get_close_matches(m, list(groups), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ctx.error(
                "study.metrics",
                f"metric {m!r} is not available for model {model!r}{hint}; available: {', '.join(groups)}",
            )
    crn = st.get("common_random_numbers", False)
    if not isinstance(crn, bool):
        raise ctx.error("study.common_random_numbers", "expected true or false")
    if "base" not in data:
        raise ctx.error("base", 'a study needs [base] with scenario = NAME|PATH (e.g. "paper-acac")')
    base, base_source = _base_scenario(ctx, data["base"], pathlib.Path(directory))

    fixed = {}
    raw_set = data.get("set", {})
    if not isinstance(raw_set, dict):
        raise ctx.error("set", "expected a table [set] of dotted keys")
    for k, v in _flatten(raw_set).items():
        fixed[k] = _plain(_check_values(ctx, f"set.{k}", k, v))

    axes = []
    raw_axes = data.get("axis", [])
    if not isinstance(raw_axes, list):
        raise ctx.error("axis", "expected an array of tables [[axis]]")
    seen = set(fixed)
    for i, ax in enumerate(raw_axes):
        flat = _flatten(ax)
        if not flat:
            raise ctx.error(f"axis[{i}]", "an [[axis]] needs at least one key = [values]", needle="axis")
        n = None
        entries = []
        for k, values in flat.items():
            _check_values(ctx, f"axis[{i}].{k}", k, values)
            if not isinstance(values, list) or not values:
                raise ctx.error(f"axis[{i}].{k}", "expected a non-empty list of values", needle=k)
            if n is not None and len(values) != n:
                raise ctx.error(
                    f"axis[{i}].{k}",
                    f"keys of one axis vary together: expected {n} values, got {len(values)}",
                    needle=k,
                )
            if k in seen:
                raise ctx.error(f"axis[{i}].{k}", "key already set by [set] or another axis", needle=k)
            seen.add(k)
            n = len(values)
            entries.append((k, tuple(_plain(values))))
        axes.append(tuple(entries))

    dispersions = []
    raw_disp = data.get("dispersion", [])
    if not isinstance(raw_disp, list):
        raise ctx.error("dispersion", "expected an array of tables [[dispersion]]")
    for i, d in enumerate(raw_disp):
        field = f"dispersion[{i}]"
        key, dist = d.get("key"), d.get("dist")
        if not isinstance(key, str):
            raise ctx.error(field, 'a [[dispersion]] needs key = "dotted.key"', needle="dispersion")
        _check_values(ctx, f"{field}.key", key, None)
        if key in seen:
            raise ctx.error(
                f"{field}.key", f"key {key!r} already set by [set], an axis or a dispersion", needle="key"
            )
        seen.add(key)
        if dist not in DISTRIBUTIONS:
            raise ctx.error(
                f"{field}.dist",
                f"expected dist one of {', '.join(DISTRIBUTIONS)}, got {dist!r}",
                needle="dist",
            )
        want = DISTRIBUTIONS[dist]
        args = {k: v for k, v in d.items() if k not in ("key", "dist")}
        if set(args) != set(want):
            raise ctx.error(
                field,
                f"dist = {dist!r} takes exactly {', '.join(want)}; got {', '.join(args) or 'none'}",
                needle="dist",
            )
        if dist == "choice":
            if not isinstance(args["values"], list) or not args["values"]:
                raise ctx.error(f"{field}.values", "expected a non-empty list", needle="values")
        else:
            for k in want:
                v = args[k]
                if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                    raise ctx.error(f"{field}.{k}", f"expected a finite number, got {v!r}", needle=k)
            a, b = (float(args[k]) for k in want)
            if dist in ("uniform", "loguniform") and not a < b:
                raise ctx.error(field, f"{dist} needs low < high, got {a!r}, {b!r}", needle="high")
            if dist == "loguniform" and a <= 0:
                raise ctx.error(f"{field}.low", "loguniform needs low > 0", needle="low")
            if dist == "normal" and b < 0:
                raise ctx.error(f"{field}.sigma", "sigma must be >= 0", needle="sigma")
            args = {k: float(args[k]) for k in want}
        dispersions.append(Dispersion(key=key, dist=dist, args=_plain(args)))

    return StudySpec(
        name=name,
        description=description,
        seed=int(seed),
        runs_per_point=int(rpp),
        model=model,
        metrics=tuple(metrics),
        common_random_numbers=crn,
        base=base,
        base_source=base_source,
        fixed=fixed,
        axes=tuple(axes),
        dispersions=tuple(dispersions),
        text=text,
        source=str(source),
    )


def load_study(path):
    """Read and validate a study TOML file (:func:`parse_study`)."""
    path = pathlib.Path(path)
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except OSError as exc:
        raise ParseError(f"cannot read the study file: {exc.strerror or exc}", path=path) from None
    except UnicodeDecodeError as exc:
        raise ParseError(f"not UTF-8 text (byte {exc.start})", path=path) from None
    return parse_study(text, source=str(path), directory=path.parent)
