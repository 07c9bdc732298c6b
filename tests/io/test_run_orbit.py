"""The orbit of a run directory in other forms: an OEM of a wider span, SP3, a TLE; each calibrates.

A simulated ``paper-acac`` run is rewritten with each orbit form and calibrated; q_VA is compared
with the original's. The orbit enters calibrate only through the orbital aberration (v/c ≈ 2.5e-5
rad), so a velocity error δv moves q_VA by at most δv/c: 3e-9 rad per m/s.
"""

import json
import math

import numpy as np
import pytest

from boresight.attitude import compose, conj, rotvec_from_quat
from boresight.errors import ParseError
from boresight.frames.earth import itrs_from_gcrs
from boresight.frames.ephemeris_table import EphemerisTable, tabulate
from boresight.frames.oem import write_oem
from boresight.frames.orbit import TLEOrbit, teme_to_gcrs_matrix
from boresight.io.run_orbit import read_run_orbit, read_tle_file
from boresight.io.run_reader import read_run
from boresight.jobs.calibrate.pipeline import run_stages
from boresight.jobs.simulate import simulate_to_dir
from boresight.simulation.scenario import load_scenario
from boresight.simulation.world import build_world

from .test_sp3 import _write_sp3

WIDE_S = 3600.0
STEP_S = 10.0


@pytest.fixture(scope="module")
def acac(tmp_path_factory):
    run = tmp_path_factory.mktemp("run_orbit") / "run"
    simulate_to_dir("paper-acac", run)
    world = build_world(load_scenario("paper-acac"))
    q_VA = run_stages(run).estimates["direct"].q
    return run, world, q_VA


def _copy_without_orbit(src, dst):
    dst.mkdir()
    for p in src.iterdir():
        if p.is_file() and not p.name.startswith("orbit.") and p.name != "truth.json":
            (dst / p.name).write_bytes(p.read_bytes())
    return dst


def _angle(q_a, q_b):
    return float(np.linalg.norm(rotvec_from_quat(compose(q_a, conj(q_b)))))


def _wide_table(world, t0_s=-WIDE_S, t1_s=1000.0 + WIDE_S):
    """The simulated orbit sampled every 10 s over [t0, t1] run seconds, its epoch at the first sample."""
    t = np.arange(round(t0_s / STEP_S), round(t1_s / STEP_S) + 1) * STEP_S
    r, v = world.orbit.position_velocity_I(t)
    return EphemerisTable(world.epoch + float(t[0]), t - t[0], r, v)


def test_oem_with_a_wider_span_calibrates_to_the_same_q_VA(acac, tmp_path):
    run, world, q_VA = acac
    d = _copy_without_orbit(run, tmp_path / "run")
    write_oem(d / "orbit.oem", _wide_table(world), creation_date=world.epoch.iso(3), object_name="wide")
    data = read_run(d)
    meta = data.orbit.metadata
    assert meta["orbit_source"] == "oem"
    assert meta["epoch_shift_s"] == pytest.approx(-WIDE_S, abs=1e-9)
    assert meta["samples_in_file"] == 821
    assert meta["samples_used"] < 120  # the part needed: the run plus the stencil on each side
    assert data.orbit.epoch == data.epoch
    # the table is the original one on the samples the run uses
    orig = read_run(run).orbit
    t = np.linspace(0.0, 1000.0, 2001)
    np.testing.assert_allclose(
        data.orbit.position_velocity_I(t)[1], orig.position_velocity_I(t)[1], atol=1e-6
    )
    err = _angle(run_stages(d).estimates["direct"].q, q_VA)
    assert err <= 1e-9  # measured: 1.4e-13 rad (the same samples, to the OEM's 17 digits)


def test_oem_not_covering_the_run_is_refused_with_the_spans(acac, tmp_path):
    run, world, _ = acac
    d = _copy_without_orbit(run, tmp_path / "run")
    write_oem(d / "orbit.oem", _wide_table(world, -WIDE_S, 500.0), creation_date=world.epoch.iso(3))
    with pytest.raises(
        ParseError, match=r"covers t_s -3600\.000 \.\. 500\.000 s .* needs 0\.000 \.\. 999\.875 s"
    ) as e:
        read_run(d)
    assert "orbit.oem" in str(e.value)


