"""Record-level defects of the orbit tables (docs/reliability.md §26): with ``strict=False`` one bad
state vector of an orbit CSV, OEM or SP3 file is rejected, counted by reason, and the table is the
file's without that line; strict (the default) makes it one ParseError naming file, line and field.
A rejected record leaves a step judged by the existing rules: the table's ``max_gap_s``, the span
check and the SP3 gap check of the run reader. End to end, ``boresight calibrate`` on a simulated
run with one corrupted ``orbit.csv`` record exits 0 and lists the rejection in ``result.json``;
with ``--strict`` it exits 2 with one line."""

import json
import shutil

import numpy as np
import pytest

from boresight import cli
from boresight.errors import DataRangeError, ParseError
from boresight.frames._orbit_records import ORBIT_REJECTION_REASONS
from boresight.frames.earth import itrs_from_gcrs
from boresight.frames.ephemeris_table import tabulate
from boresight.frames.oem import read_oem, write_oem
from boresight.frames.orbit import KeplerOrbit
from boresight.frames.orbit_csv import read_orbit_csv, write_orbit_csv
from boresight.frames.time import Epoch
from boresight.io.run_orbit import read_run_orbit
from boresight.io.sp3 import read_sp3
from boresight.jobs.simulate import simulate_to_dir
from boresight.simulation import parse_scenario
from tests._scenarios import SHORT

from .test_sp3 import _write_sp3

EPOCH = Epoch.from_iso("2026-03-20T00:00:00Z")
T = np.arange(0.0, 301.0, 10.0)  # 31 records, 10 s apart
TABLE = tabulate(KeplerOrbit.circular(EPOCH, 475e3), T)
K = 10  # the record edited (0-based), t = 100 s


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("orbits")
    csv = write_orbit_csv(d / "orbit.csv", TABLE)
    oem = write_oem(d / "orbit.oem", TABLE, creation_date="2026-03-20T00:00:00Z")
    return {"csv": csv, "oem": oem}


def _first_record_line(lines, kind):
    if kind == "csv":
        return next(i for i, ln in enumerate(lines) if ln.startswith("t_s,")) + 1
    return lines.index("META_STOP") + 2  # the OEM writer puts a blank line after META_STOP


def _edited(src, tmp_path, kind, k, edit, name):
    """``src`` with record ``k`` changed by ``edit(cells) -> cells`` (None: deleted); (path, line)."""
    lines = src.read_text().splitlines()
    i = _first_record_line(lines, kind) + k
    sep = "," if kind == "csv" else " "
    if edit is None:
        del lines[i]
    else:
        lines[i] = sep.join(edit(lines[i].split(sep)))
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p, i + 1


def _set(col, value):
    def edit(cells):
        cells[col] = value if not callable(value) else value(cells)
        return cells

    return edit


def _epoch_of(src, kind, k):
    lines = src.read_text().splitlines()
    return lines[_first_record_line(lines, kind) + k].split()[0]


def _zero_position(cells):
    cells[1:4] = ["0.0"] * 3
    return cells


