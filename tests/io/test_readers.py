"""The validating readers of a run directory (docs/reliability.md §1-4, 8, 12-13, 23-24): one test per
malformation class naming file, line and field; accounting; sign flips, renormalisation, canonical
order; round trips through the writers of ``boresight.io.telemetry``; a simulated run end to end."""

import json
import pathlib
import shutil

import numpy as np
import pytest

from boresight.attitude import canonical, compose, quat_from_rotvec
from boresight.errors import ParseError
from boresight.frames.time import Epoch
from boresight.io.readers import (
    read_instrument,
    read_run,
    read_star_trackers,
    read_telescope_stars,
)
from boresight.io.telemetry import write_star_trackers_csv, write_telescope_stars_csv
from boresight.jobs.simulate import simulate_to_dir
from boresight.simulation import parse_scenario
from tests._scenarios import SMALL

DATA = pathlib.Path(__file__).parent / "data"
ST = DATA / "star_trackers_small.csv"
TEL = DATA / "telescope_stars_small.csv"
INST = DATA / "instrument_small.toml"
EPOCH = Epoch.from_iso("2026-03-20T00:00:00Z")

FAULTS = """[faults]
outlier_fraction = 0.01
outlier_size_arcsec = 600.0
sign_flip_fraction = 0.05
duplicate_fraction = 0.01
out_of_order_fraction = 0.01
[[faults.dropout]]
head = 0
start_s = 10.0
stop_s = 20.0
[[faults.gap]]
stream = "all"
start_s = 30.0
stop_s = 35.0
"""


@pytest.fixture(scope="module")
def fault_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    simulate_to_dir(parse_scenario(SMALL + FAULTS), d)
    return d


def _edit(lines, line, new):
    """Replace 1-based ``line`` by ``new`` (None: delete it; a list: insert these lines before it)."""
    out = list(lines)
    if new is None:
        del out[line - 1]
    elif isinstance(new, list):
        out[line - 1 : line - 1] = new
    else:
        out[line - 1] = new
    return out


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return p


ST_LINES = ST.read_text().splitlines()
# out of order: head 0's records at lines 11 (t = 0.0) and 13 (t = 0.125) swapped
_ooo = list(ST_LINES)
_ooo[10], _ooo[12] = _ooo[12], _ooo[10]


def _st(line, new):
    return "\n".join(_edit(ST_LINES, line, new)) + "\n"