def test_sp3_of_the_same_ephemeris_calibrates_to_the_same_q_VA(acac, tmp_path):
    run, world, q_VA = acac
    d = _copy_without_orbit(run, tmp_path / "run")
    tab = _wide_table(world, -6 * 3600.0, 1600.0)  # from 18:00 UTC: the test writer needs whole seconds
    r_E = itrs_from_gcrs(tab.epoch, tab.t_s, tab.r_I)  # zero EOP, as the reader without eop
    _write_sp3(d / "orbit.sp3", tab.epoch, tab.t_s, r_E, sat="L42", time_system="UTC")
    data = read_run(d)
    assert data.orbit.metadata["orbit_source"] == "sp3"
    assert data.orbit.metadata["velocity_source"] != "file"
    t = np.linspace(0.0, 1000.0, 2001)
    dv = np.linalg.norm(data.orbit.position_velocity_I(t)[1] - world.orbit.position_velocity_I(t)[1], axis=-1)
    assert dv.max() < 1e-3  # derived velocities of mm-rounded positions
    err = _angle(run_stages(d).estimates["direct"].q, q_VA)
    assert err <= 1e-10  # 20 µas; measured 5.1e-11 rad (velocities within 1e-3 m/s)


def _tle_of(world):
    """A TLE whose elements are the osculating TEME elements of the simulated orbit at the run epoch."""
    from sgp4.api import WGS72, Satrec
    from sgp4.exporter import export_tle

    r_I, v_I = world.orbit.position_velocity_I(0.0)
    C_IT = teme_to_gcrs_matrix(world.epoch, 0.0)
    r, v = C_IT.T @ r_I, C_IT.T @ v_I
    mu = 398600.8e9  # WGS72
    h = np.cross(r, v)
    inc = math.acos(h[2] / np.linalg.norm(h))
    node = np.cross([0.0, 0.0, 1.0], h)
    raan = math.atan2(node[1], node[0]) % (2 * math.pi)
    n_hat = node / np.linalg.norm(node)
    u = math.atan2(np.dot(np.cross(n_hat, r), h) / np.linalg.norm(h), np.dot(n_hat, r)) % (2 * math.pi)
    a = 1.0 / (2.0 / np.linalg.norm(r) - v @ v / mu)
    n_rad_min = math.sqrt(mu / a**3) * 60.0
    jd1, jd2 = world.epoch.jd(0.0, "UTC")
    sat = Satrec()
    sat.sgp4init(
        WGS72,
        "i",
        99999,
        float(jd1) + float(jd2) - 2433281.5,
        0.0,
        0.0,
        0.0,
        1e-7,
        0.0,
        inc,
        u,
        n_rad_min,
        raan,
    )
    return export_tle(sat)


def test_tle_calibrates_within_what_the_tle_error_implies(acac, tmp_path):
    run, world, q_VA = acac
    d = _copy_without_orbit(run, tmp_path / "run")
    l1, l2 = _tle_of(world)
    (d / "orbit.tle").write_text(f"# elements of the simulated orbit\nPAPER-ACAC\n{l1}\n{l2}\n")
    data = read_run(d)
    meta = data.orbit.metadata
    assert meta["orbit_source"] == "tle"
    assert abs(meta["tle_age_days"]) < 1e-6
    t = np.linspace(0.0, 1000.0, 201)
    direct = TLEOrbit(l1, l2, epoch=world.epoch).position_velocity_I(t)
    np.testing.assert_allclose(data.orbit.position_velocity_I(t)[0], direct[0], atol=1e-3)  # tabulation
    dv = np.linalg.norm(direct[1] - world.orbit.position_velocity_I(t)[1], axis=-1).max()
    assert dv < 100.0  # osculating elements read as sgp4 mean elements: tens of km and of m/s
    est = run_stages(d).estimates["direct"]
    err_V = rotvec_from_quat(compose(est.q, conj(q_VA)))
    # measured: 1.0e-7 rad in all (4.7e-8, -3.0e-8, 8.8e-8 rad about v1, v2, v3; sigma 16", 0.79",
    # 0.79"), for this TLE 53 km and 52 m/s off the simulated orbit
    assert np.all(np.abs(err_V[1:]) <= dv / 299_792_458.0)  # pointing axes: within δv/c
    assert abs(err_V[0]) <= 0.05 * math.sqrt(est.cov[0, 0])  # the roll: a small fraction of its σ
    assert np.linalg.norm(err_V) <= 1e-6


