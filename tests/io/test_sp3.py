"""SP3-c/d reader: the published format examples read back exactly, the table in I, derived
velocities' accuracy, strict errors and seeded fuzzing (only ParseError)."""

import pathlib
from dataclasses import replace

import erfa
import numpy as np
import pytest

from boresight.errors import ParseError
from boresight.frames.earth import gcrs_from_itrs, itrs_from_gcrs
from boresight.frames.eop import EarthOrientation
from boresight.frames.orbit import KeplerOrbit
from boresight.frames.time import Epoch
from boresight.io.sp3 import read_sp3, read_sp3_file, sp3_ephemeris

from .test_readers_fuzz import mutate

DATA = pathlib.Path(__file__).parent / "data" / "sp3"
SP3D = DATA / "example-d-1.sp3"
SP3C = DATA / "example-c-2.sp3"
UM = 1e-6


def test_sp3d_published_example_reads_back_exactly():
    f = read_sp3_file(SP3D)
    assert (f.version, f.has_velocity, f.time_system, f.coordinate_system) == ("d", False, "GPS", "WGS84")
    assert (f.orbit_type, f.agency, f.data_used, f.file_type) == ("BCT", "MGEX", "ORBIT", "M")
    assert len(f.satellites) == 140
    assert f.satellites[:2] == ("G01", "G02")
    assert f.satellites[-1] == "S38"
    assert f.interval_s == 900.0
    assert len(f.comments) == 5
    assert f.epoch_fields.shape == (3, 6)
    np.testing.assert_array_equal(f.epoch_fields[2], [2013, 4, 3, 23, 45, 0.0])
    assert f.sat[0] == "G01"
    np.testing.assert_array_equal(f.r_km[0], [5783.206741, -18133.044484, -18510.756016])
    assert f.clock_us[0] == 12.734450
    assert f.sat[-1] == "S38"
    np.testing.assert_array_equal(f.r_km[-1], [-12549.851291, -40249.647004, -4.471664])
    k = int(np.flatnonzero((f.sat == "G01") & (f.epoch_index == 1))[0])
    np.testing.assert_array_equal(f.r_km[k], [0.0, 0.0, 0.0])  # the "bad or absent" record
    assert f.line[0] == 33


def test_sp3c_published_example_with_velocities_reads_back_exactly():
    with pytest.raises(ParseError, match="declares 192 epochs") as exc:
        read_sp3_file(SP3C)  # the published example is abridged: 2 of its 192 epochs
    assert exc.value.line == 1
    f = read_sp3_file(SP3C, check_epoch_count=False)
    assert (f.version, f.has_velocity, f.time_system, f.coordinate_system) == ("c", True, "GPS", "IGS97")
    assert len(f.satellites) == 26
    np.testing.assert_array_equal(f.r_km[1], [-12593.593500, 10170.327650, -20354.534400])
    np.testing.assert_array_equal(f.v_dm_s[1], [-9481.923808, -25832.652567, -7277.160056])
    assert f.flags[1][4] == "M"  # manoeuvre flag, column 79
    last = int(np.flatnonzero(f.sat == "G31")[-1])
    assert f.flags[last] == " P   P"  # clock predicted (column 76), orbit predicted (column 80)
    np.testing.assert_array_equal(f.v_dm_s[last], [-16984.306646, -2424.913336, -23969.277677])


def test_sp3_rejections_are_counted():
    t = read_sp3(SP3D, "G02")
    acc = t.metadata["accounting"]
    assert (acc.n_in, acc.n_used) == (3, 2)
    assert dict(acc.rejected) == {  # 23:45 after a gap
        "bad_position": 0,
        "bad_velocity": 0,
        "implausible_radius": 0,
        "implausible_speed": 0,
        "isolated": 1,
    }
    with pytest.raises(ParseError, match=r"G01: 0 usable records of 3.*'bad_position': 1"):
        read_sp3(SP3D, "G01")
    f = read_sp3_file(SP3C, check_epoch_count=False)
    with pytest.raises(ParseError, match="'bad_position': 2"):
        sp3_ephemeris(f, "G06", max_gap_s=np.inf)
    t = sp3_ephemeris(f, "G01", max_gap_s=np.inf)
    assert t.metadata["orbit_predicted"] == 1
    with pytest.raises(ParseError, match="not in the file"):
        sp3_ephemeris(f, "L01")


