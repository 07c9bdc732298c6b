"""``boresight study``: run, report and replay Monte Carlo studies (thin wiring, STYLE §10).

::

    boresight study STUDY.toml -o STUDY_DIR [--workers N | --scheduler ADDRESS] [--max-runs K] [-q]
    boresight study report STUDY_DIR
    boresight study replay STUDY_DIR RUN_ID

The first form runs (or resumes) the study; ``report`` writes ``STUDY_DIR/report/index.html`` with
the figures; ``replay`` reruns one recorded run alone and says whether its metrics equal the
recorded row. A study file named ``report`` or ``replay`` is given as ``./report``.
"""

import argparse
import sys

__all__ = ["add_study_parser", "main_study"]

_USAGE = """boresight study STUDY.toml -o STUDY_DIR [--workers N | --scheduler ADDRESS]
       boresight study report STUDY_DIR
       boresight study replay STUDY_DIR RUN_ID"""


def _run_parser():
    p = argparse.ArgumentParser(prog="boresight study", usage=_USAGE,
                                description="Run or resume a Monte Carlo study.")  # fmt: skip
    p.add_argument("study", metavar="STUDY.toml", help="the study file (studies/paper-fig3.toml, ...)")
    p.add_argument(
        "-o", "--output", metavar="STUDY_DIR", required=True, help="study directory (reused to resume)"
    )
    ex = p.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: all CPUs)")
    ex.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler address, e.g. tcp://host:8786")
    p.add_argument("--max-runs", type=int, metavar="K", help="stop after K runs (resume later)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.add_argument("--report", action="store_true", help="write the report when the study is done")
    return p


def _report_parser():
    p = argparse.ArgumentParser(prog="boresight study report", description="Write STUDY_DIR/report/.")
    p.add_argument("study_dir", metavar="STUDY_DIR")
    return p


def _replay_parser():
    p = argparse.ArgumentParser(prog="boresight study replay", description="Rerun one recorded run alone.")
    p.add_argument("study_dir", metavar="STUDY_DIR")
    p.add_argument("run_id", metavar="RUN_ID", help="e.g. p0003-r0012")
    return p


def main_study(argv):
    """Dispatch ``boresight study ...`` (``argv`` after ``study``); returns the exit status."""
    if not argv or argv[0] in ("-h", "--help"):
        print(f"usage: {_USAGE}\n\n{__doc__.split('::')[0].strip()}")
        return 0 if argv else 2
    if argv[0] == "report":
        from .report import write_study_report

        a = _report_parser().parse_args(argv[1:])
        path = write_study_report(a.study_dir)
        print(f"wrote {path}")
        return 0
    if argv[0] == "replay":
        from .results import compare_rows, replay_run

        a = _replay_parser().parse_args(argv[1:])
        new, recorded = replay_run(a.study_dir, a.run_id)
        print(f"run {a.run_id}: seed {new['seed']}, status {new['status']}"
              + (f" ({new['error']})" if new["error"] else ""))  # fmt: skip
        shown = [k for k in new if k.endswith(("_nees", "twist_err_arcsec", "tilt_err_arcsec", "qmd_arcsec"))]
        for k in shown[:12]:
            print(f"  {k} = {new[k]}")
        if recorded is None:
            print("not recorded in results.csv yet")
            return 0
        diff = compare_rows(new, recorded)
        if diff:
            print(f"DIFFERS from the recorded row in {len(diff)} column(s): {', '.join(diff[:10])}")
            return 1
        print("identical to the recorded row (timings aside)")
        return 0
    from .runner import run_study

    a = _run_parser().parse_args(argv)
    s = run_study(a.study, a.output, workers=a.workers, scheduler=a.scheduler, progress=not a.quiet,
                  max_runs=a.max_runs)  # fmt: skip
    print(f"study {s.study_dir}: {s.n_ok} ok, {s.n_failed} failed, {s.n_lost} lost this call; "
          f"{s.n_skipped} already done of {s.n_total}; {s.wall_s:.1f} s")  # fmt: skip
    for run_id, err in s.lost[:10]:
        print(f"  lost {run_id}: {err} (rerun the same command to resume)", file=sys.stderr)
    if a.report:
        from .report import write_study_report

        print(f"wrote {write_study_report(a.output)}")
    return 0 if s.n_lost == 0 else 1


def _dispatch(args):
    return main_study(args.study_argv)


def add_study_parser(sub):
    """Add the ``study`` subcommand to the ``boresight`` subparsers ``sub`` (one line in cli.py)."""
    p = sub.add_parser(
        "study",
        help="Monte Carlo studies: run/resume (STUDY.toml -o DIR), report DIR, replay DIR RUN_ID",
        usage=_USAGE,
        description=__doc__.split("::")[0].strip(),
    )
    p.add_argument("study_argv", nargs=argparse.REMAINDER)
    p.set_defaults(func=_dispatch)
    return p
