"""Epoch and time-scale conversions: leap seconds, round trips, ISO text, published TT − UTC values."""

import numpy as np
import pytest

from boresight.errors import InputError
from boresight.frames.time import SCALES, Epoch

NS = 1e-9  # s
# the two-part JD resolves ~1e-11 day in jd2 ~ 1 µs; round trips through several ERFA steps stay < 1 µs
ROUND_TRIP_S = 1e-6


def _diff_s(a, b):
    assert a.scale == b.scale
    return ((a.jd1 - b.jd1) + (a.jd2 - b.jd2)) * 86400.0


@pytest.mark.parametrize(
    ("iso", "tt_minus_utc_s"),
    [
        ("1999-01-01T00:00:00Z", 64.184),  # IERS Bulletin C 16: TAI − UTC = 32 s from 1999-01-01
        ("2012-07-01T00:00:00Z", 67.184),  # Bulletin C 43: 35 s from 2012-07-01
        ("2015-07-01T00:00:00Z", 68.184),  # Bulletin C 49: 36 s from 2015-07-01
        ("2017-01-01T00:00:00Z", 69.184),  # Bulletin C 52: 37 s from 2017-01-01
        ("2016-12-31T23:59:59Z", 68.184),
    ],
)
def test_tt_minus_utc_iers_bulletin_c(iso, tt_minus_utc_s):
    utc = Epoch.from_iso(iso)
    tt = utc.to("TT")
    # same calendar reading in both scales, read as uniform days: the difference is TT − UTC
    utc_as_tt = Epoch.from_iso(iso.rstrip("Z"), scale="TT")
    assert _diff_s(tt, utc_as_tt) == pytest.approx(tt_minus_utc_s, abs=1e-6)
    assert utc.seconds_until(tt) == pytest.approx(0.0, abs=NS)


@pytest.mark.parametrize(
    "iso",
    [
        "2015-06-30T12:34:56.789Z",
        "2015-06-30T23:59:60.25Z",
        "2016-12-31T23:59:60.5Z",
        "2017-01-01T00:00:00.5Z",
    ],
)
def test_round_trip_through_all_scales(iso):
    utc = Epoch.from_iso(iso)
    chain = utc.to("TAI").to("TT").to("TDB").to("TT").to("UTC")
    assert abs(_diff_s(chain, utc)) < ROUND_TRIP_S
    # Inside a leap second UT1 − UTC is, physically, its negative value of the day before the leap
    # (a positive leap is inserted as it nears −0.5 s and lifts it by 1 s). A constant non-negative
    # dut1 across the leap would make UT1 jump back and repeat a second: not invertible there.
    # Likewise in the first second after the leap it is its non-negative value of the new day.
    if ":60" in iso:
        dut1s = (-0.6, -0.1)
    elif iso.startswith("2017-01-01T00:00:00"):
        dut1s = (0.0, 0.4, 0.6)
    else:
        dut1s = (-0.6, 0.0, 0.4)
    for dut1 in dut1s:
        back = utc.to("UT1", dut1_s=dut1).to("UTC", dut1_s=dut1)
        assert abs(_diff_s(back, utc)) < ROUND_TRIP_S
        via_tt = utc.to("UT1", dut1_s=dut1).to("TT", dut1_s=dut1).to("UT1", dut1_s=dut1)
        assert abs(_diff_s(via_tt, utc.to("UT1", dut1_s=dut1))) < ROUND_TRIP_S


def test_ut1_minus_utc_is_dut1():
    utc = Epoch.from_iso("2016-06-01T06:00:00Z")
    ut1 = utc.to("UT1", dut1_s=-0.25)
    as_uniform = Epoch(utc.jd1, utc.jd2, "UT1")
    assert _diff_s(ut1, as_uniform) == pytest.approx(-0.25, abs=ROUND_TRIP_S)


def test_ut1_continuous_across_leap_with_physical_dut1():
    # 2016-12-31: UT1 − UTC = −0.41 s before the leap, +0.59 s after (IERS Bulletin A)
    e = Epoch.from_iso("2016-12-31T23:59:58Z")
    t_s = np.arange(6) * 0.5
    dut1 = np.where(t_s < 3.0, -0.41, 0.59)  # the new value holds from 2017-01-01T00:00:00 (t = 3 s)
    ut1 = [e.jd(t, "UT1", dut1_s=d) for t, d in zip(t_s, dut1, strict=True)]
    ut1_s = np.array([(j1 - ut1[0][0]) + (j2 - ut1[0][1]) for j1, j2 in ut1]) * 86400.0
    np.testing.assert_allclose(np.diff(ut1_s), 0.5, atol=1e-6)


def test_tdb_minus_tt_is_periodic_and_small():
    tt = Epoch.from_iso("2016-01-01T00:00:00", scale="TT")
    t_s = np.linspace(0.0, 365.25 * 86400, 50)
    tdb1, tdb2 = tt.jd(t_s, "TDB")
    tt1, tt2 = tt.jd(t_s, "TT")
    d = ((tdb1 - tt1) + (tdb2 - tt2)) * 86400.0
    assert np.max(np.abs(d)) < 1.7e-3  # the 1.657 ms annual term dominates
    assert np.ptp(d) > 3e-3


