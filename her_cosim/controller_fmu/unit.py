"""A controller FMU (DRTC.fmu, TVC.fmu, any FMU with that contract) behind the master's controller
protocol: ``unit(t, meas) -> Command`` with ``inputs`` and ``diag_names``, driven through fmpy."""

from __future__ import annotations

import json
import shutil
import tempfile
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import fmpy
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from controllers.base import Command

from ..errors import FMUError
from .slave import CONFIG_FILE, DIAG_PREFIX, controllers_digest

__all__ = ["ControllerFMU"]


def check_bundled_controllers(fmu: str | Path) -> None:
    """Refuse a pythonfmu controller FMU whose bundled ``controllers`` package is not the one this
    process has imported.

    Such an FMU refuses to instantiate in this process (its slave would run the imported package),
    and pythonfmu 0.7 then crashes the host; checking first turns that into one line. FMUs that are
    not ours (no ``resources/her_controller.json``: HERControl.fmu, another tool's) pass.

    Parameters
    ----------
    fmu : path
        The controller FMU (a zip file) or its extracted folder.

    Raises
    ------
    FMUError
        If the FMU's configuration is unreadable or its ``controllers_sha256`` differs from the
        digest of the imported ``controllers`` package.
    """
    fmu = Path(fmu)
    try:
        if fmu.is_dir():
            path = fmu / "resources" / CONFIG_FILE
            raw = path.read_bytes() if path.exists() else None
        else:
            with zipfile.ZipFile(fmu) as z:
                raw = (
                    z.read(f"resources/{CONFIG_FILE}")
                    if f"resources/{CONFIG_FILE}" in z.namelist()
                    else None
                )
        if raw is None:
            return
        cfg = json.loads(raw)
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise FMUError(f"{fmu}: cannot read the controller FMU's configuration: {exc}") from None
    import controllers

    if cfg.get("controllers_sha256") != controllers_digest(Path(controllers.__file__).parent):
        raise FMUError(
            f"{fmu}: built from another version of controllers/ than the one this her-cosim runs; "
            f"build it again (her-cosim export-fmu, or export-ssp for an SSP)"
        )


