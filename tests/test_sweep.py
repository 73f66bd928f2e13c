"""Sweeps (her_cosim.sweep): spec parsing, the same table whatever the executor, resume, bad
specs."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

from her_cosim import cli
from her_cosim.errors import ScenarioError
from her_cosim.noise import NOISY_SIGNALS, NoisyMeasurements
from her_cosim.sweep import AXES, COLUMNS, load_spec, plan, read_rows, run_sweep

#: 2 terrains x 2 true frictions x 2 controllers = 8 short runs, with model error and sensor noise.
SMALL = textwrap.dedent("""
    name = "small"
    base = "rough"
    controllers = ["drtc", "tvc"]
    seed = 3
    [axes]
    terrain_seed = [0, 1]
    mu_true = [0.4, 0.6]
    Vd = 1.0
    t_end = 1.0
    mass_error = 0.05
    noise_gamma = 0.002
    noise_xi = 0.0005
""")


@pytest.fixture(scope="module")
def small_spec(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "small.toml"
    path.write_text(SMALL)
    return load_spec(path)


@pytest.fixture(scope="module")
def serial(small_spec, tmp_path_factory, her_fmu):
    """The small sweep with one worker: the reference table."""
    return run_sweep(small_spec, out=tmp_path_factory.mktemp("w1"), workers=1, progress=False,
                     fmu=her_fmu)


def test_plan_enumerates_the_product_with_controllers_innermost(small_spec):
    tasks = plan(small_spec)
    assert len(tasks) == small_spec.n_runs == 8
    assert [t.run_id for t in tasks] == [f"{k:05d}" for k in range(8)]
    assert [t.controller for t in tasks] == ["drtc", "tvc"] * 4
    assert [(t.inputs["terrain_seed"], t.inputs["mu_true"]) for t in tasks[::2]] == \
        [(0, 0.4), (0, 0.6), (1, 0.4), (1, 0.6)]
    assert len({t.key for t in tasks}) == 8
    assert all(set(t.inputs) == set(AXES) for t in tasks)
    # Defaults come from the base scenario and the nominal model.
    assert tasks[0].inputs["mu_est"] == 0.5 and tasks[0].inputs["sf"] == 1.0
    assert tasks[0].inputs["h"] == 1e-3


def test_axis_forms_ranges_groups_and_seeded_draws(tmp_path):
    text = textwrap.dedent("""
        base = "flat"
        controllers = "drtc"
        seed = 7
        samples = 3
        [axes]
        terrain_seed = {start = 2, stop = 8, step = 3}
        sf = {linspace = [1.0, 1.5, 3]}
        speed = [{Vd = 0.5, t_end = 8.0}, {Vd = 2.0, t_end = 5.0}]
        mass_error = {uniform = [-0.1, 0.1], n = 2}
        [random]
        noise_gamma = {uniform = [0.0, 0.01]}
        stiffness_error = {normal = [0.0, 0.05]}
    """)
    spec = load_spec(text=text)
    assert spec.n_runs == 2 * 3 * 2 * 2 * 3
    tasks = plan(spec)
    assert sorted({t.inputs["terrain_seed"] for t in tasks}) == [2, 5]
    assert sorted({t.inputs["sf"] for t in tasks}) == [1.0, 1.25, 1.5]
    assert {(t.inputs["Vd"], t.inputs["t_end"]) for t in tasks} == {(0.5, 8.0), (2.0, 5.0)}
    draws = sorted({t.inputs["mass_error"] for t in tasks})
    assert len(draws) == 2 and all(-0.1 <= d <= 0.1 for d in draws)
    joint = {(t.inputs["noise_gamma"], t.inputs["stiffness_error"]) for t in tasks}
    assert len(joint) == 3  # drawn jointly: 3 samples, not 3 x 3
    again = plan(load_spec(text=text))
    assert [t.key for t in again] == [t.key for t in tasks]  # seeded: the same plan every time
    assert plan(load_spec(text=text.replace("seed = 7", "seed = 8")))[0].key != tasks[0].key


def test_one_and_two_workers_give_the_same_table(serial, small_spec, tmp_path, her_fmu):
    two = run_sweep(small_spec, out=tmp_path / "w2", workers=2, progress=False, fmu=her_fmu)
    assert serial.ran == two.ran == 8 and serial.errors == 0
    assert two.table.read_bytes() == serial.table.read_bytes()
    rows = read_rows(serial.table)
    assert list(rows[0]) == list(COLUMNS)
    assert [r["run_id"] for r in rows] == [f"{k:05d}" for k in range(8)]
    assert all(r["end_reason"] == "t_end" and r["steps"] == 1000 for r in rows)
    assert all(isinstance(r["success"], bool) and r["N_min"] > 0 for r in rows)
    assert len({r["energy_per_m"] for r in rows if r["controller"] == "drtc"}) == 4
    report = serial.report.read_text()
    assert "| DRTC |" in report and "fig_mu_true.png" in report and "fig_terrains.png" in report
    for png in ("fig_mu_true.png", "fig_terrains.png"):
        assert (serial.out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_local_dask_cluster_gives_the_same_table(serial, small_spec, tmp_path, her_fmu):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0",
                                  scheduler_port=0, host="127.0.0.1") as cluster:
        res = run_sweep(small_spec, out=tmp_path / "dask", scheduler=cluster.scheduler_address,
                        progress=False,
                        fmu=her_fmu)
    assert res.ran == 8 and res.executor.startswith("dask.distributed")
    assert res.table.read_bytes() == serial.table.read_bytes()


def test_resume_after_interruption_redoes_nothing(serial, small_spec, tmp_path, her_fmu):
    out = tmp_path / "resume"
    seen: list[str] = []

    def interrupt_after_three(row):
        seen.append(row["key"])
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(small_spec, out=out, workers=1, progress=False, fmu=her_fmu,
                  on_result=interrupt_after_three)
    log = (out / "runs.jsonl").read_text().splitlines()
    assert len(log) >= 3
    # an interruption may also cut the line being written
    with (out / "runs.jsonl").open("a") as fh:
        fh.write('{"run_id": "00007", "key": "cut-in-the-mid')
    finished = {json.loads(line)["key"] for line in log}
    redone: list[str] = []
    res = run_sweep(small_spec, out=out, workers=2, progress=False, fmu=her_fmu,
                    on_result=lambda r: redone.append(r["key"]))
    assert res.reused == len(finished) and res.ran == 8 - len(finished)
    assert not set(redone) & finished
    assert res.table.read_bytes() == serial.table.read_bytes()
    again = run_sweep(small_spec, out=out, workers=2, progress=False, fmu=her_fmu)
    assert again.ran == 0 and again.reused == 8
    assert again.table.read_bytes() == serial.table.read_bytes()


def test_extended_spec_runs_only_the_new_points(serial, small_spec, tmp_path, her_fmu):
    import shutil

    out = tmp_path / "extend"
    shutil.copytree(serial.out, out)
    bigger = load_spec(text=SMALL.replace("terrain_seed = [0, 1]", "terrain_seed = [0, 1, 2]"))
    res = run_sweep(bigger, out=out, workers=1, progress=False, fmu=her_fmu, report=False)
    assert res.reused == 8 and res.ran == 4 and len(res.rows) == 12


def test_noise_and_model_error_reach_the_run(small_spec, her_fmu):
    import dataclasses

    from her_cosim.sweep import run_task

    task = dataclasses.replace(plan(small_spec, fmu=her_fmu)[0],
                               terrain_dir=str(small_spec.path.parent))
    ref = run_task(task)
    for change in ({"noise_gamma": 0.0}, {"noise_xi": 0.0}, {"mass_error": 0.0}):
        other = run_task(dataclasses.replace(task, inputs={**task.inputs, **change}))
        assert other["E"] != ref["E"], change
    assert run_task(task)["E"] == ref["E"]  # and the noise is seeded


def test_noise_wrapper_is_seeded_and_touches_only_gamma_and_xi():
    calls = []

    class Probe:
        diag_names = ("x",)

        def __call__(self, t, meas):
            calls.append(dict(meas))
            return None

    meas = {"V_L": 1.0, "alpha": 0.1, **{n: 0.0 for n in NOISY_SIGNALS}}
    for _ in range(2):
        ctrl = NoisyMeasurements(Probe(), 0.01, 0.001, seed=5)
        ctrl(0.0, meas)
        ctrl(0.001, meas)
    assert calls[0] == calls[2] and calls[1] == calls[3] and calls[0] != calls[1]
    assert calls[0]["V_L"] == 1.0 and calls[0]["alpha"] == 0.1 and meas["wheel1.gamma"] == 0.0
    g = np.array([[c["wheel1.gamma"], c["wheel2.gamma"]] for c in calls[:2]])
    assert np.all(np.abs(g) < 0.05) and np.all(g != 0)


def test_slippery_patch_axis_writes_a_mu_column(tmp_path, her_fmu):
    spec = load_spec(text=textwrap.dedent("""
        base = "flat"
        controllers = ["drtc"]
        patch = [0.0, 5.0]
        [axes]
        t_end = 1.0
        patch_mu = [0.15, 0.5]
    """))
    res = run_sweep(spec, out=tmp_path / "patch", workers=1, progress=False, fmu=her_fmu,
                    report=False)
    slippery, grippy = res.rows
    assert slippery["patch_mu"] == 0.15 and grippy["patch_mu"] == 0.5
    assert slippery["slip_time_fraction"] > 0.5 and grippy["slip_time_fraction"] < 0.05
    assert slippery["progress"] < grippy["progress"]
    tables = sorted((res.out / "terrains").glob("*.csv"))
    assert len(tables) == 2 and all(t.read_text().startswith("x,y,mu\n") for t in tables)


BAD_SPECS = {
    "unknown_axis": ("[axes]\nfriction = [0.3]\n", "unknown axis 'friction'"),
    "bad_value": ("[axes]\nmu_est = [0.5, -0.1]\n", "mu_est must be a finite number > 0, got -0.1"),
    "empty_list": ("[axes]\nVd = []\n", "the list of values is empty"),
    "bad_controller": ('controllers = ["pid"]\n', "controllers must be a non-empty list"),
    "bad_base": ('base = "moon"\n', "base 'moon' is neither a built-in scenario"),
    "unknown_key": ("worker = 3\n", "unknown key(s) worker"),
    "not_toml": ("[axes\n", "is not valid TOML"),
    "twice": ("[axes]\nVd = 1.0\nspeed = [{Vd = 0.5, t_end = 8.0}]\n", "axis 'Vd' is set twice"),
    "patch_missing": ("[axes]\npatch_mu = 0.2\n", "patch_mu needs patch"),
    "seed_float": ("[axes]\nterrain_seed = [1.5]\n", "terrain_seed must be an integer >= 0"),
}


@pytest.mark.parametrize("case", sorted(BAD_SPECS))
def test_bad_spec_is_one_clear_error_line(case, tmp_path, capsys):
    text, needle = BAD_SPECS[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match="bad.toml"):
        load_spec(path)
    assert cli.main(["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("her-cosim: error: ") and needle in err, err
    assert not (tmp_path / "out").exists()


def test_missing_spec_file_is_one_line(tmp_path, capsys):
    assert cli.main(["sweep", str(tmp_path / "nope.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such file" in err
