"""Load an SSP 1.0 archive of the closed loop and check it against its FMUs (no simulation here).

Each problem is one line naming the file, the element and the problem: a component whose FMU is not
in the archive, a connector the FMU does not have or with another causality, type or unit, a
connection to an unknown connector or between different types or units, a parameter the FMU does
not have or of the wrong type, an SSP without a step size.
"""

from __future__ import annotations

import tempfile
import zipfile
from pathlib import Path
from typing import Any

from lxml import etree

from ..controller_fmu.interface import plant_variables
from ..errors import FMUError
from .archive import extract
from .errors import SspError
from .model import CONTROLLER, PLANT, Component, Connector, SspSystem
from .schema import NS, parse
from .write import SSD, master_annotation_type

__all__ = ["load_ssp", "read_ssv"]

_KINDS = {
    "input": ("input",),
    "output": ("output",),
    "parameter": ("parameter",),
    "calculatedParameter": ("calculatedParameter",),
    "inout": ("input", "output"),
}
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")


def _typed(el: etree._Element) -> etree._Element | None:
    for child in el:
        if etree.QName(child).localname in _TYPES:
            return child
    return None


def _value(where: str, name: str, fmi_type: str, text: str | None) -> Any:
    try:
        if fmi_type == "Real":
            return float(text)
        if fmi_type == "Integer":
            return int(text)
        if fmi_type == "Boolean":
            if text in ("true", "1"):
                return True
            if text in ("false", "0"):
                return False
            raise ValueError(text)
        return "" if text is None else str(text)
    except (TypeError, ValueError):
        raise SspError(f"{where}: parameter {name!r}: {text!r} is not a {fmi_type}") from None


