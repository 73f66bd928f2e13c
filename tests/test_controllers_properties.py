"""Property-based checks of DRTC against an independent LP over Gamma = S cap D, and the guards."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from controllers.base import Command, Controller
from controllers.drtc import CASE_SEGMENT, CASE_VERTEX, DRTC, TIE_RTOL
from controllers.params import RobotModel
from controllers.traction_model import (
    drift_acceleration,
    eta,
    friction_ratio,
    lever,
    normal_force,
    power_weight,
    predicted_acceleration,
    suspension_force,
    traction_interval,
    utilisation,
)
from controllers.tvc import TVC

# HER_PROPERTY_EXAMPLES lowers the budget for `make mutate` (one run per mutant).
SETTINGS = settings(
    max_examples=int(os.environ.get("HER_PROPERTY_EXAMPLES", 400)),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)


def real(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def signed(lo: float, hi: float) -> st.SearchStrategy[float]:
    """0, or a value with lo <= |value| <= hi (no denormal speeds: powers would lose precision)."""
    return st.just(0.0) | real(-hi, -lo) | real(lo, hi)


@st.composite
def models(draw) -> RobotModel:
    return RobotModel(
        m=draw(real(30.0, 300.0)), r=draw(real(0.1, 0.5)),
        h1=draw(real(0.2, 0.6)), h2=draw(real(0.2, 0.6)),
        K=draw(real(2e4, 3e5)), c=draw(st.just(0.0) | real(10.0, 1e4)),
        Fsat1=draw(real(20.0, 800.0)), Fsat2=draw(real(20.0, 800.0)),
        g=draw(st.sampled_from([9.8, 0.0]) | real(0.0, 20.0)),
        mu=draw(real(0.05, 2.0)), sf=draw(real(1.0, 3.0)), Kp=draw(st.just(0.0) | real(0.1, 10.0)),
    )  # fmt: skip


ALWAYS = st.just(True)
MODERATE_DELTA = real(-1.3, 1.3)


@st.composite
def states(draw, contact=ALWAYS, delta=MODERATE_DELTA) -> dict[str, float]:
    alpha = draw(real(-0.8, 0.8))
    out = {
        "V_L": draw(real(-3.0, 5.0)),
        "alpha": alpha,
        "omega": draw(signed(1e-6, 3.0)),
        "y": 7.0,
    }
    for i in (1, 2):
        # physical magnitudes only: the reference LPs (HiGHS, absolute tolerances ~1e-7), not
        # DRTC, lose accuracy on micro-newton rectangles
        out[f"wheel{i}.xi"] = draw(st.just(0.0) | real(-0.04, -1e-5))
        out[f"wheel{i}.xi_dot"] = draw(signed(1e-4, 0.5))
        out[f"wheel{i}.gamma"] = alpha + draw(st.just(0.0) | delta)
        out[f"wheel{i}.contact"] = draw(contact)
    return out


speeds = st.just(1.0) | signed(1e-6, 5.0)


def model_line(model: RobotModel, vd: float, s: dict[str, float]):
    """eta_i, b = a_des - a0, lambda_i from the internal model (test-side recomputation)."""
    fs, dl, et, lam = [], [], [], []
    for i, h in ((1, model.h1), (2, model.h2)):
        fs.append(suspension_force(s[f"wheel{i}.xi"], s[f"wheel{i}.xi_dot"], model.K, model.c,
                                   s[f"wheel{i}.contact"]))  # fmt: skip
        dl.append(s[f"wheel{i}.gamma"] - s["alpha"])
        et.append(eta(dl[-1], model.m))
        lam.append(power_weight(vd, s["omega"], lever(s[f"wheel{i}.xi"], h), dl[-1]))
    a0 = drift_acceleration(fs[0], dl[0], fs[1], dl[1], s["alpha"], model.m, model.g)
    a_des = model.Kp * (vd - s["V_L"])
    return et, a_des - a0, lam, fs, dl


LP_OPTIONS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


def power_scale(lam, box) -> float:
    """Largest power over D (W), the scale of the reference LP's absolute errors."""
    return sum(la * max(hi, -lo) for la, (lo, hi) in zip(lam, box))


