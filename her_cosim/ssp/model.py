"""What an SSP of the closed loop holds, as data: components, connectors, connections and
parameters."""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..scenarios import Scenario, Terrain

__all__ = [
    "Connector",
    "Component",
    "SspSystem",
    "PLANT",
    "CONTROLLER",
    "NATIVE_FMU",
    "TERRAIN_KINDS",
]

#: Component names of the contract.
PLANT, CONTROLLER = "plant", "controller"
#: Model identifier of the native controller FMU (both laws, parameter ``law``).
NATIVE_FMU = "HERControl"
#: FMU ``terrain.kind`` codes.
TERRAIN_KINDS = {1: "slope", 2: "sine", 3: "table"}
_TERRAIN_FIELDS = ("slope", "amplitude", "wavelength", "phase", "file", "x_min", "x_max")


@dataclass(frozen=True)
class Connector:
    """A component's connector: ``kind`` (input, output, parameter ...), FMI ``type``, ``unit``."""

    name: str
    kind: str
    type: str
    unit: str = ""


@dataclass
class Component:
    """An FMU component: its name, ``source`` in the archive, the extracted FMU, connectors and the
    parameter values its ParameterBindings give (typed: float, int, bool, str)."""

    name: str
    source: str
    fmu: Path
    connectors: dict[str, Connector] = field(default_factory=dict)
    parameters: dict[str, Any] = field(default_factory=dict)
    model_identifier: str = ""


@dataclass
class SspSystem:
    """A loaded SSP (:func:`her_cosim.ssp.load_ssp`): the extracted archive and its contents.

    Attributes
    ----------
    path : Path
        The ``.ssp`` file.
    directory : Path
        Where it was extracted (removed by :meth:`close` when the loader created it).
    name, description : str
        The system structure's name (the scenario id) and the system's description.
    start, stop, step : float
        DefaultExperiment start and stop time and the fixed step (s).
    components : dict of str to Component
    connections : list of (start element, start connector, end element, end connector)
    master : dict
        The her-cosim master options of the annotation (coupling, controller_period, delay).
    """

    path: Path
    directory: Path
    name: str
    description: str
    start: float
    stop: float
    step: float
    components: dict[str, Component]
    connections: list[tuple[str, str, str, str]]
    master: dict[str, Any] = field(default_factory=dict)
    owns_directory: bool = False

    @property
    def law(self) -> str:
        """The controller: ``"drtc"`` / ``"tvc"`` (DRTC.fmu / TVC.fmu), ``"drtc-native"`` /
        ``"tvc-native"`` (HERControl.fmu and its ``law`` parameter).
        """
        comp = self.components[CONTROLLER]
        if comp.model_identifier == NATIVE_FMU:
            return f"{comp.parameters.get('law', 'drtc')}-native"
        return comp.model_identifier.lower()

    def scenario(self) -> Scenario:
        """The scenario the SSP describes (plant parameters, terrain, controller model, Vd, times).

        A table terrain comes back as its path inside the archive's HER.fmu resources.

        Returns
        -------
        Scenario
            The scenario (``controller`` is the SSP's law).
        """
        plant = dict(self.components[PLANT].parameters)
        control = dict(self.components[CONTROLLER].parameters)
        control.pop("law", None)  # HERControl.fmu: in self.law
        terrain_kw: dict[str, Any] = {}
        kind = plant.pop("terrain.kind", 1)
        terrain_kw["kind"] = TERRAIN_KINDS.get(kind, str(kind))
        for name in _TERRAIN_FIELDS:
            if f"terrain.{name}" in plant:
                terrain_kw[name] = plant.pop(f"terrain.{name}")
        x0 = plant.pop("x0", 0.0)
        vd = control.pop("Vd", 1.0)
        return Scenario(
            id=self.name,
            description=self.description,
            terrain=Terrain(**terrain_kw),
            x0=x0,
            Vd=vd,
            t_end=self.stop - self.start,
            h=self.step,
            controller=self.law,
            plant=plant,
            control=control,
            **self.master,
        )

    def close(self) -> None:
        """Remove the extraction folder if :func:`load_ssp` created it."""
        if self.owns_directory:
            shutil.rmtree(self.directory, ignore_errors=True)
            self.owns_directory = False

    def __enter__(self) -> SspSystem:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
