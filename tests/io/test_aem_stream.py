"""The AEM reader streams its file (boresight.io.aem_reader, boresight.io._kvn_stream).

A large AEM reads to exactly the arrays of a plain, independent parse, with peak memory bounded
by those arrays (not by the file text); the file-level defects are still one ParseError naming the
line, in a defect's block or past the first, and they rank before a reader's error met earlier in
the file, as when the file was checked whole before it was parsed (docs/reliability.md §23, §29).
"""

import tracemalloc

import numpy as np
import pytest

from boresight.errors import DataRepairWarning, ParseError
from boresight.io import _kvn_stream
from boresight.io.aem import read_aem
from boresight.io.aem_reader import read_aem_with_lines

N_LARGE = (
    50_000  # ~35 s under tracemalloc here; the whole-file reader peaked at ~67 MB on it, 9.8 MB streamed
)
DT = 0.0625  # a binary fraction: every epoch below is exact in float64, with no Decimal needed

HEADER = """CCSDS_AEM_VERS = 2.0
CREATION_DATE = 2026-03-20T00:00:00
ORIGINATOR = TEST

META_START
OBJECT_NAME = SAT
OBJECT_ID = 2026-001A
REF_FRAME_A = GCRF
REF_FRAME_B = STARTRACKER_1
TIME_SYSTEM = UTC
START_TIME = 2026-03-20T00:00:00.0000
STOP_TIME = {stop}
ATTITUDE_TYPE = QUATERNION/ANGVEL
ANGVEL_FRAME = STARTRACKER_1
META_STOP

DATA_START
"""


def _epoch(k):
    h, rest = divmod(k * DT, 3600.0)
    m, s = divmod(rest, 60.0)
    return f"2026-03-20T{int(h):02d}:{int(m):02d}:{s:07.4f}"


