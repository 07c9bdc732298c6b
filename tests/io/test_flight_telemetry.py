"""Flight telemetry in other layouts (docs/flight-data.md): the mapping file, the mapped CSV reader,
the time and quaternion conversions and their counts, the per-head files and AEMs, and the
record-level / file-level rules kept from the run-directory readers."""

import pathlib
import shutil

import numpy as np
import pytest

from boresight.attitude import conj
from boresight.errors import ParseError
from boresight.frames.time import Epoch
from boresight.io.aem import AemSegment, AttitudeEphemerisMessage, write_aem
from boresight.io.mapped_csv import TimeReference, iso_seconds
from boresight.io.readers import read_instrument
from boresight.io.run_reader import read_run_star_trackers, run_telemetry_map
from boresight.io.star_tracker_reader import read_star_trackers, read_star_trackers_mapped
from boresight.io.telemetry import write_star_trackers_csv
from boresight.io.telemetry_map import read_telemetry_map
from boresight.io.telescope_reader import read_telescope_stars, read_telescope_stars_mapped
from tests.conftest import random_quats

DATA = pathlib.Path(__file__).parent / "data"
INST = DATA / "instrument_small.toml"
TEL = DATA / "telescope_stars_small.csv"
EPOCH = Epoch.from_iso("2026-03-20T00:00:00Z", "UTC")
NS = 1e-9  # ISO labels carry 9 decimals: times agree to half a nanosecond (plus rounding)
HEADER = 'format = "boresight-telemetry-map"\nformat_version = 1\n'


