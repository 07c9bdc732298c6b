"""Record-level against file-level defects (docs/reliability.md §26): with ``strict=False`` a bad
record is rejected, counted by reason, and the rest of the file is read as without it; with the
default ``strict=True`` the same record is one ParseError; a file-level defect (here: a last line
without its line end, a path that is not a regular file) is an error either way."""

import os
import pathlib
import shutil

import numpy as np
import pytest

from boresight.errors import ParseError
from boresight.frames.oem import read_oem
from boresight.frames.orbit_csv import read_orbit_csv
from boresight.io.readers import read_run, read_star_trackers, read_telescope_stars
from boresight.io.telescope_reader import EDGE_TOLERANCE_PX
from boresight.jobs.calibrate import calibrate_run
from boresight.jobs.simulate import simulate_to_dir
from boresight.simulation import load_scenario

DATA = pathlib.Path(__file__).parent / "data"
FRAMES = pathlib.Path(__file__).parent.parent / "frames" / "data"
ST_LINES = (DATA / "star_trackers_small.csv").read_text().splitlines()
TEL_LINES = (DATA / "telescope_stars_small.csv").read_text().splitlines()


def _replace(lines, line, new):
    out = list(lines)
    out[line - 1] = new
    return "\n".join(out) + "\n"


# (id, line 13 of the small tracker file (head 0, t = 0.125), reason)
ST_RECORD_CASES = [
    ("nan-literal", "0.125,0,nan,0.0,0.0,0.0,1,0", "bad_quaternion"),
    ("inf-literal", "0.125,0,1.0,-Infinity,0.0,0.0,1,0", "bad_quaternion"),
    ("huge-literal", "0.125,0,1e999,0.0,0.0,0.0,1,0", "bad_quaternion"),
    ("zero-norm", "0.125,0,0.0,0.0,0.0,0.0,1,0", "bad_quaternion"),
    ("norm-off", "0.125,0,1.01,0.0,0.0,0.0,1,0", "bad_norm"),
    ("time-range", "1e300,0,1.0,0.0,0.0,0.0,1,0", "bad_time"),
    ("valid-value", "0.125,0,1.0,0.0,0.0,0.0,2,0", "bad_flags"),
    ("unknown-bit", "0.125,0,1.0,0.0,0.0,0.0,0,16", "bad_flags"),
    ("valid-flags", "0.125,0,1.0,0.0,0.0,0.0,1,4", "bad_flags"),
]


@pytest.mark.parametrize(
    ("record", "reason"), [c[1:] for c in ST_RECORD_CASES], ids=[c[0] for c in ST_RECORD_CASES]
)
def test_star_tracker_record_rejected_and_counted(tmp_path, record, reason):
    p = tmp_path / "star_trackers.csv"
    p.write_text(_replace(ST_LINES, 13, record))
    with pytest.raises(ParseError) as exc:
        read_star_trackers(p)  # strict by default
    assert exc.value.line == 13
    d = read_star_trackers(p, strict=False)
    h0 = d.head(0)
    assert h0.accounting.rejected[reason] == 1
    assert h0.accounting.n_in == 5
    assert 13 not in h0.line.tolist()
    assert d.accounting.n_in == 10
    assert d.accounting.rejected[reason] == 1
    ref = read_star_trackers(DATA / "star_trackers_small.csv")
    keep = ref.head(0).line != 13
    np.testing.assert_array_equal(h0.q_TI, ref.head(0).q_TI[keep])
    np.testing.assert_array_equal(d.head(1).q_TI, ref.head(1).q_TI)


def test_unknown_head_counted_for_the_stream(tmp_path):
    p = tmp_path / "star_trackers.csv"
    p.write_text(_replace(ST_LINES, 13, "0.125,5,1.0,0.0,0.0,0.0,1,0"))
    with pytest.raises(ParseError, match="not declared"):
        read_star_trackers(p)
    d = read_star_trackers(p, strict=False)
    assert [h.index for h in d.heads] == [0, 1]
    assert d.accounting.rejected["unknown_head"] == 1
    assert d.accounting.n_in == 10
    assert d.accounting.n_used == sum(h.accounting.n_used for h in d.heads)


