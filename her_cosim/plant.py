"""The HER plant FMU as Python objects: FMI 2.0 instances driven through fmpy's ctypes functions.

:class:`FMUInstance` is the base of both faces (extraction, library loading, logging, parameter
conversion, variable access, life cycle); :class:`Plant` is a Co-Simulation instance,
:class:`her_cosim.model_exchange.ModelExchangePlant` a Model Exchange one. The hot path (:meth:`Plant.set_torques`,
:meth:`Plant.step`, :meth:`Plant.outputs`) calls the FMU's C functions directly with preallocated
ctypes arrays through prototypes whose pointer arguments are ``c_void_p`` (fmpy's typed prototypes
check every argument on each call, about 1 us per call); masters read the outputs straight into their
record buffers with :meth:`Plant.outputs_into`.
"""

from __future__ import annotations

import collections
import ctypes
import itertools
import logging
import math
import operator
import shutil
import struct
import weakref
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import fmpy
from fmpy.fmi2 import (
    FMU2Model,
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Discard,
    fmi2Error,
    fmi2FMUstate,
    fmi2LastSuccessfulTime,
    fmi2Terminated,
)

from .errors import FMUError, ParameterError
from .fmu import fmu_path, temp_dir, unpack

__all__ = ["Plant", "FMUInstance", "PlantState", "END_REASONS", "convert_value", "fmi2_callbacks",
           "drop_log_route"]

_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
#: Values of :attr:`Plant.end_reason` (``None`` while the run can go on).
END_REASONS = ("flipped", "end_of_terrain", "discard")
_LOG_KEEP = 50

# Hot-path prototypes: fmi2GetReal / fmi2GetBoolean / fmi2SetReal (component, vr*, n, values*) and
# fmi2DoStep.
_RAW_ARRAY_CALL = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t,
                                   ctypes.c_void_p)
_UNTYPED = ctypes.CFUNCTYPE(ctypes.c_int)
_RAW_DO_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                                ctypes.c_int)


def _raw(function: Any, prototype: Any) -> Any:
    """``function`` (a ctypes function of the FMU's library) called through ``prototype``."""
    return prototype(ctypes.cast(function, ctypes.c_void_p).value)


# --------------------------------------------------------------------------------------------------
# Logger callback. fmpy formats the variadic message in a small C proxy whose target is a global of
# its shared library; we load a private copy of that library so that other fmpy users in the process
# (simulate_fmu) cannot redirect our instances' messages. Messages are dispatched to the instance
# whose id is in componentEnvironment.

_sinks: dict[int, Callable[[int, str, str], None]] = {}
_ids = itertools.count(1)


def _py_logger(env, instance_name, status, category, message) -> None:  # pragma: no cover - C call
    try:
        sink = _sinks.get(env or 0)
        if sink is not None:
            sink(int(status), (category or b"").decode("utf-8", "replace"),
                 (message or b"").decode("utf-8", "replace"))
    except Exception:  # never let an exception cross the C boundary
        pass


_LOGGER = fmi2CallbackLoggerTYPE(_py_logger)
_ALLOC = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(fmpy.free)
_proxy: Callable[[Any], None] | None = None


def _add_proxy(callbacks: fmi2CallbackFunctions) -> None:
    global _proxy
    if _proxy is None:
        src = (Path(fmpy.__file__).parent / "logging" / fmpy.platform
               / ("logging" + fmpy.sharedLibraryExtension))
        dst = temp_dir("her-log-") / ("her_logging" + fmpy.sharedLibraryExtension)
        shutil.copyfile(src, dst)
        lib = ctypes.CDLL(str(dst))
        fn = lib.addLoggerProxy
        fn.argtypes = [ctypes.c_void_p]
        fn.restype = None
        _proxy = fn
    _proxy(ctypes.addressof(callbacks))


def fmi2_callbacks(sink: Callable[[int, str, str], None]) -> tuple[int, fmi2CallbackFunctions]:
    """FMI 2.0 callbacks whose logger sends every message of an instance to ``sink``.

    Parameters
    ----------
    sink : callable
        ``sink(status, category, message)``, called from the FMU's logger.

    Returns
    -------
    ident : int
        The route's id (the callbacks' ``componentEnvironment``); free it with
        :func:`drop_log_route`.
    callbacks : fmi2CallbackFunctions
        Pass ``ctypes.byref(callbacks)`` to fmi2Instantiate and keep it alive with the instance.
    """
    ident = next(_ids)
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _LOGGER
    callbacks.allocateMemory = _ALLOC
    callbacks.freeMemory = _FREE
    callbacks.componentEnvironment = ident
    _add_proxy(callbacks)
    _sinks[ident] = sink
    return ident, callbacks


