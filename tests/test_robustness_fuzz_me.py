"""API fuzzer of the Model Exchange face: random FMI 2.0 ME call sequences against HER.so through
fmpy's ctypes functions (the companion of tests/test_robustness_fuzz.py, which fuzzes the
Co-Simulation face).

A hypothesis state machine drives two ME instances with calls in and out of order: the lifecycle
(setup, initialization, event mode, continuous-time mode, terminate, reset), fmi2SetTime,
fmi2SetContinuousStates, fmi2GetDerivatives, fmi2GetEventIndicators, fmi2GetContinuousStates,
fmi2GetNominalsOfContinuousStates, fmi2CompletedIntegratorStep, fmi2NewDiscreteStates,
fmi2GetDirectionalDerivative, fmi2Get/SetReal, fmi2Set/GetFMUstate and Co-Simulation-only calls;
with random value references, NaN/±Inf/huge values, wrong array sizes (nx != 6, ni != 0) and null
pointers. Its model of the FMI 2.0 Model Exchange state table (section 3.2.3) gives the legal calls;
the contract checked after every call is the CS fuzzer's:

- the call returns a legal status (OK, Warning, Discard, Error; never Fatal or Pending, never a
crash);
- a call that is illegal in the current state returns fmi2Error and logs "illegal call";
- every Discard or Error comes with a message through the logger;
- a well-formed call with valid arguments returns fmi2OK (evaluations of the model: OK or Discard);
- after fmi2Reset, a well-formed sequence (setup, init, event mode, continuous-time mode, 20
explicit Euler
  steps through fmi2SetTime/fmi2GetDerivatives/fmi2SetContinuousStates/fmi2CompletedIntegratorStep)
  gives derivatives bit-identical to a fresh instance's.

``HER_FUZZ_EXAMPLES`` / ``HER_FUZZ_STEPS`` size the campaign as for the CS fuzzer (``make test``: 30
sequences of 40 calls).
"""

from __future__ import annotations

import ctypes
import math
import sys
from collections import Counter

import numpy as np
from fmpy.fmi2 import fmi2EventInfo
from hypothesis import strategies as st
from hypothesis.stateful import initialize, rule

from her_cosim.model_exchange import STATES, ModelExchangePlant

from fuzz_common import (
    DISCARD,
    ERR,
    ERROR,
    INIT,
    INST,
    OK,
    SPECIAL,
    TERM,
    ContractMachine,
    Handle,
    n_examples,
    run_campaign,
    tame,
    variables,
    vrs_strategy,
)
from robustness_log import record

EPS = sys.float_info.epsilon  # 2^-52


N_EXAMPLES = n_examples(30)

# FMI 2.0 Model Exchange states (standard, section 3.2.3).
EVENT, CT = "EventMode", "ContinuousTimeMode"
ALL = {INST, INIT, EVENT, CT, TERM, ERR}
RUNNING = {EVENT, CT}
LEGAL = {
    "setup": {INST},
    "enter": {INST},
    "exit": {INIT},
    "terminate": RUNNING,
    "reset": ALL,
    "get": {INIT, EVENT, CT, TERM, ERR},
    "set_real": {INST, INIT, EVENT, CT},
    "set_other": {INST, INIT, EVENT},
    "state": ALL,
    "log": ALL,
    "enter_event": RUNNING,
    "new_discrete": {EVENT},
    "enter_ct": {EVENT},
    "completed": {CT},
    "set_time": RUNNING,
    "set_states": RUNNING,  # FMI 2.0.1 also allows Event Mode
    "indicators": {INIT, EVENT, CT, TERM, ERR},
    "get_states": {INIT, EVENT, CT, TERM, ERR},
    "derivatives": {EVENT, CT, TERM, ERR},
    "nominals": {INST, EVENT, CT, TERM, ERR},
    "directional": {INIT, EVENT, CT, TERM, ERR},
}
#: Array sizes handed with a state or indicator array (the FMU has 6 states, 0 event indicators).
SIZES = [6, 6, 6, 0, 1, 5, 7, 12, 2**32 + 6, 2**63, 2**64 - 1]
H = 2.0**-10
CS_ONLY = {"fmi2DoStep": [ctypes.c_double, ctypes.c_double, ctypes.c_int],
           "fmi2GetRealStatus": [ctypes.c_int, ctypes.c_void_p], "fmi2CancelStep": [],
           "fmi2GetRealOutputDerivatives": [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p,
                                            ctypes.c_void_p]}
