"""``boresight calibrate RUN_DIR -o REPORT_DIR [--config FILE] [--truth FILE] [--strict]``: arguments,
printing.

The job is :func:`boresight.jobs.calibrate.calibrate_run`; :func:`format_summary` is the table printed.
"""

import numpy as np

from ..attitude import compose, conj, rotvec_from_quat
from ..constants import ARCSEC
from ..jobs.calibrate import calibrate_run
from ..jobs.calibrate.report import gaps_line
from ..jobs.calibrate.stages import Q_TA_BOUND_NOTE, V_AXES
from ._options import add_telemetry_map
from ._progress import progress_printer

__all__ = ["HELP", "add_arguments", "format_summary", "independent_crlb_arcsec", "run"]

HELP = "calibrate a run directory and write a report directory"


def add_arguments(p):
    """The arguments of ``boresight calibrate`` on the subparser ``p``."""
    p.add_argument(
        "run_dir", metavar="RUN_DIR", help="run directory (docs/formats.md); truth.json is never read"
    )
    p.add_argument("-o", "--output", metavar="REPORT_DIR", required=True, help="report directory to write")
    p.add_argument(
        "--config", metavar="FILE", help="calibration config TOML (boresight.jobs.calibrate.config)"
    )
    p.add_argument(
        "--truth", metavar="FILE", help="truth.json of a simulated run: report the errors against it"
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="refuse an input file (telemetry, orbit, catalog) with any bad record "
        "(default: reject the record, counted)",
    )
    add_telemetry_map(p)
    p.add_argument(
        "--eop",
        metavar="FILE",
        help="IERS Earth orientation (finals2000A or EOP 14/20 C04) for an orbit.sp3 or orbit.tle "
        "(default: UT1-UTC and polar motion zero, stated in result.json)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines on stderr")


def run(args):
    """Calibrate with progress on stderr; print the summary table."""
    outcome = calibrate_run(
        args.run_dir,
        args.output,
        config=args.config,
        truth_path=args.truth,
        progress=progress_printer(args.quiet, "calibrate"),
        strict=args.strict,
        telemetry_map=args.telemetry_map,
        eop=args.eop,
    )
    print(format_summary(outcome))
    print(f"\nwrote {len(outcome.paths)} files to {args.output}")
    return 0


def independent_crlb_arcsec(truth, key):
    """The independent bound (3,) ["] of estimate ``key`` from a truth comparison, or None."""
    ic = (truth or {}).get("independent_crlb")
    if ic is None:
        return None
    if key.startswith("q_VT"):
        head = int(key.split(":")[1])
        rows = [r for r in ic["q_VT"] if r["head"] == head]
        return np.array(rows[0]["crlb_sigma_arcsec"]) if rows else None
    e = ic["estimates"].get(key)
    return None if e is None else np.array(e["crlb_sigma_arcsec"])


def _rows(outcome):
    """(key in the truth comparison, name, axes, q, q_nominal, σ) of every reported rotation."""
    rows = [
        ("q_VA_direct", outcome.q_VA_direct),
        ("q_VA_positions_only", outcome.q_VA_positions_only),
        ("q_VA_windows", outcome.q_VA_windows),
    ]
    if outcome.q_VA_limited is not None:
        rows.append(("q_VA_limited", outcome.q_VA_limited))
    rows.append(("q_SA", outcome.q_SA))
    out = [(k, e.name, e.axes, e.q, e.q_nominal, e.sigma_arcsec) for k, e in rows]
    out += [
        (f"q_TA:{i}", e.name, e.axes, e.q, e.q_nominal, e.sigma_arcsec) for i, e in enumerate(outcome.q_TA)
    ]
    hr = outcome.q_VT
    for k, p in enumerate(hr.heads):
        sig = np.sqrt(np.diag(hr.cov[k])) / ARCSEC
        out.append((f"q_VT:{p}", f"q_VT head {p} (V relative to the head)", V_AXES, hr.q_VT[k], None, sig))
    return out


def _truth_row(tru, key, outcome):
    if not tru:
        return None
    if key.startswith("q_TA:"):
        return tru["q_TA"][int(key.split(":")[1])]
    if key.startswith("q_VT:"):
        return tru["q_VT"][outcome.q_VT.heads.index(int(key.split(":")[1]))]
    return tru.get(key)


