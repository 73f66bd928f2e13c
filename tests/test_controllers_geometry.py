"""Hand-computed cases for the DRTC internal model, DRTC's branches and TVC (MODEL.md)."""

from __future__ import annotations

import math

import pytest

from controllers.drtc import (
    CASE_BOTH_LOST,
    CASE_FRONT_LOST,
    CASE_REAR_LOST,
    CASE_SEGMENT,
    CASE_VERTEX,
    DRTC,
)
from controllers.params import RobotModel
from controllers.traction_model import (
    COS_MIN,
    drift_acceleration,
    eta,
    friction_ratio,
    normal_force,
    suspension_force,
    traction_interval,
)
from controllers.tvc import TVC

M, G, K, H, L = 120.0, 9.8, 1e5, 0.425, 0.7
SLOPE = math.atan(0.2)


def meas(alpha=0.0, V_L=0.0, omega=0.0, Fs=(588.0, 588.0), delta=(0.0, 0.0),
         contact=(True, True), xi_dot=(0.0, 0.0)) -> dict[str, float]:  # fmt: skip
    """FMU outputs for a state given by the suspension forces (at xi_dot = 0, xi = -Fs/K)."""
    out = {"V_L": V_L, "alpha": alpha, "omega": omega, "x": 1.0, "power": 3.0}
    for i in (1, 2):
        out[f"wheel{i}.xi"] = -Fs[i - 1] / K if contact[i - 1] else 0.0
        out[f"wheel{i}.xi_dot"] = xi_dot[i - 1]
        out[f"wheel{i}.gamma"] = alpha + delta[i - 1]
        out[f"wheel{i}.contact"] = contact[i - 1]
    return out


def slope_rest_forces() -> tuple[float, float]:
    """Suspension forces at rest on y = 0.2 x held by equal traction F1 = F2 = m g sin(a) / 2.

    Statics with delta_i = 0 (so A_i = F_i): along n, Fs1 + Fs2 = m g cos a; moment about the
    CM, -L Fs1 + L Fs2 + (d1 + d2) F = 0 with d1 + d2 = 2 h - (Fs1 + Fs2) / K.
    """
    total = M * G * math.cos(SLOPE)
    hold = M * G * math.sin(SLOPE) / 2
    diff = (2 * H - total / K) * hold / L
    return (total + diff) / 2, (total - diff) / 2


# --- internal model -------------------------------------------------------------------------


def test_slope_rest_forces_match_model_md():
    Fs1, Fs2 = slope_rest_forces()
    assert Fs1 == pytest.approx(645.64, abs=0.01)  # MODEL.md: N1 ~ 646 N, N2 ~ 507 N
    assert Fs2 == pytest.approx(507.52, abs=0.01)


def test_rectangle_on_slope_at_rest():
    Fs1, Fs2 = slope_rest_forces()
    d = DRTC(1.0)(0.0, meas(alpha=SLOPE, Fs=(Fs1, Fs2))).diag
    # delta = 0: friction bounds are +-mu Fs; the rear one (322.8 N) exceeds Fsat = 320 N.
    assert (d["lo1"], d["hi1"]) == pytest.approx((-320.0, 320.0), rel=1e-12)
    assert (d["lo2"], d["hi2"]) == pytest.approx((-0.5 * Fs2, 0.5 * Fs2), rel=1e-12)
    assert (d["Fs1"], d["Fs2"]) == pytest.approx((Fs1, Fs2), rel=1e-12)


@pytest.mark.parametrize(
    ("Fs", "delta", "mu", "Fsat", "lo", "hi"),
    [
        # delta = 0.3: e binds above, f below
        (500.0, 0.3, 0.5, 320.0,
         -250 / (math.cos(0.3) - 0.5 * math.sin(0.3)), 250 / (math.cos(0.3) + 0.5 * math.sin(0.3))),
        # tan(delta) = -2.57 < -1/mu: e's denominator is negative, nothing bounds F from above
        # but saturation; f binds below
        (500.0, -1.2, 0.5, 320.0, -250 / (math.cos(1.2) + 0.5 * math.sin(1.2)), 320.0),
        # saturation binds both sides
        (2000.0, 0.1, 0.5, 320.0, -320.0, 320.0),
        # no suspension force, no interval
        (0.0, 0.2, 0.5, 320.0, 0.0, 0.0),
        # singular contact: cos(delta) < COS_MIN
        (500.0, math.pi / 2 - 1e-4, 0.5, 320.0, 0.0, 0.0),
        (500.0, -math.pi / 2, 0.5, 320.0, 0.0, 0.0),
        (500.0, 2.0, 0.5, 320.0, 0.0, 0.0),
    ],
)  # fmt: skip
def test_traction_interval_hand_values(Fs, delta, mu, Fsat, lo, hi):
    assert traction_interval(Fs, delta, mu, Fsat) == pytest.approx((lo, hi), rel=1e-12)


