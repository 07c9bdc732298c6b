"""Scaling of simulate + calibrate with the number of transits K (``docs/performance.md``).

The reference scenario ``paper-acac`` (its cover opening 2 s late and closing 2 s early) with the
telescope's detection limit ``telescope.mag_limit`` and the synthetic faint stars
(``catalog.faint_extension``, ``catalog.faint_mag_limit``) raised together, so that K grows with the
star counts (:mod:`boresight.simulation.faint_stars`): about 50, 500, 5 000 and 10 000 transits
(measured 45, 508, 4 801, 9 973; the star-count law is tabulated to G = 16, which caps K there on
this scan: 20 000 would need a longer open-cover time). Each K runs in a fresh process: simulate to
a run directory, then ``calibrate_run`` without figures; per stage the wall time (the pipeline's own
split) and the peak resident memory (``VmHWM``, reset at each stage through the progress callback).
The fitted exponent ``t ∝ K^p`` uses the points from K = 500 up.

Usage: ``python benchmarks/bench_scaling.py [--max-k N] [--json FILE]`` (default ``--max-k 500``:
cheap); ``python benchmarks/run.py scaling --max-k 10000`` from the table runner.
"""

import argparse
import json
import pathlib
import subprocess
import sys

import numpy as np

from _timing import row

# (target K, G limit of the telescope and of the synthetic stars; None: the real catalog only)
POINTS = ((50, None), (500, 12.3), (5_000, 15.0), (10_000, 16.0))
STAGES = ("simulate", "load", "cluster", "star_id", "windows", "alignment", "report")

_CHILD = r"""
import json, pathlib, re, sys, tempfile, time
from importlib import resources

def status(field):
    for ln in open("/proc/self/status"):
        if ln.startswith(field):
            return int(ln.split()[1]) * 1024
    return 0

def reset_peak():
    try:
        open("/proc/self/clear_refs", "w").write("5")
    except OSError:
        pass

from boresight.jobs.calibrate import CalibrationConfig, calibrate_run
from boresight.jobs.simulate import simulate_to_dir
from boresight.simulation import parse_scenario

mag = json.loads(sys.argv[1])
text = resources.files("boresight.simulation").joinpath("data", "paper-acac.toml").read_text("utf-8")
# the cover opens 2 s late and closes 2 s early, as in the first tables of docs/performance.md, so
# that K stays comparable (calibrate now rejects, counted, a star registered past the data's end or
# accumulated from before the first tracker sample: these once stopped the run)
text = text.replace("[[0.0, 100.0],", "[[2.0, 100.0],", 1).replace("[900.0, 1000.0]]", "[900.0, 998.0]]", 1)
if mag is not None:
    text = re.sub(r"(?m)^mag_limit = 9\.5", f"mag_limit = {mag}", text)  # [telescope]
    text = re.sub(r"(?m)^faint_extension = false", "faint_extension = true", text)
    text = text.replace("[catalog]\n", f"[catalog]\nfaint_mag_limit = {mag}\n", 1)
sc = parse_scenario(text, source=f"bench_scaling (G <= {mag})")
tmp = pathlib.Path(tempfile.mkdtemp(prefix="bench_scaling_"))
peak = {}
reset_peak()
t0 = time.perf_counter()
simulate_to_dir(sc, tmp / "run")
t_sim = time.perf_counter() - t0
peak["simulate"] = status("VmHWM:")
current = [None]

def progress(stage, k, n):
    if current[0] is not None:
        peak[current[0]] = status("VmHWM:")
    current[0] = stage if stage != "done" else None
    reset_peak()

cfg = CalibrationConfig(report_figures=False)
out = calibrate_run(tmp / "run", tmp / "report", config=cfg, progress=progress)
res = json.loads((tmp / "report" / "result.json").read_text())
times = dict(out.timings_s)
times["simulate"] = t_sim
K = int(res["accounting"]["star_identification"]["used"])  # matched transits
import shutil
shutil.rmtree(tmp, ignore_errors=True)
print(json.dumps({"times": times, "peak": peak, "K": K}))
"""


def measure(mag):
    """One scenario in a fresh process: ``{"times": {stage: s}, "peak": {stage: bytes}, "K": int}``."""
    here = str(pathlib.Path(__file__).resolve().parent)
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, json.dumps(mag)], capture_output=True, text=True, check=False, cwd=here
    )
    if proc.returncode:
        raise RuntimeError(f"bench_scaling child (G <= {mag}) failed:\n{proc.stderr[-4000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def exponent(K, t):
    """Least-squares slope of log t against log K (points with K ≥ 500); NaN with fewer than two."""
    K, t = np.asarray(K, float), np.asarray(t, float)
    sel = (K >= 400) & (t > 0)  # the K ≈ 500 point and up
    if np.count_nonzero(sel) < 2:
        return float("nan")
    return float(np.polyfit(np.log(K[sel]), np.log(t[sel]), 1)[0])


def measure_all(max_k, log=print):
    results = []
    for target, mag in POINTS:
        if target > max_k:
            continue
        r = measure(mag)
        r["target"], r["mag"] = target, mag
        results.append(r)
        log(_line(r))
    return results


def _mib(p, stage):
    """Peak of a stage [MiB]; the windows run inside the alignment stage's callback (its peak there)."""
    return "    -" if stage not in p else f"{p[stage] / 2**20:5.0f}"


def _line(r):
    t = r["times"]
    p = r["peak"]
    cells = " ".join(f"{t.get(s, float('nan')):8.2f}s/{_mib(p, s)}M" for s in STAGES)
    return f"K={r['K']:6d} (G<={r['mag']}) {cells}"


def table(results):
    head = "       K " + " ".join(f"{s:>16s}" for s in STAGES) + "   calibrate"
    lines = [head]
    for r in results:
        t, p = r["times"], r["peak"]
        cal = sum(v for k, v in t.items() if k != "simulate")
        lines.append(
            f"{r['K']:8d} "
            + " ".join(f"{t.get(s, float('nan')):8.2f}s {_mib(p, s)}M" for s in STAGES)
            + f" {cal:9.2f}s"
        )
    K = [r["K"] for r in results]
    fit = [exponent(K, [r["times"].get(s, 0.0) for r in results]) for s in STAGES]
    cal = exponent(K, [sum(v for k, v in r["times"].items() if k != "simulate") for r in results])
    lines.append("  p(K≥500) " + " ".join(f"{f:16.2f}" for f in fit) + f" {cal:9.2f}")
    return "\n".join(lines)


def run(quick, max_k=500):
    rows = []
    for r in measure_all(50 if quick else max_k, log=lambda s: None):
        cal = sum(v for k, v in r["times"].items() if k != "simulate")
        peak = max(r["peak"].values()) / 2**20
        t_al = r["times"]["alignment"]
        rows.append(
            row(
                f"scaling: simulate + calibrate, K = {r['K']} (G <= {r['mag']})",
                r["times"]["simulate"] + cal,
                note=f"calibrate {cal:.2f} s (alignment {t_al:.2f} s), peak {peak:.0f} MiB",
            )
        )
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-k", type=int, default=500, help="largest target K to run (default 500)")
    parser.add_argument("--json", type=pathlib.Path, help="also write the measurements to this JSON file")
    args = parser.parse_args(argv)
    print("per stage: wall time / peak resident memory (MiB)")
    results = measure_all(args.max_k)
    print(table(results))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(pathlib.Path(__file__).parent))
    raise SystemExit(main())
