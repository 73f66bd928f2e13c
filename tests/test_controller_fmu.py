"""DRTC.fmu and TVC.fmu (pythonfmu): valid FMUs, the Python classes' torques bit for bit, FMU state."""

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
        assert (by[name].type, by[name].unit, by[name].description) == \
            (plant[name].type, plant[name].unit, plant[name].description)
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert outs == ["T1", "T2", *("ctrl." + d for d in cls.diag_names)]
    assert by["T1"].unit == "N.m" and by["Vd"].unit == "m/s"
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    model = RobotModel()
    for name in ("m", "I", "r", "L1", "L2", "h1", "h2", "K", "c", "Fsat1", "Fsat2", "g", "mu", "sf", "Kp"):
        assert params[name].variability == "fixed" and float(params[name].start) == getattr(model, name)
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
            np.testing.assert_array_equal([got.diag[d] for d in cls.diag_names],
                                          [want.diag[d] for d in cls.diag_names])
    assert len(rows) == 1000


@pytest.mark.parametrize("law", LAWS)
def test_closed_loop_in_our_master_equals_the_python_class(law, rough_runs, her_fmu):
    scenario, runs = rough_runs
    ref = runs[law]
    with ControllerFMU(controller_fmu_path(law), vd=scenario.Vd) as unit, \
            Plant(scenario.fmu_parameters(), fmu=her_fmu) as plant:
        res = run(plant, unit, scenario.t_end, scenario.h)
    assert res.names == ref.names and res.end_reason == ref.end_reason
    np.testing.assert_array_equal(res.data.view((float, len(res.names))), ref.data.view((float, len(ref.names))))


def test_state_round_trip_and_serialization():
    meas = {"V_L": 0.3, "alpha": 0.1, "omega": 0.01, "wheel1.xi": -0.004, "wheel1.xi_dot": 0.0,
            "wheel1.gamma": 0.12, "wheel1.contact": 1.0, "wheel2.xi": -0.005, "wheel2.xi_dot": 0.01,
            "wheel2.gamma": 0.09, "wheel2.contact": 1.0}
    want = DRTC(0.5)(0.0, meas)
    with ControllerFMU(controller_fmu_path("drtc"), vd=0.5) as a, \
            ControllerFMU(controller_fmu_path("drtc"), vd=0.5, parameters={"mu": 0.2}) as b:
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


@pytest.mark.parametrize("control, message", [
    ({"muu": 0.3}, "unknown parameter(s) muu"),
    ({"mu": -1.0}, "RobotModel.mu must be > 0"),
    ({"tie_break": "coin"}, "tie_break must be"),
])
def test_bad_export_parameters_are_one_line(tmp_path, control, message):
    with pytest.raises(ScenarioError, match=message.replace("(", r"\(").replace(")", r"\)")) as exc:
        build_controller_fmu("drtc", tmp_path, control=control)
    assert "\n" not in str(exc.value)
    assert not list(tmp_path.iterdir())


def test_bad_parameter_at_run_time_is_an_fmi_error():
    from her_cosim.errors import FMUError

    with pytest.raises(FMUError, match="initialisation failed"):
        ControllerFMU(controller_fmu_path("drtc"), parameters={"sf": -2.0})