def test_normal_force_stays_positive_at_friction_bounds():
    # (7) at the e and f bounds: N = Fs / (cos d +- mu sin d) > 0 (conditions c, d are implied).
    Fs, delta, mu = 500.0, 0.3, 0.5
    lo, hi = traction_interval(Fs, delta, mu, 1e9)
    assert normal_force(hi, Fs, delta) == pytest.approx(Fs
                                                        / (math.cos(delta) + mu * math.sin(delta)))
    assert normal_force(lo, Fs, delta) == pytest.approx(Fs
                                                        / (math.cos(delta) - mu * math.sin(delta)))
    assert abs(hi) / normal_force(hi, Fs, delta) == pytest.approx(mu)


def test_suspension_force_clamped_and_zero_without_contact():
    assert suspension_force(-0.01, 0.1, 1e5, 4.8e3, True) == pytest.approx(1000 - 480)
    assert suspension_force(-0.001, 0.1, 1e5, 4.8e3, True) == 0.0  # would pull
    assert suspension_force(-0.01, 0.0, 1e5, 4.8e3, False) == 0.0


def test_eta_and_drift_acceleration_hand_values():
    assert eta(0.3, 120.0) == pytest.approx(1 / (120 * math.cos(0.3)))
    assert eta(math.pi / 2, 120.0) == 0.0
    a0 = drift_acceleration(500.0, 0.3, 400.0, -0.2, 0.1, 120.0, 9.8)
    assert a0 == pytest.approx(-(500 * math.tan(0.3) - 400 * math.tan(0.2)) / 120 - 9.8
                               * math.sin(0.1))
    # a singular contact contributes no term
    assert drift_acceleration(500.0, math.pi / 2, 0.0, 0.0, 0.1, 120.0, 9.8) == pytest.approx(
        -9.8 * math.sin(0.1)
    )


@pytest.mark.parametrize(
    ("F", "N", "ratio"),
    [(0.0, 0.0, 0.0), (0.0, -5.0, 0.0), (0.0, math.nan, 0.0), (-100.0, 400.0, 0.25),
     (100.0, 0.0, math.nan), (100.0, -1.0, math.nan), (100.0, math.nan, math.nan)],
)  # fmt: skip
def test_friction_ratio_is_never_inf(F, N, ratio):
    assert friction_ratio(F, N) == pytest.approx(ratio, nan_ok=True)


# --- DRTC ------------------------------------------------------------------------------------


def test_slope_start_ties_use_least_utilisation_and_paper_order_differs():
    """From rest on the slope, lambda1 = lambda2 = Vd: the power is the same along Gamma."""
    Fs1, Fs2 = slope_rest_forces()
    state = meas(alpha=SLOPE, Fs=(Fs1, Fs2))
    total = M * (2.45 * 1.0 + G * math.sin(SLOPE))  # F1 + F2 = m (a_des - a0), eta_i = 1/m
    hi2 = 0.5 * Fs2
    ours = DRTC(1.0)(0.0, state)
    paper = DRTC(1.0, tie_break="paper")(0.0, state)
    # least utilisation: F_i proportional to the bound, F_i = total * hi_i / (hi1 + hi2)
    assert ours.diag["case"] == CASE_SEGMENT
    assert (ours.diag["F1"], ours.diag["F2"]) == pytest.approx(
        (total * 320 / (320 + hi2), total * hi2 / (320 + hi2)), rel=1e-12
    )
    # the paper's order takes P1, the end with the front wheel at its friction limit
    assert (paper.diag["F1"], paper.diag["F2"]) == pytest.approx((total - hi2, hi2), rel=1e-12)
    assert ours.diag["P_pred"] == pytest.approx(paper.diag["P_pred"], rel=1e-12)
    assert ours.diag["a_pred"] == pytest.approx(ours.diag["a_des"], rel=1e-12)
    assert (ours.T1, ours.T2) == pytest.approx((0.3 * ours.diag["F1"], 0.3 * ours.diag["F2"]))


