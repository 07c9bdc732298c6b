"""One study run on a worker: scenario and calibration config from the task, the model, the metrics.

:func:`execute_run` is a pure function of its :class:`~.grid.RunTask` (base scenario, params,
seed): the same task gives the same metric columns wherever it runs. A run that raises is returned
as a ``failed`` row (``error`` holds ``ExceptionType: message``); it never raises itself.

BLAS threads are limited to one per worker, so that results do not depend on the executor:
:func:`single_thread_blas` sets ``OMP_NUM_THREADS`` etc. while the local worker processes start, and
:func:`limit_blas_threads` sets every loaded OpenBLAS to one thread inside the worker.
"""

import contextlib
import json
import math
import os
import pathlib
import tempfile
import time
import traceback
import warnings

from .._toml import dump_toml
from ..errors import InputError
from .keys import flatten, set_dotted

__all__ = ["execute_run", "limit_blas_threads", "single_thread_blas"]

_BLAS_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")


def _scenario_and_config(task):
    from ..jobs.calibrate.config import read_config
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
    # a key of the base that a study parameter leaves without effect (a term switched off) is no error
    from_base = set(flatten(task.base)) - set(task.params)
    sc = parse_scenario(
        dump_toml(data),
        source=f"run {task.run_id} (base {task.base_source} + study params)",
        unused_ok=from_base,
    )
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
    from ..jobs.calibrate import run_stages
    from ..jobs.calibrate.report import write_report
    from ..jobs.simulate import simulate_to_dir
    from .metrics import compute_pipeline

    with tempfile.TemporaryDirectory(prefix=f"boresight-{task.run_id}-") as tmp:
        run_dir = pathlib.Path(tmp) / "run"
        simulate_to_dir(sc, run_dir, seed=task.seed)
        marks("simulate")
        st = run_stages(run_dir, config=cfg)
        outcome = write_report(st, pathlib.Path(tmp) / "report", truth_path=run_dir / "truth.json")
        marks("calibrate")
        from ..jobs.calibrate.truth import load_truth, truth_comparison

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


@contextlib.contextmanager
def single_thread_blas():
    """Set the BLAS thread variables of the environment to one (restored on exit), for spawned workers."""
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
