"""Edge cases of the controllers' public API that the geometry and property tests miss.

Each case is hand-computed from MODEL.md's formulas and sits where a plausible slip of the code
(a comparison off by its boundary, a branch taken on the wrong sign, a candidate point off S) would
change the command: sub-newton forces, friction cones whose edge is the chassis normal, singular
contacts with no demand, power ties, wheels with very different bounds, time-dependent Vd on the
master's hot path (``solve``) and the base class's ``solve`` for a controller that only implements
``_command``. Tolerances: the hand formulas and DRTC round differently; the measured relative
differences of the hand cases are at most 4.3e-16 (a few ulps of b = Kp (Vd - V_L)), so REL =
5e-14 is about 100x that; the few wider ones say where theirs come from.
"""

from __future__ import annotations

import math
import os
from typing import Any, ClassVar

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controllers.base import Command, ControllerBase
from controllers.drtc import CASE_SEGMENT, DRTC
from controllers.params import RobotModel
from controllers.traction_model import friction_ratio, traction_interval, utilisation
from controllers.tvc import TVC

M, G, K, KP, H = 120.0, 9.8, 1e5, 2.45, 0.425  # RobotModel defaults (MODEL.md)
REL = 5e-14  # module docstring: ~100x the measured rounding difference

# HER_PROPERTY_EXAMPLES lowers the budget for `make mutate` (one run per mutant).
SETTINGS = settings(
    max_examples=int(os.environ.get("HER_PROPERTY_EXAMPLES", 300)),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)


def meas(V_L=0.0, omega=0.0, Fs=(588.0, 588.0), delta=(0.0, 0.0), alpha=0.0,
         contact=(True, True)) -> dict[str, float]:  # fmt: skip
    """FMU outputs for a state given by the suspension forces (xi = -Fs/K at xi_dot = 0)."""
    out = {"V_L": V_L, "alpha": alpha, "omega": omega}
    for i in (1, 2):
        out[f"wheel{i}.xi"] = -Fs[i - 1] / K
        out[f"wheel{i}.xi_dot"] = 0.0
        out[f"wheel{i}.gamma"] = alpha + delta[i - 1]
        out[f"wheel{i}.contact"] = contact[i - 1]
    return out


def values_of(state: dict[str, float], cls=DRTC) -> tuple[Any, ...]:
    return tuple(state[k] for k in cls.inputs)


# --- ControllerBase: solve() for any subclass, time-dependent Vd ----------------------------


class Echo(ControllerBase):
    """A controller that only implements ``_command``: T1 = 2 Vd, T2 = V_L - alpha."""

    inputs: ClassVar[tuple[str, ...]] = ("V_L", "alpha")
    diag_names: ClassVar[tuple[str, ...]] = ("vd", "sum", "sensor_fault")

    def _command(self, vd: float, values: tuple[Any, ...]) -> Command:
        V_L, alpha = values
        # keys in another order than diag_names: solve() must still follow diag_names
        return Command(2.0 * vd, V_L - alpha, {"sensor_fault": 0.0, "sum": V_L + alpha, "vd": vd})


@pytest.mark.parametrize("vd", [0.75, lambda t: 0.25 + 0.25 * t])
def test_base_solve_of_a_controller_with_only_command(vd):
    ctrl = Echo(vd)
    assert ctrl.solve(2.0, [0.5, 0.125]) == (1.5, 0.375, (0.75, 0.625, 0.0))
    cmd = ctrl(2.0, {"V_L": 0.5, "alpha": 0.125, "x": 3.0})
    assert (cmd.T1, cmd.T2, tuple(cmd.diag[n] for n in Echo.diag_names)) == ctrl.solve(
        2.0, (0.5, 0.125))
    # the sensor-fault guard of solve()
    T1, T2, diag = ctrl.solve(2.0, (math.nan, 0.0))
    assert (T1, T2, diag[2]) == (0.0, 0.0, 1.0) and all(math.isnan(v) for v in diag[:2])


@pytest.mark.parametrize("cls", [DRTC, TVC, Echo])
def test_time_dependent_speed_on_the_hot_path(cls):
    """solve(t, values) evaluates vd(t) at the given t, like ctrl(t, meas)."""
    seen = []

    def vd(t: float) -> float:
        seen.append(t)
        return 0.5 + 0.25 * t

    ctrl = cls(vd)
    state = meas(V_L=0.5)
    values = values_of(state, cls)
    T1, T2, diag = ctrl.solve(2.0, values)
    assert seen == [2.0]
    cmd = ctrl(2.0, state)
    assert (T1, T2, diag) == (cmd.T1, cmd.T2, tuple(cmd.diag[n] for n in cls.diag_names))
    if cls is Echo:
        assert T1 == 2.0 and diag[0] == 1.0
    else:
        assert cmd.diag["a_des"] == pytest.approx(KP * (1.0 - 0.5), rel=REL)
    with pytest.raises(ValueError, match="not finite"):
        cls(lambda t: math.inf).solve(1.0, values)


