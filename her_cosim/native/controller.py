"""``HERControl.fmu`` as a controller: the C++ DRTC/TVC driven through fmpy's FMI 2.0 binding.

The FMU is memoryless with direct feedthrough, so one call is: set the measurements and Vd at t_k,
read T1, T2 and the diagnostics (no fmi2DoStep needed between calls;
:meth:`NativeController.__call__` does one anyway so the FMU's time follows the master's). The class
has the same ``inputs`` and ``diag_names`` as the Python class of the same law, so a run records the
same columns.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from fmpy.fmi2 import fmi2Error

from controllers.base import Command, DesiredSpeed
from controllers.drtc import DRTC
from controllers.params import RobotModel
from controllers.tvc import TVC

from ..errors import FMUBuildError, FMUError
from ..fmu import build_fmu, default_fmu_file, is_stale
from ..names import NATIVE_CONTROLLERS
from ..plant import FMUInstance

__all__ = [
    "LAW_CLASSES",
    "NATIVE_CONTROLLERS",
    "NativeController",
    "built_file",
    "control_fmu_path",
]

#: The Python class of each law (its ``inputs`` and ``diag_names`` are the native controller's).
LAW_CLASSES = {"drtc": DRTC, "tvc": TVC}
_ARRAY = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p
)
_DO_STEP = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int
)


def built_file(var: str, path: Path) -> Path:
    """A file of the CMake build: ``$var`` when set, else ``path``, built when missing or stale.

    Parameters
    ----------
    var : str
        The environment variable that overrides the path (used as is, never built).
    path : Path
        The build output (``build/...``).

    Returns
    -------
    Path
        The file.

    Raises
    ------
    FMUBuildError
        The file is missing and could not be built, or ``$var`` names no file.
    """
    env = os.environ.get(var)
    if env:
        env_path = Path(env).expanduser().resolve()
        if not env_path.is_file():
            raise FMUBuildError(f"{var}={env!r} is not a file")
        return env_path
    if not path.is_file() or is_stale(path):
        build_fmu()
        if path.is_file() and is_stale(path):  # up to date, nothing needed relinking: say so
            os.utime(path)
    if not path.is_file():
        raise FMUBuildError(f"{path} was not built (run 'make fmu')")
    return path


def control_fmu_path() -> Path:
    """``build/fmu/HERControl.fmu`` (or ``$HER_CONTROL_FMU``), built when missing or stale.

    Returns
    -------
    Path

    Raises
    ------
    FMUBuildError
        The FMU is missing and could not be built, or ``$HER_CONTROL_FMU`` names no file.
    """
    return built_file("HER_CONTROL_FMU", default_fmu_file().with_name("HERControl.fmu"))


class NativeController(FMUInstance):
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
    :class:`controllers.TVC`). A contact flag crosses FMI as a Boolean: a non-finite contact value
    (which the Python classes treat as a sensor fault) is refused with a ``ValueError`` instead.
    """

    interface = "coSimulation"

    def __init__(
        self,
        law: str,
        vd: DesiredSpeed,
        model: RobotModel | None = None,
        *,
        tie_break: str = "utilisation",
        fmu: Path | str | None = None,
    ) -> None:
        if law not in LAW_CLASSES:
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
        cls = LAW_CLASSES[law]
        self.inputs: tuple[str, ...] = cls.inputs
        self.diag_names: tuple[str, ...] = cls.diag_names
        params: dict[str, Any] = {
            f.name: getattr(self.model, f.name) for f in dataclasses.fields(RobotModel)
        }
        params.update(law=law, tie_break=tie_break)
        super().__init__(
            params, fmu if fmu is not None else control_fmu_path(), f"HERControl-{law}"
        )
        variables = self.variables
        missing = [
            n
            for n in (*self.inputs, "Vd", "T1", "T2", *("ctrl." + d for d in self.diag_names))
            if n not in variables
        ]
        if missing:
            raise FMUError(
                f"{self.fmu_file} is not a HERControl FMU: no variable(s) {', '.join(missing)}"
            )
        self._real_in = [n for n in self.inputs if variables[n].type == "Real"]
        self._bool_in = [n for n in self.inputs if variables[n].type == "Boolean"]
        self._in_vr = (ctypes.c_uint * (len(self._real_in) + 1))(
            *[variables[n].valueReference for n in self._real_in], variables["Vd"].valueReference
        )
        self._in_val = (ctypes.c_double * (len(self._real_in) + 1))()
        self._b_vr = (ctypes.c_uint * max(1, len(self._bool_in)))(
            *[variables[n].valueReference for n in self._bool_in]
        )
        self._b_val = (ctypes.c_int * max(1, len(self._bool_in)))()
        outs = ["T1", "T2", *("ctrl." + d for d in self.diag_names)]
        self._out_vr = (ctypes.c_uint * len(outs))(*[variables[n].valueReference for n in outs])
        self._out_val = (ctypes.c_double * len(outs))()
        self._n_out = len(outs)
        self._instantiate()
        f = self.functions
        self._set_real = _ARRAY(ctypes.cast(f["fmi2SetReal"], ctypes.c_void_p).value)
        self._set_bool = _ARRAY(ctypes.cast(f["fmi2SetBoolean"], ctypes.c_void_p).value)
        self._get_real = _ARRAY(ctypes.cast(f["fmi2GetReal"], ctypes.c_void_p).value)
        self._do_step = _DO_STEP(ctypes.cast(f["fmi2DoStep"], ctypes.c_void_p).value)
        try:
            self._time = 0.0
            self._call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
            self._set_params()
            self._call("fmi2EnterInitializationMode")
            self._call("fmi2ExitInitializationMode")
        except BaseException:
            self.close()
            raise

    def _fail(self, fname: str) -> FMUError:
        self._failed = True
        detail = "; ".join(m for _, _, m in list(self.log)[-3:]) or "the FMU logged no message"
        return FMUError(f"{self.instance_name}: {fname} failed: {detail}", fname)

    def desired_speed(self, t: float) -> float:
        """Vd (m/s) at time ``t`` (s): the constant, or ``vd(t)``.

        Raises
        ------
        ValueError
            ``vd(t)`` is not finite.
        """
        if self._vd_of_t is None:
            return self._vd
        vd = float(self._vd_of_t(t))
        if not math.isfinite(vd):
            raise ValueError(f"desired speed vd({t!r}) is not finite: {vd!r}")
        return vd

    def __call__(self, t: float, meas: Mapping[str, Any]) -> Command:
        """Torques for time ``t`` from the plant outputs ``meas``.

        Parameters
        ----------
        t : float
            Time (s).
        meas : mapping
            Plant outputs by FMU name (SI; contacts 0/1).

        Returns
        -------
        Command
            T1, T2 (N.m) and the diagnostics by ``diag_names``.

        Raises
        ------
        ValueError
            A non-finite contact flag, or a non-finite Vd.
        FMUError
            The FMU refused a call (the message holds its log).
        """
        values = self._in_val
        for i, name in enumerate(self._real_in):
            values[i] = meas[name]
        values[len(self._real_in)] = self.desired_speed(t)
        comp = self.component
        if (
            self._set_real(
                comp,
                ctypes.addressof(self._in_vr),
                len(self._real_in) + 1,
                ctypes.addressof(values),
            )
            >= fmi2Error
        ):
            raise self._fail("fmi2SetReal")
        if self._bool_in:
            for i, name in enumerate(self._bool_in):
                c = meas[name]
                if not math.isfinite(c):
                    raise ValueError(f"{name} is {c!r}: a contact flag must be 0 or 1")
                self._b_val[i] = 1 if c else 0
            if (
                self._set_bool(
                    comp,
                    ctypes.addressof(self._b_vr),
                    len(self._bool_in),
                    ctypes.addressof(self._b_val),
                )
                >= fmi2Error
            ):
                raise self._fail("fmi2SetBoolean")
        if (
            self._get_real(
                comp, ctypes.addressof(self._out_vr), self._n_out, ctypes.addressof(self._out_val)
            )
            >= fmi2Error
        ):
            raise self._fail("fmi2GetReal")
        out = self._out_val[:]
        step = max(t - self._time, 0.0)
        if (
            step > 0.0
        ):  # keep the FMU's time on the master's grid (memoryless: nothing else changes)
            self._do_step(comp, self._time, step, 1)
            self._time = t
        return Command(out[0], out[1], dict(zip(self.diag_names, out[2:])))

    def reset(self) -> None:
        """Nothing to forget: the laws are memoryless (the FMU's time restarts at 0)."""
        self._time = 0.0
