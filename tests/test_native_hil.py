"""The native bench loop her-hil: the Python master's results, timing report, and one-line
errors."""

from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pytest

from her_cosim.cli import main
from her_cosim.errors import HerError
from her_cosim.master import RunResult
from her_cosim.metrics import METRIC_KEYS, metrics
from her_cosim.native import hil_path, run_hil, write_bundle
from her_cosim.scenarios import BUILTIN
from her_cosim.simulate import simulate


@pytest.mark.parametrize("law", ["drtc", "tvc"])
def test_native_loop_gives_the_python_masters_results_on_flat(law, tmp_path):
    """her-hil (C++ loop, both FMUs through the C API) against our master with the Python class.

    Measured: every recorded signal is bit-identical (the same FMI calls in the same order on the
    same plant binary, the laws bit-identical, and the CSV written with %.17g, which round-trips a
    double); the issue's bound is 1e-9 relative, asserted here as exact equality since that is what
    we measure.
    """
    s = BUILTIN["flat"]
    ref = simulate(s, law)
    r = run_hil(s, f"{law}-native", out=tmp_path / "flat.csv")  # result read from the .npy
    csv = RunResult.from_csv(tmp_path / "flat.csv")
    assert np.array_equal(csv.data.view(np.float64), r.result.data.view(np.float64), equal_nan=True)
    assert r.result.names == ref.names
    a, b = ref.data.view(np.float64), r.result.data.view(np.float64)
    assert a.shape == b.shape
    assert np.array_equal(a, b, equal_nan=True)
    m_ref = metrics(ref, s.Vd)
    assert {k: v for k, v in r.metrics.items() if k != "wall_s"} == {
        k: v for k, v in m_ref.items() if k != "wall_s"
    }
    assert r.report["steps"] == 6000 and r.report["end_reason"] == "t_end"


def test_native_loop_runs_the_extended_plant_like_the_master(tmp_path):
    """The extended plant (inertial wheels, DC drives; docs/model.md) in her-hil: every recorded
    signal bit-identical to our master's run of the same scenario with the C++ law (measured)."""
    s = BUILTIN["rough"].with_overrides(t_end=2.0, plant_variant="extended")
    ref = simulate(s, "drtc-native")
    r = run_hil(s, "drtc-native", out=tmp_path / "rough.csv")
    assert r.result.names == ref.names and "motor1.i" in ref.names
    assert np.array_equal(ref.data.view(np.float64), r.result.data.view(np.float64), equal_nan=True)
    assert np.max(np.abs(ref["motor1.i"])) > 1.0  # the drive carried current


def test_native_loop_ends_like_the_master_on_a_discard():
    """A slope that ends at x = 1.5 m: the plant discards the step that reaches it (end_of_terrain);
    the
    final row (the last successful sub-step's time, no command) is the master's too."""
    s = BUILTIN["flat"].with_overrides(plant={"terrain.x_max": 1.5})
    ref = simulate(s, "drtc")
    r = run_hil(s, "drtc-native")
    assert ref.end_reason == r.metrics["end_reason"] == "end_of_terrain"
    assert r.result.steps == ref.steps and 0.5 < r.metrics["t_end"] < 1.0
    assert np.array_equal(ref.data.view(np.float64), r.result.data.view(np.float64), equal_nan=True)