# (id, file kind, record, edit, reason, field named by the strict error[, line offset]): the strict
# error names the record's line, or for a tag jumping forward the next one (the first record earlier
# than its predecessor)
CASES = [
    ("csv-nan", "csv", K, _set(1, "nan"), "non_finite", "x_I_m"),
    ("csv-inf-velocity", "csv", K, _set(5, "-Infinity"), "non_finite", "vy_I_m_s"),
    ("csv-overflow", "csv", K, _set(3, "1e999"), "non_finite", "z_I_m"),
    ("csv-first-nan", "csv", 0, _set(2, "NaN"), "non_finite", "y_I_m"),
    ("csv-time-range", "csv", K, _set(0, "1e12"), "bad_time", "t_s"),
    ("csv-zero-position", "csv", K, _zero_position, "implausible_radius", "x_I_m, y_I_m, z_I_m"),
    ("csv-far", "csv", K, _set(1, "2e8"), "implausible_radius", "x_I_m, y_I_m, z_I_m"),
    ("csv-speed", "csv", K, _set(4, "30000.0"), "implausible_speed", "vx_I_m_s, vy_I_m_s, vz_I_m_s"),
    ("csv-duplicate", "csv", K, _set(0, "90.0"), "duplicate_time", "t_s"),
    ("csv-back", "csv", K, _set(0, "85.0"), "time_out_of_order", "t_s"),
    ("csv-forward", "csv", K, _set(0, "1000.0"), "time_out_of_order", "t_s", 1),
    ("oem-nan", "oem", K, _set(1, "nan"), "non_finite", "X"),
    ("oem-inf-velocity", "oem", K, _set(6, "inf"), "non_finite", "Z_DOT"),
    ("oem-first-nan", "oem", 0, _set(1, "nan"), "non_finite", "X"),
    ("oem-zero-position", "oem", K, _zero_position, "implausible_radius", "X, Y, Z"),
    ("oem-speed", "oem", K, _set(4, "25.0"), "implausible_speed", "X_DOT, Y_DOT, Z_DOT"),
]


def _reader(kind):
    return read_orbit_csv if kind == "csv" else read_oem