def drop_log_route(ident: int) -> None:
    """Forget the sink of :func:`fmi2_callbacks` route ``ident`` (after fmi2FreeInstance)."""
    _sinks.pop(ident, None)


# --------------------------------------------------------------------------------------------------


@dataclass
class PlantState:
    """A saved FMU state (:meth:`Plant.get_state`) with the master-side time and end flags."""

    handle: fmi2FMUstate
    time: float
    terminated: bool
    end_reason: str | None


_HEADER = struct.Struct("<8sdBB")
_MAGIC = b"HERSTAT1"


def convert_value(name: str, typ: str, value: Any) -> Any:
    """A parameter value converted to an FMI type; strings are parsed (for ``--set NAME=VALUE``).

    Parameters
    ----------
    name : str
        The variable's name (for the error message).
    typ : str
        Its FMI type: ``"Real"``, ``"Integer"``, ``"Enumeration"``, ``"Boolean"`` or ``"String"``.
    value : float, int, bool, str or Path
        The value.

    Returns
    -------
    float, int, bool or str
        The value as the type asks (an Integer within 32 bits, a Boolean from 0/1/true/false/yes/no/
        on/off).

    Raises
    ------
    ParameterError
        The value cannot be converted without loss.
    """
    try:
        if typ == "Real":
            if isinstance(value, bool) or not isinstance(value, (int, float, str)):
                raise TypeError
            return float(value)
        if typ in ("Integer", "Enumeration"):
            if isinstance(value, bool):
                raise TypeError
            if isinstance(value, str):
                value = float(value.strip())
            if isinstance(value, float):
                if not value.is_integer():
                    raise TypeError
                value = int(value)
            if not isinstance(value, int) or not -2**31 <= value < 2**31:
                raise TypeError
            return value
        if typ == "Boolean":
            if isinstance(value, str):
                s = value.strip().lower()
                if s in ("1", "true", "yes", "on"):
                    return True
                if s in ("0", "false", "no", "off"):
                    return False
                raise TypeError
            if isinstance(value, (bool, int)) and value in (0, 1):
                return bool(value)
            raise TypeError
        if typ == "String":
            if not isinstance(value, (str, Path)):
                raise TypeError
            return str(value)
    except (TypeError, ValueError, OverflowError):
        pass
    raise ParameterError(f"bad value for parameter {name!r}: {value!r} is not a valid {typ}")


