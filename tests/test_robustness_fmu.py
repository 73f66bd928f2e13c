"""Robustness of the FMU beyond single bad calls: threads, cross-instance states, random terrain
tables, and regressions for the bugs the sanitizer build and the fuzzer found (named after the bug).

Run under the ASan+UBSan FMU by ``make check-native`` (libasan preloaded, ``HER_FMU`` set).
"""

from __future__ import annotations

import ctypes
import math
import threading

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from her_cosim.errors import FMUError
from her_cosim.plant import Plant

from conftest import H2
from robustness_log import record

N_STEPS = 200  # steps of 2^-10 s per instance in the thread test


def _drive(plant: Plant, k: int) -> np.ndarray:
    """A torque profile that differs per instance k; returns every step's outputs."""
    rows = []
    for n in range(N_STEPS):
        plant.set_torques(20.0 + k + 10.0 * math.sin(0.05 * n), 25.0 - 0.5 * k)
        assert plant.step(H2)
        rows.append(plant.output_values())
    return np.array(rows)


def _params(k: int) -> dict:
    return {"terrain.kind": 2, "terrain.amplitude": 0.02 * (k % 4), "terrain.wavelength": 2.0 + k
            % 3}


def test_32_instances_from_4_threads_equal_sequential_runs(her_fmu):
    sequential = []
    for k in range(32):
        with Plant(_params(k), fmu=her_fmu, instance_name=f"seq{k}") as p:
            sequential.append(_drive(p, k))
    plants = [Plant(_params(k), fmu=her_fmu, instance_name=f"thr{k}") for k in range(32)]
    results: dict[int, np.ndarray] = {}
    errors: list[BaseException] = []
    barrier = threading.Barrier(4)

    def worker(w: int) -> None:
        try:
            barrier.wait()
            # each thread owns 8 instances, stepped interleaved with the others
            for k in range(w, 32, 4):
                results[k] = _drive(plants[k], k)
        except BaseException as exc:  # reported by the main thread
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(w,)) for w in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for p in plants:
        p.close()
    assert not errors, errors
    for k in range(32):
        np.testing.assert_array_equal(results[k], sequential[k], err_msg=f"instance {k}")
    record("32 instances from 4 threads", 32, "bit-identical to sequential runs")


def test_state_serialized_in_one_instance_continues_bit_identically_in_another(her_fmu):
    """Mid-run state of A (rough terrain, after torque changes) restored into B made with other
    parameters; then both step with the same torques and must agree to the bit (outputs and
    state)."""
    a = Plant({"terrain.kind": 3, "terrain.file": "rough_seed6.csv"}, fmu=her_fmu,
              instance_name="A")
    b = Plant({"terrain.kind": 1, "terrain.slope": 0.1, "m": 150.0}, fmu=her_fmu, instance_name="B")
    try:
        _drive(a, 3)
        blob = a.serialize()
        b.deserialize(blob)
        assert b.time == a.time
        for n in range(300):
            for p in (a, b):
                p.set_torques(40.0 * math.cos(0.01 * n), 35.0)
                assert p.step(H2)
            assert a.output_values() == b.output_values()
        assert a.serialize() == b.serialize()
    finally:
        a.close()
        b.close()
    record("FMU state across instances", 1,
           "serialized in A, continued in B bit-identically (300 steps)")


# ---- random terrain tables
# ---------------------------------------------------------------------------

_cell = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                  st.sampled_from(["", "abc", "1e999", " 3 "]))


@st.composite
def tables(draw):
    """CSV text of a terrain table: often nearly valid (uniform x, a few defects), sometimes
    junk."""
    n = draw(st.sampled_from([0, 1, 2, 3, 50, 400, 400, 400]))
    dx = draw(st.sampled_from([0.01, 0.01, 0.01, 0.005, 0.05, -0.01, 0.0]))
    x0 = draw(st.sampled_from([-1.0, -1.0, 0.0, 1e300]))
    rows = [[repr(x0 + k * dx), repr(0.01 * math.sin(k))] for k in range(n)]
    for _ in range(draw(st.sampled_from([0, 0, 0, 1, 2, 3]))):
        if not rows:
            break
        k = draw(st.integers(0, len(rows) - 1))
        action = draw(st.sampled_from(["cell", "swap", "drop", "dup", "extra", "blank"]))
        if action == "cell":
            if len(rows[k]) == 2:
                rows[k][draw(st.integers(0, 1))] = str(draw(_cell))
        elif action == "swap":
            j = draw(st.integers(0, len(rows) - 1))
            rows[k], rows[j] = rows[j], rows[k]
        elif action == "drop":
            rows.pop(k)
        elif action == "dup":
            rows.insert(k, list(rows[k]))
        elif action == "extra":
            rows[k].append(draw(st.sampled_from(["0.5", "nan", "x"])))
        elif action == "blank":
            rows[k] = []
    header = draw(st.sampled_from(["x,y\n", "x,y\n", "", "x;y\n", "\ufeffx,y\n"]))
    eol = draw(st.sampled_from(["\n", "\r\n"]))
    return header + eol.join(",".join(r) for r in rows) + eol


