"""DRTC's internal model of the wheel-terrain contacts (MODEL.md, (7), (21)-(31)).

Pure functions of floats (``math`` only, no numpy) so the controller can call them at 1 kHz.
Frames and signs are MODEL.md's: chassis axes t (forward) and n (chassis-up), pitch alpha > 0
nose up, contact angle gamma_i of the terrain tangent at wheel i (1 rear, 2 front), delta_i =
gamma_i - alpha, suspension deflection xi_i < 0 in compression, traction F_i > 0 driving forward.

Singular contacts. (7), (26) and (34) divide by cos(delta_i). A wheel with cos(delta_i) <=
``COS_MIN`` (its terrain tangent within 0.06 deg of the chassis normal, or beyond it) is outside
the massless-wheel balance: as cos(delta_i) -> 0 the paper sets F_i = 0 (its remark after (31)).
Here such a wheel gets D_i = [0, 0], eta_i = 0, lambda_i = 0, no a0 term and an undefined (nan)
predicted normal force. Every other wheel in contact with Fs_i > 0 has eta_i > 0 and
lo_i < 0 < hi_i.
"""

from __future__ import annotations

import math

__all__ = [
    "COS_MIN",
    "drift_acceleration",
    "eta",
    "friction_ratio",
    "lever",
    "normal_force",
    "power_weight",
    "predicted_acceleration",
    "suspension_force",
    "traction_bounds",
    "traction_interval",
    "utilisation",
]

COS_MIN = 1e-3
"""Smallest cos(delta_i) for which a contact is modelled (1)."""


def lever(xi: float, h: float) -> float:
    """Distance CM -> wheel centre along -n, d_i = h_i + xi_i.

    Parameters
    ----------
    xi : float
        Suspension deflection, m (< 0 compression).
    h : float
        Unloaded distance CM -> wheel centre normal to the chassis, m.

    Returns
    -------
    float
        d_i (m).
    """
    return h + xi


def suspension_force(xi: float, xi_dot: float, K: float, c: float, contact: bool) -> float:
    """Suspension force on the chassis along +n, Fs_i = max(0, -K xi - c xi_dot), (8).

    Parameters
    ----------
    xi, xi_dot : float
        Suspension deflection (m, < 0 compression) and its rate (m/s).
    K, c : float
        Stiffness (N/m) and damping (N s/m).
    contact : bool
        Wheel touches the terrain; without contact the force is 0.

    Returns
    -------
    float
        Fs_i (N), >= 0.
    """
    if not contact:
        return 0.0
    return max(0.0, -K * xi - c * xi_dot)


def traction_interval(Fs: float, delta: float, mu: float, Fsat: float) -> tuple[float, float]:
    """Admissible traction interval [lo_i, hi_i] of one wheel, conditions a-f (N).

    Parameters
    ----------
    Fs : float
        Suspension force, N (>= 0; 0 without contact).
    delta : float
        delta_i = gamma_i - alpha, rad.
    mu : float
        Friction coefficient the controller designs with (mu / sf).
    Fsat : float
        Saturation the controller designs with (Fsat_i / sf), N.

    Returns
    -------
    tuple of float
        ``(lo, hi)``. ``(0.0, 0.0)`` when Fs <= 0 or cos(delta) <= COS_MIN. Otherwise
        lo < 0 < hi (every bound a-f is strictly on its own side of 0), so the "empty interval"
        of MODEL.md cannot occur.
    """
    cos_d = math.cos(delta)
    if Fs <= 0.0 or cos_d <= COS_MIN:
        return 0.0, 0.0
    return traction_bounds(Fs, cos_d, math.sin(delta), mu, Fsat)


def traction_bounds(Fs: float, cos_d: float, sin_d: float, mu: float,
                    Fsat: float) -> tuple[float, float]:
    """Conditions a-f for a wheel that pushes (Fs > 0, cos(delta) > COS_MIN).

    The core of :func:`traction_interval`, for callers that already hold cos(delta) and sin(delta).

    Parameters
    ----------
    Fs : float
        Suspension force (N), > 0.
    cos_d, sin_d : float
        cos and sin of the contact angle delta_i.
    mu : float
        Friction coefficient.
    Fsat : float
        Motor saturation (N).

    Returns
    -------
    lo, hi : float
        The admissible traction interval (N).
    """
    # Each "if bound < hi: hi = bound" is min(hi, bound) (and max for lo), without the call.
    lo = -Fsat  # a
    hi = Fsat  # b
    if sin_d > 0.0:  # c: N > 0
        bound = Fs / sin_d
        if bound < hi:
            hi = bound
    elif sin_d < 0.0:  # d: N > 0
        bound = Fs / sin_d
        if bound > lo:
            lo = bound
    den = cos_d + mu * sin_d  # e: F <= mu N
    if den > 0.0:
        bound = mu * Fs / den
        if bound < hi:
            hi = bound
    den = cos_d - mu * sin_d  # f: -F <= mu N
    if den > 0.0:
        bound = -mu * Fs / den
        if bound > lo:
            lo = bound
    return lo, hi