def scaled_lp(et, b, lam, box, max_power=None):
    """LP over Gamma = S cap D in scaled variables (x1+, x1-, x2+, x2-[, u]) in [0, 1].

    F_i = hi_i x_i+ + lo_i x_i- (each side of D scaled to 1), so every variable is O(1) whatever
    the size of D (HiGHS tolerances are absolute). Without ``max_power``: min lambda1 |F1| +
    lambda2 |F2|. With it: min u = max_i |F_i| / bound_i (x_i+- <= u) under that power cap.
    Returns ``(status, objective)``; the power objective is in W.
    """
    sides = [box[0][1], -box[0][0], box[1][1], -box[1][0]]
    scale = [max(v, 0.0) for v in sides]
    signs = [1.0, -1.0, 1.0, -1.0]
    row = [e * sg * sc for e, sg, sc in zip((et[0], et[0], et[1], et[1]), signs, scale)]
    norm = max(abs(v) for v in row) or 1.0
    bounds = [(0.0, 1.0 if v > 0.0 else 0.0) for v in sides]  # an empty side is fixed at 0
    cost = [la * sc for la, sc in zip((lam[0], lam[0], lam[1], lam[1]), scale)]
    a_eq, b_eq = [[v / norm for v in row]], [b / norm]
    if max_power is None:  # costs scaled to O(1) too: HiGHS ignores costs below 1e-9 or so
        unit = max(cost) or 1.0
        res = linprog([v / unit for v in cost], A_eq=a_eq, b_eq=b_eq, bounds=bounds,
                      method="highs", options=LP_OPTIONS)  # fmt: skip
        return res.status, (res.fun * unit if res.status == 0 else None)
    unit = max(cost) or 1.0
    a_ub = [[v / unit for v in cost] + [0.0]]
    a_ub += [[float(j == k) for j in range(4)] + [-1.0] for k in range(4)]
    res = linprog([0, 0, 0, 0, 1], A_ub=a_ub, b_ub=[max_power / unit, 0, 0, 0, 0],
                  A_eq=[a_eq[0] + [0.0]], b_eq=b_eq, bounds=bounds + [(0, 1)], method="highs",
                  options=LP_OPTIONS)  # fmt: skip
    return res.status, res.fun


def box_of(d):
    return (d["lo1"], d["hi1"]), (d["lo2"], d["hi2"])


def assert_in_box(d):
    for i in (1, 2):
        lo, hi, f = d[f"lo{i}"], d[f"hi{i}"], d[f"F{i}"]
        tol = 1e-9 * max(1.0, abs(lo), abs(hi))
        assert lo - tol <= f <= hi + tol


@SETTINGS
@given(model=models(), vd=speeds, s=states(contact=st.booleans()))
def test_command_lies_in_d_and_respects_physics(model, vd, s):
    out = DRTC(vd, model)(0.0, s)
    d = out.diag
    assert tuple(d) == DRTC.diag_names
    assert d["sensor_fault"] == 0.0
    assert_in_box(d)
    assert (out.T1, out.T2) == (model.r * d["F1"], model.r * d["F2"])
    # independent of the interval formulas: D's points keep N > 0, |F| <= mu N, |F| <= Fsat
    mu = model.mu / model.sf
    for i, fsat in ((1, model.Fsat1 / model.sf), (2, model.Fsat2 / model.sf)):
        f, n = d[f"F{i}"], d[f"N{i}_pred"]
        assert abs(f) <= fsat * (1 + 1e-12)
        assert d[f"lo{i}"] <= 0.0 <= d[f"hi{i}"]
        if f != 0.0:
            assert n > 0.0
            assert abs(f) <= mu * n * (1 + 1e-9) + 1e-9
            assert d[f"ratio{i}"] == pytest.approx(abs(f) / n, rel=1e-12)
        else:
            assert d[f"ratio{i}"] == 0.0
    assert all(math.isfinite(v) for k, v in d.items() if not k.startswith("N"))


@SETTINGS
@given(model=models(), vd=speeds, s=states(contact=st.booleans(), delta=real(-4.0, 4.0)))
def test_diagnostics_are_the_internal_model_exactly(model, vd, s):
    """DRTC's diagnostics equal the traction_model functions composed by hand, bit for bit."""
    d = DRTC(vd, model)(0.0, s).diag
    et, b, lam, fs, dl = model_line(model, vd, s)
    mu, fsat = model.mu / model.sf, (model.Fsat1 / model.sf, model.Fsat2 / model.sf)
    a0 = drift_acceleration(fs[0], dl[0], fs[1], dl[1], s["alpha"], model.m, model.g)
    for i in (1, 2):
        assert d[f"Fs{i}"] == fs[i - 1]
        assert (d[f"lo{i}"], d[f"hi{i}"]) == traction_interval(fs[i - 1], dl[i - 1], mu,
                                                                fsat[i - 1])
        n = normal_force(d[f"F{i}"], fs[i - 1], dl[i - 1]) if s[f"wheel{i}.contact"] else 0.0
        assert d[f"N{i}_pred"] == pytest.approx(n, rel=0, abs=0, nan_ok=True)
        assert d[f"ratio{i}"] == pytest.approx(friction_ratio(d[f"F{i}"], n), rel=0, abs=0,
                                               nan_ok=True)
    assert d["a_pred"] == predicted_acceleration(d["F1"], d["F2"], et[0], et[1], a0)
    assert d["P_pred"] == lam[0] * abs(d["F1"]) + lam[1] * abs(d["F2"])
    assert d["a_des"] == model.Kp * (vd - s["V_L"])


