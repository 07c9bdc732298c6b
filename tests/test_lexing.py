"""The one lexer (boresight/_lexing.py): decoding and line rules shared by every text reader."""

import pytest

from boresight._lexing import decode_utf8, read_lines, read_text, read_text_lines
from boresight.errors import ParseError


def test_decode_names_the_line_of_the_bad_byte(tmp_path):
    assert decode_utf8("f", b"\xef\xbb\xbfab\n") == "ab\n"
    assert decode_utf8("f", b"\xef\xbb\xbfab\n", strip_bom=False) == "\ufeffab\n"
    with pytest.raises(ParseError, match=r"f:2: not UTF-8 text \(byte 5\)"):
        decode_utf8("f", b"abc\nd\xffe\n")
    with pytest.raises(ParseError, match=r"f:11: not UTF-8 text"):  # a block starting at line 10
        decode_utf8("f", b"abc\nd\xffe\n", first_line=10)
    p = tmp_path / "t.txt"
    p.write_bytes(b"\xef\xbb\xbfx = 1\n")
    assert read_text(p) == "x = 1\n"


def test_line_rules(tmp_path):
    p = tmp_path / "t.csv"
    p.write_bytes(b"a\r\nb\n")
    assert read_text_lines(p) == ["a", "b"]
    p.write_bytes(b"a\nb")
    with pytest.raises(ParseError, match="no line end") as info:
        read_text_lines(p)
    assert info.value.line == 2
    p.write_bytes(b"a\nb\x00c\n")
    with pytest.raises(ParseError, match=r"control character \(NUL or lone CR\) in line") as info:
        read_lines(p)
    assert info.value.line == 2


def test_empty_files_and_end_markers(tmp_path):
    p = tmp_path / "t.oem"
    p.write_bytes(b"")
    with pytest.raises(ParseError, match="empty file"):
        read_text_lines(p)
    assert read_lines(p) == []  # an ephemeris reader says what is missing
    p.write_bytes(b"META_START\nDATA_STOP")
    assert read_lines(p, end_markers=("DATA_STOP",)) == ["META_START", "DATA_STOP"]
    with pytest.raises(ParseError, match="no line end"):
        read_lines(p)
