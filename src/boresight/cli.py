"""Command-line interface: parse arguments, call one function, print (STYLE section 10).

``boresight demo [-o DIR] [--seed N]`` runs the showcase of what is built so far
(:mod:`boresight.showcase`) and says plainly which stages of the pipeline do not exist yet.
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
