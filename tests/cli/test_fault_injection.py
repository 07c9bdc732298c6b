"""Fault injection at the command line (docs/reliability.md §23-30): every user error — a bad path,
argument, config, input file or service — is one line ``boresight: error: ...`` on stderr with
exit status 2, naming the cause, and never a traceback.

Each case builds its faulty input from one simulated run (``paper-acac``, seed 1027, whose
telescope file holds a column just past a chip edge) and its calibration report, runs
``boresight.cli.main`` in-process and checks the exit status, a key phrase of the message and the
absence of a traceback. The checklist of docs/reliability.md is covered item by item where the
command line can reach it (the section of each case is in its id).
"""

import json
import os
import shutil
import subprocess
import sys

import pytest

from boresight.cli import main
from boresight.jobs.calibrate import calibrate_run
from boresight.jobs.simulate import simulate_to_dir
from boresight.simulation import load_scenario
from tests._html_pages import page_tables

SEED = 1027


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A simulated run and its calibration report, built once."""
    root = tmp_path_factory.mktemp("fault-base")
    run = root / "run"
    simulate_to_dir(load_scenario("paper-acac"), run, seed=SEED)
    report = root / "report"
    calibrate_run(run, report)
    return run, report


def _records(path):
    lines = path.read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if not ln.startswith("#")) + 1
    return lines, k


def _write_lines(path, lines, *, newline=True):
    path.write_text("\n".join(lines) + ("\n" if newline else ""))


def _edit_record(path, row, col, value):
    lines, k = _records(path)
    cells = lines[k + row].split(",")
    cells[col] = value
    lines[k + row] = ",".join(cells)
    _write_lines(path, lines)


def _append_bad_catalog_records(path):
    """Two stars no transit sees, each with a record-level defect: a NaN magnitude, an RA of 400°."""
    with path.open("a") as f:
        f.write("9000000000000000001,10.0,20.0,nan,,,,0.0\n9000000000000000002,400.0,20.0,8.0,,,,0.0\n")


def _cut_final_newline(path):
    path.write_bytes(path.read_bytes().rstrip(b"\n"))


def _drop_head(path, head):
    lines, k = _records(path)
    kept = lines[:k] + [ln for ln in lines[k:] if ln.split(",")[1] != str(head)]
    n = len(kept) - k
    _write_lines(path, [f"# records: {n}" if ln.startswith("# records:") else ln for ln in kept])


def _shift_times(path, dt):
    lines, k = _records(path)
    for i in range(k, len(lines)):
        cells = lines[i].split(",")
        cells[0] = repr(float(cells[0]) + dt)
        lines[i] = ",".join(cells)
    _write_lines(path, lines)


def _jump_back(path, head, after_s, dt_s):
    """The time tags of ``head`` from ``after_s`` on jump back by ``dt_s`` (a clock fault)."""
    lines, k = _records(path)
    for i in range(k, len(lines)):
        cells = lines[i].split(",")
        if cells[1] == str(head) and float(cells[0]) >= after_s:
            cells[0] = repr(float(cells[0]) - dt_s)
            lines[i] = ",".join(cells)
    _write_lines(path, lines)


def _cut_interval(path, start_s, stop_s):
    """The records of every head with ``start_s <= t_s < stop_s`` removed (a telemetry gap)."""
    lines, k = _records(path)
    kept = lines[:k] + [ln for ln in lines[k:] if not (start_s <= float(ln.split(",")[0]) < stop_s)]
    n = len(kept) - k
    _write_lines(path, [f"# records: {n}" if ln.startswith("# records:") else ln for ln in kept])


def _scale_quaternion(path, row, factor):
    """Record ``row``'s quaternion times ``factor`` (a norm error the reader renormalises)."""
    lines, k = _records(path)
    cells = lines[k + row].split(",")
    cells[2:6] = [repr(float(x) * factor) for x in cells[2:6]]
    lines[k + row] = ",".join(cells)
    _write_lines(path, lines)


