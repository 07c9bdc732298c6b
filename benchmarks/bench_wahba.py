"""Batched Wahba solvers against a Python loop over scipy's ``Rotation.align_vectors``.

QUEST, the q-method and the SVD method on W windows of n noisy star pairs in one call each, against
``quat_from_align_vectors`` (scipy) called once per window, as a per-window pipeline would.
"""

import numpy as np

from _timing import best_time, row
from boresight.attitude.quaternion import rotate
from boresight.attitude.scipy_bridge import quat_from_align_vectors
from boresight.attitude.wahba import q_method, quest, svd_wahba
from boresight.constants import ARCSEC


def _windows(rng, W, n):
    u_I = rng.normal(size=(W, n, 3))
    u_I /= np.linalg.norm(u_I, axis=-1, keepdims=True)
    q = rng.normal(size=(W, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    u_V = rotate(q[:, None, :], u_I) + rng.normal(size=(W, n, 3)) * ARCSEC
    return u_V, u_I


def run(quick):
    rng = np.random.default_rng(2026)
    W = 200 if quick else 2000
    repeat = 3 if quick else 7
    rows = []
    for n in (3, 10, 30):
        u_V, u_I = _windows(rng, W, n)
        t_q = best_time(lambda: quest(u_V, u_I), repeat=repeat)  # noqa: B023
        t_sp = best_time(
            lambda: [quat_from_align_vectors(u_V[k], u_I[k]) for k in range(W)],  # noqa: B023
            repeat=max(2, repeat // 2),
        )
        rows.append(row(f"quest W={W} n={n}", t_q, t_sp, "scipy align_vectors loop"))
        t_m = best_time(lambda: q_method(u_V, u_I), repeat=repeat)  # noqa: B023
        rows.append(row(f"q_method W={W} n={n}", t_m, t_q, "quest", "ratio > 1: q_method faster"))
        t_s = best_time(lambda: svd_wahba(u_V, u_I), repeat=repeat)  # noqa: B023
        rows.append(row(f"svd_wahba W={W} n={n}", t_s, t_q, "quest", "ratio > 1: svd faster"))
    return rows
