"""The extended plant through the FMU (docs/model.md): the massless limit of the inertial wheel, the
energy balance of the DC drive, parameter errors and FMU states holding the drive states. The
analytic pins of the drive (T/J, V/R, no-load speed, torque-speed line) are C++ tests
(fmu/tests/test_plant_drive.cpp)."""

from __future__ import annotations

import numpy as np
import pytest

from her_cosim.errors import HerError
from her_cosim.scenarios import get_scenario
from her_cosim.simulate import simulate

SIGNALS = ("x", "V_L", "wheel2.N", "wheel2.F")


def _drive(make_plant, params, T1, T2, t_end=1.5, h=1e-3):
    p = make_plant(params)
    p.set_torques(T1, T2)
    rows = []
    for _ in range(int(round(t_end / h))):
        assert p.step(h), p.end_reason
        o = p.outputs()
        rows.append([o[n] for n in SIGNALS])
    return np.array(rows)


@pytest.mark.parametrize("T2", [60.0, 96.0], ids=["grip", "front-slips"])
def test_inertial_wheel_converges_to_the_massless_one(make_plant, T2):
    """J -> 0 with a stiff Janosi-Hanamoto curve (K = J): the inertial wheel's traction approaches
    the massless wheel's, first order in K, on the 0.2 slope under constant torques (60 N m grips,
    96 N m at the front exceeds mu N2 and spins the wheel)."""
    base = {"terrain.slope": 0.2, "solver.max_step": 1e-4}
    ref = _drive(make_plant, base, 60.0, T2)
    err = {}
    for J in (1e-2, 1e-3, 1e-4):
        ext = {**base, "wheel.model": "inertial", "friction.model": "janosi", "wheel.J1": J,
               "wheel.J2": J, "friction.janosi_K": J}
        err[J] = np.max(np.abs(_drive(make_plant, ext, 60.0, T2) - ref), axis=0)
    # Measured with 0.1 ms sub-steps: grip, |dF2| 0.32, 0.031, 0.0031 N (order 1.0) and |dV_L| 1e-4
    # m/s at K = 1e-4; with the front slipping, F2 = mu N2 in both and |dF2| stays at 0.55 N, the
    # one-step lag of the explicit chassis stage after the torque step at t = 0 (it is 8.9 N at 1 ms
    # sub-steps: first order in h).
    if T2 == 60.0:
        order = np.log10(err[1e-3][3] / err[1e-4][3])
        assert 0.9 < order < 1.1
        assert err[1e-4][3] < 0.01
    else:
        assert err[1e-4][3] < 1.0
    assert err[1e-4][1] < 1e-3  # V_L: measured 1.0e-4 (grip) and 1.3e-4 m/s (slip)
    assert err[1e-4][0] < 2e-3  # x: measured 1.2e-4 and 1.5e-4 m


def _balance(res):
    d = res.data
    delta = lambda n: d[n][-1] - d[n][0]  # noqa: E731
    stored = delta("energy_mech") + delta("energy_spin") + delta("energy_magnetic")
    lost = (delta("energy_damper") + delta("energy_joule") + delta("energy_friction")
            + delta("energy_gear"))
    return delta("energy_el"), delta("energy_el") - stored - lost


def test_energy_balance_of_the_dc_drive():
    """Electrical energy in = change of mechanical energy (wheel spin and armature field included)
    + damper + Joule + slip + gear losses, DRTC on rough for 4 s, inertial wheels, DC drives."""
    sc = get_scenario("rough").with_overrides(t_end=4.0)
    out = {}
    for h in (1e-3, 2.5e-4):
        res = simulate(sc.with_overrides(plant={"wheel.model": "inertial", "motor.model": "dc",
                                                "solver.max_step": h}), "drtc")
        assert res.end_reason == "t_end"
        out[h] = _balance(res)
    E_in = out[1e-3][0]
    # Measured: 658 J in; residual 1.0e-3 J at 1 ms sub-steps and 1.2e-3 J at 0.25 ms (1.6e-6 and
    # 1.8e-6 relative: the implicit traction stage closes the balance at either step); 2e-4 relative
    # is 100 times that.
    assert E_in == pytest.approx(657.2, rel=0.01)
    for h, (_, resid) in out.items():
        assert abs(resid) < 2e-4 * abs(E_in), h


@pytest.mark.parametrize("name, value", [
    ("wheel.J1", 0.0), ("motor.R", 0.0), ("motor.L", -1e-6), ("motor.i_max", 0.0),
    ("motor.gear", -2.0), ("friction.mu_k", 0.7), ("wheel.model", "rubber"),
    ("motor.model", "stepper"), ("friction.model", "magic"),
])
def test_bad_parameters_are_refused_by_name(make_plant, name, value):
    params = {"wheel.model": "inertial", name: value}
    with pytest.raises(HerError, match=name.replace(".", r"\.")):
        make_plant(params)


def test_an_instance_stays_usable_after_a_refused_parameter(her_fmu, tmp_path, capfd):
    """fmi2ExitInitializationMode refuses an unknown model name with fmi2Error and a message naming
    it; after fmi2Reset the same instance initializes with a good name and steps."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(her_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(her_fmu), str(tmp_path / "u")),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bad")
    slave.instantiate(loggingOn=True, callbacks=None)
    slave.setString([vr["wheel.model"]], ["rubber"])
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    with pytest.raises(Exception, match=r"status 3 \(error\)"):
        slave.exitInitializationMode()
    refused = 'parameter wheel.model must be "massless" or "inertial", not "rubber"'
    assert refused in capfd.readouterr().out
    slave.reset()
    slave.setString([vr["wheel.model"]], ["inertial"])
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.doStep(0.0, 0.01)
    assert slave.getReal([vr["wheel1.N"]])[0] == pytest.approx(588.0, rel=1e-3)  # m g / 2 at rest
    slave.terminate()
    slave.freeInstance()


def test_fmu_state_holds_the_drive_states(make_plant):
    """Get, step, set: the inertial wheel's spin and the armature currents come back exactly, and
    the run repeats bit for bit; a serialized state does the same."""
    p = make_plant({"wheel.model": "inertial", "motor.model": "dc", "terrain.slope": 0.2})
    p.set_torques(90.0, 90.0)
    p.run(0.3)
    saved, blob = p.get_state(), p.serialize()
    first = [p.outputs() for _ in range(1) if p.run(0.2)][0]
    p.set_state(saved)
    again = [p.outputs() for _ in range(1) if p.run(0.2)][0]
    p.deserialize(blob)
    third = [p.outputs() for _ in range(1) if p.run(0.2)][0]
    for name in ("wheel1.omega", "wheel2.omega", "motor1.i", "motor2.i", "x", "energy_el"):
        assert again[name] == first[name] == third[name], name
    assert first["motor1.i"] != 0.0 and first["wheel1.omega"] > 1.0
    p.free_state(saved)
