"""FMPy's SSP master, ``fmpy.ssp.simulation.simulate_ssp``: a Jacobi loop (each component: set its
inputs from the connectors, ``doStep``, read its outputs; then every connection is applied).

Quirks handled here:

* It needs a zipped ``.ssp`` and records only the connectors the SSD declares: the adapter runs a
  copy of the SSP whose SSD also declares every output of both FMUs.
* It applies no ParameterBinding (inline or ``.ssv``), and its own ``parameter_set`` argument turns
  a Boolean ``"false"`` into True and refuses Strings (``terrain.file``): components are
  instantiated here (fmpy's own steps: extract, ``instantiate``, ``setupExperiment``,
  initialisation), with the SSP's parameters set by type before initialisation.
* It starts every connector at 0, so the first step would run the plant with zero torque and the
  controller on zero measurements: after instantiation the connectors get the components' initial
  values, propagated through the connections (as libcosim's initialisation does).
* ``fmpy.ssp.ssd.get_connections`` wires an input connector that no connection feeds (the
  controller's ``Vd``) to the source of the connection found before it (a stale loop variable), and
  fmpy then sets it every step: the copy's SSD declares no unfed input connector, so ``Vd`` keeps
  the value the SSP sets.
* Its time accumulates ``time += step_size`` and it steps ``while time < stop_time``: the stop time
  passed is ``(n - 1/2) h`` so that it makes exactly ``n`` steps; its row ``j`` holds the values
  after step ``j``, i.e. our row ``j + 1``. Row 0 is taken after the propagation above.
"""

from __future__ import annotations

import tempfile
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .base import Recording, end_reason_of
from .system import CONTROLLER, PLANT, EngineError, System

__all__ = ["simulate"]

_SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
_SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"


def _with_all_outputs(system: System, dest: Path) -> Path:
    """A copy of the SSP whose SSD declares a connector for every output of every component and no
    input connector that no connection feeds."""
    from lxml import etree

    with zipfile.ZipFile(system.ssp) as src:
        root = etree.fromstring(src.read("SystemStructure.ssd"))
        for comp in root.iterfind(f"{{{_SSD}}}System/{{{_SSD}}}Elements/{{{_SSD}}}Component"):
            c = system.components.get(comp.get("name"))
            if c is None:
                continue
            connectors = comp.find(f"{{{_SSD}}}Connectors")
            if connectors is None:
                connectors = etree.Element(f"{{{_SSD}}}Connectors")
                comp.insert(0, connectors)
            fed = {ec for _, _, ee, ec in system.connections if ee == c.name}
            for k in list(connectors):
                if k.get("kind") in ("input", "parameter") and k.get("name") not in fed:
                    connectors.remove(k)
            have = {k.get("name") for k in connectors}
            for v in c.variables("output"):
                if v.name not in have:
                    k = etree.SubElement(
                        connectors, f"{{{_SSD}}}Connector", name=v.name, kind="output"
                    )
                    etree.SubElement(k, f"{{{_SSC}}}{v.type}")
        with zipfile.ZipFile(dest, "w") as out:
            for item in src.infolist():
                data = (
                    etree.tostring(root, xml_declaration=True, encoding="UTF-8")
                    if item.filename == "SystemStructure.ssd"
                    else src.read(item)
                )
                out.writestr(item, data)
    return dest


def simulate(system: System, coupling: str, n_steps: int) -> Any:
    """Run ``system`` in fmpy's ``simulate_ssp``: a RunResult.

    The adapter interface: :meth:`~her_cosim.engines.base.Engine.adapter`.

    Raises
    ------
    EngineError
        fmpy failed on the SSP.
    """
    import fmpy
    import fmpy.ssp.simulation as sim
    from fmpy.fmi2 import FMU2Slave
    from fmpy.ssp.ssd import get_connections

    h = system.step
    rec = Recording(system, n_steps)
    cols = {
        PLANT: {v.name: rec.col[v.name] for v in system.plant.variables("output")},
        CONTROLLER: {v.name: rec.col[v.name] for v in system.controller.variables("output")},
    }
    instantiated: list[Any] = []

    def instantiate(
        component: Any,
        ssp_unzipdir: str,
        start_time: float,
        stop_time: float | None = None,
        parameter_set: Any = None,
    ) -> None:
        fmu_file = str(Path(ssp_unzipdir) / component.source)
        component.unzipdir = fmpy.extract(fmu_file)
        md = fmpy.read_model_description(fmu_file, validate=False)
        component.variables = {v.name: v for v in md.modelVariables}
        component.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=component.unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=component.name,
        )
        component.fmu.instantiate()
        component.fmu.setupExperiment(startTime=start_time)
        for name, value in system.components[component.name].parameters.items():
            v = component.variables[name]
            setter = {
                "Real": component.fmu.setReal,
                "Integer": component.fmu.setInteger,
                "Boolean": component.fmu.setBoolean,
                "String": component.fmu.setString,
            }[v.type]
            setter([v.valueReference], [value])
        component.fmu.enterInitializationMode()
        component.fmu.exitInitializationMode()
        instantiated.append(component)
        if len(instantiated) == len(system.components):
            _propagate(instantiated, get_connections(component.parent), sim)
            for c in instantiated:
                for k in c.connectors:
                    if k.kind == "output" and k.name in cols[c.name]:
                        rec.data[0, cols[c.name][k.name]] = float(k.value)
            nonlocal wall0
            wall0 = time.perf_counter()  # the loop starts now

    wall0 = time.perf_counter()
    original = sim.instantiate_fmu
    sim.instantiate_fmu = instantiate
    try:
        with tempfile.TemporaryDirectory(prefix="her-fmpy-") as tmp:
            ssp = _with_all_outputs(system, Path(tmp) / system.ssp.name)
            out = sim.simulate_ssp(str(ssp), stop_time=(n_steps - 0.5) * h, step_size=h)
    except Exception as exc:  # noqa: BLE001 - fmpy raises FMICallException and plain Exceptions
        raise EngineError(f"fmpy simulate_ssp failed on {system.ssp}: {exc}") from None
    finally:
        sim.instantiate_fmu = original
    wall = time.perf_counter() - wall0
    if len(out) != n_steps:
        raise EngineError(f"fmpy simulate_ssp made {len(out)} steps, expected {n_steps}")
    for comp, by_name in cols.items():
        for name, i in by_name.items():
            rec.data[1:, i] = np.asarray(out[f"{comp}.{name}"], dtype=float)
    rec.rows = n_steps + 1
    reason = end_reason_of(rec) or "t_end"
    return rec.result(reason, n_steps, wall, {"engine": "fmpy", "coupling": coupling})


def _propagate(components: list[Any], connections: list[tuple[Any, Any]], sim: Any) -> None:
    """Initial values on the connectors: read the outputs, apply the connections, set the inputs,
    until nothing changes (the plant's outputs reach the controller, whose outputs reach the plant);
    the outputs are then read once more, with the inputs they will step from."""

    def read() -> list[Any]:
        for c in components:
            for k in c.connectors:
                if k.kind == "output":
                    k.value = sim.get_value(c, k.name)
        return [k.value for c in components for k in c.connectors]

    before = None
    for _ in range(10):
        now = read()
        if now == before:
            return
        before = now
        for start, end in connections:
            end.value = start.value
        for c in components:
            for k in c.connectors:
                if k.kind == "input":
                    sim.set_value(c, k.name, k.value)
    raise EngineError(
        "fmpy: the initial values did not settle through the connections in 10 passes"
    )
