"""What the API fuzzers (FMI 2.0 Co-Simulation: test_robustness_fuzz.py, FMI 2.0 Model Exchange:
test_robustness_fuzz_me.py, FMI 3.0: test_robustness_fuzz3.py) share: status codes, special values,
the FMU-state handle, the variables probe, value-reference strategies, the contract checked after
every call, the shared lifecycle rules, the set rules, the FMU-state rules and the campaign
runner."""

from __future__ import annotations

import ctypes
import math
import os
from collections import Counter

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, rule

from her_cosim.plant import Plant

N_STEPS = int(os.environ.get("HER_FUZZ_STEPS", "40"))

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
INST, INIT, TERM, ERR, FATAL_STATE = (
    "Instantiated", "InitializationMode", "Terminated", "Error", "Fatal")

SPECIAL = [math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e308, -1e308, 5e-324]
#: Parameters whose small positive values make a step or the terrain build arbitrarily slow (not a
#: fault).
SLOW_FLOOR = {"solver.max_step": 1e-4, "terrain.dx": 1e-3}


def n_examples(default: int) -> int:
    """Sequences per campaign: ``HER_FUZZ_EXAMPLES`` or ``default``."""
    return int(os.environ.get("HER_FUZZ_EXAMPLES", str(default)))


def tame(v, x: float) -> float:
    """A drawn Real value ``x`` for variable ``v``, kept out of the legal-but-slow range (a tiny
    solver step or terrain spacing, a wheel radius > 5 m: the terrain build is O(N r/dx)): slow,
    not a fault."""
    if v is not None and v.name in SLOW_FLOOR and 0.0 < x < SLOW_FLOOR[v.name]:
        return SLOW_FLOOR[v.name]
    if v is not None and v.name == "r" and 5.0 < x < 1e300:
        return 5.0
    return x


class Handle:
    """An FMU state pointer the fuzzer holds; ``live`` False once freed (kept to abuse it later);
    ``owner``: what made it (:meth:`FMUStateRules._owner`)."""

    def __init__(self, ptr: int, snap: tuple, owner: int) -> None:
        self.ptr, self.snap, self.owner, self.live = ptr, snap, owner, True


_md_cache: dict = {}


def variables(fmu):
    """The FMU's model variables (read once per FMU file)."""
    if fmu not in _md_cache:
        with Plant(fmu=fmu, instance_name="probe") as p:
            _md_cache[fmu] = p.model_description.modelVariables
    return _md_cache[fmu]


def vrs_strategy(variables_, typ: str):
    """Lists of up to 4 value references: mostly valid ones of ``typ`` (the type's name in the
    FMU's standard: ``Real`` or ``Float64``...), some of another type or none."""
    n_vars = len(variables_)
    valid = st.sampled_from([v.valueReference for v in variables_ if v.type == typ])
    anything = st.sampled_from([n_vars, n_vars + 1, 2**31, 2**32 - 1]) | st.integers(0, n_vars - 1)
    return st.lists(st.one_of(valid, valid, anything), min_size=0, max_size=4)


