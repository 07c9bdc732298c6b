"""Study execution over a :class:`concurrent.futures.Executor` (local processes or Dask), streamed to CSV.

``STUDY_DIR`` holds::

    study.toml     the study file as given (for the record)
    study.json     the resolved study (base scenario included) and its digest: replay and resume use it
    results.csv    one row per finished run, appended and flushed as runs finish

``results.csv`` columns: ``run_id, point_id, rep, seed, status, error, t_simulate_s,
t_calibrate_s, t_metrics_s, t_total_s``, then one ``param:KEY`` column per study key (JSON for
lists), then the metric columns of :mod:`.metrics`. ``status`` is ``ok`` or ``failed`` (``error``
holds ``ExceptionType: message``); floats are written with ``repr`` (exact round trip), NaN as
``nan``, missing as empty. Rows arrive in completion order; readers sort by ``run_id``.

Execution
---------
* The executor is any :class:`concurrent.futures.Executor`: by default a
  ``ProcessPoolExecutor(max_workers=N)`` (spawned processes), or a Dask cluster's
  ``Client(address).get_executor()`` (``--scheduler ADDRESS``). No scheduler of our own.
* Each run is :func:`execute_run` on a :class:`~.spec.RunTask`: a pure function of the task
  (scenario, params, seed). A run that raises is returned as a ``failed`` row; it does not stop the
  study. A *worker* failure (a crashed process) loses the runs in flight: they are not written and a
  restart reruns them.
* Resume: runs whose id is already in ``results.csv`` (``ok`` or ``failed``) are skipped; a torn
  last line (an interrupted write) is dropped first. A STUDY_DIR of another study (other digest)
  is refused.
* BLAS threads are limited to one per worker (``OMP_NUM_THREADS`` etc. set before the local worker
  processes start; Dask's nanny does the same by default), so results do not depend on the executor.
"""

import contextlib
import csv
import io
import json
import math
import os
import pathlib
import sys
import tempfile
import time
import traceback
import warnings
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass

from .._atomic import write_text_atomic
from ..errors import InputError
from .metrics import metric_columns
from .spec import StudySpec, dump_toml, load_study, set_dotted

