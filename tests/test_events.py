"""State events of the paper's model (docs/model.md "Events"): the Model Exchange face's event
indicators let CVODE stop at contact loss, and ``solver.locate_events`` sub-steps Co-Simulation to
the same switches so that RK4 keeps its order across them."""

from __future__ import annotations

import fmpy
import numpy as np
import pytest

from her_cosim.plant import Plant
from her_cosim.scenarios import BUILTIN, get_scenario
from her_cosim.simulate import simulate

ROUGH = BUILTIN["rough"].fmu_parameters()


def _first_contact_loss_cs(her_fmu) -> float:
    """First contact loss under 40 N m on rough: CS at 0.01 ms sub-steps with located events, the
    contact indicators interpolated linearly to their first zero between 1 ms rows."""
    p = Plant({**ROUGH, "solver.max_step": 1e-5, "solver.locate_events": True}, fmu=her_fmu)
    try:
        p.set_torques(40.0, 40.0)
        t_prev, z_prev = 0.0, 1.0
        for k in range(2000):
            assert p.step(1e-3)
            z = min(p.get("event.wheel1.contact"), p.get("event.wheel2.contact"))
            t = (k + 1) * 1e-3
            if z < 0.0:
                return t_prev + (t - t_prev) * z_prev / (z_prev - z)
            t_prev, z_prev = t, z
    finally:
        p.close()
    raise AssertionError("no contact loss in 2 s")


def _first_contact_loss_me(her_fmu, events: bool, t_stop: float) -> float:
    sv = {**ROUGH, "solver.event_indicators": events, "T1": 40.0, "T2": 40.0}
    r = fmpy.simulate_fmu(str(her_fmu), fmi_type="ModelExchange", solver="CVode", stop_time=t_stop,
                          output_interval=1e-3, start_values=sv, relative_tolerance=1e-6,
                          output=["wheel1.contact", "wheel2.contact"])
    lost = (r["wheel1.contact"] < 0.5) | (r["wheel2.contact"] < 0.5)
    assert lost.any()
    return float(r["time"][np.argmax(lost)])


def test_cvode_locates_contact_loss_with_the_event_indicators(her_fmu):
    t_ref = _first_contact_loss_cs(her_fmu)  # measured 1.46283 s
    assert 1.4 < t_ref < 1.5
    with_events = _first_contact_loss_me(her_fmu, True, t_ref + 0.05)
    without = _first_contact_loss_me(her_fmu, False, t_ref + 0.05)
    # Measured at rtol 1e-6: 2.2e-6 s with the indicators (3e-6 at 1e-8: the reference's linear
    # interpolation); without them CVODE notices at the next output point, 1.7e-4 s late. 2e-5 s
    # (ten times the measured error: a hundred would not tell the two apart) separates them.
    assert abs(with_events - t_ref) < 2e-5
    assert without - t_ref > 1e-4


def test_event_indicators_off_are_constant(make_plant):
    """solver.event_indicators = false: every indicator reads 1 (no state events for an importer);
    on: the plant's values, e.g. both suspensions loaded at rest (Fs = m g / 2 on level ground)."""
    kinds = ("contact", "Fs", "slip_hi", "slip_lo", "motor_hi", "motor_lo")
    names = [f"event.wheel{i}.{k}" for i in (1, 2) for k in kinds] + ["event.flip"]
    off = make_plant({"solver.event_indicators": False})
    assert [off.get(n) for n in names] == [1.0] * 13
    on = make_plant()
    assert on.get("event.wheel1.Fs") == pytest.approx(120 * 9.8 / 2, rel=1e-9)
    assert on.get("event.flip") == pytest.approx(np.pi / 2, abs=1e-12)
    assert on.get("event.wheel1.motor_hi") == on.get("event.wheel1.motor_lo") == 320.0  # T = 0


def test_located_events_restore_the_order_across_contact_loss(her_fmu):
    """rough_fast with DRTC loses contact at about 3.4 s: without located events RK4 is first order
    across it, with them its error at 0.1 ms sub-steps is 11 times smaller (measured); the default
    run is the one without."""
    sc = get_scenario("rough_fast").with_overrides(t_end=3.6)
    ref = simulate(sc.with_overrides(plant={"solver.max_step": 1e-5}), "drtc", fmu=her_fmu)
    err = {}
    for locate in (False, True):
        r = simulate(sc.with_overrides(plant={"solver.max_step": 1e-4,
                                              "solver.locate_events": locate}), "drtc", fmu=her_fmu)
        err[locate] = float(np.max(np.abs(r["V_L"] - ref["V_L"])))
    # Measured: 2.4e-4 m/s without, 2.2e-5 with.
    assert err[True] < err[False] / 5
    assert err[False] == pytest.approx(2.4e-4, rel=0.5)
    default = simulate(sc, "drtc", fmu=her_fmu)
    off = simulate(sc.with_overrides(plant={"solver.locate_events": False}), "drtc", fmu=her_fmu)
    np.testing.assert_array_equal(default["V_L"], off["V_L"])
