"""The failed-identification message: the focal length checked against the TDI line period."""

from types import SimpleNamespace

import pytest

from boresight.constants import DEG
from boresight.jobs.calibrate.stages import _unit_hints

LINE_PERIOD_S = 0.00859436692696235  # 4 m, 9 µm, 0.015°/s


def _hints(focal_length_m, pixel_pitch_m=9e-6):
    tel = SimpleNamespace(
        focal_length_m=focal_length_m, pixel_pitch_m=pixel_pitch_m, line_period_s=LINE_PERIOD_S
    )
    run = SimpleNamespace(instrument=SimpleNamespace(path="instrument.toml", telescope=tel))
    return _unit_hints(run, SimpleNamespace(scan_rate_rad_s=0.015 * DEG))


@pytest.mark.parametrize(
    ("focal_length_m", "pitch", "phrase"),
    [
        (4.0, 9e-6, None),
        (4.2, 9e-6, None),  # within 10 %: no hint
        (4000.0, 9e-6, "focal_length_m = 4000 looks like mm, not m"),
        (0.004, 9e-6, "1000 times smaller"),
        (4.0, 9e-3, "1000 times smaller"),
        (6.0, 9e-6, "disagrees with the 4 m"),
    ],
)
def test_unit_hints(focal_length_m, pitch, phrase):
    hints = _hints(focal_length_m, pitch)
    if phrase is None:
        assert hints == []
    else:
        (h,) = hints
        assert phrase in h
        assert "instrument.toml" in h
