"""Write the closed loop (HER.fmu + DRTC.fmu / TVC.fmu) and a scenario as an SSP 1.0 archive.

The archive holds ``SystemStructure.ssd`` (components ``plant`` and ``controller``, every FMU output
and
input as a connector, a connection for each signal the controller reads and for ``T1``, ``T2``, the
units,
a DefaultExperiment with the OSP FixedStepAlgorithm annotation), one parameter set per component
(``resources/plant.ssv``: the plant parameters and terrain; ``resources/controller.ssv``: the
controller
model and ``Vd``; bound on each component so that libcosim reads them too) and the two FMUs. A table
terrain that is not one of HER.fmu's own tables is added to the archived HER.fmu's resources. The
bound values are also the FMU copies' start values (:mod:`.starts`), so an importer that ignores
ParameterBindings runs the same scenario.
"""

from __future__ import annotations

import io
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from lxml import etree

from ..controller_fmu.interface import plant_variables
from ..fmu_archive import fixed_info
from ..scenarios import Scenario
from .archive import write_archive
from .errors import SspError
from .model import CONTROLLER, PLANT
from .schema import NS, validate
from .starts import controller_with_starts, plant_with_starts

__all__ = ["export_ssp", "SSD", "master_annotation_type"]

#: The system structure's member name.
SSD = "SystemStructure.ssd"
#: Annotation type of the her-cosim master options (coupling, controller period, delay).
master_annotation_type = "org.her-cosim.master"
_FMU_TYPE = "application/x-fmu-sharedlibrary"


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _number(value: float) -> str:
    return repr(float(value))


def _typed_value(where: str, name: str, fmi_type: str, value: Any) -> str:
    """The ssv ``value`` text of ``value`` for an FMI variable of ``fmi_type``."""
    if fmi_type == "Real" and isinstance(value, (int, float)) and not isinstance(value, bool):
        return _number(value)
    if fmi_type == "Integer" and isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    if fmi_type == "Boolean" and isinstance(value, bool):
        return "true" if value else "false"
    if fmi_type == "String" and isinstance(value, str):
        return value
    raise SspError(f"{where}: parameter {name!r}: {fmi_type} expected, got {value!r}")


def _parameter_set(
    name: str,
    values: Mapping[str, Any],
    variables: Mapping[str, dict[str, Any]],
    units: Mapping[str, dict[str, str]],
    where: str,
) -> bytes:
    root = etree.Element(
        _q("ssv", "ParameterSet"),
        nsmap={"ssv": NS["ssv"], "ssc": NS["ssc"]},
        version="1.0",
        name=name,
    )
    params = etree.SubElement(root, _q("ssv", "Parameters"))
    used = set()
    for pname, value in values.items():
        var = variables.get(pname)
        if var is None:
            raise SspError(f"{where}: no variable {pname!r} to bind a parameter to")
        p = etree.SubElement(params, _q("ssv", "Parameter"), name=pname)
        typed = etree.SubElement(
            p, _q("ssv", var["type"]), value=_typed_value(where, pname, var["type"], value)
        )
        if var["type"] == "Real" and var["unit"]:
            typed.set("unit", var["unit"])
            used.add(var["unit"])
    if used:
        _units(root, _q("ssv", "Units"), units, sorted(used))
    validate(root, "ssv", f"{where}: {name}.ssv")
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _texts(params: Mapping[str, Any], variables: Mapping[str, Any], where: str) -> dict[str, str]:
    """Each parameter's value as the ssv writes it (the FMU's own types)."""
    return {n: _typed_value(where, n, variables[n]["type"], v) for n, v in params.items()}


def _units(
    parent: etree._Element, tag: str, units: Mapping[str, dict[str, str]], names: list[str]
) -> None:
    node = etree.SubElement(parent, tag)
    for u in names:
        unit = etree.SubElement(node, _q("ssc", "Unit"), name=u)
        etree.SubElement(unit, _q("ssc", "BaseUnit"), units.get(u, {}))