def _aem_text(n, seed=1):
    """An ADM v2 AEM of one QUATERNION/ANGVEL segment of ``n`` records (Q1 Q2 Q3 QC, deg/s)."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w = rng.normal(size=(n, 3)) * 0.01
    rows = np.column_stack([q, w]).tolist()
    body = "".join(f"{_epoch(k)} " + " ".join(map(repr, r)) + "\n" for k, r in enumerate(rows))
    return HEADER.format(stop=_epoch(n - 1)) + body + "DATA_STOP\n"


def _plain_parse(path):
    """(line numbers, t_s, q scalar first, angvel) by splitting the data lines: no reader code."""
    lines = path.read_text().split("\n")
    a, b = lines.index("DATA_START"), lines.index("DATA_STOP")
    body = lines[a + 1 : b]
    vals = np.loadtxt(body, usecols=range(1, 8))
    hms = np.array([ln.split()[0][11:].split(":") for ln in body], dtype=float)
    t = hms[:, 0] * 3600 + hms[:, 1] * 60 + hms[:, 2]
    return np.arange(a + 2, b + 1), t, vals[:, [3, 0, 1, 2]], vals[:, 4:7]


@pytest.fixture(scope="module")
def large_aem(tmp_path_factory):
    p = tmp_path_factory.mktemp("aem") / "large.aem"
    p.write_text(_aem_text(N_LARGE))
    return p


@pytest.mark.slow
def test_large_aem_reads_the_arrays_of_a_plain_parse(large_aem):
    msg, (line_no,) = read_aem_with_lines(large_aem)
    (seg,) = msg.segments
    want_lines, t, q, w = _plain_parse(large_aem)
    assert seg.t_s.size == N_LARGE
    assert line_no.dtype == np.int64
    assert np.array_equal(line_no, want_lines)
    assert np.array_equal(seg.t_s, t)
    assert np.array_equal(seg.t_s, np.arange(N_LARGE) * DT)
    assert np.array_equal(seg.q, q)
    assert np.array_equal(seg.angvel_deg_s, w)


@pytest.mark.slow
def test_large_aem_peak_memory_is_bounded_by_the_returned_arrays(large_aem):
    tracemalloc.start()
    try:
        msg, lines = read_aem_with_lines(large_aem)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    (seg,) = msg.segments
    returned = seg.t_s.nbytes + seg.q.nbytes + seg.angvel_deg_s.nbytes + sum(a.nbytes for a in lines)
    # the file's text is ~ 2.5x the arrays and its Python lines many times that: only a streamed
    # read stays under this
    assert large_aem.stat().st_size > 2 * returned
    assert peak < 3 * returned + 2_000_000, (peak, returned)


# --------------------------------------------------------------------------------- file-level defects
@pytest.fixture
def small_blocks(monkeypatch):
    """Blocks of 256 bytes: a small file has the defects of a large one past its first block."""
    monkeypatch.setattr(_kvn_stream, "_BLOCK_BYTES", 256)


def _write(tmp_path, data):
    p = tmp_path / "d.aem"
    p.write_bytes(data)
    return p


def _line_at(data, i):
    return data[:i].count(b"\n") + 1


@pytest.mark.parametrize("blocks", ["1 MB", "256 B"])
def test_line_too_long_is_one_parse_error_naming_it(tmp_path, monkeypatch, blocks):
    if blocks == "256 B":
        monkeypatch.setattr(_kvn_stream, "_BLOCK_BYTES", 256)
    text = _aem_text(40)
    lines = text.split("\n")
    lines[30] += " " + "9" * 10_000
    p = _write(tmp_path, "\n".join(lines).encode())
    with pytest.raises(ParseError, match="line longer than 10000 characters") as ei:
        read_aem(p)
    assert ei.value.line == 31
    assert ei.value.text == lines[30][:80]


def test_line_too_long_without_any_line_end_is_named(tmp_path, small_blocks):
    p = _write(tmp_path, _aem_text(5).encode() + b"COMMENT " + b"x" * 60_000 + b"\nDATA_STOP\n")
    with pytest.raises(ParseError, match="line longer than 10000 characters") as ei:
        read_aem(p)
    assert ei.value.line == _aem_text(5).count("\n") + 1


def test_many_byte_characters_count_as_characters(tmp_path, small_blocks):
    # 6000 two-byte characters are 12 000 bytes but not a line too long: KVN refuses them as non-ASCII
    text = _aem_text(5).replace("OBJECT_NAME = SAT", "OBJECT_NAME = " + "é" * 6000)
    with pytest.raises(ParseError, match="non-ASCII") as ei:
        read_aem(_write(tmp_path, text.encode()))
    assert ei.value.line == 6


@pytest.mark.usefixtures("small_blocks")
def test_missing_final_newline_is_one_parse_error_at_the_last_line(tmp_path):
    data = _aem_text(40).encode()
    cut = data[: data.rindex(b"\n", 0, len(data) - 20) - 7]  # in the middle of a data line
    with pytest.raises(ParseError, match="the last line has no line end") as ei:
        read_aem(_write(tmp_path, cut))
    assert ei.value.line == cut.count(b"\n") + 1
    assert ei.value.text == cut[cut.rindex(b"\n") + 1 :].decode()
    # a final DATA_STOP needs no line end: the structure shows the file is whole
    whole = read_aem(_write(tmp_path, data[:-1]))
    assert whole.segments[0].t_s.size == 40


@pytest.mark.usefixtures("small_blocks")
@pytest.mark.parametrize("bad", [b"\xff", b"\xc3(", b"\xe2\x82"])
def test_bad_utf8_is_one_parse_error_naming_line_and_byte(tmp_path, bad):
    data = _aem_text(40).encode()
    i = data.index(b"\n", 3000) + 5  # inside a data line, past the first blocks
    p = _write(tmp_path, data[:i] + bad + data[i:])
    with pytest.raises(ParseError, match=rf"not UTF-8 text \(byte {i}\)") as ei:
        read_aem(p)
    assert ei.value.line == _line_at(data, i)
    # a byte-order mark is stripped and not counted
    p.write_bytes(b"\xef\xbb\xbf" + data[:i] + bad + data[i:])
    with pytest.raises(ParseError, match=rf"not UTF-8 text \(byte {i}\)"):
        read_aem(p)


@pytest.mark.usefixtures("small_blocks")
@pytest.mark.parametrize(
    ("late", "needle"),
    [
        (b"\xff\n", "not UTF-8"),
        (b"COMMENT x\x00y\n", "control character"),
        (b"COMMENT x\ry\n", "control character"),
        (b"COMMENT " + b"z" * 10_001 + b"\n", "line longer"),
        (b"this is not kvn\n", "expected 'KEYWORD = value'"),
        (b"COMMENT unended", "no line end"),
    ],
)
def test_a_text_defect_further_on_ranks_before_an_earlier_reader_error(tmp_path, late, needle):
    # the header keyword is wrong on line 3; the defect of the text lies past the data
    data = _aem_text(40).replace("ORIGINATOR", "ORIGINATR").encode()
    with pytest.raises(ParseError, match=r"not an AEM 2\.0 header keyword"):
        read_aem(_write(tmp_path, data))
    with pytest.raises(ParseError, match=needle) as ei:
        read_aem(_write(tmp_path, data + late))
    assert ei.value.line == data.count(b"\n") + 1


@pytest.mark.usefixtures("small_blocks")
def test_the_ranks_of_text_defects_are_those_of_a_whole_file_check(tmp_path):
    data = _aem_text(40).encode()
    long_line = b"COMMENT " + b"z" * 10_001 + b"\n"
    k = data.count(b"\n")
    # an unended last line ranks before an earlier line too long; bad UTF-8 before both
    with pytest.raises(ParseError, match="no line end") as ei:
        read_aem(_write(tmp_path, long_line + data + b"COMMENT end"))
    assert ei.value.line == k + 2
    with pytest.raises(ParseError, match="not UTF-8") as ei:
        read_aem(_write(tmp_path, long_line + data + b"COMMENT \xff end"))
    assert ei.value.line == k + 2
    # the first of two lines too long is named
    with pytest.raises(ParseError, match="line longer") as ei:
        read_aem(_write(tmp_path, data.replace(b"DATA_STOP\n", long_line + long_line + b"DATA_STOP\n")))
    assert ei.value.line == k


def test_no_repair_warning_when_the_file_is_defective_further_on(tmp_path, small_blocks):
    text = _aem_text(40)
    first = text.split("\n")[17]  # the first data line: its quaternion made 2e-4 off unit norm
    toks = first.split()
    toks[1:5] = [repr(float(x) * 1.0002) for x in toks[1:5]]
    text = text.replace(first, " ".join(toks))
    with pytest.warns(DataRepairWarning, match="1 quaternion"):
        read_aem(_write(tmp_path, text.encode()))
    # pytest's filterwarnings = error: a warning given before the defect was found would be raised
    with pytest.raises(ParseError, match="not UTF-8"):
        read_aem(_write(tmp_path, (text + "COMMENT \xff\n").encode("latin-1")))


def test_line_numbers_of_segments_with_blank_lines_and_comments(tmp_path, small_blocks):
    text = _aem_text(6)
    two = text.replace("DATA_START\n", "DATA_START\nCOMMENT note\n\n", 1)
    seg = two[two.index("META_START") :].replace("\n2026-03-20T00:00:00.1875", "\n\n2026-03-20T00:00:00.1875")
    p = _write(tmp_path, (two + "\n" + seg).encode())
    _, (a, b) = read_aem_with_lines(p)
    lines = p.read_text().split("\n")
    data = [k for k, ln in enumerate(lines, start=1) if ln.startswith("2026-03-20T")]
    assert a.dtype == b.dtype == np.int64
    assert [*a.tolist(), *b.tolist()] == data
