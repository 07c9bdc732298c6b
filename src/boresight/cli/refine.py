"""``boresight refine RUN_DIR --calibration REPORT_DIR -o REPORT_DIR2``: arguments and printing.

The job is :func:`boresight.jobs.refine.refine_run`.
"""

from ..jobs.refine import AXES, refine_run
from ._options import add_smoother_window

__all__ = ["HELP", "add_arguments", "run"]

HELP = "warm alignment q_VA from a polygon pass's ground points, and the warm-minus-cold test"


def add_arguments(p):
    """The arguments of ``boresight refine`` on the subparser ``p``."""
    p.add_argument(
        "run_dir", metavar="RUN_DIR", help="run directory with ground_points.csv, ground_transits.csv"
    )
    p.add_argument("--calibration", metavar="REPORT_DIR", required=True, help="report of boresight calibrate")
    p.add_argument("-o", "--output", metavar="REPORT_DIR2", required=True, help="directory to write")
    p.add_argument("--window", type=int, default=5, metavar="N", help="points per moving window (default 5)")
    p.add_argument("--method", choices=("gls", "wls", "windows"), default="gls", help="warm estimator")
    p.add_argument("--alpha", type=float, default=0.01, help="significance level (default 0.01)")
    p.add_argument(
        "--creation-date", metavar="YYYY-MM-DDThh:mm:ss", help="APM CREATION_DATE (default: run epoch)"
    )
    p.add_argument(
        "--eop",
        metavar="FILE",
        help="IERS Earth orientation (finals2000A or EOP 14/20 C04) for the ground points "
        "(default: UT1-UTC and polar motion zero, stated in the report)",
    )
    add_smoother_window(p)


def run(args):
    """Run :func:`~boresight.jobs.refine.refine_run` and print the warm-minus-cold summary."""
    out = refine_run(
        args.run_dir,
        args.calibration,
        args.output,
        n_window=args.window,
        method=args.method,
        alpha=args.alpha,
        creation_date=args.creation_date,
        eop=args.eop,
        smoother_window=args.smoother_window,
    )
    b = out.body
    w = b["estimates"]["q_VA_warm"]
    d = b["warm_minus_cold"]
    c = b["counts"]
    print(
        f"ground points: {c['transits_used']} registrations of {c['reference_points']} reference points,"
        f" {c['windows']} windows; heads {b['cluster']['heads_used']}"
    )
    print("warm minus cold (V axes)   delta [arcsec]   sigma [arcsec]")
    for name, x, s in zip(AXES, d["delta_V_arcsec"], d["sigma_arcsec"], strict=True):
        print(f"  {name:<34} {x:9.3f}   {s:9.3f}")
    print(
        f"|delta| = {d['angle_arcsec']:.3f} arcsec, chi2 = {d['chi2']:.2f} (3 dof), p = {d['p_value']:.3g}:"
        f" {'significant' if d['significant'] else 'not significant'} at alpha = {d['alpha']:g}"
    )
    print("warm q_VA sigma (v1, v2, v3) = " + ", ".join(f"{s:.3f}" for s in w["sigma_arcsec"]) + " arcsec")
    print(f"Earth orientation: {b['earth_orientation']['note']}")
    for msg in b["warnings"]:
        print(f"warning: {msg}")
    print(f"wrote {len(out.paths)} files to {args.output} (open index.html)")
    return 0