@SETTINGS
@given(model=models(), vd=speeds, s=states(), tie_break=st.sampled_from(["utilisation", "paper"]))
def test_least_power_on_gamma_matches_linprog(model, vd, s, tie_break):
    d = DRTC(vd, model, tie_break=tie_break)(0.0, s).diag
    et, b, lam, _, _ = model_line(model, vd, s)
    status, p_min = scaled_lp(et, b, lam, box_of(d))
    assert status in (0, 2)
    if status == 2:  # S misses D
        assert d["case"] == CASE_VERTEX
        return
    scale = 1.0 + abs(d["a_des"]) + sum(abs(e * f) for e, f in zip(et, (d["F1"], d["F2"])))
    assert abs(d["a_pred"] - d["a_des"]) <= 1e-9 * scale
    if d["case"] == CASE_VERTEX:  # S only grazes D (LP feasibility tolerance): a vertex on S
        return
    assert d["case"] == CASE_SEGMENT
    power = lam[0] * abs(d["F1"]) + lam[1] * abs(d["F2"])
    assert power == pytest.approx(d["P_pred"], rel=1e-12, abs=1e-12)
    # the least candidate power is the LP optimum; a tie-break may pay at most TIE_RTOL of it
    assert d["P_min"] == pytest.approx(p_min, rel=1e-9, abs=1e-9 * power_scale(lam, box_of(d)))
    # abs 1e-12 on both sides: with subnormal powers (gamma = 5e-324) the relative margin rounds
    # away
    assert d["P_min"] * (1 - 1e-12) - 1e-12 <= power <= d["P_min"] * (1 + TIE_RTOL) + 1e-12


@SETTINGS
@given(model=models(), vd=speeds, s=states())
def test_vertex_fallback_is_the_closest_vertex(model, vd, s):
    d = DRTC(vd, model)(0.0, s).diag
    assume(d["case"] == CASE_VERTEX)
    et, b, _, _, _ = model_line(model, vd, s)
    (lo1, hi1), (lo2, hi2) = box_of(d)
    vertices = [(f1, f2) for f1 in (lo1, hi1) for f2 in (lo2, hi2)]
    miss = [abs(et[0] * f1 + et[1] * f2 - b) for f1, f2 in vertices]
    chosen = abs(et[0] * d["F1"] + et[1] * d["F2"] - b)
    assert (d["F1"], d["F2"]) in vertices
    assert chosen <= min(miss) * (1 + 1e-12)
    assert chosen == pytest.approx(abs(d["a_pred"] - d["a_des"]), rel=1e-9, abs=1e-12)


@SETTINGS
@given(model=models(), vd=real(-2.0, -1e-3) | real(1e-3, 5.0), s=states())
def test_degenerate_diamond_takes_least_utilisation(model, vd, s):
    """omega = 0: lambda_i = m |Vd| eta_i, every same-sign point of Gamma has the least power.

    The choice must have the least utilisation among the least-power points of Gamma (an LP in
    (F+, F-, u)), and never more than the paper's choice.
    """
    s = dict(s, omega=0.0)
    d = DRTC(vd, model)(0.0, s).diag
    assume(d["case"] == CASE_SEGMENT)
    et, b, lam, _, _ = model_line(model, vd, s)
    (lo1, hi1), (lo2, hi2) = box_of(d)
    status, p_min = scaled_lp(et, b, lam, box_of(d))
    assert status == 0
    cap = p_min * (1 + 1e-9) + 1e-9 * power_scale(lam, box_of(d))
    status, u_min = scaled_lp(et, b, lam, box_of(d), max_power=cap)
    assert status == 0
    u = utilisation(d["F1"], d["F2"], lo1, hi1, lo2, hi2)
    assert u <= u_min + 1e-6
    p = DRTC(vd, model, tie_break="paper")(0.0, s).diag
    assert u <= utilisation(p["F1"], p["F2"], lo1, hi1, lo2, hi2) + 1e-12


