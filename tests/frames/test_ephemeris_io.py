"""Orbit CSV and CCSDS OEM readers/writers: values, frames, time systems, malformed input, fuzzing."""

import pathlib

import numpy as np
import pytest

from boresight.constants import MAS
from boresight.errors import DataRangeError, ParseError
from boresight.frames.ephemeris_io import read_oem, read_orbit_csv, write_oem, write_orbit_csv
from boresight.frames.orbit import KeplerOrbit, tabulate
from boresight.frames.time import Epoch

DATA = pathlib.Path(__file__).parent / "data"
OEM = DATA / "sample.oem"
CSV = DATA / "sample_orbit.csv"
ORBIT = KeplerOrbit.circular(Epoch.from_iso("2026-03-20T00:00:00Z"), 475e3)


def _variant(tmp_path, src, text, name=None):
    p = tmp_path / (name or src.name)
    p.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return p


# ---------------------------------------------------------------- OEM


def test_oem_hand_written_file_km_to_m_and_tai():
    table = read_oem(OEM)
    assert table.epoch.scale == "TAI"
    assert table.epoch.to("UTC").iso(3) == "2026-03-20T00:00:00.000Z"  # TAI − UTC = 37 s
    assert np.allclose(table.t_s, [0.0, 60.0, 120.0], rtol=0, atol=1e-9)
    assert table.r_I[0] == pytest.approx([6853136.6, 0.0, 0.0], abs=1e-6)
    assert table.v_I[2] == pytest.approx([-1656.0, -955.0, 7451.0], abs=1e-9)
    assert table.metadata["covariance_blocks"] == 1
    assert table.metadata["segments"][0]["OBJECT_NAME"] == "TEST-SAT"
    assert table.metadata["lines"] == (17, 18, 19)


@pytest.mark.parametrize("system", ["UTC", "TT", "TDB"])
def test_oem_time_systems(tmp_path, system):
    text = OEM.read_text().replace("TIME_SYSTEM = TAI", f"TIME_SYSTEM = {system}")
    table = read_oem(_variant(tmp_path, OEM, text))
    assert table.epoch.scale == system
    assert np.allclose(table.t_s, [0.0, 60.0, 120.0], rtol=0, atol=1e-6)
    assert (
        abs(
            table.epoch.seconds_until(read_oem(OEM).epoch)
            - {"UTC": -37.0, "TT": 32.184, "TDB": 32.184}[system]
        )
        < 2e-3
    )


def test_oem_eme2000_gets_frame_bias(tmp_path):
    gcrf = read_oem(OEM)
    eme = read_oem(_variant(tmp_path, OEM, OEM.read_text().replace("GCRF", "EME2000")))
    icrf = read_oem(_variant(tmp_path, OEM, OEM.read_text().replace("GCRF", "ICRF"), "icrf.oem"))
    assert np.array_equal(icrf.r_I, gcrf.r_I)
    cos = np.sum(eme.r_I * gcrf.r_I, -1) / np.linalg.norm(gcrf.r_I, axis=-1) ** 2
    angle = np.arccos(np.clip(cos, -1, 1))
    assert np.all((angle > 5 * MAS) & (angle < 30 * MAS))  # the ~23 mas frame bias


def test_oem_bom_and_crlf_are_accepted(tmp_path):
    raw = b"\xef\xbb\xbf" + OEM.read_text().replace("\n", "\r\n").encode()
    table = read_oem(_variant(tmp_path, OEM, raw))
    assert np.array_equal(table.r_I, read_oem(OEM).r_I)


def test_oem_round_trip(tmp_path):
    table = tabulate(ORBIT, np.arange(0.0, 3001.0, 30.0))
    p = write_oem(tmp_path / "orbit.oem", table, object_name="SIM", creation_date="2026-01-01T00:00:00")
    back = read_oem(p)
    assert np.max(np.abs(back.t_s - table.t_s)) < 1e-9
    assert np.max(np.abs(back.r_I - table.r_I)) < 1e-8
    assert np.max(np.abs(back.v_I - table.v_I)) < 1e-11
    assert abs(back.epoch.seconds_until(table.epoch)) < 1e-9
    r, _ = back.position_velocity_I(1234.5)
    assert np.linalg.norm(r - ORBIT.position_velocity_I(1234.5)[0]) < 1e-6


def test_oem_query_outside_names_time_and_span():
    with pytest.raises(
        DataRangeError, match=r"t = 121\.0 s is outside the table of .*sample\.oem.*0\.0 \.\. 1[12]"
    ):
        read_oem(OEM).position_velocity_I(121.0)


