"""Our master on an SSP: :func:`her_cosim.master.run` with the plant FMU of the SSP and the Python
controller class that the controller FMU packages (``controllers.DRTC`` / ``TVC``), parameterised
by the SSP. Gauss-Seidel (``her-cosim run``) or Jacobi (``her-cosim run --coupling jacobi``).
"""

from __future__ import annotations

from typing import Any

from ..master import run
from ..plant import Plant
from ..simulate import make_controller
from .system import System

__all__ = ["simulate"]


def simulate(system: System, coupling: str, n_steps: int) -> Any:
    """Run ``system`` for ``n_steps`` steps of ``system.step`` with our master; returns a RunResult."""
    control = {k: v for k, v in system.controller.parameters.items() if k != "Vd"}
    ctrl = make_controller(system.law, system.Vd, control)
    with Plant(system.plant.parameters, fmu=system.plant.fmu, instance_name=PLANT_INSTANCE) as plant:
        return run(plant, ctrl, n_steps * system.step, system.step, coupling=coupling,
                   meta={"engine": "her", "coupling": coupling})


PLANT_INSTANCE = "plant"
