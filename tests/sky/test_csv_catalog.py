"""User CSV catalogs: round trip, parse errors naming file, line and field, BOM/CRLF, FK5, fuzzing."""

import contextlib
import pathlib

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from boresight.constants import ARCSEC, DEG
from boresight.errors import ParseError
from boresight.sky import Catalog
from boresight.sky.csv_catalog import load_csv, write_csv


def _small_catalog():
    return Catalog(
        u_I=np.array([[1.0, 0, 0], [0, 0.6, 0.8], [0.0, 0.0, -1.0]]),
        mag=[1.5, 7.25, 9.0],
        pm_ra_cosdec_mas_yr=[12.5, np.nan, -3.0],
        pm_dec_mas_yr=[-4.0, np.nan, 2.0],
        parallax_mas=[10.0, np.nan, 0.5],
        ids=[5, 17, 99],
        epoch_jyear=2016.0,
        mag_band="V",
        name="three stars",
        rv_km_s=[1.0, 0.0, -2.5],
    )


def test_csv_round_trip(tmp_path):
    cat = _small_catalog()
    back = load_csv(write_csv(tmp_path / "c.csv", cat))
    assert back.epoch_jyear == 2016.0
    assert back.mag_band == "V"
    assert back.name == "three stars"
    np.testing.assert_array_equal(back.ids, cat.ids)
    assert back.ids.dtype.kind == "i"
    np.testing.assert_allclose(back.u_I, cat.u_I, atol=1e-15)
    for col in ("mag", "pm_ra_cosdec_mas_yr", "pm_dec_mas_yr", "parallax_mas", "rv_km_s"):
        np.testing.assert_array_equal(getattr(back, col), getattr(cat, col))
    assert back.n_pm_unknown == 1
    assert back.pm_reason


HEADER = "# boresight-catalog: 1\n# frame: ICRS\n# epoch_jyear: 2016.0\n"
COLS = "id,ra_deg,dec_deg,mag,pm_ra_cosdec_mas_yr,pm_dec_mas_yr\n"


@pytest.mark.parametrize(
    ("text", "line", "field"),
    [
        (HEADER + COLS + "1,10,20,5,1,2\n2,10,20,5\n", 6, None),  # wrong field count
        (HEADER + COLS + "1,abc,20,5,1,2\n", 5, "ra_deg"),  # non-numeric
        (HEADER + COLS + "1,10,20,1e400,1,2\n", 5, "mag"),  # overflow to inf
        (HEADER + COLS + "1,10,20,nan,1,2\n", 5, "mag"),
        (HEADER + COLS + "1,360,20,5,1,2\n", 5, "ra_deg"),  # out of range
        (HEADER + COLS + "1,10,-90.5,5,1,2\n", 5, "dec_deg"),
        (HEADER + COLS + "1,10,20,5,,2\n", 5, None),  # one pm component only
        (HEADER + COLS + "1,10,20,5,1,2\n1,11,21,6,1,2\n", 5, "id"),  # duplicate id
        (HEADER + "id,ra,dec_deg,mag\n", 4, "ra"),  # unit missing from column name
        (HEADER + "id,ra_deg,mag\n", 4, "dec_deg"),
        ("# boresight-catalog: 1\n# epoch_jyear: 2016\n" + COLS, 1, None),  # no frame
        (HEADER.replace("ICRS", "galactic") + COLS, 2, "frame"),
        (HEADER.replace("ICRS", "FK5") + COLS, 3, "epoch_jyear"),  # FK5 needs J2000
        (HEADER + "# colour: red\n" + COLS, 4, None),  # unknown header key
        (HEADER.replace("2016.0", "soon") + COLS, 3, "epoch_jyear"),
        (HEADER, 3, None),  # no column line
    ],
)
def test_csv_parse_errors_name_file_line_and_field(tmp_path, text, line, field):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(ParseError) as info:
        load_csv(f)
    assert info.value.path == str(f)
    assert info.value.line == line
    assert info.value.field == field
    assert str(f) in str(info.value)