# (id, file text, expected line, expected field, part of the problem)
ST_CASES = [
    ("empty", "", None, None, "empty file"),
    ("truncated-last-line", ST.read_text()[:-5], 20, None, "no line end"),
    ("missing-header-key", _st(6, None), 9, "quaternion", "missing mandatory header"),
    ("unknown-header-key", _st(3, ["# colour: red"]), 3, "colour", "unknown header key"),
    ("repeated-header-key", _st(3, [ST_LINES[2]]), 4, "time_scale", "repeated (first at line 3)"),
    ("bad-header-line", _st(3, ["# no colon here"]), 3, None, "expected '# key: value'"),
    ("format-version", _st(2, "# format_version: 2"), 2, "format_version", "expected '1'"),
    ("format-name", _st(1, "# format: other"), 1, "format", "expected 'boresight-star-trackers-csv'"),
    ("scalar-last", _st(6, "# quaternion: scalar-last, passive, q_TI"), 6, "quaternion", "never guessed"),
    ("time-scale", _st(3, "# time_scale: GPS"), 3, "time_scale", "got 'GPS'"),
    ("epoch", _st(4, "# epoch: 2026-13-40T00:00:00Z"), 4, "epoch", "invalid epoch"),
    ("frames", _st(5, "# frames: T = tracker, I = ICRF"), 5, "frames", "expected"),
    ("flags-declaration", _st(8, "# flags: bitmask 1=sun; 0 = valid"), 8, "flags", "expected"),
    ("trackers-declaration", _st(7, "# trackers: 0:STA"), 7, "trackers", "INDEX=NAME"),
    ("records-count", _st(9, "# records: 11"), 9, "records", "declares 11 records, the file has 10"),
    ("column-name", _st(10, "t,tracker,q0,q1,q2,q3,valid,flags"), 10, "column 1", "named 't_s'"),
    ("column-count", _st(10, "t_s,tracker,q0,q1,q2,q3,valid"), 10, None, "expected 8 columns"),
    ("field-count", _st(13, "0.125,0,1.0,0.0,0.0,1,0"), 13, None, "expected 8 comma-separated fields"),
    ("non-numeric", _st(12, "0.0,1,0.6,abc,0.8,0.0,1,0"), 12, "q1", "expected a decimal number"),
    ("nan-quaternion", _st(12, "0.0,1,0.6,0.0,nan,0.0,1,0"), 12, "q2", "non-finite value 'nan'"),
    ("inf-quaternion", _st(11, "0.0,0,1e999,0.0,0.0,0.0,1,0"), 11, "q0", "non-finite quaternion component"),
    ("huge-time", _st(11, "1e300,0,1.0,0.0,0.0,0.0,1,0"), 11, "t_s", "time tag out of range"),
    ("huge-integer", _st(11, "0.0,12345678901,1.0,0.0,0.0,0.0,1,0"), 11, "tracker", "out of range"),
    ("negative-integer", _st(11, "0.0,-1,1.0,0.0,0.0,0.0,1,0"), 11, "tracker", "non-negative integer"),
    ("zero-norm", _st(11, "0.0,0,0.0,0.0,0.0,0.0,1,0"), 11, "q0", "zero-norm"),
    ("norm-off", _st(11, "0.0,0,1.01,0.0,0.0,0.0,1,0"), 11, "q0", "more than 1e-3"),
    ("valid-value", _st(11, "0.0,0,1.0,0.0,0.0,0.0,2,0"), 11, "valid", "valid = 0 or 1"),
    ("unknown-flag-bit", _st(11, "0.0,0,1.0,0.0,0.0,0.0,0,16"), 11, "flags", "unknown flag bits"),
    ("valid-flags-mismatch", _st(11, "0.0,0,1.0,0.0,0.0,0.0,1,4"), 11, "valid", "exactly when flags = 0"),
    ("undeclared-tracker", _st(11, "0.0,5,1.0,0.0,0.0,0.0,1,0"), 11, "tracker", "not declared"),
    ("out-of-order", "\n".join(_ooo) + "\n", 13, "t_s", "earlier than t_s = 0.125 at line 11"),
    ("duplicate", _st(13, ST_LINES[10]), 13, "t_s", "repeats line 11"),
    ("blank-record-line", _st(15, [""]), 15, None, "blank line"),
    ("header-after-columns", _st(13, ["# records: 10"]), 13, None, "header line after the column line"),
    ("nul", _st(12, "0.0,1,0.6,0.0,0.8,0.0\x00,1,0"), 12, None, "control character"),
    ("lone-cr", _st(12, "0.0,1,0.6,0.0\r0.8,0.0,1,0"), 12, None, "control character"),
    ("long-line", _st(12, "0.0,1,0.6," + "1" * 20000 + ",0.8,0.0,1,0"), 12, None, "longer than"),
    ("not-utf8", ST.read_bytes().replace(b"0.125,1", b"0.125,\xff1"), 14, None, "not UTF-8"),
]


@pytest.mark.parametrize(
    ("text", "line", "field", "problem"), [c[1:] for c in ST_CASES], ids=[c[0] for c in ST_CASES]
)
def test_star_tracker_malformations(tmp_path, text, line, field, problem):
    p = _write(tmp_path, "star_trackers.csv", text)
    with pytest.raises(ParseError) as exc:
        read_star_trackers(p)
    e = exc.value
    assert e.path == str(p)
    assert e.line == line
    assert e.field == field
    assert problem in e.problem
    assert str(p) in str(e)


def test_nan_and_inf_name_row_and_time(tmp_path):
    p = _write(tmp_path, "s.csv", _st(14, "0.125,1,0.6,0.0,0.8,1e400,1,0"))
    with pytest.raises(ParseError, match=r"s\.csv:14: field q3: .*t_s = 0\.125"):
        read_star_trackers(p)
    p = _write(tmp_path, "s.csv", _st(14, "0.125,1,0.6,0.0,0.8,NaN,1,0"))
    with pytest.raises(ParseError, match=r"s\.csv:14: field q3: non-finite.*0\.125,1"):
        read_star_trackers(p)


