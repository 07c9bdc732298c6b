"""The Python API on arrays (docs/api.md): calibrate and reconstruct from memory, immutable results.

One SHORT simulated run (200 s, as in test_pipeline.py) is calibrated through the run directory
(``calibrate_run``) and from arrays (``calibrate``); q_VA must agree bit for bit. The arrays are built
twice: from :func:`load_run` and straight from the CSV columns (the heads interleaved, some samples
negated), so the per-head rules of the array entry are checked against the reader's.
Every result a job returns is walked: each array, dict, list and field refuses a write.
"""

import copy
import dataclasses
import json
import os
import pickle

import numpy as np
import pytest

from boresight.attitude import compose, conj, rotvec_from_quat
from boresight.constants import ARCSEC
from boresight.errors import InputError
from boresight.jobs._frozen import FrozenDict, FrozenList, freeze
from boresight.jobs.calibrate import CalibrationOutcome, calibrate, calibrate_run
from boresight.jobs.compare import compare_reports
from boresight.jobs.inputs import CalibrationInputs, TelescopeTransits, TrackerTelemetry, load_run
from boresight.jobs.reconstruct import reconstruct, reconstruct_run
from boresight.jobs.refine import RefineOutcome
from boresight.jobs.simulate import simulate_to_dir
from boresight.simulation import parse_scenario
from tests._scenarios import SHORT

Q_TOL = 1e-12  # rad: the array entry and the run-directory entry give the same q_VA


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    base = tmp_path_factory.mktemp("api")
    run = base / "run"
    simulate_to_dir(parse_scenario(SHORT), run)
    cfg = base / "calib.toml"
    cfg.write_text("[report]\nfigures = false\n")
    ref = calibrate_run(run, base / "report", config=cfg)
    return run, cfg, base / "report", ref


@pytest.fixture(scope="module")
def loaded(short):
    return load_run(short[0])


@pytest.fixture(scope="module")
def from_arrays(short, loaded):
    """calibrate() on the loaded inputs, without their run source."""
    return calibrate(dataclasses.replace(loaded, source=None))


def _angle(q_a, q_b):
    return float(np.linalg.norm(rotvec_from_quat(compose(q_a, conj(q_b)))))


def _csv_columns(path):
    lines = path.read_text().splitlines()
    k = next(i for i, s in enumerate(lines) if not s.startswith("#"))
    names = lines[k].split(",")
    data = np.loadtxt(lines[k + 1 :], delimiter=",", ndmin=2)
    return {n: data[:, j] for j, n in enumerate(names)}


# ------------------------------------------------------------------------------- same answer
def test_calibrate_from_loaded_inputs_is_calibrate_run_bit_for_bit(short, loaded):
    _, cfg, _, ref = short
    out = calibrate(loaded, config=cfg)
    assert np.array_equal(out.q_VA.q, ref.q_VA.q)
    assert np.array_equal(out.q_VA.cov, ref.q_VA.cov)
    assert out.accounting == ref.accounting
    assert out.heads_used == ref.heads_used
    assert out.report_dir == ""
    assert out.paths == ()


def test_calibrate_from_arrays_without_source(short, from_arrays):
    ref = short[3]
    assert _angle(from_arrays.q_VA.q, ref.q_VA.q) <= Q_TOL
    assert np.array_equal(from_arrays.q_VA.q, ref.q_VA.q)
    acc = from_arrays.accounting["star_trackers"]
    assert acc["in"] == ref.accounting["star_trackers"]["in"]
    assert acc["used"] == ref.accounting["star_trackers"]["used"]


def test_calibrate_from_the_csv_columns(short, loaded):
    """The raw file columns (heads interleaved, every third sample negated) give calibrate_run's q_VA."""
    run, _, _, ref = short
    st = _csv_columns(run / "star_trackers.csv")
    tel = _csv_columns(run / "telescope_stars.csv")
    q_TI = np.stack([st["q0"], st["q1"], st["q2"], st["q3"]], axis=1)
    q_TI[::3] *= -1.0  # negation is exact: the sign-continuous series is the same, bit for bit
    out = calibrate(
        trackers=TrackerTelemetry(
            t_s=st["t_s"],
            head=st["tracker"].astype(int),
            q_TI=q_TI,
            valid=st["valid"] == 1,
            flags=st["flags"].astype(int),
        ),
        telescope=TelescopeTransits(
            tel["t_s"], tel["chip"].astype(int), tel["column_px"], tel["drift_px"], tel["mag"], "Gaia G"
        ),
        instrument=loaded.instrument,
        orbit=loaded.orbit,
        catalog=loaded.catalog,
    )
    assert _angle(out.q_VA.q, ref.q_VA.q) <= Q_TOL
    assert np.array_equal(out.q_VA.q, ref.q_VA.q)
    rep = out.accounting["star_trackers"]["repaired"]
    assert rep["sign_flip"] > 0