def test_csv_bom_crlf_string_ids_and_missing_optional_columns(tmp_path):
    f = tmp_path / "win.csv"
    body = "\ufeff" + (HEADER + "id,ra_deg,dec_deg,mag\nHR 7001,279.2347,38.7837,0.03\n").replace(
        "\n", "\r\n"
    )
    f.write_bytes(body.encode("utf-8"))
    cat = load_csv(f)
    assert cat.ids[0] == "HR 7001"
    assert cat.n_pm_unknown == 1
    assert np.isnan(cat.parallax_mas[0])
    ra, dec = cat.ra_dec_deg
    assert ra[0] == pytest.approx(279.2347)
    assert dec[0] == pytest.approx(38.7837)


def test_csv_fk5_j2000_converted_with_erfa(tmp_path):
    import erfa

    f = tmp_path / "fk5.csv"
    text = HEADER.replace("ICRS", "FK5").replace("2016.0", "2000.0") + COLS
    f.write_text(text + "1,279.2347,38.7837,0.03,200.94,286.23\n2,100.0,-30.0,5,,\n")
    cat = load_csv(f)
    r, d, _, _, _, _ = erfa.fk52h(
        279.2347 * DEG,
        38.7837 * DEG,
        200.94e-3 * ARCSEC / np.cos(38.7837 * DEG),
        286.23e-3 * ARCSEC,
        0.0,
        0.0,
    )
    ra, dec = cat.ra_dec
    assert ra[0] == pytest.approx(r, abs=1e-12)
    assert dec[0] == pytest.approx(d, abs=1e-12)
    r2, d2 = erfa.fk5hz(100.0 * DEG, -30.0 * DEG, 2451545.0, 0.0)
    assert ra[1] == pytest.approx(r2, abs=1e-12)
    assert dec[1] == pytest.approx(d2, abs=1e-12)
    # FK5 → ICRS is a tens-of-mas frame rotation, not a units slip
    assert 1e-3 * ARCSEC < abs(ra[1] - 100.0 * DEG) * np.cos(dec[1]) + abs(dec[1] + 30 * DEG) < 0.1 * ARCSEC


@given(st.text(alphabet="0123456789.,-+eE naid_#:\r\n\ufeffx", max_size=200))
def test_csv_fuzz_only_parse_errors(tmp_path_factory, text):
    f = pathlib.Path(tmp_path_factory.mktemp("fuzz")) / "f.csv"
    f.write_text(HEADER + COLS + text, encoding="utf-8")
    with contextlib.suppress(ParseError):
        load_csv(f)


def test_record_defects_are_rejected_and_counted_when_not_strict(tmp_path):
    """``strict=False``: each record-level defect drops its star and counts the reason; the good
    stars are read as in a clean file; a file-level defect (a duplicate id) still raises."""
    from boresight.sky.csv_catalog import CATALOG_REJECTION_REASONS

    good = "1,10,20,5,1,2\n4,13,23,8,,\n"
    bad = "2,11,21\n,12,22,6,1,2\n3,12,22,inf,1,2\n5,361,0,5,1,2\n6,14,24,7,1,\n"
    f = tmp_path / "c.csv"
    f.write_text(HEADER + COLS + good[:14] + bad + good[14:])
    rejected = dict.fromkeys(CATALOG_REJECTION_REASONS, 0)
    cat = load_csv(f, strict=False, rejected=rejected)
    assert rejected == {
        "bad_field_count": 1,
        "empty_id": 1,
        "non_finite": 1,
        "out_of_range": 1,
        "pm_incomplete": 1,
    }
    (tmp_path / "g.csv").write_text(HEADER + COLS + good)
    clean = load_csv(tmp_path / "g.csv")
    np.testing.assert_array_equal(cat.ids, clean.ids)
    np.testing.assert_array_equal(cat.u_I, clean.u_I)
    with pytest.raises(ParseError, match=r"c\.csv:6:"):  # strict (the default): the first defect
        load_csv(f)
    f.write_text(HEADER + COLS + good + "1,11,21,6,1,2\n")
    with pytest.raises(ParseError, match="duplicate id"):
        load_csv(f, strict=False, rejected={})
