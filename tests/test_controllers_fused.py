"""DRTC's fused hot path (``DRTC._wheel``, one cos/sin per wheel) against the traction_model functions it
inlines: the command and every diagnostic must be bit-identical (issue 6: optimisations keep behaviour)."""

from __future__ import annotations

import math
import os
import struct

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controllers.drtc import CASE_BOTH_LOST, CASE_FRONT_LOST, CASE_REAR_LOST, CASE_SEGMENT, CASE_VERTEX, DRTC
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
)


def reference_command(ctrl: DRTC, vd: float, values: tuple) -> tuple[float, float, dict[str, float]]:
    """DRTC._command as first written, one traction_model call per term."""
    V_L, alpha, omega, xi1, xid1, gam1, c1, xi2, xid2, gam2, c2 = values
    m = ctrl._m
    Fs1 = suspension_force(xi1, xid1, ctrl._K, ctrl._c, c1)
    Fs2 = suspension_force(xi2, xid2, ctrl._K, ctrl._c, c2)
    delta1, delta2 = gam1 - alpha, gam2 - alpha
    lo1, hi1 = traction_interval(Fs1, delta1, ctrl._mu, ctrl._Fsat1)
    lo2, hi2 = traction_interval(Fs2, delta2, ctrl._mu, ctrl._Fsat2)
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
            F1, F2, p_min = ctrl._on_segment(b, eta1, eta2, lo1, hi1, lo2, hi2, lam1, lam2)
            case = CASE_SEGMENT
    power = lam1 * abs(F1) + lam2 * abs(F2)
    if case != CASE_SEGMENT:
        p_min = power
    N1 = normal_force(F1, Fs1, delta1) if c1 else 0.0
    N2 = normal_force(F2, Fs2, delta2) if c2 else 0.0
    return ctrl._r * F1, ctrl._r * F2, {
        "a_des": a_des, "a_pred": predicted_acceleration(F1, F2, eta1, eta2, a0), "case": case,
        "F1": F1, "F2": F2, "lo1": lo1, "hi1": hi1, "lo2": lo2, "hi2": hi2, "N1_pred": N1, "N2_pred": N2,
        "ratio1": friction_ratio(F1, N1), "ratio2": friction_ratio(F2, N2), "Fs1": Fs1, "Fs2": Fs2,
        "P_pred": power, "P_min": p_min, "sensor_fault": 0.0,
    }  # fmt: skip


def bits(values) -> bytes:
    return b"".join(struct.pack("<d", float(v)) for v in values)


def real(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


# Contact angles near +-90 deg from alpha exercise the singular-contact branches (cos delta <= COS_MIN).
DELTA = real(-1.6, 1.6) | st.sampled_from([math.pi / 2, -math.pi / 2, math.pi / 2 - 5e-4, 0.0])


# HER_PROPERTY_EXAMPLES lowers the budget for `make mutate` (one run per mutant).
@settings(max_examples=int(os.environ.get("HER_PROPERTY_EXAMPLES", 600)), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(
    m=real(30.0, 300.0), mu=real(0.05, 2.0), Kp=real(0.0, 10.0), tie=st.sampled_from(["utilisation", "paper"]),
    vd=real(-3.0, 3.0), V_L=real(-3.0, 3.0), alpha=real(-1.2, 1.2), omega=real(-3.0, 3.0),
    xi1=real(-0.05, 0.01), xid1=real(-1.0, 1.0), d1=DELTA, c1=st.sampled_from([1.0, 0.0]),
    xi2=real(-0.05, 0.01), xid2=real(-1.0, 1.0), d2=DELTA, c2=st.sampled_from([1.0, 0.0]),
)
def test_fused_command_is_bit_identical(m, mu, Kp, tie, vd, V_L, alpha, omega, xi1, xid1, d1, c1, xi2, xid2, d2, c2):
    ctrl = DRTC(vd, RobotModel(m=m, mu=mu, Kp=Kp), tie_break=tie)
    values = (V_L, alpha, omega, xi1, xid1, alpha + d1, c1, xi2, xid2, alpha + d2, c2)
    T1, T2, diag = reference_command(ctrl, vd, values)
    cmd = ctrl(0.0, dict(zip(DRTC.inputs, values)))
    assert list(cmd.diag) == list(diag)
    assert bits([cmd.T1, cmd.T2, *cmd.diag.values()]) == bits([T1, T2, *diag.values()])