def _same_table(a, b):
    assert a.epoch == b.epoch
    for name in ("t_s", "r_I", "v_I"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    t = np.linspace(max(a.t_s[0], b.t_s[0]), min(a.t_s[-1], b.t_s[-1]), 97)
    for x, y in zip(a.position_velocity_I(t), b.position_velocity_I(t), strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=0.0)


@pytest.mark.parametrize(
    ("kind", "k", "edit", "reason", "field", "dline"),
    [(*c[1:6], (*c[6:], 0)[0]) for c in CASES],
    ids=[c[0] for c in CASES],
)
def test_bad_record_rejected_counted_and_the_table_is_the_file_without_it(
    files, tmp_path, kind, k, edit, reason, field, dline
):
    read = _reader(kind)
    bad, line = _edited(files[kind], tmp_path, kind, k, edit, f"bad.{kind}")
    with pytest.raises(ParseError) as exc:
        read(bad)  # strict by default
    assert (exc.value.path, exc.value.line, exc.value.field) == (str(bad), line + dline, field)
    assert str(bad) in str(exc.value)
    rejected = {}
    table = read(bad, strict=False, rejected=rejected)
    assert rejected == {r: int(r == reason) for r in ORBIT_REJECTION_REASONS}
    assert table.metadata["rejected"] == rejected
    assert line not in table.metadata["lines"]
    deleted, _ = _edited(files[kind], tmp_path, kind, k, None, f"deleted.{kind}")
    _same_table(table, read(deleted))


def test_oem_repeated_and_out_of_order_epochs(files, tmp_path):
    src = files["oem"]
    prev = _epoch_of(src, "oem", K - 1)
    for edit, reason in (
        (_set(0, prev), "duplicate_time"),
        (_set(0, "2026-03-20T00:02:35.000"), "time_out_of_order"),  # 155 s, between kept records
    ):
        bad, line = _edited(src, tmp_path, "oem", K, edit, "bad.oem")
        with pytest.raises(ParseError, match="strictly increasing") as exc:
            read_oem(bad)
        assert (exc.value.line, exc.value.field) == (
            line + (reason != "duplicate_time"),
            "EPOCH",
        )
        rejected = {}
        table = read_oem(bad, strict=False, rejected=rejected)
        assert rejected[reason] == 1
        assert sum(rejected.values()) == 1
        deleted, _ = _edited(src, tmp_path, "oem", K, None, "deleted.oem")
        _same_table(table, read_oem(deleted))


def test_rejected_adds_to_the_callers_counts(files, tmp_path):
    bad, _ = _edited(files["csv"], tmp_path, "csv", K, _set(1, "nan"), "bad.csv")
    rejected = {"non_finite": 2}
    read_orbit_csv(bad, strict=False, rejected=rejected)
    assert rejected["non_finite"] == 3


def test_file_mostly_out_of_order_is_a_file_defect(files, tmp_path):
    lines = files["csv"].read_text().splitlines()
    i = _first_record_line(lines, "csv")
    p = tmp_path / "reversed.csv"
    p.write_text("\n".join(lines[:i] + lines[i:][::-1]) + "\n")
    for strict in (True, False):
        with pytest.raises(ParseError, match=r"earlier than|not in order"):
            read_orbit_csv(p, strict=strict, rejected={})


def test_file_level_defects_stay_fatal(files, tmp_path):
    bad, line = _edited(files["csv"], tmp_path, "csv", K, _set(1, "6.8e6x"), "bad.csv")
    with pytest.raises(ParseError, match="decimal number") as exc:
        read_orbit_csv(bad, strict=False, rejected={})
    assert exc.value.line == line
    bad, line = _edited(files["oem"], tmp_path, "oem", K, lambda c: c[:5], "bad.oem")
    with pytest.raises(ParseError, match="expected 7 values"):
        read_oem(bad, strict=False, rejected={})


@pytest.mark.parametrize("kind", ["csv", "oem"])
def test_a_rejected_record_never_bridges_a_gap_max_gap_s_refuses(files, tmp_path, kind):
    """The 20 s step a rejection leaves is a gap for max_gap_s = 15 s: a query in it is refused as for
    the file without the record; without max_gap_s it is interpolated as that file's would be."""
    bad, _ = _edited(files[kind], tmp_path, kind, K, _set(1, "nan"), f"bad.{kind}")
    read = _reader(kind)
    table = read(bad, strict=False, rejected={}, max_gap_s=15.0)
    t_gap = T[K]
    with pytest.raises(DataRangeError, match="falls in a gap"):
        table.position_velocity_I(t_gap)
    table.position_velocity_I(t_gap + 15.0)  # next to it: fine
    open_table = read(bad, strict=False, rejected={})
    deleted, _ = _edited(files[kind], tmp_path, kind, K, None, f"deleted.{kind}")
    _same_table(open_table, read(deleted))


def test_a_rejected_last_record_leaves_the_run_uncovered(files, tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    _edited(files["csv"], d, "csv", len(T) - 1, _set(1, "nan"), "orbit.csv")
    rejected = {}
    table, _ = read_run_orbit(d, EPOCH, telescope_t_s=[5.0, 285.0], strict=False, rejected=rejected)
    assert rejected["non_finite"] == 1
    with pytest.raises(
        ParseError, match=r"covers t_s 0\.000 \.\. 290\.000 s .* needs 5\.000 \.\. 300\.000 s"
    ):
        read_run_orbit(d, EPOCH, telescope_t_s=[5.0, 300.0], strict=False, rejected={})
    assert table.metadata["samples_in_file"] == len(T) - 1


def _sp3_run(tmp_path, zero_row=None, scale=1.0):
    """A run directory with an orbit.sp3 (60 s epochs over 20 min); one record's position zeroed (the
    format's flag for a bad position) or scaled."""
    sp3_epoch = Epoch.from_iso("2026-03-20T00:00:00", "TAI")
    t = np.arange(0.0, 1201.0, 60.0)
    tab = tabulate(KeplerOrbit.circular(sp3_epoch, 475e3), t)
    r_E = itrs_from_gcrs(tab.epoch, tab.t_s, tab.r_I)
    if zero_row is not None:
        r_E[zero_row] *= scale
    d = tmp_path / "run"
    d.mkdir()
    _write_sp3(d / "orbit.sp3", tab.epoch, tab.t_s, r_E, sat="L01", time_system="TAI")
    return d, sp3_epoch


def test_sp3_bad_position_in_the_run_is_refused_as_a_gap(tmp_path):
    d, epoch = _sp3_run(tmp_path, zero_row=10, scale=0.0)  # t = 600 s
    for strict in (True, False):  # the format's own flag: rejected either way
        rejected = {}
        table, _ = read_run_orbit(d, epoch, telescope_t_s=[100.0, 500.0], strict=strict, rejected=rejected)
        assert rejected["bad_position"] == 1
        assert sum(rejected.values()) == 1
        assert table.metadata["accounting"].n_used == 20
    with pytest.raises(
        ParseError, match=r"gap from t_s 540\.000 to 660\.000 s .*'bad_position': 1.* 600\.000 s"
    ):
        read_run_orbit(d, epoch, telescope_t_s=[100.0, 600.0, 700.0], strict=False, rejected={})


def test_sp3_implausible_radius_is_rejected_unless_strict(tmp_path):
    d, _ = _sp3_run(tmp_path, zero_row=10, scale=0.5)  # 3 400 km: inside the Earth
    with pytest.raises(ParseError, match="position out of range") as exc:
        read_sp3(d / "orbit.sp3", "L01")
    assert exc.value.field == "x (km), y (km), z (km)"
    rejected = {}
    table = read_sp3(d / "orbit.sp3", "L01", strict=False, rejected=rejected)
    assert rejected["implausible_radius"] == 1
    assert sum(rejected.values()) == 1
    assert table.t_s.size == 20


# ------------------------------------------------------------------------------------- end to end
@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("short") / "run"
    simulate_to_dir(parse_scenario(SHORT), d)
    (d / "truth.json").unlink()
    cfg = d.parent / "no_figures.toml"
    cfg.write_text("[report]\nfigures = false\n")
    return d, cfg


def _corrupt_orbit_record(run, *, delete=False):
    """Record 5 of orbit.csv gets x = nan (or is deleted); returns its line."""
    p = run / "orbit.csv"
    lines = p.read_text().splitlines()
    i = _first_record_line(lines, "csv") + 5
    cells = lines[i].split(",")
    cells[1] = "nan"
    lines[i] = ",".join(cells)
    if delete:
        del lines[i]
    p.write_text("\n".join(lines) + "\n")
    return i + 1


def test_calibrate_rejects_a_bad_orbit_record_and_accounts_it(short_run, tmp_path, capsys):
    run0, cfg = short_run
    run = tmp_path / "run"
    shutil.copytree(run0, run)
    line = _corrupt_orbit_record(run)
    out = tmp_path / "out"
    assert cli.main(["calibrate", str(run), "-o", str(out), "--config", str(cfg), "-q"]) == 0
    doc = json.loads((out / "result.json").read_text())
    orb = doc["accounting"]["orbit"]
    assert orb["rejected"] == {r: int(r == "non_finite") for r in ORBIT_REJECTION_REASONS}
    assert orb["in"] == orb["used"] + 1
    # the calibration is that of the file without the record
    gone = tmp_path / "gone"
    shutil.copytree(run0, gone)
    _corrupt_orbit_record(gone, delete=True)
    assert (
        cli.main(["calibrate", str(gone), "-o", str(tmp_path / "out_gone"), "--config", str(cfg), "-q"]) == 0
    )
    ref = json.loads((tmp_path / "out_gone" / "result.json").read_text())
    assert ref["accounting"]["orbit"]["used"] == orb["used"]
    np.testing.assert_allclose(
        doc["estimates"]["q_VA"]["q"], ref["estimates"]["q_VA"]["q"], rtol=0, atol=1e-12
    )
    capsys.readouterr()
    rc = cli.main(
        ["calibrate", str(run), "-o", str(tmp_path / "strict"), "--config", str(cfg), "-q", "--strict"]
    )
    assert rc == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    errors = [ln for ln in err.splitlines() if ln.startswith("boresight: error:")]
    assert len(errors) == 1, err
    assert f"orbit.csv:{line}: field x_I_m" in errors[0]
