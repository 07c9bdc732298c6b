"""``boresight reconstruct RUN_DIR --calibration REPORT_DIR -o OUT [...]``: arguments and printing.

The job is :func:`boresight.jobs.reconstruct.reconstruct_run`.
"""

import pathlib
import sys

import numpy as np

from ..errors import InputError
from ..io.readers import read_instrument
from ..jobs.reconstruct import read_times_file, reconstruct_run
from ._options import add_smoother_window, add_telemetry_map

__all__ = ["HELP", "add_arguments", "run"]

HELP = "telescope attitude q_VI(t) and rate from the star trackers and a calibration (CCSDS AEM + CSV)"


def add_arguments(p):
    """The arguments of ``boresight reconstruct`` on the subparser ``p``."""
    p.add_argument("run_dir", metavar="RUN_DIR", help="run directory (instrument.toml, star_trackers.csv)")
    p.add_argument("--calibration", metavar="REPORT_DIR", required=True, help="report of boresight calibrate")
    p.add_argument(
        "-o", "--output", metavar="OUT", required=True, help="AEM to write; the CSV goes beside it"
    )
    p.add_argument("--start", type=float, metavar="T", help="first time [s after the run epoch]")
    p.add_argument("--stop", type=float, metavar="T", help="last time [s] (included when on the grid)")
    p.add_argument("--step", type=float, metavar="S", help="time step [s]")
    p.add_argument("--times", metavar="FILE", help="CSV of times (column t_s) instead of a grid")
    p.add_argument(
        "--extrapolate-s",
        type=float,
        default=0.0,
        metavar="S",
        help="allow times up to S seconds beyond the tracker data (default 0: refused)",
    )
    p.add_argument(
        "--creation-date", metavar="YYYY-MM-DDThh:mm:ss", help="AEM CREATION_DATE (default: run epoch)"
    )
    p.add_argument(
        "--report",
        metavar="REPORT_DIR",
        help="report directory: result.json, figures, index.html (default: OUT without suffix + _report)",
    )
    p.add_argument(
        "--truth", metavar="FILE", help="truth.json of a simulated run: report the error against it"
    )
    add_telemetry_map(p)
    p.add_argument(
        "--eop",
        metavar="FILE",
        help="IERS Earth orientation (finals2000A or EOP 14/20 C04) recorded in the report for "
        "Earth-fixed use (q_VI itself is inertial)",
    )
    add_smoother_window(p)


def run(args):
    """Run :func:`~boresight.jobs.reconstruct.reconstruct_run` on the grid or times given; print a summary."""
    grid = (args.start, args.stop, args.step)
    if args.times is not None and any(g is not None for g in grid):
        raise InputError("give either --start/--stop/--step or --times FILE, not both")
    if args.times is None and any(g is not None for g in grid) and not all(g is not None for g in grid):
        raise InputError("--start, --stop and --step go together")
    times = None
    if args.times is not None:
        inst = read_instrument(pathlib.Path(args.run_dir) / "instrument.toml")
        times = read_times_file(args.times, inst.epoch, inst.time_scale)
    out = reconstruct_run(
        args.run_dir,
        args.calibration,
        args.output,
        times=times,
        start_s=args.start,
        stop_s=args.stop,
        step_s=args.step,
        extrapolate_s=args.extrapolate_s,
        creation_date=args.creation_date,
        report_dir=args.report,
        truth_path=args.truth,
        eop=args.eop,
        telemetry_map=args.telemetry_map,
        smoother_window=args.smoother_window,
    )
    rec = out.reconstruction
    sig = np.median(rec.sigma_arcsec, axis=0)
    print(
        f"reconstructed {rec.t_s.size} samples, t = {float(rec.t_s[0])!r} .. {float(rec.t_s[-1])!r} s,"
        f" heads {list(rec.heads_used)}"
    )
    print(f"median 1-sigma (v1 roll, v2, v3) = {sig[0]:.3f}, {sig[1]:.3f}, {sig[2]:.3f} arcsec")
    if rec.extrapolated.any():
        print(f"{int(rec.extrapolated.sum())} sample(s) extrapolated (bound {args.extrapolate_s} s)")
    for p, reason in out.heads_excluded:
        print(f"head {p} not used: {reason.replace('_', ' ')}")
    for note in rec.warnings:
        print(f"warning: {note}", file=sys.stderr)
    tru = out.body.get("truth")
    if tru is not None and tru["error_roll_arcsec"] is not None:
        print(
            f"error vs truth (rms): roll {tru['error_roll_arcsec']['rms']:.3f}, tilt "
            f"{tru['error_tilt_arcsec']['rms']:.3f} arcsec over {tru['samples_with_truth']} samples"
        )
    print(f"wrote {out.aem_path} and {out.csv_path}; report {out.report_dir} (open index.html)")
    return 0