@SETTINGS
@given(model=models(), vd=speeds, s=states(delta=real(-4.0, 4.0)))
def test_any_contact_angle_gives_finite_command_in_d(model, vd, s):
    out = DRTC(vd, model)(0.0, s)
    assert math.isfinite(out.T1) and math.isfinite(out.T2)
    assert_in_box(out.diag)


# --- sensor fault, protocol ------------------------------------------------------------------

DRTC_STATE = {
    "V_L": 0.3, "alpha": 0.1, "omega": 0.2, "power": math.nan,  # unused names are ignored
    "wheel1.xi": -0.006, "wheel1.xi_dot": 0.01, "wheel1.gamma": 0.15, "wheel1.contact": 1.0,
    "wheel2.xi": -0.005, "wheel2.xi_dot": -0.02, "wheel2.gamma": 0.05, "wheel2.contact": True,
}  # fmt: skip


@pytest.mark.parametrize("cls", [DRTC, TVC])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, np.float64("nan")])
def test_sensor_fault_commands_zero(cls, bad):
    ctrl = cls(1.0)
    assert ctrl(0.0, DRTC_STATE).diag["sensor_fault"] == 0.0
    for name in cls.inputs:
        out = ctrl(0.0, dict(DRTC_STATE, **{name: bad}))
        assert (out.T1, out.T2) == (0.0, 0.0)
        assert tuple(out.diag) == cls.diag_names
        assert out.diag["sensor_fault"] == 1.0
        assert (out.diag["F1"], out.diag["F2"]) == (0.0, 0.0)


def test_tvc_ignores_wheel_faults():
    out = TVC(1.0)(0.0, dict(DRTC_STATE, **{"wheel1.xi": math.nan}))
    assert out.diag["sensor_fault"] == 0.0 and out.T1 != 0.0


@pytest.mark.parametrize("cls", [DRTC, TVC])
def test_protocol_and_time_dependent_speed(cls):
    ctrl = cls(lambda t: 0.5 * t)
    assert isinstance(ctrl, Controller)
    ctrl.reset()
    out = ctrl(2.0, DRTC_STATE)
    assert isinstance(out, Command)
    assert out.diag["a_des"] == pytest.approx(2.45 * (1.0 - 0.3))
    with pytest.raises(AttributeError):
        out.T1 = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="not finite"):
        cls(lambda t: math.nan)(0.0, DRTC_STATE)
    with pytest.raises(ValueError, match="finite"):
        cls(math.inf)
    with pytest.raises(KeyError, match="V_L"):
        cls(1.0)(0.0, {"alpha": 0.0})


def test_drtc_rejects_unknown_tie_break():
    with pytest.raises(ValueError, match="tie_break"):
        DRTC(1.0, tie_break="random")  # type: ignore[arg-type]


# --- RobotModel ------------------------------------------------------------------------------


def test_robot_model_defaults_match_model_md():
    p = RobotModel()
    assert (p.m, p.I, p.r, p.L1, p.L2, p.h1, p.h2) == (120.0, 15.22, 0.3, 0.7, 0.7, 0.425, 0.425)
    assert (p.K, p.c, p.Fsat1, p.Fsat2, p.g, p.mu, p.sf, p.Kp) == (
        1e5, 4.8e3, 320.0, 320.0, 9.8, 0.5, 1.0, 2.45)  # fmt: skip


@pytest.mark.parametrize(
    ("overrides", "message"),
    [({"m": 0.0}, r"RobotModel\.m must be > 0"), ({"mu": -0.1}, r"RobotModel\.mu must be > 0"),
     ({"c": -1.0}, r"RobotModel\.c must be >= 0"), ({"sf": math.nan}, "must be finite"),
     ({"Fsat2": math.inf}, "must be finite"),
     ({"mass": 100.0}, r"unknown RobotModel parameter\(s\) 'mass'")],
)  # fmt: skip
def test_robot_model_validation(overrides, message):
    with pytest.raises(ValueError, match=message):
        RobotModel().replace(**overrides)


@pytest.mark.parametrize("value", ["1e5", True, None])
def test_robot_model_rejects_non_numbers(value):
    with pytest.raises(TypeError, match=r"RobotModel\.K must be a real number"):
        RobotModel(K=value)


def test_robot_model_replace_perturbs_a_copy():
    base = RobotModel()
    other = base.replace(mu=0.4, sf=2.0, m=130)
    assert (other.mu_eff, other.Fsat1_eff, other.m, base.mu) == (0.2, 160.0, 130.0, 0.5)
    assert isinstance(other.m, float)