def _not_a_run_dir(c):
    (c["tmp"] / "notrun").mkdir()
    (c["tmp"] / "notrun" / "mine.txt").write_text("a user's file\n")


def _replace_text(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def _edit_result(path, keys, value):
    doc = json.loads(path.read_text())
    node = doc
    for k in keys[:-1]:
        node = node[k]
    if value is _DELETE:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    path.write_text(json.dumps(doc))


_DELETE = object()


def _make_dir(path):
    path.unlink()
    path.mkdir()


def _make_fifo(path):
    path.unlink(missing_ok=True)
    os.mkfifo(path)


# Each case: (id, argv template, setup(ctx) or None, key phrase of the message).
# In argv, {run}, {report}, {tmp}, {file}, {fifo} are replaced; setup gets a dict of those paths
# (the run and the report are fresh copies, free to break).


def _calib(*extra):
    return ["calibrate", "{run}", "-o", "{tmp}/out", "-q", *extra]


def _recon(*extra):
    return ["reconstruct", "{run}", "--calibration", "{report}", "-o", "{tmp}/rec/out.aem", *extra]


GRID = ("--start", "100", "--stop", "200", "--step", "10")
STUDY = "{tmp}/study.toml"


def _study(c, scenario='"paper-acac"'):
    (c["tmp"] / "study.toml").write_text(
        '[study]\nname = "t"\nseed = 1\nruns_per_point = 1\nmodel = "pipeline"\n'
        f"[base]\nscenario = {scenario}\n"
    )


CASES = [
    # §28: -o of every command that writes
    ("s28-calibrate-o-file", [*_calib()[:3], "{file}", "-q"], None, "expected a directory to write"),
    (
        "s28-calibrate-o-under-file",
        [*_calib()[:3], "{file}/sub", "-q"],
        None,
        "is a regular file, not a directory",
    ),
    (
        "s28-calibrate-o-unwritable",
        [*_calib()[:3], "/proc/boresight/out", "-q"],
        None,
        "cannot write in /proc",
    ),
    (
        "s28-simulate-o-file",
        ["simulate", "paper-acac", "-o", "{file}"],
        None,
        "expected a directory to write",
    ),
    ("s28-simulate-o-under-file", ["simulate", "paper-acac", "-o", "{file}/x/y"], None, "not a directory"),
    (
        "s28-simulate-o-unwritable",
        ["simulate", "paper-acac", "-o", "/sys/boresight"],
        None,
        "cannot write in /sys",
    ),
    ("s28-demo-o-file", ["demo", "-o", "{file}"], None, "expected a directory to write"),
    ("s28-showcase-o-file", ["showcase", "-o", "{file}"], None, "expected a directory to write"),
    (
        "s28-refine-o-file",
        ["refine", "{run}", "--calibration", "{report}", "-o", "{file}"],
        None,
        "expected a directory",
    ),
    ("s28-reconstruct-o-dir", [*_recon(*GRID)[:5], "{tmp}", *GRID], None, "expected a regular file to write"),
    ("s28-reconstruct-o-under-file", [*_recon()[:5], "{file}/o.aem", *GRID], None, "not a directory"),
    ("s28-study-o-file", ["study", "run", STUDY, "-o", "{file}"], _study, "expected a directory to write"),
    # §28: input paths
    ("s28-run-dir-missing", ["calibrate", "{tmp}/nope", "-o", "{tmp}/out", "-q"], None, "no such directory"),
    ("s28-run-dir-is-file", ["calibrate", "{file}", "-o", "{tmp}/out", "-q"], None, "expected a directory"),
    ("s28-truth-fifo", _calib("--truth", "{fifo}"), None, "FIFO"),
    ("s28-truth-device", _calib("--truth", "/dev/null"), None, "character device"),
    ("s28-config-directory", _calib("--config", "{tmp}"), None, "it is a directory"),
    ("s28-config-missing", _calib("--config", "{tmp}/none.toml"), None, "no such file"),
    (
        "s28-config-unknown-key",
        _calib("--config", "{file}"),
        lambda c: c["file"].write_text("[cluster]\nmax_gap = 1.0\n"),
        "max_gap",
    ),
    (
        "s28-config-not-toml",
        _calib("--config", "{file}"),
        lambda c: c["file"].write_text("a = = 1\n"),
        "TOML",
    ),
    ("s28-scenario-fifo", ["simulate", "{fifo}", "-o", "{tmp}/sim"], None, "FIFO"),
    (
        "s28-scenario-not-toml",
        ["simulate", "{file}", "-o", "{tmp}/sim"],
        lambda c: c["file"].write_text("x = = 1\n"),
        "not valid TOML",
    ),
    (
        "s28-scenario-unknown-name",
        ["simulate", "paper-nothing", "-o", "{tmp}/sim"],
        None,
        "built-in scenarios",
    ),
    (
        "s28-study-scenario-not-toml",
        ["study", "run", STUDY, "-o", "{tmp}/st"],
        lambda c: (c["file"].write_text("x = = 1\n"), _study(c, f'"{c["file"]}"')),
        "not a scenario TOML file",
    ),
    (
        "s28-study-file-not-toml",
        ["study", "run", "{file}", "-o", "{tmp}/st"],
        lambda c: c["file"].write_text("x = = 1\n"),
        "not valid TOML",
    ),
    ("s28-study-file-fifo", ["study", "run", "{fifo}", "-o", "{tmp}/st"], None, "FIFO"),
    ("s28-study-report-file", ["study", "report", "{file}"], None, "expected a directory"),
    ("s28-study-replay-missing", ["study", "replay", "{tmp}/none", "p0000-r0000"], None, "no such directory"),
    # §30: the Dask scheduler
    (
        "s30-scheduler-malformed",
        ["study", "run", STUDY, "-o", "{tmp}/st", "--scheduler", "not an address"],
        _study,
        "expected a Dask scheduler address",
    ),
    (
        "s30-scheduler-bad-port",
        ["study", "run", STUDY, "-o", "{tmp}/st", "--scheduler", "tcp://localhost:99999"],
        _study,
        "expected a Dask scheduler address",
    ),
    (
        "s30-scheduler-unreachable",
        [
            "study",
            "run",
            STUDY,
            "-o",
            "{tmp}/st",
            "--scheduler",
            "tcp://127.0.0.1:9",
            "--connect-timeout-s",
            "1",
        ],
        _study,
        "cannot connect to a Dask scheduler within 1 s",
    ),
    (
        "s30-tls-without-certs",
        ["study", "run", STUDY, "-o", "{tmp}/st", "--scheduler", "tls://127.0.0.1:9"],
        _study,
        "needs --tls-ca-file",
    ),
    (
        "s30-tls-ca-missing",
        [
            "study",
            "run",
            STUDY,
            "-o",
            "{tmp}/st",
            "--scheduler",
            "tls://127.0.0.1:9",
            "--tls-ca-file",
            "{tmp}/ca.pem",
            "--tls-cert",
            "{file}",
        ],
        _study,
        "--tls-ca-file",
    ),
    (
        "s30-tls-without-scheduler",
        ["study", "run", STUDY, "-o", "{tmp}/st", "--tls-ca-file", "{file}", "--tls-cert", "{file}"],
        _study,
        "go with --scheduler",
    ),
    # §23, §26, §29: files of the run directory
    (
        "s23-instrument-missing",
        _calib(),
        lambda c: (c["run"] / "instrument.toml").unlink(),
        "missing file of the run directory",
    ),
    (
        "s23-instrument-directory",
        _calib(),
        lambda c: _make_dir(c["run"] / "instrument.toml"),
        "got a directory",
    ),
    ("s23-star-trackers-fifo", _calib(), lambda c: _make_fifo(c["run"] / "star_trackers.csv"), "FIFO"),
    (
        "s26-star-trackers-no-final-newline",
        _calib(),
        lambda c: _cut_final_newline(c["run"] / "star_trackers.csv"),
        "no line end",
    ),
    (
        "s26-telescope-no-final-newline",
        _calib(),
        lambda c: _cut_final_newline(c["run"] / "telescope_stars.csv"),
        "no line end",
    ),
    (
        "s26-orbit-no-final-newline",
        _calib(),
        lambda c: _cut_final_newline(c["run"] / "orbit.csv"),
        "no line end",
    ),
    (
        "s26-catalog-no-final-newline",
        _calib(),
        lambda c: _cut_final_newline(c["run"] / "catalog.csv"),
        "no line end",
    ),
    (
        "s26-catalog-bad-record-strict",
        _calib("--strict"),
        lambda c: _append_bad_catalog_records(c["run"] / "catalog.csv"),
        ("catalog.csv", "field mag", "expected a finite number"),
    ),
    (
        "s26-orbit-bad-record-strict",
        _calib("--strict"),
        lambda c: _edit_record(c["run"] / "orbit.csv", 5, 1, "nan"),
        ("orbit.csv", "field x_I_m", "expected a finite decimal number"),
    ),
    (
        "s23-star-trackers-empty",
        _calib(),
        lambda c: (c["run"] / "star_trackers.csv").write_text(""),
        "empty file",
    ),
    (
        "s23-star-trackers-not-utf8",
        _calib(),
        lambda c: (c["run"] / "star_trackers.csv").write_bytes(
            (c["run"] / "star_trackers.csv").read_bytes().replace(b"ST1", b"S\xff1", 1)
        ),
        "not UTF-8",
    ),
    (
        "s23-star-trackers-record-count",
        _calib(),
        lambda c: _replace_text(c["run"] / "star_trackers.csv", "# records: 32000", "# records: 31999"),
        "truncated or edited",
    ),
    (
        "s23-field-count",
        _calib(),
        lambda c: _edit_record(c["run"] / "star_trackers.csv", 5, 7, "0,9"),
        "comma-separated fields",
    ),
    (
        "s03-scalar-last",
        _calib(),
        lambda c: _replace_text(
            c["run"] / "star_trackers.csv", "scalar-first, passive", "scalar-last, passive"
        ),
        "never guessed",
    ),
    (
        "s24-orbit-epoch",
        _calib(),
        lambda c: _replace_text(
            c["run"] / "orbit.csv", "# epoch: 2026-03-20T00:00:00", "# epoch: 2026-03-21T00:00:00"
        ),
        "supply an orbit covering the whole run",
    ),
    (
        "s24-telescope-chip-columns",
        _calib(),
        lambda c: _replace_text(
            c["run"] / "telescope_stars.csv", "# chip_columns: 2048", "# chip_columns: 1024"
        ),
        "inconsistent with the instrument",
    ),
    (
        "s24-catalog-band",
        _calib(),
        lambda c: _replace_text(
            c["run"] / "telescope_stars.csv", "# mag_band: Gaia G", "# mag_band: Johnson V"
        ),
        "magnitude band",
    ),
    ("s29-size-cap", _calib(), "cap", "larger than the reader's cap"),
    (
        "s01-strict-nan-quaternion",
        _calib("--strict"),
        lambda c: _edit_record(c["run"] / "star_trackers.csv", 3, 3, "nan"),
        "non-finite",
    ),
    (
        "s02-strict-norm",
        _calib("--strict"),
        lambda c: _edit_record(c["run"] / "star_trackers.csv", 3, 2, "1.5"),
        "more than 1e-3",
    ),
    (
        "s26-strict-magnitude",
        _calib("--strict"),
        lambda c: _edit_record(c["run"] / "telescope_stars.csv", 0, 4, "99.0"),
        "magnitude out of range",
    ),
    (
        "s26-strict-off-chip",
        _calib("--strict"),
        lambda c: _edit_record(c["run"] / "telescope_stars.csv", 0, 2, "2052.0"),
        "outside its chip",
    ),
    (
        "s12-strict-flags",
        _calib("--strict"),
        lambda c: _edit_record(c["run"] / "star_trackers.csv", 3, 7, "64"),
        "unknown flag bits",
    ),
    (
        "s28-head-without-records",
        _calib(),
        lambda c: _drop_head(c["run"] / "star_trackers.csv", 0),
        "has no records",
    ),
    (
        "s09-no-transit-inside-tracker-data",
        _calib(),
        lambda c: _shift_times(c["run"] / "telescope_stars.csv", 5000.0),
        # registrations outside the tracker data need no orbit (they have no attitude): the check of
        # the time spans says what is wrong
        ("none of the 46 telescope registrations", "lies inside the fused star-tracker data"),
    ),
    # §28: a calibration report read back
    (
        "s28-reconstruct-calibration-missing",
        ["reconstruct", "{run}", "--calibration", "{tmp}/none", "-o", "{tmp}/o.aem", *GRID],
        None,
        "no such directory",
    ),
    (
        "s28-result-json-field-type",
        _recon(*GRID),
        lambda c: _edit_result(c["report"] / "result.json", ["config", "cluster", "smoother_window"], "x"),
        "config.cluster.smoother_window",
    ),
    (
        "s28-result-json-negative-gap",
        _recon(*GRID),
        lambda c: _edit_result(c["report"] / "result.json", ["config", "cluster", "max_gap_s"], -1.0),
        "config.cluster.max_gap_s",
    ),
    (
        "s28-result-json-no-cluster",
        _recon(*GRID),
        lambda c: _edit_result(c["report"] / "result.json", ["config", "cluster"], _DELETE),
        "config.cluster",
    ),
    (
        "s28-result-json-not-json",
        _recon(*GRID),
        lambda c: (c["report"] / "result.json").write_text("{not json"),
        "not valid JSON",
    ),
    (
        "s28-result-json-directory",
        _recon(*GRID),
        lambda c: _make_dir(c["report"] / "result.json"),
        "a directory, not a regular file",
    ),
    ("s28-reconstruct-times-fifo", _recon("--times", "{fifo}"), None, "FIFO"),
    (
        "s13-reconstruct-heads-disagree",
        _recon("--start", "400", "--stop", "700", "--step", "1"),
        lambda c: _jump_back(c["run"] / "star_trackers.csv", 1, 500.0, 5.0),
        "the heads 0 (ST1), 1 (ST2) disagree",
    ),
    # §16: identification that fails names the likely causes and the config key
    (
        "s16-focal-length-in-mm",
        _calib(),
        lambda c: _replace_text(
            c["run"] / "instrument.toml", "focal_length_m = 4.0\n", "focal_length_m = 4000.0\n"
        ),
        (
            "star identification failed",
            "focal_length_m = 4000 looks like mm, not m",
            "[star_id] alignment_sigma_arcsec",
        ),
    ),
    # §13: a time-tag jump of one head: the mount solve's refusal names the heads and the cause
    (
        "s13-calibrate-time-tag-jump",
        _calib(),
        lambda c: _jump_back(c["run"] / "star_trackers.csv", 1, 500.0, 5.0),
        ("heads 0 (ST1), 3 (ST4) | heads 1 (ST2)", "head-consistency test", "time tags"),
    ),
    # §23: a scenario key the simulator would not use
    (
        "s23-scenario-unused-key",
        ["simulate", "{file}", "-o", "{tmp}/sim"],
        lambda c: c["file"].write_text(
            '[noise]\ntracker_slow_error = "gauss-markov"\ntracker_slow_period_s = 600.0\n'
        ),
        (
            "noise.tracker_slow_period_s is not used by the simulator",
            "did you mean noise.tracker_slow_tau_s?",
        ),
    ),
    # §25: simulate replaces only a simulated run directory
    (
        "s25-simulate-into-a-directory-not-a-run",
        ["simulate", "paper-acac", "-o", "{tmp}/notrun", "-q"],
        _not_a_run_dir,
        "not a boresight simulated run (no truth.json)",
    ),
    (
        "s09-reconstruct-outside-data",
        _recon("--start", "-1000", "--stop", "200", "--step", "10"),
        None,
        "outside the data range",
    ),
]


def _fill(argv, ctx):
    return [a.format(**{k: str(v) for k, v in ctx.items()}) for a in argv]


@pytest.mark.parametrize(("argv", "setup", "phrase"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_user_error_is_one_line_exit_2(base, tmp_path, capsys, monkeypatch, argv, setup, phrase):
    run, report = base
    ctx = {"run": tmp_path / "run", "report": tmp_path / "report", "tmp": tmp_path}
    shutil.copytree(run, ctx["run"])
    shutil.copytree(report, ctx["report"])
    ctx["file"] = tmp_path / "a_file"
    ctx["file"].write_text("not a directory\n")
    ctx["fifo"] = tmp_path / "a_fifo"
    os.mkfifo(ctx["fifo"])
    if setup == "cap":
        import boresight._lexing as lexing

        monkeypatch.setattr(lexing, "MAX_FILE_BYTES", 1000)
    elif setup is not None:
        setup(ctx)
    rc = main(_fill(argv, ctx))
    out, err = capsys.readouterr()
    assert rc == 2, (out, err)
    assert "Traceback" not in out + err
    errors = [ln for ln in err.splitlines() if ln.startswith("boresight: error:")]
    assert len(errors) == 1, err
    for ph in phrase if isinstance(phrase, tuple) else (phrase,):
        assert ph in errors[0], errors[0]


def test_suite_size():
    assert len(CASES) >= 40


def test_argument_errors_exit_2_without_traceback():
    """argparse's own errors (unknown command, missing -o) are exit 2 as well, in a real process."""
    for argv in (
        ["nonesuch"],
        ["calibrate", "x"],
        ["reconstruct", "x", "--calibration", "y", "-o", "z", "--step", "a"],
    ):
        p = subprocess.run(
            [
                sys.executable,
                "-c",
                "import sys; from boresight.cli import main; sys.exit(main(sys.argv[1:]))",
                *argv,
            ],
            capture_output=True,
            text=True,
            timeout=120,
            env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
        )
        assert p.returncode == 2, p.stderr
        assert "Traceback" not in p.stderr


def test_a_bug_still_shows_its_traceback(monkeypatch, tmp_path):
    """The catch-all is for user errors only: an unexpected exception propagates."""
    import boresight.cli.simulate as sim

    def broken(args):
        raise RuntimeError("a bug")

    monkeypatch.setattr(sim, "run", broken)
    with pytest.raises(RuntimeError, match="a bug"):
        main(["simulate", "paper-acac", "-o", str(tmp_path / "never-written")])


def test_reconstruct_never_outputs_a_sample_its_heads_disagree_on(base, tmp_path, capsys):
    """docs/reliability.md §13: a head whose time tags jump back 5 s halfway; without a grid the
    reconstruction leaves the disagreeing stretch out, says so (heads by index and name), and
    outputs nothing inside it."""
    import numpy as np

    from boresight.jobs.reconstruct import reconstruct_run

    run, report = base
    bad = tmp_path / "run"
    shutil.copytree(run, bad)
    _jump_back(bad / "star_trackers.csv", 1, 500.0, 5.0)
    out = reconstruct_run(bad, report, tmp_path / "rec" / "out.aem")
    rec = out.reconstruction
    assert rec.accounting["rejected"]["heads_disagree"] > 1000
    assert len(rec.warnings) == 1
    assert "0 (ST1), 1 (ST2) disagree" in rec.warnings[0]
    assert not np.any((rec.t_s > 500.0) & (rec.t_s < 669.0))
    clean = reconstruct_run(run, report, tmp_path / "rec0" / "out.aem").reconstruction
    assert clean.warnings == ()
    assert clean.accounting["rejected"]["heads_disagree"] == 0


def test_gaps_repairs_and_acquisition_are_reported(base, tmp_path, capsys):
    """A 10-minute gap of every head and one renormalised record: result.json, the summary and
    index.html list the gap (per head and for the fused attitude), the repair and the acquisition."""
    run, _ = base
    bad = tmp_path / "run"
    shutil.copytree(run, bad)
    _cut_interval(bad / "star_trackers.csv", 150.0, 750.0)
    _scale_quaternion(bad / "star_trackers.csv", 3, 1.0004)
    out = tmp_path / "out"
    assert main(["calibrate", str(bad), "-o", str(out), "-q"]) == 0
    text = capsys.readouterr().out
    doc = json.loads((out / "result.json").read_text())
    gaps = doc["gaps"]
    assert gaps["threshold_s"] == doc["config"]["cluster"]["max_gap_s"]
    (g,) = gaps["cluster"]
    assert g["start_s"] < 150.0
    assert g["end_s"] >= 750.0
    assert g["duration_s"] > 600.0
    assert g["heads_with_data"] + g["heads"]
    assert set(g["heads"]).isdisjoint(g["heads_with_data"])
    head0 = next(h for h in gaps["heads"] if h["head"] == 0)
    assert head0["n_gaps"] == 1
    assert head0["gaps"][0]["records_inside"] == 0
    assert 149.0 < head0["gaps"][0]["start_s"] < 150.0
    assert head0["gaps"][0]["end_s"] == 750.0
    assert any("gap(s) in the fused cluster attitude" in w for w in doc["warnings"])
    assert "tracker gaps: 1 in the fused cluster attitude" in text
    assert doc["accounting"]["star_trackers"]["repaired"]["renormalized"] == 1
    acq = doc["star_id"]["acquisition"]
    assert acq["mode"] == "a_priori"
    assert acq["consensus_ok"]
    assert len(acq["offset_arcsec"]) == 3
    assert "star identification: a-priori pass" in text
    html = (out / "index.html").read_text()
    for title in ("Tracker gaps (steps &gt; 1 s)", "Repairs (records changed and kept", "Star acquisition"):
        assert title in html
    assert "renormalized: 1" in html
    tables = page_tables(html)
    assert tables["Tracker gaps (steps > 1 s)"][1:] == [
        (
            "fused cluster",
            "149.875",
            "778.875",
            "629.000",
            "1 (ST2), 2 (ST3), 3 (ST4)",
            "heads with data: 0 (ST1)",
        ),
        ("head 0 (ST1)", "149.875", "750.000", "600.125", "0 (ST1)", "no records"),
    ]
    assert [r for r in tables["Repairs (records changed and kept, not rejected)"] if r[1] != "0"] == [
        ("stream", "records repaired", "repair: records"),
        ("star_trackers", "1", "renormalized: 1"),
        ("star_trackers[3]", "1", "renormalized: 1"),
    ]


def test_the_gap_of_the_clean_run_is_where_only_one_head_is_valid(base):
    """Head 1 (ST2) leaves at 674 s, head 3 (ST4) comes at 779 s, head 2 never: between them only
    head 0 is valid, so the fused attitude has a gap there (and none of the heads has one)."""
    _, report = base
    doc = json.loads((report / "result.json").read_text())
    heads = {h["head"]: h for h in doc["gaps"]["heads"]}
    assert set(heads) == {0, 1, 2, 3}
    assert all(h["n_gaps"] == 0 for h in heads.values())
    assert heads[2]["first_s"] is None
    (g,) = doc["gaps"]["cluster"]
    assert (g["start_s"], g["end_s"]) == (heads[1]["last_s"], heads[3]["first_s"])
    assert g["heads_with_data"] == [0]
    assert g["heads"] == [1, 2, 3]
    assert doc["star_id"]["acquisition"]["acquisition"] is None


def test_simulate_failing_midway_leaves_the_old_run_or_nothing(base, tmp_path, monkeypatch, capsys):
    """docs/reliability.md §25: the run directory is built aside and swapped in; a failure while
    writing catalog.csv (after the telemetry files) leaves the old run untouched, or no directory."""
    import errno

    import boresight.io.run_writer as run_writer

    old = tmp_path / "old"
    assert main(["simulate", "paper-acac", "-o", str(old), "-q"]) == 0
    (old / "notes.txt").write_text("mine\n")
    before = {p.name: p.read_bytes() for p in old.iterdir()}

    def failing(path, *args, **kwargs):  # the disk fills up while catalog.csv is written
        from boresight._atomic import atomic_output

        with atomic_output(path):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(run_writer, "write_csv", failing)
    capsys.readouterr()
    for target in (old, tmp_path / "new"):
        assert main(["simulate", "paper-acac", "-o", str(target), "--seed", "5", "-q"]) == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err
        assert "catalog.csv" in err, err
        assert "unchanged" in err, err
    assert {p.name: p.read_bytes() for p in old.iterdir()} == before
    assert not (tmp_path / "new").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old"]


def test_transits_at_the_data_edges_are_rejected_not_fatal(base, tmp_path, capsys):
    """Two registrations at the edges of the data: one 0.5 s after the first tracker sample (its
    1.1-s accumulation starts before the data, so it has no drift row) and one after the last tracker
    sample and the orbit table's end. Each is rejected by the identification as ``no_attitude``,
    counted, and the alignment is the clean run's, bit for bit."""
    run, report = base
    bad = tmp_path / "run"
    shutil.copytree(run, bad)
    path = bad / "telescope_stars.csv"
    lines, k = _records(path)
    first = lines[k].split(",")
    early = ",".join(["0.5", *first[1:]])
    late = ",".join(["1000.035", *first[1:]])
    n = len(lines) - k + 2
    head = [f"# records: {n}" if ln.startswith("# records:") else ln for ln in lines[:k]]
    _write_lines(path, [*head, early, *lines[k:], late])
    out = tmp_path / "out"
    assert main(["calibrate", str(bad), "-o", str(out), "-q"]) == 0
    doc = json.loads((out / "result.json").read_text())
    clean = json.loads((report / "result.json").read_text())
    assert doc["star_id"]["counts"]["no_attitude"] == clean["star_id"]["counts"]["no_attitude"] + 2
    assert doc["accounting"]["telescope_stars"]["used"] == clean["accounting"]["telescope_stars"]["used"] + 2
    assert doc["estimates"]["q_VA"]["q"] == clean["estimates"]["q_VA"]["q"]


def test_a_bad_catalog_record_is_rejected_and_counted(base, tmp_path, capsys):
    """Without --strict a catalog star with a record-level defect is dropped and counted by reason in
    the accounting, and the calibration is the clean run's (the stars are seen by no transit)."""
    run, report = base
    bad = tmp_path / "run"
    shutil.copytree(run, bad)
    _append_bad_catalog_records(bad / "catalog.csv")
    out = tmp_path / "out"
    assert main(["calibrate", str(bad), "-o", str(out), "-q"]) == 0
    doc = json.loads((out / "result.json").read_text())
    clean = json.loads((report / "result.json").read_text())
    cat = doc["accounting"]["catalog"]
    assert cat["in"] == clean["accounting"]["catalog"]["in"] + 2
    assert cat["used"] == clean["accounting"]["catalog"]["used"]
    assert cat["rejected"]["non_finite"] == 1
    assert cat["rejected"]["out_of_range"] == 1
    assert doc["estimates"]["q_VA"]["q"] == clean["estimates"]["q_VA"]["q"]
    assert "catalog" in capsys.readouterr().out  # the accounting table lists the stream
