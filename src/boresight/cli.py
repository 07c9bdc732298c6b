"""Command-line interface: parse arguments, call one function, print (STYLE section 10).

``boresight calibrate RUN_DIR -o REPORT_DIR [--config FILE] [--truth FILE]`` runs the calibration
pipeline (:mod:`boresight.pipeline`) with stage progress on stderr and a summary table at the end.
``boresight demo [-o DIR] [--seed N]`` simulates the reference scenario ``paper-acac`` into DIR (a
temporary directory by default), calibrates it and prints estimated vs true rotations.
``boresight showcase [-o DIR] [--seed N]`` is the earlier showcase of the attitude layers.
``boresight simulate SCENARIO.toml|paper-acac|paper-earth-polygon -o RUN_DIR [--seed N]`` writes a
run directory of simulated telemetry with the truth apart (:mod:`boresight.simulation`,
``docs/formats.md``). ``boresight refine``, ``boresight reconstruct`` (Earth observation) and
``boresight study`` (Monte Carlo) add their own subcommands (:mod:`boresight.refine`,
:mod:`boresight.reconstruct`, :mod:`boresight.studies.cli`).
"""

import argparse
import sys

from . import __version__

__all__ = ["main"]


def _progress(quiet, what):
    def progress(stage, k, n):
        if not quiet:
            bar = "#" * k + "-" * (n - k)
            print(f"{what} [{bar}] {k}/{n} {stage}", file=sys.stderr, flush=True)

    return progress


def _calibrate(args):
    from .pipeline import calibrate_run
    from .pipeline_report import format_summary

    outcome = calibrate_run(
        args.run_dir,
        args.output,
        config=args.config,
        truth_path=args.truth,
        progress=_progress(args.quiet, "calibrate"),
    )
    print(format_summary(outcome))
    print(f"\nwrote {len(outcome.paths)} files to {args.output}")
    return 0


def _demo(args):
    import tempfile

    from .pipeline_report import format_demo

    if args.output is None:
        with tempfile.TemporaryDirectory(prefix="boresight-demo-") as tmp:
            print(format_demo(_demo_run(tmp, args)))
            print("(demo files were written to a temporary directory and removed; use -o DIR to keep them)")
    else:
        print(format_demo(_demo_run(args.output, args)))
        print(f"\nrun directory {args.output}/run, report {args.output}/report (open report/index.html)")
    return 0


def _demo_run(base, args):
    import pathlib
    import time

    from .io.run_writer import simulate_to_dir
    from .pipeline import calibrate_run

    base = pathlib.Path(base)
    t0 = time.perf_counter()
    simulate_to_dir("paper-acac", base / "run", seed=args.seed, progress=_progress(args.quiet, "simulate"))
    t1 = time.perf_counter()
    outcome = calibrate_run(
        base / "run",
        base / "report",
        truth_path=base / "run" / "truth.json",
        progress=_progress(args.quiet, "calibrate"),
    )
    return outcome, {"simulate_s": t1 - t0, "calibrate_s": time.perf_counter() - t1, "seed": args.seed}


def _showcase(args):
    from .showcase import format_showcase, not_built_yet, run_showcase, write_showcase

    result = run_showcase(seed=args.seed)
    print(format_showcase(result))
    print()
    print(not_built_yet())
    if args.output is not None:
        path = write_showcase(result, args.output)
        print(f"\nwrote {path}")
    return 0


def _simulate(args):
    from .io.run_writer import simulate_to_dir

    progress = _progress(args.quiet, "simulate")
    result, paths = simulate_to_dir(args.scenario, args.output, seed=args.seed, progress=progress)
    info = result.info
    heads = ", ".join(f"{h['name']} {100 * h['valid_fraction']:.0f}%" for h in info["heads"])
    print(f"scenario {result.world.scenario.scenario.name!r}, seed {result.world.seed}")
    rate = info["transits_per_100_s_open"]
    print(f"telescope: {info['transits']} transits ({rate:.1f} per 100 s of open cover)")
    least = info["min_valid_heads_open_cover"]
    print(f"star trackers valid: {heads}; at least {least} valid while the cover is open")
    print(f"wrote {len(paths)} files to {args.output} (truth apart in truth.json)")
    return 0


def _parser():
    parser = argparse.ArgumentParser(
        prog="boresight",
        description="In-flight alignment calibration of a space telescope against a star-tracker cluster.",
    )
    parser.add_argument("--version", action="version", version=f"boresight {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    cal = sub.add_parser("calibrate", help="calibrate a run directory and write a report directory")
    cal.add_argument(
        "run_dir", metavar="RUN_DIR", help="run directory (docs/formats.md); truth.json is never read"
    )
    cal.add_argument("-o", "--output", metavar="REPORT_DIR", required=True, help="report directory to write")
    cal.add_argument("--config", metavar="FILE", help="calibration config TOML (boresight.pipeline_config)")
    cal.add_argument(
        "--truth", metavar="FILE", help="truth.json of a simulated run: report the errors against it"
    )
    cal.add_argument("-q", "--quiet", action="store_true", help="no progress lines on stderr")
    cal.set_defaults(func=_calibrate)
    demo = sub.add_parser(
        "demo", help="simulate the reference scenario, calibrate it, print estimated vs true (offline)"
    )
    demo.add_argument(
        "-o", "--output", metavar="DIR", help="keep DIR/run and DIR/report (default: a temporary dir)"
    )
    demo.add_argument(
        "--seed", type=int, default=None, help="seed of the simulation (default: the scenario's, 20260320)"
    )
    demo.add_argument("-q", "--quiet", action="store_true", help="no progress lines on stderr")
    demo.set_defaults(func=_demo)
    show = sub.add_parser("showcase", help="the attitude-layer showcase on synthetic data (smoother, QUEST)")
    show.add_argument(
        "-o", "--output", metavar="DIR", help="also write the showcase numbers to DIR/showcase.json"
    )
    show.add_argument(
        "--seed", type=int, default=20260320, help="seed of every random draw (default: %(default)s)"
    )
    show.set_defaults(func=_showcase)
    sim = sub.add_parser(
        "simulate", help="simulate ACAC telemetry for a scenario into a run directory (truth apart)"
    )
    sim.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="scenario TOML file, or a built-in name: paper-acac, paper-earth-polygon",
    )
    sim.add_argument("-o", "--output", metavar="RUN_DIR", required=True, help="run directory to write")
    sim.add_argument(
        "--seed", type=int, default=None, help="seed of every random draw (default: the scenario's)"
    )
    sim.add_argument("-q", "--quiet", action="store_true", help="no progress lines on stderr")
    sim.set_defaults(func=_simulate)
    from .reconstruct import add_reconstruct_parser
    from .refine import add_refine_parser
    from .studies.cli import add_study_parser

    add_study_parser(sub)
    add_reconstruct_parser(sub)
    add_refine_parser(sub)
    return parser


def main(argv=None):
    """Entry point of the ``boresight`` console script; returns the process exit status."""
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except Exception as exc:
        from .errors import BoresightError

        if isinstance(exc, BoresightError):
            print(f"boresight: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return 2
        raise


if __name__ == "__main__":
    raise SystemExit(main())
