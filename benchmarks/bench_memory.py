"""Peak memory of the telemetry readers per record (docs/reliability.md §29).

Generates ``star_trackers.csv`` and ``telescope_stars.csv`` of N records (10⁶; 10⁵ with
``--quick``) in the documented formats, reads each with its validating reader (``sort=True,
dedupe=True``, as calibrate does) in a fresh process and reports the growth of its peak resident
memory (``VmHWM``) during the read beyond the bytes of the reader's final arrays, per record; the
same for a CCSDS AEM of one tracker head (``tracker.aem``, one QUATERNION segment at 16 Hz) read by
``boresight.io.aem_reader.read_aem_with_lines`` (as a mapping's ``aem`` table is read).
Target: ≤ 200 bytes per record. The ``ours`` column is the read time; the note holds the figures.
Found by ``benchmarks/run.py`` like every ``bench_*.py`` (``python benchmarks/run.py memory``);
alone: ``python benchmarks/bench_memory.py [--quick]``.
"""

import pathlib
import sys
import tempfile

import numpy as np

from _timing import row

TARGET_BYTES_PER_RECORD = 200
EPOCH = "2026-03-20T00:00:00.000000000Z"


def write_star_trackers(path, n, n_heads=4):
    """A valid star_trackers.csv of ``n`` records (``n_heads`` heads at 10 Hz, a slow turn)."""
    from boresight.io.star_tracker_reader import _FLAGS_DECL, ST_FRAMES
    from boresight.io.telemetry import QUATERNION_CONVENTION, STAR_TRACKER_COLUMNS, STAR_TRACKER_FORMAT

    k = np.arange(n)
    t = (k // n_heads) * 0.1
    head = k % n_heads
    ang = 1e-4 * t + head
    q = np.column_stack([np.cos(ang / 2), np.sin(ang / 2) * 0.6, np.sin(ang / 2) * 0.8, 0 * ang])
    names = " ".join(f"{i}=ST{i + 1}" for i in range(n_heads))
    hdr = [
        f"# format: {STAR_TRACKER_FORMAT}",
        "# format_version: 1",
        "# time_scale: UTC",
        f"# epoch: {EPOCH}",
        f"# frames: {ST_FRAMES}",
        f"# quaternion: {QUATERNION_CONVENTION}",
        f"# trackers: {names}",
        f"# flags: {_FLAGS_DECL}",
        f"# records: {n}",
        ",".join(STAR_TRACKER_COLUMNS),
    ]
    with open(path, "w") as fh:
        fh.write("\n".join(hdr) + "\n")
        for a in range(0, n, 100_000):
            b = min(n, a + 100_000)
            rows = np.column_stack([t[a:b], head[a:b], q[a:b], np.ones(b - a), np.zeros(b - a)])
            np.savetxt(
                fh, rows, fmt=["%.10f", "%d", "%.17f", "%.17f", "%.17f", "%.17f", "%d", "%d"], delimiter=","
            )


def write_telescope_stars(path, n):
    """A valid telescope_stars.csv of ``n`` records."""
    from boresight.io.telemetry import TELESCOPE_COLUMNS, TELESCOPE_FORMAT
    from boresight.io.telescope_reader import TELESCOPE_FRAMES

    rng = np.random.default_rng(1)
    hdr = [
        f"# format: {TELESCOPE_FORMAT}",
        "# format_version: 1",
        "# time_scale: UTC",
        f"# epoch: {EPOCH}",
        f"# frames: {TELESCOPE_FRAMES}",
        "# mag_band: Gaia G",
        f"# records: {n}",
        "# chip_columns: 2048,2048,2048,2048,2048",
        "# tdi_stages: 128",
        ",".join(TELESCOPE_COLUMNS),
    ]
    with open(path, "w") as fh:
        fh.write("\n".join(hdr) + "\n")
        for a in range(0, n, 100_000):
            b = min(n, a + 100_000)
            m = b - a
            rows = np.column_stack(
                [
                    np.arange(a, b) * 0.01,
                    rng.integers(0, 5, m),
                    rng.uniform(0, 2047, m),
                    rng.normal(0, 0.1, m),
                    rng.uniform(5, 10, m),
                ]
            )
            np.savetxt(fh, rows, fmt=["%.10f", "%d", "%.13f", "%.16f", "%.15f"], delimiter=",")


def write_aem(path, n):
    """A valid CCSDS AEM 2.0 of ``n`` records: one QUATERNION segment of a head at 16 Hz, a slow turn."""
    import datetime

    k = np.arange(n)
    t = k / 16.0  # binary fractions: the epochs are exact with 4 decimals
    ang = 1e-4 * t
    sn, c = np.sin(ang / 2), np.cos(ang / 2)
    q = np.column_stack([0.6 * sn, 0.8 * sn, 0 * sn, c])  # file order Q1 Q2 Q3 QC
    day0 = datetime.date(2026, 3, 20)

    def epoch(x):
        d, s = divmod(float(x), 86400.0)
        h, s = divmod(s, 3600.0)
        m, s = divmod(s, 60.0)
        return f"{day0 + datetime.timedelta(days=int(d))}T{int(h):02d}:{int(m):02d}:{s:07.4f}"

    hdr = [
        "CCSDS_AEM_VERS = 2.0",
        "CREATION_DATE = 2026-03-20T00:00:00",
        "ORIGINATOR = BENCH",
        "",
        "META_START",
        "OBJECT_NAME = SAT",
        "OBJECT_ID = 2026-001A",
        "REF_FRAME_A = GCRF",
        "REF_FRAME_B = STARTRACKER_1",
        "TIME_SYSTEM = UTC",
        f"START_TIME = {epoch(t[0])}",
        f"STOP_TIME = {epoch(t[-1])}",
        "ATTITUDE_TYPE = QUATERNION",
        "META_STOP",
        "",
        "DATA_START",
    ]
    with open(path, "w") as fh:
        fh.write("\n".join(hdr) + "\n")
        for a in range(0, n, 100_000):
            b = min(n, a + 100_000)
            fh.writelines(
                f"{epoch(x)} {r[0]!r} {r[1]!r} {r[2]!r} {r[3]!r}\n"
                for x, r in zip(t[a:b], q[a:b].tolist(), strict=True)
            )
        fh.write("DATA_STOP\n")


def _arrays_nbytes(obj, seen=None):
    """Bytes of the numpy arrays reachable from a reader's result (its final arrays)."""
    import dataclasses

    seen = set() if seen is None else seen
    if id(obj) in seen:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return obj.nbytes if obj.base is None or id(obj.base) not in seen else 0
    if dataclasses.is_dataclass(obj):
        return sum(_arrays_nbytes(getattr(obj, f.name), seen) for f in dataclasses.fields(obj))
    if isinstance(obj, tuple | list):
        return sum(_arrays_nbytes(x, seen) for x in obj)
    return 0


_CHILD = """
import json, resource, sys, time
sys.path[:0] = json.loads(sys.argv[4])
import numpy as np
import boresight.io.readers as readers
from bench_memory import _arrays_nbytes

def rss(field):
    for ln in open("/proc/self/status"):
        if ln.startswith(field):
            return int(ln.split()[1]) * 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024

if sys.argv[1] == "read_aem_with_lines":
    from boresight.io.aem_reader import read_aem_with_lines as reader
    kw = {}
else:
    reader, kw = getattr(readers, sys.argv[1]), {"sort": True, "dedupe": True}
try:
    open("/proc/self/clear_refs", "w").write("5")  # reset the peak (VmHWM)
except OSError:
    pass
base = rss("VmRSS:")
t0 = time.perf_counter()
res = reader(sys.argv[2], **kw)
dt = time.perf_counter() - t0
peak = rss("VmHWM:")
print(json.dumps([peak - base, _arrays_nbytes(res), dt]))
"""


def measure(reader_name, path, n):
    """``(peak RSS bytes per record beyond the final arrays, final bytes per record, seconds)``.

    The read runs in a fresh process; its peak resident memory (``VmHWM``, reset before the read)
    minus its resident memory before the read, minus the bytes of the reader's final arrays.
    """
    import json
    import subprocess

    here = str(pathlib.Path(__file__).resolve().parent)
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, reader_name, str(path), str(n), json.dumps([here, *sys.path])],
        capture_output=True,
        text=True,
        check=True,
    )
    grown, final, dt = json.loads(out.stdout.strip().splitlines()[-1])
    return (grown - final) / n, final / n, dt


def run(quick):
    n = 100_000 if quick else 1_000_000
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for name, writer, reader in (
            ("star_trackers.csv", write_star_trackers, "read_star_trackers"),
            ("telescope_stars.csv", write_telescope_stars, "read_telescope_stars"),
            ("tracker.aem", write_aem, "read_aem_with_lines"),
        ):
            p = pathlib.Path(d) / name
            writer(p, n)
            size = p.stat().st_size
            over, final, dt = measure(reader, p, n)
            ok = "meets" if over <= TARGET_BYTES_PER_RECORD else "MISSES"
            rows.append(
                row(
                    f"memory: read {name} ({n} records)",
                    dt,
                    note=f"peak {over:.0f} B/record beyond the final arrays ({final:.0f} B/record; "
                    f"file {size / n:.0f} B/record): {ok} the {TARGET_BYTES_PER_RECORD} B target",
                )
            )
    return rows


if __name__ == "__main__":
    sys.path.insert(0, str(pathlib.Path(__file__).parent))
    quick = len(sys.argv) > 1 and sys.argv[1] == "--quick"
    for r in run(quick):
        print(f"{r['name']}: {r['ours_s']:.2f} s; {r['note']}")
