"""Readers of ground_points.csv and ground_transits.csv: one ParseError naming file, line and field."""

import functools

import numpy as np
import pytest

from boresight.constants import DEG
from boresight.errors import ParseError
from boresight.frames import Epoch
from boresight.io.ground_files import (
    read_ground_points,
    read_ground_transits,
    write_ground_points_csv,
    write_ground_transits_csv,
)
from boresight.simulation.ground_points import GroundRegistrations, ReferencePoints

EPOCH = Epoch.from_iso("2026-03-20T00:00:00", "UTC")


def _files(tmp_path):
    pts = ReferencePoints(
        id=np.array([3, 7, 11]), lat=np.array([1.0, 1.1, -0.5]) * DEG,
        lon=np.array([143.0, 143.1, 359.0]) * DEG, height=np.array([0.0, 12.5, -3.25]),
    )  # fmt: skip
    reg = GroundRegistrations(
        point_index=np.array([1, 0]), point_id=np.array([7, 3]), t_s=np.array([3791.25, 3795.5]),
        chip=np.array([0, 4]), column_px=np.array([12.5, 2000.0]), drift_px=np.array([-0.5, 0.25]),
        sigma_rad=0.0, truth=None,
    )  # fmt: skip
    p = write_ground_points_csv(tmp_path / "ground_points.csv", pts, position_sigma_m=0.3)
    t = write_ground_transits_csv(
        tmp_path / "ground_transits.csv", EPOCH, reg, centroid_sigma_arcsec=0.3, drift_sigma_px=0.02,
        line_period_s=2.5e-4, chip_columns=(2048,) * 5, tdi_stages=128,
    )  # fmt: skip
    return pts, reg, p, t


def test_round_trip_exact(tmp_path):
    pts, reg, p, t = _files(tmp_path)
    gp = read_ground_points(p)
    assert np.array_equal(gp.points.id, pts.id)
    assert np.array_equal(gp.points.height, pts.height)
    assert np.allclose(gp.points.lat, pts.lat, rtol=1e-15, atol=0)
    gt = read_ground_transits(t, chip_columns=(2048,) * 5, tdi_stages=128)
    assert np.array_equal(gt.t_s, reg.t_s)
    assert np.array_equal(gt.point_id, reg.point_id)
    r = gt.registrations(gp)
    assert np.array_equal(r.point_index, reg.point_index)
    assert r.sigma_rad > 0
    assert len(r) == 2


def _edit(path, old, new):
    path.write_text(path.read_text().replace(old, new, 1))


@pytest.mark.parametrize(
    ("which", "old", "new", "field", "line"),
    [
        ("p", "id,height_m,lat_deg,lon_deg", "id,height,lat_deg,lon_deg", "column 2", 6),
        ("p", "\n7,12.5,", "\n3,12.5,", "id", 8),
        ("p", "1.1,", "91.0,", "lat_deg", 8),
        ("p", "# records: 3", "# records: 4", "records", 5),
        ("p", "# position_sigma_m: 0.3", "# position_sigma_m: x", "position_sigma_m", 4),
        ("t", "3795.5,4,", "3790.5,4,", "t_s", 14),
        ("t", ",7\n", ",3\n", "point_id", 14),
        ("t", "2000.0", "2048.0", "column_px", 14),
        ("t", "# tdi_stages: 128", "# tdi_stages: 64", "tdi_stages", 10),
        ("t", "# unused", "", None, None),
    ],
)
def test_defects_are_parse_errors(tmp_path, which, old, new, field, line):
    _pts, _reg, p, t = _files(tmp_path)
    path = p if which == "p" else t
    if old == "# unused":
        _edit(path, "# format_version: 1\n", "# format_version: 1\n# colour: red\n")
        field, line = "colour", 3
    else:
        _edit(path, old, new)
    if which == "p":
        reader = read_ground_points
    else:
        reader = functools.partial(read_ground_transits, chip_columns=(2048,) * 5, tdi_stages=128)
    with pytest.raises(ParseError) as err:
        reader(path)
    assert err.value.field == field
    assert err.value.line == line
    assert str(path) in str(err.value)


def test_unknown_point_id(tmp_path):
    _pts, _reg, p, t = _files(tmp_path)
    _edit(t, ",7\n", ",8\n")
    gt = read_ground_transits(t)
    with pytest.raises(ParseError, match="point_id 8") as err:
        gt.registrations(read_ground_points(p))
    assert err.value.line == 13
    assert err.value.field == "point_id"
