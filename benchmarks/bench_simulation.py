"""Scenario simulator: the reference scenario ``paper-acac`` end to end.

Target: simulating the reference scenario (1000 s, 4 heads at 8 Hz = 32 000 tracker samples, every
telescope transit with its TDI crossing solved, aberration per transit) takes < 5 s, files included.
Rows: ``simulate()`` alone (catalog warm: the bundled Gaia cache built once before timing) and
``simulate_to_dir()`` (all files of the run directory written). No baseline exists to compare with.
"""

import shutil
import tempfile

from _timing import best_time, row


def run(quick):
    from boresight.jobs.simulate import simulate_to_dir
    from boresight.simulation import load_scenario, simulate
    from boresight.sky import load_default_catalog

    load_default_catalog()  # warm the catalog cache (its cold build is bench_sky's business)
    sc = load_scenario("paper-acac")
    repeat = 2 if quick else 5
    rows = []
    t_sim = best_time(lambda: simulate(sc), repeat=repeat)
    r = simulate(sc)
    rows.append(
        row(
            "simulate paper-acac (1000 s, 4 heads x 8 Hz, all transits)",
            t_sim,
            note=f"{r.info['transits']} transits, {len(r.tracker_records)} tracker samples; target < 5 s",
        )
    )
    tmp = tempfile.mkdtemp(prefix="bench_sim_")
    try:
        t_dir = best_time(lambda: simulate_to_dir(sc, tmp), repeat=repeat)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    rows.append(row("simulate paper-acac + write run directory", t_dir, note="target < 5 s"))
    return rows
