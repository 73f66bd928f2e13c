"""Our master on an SSP: :func:`her_cosim.ssp.run_ssp` (``her-cosim run FILE.ssp``), i.e.
:func:`her_cosim.master.run` with the SSP's plant FMU and controller FMU, Gauss-Seidel or Jacobi,
and the SSP's controller period and delay.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from .system import System

__all__ = ["simulate"]


def simulate(system: System, coupling: str, n_steps: int) -> Any:
    """Run ``system`` with our master (:func:`her_cosim.ssp.run_ssp`): a RunResult.

    The adapter interface: :meth:`~her_cosim.engines.base.Engine.adapter`.
    """
    from ..ssp import run_ssp

    loaded = dataclasses.replace(system.loaded, stop=n_steps * system.step, owns_directory=False)
    res = run_ssp(loaded, coupling=coupling)
    res.meta.update(engine="her", coupling=coupling)
    return res