def read_ssv(root: etree._Element, where: str) -> dict[str, tuple[str, Any, str]]:
    """The parameters of a ParameterSet element: ``{name: (type, value, unit)}``.

    Parameters
    ----------
    root : lxml.etree._Element
        A parsed ``.ssv`` document (or a ParameterSet element).
    where : str
        The file named in messages.

    Returns
    -------
    dict
        ``{name: (type, value, unit)}``.
    """
    out = {}
    for p in root.iterfind("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        typed = _typed(p)
        kind = etree.QName(typed).localname
        out[name] = (kind, _value(where, name, kind, typed.get("value")), typed.get("unit", ""))
    return out


def _inside(base: Path, rel: str, where: str) -> Path:
    target = (base / rel).resolve()
    if base not in target.parents:
        raise SspError(f"{where}: {rel!r} points outside the archive")
    return target


def _component(el: etree._Element, base: Path, ssp: Path) -> Component:
    name = el.get("name")
    source = el.get("source", "")
    where = f"{ssp}: {SSD}: Component {name!r}"
    fmu = _inside(base, source, where)
    if not fmu.is_file():
        raise SspError(f"{where}: source {source!r} is not in the archive")
    try:
        variables, _ = plant_variables(fmu)
        with zipfile.ZipFile(fmu) as z:
            md = etree.fromstring(z.read("modelDescription.xml"))
    except (FMUError, OSError, KeyError, etree.XMLSyntaxError, zipfile.BadZipFile) as exc:
        raise SspError(f"{where}: {source!r} is not a readable FMU: {exc}") from None
    cs = md.find("CoSimulation")
    if cs is None:
        raise SspError(f"{where}: {source!r} has no FMI 2.0 co-simulation interface")
    comp = Component(
        name=name, source=source, fmu=fmu, model_identifier=cs.get("modelIdentifier", "")
    )
    for c in el.iterfind("ssd:Connectors/ssd:Connector", NS):
        cname, kind = c.get("name"), c.get("kind")
        typed = _typed(c)
        ctype = etree.QName(typed).localname if typed is not None else ""
        unit = typed.get("unit", "") if typed is not None else ""
        var = variables.get(cname)
        cwhere = f"{where}: Connector {cname!r}"
        if var is None:
            raise SspError(f"{cwhere}: {source} has no variable {cname!r}")
        if var["causality"] not in _KINDS.get(kind, (kind,)):
            raise SspError(
                f"{cwhere}: kind {kind!r} but the FMU's causality is {var['causality']!r}"
            )
        if ctype and ctype != var["type"]:
            raise SspError(f"{cwhere}: type mismatch: {ctype} in the SSD, {var['type']} in the FMU")
        if unit and var["unit"] and unit != var["unit"]:
            raise SspError(
                f"{cwhere}: unit mismatch: {unit!r} in the SSD, {var['unit']!r} in the FMU"
            )
        comp.connectors[cname] = Connector(cname, kind, ctype or var["type"], unit or var["unit"])
    for b in el.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        bsource = b.get("source")
        if bsource is not None:
            bwhere = f"{ssp}: {bsource}"
            path = _inside(base, bsource, f"{where}: ParameterBinding")
            if not path.is_file():
                raise SspError(f"{where}: ParameterBinding: {bsource!r} is not in the archive")
            sets = [parse(path.read_bytes(), "ssv", bwhere)]
        else:
            bwhere = f"{ssp}: {SSD}: Component {name!r}: ParameterValues"
            sets = list(b.iterfind("ssd:ParameterValues/ssv:ParameterSet", NS))
        prefix = b.get("prefix", "")
        for ps in sets:
            for pname, (ptype, value, unit) in read_ssv(ps, bwhere).items():
                if prefix:
                    if not pname.startswith(prefix):
                        continue
                    pname = pname[len(prefix) :]
                var = variables.get(pname)
                pwhere = f"{bwhere}: parameter {pname!r}"
                if var is None:
                    raise SspError(f"{pwhere}: {source} has no such variable")
                if ptype != var["type"]:
                    raise SspError(
                        f"{pwhere}: wrong type: {ptype} in the parameter set, "
                        f"{var['type']} in the FMU"
                    )
                if unit and var["unit"] and unit != var["unit"]:
                    raise SspError(
                        f"{pwhere}: unit mismatch: {unit!r}, the FMU's is {var['unit']!r}"
                    )
                comp.parameters[pname] = value
    return comp


def _step_size(root: etree._Element, where: str) -> float:
    node = root.find(
        "ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation[@type='com.opensimulationplatform']"
        "/osp:Algorithm/osp:FixedStepAlgorithm",
        NS,
    )
    if node is None or node.get("baseStepSize") is None:
        raise SspError(
            f"{where}: DefaultExperiment: no step size (an OSP FixedStepAlgorithm annotation "
            f"with baseStepSize is needed)"
        )
    try:
        h = float(node.get("baseStepSize"))
    except ValueError:
        h = float("nan")
    if not h > 0 or h == float("inf"):
        raise SspError(
            f"{where}: DefaultExperiment: baseStepSize {node.get('baseStepSize')!r} is not a "
            f"positive number"
        )
    return h


def _master(root: etree._Element) -> dict[str, Any]:
    node = root.find(
        f"ssd:Annotations/ssc:Annotation[@type='{master_annotation_type}']/her:Master", NS
    )
    if node is None:
        return {}
    out: dict[str, Any] = {
        "coupling": node.get("coupling", "gauss-seidel"),
        "delay": int(node.get("delay", "0")),
    }
    if node.get("controllerPeriod") is not None:
        out["controller_period"] = float(node.get("controllerPeriod"))
    return out


def load_ssp(path: str | Path, directory: str | Path | None = None) -> SspSystem:
    """Extract (safely) and read an SSP of the closed loop, checking it against its FMUs.

    Parameters
    ----------
    path : path
        The ``.ssp`` archive.
    directory : path, optional
        Where to extract it; default: a new temporary folder that :meth:`SspSystem.close` removes.

    Returns
    -------
    SspSystem
        Components ``plant`` and ``controller`` with their connectors and parameters, connections,
        times and step; :meth:`SspSystem.scenario` gives the scenario back.

    Raises
    ------
    SspError
        One line naming the file, the element and the problem.
    """
    path = Path(path)
    owns = directory is None
    base = Path(tempfile.mkdtemp(prefix="her-ssp-")) if owns else Path(directory)
    base.mkdir(parents=True, exist_ok=True)
    system = None
    try:
        base = extract(path, base)
        ssd_file = base / SSD
        where = f"{path}: {SSD}"
        if not ssd_file.is_file():
            raise SspError(f"{path}: no {SSD} in the archive")
        root = parse(ssd_file.read_bytes(), "ssd", where)
        sys_el = root.find("ssd:System", NS)
        if sys_el.find("ssd:ParameterBindings", NS) is not None:
            raise SspError(
                f"{where}: System {sys_el.get('name')!r}: ParameterBindings on the system are not "
                f"supported (bind them on the components)"
            )
        components = {}
        for el in sys_el.iterfind("ssd:Elements/*", NS):
            if etree.QName(el).localname != "Component":
                raise SspError(
                    f"{where}: {etree.QName(el).localname} {el.get('name')!r}: only FMU components "
                    f"are supported"
                )
            comp = _component(el, base, path)
            components[comp.name] = comp
        for needed in (PLANT, CONTROLLER):
            if needed not in components:
                raise SspError(
                    f"{where}: no component {needed!r} (the closed loop needs plant and controller)"
                )
        connections = []
        for c in sys_el.iterfind("ssd:Connections/ssd:Connection", NS):
            ends = []
            for side in ("start", "end"):
                el_name, conn = c.get(f"{side}Element"), c.get(f"{side}Connector")
                cwhere = (
                    f"{where}: Connection {c.get('startElement')}.{c.get('startConnector')} -> "
                    f"{c.get('endElement')}.{c.get('endConnector')}"
                )
                if el_name not in components:
                    raise SspError(f"{cwhere}: unknown element {el_name!r}")
                connector = components[el_name].connectors.get(conn)
                if connector is None:
                    raise SspError(f"{cwhere}: unknown connector {conn!r} of {el_name!r}")
                ends.append(connector)
            a, b = ends
            if a.kind not in ("output", "inout"):
                raise SspError(
                    f"{cwhere}: start connector {a.name!r} is an {a.kind}, not an output"
                )
            if b.kind not in ("input", "inout"):
                raise SspError(f"{cwhere}: end connector {b.name!r} is an {b.kind}, not an input")
            if a.type != b.type:
                raise SspError(f"{cwhere}: type mismatch: {a.type} -> {b.type}")
            if a.unit != b.unit:
                raise SspError(f"{cwhere}: unit mismatch: {a.unit!r} -> {b.unit!r}")
            connections.append(
                (
                    c.get("startElement"),
                    c.get("startConnector"),
                    c.get("endElement"),
                    c.get("endConnector"),
                )
            )
        experiment = root.find("ssd:DefaultExperiment", NS)
        if experiment is None:
            raise SspError(f"{where}: no DefaultExperiment (start, stop time and step size)")
        h = _step_size(root, where)
        start = float(experiment.get("startTime", "0"))
        if start != 0.0:
            raise SspError(f"{where}: DefaultExperiment: startTime must be 0, not {start!r}")
        if experiment.get("stopTime") is None:
            raise SspError(f"{where}: DefaultExperiment: no stopTime")
        stop = float(experiment.get("stopTime"))
        system = SspSystem(
            path=path,
            directory=base,
            name=root.get("name"),
            description=sys_el.get("description", ""),
            start=start,
            stop=stop,
            step=h,
            components=components,
            connections=connections,
            master=_master(root),
            owns_directory=owns,
        )
        return system
    finally:
        if system is None and owns:
            import shutil

            shutil.rmtree(base, ignore_errors=True)
