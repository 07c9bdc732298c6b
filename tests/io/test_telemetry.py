"""Telemetry CSV writers: header block, exact float round trip, shape errors."""

import numpy as np
import pytest

from boresight.errors import InputError, ParseError
from boresight.frames.time import Epoch
from boresight.io.telemetry import read_telemetry_csv, write_star_trackers_csv, write_telescope_stars_csv

EPOCH = Epoch.from_iso("2026-03-20T00:00:00Z")


def test_star_tracker_round_trip_exact(tmp_path, rng):
    n = 50
    t = np.arange(n) / 8.0
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    flags = rng.integers(0, 8, size=n)
    p = write_star_trackers_csv(
        tmp_path / "st.csv", EPOCH, t, np.arange(n) % 4, q, flags == 0, flags, head_names=["A", "B", "C", "D"]
    )
    h, cols = read_telemetry_csv(p)
    assert h["format"] == "boresight-star-trackers-csv"
    assert h["trackers"] == "0=A 1=B 2=C 3=D"
    assert h["epoch"] == "2026-03-20T00:00:00.000000000Z"
    assert h["time_scale"] == "UTC"
    assert np.array_equal(cols["t_s"], t)
    assert np.array_equal(np.stack([cols[k] for k in ("q0", "q1", "q2", "q3")], -1), q)
    assert np.array_equal(cols["flags"], flags)
    assert np.array_equal(cols["valid"], (flags == 0).astype(int))


def test_telescope_round_trip_exact(tmp_path, rng):
    n = 20
    cols_in = (
        np.sort(rng.uniform(0, 100, n)),
        rng.integers(0, 5, n),
        rng.uniform(0, 2048, n),
        rng.normal(size=n),
        rng.uniform(5, 9.5, n),
    )
    p = write_telescope_stars_csv(tmp_path / "tel.csv", EPOCH, *cols_in)
    h, cols = read_telemetry_csv(p)
    assert h["format"] == "boresight-telescope-stars-csv"
    assert h["records"] == "20"
    for name, x in zip(("t_s", "chip", "column_px", "drift_px", "mag"), cols_in, strict=True):
        assert np.array_equal(cols[name], x)


def test_shape_errors_and_parse_errors(tmp_path):
    with pytest.raises(InputError, match="expected t_s"):
        write_star_trackers_csv(tmp_path / "x.csv", EPOCH, [0.0], [0], np.zeros((2, 4)), [True], [0])
    bad = tmp_path / "bad.csv"
    bad.write_text("# format: x\nt_s,chip\n1.0\n", encoding="utf-8")
    with pytest.raises(ParseError, match="expected 2 fields"):
        read_telemetry_csv(bad)