def test_drtc_keeps_its_tie_break():
    assert DRTC(1.0).tie_break == "utilisation"
    assert DRTC(1.0, tie_break="paper").tie_break == "paper"


# --- traction_model at small and degenerate values ------------------------------------------


@pytest.mark.parametrize(("F", "N", "ratio"), [(0.25, 0.5, 0.5), (-0.25, 0.5, 0.5),
                                               (0.5, 1.0, 0.5), (3.0, 0.75, 4.0)])
def test_friction_ratio_below_one_newton(F, N, ratio):
    assert friction_ratio(F, N) == ratio


@pytest.mark.parametrize(
    ("F1", "F2", "u"),
    [(0.5, 0.0, 0.25), (-0.5, 0.0, 0.5), (1.0, 0.0, 0.5), (-1.0, 0.0, 1.0),
     (0.0, 0.75, 0.75 / 4.0), (0.0, -0.75, 0.75 / 3.0), (0.0, 1.0, 0.25), (0.0, -1.0, 1 / 3)],
)  # fmt: skip
def test_utilisation_of_forces_below_one_newton(F1, F2, u):
    # D = [-1, 2] x [-3, 4] N: a forward force counts against hi_i, a braking one against -lo_i
    assert utilisation(F1, F2, -1.0, 2.0, -3.0, 4.0) == u  # one exact or correctly rounded division


def test_utilisation_with_a_wheel_whose_interval_is_zero():
    # D_i = [0, 0] (an unloaded wheel in contact): its zero force counts 0, not 0/0
    assert utilisation(0.0, 0.5, 0.0, 0.0, -1.0, 2.0) == 0.25
    assert utilisation(-0.5, 0.0, -1.0, 2.0, 0.0, 0.0) == 0.5


TAN_HALF = 0.4636476090008061  # atan(0.5), a double with cos == 2 sin exactly (searched)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_friction_cone_edge_along_the_chassis_normal(sign):
    """mu = 2 and tan(delta) = +-1/2: one edge of the friction cone is the chassis normal.

    N = (Fs - F sin d) / cos d, so with sin d = -cos d / mu the friction condition F <= mu N
    reads 0 <= mu Fs / cos d: grip never limits the driving force, only the motor does (e); for
    sin d = +cos d / mu the same holds for braking (f).
    """
    delta = sign * TAN_HALF
    assert math.cos(delta) + 2.0 * math.sin(delta) * -sign == 0.0
    c, s = 2.0 / math.sqrt(5.0), sign / math.sqrt(5.0)
    grip = 2.0 * 100.0 / (c + 2.0 * abs(s))  # the other side's friction bound (e or f)
    lo, hi = traction_interval(100.0, -delta, 2.0, 1000.0)
    if sign > 0:  # delta_i = -atan(1/2): driving unlimited by friction
        assert hi == 1000.0 and lo == pytest.approx(-grip, rel=REL)
    else:
        assert lo == -1000.0 and hi == pytest.approx(grip, rel=REL)
    # DRTC at the same contact angles (rear -delta, front +delta), mu = 2
    d = DRTC(1.0, RobotModel(mu=2.0))(0.0, meas(V_L=0.5, delta=(-delta, delta))).diag
    free1, free2 = ("hi1", "lo2") if sign > 0 else ("lo1", "hi2")
    assert abs(d[free1]) == 320.0 and abs(d[free2]) == 320.0
    assert d["a_pred"] == pytest.approx(d["a_des"], rel=REL) and d["case"] == CASE_SEGMENT


# --- DRTC: singular contacts with and without demand -----------------------------------------


def test_both_contacts_singular_and_nothing_wanted_is_the_origin():
    # D = {(0, 0)}, a0 = 0 on level ground and a_des = 0 at V_L = Vd: S passes through D
    d = DRTC(1.0)(0.0, meas(V_L=1.0, delta=(math.pi / 2, -math.pi / 2))).diag
    assert (d["F1"], d["F2"], d["case"], d["P_pred"], d["P_min"]) == (0.0, 0.0, CASE_SEGMENT,
                                                                      0.0, 0.0)


