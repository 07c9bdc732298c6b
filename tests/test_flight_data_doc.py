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


@pytest.mark.slow
def test_worked_example_runs_and_gives_the_same_q_VA(tmp_path):
    text = DOC.read_text(encoding="utf-8")
    for code in _blocks(text, "python"):
        name = re.match(r"# (\S+\.py) ", code)
        assert name is not None, code[:80]
        (tmp_path / name[1]).write_text(code)
    commands = _blocks(text, "sh")[0].strip().splitlines()
    outputs = []
    for line in commands:
        argv = shlex.split(line)
        if argv[0] == "boresight":
            argv = [sys.executable, "-m", "boresight", *argv[1:]]
        else:
            assert argv[0] == "python", line
            argv = [sys.executable, *argv[1:]]
        done = subprocess.run(argv, cwd=tmp_path, env=_env(), capture_output=True, text=True, check=False)
        assert done.returncode == 0, f"{line}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
        outputs.append(done.stdout)
    assert re.search(r"q_VA differs by \d\.\de-(1\d|0\d) rad", outputs[-1]), outputs[-1]
    summary = outputs[3]  # calibrate flight: the conversions are counted
    assert re.search(r"star_trackers\[0\].*repaired: time_from_iso 8000, time_from_gps 8000", summary)
    assert "quaternion_scalar_last 8000, valid_from_flags 8000" in summary
