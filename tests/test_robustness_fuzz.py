"""API fuzzer: random FMI 2.0 call sequences against HER.so through fmpy's ctypes functions.

A hypothesis state machine drives two instances with calls in and out of order, random value
references (valid, of the wrong type, out of range), NaN/±Inf/huge/negative values, zero, negative
and non-finite steps, communication points off the FMU time, FMU states that are live, freed,
foreign or of the other instance, serialized states intact, truncated or corrupted, status queries
of every kind and null pointers. It keeps its own model of the FMI 2.0 Co-Simulation state table
(written from the standard, not from the glue) and checks the contract after every call:

- the call returns a legal status (OK, Warning, Discard, Error; never Fatal or Pending, never a
crash);
- a call that is illegal in the current state returns fmi2Error and logs "illegal call";
- every Discard or Error comes with a message through the logger;
- a well-formed call with valid arguments returns fmi2OK (a step: OK or Discard), every Real read is
  finite;
- after fmi2Reset, a well-formed sequence (setup, init, 20 steps) gives outputs bit-identical to a
fresh
  instance's.

``HER_FUZZ_EXAMPLES`` (sequences, default 40) and ``HER_FUZZ_STEPS`` (calls per sequence, default
40) size the campaign: ``make test`` runs the default, ``make fuzz`` a long one (with the ASan FMU
in ``make check-native``). The counts go to the robustness report (tests/robustness_log.py).
"""

from __future__ import annotations

import ctypes
import math
from collections import Counter

import numpy as np
import pytest
from hypothesis import strategies as st
from hypothesis.stateful import initialize, rule

from her_cosim.plant import Plant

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

N_EXAMPLES = n_examples(40)

# FMI 2.0 Co-Simulation states (standard, section 4.2.4); the FMU never enters
# StepInProgress/Canceled.
STEP_OK, STEP_FAILED = "StepComplete", "StepFailed"
ALL = {INST, INIT, STEP_OK, STEP_FAILED, TERM, ERR}
LEGAL = {
    "setup": {INST},
    "enter": {INST},
    "exit": {INIT},
    "terminate": {STEP_OK, STEP_FAILED},
    "reset": ALL,
    "get": {INIT, STEP_OK, STEP_FAILED, TERM, ERR},
    "set": {INST, INIT, STEP_OK},
    "state": ALL,
    "step": {STEP_OK},
    "status": {STEP_OK, STEP_FAILED, TERM},
    "log": ALL,
    "output_derivatives": {STEP_OK, STEP_FAILED, TERM, ERR},
    "input_derivatives": {INST, INIT, STEP_OK},
}


class Model:
    """What the fuzzer expects of one instance."""

    def __init__(self) -> None:
        self.phase = STEP_OK  # Plant() leaves it initialised
        self.time = 0.0
        self.stop = None
        self.ready = True  # plant initialised with the current parameters

    def snapshot(self) -> tuple:
        return (self.phase, self.time, self.stop, self.ready)

    def restore(self, snap: tuple) -> None:
        self.phase, self.time, self.stop, self.ready = snap

    def reset(self) -> None:
        """After fmi2Reset."""
        self.phase, self.time, self.stop, self.ready = INST, 0.0, None, False