def test_unpaced_report_and_json_cli(capsys):
    assert main(["hil", "flat", "--set", "t_end=0.5", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(METRIC_KEYS) <= set(d)
    t = d["timing"]
    assert t["paced"] is False and t["overruns"] is None and t["jitter_p50_us"] is None
    assert 0 < t["exec_p50_us"] <= t["exec_p99_us"] <= t["exec_p999_us"] <= t["exec_max_us"]
    assert d["steps"] == 500 and d["t_end"] == 0.5
    assert d["real_time_factor"] == pytest.approx(0.5 / d["wall_s"], rel=1e-4)


def test_paced_run_keeps_the_wall_clock():
    r = run_hil(BUILTIN["flat"].with_overrides(t_end=0.2), "drtc-native", realtime=True)
    t = r.report["timing"]
    assert t["paced"] is True and isinstance(t["overruns"], int)
    assert 0.0 <= t["jitter_p50_us"] <= t["jitter_max_us"]
    # 200 steps of 1 ms take at least 0.199 s of wall time when paced (step 199 starts at 199 ms).
    assert r.report["wall_s"] >= 0.199
    assert r.report["real_time_factor"] <= 1.01


def test_refused_real_time_priority_is_one_notice(tmp_path):
    """SCHED_FIFO refused (priority out of range: EINVAL): a notice, the run goes on."""
    s = BUILTIN["flat"].with_overrides(t_end=0.05)
    cfg = write_bundle(tmp_path / "p.cfg", s, realtime=True)
    proc = subprocess.run(
        [str(hil_path()), str(cfg), "rt_priority=1000"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    notices = [ln for ln in proc.stderr.splitlines() if ln.startswith("her-hil: notice: ")]
    assert any("SCHED_FIFO priority 1000 refused" in n for n in notices), proc.stderr
    rep = json.loads(proc.stdout)
    assert rep["rt"]["sched_fifo"] is False and rep["timing"]["paced"] is True
    assert rep["steps"] == 50


def test_bundle_runs_without_python(tmp_path):
    cfg = write_bundle(tmp_path / "flat.cfg", BUILTIN["flat"].with_overrides(t_end=0.1))
    out = tmp_path / "flat.csv"
    proc = subprocess.run(
        [str(hil_path()), str(cfg), f"out={out}"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["steps"] == 100
    assert out.read_text().splitlines()[0].startswith("time,x,y,alpha")


# ---- bad input: one clear line, exit status 2, never a crash -------------------------------------


def _hil(*args: str):
    return subprocess.run([str(hil_path()), *args], capture_output=True, text=True, timeout=60)


def _one_error_line(proc, *needles: str) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("her-hil: error: "), proc.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def bundle(tmp_path):
    return write_bundle(tmp_path / "b.cfg", BUILTIN["flat"].with_overrides(t_end=1.0))


def test_missing_fmu_folder(bundle, tmp_path):
    _one_error_line(
        _hil(str(bundle), f"plant={tmp_path / 'nowhere'}"), "plant", "modelDescription.xml"
    )
    _one_error_line(_hil(str(tmp_path / "missing.cfg")), "cannot read the configuration")


def test_wrong_guid_is_refused_by_the_fmu(bundle):
    md = bundle.with_name("b.cfg.fmus") / "HERControl" / "modelDescription.xml"
    text = md.read_text()
    md.write_text(text.replace('guid="{', 'guid="{0', 1))
    _one_error_line(_hil(str(bundle)), "controller", "fmi2Instantiate failed", "GUID")


def test_fmu_error_mid_run(bundle):
    """The plant returns fmi2Error from fmi2DoStep when a step goes beyond the declared stopTime."""
    line = _one_error_line(
        _hil(str(bundle), "stop_time=0.5"), "plant", "fmi2DoStep", "fmi2Error", "stopTime"
    )
    assert "t = 0.5" in line


def test_bad_keys_and_values(bundle):
    _one_error_line(_hil(str(bundle), "speed=3"), "unknown key 'speed'")
    _one_error_line(_hil(str(bundle), "h=fast"), "key h")
    _one_error_line(_hil(str(bundle), "controller.law=pid"), "controller", "drtc or tvc")
    _one_error_line(_hil(str(bundle), "plant.nothing=1"), "plant", "nothing")
    _one_error_line(_hil(str(bundle), "controller.mu=-1"), "controller", "mu")
    _one_error_line(_hil(str(bundle), "out=/nonexistent/dir/x.csv"), "cannot write")


def test_cli_errors_are_one_line(capsys, tmp_path):
    assert (
        main(
            ["hil", "flat", "--controller", "drtc-native", "--out", str(tmp_path / "no" / "x.csv")]
        )
        == 2
    )
    assert "does not exist" in capsys.readouterr().err
    with pytest.raises(HerError, match="native laws only"):
        run_hil(BUILTIN["flat"], "drtc")
    with pytest.raises(HerError, match="Gauss-Seidel"):
        run_hil(BUILTIN["flat"].with_overrides(delay=2), "drtc-native")


def test_run_with_the_native_controller_cli(capsys):
    assert main(["run", "flat", "--controller", "drtc-native", "--set", "t_end=0.3", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["steps"] == 300 and math.isfinite(d["V_end"])
