"""The paper's scenarios end to end (issue: DRTC and TVC, the master, the four scenarios) and the
master algorithm's contract: fixed step, ZOH, recording, CSV round trip, stop reasons."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from her_cosim import cli
from her_cosim.errors import ScenarioError
from her_cosim.master import RunResult, run
from her_cosim.metrics import METRIC_KEYS, metrics
from her_cosim.scenarios import BUILTIN, get_scenario, load_toml
from her_cosim.simulate import apply_sets, make_controller, simulate

_cache: dict[tuple[str, str], tuple[RunResult, dict]] = {}


def result(her_fmu, sid: str, ctrl: str) -> tuple[RunResult, dict]:
    if (sid, ctrl) not in _cache:
        res = simulate(BUILTIN[sid], ctrl, fmu=her_fmu)
        _cache[sid, ctrl] = (res, metrics(res, BUILTIN[sid].Vd))
    return _cache[sid, ctrl]


KP = 2.45  # 1/s, both controllers' speed gain
SLOPE = math.atan(0.2)  # the flat scenario's slope (rad)
M, G = 120.0, 9.8


def test_flat_drtc_speed_is_the_sampled_first_order_response(her_fmu):
    """DRTC's model is exact on the slope, so V_k = Vd (1 - (1 - Kp h)^k): t95 = ln 20 / Kp =
    1.2227 s to within a step (the first k with (1 - Kp h)^k <= 0.05 is 1222)."""
    res, m = result(her_fmu, "flat", "drtc")
    h, Vd = BUILTIN["flat"].h, BUILTIN["flat"].Vd
    k = np.arange(len(res.data))
    # measured 3.0e-7 m/s: the plant's a_L drifts a little within each held step (pitch, suspension)
    np.testing.assert_allclose(res["V_L"], Vd * (1 - (1 - KP * h) ** k), rtol=0, atol=3e-5)
    k95 = math.ceil(math.log(0.05) / math.log(1 - KP * h))
    assert m["t95"] == pytest.approx(k95 * h, abs=1e-12) and abs(m["t95"] - math.log(20) / KP) < h


@pytest.mark.parametrize("ctrl", ["drtc", "tvc"])
def test_flat_steady_power_and_normal_forces_are_the_statics(her_fmu, ctrl):
    """P_ss = m g sin(theta) V_ss; N1, N2 = the slope's hand statics with the controller's F1,
    F2."""
    from test_plant_physics import slope_statics

    res, m = result(her_fmu, "flat", ctrl)
    assert m["end_reason"] == "t_end"
    last = res.data[-2]  # the last row with a command
    # TVC compensates g sin(alpha), but the chassis pitches beta = alpha - theta ~ 1e-3 rad up the
    # slope, so it settles where Kp (Vd - V) = g (sin theta - sin alpha): 3.9 mm/s fast. DRTC
    # settles at Vd.
    Vd = BUILTIN["flat"].Vd
    V_ss = Vd + (G * (math.sin(last["alpha"]) - math.sin(SLOPE)) / KP if ctrl == "tvc" else 0.0)
    assert last["V_L"] == pytest.approx(V_ss, rel=4e-5)  # measured 4.1e-7 (DRTC), 3.9e-7 (TVC)
    # measured 3.5e-6 and 3.6e-6: the 2 s window starts while V is still 5e-5 from V_ss
    assert m["P_ss"] == pytest.approx(M * G * math.sin(SLOPE) * V_ss, rel=4e-4)
    N1, N2, alpha = slope_statics(last["wheel1.F"], last["wheel2.F"], SLOPE)
    # measured 1.0e-10 relative and 6.8e-11 rad at the last command (the residual acceleration)
    assert (last["wheel1.N"], last["wheel2.N"]) == pytest.approx((N1, N2), rel=1e-8)
    assert last["alpha"] == pytest.approx(alpha, abs=7e-9)
    # the 2 s means: measured 1.9e-6 relative
    assert m["N1_ss"] == pytest.approx(N1, rel=2e-4) and m["N2_ss"] == pytest.approx(N2, rel=2e-4)


def test_flat_drtc_respects_friction_and_tvc_overshoots(her_fmu):
    _, d = result(her_fmu, "flat", "drtc")
    _, t = result(her_fmu, "flat", "tvc")
    assert d["ratio_max"] <= 0.5 * (1 + 1e-12)  # on the friction bound at the start, never above
    assert d["ratio_max"] == pytest.approx(0.5, rel=1e-12)
    # lever h; the paper reports 0.64 > mu
    assert t["ratio2_max_1s"] == pytest.approx(0.6019, abs=1e-4)
    assert t["slip_fraction"] > 0 == d["slip_fraction"]


def test_rough_drtc_converges_and_keeps_more_normal_force(her_fmu):
    _, d = result(her_fmu, "rough", "drtc")
    _, t = result(her_fmu, "rough", "tvc")
    assert d["t95"] is not None and d["t95"] <= 1.5
    assert d["V_rms_err"] <= 0.05
    assert d["N2_min"] > t["N2_min"]
    assert t["V_rms_err"] > 5 * d["V_rms_err"]  # TVC cannot hold the speed (paper, Fig. 21)


def test_drtc_model_predicts_the_plant_acceleration(her_fmu):
    """Where DRTC's command lies on its segment and no wheel slips (saturated or not: D holds
    Fsat), its a_L prediction equals the plant's realised a_L."""
    res, _ = result(her_fmu, "rough", "drtc")
    d = res.data[:-1]
    free = (d["wheel1.slip"] == 0) & (d["wheel2.slip"] == 0) & (d["ctrl.case"] == 0)
    assert free.sum() > 7000
    # measured 2.2e-15 m/s2 (2.2e-14 relative): the same equations in Python and C++, rounding apart
    np.testing.assert_allclose(d["ctrl.a_pred"][free], d["a_L"][free], rtol=0, atol=2e-13)
    # and the plant really applies what DRTC commanded (measured 2.8e-14 N)
    np.testing.assert_allclose(d["wheel1.F"][free], d["ctrl.F1"][free], rtol=0, atol=3e-12)
    np.testing.assert_allclose(d["wheel2.F"][free], d["ctrl.F2"][free], rtol=0, atol=3e-12)


