"""DRTC's fused hot path (``DRTC._wheel``, one cos/sin per wheel, ``DRTC._on_segment``, ``solve``)
against the traction_model functions and the segment search as first written: the command and every
diagnostic must be
bit-identical (optimisations keep behaviour)."""

from __future__ import annotations

import math
import os
import struct

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controllers.drtc import (
    CASE_BOTH_LOST,
    CASE_FRONT_LOST,
    CASE_REAR_LOST,
    CASE_SEGMENT,
    CASE_VERTEX,
    DRTC,
    TIE_RTOL,
)
from controllers.params import RobotModel
from controllers.traction_model import (
    COS_MIN,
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


def _clamp(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)


def reference_on_segment(ctrl: DRTC, b: float, eta1: float, eta2: float, lo1: float, hi1: float,
                         lo2: float,
                         hi2: float, lam1: float, lam2: float) -> tuple[float, float, float]:
    """DRTC._on_segment as first written (candidate tuples, list of powers, min())."""
    if eta1 == 0.0:
        f2 = _clamp(b / eta2, lo2, hi2) if eta2 > 0.0 else 0.0
        return 0.0, f2, lam2 * abs(f2)
    if eta2 == 0.0:
        f1 = _clamp(b / eta1, lo1, hi1)
        return f1, 0.0, lam1 * abs(f1)
    x = (b - eta2 * hi2) / eta1
    p1 = (min(x, hi1), hi2) if x > lo1 else (lo1, _clamp((b - eta1 * lo1) / eta2, lo2, hi2))
    x = (b - eta2 * lo2) / eta1
    p2 = (max(x, lo1), lo2) if x < hi1 else (hi1, _clamp((b - eta1 * hi1) / eta2, lo2, hi2))
    candidates: tuple[tuple[float, float], ...] = (p1, p2)
    if p1[0] <= 0.0 <= p2[0]:
        candidates += ((0.0, _clamp(b / eta2, lo2, hi2)),)
    if p2[1] <= 0.0 <= p1[1]:
        candidates += ((_clamp(b / eta1, lo1, hi1), 0.0),)
    powers = [lam1 * abs(f1) + lam2 * abs(f2) for f1, f2 in candidates]
    p_min = min(powers)
    best, best_u, tied_lo, tied_hi = p1, math.inf, math.inf, -math.inf
    for (f1, f2), p in zip(candidates, powers):
        if p - p_min > TIE_RTOL * p:
            continue
        if ctrl.tie_break == "paper":
            return f1, f2, p_min
        u = utilisation(f1, f2, lo1, hi1, lo2, hi2)
        if u < best_u:
            best, best_u = (f1, f2), u
        tied_lo = min(tied_lo, f1)
        tied_hi = max(tied_hi, f1)
    if b != 0.0:
        bound1, bound2 = (hi1, hi2) if b > 0.0 else (-lo1, -lo2)
        scale = b / (eta1 * bound1 + eta2 * bound2)
        f1 = scale * bound1
        if tied_lo < f1 < tied_hi and utilisation(f1, scale * bound2, lo1, hi1, lo2, hi2) < best_u:
            best = (f1, scale * bound2)
    return best[0], best[1], p_min


def reference_interval(Fs: float, delta: float, mu: float, Fsat: float) -> tuple[float, float]:
    """traction_interval as first written (min/max calls)."""
    cos_d = math.cos(delta)
    if Fs <= 0.0 or cos_d <= COS_MIN:
        return 0.0, 0.0
    sin_d = math.sin(delta)
    lo, hi = -Fsat, Fsat
    if sin_d > 0.0:
        hi = min(hi, Fs / sin_d)
    elif sin_d < 0.0:
        lo = max(lo, Fs / sin_d)
    den = cos_d + mu * sin_d
    if den > 0.0:
        hi = min(hi, mu * Fs / den)
    den = cos_d - mu * sin_d
    if den > 0.0:
        lo = max(lo, -mu * Fs / den)
    return lo, hi


def reference_command(ctrl: DRTC, vd: float,
                      values: tuple) -> tuple[float, float, dict[str, float]]:
    """DRTC._command as first written, one traction_model call per term."""
    V_L, alpha, omega, xi1, xid1, gam1, c1, xi2, xid2, gam2, c2 = values
    m = ctrl._m
    Fs1 = suspension_force(xi1, xid1, ctrl._K, ctrl._c, c1)
    Fs2 = suspension_force(xi2, xid2, ctrl._K, ctrl._c, c2)
    delta1, delta2 = gam1 - alpha, gam2 - alpha
    lo1, hi1 = reference_interval(Fs1, delta1, ctrl._mu, ctrl._Fsat1)
    lo2, hi2 = reference_interval(Fs2, delta2, ctrl._mu, ctrl._Fsat2)
    assert (lo1, hi1, lo2, hi2) == (*traction_interval(Fs1, delta1, ctrl._mu, ctrl._Fsat1),
                                    *traction_interval(Fs2, delta2, ctrl._mu, ctrl._Fsat2))
    eta1, eta2 = eta(delta1, m), eta(delta2, m)
    a0 = drift_acceleration(Fs1, delta1, Fs2, delta2, alpha, m, ctrl._g)
    a_des = ctrl._Kp * (vd - V_L)
    lam1 = power_weight(vd, omega, lever(xi1, ctrl._h1), delta1)
    lam2 = power_weight(vd, omega, lever(xi2, ctrl._h2), delta2)
    if not (c1 and c2):
        if c1:
            F1, F2, case = lo1, 0.0, CASE_FRONT_LOST
        elif c2:
            F1, F2, case = 0.0, hi2, CASE_REAR_LOST
        else:
            F1, F2, case = 0.0, 0.0, CASE_BOTH_LOST
    else:
        b = a_des - a0
        if b < eta1 * lo1 + eta2 * lo2:
            F1, F2, case = lo1, lo2, CASE_VERTEX
        elif b > eta1 * hi1 + eta2 * hi2:
            F1, F2, case = hi1, hi2, CASE_VERTEX
        else:
            F1, F2, p_min = reference_on_segment(ctrl, b, eta1, eta2, lo1, hi1, lo2, hi2, lam1,
                                                 lam2)
            case = CASE_SEGMENT
    power = lam1 * abs(F1) + lam2 * abs(F2)
    if case != CASE_SEGMENT:
        p_min = power
    N1 = normal_force(F1, Fs1, delta1) if c1 else 0.0
    N2 = normal_force(F2, Fs2, delta2) if c2 else 0.0
    return ctrl._r * F1, ctrl._r * F2, {
        "a_des": a_des, "a_pred": predicted_acceleration(F1, F2, eta1, eta2, a0), "case": case,
        "F1": F1, "F2": F2, "lo1": lo1, "hi1": hi1, "lo2": lo2, "hi2": hi2, "N1_pred": N1,
        "N2_pred": N2,
        "ratio1": friction_ratio(F1, N1), "ratio2": friction_ratio(F2, N2), "Fs1": Fs1, "Fs2": Fs2,
        "P_pred": power, "P_min": p_min, "sensor_fault": 0.0,
    }  # fmt: skip


def bits(values) -> bytes:
    return b"".join(struct.pack("<d", float(v)) for v in values)


def real(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


# Contact angles near +-90 deg from alpha exercise the singular-contact branches (cos delta <=
# COS_MIN).
DELTA = real(-1.6, 1.6) | st.sampled_from([math.pi / 2, -math.pi / 2, math.pi / 2 - 5e-4, 0.0])


# HER_PROPERTY_EXAMPLES lowers the budget for `make mutate` (one run per mutant).
@settings(max_examples=int(os.environ.get("HER_PROPERTY_EXAMPLES", 600)), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(
    m=real(30.0, 300.0), mu=real(0.05, 2.0), Kp=real(0.0, 10.0),
    tie=st.sampled_from(["utilisation", "paper"]),
    vd=real(-3.0, 3.0), V_L=real(-3.0, 3.0), alpha=real(-1.2, 1.2), omega=real(-3.0, 3.0),
    xi1=real(-0.05, 0.01), xid1=real(-1.0, 1.0), d1=DELTA, c1=st.sampled_from([1.0, 0.0]),
    xi2=real(-0.05, 0.01), xid2=real(-1.0, 1.0), d2=DELTA, c2=st.sampled_from([1.0, 0.0]),
)
def test_fused_command_is_bit_identical(m, mu, Kp, tie, vd, V_L, alpha, omega, xi1, xid1, d1, c1,
                                        xi2, xid2, d2, c2):
    ctrl = DRTC(vd, RobotModel(m=m, mu=mu, Kp=Kp), tie_break=tie)
    values = (V_L, alpha, omega, xi1, xid1, alpha + d1, c1, xi2, xid2, alpha + d2, c2)
    T1, T2, diag = reference_command(ctrl, vd, values)
    cmd = ctrl(0.0, dict(zip(DRTC.inputs, values)))
    assert list(cmd.diag) == list(diag)
    assert bits([cmd.T1, cmd.T2, *cmd.diag.values()]) == bits([T1, T2, *diag.values()])
    # the master's hot path: the same numbers as a tuple
    sT1, sT2, sdiag = ctrl.solve(0.0, values)
    assert bits([sT1, sT2, *sdiag]) == bits([T1, T2, *diag.values()])


def test_solve_has_the_sensor_fault_guard_of_call():
    """solve() checks finiteness through the sum of the inputs: a nan or inf input is a fault as in
    __call__, a finite input whose sum overflows is not."""
    from controllers.tvc import TVC

    ctrl = DRTC(0.5)
    good = (0.1, 0.2, 0.0, -0.01, 0.0, 0.2, 1.0, -0.01, 0.0, 0.2, 1.0)
    for bad in (math.nan, math.inf, -math.inf):
        values = (*good[:3], bad, *good[4:])
        cmd = ctrl(0.0, dict(zip(DRTC.inputs, values)))
        T1, T2, diag = ctrl.solve(0.0, values)
        assert (T1, T2) == (cmd.T1, cmd.T2) == (0.0, 0.0)
        assert bits(diag) == bits(cmd.diag.values()) and cmd.diag["sensor_fault"] == 1.0
    tvc = TVC(0.5)
    huge = (1e308, 1e308)  # finite, sum overflows
    cmd = tvc(0.0, dict(zip(TVC.inputs, huge)))
    assert cmd.diag["sensor_fault"] == 0.0
    T1, T2, diag = tvc.solve(0.0, huge)
    assert bits([T1, T2, *diag]) == bits([cmd.T1, cmd.T2, *cmd.diag.values()])
