#!/usr/bin/env python
"""Independent full-pipeline Monte Carlo audit of boresight's reported covariances.

Each run: boresight simulate (library equivalent) -> boresight calibrate (no truth given) ->
errors recomputed here from truth.json with scipy only (no boresight attitude code).

Usage:
  python studies/independent_audit.py --seeds 1-200 --out DIR [--scenario paper-acac|FILE.toml] [--workers 2]
  python studies/independent_audit.py --summarize DIR            # table from DIR/runs.jsonl
  python studies/independent_audit.py --check-truth --seeds 1-3 --out DIR   # compare with the package's --truth errors

Per-run records are appended to DIR/runs.jsonl (one JSON object per run) and DIR/runs.csv as
each run finishes.
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import concurrent.futures as cf
import csv
import json
import pathlib
import re
import shutil
import time
import tomllib
import traceback
import warnings as pywarnings

import numpy as np
from scipy.spatial.transform import Rotation

ARCSEC = np.pi / 180.0 / 3600.0
CFG = "[report]\nfigures = false\nindependent_bound = false\n"


# ---------------------------------------------------------------- rotations (scipy only)
def C(q):
    """Passive DCM of a scalar-first passive quaternion: v_B = C v_I. scipy's active matrix is C^T."""
    return Rotation.from_quat(np.asarray(q, float), scalar_first=True).as_matrix().T


def q_of(Cm):
    """Scalar-first passive quaternion of a passive DCM (q0 >= 0)."""
    q = Rotation.from_matrix(Cm.T).as_quat(scalar_first=True)
    return q if q[0] >= 0 else -q


def delta(C_est, C_true):
    """delta with C_true = (I - [delta x]) C_est, components in the estimated frame [rad]."""
    return Rotation.from_matrix(C_est @ C_true.T).as_rotvec()


def truth_frames(truth, instrument, heads_used):
    heads = {int(h["index"]): h for h in truth["star_trackers"]["heads"]}
    qs = []
    for p in heads_used:
        C_BpB = C(heads[p]["q_TB_nominal"]).T @ C(heads[p]["q_TB_true"])
        qs.append(q_of(C_BpB))
    qs = np.array(qs)
    qs = qs * np.sign(qs @ qs[0])[:, None]
    s = qs.sum(axis=0)
    C_AB = C(s / np.linalg.norm(s))
    C_SB = C(truth["telescope"]["q_SB"])
    C_VS = C(truth["telescope"]["q_VS"])
    C_VA = C_VS @ C_SB @ C_AB.T
    C_VS_decl = C(instrument["telescope"]["q_VS_nominal"])
    out = {"q_VA": C_VA, "q_SA": C_VS_decl.T @ C_VA, "q_TA": {}, "q_VT": {}}
    C_VB = C_VS @ C_SB
    for p in heads_used:
        C_TB = C(heads[p]["q_TB_true"])
        out["q_TA"][p] = C_TB @ C_AB.T
        out["q_VT"][p] = C_VB @ C_TB.T
    # also the A of all heads (truth.json's q_AB) for the shift diagnostic
    out["A_shift_arcsec"] = (delta(C(truth["star_trackers"]["q_AB"]), C_AB) / ARCSEC).tolist()
    return out