N_REF = 20
T_REF = (30.0, 30.0)


class Model:
    """What the fuzzer expects of one ME instance."""

    def __init__(self) -> None:
        self.phase = CT  # ModelExchangePlant() leaves it initialised, in continuous-time mode
        self.ready = True  # plant initialised with the current parameters
        self.wild = False  # states or inputs set to non-physical values: reads may be non-finite

    def snapshot(self) -> tuple:
        return (self.phase, self.ready, self.wild)

    def restore(self, snap: tuple) -> None:
        self.phase, self.ready, self.wild = snap

    def reset(self) -> None:
        """After fmi2Reset."""
        self.phase, self.ready, self.wild = INST, False, False


def make_machine(fmu, reference: np.ndarray, stats: Counter):
    variables_ = variables(fmu)
    n_vars = len(variables_)
    vr_info = {v.valueReference: v for v in variables_}
    by_name = {v.name: v.valueReference for v in variables_}
    state_vr = [by_name[s] for s in STATES]
    der_vr = [by_name[f"der({s})"] for s in STATES]
    t_vr = [by_name["T1"], by_name["T2"]]
    outputs_real = [v.valueReference for v in variables_ if v.causality == "output" and v.type
                    == "Real"]
    stats_ = stats

    def vrs_of(typ):
        return vrs_strategy(variables_, typ)

    unknown_vr = (st.sampled_from(der_vr + outputs_real)
                  | st.sampled_from([n_vars, 2**32 - 1, t_vr[0], 0]) | st.integers(0, n_vars - 1))
    known_vr = (st.sampled_from(state_vr + t_vr)
                | st.sampled_from([n_vars, 2**32 - 1, der_vr[0], 0]) | st.integers(0, n_vars - 1))
    value = st.sampled_from(SPECIAL) | st.floats(-10.0, 10.0)

    class MEMachine(ContractMachine):
        """Two HER Model Exchange instances and a pool of FMU state handles, driven at random."""

        LEGAL = LEGAL
        stats = stats_

        def _running_phase(self, i):
            return EVENT

        @initialize()
        def start(self) -> None:
            stats["sequences"] += 1
            self.plants = [ModelExchangePlant(fmu=fmu, instance_name=f"fuzz-me{i}")
                           for i in range(2)]
            self.f = dict(self.plants[0].functions)
            dll = self.plants[0].fmu.dll
            for fname, argtypes in CS_ONLY.items():  # not loaded by fmpy's FMU2Model
                fn = getattr(dll, fname)
                fn.argtypes, fn.restype = [ctypes.c_void_p, *argtypes], ctypes.c_int
                self.f[fname] = fn
            self.models = [Model(), Model()]
            self.q0 = self.plants[0].q0.copy()
            self.handles: list[Handle] = []
            self.foreign = (ctypes.c_ubyte * 1)(0x5A)

        @staticmethod
        def array(n: int):
            """A buffer for an array of n doubles (6 when n is absurd: the FMU must refuse before
            writing)."""
            return (ctypes.c_double * (max(n, 13) if n <= 64 else 13))()

        # ---- lifecycle
        # ----------------------------------------------------------------------------

        @rule(i=st.integers(0, 1), start=st.sampled_from([0.0, 0.0, 1.5, math.nan, math.inf]))
        def setup(self, i, start):
            self.call(i, "fmi2SetupExperiment", 0, 0.0, start, 0, 0.0, legal="setup",
                      expect={OK} if math.isfinite(start) else {ERROR})

        @rule(i=st.integers(0, 1))
        def enter_event_mode(self, i):
            if self.call(i, "fmi2EnterEventMode", legal="enter_event", expect={OK}) == OK:
                self.models[i].phase = EVENT

        @rule(i=st.integers(0, 1), null=st.booleans())
        def new_discrete_states(self, i, null):
            info = fmi2EventInfo()
            s = self.call(i, "fmi2NewDiscreteStates", None if null else ctypes.byref(info),
                          legal="new_discrete",
                          expect={ERROR} if null else {OK})
            if s == OK:
                assert not info.newDiscreteStatesNeeded and not info.nextEventTimeDefined

        @rule(i=st.integers(0, 1))
        def enter_continuous_time_mode(self, i):
            if self.call(i, "fmi2EnterContinuousTimeMode", legal="enter_ct", expect={OK}) == OK:
                self.models[i].phase = CT

        @rule(i=st.integers(0, 1), null=st.sampled_from([None, 0, 1]))
        def completed_integrator_step(self, i, null):
            a, b = ctypes.c_int(7), ctypes.c_int(7)
            args = [ctypes.byref(a), ctypes.byref(b)]
            if null is not None:
                args[null] = None
            s = self.call(i, "fmi2CompletedIntegratorStep", 1, *args, legal="completed",
                          expect={ERROR} if null is not None else {OK, DISCARD})
            if s in (OK, DISCARD):
                assert a.value in (0, 1) and b.value in (0, 1)

        @rule(i=st.integers(0, 1), t=st.sampled_from([0.0, 1e-3, 1.0, -1.0, 1e308]) | value)
        def set_time(self, i, t):
            self.call(i, "fmi2SetTime", t, legal="set_time", expect={OK} if math.isfinite(t)
                      else {ERROR})

        # ---- continuous states and derivatives
        # ------------------------------------------------------

        @rule(i=st.integers(0, 1), nx=st.sampled_from(SIZES), null=st.booleans(), data=st.data())
        def set_continuous_states(self, i, nx, null, data):
            kind = data.draw(st.sampled_from(["near", "near", "special", "far"]))
            if kind == "near":
                x = self.q0 + np.array([data.draw(st.floats(-0.05, 0.05)) for _ in range(6)])
            elif kind == "far":
                x = self.q0 + np.array([data.draw(st.floats(-1e3, 1e3)) for _ in range(6)])
            else:
                x = np.array([data.draw(value) for _ in range(6)])
            buf = self.array(nx)
            buf[:6] = list(x)
            good = nx == 6 and not null and bool(np.all(np.isfinite(x)))
            s = self.call(i, "fmi2SetContinuousStates", None if null else buf, nx,
                          legal="set_states",
                          expect={OK} if good else {ERROR})
            if s == OK and kind != "near":
                self.models[i].wild = True

        def _read_states(self, i, fname, key, nx, null, needs_plant):
            m = self.models[i]
            buf = self.array(nx)
            good = nx == 6 and not null
            expect = {OK} if good else {ERROR}
            if good and needs_plant and not m.ready:
                # init mode initialises the plant
                expect = {OK, ERROR} if m.phase == INIT else {ERROR}
            s = self.call(i, fname, None if null else buf, nx, legal=key, expect=expect)
            if s == OK and needs_plant:
                m.ready = True
            return s, buf[:6]

        @rule(i=st.integers(0, 1), nx=st.sampled_from(SIZES), null=st.booleans())
        def get_continuous_states(self, i, nx, null):
            s, x = self._read_states(i, "fmi2GetContinuousStates", "get_states", nx, null, True)
            if s == OK and not self.models[i].wild:
                assert all(math.isfinite(v) for v in x), f"non-finite state {x}"

        @rule(i=st.integers(0, 1), nx=st.sampled_from(SIZES), null=st.booleans())
        def get_derivatives(self, i, nx, null):
            m = self.models[i]
            buf = self.array(nx)
            good = nx == 6 and not null
            # The model's value (OK) or fmi2Discard (a wheel outside the terrain, non-finite); no
            # plant: Error.
            expect = ({OK, DISCARD} if m.ready else {ERROR}) if good else {ERROR}
            s = self.call(i, "fmi2GetDerivatives", None if null else buf, nx, legal="derivatives",
                          expect=expect)
            if s == OK:
                assert all(math.isfinite(v) for v in buf[:6]), \
                    f"fmi2OK with non-finite derivatives {buf[:6]}"
                stats["derivatives evaluated"] += 1

        @rule(i=st.integers(0, 1), nx=st.sampled_from(SIZES), null=st.booleans())
        def get_nominals(self, i, nx, null):
            s, x = self._read_states(i, "fmi2GetNominalsOfContinuousStates", "nominals", nx, null,
                                     False)
            if s == OK:
                assert x == [1.0] * 6

        @rule(i=st.integers(0, 1), ni=st.sampled_from([0, 1, 13, 13, 14, 2**64 - 1]),
              null=st.booleans())
        def get_event_indicators(self, i, ni, null):
            # 13 indicators (docs/model.md "Events"): any other count, or no array, is refused; the
            # right call is OK, or Error where the parameters set cannot make a plant.
            buf = self.array(ni)
            s = self.call(i, "fmi2GetEventIndicators", None if null else buf, ni,
                          legal="indicators", expect={OK, ERROR} if ni == 13 and not null
                          else {ERROR})
            if s == OK:
                assert all(math.isfinite(v) for v in buf[:13])

        @rule(i=st.integers(0, 1), unknowns=st.lists(unknown_vr, max_size=4),
              knowns=st.lists(known_vr, max_size=4),
              null=st.sampled_from([None, None, "unknown", "dvUnknown", "known", "dvKnown"]),
              data=st.data())
        def directional_derivative(self, i, unknowns, knowns, null, data):
            m = self.models[i]
            dv = [data.draw(value | st.just(1.0)) for _ in knowns]
            arrays = {"unknown": (ctypes.c_uint * max(len(unknowns), 1))(*unknowns),
                      "known": (ctypes.c_uint * max(len(knowns), 1))(*knowns),
                      "dvKnown": (ctypes.c_double * max(len(knowns), 1))(*dv),
                      "dvUnknown": (ctypes.c_double * max(len(unknowns), 1))()}
            if null is not None:
                arrays[null] = None
            ok_unknown = all(vr in vr_info and vr_info[vr].type == "Real" and
                             (vr_info[vr].causality == "output" or vr in der_vr) for vr in unknowns)
            ok_known = (all(vr in state_vr + t_vr for vr in knowns)
                        and all(math.isfinite(x) for x in dv))
            if not unknowns:
                expect = {OK}
            elif null in ("unknown", "dvUnknown") or (knowns and null in ("known", "dvKnown")):
                expect = {ERROR}
            elif not (ok_unknown and ok_known):
                expect = {ERROR}
            elif not m.ready:
                expect = {OK, ERROR} if m.phase == INIT else {ERROR}
            else:
                expect = {OK, DISCARD}
            s = self.call(i, "fmi2GetDirectionalDerivative", arrays["unknown"], len(unknowns),
                          arrays["known"],
                          len(knowns), arrays["dvKnown"], arrays["dvUnknown"], legal="directional",
                          expect=expect)
            if s == OK and unknowns:
                if m.phase == INIT:
                    m.ready = True
                assert all(math.isfinite(x) for x in arrays["dvUnknown"][:len(unknowns)])
                stats["directional derivatives"] += 1

        # ---- variables
        # ----------------------------------------------------------------------------

        @rule(i=st.integers(0, 1), vrs=vrs_of("Real"), data=st.data())
        def set_real(self, i, vrs, data):
            m = self.models[i]
            values = []
            for vr in vrs:
                v = vr_info.get(vr)
                x = data.draw(value | st.floats(-100.0, 100.0))
                values.append(tame(v, x))
            settable = all(vr in vr_info and vr_info[vr].type == "Real" and (
                vr_info[vr].causality == "input" or
                (vr_info[vr].causality == "parameter" and m.phase in (INST, INIT))) for vr in vrs)
            good = settable and all(math.isfinite(x) for x in values)
            s = self.call(i, "fmi2SetReal", (ctypes.c_uint * len(vrs))(*vrs), len(vrs),
                          (ctypes.c_double * len(vrs))(*values), legal="set_real", expect={OK}
                          if good else {ERROR})
            if s == OK:
                if any(vr_info[vr].causality == "parameter" for vr in vrs):
                    m.ready = False
                if any(abs(x) > 1e3 for x in values):
                    m.wild = True

        @rule(i=st.integers(0, 1), vrs=vrs_of("Integer"), data=st.data())
        def set_integer(self, i, vrs, data):
            m = self.models[i]
            values = [data.draw(st.sampled_from([-2**31, 0, 1, 2, 3, 4])) for _ in vrs]
            ints = all(vr in vr_info and vr_info[vr].type == "Integer"
                       and vr_info[vr].causality == "parameter" for vr in vrs)
            # no variable to set: nothing refuses the call in Event Mode
            in_range = all(1 <= x <= 3 for x in values)
            good = ints and (not vrs or m.phase in (INST, INIT)) and in_range
            s = self.call(i, "fmi2SetInteger", (ctypes.c_uint * len(vrs))(*vrs), len(vrs),
                          (ctypes.c_int * len(vrs))(*values), legal="set_other", expect={OK} if good
                          else {ERROR})
            if s == OK and vrs:
                m.ready = False

        @rule(i=st.integers(0, 1), vrs=vrs_of("Real"))
        def get_real(self, i, vrs):
            m = self.models[i]
            valid = all(vr in vr_info and vr_info[vr].type == "Real" for vr in vrs)
            needs_plant = any(vr in vr_info
                              and (vr_info[vr].causality in ("output", "calculatedParameter")
                                                 or vr in der_vr) for vr in vrs)
            if not valid:
                expect = {ERROR}
            elif needs_plant and not m.ready:
                expect = {OK, ERROR} if m.phase == INIT else {ERROR}
            else:
                expect = {OK, DISCARD}
            out = (ctypes.c_double * max(len(vrs), 1))()
            s = self.call(i, "fmi2GetReal", (ctypes.c_uint * len(vrs))(*vrs), len(vrs), out,
                          legal="get",
                          expect=expect)
            if s == OK:
                if needs_plant:
                    m.ready = True
                if not m.wild:
                    vals = out[:len(vrs)]
                    assert all(math.isfinite(x) for x in vals), \
                        f"non-finite Real read: {dict(zip(vrs, vals))}"

        @rule(i=st.integers(0, 1),
              fn=st.sampled_from(["fmi2DoStep", "fmi2GetRealStatus", "fmi2CancelStep",
                                                        "fmi2GetRealOutputDerivatives"]))
        def cosimulation_only(self, i, fn):
            """A Co-Simulation function on a Model Exchange instance is refused."""
            vr = (ctypes.c_uint * 1)(t_vr[0])
            order = (ctypes.c_int * 1)(1)
            val = (ctypes.c_double * 1)(1.0)
            args = {"fmi2DoStep": (0.0, H, 1),
                    "fmi2GetRealStatus": (2, ctypes.byref(ctypes.c_double())),
                    "fmi2CancelStep": (), "fmi2GetRealOutputDerivatives": (vr, 1, order, val)}[fn]
            self.call(i, fn, *args, expect={ERROR})

        @rule(fn=st.sampled_from(["fmi2GetDerivatives", "fmi2SetContinuousStates",
                                  "fmi2EnterEventMode",
                                  "fmi2CompletedIntegratorStep", "fmi2SetTime"]))
        def null_component(self, fn):
            x = self.array(6)
            a, b = ctypes.c_int(), ctypes.c_int()
            args = {"fmi2GetDerivatives": (x, 6), "fmi2SetContinuousStates": (x, 6),
                    "fmi2EnterEventMode": (),
                    "fmi2CompletedIntegratorStep": (1, ctypes.byref(a), ctypes.byref(b)),
                    "fmi2SetTime": (0.0,)}[fn]
            assert self.f[fn](None, *args) == ERROR
            stats["calls"] += 1

        # ---- FMU states
        # ---------------------------------------------------------------------------

        @rule(i=st.integers(0, 1))
        def get_state(self, i):
            ptr = ctypes.c_void_p()
            if self.call(i, "fmi2GetFMUstate", ctypes.byref(ptr), legal="state", expect={OK}) == OK:
                self.handles = [h for h in self.handles if h.live or h.ptr != ptr.value]
                self.handles.append(Handle(ptr.value, self.models[i].snapshot(), i))

        @rule(i=st.integers(0, 1), data=st.data())
        def set_state(self, i, data):
            choices = [("handle", h) for h in self.handles] + [("foreign", None), ("null", None)]
            kind, h = data.draw(st.sampled_from(choices))
            ptr = {"foreign": ctypes.addressof(self.foreign),
                   "null": None}.get(kind, h.ptr if h else None)
            good = kind == "handle" and h.live
            if self.call(i, "fmi2SetFMUstate", ctypes.c_void_p(ptr), legal="state",
                         expect={OK} if good else {ERROR}) == OK:
                self.models[i].restore(h.snap)
                stats["states restored"] += 1

        @rule(i=st.integers(0, 1), data=st.data())
        def free_state(self, i, data):
            live = [h for h in self.handles if h.live]
            if not live:
                return
            h = data.draw(st.sampled_from(live))
            ptr = ctypes.c_void_p(h.ptr)
            if self.call(i, "fmi2FreeFMUstate", ctypes.byref(ptr), legal="state",
                         expect={OK}) == OK:
                h.live = False

        # ---- recovery
        # -----------------------------------------------------------------------------

        def well_formed_run(self, i) -> np.ndarray:
            """Setup, init, event mode, continuous-time mode, N_REF explicit Euler steps; the
            derivatives."""
            assert self.call(i, "fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0) == OK
            assert self.call(i, "fmi2EnterInitializationMode") == OK
            assert self.call(i, "fmi2ExitInitializationMode") == OK
            assert self.call(i, "fmi2NewDiscreteStates", ctypes.byref(fmi2EventInfo())) == OK
            assert self.call(i, "fmi2EnterContinuousTimeMode") == OK
            return euler(lambda fname, *args: self.call(i, fname, *args))

        @rule(i=st.integers(0, 1))
        def reset_then_well_formed_run(self, i):
            """After fmi2Reset from any state, the usual sequence works and matches a fresh
            instance."""
            self.call(i, "fmi2Reset", legal="reset", expect={OK})
            rows = self.well_formed_run(i)
            m = self.models[i]
            m.phase, m.ready, m.wild = CT, True, False
            np.testing.assert_array_equal(rows, reference)
            stats["recoveries after reset"] += 1

        @rule(i=st.integers(0, 1), data=st.data(), n=st.integers(1, 4))
        def well_formed_evaluations(self, i, data, n):
            """Well-formed evaluations (recovered by a reset first when the instance cannot
            evaluate): n points near the initial state with random torques, each with
            fmi2GetDerivatives and the full directional Jacobian of the derivatives (6 x 8)."""
            m = self.models[i]
            if m.phase not in (EVENT, CT) or not m.ready:
                self.reset_then_well_formed_run(i)
            uvr = (ctypes.c_uint * 6)(*der_vr)
            kvr = (ctypes.c_uint * 8)(*(state_vr + t_vr))
            col, dx = (ctypes.c_double * 6)(), (ctypes.c_double * 6)()
            for _ in range(n):
                q = self.q0 + np.array([data.draw(st.floats(-0.2, 0.2)) for _ in range(6)])
                T = [data.draw(st.floats(-400.0, 400.0)) for _ in range(2)]
                self.call(i, "fmi2SetContinuousStates", (ctypes.c_double * 6)(*q), 6, expect={OK})
                vr_t = (ctypes.c_uint * 2)(*t_vr)
                self.call(i, "fmi2SetReal", vr_t, 2, (ctypes.c_double * 2)(*T), expect={OK})
                m.wild = False
                if self.call(i, "fmi2GetDerivatives", dx, 6, expect={OK, DISCARD}) == OK:
                    assert all(math.isfinite(x) for x in dx[:6])
                    stats["well-formed derivative reads"] += 1
                for k in range(8):
                    seed = (ctypes.c_double * 8)(*[1.0 if j == k else 0.0 for j in range(8)])
                    s = self.call(i, "fmi2GetDirectionalDerivative", uvr, 6, kvr, 8, seed, col,
                                  expect={OK, DISCARD})
                    if s == OK:
                        stats["well-formed directional derivatives"] += 1
                        if k in (3, 4, 5):  # der(x, y, alpha) / d(vx, vy, omega) = 1
                            # The FMU returns seed / w * (f+ - f-): for an identity column
                            # (1 / w) * w, two roundings of <= 2^-53 each from 1 (a fuzz
                            # run found 1 - 2^-53).
                            assert abs(col[k - 3] - 1.0) <= EPS, col[k - 3]

        def teardown(self):
            for i in range(len(getattr(self, "plants", []))):
                self.reset_then_well_formed_run(i)
            for p in getattr(self, "plants", []):
                p.close()

    return MEMachine


def euler(call) -> np.ndarray:
    """T1 = T2 = 30 N.m, then N_REF explicit Euler steps of H from the initial states; the
    derivatives."""
    vr_t = (ctypes.c_uint * 2)(*_T_VR)
    assert call("fmi2SetReal", vr_t, 2, (ctypes.c_double * 2)(*T_REF)) == OK
    x, dx = (ctypes.c_double * 6)(), (ctypes.c_double * 6)()
    a, b = ctypes.c_int(), ctypes.c_int()
    assert call("fmi2GetContinuousStates", x, 6) == OK
    rows = []
    for k in range(N_REF):
        assert call("fmi2SetTime", k * H) == OK
        assert call("fmi2GetDerivatives", dx, 6) == OK
        rows.append(dx[:])
        for j in range(6):
            x[j] += H * dx[j]
        assert call("fmi2SetContinuousStates", x, 6) == OK
        assert call("fmi2CompletedIntegratorStep", 1, ctypes.byref(a), ctypes.byref(b)) == OK
        assert not b.value
    return np.array(rows)


_T_VR: list[int] = []


def fresh_reference(fmu) -> np.ndarray:
    """The derivatives of the well-formed run on a fresh ME instance."""
    with ModelExchangePlant(fmu=fmu, instance_name="reference-me") as me:
        _T_VR[:] = [me.variables["T1"].valueReference, me.variables["T2"].valueReference]
        return euler(lambda fname, *args: me.functions[fname](me.component, *args))


def test_model_exchange_call_sequences_keep_the_contract(her_fmu):
    reference = fresh_reference(her_fmu)
    assert np.all(np.isfinite(reference)) and np.any(reference != 0.0)
    stats: Counter = Counter()
    run_campaign(make_machine(her_fmu, reference, stats), N_EXAMPLES, stats, "fuzz ME")
    record("FMI Model Exchange call sequences (fuzz)", stats["sequences"],
           "contract held: no crash, legal status, illegal calls fmi2Error + reason, recovery "
           "after reset bit-identical", calls=stats["calls"],
           illegal=stats["illegal calls refused"],
           errors=stats["status 3"], discards=stats["status 2"],
           recoveries=stats["recoveries after reset"],
           derivatives=stats["well-formed derivative reads"],
           directional=stats["well-formed directional derivatives"])
    assert stats["sequences"] >= min(N_EXAMPLES, 10)
    assert stats["well-formed derivative reads"] > 0
    assert stats["well-formed directional derivatives"] > 0


def test_get_derivatives_in_error_state_needs_an_initialized_plant(her_fmu):
    """Regression (found by this fuzzer): fmi2GetDerivatives is legal in the Error state, which an
    instance reaches before its plant was ever initialized; it evaluated the uninitialized plant
    (after fmi2Reset:
    fmi2OK with the previous parameters' plant) instead of refusing like fmi2GetContinuousStates."""
    with ModelExchangePlant(fmu=her_fmu, instance_name="regression-me") as me:
        f, c = me.functions, me.component
        dx = (ctypes.c_double * 6)(*[7.0] * 6)
        assert f["fmi2Reset"](c) == OK
        assert f["fmi2SetupExperiment"](c, 0, 0.0, math.nan, 0, 0.0) == ERROR  # -> Error state
        n0 = me.log_count
        assert f["fmi2GetDerivatives"](c, dx, 6) == ERROR
        assert any("never initialized" in s for s in me.messages_since(n0)), me.messages_since(n0)
        assert dx[:] == [7.0] * 6
