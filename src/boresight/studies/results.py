"""The study directory: the study record, the results table, resume and replay.

``STUDY_DIR`` holds::

    study.toml     the study file as given (for the record)
    study.json     the resolved study (base scenario included) and its digest: replay and resume use it
    results.csv    one row per finished run, appended and flushed as runs finish

``results.csv`` columns: ``run_id, point_id, rep, seed, status, error, t_simulate_s,
t_calibrate_s, t_metrics_s, t_total_s, n_warnings, warning``, then one ``param:KEY`` column per
study key (JSON for lists), then the metric columns of :mod:`.metrics`. ``status`` is ``ok`` or
``failed`` (``error`` holds ``ExceptionType: message``); floats are written with ``repr`` (exact
round trip), NaN as ``nan``, missing as empty. Rows arrive in completion order; readers sort by
``run_id``. A torn last line (an interrupted append) is ignored by readers and dropped on resume.
"""

import contextlib
import csv
import dataclasses
import io
import json
import math
import pathlib

from .._atomic import write_text_atomic
from ..errors import InputError
from .grid import Dispersion, StudySpec
from .metrics import metric_columns
from .worker import execute_run

__all__ = [
    "BASE_COLUMNS",
    "TIMING_COLUMNS",
    "append_results",
    "compare_rows",
    "load_results",
    "prepare_study_dir",
    "read_study_dir",
    "recorded_run_ids",
    "replay_run",
    "study_columns",
]

BASE_COLUMNS = (
    "run_id",
    "point_id",
    "rep",
    "seed",
    "status",
    "error",
    "t_simulate_s",
    "t_calibrate_s",
    "t_metrics_s",
    "t_total_s",
    "n_warnings",
    "warning",
)
TIMING_COLUMNS = ("t_simulate_s", "t_calibrate_s", "t_metrics_s", "t_total_s")
_RESULTS = "results.csv"


def study_columns(spec):
    """The CSV header of a study: base columns, ``param:KEY`` columns, metric columns."""
    return [*BASE_COLUMNS, *(f"param:{k}" for k in spec.param_keys), *metric_columns(spec.metrics)]