def test_duplicate_and_out_of_order_pass_when_asked_and_are_counted(tmp_path):
    p = _write(tmp_path, "s.csv", "\n".join(_ooo) + "\n")
    d = read_star_trackers(p, sort=True)
    assert d.head(0).t_s.tolist() == [0.0, 0.125, 0.25, 0.375, 0.5]
    assert d.head(0).accounting.repaired["out_of_order"] == 1
    dup = _st(11, [ST_LINES[10]]).replace("# records: 10", "# records: 11")
    p = _write(tmp_path, "d.csv", dup)
    with pytest.raises(ParseError, match="identical record"):
        read_star_trackers(p, sort=True)
    d = read_star_trackers(p, dedupe=True)
    assert d.accounting.rejected["duplicate"] == 1
    assert d.accounting.n_in == 11
    assert d.head(0).line.tolist() == [11, 14, 16, 18, 20]
    # a repeat with other values: no guess, both copies dropped
    conflict = _st(11, ["0.0,0,0.0,1.0,0.0,0.0,1,0"]).replace("# records: 10", "# records: 11")
    d = read_star_trackers(_write(tmp_path, "c.csv", conflict), dedupe=True)
    assert d.accounting.rejected["duplicate_conflict"] == 2
    assert d.head(0).t_s.tolist() == [0.125, 0.25, 0.375, 0.5]


def test_bom_and_crlf_accepted(tmp_path):
    ref = read_star_trackers(ST)
    text = ST.read_text()
    d = read_star_trackers(_write(tmp_path, "b.csv", b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode()))
    for a, b in zip(ref.heads, d.heads, strict=True):
        assert np.array_equal(a.q_TI, b.q_TI)
        assert np.array_equal(a.t_s, b.t_s)


def test_accounting_flags_and_excluded_intervals():
    inst = read_instrument(INST)
    d = read_star_trackers(ST, instrument=inst)
    acc = d.accounting
    assert acc.n_in == 10 == acc.n_used + sum(acc.rejected.values())
    assert acc.n_used == 7
    assert acc.rejected["dropout"] == 1
    assert acc.rejected["sun"] == 2
    h1 = d.head(1)
    assert h1.name == "STB"
    assert h1.use.tolist() == [True, True, False, False, True]
    reasons = [(e.reason, e.start_s, e.stop_s, e.n_records) for e in h1.excluded]
    assert reasons == [("sun", 0.25, 0.375, 2), ("earth", 0.375, 0.375, 1)]
    assert [(e.reason, e.start_s) for e in d.head(0).excluded] == [("dropout", 0.5)]
    for h in d.heads:
        a = h.accounting
        assert a.n_in == a.n_used + sum(a.rejected.values())
    assert not d.head(0).q_TI.flags.writeable


def test_renormalisation_counted_and_kept(tmp_path):
    text = _st(11, "0.0,0,1.0000005,0.0,0.0,0.0,1,0")
    text = text.replace("0.125,1,0.6,0.0,0.8,0.0,1,0", "0.125,1,0.60001,0.0,0.80001,0.0,1,0")
    d = read_star_trackers(_write(tmp_path, "r.csv", text))
    assert d.accounting.repaired["renormalized"] == 1
    assert d.head(0).q_TI[0, 0] == 1.0000005  # within 1e-6: as read
    q = d.head(1).q_TI[1]
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
    assert d.head(1).renormalized.tolist() == [False, True, False, False, False]
    assert d.accounting.n_used == 7


def test_sign_flips_counted_and_kept(tmp_path):
    text = _st(13, "0.125,0,-1.0,-0.0,-0.0,-0.0,1,0").replace("0.5,1,0.6,0.0,0.8", "0.5,1,-0.6,0.0,-0.8")
    ref = read_star_trackers(ST)
    d = read_star_trackers(_write(tmp_path, "f.csv", text))
    assert d.accounting.repaired["sign_flip"] == 2
    assert d.accounting.n_used == ref.accounting.n_used
    for a, b in zip(ref.heads, d.heads, strict=True):
        assert np.array_equal(a.q_TI, b.q_TI)
    assert d.head(0).negated.tolist() == [False, True, False, False, False]


