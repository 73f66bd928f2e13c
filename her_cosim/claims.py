"""The paper's claims (MODEL.md, "What the paper reports"), checked against our runs.

Each :class:`Claim` holds the paper's words and value (typed from the paper); its check computes our
value, a verdict (``reproduced``, ``partly`` or ``not``) and the reason from the run quantities
(:func:`run_quantities`: the metrics of :func:`her_cosim.metrics.metrics` plus a few more) and from
the robot's parameters (:func:`steep_argument`). Nothing on our side of the table is typed.

``results`` below is ``{case: {controller: quantities}}`` with the cases of the paper report:
``flat``, ``sine``, ``steep``, ``rough``, ``rough_fast`` (the built-in scenarios), ``steep_rest``
(the steep terrain from rest in its valley) and ``flat_hr`` (the flat slope with the motor reaction
torque, lever h + r).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from .metrics import desired_ratio, shaft_power

__all__ = ["Claim", "ClaimRow", "CLAIMS", "VERDICTS", "evaluate", "run_quantities",
           "steep_argument",
           "P_TOL", "RATIO_TOL", "MOTOR_OFF_N", "MOTOR_OFF_MIN_S"]

#: The three verdicts.
VERDICTS = ("reproduced", "partly", "not")
#: Relative tolerance for "≈" on powers and forces.
P_TOL = 0.03
#: Absolute tolerance on a ratio for "the same value" (paper 0.64 vs ours).
RATIO_TOL = 0.02
#: A motor counts as switched off when its commanded traction is below this (N) ...
MOTOR_OFF_N = 1.0
#: ... for at least this long (s).
MOTOR_OFF_MIN_S = 0.02

Results = Mapping[str, Mapping[str, Mapping[str, Any]]]
Check = Callable[[Results, Mapping[str, float]], tuple[str, str, str]]


@dataclass(frozen=True)
class Claim:
    """One statement of the paper: where, what, the paper's value, and how we check it."""

    id: str
    scenario: str
    figure: str
    text: str
    paper: str
    check: Check


@dataclass(frozen=True)
class ClaimRow:
    """A row of the claims table."""

    id: str
    scenario: str
    figure: str
    claim: str
    paper: str
    ours: str
    verdict: str
    reason: str

    def as_dict(self) -> dict[str, str]:
        """The row as a dict (for ``claims.json``).

        Returns
        -------
        dict[str, str]
            Field name -> value.
        """
        return dict(self.__dict__)


# --------------------------------------------------------------------------------------------------
# Quantities from a run


def _first_time(t: np.ndarray, mask: np.ndarray) -> float | None:
    idx = np.nonzero(mask)[0]
    return float(t[idx[0]]) if len(idx) else None


def _intervals(mask: np.ndarray, t: np.ndarray, min_len: float) -> int:
    """Number of maximal runs of True in ``mask`` lasting at least ``min_len`` (s)."""
    if not np.any(mask):
        return 0
    m = np.concatenate(([False], mask, [False])).astype(np.int8)
    starts = np.nonzero(np.diff(m) == 1)[0]
    ends = np.nonzero(np.diff(m) == -1)[0] - 1
    return int(np.sum(t[ends] - t[starts] >= min_len - 1e-12))


