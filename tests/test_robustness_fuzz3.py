"""API fuzzer for the FMI 3.0 FMU: random call sequences against a Co-Simulation and a Model
Exchange instance of build/fmu/fmi3/HER.so (or ``$HER_FMU3``) through fmpy's ctypes functions.

A hypothesis state machine calls, in and out of order: the life cycle (fmi3EnterInitializationMode
with good and bad experiment times), get/set of Float64, Int32, Boolean and String with random value
references (valid, of the wrong type, out of range, the independent variable), nValues that do not
match, the types without variables (Float32, Int64, Binary, Clock), NaN/Inf/huge values, DoStep with
bad steps and communication points, the Model Exchange functions with good and bad array sizes, and
FMU states that are live, freed, foreign, of the other interface, serialized intact, truncated or
corrupted. Well-formed fmi3GetContinuousStateDerivatives and directional/adjoint derivative calls at
random states and inputs are frequent. The fuzzer keeps its own model of the FMI 3.0 state machines
(written from the standard) and checks after every call:

- the call returns OK, Warning, Discard or Error (never Fatal, never a crash);
- a call illegal in the current state returns fmi3Error and logs "illegal call";
- every Discard or Error comes with a message through the logger;
- a well-formed call returns OK (a step, derivatives or directional derivatives: OK or Discard) and
every
  Float64 read is finite; the adjoint derivative is the transposed directional one;
- after fmi3Reset, a well-formed run gives results bit-identical to a fresh instance's.

``HER_FUZZ_EXAMPLES`` (sequences, default 20) and ``HER_FUZZ_STEPS`` (rules per sequence, default
40) size the campaign, ``HER_FUZZ_CALLS`` repeats it until that many FMI calls were made: ``make
test`` runs the default,
``make fuzz`` at least 10^6 calls against the ASan FMU.
"""

from __future__ import annotations

import ctypes
import math
import os
import sys
from collections import Counter

import numpy as np
import pytest
from hypothesis import strategies as st
from hypothesis.stateful import initialize, rule

from her_cosim.fmu import fmu_path
from her_cosim.plant import FMUInstance, Plant

from fuzz_common import (
    DISCARD,
    ERR,
    ERROR,
    FATAL_STATE,
    INIT,
    INST,
    OK,
    SPECIAL,
    TERM,
    ContractMachine,
    FMUStateRules,
    Handle,
    SetRules,
    n_examples,
    run_campaign,
    tame,
    variables,
    vrs_strategy,
)
from robustness_log import record

EPS = sys.float_info.epsilon  # 2^-52


N_EXAMPLES = n_examples(20)  # 20 in make test: ~3000 calls
# : make fuzz: run sequences (HER_FUZZ_EXAMPLES at a time) until at least this many FMI calls were
# made.
MIN_CALLS = int(os.environ.get("HER_FUZZ_CALLS", "0"))

STEP, STEP_FAILED, EVENT, CONT = (
    "StepMode",
    "StepMode(discarded)",
    "EventMode",
    "ContinuousTimeMode",
)
ALL = {INST, INIT, STEP, STEP_FAILED, EVENT, CONT, TERM, ERR}
# FMI 3.0 state machines (standard, sections 3.2 and 4.2); StepMode after a discarded step only
# allows
# getters, FMU states, Terminate and Reset (the run ended or must be rolled back).
LEGAL = {
    "enter": {INST},
    "exit": {INIT},
    "terminate": {STEP, STEP_FAILED, EVENT, CONT},
    "reset": ALL,
    "get": {INIT, STEP, STEP_FAILED, TERM, ERR, EVENT, CONT},
    "set_float": {INST, INIT, STEP, EVENT, CONT},
    "set_other": {INST, INIT, STEP, EVENT},
    "state": ALL,
    "step": {STEP},
    "log": ALL,
    "enter_event": {EVENT, CONT},
    "update": {EVENT},
    "enter_cont": {EVENT},
    "completed": {CONT},
    "set_time": {EVENT, CONT},
    "set_states": {EVENT, CONT},
    "get_ders": {INIT, EVENT, CONT, TERM, ERR},
    "get_states": {INIT, EVENT, CONT, TERM, ERR},
    "nominals": {INST, INIT, EVENT, CONT, TERM, ERR},
    "number_of": ALL,
}
ME_ONLY = frozenset({
    "enter_event",
    "update",
    "enter_cont",
    "completed",
    "set_time",
    "set_states",
    "get_ders",
    "get_states",
    "nominals",
    "number_of",
})
STATES = ("x", "y", "alpha", "vx", "vy", "omega")