class ControllerFMU:
    """One instance of a controller FMU, called by :func:`her_cosim.master.run` like a Python
    controller.

    At each call the FMU is stepped to ``t`` (from the previous call's time), its inputs are set
    from
    ``meas`` and its direct-feedthrough outputs ``T1``, ``T2`` and ``ctrl.*`` are read:
    Gauss-Seidel.

    Parameters
    ----------
    fmu : path
        The controller FMU.
    parameters : mapping, optional
        Parameter values by FMU name (``mu``, ``Kp``, ``tie_break``, ...), set before
        initialisation.
    vd : float, optional
        Value of the ``Vd`` input (m/s); default: the FMU's start value.
    instance_name : str
    inputs, diag_names : sequence of str, optional
        Only these inputs are set and these ``ctrl.*`` outputs read (default: all the FMU has), e.g.
        the
        law's own for HERControl.fmu, whose variables are the union of DRTC's and TVC's.

    Raises
    ------
    FMUError
        An FMU without the contract's variables, an unknown parameter, or a failing FMI call.
    """

    def __init__(
        self,
        fmu: str | Path,
        parameters: Mapping[str, Any] | None = None,
        vd: float | None = None,
        instance_name: str = "controller",
        inputs: Sequence[str] | None = None,
        diag_names: Sequence[str] | None = None,
    ) -> None:
        self.fmu = Path(fmu)
        self._dir = tempfile.mkdtemp(prefix="her-ctrl-")
        self._slave: FMU2Slave | None = None
        try:
            md = fmpy.read_model_description(str(self.fmu), validate=False)
            fmpy.extract(str(self.fmu), self._dir)
        except Exception as exc:  # a broken zip or XML
            self.close()
            raise FMUError(f"cannot load the controller FMU {self.fmu}: {exc}") from None
        try:
            check_bundled_controllers(self._dir)
        except FMUError:
            self.close()
            raise
        if md.coSimulation is None:
            self.close()
            raise FMUError(f"{self.fmu} does not implement FMI 2.0 co-simulation")
        by_name = {v.name: v for v in md.modelVariables}
        ins = [v for v in md.modelVariables if v.causality == "input" and v.name != "Vd"]
        outs = [v.name for v in md.modelVariables if v.causality == "output"]
        if "Vd" not in by_name or outs[:2] != ["T1", "T2"]:
            self.close()
            raise FMUError(
                f"{self.fmu}: not a controller FMU (needs input Vd and outputs T1, T2 first)"
            )
        if inputs is not None:
            ins = [by_name[n] for n in inputs if n in by_name]
        if diag_names is not None:
            outs = ["T1", "T2", *(DIAG_PREFIX + d for d in diag_names)]
        missing = [n for n in (*(inputs or ()), *outs) if n not in by_name]
        if missing:
            self.close()
            raise FMUError(f"{self.fmu}: no variable(s) {', '.join(missing)}")
        self.inputs = tuple(v.name for v in ins)
        self.diag_names = tuple(n[len(DIAG_PREFIX) :] for n in outs[2:])
        self._real = [(v.name, v.valueReference) for v in ins if v.type == "Real"]
        self._bool = [(v.name, v.valueReference) for v in ins if v.type == "Boolean"]
        self._real_vr = [vr for _, vr in self._real]
        self._bool_vr = [vr for _, vr in self._bool]
        self._out_vr = [by_name[n].valueReference for n in outs]
        self.can_save_state = bool(md.coSimulation.canGetAndSetFMUstate)
        """Whether the FMU declares canGetAndSetFMUstate (rollback algorithms need it)."""
        self._slave = FMU2Slave(
            guid=md.guid,
            unzipDirectory=self._dir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self.errors: list[str] = []
        """Messages the FMU logged with status fmi2Error or worse."""

        def log(env: Any, name: Any, status: int, category: Any, message: Any) -> None:
            if status >= 3:
                self.errors.append((message or b"").decode("utf-8", "replace"))

        self._callbacks = fmi2CallbackFunctions()  # kept alive as long as the instance
        self._callbacks.logger = fmi2CallbackLoggerTYPE(log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        try:
            self._slave.instantiate(callbacks=self._callbacks, loggingOn=True)
            self._slave.setupExperiment(startTime=0.0)
            self._slave.enterInitializationMode()
            for name, value in dict(parameters or {}).items():
                v = by_name.get(name)
                if v is None or v.causality != "parameter":
                    raise FMUError(f"{self.fmu}: no parameter {name!r}")
                self._set(v, value)
            if vd is not None:
                self._set(by_name["Vd"], float(vd))
            self._slave.exitInitializationMode()
            if self.errors:
                raise FMUError(f"{self.fmu}: initialisation failed: {self.errors[0]}")
        except FMUError:
            self.close()
            raise
        except Exception as exc:  # fmpy raises FMICallException on fmi2Error
            self.close()
            raise FMUError(f"{self.fmu}: initialisation failed: {exc}") from None
        self._t = 0.0

    def _set(self, v: Any, value: Any) -> None:
        if v.type == "Real":
            self._slave.setReal([v.valueReference], [float(value)])
        elif v.type == "Boolean":
            self._slave.setBoolean([v.valueReference], [bool(value)])
        elif v.type == "Integer":
            self._slave.setInteger([v.valueReference], [int(value)])
        else:
            self._slave.setString([v.valueReference], [str(value)])

    def __call__(self, t: float, meas: Mapping[str, Any]) -> Command:
        """Step the FMU to ``t``, set its inputs from ``meas`` and return its outputs.

        Parameters
        ----------
        t : float
            Time (s).
        meas : mapping
            Plant outputs by name (SI; contacts as bool).

        Returns
        -------
        Command
            T1, T2 (N.m) and the ``ctrl.*`` diagnostics by name.
        """
        s = self._slave
        if t > self._t:
            s.doStep(self._t, t - self._t)
            self._t = t
        if self._real_vr:
            s.setReal(self._real_vr, [float(meas[n]) for n, _ in self._real])
        if self._bool_vr:
            s.setBoolean(self._bool_vr, [bool(meas[n]) for n, _ in self._bool])
        out = s.getReal(self._out_vr)
        return Command(out[0], out[1], dict(zip(self.diag_names, out[2:])))

    def get_state(self) -> tuple[Any, float]:
        """The FMU's state (fmi2GetFMUstate) and the time it was stepped to (s)."""
        return self._slave.getFMUstate(), self._t

    def set_state(self, state: tuple[Any, float]) -> None:
        """Restore a state of :meth:`get_state` (kept: it can be restored again)."""
        self._slave.setFMUstate(state[0])
        self._t = state[1]

    def free_state(self, state: tuple[Any, float]) -> None:
        """Release a state of :meth:`get_state`."""
        self._slave.freeFMUstate(state[0])

    def reset(self) -> None:
        """Nothing to forget: the laws are memoryless (the FMU keeps only its inputs)."""

    def close(self) -> None:
        """Terminate and free the instance, remove the extracted files (idempotent)."""
        if self._slave is not None:
            slave, self._slave = self._slave, None
            try:
                slave.terminate()
            except Exception:  # noqa: BLE001 - freeing must go on
                pass
            slave.freeInstance()
        shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self) -> ControllerFMU:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        n_in, n_diag = len(self.inputs), len(self.diag_names)
        return f"ControllerFMU({str(self.fmu)!r}, inputs={n_in}, diag={n_diag})"