def test_level_ground_tie_splits_equally():
    state = meas(V_L=0.5, Fs=(588.0, 588.0))
    out = DRTC(1.0)(0.0, state)
    half = M * 2.45 * 0.5 / 2
    assert (out.diag["F1"], out.diag["F2"]) == pytest.approx((half, half), rel=1e-12)
    assert out.diag["ratio1"] == pytest.approx(half / 588.0, rel=1e-12)
    paper = DRTC(1.0, tie_break="paper")(0.0, state)
    assert (paper.diag["F1"], paper.diag["F2"]) == pytest.approx((0.0, 2 * half), rel=1e-12)


def test_unequal_power_weights_pick_the_cheaper_wheel():
    # omega > 0 makes lambda_i = |Vd + omega d_i| differ only through d_i: make the rear lever
    # longer (more compressed front), so lambda1 > lambda2 and the front wheel does the work.
    state = meas(V_L=0.9, omega=1.0, Fs=(400.0, 800.0))
    d = DRTC(1.0)(0.0, state).diag
    need = M * 2.45 * 0.1
    assert (d["F1"], d["F2"]) == pytest.approx((0.0, need), rel=1e-12)
    assert d["P_pred"] == pytest.approx((1.0 + 1.0 * (H - 800.0 / K)) * need, rel=1e-12)


@pytest.mark.parametrize(("V_L", "vertex"), [(-3.0, "hi"), (6.0, "lo")])
def test_vertex_fallback_when_s_misses_d(V_L, vertex):
    Fs1, Fs2 = slope_rest_forces()
    d = DRTC(1.0)(0.0, meas(alpha=SLOPE, V_L=V_L, Fs=(Fs1, Fs2))).diag
    assert d["case"] == CASE_VERTEX
    assert (d["F1"], d["F2"]) == ((d["hi1"], d["hi2"]) if vertex == "hi" else (d["lo1"], d["lo2"]))
    # a_L at that vertex, by hand, and it is the closest of the four
    a0 = -G * math.sin(SLOPE)
    pred = {(f1, f2): (f1 + f2) / M + a0 for f1 in (d["lo1"], d["hi1"])
            for f2 in (d["lo2"], d["hi2"])}
    assert d["a_pred"] == pytest.approx(pred[(d["F1"], d["F2"])], rel=1e-12)
    assert min(pred, key=lambda v: abs(pred[v] - d["a_des"])) == (d["F1"], d["F2"])


def test_empty_gamma_downhill_brake_beyond_grip():
    # Nose-down on a 0.3 rad descent with contact angles steeper than the chassis: the gravity
    # and suspension drift a0 > 0 exceeds what full braking in D can cancel when V_L = Vd.
    alpha = -0.3
    state = meas(alpha=alpha, V_L=1.0, Fs=(300.0, 300.0), delta=(-0.4, -0.4))
    d = DRTC(1.0)(0.0, state).diag
    a0 = -2 * 300 * math.tan(-0.4) / M - G * math.sin(alpha)
    lo = -0.5 * 300 / (math.cos(0.4) + 0.5 * math.sin(0.4))
    assert 2 * lo / (M * math.cos(0.4)) + a0 > 0.0  # even full braking accelerates: S misses D
    assert d["case"] == CASE_VERTEX
    assert (d["F1"], d["F2"]) == pytest.approx((lo, lo), rel=1e-12)
    assert d["a_pred"] == pytest.approx(2 * lo / (M * math.cos(0.4)) + a0, rel=1e-12)


@pytest.mark.parametrize("delta1", [math.pi / 2, math.pi / 2 - 1e-9, -math.pi / 2 + 1e-5, 2.5])
def test_singular_rear_contact_gets_no_force(delta1):
    # cos(delta1) <= COS_MIN: the rear wheel's traction is perpendicular to the chassis axis;
    # the paper sets F1 = 0, and only the front wheel drives.
    assert math.cos(delta1) <= COS_MIN
    d = DRTC(1.0)(0.0, meas(V_L=0.5, Fs=(588.0, 588.0), delta=(delta1, 0.0))).diag
    assert (d["lo1"], d["hi1"], d["F1"]) == (0.0, 0.0, 0.0)
    assert d["case"] == CASE_SEGMENT
    assert d["F2"] == pytest.approx(M * 2.45 * 0.5, rel=1e-12)  # eta2 = 1/m, a0 = 0
    assert math.isnan(d["N1_pred"]) and d["ratio1"] == 0.0
    assert all(math.isfinite(v) for k, v in d.items() if k != "N1_pred")


