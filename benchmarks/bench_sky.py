"""Star catalogs: default-catalog load cold/warm, 10³ cone queries, a 1000 s strip query.

Targets: warm load of the Gaia catalog < 0.5 s. Baselines: a brute-force numpy search for the
cones (dot products against every star), a cold load for the warm one.
"""

import os
import shutil
import tempfile
import time

import numpy as np

from _timing import best_time, row


def _fresh_process_load(cache):
    """Wall time of ``load_gaia()`` in a fresh interpreter (import included), cache dir ``cache``."""
    import subprocess
    import sys

    code = "import time; t0 = time.perf_counter(); from boresight.sky import load_gaia; load_gaia(); "
    code += "print(time.perf_counter() - t0)"
    env = {**os.environ, "BORESIGHT_CACHE_DIR": cache}
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, env=env)
    return float(out.stdout)


def run(quick):
    from boresight.attitude import compose, dcm_from_quat, quat_from_rotvec
    from boresight.constants import DEG
    from boresight.sky import cone, load_gaia, strip

    rows = []
    tmp = tempfile.mkdtemp(prefix="bench_sky_cache_")
    old = os.environ.get("BORESIGHT_CACHE_DIR")
    os.environ["BORESIGHT_CACHE_DIR"] = tmp
    try:
        repeat = 2 if quick else 4
        cold = []
        for _ in range(repeat):
            shutil.rmtree(tmp, ignore_errors=True)
            t0 = time.perf_counter()
            load_gaia()
            cold.append(time.perf_counter() - t0)
        cold_s = min(cold)
        warm_s = best_time(load_gaia, repeat=repeat + 3)
        rows.append(row("Gaia DR3 load, cold (cache cleared, builds cache)", cold_s))
        rows.append(row("Gaia DR3 load, warm (target < 0.5 s)", warm_s, cold_s, "cold load"))
        rows.append(row("Gaia DR3 load, warm, fresh interpreter incl. import", _fresh_process_load(tmp)))

        gaia = load_gaia()
        t0 = time.perf_counter()
        gaia.kdtree  # noqa: B018  (built once per catalog, lazily)
        rows.append(row("kd-tree build (482k stars, once per catalog)", time.perf_counter() - t0))

        rng = np.random.default_rng(3)
        n = 100 if quick else 1000
        centres = rng.normal(size=(n, 3))
        centres /= np.linalg.norm(centres, axis=1, keepdims=True)
        ours = best_time(lambda: cone(gaia, centres, 1.0 * DEG, 9.5), repeat=3)
        nb = 10
        cosr = np.cos(1.0 * DEG)
        bright = gaia.mag <= 9.5

        def brute():
            for c in centres[:nb]:
                np.flatnonzero((gaia.u_I @ c >= cosr) & bright)

        base = best_time(brute, repeat=2) * n / nb
        rows.append(
            row(f"{n} cone queries, 1 deg, G <= 9.5 (one batched call)", ours, base, "numpy brute force")
        )
        one_by_one = best_time(lambda: [cone(gaia, c, 1.0 * DEG, 9.5) for c in centres], repeat=3)
        rows.append(
            row(f"{n} cone queries, 1 deg, G <= 9.5 (one call each)", one_by_one, base, "numpy brute force")
        )

        # 1000 s scan at 0.015 deg/s sampled at 1 Hz; 1.3 deg field (square and circular bound)
        K = 1001
        t = np.arange(K, dtype=np.float64)
        turns = quat_from_rotvec(np.stack([np.zeros(K), np.zeros(K), 0.015 * DEG * t], axis=1))
        q0 = quat_from_rotvec(np.array([0.3, -0.2, 0.1]))
        q_SI = compose(q0[None].repeat(K, 0), turns)
        hits = strip(gaia, q_SI, 0.65 * DEG, 10.0)
        ours = best_time(lambda: strip(gaia, q_SI, 0.65 * DEG, 10.0), repeat=3)
        rows.append(row("strip query, 1000 s scan, 1.3 deg square field", ours, note=f"{hits.size} stars"))
        b = dcm_from_quat(q_SI)[:, 0, :]
        hits = strip(gaia, b, 0.65 * DEG, 10.0)
        ours = best_time(lambda: strip(gaia, b, 0.65 * DEG, 10.0), repeat=3)
        rows.append(row("strip query, 1000 s scan, 1.3 deg circular field", ours, note=f"{hits.size} stars"))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        if old is None:
            os.environ.pop("BORESIGHT_CACHE_DIR", None)
        else:
            os.environ["BORESIGHT_CACHE_DIR"] = old
    return rows
