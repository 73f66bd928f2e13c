"""Physics of the plant FMU against hand-derived values (MODEL.md): equilibria, energy balance,
acceleration, saturation, friction, contact loss and flip-over."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import fsolve

from her_cosim.terrain import rough_profile, write_table

M, G, K, R, MU, FSAT = 120.0, 9.8, 1e5, 0.3, 0.5, 320.0
L1 = L2 = 0.7  # m, CM to each axle
H = 0.425  # m, unloaded leg length h1 = h2


def slope_statics(F1: float, F2: float, theta: float) -> tuple[float, float, float]:
    """Normal forces N1, N2 (N) and chassis pitch alpha (rad) of the robot at rest (or at constant
    speed) on a straight slope theta with traction F1, F2 (N), solved by hand from MODEL.md.

    Unknowns Fs1, Fs2 and beta = alpha - theta (so delta_i = -beta): both wheel centres lie on the
    line offset by r, so tan(beta) = (d2 - d1) / (L1 + L2) with legs d_i = h - Fs_i / K; the ground
    forces N_i = (Fs_i - F_i sin delta) / cos delta (7) carry the weight's normal component; the
    moment about the CM, -L1 Fs1 + L2 Fs2 + d1 A1 + d2 A2 with A_i = F_i / cos delta - Fs_i tan
    delta (6), vanishes.
    """

    def equations(u):
        Fs1, Fs2, beta = u
        cd, sd = math.cos(-beta), math.sin(-beta)
        d1, d2 = H - Fs1 / K, H - Fs2 / K
        A1, A2 = F1 / cd - Fs1 * sd / cd, F2 / cd - Fs2 * sd / cd
        N = (Fs1 - F1 * sd) / cd + (Fs2 - F2 * sd) / cd
        return [N - M * G * math.cos(theta), -L1 * Fs1 + L2 * Fs2 + d1 * A1 + d2 * A2,
                math.tan(beta) - (d2 - d1) / (L1 + L2)]

    Fs1, Fs2, beta = fsolve(equations, [M * G / 2, M * G / 2, 0.0], xtol=1e-13)
    cd, sd = math.cos(-beta), math.sin(-beta)
    return (Fs1 - F1 * sd) / cd, (Fs2 - F2 * sd) / cd, theta + beta


def _run(plant, t, T1=0.0, T2=0.0, h=1e-3):
    plant.set_torques(T1, T2)
    for _ in range(int(round(t / h))):
        assert plant.step(h), plant.end_reason
    return plant.outputs()


def test_level_ground_at_rest(make_plant):
    p = make_plant()
    o = p.outputs()
    assert o["wheel1.N"] == pytest.approx(M * G / 2, rel=1e-9)
    assert o["wheel2.N"] == pytest.approx(M * G / 2, rel=1e-9)
    assert o["wheel1.xi"] == pytest.approx(-M * G / (2 * K), rel=1e-9)
    assert o["wheel2.xi"] == pytest.approx(-M * G / (2 * K), rel=1e-9)
    assert o["alpha"] == pytest.approx(0.0, abs=1e-12)
    assert p.get("F_hold") == pytest.approx(0.0, abs=1e-9)
    o = _run(p, 1.0)
    assert abs(o["vx"]) < 1e-12 and abs(o["vy"]) < 1e-9 and abs(o["x"]) < 1e-12


def test_slope_at_rest_and_holding_force(make_plant):
    p = make_plant({"terrain.slope": 0.2})
    theta = math.atan(0.2)
    F_hold = p.get("F_hold")
    # Equal holding forces carry the weight's slope component exactly (measured 1.7e-13 relative).
    assert 2 * F_hold == pytest.approx(M * G * math.sin(theta), rel=2e-11)
    p.set_torques(F_hold * R, F_hold * R)
    o = p.outputs()
    N1, N2, alpha = slope_statics(F_hold, F_hold, theta)
    # Against the hand statics: measured 2.4e-14 relative (N) and 1.4e-16 rad, the equilibrium
    # solve's residual; N1 + N2 = m g cos(theta) to 5e-15 relative.
    assert o["wheel1.N"] == pytest.approx(N1, rel=3e-12)
    assert o["wheel2.N"] == pytest.approx(N2, rel=3e-12)
    assert o["alpha"] == pytest.approx(alpha, abs=1e-13)
    assert o["wheel1.N"] + o["wheel2.N"] == pytest.approx(M * G * math.cos(theta), rel=1e-12)
    assert o["wheel1.N"] > o["wheel2.N"]  # MODEL.md: about 646 N and 507 N
    # the equilibrium really holds (measured 1e-15 m/s, 2e-17 m)
    o = _run(p, 1.0, F_hold * R, F_hold * R)
    assert abs(o["V_L"]) < 1e-12 and abs(o["x"]) < 1e-12


@pytest.mark.parametrize("terrain", ["slope", "rough"])
def test_energy_balance_zero_torque(make_plant, tmp_path, terrain):
    """Rolling freely: mechanical energy lost equals the damper dissipation (MODEL.md check)."""
    if terrain == "slope":
        params = {"terrain.slope": 0.2}
    else:
        x, y = rough_profile(seed=6, x_min=-15.0, x_max=5.0)
        params = {"terrain.kind": 3, "terrain.file": str(write_table(tmp_path / "r.csv", x, y)),
                  "x0": 0.0}
    p = make_plant(params)
    e0 = p.outputs()["energy_mech"]
    y0 = p.outputs()["y"]
    o = _run(p, 2.5)
    potential_lost = M * G * (y0 - o["y"])
    assert potential_lost > 50.0  # it really rolled downhill
    balance = e0 - o["energy_mech"] - o["energy_damper"]
    # Measured: slope 5.7e-10 (RK4 at 1 ms), rough 1.9e-4 of the potential energy lost (contact and
    # slip switching make the integration first order there). A 0.1 % error in g gives 1e-3.
    tol = {"slope": 6e-8, "rough": 1e-2}[terrain]
    assert abs(balance) < tol * potential_lost, (balance, potential_lost)
    assert o["energy"] == 0.0  # no traction, no power


def test_equal_torques_level_ground_acceleration(make_plant):
    p = make_plant()
    T = 30.0
    o = _run(p, 1.0, T, T)
    # measured 3.7e-7: the chassis pitches back a little as it accelerates (a_L is along it)
    assert o["a_L"] == pytest.approx(2 * T / (R * M), rel=4e-5)
    assert not o["wheel1.slip"] and not o["wheel2.slip"]


@pytest.mark.parametrize("fsat, torques", [((FSAT, FSAT), (200.0, -500.0)),
                                           ((200.0, 320.0), (200.0, -500.0)),
                                           ((320.0, 150.0), (-500.0, 200.0))])
def test_saturation_clips_at_fsat(make_plant, fsat, torques):
    """Each wheel clips at its own Fsat_i, in both directions (mu = 2: friction does not limit)."""
    p = make_plant({"mu": 2.0, "Fsat1": fsat[0], "Fsat2": fsat[1]})
    p.set_torques(*torques)
    o = p.outputs()
    for i, (F, T) in enumerate(zip(fsat, torques), start=1):
        assert o[f"wheel{i}.F_cmd"] == math.copysign(F, T) == o[f"wheel{i}.F"]


def test_torque_above_mu_n_slips_and_transmits_mu_n(make_plant):
    p = make_plant()
    T = 0.3 * 300.0  # F_cmd = 300 N > mu N = 294 N on level ground
    p.set_torques(T, T)
    o = p.outputs()
    for i in (1, 2):
        assert o[f"wheel{i}.F_cmd"] == pytest.approx(300.0)
        assert o[f"wheel{i}.slip"] == 1.0
        assert o[f"wheel{i}.F"] == pytest.approx(MU * o[f"wheel{i}.N"], rel=1e-12)
    o = _run(p, 0.5, T, T)  # accelerating: load moves to the rear, which grips; the front slips on
    assert o["wheel1.slip"] == 0.0 and o["wheel1.F"] == pytest.approx(300.0)
    assert MU * o["wheel1.N"] > 300.0
    assert o["wheel2.slip"] == 1.0 and o["wheel2.F"] == pytest.approx(MU * o["wheel2.N"], rel=1e-12)
    ideal = make_plant({"ideal_grip": True})
    ideal.set_torques(T, T)
    assert ideal.outputs()["wheel1.F"] == pytest.approx(300.0)
    assert ideal.outputs()["wheel1.slip"] == 0.0


def test_drop_loses_contact(make_plant, tmp_path):
    x = np.round(np.arange(-3.0, 6.0 + 1e-9, 0.005), 10)
    y = np.where(x < 1.0, 0.0, -0.5)
    p = make_plant({"terrain.kind": 3,
                    "terrain.file": str(write_table(tmp_path / "drop.csv", x, y))})
    p.set_torques(30.0, 30.0)
    for _ in range(3000):
        assert p.step(1e-3)
        o = p.outputs()
        if not o["wheel2.contact"]:
            break
    else:
        pytest.fail("front wheel never left the ground")
    assert o["wheel2.x"] > 1.0  # past the edge
    assert o["wheel2.xi"] == 0.0 and o["wheel2.N"] == 0.0
    assert o["wheel2.F"] == 0.0 and o["wheel2.Fs"] == 0.0
    assert o["wheel1.contact"] == 1.0


def test_flip_ends_the_run(make_plant):
    p = make_plant({"terrain.slope": 0.2, "ideal_grip": True, "Fsat1": 1e5, "Fsat2": 1e5,
                    "motor_reaction_torque": True})
    p.set_torques(1500.0, 1500.0)
    for _ in range(5000):
        if not p.step(1e-3):
            break
    assert p.end_reason == "flipped"
    o = p.outputs()
    assert abs(o["alpha"]) <= math.pi / 2  # outputs keep the last valid state
    assert not p.step(1e-3)


def test_motor_reaction_torque_lifts_the_nose(make_plant):
    """With the reaction torque r F on the chassis the front unloads more while accelerating (lever
    h + r)."""
    a = make_plant()
    b = make_plant({"motor_reaction_torque": True})
    for p in (a, b):
        p.set_torques(60.0, 60.0)
    dN_a = a.outputs()["wheel1.N"] - a.outputs()["wheel2.N"]
    oa, ob = _run(a, 0.5, 60.0, 60.0), _run(b, 0.5, 60.0, 60.0)
    # Quasi-static load transfer on level ground: (N1 - N2) L = 2 F lever  (lever h + xi, or h + xi
    # + r).
    F = 200.0
    lever = 0.425 + oa["wheel1.xi"]
    assert oa["wheel1.N"] - oa["wheel2.N"] == pytest.approx(2 * F * lever / 0.7, rel=2e-2)
    assert ob["wheel1.N"] - ob["wheel2.N"] == pytest.approx(2 * F * (lever + R) / 0.7, rel=2e-2)
    assert dN_a == pytest.approx(0.0, abs=1e-6)  # at t = 0 the chassis has not pitched yet


def test_substep_convergence(make_plant):
    """RK4 with 1 ms and 0.25 ms sub-steps agree within 0.2 % on the rough terrain (contact and slip
    switching make the error first order there, so 1 ms is the accuracy limit of the default)."""
    finals = []
    for max_step in (1e-3, 2.5e-4):
        p = make_plant({"terrain.kind": 3, "terrain.file": "rough_seed6.csv",
                        "solver.max_step": max_step})
        finals.append(_run(p, 2.0, 40.0, 40.0))
    for name in ("x", "V_L", "alpha", "wheel1.N", "wheel2.N"):
        assert finals[0][name] == pytest.approx(finals[1][name], rel=2e-3, abs=1e-4), name