def run_quantities(d: np.ndarray, Vd: float, params: Mapping[str, float]) -> dict[str, Any]:
    """Quantities the claims need beyond :func:`her_cosim.metrics.metrics`.

    Parameters
    ----------
    d : numpy.ndarray
        A run's structured array (:attr:`her_cosim.master.RunResult.data`).
    Vd : float
        Desired speed (m/s).
    params : mapping
        ``r`` (m) and ``mu`` (1) of the plant.

    Returns
    -------
    dict
        ``t99`` (s, first V_L >= 0.99 Vd), ``t_P_peak`` (s), ``frac_ratio_above_mu`` (share of
        command rows with a desired ratio above µ), ``F_cmd_max`` (N, largest commanded |T_i|/r),
        ``motor_off_events`` (intervals >= MOTOR_OFF_MIN_S with exactly one motor below MOTOR_OFF_N
        while both wheels touch), ``x_max`` (m), ``t_stall`` (s, from when |V_L| < 0.1 Vd until the
        end; None if it moves at the end) and the state at the last command: ``alpha_end``,
        ``gamma1_end``, ``gamma2_end`` (deg), ``F1_cmd_end``, ``F2_cmd_end`` (N).
    """
    t = d["time"]
    V = d["V_L"]
    ok = np.isfinite(d["T1"])
    r, mu = float(params["r"]), float(params["mu"])
    ratio = np.fmax(desired_ratio(d, 1), desired_ratio(d, 2))  # type: ignore[arg-type]
    above = np.where(np.isfinite(ratio), ratio > mu * (1 + 1e-9), False)
    F1, F2 = d["T1"] / r, d["T2"] / r
    both = (d["wheel1.contact"] > 0.5) & (d["wheel2.contact"] > 0.5)
    off1, off2 = np.abs(F1) < MOTOR_OFF_N, np.abs(F2) < MOTOR_OFF_N
    one_off = ok & both & (off1 ^ off2)
    moving = np.abs(V) >= 0.1 * abs(Vd)
    last_move = np.nonzero(moving)[0]
    t_stall = None
    if len(last_move) and last_move[-1] < len(t) - 1:
        t_stall = float(t[last_move[-1] + 1])
    elif not len(last_move):
        t_stall = float(t[0])
    k = int(np.nonzero(ok)[0][-1]) if np.any(ok) else len(t) - 1
    fin = lambda v: float(v) if math.isfinite(float(v)) else None  # noqa: E731
    return {**_unload(d, float(params.get("g", 9.8))),
        "t99": _first_time(t, V >= 0.99 * Vd) if Vd > 0 else None,
        "t_P_peak": float(t[int(np.argmax(shaft_power(d)))]) if len(t) else None,
        "frac_ratio_above_mu": float(np.mean(above[ok])) if np.any(ok) else 0.0,
        "F_cmd_max": fin(np.max(np.fmax(np.abs(F1[ok]), np.abs(F2[ok])))) if np.any(ok) else None,
        "motor_off_events": _intervals(one_off, t, MOTOR_OFF_MIN_S),
        "x_max": float(np.max(d["x"])),
        "t_stall": t_stall,
        "alpha_end": math.degrees(float(d["alpha"][k])),
        "gamma1_end": math.degrees(float(d["wheel1.gamma"][k])),
        "gamma2_end": math.degrees(float(d["wheel2.gamma"][k])),
        "F1_cmd_end": fin(F1[k]),
        "F2_cmd_end": fin(F2[k]),
    }


def _unload(d: np.ndarray, g: float, window: float = 0.02) -> dict[str, Any]:
    """Where a wheel first stops pressing on the ground (no contact, or N <= 0), and the crest
    argument.

    The wheel centre runs along the centres curve; its curvature kappa = d(gamma)/ds over the
    ``window`` (s) before the unload. Over a crest (kappa < 0) a chassis in free fall follows it
    only while V_i^2 |kappa| <= g cos(gamma): ``V_ballistic`` = sqrt(g cos(gamma) / |kappa|) is the
    speed above which no traction split can keep the wheel down.
    """
    out: dict[str, Any] = {"unload_t": None, "unload_wheel": None, "unload_x": None,
                           "unload_V": None,
                           "unload_R": None, "unload_V_ballistic": None}
    t = d["time"]
    for i in (1, 2):
        off = (d[f"wheel{i}.contact"] < 0.5) | (d[f"wheel{i}.N"] <= 0.0)
        idx = np.nonzero(off)[0]
        if len(idx) and (out["unload_t"] is None or t[idx[0]] < out["unload_t"]):
            out["unload_t"], out["unload_wheel"], k = float(t[idx[0]]), i, int(idx[0])
            out["unload_x"] = float(d[f"wheel{i}.x"][k])
            k0 = int(np.searchsorted(t, t[k] - window))
            if k - 1 > k0:
                gam = d[f"wheel{i}.gamma"]
                ds = float(np.sum(np.hypot(np.diff(d[f"wheel{i}.x"][k0:k]),
                                           np.diff(d[f"wheel{i}.y"][k0:k]))))
                kappa = float(gam[k - 1] - gam[k0]) / ds if ds > 0 else 0.0
                out["unload_V"] = abs(float(d[f"wheel{i}.V"][k - 1]))
                out["unload_R"] = 1.0 / kappa if kappa != 0 else None
                if kappa < 0:
                    out["unload_V_ballistic"] = math.sqrt(g * math.cos(float(gam[k - 1])) / -kappa)
    return out