def test_outlier_rate_flagged(tmp_path):
    # a smooth scan at 0.015 deg/s with one 300" jump in head 0 at t = 1.0 s
    t = np.arange(40) / 8.0
    rv = np.outer(t, [0.0, np.deg2rad(0.015), 0.0])
    q = canonical(quat_from_rotvec(rv))
    q[8] = compose(quat_from_rotvec(np.array([0.0, 300.0, 0.0]) * np.pi / 648000), q[8])
    n = t.size
    tt, trk = np.repeat(t, 2), np.tile([0, 1], n)
    qq = np.repeat(canonical(quat_from_rotvec(rv)), 2, axis=0)
    qq[0::2] = q
    p = write_star_trackers_csv(
        tmp_path / "o.csv",
        EPOCH,
        tt,
        trk,
        qq,
        np.ones(2 * n, bool),
        np.zeros(2 * n, int),
        head_names=["STA", "STB"],
    )
    d = read_star_trackers(p, instrument=read_instrument(INST))
    assert np.flatnonzero(d.head(0).outlier).tolist() == [8]
    assert d.head(1).outlier.sum() == 0
    assert d.accounting.rejected["outlier_rate"] == 1
    assert [e.reason for e in d.head(0).excluded] == ["outlier_rate"]
    # without the instrument there is no noise model and no test
    assert read_star_trackers(p).accounting.rejected["outlier_rate"] == 0


def test_instrument_heads_checked_against_header(tmp_path):
    inst = read_instrument(INST)
    p = _write(tmp_path, "s.csv", _st(7, "# trackers: 0=STA 1=OTHER"))
    with pytest.raises(ParseError) as exc:
        read_star_trackers(p, instrument=inst)
    assert exc.value.line == 7
    assert exc.value.field == "trackers"


# ---------------------------------------------------------------------------------------- telescope
TEL_LINES = TEL.read_text().splitlines()


def _tel(line, new):
    return "\n".join(_edit(TEL_LINES, line, new)) + "\n"


TEL_CASES = [
    ("chip-beyond", _tel(11, "1.5,2,10.25,0.125,8.5"), 11, "chip", "beyond the 2 chips"),
    ("column-off-chip", _tel(11, "1.5,0,100.75,0.125,8.5"), 11, "column_px", "outside its chip"),
    ("drift-beyond-tdi", _tel(11, "1.5,0,10.25,17.0,8.5"), 11, "drift_px", "drift out of range"),
    ("magnitude", _tel(11, "1.5,0,10.25,0.125,99.0"), 11, "mag", "magnitude out of range"),
    ("decreasing-time", _tel(12, "1.0,1,99.0,-0.5,9.0"), 12, "t_s", "earlier than t_s = 1.5 at line 11"),
    ("duplicate", _tel(12, TEL_LINES[10]), 12, "t_s", "repeats line 11"),
    ("chip-columns", _tel(8, "# chip_columns: 100,x"), 8, "chip_columns", "comma-separated"),
    ("tdi-stages", _tel(9, "# tdi_stages: 0"), 9, "tdi_stages", "positive integer"),
    ("mag-band", _tel(6, None), 9, "mag_band", "missing mandatory"),
    ("extra-key", _tel(9, ["# tdi_phase: 3"]), 9, "tdi_phase", "unknown header key"),
    ("nan", _tel(13, "2.0,0,nan,0.0,7.25"), 13, "column_px", "non-finite"),
]


@pytest.mark.parametrize(
    ("text", "line", "field", "problem"), [c[1:] for c in TEL_CASES], ids=[c[0] for c in TEL_CASES]
)
def test_telescope_malformations(tmp_path, text, line, field, problem):
    p = _write(tmp_path, "telescope_stars.csv", text)
    with pytest.raises(ParseError) as exc:
        read_telescope_stars(p)
    e = exc.value
    assert (e.path, e.line, e.field) == (str(p), line, field)
    assert problem in e.problem