class ContractMachine(RuleBasedStateMachine):
    """Base of the fuzzers' state machines: ``self.plants`` (two instances), ``self.models`` (what
    each should be doing, with a ``phase``, and ``me`` where :attr:`ME_ONLY` is used), ``self.f``
    (the FMI functions). Subclasses set :attr:`LEGAL` (call kind -> phases where it is legal),
    :attr:`stats` and, for a Co-Simulation and a Model Exchange instance side by side,
    :attr:`ME_ONLY` (the call kinds a Co-Simulation instance refuses)."""

    LEGAL: dict[str, set[str]] = {}
    ME_ONLY: frozenset[str] = frozenset()
    stats: Counter = Counter()
    #: The standard's function-name prefix (``fmi2``, ``fmi3``) of the shared lifecycle rules.
    PREFIX = "fmi2"

    def _running_phase(self, i: int) -> str:
        """The phase of instance ``i`` after a successful ExitInitializationMode."""
        raise NotImplementedError

    def call(self, i: int, fname: str, *args, legal: str | None = None, expect=None):
        """Call fname on instance i and check the contract; ``expect``: the statuses allowed when
        the call is legal (None: any legal status)."""
        p, m = self.plants[i], self.models[i]
        n0 = p.log_count
        status = self.f[fname](p.component, *args)
        self.stats["calls"] += 1
        new = p.messages_since(n0)
        assert status in (OK, WARNING, DISCARD, ERROR), f"{fname} returned status {status}"
        self.stats[f"status {status}"] += 1
        if status in (DISCARD, ERROR):
            assert new, f"{fname} returned {status} without logging a reason"
        if legal is not None and legal in self.ME_ONLY and not m.me:
            assert status == ERROR and any("Model Exchange" in s for s in new), \
                f"{fname} on CS: {status} {new}"
            self.stats["ME calls refused by CS"] += 1
        elif legal is not None and m.phase not in self.LEGAL[legal]:
            assert status == ERROR and any("illegal call" in s for s in new), \
                f"{fname} in {m.phase}: expected Error 'illegal call', got {status} {new}"
            self.stats["illegal calls refused"] += 1
        elif expect is not None:
            assert status in expect, f"{fname} in {m.phase}: expected {expect}, got {status}: {new}"
        if status == ERROR:
            m.phase = ERR
        return status

    def legal(self, i: int, key: str) -> bool:
        return self.models[i].phase in self.LEGAL[key] and (
            key not in self.ME_ONLY or self.models[i].me)

    @rule(i=st.integers(0, 1))
    def enter(self, i):
        if self.call(i, f"{self.PREFIX}EnterInitializationMode", legal="enter", expect={OK}) == OK:
            self.models[i].phase = INIT

    @rule(i=st.integers(0, 1))
    def exit(self, i):
        # OK, or Error when the parameters set are invalid (the plant's message is logged).
        if self.call(i, f"{self.PREFIX}ExitInitializationMode", legal="exit",
                     expect={OK, ERROR}) == OK:
            self.models[i].phase, self.models[i].ready = self._running_phase(i), True

    @rule(i=st.integers(0, 1))
    def terminate(self, i):
        if self.call(i, f"{self.PREFIX}Terminate", legal="terminate", expect={OK}) == OK:
            self.models[i].phase = TERM

    @rule(i=st.integers(0, 1))
    def reset(self, i):
        if self.call(i, f"{self.PREFIX}Reset", legal="reset", expect={OK}) == OK:
            self.models[i].reset()

    @invariant()
    def never_fatal(self):
        for m in getattr(self, "models", []):
            assert m.phase != FATAL_STATE


class SetRules:
    """Which value sets are legal, mixed into a :class:`ContractMachine` of the Co-Simulation and
    FMI 3.0 fuzzers: a set is legal when every value reference names a variable of type ``t`` (FMI
    2.0 names: Real, Integer, Boolean, String) that is an input, or a parameter before the end of
    initialization; a legal set of a parameter makes the model not ready. Subclasses set
    :attr:`VR_INFO` (value reference -> model variable) and override :meth:`_type_of` where their
    standard names types otherwise."""

    VR_INFO: dict = {}

    def _type_of(self, vr):
        """The variable's type in FMI 2.0 names (None for an unknown value reference)."""
        v = self.VR_INFO.get(vr)
        return None if v is None else v.type

    def _settable(self, i, vrs, t) -> bool:
        m = self.models[i]
        for vr in vrs:
            v = self.VR_INFO.get(vr)
            if v is None or self._type_of(vr) != t:
                return False
            if v.causality == "parameter" and m.phase not in (INST, INIT):
                return False
            if v.causality not in ("parameter", "input"):
                return False
        return True

    def _after_set(self, i, vrs, status):
        if status == OK and any(self.VR_INFO[vr].causality == "parameter" for vr in vrs):
            self.models[i].ready = False


