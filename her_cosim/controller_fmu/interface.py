"""The FMI interface of a controller FMU (the "Controller FMU contract"): variables, types, units.

Inputs carry the plant FMU's names, types, variabilities, units and descriptions (read from
HER.fmu's
``modelDescription.xml``), plus ``Vd``; outputs are ``T1``, ``T2`` and ``ctrl.<diag>``; parameters
are
the ``RobotModel`` fields (and DRTC's ``tie_break``). :func:`controller_interface` returns it as the
JSON-ready dictionary the slave (``slave.py``) reads from the FMU's resources.
"""

from __future__ import annotations

import dataclasses
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from lxml import etree

import controllers
from controllers.drtc import DRTC
from controllers.params import RobotModel
from controllers.tvc import TVC

from ..errors import FMUError, ScenarioError
from .slave import DIAG_PREFIX, controllers_digest

__all__ = [
    "CONTROLLERS_DIR",
    "LAWS",
    "MODEL_IDENTIFIERS",
    "controller_interface",
    "plant_variables",
]

#: The ``controllers`` package folder that goes into the FMU.
CONTROLLERS_DIR = Path(controllers.__file__).resolve().parent

#: Law name -> controller class.
LAWS = {"drtc": DRTC, "tvc": TVC}
#: Law name -> model identifier (and FMU file stem).
MODEL_IDENTIFIERS = {"drtc": "DRTC", "tvc": "TVC"}

_DESCRIPTIONS = {
    "drtc": "Dynamic Rough Terrain Control (DRTC) of the HER robot",
    "tvc": "Traditional velocity control with gravity compensation (TVC) of the HER robot",
}
_RUNTIME = (
    "Python controller packaged with pythonfmu: the host needs libpython 3.11 loadable "
    "(C hosts: LD_PRELOAD of libpython3.11.so) and runs the bundled controllers package"
)

#: RobotModel field -> (unit, description): the controller's own model of the robot.
PARAMETERS: dict[str, tuple[str, str]] = {
    "m": ("kg", "controller's model: chassis mass"),
    "I": ("kg.m2", "controller's model: chassis pitch inertia about the CM (not used by the law)"),
    "r": ("m", "controller's model: wheel radius (T_i = r F_i)"),
    "L1": ("m", "controller's model: CM to rear wheel centre along the chassis axis"),
    "L2": ("m", "controller's model: CM to front wheel centre along the chassis axis"),
    "h1": ("m", "controller's model: unloaded CM to rear wheel centre along -n"),
    "h2": ("m", "controller's model: unloaded CM to front wheel centre along -n"),
    "K": ("N/m", "controller's model: suspension stiffness"),
    "c": ("N.s/m", "controller's model: suspension damping"),
    "Fsat1": ("N", "controller's model: rear motor saturation as traction force"),
    "Fsat2": ("N", "controller's model: front motor saturation as traction force"),
    "g": ("m/s2", "controller's model: gravity"),
    "mu": ("1", "controller's estimate of the wheel-terrain friction coefficient"),
    "sf": ("1", "safety factor: the law uses mu/sf and Fsat_i/sf"),
    "Kp": ("1/s", "speed-loop proportional gain"),
}
_TIE_BREAK = "how tied least-power candidates are resolved: 'utilisation' or 'paper'"

#: Diagnostic -> (unit, description), the names of the classes' ``diag_names``.
DIAGNOSTICS: dict[str, tuple[str, str]] = {
    "a_des": ("m/s2", "desired acceleration Kp (Vd - V_L)"),
    "a_pred": ("m/s2", "acceleration predicted at the chosen forces"),
    "case": ("1", "DRTC case: 0 segment, 1 vertex, 2 front lost, 3 rear lost, 4 both lost"),
    "F1": ("N", "rear traction force commanded"),
    "F2": ("N", "front traction force commanded"),
    "lo1": ("N", "lower bound of the admissible rear traction"),
    "hi1": ("N", "upper bound of the admissible rear traction"),
    "lo2": ("N", "lower bound of the admissible front traction"),
    "hi2": ("N", "upper bound of the admissible front traction"),
    "N1_pred": ("N", "rear normal force predicted at the chosen forces"),
    "N2_pred": ("N", "front normal force predicted at the chosen forces"),
    "ratio1": ("1", "rear friction ratio |F1|/N1_pred"),
    "ratio2": ("1", "front friction ratio |F2|/N2_pred"),
    "Fs1": ("N", "rear suspension force"),
    "Fs2": ("N", "front suspension force"),
    "P_pred": ("W", "predicted motor power at the chosen forces"),
    "P_min": ("W", "least power over the admissible segment"),
    "sensor_fault": ("1", "1 when a measurement was not finite (zero torque commanded), else 0"),
}
#: Units the plant does not define, as FMI BaseUnit exponents.
_EXTRA_UNITS = {"1/s": {"s": "-1"}}