def errors(result, truth, instrument):
    est = result["estimates"]
    used = [int(p) for p in result["cluster"]["heads_used"]]
    tr = truth_frames(truth, instrument, used)
    out = {}

    def one(name, q_est, cov, C_true):
        d = delta(C(q_est), C_true)
        cov = np.asarray(cov, float)
        sig = np.sqrt(np.diag(cov))
        out[name] = {
            "delta_arcsec": (d / ARCSEC).tolist(),
            "z": (d / sig).tolist(),
            "nees": float(d @ np.linalg.solve(cov, d)),
            "sigma_arcsec": (sig / ARCSEC).tolist(),
        }

    for k in ("q_VA", "q_VA_direct", "q_VA_positions_only", "q_VA_windows", "q_VA_limited"):
        if est.get(k):
            one(k, est[k]["q"], est[k]["cov_rad2"], tr["q_VA"])
    one("q_SA", est["q_SA"]["q"], est["q_SA"]["cov_rad2"], tr["q_SA"])
    for e in est["q_TA"]:
        one(f"q_TA[{int(e['head'])}]", e["q"], e["cov_rad2"], tr["q_TA"][int(e["head"])])
    vt = est["q_VT"]
    ds = []
    for e in vt["heads"]:
        p = int(e["head"])
        one(f"q_VT[{p}]", e["q"], e["cov_rad2"], tr["q_VT"][p])
        ds.append(np.array(out[f"q_VT[{p}]"]["delta_arcsec"]) * ARCSEC)
    if vt.get("cov_joint_rad2") is not None and ds:
        d = np.concatenate(ds)
        cj = np.asarray(vt["cov_joint_rad2"], float)
        if cj.shape == (d.size, d.size):
            out["q_VT_joint"] = {"nees": float(d @ np.linalg.solve(cj, d)), "dof": int(d.size)}
    return out, tr, used


def star_id_check(rep_dir, truth):
    """Compare residuals.csv catalog ids with truth.json telescope_registrations (written rows)."""
    reg = truth.get("telescope_registrations")
    rows = []
    with open(pathlib.Path(rep_dir) / "residuals.csv", encoding="utf-8") as f:
        lines = [ln for ln in f if not ln.startswith("#")]
    for r in csv.DictReader(lines):
        rows.append(r)
    rows.sort(key=lambda r: float(r["t_s"]))
    n_used = sum(r["status"] == "used" for r in rows)
    if reg is None:
        return {"n_rows": len(rows), "n_used": n_used}
    ids = [int(c) for c, w in zip(reg["catalog_id"], reg["written"], strict=True) if w]
    tt = [t for t, w in zip(reg["t_s"], reg["written"], strict=True) if w]
    res = {"n_rows": len(rows), "n_used": n_used, "n_truth_written": len(ids)}
    if len(ids) != len(rows):
        res["mismatch"] = "row count differs"
        return res
    wrong = []
    max_dt = 0.0
    for k, r in enumerate(rows):
        max_dt = max(max_dt, abs(float(r["t_s"]) - tt[k]))
        if r["status"] == "used" and (r["catalog_id"] == "" or int(r["catalog_id"]) != ids[k]):
            wrong.append(k)
    res["n_misid_used"] = len(wrong)
    res["misid_rows"] = wrong
    res["max_abs_dt_s"] = max_dt
    return res