class ModelExchange3(FMUInstance):
    """An FMI 3.0 Model Exchange instance, initialised and in Continuous-Time Mode."""

    interface = "modelExchange"

    def __init__(self, fmu, instance_name: str) -> None:
        super().__init__({}, fmu, instance_name)
        self._instantiate()
        self._std.start(self._call)
        self._call("fmi3ExitInitializationMode")
        self._call("fmi3EnterContinuousTimeMode")


class Model:
    """What the fuzzer expects of one instance."""

    def __init__(self, me: bool) -> None:
        self.me = me
        self.phase = CONT if me else STEP
        self.time = 0.0
        self.stop = None
        self.ready = True

    def snapshot(self) -> tuple:
        return (self.phase, self.time, self.stop, self.ready)

    def restore(self, snap: tuple) -> None:
        self.phase, self.time, self.stop, self.ready = snap

    def reset(self) -> None:
        """After fmi3Reset."""
        self.phase, self.time, self.stop, self.ready = INST, 0.0, None, False


def make_machine(
    fmu,
    reference_cs: np.ndarray,
    reference_me: np.ndarray,
    reference_q0: np.ndarray,
    stats: Counter,
):
    variables_ = variables(fmu)
    typ = {"Float64": "Real", "Int32": "Integer"}
    vr_info = {v.valueReference: v for v in variables_}
    n_vars = max(vr_info) + 1
    vr_of = {v.name: v.valueReference for v in variables_}
    outputs_real = [
        v.valueReference for v in variables_ if v.causality == "output" and v.type == "Float64"
    ]
    t_vr = [vr_of["T1"], vr_of["T2"]]
    state_vr = [vr_of[s] for s in STATES]
    der_vr = [vr_of[f"der({s})"] for s in STATES]
    fmi3_type = {t: f for f, t in typ.items()}
    stats_ = stats

    def type_of(vr):
        v = vr_info.get(vr)
        return None if v is None else typ.get(v.type, v.type)

    def vrs_of(t):
        return vrs_strategy(variables_, fmi3_type.get(t, t))

    class FMI3Machine(SetRules, FMUStateRules, ContractMachine):
        """A CS instance (0), an ME instance (1) of the FMI 3.0 FMU, a pool of FMU state handles
        (a state is set only into an instance of the interface that made it)."""

        LEGAL = LEGAL
        ME_ONLY = ME_ONLY
        stats = stats_
        VR_INFO = vr_info
        STATE_FUNCTIONS = {"get": "fmi3GetFMUState", "set": "fmi3SetFMUState",
                           "free": "fmi3FreeFMUState", "size": "fmi3SerializedFMUStateSize",
                           "serialize": "fmi3SerializeFMUState",
                           "deserialize": "fmi3DeserializeFMUState"}
        BYTE = ctypes.c_uint8
        PREFIX = "fmi3"

        def _running_phase(self, i):
            return EVENT if self.models[i].me else STEP

        @initialize()
        def start(self) -> None:
            stats["sequences"] += 1
            self.plants = [
                Plant(fmu=fmu, instance_name="fuzz3-cs"),
                ModelExchange3(fmu, "fuzz3-me"),
            ]
            self.f = self.plants[0].functions
            self.models = [Model(False), Model(True)]
            self.handles: list[Handle] = []
            self.blobs: list[tuple[bytes, tuple, bool]] = []
            self.foreign = (ctypes.c_ubyte * 1)(0x5A)

        def _owner(self, i):
            """A state records whether the ME instance made it."""
            return self.models[i].me

        def _fits(self, i, h):
            return h.owner == self.models[i].me

        # ---- lifecycle
        # ----------------------------------------------------------------------------

        @rule(
            i=st.integers(0, 1),
            start=st.sampled_from([0.0, 0.0, 1.5, -2.0, math.nan, math.inf]),
            stop_defined=st.booleans(),
            stop=st.sampled_from([10.0, 1e9, 0.0, -1.0, math.nan]),
        )
        def enter(self, i, start, stop_defined, stop):
            m = self.models[i]
            good = math.isfinite(start) and (
                not stop_defined or (math.isfinite(stop) and stop >= start)
            )
            s = self.call(
                i,
                "fmi3EnterInitializationMode",
                False,
                0.0,
                start,
                stop_defined,
                stop,
                legal="enter",
                expect={OK} if good else {ERROR},
            )
            if s == OK:
                m.phase, m.time, m.stop = INIT, start, (stop if stop_defined else None)

        @rule(i=st.integers(0, 1))
        def reset_then_well_formed_run(self, i):
            """After fmi3Reset from any state, the usual sequence matches a fresh instance."""
            m = self.models[i]
            self.call(i, "fmi3Reset", legal="reset", expect={OK})
            assert self.call(i, "fmi3EnterInitializationMode", False, 0.0, 0.0, False, 0.0) == OK
            assert self.call(i, "fmi3ExitInitializationMode") == OK
            m.time, m.stop, m.ready = 0.0, None, True
            vr = (ctypes.c_uint * 2)(*t_vr)
            if m.me:
                assert self.call(i, "fmi3EnterContinuousTimeMode") == OK
                m.phase = CONT
                assert (
                    self.call(i, "fmi3SetFloat64", vr, 2, (ctypes.c_double * 2)(30.0, 30.0), 2)
                    == OK
                )
                dx = (ctypes.c_double * 6)()
                assert self.call(i, "fmi3GetContinuousStateDerivatives", dx, 6) == OK
                np.testing.assert_array_equal(np.array(dx[:]), reference_me)
            else:
                m.phase = STEP
                assert (
                    self.call(i, "fmi3SetFloat64", vr, 2, (ctypes.c_double * 2)(30.0, 30.0), 2)
                    == OK
                )
                out_vr = (ctypes.c_uint * len(outputs_real))(*outputs_real)
                out = (ctypes.c_double * len(outputs_real))()
                flags = [ctypes.c_bool() for _ in range(3)]
                last = ctypes.c_double()
                rows = []
                for k in range(len(reference_cs)):
                    assert (
                        self.call(
                            i,
                            "fmi3DoStep",
                            k * 2.0**-10,
                            2.0**-10,
                            True,
                            *[ctypes.byref(b) for b in flags],
                            ctypes.byref(last),
                        )
                        == OK
                    )
                    assert (
                        self.call(
                            i, "fmi3GetFloat64", out_vr, len(outputs_real), out, len(outputs_real)
                        )
                        == OK
                    )
                    rows.append(out[:])
                m.time = len(reference_cs) * 2.0**-10
                np.testing.assert_array_equal(np.array(rows), reference_cs)
            stats["recoveries after reset"] += 1

        # ---- variables
        # ----------------------------------------------------------------------------

        def _type_of(self, vr):
            return type_of(vr)

        @rule(
            i=st.integers(0, 1),
            vrs=vrs_of("Real"),
            data=st.data(),
            extra=st.sampled_from([0, 0, 0, 1]),
        )
        def set_float64(self, i, vrs, data, extra):
            values = []
            for vr in vrs:
                v = vr_info.get(vr)
                x = data.draw(st.sampled_from(SPECIAL) | st.floats(-1e4, 1e4))
                values.append(tame(v, x))
            good = (
                self._settable(i, vrs, "Real")
                and all(math.isfinite(x) for x in values)
                and extra == 0
            )
            if len(vrs) == 0:
                good = extra == 0
            s = self.call(
                i,
                "fmi3SetFloat64",
                (ctypes.c_uint * len(vrs))(*vrs),
                len(vrs),
                (ctypes.c_double * (len(vrs) + extra))(*values),
                len(vrs) + extra,
                legal="set_float",
                expect={OK} if good else {ERROR},
            )
            self._after_set(i, vrs, s)

        @rule(i=st.integers(0, 1), vrs=vrs_of("Integer"), data=st.data())
        def set_int32(self, i, vrs, data):
            values = [
                data.draw(st.sampled_from([-(2**31), -1, 0, 1, 2, 3, 4, 2**31 - 1])) for _ in vrs
            ]
            good = self._settable(i, vrs, "Integer") and all(1 <= x <= 3 for x in values)
            s = self.call(
                i,
                "fmi3SetInt32",
                (ctypes.c_uint * len(vrs))(*vrs),
                len(vrs),
                (ctypes.c_int32 * len(vrs))(*values),
                len(vrs),
                legal="set_other",
                expect={OK} if good else {ERROR},
            )
            self._after_set(i, vrs, s)

        @rule(i=st.integers(0, 1), vrs=vrs_of("Boolean"), data=st.data())
        def set_boolean(self, i, vrs, data):
            values = [data.draw(st.booleans()) for _ in vrs]
            good = self._settable(i, vrs, "Boolean")
            s = self.call(
                i,
                "fmi3SetBoolean",
                (ctypes.c_uint * len(vrs))(*vrs),
                len(vrs),
                (ctypes.c_bool * len(vrs))(*values),
                len(vrs),
                legal="set_other",
                expect={OK} if good else {ERROR},
            )
            self._after_set(i, vrs, s)

        @rule(i=st.integers(0, 1), vrs=vrs_of("String"), data=st.data())
        def set_string(self, i, vrs, data):
            values = [
                data.draw(
                    st.sampled_from(
                        [None, b"", b"nope.csv", b"rough_seed6.csv",
                         # the model names of docs/model.md
                         b"inertial", b"dc", b"burckhardt", b"janosi", b"massless", b"ideal",
                         b"coulomb", b"x" * 5000, b"%s%n%d.csv"]
                    )
                )
                for _ in vrs
            ]
            good = self._settable(i, vrs, "String") and all(x is not None for x in values)
            s = self.call(
                i,
                "fmi3SetString",
                (ctypes.c_uint * len(vrs))(*vrs),
                len(vrs),
                (ctypes.c_char_p * len(vrs))(*values),
                len(vrs),
                legal="set_other",
                expect={OK} if good else {ERROR},
            )
            self._after_set(i, vrs, s)

        @rule(
            i=st.integers(0, 1),
            t=st.sampled_from(["Real", "Integer", "Boolean", "String"]),
            data=st.data(),
            with_time=st.booleans(),
        )
        def get(self, i, t, data, with_time):
            vrs = data.draw(vrs_of(t))
            if with_time and t == "Real":
                vrs = vrs + [n_vars - 1]  # the independent variable (after the table)
            m = self.models[i]
            fname, ctype = {
                "Real": ("fmi3GetFloat64", ctypes.c_double),
                "Integer": ("fmi3GetInt32", ctypes.c_int32),
                "Boolean": ("fmi3GetBoolean", ctypes.c_bool),
                "String": ("fmi3GetString", ctypes.c_char_p),
            }[t]
            valid = all(type_of(vr) == t for vr in vrs)
            needs_plant = any(
                vr in vr_info
                and vr_info[vr].causality in ("output", "calculatedParameter", "local")
                for vr in vrs
            )
            if not valid:
                expect = {ERROR}
            elif needs_plant and not m.ready:
                expect = {OK, ERROR} if m.phase == INIT else {ERROR}
            else:
                expect = {OK}
            out = (ctype * max(len(vrs), 1))()
            s = self.call(
                i,
                fname,
                (ctypes.c_uint * len(vrs))(*vrs),
                len(vrs),
                out,
                len(vrs),
                legal="get",
                expect=expect,
            )
            if s == OK:
                if needs_plant:
                    m.ready = True
                if t == "Real":
                    vals = out[: len(vrs)]
                    assert all(math.isfinite(x) for x in vals), (
                        f"non-finite Float64 read: {dict(zip(vrs, vals))}"
                    )

        @rule(
            i=st.integers(0, 1),
            fn=st.sampled_from(["fmi3GetFloat32", "fmi3GetInt64", "fmi3GetUInt8", "fmi3SetUInt64"]),
            n=st.integers(0, 2),
        )
        def types_without_variables(self, i, fn, n):
            vrs = (ctypes.c_uint * max(n, 1))(*([0] * n))
            ctype = {
                "fmi3GetFloat32": ctypes.c_float,
                "fmi3GetInt64": ctypes.c_int64,
                "fmi3GetUInt8": ctypes.c_uint8,
                "fmi3SetUInt64": ctypes.c_uint64,
            }[fn]
            buf = (ctype * max(n, 1))()
            legal = "get" if "Get" in fn else "set_other"
            self.call(i, fn, vrs, n, buf, n, legal=legal, expect={OK} if n == 0 else {ERROR})

        @rule(i=st.integers(0, 1), which=st.sampled_from(["vr", "value"]))
        def null_arrays(self, i, which):
            vr = (ctypes.c_uint * 1)(0)
            val = (ctypes.c_double * 1)()
            args = (None, 1, val, 1) if which == "vr" else (vr, 1, None, 1)
            self.call(i, "fmi3GetFloat64", *args, legal="get", expect={ERROR})
            if self.models[i].phase != FATAL_STATE:
                self.call(i, "fmi3SetFloat64", *args, legal="set_float", expect={ERROR})

        # ---- Co-Simulation
        # ------------------------------------------------------------------------

        @rule(
            i=st.integers(0, 1),
            off=st.sampled_from([0.0, 0.0, 0.0, 1e-13, 1e-3, -1e-3, math.nan]),
            h=st.sampled_from([1e-3, 2.0**-10, 0.01, 0.05, 1e-300, 0.0, -1e-3, math.nan, math.inf]),
            T=st.sampled_from([None, (0.0, 0.0), (60.0, 60.0), (-200.0, 300.0), (1e6, -1e6)]),
            null_out=st.sampled_from([False, False, False, True]),
        )
        def step(self, i, off, h, T, null_out):
            m = self.models[i]
            if T is not None and self.legal(i, "set_float"):
                self.call(
                    i,
                    "fmi3SetFloat64",
                    (ctypes.c_uint * 2)(*t_vr),
                    2,
                    (ctypes.c_double * 2)(*T),
                    2,
                    expect={OK},
                )
            t = m.time + off
            tol = 1e-9 * max(1.0, abs(m.time))
            good = (
                math.isfinite(h)
                and h > 0
                and abs(t - m.time) <= tol
                and not null_out
                and (m.stop is None or t + h <= m.stop + 1e-9 * max(1.0, abs(m.stop)))
            )
            flags = [ctypes.c_bool(True) for _ in range(3)]
            last = ctypes.c_double(math.nan)
            ptrs = [ctypes.byref(b) for b in flags]
            if null_out:
                ptrs[1] = None
            s = self.call(
                i,
                "fmi3DoStep",
                t,
                h,
                True,
                *ptrs,
                ctypes.byref(last),
                legal="step",
                expect={OK, DISCARD} if good else {ERROR},
            )
            if s in (OK, DISCARD):
                assert not flags[0].value and not flags[2].value, (
                    "eventHandlingNeeded / earlyReturn"
                )
                assert math.isfinite(last.value) and m.time - 1e-12 <= last.value <= t + h + 1e-12
            if s == OK:
                assert not flags[1].value
                m.time = t + h
            elif s == DISCARD:
                m.phase = STEP_FAILED
                stats["discarded steps"] += 1

        @rule(data=st.data(), n=st.integers(1, 50))
        def well_formed_steps(self, data, n):
            """On the CS instance in Step Mode: n steps of 1 ms with random torques, each followed
            by a read of every Float64 output (all finite); a discard ends the run."""
            m = self.models[0]
            if m.phase != STEP:
                return
            out_vr = (ctypes.c_uint * len(outputs_real))(*outputs_real)
            out = (ctypes.c_double * len(outputs_real))()
            flags = [ctypes.c_bool() for _ in range(3)]
            last = ctypes.c_double()
            ptrs = [ctypes.byref(b) for b in flags] + [ctypes.byref(last)]
            for _ in range(n):
                T = (ctypes.c_double * 2)(
                    data.draw(st.floats(-400.0, 400.0)), data.draw(st.floats(-400.0, 400.0))
                )
                self.call(0, "fmi3SetFloat64", (ctypes.c_uint * 2)(*t_vr), 2, T, 2, expect={OK})
                h = 1e-3
                if m.stop is not None and m.time + h > m.stop:
                    return
                s = self.call(0, "fmi3DoStep", m.time, h, True, *ptrs, expect={OK, DISCARD})
                self.call(
                    0,
                    "fmi3GetFloat64",
                    out_vr,
                    len(outputs_real),
                    out,
                    len(outputs_real),
                    expect={OK},
                )
                assert all(math.isfinite(x) for x in out[: len(outputs_real)])
                if s == DISCARD:
                    m.phase = STEP_FAILED
                    stats["discarded steps"] += 1
                    return
                m.time += h
                stats["well-formed steps"] += 1

        # ---- Model Exchange
        # -----------------------------------------------------------------------

        @rule(
            i=st.integers(0, 1),
            fn=st.sampled_from(["fmi3EnterEventMode", "fmi3EnterContinuousTimeMode"]),
        )
        def modes(self, i, fn):
            key = "enter_event" if fn == "fmi3EnterEventMode" else "enter_cont"
            if self.call(i, fn, legal=key, expect={OK}) == OK:
                self.models[i].phase = EVENT if key == "enter_event" else CONT

        @rule(i=st.integers(0, 1), null=st.booleans())
        def update_discrete_states(self, i, null):
            b = [ctypes.c_bool() for _ in range(5)]
            nxt = ctypes.c_double()
            ptrs = [ctypes.byref(x) for x in b]
            if null:
                ptrs[2] = None
            self.call(
                i,
                "fmi3UpdateDiscreteStates",
                *ptrs,
                ctypes.byref(nxt),
                legal="update",
                expect={ERROR} if null else {OK},
            )

        @rule(i=st.integers(0, 1))
        def completed_integrator_step(self, i):
            enter, term = ctypes.c_bool(), ctypes.c_bool()
            self.call(
                i,
                "fmi3CompletedIntegratorStep",
                True,
                ctypes.byref(enter),
                ctypes.byref(term),
                legal="completed",
                expect={OK, DISCARD},
            )

        @rule(i=st.integers(0, 1), t=st.sampled_from([0.0, 0.5, 3.0, -1.0, math.nan, math.inf]))
        def set_time(self, i, t):
            s = self.call(
                i, "fmi3SetTime", t, legal="set_time", expect={OK} if math.isfinite(t) else {ERROR}
            )
            if s == OK:
                self.models[i].time = t

        @rule(i=st.integers(0, 1), n=st.sampled_from([6, 6, 6, 5, 7, 0]), data=st.data())
        def set_continuous_states(self, i, n, data):
            q = [
                data.draw(st.floats(-2.0, 2.0) | st.sampled_from(SPECIAL[:3]))
                for _ in range(max(n, 1))
            ]
            good = n == 6 and all(math.isfinite(x) for x in q[:6])
            self.call(
                i,
                "fmi3SetContinuousStates",
                (ctypes.c_double * max(n, 1))(*q),
                n,
                legal="set_states",
                expect={OK} if good else {ERROR},
            )

        @rule(
            i=st.integers(0, 1),
            n=st.sampled_from([6, 6, 6, 6, 5, 0]),
            null=st.sampled_from([False] * 5 + [True]),
            fn=st.sampled_from(
                [
                    "fmi3GetContinuousStateDerivatives",
                    "fmi3GetContinuousStateDerivatives",
                    "fmi3GetContinuousStates",
                    "fmi3GetNominalsOfContinuousStates",
                ]
            ),
        )
        def state_arrays(self, i, n, null, fn):
            m = self.models[i]
            key = {
                "fmi3GetContinuousStateDerivatives": "get_ders",
                "fmi3GetContinuousStates": "get_states",
                "fmi3GetNominalsOfContinuousStates": "nominals",
            }[fn]
            good = n == 6 and not null
            needs_plant = fn != "fmi3GetNominalsOfContinuousStates"
            if not good:
                expect = {ERROR}
            elif needs_plant and not m.ready:
                expect = {OK, DISCARD, ERROR} if m.phase == INIT else {ERROR}
            else:
                expect = {OK, DISCARD} if fn == "fmi3GetContinuousStateDerivatives" else {OK}
            out = (ctypes.c_double * 6)()
            s = self.call(i, fn, None if null else out, n, legal=key, expect=expect)
            if s == OK:
                if needs_plant:
                    m.ready = True
                assert all(math.isfinite(x) for x in out[:6])
                if key == "get_ders":
                    stats["well-formed derivative reads"] += 1

        @rule(
            i=st.integers(0, 1),
            data=st.data(),
            well_formed=st.sampled_from([True, True, True, False]),
        )
        def directional_derivatives(self, i, data, well_formed):
            """fmi3GetDirectionalDerivative and fmi3GetAdjointDerivative at the current point; a
            well-formed call's adjoint is the transposed directional product (the same
            central-difference columns)."""
            m = self.models[i]
            if well_formed:
                unknowns = data.draw(
                    st.lists(
                        st.sampled_from(der_vr + outputs_real[:8]),
                        min_size=1,
                        max_size=6,
                        unique=True,
                    )
                )
                knowns = data.draw(
                    st.lists(st.sampled_from(state_vr + t_vr), min_size=1, max_size=8, unique=True)
                )
                seed = [data.draw(st.floats(-2.0, 2.0)) for _ in knowns]
            else:
                unknowns = data.draw(st.lists(st.integers(0, n_vars + 2), min_size=0, max_size=3))
                knowns = data.draw(st.lists(st.integers(0, n_vars + 2), min_size=0, max_size=3))
                seed = [data.draw(st.sampled_from(SPECIAL + [1.0])) for _ in knowns]
            nu, nk = len(unknowns), len(knowns)
            uvr = (ctypes.c_uint * max(nu, 1))(*unknowns)
            kvr = (ctypes.c_uint * max(nk, 1))(*knowns)
            sens = (ctypes.c_double * max(nu, 1))()
            legal_here = m.phase in LEGAL["get"]
            if well_formed:
                ok = m.me and (m.ready or m.phase == INIT)
                expect = {OK, DISCARD} if ok else ({OK, DISCARD, ERROR} if m.me else {ERROR})
            else:
                expect = None  # only the general contract
            s = self.call(
                i,
                "fmi3GetDirectionalDerivative",
                uvr,
                nu,
                kvr,
                nk,
                (ctypes.c_double * max(nk, 1))(*seed),
                nk,
                sens,
                nu,
                legal="get",
                expect=expect,
            )
            if not (well_formed and s == OK and legal_here):
                return
            m.ready = True
            stats["well-formed directional derivatives"] += 1
            directional = np.array(sens[:nu])
            # adjoint with seed e_u for each unknown gives row u of J (restricted to the knowns)
            J = np.empty((nu, nk))
            for u in range(nu):
                e = (ctypes.c_double * nu)(*[1.0 if k == u else 0.0 for k in range(nu)])
                row = (ctypes.c_double * nk)()
                s = self.call(
                    i,
                    "fmi3GetAdjointDerivative",
                    uvr,
                    nu,
                    kvr,
                    nk,
                    e,
                    nu,
                    row,
                    nk,
                    legal="get",
                    expect={OK, DISCARD},
                )
                if s != OK:
                    return
                J[u] = row[:nk]
            stats["well-formed adjoint derivatives"] += nu
            np.testing.assert_allclose(
                J @ np.array(seed),
                directional,
                rtol=1e-9,
                atol=1e-9 * (1.0 + float(np.max(np.abs(J)))),
            )

        @rule(data=st.data(), n=st.integers(1, 4))
        def well_formed_me_evaluations(self, data, n):
            """On the ME instance (recovered by a reset first when it cannot evaluate): n points
            near the initial state with random torques, each with
            fmi3GetContinuousStateDerivatives and the full directional Jacobian (6 x 8)."""
            m = self.models[1]
            if m.phase not in (EVENT, CONT) or not m.ready:
                self.reset_then_well_formed_run(1)
            for _ in range(n):
                q = reference_q0 + np.array([data.draw(st.floats(-0.2, 0.2)) for _ in range(6)])
                T = [data.draw(st.floats(-400.0, 400.0)) for _ in range(2)]
                self.call(1, "fmi3SetContinuousStates", (ctypes.c_double * 6)(*q), 6, expect={OK})
                self.call(
                    1,
                    "fmi3SetFloat64",
                    (ctypes.c_uint * 2)(*t_vr),
                    2,
                    (ctypes.c_double * 2)(*T),
                    2,
                    expect={OK},
                )
                dx = (ctypes.c_double * 6)()
                if (
                    self.call(1, "fmi3GetContinuousStateDerivatives", dx, 6, expect={OK, DISCARD})
                    == OK
                ):
                    stats["well-formed derivative reads"] += 1
                    assert all(math.isfinite(x) for x in dx[:6])
                uvr = (ctypes.c_uint * 6)(*der_vr)
                kvr = (ctypes.c_uint * 8)(*(state_vr + t_vr))
                col = (ctypes.c_double * 6)()
                for k in range(8):
                    seed = (ctypes.c_double * 8)(*[1.0 if j == k else 0.0 for j in range(8)])
                    if (
                        self.call(
                            1,
                            "fmi3GetDirectionalDerivative",
                            uvr,
                            6,
                            kvr,
                            8,
                            seed,
                            8,
                            col,
                            6,
                            expect={OK, DISCARD},
                        )
                        == OK
                    ):
                        stats["well-formed directional derivatives"] += 1
                        if k in (3, 4, 5):  # der(x, y, alpha) / d(vx, vy, omega) = 1
                            # The FMU returns seed / w * (f+ - f-): for an identity column
                            # (1 / w) * w, two roundings of <= 2^-53 each from 1 (a fuzz
                            # run found 1 - 2^-53).
                            assert abs(col[k - 3] - 1.0) <= EPS, col[k - 3]

        @rule(
            i=st.integers(0, 1),
            fn=st.sampled_from(
                ["fmi3GetNumberOfContinuousStates", "fmi3GetNumberOfEventIndicators"]
            ),
        )
        def number_of(self, i, fn):
            n = ctypes.c_size_t(99)
            if self.call(i, fn, ctypes.byref(n), legal="number_of", expect={OK}) == OK:
                assert n.value == (6 if fn == "fmi3GetNumberOfContinuousStates" else 13)

        @rule(
            i=st.integers(0, 1),
            fn=st.sampled_from(
                ["fmi3EnterConfigurationMode", "fmi3EnterStepMode", "fmi3EvaluateDiscreteStates"]
            ),
        )
        def unsupported(self, i, fn):
            self.call(i, fn, expect={ERROR})

        @rule(
            i=st.integers(0, 1),
            on=st.booleans(),
            cats=st.lists(
                st.sampled_from([b"logEvents", b"logStatusWarning", b"bogus", None]), max_size=3
            ),
        )
        def debug_logging(self, i, on, cats):
            good = all(c in (b"logEvents", b"logStatusWarning") for c in cats)
            self.call(
                i,
                "fmi3SetDebugLogging",
                on,
                len(cats),
                (ctypes.c_char_p * max(len(cats), 1))(*cats),
                legal="log",
                expect={OK} if good else {ERROR},
            )

        @rule(fn=st.sampled_from(["fmi3Reset", "fmi3Terminate", "fmi3EnterEventMode"]))
        def null_instance(self, fn):
            assert self.f[fn](None) == ERROR
            stats["calls"] += 1

        # ---- checks
        # -------------------------------------------------------------------------------

        def teardown(self):
            for i in range(len(getattr(self, "plants", []))):
                self.reset_then_well_formed_run(i)
            for k, h in enumerate(getattr(self, "handles", [])):
                if h.live and k % 2:  # free half of them, leave the rest to fmi3FreeInstance
                    ptr = ctypes.c_void_p(h.ptr)
                    assert (
                        self.f["fmi3FreeFMUState"](self.plants[0].component, ctypes.byref(ptr))
                        == OK
                    )
            for p in getattr(self, "plants", []):
                p.close()

    return FMI3Machine


