"""Ecos through ecospy: ``EcosSimulation(ssp_path=...)`` and its fixed-step Jacobi algorithm (every
model steps, then the connections copy outputs to inputs).

Quirks handled here:

* Ecos applies an SSP parameter set only when ``init`` names it, and one name only (the sets of all
  components that share it): the adapter sets the SSP's parameter values itself, by type, before
  ``init``.
* Its CSV writer prints 6 decimals: values are read with ``get_real``/``get_bool`` after each step
  instead (one C call per value, through ecospy's prototypes).
* After a step Ecos has already copied the outputs to the inputs, and the controller FMU's outputs
  follow its inputs at once (direct feedthrough): the controller outputs read at row ``k`` are the
  command for ``t_k+1``. Row ``k`` takes the torques the plant holds (``plant::T1``, ``T2``) and the
  ``ctrl.*`` read one row earlier, so that both belong to the same controller evaluation.
* It needs the native ``libtbb12`` (Debian package) at import.
"""

from __future__ import annotations

import ctypes
import time
from typing import Any

from .base import Recording, end_reason_of
from .system import CONTROLLER, PLANT, EngineError, System

__all__ = ["simulate"]


def simulate(system: System, coupling: str, n_steps: int) -> Any:
    """Run ``system`` in Ecos (ecospy): a RunResult.

    The adapter interface: :meth:`~her_cosim.engines.base.Engine.adapter`.

    Raises
    ------
    EngineError
        ecospy is missing, or Ecos refused the system or failed during the run.
    """
    try:
        from ecospy import EcosLib, EcosSimulation
    except OSError as exc:  # libecosc.so needs libtbb.so.12
        raise EngineError(
            f"ecospy cannot load its native library ({exc}); install Debian's libtbb12"
        ) from None

    EcosLib.set_log_level("err")
    rec = Recording(system, n_steps)
    try:
        sim = EcosSimulation(ssp_path=str(system.ssp), step_size=system.step)
    except Exception as exc:  # noqa: BLE001 - ecospy raises a bare Exception with Ecos's last error
        raise EngineError(f"Ecos could not load {system.ssp}: {exc}") from None
    try:
        for comp in system.components.values():
            types = {v.name: v.type for v in comp.model_description.modelVariables}
            for name, value in comp.parameters.items():
                setter = {
                    "Real": sim.set_real,
                    "Integer": sim.set_integer,
                    "Boolean": sim.set_bool,
                    "String": sim.set_string,
                }[types[name]]
                setter(f"{comp.name}::{name}", value)
        if not sim.init():
            raise EngineError(f"Ecos could not initialise {system.ssp}: {EcosLib.get_last_error()}")
        p_real = [v.name for v in system.plant.variables("output", "Real")] + ["T1", "T2"]
        p_bool = [v.name for v in system.plant.variables("output", "Boolean")]
        c_diag = [n for n in rec.names if n.startswith("ctrl.")]
        handle, get_real, get_bool = sim.sim, sim._get_real, sim._get_bool
        reals = [(f"{PLANT}::{n}".encode(), rec.col[n]) for n in p_real]
        bools = [(f"{PLANT}::{n}".encode(), rec.col[n]) for n in p_bool]
        diags = [(f"{CONTROLLER}::{n}".encode(), rec.col[n]) for n in c_diag]
        d, b = ctypes.c_double(), ctypes.c_bool()
        ref_d, ref_b = ctypes.byref(d), ctypes.byref(b)
        data = rec.data
        last_diag = [0.0] * len(diags)

        def read(k: int) -> None:
            for key, i in reals:
                get_real(handle, key, ref_d)
                data[k, i] = d.value
            for key, i in bools:
                get_bool(handle, key, ref_b)
                data[k, i] = b.value
            for j, (key, i) in enumerate(diags):
                get_real(handle, key, ref_d)
                if k == 0:
                    data[0, i] = d.value
                else:
                    data[k, i] = last_diag[j]
                last_diag[j] = d.value

        wall0 = time.perf_counter()
        read(0)
        steps = 0
        reason = "t_end"
        for k in range(1, n_steps + 1):
            sim.step()
            read(k)
            steps = k
            if end_reason_of_row(rec, k):
                break
        wall = time.perf_counter() - wall0
        rec.rows = steps + 1
        sim.terminate()
    finally:
        sim.free()
    reason = end_reason_of(rec) or reason
    return rec.result(reason, steps, wall, {"engine": "ecos", "coupling": coupling})


def end_reason_of_row(rec: Recording, k: int) -> bool:
    """True when the plant flagged a flip-over or the end of the terrain in row ``k``.

    Parameters
    ----------
    rec : Recording
        The recording.
    k : int
        A written row.

    Returns
    -------
    bool
    """
    row = rec.data[k]
    return any(f in rec.col and row[rec.col[f]] > 0.5 for f in ("flipped", "end_of_terrain"))
