"""One scenario run end to end: plant FMU + controller + master, and ``--set NAME=VALUE``
overrides."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Callable, Mapping

from controllers.drtc import DRTC
from controllers.params import RobotModel
from controllers.tvc import TVC

from .errors import ScenarioError
from .master import RunResult, run
from .native.controller import NATIVE_CONTROLLERS, NativeController
from .overrides import SCENARIO_FIELDS, parse_set
from .plant import Plant
from .scenarios import RUNNABLE_CONTROLLERS, Scenario

__all__ = ["make_controller", "simulate", "parse_set", "apply_sets"]

_CLASSES = {"drtc": DRTC, "tvc": TVC}


def make_controller(name: str, Vd: float | Callable[[float], float],
                    overrides: Mapping[str, Any] | None = None):
    """Build a controller by name with its own robot model.

    Parameters
    ----------
    name : str
        ``"drtc"``, ``"tvc"`` (the Python classes) or ``"drtc-native"``, ``"tvc-native"`` (the C++
        laws of ``fmu/control`` through HERControl.fmu).
    Vd : float or callable
        Desired speed (m/s), constant or a function of time (s).
    overrides : mapping, optional
        RobotModel fields (``m``, ``mu``, ``sf``, ``Kp``, ...) and controller options (``tie_break``
        for DRTC).

    Raises
    ------
    ScenarioError
        An unknown controller name, or a bad controller option or model parameter.
    """
    if name not in _CLASSES and name not in NATIVE_CONTROLLERS:
        raise ScenarioError(f"unknown controller {name!r}: use one of "
                            f"{', '.join(RUNNABLE_CONTROLLERS)}")
    overrides = dict(overrides or {})
    model_fields = {f.name for f in dataclasses.fields(RobotModel)}
    model_kw = {k: v for k, v in overrides.items() if k in model_fields}
    options = {k: v for k, v in overrides.items() if k not in model_fields}
    try:
        model = RobotModel(**model_kw)
        if name in NATIVE_CONTROLLERS:  # the C++ law through HERControl.fmu
            return NativeController(NATIVE_CONTROLLERS[name], Vd, model, **options)
        return _CLASSES[name](Vd, model, **options)
    except TypeError as exc:
        raise ScenarioError(f"bad controller option for {name}: {exc}") from None
    except ValueError as exc:
        raise ScenarioError(f"bad controller parameter for {name}: {exc}") from None


def simulate(scenario: Scenario, controller: str | None = None, output_every: int = 1,
             fmu: Path | None = None, progress: Callable[[float], None] | None = None,
             pacer: Any = None, diagnostics: bool = True, out: str | Path | None = None,
             keep: bool = True) -> RunResult:
    """Run ``scenario`` with ``controller`` (default: the scenario's) and return the recorded
    result.

    The master options (coupling, controller period, delay) are the scenario's
    (:attr:`Scenario.master_options`). ``pacer`` (a :class:`her_cosim.realtime.Pacer`) paces the
    run to the wall clock (``her-cosim run --realtime``). ``diagnostics``, ``out`` (rows streamed
    to a CSV or Parquet file while the run goes) and ``keep`` are :func:`her_cosim.master.run`'s.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    controller : str, optional
        Controller name (default: the scenario's).
    output_every : int
        Record every n-th step.
    fmu : Path, optional
        The FMU file (default :func:`her_cosim.fmu.fmu_path`).
    progress : callable, optional
        ``progress(t)`` called as the run goes (s).
    pacer : Pacer, optional
        Paces the run to the wall clock.
    diagnostics : bool
        Record the controller's diagnostics.
    out : str or Path, optional
        Stream the rows to this CSV or Parquet file.
    keep : bool
        Keep the rows in memory too.

    Returns
    -------
    RunResult
        The recorded signals and why the run ended.
    """
    name = controller or scenario.controller
    ctrl = make_controller(name, scenario.Vd, scenario.control)
    meta = {"scenario": scenario.id, "controller": name, "Vd": scenario.Vd, "h": scenario.h,
            "t_end": scenario.t_end, **scenario.master_options}
    try:
        with Plant(scenario.fmu_parameters(), fmu=fmu,
                   instance_name=f"{scenario.id}-{name}") as plant:
            return run(plant, ctrl, scenario.t_end, scenario.h, output_every=output_every,
                       progress=progress,
                       meta=meta, pacer=pacer, diagnostics=diagnostics, out=out, keep=keep,
                       **scenario.master_options)
    finally:
        close = getattr(ctrl, "close", None)  # a native controller holds an FMU instance
        if close is not None:
            close()


def apply_sets(scenario: Scenario, items: list[str]) -> Scenario:
    """Apply ``NAME=VALUE`` overrides to a scenario.

    ``Vd``/``t_end``/``h``/``x0``/``controller`` change the scenario, ``plant.NAME`` an FMU
    parameter, ``control.NAME`` the controller's model or options.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    items : list of str
        ``NAME=VALUE`` strings.

    Returns
    -------
    Scenario
        The changed copy.

    Raises
    ------
    ScenarioError
        A malformed item, an unknown name or a value of the wrong type.
    """
    changes: dict[str, Any] = {}
    plant: dict[str, Any] = {}
    control: dict[str, Any] = {}
    for item in items:
        name, value = parse_set(item)
        if name in SCENARIO_FIELDS:
            if name == "controller":
                changes[name] = value
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                changes[name] = float(value)
            else:  # float("abc") said only "could not convert string to float: 'abc'"
                raise ScenarioError(f"--set {name}: expected a number, got {value!r}")
        elif name.startswith("plant."):
            plant[name[len("plant."):]] = value
        elif name.startswith("control."):
            control[name[len("control."):]] = value
        else:
            raise ScenarioError(f"--set {name}: unknown name (use {', '.join(SCENARIO_FIELDS)}, "
                                "plant.NAME "
                                f"for an FMU parameter or control.NAME for the controller)")
    return scenario.with_overrides(plant=plant, control=control, **changes)