TEL_RECORD_CASES = [
    ("off-chip", "1.5,0,101.0,0.125,8.5", "off_chip"),
    ("off-chip-low", "1.5,0,-1.75,0.125,8.5", "off_chip"),
    ("chip", "1.5,2,10.25,0.125,8.5", "bad_chip"),
    ("drift", "1.5,0,10.25,17.0,8.5", "bad_drift"),
    ("mag", "1.5,0,10.25,0.125,99.0", "bad_mag"),
    ("nan-column", "1.5,0,nan,0.125,8.5", "non_finite"),
    ("time", "-1e12,0,10.25,0.125,8.5", "bad_time"),
]


@pytest.mark.parametrize(
    ("record", "reason"), [c[1:] for c in TEL_RECORD_CASES], ids=[c[0] for c in TEL_RECORD_CASES]
)
def test_telescope_record_rejected_and_counted(tmp_path, record, reason):
    p = tmp_path / "telescope_stars.csv"
    p.write_text(_replace(TEL_LINES, 11, record))
    with pytest.raises(ParseError) as exc:
        read_telescope_stars(p)
    assert exc.value.line == 11
    d = read_telescope_stars(p, strict=False)
    assert d.accounting.rejected[reason] == 1
    assert (d.accounting.n_in, d.accounting.n_used) == (4, 3)
    assert d.line.tolist() == [12, 13, 14]


@pytest.mark.parametrize("column", [-0.5 - EDGE_TOLERANCE_PX, -0.9, 99.5, 99.5 + EDGE_TOLERANCE_PX])
def test_column_within_edge_tolerance_kept(tmp_path, column):
    p = tmp_path / "telescope_stars.csv"
    p.write_text(_replace(TEL_LINES, 11, f"1.5,0,{column!r},0.125,8.5"))
    for strict in (True, False):
        d = read_telescope_stars(p, strict=strict)
        assert d.accounting.n_used == 4
        assert d.column_px[0] == column
        assert d.accounting.repaired["past_chip_edge"] == (0 if -0.5 <= column <= 99.5 else 1)


@pytest.mark.parametrize(
    ("reader", "path"),
    [
        (read_star_trackers, DATA / "star_trackers_small.csv"),
        (read_telescope_stars, DATA / "telescope_stars_small.csv"),
        (read_orbit_csv, FRAMES / "sample_orbit.csv"),
        (read_oem, FRAMES / "sample.oem"),
    ],
    ids=["star_trackers", "telescope", "orbit_csv", "oem"],
)
def test_missing_final_newline_is_fatal(tmp_path, reader, path):
    p = tmp_path / path.name
    p.write_bytes(path.read_bytes().rstrip(b"\r\n"))
    with pytest.raises(ParseError, match="no line end"):
        reader(p)
    if reader in (read_star_trackers, read_telescope_stars):
        with pytest.raises(ParseError, match="no line end"):
            reader(p, strict=False)


@pytest.mark.parametrize("reader", [read_star_trackers, read_telescope_stars, read_orbit_csv, read_oem])
def test_not_a_regular_file_is_named(tmp_path, reader):
    with pytest.raises(ParseError, match="a directory, not a regular file"):
        reader(tmp_path)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(ParseError, match="FIFO"):  # and never opened (it would block)
        reader(fifo)
    with pytest.raises(ParseError, match="no such file"):
        reader(tmp_path / "absent.csv")


def test_read_run_names_a_directory_in_place_of_a_file(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "instrument.toml").mkdir()
    with pytest.raises(ParseError, match="got a directory"):
        read_run(run)


@pytest.fixture(scope="module")
def edge_run(tmp_path_factory):
    """paper-acac (seed 1027) with one registration put 0.3 px past its chip's edge, as centroid
    noise does (the issue's seed 1027 wrote one by itself in the simulated world before
    docs/simulated_world.md; the record is placed here so that the test does not depend on it)."""
    d = tmp_path_factory.mktemp("edge") / "run"
    simulate_to_dir(load_scenario("paper-acac"), d, seed=1027)
    p = d / "telescope_stars.csv"
    lines = p.read_text().splitlines()
    k0 = next(i for i, ln in enumerate(lines) if ln[:1].isdigit())
    cols = np.array([float(ln.split(",")[2]) for ln in lines[k0:]])
    width = 2048
    k = int(np.argmin(np.minimum(cols + 0.5, width - 0.5 - cols)))  # the record nearest an edge
    cells = lines[k0 + k].split(",")
    cells[2] = repr(-0.8 if cols[k] < width / 2 else width - 0.2)
    lines[k0 + k] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")
    return d


