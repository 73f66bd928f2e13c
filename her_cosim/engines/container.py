"""An FMU container (fmu_manipulation_toolbox) holding both FMUs, wired as the SSP connects them,
and run as one FMU by ``fmpy.simulate_fmu``. The container is the master: in its default (parallel)
mode every embedded FMU steps from the values at ``t_k`` (Jacobi); in sequential mode they step one
after the other in the SSD's order, each with the outputs the previous ones just computed
(Gauss-Seidel: the plant steps first, then the controller computes the next command from the new
outputs).

Quirks handled here:

* The toolbox's own SSP import (``Assembly.read_ssp``) is marked alpha and ignores
  ParameterBindings: the container is built here from the SSD's connections, with the SSP's
  parameters as start values of the embedded FMUs (``add_start_value``, written as text).
* Linked ports are not exposed: every output of both FMUs is exposed under its own name
  (``T1``, ``T2`` are then the controller's outputs, the torques of the next step).
* It logs to stdout (``[WARNING] Container use SEQUENTIAL mode``...) and warns that a loop of links
  initialises the plant without the values its inputs get from the loop: the controller's output at
  ``t_0`` is still the command from the plant's initial outputs (row 0 checks it).
"""

from __future__ import annotations

import logging
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from .base import Recording, end_reason_of
from .system import EngineError, System

__all__ = ["build_container", "simulate"]


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def build_container(system: System, coupling: str, folder: Path) -> Path:
    """Write ``folder/loop.fmu``: the plant and the controller FMUs in one container.

    Parameters
    ----------
    system : System
        The closed loop: its FMUs, connections and parameters (start values of the embedded FMUs).
    coupling : {"gauss-seidel", "jacobi"}
        Gauss-Seidel: the container's sequential mode; Jacobi: its parallel mode.
    folder : Path
        Where the FMUs are copied and the container is written.

    Returns
    -------
    Path
        ``folder/loop.fmu``.

    Raises
    ------
    EngineError
        fmu_manipulation_toolbox could not build the container.
    """
    from fmu_manipulation_toolbox.assembly import AssemblyNode

    logging.getLogger("fmu_manipulation_toolbox").setLevel(logging.ERROR)
    names = {}
    for comp in (system.plant, system.controller):
        names[comp.name] = f"{comp.name}.fmu"
        shutil.copy(comp.fmu, folder / names[comp.name])
    node = AssemblyNode(
        "loop.fmu",
        step_size=system.step,
        sequential=coupling == "gauss-seidel",
        auto_link=False,
        auto_input=False,
        auto_output=False,
    )
    for comp in (system.plant, system.controller):
        node.add_fmu(names[comp.name])
    for se, sc, ee, ec in system.connections:
        node.add_link(names[se], sc, names[ee], ec)
    for comp in (system.plant, system.controller):
        for v in comp.variables("output"):
            node.add_output(names[comp.name], v.name, v.name)
        for name, value in comp.parameters.items():
            node.add_start_value(names[comp.name], name, _text(value))
    try:
        node.make_fmu(folder)
    except Exception as exc:  # noqa: BLE001 - the toolbox raises its own errors and plain exceptions
        raise EngineError(
            f"fmu_manipulation_toolbox could not build the container: {exc}"
        ) from None
    return folder / "loop.fmu"


def simulate(system: System, coupling: str, n_steps: int) -> Any:
    """Run ``system`` as one container FMU in ``fmpy.simulate_fmu``: a RunResult.

    The adapter interface: :meth:`~her_cosim.engines.base.Engine.adapter`.

    Raises
    ------
    EngineError
        The container could not be built or its run failed.
    """
    import fmpy

    rec = Recording(system, n_steps)
    outputs = [v.name for v in system.plant.variables("output")] + [
        v.name for v in system.controller.variables("output")
    ]
    with tempfile.TemporaryDirectory(prefix="her-container-") as tmp:
        fmu = build_container(system, coupling, Path(tmp))
        wall0 = time.perf_counter()
        try:
            out = fmpy.simulate_fmu(
                str(fmu),
                stop_time=n_steps * system.step,
                step_size=system.step,
                output_interval=system.step,
                output=outputs,
                fmi_type="CoSimulation",
            )
        except Exception as exc:  # noqa: BLE001 - fmpy's FMICallException on a failing doStep
            raise EngineError(f"the container failed on {system.ssp}: {exc}") from None
        wall = time.perf_counter() - wall0
    n = min(len(out), n_steps + 1)
    for name in outputs:
        rec.data[:n, rec.col[name]] = np.asarray(out[name][:n], dtype=float)
    rec.rows = n
    reason = end_reason_of(rec) or (
        "t_end" if n == n_steps + 1 else "engine_error: the container stopped early"
    )
    return rec.result(
        reason,
        n - 1,
        wall,
        {
            "engine": "container",
            "coupling": coupling,
            "mode": "sequential" if coupling == "gauss-seidel" else "parallel",
        },
    )