def format_summary(outcome):
    """The summary table of ``boresight calibrate`` (estimate, σ, bound per axis [arcsec]; counts)."""
    tru = outcome.truth or {}
    lines = []
    head = f"{'rotation / axis':<44} {'estimate':>10} {'σ':>8} {'CRLB':>8}"
    if tru:
        head += f" {'error':>8} {'err/σ':>6}"
    lines += [head + "   [arcsec; estimate: rotation vector vs nominal]", "-" * len(head)]
    for key, name, axes, q, q_nom, sig in _rows(outcome):
        rel = np.full(3, np.nan) if q_nom is None else rotvec_from_quat(compose(q, conj(q_nom))) / ARCSEC
        crlb = independent_crlb_arcsec(
            tru,
            key.replace("q_VA_direct", "direct")
            .replace("q_VA_positions_only", "positions_only")
            .replace("q_VA_windows", "windows"),
        )
        t = _truth_row(tru, key, outcome)
        lines.append(name)
        for k in range(3):
            c_k = "-" if crlb is None else f"{crlb[k]:.3f}"
            r_k = "-" if not np.isfinite(rel[k]) else f"{rel[k]:.3f}"
            s = f"  {axes[k]:<42} {r_k:>10} {sig[k]:>8.3f} {c_k:>8}"
            if t is not None:
                s += f" {t['error_arcsec'][k]:>8.3f} {t['error_over_sigma'][k]:>6.2f}"
            lines.append(s)
    d = outcome.drift
    lines += [
        "",
        f'roll about the line of sight, 1σ: {d["roll_sigma_with_drift_arcsec"]:.3f}" with the column drifts,'
        f' {d["roll_sigma_positions_only_arcsec"]:.3f}" from the positions alone (x{d["roll_gain"]:.3f});'
        f" direct-solve fit χ² = {d['fit_chi2']:.1f} for {d['fit_dof']} dof (p = {d['fit_p_value']:.3g})",
    ]
    tt = outcome.sensitivity.get("tracker_time_tag_offset")
    if tt is not None:
        lines.append(f"tracker time tags: {tt['note']}")
    lines.append(f"systematics: {outcome.cluster['systematics']['note']}")
    if outcome.gaps:
        lines.append(f"tracker gaps: {gaps_line(outcome.gaps)}")
    acq = outcome.star_id.get("acquisition")
    if acq is not None:
        off = ", ".join("-" if x is None else f"{x:.2f}" for x in acq["offset_arcsec"])
        a = acq["acquisition"]
        ran = "" if a is None else f"; wide acquisition {'acquired' if a['acquired'] else 'NOT acquired'}"
        ran += "" if a is None else f" ({a['n_candidates']} candidate pairs, support {a['support']})"
        lines.append(
            f"star identification: {acq['mode'].replace('_', '-')} pass, consensus of"
            f' {acq["consensus_support"]} transit(s), offset ({off})" on v1, v2, v3{ran}'
        )
    lines.append("")
    lines.append(f"{'stream':<28} {'in':>7} {'used':>7}  rejected by reason")
    for stream, a in outcome.accounting.items():
        rej = ", ".join(f"{k} {v}" for k, v in a["rejected"].items() if v)
        rep = ", ".join(f"{k} {v}" for k, v in a.get("repaired", {}).items() if v)
        lines.append(
            f"{stream:<28} {a['in']:>7} {a['used']:>7}  {rej or '-'}" + (f"; repaired: {rep}" if rep else "")
        )
    lines.append(
        "CRLB: the independent Cramér-Rao bound of the simulator's model (with --truth of a simulated"
        " run; '-' otherwise)"
    )
    if outcome.q_TA:
        lines.append(f"q_TA σ: {Q_TA_BOUND_NOTE}")
    if outcome.heads_excluded:
        lines.append("heads excluded: " + ", ".join(f"{p} ({r})" for p, r in outcome.heads_excluded))
    if outcome.warnings:
        lines += ["", "warnings:"] + [f"  - {w}" for w in outcome.warnings]
    return "\n".join(lines)