# ---------------------------------------------------------------- one run
def one_run(seed, scenario, work, keep, truth_check=False):
    t_start = time.time()
    run_dir = pathlib.Path(work) / f"run{seed:05d}"
    rep_dir = pathlib.Path(work) / f"rep{seed:05d}"
    rec = {"seed": seed, "scenario": str(scenario), "ok": False}
    try:
        from boresight.jobs.calibrate import calibrate_run
        from boresight.jobs.simulate import simulate_to_dir

        cfg = pathlib.Path(work) / "cfg.toml"
        if not cfg.exists():
            cfg.write_text(CFG)
        with pywarnings.catch_warnings(record=True) as wsim:
            pywarnings.simplefilter("always")
            simulate_to_dir(scenario, run_dir, seed=seed)
        t1 = time.time()
        with pywarnings.catch_warnings(record=True) as wcal:
            pywarnings.simplefilter("always")
            calibrate_run(
                run_dir,
                rep_dir,
                config=cfg,
                truth_path=(run_dir / "truth.json") if truth_check else None,
            )
        t2 = time.time()
        rec["t_sim_s"] = t1 - t_start
        rec["t_cal_s"] = t2 - t1
        result = json.loads((rep_dir / "result.json").read_text())
        truth = json.loads((run_dir / "truth.json").read_text())
        instrument = tomllib.loads((run_dir / "instrument.toml").read_text())
        err, tr, used = errors(result, truth, instrument)
        rec["errors"] = err
        rec["heads_used"] = used
        rec["heads_excluded"] = result["cluster"].get("heads_excluded")
        rec["A_shift_arcsec"] = tr["A_shift_arcsec"]
        rec["star_id"] = {k: v for k, v in result["star_id"].items() if not isinstance(v, list | dict)} | {
            "counts": result["star_id"].get("counts")
        }
        rec["star_id_check"] = star_id_check(rep_dir, truth)
        rec["warnings_result"] = result.get("warnings", [])
        rec["warnings_py"] = sorted({f"{w.category.__name__}: {w.message}" for w in wsim + wcal})
        rec["drift"] = {k: v for k, v in result["estimates"].get("drift", {}).items() if k != "note"}
        rec["ccd_roll_true_arcsec"] = truth["telescope"]["ccd_roll_arcsec"]
        rec["fusion_chi2_per_dof"] = result["cluster"].get("fusion_chi2_per_dof")
        rec["mount_chi2_per_dof"] = result["cluster"].get("mount_chi2_per_dof")
        faults = truth.get("faults", [])
        rec["faults"] = [f.get("kind") for f in faults]
        if truth_check:
            pk = result["truth"]
            cmp = {}
            for name, mine in err.items():
                if name == "q_VT_joint":
                    continue
                if name.startswith("q_TA[") or name.startswith("q_VT["):
                    base, p = name[:4], int(name[5:-1])
                    lst = pk[base]
                    heads = (
                        [int(e["head"]) for e in result["estimates"]["q_TA"]]
                        if base == "q_TA"
                        else [int(e["head"]) for e in result["estimates"]["q_VT"]["heads"]]
                    )
                    theirs = lst[heads.index(p)]
                else:
                    theirs = pk.get(name)
                    if theirs is None:
                        continue
                # package error_arcsec = estimate - truth = -delta
                dd = np.array(mine["delta_arcsec"]) + np.array(theirs["error_arcsec"])
                cmp[name] = {
                    "max_abs_diff_arcsec": float(np.max(np.abs(dd))),
                    "nees_mine": mine["nees"],
                    "nees_pkg": theirs["nees"],
                }
            rec["truth_check"] = cmp
            rec["pkg_star_id"] = pk.get("star_id")
        rec["ok"] = True
    except Exception as exc:  # record and go on
        rec["error"] = f"{type(exc).__name__}: {exc}"
        rec["traceback"] = traceback.format_exc()[-3000:]
    finally:
        if not keep:
            shutil.rmtree(run_dir, ignore_errors=True)
            # keep result.json only
            if (rep_dir / "result.json").exists():
                shutil.copy(rep_dir / "result.json", pathlib.Path(work) / f"result{seed:05d}.json")
            shutil.rmtree(rep_dir, ignore_errors=True)
    rec["t_total_s"] = time.time() - t_start
    return rec


def parse_seeds(s):
    out = []
    for part in s.split(","):
        if "-" in part:
            a, b = part.split("-")
            out.extend(range(int(a), int(b) + 1))
        else:
            out.append(int(part))
    return out


ALL_NAMES = (
    ["q_VA", "q_VA_direct", "q_VA_positions_only", "q_VA_windows", "q_VA_limited", "q_SA"]
    + [f"q_TA[{p}]" for p in range(4)]
    + [f"q_VT[{p}]" for p in range(4)]
)


