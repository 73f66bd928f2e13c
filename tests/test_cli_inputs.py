"""Inputs the first hour with her-cosim tripped over (issue 23): each is refused with one line and
exit status 2, or now works as documented, from any folder."""

from __future__ import annotations

import json
import re

import pytest

from her_cosim import __version__
from her_cosim.cli import main
from her_cosim.sweep import load_spec


def _one_line(capsys, *needles: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("her-cosim") and " error: " in err, err
    for n in needles:
        assert n in err, err
    return err


@pytest.mark.parametrize("h", ["10", "0.0007", "7"])
def test_an_h_that_does_not_divide_t_end_is_refused(capsys, h):
    """h = 10 s ran zero steps (t95 = None, exit 0); h = 0.0007 s silently stopped at 5.9997 s."""
    assert main(["run", "flat", "--set", f"h={h}"]) == 2
    _one_line(capsys, f"h = {float(h)!r} s", "t_end = 6.0 s")


def test_version_answers(capsys):
    assert main(["--version"]) == 0 and capsys.readouterr().out == f"her-cosim {__version__}\n"


def test_a_built_in_study_by_name_from_any_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert load_spec("mu_mismatch").name == "mu_mismatch"
    assert main(["sweep", "studies/mu_mismatch.toml"]) == 2  # a relative path is the cwd's
    _one_line(capsys, "no such file", "mu_mismatch, rough_terrains")


def test_a_sweep_writes_under_the_current_folder(tmp_path, monkeypatch, capsys):
    """It wrote into the checkout's build/sweeps/ from anywhere."""
    (tmp_path / "s.toml").write_text('name = "tiny"\nbase = "flat"\ncontrollers = ["tvc"]\n'
                                     '[axes]\nt_end = 0.05\n')
    monkeypatch.chdir(tmp_path)
    assert main(["sweep", "s.toml", "--workers", "1", "--quiet"]) == 0
    assert (tmp_path / "build" / "sweeps" / "tiny" / "runs.csv").is_file()


def test_write_config_makes_the_bundle_folder(tmp_path, monkeypatch, capsys):
    """The README's ``--write-config b/rough.cfg`` failed: there was no b/."""
    monkeypatch.chdir(tmp_path)
    assert main(["hil", "rough", "--write-config", "b/rough.cfg"]) == 0
    assert (tmp_path / "b" / "rough.cfg").is_file()
    assert (tmp_path / "b" / "rough.cfg.fmus" / "HER" / "modelDescription.xml").is_file()


def test_one_line_summaries_are_rounded_json_is_not(capsys):
    """``t95 = 0.9410000000000001`` was printed raw."""
    assert main(["run", "flat", "--set", "t_end=2"]) == 0
    line = capsys.readouterr().out
    assert "t95 = 1." in line and not re.search(r"\d\.\d{4,}", line), line
    assert main(["run", "flat", "--set", "t_end=2", "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert f"t95 = {m['t95']:.3f} s" in line and f"P_ss = {m['P_ss']:.1f} W" in line, line


def test_the_cli_names_are_the_modules_names():
    """her_cosim.names holds what the parser needs without importing the modules that own it."""
    from her_cosim.algorithms import ALGORITHMS
    from her_cosim.names import ALGORITHM_NAMES, SCENARIO_IDS
    from her_cosim.scenarios import BUILTIN

    assert tuple(ALGORITHMS) == ALGORITHM_NAMES and tuple(BUILTIN) == SCENARIO_IDS


def test_a_stop_time_that_is_not_whole_steps_is_refused_by_cosim(tmp_path, capsys):
    """``cosim --t-end 1.0005`` ran to 1.0 s (the steps were floored)."""
    ssp = tmp_path / "flat.ssp"
    assert main(["export-ssp", "flat", "--controller", "tvc", "--out", str(ssp)]) == 0
    capsys.readouterr()
    assert main(["cosim", str(ssp), "--t-end", "1.0005"]) == 2
    _one_line(capsys, str(ssp), "does not divide t_end = 1.0005 s")