def _connector(parent: etree._Element, name: str, kind: str, var: Mapping[str, Any]) -> None:
    c = etree.SubElement(parent, _q("ssd", "Connector"), name=name, kind=kind)
    typed = etree.SubElement(c, _q("ssc", var["type"]))
    if var["type"] == "Real" and var["unit"]:
        typed.set("unit", var["unit"])


def _plant_with_table(plant_fmu: Path, table: Path, member: str) -> bytes:
    """HER.fmu's bytes with ``table`` added as ``resources/<member>``."""
    out = io.BytesIO()
    with zipfile.ZipFile(plant_fmu) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if info.filename != f"resources/{member}":
                dst.writestr(info, src.read(info))
        dst.writestr(fixed_info(f"resources/{member}"), table.read_bytes())
    return out.getvalue()


def export_ssp(
    scenario: Scenario,
    out: str | Path,
    controller: str | None = None,
    plant_fmu: Path | None = None,
    controller_fmu: Path | None = None,
) -> Path:
    """Write ``scenario`` with its controller as an SSP 1.0 archive.

    Parameters
    ----------
    scenario : Scenario
        Plant parameters, terrain, controller model (``control``), Vd, t_end, h, master options.
    out : path
        The ``.ssp`` file to write (atomically).
    controller : {"drtc", "tvc", "drtc-native", "tvc-native"}, optional
        Default: the scenario's. The native ones are HERControl.fmu with its ``law`` parameter.
    plant_fmu, controller_fmu : Path, optional
        Default: ``build/fmu/HER.fmu`` and ``build/fmu/DRTC.fmu`` / ``TVC.fmu`` / ``HERControl.fmu``
        (built when stale).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    SspError
        A parameter the FMUs do not have or of the wrong type, an unwritable output.
    """
    from ..controller_fmu import controller_fmu_path
    from ..fmu import fmu_path
    from ..native.controller import NATIVE_CONTROLLERS, control_fmu_path

    law = controller or scenario.controller
    plant_fmu = Path(plant_fmu or fmu_path())
    native = NATIVE_CONTROLLERS.get(law)
    if controller_fmu is None:
        controller_fmu = control_fmu_path() if native else controller_fmu_path(law)
    controller_fmu = Path(controller_fmu)
    out = Path(out)
    where = str(out)
    pvars, punits = plant_variables(plant_fmu)
    cvars, cunits = plant_variables(controller_fmu)
    units = {**cunits, **punits}
    with zipfile.ZipFile(controller_fmu) as z:
        ident = (
            etree.fromstring(z.read("modelDescription.xml"))
            .find("CoSimulation")
            .get("modelIdentifier")
        )

    plant_params = dict(scenario.fmu_parameters())
    plant_bytes: bytes | Path = plant_fmu
    if scenario.terrain.kind == "table":
        file = Path(scenario.terrain.file)
        with zipfile.ZipFile(plant_fmu) as z:
            own = f"resources/{file}" in z.namelist() and not file.is_absolute()
        if not own:
            if not file.is_file():
                raise SspError(f"{where}: terrain table {str(file)!r} not found")
            member = f"terrain/{file.name}"
            plant_bytes = _plant_with_table(plant_fmu, file, member)
            plant_params["terrain.file"] = member
    ctrl_params: dict[str, Any] = dict(scenario.control)
    ctrl_params["Vd"] = float(scenario.Vd)
    if native:
        ctrl_params["law"] = native

    root = etree.Element(
        _q("ssd", "SystemStructureDescription"),
        nsmap={"ssd": NS["ssd"], "ssc": NS["ssc"], "osp": NS["osp"], "her": NS["her"]},
        version="1.0",
        name=scenario.id,
        generationTool="her-cosim",
    )
    system = etree.SubElement(
        root, _q("ssd", "System"), name="her", description=scenario.description
    )
    elements = etree.SubElement(system, _q("ssd", "Elements"))
    for name, source, variables in (
        (PLANT, "resources/HER.fmu", pvars),
        (CONTROLLER, f"resources/{ident}.fmu", cvars),
    ):
        comp = etree.SubElement(
            elements, _q("ssd", "Component"), name=name, type=_FMU_TYPE, source=source
        )
        conns = etree.SubElement(comp, _q("ssd", "Connectors"))
        for vname, var in variables.items():
            if var["causality"] == "input" and vname != "Vd":
                _connector(conns, vname, "input", var)
        for vname, var in variables.items():
            if var["causality"] == "output":
                _connector(conns, vname, "output", var)
        bindings = etree.SubElement(comp, _q("ssd", "ParameterBindings"))
        etree.SubElement(bindings, _q("ssd", "ParameterBinding"), source=f"resources/{name}.ssv")
    connections = etree.SubElement(system, _q("ssd", "Connections"))
    for vname, var in cvars.items():
        if var["causality"] == "input" and vname != "Vd":
            if pvars.get(vname, {}).get("causality") != "output":
                raise SspError(
                    f"{where}: the controller reads {vname!r}, which {plant_fmu} does not output"
                )
            etree.SubElement(
                connections,
                _q("ssd", "Connection"),
                startElement=PLANT,
                startConnector=vname,
                endElement=CONTROLLER,
                endConnector=vname,
            )
    for t in ("T1", "T2"):
        etree.SubElement(
            connections,
            _q("ssd", "Connection"),
            startElement=CONTROLLER,
            startConnector=t,
            endElement=PLANT,
            endConnector=t,
        )
    used = sorted(
        {
            v["unit"]
            for v in (*pvars.values(), *cvars.values())
            if v["unit"] and v["causality"] in ("input", "output")
        }
    )
    _units(root, _q("ssd", "Units"), units, used)
    experiment = etree.SubElement(
        root, _q("ssd", "DefaultExperiment"), startTime="0.0", stopTime=_number(scenario.t_end)
    )
    ann = etree.SubElement(
        etree.SubElement(experiment, _q("ssd", "Annotations")),
        _q("ssc", "Annotation"),
        type="com.opensimulationplatform",
    )
    algorithm = etree.SubElement(ann, _q("osp", "Algorithm"))
    etree.SubElement(algorithm, _q("osp", "FixedStepAlgorithm"), baseStepSize=_number(scenario.h))
    master = etree.SubElement(
        etree.SubElement(root, _q("ssd", "Annotations")),
        _q("ssc", "Annotation"),
        type=master_annotation_type,
    )
    options = dict(scenario.master_options)
    attrs = {
        "coupling": str(options.get("coupling", "gauss-seidel")),
        "delay": str(int(options.get("delay", 0))),
    }
    if options.get("controller_period") is not None:
        attrs["controllerPeriod"] = _number(options["controller_period"])
    etree.SubElement(master, _q("her", "Master"), attrs)
    validate(root, "ssd", f"{where}: {SSD}")
    plant_ssv = _parameter_set(PLANT, plant_params, pvars, units, where)
    ctrl_ssv = _parameter_set(CONTROLLER, ctrl_params, cvars, units, where)
    # the bound values are also the FMU copies' start values (ssp/starts.py): importers that ignore
    # ParameterBindings run the same scenario (not for HERControl.fmu: NO_STARTS)
    plant_bytes = plant_with_starts(plant_bytes, _texts(plant_params, pvars, where), where)
    controller_bytes: bytes | Path = controller_fmu
    if not native:
        controller_bytes = controller_with_starts(controller_fmu,
                                                  _texts(ctrl_params, cvars, where), where)
    members: dict[str, bytes | Path] = {
        SSD: etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True),
        "resources/plant.ssv": plant_ssv,
        "resources/controller.ssv": ctrl_ssv,
        "resources/HER.fmu": plant_bytes,
        f"resources/{ident}.fmu": controller_bytes,
    }
    return write_archive(out, members)