@pytest.fixture
def native(tmp_path, rng):
    """A native star_trackers.csv of the small instrument's two heads (random attitudes, some flags)."""
    n = 40
    t = np.repeat(np.arange(n // 2) * 0.125, 2) + rng.uniform(0, 1e-3, n)
    trk = np.tile([0, 1], n // 2)
    flags = np.zeros(n, np.int64)
    flags[[5, 6, 17]] = [1, 8, 2]
    q = random_quats(rng, n)
    q[q[:, 0] < 0] *= -1
    path = write_star_trackers_csv(
        tmp_path / "star_trackers.csv", EPOCH, t, trk, q, flags == 0, flags, head_names=("STA", "STB")
    )
    shutil.copy(INST, tmp_path / "instrument.toml")
    return path, t, trk, q, flags


def _labels(t, scale):
    """ISO labels of run times t in ``scale`` (GPS = TAI - 19 s), nanosecond digits."""
    e = EPOCH.to("TAI") - 19.0 if scale == "GPS" else EPOCH.to(scale)
    base = np.datetime64(e.iso(9).removesuffix("Z"), "ns")
    return np.datetime_as_string(base + np.round(np.asarray(t) * 1e9).astype("timedelta64[ns]"), unit="ns")


def _write_foreign(path, columns, comments=("# flight-dynamics export",)):
    names = list(columns)
    rows = zip(*(columns[c] for c in names), strict=True)
    text = [*comments, ",".join(names)]
    text += [
        ",".join(x if isinstance(x, str) else repr(x.item() if hasattr(x, "item") else x) for x in r)
        for r in rows
    ]
    path.write_text("\n".join(text) + "\n")
    return path


def _map(tmp_path, text):
    p = tmp_path / "telemetry.toml"
    p.write_text(HEADER + text)
    return read_telemetry_map(p, tmp_path)


def _same_heads(a, b, time_tol=0.0):
    assert [h.index for h in a.heads] == [h.index for h in b.heads]
    for x, y in zip(a.heads, b.heads, strict=True):
        np.testing.assert_allclose(y.t_s, x.t_s, rtol=0, atol=time_tol)
        np.testing.assert_array_equal(y.q_TI, x.q_TI)
        np.testing.assert_array_equal(y.valid, x.valid)
        assert dict(y.accounting.rejected) == dict(x.accounting.rejected)
        assert y.accounting.n_used == x.accounting.n_used


@pytest.mark.parametrize("scale", ["UTC", "TAI", "TT", "GPS"])
@pytest.mark.parametrize("order", ["scalar-first", "scalar-last"])
@pytest.mark.parametrize("maps", ["inertial-to-head", "head-to-inertial"])
def test_one_file_iso_any_scale_and_convention_reads_as_native(tmp_path, native, scale, order, maps):
    path, t, trk, q, flags = native
    inst = read_instrument(INST)
    ref = read_star_trackers(path, instrument=inst)
    qf = q if maps == "inertial-to-head" else conj(q)
    qf = qf if order == "scalar-first" else qf[:, [1, 2, 3, 0]]
    cols = {"extra": ["x"] * t.size, "time": _labels(t, scale), "head": trk, "status": flags}
    cols.update({f"c{k}": qf[:, k] for k in range(4)})
    _write_foreign(tmp_path / "st.csv", cols)
    m = _map(
        tmp_path,
        f'time = "iso"\ntime_scale = "{scale}"\n[star_trackers]\nfile = "st.csv"\n'
        f'quaternion_order = "{order}"\nquaternion_maps = "{maps}"\n'
        '[star_trackers.columns]\nt_s = "time"\ntracker = "head"\nquaternion = ["c0", "c1", "c2", "c3"]\n'
        'flags = "status"\n',
    )
    got = read_star_trackers_mapped(m.star_trackers, inst)
    _same_heads(ref, got, time_tol=2 * NS)
    rep = dict(got.heads[0].accounting.repaired)
    n0 = int(np.sum(trk == 0))
    assert rep["time_from_iso"] == n0
    assert rep["valid_from_flags"] == n0
    assert rep.get("quaternion_scalar_last", 0) == (n0 if order == "scalar-last" else 0)
    assert rep.get("quaternion_conjugated", 0) == (n0 if maps == "head-to-inertial" else 0)
    assert rep.get(f"time_from_{scale.lower()}", 0) == (0 if scale == "UTC" else n0)


def test_quoted_fields_read_as_their_content_and_a_quoted_comma_does_not_split(tmp_path, native):
    """A ground-system export that quotes every field (RFC 4180, a free-text column with commas and
    doubled quotes in it) reads exactly as the same file unquoted; a quote left open is one line."""
    path, t, trk, q, flags = native
    inst = read_instrument(INST)
    ref = read_star_trackers(path, instrument=inst)
    labels = _labels(t, "TAI")
    lines = ['"note","time","head","status",' + ",".join(f'"c{k}"' for k in range(4))]
    for i in range(t.size):
        note = '"ok, nominal"' if i % 3 else '"said ""hold"", then go"'
        cells = [note, f'"{labels[i]}"', f'"{trk[i]}"', f'"{flags[i]}"', *(f' "{float(x)!r}" ' for x in q[i])]
        lines.append(",".join(cells))
    (tmp_path / "st.csv").write_text("# exported by a ground system\n" + "\n".join(lines) + "\n")
    m = _map(
        tmp_path,
        'time = "iso"\ntime_scale = "TAI"\n[star_trackers]\nfile = "st.csv"\n'
        '[star_trackers.columns]\nt_s = "time"\ntracker = "head"\nquaternion = ["c0", "c1", "c2", "c3"]\n'
        'flags = "status"\n',
    )
    _same_heads(ref, read_star_trackers_mapped(m.star_trackers, inst), time_tol=2 * NS)
    lines[5] = lines[5].replace('"ok, nominal"', '"ok, nominal')  # the quote left open
    (tmp_path / "st.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(ParseError, match="quoted field left open") as exc:
        read_star_trackers_mapped(m.star_trackers, inst)
    assert exc.value.line == 6
    lines[5] = lines[5].replace('"ok, nominal', '"ok, nominal"').replace(f'"{labels[4]}"', '"2026-03-20,1"')
    (tmp_path / "st.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(ParseError, match="expected an ISO-8601 date-time, got '2026-03-20,1'") as exc:
        read_star_trackers_mapped(m.star_trackers, inst)
    assert exc.value.field == "time"


def test_per_head_files_in_seconds_after_a_gps_epoch(tmp_path, native):
    path, t, trk, q, flags = native
    inst = read_instrument(INST)
    ref = read_star_trackers(path, instrument=inst)
    gps0 = "2026-03-19T23:00:00"  # one hour before the run epoch, in GPS: 3600 + 37 - 19 - ... s
    shift = EPOCH.seconds_until(Epoch.from_iso(gps0, "TAI") + 19.0)
    for idx, name in ((0, "STA"), (1, "STB")):
        k = trk == idx
        cols = {"q_w": q[k, 0], "q_x": q[k, 1], "q_y": q[k, 2], "q_z": q[k, 3], "t": t[k] - shift}
        cols["ok"] = (flags[k] == 0).astype(int)
        cols["flags"] = flags[k]
        _write_foreign(tmp_path / f"star_tracker_{name}.csv", cols, comments=(f"# records: {int(k.sum())}",))
    m = _map(
        tmp_path,
        f'[star_trackers]\ntime = "seconds"\ntime_scale = "GPS"\nepoch = "{gps0}"\n'
        'files = { STA = "star_tracker_STA.csv", 1 = "star_tracker_STB.csv" }\n'
        '[star_trackers.columns]\nt_s = "t"\nquaternion = ["q_w", "q_x", "q_y", "q_z"]\nvalid = "ok"\n',
    )
    got = read_star_trackers_mapped(m.star_trackers, inst)
    _same_heads(ref, got, time_tol=1e-8)
    assert got.heads[1].accounting.repaired["time_shifted"] == int(np.sum(trk == 1))


def test_validity_from_the_valid_column_alone_or_assumed(tmp_path, native):
    _path, t, trk, q, flags = native
    inst = read_instrument(INST)
    base = {"t_s": t, "tracker": trk, **{f"q{k}": q[:, k] for k in range(4)}}
    _write_foreign(tmp_path / "valid_only.csv", {**base, "valid": (flags == 0).astype(int)})
    m = _map(tmp_path, '[star_trackers]\nfile = "valid_only.csv"\n')
    got = read_star_trackers_mapped(m.star_trackers, inst, outlier_sigma=1e9)  # random q: no rate test
    acc = got.accounting
    assert acc.rejected["invalid"] == 3
    assert acc.repaired["flags_absent"] == t.size
    assert acc.n_used == t.size - 3
    _write_foreign(tmp_path / "neither.csv", base)
    m = _map(tmp_path, '[star_trackers]\nfile = "neither.csv"\n')
    got = read_star_trackers_mapped(m.star_trackers, inst, outlier_sigma=1e9)
    assert got.accounting.n_used == t.size
    assert got.accounting.repaired["valid_assumed"] == t.size


def test_a_named_column_must_exist_and_a_missing_one_is_one_line(tmp_path, native):
    _path, t, trk, q, _flags = native
    inst = read_instrument(INST)
    _write_foreign(tmp_path / "st.csv", {"t_s": t, "tracker": trk, **{f"q{k}": q[:, k] for k in range(4)}})
    m = _map(tmp_path, '[star_trackers]\nfile = "st.csv"\n[star_trackers.columns]\nvalid = "ok"\n')
    with pytest.raises(ParseError, match=r"'ok' \(valid\) not in the column line \(columns: t_s, tracker"):
        read_star_trackers_mapped(m.star_trackers, inst)
    m = _map(tmp_path, '[star_trackers]\nfile = "st.csv"\n[star_trackers.columns]\nt_s = "gps_time"\n')
    with pytest.raises(ParseError, match="gps_time"):
        read_star_trackers_mapped(m.star_trackers, inst)


def test_records_line_checked_when_present(tmp_path, native):
    _path, t, trk, q, _flags = native
    inst = read_instrument(INST)
    cols = {"t_s": t, "tracker": trk, **{f"q{k}": q[:, k] for k in range(4)}}
    _write_foreign(tmp_path / "st.csv", cols, comments=("# records: 41",))
    m = _map(tmp_path, '[star_trackers]\nfile = "st.csv"\n')
    with pytest.raises(ParseError, match="declares 41 records, it has 40") as exc:
        read_star_trackers_mapped(m.star_trackers, inst)
    assert exc.value.line == 1


def test_bad_date_time_is_a_record_defect_a_bad_field_a_file_defect(tmp_path, native):
    _path, t, trk, q, _flags = native
    inst = read_instrument(INST)
    time = _labels(t, "GPS").astype(object)
    time[3] = "2026-03-20T24:00:00"  # hour 24: record-level
    time[7] = str(time[7]) + "Z"  # Z in GPS: record-level
    cols = {"time": time, "tracker": trk, **{f"q{k}": q[:, k] for k in range(4)}}
    _write_foreign(tmp_path / "st.csv", cols)
    m = _map(
        tmp_path,
        '[star_trackers]\nfile = "st.csv"\ntime = "iso"\ntime_scale = "GPS"\n'
        '[star_trackers.columns]\nt_s = "time"\n',
    )
    got = read_star_trackers_mapped(m.star_trackers, inst, strict=False)
    assert got.accounting.rejected["bad_time"] == 2
    assert got.accounting.n_in == t.size
    with pytest.raises(ParseError, match="invalid date-time") as exc:
        read_star_trackers_mapped(m.star_trackers, inst, strict=True)
    assert exc.value.line == 2 + 4  # a comment, the column line, then the 4th record
    assert exc.value.field == "time"  # the file's name of the column
    time[3] = "20 March 2026"
    _write_foreign(tmp_path / "st.csv", cols)
    with pytest.raises(ParseError, match="expected an ISO-8601 date-time") as exc:
        read_star_trackers_mapped(m.star_trackers, inst, strict=False)
    assert exc.value.field == "time"


def test_non_unit_quaternion_rejected_and_counted_as_in_the_native_reader(tmp_path, native):
    _path, t, trk, q, _flags = native
    inst = read_instrument(INST)
    q = q.copy()
    q[4] *= 1.1
    q[8] *= 1 + 1e-5
    _write_foreign(
        tmp_path / "st.csv",
        {"t_s": t, "tracker": trk, **{f"q{k}": q[:, [1, 2, 3, 0]][:, k] for k in range(4)}},
    )
    m = _map(tmp_path, '[star_trackers]\nfile = "st.csv"\nquaternion_order = "scalar-last"\n')
    with pytest.raises(ParseError, match="norm") as exc:
        read_star_trackers_mapped(m.star_trackers, inst, strict=True)
    assert exc.value.field == "q3"  # the scalar of a scalar-last file: its 4th column
    got = read_star_trackers_mapped(m.star_trackers, inst, strict=False)
    assert got.accounting.rejected["bad_norm"] == 1
    assert got.accounting.repaired["renormalized"] == 1


def test_mapping_file_refuses_unknown_keys_and_values(tmp_path):
    for text, field in (
        ("[star_trackers]\nfiel = 'x'\n", "star_trackers.fiel"),
        ("time_scale = 'UT1'\n[star_trackers]\n", "star_trackers.time_scale"),
        ("[star_trackers]\nquaternion_maps = 'passive'\n", "star_trackers.quaternion_maps"),
        ("[star_trackers.columns]\nquaternion = ['a', 'b', 'c']\n", "star_trackers.columns.quaternion"),
        ("[star_trackers]\nfile = 'a'\nfiles = {STA = 'b'}\n", "star_trackers"),
        (
            "[star_trackers]\naem = {STA = 'a.aem'}\nquaternion_order = 'scalar-last'\n",
            "star_trackers.quaternion_order",
        ),
        ("[telescope_stars.columns]\nt_s = 't'\nchip = 't'\n", "telescope_stars.columns"),
        ("[telescope_stars]\ntime = 'iso'\nepoch = '2026-03-20T00:00:00'\n", "telescope_stars.epoch"),
    ):
        with pytest.raises(ParseError) as exc:
            _map(tmp_path, text)
        assert exc.value.field == field, text
    (tmp_path / "telemetry.toml").write_text('format = "x"\n')
    with pytest.raises(ParseError, match="format"):
        read_telemetry_map(tmp_path / "telemetry.toml", tmp_path)


def test_unknown_head_of_per_head_files_is_named(tmp_path, native):
    inst = read_instrument(INST)
    m = _map(tmp_path, '[star_trackers]\nfiles = { STC = "c.csv" }\n')
    with pytest.raises(ParseError, match="head 'STC' of the per-head files") as exc:
        read_star_trackers_mapped(m.star_trackers, inst)
    assert exc.value.field == "star_trackers.files.STC"


def test_aem_per_head_reads_as_native(tmp_path, native):
    path, _t, _trk, _q, _flags = native
    inst = read_instrument(INST)
    ref = read_star_trackers(path, instrument=inst)
    files = []
    for h in ref.heads:  # one TAI AEM per head, GCRF -> head in one, head -> GCRF in the other
        inertial_first = h.index == 0
        seg = AemSegment(
            ref_frame_a="GCRF" if inertial_first else f"STARTRACKER_{h.index + 1}",
            ref_frame_b=f"STARTRACKER_{h.index + 1}" if inertial_first else "GCRF",
            time_system="TAI",
            t_ref="2026-03-20T00:00:37",
            t_s=np.asarray(h.t_s),
            q=np.asarray(h.q_TI) if inertial_first else conj(np.asarray(h.q_TI)),
            object_name="SAT",
            object_id="2026-001A",
        )
        msg = AttitudeEphemerisMessage(creation_date="2026-03-20T00:00:00", originator="t", segments=(seg,))
        write_aem(tmp_path / f"{h.name}.aem", msg)
        files.append(f'{h.name} = "{h.name}.aem"')
    m = _map(tmp_path, f"[star_trackers]\naem = {{ {', '.join(files)} }}\n")
    got = read_star_trackers_mapped(m.star_trackers, inst)
    for x, y in zip(ref.heads, got.heads, strict=True):
        np.testing.assert_array_equal(y.t_s, x.t_s)
        # all AEM records are valid, so the sign-continuous chain runs over the flagged ones too
        s = np.sign(np.einsum("ij,ij->i", y.q_TI, x.q_TI))[:, None]
        np.testing.assert_allclose(s * y.q_TI, x.q_TI, rtol=0, atol=4 * np.finfo(float).eps)
        assert y.valid.all()
        assert y.accounting.repaired["from_aem"] == x.t_s.size
    assert "quaternion_conjugated" in got.heads[1].accounting.repaired
    assert got.heads[1].accounting.repaired.get("time_shifted", 0) == 0  # 00:00:37 TAI = the run epoch


def test_telescope_renamed_reordered_without_drift_and_magnitude(tmp_path):
    inst = read_instrument(INST)
    kw = {"chip_columns": inst.telescope.chip_columns, "tdi_stages": inst.telescope.tdi_stages}
    ref = read_telescope_stars(TEL, **kw)
    t = np.asarray(ref.t_s)
    cols = {"ccd": ref.chip, "when": _labels(t, "TT"), "x_px": ref.column_px, "d": ref.drift_px, "m": ref.mag}
    _write_foreign(tmp_path / "tdi.csv", cols)
    m = _map(
        tmp_path,
        '[telescope_stars]\nfile = "tdi.csv"\ntime = "iso"\ntime_scale = "TT"\nmag_band = "Gaia G"\n'
        '[telescope_stars.columns]\nt_s = "when"\nchip = "ccd"\ncolumn_px = "x_px"\n'
        'drift_px = "d"\nmag = "m"\n',
    )
    got = read_telescope_stars_mapped(m.telescope_stars, EPOCH, **kw)
    np.testing.assert_allclose(got.t_s, ref.t_s, rtol=0, atol=2 * NS)
    for f in ("chip", "column_px", "drift_px", "mag"):
        np.testing.assert_array_equal(getattr(got, f), getattr(ref, f))
    assert got.accounting.repaired["time_from_tt"] == 4
    assert got.drift_measured
    assert got.mag_measured
    _write_foreign(tmp_path / "tdi.csv", {k: cols[k] for k in ("ccd", "when", "x_px")})
    m = _map(
        tmp_path,
        '[telescope_stars]\nfile = "tdi.csv"\ntime = "iso"\ntime_scale = "TT"\n'
        '[telescope_stars.columns]\nt_s = "when"\nchip = "ccd"\ncolumn_px = "x_px"\n',
    )
    got = read_telescope_stars_mapped(m.telescope_stars, EPOCH, **kw)
    assert not got.drift_measured
    assert not got.mag_measured
    assert np.all(got.drift_px == 0)
    assert np.all(np.isnan(got.mag))
    assert got.accounting.repaired["drift_absent"] == 4
    assert got.accounting.repaired["mag_absent"] == 4


def test_read_run_finds_the_mapping_in_the_run_directory_or_takes_it_given(tmp_path, native):
    path, t, trk, q, flags = native
    shutil.copy(TEL, tmp_path / "telescope_stars.csv")
    inst = read_instrument(INST)
    ref = read_star_trackers(path, instrument=inst)
    _write_foreign(
        tmp_path / "st.csv",
        {"tracker": trk, "t_s": t, **{f"q{k}": q[:, k] for k in range(4)}, "flags": flags},
    )
    text = HEADER + '[star_trackers]\nfile = "st.csv"\n'
    elsewhere = tmp_path / "maps" / "flight.toml"
    elsewhere.parent.mkdir()
    elsewhere.write_text(text)
    assert run_telemetry_map(tmp_path) is None
    got = read_run_star_trackers(tmp_path, inst, run_telemetry_map(tmp_path, elsewhere))
    _same_heads(ref, got)
    (tmp_path / "telemetry.toml").write_text(text)
    got = read_run_star_trackers(tmp_path, inst, run_telemetry_map(tmp_path))
    _same_heads(ref, got)


def test_iso_seconds_match_the_epoch_arithmetic_across_a_leap_second():
    run = Epoch.from_iso("2016-12-31T23:59:00Z", "UTC")
    labels = np.array(
        [
            "2016-12-31T23:59:59.5",
            "2016-12-31T23:59:60.25Z",
            "2017-01-01T00:00:00.000000001",
            "2017-03-01 12:00:00.123456789",
        ]
    )
    for scale in ("UTC", "TAI", "TT"):
        ref = TimeReference(run, scale)
        t, bad = iso_seconds(labels, ref)
        ok = ~bad
        want = [run.seconds_until(Epoch.from_iso(s.removesuffix("Z"), scale)) for s in labels[ok]]
        np.testing.assert_allclose(t[ok], want, rtol=0, atol=1e-10)
        assert bad.tolist() == ([False] * 4 if scale == "UTC" else [False, True, False, False])
    t, bad = iso_seconds(np.array(["2017-12-31T23:59:60", "2016-02-30T00:00:00"]), TimeReference(run, "UTC"))
    assert bad.all()  # no leap second at the end of 2017; no 30 February


def test_tdb_labels_and_seconds_read_as_elapsed_tt_against_astropy(tmp_path, native):
    """TDB labels over a year (TDB − TT swings by ±1.66 ms) read as the elapsed TT seconds astropy
    gives; TDB seconds after a TDB epoch read as the native file; UT1 is refused as a clock scale."""
    from astropy.time import Time, TimeDelta

    run = Epoch.from_iso("2026-03-20T00:00:00Z", "UTC")
    labels = np.array(["2026-03-20T00:10:00.5", "2026-06-21T12:00:00", "2026-09-22T00:00:00.000000001",
                       "2027-01-03T06:30:00.25"])  # fmt: skip
    t, bad = iso_seconds(labels, TimeReference(run, "TDB"))
    origin = Time("2026-03-20T00:00:00", scale="utc").tt
    want = [(Time(x, scale="tdb").tt - origin).to_value("s") for x in labels]
    assert not bad.any()
    np.testing.assert_allclose(t, want, rtol=0, atol=2e-9)
    span = np.ptp(np.array(want) - np.array(iso_seconds(labels, TimeReference(run, "TT"))[0]))
    assert span > 1e-3  # the periodic term is there to be taken off
    path, tt, trk, q, flags = native
    inst = read_instrument(INST)
    ref = read_star_trackers(path, instrument=inst)
    e_tdb = "2026-03-19T22:00:00"  # two hours before the run epoch, in TDB
    t_file = (Time(EPOCH.iso(9).removesuffix("Z"), scale="utc") + TimeDelta(tt, format="sec")).tdb
    cols = {"t": (t_file - Time(e_tdb, scale="tdb")).to_value("s"), "head": trk, "flags": flags}
    cols.update({f"q{k}": q[:, k] for k in range(4)})
    _write_foreign(tmp_path / "st.csv", cols)
    text = '[star_trackers]\nfile = "st.csv"\ntime = "seconds"\ntime_scale = "TDB"\nepoch = "{}"\n'
    cmap = '[star_trackers.columns]\nt_s = "t"\ntracker = "head"\nquaternion = ["q0", "q1", "q2", "q3"]\n'
    m = _map(tmp_path, text.format(e_tdb) + cmap)
    _same_heads(ref, read_star_trackers_mapped(m.star_trackers, inst), time_tol=5e-9)
    with pytest.raises(ParseError, match="UT1 is the Earth's rotation"):
        _map(tmp_path, text.format(e_tdb).replace('"TDB"', '"UT1"') + cmap)


@pytest.mark.parametrize("strict", [True, False])
def test_fuzz_mapped_file_only_parse_error_or_success(tmp_path, native, strict):
    """Seeded mutations of a mapped ISO/scalar-last file: a ParseError naming it, or a read whose
    accounting adds up (as for the run-directory readers, tests/io/test_readers_fuzz.py)."""
    from tests.io.test_readers_fuzz import mutate

    _path, t, trk, q, flags = native
    inst = read_instrument(INST)
    cols = {"time": _labels(t, "TAI"), "head": trk, **{f"c{k}": q[:, [1, 2, 3, 0]][:, k] for k in range(4)}}
    src = _write_foreign(tmp_path / "src.csv", {**cols, "status": flags}, comments=("# records: 40",))
    m = _map(
        tmp_path,
        '[star_trackers]\nfile = "st.csv"\ntime = "iso"\ntime_scale = "TAI"\n'
        'quaternion_order = "scalar-last"\n[star_trackers.columns]\nt_s = "time"\ntracker = "head"\n'
        'quaternion = ["c0", "c1", "c2", "c3"]\n'
        'flags = "status"\n',
    )
    base = src.read_bytes()
    rng = np.random.default_rng(303 + strict)
    n_error = 0
    for _ in range(200):
        (tmp_path / "st.csv").write_bytes(mutate(base, rng))
        try:
            got = read_star_trackers_mapped(m.star_trackers, inst, sort=True, dedupe=True, strict=strict)
        except ParseError as exc:
            assert exc.path == str(tmp_path / "st.csv")  # noqa: PT017 (a loop of cases)
            n_error += 1
            continue
        for h in got.heads:
            acc = h.accounting
            assert acc.n_in == acc.n_used + sum(acc.rejected.values())
            assert np.all(np.diff(h.t_s) > 0)
            assert np.all(np.abs(np.linalg.norm(h.q_TI, axis=1) - 1.0) <= 1e-6)
    assert n_error > 0


def test_telescope_without_magnitude_still_finds_identical_repeats(tmp_path):
    inst = read_instrument(INST)
    kw = {"chip_columns": inst.telescope.chip_columns, "tdi_stages": inst.telescope.tdi_stages}
    ref = read_telescope_stars(TEL, **kw)
    rows = [0, 1, 1, 2, 3]  # the second registration written twice
    cols = {"t_s": np.asarray(ref.t_s)[rows], "chip": ref.chip[rows], "column_px": ref.column_px[rows]}
    _write_foreign(tmp_path / "tdi.csv", cols)
    m = _map(tmp_path, '[telescope_stars]\nfile = "tdi.csv"\n')
    got = read_telescope_stars_mapped(m.telescope_stars, EPOCH, dedupe=True, **kw)
    assert got.accounting.rejected["duplicate"] == 1
    assert got.accounting.n_used == 4
