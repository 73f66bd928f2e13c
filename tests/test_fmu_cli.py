"""The her-cosim command line: info, drive, and errors as one line on stderr with exit status 2."""

from __future__ import annotations

import os
import subprocess
import sys

from her_cosim import cli
from her_cosim.fmu import default_fmu_file, is_stale


def test_info_lists_variables_with_units(her_fmu, capsys):
    assert cli.main(["info", "--fmu", str(her_fmu)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].split()[:5] == ["name", "causality", "type", "unit", "start"]
    by_name = {ln.split()[0]: ln.split() for ln in lines[1:]}
    assert by_name["m"][1:4] == ["parameter", "Real", "kg"]
    assert by_name["T1"][1:4] == ["input", "Real", "N.m"]
    assert by_name["wheel1.N"][1:4] == ["output", "Real", "N"]


def test_drive_prints_a_drive(her_fmu, capsys, monkeypatch):
    monkeypatch.setenv("HER_FMU", str(her_fmu))
    assert cli.main(["drive", "--t-end", "1.0"]) == 0
    out = capsys.readouterr().out.splitlines()
    rows = [ln.split() for ln in out[2:]]
    assert [float(r[0]) for r in rows] == [0.0, 0.5, 1.0]
    assert float(rows[-1][2]) > float(rows[0][2])  # V_L grows: 120 N.m beats the slope's 231 N


def test_error_is_one_line_exit_2(tmp_path):
    env = dict(os.environ, HER_FMU=str(tmp_path / "none.fmu"))
    proc = subprocess.run([sys.executable, "-m", "her_cosim", "info"], capture_output=True,
                          text=True, env=env)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "none.fmu" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_fmu_is_up_to_date_after_the_session_build(her_fmu):
    if os.environ.get("HER_FMU"):
        return
    assert her_fmu == default_fmu_file()
    assert not is_stale(her_fmu)
