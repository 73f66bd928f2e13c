"""What an engine adapter needs from an SSP: the two components, their FMUs and typed parameters, the
connections, the stop time and the step size.

The SSP is read (and refused with one line when it is not a system we can run) by :mod:`her_cosim.ssp`;
this module turns that into the flat view the adapters share, and lays out the recorded columns the
way ``her-cosim run --out`` does: ``time``, the plant's Real outputs then its Boolean outputs (FMU
order), ``T1``, ``T2``, then the controller's ``ctrl.*`` outputs (FMU order).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import fmpy

from ..errors import HerError
from ..master import CTRL_PREFIX, INPUT_COLUMNS

__all__ = ["EngineError", "Component", "System", "PLANT", "CONTROLLER"]

#: Component names of the SSP contract (interfaces.md).
PLANT, CONTROLLER = "plant", "controller"


class EngineError(HerError):
    """An engine could not run a system: refused input, a failing engine call, or a crashed engine."""


@dataclass
class Component:
    """One SSP component: its FMU (extracted next to the SSD) and the parameters the SSP binds.

    Attributes
    ----------
    name : str
        SSP component name (``plant`` or ``controller``).
    fmu : Path
        The component's FMU file.
    parameters : dict
        Values by variable name, typed as the FMU declares them (float, int, bool, str); the
        controller's ``Vd`` input (m/s) is among them.
    """

    name: str
    fmu: Path
    parameters: dict[str, Any] = field(default_factory=dict)
    _md: Any = field(default=None, repr=False)

    @property
    def model_description(self) -> Any:
        """The FMU's model description (fmpy), read once."""
        if self._md is None:
            self._md = fmpy.read_model_description(str(self.fmu), validate=False)
        return self._md

    def variables(self, causality: str, type_: str | None = None) -> list[Any]:
        """The FMU's variables of one causality (and type: ``Real``, ``Boolean``...), in FMU order."""
        return [v for v in self.model_description.modelVariables
                if v.causality == causality and (type_ is None or v.type == type_)]


@dataclass
class System:
    """A closed loop read from an SSP: plant, controller, connections, experiment.

    Attributes
    ----------
    ssp : Path
        The ``.ssp`` archive.
    components : dict[str, Component]
        By SSP name: ``plant`` and ``controller``.
    connections : list of (str, str, str, str)
        ``(start element, start connector, end element, end connector)``.
    stop : float
        DefaultExperiment stop time (s); the start time is 0.
    step : float
        Communication step (s): the OSP ``FixedStepAlgorithm`` ``baseStepSize``.
    law : str
        ``drtc`` or ``tvc`` (from the controller FMU's model identifier).
    """

    ssp: Path
    components: dict[str, Component]
    connections: list[tuple[str, str, str, str]]
    stop: float
    step: float
    law: str

    @property
    def plant(self) -> Component:
        return self.components[PLANT]

    @property
    def controller(self) -> Component:
        return self.components[CONTROLLER]

    @property
    def Vd(self) -> float:
        """Desired speed (m/s): the controller's ``Vd`` as the SSP sets it, else the FMU's start value."""
        if "Vd" in self.controller.parameters:
            return float(self.controller.parameters["Vd"])
        (v,) = [v for v in self.controller.variables("input") if v.name == "Vd"]
        return float(v.start)

    def n_steps(self, t_end: float | None = None) -> int:
        """Communication steps to ``t_end`` (default: the SSP's stop time), as our master counts them."""
        t = self.stop if t_end is None else t_end
        if not (t > 0 and math.isfinite(t)):
            raise EngineError(f"t_end must be positive and finite, not {t!r}")
        return int(math.floor(t / self.step + 1e-9))

    def columns(self) -> list[str]:
        """Recorded columns, as ``her-cosim run --out`` writes them."""
        p, c = self.plant, self.controller
        outs = [v.name for v in p.variables("output", "Real")] + [v.name for v in p.variables("output", "Boolean")]
        diags = [v.name for v in c.variables("output") if v.name.startswith(CTRL_PREFIX)]
        return ["time", *outs, *INPUT_COLUMNS, *diags]

    def feeds(self, element: str) -> list[tuple[str, str, str]]:
        """Connections into ``element``: ``(its connector, source element, source connector)``."""
        return [(ec, se, sc) for se, sc, ee, ec in self.connections if ee == element]


_NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
       "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
       "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
       "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
_CASTS = {"Real": float, "Integer": int, "Boolean": lambda s: s.strip().lower() in ("true", "1"), "String": str}


def _parameter_set(node: Any, where: str) -> dict[str, Any]:
    """``ssv:ParameterSet`` -> {name: value} typed by its ``ssv:Real|Integer|Boolean|String`` child."""
    out: dict[str, Any] = {}
    for p in node.iterfind("ssv:Parameters/ssv:Parameter", _NS):
        for typ, cast in _CASTS.items():
            v = p.find(f"ssv:{typ}", _NS)
            if v is not None:
                try:
                    out[p.get("name")] = cast(v.get("value"))
                except (TypeError, ValueError):
                    raise EngineError(f"{where}: parameter {p.get('name')!r}: {v.get('value')!r} is not a "
                                      f"{typ}") from None
                break
    return out


def _extract(ssp: Path, workdir: Path) -> Path:
    """Unzip ``ssp`` into ``workdir``; members must stay inside it."""
    import zipfile

    try:
        with zipfile.ZipFile(ssp) as z:
            for m in z.infolist():
                target = (workdir / m.filename).resolve()
                if not target.is_relative_to(workdir.resolve()):
                    raise EngineError(f"{ssp}: member {m.filename!r} leaves the extraction folder")
            z.extractall(workdir)
    except (OSError, zipfile.BadZipFile) as exc:
        raise EngineError(f"{ssp}: not a readable SSP archive: {exc}") from None
    return workdir


def load_system(ssp: str | Path, workdir: str | Path) -> System:
    """Extract ``ssp`` into ``workdir`` and read the closed loop from its ``SystemStructure.ssd``.

    Raises
    ------
    EngineError
        Not a readable SSP, no ``plant``/``controller`` component, no step size.
    """
    from lxml import etree

    ssp = Path(ssp)
    root_dir = _extract(ssp, Path(workdir))
    ssd_file = root_dir / "SystemStructure.ssd"
    try:
        root = etree.parse(str(ssd_file)).getroot()
    except (OSError, etree.XMLSyntaxError) as exc:
        raise EngineError(f"{ssp}: cannot read SystemStructure.ssd: {exc}") from None
    components: dict[str, Component] = {}
    for c in root.iterfind("ssd:System/ssd:Elements/ssd:Component", _NS):
        name, source = c.get("name"), c.get("source") or ""
        params: dict[str, Any] = {}
        for b in c.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", _NS):
            src = b.get("source")
            if src:
                params.update(_parameter_set(etree.parse(str(root_dir / src)).getroot(), f"{ssp}: {src}"))
            for s in b.iterfind("ssd:ParameterValues/ssv:ParameterSet", _NS):
                params.update(_parameter_set(s, f"{ssp}: component {name!r}"))
        components[name] = Component(name, root_dir / source, params)
    missing = [n for n in (PLANT, CONTROLLER) if n not in components]
    if missing:
        raise EngineError(f"{ssp}: no component named {', '.join(map(repr, missing))} (the SSP contract's "
                          f"'plant' and 'controller')")
    connections = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
                   for c in root.iterfind("ssd:System/ssd:Connections/ssd:Connection", _NS)]
    exp = root.find("ssd:DefaultExperiment", _NS)
    fixed = None if exp is None else exp.find(".//osp:FixedStepAlgorithm", _NS)
    if fixed is None or fixed.get("baseStepSize") is None:
        raise EngineError(f"{ssp}: SystemStructure.ssd has no step size (DefaultExperiment: OSP "
                          f"FixedStepAlgorithm baseStepSize)")
    start, stop = float(exp.get("startTime", 0.0)), float(exp.get("stopTime", "nan"))
    if start != 0.0:
        raise EngineError(f"{ssp}: DefaultExperiment startTime must be 0, not {start!r}")
    ident = components[CONTROLLER].model_description.coSimulation.modelIdentifier
    return System(ssp=ssp, components=components, connections=connections, stop=stop,
                  step=float(fixed.get("baseStepSize")), law=ident.lower())