def test_simulated_record_past_the_edge_calibrates(edge_run, tmp_path):
    run = read_run(edge_run, sort=True, dedupe=True, strict=False)
    assert run.accounting["telescope_stars"].repaired["past_chip_edge"] == 1
    assert run.accounting["telescope_stars"].n_used == run.accounting["telescope_stars"].n_in
    out = calibrate_run(edge_run, tmp_path / "report")
    acc = out.accounting["telescope_stars"]
    assert acc["used"] == acc["in"]
    assert acc["repaired"]["past_chip_edge"] == 1


def test_strict_calibrate_refuses_a_bad_record(edge_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(edge_run, run)
    p = run / "telescope_stars.csv"
    lines = p.read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln[:1].isdigit())
    cells = lines[k].split(",")
    cells[4] = "99.0"
    lines[k] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(ParseError, match="magnitude out of range"):
        calibrate_run(run, tmp_path / "strict", strict=True)
    out = calibrate_run(run, tmp_path / "lenient")
    acc = out.accounting["telescope_stars"]
    assert acc["rejected"]["bad_mag"] == 1
    assert acc["used"] == acc["in"] - 1


def test_streamed_reading_across_blocks_equals_whole_file_parsing(tmp_path):
    """A file of several read blocks gives the arrays of the whole-file parser, bit for bit."""
    import sys

    from boresight._lexing import parse_records, read_text_lines
    from boresight.io.telemetry import STAR_TRACKER_COLUMNS

    sys.path.insert(0, str(pathlib.Path(__file__).parents[2] / "benchmarks"))
    from bench_memory import write_star_trackers

    p = tmp_path / "star_trackers.csv"
    write_star_trackers(p, 40_000)  # ~4 MB: four blocks
    d = read_star_trackers(p)
    lines = read_text_lines(p)
    floats, ints, line_no = parse_records(p, lines, 10, STAR_TRACKER_COLUMNS, "fiffffii")
    assert d.accounting.n_in == 40_000
    h = d.head(2)
    rows = ints[:, 0] == 2
    np.testing.assert_array_equal(h.t_s, floats[rows, 0])
    np.testing.assert_array_equal(h.line, line_no[rows])
    np.testing.assert_array_equal(np.abs(h.q_TI), np.abs(floats[rows, 1:5]))


@pytest.mark.parametrize(
    ("module", "cap", "reader", "path"),
    [
        ("boresight._lexing", "MAX_FILE_BYTES", read_star_trackers, DATA / "star_trackers_small.csv"),
        ("boresight._lexing", "MAX_FILE_BYTES", read_telescope_stars, DATA / "telescope_stars_small.csv"),
        ("boresight._lexing", "MAX_EPHEMERIS_BYTES", read_orbit_csv, FRAMES / "sample_orbit.csv"),
        ("boresight._lexing", "MAX_EPHEMERIS_BYTES", read_oem, FRAMES / "sample.oem"),
        ("boresight.sky.csv_catalog", "MAX_CATALOG_BYTES", "catalog", None),
    ],
    ids=["star_trackers", "telescope", "orbit_csv", "oem", "catalog"],
)
def test_every_reader_has_a_size_cap(monkeypatch, tmp_path, module, cap, reader, path):
    import importlib

    if reader == "catalog":
        from boresight.sky import load_csv

        path = tmp_path / "catalog.csv"
        simulate_to_dir(load_scenario("paper-acac"), tmp_path / "run", seed=2)
        path = tmp_path / "run" / "catalog.csv"
        reader = load_csv
    monkeypatch.setattr(importlib.import_module(module), cap, 100)
    with pytest.raises(ParseError, match="larger than the reader's cap of 100 bytes"):
        reader(path)
