"""The CLI: `boresight showcase` (the attitude layers) and `boresight demo` (the whole pipeline), offline."""

import json
import re

import numpy as np
import pytest

from boresight import cli
from boresight.constants import ARCSEC


def test_showcase_prints_measurements_and_where_the_rest_runs(tmp_path, capsys):
    assert cli.main(["showcase", "-o", str(tmp_path), "--seed", "7"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("boresight showcase (seed 7)")
    assert "Not built" not in out
    for command in ("boresight demo", "boresight study", "boresight refine", "boresight reconstruct"):
        assert f"`{command}`" in out
        assert command.split()[1] in cli.COMMANDS  # every command named exists
    assert "mean NEES" in out
    data = json.loads((tmp_path / "showcase.json").read_text())
    assert data["seed"] == 7
    # the smoother must beat the raw noise it was given, and QUEST's covariance must be honest
    assert data["smoothed_cross_rms_arcsec"] < 0.5 * data["raw_cross_rms_arcsec"]
    assert data["smoothed_roll_rms_arcsec"] < 0.5 * data["raw_roll_rms_arcsec"]
    assert 2.7 < data["mean_nees"] < 3.3  # 2000 windows: the mean NEES has σ ≈ 0.055


def test_showcase_is_reproducible(tmp_path):
    cli.main(["showcase", "-o", str(tmp_path / "a")])
    cli.main(["showcase", "-o", str(tmp_path / "b")])
    assert (tmp_path / "a" / "showcase.json").read_bytes() == (tmp_path / "b" / "showcase.json").read_bytes()


def test_version_and_missing_command(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert "boresight" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:
        cli.main([])
    assert exc.value.code == 2


_ROW = re.compile(
    r"^  (?P<axis>\S.*?)\s+(?P<est>-?\d+\.\d{3})\s+(?P<true>-?\d+\.\d{3})\s+(?P<err>-?\d+\.\d{3})"
    r"\s+(?P<sigma>\d+\.\d{3})\s+(?P<crlb>\d+\.\d{3}|-)\s+(?P<z>-?\d+\.\d{2})$"
)


def test_demo_simulates_calibrates_and_prints_estimated_vs_true(tmp_path, capsys):
    assert cli.main(["demo", "-o", str(tmp_path), "-q"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("boresight demo: paper-acac simulated with seed 20260320 (the scenario's)")
    assert "q_VA (direct GLS: positions and drifts)" in out
    assert "q_VT head 0" in out
    assert "CRLB" in out
    assert "err/σ" in out
    rows = [m.groupdict() for m in map(_ROW.match, out.splitlines()) if m]
    assert len(rows) >= 9  # q_VA direct, q_VA windows, q_SA (at least): three axes each
    assert len(rows) % 3 == 0
    for i, r in enumerate(rows):
        est, true, err, sig, z = (float(r[k]) for k in ("est", "true", "err", "sigma", "z"))
        # the error is the rotation between the two, est − true to first order: the second order is
        # below |est| |true| (rad) of the three axes of the same product, plus the rounding
        triple = rows[3 * (i // 3) : 3 * (i // 3) + 3]
        norm = [np.hypot.reduce([float(t[c]) for t in triple]) for c in ("est", "true")]
        assert err == pytest.approx(est - true, abs=2e-3 + norm[0] * norm[1] * ARCSEC), r
        assert z == pytest.approx(err / sig, abs=0.01 + 1e-3 / sig), r
        assert abs(z) < 4.0, r  # an honest σ: no error beyond 4σ
        if r["crlb"] != "-":
            # not far below the independent bound: its slow-error model (the simulator's periodic and
            # field-of-view terms) and the estimator's (exponential, declared σ) differ by a few %
            assert sig >= 0.9 * float(r["crlb"]), r
    assert (tmp_path / "report" / "index.html").is_file()
    assert (tmp_path / "run" / "truth.json").is_file()


def test_calibrate_progress_reaches_the_end(tmp_path, capsys):
    run = tmp_path / "run"
    assert cli.main(["simulate", "paper-acac", "-o", str(run), "-q"]) == 0
    cfg = tmp_path / "c.toml"
    cfg.write_text("[report]\nfigures = false\n")
    capsys.readouterr()
    assert cli.main(["calibrate", str(run), "-o", str(tmp_path / "rep"), "--config", str(cfg)]) == 0
    err = capsys.readouterr().err.splitlines()
    steps = [ln for ln in err if ln.startswith("calibrate [")]
    assert steps[0] == "calibrate [------] 0/6 load"
    assert steps[-1] == "calibrate [######] 6/6 done"
    counts = [int(ln.split("] ")[1].split("/")[0]) for ln in steps]
    assert counts == sorted(counts)


def test_study_help_lists_subcommands_and_their_options(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["study", "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "study_argv" not in text
    for word in ("run", "report", "replay", "STUDY.toml", "--workers", "--scheduler", "--max-runs", "RUN_ID"):
        assert word in text, word