class FMUInstance:
    """Internal base of :class:`Plant` and :class:`~her_cosim.model_exchange.ModelExchangePlant`.

    It extracts the FMU (:func:`her_cosim.fmu.unpack`), loads its library, routes its log messages,
    converts and sets parameters, reads variables by name and frees the instance. The FMI 2.0
    specifics of loading and instantiation sit in :meth:`_instantiate`; a subclass names its
    interface (:attr:`interface`) and initialises the instance.

    Parameters
    ----------
    params : Mapping[str, float | bool | int | str] | None
        Start values of parameters (or inputs) by FMU name; strings are converted to the variable's
        type (:func:`convert_value`).
    fmu : Path | str | None
        The FMU file; default :func:`her_cosim.fmu.fmu_path` (builds it when needed, honours
        ``HER_FMU``).
    instance_name : str
        FMI instance name (appears in the FMU's log messages).
    logger : logging.Logger | Callable[[int, str, str], None] | None
        Receives every message the FMU logs: a :class:`logging.Logger` (level from the FMI status)
        or a callable ``(status, category, message)``. The last messages are always kept in
        :attr:`log`.
    debug_logging : bool
        Passed as ``loggingOn`` to fmi2Instantiate (all categories).

    Raises
    ------
    ParameterError
        An unknown parameter name, or a value that cannot be converted to the variable's type.
    FMUError
        The file is not an FMU with this interface, or fmi2Instantiate failed.
    """

    #: The model description's interface attribute (``"coSimulation"`` or ``"modelExchange"``).
    interface = ""
    #: fmpy's class that loads the library for that interface.
    _fmpy_class: Any = None
    #: fmi2Type of fmi2Instantiate (fmi2ModelExchange = 0, fmi2CoSimulation = 1).
    _fmi_type = -1
    #: Statuses from this one up raise :class:`FMUError` in :meth:`_call`.
    _raise_from = fmi2Error

    def __init__(self, params: Mapping[str, float | bool | int | str] | None = None,
                 fmu: Path | str | None = None, instance_name: str = "her",
                 logger: logging.Logger | Callable[[int, str, str], None] | None = None,
                 debug_logging: bool = False) -> None:
        self.component: int | None = None
        self.fmu: FMU2Slave | FMU2Model | None = None
        self._failed = False
        self.fmu_file = Path(fmu) if fmu is not None else fmu_path()
        self._unpacked = unpack(self.fmu_file)
        md = self.model_description = self._unpacked.model_description
        if getattr(md, self.interface) is None:
            kind = {"coSimulation": "co-simulation", "modelExchange": "Model Exchange"}[self.interface]
            raise FMUError(f"{self.fmu_file} does not implement FMI 2.0 {kind}")
        self.instance_name = instance_name
        self.log: collections.deque[tuple[int, str, str]] = collections.deque(maxlen=_LOG_KEEP)
        self._nlog = 0
        self._user_logger = logger
        self._debug_logging = debug_logging
        # name -> (value reference, type); all variables, and the parameters apart
        self.variables = {v.name: v for v in md.modelVariables}
        self._vr = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
        self.parameter_names = [v.name for v in md.modelVariables if v.causality == "parameter"]
        self.input_names = [v.name for v in md.modelVariables if v.causality == "input"]
        self._params = self._convert_params(params or {})

    def _instantiate(self) -> None:
        """Load the library and call fmi2Instantiate (the FMI 2.0 specifics of the life cycle)."""
        md, unpacked = self.model_description, self._unpacked
        self.fmu = self._fmpy_class(guid=md.guid, unzipDirectory=str(unpacked.directory),
                                    modelIdentifier=getattr(md, self.interface).modelIdentifier,
                                    instanceName=self.instance_name)
        f = self._f = self.fmu._functions
        self._id, self._callbacks = fmi2_callbacks(self._make_sink())
        self.fmu.callbacks = self._callbacks  # keep alive with the FMU object

        resources = (unpacked.directory / "resources").as_uri()
        n0 = self._nlog
        comp = f["fmi2Instantiate"](self.instance_name.encode(), self._fmi_type, md.guid.encode(),
                                    resources.encode(), ctypes.byref(self._callbacks), 0,
                                    1 if self._debug_logging else 0)
        if not comp:
            self._release()
            raise FMUError(self._message("fmi2Instantiate", None, n0), "fmi2Instantiate", None,
                           self._since(n0))
        self.component = comp
        self.fmu.component = comp
        self._finalizer = weakref.finalize(self, FMUInstance._free, f, comp, self.fmu, self._id)

    @property
    def functions(self) -> dict[str, Any]:
        """The FMU library's FMI functions by name (fmpy's typed ctypes functions)."""
        return self._f

    # ----------------------------------------------------------------------------------------------
    # logging and errors

    def _make_sink(self) -> Callable[[int, str, str], None]:
        log = self.log
        user = self._user_logger
        ref = weakref.ref(self)

        def sink(status: int, category: str, message: str) -> None:
            log.append((status, category, message))
            me = ref()
            if me is not None:
                me._nlog += 1
            if user is None:
                return
            if isinstance(user, logging.Logger):
                level = {0: logging.DEBUG, 1: logging.WARNING, 2: logging.WARNING}.get(status, logging.ERROR)
                user.log(level, "[%s] %s", category, message)
            else:
                user(status, category, message)

        return sink

    def _since(self, n0: int) -> list[str]:
        k = min(self._nlog - n0, len(self.log))
        return [m for _, _, m in list(self.log)[len(self.log) - k:]] if k > 0 else []

    def _message(self, fname: str, status: int | None, n0: int) -> str:
        msgs = self._since(n0)
        label = f" ({_STATUS[status]})" if status is not None and 0 <= status < len(_STATUS) else ""
        detail = "; ".join(msgs[-5:]) if msgs else "the FMU logged no message"
        return f"{self.instance_name}: {fname} failed{label}: {detail}"

    def _check(self, fname: str, status: int, n0: int) -> int:
        if status >= self._raise_from:
            self._failed = True
            raise FMUError(self._message(fname, status, n0), fname, status, self._since(n0))
        return status

    def _call(self, fname: str, *args: Any) -> int:
        n0 = self._nlog
        return self._check(fname, self._f[fname](self.component, *args), n0)

    @property
    def log_count(self) -> int:
        """How many messages the FMU has logged so far (:attr:`log` keeps the last 50)."""
        return self._nlog

    def messages_since(self, count: int) -> list[str]:
        """The messages logged after :attr:`log_count` was ``count`` (at most the last 50).

        Parameters
        ----------
        count : int
            An earlier value of :attr:`log_count`.

        Returns
        -------
        list of str
            The messages, oldest first.
        """
        return self._since(count)

    # ----------------------------------------------------------------------------------------------
    # parameters and variables

    def _convert_params(self, params: Mapping[str, Any]) -> dict[str, tuple[int, str, Any]]:
        out: dict[str, tuple[int, str, Any]] = {}
        for name, value in params.items():
            v = self.variables.get(name)
            if v is None or v.causality not in ("parameter", "input"):
                raise ParameterError(f"unknown parameter {name!r} (known: {', '.join(self.parameter_names)})")
            if v.causality == "parameter" and v.variability not in ("fixed", "tunable"):
                raise ParameterError(f"parameter {name!r} is {v.variability}: it cannot be set")
            out[name] = (v.valueReference, v.type, convert_value(name, v.type, value))
        return out

    def _set_value(self, vr: int, typ: str, value: Any) -> None:
        vrs = (ctypes.c_uint * 1)(vr)
        if typ == "Real":
            self._call("fmi2SetReal", vrs, 1, (ctypes.c_double * 1)(value))
        elif typ in ("Integer", "Enumeration"):
            self._call("fmi2SetInteger", vrs, 1, (ctypes.c_int * 1)(value))
        elif typ == "Boolean":
            self._call("fmi2SetBoolean", vrs, 1, (ctypes.c_int * 1)(1 if value else 0))
        else:
            self._call("fmi2SetString", vrs, 1, (ctypes.c_char_p * 1)(value.encode("utf-8")))

    def _set_params(self) -> None:
        for name, (vr, typ, value) in self._params.items():
            try:
                self._set_value(vr, typ, value)
            except FMUError as exc:
                raise FMUError(f"parameter {name}={value!r} refused: {exc}", exc.function, exc.status,
                               exc.log) from None

    def get(self, name: str) -> float | int | bool | str:
        """Current value of any variable by name (parameter, calculated parameter, input or output)."""
        try:
            vr, typ = self._vr[name]
        except KeyError:
            raise ParameterError(f"unknown variable {name!r}") from None
        vrs = (ctypes.c_uint * 1)(vr)
        if typ == "Real":
            val: Any = (ctypes.c_double * 1)()
            self._call("fmi2GetReal", vrs, 1, val)
            return float(val[0])
        if typ in ("Integer", "Enumeration"):
            val = (ctypes.c_int * 1)()
            self._call("fmi2GetInteger", vrs, 1, val)
            return int(val[0])
        if typ == "Boolean":
            val = (ctypes.c_int * 1)()
            self._call("fmi2GetBoolean", vrs, 1, val)
            return bool(val[0])
        val = (ctypes.c_char_p * 1)()
        self._call("fmi2GetString", vrs, 1, val)
        return (val[0] or b"").decode("utf-8")

    @property
    def parameters(self) -> dict[str, Any]:
        """The parameter values given to the constructor (converted to the FMU's types)."""
        return {name: value for name, (_, _, value) in self._params.items()}

    # ----------------------------------------------------------------------------------------------
    # life cycle

    @staticmethod
    def _free(functions: dict, component: int, library: FMU2Slave | FMU2Model, ident: int) -> None:
        try:
            functions["fmi2FreeInstance"](component)
        finally:
            try:
                library.freeLibrary()
            finally:
                drop_log_route(ident)

    def _release(self) -> None:
        drop_log_route(self._id)
        if self.fmu is not None:
            self.fmu.freeLibrary()
            self.fmu = None

    def close(self) -> None:
        """Terminate (when possible) and free the instance; idempotent."""
        if self.component is None:
            return
        if not self._failed:
            self._f["fmi2Terminate"](self.component)
        self.component = None
        self._finalizer()

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Plant(FMUInstance):
    """One Co-Simulation instance of the HER plant FMU, initialised and ready to step.

    Parameters
    ----------
    params : Mapping[str, float | bool | int | str] | None
        Start values of parameters by FMU name (``"m"``, ``"terrain.kind"``, ...). Strings are
        converted to the variable's type, so ``{"m": "130"}`` works (for ``--set NAME=VALUE``).
    fmu : Path | str | None
        The FMU file; default :func:`her_cosim.fmu.fmu_path` (builds it when needed, honours
        ``HER_FMU``).
    instance_name : str
        FMI instance name (appears in the FMU's log messages).
    logger : logging.Logger | Callable[[int, str, str], None] | None
        Receives every message the FMU logs: a :class:`logging.Logger` (level from the FMI status)
        or a callable ``(status, category, message)``. The last messages are always kept in
        :attr:`log`.
    debug_logging : bool
        Passed as ``loggingOn`` to fmi2Instantiate (all categories).

    Raises
    ------
    ParameterError
        An unknown parameter name, or a value that cannot be converted to the variable's type.
    FMUError
        The FMU refused a value or failed to initialise; the message holds what the FMU logged.
    """

    interface = "coSimulation"
    _fmpy_class = FMU2Slave
    _fmi_type = 1

    def __init__(self, params: Mapping[str, float | bool | int | str] | None = None,
                 fmu: Path | str | None = None, instance_name: str = "her",
                 logger: logging.Logger | Callable[[int, str, str], None] | None = None,
                 debug_logging: bool = False) -> None:
        super().__init__(params, fmu, instance_name, logger, debug_logging)
        md = self.model_description
        real_out = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        bool_out = [v for v in md.modelVariables if v.causality == "output" and v.type == "Boolean"]
        other = [v.name for v in md.modelVariables
                 if v.causality == "output" and v.type not in ("Real", "Boolean")]
        if other:
            raise FMUError(f"outputs of a type Plant does not read: {other}")
        self._out_real_names = [v.name for v in real_out]
        self._out_bool_names = [v.name for v in bool_out]
        self.output_names: list[str] = self._out_real_names + self._out_bool_names
        self._nr, self._nb = len(real_out), len(bool_out)
        self._out_real_vr = (ctypes.c_uint * self._nr)(*[v.valueReference for v in real_out])
        self._out_real = (ctypes.c_double * self._nr)()
        self._out_bool_vr = (ctypes.c_uint * self._nb)(*[v.valueReference for v in bool_out])
        self._out_bool = (ctypes.c_int * self._nb)()
        self._flag_index = {n: i for i, n in enumerate(self._out_bool_names)
                            if n in ("flipped", "end_of_terrain")}
        for name in ("T1", "T2"):
            if self._vr.get(name, (None, None))[1] != "Real":
                raise FMUError(f"the FMU has no Real input {name!r}")
        self._torque_vr = (ctypes.c_uint * 2)(self._vr["T1"][0], self._vr["T2"][0])
        self._torque = (ctypes.c_double * 2)()
        self._one_vr = (ctypes.c_uint * 1)()

        self._instantiate()
        f = self._f
        self._fDoStep = _raw(f["fmi2DoStep"], _RAW_DO_STEP)
        self._fSetReal = _raw(f["fmi2SetReal"], _RAW_ARRAY_CALL)
        self._fGetReal = _raw(f["fmi2GetReal"], _RAW_ARRAY_CALL)
        self._fGetBoolean = _raw(f["fmi2GetBoolean"], _RAW_ARRAY_CALL)
        self._torque_vr_p = ctypes.addressof(self._torque_vr)
        self._torque_p = ctypes.addressof(self._torque)
        self._out_real_vr_p = ctypes.addressof(self._out_real_vr)
        self._out_real_p = ctypes.addressof(self._out_real)
        self._out_bool_vr_p = ctypes.addressof(self._out_bool_vr)
        self._out_bool_p = ctypes.addressof(self._out_bool)
        try:
            self._initialize()
        except BaseException:
            self.close()
            raise

    def _initialize(self) -> None:
        self._failed = False
        self.time = 0.0
        self.terminated = False
        self.end_reason: str | None = None
        self._torque[0] = self._torque[1] = 0.0
        # setupExperiment(toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime)
        self._call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
        self._set_params()
        self._call("fmi2EnterInitializationMode")
        self._call("fmi2ExitInitializationMode")

    # ----------------------------------------------------------------------------------------------
    # stepping

    def set_torques(self, T1: float, T2: float) -> None:
        """Set the rear and front motor torques (N.m), held until the next call."""
        t = self._torque
        t[0] = T1
        t[1] = T2
        n0 = self._nlog
        status = self._fSetReal(self.component, self._torque_vr_p, 2, self._torque_p)
        if status >= fmi2Error:
            self._check("fmi2SetReal(T1, T2)", status, n0)

    def step(self, h: float) -> bool:
        """Advance by one communication step.

        Parameters
        ----------
        h : float
            Communication step (s), > 0.

        Returns
        -------
        bool
            True when the step was taken; False when the run cannot go on (the FMU returned
            fmi2Discard: :attr:`terminated` is set and :attr:`end_reason` says why).
        """
        if self.terminated:
            return False
        n0 = self._nlog
        status = self._fDoStep(self.component, self.time, h, 0)
        if status < fmi2Discard:
            self.time += h
            return True
        if status == fmi2Discard:
            self._on_discard()
            return False
        self._check("fmi2DoStep", status, n0)
        return False  # not reached

    def _on_discard(self) -> None:
        term = ctypes.c_int(0)
        if self._f["fmi2GetBooleanStatus"](self.component, fmi2Terminated, ctypes.byref(term)) < fmi2Error:
            self.terminated = bool(term.value)
        else:
            self.terminated = True
        last = ctypes.c_double(self.time)
        if self._f["fmi2GetRealStatus"](self.component, fmi2LastSuccessfulTime, ctypes.byref(last)) == 0:
            if math.isfinite(last.value) and last.value >= self.time:
                self.time = last.value  # the last valid sub-step inside the discarded step
        self.terminated = True  # a discarded step is not retried: the run is over
        self._fGetBoolean(self.component, self._out_bool_vr_p, self._nb, self._out_bool_p)
        reason = "discard"
        for name in ("flipped", "end_of_terrain"):
            i = self._flag_index.get(name)
            if i is not None and self._out_bool[i]:
                reason = name
                break
        if reason == "discard":  # flags not raised: the FMU's discard message names the reason
            text = " ".join(m for st, _, m in list(self.log)[-3:] if st == fmi2Discard).lower()
            if "flip" in text:
                reason = "flipped"
            elif "end of the terrain" in text or "end_of_terrain" in text:
                reason = "end_of_terrain"
        self.end_reason = reason

    def run(self, t_end: float, h: float = 1e-3) -> bool:
        """Step with the current torques until ``t_end`` (s); False when the run ended early."""
        n = int(round((t_end - self.time) / h))
        for _ in range(n):
            if not self.step(h):
                return False
        return True

    # ----------------------------------------------------------------------------------------------
    # reading

    def outputs(self) -> dict[str, float]:
        """All outputs by name: Real outputs, then Boolean ones as 0.0/1.0 (see :attr:`output_names`)."""
        n0 = self._nlog
        s = self._fGetReal(self.component, self._out_real_vr_p, self._nr, self._out_real_p)
        if s >= fmi2Error:
            self._check("fmi2GetReal(outputs)", s, n0)
        s = self._fGetBoolean(self.component, self._out_bool_vr_p, self._nb, self._out_bool_p)
        if s >= fmi2Error:
            self._check("fmi2GetBoolean(outputs)", s, n0)
        values = self._out_real[:]
        values.extend([1.0 if b else 0.0 for b in self._out_bool])
        return dict(zip(self.output_names, values))

    def output_values(self) -> list[float]:
        """The outputs as a list in :attr:`output_names` order (cheaper than :meth:`outputs`)."""
        self._fGetReal(self.component, self._out_real_vr_p, self._nr, self._out_real_p)
        self._fGetBoolean(self.component, self._out_bool_vr_p, self._nb, self._out_bool_p)
        values = self._out_real[:]
        values.extend([1.0 if b else 0.0 for b in self._out_bool])
        return values

    def reader(self, names: Sequence[str]) -> Callable[[], dict[str, float]]:
        """A fast reader of a few outputs, for a controller that declares what it measures.

        Parameters
        ----------
        names : sequence of str
            Output names (docs/signals.md).

        Returns
        -------
        callable
            ``read() -> dict[str, float]`` with just those outputs (Boolean ones as 0.0/1.0), read with two
            FMI calls into preallocated arrays.

        Raises
        ------
        ParameterError
            A name that is not an output of the FMU.
        """
        unknown = [n for n in names if n not in self.output_names]
        if unknown:
            raise ParameterError(f"not an output of the FMU: {', '.join(unknown)}")
        real = [n for n in names if self._vr[n][1] == "Real"]
        boolean = [n for n in names if self._vr[n][1] == "Boolean"]
        r_vr = (ctypes.c_uint * max(1, len(real)))(*[self._vr[n][0] for n in real])
        r_val = (ctypes.c_double * max(1, len(real)))()
        b_vr = (ctypes.c_uint * max(1, len(boolean)))(*[self._vr[n][0] for n in boolean])
        b_val = (ctypes.c_int * max(1, len(boolean)))()
        r_vr_p, r_val_p = ctypes.addressof(r_vr), ctypes.addressof(r_val)
        b_vr_p, b_val_p = ctypes.addressof(b_vr), ctypes.addressof(b_val)
        nr, nb = len(real), len(boolean)
        get_real, get_bool, comp = self._fGetReal, self._fGetBoolean, self.component
        def read(_keep: tuple = (r_vr, b_vr)) -> dict[str, float]:  # _keep: the arrays behind r_vr_p, b_vr_p
            n0 = self._nlog
            status = get_real(comp, r_vr_p, nr, r_val_p)
            if status >= fmi2Error:
                self._check("fmi2GetReal(measurement)", status, n0)
            values = dict(zip(real, r_val[:nr]))
            if nb:
                status = get_bool(comp, b_vr_p, nb, b_val_p)
                if status >= fmi2Error:
                    self._check("fmi2GetBoolean(measurement)", status, n0)
                for name, b in zip(boolean, b_val[:nb]):
                    values[name] = 1.0 if b else 0.0
            return values

        return read

    def values_reader(self, names: Sequence[str]) -> Callable[[], Sequence[Any]]:
        """Like :meth:`reader`, but ``read()`` returns the values as a sequence in ``names`` order
        (Boolean ones as the FMU's 0/1 ints): no dictionary, for a master's hot path.

        Raises
        ------
        ParameterError
            A name that is not an output of the FMU.
        """
        unknown = [n for n in names if n not in self.output_names]
        if unknown:
            raise ParameterError(f"not an output of the FMU: {', '.join(unknown)}")
        real = [n for n in names if self._vr[n][1] == "Real"]
        boolean = [n for n in names if self._vr[n][1] == "Boolean"]
        nr, nb = len(real), len(boolean)

        class Values(ctypes.Structure):  # the FMU fills the Real values, then the Boolean ones
            _fields_ = [("real", ctypes.c_double * max(1, nr)), ("boolean", ctypes.c_int * max(1, nb))]

        values = Values()
        unpack = struct.Struct(f"{max(1, nr)}d{max(1, nb)}i").unpack_from
        position = {n: i for i, n in enumerate(real)} | {n: max(1, nr) + i for i, n in enumerate(boolean)}
        index = [position[n] for n in names]
        order = operator.itemgetter(*index) if len(index) > 1 else (lambda v, i=index[0]: (v[i],))
        r_vr = (ctypes.c_uint * max(1, nr))(*[self._vr[n][0] for n in real])
        b_vr = (ctypes.c_uint * max(1, nb))(*[self._vr[n][0] for n in boolean])
        r_val = ctypes.c_void_p(ctypes.addressof(values) + Values.real.offset)
        b_val = ctypes.c_void_p(ctypes.addressof(values) + Values.boolean.offset)
        n_real, n_bool = ctypes.c_size_t(nr), ctypes.c_size_t(nb)
        get_real, get_bool = self._untyped("fmi2GetReal"), self._untyped("fmi2GetBoolean")
        comp, check = ctypes.c_void_p(self.component), self._check

        def read() -> Sequence[Any]:
            n0 = self._nlog
            status = get_real(comp, r_vr, n_real, r_val)
            if status >= fmi2Error:
                check("fmi2GetReal(measurement)", status, n0)
            if nb:
                status = get_bool(comp, b_vr, n_bool, b_val)
                if status >= fmi2Error:
                    check("fmi2GetBoolean(measurement)", status, n0)
            return order(unpack(values))

        read.arrays = (values, r_vr, b_vr)  # what the pointers point into lives as long as read
        return read

    def stepper(self) -> Callable[..., bool]:
        """A master's hot path: ``advance(T1, T2, h, real_address=0, bool_address=0) -> bool`` does
        :meth:`set_torques`, then (with addresses) :meth:`outputs_into`, then :meth:`step`: the same FMI
        calls in the same order, from one Python call.
        """
        torque, torque_vr, two = self._torque, self._torque_vr, ctypes.c_size_t(2)
        out_vr, out_bvr = self._out_real_vr, self._out_bool_vr
        n_real, n_bool = ctypes.c_size_t(self._nr), ctypes.c_size_t(self._nb)
        real_ptr, bool_ptr = ctypes.c_void_p(), ctypes.c_void_p()
        set_real, get_real = self._untyped("fmi2SetReal"), self._untyped("fmi2GetReal")
        get_bool, do_step = self._untyped("fmi2GetBoolean"), self._untyped("fmi2DoStep")
        comp, check = ctypes.c_void_p(self.component), self._check
        now, step = ctypes.c_double(), ctypes.c_double()  # doStep's currentCommunicationPoint and h

        def advance(T1: float, T2: float, h: float, real_address: int = 0, bool_address: int = 0) -> bool:
            torque[0] = T1
            torque[1] = T2
            n0 = self._nlog
            status = set_real(comp, torque_vr, two, torque)
            if status >= fmi2Error:
                check("fmi2SetReal(T1, T2)", status, n0)
            if real_address:
                real_ptr.value = real_address
                bool_ptr.value = bool_address
                status = get_real(comp, out_vr, n_real, real_ptr)
                if status >= fmi2Error:
                    check("fmi2GetReal(outputs)", status, n0)
                status = get_bool(comp, out_bvr, n_bool, bool_ptr)
                if status >= fmi2Error:
                    check("fmi2GetBoolean(outputs)", status, n0)
            if self.terminated:
                return False
            now.value = self.time
            step.value = h
            status = do_step(comp, now, step, 0)
            if status < fmi2Discard:
                self.time += h
                return True
            if status == fmi2Discard:
                self._on_discard()
                return False
            check("fmi2DoStep", status, n0)
            return False  # not reached

        return advance

    def _untyped(self, name: str) -> Any:
        """The FMU function ``name`` without argument types (returning int): called with ctypes objects
        (c_void_p, c_double, c_size_t, arrays) and small ints (fmi2Boolean) only, which skips the
        per-argument conversion of typed prototypes."""
        return _UNTYPED(ctypes.cast(self._f[name], ctypes.c_void_p).value)

    @property
    def output_counts(self) -> tuple[int, int]:
        """``(n_real, n_bool)``: :attr:`output_names` holds the Real outputs first, then the Boolean ones."""
        return self._nr, self._nb

    def outputs_into(self, real_address: int, bool_address: int) -> None:
        """Low-level read for masters: no Python objects are made.

        Parameters
        ----------
        real_address : int
            Address of ``n_real`` contiguous C doubles (:attr:`output_counts`) that receive the Real
            outputs in :attr:`output_names` order, e.g. ``array.ctypes.data`` of a float64 numpy row.
        bool_address : int
            Address of ``n_bool`` contiguous C ints (fmi2Boolean) that receive the Boolean outputs.

        Raises
        ------
        FMUError
            The FMU returned fmi2Error or worse.
        """
        n0 = self._nlog
        s = self._fGetReal(self.component, self._out_real_vr_p, self._nr, real_address)
        if s >= fmi2Error:
            self._check("fmi2GetReal(outputs)", s, n0)
        s = self._fGetBoolean(self.component, self._out_bool_vr_p, self._nb, bool_address)
        if s >= fmi2Error:
            self._check("fmi2GetBoolean(outputs)", s, n0)

    # ----------------------------------------------------------------------------------------------
    # FMU state

    def get_state(self) -> PlantState:
        """Save the FMU state (fmi2GetFMUstate); free it with :meth:`free_state`."""
        handle = fmi2FMUstate()
        self._call("fmi2GetFMUstate", ctypes.byref(handle))
        return PlantState(handle, self.time, self.terminated, self.end_reason)

    def set_state(self, state: PlantState) -> None:
        """Restore a state saved by :meth:`get_state` (of this or another instance of the same FMU)."""
        self._call("fmi2SetFMUstate", state.handle)
        self.time, self.terminated, self.end_reason = state.time, state.terminated, state.end_reason

    def free_state(self, state: PlantState) -> None:
        """Release a saved state."""
        if state.handle:
            self._call("fmi2FreeFMUstate", ctypes.byref(state.handle))
            state.handle = fmi2FMUstate()

    def serialize(self) -> bytes:
        """The current state as bytes: a 18-byte header (time, end flags) then the FMU's serialized state."""
        st = self.get_state()
        try:
            size = ctypes.c_size_t()
            self._call("fmi2SerializedFMUstateSize", st.handle, ctypes.byref(size))
            buf = ctypes.create_string_buffer(size.value)
            self._call("fmi2SerializeFMUstate", st.handle, buf, size)
            body = buf.raw
        finally:
            self.free_state(st)
        code = END_REASONS.index(self.end_reason) + 1 if self.end_reason else 0
        return _HEADER.pack(_MAGIC, self.time, int(self.terminated), code) + body

    def deserialize(self, data: bytes) -> None:
        """Restore a state produced by :meth:`serialize` (of this or another instance)."""
        if len(data) < _HEADER.size or data[:8] != _MAGIC:
            raise FMUError("deserialize: not a Plant state (bad header)", "deserialize")
        _, time, terminated, code = _HEADER.unpack_from(data)
        body = data[_HEADER.size:]
        buf = ctypes.create_string_buffer(body, len(body))
        handle = fmi2FMUstate()
        self._call("fmi2DeSerializeFMUstate", buf, len(body), ctypes.byref(handle))
        try:
            self._call("fmi2SetFMUstate", handle)
        finally:
            self._f["fmi2FreeFMUstate"](self.component, ctypes.byref(handle))
        self.time, self.terminated = time, bool(terminated)
        self.end_reason = END_REASONS[code - 1] if code else None

    def reset(self) -> None:
        """fmi2Reset, then the constructor's parameters again and a new initialisation at t = 0."""
        self._call("fmi2Reset")
        self._initialize()

    def __enter__(self) -> Plant:
        return self

    def __repr__(self) -> str:
        state = "closed" if self.component is None else f"t={self.time:g} s"
        return f"<Plant {self.instance_name!r} {self.fmu_file.name} {state}>"


