"""Seeded mutation fuzzing of the validating readers (docs/reliability.md §23: the parsers are fuzzed).

Each case mutates a valid file (delete / duplicate / swap characters and lines, insert garbage,
truncate, change digits; one to three mutations stacked) and asserts that the reader either
succeeds, with consistent accounting, or raises :class:`ParseError`, never another exception.
"""

import pathlib

import numpy as np
import pytest

from boresight.errors import ParseError
from boresight.io.readers import read_instrument, read_star_trackers, read_telescope_stars

DATA = pathlib.Path(__file__).parent / "data"
N_CASES = 320
GARBAGE = [
    b",",
    b"#",
    b"# ",
    b":",
    b"\n",
    b"\r",
    b"\r\n",
    b"\x00",
    b"\xff",
    b"\xef\xbb\xbf",
    b"nan",
    b"-inf",
    b"1e999",
    b"-1e-400",
    b"9" * 30,
    b"-",
    b".",
    b"e",
    b" ",
    b"\t",
    b"0",
    b"1",
    b'"',
    b"[",
    b"]",
    b"=",
    b"[[",
    b"{",
    b"\\u0000",
    "é".encode(),
    b"# records: 3\n",
    b"0.0,0,1.0,0.0,0.0,0.0,1,0\n",
]


def _lines(data):
    return data.split(b"\n")


def mutate(data, rng):
    """One to three seeded mutations of ``data`` (bytes)."""
    for _ in range(int(rng.integers(1, 4))):
        op = int(rng.integers(0, 9))
        n = len(data)
        if n == 0:
            return data
        i = int(rng.integers(0, n))
        if op == 0:  # delete a character
            data = data[:i] + data[i + 1 :]
        elif op == 1:  # duplicate a character
            data = data[: i + 1] + data[i:]
        elif op == 2 and n > 1:  # swap two characters
            j = int(rng.integers(0, n))
            b = bytearray(data)
            b[i], b[j] = b[j], b[i]
            data = bytes(b)
        elif op == 3:  # insert garbage
            data = data[:i] + GARBAGE[int(rng.integers(0, len(GARBAGE)))] + data[i:]
        elif op == 4:  # truncate
            data = data[:i]
        elif op in (5, 6, 7):  # delete, duplicate or swap lines
            lines = _lines(data)
            k = int(rng.integers(0, len(lines)))
            if op == 5:
                del lines[k]
            elif op == 6:
                lines.insert(k, lines[k])
            else:
                m = int(rng.integers(0, len(lines)))
                lines[k], lines[m] = lines[m], lines[k]
            data = b"\n".join(lines)
        else:  # change a digit
            digits = [k for k, c in enumerate(data) if 48 <= c <= 57]
            if digits:
                k = digits[int(rng.integers(0, len(digits)))]
                data = data[:k] + bytes([48 + int(rng.integers(0, 10))]) + data[k + 1 :]
    return data


def _check_accounting(acc):
    assert acc.n_in == acc.n_used + sum(acc.rejected.values())
    assert acc.n_used >= 0
    assert all(v >= 0 for v in acc.rejected.values())


def _fuzz(tmp_path, source, name, read, seed):
    base = source.read_bytes()
    rng = np.random.default_rng(seed)
    outcomes = {"ok": 0, "parse_error": 0}
    p = tmp_path / name
    for _ in range(N_CASES):
        p.write_bytes(mutate(base, rng))
        try:
            result = read(p)
        except ParseError as exc:
            assert exc.path == str(p)  # noqa: PT017 (a loop of cases, not one raise)
            outcomes["parse_error"] += 1
        else:
            outcomes["ok"] += 1
            acc = getattr(result, "accounting", None)
            if acc is not None:
                _check_accounting(acc)
    return outcomes


@pytest.fixture(scope="module")
def instrument():
    return read_instrument(DATA / "instrument_small.toml")


@pytest.mark.parametrize(("sort", "dedupe"), [(False, False), (True, True)])
def test_fuzz_star_trackers(tmp_path, instrument, sort, dedupe):
    def read(p):
        d = read_star_trackers(p, sort=sort, dedupe=dedupe, instrument=instrument)
        for h in d.heads:
            _check_accounting(h.accounting)
            assert np.all(np.diff(h.t_s) > 0)
            assert np.all(np.abs(np.linalg.norm(h.q_TI, axis=1) - 1.0) <= 1e-6)
        return d

    out = _fuzz(tmp_path, DATA / "star_trackers_small.csv", "star_trackers.csv", read, seed=101 + sort)
    assert out["parse_error"] > 0  # the mutations do reach the validation


def test_fuzz_telescope_stars(tmp_path):
    def read(p):
        return read_telescope_stars(p, sort=True, dedupe=True, chip_columns=(100, 100), tdi_stages=16)

    out = _fuzz(tmp_path, DATA / "telescope_stars_small.csv", "telescope_stars.csv", read, seed=202)
    assert out["parse_error"] > 0


def test_fuzz_instrument(tmp_path):
    out = _fuzz(tmp_path, DATA / "instrument_small.toml", "instrument.toml", read_instrument, seed=303)
    assert out["parse_error"] > 0
