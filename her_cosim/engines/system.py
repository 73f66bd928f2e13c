"""What an engine adapter needs from an SSP: the two components, their FMUs and typed parameters,
the connections, the stop time and the step size.

The SSP is read (and refused with one line when it is not a system we can run) by
:mod:`her_cosim.ssp`; this module turns that into the view the adapters share, and lays out the
recorded columns the way ``her-cosim run --out`` does: ``time``, the plant's Real outputs then its
Boolean outputs (FMU order), ``T1``, ``T2``, then the controller's ``ctrl.*`` outputs (FMU order).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import fmpy

from ..errors import HerError
from ..master import CTRL_PREFIX, INPUT_COLUMNS
from ..timegrid import check_steps

__all__ = ["CONTROLLER", "PLANT", "Component", "EngineError", "System", "load_system"]

#: Component names of the SSP contract (interfaces.md).
PLANT, CONTROLLER = "plant", "controller"


class EngineError(HerError):
    """An engine could not run a system: refused input, a failing engine call, a crashed engine."""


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
        """The FMU's model description (fmpy), read once.

        Returns
        -------
        fmpy.model_description.ModelDescription
        """
        if self._md is None:
            self._md = fmpy.read_model_description(str(self.fmu), validate=False)
        return self._md

    def variables(self, causality: str, type_: str | None = None) -> list[Any]:
        """The FMU's variables of one causality, in FMU order.

        Parameters
        ----------
        causality : str
            ``input``, ``output``, ``parameter``...
        type_ : str, optional
            Only this type (``Real``, ``Boolean``...).

        Returns
        -------
        list of fmpy.model_description.ScalarVariable
        """
        return [
            v
            for v in self.model_description.modelVariables
            if v.causality == causality and (type_ is None or v.type == type_)
        ]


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
    master : dict
        The SSP's her-cosim master annotation (``coupling``, ``controller_period``, ``delay``), if
        any.
    loaded : her_cosim.ssp.SspSystem
        What :func:`her_cosim.ssp.load_ssp` read.
    """

    ssp: Path
    components: dict[str, Component]
    connections: list[tuple[str, str, str, str]]
    stop: float
    step: float
    law: str
    master: dict[str, Any] = field(default_factory=dict)
    loaded: Any = field(default=None, repr=False)

    @property
    def plant(self) -> Component:
        """The ``plant`` component."""
        return self.components[PLANT]

    @property
    def controller(self) -> Component:
        """The ``controller`` component."""
        return self.components[CONTROLLER]

    @property
    def Vd(self) -> float:
        """Desired speed (m/s): the controller's ``Vd`` from the SSP, else the FMU's start value.

        Returns
        -------
        float
        """
        if "Vd" in self.controller.parameters:
            return float(self.controller.parameters["Vd"])
        (v,) = [v for v in self.controller.variables("input") if v.name == "Vd"]
        return float(v.start)

    def n_steps(self, t_end: float | None = None) -> int:
        """Communication steps to ``t_end``, as our master counts them.

        Parameters
        ----------
        t_end : float, optional
            Stop time (s); default the SSP's.

        Returns
        -------
        int
            t_end / step.

        Raises
        ------
        EngineError
            ``t_end`` is not positive and finite, or not a whole number of steps (refused, not
            rounded: :func:`her_cosim.timegrid.check_steps`).
        """
        t = self.stop if t_end is None else t_end
        if not (t > 0 and math.isfinite(t)):
            raise EngineError(f"t_end must be positive and finite, not {t!r}")
        try:
            return check_steps(t, self.step)
        except HerError as exc:
            raise EngineError(f"{self.ssp}: {exc}") from None

    def columns(self) -> list[str]:
        """Recorded columns, as ``her-cosim run --out`` writes them.

        Returns
        -------
        list of str
            ``time``, the plant's Real then Boolean outputs, T1, T2, the controller's ``ctrl.*``.
        """
        p, c = self.plant, self.controller
        outs = [v.name for v in p.variables("output", "Real")] + [
            v.name for v in p.variables("output", "Boolean")
        ]
        diags = [v.name for v in c.variables("output") if v.name.startswith(CTRL_PREFIX)]
        return ["time", *outs, *INPUT_COLUMNS, *diags]

    def feeds(self, element: str) -> list[tuple[str, str, str]]:
        """Connections into ``element``.

        Parameters
        ----------
        element : str
            ``plant`` or ``controller``.

        Returns
        -------
        list of (str, str, str)
            ``(its connector, source element, source connector)`` per connection.
        """
        return [(ec, se, sc) for se, sc, ee, ec in self.connections if ee == element]


def _check_controllers_package(fmu: Path, ssp: Path) -> None:
    """Refuse an SSP whose controller FMU bundles another version of ``controllers/`` (its
    instantiation would crash pythonfmu hosts): :func:`check_bundled_controllers`, as one line."""
    from ..controller_fmu.unit import check_bundled_controllers
    from ..errors import FMUError

    try:
        check_bundled_controllers(fmu)
    except FMUError as exc:
        raise EngineError(
            f"{ssp}: controller FMU {exc}; export the SSP again (her-cosim export-ssp)"
        ) from None


def load_system(ssp: str | Path, workdir: str | Path) -> System:
    """Extract ``ssp`` into ``workdir`` and read its closed loop.

    :func:`her_cosim.ssp.load_ssp` does the safe extraction and checks connectors, connections and
    parameters against the FMUs.

    Parameters
    ----------
    ssp : path
        The ``.ssp`` archive.
    workdir : path
        An empty folder to extract into (it must outlive the System).

    Returns
    -------
    System

    Raises
    ------
    EngineError
        Any problem :func:`~her_cosim.ssp.load_ssp` finds, as its one line, or a controller FMU
        built from another version of ``controllers/``.
    """
    from ..ssp import SspError, load_ssp

    try:
        s = load_ssp(ssp, workdir)
    except SspError as exc:
        raise EngineError(str(exc)) from None
    _check_controllers_package(s.components[CONTROLLER].fmu, Path(ssp))
    components = {n: Component(n, c.fmu, dict(c.parameters)) for n, c in s.components.items()}
    return System(
        ssp=Path(ssp),
        components=components,
        connections=list(s.connections),
        stop=s.stop,
        step=s.step,
        law=s.law,
        master=dict(s.master),
        loaded=s,
    )
