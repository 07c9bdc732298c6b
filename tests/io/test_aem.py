"""CCSDS AEM writer and strict reader (boresight.io.aem; docs/reliability.md §23-25).

Round trip ours → ours bit-exact (numbers and epochs, a UTC leap second included); ADM v2 and v1
reading (QUATERNION_TYPE, ATTITUDE_DIR, QUATERNION/RATE); each malformed case one ParseError naming
line and field; ccsds-ndm-py as an independent reader of our files (and we of its); seeded fuzzing.
"""

import decimal
import warnings

import ccsds_ndm
import numpy as np
import pytest

from boresight.errors import DataRepairWarning, InputError, ParseError
from boresight.io.aem import (
    AemSegment,
    AttitudeEphemerisMessage,
    aem_frame_code,
    aem_text,
    epoch_plus_seconds,
    read_aem,
    seconds_between,
    write_aem,
)
from tests.io.test_readers_fuzz import mutate


def _unit(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _segment(rng, kind, n=40, t_ref="2026-03-20T00:00:00.000000000", scale="UTC", t0=10.0, dt=0.125, **kw):
    k = np.arange(n)
    t = t0 + k * dt + rng.uniform(0, 1e-6, n)  # awkward floats: repr needs ~15-17 digits
    extra = {}
    if kind == "QUATERNION/ANGVEL":
        extra = {"angvel_deg_s": rng.normal(size=(n, 3)) * 0.015, "angvel_frame": "TELESCOPE_CCD_V"}
    elif kind == "QUATERNION/DERIVATIVE":
        extra = {"q_dot": rng.normal(size=(n, 4)) * 1e-4}
    return AemSegment("GCRF", "TELESCOPE_CCD_V", scale, t_ref, t, _unit(rng, n), kind, **extra, **kw)


def _message(rng):
    segs = (
        _segment(rng, "QUATERNION/ANGVEL", comments=("first pass",), data_comments=("data note",)),
        _segment(rng, "QUATERNION", n=7, t0=1000.0, dt=1.0 / 3.0, center_name="EARTH"),
        _segment(
            rng,
            "QUATERNION/DERIVATIVE",
            n=5,
            scale="TAI",
            t0=-30.0,
            dt=0.1,
            interpolation_method="HERMITE",
            interpolation_degree=3,
        ),
        _segment(rng, "QUATERNION", n=5, scale="TT", t0=86390.0, dt=4.0),  # crosses midnight
    )
    return AttitudeEphemerisMessage("2026-03-20T00:00:00", segs, message_id="BS-0001", comments=("test",))


# ------------------------------------------------------------------------------------------ round trip
def test_round_trip_is_bit_exact(tmp_path, rng):
    msg = _message(rng)
    p = write_aem(tmp_path / "a.aem", msg)
    back = read_aem(p)
    assert back.version == "2.0"
    assert back.message_id == "BS-0001"
    assert back.comments == ("test",)
    assert len(back.segments) == len(msg.segments)
    for a, b in zip(msg.segments, back.segments, strict=True):
        assert b.same_as(a)
        assert np.array_equal(a.t_s, b.t_s)
        assert np.array_equal(a.q, b.q)
    assert aem_text(back) == p.read_text()
    again = write_aem(tmp_path / "b.aem", back)
    assert again.read_bytes() == p.read_bytes()


def test_epochs_exact_across_a_utc_leap_second():
    t_ref = "2016-12-31T23:59:58.5"
    t = np.array([0.0, 1.0, 1.5, 2.25, 2.5, 1e-7 + 4.0])
    eps = [epoch_plus_seconds(t_ref, x, "UTC") for x in t]
    assert eps[2] == "2016-12-31T23:59:60.000000000"  # the leap second is a real second
    assert eps[3] == "2016-12-31T23:59:60.750000000"
    assert eps[4] == "2017-01-01T00:00:00.000000000"
    for e, x in zip(eps, t, strict=True):
        assert float(seconds_between(t_ref, e, "UTC")) == x
    assert seconds_between("2016-12-31T00:00:00", "2017-01-01T00:00:00", "UTC") == 86401
    assert seconds_between("2016-12-31T00:00:00", "2017-01-01T00:00:00", "TAI") == 86400
    with pytest.raises(ValueError, match="leap second"):
        seconds_between("2016-12-30T23:59:60", "2017-01-01T00:00:00", "UTC")


def test_epoch_decimals_follow_repr():
    x = 0.1 * 3  # 0.30000000000000004
    e = epoch_plus_seconds("2026-03-20T00:00:00Z", x, "UTC")
    assert e == "2026-03-20T00:00:00.30000000000000004"
    assert float(seconds_between("2026-03-20T00:00:00", e, "UTC")) == x
    assert decimal.Decimal(repr(x)) == seconds_between("2026-03-20T00:00:00", e, "UTC")


def test_model_refuses_bad_values(rng):
    q = _unit(rng, 3)
    with pytest.raises(InputError, match="increasing"):
        AemSegment("GCRF", "TELESCOPE_CCD_V", "UTC", "2026-03-20T00:00:00", [0.0, 0.0, 1.0], q)
    with pytest.raises(InputError, match="norm"):
        AemSegment("GCRF", "TELESCOPE_CCD_V", "UTC", "2026-03-20T00:00:00", [0.0, 1.0, 2.0], 1.01 * q)
    with pytest.raises(InputError, match="ANGVEL"):
        AemSegment("GCRF", "TELESCOPE_CCD_V", "UTC", "2026-03-20T00:00:00", [0, 1, 2], q, "QUATERNION/ANGVEL")
    with pytest.raises(InputError, match="frame name"):
        AemSegment("gcrf", "TELESCOPE_CCD_V", "UTC", "2026-03-20T00:00:00", [0, 1, 2], q)
    with pytest.raises(InputError, match="STOP_TIME"):
        AemSegment("GCRF", "V", "UTC", "2026-03-20T00:00:00", [0, 1, 2], q, stop_time="2026-03-20T00:00:01")
    assert aem_frame_code("TELESCOPE_CCD_V") == "V"
    assert aem_frame_code("GCRF") == "I"
    assert aem_frame_code("EME2000") == "EME2000"  # a standard frame, kept by name
    assert aem_frame_code("INSTRUMENT_1") == "V"
    assert aem_frame_code("NOT_A_FRAME") is None


# ------------------------------------------------------------------------------------------ v2 and v1
V2 = """CCSDS_AEM_VERS = 2.0
COMMENT a hand-written ADM v2 file
CLASSIFICATION = none
CREATION_DATE = 2025-001T12:00:00
ORIGINATOR = TEST
MESSAGE_ID = M-17

META_START
COMMENT quaternion and angular velocity
OBJECT_NAME = SAT
OBJECT_ID = 2025-001A
CENTER_NAME = EARTH
REF_FRAME_A = EME2000
REF_FRAME_B = SC_BODY_1
TIME_SYSTEM = TAI
START_TIME = 2025-01-01T00:00:00
USEABLE_START_TIME = 2025-01-01T00:00:01
USEABLE_STOP_TIME = 2025-01-01T00:00:02
STOP_TIME = 2025-01-01T00:00:03
ATTITUDE_TYPE = QUATERNION/ANGVEL
ANGVEL_FRAME = SC_BODY_1
INTERPOLATION_METHOD = LAGRANGE
INTERPOLATION_DEGREE = 5
META_STOP

DATA_START
2025-01-01T00:00:00.0  0.0 0.0 0.6 0.8   0.1 0.2 0.3
2025-01-01T00:00:01.5  0.0 0.6 0.0 0.8   -0.1 0.0 1e-3
2025-001T00:00:03      0.6 0.0 0.0 0.8   0.0 0.0 0.0
DATA_STOP
"""


def _write(tmp_path, text, name="x.aem"):
    p = tmp_path / name
    p.write_bytes(text.encode())
    return p


def test_read_v2(tmp_path):
    m = read_aem(_write(tmp_path, V2))
    assert m.version == "2.0"
    assert m.classification == "none"
    assert m.originator == "TEST"
    (s,) = m.segments
    assert (s.ref_frame_a, s.ref_frame_b, s.time_system) == ("EME2000", "SC_BODY_1", "TAI")
    assert s.t_ref == "2025-01-01T00:00:00"  # no boresight comment: counts from START_TIME
    assert s.t_s.tolist() == [0.0, 1.5, 3.0]
    assert s.q.tolist()[0] == [0.8, 0.0, 0.0, 0.6]  # Q1 Q2 Q3 QC -> scalar first
    assert s.angvel_deg_s.tolist()[1] == [-0.1, 0.0, 1e-3]
    assert s.angvel_frame == "SC_BODY_1"
    assert (s.interpolation_method, s.interpolation_degree) == ("LAGRANGE", 5)
    assert s.comments == ("quaternion and angular velocity",)
    np.testing.assert_allclose(s.omega_rad_s[0], np.deg2rad([0.1, 0.2, 0.3]), rtol=0, atol=1e-18)


V1 = """CCSDS_AEM_VERS = 1.0
CREATION_DATE = 2002-11-04T17:22:31
ORIGINATOR = TEST

META_START
OBJECT_NAME = SAT
OBJECT_ID = 1996-062A
CENTER_NAME = MARS BARYCENTER
REF_FRAME_A = EME2000
REF_FRAME_B = SC_BODY_1
ATTITUDE_DIR = {dir}
TIME_SYSTEM = UTC
START_TIME = 1996-11-28T21:29:07.2555
STOP_TIME = 1996-11-28T21:29:09.2555
ATTITUDE_TYPE = {type}
QUATERNION_TYPE = {qtype}
{extra}META_STOP

DATA_START
{lines}DATA_STOP
"""
Q_ROWS = [(0.8, 0.0, 0.0, 0.6), (0.8, 0.0, 0.6, 0.0)]  # scalar first
RATES = [(0.1, 0.2, 0.3), (0.0, -0.5, 0.25)]


def _v1(direction="A2B", qtype="LAST", att="QUATERNION", extra=""):
    rows = []
    for k, q in enumerate(Q_ROWS):
        vals = list(q) if qtype == "FIRST" else [q[1], q[2], q[3], q[0]]
        if att == "QUATERNION/RATE":
            vals += list(RATES[k])
        if att == "QUATERNION/DERIVATIVE":
            vals += [0.001 * (k + 1)] * 4
        rows.append(f"1996-11-28T21:29:0{7 + 2 * k}.2555 " + " ".join(map(repr, vals)) + "\n")
    return V1.format(dir=direction, type=att, qtype=qtype, extra=extra, lines="".join(rows))


@pytest.mark.parametrize("qtype", ["FIRST", "LAST"])
def test_read_v1_quaternion_type(tmp_path, qtype):
    m = read_aem(_write(tmp_path, _v1(qtype=qtype)))
    (s,) = m.segments
    assert m.version == "1.0"
    assert s.q.tolist() == [list(q) for q in Q_ROWS]
    assert s.t_s.tolist() == [0.0, 2.0]
    assert s.center_name == "MARS BARYCENTER"
    assert (s.ref_frame_a, s.ref_frame_b, s.attitude_type) == ("EME2000", "SC_BODY_1", "QUATERNION")


def test_read_v1_b2a_swaps_frames(tmp_path):
    (s,) = read_aem(_write(tmp_path, _v1(direction="B2A"))).segments
    assert (s.ref_frame_a, s.ref_frame_b) == ("SC_BODY_1", "EME2000")  # q is then q_{EME2000, SC_BODY_1}
    assert s.q.tolist() == [list(q) for q in Q_ROWS]


@pytest.mark.parametrize(("frame", "name"), [("REF_FRAME_A", "EME2000"), ("REF_FRAME_B", "SC_BODY_1")])
def test_read_v1_rate_as_angular_velocity(tmp_path, frame, name):
    text = _v1(att="QUATERNION/RATE", qtype="FIRST", extra=f"RATE_FRAME = {frame}\n")
    (s,) = read_aem(_write(tmp_path, text)).segments
    assert s.attitude_type == "QUATERNION/ANGVEL"
    assert s.angvel_frame == name
    assert s.angvel_deg_s.tolist() == [list(r) for r in RATES]


def test_read_v1_derivative_order_follows_quaternion_type(tmp_path):
    (s,) = read_aem(_write(tmp_path, _v1(att="QUATERNION/DERIVATIVE", qtype="FIRST"))).segments
    assert s.q_dot.tolist()[1] == [0.002] * 4
    written = read_aem(write_aem(tmp_path / "v2.aem", AttitudeEphemerisMessage("2002-11-04T17:22:31", (s,))))
    assert written.version == "2.0"
    assert written.segments[0].same_as(s)


def test_v1_written_back_as_v2_is_exact(tmp_path):
    (s,) = read_aem(_write(tmp_path, _v1(att="QUATERNION/RATE", extra="RATE_FRAME = REF_FRAME_B\n"))).segments
    back = read_aem(write_aem(tmp_path / "o.aem", AttitudeEphemerisMessage("2002-11-04T17:22:31", (s,))))
    assert back.segments[0].same_as(s)


def test_renormalisation_warns(tmp_path):
    text = V2.replace("0.0 0.0 0.6 0.8", "0.0 0.0 0.6 0.80001")
    with pytest.warns(DataRepairWarning, match="renormalised"):
        (s,) = read_aem(_write(tmp_path, text)).segments
    assert abs(np.linalg.norm(s.q[0]) - 1.0) < 1e-15


def test_crlf_and_bom_accepted(tmp_path):
    p = tmp_path / "c.aem"
    p.write_bytes(b"\xef\xbb\xbf" + V2.replace("\n", "\r\n").encode())
    assert read_aem(p).segments[0].t_s.tolist() == [0.0, 1.5, 3.0]


# ------------------------------------------------------------------------------------------ malformed
def _line_of(text, needle):
    return next(k for k, ln in enumerate(text.split("\n"), start=1) if needle in ln)


# (name, base text, old, new, line needle in the mutated text (None: the field), field)
# fmt: off
MALFORMED = [
    ("version", V2, "AEM_VERS = 2.0", "AEM_VERS = 3.0", None, "CCSDS_AEM_VERS"),
    ("first keyword", V2, "CCSDS_AEM_VERS", "CCSDS_OEM_VERS", None, "CCSDS_OEM_VERS"),
    ("v1 key in v2", V2, "TIME_SYSTEM = TAI", "TIME_SYSTEM = TAI\nATTITUDE_DIR = A2B", None, "ATTITUDE_DIR"),
    ("v2 key in v1", _v1(), "ORIGINATOR = TEST", "ORIGINATOR = TEST\nMESSAGE_ID = X", None, "MESSAGE_ID"),
    ("unknown keyword", V2, "CENTER_NAME = EARTH", "CENTRE_NAME = EARTH", None, "CENTRE_NAME"),
    ("repeated keyword", V2, "OBJECT_ID = 2025-001A", "OBJECT_ID = 2025-001A\nOBJECT_ID = B", "OBJECT_ID = B",
     "OBJECT_ID"),
    ("missing mandatory", V2, "OBJECT_ID = 2025-001A\n", "", "META_STOP", "OBJECT_ID"),
    ("missing creation date", V2, "CREATION_DATE = 2025-001T12:00:00\n", "", "META_START", "CREATION_DATE"),
    ("bad creation date", V2, "2025-001T12:00:00", "2025-13-01T12:00:00", None, "CREATION_DATE"),
    ("time system", V2, "TIME_SYSTEM = TAI", "TIME_SYSTEM = GMST", None, "TIME_SYSTEM"),
    ("euler type", V2, "TYPE = QUATERNION/ANGVEL", "TYPE = EULER_ANGLE", None, "ATTITUDE_TYPE"),
    ("v1 type in v2", V2, "TYPE = QUATERNION/ANGVEL", "TYPE = QUATERNION/RATE", None, "ATTITUDE_TYPE"),
    ("angvel frame missing", V2, "ANGVEL_FRAME = SC_BODY_1\n", "", "META_STOP", "ANGVEL_FRAME"),
    ("interpolation pair", V2, "INTERPOLATION_METHOD = LAGRANGE\n", "", "META_STOP", "INTERPOLATION_METHOD"),
    ("interpolation degree", V2, "DEGREE = 5", "DEGREE = five", None, "INTERPOLATION_DEGREE"),
    ("same frames", V2, "REF_FRAME_B = SC_BODY_1", "REF_FRAME_B = EME2000", None, "REF_FRAME_B"),
    ("frame name", V2, "REF_FRAME_A = EME2000", "REF_FRAME_A = EME 2000", None, "REF_FRAME_A"),
    ("start time", V2, "START_TIME = 2025-01-01T00", "START_TIME = 2025-01-01T25", None, "START_TIME"),
    ("data before start", V2, "START_TIME = 2025-01-01T00:00:00", "START_TIME = 2025-01-01T00:00:00.5",
     None, "START_TIME"),
    ("useable outside", V2, "STOP_TIME = 2025-01-01T00:00:02", "STOP_TIME = 2025-01-01T00:00:09",
     "START_TIME", "START_TIME"),
    ("comment after keyword", V2, "CENTER_NAME = EARTH", "CENTER_NAME = EARTH\nCOMMENT late",
     "COMMENT late", "COMMENT"),
    ("boresight comment", V2, "COMMENT quaternion and angular velocity",
     "COMMENT boresight: t_ref = 2025-01-01", "boresight:", "COMMENT"),
    ("meta not closed", V2, "META_STOP\n", "", "DATA_START", "DATA_START"),
    ("data not closed", V2, "DATA_STOP\n", "", "2025-001T00:00:03", "DATA_STOP"),
    ("no data lines", V2, V2[V2.index("2025-01-01T00:00:00.0  0.0"):V2.index("DATA_STOP")], "", "DATA_STOP",
     "DATA_STOP"),
    ("keyword in data", V2, "2025-001T00:00:03 ", "OBJECT_NAME = X\n2025-001T00:00:03 ", "OBJECT_NAME = X",
     "OBJECT_NAME"),
    ("column count", V2, "0.1 0.2 0.3\n", "0.1 0.2\n", "0.1 0.2", "data line"),
    ("non-numeric", V2, "0.1 0.2 0.3\n", "0.1 x 0.3\n", "0.1 x", "ANGVEL_Y"),
    ("nan", V2, "-0.1 0.0 1e-3", "-0.1 nan 1e-3", "nan", "ANGVEL_Y"),
    ("huge", V2, "-0.1 0.0 1e-3", "-0.1 0.0 1e999", "1e999", "ANGVEL_Z"),
    ("quaternion norm", V2, "0.0 0.6 0.0 0.8", "0.0 0.6 0.0 0.9", "0.0 0.6 0.0 0.9", "QC"),
    ("quaternion component", V2, "0.0 0.6 0.0 0.8", "0.0 1.6 0.0 0.8", "0.0 1.6", "Q2"),
    ("bad epoch", V2, "2025-01-01T00:00:01.5", "2025-01-01T00:00:61.5", "00:00:61.5", "epoch"),
    ("epoch order", V2, "2025-01-01T00:00:01.5", "2025-01-01T00:00:00.0", "-0.1 0.0 1e-3", "epoch"),
    ("after stop", V2, "2025-001T00:00:03 ", "2025-001T00:00:04 ", "START_TIME", "START_TIME"),
    ("v1 quaternion type", _v1(), "QUATERNION_TYPE = LAST", "QUATERNION_TYPE = MID", None, "QUATERNION_TYPE"),
    ("v1 quaternion type missing", _v1(), "QUATERNION_TYPE = LAST\n", "", "META_STOP", "QUATERNION_TYPE"),
    ("v1 direction", _v1(), "ATTITUDE_DIR = A2B", "ATTITUDE_DIR = AB", None, "ATTITUDE_DIR"),
    ("v1 rate frame missing", _v1(att="QUATERNION/RATE"), "A2B", "A2B", "META_STOP", "RATE_FRAME"),
    ("v1 rate with euler seq",
     _v1(att="QUATERNION/RATE", extra="RATE_FRAME = REF_FRAME_A\nEULER_ROT_SEQ = 321\n"),
     "A2B", "A2B", None, "EULER_ROT_SEQ"),
    ("v1 rate with B2A", _v1(att="QUATERNION/RATE", extra="RATE_FRAME = REF_FRAME_B\n"), "A2B", "B2A", None,
     "ATTITUDE_DIR"),
    ("control character", V2, "OBJECT_NAME = SAT", "OBJECT_NAME = S\x01T", "OBJECT_NAME", None),
    ("not utf-8", V2, "OBJECT_NAME = SAT", "OBJECT_NAME = S\udcffT", "OBJECT_NAME", None),
    ("garbage line", V2, "META_START\n", "META_START\nthis is not kvn\n", "this is not kvn", None),
    ("empty value", V2, "OBJECT_NAME = SAT", "OBJECT_NAME =", None, "OBJECT_NAME"),
]
# fmt: on


@pytest.mark.parametrize(
    ("name", "base", "old", "new", "needle", "field"), MALFORMED, ids=[m[0] for m in MALFORMED]
)
def test_malformed_is_one_parse_error_naming_line_and_field(tmp_path, name, base, old, new, needle, field):
    assert old in base, name
    text = base.replace(old, new, 1)
    p = tmp_path / "m.aem"
    p.write_bytes(text.encode("utf-8", "surrogateescape"))
    with pytest.raises(ParseError) as ei:
        read_aem(p)
    exc = ei.value
    assert exc.path == str(p)
    assert exc.line == _line_of(text, needle or field), str(exc)
    if field is not None:
        assert exc.field == field, str(exc)


def test_empty_and_missing_files(tmp_path):
    with pytest.raises(ParseError, match="empty file"):
        read_aem(_write(tmp_path, "\n\n"))
    with pytest.raises(ParseError, match="cannot read"):
        read_aem(tmp_path / "absent.aem")
    with pytest.raises(ParseError, match="META_START") as ei:
        read_aem(
            _write(tmp_path, "CCSDS_AEM_VERS = 2.0\nCREATION_DATE = 2025-01-01T00:00:00\nORIGINATOR = X\n")
        )
    assert ei.value.field == "META_START"


# ----------------------------------------------------------------------------------------- ccsds-ndm
def test_ccsds_ndm_reads_our_files_with_the_same_values(tmp_path, rng):
    msg = _message(rng)
    p = write_aem(tmp_path / "ours.aem", msg)
    theirs = ccsds_ndm.Aem.from_file(str(p))
    theirs.validate()
    assert theirs.version == "2.0"
    assert theirs.header.originator == "boresight"
    assert theirs.header.message_id == "BS-0001"
    assert len(theirs.segments) == len(msg.segments)
    for ours, seg in zip(msg.segments, theirs.segments, strict=True):
        md = seg.metadata
        assert (md.ref_frame_a, md.ref_frame_b, md.time_system) == (
            ours.ref_frame_a,
            ours.ref_frame_b,
            ours.time_system,
        )
        assert (md.start_time, md.stop_time, md.attitude_type) == (
            ours.start_time,
            ours.stop_time,
            ours.attitude_type,
        )
        assert md.angvel_frame == ours.angvel_frame
        assert list(seg.data.attitude_states_epochs) == list(ours.epochs())
        vals = seg.data.attitude_states_numpy
        assert np.array_equal(vals[:, :3], ours.q[:, 1:])
        assert np.array_equal(vals[:, 3], ours.q[:, 0])
        if ours.angvel_deg_s is not None:
            assert np.array_equal(vals[:, 4:7], ours.angvel_deg_s)
        if ours.q_dot is not None:
            assert np.array_equal(vals[:, 4:7], ours.q_dot[:, 1:])
            assert np.array_equal(vals[:, 7], ours.q_dot[:, 0])
    # ccsds-ndm-py 0.0.9 parses ADM v2 only: its KVN parser stops at v1's ATTITUDE_DIR, so the v1
    # reading above is checked against hand-made expectations, not against this oracle.


def test_we_read_what_ccsds_ndm_writes(tmp_path, rng):
    msg = _message(rng)
    text = ccsds_ndm.Aem.from_file(str(write_aem(tmp_path / "ours.aem", msg))).to_str("kvn")
    back = read_aem(_write(tmp_path, text, "theirs.aem"))
    for ours, seg in zip(msg.segments, back.segments, strict=True):
        assert np.array_equal(seg.q, ours.q)
        assert np.array_equal(seg.t_s, ours.t_s)  # its epoch strings are ours, read back exactly
        if ours.angvel_deg_s is not None:
            assert np.array_equal(seg.angvel_deg_s, ours.angvel_deg_s)


# ---------------------------------------------------------------------------------------------- fuzz
@pytest.mark.parametrize("base_name", ["ours", "v2", "v1"])
def test_fuzz_only_parse_error_or_success(tmp_path, base_name):
    rng = np.random.default_rng({"ours": 701, "v2": 702, "v1": 703}[base_name])
    if base_name == "ours":
        base = aem_text(_message(np.random.default_rng(5))).encode()
    elif base_name == "v2":
        base = V2.encode()
    else:
        base = _v1(att="QUATERNION/RATE", extra="RATE_FRAME = REF_FRAME_A\n").encode()
    p = tmp_path / "f.aem"
    outcomes = {"ok": 0, "parse_error": 0}
    for _ in range(250):
        p.write_bytes(mutate(base, rng))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DataRepairWarning)
            try:
                m = read_aem(p)
            except ParseError as exc:
                assert exc.path == str(p)  # noqa: PT017 (a loop of cases)
                outcomes["parse_error"] += 1
                continue
        outcomes["ok"] += 1
        assert isinstance(m, AttitudeEphemerisMessage)
        for s in m.segments:
            assert np.all(np.diff(s.t_s) > 0)
            assert np.all(np.abs(np.linalg.norm(s.q, axis=1) - 1) <= 1e-6)
    assert outcomes["parse_error"] > 50, outcomes
    assert outcomes["ok"] > 5, outcomes