__all__ = [
    "BASE_COLUMNS",
    "StudySummary",
    "execute_run",
    "load_results",
    "read_study_dir",
    "replay_run",
    "run_study",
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
_TIMING = ("t_simulate_s", "t_calibrate_s", "t_metrics_s", "t_total_s")
_BLAS_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")


def study_columns(spec):
    """The CSV header of a study: base columns, ``param:KEY`` columns, metric columns."""
    return [*BASE_COLUMNS, *(f"param:{k}" for k in spec.param_keys), *metric_columns(spec.metrics)]


# ------------------------------------------------------------------------------------------- a run
def _scenario_and_config(task):
    from ..pipeline_config import read_config
    from ..simulation.scenario import parse_scenario
    from .fastsim import SyntheticParams

    data = json.loads(json.dumps(task.base))  # deep copy
    cal = {}
    for key, value in task.params.items():
        head = key.partition(".")[0]
        if head == "calibration":
            set_dotted(cal, key.partition(".")[2], value)
        elif head != "synthetic":
            set_dotted(data, key, value)
    sc = parse_scenario(dump_toml(data), source=f"run {task.run_id} (base {task.base_source} + study params)")
    if task.model == "pipeline":
        cal.setdefault("report", {}).setdefault("figures", False)
    with tempfile.TemporaryDirectory(prefix="boresight-cfg-") as tmp:
        path = pathlib.Path(tmp) / f"calibration-{task.run_id}.toml"
        path.write_text(dump_toml(cal), encoding="utf-8")
        cfg = read_config(path)
    return sc, cfg, SyntheticParams.from_params(task.params)


def _run_synthetic(task, sc, cfg, synth, marks):
    from .fastsim import realise
    from .metrics import compute_synthetic

    run = realise(sc, synth, cfg, task.seed)
    marks("simulate")
    return compute_synthetic(run, cfg, task.metrics, marks)


def _run_pipeline(task, sc, cfg, marks):
    from ..io.run_writer import simulate_to_dir
    from ..pipeline import run_stages
    from ..pipeline_report import write_report
    from .metrics import compute_pipeline

    with tempfile.TemporaryDirectory(prefix=f"boresight-{task.run_id}-") as tmp:
        run_dir = pathlib.Path(tmp) / "run"
        simulate_to_dir(sc, run_dir, seed=task.seed)
        marks("simulate")
        st = run_stages(run_dir, config=cfg)
        outcome = write_report(st, pathlib.Path(tmp) / "report", truth_path=run_dir / "truth.json")
        marks("calibrate")
        from ..pipeline_report import load_truth, truth_comparison

        q_VI_true = truth_comparison(st, load_truth(run_dir / "truth.json"))["_q_VI_true"]
        info = {"cover_open_s": sc.cover.open_s, "rate_deg_s": sc.scan.rate_deg_s, "q_VI_true": q_VI_true}
        return compute_pipeline(st, outcome, task.metrics, info)


_BLAS_LIMITED = []


def limit_blas_threads():
    """Set every loaded OpenBLAS to one thread (once per process), as threadpoolctl would.

    Multi-threaded BLAS sums in a thread-count-dependent order, so the last bits of a Cholesky
    solve would depend on the worker; with one thread a run is bit-identical wherever it runs.
    Returns the number of libraries limited.
    """
    if _BLAS_LIMITED:
        return _BLAS_LIMITED[0]
    import ctypes

    n = 0
    try:
        with open("/proc/self/maps", encoding="utf-8") as fh:
            libs = sorted({line.split()[-1] for line in fh if "openblas" in line.lower() and "/" in line})
    except OSError:
        libs = []
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for sym in ("openblas_set_num_threads", "scipy_openblas_set_num_threads64_",
                    "scipy_openblas_set_num_threads", "openblas_set_num_threads64_"):  # fmt: skip
            fn = getattr(lib, sym, None)
            if fn is not None:
                fn(ctypes.c_int(1))
                n += 1
                break
    _BLAS_LIMITED.append(n)
    return n


def execute_run(task):
    """Run one study task; returns its row as a dict (never raises for a failing run).

    The metrics are a pure function of the task; timings are wall-clock and are the only columns
    that differ between a run and its replay. BLAS is limited to one thread first
    (:func:`limit_blas_threads`).
    """
    import numpy  # noqa: F401  (load the BLAS libraries before limiting them)
    import scipy.linalg  # noqa: F401

    limit_blas_threads()
    t0 = time.perf_counter()
    times = {}
    last = [t0]

    def marks(label):
        now = time.perf_counter()
        times[label] = now - last[0]
        last[0] = now

    row = {"run_id": task.run_id, "point_id": task.point_id, "rep": task.rep, "seed": task.seed}
    for k, v in task.params.items():
        row[f"param:{k}"] = v
    caught = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            sc, cfg, synth = _scenario_and_config(task)
            if task.model == "synthetic":
                metrics = _run_synthetic(task, sc, cfg, synth, marks)
            else:
                metrics = _run_pipeline(task, sc, cfg, marks)
            marks("metrics")
        row.update(metrics)
        row["status"] = "ok"
        row["error"] = ""
    except Exception as exc:  # a failing run is a result, not a crash of the study
        row["status"] = "failed"
        msg = " ".join(f"{type(exc).__name__}: {exc}".split())
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" [at {pathlib.Path(tb[-1].filename).name}:{tb[-1].lineno}]" if tb else ""
        row["error"] = (msg[:800] + where) if not isinstance(exc, InputError) else msg[:800]
    row["t_simulate_s"] = times.get("simulate", math.nan)
    row["t_calibrate_s"] = times.get("calibrate", math.nan)
    row["t_metrics_s"] = times.get("metrics", math.nan)
    row["t_total_s"] = time.perf_counter() - t0
    row["n_warnings"] = len(caught)
    row["warning"] = (
        " ".join(f"{caught[0].category.__name__}: {caught[0].message}".split())[:300] if caught else ""
    )
    return row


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


def _repair_tail(path):
    """Drop a torn last line (no final newline) left by an interrupted append."""
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        cut = data.rfind(b"\n") + 1
        with open(path, "r+b") as fh:
            fh.truncate(cut)
        return True
    return False


def load_results(study_dir):
    """The rows of ``STUDY_DIR/results.csv`` as dicts of parsed values, sorted by run id."""
    path = pathlib.Path(study_dir) / "results.csv"
    if not path.exists():
        return []
    text = path.read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    rows = [{k: _parse_cell(v) for k, v in r.items()} for r in csv.DictReader(io.StringIO(text))]
    for r in rows:
        for k in ("error", "warning"):
            r[k] = "" if r.get(k) is None else str(r[k])
    rows.sort(key=lambda r: r["run_id"])
    return rows


# ---------------------------------------------------------------------------------------- study dir
def _spec_doc(spec):
    return {
        "format": "boresight-study",
        "format_version": 1,
        "digest": spec.digest,
        "name": spec.name,
        "description": spec.description,
        "seed": spec.seed,
        "runs_per_point": spec.runs_per_point,
        "model": spec.model,
        "metrics": list(spec.metrics),
        "common_random_numbers": spec.common_random_numbers,
        "base_source": spec.base_source,
        "base": spec.base,
        "fixed": spec.fixed,
        "axes": [[[k, list(v)] for k, v in ax] for ax in spec.axes],
        "dispersions": [{"key": d.key, "dist": d.dist, "args": d.args} for d in spec.dispersions],
        "source": spec.source,
        "text": spec.text,
    }


def _spec_from_doc(doc):
    from .spec import Dispersion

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


def _prepare_dir(spec, study_dir):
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


# --------------------------------------------------------------------------------------------- study
@dataclass(frozen=True)
class StudySummary:
    """What one :func:`run_study` call did."""

    study_dir: str
    n_total: int
    n_skipped: int
    n_ok: int
    n_failed: int
    n_lost: int
    wall_s: float
    lost: tuple = ()

    @property
    def n_done(self):
        return self.n_ok + self.n_failed


@contextlib.contextmanager
def _single_thread_blas():
    old = {k: os.environ.get(k) for k in _BLAS_ENV}
    for k in _BLAS_ENV:
        os.environ[k] = "1"
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _progress(enabled, total, completed, name):
    if not enabled:
        return contextlib.nullcontext(None)
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    prog = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[failed]} failed"),
        TimeRemainingColumn(),
        console=Console(file=sys.stderr),
        transient=False,
    )
    return prog