def steep_argument(params: Mapping[str, float], amplitude: float = 2.0,
                   k: float = 0.4) -> dict[str, float]:
    """Why nothing flips on ``y = A sin(k x)`` with the robot's parameters.

    Parameters
    ----------
    params : Mapping[str, float]
        The plant's parameters (m, g, mu, r, L1, L2, h1, h2, Fsat1, Fsat2), SI.
    amplitude : float
        A (m).
    k : float
        Wave number (1/m).

    Returns
    -------
    dict
        ``slope_max`` (A k), ``theta_max_deg``; ``mu_lift_h`` and ``mu_lift_hr``, the friction
        coefficient that traction needs to lift the front wheel (µ·lever > L, lever h or h + r);
        ``climb_force`` (N, m g sin θ_max) against ``sat_force`` (N, 2 Fsat); ``theta_friction_deg``
        (atan µ, steepest slope friction can climb at constant speed), ``theta_sat_deg``
        (asin(2 Fsat / m g), the same for the motors); ``theta_tip_deg`` (atan(L1 / (h1 + r)), the
        slope on which the robot at rest tips over).
    """
    m, g, mu = params["m"], params["g"], params["mu"]
    L, h, r = min(params["L1"], params["L2"]), max(params["h1"], params["h2"]), params["r"]
    sat = params["Fsat1"] + params["Fsat2"]
    slope = amplitude * k
    theta = math.atan(slope)
    return {
        "slope_max": slope,
        "theta_max_deg": math.degrees(theta),
        "mu": mu,
        "mu_lift_h": L / h,
        "mu_lift_hr": L / (h + r),
        "climb_force": m * g * math.sin(theta),
        "sat_force": sat,
        "theta_friction_deg": math.degrees(math.atan(mu)),
        "theta_sat_deg": math.degrees(math.asin(min(1.0, sat / (m * g)))),
        "theta_tip_deg": math.degrees(math.atan(params["L1"] / (params["h1"] + r))),
    }


# --------------------------------------------------------------------------------------------------
# Checks: each returns (ours, verdict, reason)


def _g(v: Any, fmt: str = ".3g", unit: str = "") -> str:
    if v is None:
        return "none"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return f"{v:{fmt}}{unit}"


