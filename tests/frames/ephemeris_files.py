"""Shared cases for the ephemeris file readers: sample files, file variants, byte-level fuzzing."""

import pathlib

import numpy as np
import pytest

from boresight.errors import ParseError

DATA = pathlib.Path(__file__).parent / "data"
OEM = DATA / "sample.oem"
CSV = DATA / "sample_orbit.csv"


def variant(tmp_path, src, text, name=None):
    """Write ``text`` (str or bytes) to a file named like ``src`` (or ``name``) under ``tmp_path``."""
    p = tmp_path / (name or src.name)
    p.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return p


def check_malformed(reader, src, tmp_path, case):
    """``reader`` on ``src`` with ``old`` replaced by ``new`` raises a ParseError at ``line``.

    ``case`` is ``(old, new, line, fragment)``; the message must match ``fragment`` and name the file.
    """
    old, new, line, fragment = case
    text = src.read_text()
    assert old in text
    p = variant(tmp_path, src, text.replace(old, new, 1))
    with pytest.raises(ParseError, match=fragment) as info:
        reader(p)
    assert info.value.path == str(p)
    assert info.value.line == line, str(info.value)
    assert str(p) in str(info.value)


def mutate(data, rng):
    """Up to three random byte or line edits of ``data`` (deletions, insertions, swaps, truncation)."""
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


def check_fuzzed(reader, src, tmp_path, n=300):
    """``reader`` on ``n`` seeded mutations of ``src``: a ParseError naming the file, or a sane table."""
    rng = np.random.default_rng(20260320)
    original = src.read_bytes()
    p = tmp_path / src.name
    outcomes = {"ok": 0, "parse_error": 0}
    for _ in range(n):
        p.write_bytes(mutate(original, rng))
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
    assert outcomes["parse_error"] > n // 3
