"""The instance base shared by the Co-Simulation and Model Exchange plants (FMI 2.0 and 3.0).

:class:`FMUInstance` extracts the FMU (:func:`her_cosim.fmu.unpack`), loads its library, routes its
log messages to the instance (:func:`fmi2_callbacks`), converts and sets parameters
(:func:`convert_value`), reads variables by name and frees the instance; what differs between
FMI 2.0 and 3.0 is in :mod:`her_cosim.fmi_standard`. :class:`her_cosim.plant.Plant` and
:class:`her_cosim.model_exchange.ModelExchangePlant` are built on it.
"""

from __future__ import annotations

import collections
import ctypes
import itertools
import logging
import shutil
import weakref
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import fmpy
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Error,
)

from .errors import FMUError, ParameterError
from .fmi_standard import LOG_MESSAGE_CALLBACK, standard_of
from .fmu import fmu_path, temp_dir, unpack

__all__ = ["FMUInstance", "convert_value", "fmi2_callbacks", "drop_log_route"]

_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
_LOG_KEEP = 50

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


def _py_logger3(env, status, category, message) -> None:  # pragma: no cover - C call
    _py_logger(env, None, status, category, message)


_LOGGER = fmi2CallbackLoggerTYPE(_py_logger)
_LOGGER3 = LOG_MESSAGE_CALLBACK(_py_logger3)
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
    """Forget the sink of a :func:`fmi2_callbacks` route (after fmi2FreeInstance).

    Parameters
    ----------
    ident : int
        The route's id.
    """
    _sinks.pop(ident, None)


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
    #: Statuses from this one up raise :class:`FMUError` in :meth:`_call`.
    _raise_from = fmi2Error

    def __init__(self, params: Mapping[str, float | bool | int | str] | None = None,
                 fmu: Path | str | None = None, instance_name: str = "her",
                 logger: logging.Logger | Callable[[int, str, str], None] | None = None,
                 debug_logging: bool = False) -> None:
        self.component: int | None = None
        self.fmu: Any = None  # fmpy's FMU2Slave, FMU2Model, FMU3Slave or FMU3Model
        self._failed = False
        self.fmu_file = Path(fmu) if fmu is not None else fmu_path()
        self._unpacked = unpack(self.fmu_file)
        md = self.model_description = self._unpacked.model_description
        self._std = standard_of(md)
        if getattr(md, self.interface) is None:
            kind = {"coSimulation": "co-simulation",
                    "modelExchange": "Model Exchange"}[self.interface]
            raise FMUError(f"{self.fmu_file} does not implement FMI {self._std.version}.0 {kind}")
        self.instance_name = instance_name
        self.log: collections.deque[tuple[int, str, str]] = collections.deque(maxlen=_LOG_KEEP)
        self._nlog = 0
        self._user_logger = logger
        self._debug_logging = debug_logging
        # name -> (value reference, type); all variables, and the parameters apart
        self.variables = {v.name: v for v in md.modelVariables}
        self._vr = {v.name: (v.valueReference, self._std.type_of(v)) for v in md.modelVariables}
        self.parameter_names = [v.name for v in md.modelVariables if v.causality == "parameter"]
        self.input_names = [v.name for v in md.modelVariables if v.causality == "input"]
        self._params = self._convert_params(params or {})

    def _instantiate(self) -> None:
        """Load the library and instantiate (the standard's specifics:
        :mod:`her_cosim.fmi_standard`)."""
        md, unpacked, std = self.model_description, self._unpacked, self._std
        self.fmu = std.fmpy_classes[self.interface](
            guid=md.guid, unzipDirectory=str(unpacked.directory),
            modelIdentifier=getattr(md, self.interface).modelIdentifier,
            instanceName=self.instance_name)
        f = self._f = self.fmu._functions
        if std.version == 2:
            self._id, self._callbacks = fmi2_callbacks(self._make_sink())
        else:
            self._id, self._callbacks = next(_ids), _LOGGER3
            _sinks[self._id] = self._make_sink()
        self.fmu.callbacks = self._callbacks  # keep alive with the FMU object
        n0 = self._nlog
        name = std.names["instantiate"]
        if std.version == 3 and self.interface == "modelExchange":
            name = "fmi3InstantiateModelExchange"
        comp = std.instantiate(f, self.instance_name, md.guid, unpacked.directory / "resources",
                               self.interface == "modelExchange", self._debug_logging, self._id,
                               self._callbacks)
        if not comp:
            self._release()
            raise FMUError(self._message(name, None, n0), name, None, self._since(n0))
        self.component = comp
        self.fmu.component = comp
        self._finalizer = weakref.finalize(self, FMUInstance._free, f, comp, self.fmu, self._id,
                                           std.names["free_instance"])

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
                level = {0: logging.DEBUG, 1: logging.WARNING,
                         2: logging.WARNING}.get(status, logging.ERROR)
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
                raise ParameterError(f"unknown parameter {name!r} (known: "
                                     f"{', '.join(self.parameter_names)})")
            if v.causality == "parameter" and v.variability not in ("fixed", "tunable"):
                raise ParameterError(f"parameter {name!r} is {v.variability}: it cannot be set")
            typ = self._std.type_of(v)
            out[name] = (v.valueReference, typ, convert_value(name, typ, value))
        return out

    def _set_value(self, vr: int, typ: str, value: Any) -> None:
        vrs = (ctypes.c_uint * 1)(vr)
        names, more = self._std.names, self._std.array_args(1)
        if typ == "Real":
            self._call(names["set_real"], vrs, 1, (ctypes.c_double * 1)(value), *more)
        elif typ in ("Integer", "Enumeration"):
            self._call(names["set_integer"], vrs, 1, (ctypes.c_int * 1)(value), *more)
        elif typ == "Boolean":
            self._call(names["set_boolean"], vrs, 1, (self._std.bool_ctype * 1)(1 if value else 0),
                       *more)
        else:
            self._call(names["set_string"], vrs, 1, (ctypes.c_char_p * 1)(value.encode("utf-8")),
                       *more)

    def _set_params(self) -> None:
        for name, (vr, typ, value) in self._params.items():
            try:
                self._set_value(vr, typ, value)
            except FMUError as exc:
                raise FMUError(f"parameter {name}={value!r} refused: {exc}", exc.function,
                               exc.status,
                               exc.log) from None

    def get(self, name: str) -> float | int | bool | str:
        """Current value of any variable by name (parameter, calculated parameter, input, output).

        Parameters
        ----------
        name : str
            The variable's name (docs/signals.md).

        Returns
        -------
        float, int, bool or str
            The value in the variable's FMI type (SI units).

        Raises
        ------
        ParameterError
            An unknown name.
        FMUError
            The FMU refused the read.
        """
        try:
            vr, typ = self._vr[name]
        except KeyError:
            raise ParameterError(f"unknown variable {name!r}") from None
        vrs = (ctypes.c_uint * 1)(vr)
        names, more = self._std.names, self._std.array_args(1)
        if typ == "Real":
            val: Any = (ctypes.c_double * 1)()
            self._call(names["get_real"], vrs, 1, val, *more)
            return float(val[0])
        if typ in ("Integer", "Enumeration"):
            val = (ctypes.c_int * 1)()
            self._call(names["get_integer"], vrs, 1, val, *more)
            return int(val[0])
        if typ == "Boolean":
            val = (self._std.bool_ctype * 1)()
            self._call(names["get_boolean"], vrs, 1, val, *more)
            return bool(val[0])
        val = (ctypes.c_char_p * 1)()
        self._call(names["get_string"], vrs, 1, val, *more)
        return (val[0] or b"").decode("utf-8")

    @property
    def parameters(self) -> dict[str, Any]:
        """The parameter values given to the constructor (converted to the FMU's types)."""
        return {name: value for name, (_, _, value) in self._params.items()}

    # ----------------------------------------------------------------------------------------------
    # life cycle

    @staticmethod
    def _free(functions: dict, component: int, library: Any, ident: int,
              free_instance: str = "fmi2FreeInstance") -> None:
        try:
            functions[free_instance](component)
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
            self._f[self._std.names["terminate"]](self.component)
        self.component = None
        self._finalizer()

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
