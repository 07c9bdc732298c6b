"""Timing helpers shared by the benchmark modules (wall clock, best of several repeats)."""

import time

__all__ = ["best_time", "row"]


def best_time(fn, *, repeat=5, number=1):
    """Best wall time [s] of ``number`` calls of ``fn()`` over ``repeat`` repeats, per call."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def row(name, ours_s, baseline_s=None, baseline="", note=""):
    """One result row; ``ratio`` is baseline time over ours (> 1: ours is faster)."""
    ratio = None if baseline_s is None else baseline_s / ours_s
    return {
        "name": name,
        "ours_s": ours_s,
        "baseline": baseline,
        "baseline_s": baseline_s,
        "ratio": ratio,
        "note": note,
    }