def test_both_contacts_singular_is_the_origin():
    d = DRTC(1.0)(0.0, meas(V_L=0.5, delta=(math.pi / 2, -math.pi / 2))).diag
    assert (d["F1"], d["F2"], d["case"]) == (0.0, 0.0, CASE_VERTEX)
    assert d["a_pred"] == 0.0


def test_nearly_singular_contact_still_modelled():
    delta = math.acos(2 * COS_MIN)
    d = DRTC(1.0)(0.0, meas(V_L=0.99, Fs=(588.0, 588.0), delta=(delta, 0.0))).diag
    assert d["hi1"] > 0.0 > d["lo1"]
    assert d["a_pred"] == pytest.approx(d["a_des"], rel=1e-9) or d["case"] == CASE_VERTEX
    assert all(math.isfinite(v) for v in d.values())


def test_unloaded_contact_is_not_lost():
    # contact flag set but Fs = 0 (fast extension): D2 = [0, 0], the rear wheel does the work
    state = meas(V_L=0.5, Fs=(588.0, 588.0))
    state["wheel2.xi"], state["wheel2.xi_dot"] = -0.001, 1.0
    d = DRTC(1.0)(0.0, state).diag
    assert (d["Fs2"], d["lo2"], d["hi2"], d["F2"], d["case"]) == (0.0, 0.0, 0.0, 0.0, CASE_SEGMENT)
    assert d["F1"] == pytest.approx(M * 2.45 * 0.5, rel=1e-12)
    assert (d["N2_pred"], d["ratio2"]) == (0.0, 0.0)


@pytest.mark.parametrize(
    ("contact", "case", "choice"),
    [((True, False), CASE_FRONT_LOST, ("lo1", None)),
     ((False, True), CASE_REAR_LOST, (None, "hi2")),
     ((False, False), CASE_BOTH_LOST, (None, None))],
)  # fmt: skip
def test_contact_loss_recovery(contact, case, choice):
    d = DRTC(1.0)(0.0, meas(alpha=0.1, V_L=0.2, contact=contact, delta=(0.05, -0.05))).diag
    assert d["case"] == case
    for i, key in ((1, choice[0]), (2, choice[1])):
        assert d[f"F{i}"] == (d[key] if key else 0.0)
    lost = [i for i in (1, 2) if not contact[i - 1]]
    for i in lost:
        assert (d[f"Fs{i}"], d[f"lo{i}"], d[f"hi{i}"], d[f"N{i}_pred"], d[f"ratio{i}"]) == (0,) * 5
    if case == CASE_FRONT_LOST:
        assert d["F1"] == pytest.approx(-0.5 * 588 / (math.cos(0.05) - 0.5 * math.sin(0.05)))
    if case == CASE_REAR_LOST:
        assert d["F2"] == pytest.approx(0.5 * 588 / (math.cos(-0.05) + 0.5 * math.sin(-0.05)))


def test_safety_factor_shrinks_rectangle():
    model = RobotModel(sf=2.0)
    d = DRTC(1.0, model)(0.0, meas(Fs=(2000.0, 400.0))).diag
    assert (d["lo1"], d["hi1"]) == (-160.0, 160.0)  # Fsat / sf
    assert (d["lo2"], d["hi2"]) == pytest.approx((-100.0, 100.0))  # mu / sf * Fs


# --- TVC -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("vd", "V_L", "alpha", "force"),
    [(1.0, 0.0, SLOPE, 60 * (2.45 + 9.8 * 0.2 / math.sqrt(1.04))),
     (1.0, 0.5, 0.1, 60 * (2.45 * 0.5 + 9.8 * math.sin(0.1))),
     (2.0, 2.0, 0.0, 0.0),
     (0.5, 3.0, -0.4, 60 * (2.45 * -2.5 + 9.8 * math.sin(-0.4)))],
)  # fmt: skip
def test_tvc_formula(vd, V_L, alpha, force):
    out = TVC(vd)(0.0, meas(alpha=alpha, V_L=V_L, contact=(False, True), delta=(0.3, -0.2)))
    assert (out.diag["F1"], out.diag["F2"]) == pytest.approx((force, force), rel=1e-12, abs=1e-12)
    assert (out.T1, out.T2) == pytest.approx((0.3 * force, 0.3 * force), rel=1e-12, abs=1e-12)
    assert out.diag["a_des"] == pytest.approx(2.45 * (vd - V_L))


def test_tvc_is_not_saturated():
    out = TVC(10.0)(0.0, meas(alpha=0.5))
    assert out.diag["F1"] == pytest.approx(60 * (2.45 * 10 + 9.8 * math.sin(0.5)))
    assert out.diag["F1"] > 320.0