def run_study(
    spec,
    study_dir,
    *,
    executor=None,
    workers=None,
    scheduler=None,
    progress=True,
    max_runs=None,
    max_in_flight=None,
):
    """Run (or resume) a study into ``study_dir``; returns :class:`StudySummary`.

    Parameters
    ----------
    spec : StudySpec or path-like
        The study (a path is read with :func:`~.spec.load_study`).
    study_dir : path-like
        Output directory (module docstring); reused to resume.
    executor : concurrent.futures.Executor, optional
        Used as given (not shut down here). Otherwise ``scheduler`` or ``workers`` choose one.
    workers : int, optional
        Local processes (default: ``os.cpu_count()``).
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:8786``): runs go to ``Client(address).get_executor()``.
    progress : bool
        A rich progress bar on stderr.
    max_runs : int, optional
        Stop after this many runs have been *submitted* in this call (the rest is left for a
        resume; used to test interruption).
    max_in_flight : int, optional
        Tasks submitted ahead of completion (default: 4 per worker, at least 8).
    """
    if not isinstance(spec, StudySpec):
        spec = load_study(spec)
    out = _prepare_dir(spec, study_dir)
    results = out / "results.csv"
    columns = study_columns(spec)
    if results.exists():
        _repair_tail(results)
        with open(results, encoding="utf-8", newline="") as fh:
            header = next(csv.reader(fh), None)
        if header is not None and header != columns:
            raise InputError(f"{results}: its columns differ from this study's; use a new output directory")
    done = {r["run_id"] for r in load_results(out)}
    tasks = [t for t in spec.tasks() if t.run_id not in done]
    n_total = spec.n_runs
    if max_runs is not None:
        tasks = tasks[: max(0, int(max_runs))]
    t_start = time.perf_counter()
    owned = None
    client = None
    n_ok = n_failed = 0
    lost = []
    with contextlib.ExitStack() as stack:
        if executor is None:
            if scheduler is not None:
                from distributed import Client

                client = stack.enter_context(Client(scheduler))
                executor = client.get_executor(pure=False)
                n_workers = max(1, len(client.scheduler_info().get("workers", {})))
            else:
                n_workers = int(workers or os.cpu_count() or 1)
                import multiprocessing

                stack.enter_context(_single_thread_blas())
                owned = stack.enter_context(
                    ProcessPoolExecutor(
                        max_workers=n_workers, mp_context=multiprocessing.get_context("spawn")
                    )
                )
                executor = owned
        else:
            n_workers = int(workers or os.cpu_count() or 1)
        ahead = max_in_flight or max(8, 4 * n_workers)
        new_file = not results.exists() or results.stat().st_size == 0
        fh = stack.enter_context(open(results, "a", encoding="utf-8", newline=""))
        writer = csv.writer(fh, lineterminator="\n")
        if new_file:
            writer.writerow(columns)
            fh.flush()
        prog = stack.enter_context(_progress(progress, n_total, len(done), spec.name))
        bar = None
        if prog is not None:
            bar = prog.add_task(spec.name, total=n_total, completed=len(done), failed=0)
        pending = {}
        queue = iter(tasks)
        broken = []

        def submit_more():
            while len(pending) < ahead and not broken:
                task = next(queue, None)
                if task is None:
                    return
                try:
                    pending[executor.submit(execute_run, task)] = task
                except Exception as exc:  # a broken pool: the rest is left for a resume
                    broken.append(f"{type(exc).__name__}: {exc}")
                    lost.append((task.run_id, broken[0]))

        submit_more()
        while pending:
            finished, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            for fut in finished:
                task = pending.pop(fut)
                try:
                    row = fut.result()
                except Exception as exc:  # the worker died: the run is lost, not failed
                    lost.append((task.run_id, f"{type(exc).__name__}: {exc}"))
                    continue
                writer.writerow([_cell(row.get(c)) for c in columns])
                fh.flush()
                if row["status"] == "ok":
                    n_ok += 1
                else:
                    n_failed += 1
                if prog is not None:
                    prog.update(bar, advance=1, failed=n_failed)
            submit_more()
        if broken:
            lost.extend((t.run_id, broken[0]) for t in queue)
    return StudySummary(
        study_dir=str(out),
        n_total=n_total,
        n_skipped=len(done),
        n_ok=n_ok,
        n_failed=n_failed,
        n_lost=len(lost),
        wall_s=time.perf_counter() - t_start,
        lost=tuple(lost),
    )


def replay_run(study_dir, run_id):
    """Rerun one recorded run alone (same task, same seed); returns ``(new_row, recorded_row)``.

    ``recorded_row`` is None when the run is not in ``results.csv`` yet. The metric columns of the
    two rows are identical for a deterministic run; timings differ.
    """
    spec = read_study_dir(study_dir)
    task = spec.task_by_id(run_id)
    row = execute_run(task)
    columns = study_columns(spec)
    new = {c: _parse_cell(_cell(row.get(c))) for c in columns}
    for k in ("error", "warning"):
        new[k] = "" if new.get(k) is None else str(new[k])
    recorded = next((r for r in load_results(study_dir) if r["run_id"] == run_id), None)
    return new, recorded


def compare_rows(a, b):
    """Column names whose values differ between two rows (timings excluded; NaN equals NaN)."""
    diff = []
    for k in set(a) | set(b):
        if k in _TIMING:
            continue
        x, y = a.get(k), b.get(k)
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            continue
        if x != y:
            diff.append(k)
    return sorted(diff)
