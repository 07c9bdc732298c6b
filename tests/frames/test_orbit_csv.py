"""Orbit CSV reader/writer: values, exact round trip, BOM/CRLF, malformed input, fuzzing."""

import numpy as np
import pytest

from boresight.frames.ephemeris_table import tabulate
from boresight.frames.orbit import KeplerOrbit
from boresight.frames.orbit_csv import read_orbit_csv, write_orbit_csv
from boresight.frames.time import Epoch
from tests.frames.ephemeris_files import CSV, check_fuzzed, check_malformed, variant

ORBIT = KeplerOrbit.circular(Epoch.from_iso("2026-03-20T00:00:00Z"), 475e3)


def test_csv_hand_written_file():
    table = read_orbit_csv(CSV)
    assert table.epoch == Epoch.from_iso("2026-03-20T00:00:00Z")
    assert np.array_equal(table.t_s, [0.0, 60.0, 120.0])
    assert np.array_equal(table.r_I[1], [6828200.0, -58060.0, 453000.0])
    assert table.metadata["object_name"] == "TEST-SAT"


def test_csv_round_trip_is_exact(tmp_path):
    table = tabulate(ORBIT, np.arange(0.0, 3001.0, 10.0) + 0.1)
    back = read_orbit_csv(write_orbit_csv(tmp_path / "orbit.csv", table, object_name="SIM"))
    assert np.array_equal(back.t_s, table.t_s)
    assert np.array_equal(back.r_I, table.r_I)
    assert np.array_equal(back.v_I, table.v_I)
    assert back.epoch == table.epoch


def test_csv_bom_crlf(tmp_path):
    raw = b"\xef\xbb\xbf" + CSV.read_text().replace("\n", "\r\n").encode()
    assert np.array_equal(read_orbit_csv(variant(tmp_path, CSV, raw)).r_I, read_orbit_csv(CSV).r_I)


CSV_MALFORMED = {
    "truncated_line": (",7533.0\n", ",\n", 11, "decimal number"),
    "wrong_column_count": (",-965.0,7533.0", ",7533.0", 11, "expected 7 comma-separated"),
    "non_numeric": ("6828200.0", "6828200.0x", 11, "decimal number"),
    "wrong_unit_column": ("x_I_m,", "x_I_km,", 9, "x_I_m"),
    "huge_number": ("6828200.0", "1e999", 11, "out of range"),
    "nan": ("6828200.0", "nan", 11, "decimal number"),
    "unknown_key": ("# center: EARTH", "# centre: EARTH", 7, "unknown header key"),
    "missing_key": ("# frame: GCRS\n", "", 8, "mandatory"),
    "wrong_frame": ("# frame: GCRS", "# frame: ITRS", 6, "GCRS"),
    "epoch_scale_mismatch": ("# time_scale: UTC", "# time_scale: TT", 5, "epoch"),
    "bad_version": ("# format_version: 1", "# format_version: 2", 3, "expected one of 1"),
    "duplicate_time": ("\n60.0,", "\n0.0,", 11, "line 10"),
    "header_after_columns": ("0.0,6853136.6", "# late: 1\n0.0,6853136.6", 10, "header line after"),
    "one_record": (
        "60.0,6828200.0,-58060.0,453000.0,-830.0,-965.0,7533.0\n120.0,6753900.0,-115700.0,902600.0,-1656.0,-955.0,7451.0\n",
        "",
        10,
        "at least 2",
    ),
}


@pytest.mark.parametrize("case", sorted(CSV_MALFORMED))
def test_csv_malformed_gives_parse_error_with_file_and_line(tmp_path, case):
    check_malformed(read_orbit_csv, CSV, tmp_path, CSV_MALFORMED[case])


def test_fuzzed_csv_gives_parse_error_or_a_table(tmp_path):
    check_fuzzed(read_orbit_csv, CSV, tmp_path)