def eta(delta: float, m: float) -> float:
    """Gain eta_i = 1 / (m cos delta_i) of F_i in the longitudinal acceleration, (27)-(29).

    Parameters
    ----------
    delta : float
        Contact angle delta_i (rad).
    m : float
        Mass (kg).

    Returns
    -------
    float
        eta_i (1/kg); 0.0 for a singular contact (cos delta_i <= COS_MIN).
    """
    cos_d = math.cos(delta)
    if cos_d <= COS_MIN:
        return 0.0
    return 1.0 / (m * cos_d)


def drift_acceleration(
    Fs1: float, delta1: float, Fs2: float, delta2: float, alpha: float, m: float, g: float
) -> float:
    """Longitudinal acceleration at zero traction, (30).

    a0 = -(1/m) sum Fs_i tan delta_i - g sin alpha.

    A singular contact (cos delta_i <= COS_MIN) contributes no term.

    Parameters
    ----------
    Fs1, Fs2 : float
        Suspension forces (N).
    delta1, delta2 : float
        Contact angles (rad).
    alpha : float
        Pitch (rad).
    m, g : float
        Mass (kg) and gravity (m/s^2).

    Returns
    -------
    float
        a0 (m/s^2 along t).
    """
    total = 0.0
    cos_d = math.cos(delta1)
    if cos_d > COS_MIN:
        total += Fs1 * math.sin(delta1) / cos_d
    cos_d = math.cos(delta2)
    if cos_d > COS_MIN:
        total += Fs2 * math.sin(delta2) / cos_d
    return -total / m - g * math.sin(alpha)


def predicted_acceleration(F1: float, F2: float, eta1: float, eta2: float, a0: float) -> float:
    """Longitudinal acceleration a_L = eta1 F1 + eta2 F2 + a0 predicted by (26).

    Parameters
    ----------
    F1, F2 : float
        Tractions (N).
    eta1, eta2 : float
        Gains from :func:`eta` (1/kg).
    a0 : float
        Drift from :func:`drift_acceleration` (m/s^2).

    Returns
    -------
    float
        a_L (m/s^2).
    """
    return eta1 * F1 + eta2 * F2 + a0


def normal_force(F: float, Fs: float, delta: float) -> float:
    """Normal contact force N_i = (Fs_i - F_i sin delta_i) / cos delta_i from (7).

    Without contact (Fs = F = 0) this gives 0.

    Parameters
    ----------
    F : float
        Traction (N).
    Fs : float
        Suspension force (N).
    delta : float
        Contact angle (rad).

    Returns
    -------
    float
        N_i (N); nan for a singular contact (cos delta_i <= COS_MIN), where (7) does not apply.
    """
    cos_d = math.cos(delta)
    if cos_d <= COS_MIN:
        return math.nan
    return (Fs - F * math.sin(delta)) / cos_d


def friction_ratio(F: float, N: float) -> float:
    """Desired friction ratio |F_i| / N_i (1), never inf.

    Parameters
    ----------
    F : float
        Traction (N).
    N : float
        Normal force (N).

    Returns
    -------
    float
        0.0 when F == 0 (whatever N), |F| / N when N > 0, and nan when F != 0 and N <= 0 or N is
        nan (no normal force can carry that traction: the ratio is undefined).
    """
    if F == 0.0:
        return 0.0
    if N > 0.0:
        return abs(F) / N
    return math.nan


def power_weight(Vd: float, omega: float, d: float, delta: float) -> float:
    """Power weight lambda_i = |V_ci| = |Vd + omega d_i| / cos delta_i, (34)-(36) (m/s).

    Parameters
    ----------
    Vd : float
        Desired longitudinal speed, m/s.
    omega : float
        Chassis pitch rate, rad/s.
    d : float
        Lever d_i = h_i + xi_i, m.
    delta : float
        delta_i = gamma_i - alpha, rad.

    Returns
    -------
    float
        lambda_i, or 0.0 for a singular contact (cos delta_i <= COS_MIN; its F_i is 0 anyway).
    """
    cos_d = math.cos(delta)
    if cos_d <= COS_MIN:
        return 0.0
    return abs(Vd + omega * d) / cos_d


def utilisation(F1: float, F2: float, lo1: float, hi1: float, lo2: float, hi2: float) -> float:
    """Friction utilisation max_i |F_i| / bound_i over the rectangle D (1).

    bound_i is hi_i for F_i > 0 and -lo_i for F_i < 0; a zero force counts 0 (0/0 -> 0). F is
    assumed to lie in D, so a nonzero force has a nonzero bound on its side. (The spelling follows
    DRTC's ``tie_break="utilisation"``, a value of the controller FMUs' interface.)

    Parameters
    ----------
    F1, F2 : float
        Tractions (N).
    lo1, hi1, lo2, hi2 : float
        The bounds of D (N).

    Returns
    -------
    float
        The utilisation (1).
    """
    u1 = F1 / hi1 if F1 > 0.0 else (F1 / lo1 if F1 < 0.0 else 0.0)
    u2 = F2 / hi2 if F2 > 0.0 else (F2 / lo2 if F2 < 0.0 else 0.0)
    return max(u1, u2)
