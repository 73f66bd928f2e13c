"""``make bench``'s plant-variant section: how far each plant variant (docs/model.md) is, at its
default 1 ms sub-step, from the same variant at 0.01 ms sub-steps, on ``rough``: under constant
torques of 40 N m for 8 s (open loop: the robot speeds up and jumps, so differences grow), and in
DRTC's closed loop (the ``rough`` scenario). Its cost per step is in the native section
(``variants``), same run."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["accuracy", "T_CONST", "T_END", "FINE_STEP"]

#: The constant torque of both motors (N m), the run length (s) and the fine sub-step (s).
T_CONST, T_END, FINE_STEP = 40.0, 8.0, 1e-5


def _trajectory(fmu: Path, params: dict[str, Any], h: float) -> tuple[np.ndarray, np.ndarray]:
    from .plant import Plant
    from .scenarios import BUILTIN

    plant = Plant({**BUILTIN["rough"].fmu_parameters(), **params, "solver.max_step": h}, fmu=fmu)
    try:
        plant.set_torques(T_CONST, T_CONST)
        t, v = [], []
        for k in range(int(round(T_END / 1e-3))):
            if not plant.step(1e-3):
                break
            o = plant.outputs()
            t.append((k + 1) * 1e-3)
            v.append(o["V_L"])
        return np.array(t), np.array(v)
    finally:
        plant.close()


def accuracy(fmu: Path) -> dict[str, Any]:
    """Per plant variant: max |V_L(1 ms sub-steps) - V_L(0.01 ms)| and when, open and closed loop.

    Parameters
    ----------
    fmu : Path
        The plant FMU.

    Returns
    -------
    dict
        ``{variant: {"max_dV_L": m/s, "t": s, "steps": n, "drtc_max_dV_L": m/s, "drtc_t": s}}``
        (open loop, then DRTC's closed loop) plus the open-loop run's setting.
    """
    from .scenarios import PLANT_VARIANTS, get_scenario
    from .simulate import simulate

    out: dict[str, Any] = {"torque_Nm": T_CONST, "t_end_s": T_END, "fine_step_s": FINE_STEP}
    for name, params in PLANT_VARIANTS.items():
        t, coarse = _trajectory(fmu, params, 1e-3)
        _, fine = _trajectory(fmu, params, FINE_STEP)
        n = min(len(coarse), len(fine))
        d = np.abs(coarse[:n] - fine[:n])
        k = int(np.argmax(d))
        runs = [simulate(get_scenario("rough").with_overrides(
            plant_variant=name, plant={"solver.max_step": h}), "drtc", fmu=fmu)
            for h in (1e-3, FINE_STEP)]
        m = min(len(r["V_L"]) for r in runs)
        dc = np.abs(runs[0]["V_L"][:m] - runs[1]["V_L"][:m])
        out[name] = {"max_dV_L": float(d[k]), "t": float(t[k]), "steps": n,
                     "drtc_max_dV_L": float(np.max(dc)),
                     "drtc_t": float(runs[0]["time"][int(np.argmax(dc))])}
    return out
