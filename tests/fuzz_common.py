"""What the FMI 2.0 API fuzzers (Co-Simulation: test_robustness_fuzz.py, Model Exchange:
test_robustness_fuzz_me.py) share: status codes, special values, the FMU-state handle, the variables
probe, value-reference strategies, the contract checked after every call, the shared lifecycle rules
and the campaign runner."""

from __future__ import annotations

import math
import os
from collections import Counter

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, rule

from her_cosim.plant import Plant

N_STEPS = int(os.environ.get("HER_FUZZ_STEPS", "40"))

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
INIT, TERM, ERR, FATAL_STATE = "InitializationMode", "Terminated", "Error", "Fatal"

SPECIAL = [math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e308, -1e308, 5e-324]
#: Parameters whose small positive values make a step or the terrain build arbitrarily slow (not a
#: fault).
SLOW_FLOOR = {"solver.max_step": 1e-4, "terrain.dx": 1e-3}


def n_examples(default: int) -> int:
    """Sequences per campaign: ``HER_FUZZ_EXAMPLES`` or ``default``."""
    return int(os.environ.get("HER_FUZZ_EXAMPLES", str(default)))


def tame(v, x: float) -> float:
    """A drawn Real value ``x`` for variable ``v``, kept out of the legal-but-slow range (a tiny
    solver
    step or terrain spacing, a wheel radius > 5 m: the terrain build is O(N r/dx)): slow, not a
    fault."""
    if v is not None and v.name in SLOW_FLOOR and 0.0 < x < SLOW_FLOOR[v.name]:
        return SLOW_FLOOR[v.name]
    if v is not None and v.name == "r" and 5.0 < x < 1e300:
        return 5.0
    return x


class Handle:
    """An FMU state pointer the fuzzer holds; ``live`` False once freed (kept to abuse it later)."""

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
    """Lists of up to 4 value references: mostly valid ones of ``typ``, some of another type or
    none."""
    n_vars = len(variables_)
    valid = st.sampled_from([v.valueReference for v in variables_ if v.type == typ])
    anything = st.sampled_from([n_vars, n_vars + 1, 2**31, 2**32 - 1]) | st.integers(0, n_vars - 1)
    return st.lists(st.one_of(valid, valid, anything), min_size=0, max_size=4)


class ContractMachine(RuleBasedStateMachine):
    """Base of both fuzzers' state machines: ``self.plants`` (two instances), ``self.models`` (what
    each should be doing, with a ``phase``), ``self.f`` (the FMI functions). Subclasses set
    :attr:`LEGAL`
    (call kind -> phases where it is legal) and :attr:`stats`."""

    LEGAL: dict[str, set[str]] = {}
    stats: Counter = Counter()

    def call(self, i: int, fname: str, *args, legal: str | None = None, expect=None):
        """Call fname on instance i and check the contract; ``expect``: the statuses allowed when
        the
        call is legal (None: any legal status)."""
        p, m = self.plants[i], self.models[i]
        n0 = p.log_count
        status = self.f[fname](p.component, *args)
        self.stats["calls"] += 1
        new = p.messages_since(n0)
        assert status in (OK, WARNING, DISCARD, ERROR), f"{fname} returned status {status}"
        self.stats[f"status {status}"] += 1
        if status in (DISCARD, ERROR):
            assert new, f"{fname} returned {status} without logging a reason"
        if legal is not None and m.phase not in self.LEGAL[legal]:
            assert status == ERROR and any("illegal call" in s for s in new), \
                f"{fname} in {m.phase}: expected fmi2Error 'illegal call', got {status} {new}"
            self.stats["illegal calls refused"] += 1
        elif expect is not None:
            assert status in expect, f"{fname} in {m.phase}: expected {expect}, got {status}: {new}"
        if status == ERROR:
            m.phase = ERR
        return status

    def legal(self, i: int, key: str) -> bool:
        return self.models[i].phase in self.LEGAL[key]

    @rule(i=st.integers(0, 1))
    def enter(self, i):
        if self.call(i, "fmi2EnterInitializationMode", legal="enter", expect={OK}) == OK:
            self.models[i].phase = INIT

    @rule(i=st.integers(0, 1))
    def terminate(self, i):
        if self.call(i, "fmi2Terminate", legal="terminate", expect={OK}) == OK:
            self.models[i].phase = TERM

    @invariant()
    def never_fatal(self):
        for m in getattr(self, "models", []):
            assert m.phase != FATAL_STATE


def run_campaign(machine, n: int, stats: Counter, label: str) -> None:
    """Run ``n`` sequences of :data:`N_STEPS` calls of ``machine`` and print the counts."""
    machine.TestCase.settings = settings(max_examples=n, stateful_step_count=N_STEPS, deadline=None,
                                         suppress_health_check=list(HealthCheck), database=None)
    try:
        machine.TestCase().runTest()
    finally:
        print(f"{label}: {stats['sequences']} sequences, {stats['calls']} calls; " +
              ", ".join(f"{k}: {v}" for k, v in sorted(stats.items())
                        if k not in ("sequences", "calls")))
