"""The FMU's Model Exchange face: model description, directional derivatives against central
differences of
fmi2GetDerivatives, and a CVODE run of the ME face against the CS run (internal RK4) on flat and
rough."""

from __future__ import annotations

import fmpy
import numpy as np
import pytest

from her_cosim.linearize import INPUTS, STATES, ModelExchangePlant, simulate_me
from her_cosim.scenarios import get_scenario
from her_cosim.simulate import simulate


def test_model_description_has_both_interfaces_and_six_states(her_fmu):
    md = fmpy.read_model_description(str(her_fmu))
    assert md.coSimulation is not None and md.modelExchange is not None
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "HER"
    assert md.modelExchange.providesDirectionalDerivative
    assert [d.variable.name for d in md.derivatives] == [f"der({s})" for s in STATES]
    assert [d.variable.derivative.name for d in md.derivatives] == list(STATES)
    assert md.numberOfEventIndicators == 13  # docs/model.md "Events"


@pytest.mark.parametrize("params, q_shift, u", [
    ({"terrain.slope": 0.2}, (0.0, -0.004, 0.01, 0.9, 0.18, 0.05), (40.0, 30.0)),
    ({"terrain.kind": 3, "terrain.file": "rough_seed6.csv", "x0": 1.0},
     (0.3, 0.0, -0.02, 0.5, 0.1, -0.2), (20.0, 45.0)),
], ids=["slope", "rough"])
def test_directional_derivatives_match_central_differences_of_get_derivatives(her_fmu, params,
                                                                              q_shift, u):
    with ModelExchangePlant(params, her_fmu) as me:
        q = me.q0 + np.array(q_shift)
        me.set_point(q, u)
        J = me.jacobian([f"der({s})" for s in STATES], [*STATES, *INPUTS])
        p0 = np.concatenate([q, u])
        fd = np.empty_like(J)
        for j in range(8):
            step = 1e-5 * max(1.0, abs(p0[j]))
            plus, minus = p0.copy(), p0.copy()
            plus[j] += step
            minus[j] -= step
            me.set_point(plus[:6], plus[6:])
            fp = me.derivatives()
            me.set_point(minus[:6], minus[6:])
            fm = me.derivatives()
            fd[:, j] = (fp - fm) / (2 * step)
    scale = np.max(np.abs(fd), axis=0, keepdims=True)
    np.testing.assert_allclose(J, fd, rtol=1e-4, atol=1e-5 * float(np.max(scale)))
    assert np.array_equal(J[:3, 3:6], np.eye(3))  # der(x) = vx, der(y) = vy, der(alpha) = omega


def test_outputs_jacobian_of_states_is_identity_and_state_only_outputs_ignore_torques(her_fmu):
    with ModelExchangePlant({"terrain.slope": 0.2}, her_fmu) as me:
        me.set_point(me.q0, (30.0, 30.0))
        np.testing.assert_array_equal(me.jacobian(list(STATES), list(STATES)), np.eye(6))
        D = me.jacobian(["V_L", "alpha", "wheel1.xi", "wheel2.xi_dot", "wheel1.gamma"],
                        list(INPUTS))
        assert np.array_equal(D, np.zeros_like(D))
        # F = T / r below saturation
        assert abs(me.jacobian(["wheel1.F"], ["T1"])[0, 0] - 1 / 0.3) < 1e-6


# ME run (CVODE, rtol 1e-8) of the torques recorded in a CS run (RK4, 1 ms sub-steps), 3 s at h = 10
# ms. Stated tolerance: 5 mm/s in V_L, 1 mm in x, 1 mrad in alpha, 10 N (1.7 % of m g / 2) in N1,
# N2. The slope agrees to ~1e-6; the rough terrain's slope jumps of the centers curve are where the
# integrators differ.
TOL = {"V_L": 5e-3, "x": 1e-3, "alpha": 1e-3, "wheel1.N": 10.0, "wheel2.N": 10.0}


@pytest.mark.parametrize("scenario", ["flat", "rough"])
@pytest.mark.parametrize("controller", ["drtc", "tvc"])
def test_model_exchange_cvode_run_matches_cosimulation(her_fmu, scenario, controller):
    sc = get_scenario(scenario).with_overrides(t_end=3.0, h=0.01)
    res = simulate(sc, controller, fmu=her_fmu)
    assert res.end_reason == "t_end"
    ok = np.isfinite(res["T1"])
    me = simulate_me(sc.fmu_parameters(), res["time"][ok], res["T1"][ok], res["T2"][ok], list(TOL),
                     3.0,
                     fmu=her_fmu)
    # the row after each torque change (fmpy records both sides of a time event)
    rows = [np.flatnonzero(np.isclose(me["time"], t, rtol=0, atol=1e-9))[-1] for t in res["time"]]
    for name, tol in TOL.items():
        err = np.max(np.abs(me[name][rows] - res[name]))
        assert err <= tol, f"{name}: ME vs CS differ by {err:.3g} (tolerance {tol:g})"
    assert res["x"][-1] > 0.3  # it went somewhere