_table_stats = {"cases": 0, "loaded": 0, "refused": 0}

# One table the strategy draws that loads (400 uniform points from x = -1 m) and one it draws
# that is refused (unsorted), so that both outcomes are always covered: the random draws load
# about 1 table in 10 (23 of 240 in four runs), and a run of 60 draws without one was seen under
# ASan.
_GOOD_TABLE = "x,y\n" + "\n".join(f"{-1.0 + k * 0.01!r},{0.01 * math.sin(k)!r}" for k in range(400))
_UNSORTED_TABLE = "x,y\n0.0,0.0\n0.02,0.0\n0.01,0.0\n"


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck), database=None)
@given(text=tables())
@example(text=_GOOD_TABLE + "\n")
@example(text=_UNSORTED_TABLE)
def test_random_terrain_tables_load_or_are_refused_with_the_file_named(her_fmu, tmp_path_factory,
                                                                       text):
    path = tmp_path_factory.mktemp("tables") / "fuzz_table.csv"
    path.write_text(text, encoding="utf-8")
    _table_stats["cases"] += 1
    try:
        p = Plant({"terrain.kind": 3, "terrain.file": str(path), "x0": 1.0}, fmu=her_fmu,
                  instance_name="table")
    except FMUError as exc:
        _table_stats["refused"] += 1
        assert any(w in str(exc) for w in ("fuzz_table.csv", "terrain", "wheel")), str(exc)
        return
    with p:
        _table_stats["loaded"] += 1
        for _ in range(20):
            if not p.step(H2):
                assert p.end_reason in ("flipped", "end_of_terrain", "discard")
                break
            assert all(math.isfinite(v) for v in p.output_values())


def test_zz_record_terrain_tables():
    """The table fuzz both refused and loaded tables, every case one or the other; records the
    counts (runs after the property test in file order)."""
    n = _table_stats["cases"]
    if not n:
        pytest.skip("the table property test did not run in this session")
    assert _table_stats["refused"] > 0 and _table_stats["loaded"] > 0, _table_stats
    assert _table_stats["refused"] + _table_stats["loaded"] == n, _table_stats
    record("terrain tables (random: empty, 1 point, unsorted, non-uniform, NaN, junk)", n,
           f"{_table_stats['refused']} refused with a message, "
           f"{_table_stats['loaded']} loaded and stepped")


# ---- regressions
# ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("r", [2.0**63 * 0.005, 1e308])
def test_huge_wheel_radius_terrain_window_overflow(her_fmu, r):
    """A huge wheel radius overflowed the terrain window size (size_t cast, 2 m + 8): the size check
    passed with wrapped values and the envelope loop ran with wrapped indices (UBSan: signed
    overflow)."""
    with pytest.raises(FMUError, match="too short for a wheel"):
        Plant({"r": r}, fmu=her_fmu)
    record("huge wheel radius (terrain window overflow)", 1, "fmi2Error 'too short for a wheel'")


def test_out_of_range_status_kind_enum_is_answered(make_plant):
    """An importer may pass any int as fmi2StatusKind / fmi2Type; reading it through the C++ enum
    was UB
    (UBSan: 'not a valid value for type fmi2StatusKind'). It is now answered as an int."""
    p = make_plant()
    f = p._f
    value = ctypes.c_double()
    flag = ctypes.c_int()
    for kind in (-1, 4, 99, 2**31 - 1):
        n0 = p._nlog
        assert f["fmi2GetRealStatus"](p.component, kind, ctypes.byref(value)) == 2
        assert f["fmi2GetBooleanStatus"](p.component, kind, ctypes.byref(flag)) == 2
        # regression (found by make fuzz): the functions that answer no kind took -1 for "their"
        # kind
        status = ctypes.c_int()
        assert f["fmi2GetStatus"](p.component, kind, ctypes.byref(status)) == 2
        assert f["fmi2GetIntegerStatus"](p.component, kind, ctypes.byref(flag)) == 2
        assert f["fmi2GetStringStatus"](p.component, kind, ctypes.byref(ctypes.c_char_p())) == 2
        assert p._nlog > n0
    md = p.model_description
    comp = f["fmi2Instantiate"](b"bad-type", 7, md.guid.encode(), None, ctypes.byref(p._callbacks),
                                0, 0)
    assert not comp
    record("out-of-range enum arguments", 9, "fmi2Discard / NULL with a logged reason")
