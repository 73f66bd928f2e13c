"""The plant FMU through fmpy: validation, simulate_fmu with and without input, state round-trips,
independent instances and bit-identical repeat runs."""

from __future__ import annotations

import hashlib
import subprocess
import sys

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from conftest import H2, H, drive

M, R, G = 120.0, 0.3, 9.8


def test_validate_fmu_reports_no_problem(her_fmu):
    assert validate_fmu(str(her_fmu)) == []


def test_model_description_capabilities(her_fmu):
    md = fmpy.read_model_description(str(her_fmu))
    cs = md.coSimulation
    assert md.fmiVersion == "2.0" and cs.modelIdentifier == "HER"
    assert cs.canHandleVariableCommunicationStepSize
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    names = {v.name for v in md.modelVariables}
    for n in ("T1", "T2", "x", "y", "alpha", "V_L", "wheel1.N", "wheel2.N", "flipped",
              "end_of_terrain"):
        assert n in names


def test_simulate_fmu_without_input_level_ground_at_rest(her_fmu):
    res = fmpy.simulate_fmu(str(her_fmu), stop_time=1.0, step_size=H, output_interval=0.01,
                            start_values={"terrain.slope": 0.0},
                            output=["x", "y", "alpha", "V_L", "wheel1.N", "wheel2.N"])
    assert res["time"][-1] == pytest.approx(1.0)
    for name in ("x", "y", "alpha"):
        assert np.ptp(res[name]) < 1e-9, name
    assert np.max(np.abs(res["V_L"])) < 1e-9
    np.testing.assert_allclose(res["wheel1.N"], M * G / 2, rtol=1e-6)
    np.testing.assert_allclose(res["wheel2.N"], M * G / 2, rtol=1e-6)


def _torque_input(t_on: float = 0.5, t_end: float = 2.0, T: float = 60.0) -> np.ndarray:
    return np.array([(0.0, 0.0, 0.0), (t_on, 0.0, 0.0), (t_on, T, T), (t_end, T, T)],
                    dtype=[("time", np.float64), ("T1", np.float64), ("T2", np.float64)])


def test_simulate_fmu_with_torque_input_accelerates_as_m_a_equals_F(her_fmu):
    res = fmpy.simulate_fmu(str(her_fmu), stop_time=2.0, step_size=H, output_interval=0.01,
                            start_values={"terrain.slope": 0.0}, input=_torque_input(),
                            output=["x", "V_L", "a_L", "wheel1.F", "wheel2.F"])
    t = res["time"]
    before = t < 0.5 - 1e-9
    assert np.max(np.abs(res["V_L"][before])) < 1e-9
    a_expected = 2 * 60.0 / (R * M)  # (T1 + T2) / (r m) on level ground
    late = t > 1.0
    np.testing.assert_allclose(res["a_L"][late], a_expected, rtol=0.02)
    assert res["V_L"][-1] == pytest.approx(a_expected * 1.5, rel=0.05)
    assert res["x"][-1] > res["x"][0] + 1.0


def test_plant_matches_simulate_fmu(her_fmu, make_plant):
    # a step that is a power of 2: fmpy's step sizes (next point - time) are then exactly h
    res = fmpy.simulate_fmu(str(her_fmu), stop_time=1.0, step_size=H2, output_interval=H2,
                            start_values={"terrain.slope": 0.2},
                            input=np.array([(0.0, 60.0, 60.0), (1.0, 60.0, 60.0)],
                                           dtype=[("time", "f8"), ("T1", "f8"), ("T2", "f8")]),
                            output=["x", "V_L", "wheel2.N"])
    p = make_plant({"terrain.slope": 0.2})
    out = drive(p, 1.0, 60.0, 60.0, h=H2)
    idx = [p.output_names.index(n) for n in ("x", "V_L", "wheel2.N")]
    for j, name in zip(idx, ("x", "V_L", "wheel2.N")):
        np.testing.assert_array_equal(out[:, j], res[name][1:], err_msg=name)


def test_plant_at_rest_on_slope_holds_position(make_plant):
    p = make_plant({"terrain.slope": 0.2})
    F_hold = p.get("F_hold")
    o0 = p.outputs()
    T = F_hold * R
    out = drive(p, 1.0, T, T)
    j = p.output_names.index("x")
    assert np.max(np.abs(out[:, j] - o0["x"])) < 1e-6
    assert o0["wheel1.N"] > o0["wheel2.N"]
    cos_t = 1 / np.sqrt(1 + 0.2**2)
    assert o0["wheel1.N"] + o0["wheel2.N"] == pytest.approx(M * G * cos_t, rel=5e-3)


