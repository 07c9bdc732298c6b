"""Validating readers of the telemetry CSV files: stage 1 of calibrate, "load and account".

:func:`read_star_trackers` and :func:`read_telescope_stars` read the files that
:mod:`boresight.io.telemetry` writes (formats: ``docs/formats.md``) and refuse anything else with one
:class:`~boresight.errors.ParseError` naming file, line, field and text (RELIABILITY 1-3, 8, 23-24;
text rules in :mod:`boresight.io._lexing`). What they accept is accounted: for every stream
``n_in = n_used + Σ rejected[reason]`` (:class:`StreamAccounting`), and repairs that keep a record
(renormalised quaternions, undone sign flips, reordered records) are counted beside.

This module is the public entry point; the code lives by concept in

* :mod:`boresight.io.star_tracker_reader`: ``star_trackers.csv`` (per head: signs, outliers,
  excluded intervals; the rules are in its docstring),
* :mod:`boresight.io.telescope_reader`: ``telescope_stars.csv``,
* :mod:`boresight.io._telemetry_common`: what both share (header declarations, record count,
  time order and repeats, :class:`StreamAccounting`).
"""

from ._telemetry_common import MAX_T_S, TIME_SCALES, StreamAccounting
from .star_tracker_reader import (
    FLAG_ORDER,
    HEAD_REASONS,
    HEAD_REPAIRS,
    ST_FRAMES,
    ExcludedInterval,
    HeadData,
    StarTrackerData,
    read_star_trackers,
)
from .telescope_reader import TELESCOPE_FRAMES, TelescopeData, read_telescope_stars

__all__ = [
    "FLAG_ORDER",
    "HEAD_REASONS",
    "HEAD_REPAIRS",
    "MAX_T_S",
    "ST_FRAMES",
    "TELESCOPE_FRAMES",
    "TIME_SCALES",
    "ExcludedInterval",
    "HeadData",
    "StarTrackerData",
    "StreamAccounting",
    "TelescopeData",
    "read_star_trackers",
    "read_telescope_stars",
]
