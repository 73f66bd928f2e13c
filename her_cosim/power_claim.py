"""The paper's 2,200 W peak of TVC on the sine terrain, under each plant variant (docs/model.md).

With massless wheels a slipping wheel transmits mu N and turns at the rolling rate, so the shaft
power sum |T_i w_i| = sum |F_i V_i| is bounded by 2 Fsat max |V_i|. With inertial wheels a wheel
that breaks loose spins up; ideal torque motors then deliver any power, DC drives at most their
envelope's peak. These functions compute the quantities and the report's sentences from the runs.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from .metrics import shaft_power

__all__ = ["spin_quantities", "dc_power_limit", "power_lines"]

#: The paper's TVC peak on its sine terrain (W).
PAPER_PEAK_W = 2200.0


def spin_quantities(d: np.ndarray) -> dict[str, Any]:
    """The wheel speeds of a run and its state at the peak shaft power.

    Parameters
    ----------
    d : numpy.ndarray
        A run's structured array (:attr:`her_cosim.master.RunResult.data`).

    Returns
    -------
    dict
        ``V_wheel_max`` (m/s, largest wheel-centre speed of the run), and at the row of the peak
        shaft power: ``omega1_P_peak``, ``omega2_P_peak`` (rad/s, wheel spin; massless: the
        rolling rate), ``rim_over_V_P_peak`` (largest r w_i / V_i of the two wheels; 1 when rolling,
        None without the spin outputs).
    """
    names = d.dtype.names or ()
    V = np.fmax(np.abs(d["wheel1.V"]), np.abs(d["wheel2.V"]))
    out: dict[str, Any] = {"V_wheel_max": float(np.max(V)) if len(V) else None,
                           "omega1_P_peak": None, "omega2_P_peak": None,
                           "rim_over_V_P_peak": None}
    if not len(V) or "wheel1.omega" not in names:
        return out
    k = int(np.argmax(shaft_power(d)))
    w = [float(d[f"wheel{i}.omega"][k]) for i in (1, 2)]
    out["omega1_P_peak"], out["omega2_P_peak"] = w
    # rim speed r w = v_slip + V (massless: v_slip = 0, so the ratio is 1)
    rim = [float(d[f"wheel{i}.v_slip"][k] + d[f"wheel{i}.V"][k]) for i in (1, 2)]
    ground = [abs(float(d[f"wheel{i}.V"][k])) for i in (1, 2)]
    out["rim_over_V_P_peak"] = max(abs(r) / g if g > 0 else 1.0 for r, g in zip(rim, ground))
    return out


def dc_power_limit(drive: Mapping[str, float]) -> float:
    """The largest shaft power of one DC drive (W): max over w of T_max(w) w on its envelope.

    Parameters
    ----------
    drive : mapping
        ``motor.k_t`` (N m/A), ``motor.gear``, ``motor.efficiency``, ``motor.V_supply`` (V),
        ``motor.i_max`` (A), ``motor.R`` (ohm).

    Returns
    -------
    float
        T_max(w) = n k_t eta min(i_max, (V_s - k_t n w) / R); its power peaks at the current
        limit's knee or at V_s / (2 k_t n), whichever the envelope reaches first.
    """
    k, n, eta = drive["motor.k_t"], drive["motor.gear"], drive["motor.efficiency"]
    Vs, imax, R = drive["motor.V_supply"], drive["motor.i_max"], drive["motor.R"]
    w_knee = (Vs - R * imax) / (k * n)
    w_half = Vs / (2 * k * n)
    w = max(w_knee, w_half)
    i = min(imax, (Vs - k * n * w) / R)
    return float(n * k * eta * i * w)


def power_lines(sine: Mapping[str, Mapping[str, Any]], params: Mapping[str, float],
                drive: Mapping[str, float]) -> list[str]:
    """The report's bullets on the 2,200 W claim.

    Parameters
    ----------
    sine : mapping
        ``{variant: TVC quantities on the sine scenario}`` for ``paper``, ``inertial`` and
        ``extended`` (metrics, :func:`her_cosim.claims.run_quantities`, :func:`spin_quantities`).
    params : mapping
        ``Fsat1``, ``Fsat2`` (N), ``r`` (m).
    drive : mapping
        The DC drive's parameters (:func:`dc_power_limit`).

    Returns
    -------
    list of str
        One sentence per variant, then the verdict.
    """
    p = sine["paper"]
    bound = (params["Fsat1"] + params["Fsat2"]) * p["V_wheel_max"]
    lines = [f"Massless wheels (the paper's model): TVC peaks at {p['P_peak']:.0f} W. A slipping "
             "wheel transmits µN and rolls, so Σ|T_i ω_i| = Σ|F_i V_i| ≤ (Fsat1 + Fsat2) max|V_i| "
             f"= {params['Fsat1'] + params['Fsat2']:.0f} N × {p['V_wheel_max']:.2f} m/s = "
             f"{bound:.0f} W on this run: {PAPER_PEAK_W:.0f} W cannot happen."]
    q = sine["inertial"]
    lines.append(
        f"Inertial wheels, ideal torque motors: TVC peaks at {q['P_peak']:.0f} W at t = "
        f"{q['t_P_peak']:.2f} s, with the wheels spinning at {q['omega1_P_peak']:.1f} and "
        f"{q['omega2_P_peak']:.1f} rad/s: a rim speed up to {q['rim_over_V_P_peak']:.1f}× the "
        "ground speed. TVC commands more than µN, the wheel breaks loose and spins up, and the "
        "motor's power goes into the spin, not the ground.")
    e = sine["extended"]
    limit = 2 * dc_power_limit(drive)
    lines.append(
        f"Inertial wheels, DC drives: TVC peaks at {e['P_peak']:.0f} W; the back-EMF caps the "
        f"spin, and two drives can give at most {limit:.0f} W (their envelopes' peak).")
    near = [name for name, v in (("inertial", q), ("extended", e))
            if abs(v["P_peak"] / PAPER_PEAK_W - 1) <= 0.25]
    lines.append("Verdict: the paper's 2,200 W is the power of a spinning wheel; "
                 + (f"within 25 % with the {' and '.join(near)} plant." if near
                    else "no variant reaches it within 25 % on our sine terrain."))
    return lines