def plant_variables(plant_fmu: Path) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, str]]]:
    """The plant FMU's variables (name -> type, causality, variability, unit, description) and its
    unit definitions (name -> BaseUnit attributes), read from ``modelDescription.xml``.

    Raises
    ------
    FMUError
        If the file is not an FMU with a readable model description.

    Parameters
    ----------
    plant_fmu : Path
        The plant FMU (HER.fmu).

    Returns
    -------
    variables : dict
        Name -> type, causality, variability, unit, description.
    units : dict
        Unit name -> BaseUnit attributes.
    """
    try:
        with zipfile.ZipFile(plant_fmu) as z:
            root = etree.fromstring(z.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, etree.XMLSyntaxError) as exc:
        raise FMUError(
            f"cannot read the plant FMU's model description in {plant_fmu}: {exc}"
        ) from None
    units = {}
    for u in root.iterfind("UnitDefinitions/Unit"):
        base = u.find("BaseUnit")
        units[u.get("name")] = dict(base.attrib) if base is not None else {}
    variables = {}
    for sv in root.iterfind("ModelVariables/ScalarVariable"):
        typed = sv[0]
        variables[sv.get("name")] = {
            "type": typed.tag,
            "causality": sv.get("causality", "local"),
            "variability": sv.get("variability", "continuous"),
            "unit": typed.get("unit", ""),
            "description": sv.get("description", ""),
        }
    return variables, units


def controller_interface(
    law: str, plant_fmu: Path, control: Mapping[str, Any] | None = None, vd: float = 1.0
) -> dict[str, Any]:
    """The interface of the ``law`` controller FMU as a JSON-ready dictionary.

    Parameters
    ----------
    law : {"drtc", "tvc"}
        The controller class.
    plant_fmu : Path
        HER.fmu: the inputs take its output variables' types, units and descriptions.
    control : mapping, optional
        Start values of the parameters: ``RobotModel`` fields and (DRTC) ``tie_break``; the rest
        keep
        the class defaults.
    vd : float
        Start value of the ``Vd`` input (m/s).

    Returns
    -------
    dict
        The variables, units, parameters and model structure the builder writes.

    Raises
    ------
    ScenarioError
        An unknown law, parameter or a value the controller class refuses.
    FMUError
        The plant FMU lacks an output the law reads.
    """
    if law not in LAWS:
        raise ScenarioError(f"unknown controller {law!r}: use one of {', '.join(LAWS)}")
    cls = LAWS[law]
    control = dict(control or {})
    options = {"tie_break"} if cls is DRTC else set()
    unknown = sorted(set(control) - set(PARAMETERS) - options)
    if unknown:
        raise ScenarioError(
            f"{MODEL_IDENTIFIERS[law]}: unknown parameter(s) {', '.join(unknown)} "
            f"(known: {', '.join([*PARAMETERS, *sorted(options)])})"
        )
    try:
        model = RobotModel(**{k: v for k, v in control.items() if k in PARAMETERS})
        cls(vd, model, **{k: control[k] for k in options if k in control})
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{MODEL_IDENTIFIERS[law]}: bad parameter: {exc}") from None
    plant_vars, plant_units = plant_variables(plant_fmu)
    inputs = []
    for name in cls.inputs:
        pv = plant_vars.get(name)
        if pv is None or pv["causality"] != "output":
            raise FMUError(f"{plant_fmu}: no output {name!r}, which {MODEL_IDENTIFIERS[law]} reads")
        inputs.append(
            {
                "name": name,
                "type": pv["type"],
                "variability": pv["variability"],
                "unit": pv["unit"],
                "description": pv["description"],
                "start": False if pv["type"] == "Boolean" else 0.0,
            }
        )
    inputs.append(
        {
            "name": "Vd",
            "type": "Real",
            "variability": "continuous",
            "unit": "m/s",
            "description": "desired longitudinal speed",
            "start": float(vd),
        }
    )
    parameters = [
        {
            "name": f.name,
            "type": "Real",
            "variability": "fixed",
            "unit": PARAMETERS[f.name][0],
            "description": PARAMETERS[f.name][1],
            "start": getattr(model, f.name),
        }
        for f in dataclasses.fields(RobotModel)
    ]
    if cls is DRTC:
        parameters.append(
            {
                "name": "tie_break",
                "type": "String",
                "variability": "fixed",
                "unit": "",
                "description": _TIE_BREAK,
                "start": control.get("tie_break", "utilisation"),
            }
        )
    outputs = [
        {
            "name": n,
            "type": "Real",
            "variability": "continuous",
            "unit": "N.m",
            "description": f"{side} motor torque command",
        }
        for n, side in (("T1", "rear"), ("T2", "front"))
    ]
    outputs += [
        {
            "name": DIAG_PREFIX + d,
            "type": "Real",
            "variability": "continuous",
            "unit": DIAGNOSTICS[d][0],
            "description": DIAGNOSTICS[d][1],
        }
        for d in cls.diag_names
    ]
    used = sorted({v["unit"] for v in (*inputs, *parameters, *outputs) if v["unit"]})
    units = []
    for u in used:
        base = plant_units.get(u, _EXTRA_UNITS.get(u))
        if base is None:
            raise FMUError(f"no definition of the unit {u!r} (not in {plant_fmu})")
        units.append([u, base])
    return {
        "model_identifier": MODEL_IDENTIFIERS[law],
        "law_class": cls.__name__,
        "description": f"{_DESCRIPTIONS[law]}. {_RUNTIME}.",
        "law_inputs": list(cls.inputs),
        "diag_names": list(cls.diag_names),
        "inputs": inputs,
        "parameters": parameters,
        "outputs": outputs,
        "units": units,
        "controllers_sha256": controllers_digest(CONTROLLERS_DIR),
    }