def csv_row(rec):
    row = {
        "seed": rec["seed"],
        "ok": rec["ok"],
        "t_sim_s": rec.get("t_sim_s"),
        "t_cal_s": rec.get("t_cal_s"),
        "t_total_s": rec.get("t_total_s"),
        "heads_used": " ".join(map(str, rec.get("heads_used", []))),
        "n_in": rec.get("star_id", {}).get("n_in"),
        "n_matched": rec.get("star_id", {}).get("n_matched"),
        "n_misid": rec.get("star_id_check", {}).get("n_misid_used"),
        "n_warnings": len(rec.get("warnings_result", [])),
        "error": rec.get("error", ""),
    }
    for name in ALL_NAMES:
        for i in range(3):
            for k in ("d", "z", "sig"):
                row.setdefault(f"{name}.{k}{i + 1}" + ("_arcsec" if k != "z" else ""), None)
        row.setdefault(f"{name}.nees", None)
    row.setdefault("q_VT_joint.nees", None)
    for name, e in rec.get("errors", {}).items():
        if "z" in e:
            row[f"{name}.nees"] = e["nees"]
            for i in range(3):
                row[f"{name}.d{i + 1}_arcsec"] = e["delta_arcsec"][i]
                row[f"{name}.z{i + 1}"] = e["z"][i]
                row[f"{name}.sig{i + 1}_arcsec"] = e["sigma_arcsec"][i]
        else:
            row[f"{name}.nees"] = e["nees"]
    return row