def test_calibrate_writes_nothing_without_report_dir(short, loaded, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    import boresight._atomic as atomic

    def refuse(*args, **kwargs):
        raise AssertionError("calibrate() wrote a file without report_dir")

    for name in dir(atomic):
        if name.startswith("write") and callable(getattr(atomic, name)):
            monkeypatch.setattr(atomic, name, refuse)
    out = calibrate(loaded)
    assert out.paths == ()
    assert os.listdir(tmp_path) == []


def test_calibrate_with_report_dir_writes_the_report(short, loaded, tmp_path):
    _, cfg, report, ref = short
    out = calibrate(loaded, config=cfg, report_dir=tmp_path / "rep")
    assert (tmp_path / "rep" / "result.json").read_bytes() == (report / "result.json").read_bytes()
    assert np.array_equal(out.q_VA.q, ref.q_VA.q)


def test_reconstruct_from_arrays_is_reconstruct_run(short, loaded, tmp_path):
    run, _, report, ref = short
    grid = {"start_s": 50.0, "stop_s": 60.0, "step_s": 0.5}
    mem = reconstruct(loaded.trackers, loaded.instrument, ref, **grid)
    disk = reconstruct_run(run, report, tmp_path / "pass.aem", figures=False, **grid)
    assert mem.paths == ()
    assert mem.aem_path == ""
    assert mem.heads_excluded == disk.heads_excluded
    a, b = mem.reconstruction, disk.reconstruction
    assert np.array_equal(a.t_s, b.t_s)
    err = rotvec_from_quat(compose(a.q_VI, conj(b.q_VI)))
    assert np.max(np.abs(err)) <= 1e-9 * ARCSEC
    np.testing.assert_allclose(a.cov_V, b.cov_V, rtol=1e-12, atol=0)


# -------------------------------------------------------------------------------- immutable
def _assert_immutable(obj, where="result", seen=None):
    """Every array, dict, list and dataclass field reachable from ``obj`` refuses a write."""
    seen = set() if seen is None else seen
    if id(obj) in seen:
        return
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        assert not obj.flags.writeable, f"{where} is writable"
        if obj.size:
            with pytest.raises(ValueError, match="read-only"):
                obj.flat[0] = obj.flat[0]
        if obj.dtype == object:
            for k, v in enumerate(obj.flat):
                _assert_immutable(v, f"{where}[{k}]", seen)
        return
    if isinstance(obj, dict):
        assert isinstance(obj, FrozenDict), f"{where} is a writable dict"
        with pytest.raises(TypeError):
            obj["x"] = 1
        for k, v in obj.items():
            _assert_immutable(v, f"{where}[{k!r}]", seen)
        return
    if isinstance(obj, list | tuple):
        if isinstance(obj, list):
            assert isinstance(obj, FrozenList), f"{where} is a writable list"
            with pytest.raises(TypeError):
                obj.append(1)
        for k, v in enumerate(obj):
            _assert_immutable(v, f"{where}[{k}]", seen)
        return
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        assert type(obj).__dataclass_params__.frozen, f"{where} ({type(obj).__name__}) is not frozen"
        for f in dataclasses.fields(obj):
            if not f.init:
                continue
            value = getattr(obj, f.name)
            with pytest.raises(dataclasses.FrozenInstanceError):
                setattr(obj, f.name, value)
            _assert_immutable(value, f"{where}.{f.name}", seen)


def _n_arrays(obj):
    found = []

    def walk(o):
        if isinstance(o, np.ndarray):
            found.append(o)
        elif isinstance(o, dict):
            for v in o.values():
                walk(v)
        elif isinstance(o, list | tuple):
            for v in o:
                walk(v)
        elif dataclasses.is_dataclass(o) and not isinstance(o, type):
            for f in dataclasses.fields(o):
                walk(getattr(o, f.name))

    walk(obj)
    return len(found)


def test_calibration_results_are_immutable(short, from_arrays):
    for out in (short[3], from_arrays):
        assert isinstance(out, CalibrationOutcome)
        assert _n_arrays(out) > 10
        _assert_immutable(out, "calibrate")
    with pytest.raises(ValueError, match="read-only"):
        from_arrays.q_VA.q[0] = 2.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        from_arrays.q_VA.q = np.zeros(4)


def test_reconstruction_results_are_immutable(short, loaded, tmp_path):
    run, _, report, ref = short
    mem = reconstruct(loaded.trackers, loaded.instrument, ref, start_s=50.0, stop_s=52.0, step_s=1.0)
    disk = reconstruct_run(
        run, report, tmp_path / "p.aem", start_s=50.0, stop_s=52.0, step_s=1.0, figures=False
    )
    for out in (mem, disk):
        assert _n_arrays(out) >= 6
        _assert_immutable(out, "reconstruct")
    with pytest.raises(ValueError, match="read-only"):
        mem.reconstruction.q_VI[0, 0] = 2.0


def test_comparison_results_are_immutable(short):
    report = short[2]
    cmp = compare_reports(report, report)
    assert _n_arrays(cmp) > 4
    _assert_immutable(cmp, "compare")


def test_refine_outcome_is_immutable():
    """RefineOutcome freezes what it is given (the full refine chain runs in test_refine_cli.py)."""

    @dataclasses.dataclass(frozen=True)
    class Nested:
        a: np.ndarray

    q, cov = np.array([1.0, 0, 0, 0]), np.eye(3)
    body = {"estimates": {"q": [1.0, 0.0]}, "cov": cov}
    out = RefineOutcome(Nested(np.ones(3)), q, cov, body, ("x",))
    _assert_immutable(out, "refine")
    q[0] = 5.0  # the caller's arrays stay its own
    assert out.q_VA_cold[0] == 1.0
    assert body["cov"].flags.writeable


def test_inputs_are_immutable(loaded):
    _assert_immutable(loaded.trackers, "trackers")
    _assert_immutable(loaded.telescope, "telescope")
    with pytest.raises(dataclasses.FrozenInstanceError):
        loaded.trackers = None


def test_frozen_containers_serialize_and_copy():
    d = freeze({"a": [1, 2, {"b": np.arange(3.0)}], "c": (1, 2)})
    text = json.dumps(d, default=lambda a: a.tolist())
    assert json.loads(text) == {"a": [1, 2, {"b": [0.0, 1.0, 2.0]}], "c": [1, 2]}
    assert d["a"][:2] == [1, 2]
    assert isinstance(d, dict)
    back = pickle.loads(pickle.dumps(d))
    assert isinstance(back, FrozenDict)
    assert back["c"] == (1, 2)
    assert copy.deepcopy(d) is d
    w = dict(d)
    w["x"] = 1  # a plain copy is writable
    with pytest.raises(TypeError):
        d.update(x=1)


# ------------------------------------------------------------------------------- bad input
def test_shape_errors_say_what_was_expected():
    with pytest.raises(InputError, match=r"expected q_TI of shape \(n, 4\), got \(5, 3\)"):
        TrackerTelemetry(np.arange(5.0), np.zeros(5, int), np.zeros((5, 3)), np.ones(5, bool))
    with pytest.raises(InputError, match="one record each"):
        TrackerTelemetry(np.arange(5.0), np.zeros(4, int), np.tile([1.0, 0, 0, 0], (5, 1)), np.ones(5, bool))
    with pytest.raises(InputError, match="norm"):
        TrackerTelemetry([0.0], [0], [[2.0, 0, 0, 0]], [True])
    with pytest.raises(InputError, match="non-finite"):
        TelescopeTransits([np.nan], [0], [1.0], [0.0], [9.0])


def test_arrays_are_copied_read_only():
    t = np.arange(3.0)
    tr = TrackerTelemetry(t, [0, 0, 0], np.tile([1.0, 0, 0, 0], (3, 1)), [True, False, True])
    t[0] = 99.0
    assert tr.t_s[0] == 0.0
    assert not tr.t_s.flags.writeable
    assert tr.flags.tolist() == [0, 8, 0]  # an invalid record without flags is a dropout


def test_calibrate_refuses_mixed_or_missing_inputs(loaded, tmp_path):
    with pytest.raises(InputError, match="missing"):
        calibrate(trackers=loaded.trackers)
    with pytest.raises(InputError, match="not both"):
        calibrate(loaded, trackers=loaded.trackers)
    with pytest.raises(InputError, match="report_dir"):
        calibrate(loaded, truth_path=tmp_path / "truth.json")
    with pytest.raises(InputError, match="Orbit"):
        CalibrationInputs(loaded.trackers, loaded.telescope, loaded.instrument, object(), loaded.catalog)


def test_repeated_time_tag_of_a_head_is_refused(loaded):
    tr = loaded.trackers
    i = int(np.flatnonzero(tr.head == tr.head[0])[1])
    t = np.array(tr.t_s)
    t[i] = t[0]
    bad = dataclasses.replace(loaded, trackers=dataclasses.replace(tr, t_s=t), source=None)
    with pytest.raises(InputError, match="twice"):
        calibrate(bad)


def test_changed_arrays_with_the_file_source_are_refused(loaded):
    tr = loaded.trackers
    keep = np.arange(tr.t_s.size) % 7 != 0
    fewer = TrackerTelemetry(tr.t_s[keep], tr.head[keep], tr.q_TI[keep], tr.valid[keep], tr.flags[keep])
    with pytest.raises(InputError, match="source=None"):
        calibrate(dataclasses.replace(loaded, trackers=fewer))