def test_tle_file_layouts(tmp_path):
    l1 = "1 25544U 98067A   08264.51782528 -.00002182  00000-0 -11606-4 0  2927"
    l2 = "2 25544  51.6416 247.4627 0006703 130.5360 325.0288 15.72125391563537"
    p = tmp_path / "orbit.tle"
    p.write_text(f"{l1}\n{l2}\n")
    assert read_tle_file(p) == (l1, l2)
    p.write_text(f"ISS (ZARYA)\n{l1}\n\n{l2}\n")
    assert read_tle_file(p) == (l1, l2)
    p.write_text(f"{l1}\n")
    with pytest.raises(ParseError, match="expected one TLE"):
        read_tle_file(p)
    p.write_text(f"{l2}\n{l1}\n")
    with pytest.raises(ParseError, match="line 1 must start"):
        read_tle_file(p)


def test_no_orbit_file_names_the_forms(acac, tmp_path):
    run, world, _ = acac
    d = _copy_without_orbit(run, tmp_path / "run")
    with pytest.raises(ParseError, match=r"orbit\.csv, orbit\.oem, orbit\.sp3, orbit\.tle"):
        read_run_orbit(d, world.epoch)


def test_table_of_the_run_epoch_is_unchanged(acac):
    run, _, _ = acac
    a = read_run(run).orbit
    assert a.metadata["epoch_shift_s"] == 0.0
    assert a.metadata["samples_used"] == a.metadata["samples_in_file"] == 101
    t = tabulate(a, [0.0, 1000.0])
    assert t.t_s[-1] == 1000.0


def test_calibrate_eop_puts_an_sp3_orbit_in_gcrs_and_says_so(acac, tmp_path):
    """``calibrate --eop``: an SP3 file written in ITRS with a real Earth orientation (UT1 − UTC =
    −0.35 s, polar motion 0.1-0.4") reads back onto the simulated GCRS orbit only with that series;
    result.json ``earth_orientation`` states the series, or the zero default and what it costs."""
    from boresight.cli import main
    from boresight.frames.eop import EarthOrientation

    run, world, q_VA = acac
    mjd0 = float(np.floor(world.epoch.jd(0.0, "UTC")[0] + world.epoch.jd(0.0, "UTC")[1] - 2400000.5))
    eop = EarthOrientation(
        mjd_utc=mjd0 + np.arange(-3.0, 4.0),
        dut1_s=np.full(7, -0.35),
        xp_arcsec=np.full(7, 0.12),
        yp_arcsec=np.full(7, 0.41),
        source="test series",
    )
    d = _copy_without_orbit(run, tmp_path / "run")
    tab = _wide_table(world, -6 * 3600.0, 1600.0)
    r_E = itrs_from_gcrs(tab.epoch, tab.t_s, tab.r_I, eop=eop)
    _write_sp3(d / "orbit.sp3", tab.epoch, tab.t_s, r_E, sat="L42", time_system="UTC")
    t = np.linspace(0.0, 1000.0, 201)
    r_true = world.orbit.position_velocity_I(t)[0]
    with_eop = read_run(d, eop=eop).orbit.position_velocity_I(t)[0]
    without = read_run(d).orbit.position_velocity_I(t)[0]
    assert np.linalg.norm(with_eop - r_true, axis=-1).max() < 0.01  # mm rounding of the SP3 file
    miss = np.linalg.norm(without - r_true, axis=-1).max()
    print(f"zero EOP misplaces the SP3 orbit by {miss:.1f} m")
    assert miss > 100.0  # 0.35 s of rotation at 465 m/s: ~160 m

    out = run_stages(d)  # the orbit enters only through the orbital aberration
    assert _angle(out.estimates["direct"].q, q_VA) < 1e-9
    from boresight.jobs.calibrate import calibrate_run
    from boresight.jobs.calibrate.pipeline import _earth_orientation

    calibrate_run(d, tmp_path / "rep", eop=eop)
    rec = json.loads((tmp_path / "rep" / "result.json").read_text())["earth_orientation"]
    assert rec["used"] is True
    assert rec["source"] == eop.describe()
    assert rec["dut1_s"] == pytest.approx([-0.35, -0.35])
    assert main(["calibrate", str(d), "-o", str(tmp_path / "rep0"), "-q"]) == 0
    rec0 = json.loads((tmp_path / "rep0" / "result.json").read_text())["earth_orientation"]
    assert rec0["used"] is True
    assert "no EOP file given" in rec0["note"]
    assert "orbital aberration" in rec0["note"]
    assert _earth_orientation(None, read_run(run))["used"] is False  # orbit.csv: GCRS, nothing to rotate