@pytest.mark.parametrize("V_L", [1.0, 0.5, 1.5])
def test_singular_front_contact_rear_wheel_does_the_work(V_L):
    # eta1 = 1/m (delta1 = 0), eta2 = 0: F1 = m a_des within [-294, 294] N, F2 = 0
    d = DRTC(1.0)(0.0, meas(V_L=V_L, delta=(0.0, math.pi / 2))).diag
    need = M * KP * (1.0 - V_L)
    assert d["case"] == CASE_SEGMENT and d["F2"] == 0.0
    assert d["F1"] == pytest.approx(need, rel=REL, abs=1e-12)  # abs: need = 0 at V_L = Vd
    assert d["P_pred"] == pytest.approx(abs(need), rel=REL, abs=1e-12)  # lambda1 = |Vd| = 1
    assert math.isnan(d["N2_pred"]) and d["ratio2"] == 0.0


@pytest.mark.parametrize("delta", [0.0, 1.2, -1.2])
@pytest.mark.parametrize("unloaded", [1, 2])
def test_unloaded_wheel_gets_no_traction_at_any_contact_angle(unloaded, delta):
    """In contact with Fs_i = 0 (xi = 0, at rest): D_i = [0, 0] however steep the contact, also
    where one friction condition gives no bound (|delta| = 1.2 rad > atan(1/mu)); the other
    wheel (delta = 0) does the work, F = m a_des."""
    assert traction_interval(0.0, delta, 0.5, 320.0) == (0.0, 0.0)
    Fs = (0.0, 588.0) if unloaded == 1 else (588.0, 0.0)
    deltas = (delta, 0.0) if unloaded == 1 else (0.0, -delta)
    d = DRTC(1.0)(0.0, meas(V_L=0.5, Fs=Fs, delta=deltas)).diag
    i, j = unloaded, 3 - unloaded
    assert (d[f"lo{i}"], d[f"hi{i}"], d[f"F{i}"], d[f"Fs{i}"]) == (0.0, 0.0, 0.0, 0.0)
    assert d["case"] == CASE_SEGMENT and d["sensor_fault"] == 0.0
    assert d[f"F{j}"] == pytest.approx(M * KP * 0.5, rel=REL)


def test_one_metre_per_second_squared_level_tie_splits_equally():
    # Kp = 2 1/s and Vd - V_L = 0.5 m/s: b = 1 m/s^2 exactly; equal bounds, omega = 0: a tie
    d = DRTC(1.0, RobotModel(Kp=2.0))(0.0, meas(V_L=0.5)).diag
    assert d["a_des"] == 1.0
    assert (d["F1"], d["F2"]) == pytest.approx((M / 2, M / 2), rel=REL)


# --- DRTC: the least-power search ------------------------------------------------------------


@pytest.mark.parametrize("omega", [1.0, -1.0])
def test_cheaper_end_of_gamma_and_its_power(omega):
    """Level ground, Fs = (400, 600) N: D = [-200, 200] x [-300, 300], eta_i = 1/m and
    lambda_i = |1 + omega d_i| with d1 = 0.421 m > d2 = 0.419 m. With m a_des = 399.84 N,
    Gamma runs from P1 = (99.84, 300) to P2 = (200, 199.84), all forward: omega > 0 makes the
    rear wheel dearer (P1 is the least-power point), omega < 0 the front one (P2)."""
    d = DRTC(1.0)(0.0, meas(V_L=-0.36, omega=omega, Fs=(400.0, 600.0))).diag
    need = M * KP * 1.36
    lam1, lam2 = abs(1.0 + omega * (H - 0.004)), abs(1.0 + omega * (H - 0.006))
    F = (need - 300.0, 300.0) if omega > 0 else (200.0, need - 200.0)
    assert d["case"] == CASE_SEGMENT
    assert (d["F1"], d["F2"]) == pytest.approx(F, rel=REL)
    assert d["P_pred"] == pytest.approx(lam1 * F[0] + lam2 * F[1], rel=REL)
    assert d["P_min"] == d["P_pred"]


@pytest.mark.parametrize("tie_break", ["utilisation", "paper"])
def test_demand_just_above_one_wheels_grip_stays_on_s(tie_break):
    """Level ground, hi_i = 294 N, m a_des = 294.4998 N: P1 = (0.4998, 294), P2 = (294, 0.4998);
    Gamma does not reach F1 = 0 or F2 = 0, so the command must satisfy eta1 F1 + eta2 F2 = b."""
    d = DRTC(1.0, tie_break=tie_break)(0.0, meas(V_L=-0.0017)).diag
    need = M * KP * 1.0017
    assert d["a_pred"] == pytest.approx(d["a_des"], rel=REL)
    assert d["F1"] + d["F2"] == pytest.approx(need, rel=REL)
    if tie_break == "utilisation":  # equal bounds: equal split
        assert (d["F1"], d["F2"]) == pytest.approx((need / 2, need / 2), rel=REL)
    else:  # the paper's first tied candidate, P1; F1 = need - 294 N cancels: 7e-15 measured
        assert (d["F1"], d["F2"]) == pytest.approx((need - 294.0, 294.0), rel=1e-12)