def test_telescope_header_against_instrument():
    with pytest.raises(ParseError, match="inconsistent with the instrument") as exc:
        read_telescope_stars(TEL, chip_columns=(100, 200))
    assert exc.value.line == 8
    with pytest.raises(ParseError, match="inconsistent with the instrument"):
        read_telescope_stars(TEL, tdi_stages=128)


def test_telescope_canonical_order_and_dedupe(tmp_path):
    ref = read_telescope_stars(TEL, sort=True)
    assert ref.chip.tolist() == [0, 0, 1, 1]  # equal t_s: by chip
    lines = [*TEL_LINES[:10], TEL_LINES[13], TEL_LINES[11], TEL_LINES[10], TEL_LINES[12], TEL_LINES[11]]
    text = "\n".join(lines).replace("# records: 4", "# records: 5") + "\n"
    d = read_telescope_stars(_write(tmp_path, "t.csv", text), sort=True, dedupe=True)
    for name in ("t_s", "chip", "column_px", "drift_px", "mag"):
        assert np.array_equal(getattr(d, name), getattr(ref, name)), name
    assert d.accounting.rejected["duplicate"] == 1
    assert d.accounting.repaired["out_of_order"] >= 1
    assert d.accounting.n_in == 5
    assert d.accounting.n_used == 4


# --------------------------------------------------------------------------------------- instrument
INST_TEXT = INST.read_text()
INST_LINES = INST_TEXT.splitlines()


def _line_with(text, lines=INST_LINES, start=0):
    return next(i + 1 for i, ln in enumerate(lines) if i >= start and ln.startswith(text))


def _inst(old, new, count=1):
    assert old in INST_TEXT
    return INST_TEXT.replace(old, new, count)


HEAD1 = _line_with("[[star_trackers]]", start=_line_with("[[star_trackers]]"))
INST_CASES = [
    ("empty", "", None, None, "empty file"),
    (
        "toml-syntax",
        _inst("tdi_stages = 16", "tdi_stages = = 16"),
        _line_with("tdi_stages"),
        "column 14",
        "not valid TOML",
    ),
    (
        "no-unit",
        _inst("focal_length_m = 4.0", "focal_length = 4.0"),
        _line_with("focal_length"),
        "telescope.focal_length",
        "did you mean focal_length_m",
    ),
    (
        "unknown-key",
        _inst("chip_gap_m = 0.001", "chip_gap_m = 0.001\ncolour = 1"),
        _line_with("chip_gap_m") + 1,
        "telescope.colour",
        "unknown key",
    ),
    (
        "missing-key",
        _inst("line_period_s = 0.0086\n", ""),
        _line_with("[telescope]"),
        "telescope.line_period_s",
        "missing key",
    ),
    (
        "int-as-float",
        _inst("tdi_stages = 16", "tdi_stages = 16.0"),
        _line_with("tdi_stages"),
        "telescope.tdi_stages",
        "expected an integer",
    ),
    (
        "string-number",
        _inst("duration_s = 10.0", 'duration_s = "10"'),
        _line_with("duration_s"),
        "scan.duration_s",
        "expected a number",
    ),
    (
        "non-finite",
        _inst("pixel_pitch_m = 9e-06", "pixel_pitch_m = inf"),
        _line_with("pixel_pitch_m"),
        "telescope.pixel_pitch_m",
        "finite",
    ),
    (
        "out-of-range",
        _inst("drift_sigma_px = 0.02", "drift_sigma_px = -0.02"),
        _line_with("drift_sigma_px"),
        "telescope.noise.drift_sigma_px",
        "out of range",
    ),
    (
        "quaternion-norm",
        _inst("q_SB_nominal = [1.0,", "q_SB_nominal = [1.01,"),
        _line_with("q_SB_nominal"),
        "telescope.q_SB_nominal",
        "more than 1e-3",
    ),
    (
        "quaternion-shape",
        _inst("q_VS_nominal = [0.0, 0.0, 1.0, 0.0]", "q_VS_nominal = [0.0, 1.0]"),
        _line_with("q_VS_nominal"),
        "telescope.q_VS_nominal",
        "scalar first",
    ),
    (
        "cover-outside-scan",
        _inst("[6.0, 10.0]", "[6.0, 11.0]"),
        _line_with("open_s"),
        "cover.open_s",
        "outside the scan",
    ),
    (
        "cover-unsorted",
        _inst("[[0.0, 4.0], [6.0, 10.0]]", "[[6.0, 10.0], [0.0, 4.0]]"),
        _line_with("open_s"),
        "cover.open_s",
        "sorted",
    ),
    (
        "n-heads",
        _inst("n_heads = 2", "n_heads = 3"),
        _line_with("n_heads"),
        "cluster.n_heads",
        "2 [[star_trackers]]",
    ),
    ("head-index", _inst("index = 1", "index = 3"), HEAD1 + 1, "star_trackers[1].index", "numbered 0..n-1"),
    (
        "head-name-repeated",
        _inst('name = "STB"', 'name = "STA"'),
        HEAD1 + 2,
        "star_trackers[1].name",
        "repeated",
    ),
    (
        "head-name-space",
        _inst('name = "STB"', 'name = "ST B"'),
        HEAD1 + 2,
        "star_trackers[1].name",
        "without spaces",
    ),
    (
        "head-key-no-unit",
        _inst("rate_hz = 8.0", "rate = 8.0"),
        _line_with("rate_hz"),
        "star_trackers[0].rate",
        "did you mean rate_hz",
    ),
    (
        "convention",
        _inst("q_XY: v_X = C(q) v_Y", "q_XY: v_Y = C(q) v_X"),
        _line_with("quaternion_convention"),
        "quaternion_convention",
        "never guessed",
    ),
    (
        "format",
        _inst('format = "boresight-instrument"', 'format = "other"'),
        _line_with("format ="),
        "format",
        "expected 'boresight-instrument'",
    ),
    (
        "time-scale",
        _inst('time_scale = "UTC"', 'time_scale = "GPS"'),
        _line_with("time_scale"),
        "time_scale",
        "expected UTC",
    ),
    (
        "epoch",
        _inst("2026-03-20T00:00:00.000000000Z", "2026-03-20T25:00:00Z"),
        _line_with("epoch"),
        "epoch",
        "invalid epoch",
    ),
    ("unknown-top-key", "extra = 1\n" + INST_TEXT, 1, "extra", "unknown key"),
    ("axis", _inst('axis = "b2"', 'axis = "y"'), _line_with("axis"), "scan.axis", "body axis"),
    ("huge-integer", _inst("tdi_stages = 16", "tdi_stages = " + "9" * 5000), None, None, "not valid TOML"),
    (
        "deep-nesting",
        _inst("distortion_k1 = 0.0", "distortion_k1 = " + "[" * 5000 + "]" * 5000),
        None,
        None,
        "not valid TOML",
    ),
]


