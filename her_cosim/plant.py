"""The HER plant FMU as a Python object: one Co-Simulation instance (FMI 2.0 or 3.0).

:class:`Plant` is built on :class:`her_cosim.instance.FMUInstance` (the base it shares with
:class:`her_cosim.model_exchange.ModelExchangePlant`). The hot path (:meth:`Plant.set_torques`,
:meth:`Plant.step`, :meth:`Plant.outputs`) calls the FMU's C functions directly with preallocated
ctypes arrays through prototypes whose pointer arguments are ``c_void_p`` (fmpy's typed prototypes
check every argument on each call, about 1 us per call); masters read the outputs straight into
their record buffers with :meth:`Plant.outputs_into`. What differs between FMI 2.0 and 3.0 is in
:mod:`her_cosim.fmi_standard`.
"""

from __future__ import annotations

import ctypes
import logging
import math
import operator
import struct
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fmpy.fmi2 import (
    fmi2Discard,
    fmi2Error,
    fmi2FMUstate,
)

from .errors import FMUError, ParameterError
from .instance import FMUInstance, convert_value, drop_log_route, fmi2_callbacks

__all__ = ["Plant", "FMUInstance", "PlantState", "END_REASONS", "convert_value", "fmi2_callbacks",
           "drop_log_route"]

#: Values of :attr:`Plant.end_reason` (``None`` while the run can go on).
END_REASONS = ("flipped", "end_of_terrain", "discard")