class FMUStateRules:
    """The FMU-state rules of the Co-Simulation and FMI 3.0 fuzzers, mixed into a
    :class:`ContractMachine`: get (a new handle or into a live one), set, free, serialize (whole or
    one byte short) and deserialize (intact, truncated, flipped, garbage, empty) over a pool of
    handles that are live, freed, foreign or null. Subclasses set :attr:`STATE_FUNCTIONS` (role ->
    function name in their standard) and :attr:`BYTE` (ctypes type of a serialized byte), and
    ``self.handles``, ``self.blobs`` and ``self.foreign`` (a buffer that is not a state) at
    start."""

    STATE_FUNCTIONS: dict[str, str] = {}
    BYTE = ctypes.c_char

    def _owner(self, i: int):
        """What a state made by instance ``i`` records as its owner: the instance."""
        return i

    def _fits(self, i: int, h: Handle) -> bool:
        """A live state ``h`` may be set into instance ``i`` (any instance here)."""
        return True

    def _new_handle(self, ptr: int, snap: tuple, owner) -> None:
        # The allocator may hand a freed state's address to a new state: that old pointer is
        # live again.
        self.handles = [h for h in self.handles if h.live or h.ptr != ptr]
        self.handles.append(Handle(ptr, snap, owner))

    def _pick(self, data):
        choices = [("handle", h) for h in self.handles] + [("foreign", None), ("null", None)]
        return data.draw(st.sampled_from(choices))

    def _pointer(self, kind: str, h: Handle | None):
        return {"foreign": ctypes.addressof(self.foreign), "null": None}.get(
            kind, h.ptr if h else None)

    @rule(i=st.integers(0, 1), reuse=st.booleans())
    def get_state(self, i, reuse):
        live = [h for h in self.handles if h.live and self._fits(i, h)]
        target = live[-1] if reuse and live else None
        ptr = ctypes.c_void_p(target.ptr if target else None)
        s = self.call(i, self.STATE_FUNCTIONS["get"], ctypes.byref(ptr), legal="state",
                      expect={OK})
        if s == OK:
            snap = self.models[i].snapshot()
            if target is not None:
                assert ptr.value == target.ptr
                target.snap = snap
            else:
                self._new_handle(ptr.value, snap, self._owner(i))

    @rule(i=st.integers(0, 1), data=st.data())
    def set_state(self, i, data):
        kind, h = self._pick(data)
        good = kind == "handle" and h.live and self._fits(i, h)
        s = self.call(i, self.STATE_FUNCTIONS["set"], ctypes.c_void_p(self._pointer(kind, h)),
                      legal="state", expect={OK} if good else {ERROR})
        if s == OK:
            self.models[i].restore(h.snap)
            self.stats["states restored"] += 1

    @rule(i=st.integers(0, 1), data=st.data())
    def free_state(self, i, data):
        kind, h = self._pick(data)
        ptr = ctypes.c_void_p(self._pointer(kind, h))
        good = kind == "null" or (kind == "handle" and h.live)
        s = self.call(i, self.STATE_FUNCTIONS["free"], ctypes.byref(ptr), legal="state",
                      expect={OK} if good else {ERROR})
        if s == OK and kind == "handle":
            h.live = False
            assert not ptr.value

    @rule(i=st.integers(0, 1), data=st.data(), short=st.booleans())
    def serialize(self, i, data, short):
        kind, h = self._pick(data)
        ptr = ctypes.c_void_p(self._pointer(kind, h))
        good = kind == "handle" and h.live
        size = ctypes.c_size_t(0)
        s = self.call(i, self.STATE_FUNCTIONS["size"], ptr, ctypes.byref(size), legal="state",
                      expect={OK} if good else {ERROR})
        if s != OK:
            return
        n = size.value - 1 if short else size.value
        buf = (self.BYTE * max(n, 1))()
        s = self.call(i, self.STATE_FUNCTIONS["serialize"], ptr, buf, n, legal="state",
                      expect={ERROR} if short else {OK})
        if s == OK:
            self.blobs.append((bytes(buf)[:n], h.snap, h.owner))

    @rule(i=st.integers(0, 1), data=st.data(),
          how=st.sampled_from(["intact", "intact", "truncate", "flip", "garbage", "empty"]))
    def deserialize(self, i, data, how):
        if self.blobs:
            blob, snap, owner = data.draw(st.sampled_from(self.blobs))
        else:
            blob, snap, owner = b"HERFMUST" + bytes(200), None, self._owner(0)
            how = "garbage" if how == "intact" else how
        if how == "truncate":
            blob = blob[:data.draw(st.integers(0, len(blob) - 1))]
        elif how == "flip":
            k = data.draw(st.integers(0, len(blob) - 1))
            blob = blob[:k] + bytes([blob[k] ^ data.draw(st.integers(1, 255))]) + blob[k + 1:]
        elif how == "garbage":
            blob = data.draw(st.binary(min_size=0, max_size=600))
        elif how == "empty":
            blob = b""
        live = [h for h in self.handles if h.live]
        into = data.draw(st.sampled_from([None] + live)) if live else None
        ptr = ctypes.c_void_p(into.ptr if into else None)
        buf = (self.BYTE * max(len(blob), 1)).from_buffer_copy(blob.ljust(1, b"\0"))
        good = how == "intact"
        s = self.call(i, self.STATE_FUNCTIONS["deserialize"], buf, len(blob), ctypes.byref(ptr),
                      legal="state", expect={OK} if good else {ERROR})
        if s == OK:
            if into is not None:
                assert ptr.value == into.ptr
                into.snap, into.owner = snap, owner
            else:
                self._new_handle(ptr.value, snap, owner)
        elif not good:
            self.stats["corrupted states refused"] += 1


def run_campaign(machine, n: int, stats: Counter, label: str, min_calls: int = 0) -> None:
    """Run ``n`` sequences of :data:`N_STEPS` calls of ``machine``, again until ``stats`` counts
    ``min_calls`` calls, and print the counts."""
    machine.TestCase.settings = settings(max_examples=n, stateful_step_count=N_STEPS, deadline=None,
                                         suppress_health_check=list(HealthCheck), database=None)
    try:
        machine.TestCase().runTest()
        while stats["calls"] < min_calls:
            machine.TestCase().runTest()
    finally:
        print(f"{label}: {stats['sequences']} sequences, {stats['calls']} calls; " +
              ", ".join(f"{k}: {v}" for k, v in sorted(stats.items())
                        if k not in ("sequences", "calls")))
