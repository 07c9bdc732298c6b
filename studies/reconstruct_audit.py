"""Full-chain Monte Carlo of the reconstruction's reported covariance (docs/accuracy.md).

Each seed: simulate paper-earth-polygon without its warm-vs-cold alignment shift (so that the
calibrated cold q_VA is the truth of the later pass), calibrate on the ACAC scan, reconstruct q_VI
over the whole tracker stretch of the Earth-observation pass (3770-3829.5 s, its 10-s edges included)
and compare with truth.json. Errors are recomputed here with scipy only.

    python studies/reconstruct_audit.py --seeds 1-40 --out DIR [--workers 2]
    python studies/reconstruct_audit.py --summarize DIR
"""

import argparse
import concurrent.futures as cf
import json
import os
import pathlib
import warnings

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from scipy.spatial.transform import Rotation

ARCSEC = np.pi / 180.0 / 3600.0
CONFIG = "[report]\nfigures = false\nindependent_bound = false\n"


def _scenario_text():
    from importlib import resources

    text = resources.files("boresight.simulation").joinpath("data", "paper-earth-polygon.toml").read_text()
    return text.replace("warm_shift_arcsec = [3.0, -3.5, 2.0]", "warm_shift_arcsec = [0.0, 0.0, 0.0]")


def one(seed, out, calibration_window=None, pass_window=None):
    from boresight.jobs.calibrate import calibrate_run
    from boresight.jobs.reconstruct import reconstruct_run
    from boresight.jobs.simulate import simulate_to_dir
    from boresight.simulation import parse_scenario

    d = pathlib.Path(out) / f"s{seed}"
    (d).mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        simulate_to_dir(parse_scenario(SCENARIO_TEXT), d / "run", seed=seed)
        extra = "" if calibration_window is None else f"[cluster]\nsmoother_window = {calibration_window}\n"
        (d / "cfg.toml").write_text(CONFIG + extra)
        calibrate_run(d / "run", d / "cal", config=d / "cfg.toml")
        rec = reconstruct_run(d / "run", d / "cal", d / "rec.aem", start_s=3770.0, stop_s=3829.5, step_s=0.5,
                              report_dir=d / "rec", figures=False, smoother_window=pass_window)  # fmt: skip
    r = rec.reconstruction
    truth = json.loads((d / "run" / "truth.json").read_text())
    q_true = np.array(_truth_q_VI(truth, r.t_s))
    # δ in V axes, C_true = (I − [δ×]) C_est: scipy's rotation of a passive quaternion q_VI has the
    # matrix C_VIᵀ, so C_est C_trueᵀ is est.inv() * tru (not est * tru.inv(), which is in I axes)
    est = Rotation.from_quat(np.asarray(r.q_VI), scalar_first=True)
    tru = Rotation.from_quat(q_true, scalar_first=True)
    e = (est.inv() * tru).as_rotvec()
    nees = np.einsum("ka,kab,kb->k", e, np.linalg.inv(np.asarray(r.cov_V)), e)
    t = np.asarray(r.t_s)
    edge = (t < t.min() + 10.0) | (t > t.max() - 10.0)
    return {
        "seed": seed,
        "nees_mean": float(nees.mean()),
        "nees_edge": float(nees[edge].mean()),
        "nees_inner": float(nees[~edge].mean()),
        "err_mid_arcsec": (e[t.size // 2] / ARCSEC).tolist(),
        "sigma_mid_arcsec": (np.sqrt(np.diag(np.asarray(r.cov_V)[t.size // 2])) / ARCSEC).tolist(),
    }


def _truth_q_VI(doc, t):
    from boresight.jobs.reconstruct_report import truth_q_VI

    return truth_q_VI(doc, t)


SCENARIO_TEXT = None


def main():
    global SCENARIO_TEXT
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="1-40")
    ap.add_argument("--out", default="reconstruct-audit")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--summarize")
    ap.add_argument("--calibration-window", type=int, help="[cluster] smoother_window of the calibration")
    ap.add_argument("--pass-window", type=int, help="reconstruct --smoother-window (default: reconstruct's own, 121)")
    a = ap.parse_args()
    if a.summarize:
        return summarize(pathlib.Path(a.summarize))
    lo, hi = (int(x) for x in a.seeds.split("-"))
    SCENARIO_TEXT = _scenario_text()
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    with cf.ProcessPoolExecutor(a.workers, initializer=_init, initargs=(SCENARIO_TEXT,)) as ex:
        futs = {
            ex.submit(one, s, str(out), a.calibration_window, a.pass_window): s for s in range(lo, hi + 1)
        }
        with open(out / "runs.jsonl", "a") as f:
            for fu in cf.as_completed(futs):
                try:
                    rec = fu.result()
                except Exception as exc:  # an audit records every failure and goes on
                    rec = {"seed": futs[fu], "error": f"{type(exc).__name__}: {exc}"}
                f.write(json.dumps(rec) + "\n")
                f.flush()
    summarize(out)


def _init(text):
    global SCENARIO_TEXT
    SCENARIO_TEXT = text


def summarize(out):
    from scipy.stats import chi2

    rows = [json.loads(x) for x in (out / "runs.jsonl").read_text().splitlines()]
    ok = [r for r in rows if "error" not in r]
    n = len(ok)
    # within a run the error is dominated by terms constant over the 60-s pass (q_VA, the slow errors):
    # each run is ~one 3-dof draw, so the interval of the mean over runs is that of χ²(3n)/n
    lo, hi = chi2.ppf([0.005, 0.995], 3 * n) / n
    print(f"{n} runs ({len(rows) - n} failed); 99 % interval of a mean NEES: [{lo:.2f}, {hi:.2f}]")
    for key in ("nees_mean", "nees_inner", "nees_edge"):
        print(f"  {key}: {np.mean([r[key] for r in ok]):.2f}")
    z = np.array([np.array(r["err_mid_arcsec"]) / np.array(r["sigma_mid_arcsec"]) for r in ok])
    print("  err/σ at mid-pass: std", np.round(z.std(axis=0), 2), "mean", np.round(z.mean(axis=0), 2))


if __name__ == "__main__":
    main()