@pytest.mark.parametrize("tie_break", ["utilisation", "paper"])
@pytest.mark.parametrize("omega", [0.0, 0.5])
def test_nothing_wanted_means_no_traction(tie_break, omega):
    # level ground at V_L = Vd: b = 0, the origin is on Gamma and costs no power
    d = DRTC(1.0, tie_break=tie_break)(0.0, meas(V_L=1.0, omega=omega)).diag
    assert (d["F1"], d["F2"], d["P_pred"], d["P_min"]) == (0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("V_L", [0.2, -0.2, 0.0])
def test_holding_still_every_point_is_free_and_least_utilisation_wins(V_L):
    """Vd = 0 and omega = 0: lambda_i = 0, every point of Gamma is least-power; DRTC takes the
    least-utilisation one, the equal split (equal bounds), braking or driving, and no traction at
    all when nothing is wanted (V_L = 0: the origin, utilisation 0)."""
    d = DRTC(0.0)(0.0, meas(V_L=V_L)).diag
    half = M * KP * -V_L / 2
    assert (d["F1"], d["F2"]) == pytest.approx((half, half), rel=REL)
    assert (d["P_pred"], d["P_min"]) == (0.0, 0.0)


def valley_bounds(delta: float, Fs: float = 588.0, mu: float = 0.5) -> tuple[float, float]:
    """(lo, hi) of a wheel with contact angle delta (conditions e and f bind, not Fsat = 320)."""
    c, s = math.cos(delta), math.sin(delta)
    return -mu * Fs / (c - mu * s), mu * Fs / (c + mu * s)


@pytest.mark.parametrize("V_L", [0.8, 1.2, 0.99])
def test_valley_contacts_load_each_wheel_to_its_own_bound(V_L):
    """delta1 = +0.1, delta2 = -0.1 (a valley), omega = 0, level chassis: a0 = 0 and
    lambda_i / eta_i = m Vd on both wheels, so every forward (or every braking) point of Gamma
    costs the same; the least utilisation loads the wheels in proportion to their bounds on the
    side of b: F_i = b B_i / (eta1 B1 + eta2 B2), B = hi for b > 0, -lo for b < 0. The bounds
    differ between the wheels and between the sides (hi1 = -lo2 < hi2 = -lo1)."""
    lo1, hi1 = valley_bounds(0.1)
    lo2, hi2 = valley_bounds(-0.1)
    d = DRTC(1.0)(0.0, meas(V_L=V_L, delta=(0.1, -0.1))).diag
    assert (d["lo1"], d["hi1"], d["lo2"], d["hi2"]) == pytest.approx((lo1, hi1, lo2, hi2), rel=REL)
    b = KP * (1.0 - V_L)
    eta = 1.0 / (M * math.cos(0.1))
    B1, B2 = (hi1, hi2) if b > 0 else (-lo1, -lo2)
    F = (b * B1 / (eta * (B1 + B2)), b * B2 / (eta * (B1 + B2)))
    assert d["case"] == CASE_SEGMENT and d["sensor_fault"] == 0.0
    assert (d["F1"], d["F2"]) == pytest.approx(F, rel=REL)
    # (7): N_i = (Fs_i - F_i sin delta_i) / cos delta_i, and ratio_i = |F_i| / N_i
    for i, delta in ((1, 0.1), (2, -0.1)):
        N = (588.0 - F[i - 1] * math.sin(delta)) / math.cos(delta)
        assert d[f"N{i}_pred"] == pytest.approx(N, rel=REL)
        assert d[f"ratio{i}"] == pytest.approx(abs(F[i - 1]) / N, rel=REL)


@pytest.mark.parametrize("light", [1, 2])
@pytest.mark.parametrize("V_L", [0.8, 1.2])
def test_barely_loaded_wheel_gets_its_proportional_share(light, V_L):
    """Level ground, omega = 0, one wheel barely touching (Fs = 0.02 N, bounds +-0.01 N): power
    ties along Gamma and the least-utilisation point gives that wheel b B_i / (eta (B1 + B2))."""
    Fs = (0.02, 588.0) if light == 1 else (588.0, 0.02)
    d = DRTC(1.0)(0.0, meas(V_L=V_L, Fs=Fs)).diag
    B = tuple(0.5 * f for f in Fs)
    need = M * KP * (1.0 - V_L)
    F = (need * B[0] / sum(B), need * B[1] / sum(B))
    assert (d["F1"], d["F2"]) == pytest.approx(F, rel=REL)
    # delta = 0: N_i = Fs_i; the light wheel's friction ratio is the balanced utilisation / 2
    for i in (1, 2):
        assert d[f"N{i}_pred"] == pytest.approx(Fs[i - 1], rel=REL)
        assert d[f"ratio{i}"] == pytest.approx(abs(F[i - 1]) / Fs[i - 1], rel=REL)


# --- property: sub-newton rectangles --------------------------------------------------------


def real(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@SETTINGS
@given(Fs1=real(1e-3, 2.0), Fs2=real(1e-3, 2.0), d1=real(-0.5, 0.5), d2=real(-0.5, 0.5),
       V_L=real(0.9, 1.1), omega=real(-1.0, 1.0),
       tie_break=st.sampled_from(["utilisation", "paper"]))  # fmt: skip
def test_sub_newton_rectangles_keep_the_command_on_s_in_d(Fs1, Fs2, d1, d2, V_L, omega, tie_break):
    """Barely loaded wheels (Fs_i <= 2 N, so D spans about a newton): when S meets D the command is
    on S, inside D, and its friction ratios are |F_i| / N_i with N_i from (7)."""
    model = RobotModel(Kp=1e-3)  # a_des of a few mN/kg: S crosses the small rectangle
    d = DRTC(1.0, model, tie_break=tie_break)(0.0, meas(V_L=V_L, omega=omega, Fs=(Fs1, Fs2),
                                                       delta=(d1, d2))).diag
    for i in (1, 2):
        assert d[f"lo{i}"] <= d[f"F{i}"] <= d[f"hi{i}"]
    if d["case"] == CASE_SEGMENT:
        # a_des ~ 1e-4 m/s^2 is a sum of terms ~1e-2 that cancel: 3.8e-18 m/s^2 measured (20000
        # draws), so abs 4e-16
        assert d["a_pred"] == pytest.approx(d["a_des"], rel=REL, abs=4e-16)
    for i, Fs, delta in ((1, Fs1, d1), (2, Fs2, d2)):
        F = d[f"F{i}"]
        N = (Fs - F * math.sin(delta)) / math.cos(delta)
        assert d[f"ratio{i}"] == pytest.approx(abs(F) / N if F else 0.0, rel=REL)  # 5.7e-16


@pytest.mark.parametrize("tie_break", ["utilisation", "paper"])
@pytest.mark.parametrize("corner", [(1, 1), (-1, -1)])
def test_s_through_a_corner_of_d_gives_that_corner_exactly_in_d(corner, tie_break):
    """V_L chosen so that S passes through the corner (hi1, hi2) or (lo1, lo2) of D, where Gamma
    is that one point (eta_i >= 0): whether the rounding of b puts S just inside or just outside D,
    the command is that corner (to 1e-13 relative, ~100x the 1.2e-15 measured: b's rounding
    moves S by a few ulps), and it never leaves D, not even by one ulp."""
    from controllers import traction_model as tm

    model = RobotModel()
    # a singular contact (delta = +-pi/2) has D_i = {0}: then Gamma is one point on the other axis
    for d1 in (0.0, 0.1, -0.35, 0.7, math.pi / 2):
        for d2 in (0.0, -0.1, 0.45, -0.36364760900080606, -math.pi / 2, 1.1, -1.3):
            Fs = (400.0, 520.0)
            lo1, hi1 = tm.traction_interval(Fs[0], d1, model.mu_eff, model.Fsat1_eff)
            lo2, hi2 = tm.traction_interval(Fs[1], d2, model.mu_eff, model.Fsat2_eff)
            c1 = hi1 if corner[0] > 0 else lo1
            c2 = hi2 if corner[1] > 0 else lo2
            a0 = tm.drift_acceleration(Fs[0], d1, Fs[1], d2, 0.1, model.m, model.g)
            b = tm.eta(d1, model.m) * c1 + tm.eta(d2, model.m) * c2
            V_L = 1.0 - (b + a0) / model.Kp
            state = meas(V_L=V_L, omega=-1.7, Fs=Fs, delta=(d1, d2), alpha=0.1)
            d = DRTC(1.0, model, tie_break=tie_break)(0.0, state).diag
            assert d["lo1"] <= d["F1"] <= d["hi1"] and d["lo2"] <= d["F2"] <= d["hi2"]
            assert (d["F1"], d["F2"]) == pytest.approx((c1, c2), rel=1e-13)
