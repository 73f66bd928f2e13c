"""Scalar metrics of a run (the ``her-cosim run --json`` object).

Ratios are the paper's "desired" ratios: the commanded traction after saturation over the plant's
normal force, ``|F_cmd,i| / N_i``, taken where wheel i touches the ground with ``N_i > 0``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .master import RunResult

__all__ = ["metrics", "METRIC_KEYS", "SIGNALS", "desired_ratio"]

METRIC_KEYS = ("t95", "V_end", "V_rms_err", "P_ss", "P_peak", "P_mean", "E", "ratio_max",
               "ratio2_max_1s",
               "N1_min", "N2_min", "N1_ss", "N2_ss", "slip_fraction", "t_first_contact_loss",
               "flipped",
               "end_reason", "x_end", "t_end", "steps", "wall_s")

#: The recorded signals :func:`metrics` reads: a run that records only these has the same metrics.
SIGNALS = ("time", "T1", "x", "V_L", "power", "energy", "flipped",
           "wheel1.N", "wheel1.F_cmd", "wheel1.contact", "wheel1.slip",
           "wheel2.N", "wheel2.F_cmd", "wheel2.contact", "wheel2.slip")


def desired_ratio(res: RunResult, i: int) -> np.ndarray:
    """The traction ratio a wheel's command asks for, per recorded row.

    Parameters
    ----------
    res : RunResult
        A run.
    i : int
        Wheel (1 rear, 2 front).

    Returns
    -------
    numpy.ndarray
        ``|F_cmd,i| / N_i``; NaN where the wheel is off the ground or ``N_i <= 0``.
    """
    F = np.abs(res[f"wheel{i}.F_cmd"])
    N = res[f"wheel{i}.N"]
    ok = (res[f"wheel{i}.contact"] > 0.5) & (N > 0)
    out = np.full(F.shape, np.nan)
    np.divide(F, N, out=out, where=ok)
    return out


def _f(v: Any) -> float | None:
    """JSON-friendly float: None for NaN/empty."""
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def shaft_power(res: RunResult | np.ndarray) -> np.ndarray:
    """The paper's power P = sum |T_i w_i| at the wheel shafts (W), per row of a run or its data.

    The FMU's ``power_shaft``; for massless wheels it equals ``power`` (sum |F_i V_i|) bit for bit,
    and runs recorded before ``power_shaft`` existed have ``power`` only.
    """
    data = res.data if isinstance(res, RunResult) else res
    return data["power_shaft"] if "power_shaft" in (data.dtype.names or ()) else data["power"]


def metrics(res: RunResult, Vd: float, window: float = 2.0) -> dict[str, Any]:
    """Metrics of a run at a desired speed; steady-state quantities over the last ``window``.

    Parameters
    ----------
    res : RunResult
        A recorded run.
    Vd : float
        Desired speed (m/s).
    window : float
        Length of the steady-state window at the end of the run (s).

    Returns
    -------
    dict
        Keys :data:`METRIC_KEYS`; times in s, speeds in m/s, powers in W, energy in J, forces in N.
    """
    t = res["time"]
    # The final row may be the FMU's termination row (no command): use rows with a command for
    # averages.
    has_cmd = np.isfinite(res["T1"])
    t_last = float(t[-1]) if len(t) else 0.0
    V = res["V_L"]
    reached = np.nonzero(V >= 0.95 * Vd)[0] if Vd > 0 else np.nonzero(V <= 0.95 * Vd)[0]
    late = t >= 2.0
    ss = (t >= t_last - window) & has_cmd
    shaft = "power_shaft" in res.names
    P = shaft_power(res)
    r1, r2 = desired_ratio(res, 1), desired_ratio(res, 2)
    both = np.fmax(r1, r2)
    first = t <= 1.0
    contact = (res["wheel1.contact"] > 0.5) & (res["wheel2.contact"] > 0.5)
    lost = np.nonzero(~contact)[0]
    slip = (res["wheel1.slip"] > 0.5) | (res["wheel2.slip"] > 0.5)

    def nanmax(a: np.ndarray) -> float | None:
        return _f(np.nanmax(a)) if np.any(np.isfinite(a)) else None

    return {
        "t95": _f(t[reached[0]]) if len(reached) else None,
        "V_end": _f(V[-1]) if len(V) else None,
        "V_rms_err": _f(np.sqrt(np.mean((V[late] - Vd) ** 2))) if np.any(late) else None,
        "P_ss": _f(np.mean(P[ss])) if np.any(ss) else None,
        "P_peak": _f(np.max(P)) if len(P) else None,
        "P_mean": _f(np.mean(P[has_cmd])) if np.any(has_cmd) else None,
        "E": _f(res["energy_shaft" if shaft else "energy"][-1]) if len(t) else None,
        "ratio_max": nanmax(both),
        "ratio2_max_1s": nanmax(r2[first]),
        "N1_min": _f(np.min(res["wheel1.N"])) if len(t) else None,
        "N2_min": _f(np.min(res["wheel2.N"])) if len(t) else None,
        "N1_ss": _f(np.mean(res["wheel1.N"][ss])) if np.any(ss) else None,
        "N2_ss": _f(np.mean(res["wheel2.N"][ss])) if np.any(ss) else None,
        "slip_fraction": _f(np.mean(slip[has_cmd])) if np.any(has_cmd) else None,
        "t_first_contact_loss": _f(t[lost[0]]) if len(lost) else None,
        "flipped": bool(res.end_reason == "flipped" or (len(t) and res["flipped"][-1] > 0.5)),
        "end_reason": res.end_reason,
        "x_end": _f(res["x"][-1]) if len(t) else None,
        "t_end": _f(t_last),
        "steps": int(res.steps),
        "wall_s": float(res.wall_s),
    }