def make_machine(fmu, reference: np.ndarray, stats: Counter):
    variables_ = variables(fmu)
    vr_info = {v.valueReference: v for v in variables_}
    outputs_real = [v.valueReference for v in variables_ if v.causality == "output" and v.type
                    == "Real"]
    t_vr = [v.valueReference for v in variables_ if v.name in ("T1", "T2")]

    stats_ = stats

    def vrs_of(typ):
        return vrs_strategy(variables_, typ)

    class FMIMachine(SetRules, FMUStateRules, ContractMachine):
        """Two HER instances and a pool of FMU state handles, driven at random."""

        LEGAL = LEGAL
        stats = stats_
        VR_INFO = vr_info
        STATE_FUNCTIONS = {"get": "fmi2GetFMUstate", "set": "fmi2SetFMUstate",
                           "free": "fmi2FreeFMUstate", "size": "fmi2SerializedFMUstateSize",
                           "serialize": "fmi2SerializeFMUstate",
                           "deserialize": "fmi2DeSerializeFMUstate"}

        def _running_phase(self, i):
            return STEP_OK

        @initialize()
        def start(self) -> None:
            stats["sequences"] += 1
            self.plants = [Plant(fmu=fmu, instance_name=f"fuzz{i}") for i in range(2)]
            self.f = self.plants[0].functions
            self.models = [Model(), Model()]
            self.handles: list[Handle] = []
            self.blobs: list[tuple[bytes, tuple, int]] = []
            self.foreign = (ctypes.c_ubyte * 1)(0x5A)  # a 1-byte buffer that is not a state

        # ---- lifecycle
        # ----------------------------------------------------------------------------

        @rule(i=st.integers(0, 1), start=st.sampled_from([0.0, 0.0, 1.5, -2.0, math.nan, math.inf]),
              stop_defined=st.booleans(),
              stop=st.sampled_from([10.0, 1e9, 0.0, -1.0, math.nan, math.inf]))
        def setup(self, i, start, stop_defined, stop):
            m = self.models[i]
            good = math.isfinite(start) and (not stop_defined
                                             or (math.isfinite(stop) and stop >= start))
            s = self.call(i, "fmi2SetupExperiment", 0, 0.0, start, int(stop_defined), stop,
                          legal="setup",
                          expect={OK} if good else {ERROR})
            if s == OK:
                m.time, m.stop = start, (stop if stop_defined else None)

        @rule(i=st.integers(0, 1))
        def reset_then_well_formed_run(self, i):
            """After fmi2Reset from any state, the usual sequence works and matches a fresh
            instance."""
            m = self.models[i]
            self.call(i, "fmi2Reset", legal="reset", expect={OK})
            assert self.call(i, "fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0) == OK
            assert self.call(i, "fmi2EnterInitializationMode") == OK
            assert self.call(i, "fmi2ExitInitializationMode") == OK
            m.phase, m.time, m.stop, m.ready = STEP_OK, 0.0, None, True
            vr = (ctypes.c_uint * 2)(*t_vr)
            assert self.call(i, "fmi2SetReal", vr, 2, (ctypes.c_double * 2)(30.0, 30.0)) == OK
            out_vr = (ctypes.c_uint * len(outputs_real))(*outputs_real)
            out = (ctypes.c_double * len(outputs_real))()
            rows = []
            for k in range(len(reference)):
                assert self.call(i, "fmi2DoStep", k * 2.0**-10, 2.0**-10, 1) == OK
                assert self.call(i, "fmi2GetReal", out_vr, len(outputs_real), out) == OK
                rows.append(out[:])
            m.time = len(reference) * 2.0**-10
            np.testing.assert_array_equal(np.array(rows), reference)
            stats["recoveries after reset"] += 1

        # ---- variables
        # ----------------------------------------------------------------------------

        @rule(i=st.integers(0, 1), vrs=vrs_of("Real"), data=st.data())
        def set_real(self, i, vrs, data):
            values = []
            for vr in vrs:
                v = vr_info.get(vr)
                x = data.draw(st.sampled_from(SPECIAL) | st.floats(-1e4, 1e4) |
                              st.sampled_from([float(v.start) * 0.5, float(v.start) * 2.0]
                                              if v is not None and v.start not in (None, "")
                                              and v.type == "Real"
                                              else [1.0]))
                values.append(tame(v, x))
            good = self._settable(i, vrs, "Real") and all(math.isfinite(x) for x in values)
            s = self.call(i, "fmi2SetReal", (ctypes.c_uint * len(vrs))(*vrs), len(vrs),
                          (ctypes.c_double * len(vrs))(*values), legal="set", expect={OK} if good
                          else {ERROR})
            self._after_set(i, vrs, s)

        @rule(i=st.integers(0, 1), vrs=vrs_of("Integer"), data=st.data())
        def set_integer(self, i, vrs, data):
            values = [data.draw(st.sampled_from([-2**31, -1, 0, 1, 2, 3, 4, 2**31 - 1]))
                      for _ in vrs]
            good = self._settable(i, vrs, "Integer") and all(1 <= x <= 3 for x in values)
            s = self.call(i, "fmi2SetInteger", (ctypes.c_uint * len(vrs))(*vrs), len(vrs),
                          (ctypes.c_int * len(vrs))(*values), legal="set", expect={OK} if good
                          else {ERROR})
            self._after_set(i, vrs, s)

        @rule(i=st.integers(0, 1), vrs=vrs_of("Boolean"), data=st.data())
        def set_boolean(self, i, vrs, data):
            values = [data.draw(st.sampled_from([0, 1, 2, -1])) for _ in vrs]
            good = self._settable(i, vrs, "Boolean")
            s = self.call(i, "fmi2SetBoolean", (ctypes.c_uint * len(vrs))(*vrs), len(vrs),
                          (ctypes.c_int * len(vrs))(*values), legal="set", expect={OK} if good
                          else {ERROR})
            self._after_set(i, vrs, s)

        @rule(i=st.integers(0, 1), vrs=vrs_of("String"), data=st.data())
        def set_string(self, i, vrs, data):
            values = [data.draw(st.sampled_from([None, b"", b"nope.csv", b"rough_seed6.csv",
                                                 # the model names of docs/model.md
                                                 b"inertial", b"dc", b"burckhardt", b"janosi",
                                                 b"massless", b"ideal", b"coulomb",
                                                 b"../../etc/passwd",
                                                 b"x" * 5000, b"%s%n%d.csv",
                                                 "t\u00e9rrain.csv".encode()]))
                      for _ in vrs]
            good = self._settable(i, vrs, "String") and all(x is not None for x in values)
            s = self.call(i, "fmi2SetString", (ctypes.c_uint * len(vrs))(*vrs), len(vrs),
                          (ctypes.c_char_p * len(vrs))(*values), legal="set", expect={OK} if good
                          else {ERROR})
            self._after_set(i, vrs, s)

        @rule(i=st.integers(0, 1), typ=st.sampled_from(["Real", "Integer", "Boolean", "String"]),
              data=st.data())
        def get(self, i, typ, data):
            vrs = data.draw(vrs_of(typ))
            m = self.models[i]
            fname, ctype = {"Real": ("fmi2GetReal", ctypes.c_double),
                            "Integer": ("fmi2GetInteger", ctypes.c_int),
                            "Boolean": ("fmi2GetBoolean", ctypes.c_int),
                            "String": ("fmi2GetString", ctypes.c_char_p)}[typ]
            valid = all(vr in vr_info and vr_info[vr].type == typ for vr in vrs)
            # outputs, calculated parameters and locals (state derivatives, event indicators) are
            # the plant's values: without a plant they are refused (as in the FMI 3.0 fuzzer)
            plant_values = ("output", "calculatedParameter", "local")
            needs_plant = any(vr in vr_info and vr_info[vr].causality in plant_values
                              for vr in vrs)
            if not valid:
                expect = {ERROR}
            elif needs_plant and not m.ready:
                # init mode initialises the plant
                expect = {OK, ERROR} if m.phase == INIT else {ERROR}
            else:
                expect = {OK}
            out = (ctype * max(len(vrs), 1))()
            s = self.call(i, fname, (ctypes.c_uint * len(vrs))(*vrs), len(vrs), out, legal="get",
                          expect=expect)
            if s == OK:
                if needs_plant:
                    m.ready = True
                if typ == "Real":
                    vals = out[:len(vrs)]
                    assert all(math.isfinite(x) for x in vals), \
                        f"non-finite Real read: {dict(zip(vrs, vals))}"

        @rule(i=st.integers(0, 1), which=st.sampled_from(["vr", "value"]))
        def null_arrays(self, i, which):
            vr = (ctypes.c_uint * 1)(0)
            val = (ctypes.c_double * 1)()
            args = (None, 1, val) if which == "vr" else (vr, 1, None)
            self.call(i, "fmi2GetReal", *args, legal="get", expect={ERROR})
            if self.models[i].phase != FATAL_STATE:
                self.call(i, "fmi2SetReal", *args, legal="set", expect={ERROR})

        # ---- stepping
        # -----------------------------------------------------------------------------

        @rule(i=st.integers(0, 1),
              off=st.sampled_from([0.0, 0.0, 0.0, 1e-13, 1e-3, -1e-3, math.nan]),
              h=st.sampled_from([1e-3, 2.0**-10, 0.01, 0.05, 1e-300, 0.0, -1e-3, math.nan, math.inf,
                                 -math.inf]),
              T=st.sampled_from([None, (0.0, 0.0), (60.0, 60.0), (-200.0, 300.0), (1e6, -1e6)]))
        def step(self, i, off, h, T):
            m = self.models[i]
            if T is not None and self.legal(i, "set"):
                self.call(i, "fmi2SetReal", (ctypes.c_uint * 2)(*t_vr), 2,
                          (ctypes.c_double * 2)(*T), expect={OK})
            t = m.time + off
            tol = 1e-9 * max(1.0, abs(m.time))
            good = (math.isfinite(h) and h > 0 and abs(t - m.time) <= tol and
                    (m.stop is None or t + h <= m.stop + 1e-9 * max(1.0, abs(m.stop))))
            s = self.call(i, "fmi2DoStep", t, h, 1, legal="step", expect={OK, DISCARD} if good
                          else {ERROR})
            if s == OK:
                m.time = t + h
            elif s == DISCARD:
                m.phase = STEP_FAILED
                stats["discarded steps"] += 1

        @rule(i=st.integers(0, 1), kind=st.sampled_from([0, 1, 2, 3, 99, -1]),
              fn=st.sampled_from(["fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
                                  "fmi2GetBooleanStatus", "fmi2GetStringStatus"]),
              null=st.booleans())
        def status(self, i, kind, fn, null):
            ctype = {"fmi2GetStatus": ctypes.c_int, "fmi2GetRealStatus": ctypes.c_double,
                     "fmi2GetIntegerStatus": ctypes.c_int, "fmi2GetBooleanStatus": ctypes.c_int,
                     "fmi2GetStringStatus": ctypes.c_char_p}[fn]
            value = ctype()
            supported = (fn, kind) in (("fmi2GetRealStatus", 2), ("fmi2GetBooleanStatus", 3))
            expect = {ERROR} if null else ({OK} if supported else {DISCARD})
            self.call(i, fn, kind, None if null else ctypes.byref(value), legal="status",
                      expect=expect)

        @rule(i=st.integers(0, 1),
              fn=st.sampled_from(["fmi2CancelStep", "fmi2GetDirectionalDerivative",
                                                        "fmi2GetRealOutputDerivatives"]))
        def unsupported(self, i, fn):
            vr = (ctypes.c_uint * 1)(t_vr[0])
            order = (ctypes.c_int * 1)(1)
            val = (ctypes.c_double * 1)(1.0)
            args = {"fmi2CancelStep": (), "fmi2GetDirectionalDerivative": (vr, 1, vr, 1, val, val),
                    "fmi2GetRealOutputDerivatives": (vr, 1, order, val)}[fn]
            self.call(i, fn, *args, expect={ERROR})

        @rule(i=st.integers(0, 1), which=st.integers(0, 1), k=st.integers(1, 4),
              value=st.sampled_from([0.0, 250.0, -1e4, math.nan]))
        def input_derivatives(self, i, which, k, value):
            """canInterpolateInputs: torque derivatives of order 1..3 with a finite value are taken
            (or refused, saying why, on a plant with other than the paper's models); order 4 and
            NaN are refused."""
            vr = (ctypes.c_uint * 1)(t_vr[which])
            order = (ctypes.c_int * 1)(k)
            val = (ctypes.c_double * 1)(value)
            p = self.plants[i]
            n0 = p.log_count
            good = k <= 3 and math.isfinite(value)
            legal = self.legal(i, "input_derivatives")
            status = self.call(i, "fmi2SetRealInputDerivatives", vr, 1, order, val,
                               legal="input_derivatives", expect={OK, ERROR} if good else {ERROR})
            if status == ERROR and good and legal:
                assert any("paper's models" in m for m in p.messages_since(n0))

        @rule(i=st.integers(0, 1), on=st.booleans(),
              cats=st.lists(st.sampled_from([b"logEvents", b"logStatusWarning", b"bogus", None]),
                            max_size=3))
        def debug_logging(self, i, on, cats):
            good = all(c in (b"logEvents", b"logStatusWarning") for c in cats)
            self.call(i, "fmi2SetDebugLogging", int(on), len(cats),
                      (ctypes.c_char_p * max(len(cats), 1))(*cats),
                      legal="log", expect={OK} if good else {ERROR})

        @rule(fn=st.sampled_from(["fmi2DoStep", "fmi2Reset", "fmi2GetFMUstate", "fmi2Terminate"]))
        def null_component(self, fn):
            args = {"fmi2DoStep": (0.0, 1e-3, 1), "fmi2Reset": (), "fmi2Terminate": (),
                    "fmi2GetFMUstate": (ctypes.byref(ctypes.c_void_p()),)}[fn]
            assert self.f[fn](None, *args) == ERROR
            stats["calls"] += 1

        # ---- checks
        # -------------------------------------------------------------------------------

        def teardown(self):
            for i in range(len(getattr(self, "plants", []))):
                self.reset_then_well_formed_run(i)
            for k, h in enumerate(getattr(self, "handles", [])):
                if h.live:  # free half of them, leave the rest to fmi2FreeInstance
                    if k % 2:
                        ptr = ctypes.c_void_p(h.ptr)
                        assert self.f["fmi2FreeFMUstate"](self.plants[0].component,
                                                          ctypes.byref(ptr)) == OK
            for p in getattr(self, "plants", []):
                p.close()

    return FMIMachine


@pytest.fixture(scope="module")
def reference(her_fmu):
    """Outputs of a fresh instance: 20 steps of 2^-10 s with T1 = T2 = 30 N.m."""
    with Plant(fmu=her_fmu, instance_name="reference") as p:
        p.set_torques(30.0, 30.0)
        rows = []
        for _ in range(20):
            assert p.step(2.0**-10)
            rows.append(p.output_values()[:p.output_counts[0]])
    return np.array(rows)


def test_fmi_call_sequences_keep_the_contract(her_fmu, reference):
    stats: Counter = Counter()
    run_campaign(make_machine(her_fmu, reference, stats), N_EXAMPLES, stats, "fuzz")
    record("FMI call sequences (fuzz)", stats["sequences"],
           "contract held: no crash, legal status, "
           "illegal calls fmi2Error + reason, recovery after reset bit-identical",
           calls=stats["calls"],
           illegal=stats["illegal calls refused"], errors=stats["status 3"],
           discards=stats["status 2"],
           recoveries=stats["recoveries after reset"], corrupted=stats["corrupted states refused"])
    assert stats["sequences"] >= min(N_EXAMPLES, 10)
