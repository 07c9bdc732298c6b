"""Tracker gaps: the same split as the cluster stage's long runs and the smoother's segments."""

import numpy as np

from boresight.calibration.cluster_model import gap_intervals, long_runs, tracker_gaps

DT = 0.125  # 8 Hz


def _times():
    t = np.arange(0.0, 100.0, DT)
    ok = np.ones(t.size, dtype=bool)
    ok[(t > 20.0) & (t < 30.0)] = False  # the head reported invalid for 10 s
    keep = (t < 60.0) | (t > 75.0)  # a telemetry gap of 15 s
    return t[keep], ok[keep]


def test_gap_intervals_split_where_long_runs_splits():
    t, ok = _times()
    gaps = gap_intervals(t, ok, 1.0)
    assert gaps == ((20.0, 30.0), (59.875, 75.125))
    # long_runs with a one-sample window keeps every ok sample: the gaps are between its runs
    assert np.array_equal(long_runs(t, ok, 1.0, 1), ok)
    # a step at the threshold itself is no gap
    assert gap_intervals(np.array([0.0, 1.0, 2.0]), np.ones(3, bool), 1.0) == ()
    assert gap_intervals(np.array([0.0, 1.5]), np.ones(2, bool), 1.0) == ((0.0, 1.5),)
    assert gap_intervals(t, np.zeros(t.size, bool), 1.0) == ()


def test_tracker_gaps_rows():
    t, ok = _times()
    segments = ((0, 10, 0.0, 40.0), (11, 20, 70.0, 99.875))
    other_t = np.arange(0.0, 50.0, DT)
    g = tracker_gaps(
        segments, [(0, "ST1", t, ok), (1, "ST2", other_t, np.ones(other_t.size, bool))], max_gap=1.0
    )
    assert g["threshold_s"] == 1.0
    h0, h1 = g["heads"]
    assert (h0["head"], h0["name"], h0["n_gaps"]) == (0, "ST1", 2)
    assert [r["records_inside"] for r in h0["gaps"]] == [79, 0]  # flagged records, then none
    assert h0["total_s"] == 10.0 + 15.25
    assert (h1["n_gaps"], h1["first_s"], h1["last_s"]) == (0, 0.0, 49.875)
    (c,) = g["cluster"]
    assert (c["start_s"], c["end_s"], c["duration_s"]) == (40.0, 70.0, 30.0)
    assert c["heads_with_data"] == [0, 1]  # ST1 to 59.875 s, ST2 to 49.875 s
    assert c["heads"] == []