@pytest.mark.parametrize(
    ("text", "line", "field", "problem"), [c[1:] for c in INST_CASES], ids=[c[0] for c in INST_CASES]
)
def test_instrument_malformations(tmp_path, text, line, field, problem):
    p = _write(tmp_path, "instrument.toml", text)
    with pytest.raises(ParseError) as exc:
        read_instrument(p)
    e = exc.value
    assert (e.path, e.line, e.field) == (str(p), line, field)
    assert problem in e.problem


def test_instrument_values_and_repair(tmp_path):
    inst = read_instrument(INST)
    assert inst.telescope.chip_columns == (100, 100)
    assert inst.telescope.noise.drift_sigma_px == 0.02
    assert inst.cover.open_s == ((0.0, 4.0), (6.0, 10.0))
    assert inst.head(1).q_TB_nominal == (0.6, 0.0, 0.8, 0.0)
    assert inst.epoch == EPOCH
    assert inst.repairs == ()
    fixed = read_instrument(
        _write(tmp_path, "i.toml", _inst("[0.6, 0.0, 0.8, 0.0]", "[0.60001, 0.0, 0.80001, 0.0]"))
    )
    assert fixed.repairs
    assert "star_trackers[1].q_TB_nominal" in fixed.repairs[0]
    assert np.linalg.norm(fixed.head(1).q_TB_nominal) == pytest.approx(1.0, abs=1e-15)