def test_master_records_every_step_and_roundtrips_csv(her_fmu, tmp_path):
    res, m = result(her_fmu, "flat", "drtc")
    n = int(round(BUILTIN["flat"].t_end / BUILTIN["flat"].h))
    assert res.steps == n and len(res.data) == n + 1
    assert res.names[0] == "time" and "wheel2.N" in res.names and "ctrl.a_des" in res.names
    np.testing.assert_array_equal(res["time"], np.arange(n + 1) * 1e-3)
    path = res.to_csv(tmp_path / "flat.csv")
    back = RunResult.from_csv(path)
    assert back.names == res.names
    for name in res.names:
        np.testing.assert_array_equal(back[name], res[name], err_msg=name)
    assert set(METRIC_KEYS) == set(m)


def test_output_interval_and_determinism(her_fmu):
    sc = BUILTIN["flat"].with_overrides(t_end=0.5)
    a = simulate(sc, "tvc", output_every=10, fmu=her_fmu)
    b = simulate(sc, "tvc", fmu=her_fmu)
    assert len(a.data) == 50 + 1  # t = 0, 0.01, ..., 0.49, then the final state at 0.5
    np.testing.assert_array_equal(a.data[:-1]["V_L"], b.data[:-1:10]["V_L"])
    np.testing.assert_array_equal(a.data[-1]["V_L"], b.data[-1]["V_L"])


def test_time_varying_desired_speed(her_fmu):
    from her_cosim.plant import Plant

    ctrl = make_controller("drtc", lambda t: 0.0 if t < 1.0 else 0.5)
    with Plant(BUILTIN["flat"].fmu_parameters(), fmu=her_fmu) as plant:
        res = run(plant, ctrl, 3.0, 1e-3)
    v = res["V_L"]
    t = res["time"]
    assert np.max(np.abs(v[t < 1.0])) < 1e-10  # holds still on the slope (measured 3.2e-13 m/s)
    # then the sampled first-order response to 0.5 m/s over 2 s (measured 6.0e-9 m/s off)
    assert v[-1] == pytest.approx(0.5 * (1 - (1 - KP * 1e-3) ** 2000), abs=6e-7)


class _Boom:
    diag_names = ("x",)

    def __init__(self, fail_at: int, nan: bool = False) -> None:
        self.k, self.fail_at, self.nan = 0, fail_at, nan

    def __call__(self, t, meas):
        self.k += 1
        if self.k > self.fail_at:
            if self.nan:
                return type("C", (), {"T1": math.nan, "T2": 0.0, "diag": {"x": 0.0}})()
            raise RuntimeError("motor driver offline")
        return type("C", (), {"T1": 10.0, "T2": 10.0, "diag": {"x": 1.0}})()


@pytest.mark.parametrize("nan", [False, True])
def test_controller_fault_stops_and_keeps_results(her_fmu, nan):
    from her_cosim.plant import Plant

    with Plant(fmu=her_fmu) as plant:
        res = run(plant, _Boom(100, nan), 1.0, 1e-3)
    assert res.end_reason.startswith("controller_error")
    assert ("non-finite" in res.end_reason) if nan else ("motor driver offline" in res.end_reason)
    assert res.steps == 100 and len(res.data) == 101
    assert res["time"][-1] == pytest.approx(0.1)


