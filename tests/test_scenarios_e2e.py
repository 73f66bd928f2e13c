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


@pytest.mark.parametrize("ctrl", ["drtc", "tvc"])
def test_flat_reaches_speed_and_paper_power(her_fmu, ctrl):
    _, m = result(her_fmu, "flat", ctrl)
    assert m["end_reason"] == "t_end"
    assert m["t95"] is not None and m["t95"] <= 2.0
    assert m["P_ss"] == pytest.approx(231.0, abs=5.0)  # m g sin(theta) * 1 m/s
    assert m["N1_ss"] > m["N2_ss"]


def test_flat_drtc_respects_friction_and_tvc_overshoots(her_fmu):
    _, d = result(her_fmu, "flat", "drtc")
    _, t = result(her_fmu, "flat", "tvc")
    assert d["ratio_max"] <= 0.5 + 1e-3
    assert 0.55 <= t["ratio2_max_1s"] <= 0.70  # paper: 0.64 > mu at the start


def test_rough_drtc_converges_and_keeps_more_normal_force(her_fmu):
    _, d = result(her_fmu, "rough", "drtc")
    _, t = result(her_fmu, "rough", "tvc")
    assert d["t95"] is not None and d["t95"] <= 1.5
    assert d["V_rms_err"] <= 0.05
    assert d["N2_min"] > t["N2_min"]
    assert t["V_rms_err"] > 5 * d["V_rms_err"]  # TVC cannot hold the speed (paper, Fig. 21)


def test_drtc_model_predicts_the_plant_acceleration(her_fmu):
    """Where nothing saturates or slips, DRTC's a_L prediction equals the plant's realised a_L (1
    %)."""
    res, _ = result(her_fmu, "rough", "drtc")
    d = res.data[:-1]
    free = ((d["wheel1.slip"] == 0) & (d["wheel2.slip"] == 0) & (np.abs(d["wheel1.F_cmd"]) < 319.0)
            & (np.abs(d["wheel2.F_cmd"]) < 319.0) & (d["ctrl.case"] == 0)
            & (np.abs(d["a_L"]) > 0.05))
    assert free.sum() > 100
    np.testing.assert_allclose(d["ctrl.a_pred"][free], d["a_L"][free], rtol=1e-2, atol=1e-3)
    # and the plant really applies what DRTC commanded
    np.testing.assert_allclose(d["wheel1.F"][free], d["ctrl.F1"][free], rtol=1e-12, atol=1e-9)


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
    assert np.max(np.abs(v[t < 1.0])) < 1e-3  # holds still on the slope
    assert v[-1] == pytest.approx(0.5, abs=0.02)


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
    assert RunResult.from_csv(out).names[0] == "time"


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