def _flat_t(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    d, v = R["flat"]["drtc"], R["flat"]["tvc"]
    ours = (f"95 %: DRTC {_g(d['t95'], '.2f')} s, TVC {_g(v['t95'], '.2f')} s; "
            f"99 %: {_g(d['t99'], '.2f')} s, {_g(v['t99'], '.2f')} s")
    ok = [x["t99"] is not None and x["t99"] <= 2.5 for x in (d, v)]
    if all(ok):
        return ours, "reproduced", "both within 1 % of Vd by 2.5 s"
    return ours, ("partly" if any(ok) else "not"), "not both within 1 % of Vd by 2.5 s"


def _flat_P(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    d, v = R["flat"]["drtc"]["P_ss"], R["flat"]["tvc"]["P_ss"]
    phys = P["m"] * P["g"] * math.sin(math.atan(0.2)) * 1.0
    ours = f"DRTC {d:.1f} W, TVC {v:.1f} W (m g sin θ Vd = {phys:.1f} W)"
    near = [abs(x / 231.0 - 1) <= P_TOL for x in (d, v)]
    same = abs(d / v - 1) <= P_TOL
    if all(near) and same:
        return ours, "reproduced", f"both within {P_TOL:.0%} of 231 W and of each other"
    return ours, ("partly" if same or any(near) else "not"), f"not both within {P_TOL:.0%} of 231 W"


def _flat_tvc_ratio(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    h, hr = R["flat"]["tvc"]["ratio2_max_1s"], R["flat_hr"]["tvc"]["ratio2_max_1s"]
    mu = P["mu"]
    ours = f"{h:.3f} (lever h); {hr:.3f} with the motor reaction torque (lever h + r)"
    if abs(h - 0.64) <= RATIO_TOL and h > mu:
        return ours, "reproduced", f"within {RATIO_TOL} of 0.64 and above µ"
    if h > mu:
        between = ("; the paper's value lies between our two lever variants" if min(h, hr) < 0.64
                   < max(h, hr) else "")
        return (ours, "partly",
                f"exceeds µ = {mu:g} as the paper says, but {h:.3f} vs 0.64 "
                f"({h / 0.64 - 1:+.0%}){between}")
    return ours, "not", f"stays at or below µ = {mu:g}"


def _flat_drtc_ratio(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    x = R["flat"]["drtc"]["ratio_max"]
    ours = f"max over both wheels {x:.4f}"
    if x <= P["mu"] * (1 + 1e-6):
        return ours, "reproduced", f"never above µ = {P['mu']:g}"
    return ours, "not", f"exceeds µ = {P['mu']:g}"


def _flat_N(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    d, v = R["flat"]["drtc"], R["flat"]["tvc"]
    ours = (f"DRTC N1 {d['N1_ss']:.0f} N, N2 {d['N2_ss']:.0f} N; TVC {v['N1_ss']:.0f} N, "
            f"{v['N2_ss']:.0f} N")
    order = d["N1_ss"] > d["N2_ss"] and v["N1_ss"] > v["N2_ss"]
    same = all(abs(d[k] / v[k] - 1) <= P_TOL for k in ("N1_ss", "N2_ss"))
    if order and same:
        return ours, "reproduced", f"N1 > N2 for both, DRTC and TVC within {P_TOL:.0%}"
    return ours, ("partly" if order else "not"), "N1 > N2 for both" if order else "N1 <= N2"


def _sine_converge(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    d, v = R["sine"]["drtc"]["t95"], R["sine"]["tvc"]["t95"]
    ours = f"95 % of Vd: DRTC {_g(d, '.2f')} s, TVC {_g(v, '.2f')} s"
    ok = [x is not None and x <= 2.5 for x in (d, v)]
    if all(ok):
        return ours, "reproduced", "both reach 95 % of Vd within 2.5 s"
    return ours, ("partly" if any(ok) else "not"), "not both within 2.5 s"


def _stall_text(q: Mapping[str, Any]) -> str:
    return (f"TVC stops from t ≈ {q['t_stall']:.1f} s at x = {q['x_end']:.2f} m: it compensates "
            "gravity for "
            f"α = {q['alpha_end']:.1f}° but the contact angles are "
            f"{q['gamma1_end']:.1f}°/{q['gamma2_end']:.1f}°, "
            f"so F1 = F2 = {q['F1_cmd_end']:.0f} N holds it at rest")


def _sine_recover(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    d, v = R["sine"]["drtc"], R["sine"]["tvc"]
    Vd = 1.0
    ours = f"V_end: DRTC {d['V_end']:.3f} m/s, TVC {v['V_end']:.3f} m/s"
    drtc_ok = abs(d["V_end"] - Vd) <= 0.05 * Vd
    tvc_lost = v["V_end"] < 0.5 * Vd
    if drtc_ok and tvc_lost:
        reason = "DRTC ends within 5 % of Vd, TVC below Vd/2"
        if v["t_stall"] is not None:
            reason += "; " + _stall_text(v)
        return ours, "reproduced", reason
    return (ours, ("partly" if drtc_ok or tvc_lost else "not"), "DRTC does not recover"
            if not drtc_ok else "TVC recovers")


def _sine_drtc_power(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    d = R["sine"]["drtc"]
    ours = f"DRTC peak {d['P_peak']:.0f} W at t = {d['t_P_peak']:.2f} s"
    if d["P_peak"] < 1000.0:
        return ours, "reproduced", "DRTC's power stays below 1000 W"
    return (ours, "not",
            "above 1000 W on our sine (y = 0.35 sin(2πx/3), our choice: the paper's Fig. 10b is "
            "not given)")


def _sine_tvc_power(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    d, v = R["sine"]["drtc"], R["sine"]["tvc"]
    ours = f"TVC peak {v['P_peak']:.0f} W (DRTC {d['P_peak']:.0f} W)"
    if abs(v["P_peak"] / 2200.0 - 1) <= 0.25:
        return ours, "reproduced", "within 25 % of 2200 W"
    if v["P_peak"] > d["P_peak"]:
        return ours, "partly", "TVC's peak exceeds DRTC's, but not near 2200 W"
    why = "TVC's peak is below DRTC's"
    if v["t_stall"] is not None:
        why += f": TVC stops at t ≈ {v['t_stall']:.1f} s before the steep climbs"
    return ours, "not", why + " (our sine terrain differs from the paper's)"


def _sine_tvc_ratio(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    v = R["sine"]["tvc"]
    ours = f"TVC above µ {v['frac_ratio_above_mu']:.1%} of the time (peak {v['ratio_max']:.2f})"
    if v["frac_ratio_above_mu"] > 0.5:
        return ours, "reproduced", "TVC's desired ratio is above µ most of the time"
    if v["frac_ratio_above_mu"] > 0:
        why = "it exceeds µ, but only briefly"
        if v["t_stall"] is not None:
            why += f": TVC is at rest from t ≈ {v['t_stall']:.1f} s"
        return ours, "partly", why
    return ours, "not", "TVC never exceeds µ"


def _sine_Nmin(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    d, v = R["sine"]["drtc"], R["sine"]["tvc"]
    dm, vm = min(d["N1_min"], d["N2_min"]), min(v["N1_min"], v["N2_min"])
    ours = f"min(N1, N2): DRTC {dm:.0f} N, TVC {vm:.0f} N"
    if dm > vm:
        return ours, "reproduced", "DRTC's minimum normal force is higher"
    why = "DRTC's minimum is lower"
    if v["t_stall"] is not None:
        why += (f": TVC stops at t ≈ {v['t_stall']:.1f} s (x = {v['x_end']:.2f} m) and never meets "
                "the crests "
                f"DRTC drives over at speed")
    return ours, "not", why


def _steep_flip(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    a = steep_argument(P)
    v, vr = R["steep"]["tvc"], R["steep_rest"]["tvc"]
    loss = v["t_first_contact_loss"]
    ours = (f"run-up: TVC contact loss {_g(loss, '.2f', ' s')}, flipped {_g(v['flipped'])}; "
            f"from rest: loss {_g(vr['t_first_contact_loss'], '.2f', ' s')}, flipped "
            f"{_g(vr['flipped'])}")
    if v["flipped"] and loss is not None:
        return ours, "reproduced", "TVC loses front contact and flips"
    parts = []
    if a["mu"] < a["mu_lift_hr"]:
        parts.append("traction lifts the front only when µ·lever > L: needs µ > "
                     f"{a['mu_lift_h']:.2f} (lever h) "
                     f"or > {a['mu_lift_hr']:.2f} (h + r), the plant has µ = {a['mu']:g}")
    if a["sat_force"] < a["climb_force"]:
        parts.append(f"2 Fsat = {a['sat_force']:.0f} N < m g sin {a['theta_max_deg']:.1f}° = "
                     f"{a['climb_force']:.0f} N, "
                     f"so neither controller can climb the steepest part from rest")
    if a["theta_max_deg"] < a["theta_tip_deg"]:
        parts.append(f"and it does not tip at rest below {a['theta_tip_deg']:.1f}°")
    reason = "; ".join(parts) or "TVC neither loses contact nor flips"
    return ours, ("partly" if (v["flipped"] or loss is not None) else "not"), reason


def _steep_quasi_static(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    a = steep_argument(P)
    ours = (f"tips over at rest only beyond atan(L1/(h1 + r)) = {a['theta_tip_deg']:.1f}°; "
            f"steepest slope {a['theta_max_deg']:.1f}°")
    if a["theta_max_deg"] > a["theta_tip_deg"]:
        return ours, "reproduced", "the steepest slope exceeds the tip-over angle"
    return ours, "not", (f"the steepest slope is {a['theta_tip_deg'] - a['theta_max_deg']:.1f}° "
                         "short of tipping; "
                         f"a quasi-static climb stops first: friction holds only up to atan µ = "
                         f"{a['theta_friction_deg']:.1f}°, the motors up to "
                         f"{a['theta_sat_deg']:.1f}°")


def _steep_drtc(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    a = steep_argument(P)
    d, dr, v = R["steep"]["drtc"], R["steep_rest"]["drtc"], R["steep"]["tvc"]
    run_up_ok = (d["t_first_contact_loss"] is None and not d["flipped"]
                 and d["end_reason"] in ("t_end", "end_of_terrain"))
    rest_ok = dr["t_first_contact_loss"] is None and dr["x_max"] > 0.0
    ours = (f"run-up at 4 m/s: DRTC contact loss {_g(d['t_first_contact_loss'], '.2f', ' s')}, "
            "x_end "
            f"{d['x_end']:.1f} m (TVC too: loss {_g(v['t_first_contact_loss'], '.2f', ' s')}, "
            f"x_end {v['x_end']:.1f} m); "
            f"from rest: x_max {dr['x_max']:.2f} m")
    if run_up_ok and rest_ok:
        return ours, "reproduced", "DRTC passes from rest and with a run-up"
    if run_up_ok:
        return ours, "partly", ("only with our run-up: from rest in the valley DRTC stops at x = "
                                f"{dr['x_max']:.2f} m "
                                "(the steepest point is x = 0): slopes above atan µ = "
                                f"{a['theta_friction_deg']:.1f}° "
                                "cannot be climbed without slip; with the run-up TVC passes as "
                                "well")
    return ours, "not", "DRTC does not pass without contact loss"


def _rough_drtc(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    d = R["rough"]["drtc"]
    ours = f"t95 {_g(d['t95'], '.2f')} s, rms speed error after 2 s {d['V_rms_err']:.4f} m/s"
    if d["t95"] is not None and d["t95"] <= 1.5 and d["V_rms_err"] <= 0.05 * 0.5:
        return ours, "reproduced", "95 % within 1.5 s, rms error below 5 % of Vd"
    return ours, ("partly" if d["t95"] is not None else "not"), "slower or larger oscillations"


def _rough_tvc(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    v = R["rough"]["tvc"]
    ours = f"V_end {v['V_end']:.3f} m/s, rms speed error after 2 s {v['V_rms_err']:.3f} m/s"
    if v["V_rms_err"] > 0.2 * 0.5:
        reason = "rms error above 20 % of Vd"
        if v["t_stall"] is not None:
            reason += "; " + _stall_text(v)
        return ours, "reproduced", reason
    return ours, "not", "TVC holds the speed"


def _rough_power(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    d, v = R["rough"]["drtc"], R["rough"]["tvc"]
    ours = f"mean power DRTC {d['P_mean']:.0f} W, TVC {v['P_mean']:.0f} W"
    q = v["P_mean"] / d["P_mean"] if d["P_mean"] else math.inf
    if 0.75 <= q <= 1.33:
        return ours, "reproduced", f"TVC/DRTC = {q:.2f}"
    why = f"TVC/DRTC = {q:.2f}"
    if v["t_stall"] is not None:
        why += f": TVC is at rest from t ≈ {v['t_stall']:.1f} s and spends almost nothing"
    return ours, "not", why


def _rough_ratio(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    d, v = R["rough"]["drtc"], R["rough"]["tvc"]
    mu = P["mu"]
    ours = f"max desired ratio DRTC {d['ratio_max']:.3f}, TVC {v['ratio_max']:.3f}"
    drtc_ok = d["ratio_max"] <= mu * (1 + 1e-6)
    tvc_over = v["ratio_max"] > mu
    if drtc_ok and tvc_over:
        return ours, "reproduced", f"DRTC ≤ µ = {mu:g}, TVC above"
    if drtc_ok:
        why = f"DRTC ≤ µ = {mu:g}, but TVC stays below µ too"
        if v["t_stall"] is not None:
            why += (f" (it stops at t ≈ {v['t_stall']:.1f} s, x = {v['x_end']:.2f} m, on the first "
                    "bumps)")
        return ours, "partly", why
    return ours, "not", f"DRTC exceeds µ = {mu:g}"


def _rough_fsat(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    d = R["rough"]["drtc"]
    fsat = min(P["Fsat1"], P["Fsat2"])
    ours = f"DRTC's largest commanded |F_i| {d['F_cmd_max']:.1f} N"
    if d["F_cmd_max"] <= fsat * (1 + 1e-9):
        return ours, "reproduced", f"never above Fsat = {fsat:g} N"
    return ours, "not", f"above Fsat = {fsat:g} N"


def _rough_off(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    n = R["rough"]["drtc"]["motor_off_events"]
    ours = f"{n} intervals ≥ {MOTOR_OFF_MIN_S * 1000:.0f} ms with one motor below {MOTOR_OFF_N:g} N"
    if n >= 2:
        return ours, "reproduced", "DRTC switches one motor off at several moments"
    return (ours, ("partly" if n == 1 else "not"), "one motor off at most once" if n == 1
            else "never")


def _rough_N2(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    d, v = R["rough"]["drtc"]["N2_min"], R["rough"]["tvc"]["N2_min"]
    ours = f"DRTC {d:.0f} N, TVC {v:.0f} N"
    order = d > v
    near = abs(d / 360 - 1) <= 0.25 and abs(v / 180 - 1) <= 0.25
    if order and near:
        return ours, "reproduced", "DRTC's N2,min is higher and both within 25 % of the paper's"
    if order:
        return (ours, "partly",
                "DRTC's N2,min is higher, values differ from the paper's by more than 25 %")
    return ours, "not", "DRTC's N2,min is not higher"


def _rough_fast(R: Results, P: Mapping[str, float]) -> tuple[str, str, str]:
    d, v = R["rough_fast"]["drtc"], R["rough_fast"]["tvc"]
    ours = (f"first contact loss: DRTC {_g(d['t_first_contact_loss'], '.2f', ' s')} (min N1 "
            f"{d['N1_min']:.0f} N, "
            f"N2 {d['N2_min']:.0f} N), TVC {_g(v['t_first_contact_loss'], '.2f', ' s')}")
    tvc_lost, drtc_kept = v["t_first_contact_loss"] is not None, d["t_first_contact_loss"] is None
    if tvc_lost and drtc_kept:
        return ours, "reproduced", "TVC loses contact, DRTC keeps all normal forces positive"
    if tvc_lost:
        why = ("TVC loses contact as the paper says, but DRTC also does, at "
               f"{d['t_first_contact_loss']:.2f} s")
        vb = d["unload_V_ballistic"]
        if vb is not None:
            wheel = "rear" if d["unload_wheel"] == 1 else "front"
            why += (f": its {wheel} wheel unloads at x = {d['unload_x']:.2f} m (t = "
                    f"{d['unload_t']:.2f} s) moving at "
                    f"{d['unload_V']:.2f} m/s over a crest of radius {-d['unload_R']:.2f} m "
                    "(centres curve)")
            why += (f", above the ballistic limit sqrt(g R cos γ) = {vb:.2f} m/s: no traction "
                    "split keeps it down"
                    if d["unload_V"] > vb else f", below the ballistic limit {vb:.2f} m/s")
        return ours, "partly", why
    return ours, ("partly" if drtc_kept else "not"), "TVC keeps contact"


CLAIMS: tuple[Claim, ...] = (
    Claim("flat-speed", "flat", "11", "both reach Vd = 1 m/s in about 2 s", "≈ 2 s", _flat_t),
    Claim("flat-power", "flat", "11", "steady power ≈ 231 W, DRTC ≈ TVC", "231 W", _flat_P),
    Claim("flat-tvc-ratio", "flat", "12", "TVC's desired |F2|/N2 peaks above µ at the start",
          "0.64", _flat_tvc_ratio),
    Claim("flat-drtc-ratio", "flat", "12", "DRTC keeps |F_i|/N_i ≤ µ = 0.5", "≤ 0.5",
          _flat_drtc_ratio),
    Claim("flat-normal", "flat", "14",
          "N1 > N2 at steady state (slope); DRTC and TVC give the same normal forces",
          "N1 > N2", _flat_N),
    Claim("sine-speed", "sine", "15", "both reach Vd in about 2 s", "≈ 2 s", _sine_converge),
    Claim("sine-recover", "sine", "15", "after ~3 s µ is not enough; DRTC recovers, TVC does not",
          "DRTC recovers", _sine_recover),
    Claim("sine-drtc-power", "sine", "15", "DRTC keeps the power below 1000 W", "< 1000 W",
          _sine_drtc_power),
    Claim("sine-tvc-power", "sine", "15", "TVC's power peaks at 2200 W", "2200 W", _sine_tvc_power),
    Claim("sine-tvc-ratio", "sine", "16", "TVC's desired ratios exceed µ during most of its run",
          "> µ mostly",
          _sine_tvc_ratio),
    Claim("sine-normal", "sine", "18", "DRTC's minimum normal forces are higher than TVC's",
          "DRTC higher", _sine_Nmin),
    Claim("steep-quasi-static", "steep", "10c",
          "at its steepest point the robot would flip over climbing "
          "quasi-statically", "flips", _steep_quasi_static),
    Claim("steep-tvc-flip", "steep", "19", "TVC loses front contact at ~1.3 s and flips over",
          "flip at ~1.3 s",
          _steep_flip),
    Claim("steep-drtc", "steep", "20", "DRTC traverses the steep terrain without contact loss",
          "no contact loss",
          _steep_drtc),
    Claim("rough-drtc-speed", "rough", "21",
          "DRTC converges to 0.5 m/s in about 1 s, very small oscillations",
          "≈ 1 s", _rough_drtc),
    Claim("rough-tvc-speed", "rough", "21", "TVC cannot control the speed", "fails", _rough_tvc),
    Claim("rough-power", "rough", "21", "TVC spends about the same average power as DRTC",
          "≈ equal", _rough_power),
    Claim("rough-ratio", "rough", "22", "DRTC keeps |F_i|/N_i ≤ µ; TVC exceeds µ",
          "DRTC ≤ 0.5 < TVC", _rough_ratio),
    Claim("rough-fsat", "rough", "23", "DRTC's traction forces never exceed Fsat = 320 N",
          "≤ 320 N", _rough_fsat),
    Claim("rough-motor-off", "rough", "23", "DRTC switches one motor off at several moments",
          "several", _rough_off),
    Claim("rough-n2min", "rough", "23", "N2,min: DRTC much larger than TVC", "360 N vs 180 N",
          _rough_N2),
    Claim("rough-fast-contact", "rough_fast", "—",
          "at 2 m/s TVC loses contact, DRTC keeps all normal forces positive",
          "TVC loses, DRTC keeps", _rough_fast),
)


def evaluate(results: Results, params: Mapping[str, float]) -> list[ClaimRow]:
    """One :class:`ClaimRow` per claim of :data:`CLAIMS`, in order.

    Parameters
    ----------
    results : mapping
        ``{case: {controller: quantities}}`` (metrics plus :func:`run_quantities`).
    params : mapping
        The plant's parameters (m, g, mu, r, L1, L2, h1, h2, Fsat1, Fsat2).

    Returns
    -------
    list of ClaimRow
        Our value, the verdict (:data:`VERDICTS`) and the reason of each claim.
    """
    rows = []
    for c in CLAIMS:
        ours, verdict, reason = c.check(results, params)
        assert verdict in VERDICTS, verdict
        rows.append(ClaimRow(c.id, c.scenario, c.figure, c.text, c.paper, ours, verdict, reason))
    return rows
