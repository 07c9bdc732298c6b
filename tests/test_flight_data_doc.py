"""docs/flight-data.md runs as written: simulate, convert to a flight layout, calibrate both, compare
(q_VA equal to 1e-9 rad)."""

import os
import pathlib
import re
import shlex
import subprocess
import sys

import pytest

import boresight

DOC = pathlib.Path(__file__).resolve().parents[1] / "docs" / "flight-data.md"


def _blocks(text, lang):
    return re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)


def _env():
    env = dict(os.environ)
    src = str(pathlib.Path(boresight.__file__).resolve().parents[1])
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


@pytest.fixture(scope="module")
def worked_example(tmp_path_factory):
    """The commands of the worked example run as written, in a fresh directory: (directory, stdouts)."""
    tmp_path = tmp_path_factory.mktemp("flight_doc")
    text = DOC.read_text(encoding="utf-8")
    for code in _blocks(text, "python"):
        name = re.match(r"# (\S+\.py) ", code)
        assert name is not None, code[:80]
        (tmp_path / name[1]).write_text(code)
    outputs = []
    for line in _blocks(text, "sh")[0].strip().splitlines():
        argv = shlex.split(line)
        if argv[0] == "boresight":
            argv = [sys.executable, "-m", "boresight", *argv[1:]]
        else:
            assert argv[0] == "python", line
            argv = [sys.executable, *argv[1:]]
        done = subprocess.run(argv, cwd=tmp_path, env=_env(), capture_output=True, text=True, check=False)
        assert done.returncode == 0, f"{line}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
        outputs.append(done.stdout)
    return tmp_path, outputs


@pytest.mark.slow
def test_worked_example_runs_and_gives_the_same_q_VA(worked_example):
    _, outputs = worked_example
    assert re.search(r"q_VA differs by \d\.\de-(1\d|0\d) rad", outputs[-1]), outputs[-1]
    summary = outputs[3]  # calibrate flight: the conversions are counted
    assert re.search(r"star_trackers\[0\].*repaired: time_from_iso 8000, time_from_gps 8000", summary)
    assert "quaternion_scalar_last 8000, valid_from_flags 8000" in summary


@pytest.mark.slow
def test_without_drift_and_magnitude_calibrate_solves_from_the_positions(worked_example):
    """The telescope's drift_px and mag columns removed (docs/flight-data.md, "Optional columns")."""
    import shutil

    from boresight.jobs.calibrate import run_stages

    root, _ = worked_example
    run = root / "nodrift"
    shutil.copytree(root / "flight", run)
    lines = (run / "tdi_registrations.csv").read_text().splitlines()
    keep = [1, 2, 3]  # col, gps_time, ccd
    (run / "tdi_registrations.csv").write_text(
        "\n".join(",".join(c for j, c in enumerate(ln.split(",")) if j in keep) for ln in lines) + "\n"
    )
    mapping = (run / "telemetry.toml").read_text()
    (run / "telemetry.toml").write_text(mapping.replace('drift_px = "drift"\nmag = "mag"\n', ""))
    st = run_stages(run)
    assert st.run.accounting["telescope_stars"].repaired["drift_absent"] == 46
    assert st.run.accounting["telescope_stars"].repaired["mag_absent"] == 46
    assert not st.config.alignment_use_drift
    assert not st.drift_info["used"]
    assert int(st.star_id.n_matched) >= 40


def test_telemetry_map_option_reaches_the_readers(tmp_path, monkeypatch, capsys):
    """``--telemetry-map`` of calibrate and reconstruct is the mapping the readers use."""
    import shutil

    from boresight.cli import main
    from boresight.errors import ParseError
    from boresight.io import run_reader

    seen = []

    def fake(run_dir, telemetry_map=None):
        seen.append(telemetry_map)
        raise ParseError("stop here", path=telemetry_map)

    monkeypatch.setattr(run_reader, "run_telemetry_map", fake)
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(
        pathlib.Path(__file__).parent / "io" / "data" / "instrument_small.toml", run / "instrument.toml"
    )
    mapping = tmp_path / "flight.toml"
    mapping.write_text('format = "boresight-telemetry-map"\nformat_version = 1\n')
    (tmp_path / "cal").mkdir()
    assert (
        main(["calibrate", str(run), "-o", str(tmp_path / "rep"), "-q", "--telemetry-map", str(mapping)]) == 2
    )
    argv = ["reconstruct", str(run), "--calibration", str(tmp_path / "cal"), "-o", str(tmp_path / "q.aem")]
    assert main([*argv, "--telemetry-map", str(mapping)]) == 2
    assert seen == [str(mapping), str(mapping)]
    assert capsys.readouterr().err.count("stop here") == 2
    monkeypatch.undo()
    with pytest.raises(ParseError, match="telemetry mapping: no such file"):
        run_reader.run_telemetry_map(run, tmp_path / "missing.toml")