#: Prototype of the hot-path FMI 2.0 callers (:meth:`Plant._untyped`): no argument types, an int
#: result, and the GIL kept during the call. A call takes about a microsecond; releasing the GIL and
#: taking it back cost a sizeable share of that, and the FMU's logger callback takes the GIL again
#: from the same thread.
_HOT = ctypes.PYFUNCTYPE(ctypes.c_int)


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

    def __init__(self, params: Mapping[str, float | bool | int | str] | None = None,
                 fmu: Path | str | None = None, instance_name: str = "her",
                 logger: logging.Logger | Callable[[int, str, str], None] | None = None,
                 debug_logging: bool = False) -> None:
        super().__init__(params, fmu, instance_name, logger, debug_logging)
        md = self.model_description
        typ = self._std.type_of
        real_out = [v for v in md.modelVariables if v.causality == "output" and typ(v) == "Real"]
        bool_out = [v for v in md.modelVariables if v.causality == "output" and typ(v) == "Boolean"]
        other = [v.name for v in md.modelVariables
                 if v.causality == "output" and typ(v) not in ("Real", "Boolean")]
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
        f, std = self._f, self._std
        self._step_out = std.step_outputs()
        self._fDoStep = std.hot(f, "do_step", out=self._step_out)
        self._fSetReal = std.hot(f, "set_real")
        self._fGetReal = std.hot(f, "get_real")
        self._fGetBoolean = std.hot(f, "get_boolean")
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
        if self._std.version == 2:
            # setupExperiment(toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime)
            self._call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
            self._set_params()
            self._call("fmi2EnterInitializationMode")
        else:  # parameters before the experiment (fmi3EnterInitializationMode takes its settings)
            self._set_params()
            self._std.start(self._call)
        self._call(self._std.names["exit_init"])

    # ----------------------------------------------------------------------------------------------
    # stepping

    def set_torques(self, T1: float, T2: float) -> None:
        """Set the rear and front motor torques, held until the next call.

        Parameters
        ----------
        T1, T2 : float
            Rear / front motor torques (N.m).

        Raises
        ------
        FMUError
            The FMU refused the values (fmi2Error or worse).
        """
        t = self._torque
        t[0] = T1
        t[1] = T2
        n0 = self._nlog
        status = self._fSetReal(self.component, self._torque_vr_p, 2, self._torque_p)
        if status >= fmi2Error:
            self._check("fmi2SetReal(T1, T2)", status, n0)

    @property
    def can_interpolate_inputs(self) -> bool:
        """Whether the FMU takes torque derivatives (FMI 2.0 ``canInterpolateInputs``; FMI 3.0 has
        no input derivatives)."""
        cs = self.model_description.coSimulation
        return self._std.version == 2 and bool(getattr(cs, "canInterpolateInputs", False))

    def set_torque_derivatives(self, derivatives: Sequence[tuple[float, float]]) -> None:
        """Set the torques' time derivatives for the next steps (fmi2SetRealInputDerivatives): over
        a step from t0 the plant applies ``T_i + sum_k d_k,i (t - t0)^k / k!``; call after
        :meth:`set_torques`, which resets them to zero.

        Parameters
        ----------
        derivatives : sequence of (float, float)
            ``(dT1, dT2)`` of order 1, 2, ... (N.m/s^k), at most 3 orders.

        Raises
        ------
        FMUError
            The FMU refused them (an order above 3, a non-finite value, a plant model other than
            the paper's).
        """
        n = 2 * len(derivatives)
        if not n:
            return
        vr = (ctypes.c_uint * n)(*[self._torque_vr[j % 2] for j in range(n)])
        order = (ctypes.c_int * n)(*[j // 2 + 1 for j in range(n)])
        value = (ctypes.c_double * n)(*[float(d[j % 2]) for d in derivatives for j in (0, 1)])
        self._call("fmi2SetRealInputDerivatives", vr, n, order, value)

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
        _, last = self._std.step_end(self._f, self.component, self._step_out)
        if last is not None and math.isfinite(last) and last >= self.time:
            self.time = last  # the last valid sub-step inside the discarded step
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
        """Step with the current torques until ``t_end``.

        Parameters
        ----------
        t_end : float
            End time (s).
        h : float
            Communication step (s).

        Returns
        -------
        bool
            False when the run ended early (see :attr:`end_reason`).
        """
        n = int(round((t_end - self.time) / h))
        for _ in range(n):
            if not self.step(h):
                return False
        return True

    # ----------------------------------------------------------------------------------------------
    # reading

    def outputs(self) -> dict[str, float]:
        """All outputs by name.

        Returns
        -------
        dict[str, float]
            Real outputs, then Boolean ones as 0.0/1.0 (:attr:`output_names` order), SI units.

        Raises
        ------
        FMUError
            The FMU returned fmi2Error or worse.
        """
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
        """The outputs as a list (cheaper than :meth:`outputs`; no status check).

        Returns
        -------
        list[float]
            Values in :attr:`output_names` order, Booleans as 0.0/1.0.
        """
        self._fGetReal(self.component, self._out_real_vr_p, self._nr, self._out_real_p)
        self._fGetBoolean(self.component, self._out_bool_vr_p, self._nb, self._out_bool_p)
        values = self._out_real[:]
        values.extend([1.0 if b else 0.0 for b in self._out_bool])
        return values

    def _split_outputs(self, names: Sequence[str]) -> tuple[list[str], list[str]]:
        """``names`` split into the Real outputs and the Boolean ones (each in ``names`` order).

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
        return real, boolean

    def reader(self, names: Sequence[str]) -> Callable[[], dict[str, float]]:
        """A fast reader of a few outputs, for a controller that declares what it measures.

        Parameters
        ----------
        names : sequence of str
            Output names (docs/signals.md).

        Returns
        -------
        callable
            ``read() -> dict[str, float]`` with just those outputs (Boolean ones as 0.0/1.0), read
            with two FMI calls into preallocated arrays.

        Raises
        ------
        ParameterError
            A name that is not an output of the FMU.
        """
        real, boolean = self._split_outputs(names)
        r_vr = (ctypes.c_uint * max(1, len(real)))(*[self._vr[n][0] for n in real])
        r_val = (ctypes.c_double * max(1, len(real)))()
        b_vr = (ctypes.c_uint * max(1, len(boolean)))(*[self._vr[n][0] for n in boolean])
        b_val = (ctypes.c_int * max(1, len(boolean)))()
        r_vr_p, r_val_p = ctypes.addressof(r_vr), ctypes.addressof(r_val)
        b_vr_p, b_val_p = ctypes.addressof(b_vr), ctypes.addressof(b_val)
        nr, nb = len(real), len(boolean)
        get_real, get_bool, comp = self._fGetReal, self._fGetBoolean, self.component
        # _keep: the arrays behind r_vr_p, b_vr_p
        def read(_keep: tuple = (r_vr, b_vr)) -> dict[str, float]:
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
        """Like :meth:`reader`, without a dictionary: for a master's hot path.

        Parameters
        ----------
        names : sequence of str
            Output names (docs/signals.md).

        Returns
        -------
        callable
            ``read() -> sequence`` of the values in ``names`` order (Boolean ones as the FMU's 0/1
            ints); valid while the plant is open.

        Raises
        ------
        ParameterError
            A name that is not an output of the FMU.
        """
        get_real, r_vr, n_real, r_val, get_bool, b_vr, n_bool, b_val, nb, values, unpack, order = (
            self._values_calls(names))
        comp, check = self._component_arg(), self._check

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

        return read

    def _values_calls(self, names: Sequence[str]) -> tuple[Any, ...]:
        """The untyped fmi2GetReal/fmi2GetBoolean callers and their prebuilt ctypes arguments that
        read ``names`` into one structure; ``order(unpack(structure))`` gives the values in
        ``names`` order.

        Returns ``(get_real, real_vrs, n_real, real_ptr, get_bool, bool_vrs, n_bool, bool_ptr,
        nb, structure, unpack, order)``; ``nb`` is the number of Boolean names (0: skip the
        call).

        Raises
        ------
        ParameterError
            A name that is not an output of the FMU.
        """
        real, boolean = self._split_outputs(names)
        nr, nb = len(real), len(boolean)

        class Values(ctypes.Structure):  # the FMU fills the Real values, then the Boolean ones
            _fields_ = [("real", ctypes.c_double * max(1, nr)),
                        ("boolean", ctypes.c_int * max(1, nb))]

        values = Values()
        unpack = struct.Struct(f"{max(1, nr)}d{max(1, nb)}i").unpack_from
        position = {n: i for i, n in enumerate(real)} | {n: max(1, nr) + i for i,
                                                         n in enumerate(boolean)}
        index = [position[n] for n in names]
        order = operator.itemgetter(*index) if len(index) > 1 else (lambda v, i=index[0]: (v[i],))
        r_vr = self._ref((ctypes.c_uint * max(1, nr))(*[self._vr[n][0] for n in real]))
        b_vr = self._ref((ctypes.c_uint * max(1, nb))(*[self._vr[n][0] for n in boolean]))
        r_val = self._ref(values, Values.real.offset)
        b_val = self._ref(values, Values.boolean.offset)
        return (self._untyped("get_real"), r_vr, self._size(nr), r_val,
                self._untyped("get_boolean"), b_vr, self._size(nb), b_val, nb, values,
                unpack, order)

    def stepper(self, names: Sequence[str] | None = None) -> Callable[..., Any]:
        """A master's hot path: set torques, record the outputs and step, from one Python call.

        Parameters
        ----------
        names : sequence of str, optional
            Outputs to read after the step (the next controller inputs, as :meth:`values_reader`).

        Returns
        -------
        callable
            ``advance(T1, T2, h, real_address=0, bool_address=0)`` makes the FMI calls of
            :meth:`set_torques`, then (with addresses) :meth:`outputs_into`, then :meth:`step`, in
            that order, and returns what :meth:`step` returns. With ``names``, a step taken is
            followed by the calls of :meth:`values_reader`'s ``read`` and ``advance`` returns the
            values it read, or None when the step was not taken. Valid while the plant is open.

        Raises
        ------
        ParameterError
            A name that is not an output of the FMU.
        """
        torque, two = self._torque, self._size(2)
        torque_ref, torque_vr = self._ref(torque), self._ref(self._torque_vr)
        out_vr, out_bvr = self._ref(self._out_real_vr), self._ref(self._out_bool_vr)
        n_real, n_bool = self._size(self._nr), self._size(self._nb)
        real_ptr, bool_ptr = ctypes.c_void_p(), ctypes.c_void_p()
        set_real, get_real = self._untyped("set_real"), self._untyped("get_real")
        get_bool, do_step = self._untyped("get_boolean"), self._untyped("do_step")
        comp, check = self._component_arg(), self._check
        now, step = ctypes.c_double(), ctypes.c_double()  # doStep's currentCommunicationPoint and h
        reading = names is not None
        if reading:
            _, m_vr, m_real, m_val, _, m_bvr, m_bool, m_bval, m_nb, values, unpack, order = (
                self._values_calls(names))
        stopped = None if reading else False

        def advance(T1: float, T2: float, h: float, real_address: int = 0,
                    bool_address: int = 0) -> Any:
            torque[0] = T1
            torque[1] = T2
            n0 = self._nlog
            status = set_real(comp, torque_vr, two, torque_ref)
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
                return stopped
            now.value = self.time
            step.value = h
            status = do_step(comp, now, step, 0)
            if status < fmi2Discard:
                self.time += h
                if not reading:
                    return True
                n0 = self._nlog
                status = get_real(comp, m_vr, m_real, m_val)
                if status >= fmi2Error:
                    check("fmi2GetReal(measurement)", status, n0)
                if m_nb:
                    status = get_bool(comp, m_bvr, m_bool, m_bval)
                    if status >= fmi2Error:
                        check("fmi2GetBoolean(measurement)", status, n0)
                return order(unpack(values))
            if status == fmi2Discard:
                self._on_discard()
                return stopped
            check("fmi2DoStep", status, n0)
            return stopped  # not reached

        return advance

    def _ref(self, obj: Any, offset: int = 0) -> Any:
        """A pointer to ``obj``'s buffer plus ``offset`` bytes for the :meth:`_untyped` callers: for
        FMI 2.0 a prebuilt ``ctypes.byref`` (passed as is, where a ctypes instance is converted on
        every call), which keeps ``obj`` alive. For the FMI 3.0 wrappers an array itself, otherwise
        a ``c_void_p`` (the caller keeps ``obj``)."""
        if self._std.version == 2:
            return ctypes.byref(obj, offset)
        if isinstance(obj, ctypes.Array) and not offset:
            return obj
        return ctypes.c_void_p(ctypes.addressof(obj) + offset)

    def _size(self, n: int) -> Any:
        """The count ``n`` (size_t) for the :meth:`_untyped` callers: for FMI 2.0 the argument
        that ``c_size_t.from_param(n)`` builds, passed as is on every call; a ``c_size_t`` for the
        FMI 3.0 wrappers."""
        return ctypes.c_size_t.from_param(n) if self._std.version == 2 else ctypes.c_size_t(n)

    def _component_arg(self) -> Any:
        """The instance's fmi2Component for the :meth:`_untyped` callers (as :meth:`_ref`: a
        reference to the byte at that address for FMI 2.0)."""
        if self._std.version == 2:
            return ctypes.byref(ctypes.c_char.from_address(self.component))
        return ctypes.c_void_p(self.component)

    def _untyped(self, role: str) -> Any:
        """The FMU function of ``role`` (:meth:`her_cosim.fmi_standard.Standard.hot`) without
        argument types (returning int): called with ctypes objects (c_void_p, c_double, arrays,
        byref, ``from_param`` arguments) and small ints (fmi2Boolean) only, which skips the
        per-argument conversion of typed prototypes. FMI 2.0: through :data:`_HOT`, which keeps
        the GIL."""
        if self._std.version == 2:
            f = self._f[self._std.names[role]]
            return _HOT(ctypes.cast(f, ctypes.c_void_p).value)
        return self._std.hot(self._f, role, typed=False, out=self._step_out)

    @property
    def output_counts(self) -> tuple[int, int]:
        """``(n_real, n_bool)``: :attr:`output_names` holds the Real outputs first, then the Boolean
        ones."""
        return self._nr, self._nb

    def outputs_into(self, real_address: int, bool_address: int) -> None:
        """Low-level read for masters: no Python objects are made.

        Parameters
        ----------
        real_address : int
            Address of ``n_real`` contiguous C doubles (:attr:`output_counts`) that receive the Real
            outputs in :attr:`output_names` order, e.g. ``array.ctypes.data`` of a float64 numpy
            row.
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
        """Save the FMU state (fmi2GetFMUstate); free it with :meth:`free_state`.

        Returns
        -------
        PlantState
            The FMU's state handle with the master-side time and end flags.
        """
        handle = fmi2FMUstate()
        self._call(self._std.names["get_state"], ctypes.byref(handle))
        return PlantState(handle, self.time, self.terminated, self.end_reason)

    def set_state(self, state: PlantState) -> None:
        """Restore a saved state (fmi2SetFMUstate).

        Parameters
        ----------
        state : PlantState
            From :meth:`get_state` of this or another instance of the same FMU.
        """
        self._call(self._std.names["set_state"], state.handle)
        self.time, self.terminated, self.end_reason = state.time, state.terminated, state.end_reason

    def free_state(self, state: PlantState) -> None:
        """Release a saved state (fmi2FreeFMUstate); a freed state is left empty.

        Parameters
        ----------
        state : PlantState
            From :meth:`get_state`.
        """
        if state.handle:
            self._call(self._std.names["free_state"], ctypes.byref(state.handle))
            state.handle = fmi2FMUstate()

    def serialize(self) -> bytes:
        """The current state as bytes.

        Returns
        -------
        bytes
            An 18-byte header (magic, time, end flags), then the FMU's serialized state.
        """
        st = self.get_state()
        try:
            size = ctypes.c_size_t()
            self._call(self._std.names["state_size"], st.handle, ctypes.byref(size))
            buf = (self._std.byte_ctype * size.value)()
            self._call(self._std.names["serialize"], st.handle, buf, size)
            body = bytes(buf)
        finally:
            self.free_state(st)
        code = END_REASONS.index(self.end_reason) + 1 if self.end_reason else 0
        return _HEADER.pack(_MAGIC, self.time, int(self.terminated), code) + body

    def deserialize(self, data: bytes) -> None:
        """Restore a state produced by :meth:`serialize` (of this or another instance).

        Parameters
        ----------
        data : bytes
            The bytes :meth:`serialize` returned.

        Raises
        ------
        FMUError
            Not a Plant state (bad header), or the FMU refused the serialized state.
        """
        if len(data) < _HEADER.size or data[:8] != _MAGIC:
            raise FMUError("deserialize: not a Plant state (bad header)", "deserialize")
        _, time, terminated, code = _HEADER.unpack_from(data)
        body = data[_HEADER.size:]
        buf = (self._std.byte_ctype * len(body)).from_buffer_copy(body)
        handle = fmi2FMUstate()
        names = self._std.names
        self._call(names["deserialize"], buf, len(body), ctypes.byref(handle))
        try:
            self._call(names["set_state"], handle)
        finally:
            self._f[names["free_state"]](self.component, ctypes.byref(handle))
        self.time, self.terminated = time, bool(terminated)
        self.end_reason = END_REASONS[code - 1] if code else None

    def reset(self) -> None:
        """fmi2Reset, then the constructor's parameters again and a new initialisation at t = 0."""
        self._call(self._std.names["reset"])
        self._initialize()

    def __enter__(self) -> Plant:
        return self

    def __repr__(self) -> str:
        state = "closed" if self.component is None else f"t={self.time:g} s"
        return f"<Plant {self.instance_name!r} {self.fmu_file.name} {state}>"


