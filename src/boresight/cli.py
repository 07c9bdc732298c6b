"""Command-line interface: parse arguments, call one function, print (STYLE section 10).

``boresight demo [-o DIR] [--seed N]`` runs the showcase of what is built so far
(:mod:`boresight.showcase`) and says plainly which stages of the pipeline do not exist yet.
``boresight simulate SCENARIO.toml|paper-acac -o RUN_DIR [--seed N]`` writes a run directory of
simulated ACAC telemetry with the truth apart (:mod:`boresight.simulation`, ``docs/formats.md``).
"""

import argparse
import sys

from . import __version__

__all__ = ["main"]


def _demo(args):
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

    def progress(stage, k, n):
        if not args.quiet:
            bar = "#" * k + "-" * (n - k)
            print(f"simulate [{bar}] {k}/{n} {stage}", file=sys.stderr, flush=True)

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
    demo = sub.add_parser(
        "demo", help="run the built-in showcase on synthetic data (no input files, offline)"
    )
    demo.add_argument(
        "-o", "--output", metavar="DIR", help="also write the showcase numbers to DIR/showcase.json"
    )
    demo.add_argument(
        "--seed", type=int, default=20260320, help="seed of every random draw (default: %(default)s)"
    )
    demo.set_defaults(func=_demo)
    sim = sub.add_parser(
        "simulate", help="simulate ACAC telemetry for a scenario into a run directory (truth apart)"
    )
    sim.add_argument(
        "scenario", metavar="SCENARIO", help="scenario TOML file, or a built-in name: paper-acac"
    )
    sim.add_argument("-o", "--output", metavar="RUN_DIR", required=True, help="run directory to write")
    sim.add_argument(
        "--seed", type=int, default=None, help="seed of every random draw (default: the scenario's)"
    )
    sim.add_argument("-q", "--quiet", action="store_true", help="no progress lines on stderr")
    sim.set_defaults(func=_simulate)
    return parser


def main(argv=None):
    """Entry point of the ``boresight`` console script; returns the process exit status."""
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except Exception as exc:
        from .errors import BoresightError

        if isinstance(exc, BoresightError):
            print(f"boresight: error: {exc}", file=sys.stderr)
            return 2
        raise


if __name__ == "__main__":
    raise SystemExit(main())
