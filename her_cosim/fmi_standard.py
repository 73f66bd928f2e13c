"""What differs between FMI 2.0 and FMI 3.0 for :class:`her_cosim.plant.FMUInstance`, in one place.

:func:`standard_of` picks :data:`FMI2` or :data:`FMI3` from a model description. Each gives the C
function names by role, the C types of Boolean values and FMU states, the instantiation, the start
of the initialization, the hot-path callers of the array functions and of DoStep, and how a
discarded step reports its end. Variable types are reported in FMI 2.0 spelling (``Real``,
``Integer``,
``Boolean``, ``String``) for both standards.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from fmpy.fmi2 import FMU2Model, FMU2Slave, fmi2LastSuccessfulTime, fmi2Terminated
from fmpy.fmi3 import FMU3Model, FMU3Slave, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback

__all__ = ["Standard", "FMI2", "FMI3", "standard_of"]

_ARRAY4 = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p
)
_ARRAY5 = ctypes.CFUNCTYPE(
    ctypes.c_int,
    ctypes.c_void_p,
    ctypes.c_void_p,
    ctypes.c_size_t,
    ctypes.c_void_p,
    ctypes.c_size_t,
)
_DO_STEP2 = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int
)
_UNTYPED = ctypes.CFUNCTYPE(ctypes.c_int)
_DO_STEP3 = ctypes.CFUNCTYPE(
    ctypes.c_int,
    ctypes.c_void_p,
    ctypes.c_double,
    ctypes.c_double,
    ctypes.c_bool,
    ctypes.c_void_p,
    ctypes.c_void_p,
    ctypes.c_void_p,
    ctypes.c_void_p,
)


def _raw(function: Any, prototype: Any) -> Any:
    """``function`` (a ctypes function of the FMU's library) called through ``prototype``."""
    return prototype(ctypes.cast(function, ctypes.c_void_p).value)


@dataclass(frozen=True)
class Standard:
    """The FMI-version specifics (see the module docstring); use :data:`FMI2` or :data:`FMI3`."""

    version: int
    #: C function name by role: get_real, set_real, ..., do_step, get_state, ..., free_instance.
    names: dict[str, str]
    #: fmpy's classes that load the library, by interface attribute.
    fmpy_classes: dict[str, Any]
    #: ctypes type of one Boolean value and of one byte of a serialized FMU state.
    bool_ctype: Any
    byte_ctype: Any
    #: model-description type name -> FMI 2.0 spelling.
    type_names: dict[str, str] = field(default_factory=dict)

    def type_of(self, variable: Any) -> str:
        """The variable's type in FMI 2.0 spelling (Float64: Real, Int32: Integer).

        Parameters
        ----------
        variable : fmpy.model_description.ModelVariable
            A variable.

        Returns
        -------
        str
            ``Real``, ``Integer``, ``Boolean``, ``String`` or ``Enumeration``.
        """
        return self.type_names.get(variable.type, variable.type)

    def step_outputs(self) -> Any:
        """Buffers for DoStep's output arguments (FMI 3.0; None for FMI 2.0), one per
        instance.

        Returns
        -------
        object or None
            The buffers (passed to :meth:`hot` and :meth:`step_end`).
        """
        if self.version == 2:
            return None
        return _StepOutputs()

    def hot(
        self, functions: dict, role: str, typed: bool = True, out: Any = None
    ) -> Callable[..., int]:
        """A fast caller with the FMI 2.0 signature of ``role``.

        Array roles take ``(component, vr, n, values)``, Boolean values as C ints (fmi2Boolean) for
        both standards; ``do_step`` takes ``(component, t, h, noSetFMUStatePriorToCurrentPoint)``.
        FMI 2.0: the C function itself (``typed``: pointer arguments declared ``c_void_p``;
        otherwise no argument types, for callers that pass ctypes objects only). FMI 3.0: a wrapper
        that passes
        ``nValues``, converts Boolean values, and gives DoStep the output buffers ``out``
        (:meth:`step_outputs`).

        Parameters
        ----------
        functions : dict
            The library's FMI functions by name.
        role : str
            ``"get_real"``, ``"get_boolean"``, ``"set_real"``, ``"do_step"``, ...
        typed : bool
            FMI 2.0: declare the pointer arguments ``c_void_p``.
        out : Any, optional
            FMI 3.0 DoStep output buffers.

        Returns
        -------
        callable
            The caller; it returns the FMI status.
        """
        f = functions[self.names[role]]
        if self.version == 2:
            if not typed:
                return _UNTYPED(ctypes.cast(f, ctypes.c_void_p).value)
            return _raw(f, _DO_STEP2 if role == "do_step" else _ARRAY4)
        if role == "do_step":
            step = _raw(f, _DO_STEP3)
            return lambda c, t, h, _no_set=0: step(c, t, h, False, *out.addresses)
        raw = _raw(f, _ARRAY5)
        if role not in ("get_boolean", "set_boolean"):
            return lambda c, vr, n, values: raw(c, vr, n, values, n)
        buffer: list[Any] = [(ctypes.c_bool * 64)()]
        reading = role == "get_boolean"

        def boolean(c: Any, vr: Any, n: Any, values: Any) -> int:
            k = n.value if isinstance(n, ctypes.c_size_t) else int(n)
            if len(buffer[0]) < k:
                buffer[0] = (ctypes.c_bool * k)()
            bools = buffer[0]
            ints = (ctypes.c_int * max(1, k)).from_address(_address(values))
            if not reading:
                bools[:k] = [bool(v) for v in ints[:k]]
            status = raw(c, vr, k, bools, k)
            if reading:
                ints[:k] = [int(b) for b in bools[:k]]
            return status

        return boolean

    def array_args(self, n: int) -> tuple[int, ...]:
        """Arguments after ``(component, vr, n, values)`` of fmpy's array functions (nValues).

        Parameters
        ----------
        n : int
            Number of values.

        Returns
        -------
        tuple of int
            ``()`` for FMI 2.0, ``(n,)`` for FMI 3.0.
        """
        return () if self.version == 2 else (n,)

    def instantiate(
        self,
        functions: dict,
        name: str,
        token: str,
        resources: Any,
        model_exchange: bool,
        logging_on: bool,
        env: int,
        callbacks: Any,
    ) -> int:
        """Call the standard's instantiate function; returns the component (0 on failure).

        Parameters
        ----------
        resources : pathlib.Path
            The unpacked FMU's ``resources`` folder.
        env : int
            The instance environment (routes log messages, see
            :func:`her_cosim.plant.fmi2_callbacks`).
        callbacks : Any
            FMI 2.0: the callback structure; FMI 3.0: the log message callback.

        Returns
        -------
        int
            The component pointer, 0 when instantiation failed.
        """
        if self.version == 2:
            return functions["fmi2Instantiate"](
                name.encode(),
                0 if model_exchange else 1,
                token.encode(),
                resources.as_uri().encode(),
                ctypes.byref(callbacks),
                0,
                1 if logging_on else 0,
            )
        path = (str(resources) + "/").encode()
        if model_exchange:
            return functions["fmi3InstantiateModelExchange"](
                name.encode(), token.encode(), path, False, logging_on, env, callbacks
            )
        return functions["fmi3InstantiateCoSimulation"](
            name.encode(),
            token.encode(),
            path,
            False,
            logging_on,
            False,
            False,
            None,
            0,
            env,
            callbacks,
            fmi3IntermediateUpdateCallback(),
        )

    def start(self, call: Callable[..., int]) -> None:
        """Set up the experiment (start 0, no stop time), enter initialization mode via ``call``.

        Parameters
        ----------
        call : callable
            ``call(fname, *args)``: the instance's checked FMI call.
        """
        if self.version == 2:
            call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
            call("fmi2EnterInitializationMode")
        else:
            call("fmi3EnterInitializationMode", False, 0.0, 0.0, False, 0.0)

    def step_end(
        self, functions: dict, component: int, out: Any
    ) -> tuple[bool | None, float | None]:
        """After a discarded step: ``(terminated, last successful time)``; None where unknown.

        Parameters
        ----------
        functions : dict
            The library's FMI functions by name.
        component : int
            The instance.
        out : object or None
            The DoStep output buffers (:meth:`step_outputs`).

        Returns
        -------
        terminated : bool or None
            Whether the FMU asks to terminate.
        last_time : float or None
            The last successful time (s).
        """
        if self.version == 2:
            term = ctypes.c_int(0)
            terminated = None
            if functions["fmi2GetBooleanStatus"](component, fmi2Terminated, ctypes.byref(term)) < 3:
                terminated = bool(term.value)
            last = ctypes.c_double()
            got = (
                functions["fmi2GetRealStatus"](
                    component, fmi2LastSuccessfulTime, ctypes.byref(last)
                )
                == 0
            )
            return terminated, (last.value if got else None)
        return bool(out.flags[1]), out.last.value


class _StepOutputs:
    """fmi3DoStep's eventHandlingNeeded, terminateSimulation, earlyReturn and lastSuccessfulTime."""

    def __init__(self) -> None:
        self.flags = (ctypes.c_bool * 3)()
        self.last = ctypes.c_double()
        size = ctypes.sizeof(ctypes.c_bool)
        base = ctypes.addressof(self.flags)
        self.addresses = (base, base + size, base + 2 * size, ctypes.addressof(self.last))


def _address(values: Any) -> int:
    """The address behind a ctypes array, c_void_p or int."""
    if isinstance(values, int):
        return values
    if isinstance(values, ctypes.c_void_p):
        return values.value or 0
    return ctypes.addressof(values)


FMI2 = Standard(
    version=2,
    names={
        "get_real": "fmi2GetReal",
        "get_integer": "fmi2GetInteger",
        "get_boolean": "fmi2GetBoolean",
        "get_string": "fmi2GetString",
        "set_real": "fmi2SetReal",
        "set_integer": "fmi2SetInteger",
        "set_boolean": "fmi2SetBoolean",
        "set_string": "fmi2SetString",
        "do_step": "fmi2DoStep",
        "exit_init": "fmi2ExitInitializationMode",
        "terminate": "fmi2Terminate",
        "reset": "fmi2Reset",
        "free_instance": "fmi2FreeInstance",
        "instantiate": "fmi2Instantiate",
        "get_state": "fmi2GetFMUstate",
        "set_state": "fmi2SetFMUstate",
        "free_state": "fmi2FreeFMUstate",
        "state_size": "fmi2SerializedFMUstateSize",
        "serialize": "fmi2SerializeFMUstate",
        "deserialize": "fmi2DeSerializeFMUstate",
    },
    fmpy_classes={"coSimulation": FMU2Slave, "modelExchange": FMU2Model},
    bool_ctype=ctypes.c_int,
    byte_ctype=ctypes.c_char,
)

FMI3 = Standard(
    version=3,
    names={
        "get_real": "fmi3GetFloat64",
        "get_integer": "fmi3GetInt32",
        "get_boolean": "fmi3GetBoolean",
        "get_string": "fmi3GetString",
        "set_real": "fmi3SetFloat64",
        "set_integer": "fmi3SetInt32",
        "set_boolean": "fmi3SetBoolean",
        "set_string": "fmi3SetString",
        "do_step": "fmi3DoStep",
        "exit_init": "fmi3ExitInitializationMode",
        "terminate": "fmi3Terminate",
        "reset": "fmi3Reset",
        "free_instance": "fmi3FreeInstance",
        "instantiate": "fmi3InstantiateCoSimulation",
        "get_state": "fmi3GetFMUState",
        "set_state": "fmi3SetFMUState",
        "free_state": "fmi3FreeFMUState",
        "state_size": "fmi3SerializedFMUStateSize",
        "serialize": "fmi3SerializeFMUState",
        "deserialize": "fmi3DeserializeFMUState",
    },
    fmpy_classes={"coSimulation": FMU3Slave, "modelExchange": FMU3Model},
    bool_ctype=ctypes.c_bool,
    byte_ctype=ctypes.c_uint8,
    type_names={"Float64": "Real", "Int32": "Integer"},
)

#: The FMI 3.0 log callback type (instanceEnvironment, status, category, message).
LOG_MESSAGE_CALLBACK = fmi3LogMessageCallback


def standard_of(model_description: Any) -> Standard:
    """:data:`FMI3` for a model description with ``fmiVersion`` 3.x, else :data:`FMI2`.

    Parameters
    ----------
    model_description : fmpy.model_description.ModelDescription
        The FMU's model description.

    Returns
    -------
    Standard
        The standard's specifics.
    """
    return FMI3 if str(model_description.fmiVersion).startswith("3") else FMI2
