"""Master and CLI under faults: the real console entry point in a subprocess (one stderr line, exit
2, no traceback), controller faults that keep the results, and the sensor-fault guard end to end.

(test_scenarios_e2e.py checks a few CLI errors in-process and a raising/NaN toy controller; these
add the subprocess view, more fault cases, saved CSVs and real DRTC/TVC.)
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from controllers.drtc import DRTC
from controllers.tvc import TVC
from her_cosim.master import RunResult, run
from her_cosim.plant import Plant
from her_cosim.scenarios import BUILTIN
from her_cosim.simulate import make_controller

from robustness_log import record

_BAD_TOML = {
    "syntax": "Vd = [",
    "wrong type": 'base = "flat"\nVd = "fast"',
    "infinite value": 'base = "flat"\nt_end = inf',
    "bad plant value": 'base = "flat"\n[plant]\nm = "heavy"',
    "plant refuses": 'base = "flat"\n[plant]\nmu = -1.0',
    "not a table": 'base = "flat"\nplant = 3',
    "empty": "",
    "binary": b"\xff\xfe\x00garbage",
}

_CASES = [
    ("malformed TOML scenario", f"toml:{k}") for k in _BAD_TOML
] + [
    ("unknown scenario", "run nope"),
    ("unknown scenario", "run missing.toml"),
    ("unknown controller", "run flat --controller pid"),
    ("unknown controller", "run flat --controller"),
    ("bad --set", "run flat --set Vd=abc"),
    ("bad --set", "run flat --set Vd"),
    ("bad --set", "run flat --set speed=1"),
    ("bad --set", "run flat --set h=0"),
    ("bad --set", "run flat --set Vd=nan"),
    ("bad --set", "run flat --set plant.zz=1"),
    ("bad --set", "run flat --set plant.m=-1"),
    ("bad --set", "run flat --set plant.terrain.kind=9"),
    ("bad --set", "run flat --set control.sf=abc"),
    ("unwritable output path", "run flat --out /nonexistent-dir/r.csv"),
    ("unwritable output path", "run flat --out /proc/r.csv"),
    ("unwritable output path", "run flat --out {tmp}"),
    ("unknown command", "frobnicate"),
]


@pytest.mark.parametrize("fault, args", _CASES, ids=[a for _, a in _CASES])
def test_cli_fault_is_one_stderr_line_nonzero_exit_no_traceback(her_fmu, tmp_path, fault, args):
    if args.startswith("toml:"):
        text = _BAD_TOML[args[5:]]
        path = tmp_path / "bad.toml"
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
        argv = ["run", str(path), "--set", "t_end=0.01"]
    else:
        argv = args.replace("{tmp}", str(tmp_path)).split()
    proc = subprocess.run([sys.executable, "-m", "her_cosim", *argv], capture_output=True,
                          text=True, timeout=120,
                          env={**__import__("os").environ, "HER_FMU": str(her_fmu)})
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode != 0, f"{argv}: exit 0"
    assert len(lines) == 1, f"{argv}: stderr has {len(lines)} lines:\n{proc.stderr}"
    assert "Traceback" not in proc.stderr and lines[0].startswith("her-cosim"), proc.stderr
    assert proc.stdout == "", proc.stdout
    record(f"CLI: {fault}", 1, "one stderr line, exit 2, no traceback")


# ---- controller faults
# ------------------------------------------------------------------------------

class _Faulty:
    """DRTC that misbehaves from step ``at`` on: raises, returns NaN, or drops a diagnostic."""

    def __init__(self, how: str, at: int) -> None:
        self.inner = DRTC(1.0)
        self.diag_names = self.inner.diag_names
        self.how, self.at, self.k = how, at, 0

    def __call__(self, t, meas):
        cmd = self.inner(t, meas)
        self.k += 1
        if self.k <= self.at:
            return cmd
        if self.how == "raise":
            raise ZeroDivisionError("model inverse failed")
        if self.how == "nan":
            return type(cmd)(math.nan, cmd.T2, cmd.diag)
        if self.how == "inf":
            return type(cmd)(cmd.T1, -math.inf, cmd.diag)
        if self.how == "missing_diag":
            return type(cmd)(cmd.T1, cmd.T2, {})
        # non-numeric diag
        return type(cmd)(cmd.T1, cmd.T2, {**cmd.diag, self.diag_names[0]: "n/a"})


@pytest.mark.parametrize("how", ["raise", "nan", "inf", "missing_diag", "text_diag"])
def test_controller_with_missing_diag_stops_and_keeps_results(her_fmu, tmp_path, how):
    """Regression (missing_diag/text_diag): a controller whose diag lacked a name or held text ended
    the run with a KeyError/ValueError traceback from the recording line; now every controller fault
    stops the run
    with the reason and the rows up to that step are kept and written."""
    with Plant(BUILTIN["flat"].fmu_parameters(), fmu=her_fmu) as plant:
        res = run(plant, _Faulty(how, 250), 2.0, 1e-3)
    assert res.end_reason.startswith("controller_error"), res.end_reason
    assert res.steps == 250 and len(res.data) == 251
    assert np.isfinite(res["T1"][:250]).all() and res["time"][-1] == pytest.approx(0.25)
    back = RunResult.from_csv(res.to_csv(tmp_path / "partial.csv"))
    np.testing.assert_array_equal(back["x"], res["x"])
    record("controller fault (raise / NaN / Inf / bad diag)", 1,
           "run stopped with the reason, rows so far saved")


# ---- sensor fault
# --------------------------------------------------------------------------------------

class _NaNSensor:
    """A Plant whose measurement ``name`` reads NaN at the communication points k in ``bad`` (the
    first
    outputs() call at that point: the controller's view; a later one for the record reads the
    truth)."""

    def __init__(self, plant: Plant, name: str, bad: set[int], h: float) -> None:
        self.plant, self.name, self.bad, self.h, self.seen = plant, name, bad, h, set()

    def __getattr__(self, attr):
        return getattr(self.plant, attr)

    def reader(self, names):
        """The controller's measurement path (the master reads declared inputs through it)."""
        return self.outputs

    def outputs(self):
        out = self.plant.outputs()
        k = round(self.plant.time / self.h)
        if k in self.bad and k not in self.seen:
            self.seen.add(k)
            out[self.name] = math.nan
        return out


@pytest.mark.parametrize("ctrl", ["drtc", "tvc"])
def test_nan_measurement_gives_zero_torque_and_flag_end_to_end(her_fmu, ctrl):
    cls = {"drtc": DRTC, "tvc": TVC}[ctrl]
    bad = {100, 101, 350}
    n_inputs = 0
    for name in cls.inputs:
        with Plant(BUILTIN["flat"].fmu_parameters(), fmu=her_fmu) as plant:
            res = run(_NaNSensor(plant, name, bad, 1e-3), make_controller(ctrl, 1.0), 0.5, 1e-3)
        assert res.end_reason == "t_end", (name, res.end_reason)
        flag = res["ctrl.sensor_fault"][:-1]
        idx = np.flatnonzero(flag == 1.0)
        assert set(idx) == bad, (name, idx)
        assert (res["T1"][idx] == 0.0).all() and (res["T2"][idx] == 0.0).all()
        assert np.isfinite(res["T1"][:-1]).all() and (flag[[k for k in range(len(flag))
                                                            if k not in bad]] == 0).all()
        n_inputs += 1
    record(f"NaN measurement ({ctrl.upper()})", n_inputs * len(bad),
           "zero torque and sensor_fault = 1 for that step; the run goes on")
