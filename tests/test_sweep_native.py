"""Sweeps on the native loop: ``drtc-native``/``tvc-native`` run through ``her-hil --batch`` and
give
the Python sweep's table (1 worker, 2 workers, a local Dask cluster); bad specs are one line."""

from __future__ import annotations

import textwrap

import pytest

from her_cosim import cli
from her_cosim.errors import HerError, ScenarioError
from her_cosim.native.batch import HilBatch
from her_cosim.scenarios import BUILTIN
from her_cosim.sweep import COLUMNS, load_spec, on_native, read_rows, run_sweep
from her_cosim.sweep.bench import compare_rows, reduced_spec_text

#: 2 terrains x 2 true frictions x 2 speeds x 2 laws = 16 short runs with model error. mu_true 0.15
#: fails on some terrains and stalls at 1.5 m/s, so the flags are not all alike.
SPEC = textwrap.dedent("""
    name = "small_native"
    base = "rough"
    controllers = {controllers}
    [axes]
    terrain_seed = [0, 1]
    mu_true = [0.15, 0.6]
    speed = [{{Vd = 0.5, t_end = 1.5}}, {{Vd = 1.5, t_end = 1.5}}]
    mass_error = 0.05
""")


def _spec(tmp_path_factory, controllers: str):
    path = tmp_path_factory.mktemp("spec") / "small.toml"
    path.write_text(SPEC.format(controllers=controllers))
    return load_spec(path)


@pytest.fixture(scope="module")
def python_table(tmp_path_factory, her_fmu):
    spec = _spec(tmp_path_factory, '["drtc", "tvc"]')
    return run_sweep(spec, out=tmp_path_factory.mktemp("py"), workers=1, progress=False,
                     fmu=her_fmu,
                     report=False)


@pytest.fixture(scope="module")
def native_spec(tmp_path_factory):
    return _spec(tmp_path_factory, '["drtc-native", "tvc-native"]')


def _assert_same_as_python(python_table, res) -> None:
    """Every column but run id, key and controller name is identical: the C++ laws are bit-identical
    to the Python ones (tests/test_native_equality.py), her-hil records the plant's outputs the
    Python master records, and both rows come from the same metrics code, so the measured difference
    is exactly 0 and the test asserts that."""
    assert res.errors == 0 and python_table.errors == 0
    py, nat = read_rows(python_table.table), read_rows(res.table)
    assert list(nat[0]) == list(COLUMNS)
    cmp = compare_rows(py, nat)
    assert cmp == {"points": 16, "equal_flags": True, "max_rel_diff": 0.0, "other_differences": []}
    for a, b in zip(py, nat):
        assert {k: v for k, v in a.items() if k not in ("key", "controller")} == \
            {k: v for k, v in b.items() if k not in ("key", "controller")}


def test_python_table_has_varied_outcomes(python_table):
    rows = read_rows(python_table.table)
    assert {r["success"] for r in rows} == {True, False}
    assert {r["stalled"] for r in rows} == {True, False}
    # TVC knows nothing of friction: some runs coincide
    assert len({r["x_end"] for r in rows}) >= 12


def test_native_sweep_one_worker_equals_python(python_table, native_spec, tmp_path, her_fmu):
    res = run_sweep(native_spec, out=tmp_path / "n1", workers=1, progress=False, fmu=her_fmu)
    assert res.ran == 16
    assert [r["controller"] for r in res.rows[:2]] == ["drtc-native", "tvc-native"]
    _assert_same_as_python(python_table, res)
    report = res.report.read_text()
    assert "| DRTC (native) |" in report and "| TVC (native) |" in report
    assert "Paired comparison" in report


def test_native_sweep_two_workers_equals_python(python_table, native_spec, tmp_path, her_fmu):
    res = run_sweep(native_spec, out=tmp_path / "n2", workers=2, progress=False, fmu=her_fmu,
                    report=False)
    assert res.executor == "processes (2 workers)"
    _assert_same_as_python(python_table, res)


def test_native_sweep_on_local_dask_cluster_equals_python(python_table, native_spec, tmp_path,
                                                          her_fmu):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0",
                                  scheduler_port=0, host="127.0.0.1") as cluster:
        res = run_sweep(native_spec, out=tmp_path / "dask", scheduler=cluster.scheduler_address,
                        progress=False, fmu=her_fmu, report=False)
    assert res.ran == 16 and res.executor.startswith("dask.distributed")
    _assert_same_as_python(python_table, res)


def test_batch_reports_a_failed_run_and_goes_on(her_fmu):
    """A run her-hil refuses is one error line; the same process runs the next one."""
    b = HilBatch()
    try:
        good = BUILTIN["flat"].with_overrides(t_end=0.2)
        first = b.run(good, "drtc-native", fmu=her_fmu)
        with pytest.raises(HerError, match=r"^her-hil: error: plant: no variable 'nope'"):
            b.run(good.with_overrides(plant={"nope": 1.0}), "drtc-native", fmu=her_fmu)
        pid = b._proc.pid
        again = b.run(good, "drtc-native", fmu=her_fmu)
        assert b._proc.pid == pid  # the same process
        assert again.metrics == {**first.metrics, "wall_s": again.metrics["wall_s"]}
        assert again.result.data.tobytes() == first.result.data.tobytes()
    finally:
        b.close()


def test_reduced_study_spec_keeps_the_study_but_the_seeds():
    py, nat = (load_spec(text=reduced_spec_text(3, n)) for n in (False, True))
    assert py.n_runs == nat.n_runs == 3 * 3 * 2
    assert nat.controllers == ("drtc-native", "tvc-native") and py.controllers == ("drtc", "tvc")


def test_on_native_maps_the_laws_and_refuses_noise():
    spec = load_spec(text='controllers = ["drtc", "tvc"]\n[axes]\nVd = [0.5, 1.0]\n')
    nat = on_native(spec)
    assert nat.controllers == ("drtc-native", "tvc-native") and nat.dimensions == spec.dimensions
    noisy = load_spec(text='controllers = ["tvc"]\n[axes]\nnoise_xi = 0.001\n')
    with pytest.raises(ScenarioError, match="tvc-native run on the native loop her-hil, which has "
                                            "no measurement noise: axis noise_xi"):
        on_native(noisy)


BAD = {
    "unknown_implementation": ('controllers = ["drtc-cuda"]\n',
                               "controllers must be a non-empty list of "
                               "distinct names among drtc, tvc, drtc-native, tvc-native, got "
                               "['drtc-cuda']"),
    "noise_on_native": ('controllers = ["drtc", "tvc-native"]\n[axes]\nnoise_gamma = [0.0, 0.01]\n',
                        "tvc-native run on the native loop her-hil, which has no measurement "
                        "noise: "
                        "axis noise_gamma needs the Python controllers"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_native_spec_is_one_clear_line(case, tmp_path, capsys):
    text, needle = BAD[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError):
        load_spec(path)
    assert cli.main(["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("her-cosim: error: ") and needle in err, err