def test_end_of_terrain_is_a_stop_reason(her_fmu):
    sc = BUILTIN["flat"].with_overrides(plant={"terrain.x_max": 1.5}, t_end=5.0)
    res = simulate(sc, "drtc", fmu=her_fmu)
    assert res.end_reason == "end_of_terrain"
    assert res["time"][-1] < 5.0


def test_toml_scenario(tmp_path):
    p = tmp_path / "my.toml"
    p.write_text('base = "flat"\nVd = 0.8\ncontroller = "tvc"\n[plant]\nmu = 0.4\n[control]\nsf = '
                 '1.2\n')
    s = load_toml(p)
    assert (s.id, s.Vd, s.controller, s.terrain.slope) == ("my", 0.8, "tvc", 0.2)
    assert s.fmu_parameters()["mu"] == 0.4 and s.control == {"sf": 1.2}
    q = tmp_path / "sine.toml"
    q.write_text('[terrain]\nkind = "sine"\namplitude = 0.1\nwavelength = 2.0\n')
    assert get_scenario(q).fmu_parameters()["terrain.kind"] == 2


@pytest.mark.parametrize("text, match", [
    ("Vd = [", "not valid TOML"),
    ("Vd = 1.0\nspeed = 2", "unknown key"),
    ('base = "nope"', "not a built-in"),
    ("Vd = 1.0", "needs a \\[terrain\\]"),
    ('base = "flat"\nh = -1.0', "must be positive"),
    ('base = "flat"\ncontroller = "pid"', "controller must be one of"),
    ('[terrain]\nkind = "spiral"', "terrain kind"),
])
def test_bad_toml_is_one_clear_error(tmp_path, text, match):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ScenarioError, match=match):
        load_toml(p)


def test_set_overrides():
    s = apply_sets(BUILTIN["rough"],
                   ["Vd=0.3", "plant.mu=0.6", "control.sf=1.5", "plant.ideal_grip=true"])
    assert s.Vd == 0.3 and s.plant == {"mu": 0.6, "ideal_grip": True} and s.control == {"sf": 1.5}
    with pytest.raises(ScenarioError, match="unknown name"):
        apply_sets(BUILTIN["rough"], ["speed=1"])
    with pytest.raises(ScenarioError, match="NAME=VALUE"):
        apply_sets(BUILTIN["rough"], ["Vd"])


def test_cli_run_json_and_list(her_fmu, capsys, tmp_path):
    assert cli.main(["list"]) == 0
    listed = capsys.readouterr().out
    assert all(sid in listed for sid in BUILTIN)
    out = tmp_path / "r.csv"
    assert cli.main(["run", "flat", "--controller", "tvc", "--json", "--set", "t_end=1.0", "--out",
                     str(out)]) == 0
    m = json.loads(capsys.readouterr().out)
    assert set(m) == set(METRIC_KEYS) and m["t_end"] == pytest.approx(1.0) and m["steps"] == 1000
    # the CLI's JSON and CSV are the API's run, value for value (JSON keeps repr() of each float)
    res = simulate(BUILTIN["flat"].with_overrides(t_end=1.0), "tvc", fmu=her_fmu)
    expect = metrics(res, BUILTIN["flat"].Vd)
    assert {k: v for k, v in m.items() if k != "wall_s"} == {
        k: v for k, v in expect.items() if k != "wall_s"}
    back = RunResult.from_csv(out)
    assert back.names == res.names
    np.testing.assert_array_equal(back.data.tolist(), res.data.tolist())


@pytest.mark.parametrize("argv, match", [
    (["run", "nope"], "unknown scenario"),
    (["run", "flat", "--set", "plant.zz=1"], "unknown parameter"),
    (["run", "flat", "--set", "control.zz=1"], "bad controller option"),
    (["run", "flat", "--out", "/nonexistent-dir/r.csv"], "does not exist"),
])
def test_cli_errors_are_one_line(her_fmu, capsys, argv, match):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_controller_sees_only_what_it_declares(her_fmu):
    """A controller with ``inputs`` gets just those outputs (same values as the full read)."""
    from her_cosim.errors import ParameterError
    from her_cosim.plant import Plant

    seen = []

    class Probe:
        inputs = ("V_L", "wheel2.contact", "wheel1.gamma")
        diag_names = ()

        def __call__(self, t, meas):
            seen.append(dict(meas))
            return type("C", (), {"T1": 5.0, "T2": 5.0, "diag": {}})()

    with Plant(BUILTIN["flat"].fmu_parameters(), fmu=her_fmu) as plant:
        res = run(plant, Probe(), 0.01, 1e-3)
        full = plant.outputs()
        last = plant.reader(Probe.inputs)()
        with pytest.raises(ParameterError, match="not an output"):
            plant.reader(["V_L", "m"])
    assert set(seen[0]) == set(Probe.inputs) and len(seen) == 10
    assert last == {n: full[n] for n in Probe.inputs}
    assert res.steps == 10
