"""Monte Carlo studies: runs per minute with 1 and 2 local workers, and where time goes.

Rows, for each model:

* ``synthetic`` — the fast in-memory path (paper-acac telescope/cover, 10 stars/deg², metrics
  ``alignment`` + ``windows``): a study of N runs on ``ProcessPoolExecutor`` with 1 and 2 workers
  (spawned processes; start-up included, as a user sees it), runs per minute and the 2-vs-1 scaling;
* ``pipeline`` — ``simulate_to_dir`` (the full simulator, files written) + the pipeline's stages and
  report (figures off), same for 1 and 2 workers;
* the per-run split (mean ``t_simulate_s`` / ``t_calibrate_s`` / ``t_metrics_s`` of the rows).

``python benchmarks/run.py studies`` (``--quick``: fewer runs).
"""

import os
import pathlib
import shutil
import tempfile
import textwrap
import time

from _timing import row

STUDY = textwrap.dedent(
    """
    [study]
    name = "bench-{model}"
    seed = 1
    runs_per_point = {runs}
    model = "{model}"
    metrics = {metrics}

    [base]
    scenario = "paper-acac"
    {extra}
    """
)


def _study(tmp, model, runs):
    if model == "synthetic":
        text = STUDY.format(model=model, runs=runs, metrics='["alignment", "windows"]',
                            extra='[set]\n"synthetic.star_density_deg2" = 10.0')  # fmt: skip
    else:
        text = STUDY.format(model=model, runs=runs, metrics='["alignment", "windows", "roll"]', extra="")
    p = pathlib.Path(tmp) / f"{model}.toml"
    p.write_text(text, encoding="utf-8")
    return p


def _timed(path, out, workers):
    from boresight.studies import load_results, run_study

    t0 = time.perf_counter()
    s = run_study(path, out, workers=workers, progress=False)
    wall = time.perf_counter() - t0
    if s.n_failed or s.n_lost:
        raise RuntimeError(f"benchmark study had {s.n_failed} failed and {s.n_lost} lost runs")
    return wall, load_results(out)


def _mean(rows, col):
    x = [r[col] for r in rows if isinstance(r.get(col), float)]
    return sum(x) / len(x) if x else float("nan")


def run(quick):
    rows = []
    tmp = tempfile.mkdtemp(prefix="bench_studies_")
    try:
        for model, runs in (("synthetic", 40 if quick else 200), ("pipeline", 6 if quick else 24)):
            path = _study(tmp, model, runs)
            res = {}
            for workers in (1, 2):
                wall, rr = _timed(path, pathlib.Path(tmp) / f"{model}-{workers}", workers)
                res[workers] = (wall, rr)
                rows.append(
                    row(
                        f"study {model}: {runs} runs, {workers} worker(s)",
                        wall,
                        note=f"{60 * runs / wall:.0f} runs/min (spawn start-up included)",
                    )
                )
            w1, w2 = res[1][0], res[2][0]
            rows.append(row(f"study {model}: scaling 1 -> 2 workers", w2, baseline_s=w1, baseline="1 worker",
                            note=f"speed-up x{w1 / w2:.2f} on {os.cpu_count()} CPUs"))  # fmt: skip
            rr = res[1][1]
            sim, cal, met = (_mean(rr, c) for c in ("t_simulate_s", "t_calibrate_s", "t_metrics_s"))
            rows.append(
                row(
                    f"study {model}: per-run split (1 worker)",
                    sim + cal + met,
                    note=f"simulate {sim:.3f} s, calibrate {cal:.3f} s, metrics {met:.3f} s "
                    f"(first run of a worker includes imports)",
                )
            )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return rows
