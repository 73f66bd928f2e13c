"""Run an SSP of the closed loop with our master: the archive's HER.fmu and controller FMU."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..master import RunResult, run
from .model import CONTROLLER, NATIVE_FMU, PLANT, SspSystem
from .read import load_ssp

__all__ = ["run_ssp"]


def run_ssp(
    ssp: str | Path | SspSystem,
    coupling: str | None = None,
    controller_period: float | None = None,
    delay: int | None = None,
    output_every: int = 1,
    progress: Callable[[float], None] | None = None,
    **algorithm: Any,
) -> RunResult:
    """Co-simulate an SSP's plant and controller FMUs with :func:`her_cosim.master.run`.

    Parameters
    ----------
    ssp : path or SspSystem
        The archive (loaded and removed again here) or a loaded system.
    coupling, controller_period, delay : optional
        Master options; default: the SSP's her-cosim annotation, else Gauss-Seidel, h, 0.
    output_every : int
    progress : callable, optional
    **algorithm
        :func:`her_cosim.master.run`'s ``algorithm``, ``tolerance``, ``h_min``, ``h_max`` and
        ``order`` (None: the default).

    Returns
    -------
    RunResult
        The same columns as ``her-cosim run --out``; with Gauss-Seidel, bit for bit the run of
        :meth:`SspSystem.scenario` with the Python class.
    """
    from ..controller_fmu.unit import ControllerFMU
    from ..plant import Plant

    system = ssp if isinstance(ssp, SspSystem) else load_ssp(ssp)
    try:
        scenario = system.scenario()
        options: dict[str, Any] = dict(scenario.master_options)
        for key, value in (
            ("coupling", coupling),
            ("controller_period", controller_period),
            ("delay", delay),
        ):
            if value is not None:
                options[key] = value
        options.update({k: v for k, v in algorithm.items() if v is not None})
        plant_c, ctrl_c = system.components[PLANT], system.components[CONTROLLER]
        params = dict(ctrl_c.parameters)
        vd = params.pop("Vd", None)
        signals: dict[str, Any] = {}
        if (
            ctrl_c.model_identifier == NATIVE_FMU
        ):  # the law's own inputs and diagnostics, as run --controller
            from ..controller_fmu.interface import LAWS

            cls = LAWS[system.law.removesuffix("-native")]
            signals = {"inputs": cls.inputs, "diag_names": cls.diag_names}
        meta = {
            "scenario": scenario.id,
            "controller": system.law,
            "Vd": scenario.Vd,
            "h": scenario.h,
            "t_end": scenario.t_end,
            "ssp": str(system.path),
            **options,
        }
        with (
            ControllerFMU(
                ctrl_c.fmu, parameters=params, vd=vd, instance_name=CONTROLLER, **signals
            ) as unit,
            Plant(plant_c.parameters, fmu=plant_c.fmu, instance_name=PLANT) as plant,
        ):
            return run(
                plant,
                unit,
                scenario.t_end,
                scenario.h,
                output_every=output_every,
                progress=progress,
                meta=meta,
                **options,
            )
    finally:
        if not isinstance(ssp, SspSystem):
            system.close()
