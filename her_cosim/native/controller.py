"""``HERControl.fmu`` as a controller: the C++ DRTC/TVC driven through fmpy's FMI 2.0 binding.

The FMU is memoryless with direct feedthrough, so one call is: set the measurements and Vd at t_k, read T1,
T2 and the diagnostics (no fmi2DoStep needed between calls; :meth:`NativeController.__call__` does one
anyway so the FMU's time follows the master's). The class has the same ``inputs`` and ``diag_names`` as
the Python class of the same law, so a run records the same columns.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import os
import weakref
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from fmpy.fmi2 import FMU2Slave, fmi2Error

from controllers.base import Command, DesiredSpeed
from controllers.drtc import DRTC
from controllers.params import RobotModel
from controllers.tvc import TVC

from ..errors import FMUBuildError, FMUError
from ..fmu import build_fmu, default_fmu_file, is_stale, unpack
from ..plant import drop_log_route, fmi2_callbacks

__all__ = ["NATIVE_CONTROLLERS", "NativeController", "control_fmu_path"]

#: Controller names served by HERControl.fmu, and the law each selects.
NATIVE_CONTROLLERS = {"drtc-native": "drtc", "tvc-native": "tvc"}
_PYTHON_CLASS = {"drtc": DRTC, "tvc": TVC}
_ARRAY = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p)
_DO_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)


def control_fmu_path() -> Path:
    """``build/fmu/HERControl.fmu`` (or ``$HER_CONTROL_FMU``), built with CMake when missing or stale.

    Raises
    ------
    FMUBuildError
        The FMU is missing and could not be built, or ``$HER_CONTROL_FMU`` names no file.
    """
    env = os.environ.get("HER_CONTROL_FMU")
    if env:
        path = Path(env).expanduser().resolve()
        if not path.is_file():
            raise FMUBuildError(f"HER_CONTROL_FMU={env!r} is not a file")
        return path
    path = default_fmu_file().with_name("HERControl.fmu")
    if not path.is_file() or is_stale(path):
        build_fmu()
    if not path.is_file():
        raise FMUBuildError(f"{path} was not built (run 'make fmu')")
    return path


class NativeController:
    """DRTC or TVC of ``fmu/control`` through HERControl.fmu, ``ctrl(t, meas) -> Command``.

    Parameters
    ----------
    law : {"drtc", "tvc"}
        The control law (the FMU's ``law`` parameter).
    vd : float or callable
        Desired longitudinal speed Vd, m/s, or ``vd(t)`` of time in s.
    model : RobotModel, optional
        The controller's robot model (default: MODEL.md's), passed as the FMU's parameters.
    tie_break : {"utilisation", "paper"}
        DRTC's tie-break (ignored by TVC).
    fmu : path, optional
        The controller FMU (default :func:`control_fmu_path`).

    Raises
    ------
    ValueError
        Unknown law or tie-break, a non-finite constant ``vd``.
    FMUError
        The FMU refused to instantiate or initialise (the message holds its log).

    Notes
    -----
    ``inputs`` and ``diag_names`` are the Python class's (:class:`controllers.DRTC` or
    :class:`controllers.TVC`). A contact flag crosses FMI as a Boolean: a non-finite contact value (which
    the Python classes treat as a sensor fault) is refused with a ``ValueError`` instead.
    """

    def __init__(self, law: str, vd: DesiredSpeed, model: RobotModel | None = None, *,
                 tie_break: str = "utilisation", fmu: Path | str | None = None) -> None:
        if law not in _PYTHON_CLASS:
            raise ValueError(f"law must be 'drtc' or 'tvc', got {law!r}")
        if tie_break not in ("utilisation", "paper"):
            raise ValueError(f"tie_break must be 'utilisation' or 'paper', got {tie_break!r}")
        if not callable(vd) and not math.isfinite(vd):
            raise ValueError(f"desired speed vd must be finite, got {vd!r}")
        self.law = law
        self.tie_break = tie_break
        self.model = RobotModel() if model is None else model
        self._vd_of_t: Callable[[float], float] | None = vd if callable(vd) else None
        self._vd = math.nan if callable(vd) else float(vd)
        cls = _PYTHON_CLASS[law]
        self.inputs: tuple[str, ...] = cls.inputs
        self.diag_names: tuple[str, ...] = cls.diag_names
        self.component: int | None = None
        self.log: list[tuple[int, str, str]] = []
        self.fmu_file = Path(fmu) if fmu is not None else control_fmu_path()
        unpacked = unpack(self.fmu_file)
        md = unpacked.model_description
        variables = {v.name: v for v in md.modelVariables}
        missing = [n for n in (*self.inputs, "Vd", "T1", "T2", *("ctrl." + d for d in self.diag_names))
                   if n not in variables]
        if missing:
            raise FMUError(f"{self.fmu_file} is not a HERControl FMU: no variable(s) {', '.join(missing)}")
        real_in = [n for n in self.inputs if variables[n].type == "Real"]
        self._bool_in = [n for n in self.inputs if variables[n].type == "Boolean"]
        self._real_in = real_in
        self._in_vr = (ctypes.c_uint * (len(real_in) + 1))(*[variables[n].valueReference for n in real_in],
                                                           variables["Vd"].valueReference)
        self._in_val = (ctypes.c_double * (len(real_in) + 1))()
        self._b_vr = (ctypes.c_uint * max(1, len(self._bool_in)))(*[variables[n].valueReference
                                                                      for n in self._bool_in])
        self._b_val = (ctypes.c_int * max(1, len(self._bool_in)))()
        outs = ["T1", "T2", *("ctrl." + d for d in self.diag_names)]
        self._out_vr = (ctypes.c_uint * len(outs))(*[variables[n].valueReference for n in outs])
        self._out_val = (ctypes.c_double * len(outs))()
        self._n_out = len(outs)

        self._slave = FMU2Slave(guid=md.guid, unzipDirectory=str(unpacked.directory),
                                modelIdentifier=md.coSimulation.modelIdentifier,
                                instanceName=f"HERControl-{law}")
        f = self._f = self._slave._functions
        self._set_real = _ARRAY(ctypes.cast(f["fmi2SetReal"], ctypes.c_void_p).value)
        self._set_bool = _ARRAY(ctypes.cast(f["fmi2SetBoolean"], ctypes.c_void_p).value)
        self._get_real = _ARRAY(ctypes.cast(f["fmi2GetReal"], ctypes.c_void_p).value)
        self._do_step = _DO_STEP(ctypes.cast(f["fmi2DoStep"], ctypes.c_void_p).value)
        self._id, self._callbacks = fmi2_callbacks(
            lambda status, category, message: self.log.append((status, category, message)))
        comp = f["fmi2Instantiate"](self._slave.instanceName.encode(), 1, md.guid.encode(),
                                    (unpacked.directory / "resources").as_uri().encode(),
                                    ctypes.byref(self._callbacks), 0, 0)
        if not comp:
            drop_log_route(self._id)
            self._slave.freeLibrary()
            raise FMUError(self._message("fmi2Instantiate"), "fmi2Instantiate")
        self.component = comp
        self._finalizer = weakref.finalize(self, NativeController._free, f, comp, self._slave, self._id)
        self._initialize(variables)

    @staticmethod
    def _free(functions: Mapping[str, Any], component: int, slave: FMU2Slave, ident: int) -> None:
        try:
            functions["fmi2FreeInstance"](component)
        finally:
            slave.freeLibrary()
            drop_log_route(ident)

    def _message(self, fname: str) -> str:
        detail = "; ".join(m for _, _, m in self.log[-3:]) or "the FMU logged no message"
        return f"{self.fmu_file.name}: {fname} failed: {detail}"

    def _call(self, fname: str, *args: Any) -> None:
        if self._f[fname](self.component, *args) >= fmi2Error:
            raise FMUError(self._message(fname), fname)

    def _initialize(self, variables: Mapping[str, Any]) -> None:
        self._time = 0.0
        self._call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
        for field in dataclasses.fields(RobotModel):
            vr = (ctypes.c_uint * 1)(variables[field.name].valueReference)
            self._call("fmi2SetReal", vr, 1, (ctypes.c_double * 1)(getattr(self.model, field.name)))
        for name, value in (("law", self.law), ("tie_break", self.tie_break)):
            vr = (ctypes.c_uint * 1)(variables[name].valueReference)
            self._call("fmi2SetString", vr, 1, (ctypes.c_char_p * 1)(value.encode()))
        self._call("fmi2EnterInitializationMode")
        self._call("fmi2ExitInitializationMode")

    def desired_speed(self, t: float) -> float:
        """Vd at time ``t`` (s), m/s; ``ValueError`` if a time-dependent Vd is not finite."""
        if self._vd_of_t is None:
            return self._vd
        vd = float(self._vd_of_t(t))
        if not math.isfinite(vd):
            raise ValueError(f"desired speed vd({t!r}) is not finite: {vd!r}")
        return vd

    def __call__(self, t: float, meas: Mapping[str, Any]) -> Command:
        """Torques for time ``t`` (s) from the FMU outputs ``meas`` (by name, SI)."""
        values = self._in_val
        for i, name in enumerate(self._real_in):
            values[i] = meas[name]
        values[len(self._real_in)] = self.desired_speed(t)
        comp = self.component
        if self._set_real(comp, ctypes.addressof(self._in_vr), len(self._real_in) + 1,
                          ctypes.addressof(values)) >= fmi2Error:
            raise FMUError(self._message("fmi2SetReal"), "fmi2SetReal")
        if self._bool_in:
            for i, name in enumerate(self._bool_in):
                c = meas[name]
                if not math.isfinite(c):
                    raise ValueError(f"{name} is {c!r}: a contact flag must be 0 or 1")
                self._b_val[i] = 1 if c else 0
            if self._set_bool(comp, ctypes.addressof(self._b_vr), len(self._bool_in),
                              ctypes.addressof(self._b_val)) >= fmi2Error:
                raise FMUError(self._message("fmi2SetBoolean"), "fmi2SetBoolean")
        if self._get_real(comp, ctypes.addressof(self._out_vr), self._n_out,
                          ctypes.addressof(self._out_val)) >= fmi2Error:
            raise FMUError(self._message("fmi2GetReal"), "fmi2GetReal")
        out = self._out_val[:]
        step = max(t - self._time, 0.0)
        if step > 0.0:  # keep the FMU's time on the master's grid (memoryless: nothing else changes)
            self._do_step(comp, self._time, step, 1)
            self._time = t
        return Command(out[0], out[1], dict(zip(self.diag_names, out[2:])))

    def reset(self) -> None:
        """Nothing to forget: the laws are memoryless (the FMU's time restarts at 0)."""
        self._time = 0.0

    def close(self) -> None:
        """Free the FMU instance; idempotent."""
        if self.component is not None:
            self.component = None
            self._finalizer()

    def __enter__(self) -> NativeController:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
