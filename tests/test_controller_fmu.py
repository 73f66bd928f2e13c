"""DRTC.fmu and TVC.fmu (pythonfmu): valid FMUs, the Python classes' torques bit for bit, FMU
state."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from controllers import DRTC, TVC, RobotModel
from her_cosim.controller_fmu import build_controller_fmu, controller_fmu_path
from her_cosim.controller_fmu.unit import ControllerFMU
from her_cosim.errors import ScenarioError
from her_cosim.master import run
from her_cosim.plant import Plant
from her_cosim.scenarios import get_scenario
from her_cosim.simulate import simulate

LAWS = {"drtc": DRTC, "tvc": TVC}


@pytest.fixture(scope="module")
def rough_runs(her_fmu):
    """The recorded rough runs (1 s) of the Python classes through our master."""
    s = get_scenario("rough").with_overrides(t_end=1.0)
    return s, {law: simulate(s, law) for law in LAWS}


@pytest.mark.parametrize("law", LAWS)
def test_validate_fmu_is_clean(law):
    assert validate_fmu(str(controller_fmu_path(law))) == []


@pytest.mark.parametrize("law", LAWS)
def test_interface_follows_the_contract(law, her_fmu):
    import fmpy

    md = fmpy.read_model_description(str(controller_fmu_path(law)))
    plant = {v.name: v for v in fmpy.read_model_description(str(her_fmu)).modelVariables}
    cs = md.coSimulation
    assert cs.modelIdentifier == law.upper() and not cs.needsExecutionTool
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert "libpython 3.11" in md.description
    by = {v.name: v for v in md.modelVariables}
    cls = LAWS[law]
    ins = [v.name for v in md.modelVariables if v.causality == "input"]
    assert ins == [*cls.inputs, "Vd"]
    for name in cls.inputs:  # the plant's type, unit and description (Booleans stay Boolean)
        assert (by[name].type, by[name].unit, by[name].description) == (
            plant[name].type,
            plant[name].unit,
            plant[name].description,
        )
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert outs == ["T1", "T2", *("ctrl." + d for d in cls.diag_names)]
    assert by["T1"].unit == "N.m" and by["Vd"].unit == "m/s"
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    model = RobotModel()
    for name in (
        "m",
        "I",
        "r",
        "L1",
        "L2",
        "h1",
        "h2",
        "K",
        "c",
        "Fsat1",
        "Fsat2",
        "g",
        "mu",
        "sf",
        "Kp",
    ):
        assert params[name].variability == "fixed" and float(params[name].start) == getattr(
            model, name
        )
    assert ("tie_break" in params) == (law == "drtc")
    # direct feedthrough: every output depends on every input, in Outputs and InitialUnknowns
    inputs = {by[n] for n in ins}
    for unknown in (*md.outputs, *md.initialUnknowns):
        assert set(unknown.dependencies) == inputs


@pytest.mark.parametrize("law", LAWS)
def test_replay_of_rough_run_gives_the_class_torques_bit_for_bit(law, rough_runs):
    """Each recorded step's measurements set on the FMU (fmpy) give the Python class's command."""
    scenario, runs = rough_runs
    res = runs[law]
    cls = LAWS[law]
    ctrl = cls(scenario.Vd)
    rows = res.data[:-1]  # the last row has no command
    with ControllerFMU(controller_fmu_path(law), vd=scenario.Vd) as unit:
        for k, row in enumerate(rows):
            meas = {n: row[n] for n in cls.inputs}
            t = float(row["time"])
            want, got = ctrl(t, meas), unit(t, meas)
            assert (got.T1, got.T2) == (want.T1, want.T2) == (row["T1"], row["T2"]), k
            np.testing.assert_array_equal(
                [got.diag[d] for d in cls.diag_names], [want.diag[d] for d in cls.diag_names]
            )
    assert len(rows) == 1000


@pytest.mark.parametrize("law", LAWS)
def test_closed_loop_in_our_master_equals_the_python_class(law, rough_runs, her_fmu):
    scenario, runs = rough_runs
    ref = runs[law]
    with (
        ControllerFMU(controller_fmu_path(law), vd=scenario.Vd) as unit,
        Plant(scenario.fmu_parameters(), fmu=her_fmu) as plant,
    ):
        res = run(plant, unit, scenario.t_end, scenario.h)
    assert res.names == ref.names and res.end_reason == ref.end_reason
    np.testing.assert_array_equal(
        res.data.view((float, len(res.names))), ref.data.view((float, len(ref.names)))
    )


def test_state_round_trip_and_serialization():
    meas = {
        "V_L": 0.3,
        "alpha": 0.1,
        "omega": 0.01,
        "wheel1.xi": -0.004,
        "wheel1.xi_dot": 0.0,
        "wheel1.gamma": 0.12,
        "wheel1.contact": 1.0,
        "wheel2.xi": -0.005,
        "wheel2.xi_dot": 0.01,
        "wheel2.gamma": 0.09,
        "wheel2.contact": 1.0,
    }
    want = DRTC(0.5)(0.0, meas)
    with (
        ControllerFMU(controller_fmu_path("drtc"), vd=0.5) as a,
        ControllerFMU(controller_fmu_path("drtc"), vd=0.5, parameters={"mu": 0.2}) as b,
    ):
        assert a(0.0, meas).T2 == want.T2
        slave = a._slave
        state = slave.getFMUstate()
        data = slave.serializeFMUstate(state)
        changed = a(1e-3, {**meas, "V_L": 1.5})
        assert changed.T2 != want.T2
        slave.setFMUstate(state)
        vr = a._out_vr
        assert slave.getReal(vr[:2]) == [want.T1, want.T2]
        slave.freeFMUstate(state)
        # another instance (other mu) takes the serialized state: inputs and parameters
        b._slave.setFMUstate(b._slave.deSerializeFMUstate(data))
        assert b._slave.getReal(b._out_vr[:2]) == [want.T1, want.T2]


def test_export_with_parameters(tmp_path):
    meas = {"V_L": 0.2, "alpha": 0.05}
    path = build_controller_fmu("tvc", tmp_path, control={"Kp": 4.0, "m": 100.0}, vd=0.7)
    assert path == tmp_path / "TVC.fmu"
    want = TVC(0.7, RobotModel(Kp=4.0, m=100.0))(0.0, meas)
    with ControllerFMU(path) as unit:
        got = unit(0.0, meas)
    assert (got.T1, got.diag["a_des"]) == (want.T1, want.diag["a_des"])


@pytest.mark.parametrize(
    "control, message",
    [
        ({"muu": 0.3}, "unknown parameter(s) muu"),
        ({"mu": -1.0}, "RobotModel.mu must be > 0"),
        ({"tie_break": "coin"}, "tie_break must be"),
    ],
)
def test_bad_export_parameters_are_one_line(tmp_path, control, message):
    with pytest.raises(ScenarioError, match=message.replace("(", r"\(").replace(")", r"\)")) as exc:
        build_controller_fmu("drtc", tmp_path, control=control)
    assert "\n" not in str(exc.value)
    assert not list(tmp_path.iterdir())


def test_bad_parameter_at_run_time_is_an_fmi_error():
    from her_cosim.errors import FMUError

    with pytest.raises(FMUError, match="initialisation failed"):
        ControllerFMU(controller_fmu_path("drtc"), parameters={"sf": -2.0})


def test_errors_are_logged_and_outputs_nan_never_raised():
    """Bad values reach the slave as logged fmi2Error messages, nan outputs and a refused step."""
    import math

    with ControllerFMU(controller_fmu_path("tvc")) as unit:
        slave = unit._slave
        vd = next(v.valueReference for v in fmpy_vars(unit.fmu) if v.name == "Vd")
        slave.setReal([vd], [math.inf])
        cmd = unit(0.0, {"V_L": 0.0, "alpha": 0.0})
        assert math.isnan(cmd.T1) and math.isnan(cmd.T2)
        assert unit.errors and "desired speed" in unit.errors[-1]
        slave.setBoolean([vd], [True])  # a Real variable set as Boolean
        assert "is not of type Boolean" in unit.errors[-1]
        with pytest.raises(Exception, match="discard"):
            slave.doStep(0.0, 1e-3)


def fmpy_vars(path):
    import fmpy

    return fmpy.read_model_description(str(path)).modelVariables


_REPEATED_FAILURES = """
import gc, sys
sys.path[:0] = [{root!r}]
{setup}
for i in range(20):
    {body}