def test_sp3_table_is_the_file_rotated_to_gcrs_with_the_given_eop():
    f = read_sp3_file(SP3C, check_epoch_count=False)
    eop = EarthOrientation([52128.0, 52131.0], [-0.12, -0.13], [0.10, 0.11], [0.42, 0.43], method="linear")
    t = sp3_ephemeris(f, "G02", eop=eop, max_gap_s=np.inf)
    assert t.epoch.scale == "TAI"
    # independent: erfa.c2t06a at the first epoch, GPS = TAI − 19 s
    tai1, tai2 = erfa.dtf2d("TAI", 2001, 8, 8, 0, 0, 19.0)
    tt1, tt2 = erfa.taitt(tai1, tai2)
    utc1, utc2 = erfa.taiutc(tai1, tai2)
    dut1, xp, yp = eop.at(Epoch(float(utc1), float(utc2), "UTC"))
    ut11, ut12 = erfa.utcut1(utc1, utc2, float(dut1))
    C_EI = erfa.c2t06a(tt1, tt2, ut11, ut12, float(xp), float(yp))
    r_E = np.array([-12593.593500, 10170.327650, -20354.534400]) * 1000.0
    assert np.linalg.norm(t.r_I[0] - C_EI.T @ r_E) < 1.0 * UM
    v_E = np.array([-9481.923808, -25832.652567, -7277.160056]) * 0.1
    _, v_I = gcrs_from_itrs(t.epoch, 0.0, r_E, v_E, **eop.earth_kwargs(t.epoch, 0.0))
    np.testing.assert_allclose(t.v_I[0], v_I, atol=1e-9)
    assert "finals" not in t.metadata["eop"]
    assert "EOP from arrays" in t.metadata["eop"]
    t0 = sp3_ephemeris(f, "G02", max_gap_s=np.inf)
    assert t0.metadata["eop"].startswith("none")
    # zero EOP: 0.12 s of Earth rotation at 16 200 km from the axis is ~140 m, ± ~55 m of polar motion
    rho = np.hypot(r_E[0], r_E[1])
    expected = 7.292115e-5 * abs(float(dut1)) * rho
    polar = np.hypot(xp, yp) * np.linalg.norm(r_E)
    assert abs(np.linalg.norm(t0.r_I[0] - t.r_I[0]) - expected) < polar + 1.0


