"""`import boresight` must stay under 0.3 s: no heavy imports at top level."""

import subprocess
import sys

from _timing import row


def _import_time(statement, repeat):
    best = float("inf")
    for _ in range(repeat):
        out = subprocess.run(
            [
                sys.executable,
                "-c",
                f"import time; t0 = time.perf_counter(); {statement}; print(time.perf_counter() - t0)",
            ],
            check=True,
            capture_output=True,
            text=True,
        )
        best = min(best, float(out.stdout))
    return best


def run(quick):
    repeat = 3 if quick else 7
    rows = [
        row("import boresight (fresh interpreter, target < 0.3 s)", _import_time("import boresight", repeat))
    ]
    rows.append(
        row(
            "import boresight.attitude + boresight.smoothing",
            _import_time("import boresight.attitude, boresight.smoothing", repeat),
            _import_time("import numpy, scipy.linalg", repeat),
            baseline="import numpy, scipy.linalg",
            note="(ratio < 1: our modules add to numpy/scipy)",
        )
    )
    return rows