def test_get_set_state_roundtrip_is_bit_exact(make_plant):
    p = make_plant({"terrain.kind": 3, "terrain.file": "rough_seed6.csv"})
    drive(p, 0.3, 80.0, 70.0)
    s = p.get_state()
    t_saved = p.time
    a = drive(p, 0.5, 90.0, 50.0)
    p.set_state(s)
    assert p.time == t_saved
    b = drive(p, 0.5, 90.0, 50.0)
    p.free_state(s)
    assert a.shape == b.shape and np.array_equal(a, b)


def test_serialize_roundtrip_is_bit_exact_in_another_instance(make_plant):
    params = {"terrain.kind": 3, "terrain.file": "rough_seed6.csv"}
    p = make_plant(params)
    drive(p, 0.3, 80.0, 70.0)
    blob = p.serialize()
    assert isinstance(blob, bytes) and len(blob) > 0
    a = drive(p, 0.5, 90.0, 50.0)
    q = make_plant(params, instance_name="copy")
    q.deserialize(blob)
    b = drive(q, 0.5, 90.0, 50.0)
    assert np.array_equal(a, b)
    p.deserialize(blob)
    c = drive(p, 0.5, 90.0, 50.0)
    assert np.array_equal(a, c)


def test_two_instances_interleaved_equal_one_alone(make_plant):
    params = {"terrain.kind": 2, "terrain.amplitude": 0.35, "terrain.wavelength": 3.0}
    alone = drive(make_plant(params), 1.0, 70.0, 70.0)
    p1 = make_plant(params, instance_name="a")
    p2 = make_plant({**params, "m": 150.0}, instance_name="b")
    p3 = make_plant(params, instance_name="c")
    for p, T in ((p1, 70.0), (p2, 10.0), (p3, 70.0)):
        p.set_torques(T, T)
    rows1, rows3 = [], []
    for _ in range(len(alone)):
        for p in (p1, p2, p3):
            assert p.step(H)
        rows1.append(p1.output_values())
        rows3.append(p3.output_values())
    assert np.array_equal(np.array(rows1), alone)
    assert np.array_equal(np.array(rows3), alone)


_RUN = """
import hashlib, numpy as np
from her_cosim.plant import Plant
with Plant({"terrain.kind": 3, "terrain.file": "rough_seed6.csv"}, fmu=%r) as p:
    p.set_torques(90.0, 60.0)
    rows = []
    for _ in range(500):
        p.step(1e-3)
        rows.append(p.output_values())
print(hashlib.sha256(np.array(rows).tobytes()).hexdigest())
"""


def test_results_bit_identical_across_runs_and_processes(her_fmu, make_plant):
    params = {"terrain.kind": 3, "terrain.file": "rough_seed6.csv"}
    a = drive(make_plant(params), 0.5, 90.0, 60.0)
    b = drive(make_plant(params), 0.5, 90.0, 60.0)
    assert np.array_equal(a, b)
    digest = hashlib.sha256(a.tobytes()).hexdigest()
    out = subprocess.run([sys.executable, "-c", _RUN % str(her_fmu)], capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip() == digest


def test_reset_returns_to_the_initial_state(make_plant):
    p = make_plant({"terrain.slope": 0.2, "x0": 1.0})
    o0 = p.outputs()
    drive(p, 0.2, 100.0, 100.0)
    assert p.outputs()["x"] != o0["x"]
    p.reset()
    assert p.time == 0.0 and not p.terminated
    assert p.outputs() == o0


def test_end_of_terrain_discards_and_keeps_last_valid_outputs(make_plant):
    p = make_plant({"terrain.slope": 0.0, "terrain.x_min": -3.0, "terrain.x_max": 2.0})
    p.set_torques(90.0, 90.0)
    last = None
    for _ in range(5000):
        if not p.step(H):
            break
        last = p.outputs()
    assert p.terminated and p.end_reason == "end_of_terrain"
    assert not p.step(H)
    assert "end of the terrain" in p.log[-1][2]
    o = p.outputs()
    assert o["end_of_terrain"] == 1.0 and o["flipped"] == 0.0
    assert all(np.isfinite(v) for v in o.values())
    assert o["x"] == pytest.approx(last["x"], abs=0.01)


def test_end_of_terrain_flag_is_raised_after_the_discard(make_plant):
    p = make_plant({"terrain.slope": 0.0, "terrain.x_min": -3.0, "terrain.x_max": 2.0})
    p.set_torques(90.0, 90.0)
    while p.step(H):
        pass
    assert p.outputs()["end_of_terrain"] == 1.0


def test_outputs_names_and_types(make_plant):
    p = make_plant()
    o = p.outputs()
    assert list(o) == p.output_names
    assert all(isinstance(v, float) for v in o.values())
    assert len(p.output_values()) == len(p.output_names)
    with p:
        pass
    p.close()  # idempotent