for i in range(5):
    junk = [dict(a=i) for i in range(50000)]
    gc.collect()
print("survived")
"""


def _run_child(setup: str, body: str, env: dict[str, str] | None = None):
    import os
    import subprocess
    import sys

    from her_cosim.fmu import repo_root

    code = _REPEATED_FAILURES.format(root=str(repo_root()), setup=setup, body=body)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                          env={**os.environ, **(env or {})})


def test_failing_initialisations_do_not_corrupt_the_process():
    """20 instances refusing their parameters, freed, then garbage collection: the process lives.
    (pythonfmu 0.7 releases the slave's Python objects twice after an exception inside an FMI call,
    which corrupted the heap: the slave logs errors instead of raising.)"""
    proc = _run_child(
        "from her_cosim.controller_fmu.unit import ControllerFMU\n"
        "from her_cosim.errors import FMUError\n"
        f"fmu = {str(controller_fmu_path('drtc'))!r}",
        "try:\n        ControllerFMU(fmu, parameters={'sf': -2.0})\n"
        "    except FMUError:\n        pass",
        env={"PYTHONMALLOC": "debug"},  # a double release would crash at once (next test)
    )
    assert proc.returncode == 0 and "survived" in proc.stdout, proc.stderr[-2000:]


def test_pythonfmu_double_release_after_an_exception(tmp_path):
    """Where the ``free(): corrupted`` abort comes from: a pythonfmu 0.7 slave that raises in an FMI
    call (here exitInitializationMode), instantiated and freed 20 times, kills the process."""
    from pythonfmu import FmuBuilder

    script = tmp_path / "raising_slave.py"
    script.write_text(
        "from pythonfmu import Fmi2Slave, Real, Fmi2Causality\n\n\n"
        "class Raising(Fmi2Slave):\n"
        "    def __init__(self, **kwargs):\n"
        "        super().__init__(**kwargs)\n"
        "        self.y = 0.0\n"
        "        self.register_variable(Real('y', causality=Fmi2Causality.output))\n\n"
        "    def exit_initialization_mode(self):\n"
        "        raise ValueError('refused')\n\n"
        "    def do_step(self, t, h):\n"
        "        return True\n"
    )
    import sys

    saved = list(sys.path)
    try:
        fmu = FmuBuilder.build_FMU(script, dest=tmp_path)
    finally:
        sys.path[:] = saved
        sys.modules.pop("raising_slave", None)
    proc = _run_child(
        "import fmpy\nfrom fmpy.fmi2 import FMU2Slave\n"
        f"fmu = {str(fmu)!r}\nmd = fmpy.read_model_description(fmu)\nd = fmpy.extract(fmu)",
        "s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier='Raising',"
        " instanceName='r')\n"
        "    s.instantiate()\n    s.setupExperiment(startTime=0)\n    s.enterInitializationMode()\n"
        "    try:\n        s.exitInitializationMode()\n    except Exception:\n        pass\n"
        "    s.freeInstance()",
        # Python's debug allocator fills freed blocks, so the second release touches garbage on the
        # first instance: the crash does not depend on what the heap happens to hold.
        env={"PYTHONMALLOC": "debug"},
    )
    # If this starts passing, pythonfmu fixed cleanPyObject and the slave may raise again.
    assert proc.returncode in (-11, -6), (proc.returncode, proc.stdout[-300:], proc.stderr[-500:])


def test_export_fmu_command(tmp_path, capsys):
    from her_cosim.cli import main

    assert (
        main(
            [
                "export-fmu",
                "drtc",
                "--out",
                str(tmp_path),
                "--set",
                "control.mu=0.4",
                "--set",
                "control.tie_break=paper",
            ]
        )
        == 0
    )
    assert capsys.readouterr().out.strip() == str(tmp_path / "DRTC.fmu")

    params = {
        v.name: v.start for v in fmpy_vars(tmp_path / "DRTC.fmu") if v.causality == "parameter"
    }
    assert (float(params["mu"]), params["tie_break"]) == (0.4, "paper")
    assert main(["export-fmu", "tvc", "--out", str(tmp_path), "--set", "plant.mu=0.4"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "control.NAME" in err


def test_a_custom_export_into_build_fmu_is_not_taken_for_the_default(tmp_path):
    """``export-fmu --set ...`` without --out writes build/fmu/TVC.fmu: the default path rebuilds
    it."""
    from her_cosim.controller_fmu.build import default_controller_fmu, is_default_build

    target = default_controller_fmu("tvc")
    build_controller_fmu("tvc", target.parent, control={"Kp": 9.0})
    assert not is_default_build(target, "tvc")
    assert controller_fmu_path("tvc") == target and is_default_build(target, "tvc")
    params = {v.name: v.start for v in fmpy_vars(target) if v.causality == "parameter"}
    assert float(params["Kp"]) == RobotModel().Kp
