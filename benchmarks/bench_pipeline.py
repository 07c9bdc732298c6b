"""The calibration pipeline: ``calibrate_run`` on the reference run directory ``paper-acac``.

Target: < 5 s wall time for the whole calibration, report directory included. Rows: the whole
``calibrate_run`` (figures included), the same without figures, and the per-stage split of the best
run (load, cluster, star_id, windows, alignment, report). The run directory is simulated once, before
timing; the catalog cache is warm. No baseline exists to compare with.
"""

import pathlib
import shutil
import tempfile

from _timing import best_time, row


def run(quick):
    from boresight.jobs.calibrate import CalibrationConfig, calibrate_run
    from boresight.jobs.simulate import simulate_to_dir
    from boresight.simulation import load_scenario

    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bench_pipeline_"))
    repeat = 2 if quick else 5
    rows = []
    try:
        simulate_to_dir(load_scenario("paper-acac"), tmp / "run")
        best = {}

        def full():
            out = calibrate_run(tmp / "run", tmp / "rep")
            if not best or sum(out.timings_s.values()) < sum(best.values()):
                best.clear()
                best.update(out.timings_s)

        t_full = best_time(full, repeat=repeat)
        rows.append(row("calibrate paper-acac (report with figures)", t_full, note="target < 5 s"))
        cfg = CalibrationConfig(report_figures=False)
        t_nofig = best_time(lambda: calibrate_run(tmp / "run", tmp / "rep2", config=cfg), repeat=repeat)
        rows.append(row("calibrate paper-acac (no figures)", t_nofig))
        for stage, t in best.items():
            rows.append(row(f"  stage {stage}", t, note="per-stage split of the best full run"))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return rows