# -------------------------------------------------------------------------------------- round trips
def test_star_tracker_round_trip_through_the_writer(tmp_path, rng):
    n = 300
    t = np.repeat(np.arange(100) * 0.125 + 1e-3 * rng.random(), 3)
    trk = np.tile([0, 1, 2], 100)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    flags = np.where(rng.random(n) < 0.2, rng.choice([1, 2, 4, 8, 3, 12], size=n), 0)
    p = write_star_trackers_csv(
        tmp_path / "s.csv", EPOCH, t, trk, q, flags == 0, flags, head_names=["A", "B", "C"]
    )
    d = read_star_trackers(p)
    assert d.epoch == EPOCH
    assert [h.name for h in d.heads] == ["A", "B", "C"]
    for h in d.heads:
        m = trk == h.index
        assert np.array_equal(h.t_s, t[m])
        assert np.array_equal(np.where(h.negated[:, None], -h.q_TI, h.q_TI), q[m])  # bit-exact
        assert np.array_equal(h.flags, flags[m])
        assert np.array_equal(h.valid, flags[m] == 0)
    assert d.accounting.n_in == n


def test_telescope_round_trip_through_the_writer(tmp_path, rng):
    n = 50
    t = np.sort(rng.uniform(0, 1000, n))
    chip = rng.integers(0, 5, n)
    col = rng.uniform(-0.5, 2047.5, n)
    drift = rng.normal(0, 2, n)
    mag = rng.uniform(3, 9.5, n)
    p = write_telescope_stars_csv(
        tmp_path / "t.csv",
        EPOCH,
        t,
        chip,
        col,
        drift,
        mag,
        extra=[("chip_columns", "2048,2048,2048,2048,2048"), ("tdi_stages", "128")],
    )
    d = read_telescope_stars(p, chip_columns=(2048,) * 5, tdi_stages=128)
    for name, ref in (("t_s", t), ("chip", chip), ("column_px", col), ("drift_px", drift), ("mag", mag)):
        assert np.array_equal(getattr(d, name), ref), name
    assert d.mag_band == "Gaia G"


# ------------------------------------------------------------------------------------ simulated run
def test_simulated_run_accounting_matches_the_injected_faults(fault_run):
    with pytest.raises(ParseError, match="repeats line"):
        read_run(fault_run)
    r = read_run(fault_run, sort=True, dedupe=True)
    truth = json.loads((fault_run / "truth.json").read_text())
    log = {f["kind"]: f for f in truth["faults"]}
    for acc in r.accounting.values():
        assert acc.n_in == acc.n_used + sum(acc.rejected.values()), acc.stream
    st = r.accounting["star_trackers"]
    assert st.n_in == sum(r.accounting[f"star_trackers[{p}]"].n_in for p in range(4))
    assert st.rejected["duplicate"] == len(log["duplicate"]["t_s"])
    assert st.rejected["dropout"] == log["dropout"]["records"]
    assert (
        st.repaired["file_order_breaks"] >= len(log["out_of_order"]["pairs_t_s"]) - st.rejected["duplicate"]
    )
    # every injected outlier on a valid record is flagged, nothing else
    injected = set(zip(log["outlier"]["t_s"], log["outlier"]["tracker"], strict=True))
    flagged, expected = set(), set()
    for h in r.star_trackers.heads:
        flagged |= {(float(t), h.index) for t in h.t_s[h.outlier]}
        expected |= {(float(t), h.index) for t in h.t_s[h.valid] if (float(t), h.index) in injected}
    assert expected
    assert flagged == expected
    # sign flips: every injected one undone (minus those removed by the gap)
    flips = set(zip(log["sign_flip"]["t_s"], log["sign_flip"]["tracker"], strict=True))
    gap = log["gap"]["intervals_s"][0]
    kept = {k for k in flips if not gap[0] <= k[0] < gap[1]}
    assert st.repaired["sign_flip"] == len(kept)
    # the gap is reported for every head
    for h in r.star_trackers.heads:
        assert any(e.reason == "gap" and e.start_s < 30.0 and e.stop_s >= 35.0 for e in h.excluded)
    assert any(e.reason == "dropout" and e.start_s == 10.0 for e in r.star_trackers.head(0).excluded)
    assert r.accounting["telescope_stars"].n_in == r.telescope.t_s.size
    assert r.orbit_path.endswith("orbit.csv")
    assert r.epoch == r.orbit.epoch
    json.dumps(r.accounting_dict())


