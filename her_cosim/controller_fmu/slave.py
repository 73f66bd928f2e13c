"""The pythonfmu slave that wraps a controller class of ``controllers/`` as an FMI 2.0 CS unit.

This file is copied into the FMU's ``resources/`` folder (as ``her_controller_slave.py``) next to
the
``controllers`` package and ``her_controller.json``, the interface the builder wrote: which law, the
variables with their FMI types, units, descriptions and start values. It imports only the standard
library, pythonfmu and ``controllers`` (never ``her_cosim``), so the FMU runs wherever libpython
3.11
and the bundled files are.

Outputs are direct feedthrough: ``T1``, ``T2`` and ``ctrl.<diag>`` are the law's command for the
inputs
set last, computed when an output is read after an input or parameter changed (pythonfmu calls
``get_real`` on every ``fmi2GetReal``), not in ``do_step``. ``do_step`` only accepts the step.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Real, String

#: The interface file the builder writes into ``resources/``.
CONFIG_FILE = "her_controller.json"
#: Output name prefix of the law's diagnostics (the master's CSV columns).
DIAG_PREFIX = "ctrl."


def controllers_digest(package_dir: Path) -> str:
    """SHA-256 over the ``*.py`` files of a ``controllers`` package folder (sorted by name).

    Parameters
    ----------
    package_dir : Path
        The folder (the repository's ``controllers/`` or the copy bundled in a controller FMU).

    Returns
    -------
    str
        The hex digest; equal digests mean the same laws.
    """
    h = hashlib.sha256()
    for path in sorted(package_dir.glob("*.py")):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


class ControllerSlave(Fmi2Slave):
    """One controller instance: inputs (the plant's outputs the law reads, ``Vd``), the law's
    ``RobotModel`` parameters (and DRTC's ``tie_break``), outputs ``T1``, ``T2`` (N.m), ``ctrl.*``.

    Parameters
    ----------
    **kwargs
        pythonfmu's ``instance_name``, ``resources`` (the folder holding ``her_controller.json``),
        ...

    Raises
    ------
    RuntimeError
        When the ``controllers`` package already imported in this interpreter is not the one bundled
        in the FMU (a host that imported another version first); fmi2Instantiate then fails (an
        exception in the constructor is safe: pythonfmu has no instance to free twice).

    Notes
    -----
    Every other error (parameters the law refuses, a non-finite ``Vd``, a value reference of the
    wrong type, a foreign FMU state) is logged with fmi2Error status and never raised (see
    :meth:`_logged`): the outputs are then nan and ``fmi2DoStep`` returns fmi2Discard.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        resources = Path(self.resources)
        cfg = json.loads((resources / CONFIG_FILE).read_text(encoding="utf-8"))
        import controllers  # the bundled package, unless the host imported one first: checked below
        from controllers.params import RobotModel

        loaded = controllers_digest(Path(controllers.__file__).parent)
        if loaded != cfg["controllers_sha256"]:
            raise RuntimeError(
                f"{cfg['model_identifier']}: the 'controllers' package imported from "
                f"{Path(controllers.__file__).parent} is not the one bundled in this FMU"
            )
        self.modelName = cfg["model_identifier"]
        self.description = cfg["description"]
        self.author = cfg.get("author")
        self.version = cfg.get("version")
        self._law_class = getattr(controllers, cfg["law_class"])
        self._model_class = RobotModel
        self._input_names = tuple(cfg["law_inputs"])
        self._values: dict[str, Any] = {}
        self._params: dict[str, Any] = {}
        self._law: Any = None
        self._cmd: tuple[float, ...] | None = None
        self._error: str | None = None
        self._diag_names = tuple(cfg["diag_names"])
        self._unit_xml = cfg["units"]
        self._var_units: dict[str, str] = {}
        for v in cfg["inputs"]:
            self._values[v["name"]] = v["start"]
            self._register(v, Fmi2Causality.input, None, self._setter(self._values, v["name"]))
        for v in cfg["parameters"]:
            self._params[v["name"]] = v["start"]
            self._register(
                v, Fmi2Causality.parameter, Fmi2Initial.exact, self._setter(self._params, v["name"])
            )
        for i, v in enumerate(cfg["outputs"]):
            self._register(v, Fmi2Causality.output, Fmi2Initial.calculated, None, index=i)

    # -- variables -------------------------------------------------------------------------------

    def _setter(self, store: dict[str, Any], name: str):
        is_param = store is self._params

        def set_value(value: Any) -> None:
            store[name] = value
            self._cmd = None
            if is_param:
                self._law = None

        return set_value

    def _register(
        self,
        v: dict[str, Any],
        causality: Fmi2Causality,
        initial: Fmi2Initial | None,
        setter: Any,
        index: int | None = None,
    ) -> None:
        kind = {"Real": Real, "Boolean": Boolean, "String": String}[v["type"]]
        variability = Fmi2Variability[v["variability"]]
        if causality is Fmi2Causality.output:

            def getter(i: int = index) -> float:
                return self._command()[i]

            var = kind(
                v["name"],
                causality=causality,
                description=v["description"],
                initial=initial,
                variability=variability,
                getter=getter,
            )
        else:
            store = self._params if causality is Fmi2Causality.parameter else self._values
            var = kind(
                v["name"],
                start=v["start"],
                causality=causality,
                description=v["description"],
                initial=initial,
                variability=variability,
                getter=lambda n=v["name"]: store[n],
                setter=setter,
            )
        if v.get("unit"):
            self._var_units[v["name"]] = v["unit"]
        self.register_variable(var, nested=False)

    # -- the law ---------------------------------------------------------------------------------

    def _make_law(self) -> Any:
        params = dict(self._params)
        options = {"tie_break": params.pop("tie_break")} if "tie_break" in params else {}
        model = self._model_class(**params)
        return self._law_class(lambda t: self._values["Vd"], model, **options)

    def _logged(self, fn: Any, *args: Any, fallback: Any = None) -> Any:
        """``fn(*args)``, or ``fallback`` after logging the exception with fmi2Error status.

        No exception may leave an FMI call: pythonfmu 0.7 then releases the slave class, instance
        and
        log list (``cleanPyObject`` in ``handle_py_exception``) and releases them again when the
        instance is freed, which corrupts the heap (segfault or ``free(): corrupted unsorted
        chunks``
        later, often at exit).
        """
        try:
            return fn(*args)
        except Exception as exc:  # noqa: BLE001 - see above
            self._error = f"{self.modelName}: {type(exc).__name__}: {exc}"
            self.log(
                self._error.replace("%", "%%"), Fmi2Status.error
            )  # C loggers take it as a format
            return fallback

    def _compute(self) -> tuple[float, ...]:
        if self._law is None:
            self._law = self._make_law()
        cmd = self._law(0.0, self._values)
        return (cmd.T1, cmd.T2, *(cmd.diag[n] for n in self._diag_names))

    def _command(self) -> tuple[float, ...]:
        """``(T1, T2, *diag)`` for the current inputs, computed once per change of inputs or
        parameters;
        all nan (and an error logged) when the law refuses its parameters or ``Vd``."""
        if self._cmd is None:
            nan = (math.nan,) * (2 + len(self._diag_names))
            self._cmd = self._logged(self._compute, fallback=nan)
        return self._cmd

    def exit_initialization_mode(self) -> None:
        """Build the law from the parameters; bad parameters are logged (fmi2Error), outputs nan."""
        self._law = self._logged(self._make_law)  # bad parameters: logged here, outputs nan
        self._cmd = None

    def do_step(self, current_time: float, step_size: float) -> bool:
        """Accept the step (the laws are memoryless); refused (fmi2Discard) after a logged error.

        Parameters
        ----------
        current_time : float
            Communication point (s).
        step_size : float
            Step (s).

        Returns
        -------
        bool
            True: step accepted.
        """
        return self._error is None and math.isfinite(current_time) and step_size > 0

    # pythonfmu's accessors raise TypeError/KeyError for a wrong type or value reference: logged
    # instead.
    def get_real(self, vrs: list[int]) -> list[float]:
        """pythonfmu's accessor, logged: values of ``vrs``, nan after an error."""
        return self._logged(super().get_real, vrs, fallback=[math.nan] * len(vrs))

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        """pythonfmu's accessor, logged: values of ``vrs``, False after an error."""
        return self._logged(super().get_boolean, vrs, fallback=[False] * len(vrs))

    def get_integer(self, vrs: list[int]) -> list[int]:
        """pythonfmu's accessor, logged: values of ``vrs``, 0 after an error."""
        return self._logged(super().get_integer, vrs, fallback=[0] * len(vrs))

    def get_string(self, vrs: list[int]) -> list[str]:
        """pythonfmu's accessor, logged: values of ``vrs``, "" after an error."""
        return self._logged(super().get_string, vrs, fallback=[""] * len(vrs))

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        """pythonfmu's accessor, logged: set ``vrs`` to ``values``."""
        self._logged(super().set_real, vrs, values)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        """pythonfmu's accessor, logged: set Boolean ``vrs``."""
        self._logged(super().set_boolean, vrs, values)

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        """pythonfmu's accessor, logged (the FMU has no Integer variable)."""
        self._logged(super().set_integer, vrs, values)

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        """pythonfmu's accessor, logged: set String ``vrs`` (``tie_break``)."""
        self._logged(super().set_string, vrs, values)

    # -- FMU state: inputs and parameters (the laws are memoryless) --------------------------------

    def _get_fmu_state(self) -> dict[str, Any]:
        return {"inputs": dict(self._values), "parameters": dict(self._params)}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        def restore() -> None:
            inputs, params = dict(state["inputs"]), dict(state["parameters"])
            if inputs.keys() != self._values.keys() or params.keys() != self._params.keys():
                raise ValueError("the FMU state is not one of this model's")
            self._values.update(inputs)
            self._params.update(params)
            self._law = None
            self._cmd = None

        self._logged(restore)

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> Any:
        """The state dictionary, or ``{}`` for bytes that are not one (then refused by
        :meth:`_set_fmu_state`)."""
        try:
            return json.loads(state.decode("utf-8"))
        except ValueError:
            return {}

    # -- model description: units, dependencies, InitialUnknowns (pythonfmu writes none of these) --

    def to_xml(self, model_options: dict[str, str] = dict()) -> Any:  # noqa: B006 - pythonfmu's signature
        """pythonfmu's model description plus what it writes none of: units, output dependencies
        (direct feedthrough) and InitialUnknowns.

        Parameters
        ----------
        model_options : dict
            pythonfmu's options (``needsExecutionTool``...).

        Returns
        -------
        xml.etree.ElementTree.Element
            The ``fmiModelDescription`` root.
        """
        from xml.etree.ElementTree import Element, SubElement

        root = super().to_xml(model_options)
        units = Element("UnitDefinitions")
        for name, base in self._unit_xml:
            SubElement(SubElement(units, "Unit", name=name), "BaseUnit", base)
        root.insert(list(root).index(root.find("CoSimulation")) + 1, units)
        index = {}
        for i, sv in enumerate(root.find("ModelVariables"), start=1):
            index[sv.get("name")] = i
            unit = self._var_units.get(sv.get("name"))
            if unit:
                sv[0].set("unit", unit)
            if sv[0].tag == "Real" and sv[0].get("start") is not None:  # pythonfmu writes %.16g
                store = self._params if sv.get("causality") == "parameter" else self._values
                sv[0].set("start", repr(float(store[sv.get("name")])))
        deps = " ".join(
            str(index[v.name]) for v in self.vars.values() if v.causality == Fmi2Causality.input
        )
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        outputs = SubElement(structure, "Outputs")
        initial = SubElement(structure, "InitialUnknowns")
        for v in self.vars.values():
            if v.causality == Fmi2Causality.output:
                for parent in (outputs, initial):
                    SubElement(
                        parent,
                        "Unknown",
                        index=str(index[v.name]),
                        dependencies=deps,
                        dependenciesKind=" ".join(["dependent"] * len(deps.split())),
                    )
        return root