# each case: (old text, new text, line of the error, message fragment); lines refer to sample.oem
OEM_MALFORMED = {
    "truncated_line": (
        "7.5605\n2026-03-20T00:01:37.000 6828.2000 -58.0600 453.0000 -0.8300 -0.9650 7.5330",
        "7.5605\n2026-03-20T00:01:37.000 6828.2000 -58.0600 453.0000 -0.8300",
        18,
        "expected 7",
    ),
    "extra_column": (" 7.4510\n", " 7.4510 1.0\n", 19, "expected 7"),
    "non_numeric": ("6828.2000", "6828.2OOO", 18, "decimal number"),
    "units_in_data": ("6828.2000", "6828.2000[km]", 18, "decimal number"),
    "huge_number": ("6828.2000", "1e400", 18, "out of range"),
    "inf": ("6828.2000", "inf", 18, "decimal number"),
    "nan": ("-0.9650", "nan", 18, "decimal number"),
    "implausible": ("6828.2000", "1e20", 18, "out of range"),
    "unknown_keyword": ("OBJECT_ID = 2026-000A", "OBJECT_IDX = 2026-000A", 8, "unknown META keyword"),
    "unknown_header_keyword": ("ORIGINATOR", "ORIGINATOR_X", 4, "unknown header keyword"),
    "missing_mandatory": ("REF_FRAME = GCRF\n", "", 13, "mandatory"),
    "missing_version": ("CCSDS_OEM_VERS = 2.0\n", "", 2, "CCSDS_OEM_VERS"),
    "bad_version": ("CCSDS_OEM_VERS = 2.0", "CCSDS_OEM_VERS = 1.0", 1, "version"),
    "center_not_earth": ("CENTER_NAME = EARTH", "CENTER_NAME = MARS", 9, "geocentric"),
    "unsupported_frame": ("REF_FRAME = GCRF", "REF_FRAME = ITRF", 10, "unsupported reference frame"),
    "unsupported_time_system": ("TIME_SYSTEM = TAI", "TIME_SYSTEM = GPS", 11, "unsupported time system"),
    "outside_start_stop": (
        "STOP_TIME = 2026-079T00:02:37.000",
        "STOP_TIME = 2026-079T00:02:00.000",
        19,
        "outside the segment",
    ),
    "duplicate_epoch": ("2026-03-20T00:01:37.000 6828", "2026-03-20T00:00:37.000 6828", 18, "line 17"),
    "decreasing_epoch": (
        "2026-079T00:02:37.000Z",
        "2026-079T00:00:38.000Z",
        19,
        "earlier than the previous record at line 18",
    ),
    "bad_epoch_format": (
        "2026-03-20T00:01:37.000 6828",
        "2026/03/20T00:01:37.000 6828",
        18,
        "expected an epoch",
    ),
    "invalid_date": ("2026-03-20T00:01:37.000 6828", "2026-02-30T00:01:37.000 6828", 18, "calendar"),
    "bad_leap_second": ("2026-03-20T00:01:37.000 6828", "2026-03-20T00:01:60.500 6828", 18, "epoch"),
    "no_meta_stop": ("META_STOP\n", "", 16, "KEYWORD = value"),
    "unterminated_covariance": ("COVARIANCE_STOP\n", "", 29, "COVARIANCE_STOP"),
    "keyword_in_data": ("COMMENT positions", "FOO = positions", 16, "keyword not allowed"),
}


@pytest.mark.parametrize("case", sorted(OEM_MALFORMED))
def test_oem_malformed_gives_parse_error_with_file_and_line(tmp_path, case):
    old, new, line, fragment = OEM_MALFORMED[case]
    text = OEM.read_text()
    assert old in text
    p = _variant(tmp_path, OEM, text.replace(old, new, 1))
    with pytest.raises(ParseError, match=fragment) as info:
        read_oem(p)
    assert info.value.path == str(p)
    assert info.value.line == line, str(info.value)
    assert str(p) in str(info.value)


def test_oem_not_utf8_and_missing_file(tmp_path):
    p = _variant(tmp_path, OEM, OEM.read_bytes().replace(b"TEST-SAT", b"TEST\xff"))
    with pytest.raises(ParseError, match="UTF-8") as info:
        read_oem(p)
    assert info.value.line == 7
    with pytest.raises(ParseError, match="cannot read"):
        read_oem(tmp_path / "nope.oem")


# ---------------------------------------------------------------- CSV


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
    assert np.array_equal(read_orbit_csv(_variant(tmp_path, CSV, raw)).r_I, read_orbit_csv(CSV).r_I)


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
    old, new, line, fragment = CSV_MALFORMED[case]
    text = CSV.read_text()
    assert old in text
    p = _variant(tmp_path, CSV, text.replace(old, new, 1))
    with pytest.raises(ParseError, match=fragment) as info:
        read_orbit_csv(p)
    assert info.value.path == str(p)
    assert info.value.line == line, str(info.value)


# ---------------------------------------------------------------- fuzzing


def _mutate(data, rng):
    data = bytearray(data)
    for _ in range(int(rng.integers(1, 4))):
        kind = int(rng.integers(0, 7))
        pos = int(rng.integers(0, max(len(data), 1)))
        if kind == 0 and data:
            del data[pos]
        elif kind == 1:
            data.insert(pos, int(rng.integers(0, 256)))
        elif kind == 2 and data:
            data[pos] = int(rng.choice(list(b"0123456789.-+eE ,=\n\r#TZ:")))
        elif kind == 3:
            data = data[:pos]
        else:
            lines = bytes(data).split(b"\n")
            i, j = (int(x) for x in rng.integers(0, len(lines), 2))
            if kind == 4:
                lines.insert(j, lines[i])
            elif kind == 5:
                lines[i], lines[j] = lines[j], lines[i]
            else:
                del lines[i]
            data = bytearray(b"\n".join(lines))
    return bytes(data)


@pytest.mark.parametrize(("reader", "src"), [(read_oem, OEM), (read_orbit_csv, CSV)])
def test_fuzzed_files_give_parse_error_or_a_table(tmp_path, reader, src):
    rng = np.random.default_rng(20260320)
    original = src.read_bytes()
    p = tmp_path / src.name
    outcomes = {"ok": 0, "parse_error": 0}
    for _ in range(300):
        p.write_bytes(_mutate(original, rng))
        try:
            table = reader(p)
        except ParseError as exc:
            error = exc
        else:
            error = None
            assert np.all(np.isfinite(table.r_I))
            assert np.all(np.diff(table.t_s) > 0)
        if error is not None:
            assert error.path == str(p)
        outcomes["ok" if error is None else "parse_error"] += 1
    assert outcomes["parse_error"] > 100