def test_elapsed_seconds_across_two_leap_seconds():
    start = Epoch.from_iso("2015-06-30T23:59:58Z")
    end = Epoch.from_iso("2017-01-01T00:00:02Z")
    n_days = 550  # 2015-07-01 .. 2016-12-31 inclusive
    expected = 2 + 1 + n_days * 86400 + 1 + 2  # 23:59:58 -> 23:59:60 -> ... with both leap seconds
    assert start.seconds_until(end) == pytest.approx(expected, abs=1e-5)
    assert end - start == pytest.approx(expected, abs=1e-5)
    assert (start + expected).iso(3) == "2017-01-01T00:00:02.000Z"


def test_offsets_cross_a_leap_second():
    e = Epoch.from_iso("2016-12-31T23:59:58.5Z")
    t_s = np.arange(5) * 1.0  # t0 + k dt
    texts = [Epoch(*map(float, (j1, j2)), "UTC").iso(1) for j1, j2 in zip(*e.jd(t_s, "UTC"), strict=True)]
    assert texts == [
        "2016-12-31T23:59:58.5Z",
        "2016-12-31T23:59:59.5Z",
        "2016-12-31T23:59:60.5Z",
        "2017-01-01T00:00:00.5Z",
        "2017-01-01T00:00:01.5Z",
    ]
    # TT steps uniformly by 1 s
    tt1, tt2 = e.jd(t_s, "TT")
    np.testing.assert_allclose(np.diff((tt1 - tt1[0]) + (tt2 - tt2[0])) * 86400.0, 1.0, atol=1e-6)


def test_epoch_minus_seconds():
    e = Epoch.from_iso("2017-01-01T00:00:00.5Z")
    assert (e - 2.0).iso(1) == "2016-12-31T23:59:59.5Z"
    assert (e - 1.0).iso(1) == "2016-12-31T23:59:60.5Z"


@pytest.mark.parametrize(
    ("text", "scale", "expected"),
    [
        ("2016-12-31T23:59:60Z", "UTC", "2016-12-31T23:59:60.000Z"),
        ("2015-06-30 23:59:60.999", "UTC", "2015-06-30T23:59:60.999Z"),
        ("2020-02-29T12:00Z", "UTC", "2020-02-29T12:00:00.000Z"),
        ("2020-02-29", "TT", "2020-02-29T00:00:00.000"),
        ("2020-02-29T23:59:59.9996", "TAI", "2020-03-01T00:00:00.000"),
        ("2021-07-04T01:02:03.25", "tdb", "2021-07-04T01:02:03.250"),
    ],
)
def test_iso_parse_and_format(text, scale, expected):
    e = Epoch.from_iso(text, scale=scale)
    assert e.iso(3) == expected
    again = Epoch.from_iso(e.iso(9), scale=e.scale)
    assert abs(_diff_s(again, e)) < ROUND_TRIP_S


def test_iso_precision_zero_and_repr():
    e = Epoch.from_iso("2016-12-31T23:59:60.4Z")
    assert e.iso(0) == "2016-12-31T23:59:60Z"
    assert "2016-12-31T23:59:60.4" in repr(e)


@pytest.mark.parametrize(
    ("text", "scale", "match"),
    [
        ("2016-13-01T00:00:00Z", "UTC", "invalid date-time"),
        ("2016-02-30", "UTC", "invalid date-time"),
        ("2016-12-31T24:00:00Z", "UTC", "hour must be"),
        ("2016-12-31T23:60:00Z", "UTC", "minute"),
        ("2016-12-30T23:59:60Z", "UTC", "has no leap second"),
        ("2016-12-31T12:00:60Z", "UTC", "23:59:60"),
        ("2016-12-31T23:59:61Z", "UTC", "23:59:60"),
        ("2016-12-31T23:59:60", "TT", "only in UTC"),
        ("2016-12-31T23:59:00Z", "TT", "ends in 'Z'"),
        ("2016-12-31T23:59:00+01:00", "UTC", "malformed"),
        ("31/12/2016", "UTC", "malformed"),
        ("", "UTC", "malformed"),
        ("2016-12-31T23:59:00Z", "GPS", "unknown time scale 'GPS'"),
    ],
)
def test_malformed_text_and_unknown_scale(text, scale, match):
    with pytest.raises(InputError, match=match):
        Epoch.from_iso(text, scale=scale)


def test_bad_arguments():
    e = Epoch.from_iso("2020-01-01T00:00:00Z")
    with pytest.raises(InputError, match="unknown time scale 'GMT'"):
        e.to("GMT")
    with pytest.raises(InputError, match="unknown time scale"):
        Epoch(2451545.0, 0.0, "TCB")
    with pytest.raises(InputError, match="finite"):
        Epoch(np.nan, 0.0)
    with pytest.raises(InputError, match="finite"):
        e.jd([0.0, np.inf])
    with pytest.raises(InputError, match="precision"):
        e.iso(12)
    with pytest.raises(InputError, match="expects an Epoch"):
        e.seconds_until(3.0)
    assert set(SCALES) == {"UTC", "TAI", "TT", "TDB", "UT1"}


def test_jd_shape_and_resolution():
    e = Epoch.from_iso("2020-01-01T00:00:00Z")
    t_s = np.arange(6.0).reshape(2, 3) * 1e-6  # µs steps
    jd1, jd2 = e.jd(t_s, "TT")
    assert jd1.shape == jd2.shape == (2, 3)
    steps = np.diff(((jd1 - jd1[0, 0]) + (jd2 - jd2[0, 0])).ravel()) * 86400.0
    np.testing.assert_allclose(steps, 1e-6, atol=2e-9)