@pytest.fixture(scope="module")
def her_fmu3_fuzz():
    return fmu_path(fmi=3)


@pytest.fixture(scope="module")
def references(her_fmu3_fuzz):
    """A fresh CS instance's outputs (20 steps of 2^-10 s, T1 = T2 = 30 N.m), a fresh ME instance's
    derivatives at its initial state with those torques, and that initial state."""
    with Plant(fmu=her_fmu3_fuzz, instance_name="reference") as p:
        p.set_torques(30.0, 30.0)
        rows = []
        for _ in range(20):
            assert p.step(2.0**-10)
            rows.append(p.output_values()[: p.output_counts[0]])
    me = ModelExchange3(her_fmu3_fuzz, "reference-me")
    try:
        vr = (ctypes.c_uint * 2)(*[me.variables[n].valueReference for n in ("T1", "T2")])
        assert (
            me.functions["fmi3SetFloat64"](
                me.component, vr, 2, (ctypes.c_double * 2)(30.0, 30.0), 2
            )
            == OK
        )
        dx = (ctypes.c_double * 6)()
        assert me.functions["fmi3GetContinuousStateDerivatives"](me.component, dx, 6) == OK
        q0 = (ctypes.c_double * 6)()
        assert me.functions["fmi3GetContinuousStates"](me.component, q0, 6) == OK
    finally:
        me.close()
    return np.array(rows), np.array(dx[:]), np.array(q0[:])


def test_fmi3_call_sequences_keep_the_contract(her_fmu3_fuzz, references):
    stats: Counter = Counter()
    machine = make_machine(her_fmu3_fuzz, *references, stats)
    run_campaign(machine, N_EXAMPLES, stats, "fuzz3", min_calls=MIN_CALLS)
    record(
        "FMI 3.0 call sequences (fuzz, CS + ME)",
        stats["sequences"],
        "contract held: no crash, legal status, "
        "illegal calls fmi3Error + reason, adjoint = transposed directional, "
        "recovery after reset bit-identical",
        calls=stats["calls"],
        illegal=stats["illegal calls refused"],
        errors=stats["status 3"],
        discards=stats["status 2"],
        recoveries=stats["recoveries after reset"],
        corrupted=stats["corrupted states refused"],
        derivatives=stats["well-formed derivative reads"],
        directional=stats["well-formed directional derivatives"],
    )
    assert stats["sequences"] >= min(N_EXAMPLES, 10)
    assert (
        stats["well-formed directional derivatives"] > 0
        and stats["well-formed derivative reads"] > 0
    )
