"""CCSDS OEM reader/writer: values, frames, time systems, malformed input, reproducible output, fuzzing."""

import numpy as np
import pytest

from boresight.constants import MAS
from boresight.errors import DataRangeError, InputError, ParseError
from boresight.frames.ephemeris_table import tabulate
from boresight.frames.oem import read_oem, write_oem
from boresight.frames.orbit import KeplerOrbit
from boresight.frames.time import Epoch
from tests.frames.ephemeris_files import OEM, check_fuzzed, check_malformed, variant

ORBIT = KeplerOrbit.circular(Epoch.from_iso("2026-03-20T00:00:00Z"), 475e3)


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
    table = read_oem(variant(tmp_path, OEM, text))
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
    eme = read_oem(variant(tmp_path, OEM, OEM.read_text().replace("GCRF", "EME2000")))
    icrf = read_oem(variant(tmp_path, OEM, OEM.read_text().replace("GCRF", "ICRF"), "icrf.oem"))
    assert np.array_equal(icrf.r_I, gcrf.r_I)
    cos = np.sum(eme.r_I * gcrf.r_I, -1) / np.linalg.norm(gcrf.r_I, axis=-1) ** 2
    angle = np.arccos(np.clip(cos, -1, 1))
    assert np.all((angle > 5 * MAS) & (angle < 30 * MAS))  # the ~23 mas frame bias


def test_oem_bom_and_crlf_are_accepted(tmp_path):
    raw = b"\xef\xbb\xbf" + OEM.read_text().replace("\n", "\r\n").encode()
    table = read_oem(variant(tmp_path, OEM, raw))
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
    check_malformed(read_oem, OEM, tmp_path, OEM_MALFORMED[case])


def test_oem_not_utf8_and_missing_file(tmp_path):
    p = variant(tmp_path, OEM, OEM.read_bytes().replace(b"TEST-SAT", b"TEST\xff"))
    with pytest.raises(ParseError, match="UTF-8") as info:
        read_oem(p)
    assert info.value.line == 7
    with pytest.raises(ParseError, match="cannot read"):
        read_oem(tmp_path / "nope.oem")


def test_oem_writer_is_byte_reproducible_and_stamps_the_given_creation_date(tmp_path):
    table = tabulate(ORBIT, np.arange(0.0, 301.0, 60.0))
    a = write_oem(tmp_path / "a.oem", table, creation_date="2026-03-20T12:00:00Z")
    b = write_oem(tmp_path / "b.oem", table, creation_date="2026-03-20T12:00:00Z")
    assert a.read_bytes() == b.read_bytes()
    assert "CREATION_DATE = 2026-03-20T12:00:00Z\n" in a.read_text()
    assert read_oem(a).metadata["header"]["CREATION_DATE"] == "2026-03-20T12:00:00Z"


def test_oem_writer_requires_an_iso_creation_date(tmp_path):
    table = tabulate(ORBIT, np.arange(0.0, 301.0, 60.0))
    with pytest.raises(TypeError, match="creation_date"):
        write_oem(tmp_path / "x.oem", table)
    for bad in ("yesterday", "2026-13-01T00:00:00", None):
        with pytest.raises(InputError, match="creation_date must be an ISO-8601 UTC string"):
            write_oem(tmp_path / "x.oem", table, creation_date=bad)
    assert not (tmp_path / "x.oem").exists()


def test_fuzzed_oem_gives_parse_error_or_a_table(tmp_path):
    check_fuzzed(read_oem, OEM, tmp_path)
