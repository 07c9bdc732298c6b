"""Scenario texts that several test modules simulate (one copy each, so that they stay alike).

Each is the full ``scenario.toml`` text; a module adds its own sections by concatenation (TOML tables
may follow in any order). Tests compare the written ``scenario.toml`` with these strings byte for
byte, so they are kept exactly as they are.
"""

SMALL = """
[scenario]
name = "small"
seed = 7
[scan]
duration_s = 120.0
reference_time_s = 60.0
[cover]
open_s = [[0.0, 50.0], [70.0, 120.0]]
[truth]
attitude_rate_hz = 2.0
"""
"""120 s of scan with a cover gap (50-70 s) and the truth at 2 Hz: the simulator and reader tests."""

SHORT = """
[scenario]
name = "short-test"
seed = 5
[scan]
duration_s = 200.0
reference_time_s = 100.0
[cover]
open_s = [[0.0, 200.0]]
[catalog]
faint_extension = true
faint_mag_limit = 11.0
"""
"""200 s, one open-cover segment, synthetic faint stars to G = 11: the fast calibration runs."""