def _write_sp3(path, epoch, t_s, r_E_m, sat="L01", time_system="GPS"):
    """A minimal SP3-d 'P' file (test helper) of one satellite from ITRS positions [m]."""
    jd1, jd2 = epoch.jd(t_s, epoch.scale)
    step = float(t_s[1] - t_s[0])
    y, mo, d, fd = erfa.jd2cal(jd1[0], jd2[0])
    mjd = round(float(jd1[0] - 2400000.5 + jd2[0] - fd))
    sod = fd * 86400.0
    sow = ((mjd - 44244) % 7) * 86400.0 + sod
    week = (mjd - 44244) // 7
    h, mi, s = int(sod // 3600), int(sod % 3600 // 60), sod % 60

    def cal(j1, j2):
        yy, mm, dd, hmsf = erfa.d2dtf("TT", 8, j1, j2)
        h_, m_, s_, f_ = (int(x) for x in hmsf)
        return f"{int(yy):4d} {int(mm):2d} {int(dd):2d} {h_:2d} {m_:2d} {s_:2d}.{f_:08d}"

    out = [
        f"#dP{int(y):4d} {int(mo):2d} {int(d):2d} {h:2d} {mi:2d} {s:11.8f} {len(t_s):7d}"
        " ORBIT IGS20 FIT  TST",
        f"## {week:4d} {sow:15.8f} {step:14.8f} {mjd:5d} {fd:15.13f}",
        f"+    1   {sat}" + "  0" * 16,
    ]
    out += ["+        " + "  0" * 17] * 4
    out += ["++         0" + "  0" * 16] + ["++       " + "  0" * 17] * 4
    out += [f"%c L  cc {time_system:3s} ccc cccc cccc cccc cccc ccccc ccccc ccccc ccccc"]
    out += ["%c cc cc ccc ccc cccc cccc cccc cccc ccccc ccccc ccccc ccccc"]
    out += ["%f  1.2500000  1.025000000  0.00000000000  0.000000000000000"] * 2
    out += ["%i    0    0    0    0      0      0      0      0         0"] * 2
    out += ["/* test orbit"]
    for k in range(len(t_s)):
        out.append("*  " + cal(jd1[k], jd2[k]))
        x, yv, z = r_E_m[k] / 1000.0
        out.append(f"P{sat}{x:14.6f}{yv:14.6f}{z:14.6f}{999999.999999:14.6f}")
    out.append("EOF")
    path.write_text("\n".join(out) + "\n")


@pytest.mark.parametrize(
    ("a_m", "step_s", "v_tol", "r_tol"),
    [(6_853_137.0, 60.0, 5e-4, 4e-3), (26_560_000.0, 900.0, 1e-4, 8e-3)],
    ids=["LEO-475km-60s", "GNSS-900s"],
)
def test_derived_velocities_accuracy(tmp_path, a_m, step_s, v_tol, r_tol):
    """P-only files: velocities from the Lagrange derivative; positions rounded to 1 mm by the format."""
    epoch = Epoch.from_iso("2024-01-01T00:00:00", "TAI")
    orbit = KeplerOrbit(epoch, a_m, 0.001, np.radians(97.4), 0.3, 0.2, 0.1)
    t = step_s * np.arange(41)
    r_I, _ = orbit.position_velocity_I(t)
    r_E = itrs_from_gcrs(epoch, t, r_I)
    gps = Epoch(epoch.jd1, epoch.jd2 - 19.0 / 86400.0, "TAI")  # calendar of GPS time = TAI − 19 s
    p = tmp_path / "orbit.sp3"
    _write_sp3(p, gps, t, r_E)
    table = read_sp3(p, "L01")
    assert table.epoch.seconds_until(epoch) == pytest.approx(0.0, abs=1e-6)
    assert table.metadata["velocity_source"].startswith("derived")
    assert table.metadata["clock_unknown"] == 41
    _, v_true = orbit.position_velocity_I(table.t_s)
    dv = np.linalg.norm(table.v_I - v_true, axis=1)
    tq = step_s * (np.arange(40) + 0.5)
    r_q, _ = table.position_velocity_I(tq)
    dr = np.linalg.norm(r_q - orbit.position_velocity_I(tq)[0], axis=1)
    assert dv.max() < v_tol  # the ends (stencil shifted inward)
    assert dr.max() < r_tol
    assert dv[5:-5].max() < 3e-5  # inside the table (module docstring: 1.6e-5 and 1.5e-6 m/s)
    assert dr[5:-5].max() < 1e-3  # the format's 1 mm rounding


@pytest.mark.parametrize(
    ("line", "col", "text", "field"),
    [
        (2, 40, "56386", "MJD"),
        (2, 4, "1735", "GPS week"),
        (21, 10, "TAI", None),  # another time system, same calendar: accepted
        (33, 2, "X01", "satellite"),
        (33, 6, "58x3", "x (km)"),
        (21, 10, "GLO", "time system"),
        (1, 33, "      2", "number of epochs"),
    ],
)
def test_sp3_malformed_fields_name_line_and_field(tmp_path, line, col, text, field):
    lines = SP3D.read_text().split("\n")
    s = lines[line - 1]
    lines[line - 1] = s[: col - 1] + text + s[col - 1 + len(text) :]
    p = tmp_path / "bad.sp3"
    p.write_text("\n".join(lines))
    if field is None:
        assert read_sp3_file(p).time_system == "TAI"
        return
    with pytest.raises(ParseError) as exc:
        read_sp3_file(p)
    assert exc.value.field == field
    assert exc.value.path == str(p)
    assert exc.value.line in (line, 1)


def test_sp3_utc_epochs_count_the_leap_second():
    f = read_sp3_file(SP3D)
    fields = np.array([[2016, 12, 31, 23, 59, 0.0], [2016, 12, 31, 23, 59, 60.5], [2017, 1, 1, 0, 1, 0.0]])
    utc = replace(f, time_system="UTC", epoch_fields=fields)
    t = sp3_ephemeris(utc, "G02", max_gap_s=np.inf)
    np.testing.assert_allclose(t.t_s, [0.0, 60.5, 121.0], atol=1e-6)
    assert t.epoch.scale == "UTC"
    assert t.epoch.iso(3) == "2016-12-31T23:59:00.000Z"


def test_sp3_impossible_date_is_a_parse_error(tmp_path):
    p = tmp_path / "bad.sp3"
    p.write_text(SP3D.read_text().replace("*  2013  4  3 23 45", "*  2013  4 31 23 45"))
    with pytest.raises(ParseError, match="invalid calendar date 2013-04-31") as exc:
        read_sp3_file(p)
    assert exc.value.field == "epoch day"


def test_sp3_truncated_file_is_refused(tmp_path):
    p = tmp_path / "cut.sp3"
    p.write_text("\n".join(SP3D.read_text().split("\n")[:-3]) + "\n")
    with pytest.raises(ParseError, match="no 'EOF' line"):
        read_sp3_file(p)


@pytest.mark.parametrize(("source", "sat", "seed"), [(SP3D, "G02", 11), (SP3C, "G01", 12)])
def test_fuzz_sp3_only_parse_errors(tmp_path, source, sat, seed):
    """150 seeded mutations of each published example (300 files): success or ParseError only."""
    base = source.read_bytes()
    rng = np.random.default_rng(seed)
    p = tmp_path / "fuzz.sp3"
    outcomes = {"ok": 0, "parse_error": 0}
    for _ in range(150):
        p.write_bytes(mutate(base, rng))
        try:
            table = read_sp3(p, sat, check_epoch_count=False, max_gap_s=np.inf)
        except ParseError as exc:
            assert exc.path == str(p)  # noqa: PT017 (a loop of cases, not one raise)
            outcomes["parse_error"] += 1
        else:
            outcomes["ok"] += 1
            acc = table.metadata["accounting"]
            assert acc.n_in == acc.n_used + sum(acc.rejected.values())
            assert np.all(np.isfinite(table.r_I))
    assert outcomes["parse_error"] > 0
    assert outcomes["ok"] > 0