# ---------------------------------------------------------------- summary
def summarize(out_dir, file=None):
    from scipy.stats import chi2

    recs = [json.loads(ln) for ln in open(pathlib.Path(out_dir) / "runs.jsonl") if ln.strip()]
    ok = [r for r in recs if r["ok"]]
    bad = [r for r in recs if not r["ok"]]
    names = []
    for r in ok:
        for n in r["errors"]:
            if n not in names:
                names.append(n)
    lines = []
    P = lines.append
    P(f"runs: {len(recs)} recorded, {len(ok)} ok, {len(bad)} failed")
    for r in bad:
        P(f"  FAILED seed {r['seed']}: {r.get('error')}")
    if ok:
        tt = np.array([r["t_total_s"] for r in ok])
        P(
            f"time per run (one worker): median {np.median(tt):.1f} s, mean {tt.mean():.1f} s, max {tt.max():.1f} s"
        )
    hdr = (
        f"{'product':22s} {'N':>4s} {'meanNEES':>9s} {'99% interval':>16s} {'in?':>4s}  "
        f"{'z mean (1,2,3)':>22s}  {'z std (1,2,3)':>20s} {'std 99% int':>13s}  {'|z|>3':>6s} {'maxNEES':>8s}"
    )
    P(hdr)
    for n in names:
        es = [r["errors"][n] for r in ok if n in r["errors"]]
        N = len(es)
        if n == "q_VT_joint":
            dof = es[0]["dof"]
            nees = np.array([e["nees"] for e in es])
            lo, hi = chi2.ppf(0.005, dof * N) / N, chi2.ppf(0.995, dof * N) / N
            P(
                f"{n:22s} {N:4d} {nees.mean():9.3f} [{lo:6.3f},{hi:6.3f}] {'yes' if lo <= nees.mean() <= hi else 'NO':>4s}"
                f"  (joint, {dof} dof)"
            )
            continue
        nees = np.array([e["nees"] for e in es])
        z = np.array([e["z"] for e in es])
        lo, hi = chi2.ppf(0.005, 3 * N) / N, chi2.ppf(0.995, 3 * N) / N
        slo, shi = (
            (np.sqrt(chi2.ppf(0.005, N - 1) / (N - 1)), np.sqrt(chi2.ppf(0.995, N - 1) / (N - 1)))
            if N > 1
            else (np.nan, np.nan)
        )
        zm = z.mean(axis=0)
        zs = z.std(axis=0, ddof=1) if N > 1 else np.full(3, np.nan)
        frac = float(np.mean(np.abs(z) > 3))
        inside = lo <= nees.mean() <= hi
        std_in = all(slo <= s <= shi for s in zs)
        P(
            f"{n:22s} {N:4d} {nees.mean():9.3f} [{lo:6.3f},{hi:6.3f}] {'yes' if inside else 'NO':>4s}  "
            f"{zm[0]:+6.2f} {zm[1]:+6.2f} {zm[2]:+6.2f}  {zs[0]:6.2f} {zs[1]:6.2f} {zs[2]:6.2f}"
            f"{'' if std_in else '*':1s} [{slo:.2f},{shi:.2f}]  {frac:6.3f} {nees.max():8.1f}"
        )
    P("(* = some per-axis z std outside its 99% interval; z mean 99% band for N runs ~ ±2.58/sqrt(N))")
    if ok:
        P(f"z-mean 99% band: ±{2.576 / np.sqrt(len(ok)):.3f}")
        # mean sigma per product
        P("median σ [arcsec] per product (axes 1,2,3) and rms error [arcsec]:")
        for n in names:
            if n == "q_VT_joint":
                continue
            es = [r["errors"][n] for r in ok if n in r["errors"]]
            s = np.median([e["sigma_arcsec"] for e in es], axis=0)
            d = np.array([e["delta_arcsec"] for e in es])
            rms = np.sqrt(np.mean(d**2, axis=0))
            mean = d.mean(axis=0)
            P(
                f"  {n:22s} σ med {s[0]:8.3f} {s[1]:8.3f} {s[2]:8.3f} | err rms {rms[0]:8.3f} {rms[1]:8.3f} {rms[2]:8.3f}"
                f" | err mean {mean[0]:+8.3f} {mean[1]:+8.3f} {mean[2]:+8.3f}"
            )
        P("rms of err/σ per axis (sqrt(mean z²), includes any bias):")
        for n in names:
            if n == "q_VT_joint":
                continue
            z = np.array([r["errors"][n]["z"] for r in ok if n in r["errors"]])
            P(f"  {n:22s} {np.sqrt(np.mean(z**2, axis=0)).round(3).tolist()}")
        dr = [r.get("drift", {}) for r in ok]
        for k in (
            "roll_sigma_positions_only_arcsec",
            "roll_sigma_with_drift_arcsec",
            "roll_gain",
            "fit_birge_ratio",
        ):
            v = [d.get(k) for d in dr if isinstance(d.get(k), int | float)]
            if v:
                P(f"drift.{k}: median {np.median(v):.4g} (min {np.min(v):.4g}, max {np.max(v):.4g})")
        hu = {}
        for r in ok:
            hu[tuple(r["heads_used"])] = hu.get(tuple(r["heads_used"]), 0) + 1
        P(f"heads_used sets: {hu}")
        mis = [
            (r["seed"], r["star_id_check"].get("n_misid_used"), r["star_id_check"].get("mismatch"))
            for r in ok
            if r["star_id_check"].get("n_misid_used") or r["star_id_check"].get("mismatch")
        ]
        P(
            f"star id: matched/in median {np.median([r['star_id']['n_matched'] for r in ok]):.0f}/"
            f"{np.median([r['star_id']['n_in'] for r in ok]):.0f}; runs with misidentified used stars or mismatch: {mis}"
        )
        wc = {}
        for r in ok:
            for w in r["warnings_result"]:
                key = re.sub(r"[-+]?\d+(\.\d+)?", "#", w)[:110]
                wc[key] = wc.get(key, 0) + 1
        P("result.json warnings (first 90 chars: count):")
        for k, v in sorted(wc.items(), key=lambda kv: -kv[1]):
            P(f"  {v:4d}  {k}")
        # outliers
        P("runs with any product NEES > 16.3 (chi2(3) p = 0.001), q_VA_limited left out:")
        for r in ok:
            big = {
                n: round(e["nees"], 1)
                for n, e in r["errors"].items()
                if e["nees"] > 16.27 and n not in ("q_VT_joint", "q_VA_limited")
            }
            if big:
                P(f"  seed {r['seed']}: {big}")
    text = "\n".join(lines)
    print(text)
    if file:
        pathlib.Path(file).write_text(text + "\n")
    return text


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="1-200")
    ap.add_argument("--out", default="audit-results")
    ap.add_argument("--scenario", default="paper-acac")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--keep", action="store_true", help="keep run and report directories")
    ap.add_argument("--check-truth", action="store_true", help="also calibrate with truth_path and compare")
    ap.add_argument("--summarize", metavar="DIR")
    ap.add_argument("--deadline-utc", default=None, help="HH:MM: submit no new run after this UTC time")
    ap.add_argument(
        "--config-extra",
        default="",
        help='calibration config TOML appended, e.g. "[cluster]\\nheads = [0, 1]"',
    )
    a = ap.parse_args()
    if a.summarize:
        summarize(a.summarize, pathlib.Path(a.summarize) / "summary.txt")
        return
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    work = out / "work"
    work.mkdir(exist_ok=True)
    (work / "cfg.toml").write_text(CFG + a.config_extra.replace("\\n", "\n") + "\n")
    seeds = parse_seeds(a.seeds)
    done = set()
    jl = out / "runs.jsonl"
    if jl.exists():
        done = {json.loads(ln)["seed"] for ln in jl.open() if ln.strip()}
    seeds = [s for s in seeds if s not in done]
    scen = a.scenario
    if scen.endswith(".toml"):
        scen = str(pathlib.Path(scen).resolve())
    deadline = None
    if a.deadline_utc:
        hh, mm = map(int, a.deadline_utc.split(":"))
        g = time.gmtime()
        deadline = time.mktime((g.tm_year, g.tm_mon, g.tm_mday, hh, mm, 0, 0, 0, 0)) - time.timezone
    csv_path = out / "runs.csv"
    csv_fields = None
    print(f"{len(seeds)} seeds to run, {a.workers} workers", flush=True)
    with cf.ProcessPoolExecutor(max_workers=a.workers) as ex:
        pending = {}
        it = iter(seeds)

        def submit_next():
            if deadline is not None and time.time() > deadline:
                return False
            try:
                s = next(it)
            except StopIteration:
                return False
            pending[ex.submit(one_run, s, scen, str(work), a.keep, a.check_truth)] = s
            return True

        for _ in range(a.workers):
            submit_next()
        while pending:
            fin, _ = cf.wait(list(pending), return_when=cf.FIRST_COMPLETED)
            for f in fin:
                s = pending.pop(f)
                try:
                    rec = f.result()
                except Exception as exc:
                    rec = {"seed": s, "ok": False, "error": f"worker: {exc!r}"}
                with jl.open("a") as fh:
                    fh.write(json.dumps(rec) + "\n")
                row = csv_row(rec)
                if csv_fields is None:
                    if csv_path.exists():
                        with csv_path.open() as fh:
                            csv_fields = next(csv.reader(fh))
                    else:
                        csv_fields = list(row)
                        with csv_path.open("w", newline="") as fh:
                            csv.writer(fh).writerow(csv_fields)
                with csv_path.open("a", newline="") as fh:
                    csv.DictWriter(fh, fieldnames=csv_fields, extrasaction="ignore").writerow(row)
                msg = (
                    f"[{time.strftime('%H:%M:%S', time.gmtime())}] seed {s} ok={rec['ok']} "
                    f"t={rec.get('t_total_s', 0):.1f}s"
                )
                if rec["ok"]:
                    msg += " NEES " + " ".join(
                        f"{n}={e['nees']:.1f}"
                        for n, e in rec["errors"].items()
                        if n in ("q_VA_direct", "q_VA_windows", "q_SA")
                    )
                    if "truth_check" in rec:
                        msg += " maxdiff=%.3g" % max(
                            v["max_abs_diff_arcsec"] for v in rec["truth_check"].values()
                        )
                else:
                    msg += " " + rec.get("error", "")
                print(msg, flush=True)
                submit_next()
    summarize(out, out / "summary.txt")


if __name__ == "__main__":
    main()
