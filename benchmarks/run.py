"""Run every ``benchmarks/bench_*.py`` module and print one table (``make bench``).

Each module defines ``run(quick: bool) -> list[dict]`` built with ``_timing.row`` (``bench_memory``
reports peak memory per telemetry record in its note). Ratios are
measured in one run on one machine; compare them, not absolute times, across machines.
Usage: ``python benchmarks/run.py [--quick] [--json FILE] [--max-k K] [names...]`` (``--max-k``: the
largest number of transits of ``bench_scaling``, whose sizes are in ``docs/performance.md``).
"""

import argparse
import importlib
import inspect
import json
import pathlib
import platform
import sys

HERE = pathlib.Path(__file__).resolve().parent


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="bench module names without the bench_ prefix")
    parser.add_argument("--quick", action="store_true", help="smaller sizes, for a smoke run")
    parser.add_argument("--json", type=pathlib.Path, help="also write the rows to this JSON file")
    parser.add_argument(
        "--max-k", type=int, default=500, help="largest number of transits of bench_scaling (default 500)"
    )
    args = parser.parse_args(argv)
    sys.path.insert(0, str(HERE))
    modules = sorted(p.stem for p in HERE.glob("bench_*.py"))
    if args.names:
        modules = [m for m in modules if m.removeprefix("bench_") in args.names]
    rows = []
    print(f"python {platform.python_version()} on {platform.machine()}, quick={args.quick}")
    print(f"{'benchmark':58s} {'ours':>11s} {'baseline':>11s} {'ratio':>8s}  baseline / note")
    for name in modules:
        mod = importlib.import_module(name)
        kw = {"max_k": args.max_k} if "max_k" in inspect.signature(mod.run).parameters else {}
        for r in mod.run(args.quick, **kw):
            r["module"] = name
            rows.append(r)
            base = "" if r["baseline_s"] is None else f"{r['baseline_s'] * 1e3:9.3f}ms"
            ratio = "" if r["ratio"] is None else f"{r['ratio']:7.1f}x"
            ours = f"{r['ours_s'] * 1e3:9.3f}ms"
            print(f"{r['name']:58s} {ours} {base:>11s} {ratio:>8s}  {r['baseline']} {r['note']}")
            sys.stdout.flush()
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