# ---------------------------------------------------------------------------------------------- CSV
def _cell(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    if hasattr(v, "item") and not isinstance(v, list | tuple | dict):  # numpy scalars
        return _cell(v.item())
    if isinstance(v, list | tuple | dict):
        return json.dumps(v)
    return str(v)


def _parse_cell(s):
    if s == "":
        return None
    if s in ("true", "false"):
        return s == "true"
    try:
        return int(s)
    except ValueError:
        pass
    try:
        return float(s)
    except ValueError:
        pass
    if s[:1] in "[{":
        try:
            return json.loads(s)
        except ValueError:
            return s
    return s


def _parse_row(cells):
    """A row of CSV cells as parsed values (``error`` and ``warning`` always strings)."""
    row = {k: _parse_cell(v) for k, v in cells.items()}
    for k in ("error", "warning"):
        row[k] = "" if row.get(k) is None else str(row[k])
    return row


def _whole_lines(data):
    """``data`` (str or bytes) without a torn last line (one with no final newline)."""
    nl = "\n" if isinstance(data, str) else b"\n"
    return data if not data or data.endswith(nl) else data[: data.rfind(nl) + 1]


def _repair_tail(path):
    """Drop a torn last line (no final newline) left by an interrupted append."""
    data = path.read_bytes()
    cut = len(_whole_lines(data))
    if cut == len(data):
        return False
    with open(path, "r+b") as fh:
        fh.truncate(cut)
    return True


def load_results(study_dir):
    """The rows of ``STUDY_DIR/results.csv`` as dicts of parsed values, sorted by run id."""
    path = pathlib.Path(study_dir) / _RESULTS
    if not path.exists():
        return []
    text = _whole_lines(path.read_text(encoding="utf-8"))
    rows = [_parse_row(r) for r in csv.DictReader(io.StringIO(text))]
    rows.sort(key=lambda r: r["run_id"])
    return rows


def recorded_run_ids(study_dir, columns):
    """Resume: the ids of the runs in ``results.csv``, after dropping a torn last line.

    Raises InputError when the file's header is not ``columns`` (another study's table).
    """
    results = pathlib.Path(study_dir) / _RESULTS
    if results.exists():
        _repair_tail(results)
        with open(results, encoding="utf-8", newline="") as fh:
            header = next(csv.reader(fh), None)
        if header is not None and header != columns:
            raise InputError(f"{results}: its columns differ from this study's; use a new output directory")
    return {r["run_id"] for r in load_results(study_dir)}


@contextlib.contextmanager
def append_results(study_dir, columns):
    """Open ``results.csv`` to append (the header first when new); yields ``append(row)``, which flushes."""
    results = pathlib.Path(study_dir) / _RESULTS
    new_file = not results.exists() or results.stat().st_size == 0
    with open(results, "a", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        if new_file:
            writer.writerow(columns)
            fh.flush()

        def append(row):
            writer.writerow([_cell(row.get(c)) for c in columns])
            fh.flush()

        yield append


# ---------------------------------------------------------------------------------------- study dir
def _spec_doc(spec):
    return {
        "format": "boresight-study",
        "format_version": 1,
        "digest": spec.digest,
        **dataclasses.asdict(spec),
    }


def _spec_from_doc(doc):
    return StudySpec(
        name=doc["name"],
        description=doc["description"],
        seed=int(doc["seed"]),
        runs_per_point=int(doc["runs_per_point"]),
        model=doc["model"],
        metrics=tuple(doc["metrics"]),
        common_random_numbers=bool(doc["common_random_numbers"]),
        base=doc["base"],
        base_source=doc["base_source"],
        fixed=doc["fixed"],
        axes=tuple(tuple((k, tuple(v)) for k, v in ax) for ax in doc["axes"]),
        dispersions=tuple(Dispersion(d["key"], d["dist"], d["args"]) for d in doc["dispersions"]),
        text=doc["text"],
        source=doc["source"],
    )


def read_study_dir(study_dir):
    """The :class:`~.spec.StudySpec` recorded in ``STUDY_DIR/study.json``."""
    path = pathlib.Path(study_dir) / "study.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(
            f"{path}: cannot read the study record ({exc.strerror}); is this a study directory?"
        ) from None
    if doc.get("format") != "boresight-study":
        raise InputError(f"{path}: not a boresight study record")
    spec = _spec_from_doc(doc)
    if spec.digest != doc["digest"]:
        raise InputError(f"{path}: the recorded digest does not match its content (edited by hand?)")
    return spec


def prepare_study_dir(spec, study_dir):
    """Create ``study_dir`` with the study record, or check that it records this study (resume)."""
    out = pathlib.Path(study_dir)
    out.mkdir(parents=True, exist_ok=True)
    rec = out / "study.json"
    if rec.exists():
        old = read_study_dir(out)
        if old.digest != spec.digest:
            raise InputError(
                f"{out} holds another study ({old.name!r}, digest {old.digest}; this one {spec.digest}): "
                "use a new output directory, or the same study file to resume"
            )
    else:
        write_text_atomic(out / "study.toml", spec.text)
        write_text_atomic(rec, json.dumps(_spec_doc(spec), indent=1, sort_keys=True) + "\n")
    return out


# ------------------------------------------------------------------------------------------- replay
def replay_run(study_dir, run_id):
    """Rerun one recorded run alone (same task, same seed); returns ``(new_row, recorded_row)``.

    ``recorded_row`` is None when the run is not in ``results.csv`` yet. The metric columns of the
    two rows are identical for a deterministic run; timings differ.
    """
    spec = read_study_dir(study_dir)
    task = spec.task_by_id(run_id)
    row = execute_run(task)
    columns = study_columns(spec)
    new = _parse_row({c: _cell(row.get(c)) for c in columns})
    recorded = next((r for r in load_results(study_dir) if r["run_id"] == run_id), None)
    return new, recorded


def compare_rows(a, b):
    """Column names whose values differ between two rows (timings excluded; NaN equals NaN)."""
    diff = []
    for k in set(a) | set(b):
        if k in TIMING_COLUMNS:
            continue
        x, y = a.get(k), b.get(k)
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            continue
        if x != y:
            diff.append(k)
    return sorted(diff)