def _data_lines(path):
    lines = path.read_text().splitlines(True)
    k = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    return lines[: k + 1], lines[k + 1 :]


def _same_heads(a, b):
    for ha, hb in zip(a.star_trackers.heads, b.star_trackers.heads, strict=True):
        for name in ("t_s", "q_TI", "valid", "flags", "outlier", "use", "negated", "renormalized"):
            x, y = getattr(ha, name), getattr(hb, name)
            assert x.dtype == y.dtype, (ha.index, name)
            assert np.array_equal(x, y), (ha.index, name)
        assert ha.excluded == hb.excluded
    for name in ("t_s", "chip", "column_px", "drift_px", "mag"):
        assert np.array_equal(getattr(a.telescope, name), getattr(b.telescope, name)), name


def test_shuffled_rows_give_bit_identical_arrays(fault_run, tmp_path):
    ref = read_run(fault_run, sort=True, dedupe=True)
    d = tmp_path / "shuffled"
    shutil.copytree(fault_run, d)
    rng = np.random.default_rng(5)
    for name in ("star_trackers.csv", "telescope_stars.csv"):
        head, body = _data_lines(d / name)
        (d / name).write_text("".join(head + [body[i] for i in rng.permutation(len(body))]))
    got = read_run(d, sort=True, dedupe=True)
    _same_heads(ref, got)
    assert dict(got.accounting["star_trackers"].rejected) == dict(ref.accounting["star_trackers"].rejected)
    assert got.accounting["star_trackers"].repaired["out_of_order"] > 1000


def test_negating_half_the_quaternions_changes_no_array(fault_run, tmp_path):
    ref = read_run(fault_run, sort=True, dedupe=True)
    d = tmp_path / "negated"
    shutil.copytree(fault_run, d)
    head, body = _data_lines(d / "star_trackers.csv")
    rng = np.random.default_rng(9)
    out = []
    for ln in body:
        c = ln.rstrip("\n").split(",")
        if rng.random() < 0.5:
            c[2:6] = [repr(-float(x)) for x in c[2:6]]
        out.append(",".join(c) + "\n")
    (d / "star_trackers.csv").write_text("".join(head + out))
    got = read_run(d, sort=True, dedupe=True)
    for ha, hb in zip(ref.star_trackers.heads, got.star_trackers.heads, strict=True):
        assert np.array_equal(ha.q_TI, hb.q_TI)
        assert np.array_equal(ha.outlier, hb.outlier)
    assert got.accounting["star_trackers"].n_used == ref.accounting["star_trackers"].n_used


def test_run_cross_file_checks(fault_run, tmp_path):
    d = tmp_path / "r"
    shutil.copytree(fault_run, d)
    (d / "orbit.csv").unlink()
    r = read_run(d, sort=True, dedupe=True)
    assert r.orbit_path.endswith("orbit.oem")
    inst = (d / "instrument.toml").read_text()
    (d / "instrument.toml").write_text(
        inst.replace('epoch = "2026-03-20T00:00:00.000000000Z"', 'epoch = "2026-03-20T00:00:01Z"')
    )
    with pytest.raises(ParseError, match="differs from") as exc:
        read_run(d, sort=True, dedupe=True)
    assert exc.value.path.endswith("star_trackers.csv")
    assert exc.value.line == 4
    assert exc.value.field == "epoch"
    (d / "instrument.toml").write_text(inst.replace("tdi_stages = 128", "tdi_stages = 64"))
    with pytest.raises(ParseError, match="tdi_stages") as exc:
        read_run(d, sort=True, dedupe=True)
    assert exc.value.path.endswith("telescope_stars.csv")
    (d / "instrument.toml").write_text(inst.replace('name = "ST2"', 'name = "STX"'))
    with pytest.raises(ParseError, match="does not match the instrument"):
        read_run(d, sort=True, dedupe=True)
    (d / "instrument.toml").write_text(inst)
    (d / "catalog.csv").unlink()
    with pytest.raises(ParseError, match="missing file") as exc:
        read_run(d, sort=True, dedupe=True)
    assert exc.value.path.endswith("catalog.csv")
