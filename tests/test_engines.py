"""The same SSP in every engine (her_cosim.engines): the Jacobi masters (libcosim, fmpy's
simulate_ssp, Ecos, the parallel FMU container) against ``her-cosim run --coupling jacobi``, the
sequential container against ``her-cosim run``, on flat and rough with DRTC for 1 s; the cosim
command's CSV and JSON; one-line errors."""

from __future__ import annotations

import io
import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from her_cosim.cli import main
from her_cosim.engines import ENGINES, EngineError, run_system
from her_cosim.engines.report import FEEDTHROUGH
from her_cosim.master import RunResult
from her_cosim.metrics import METRIC_KEYS
from her_cosim.scenarios import get_scenario
from her_cosim.simulate import simulate
from her_cosim.ssp import export_ssp

CASES = ("flat", "rough")
#: Compared at every recorded point (the issue's criterion: <= 1e-9 relative).
SIGNALS = ("x", "V_L", "T1", "T2")
#: (engine, coupling) -> largest relative difference allowed on SIGNALS against our master with that
# coupling.
#: fmpy, Ecos and the container pass the FMUs exactly the master's arguments: bit for bit (measured
# 0).
#: libcosim passes doStep's step as the difference of two nanosecond time points converted to s,
# which is
#: not exactly h: measured 1.5e-13 (rough) and 6e-16 (flat) relative, so 1e-11 (about 100x; the
# issue's
#: bound is 1e-9).
TOLERANCE = {
    ("libcosim", "jacobi"): 1e-11,
    ("fmpy", "jacobi"): 0.0,
    ("ecos", "jacobi"): 0.0,
    ("container", "jacobi"): 0.0,
    ("container", "gauss-seidel"): 0.0,
    ("her", "jacobi"): 0.0,
    ("her", "gauss-seidel"): 0.0,
}


@pytest.fixture(scope="module")
def ssps(tmp_path_factory, her_fmu):
    """flat and rough, 1 s, DRTC: the scenario and its SSP."""
    folder = tmp_path_factory.mktemp("engines")
    out = {}
    for sid in CASES:
        scenario = get_scenario(sid).with_overrides(t_end=1.0)
        out[sid] = scenario, export_ssp(scenario, folder / f"{sid}.ssp", controller="drtc")
    return out


@pytest.fixture(scope="module")
def references(ssps):
    """``her-cosim run`` and ``her-cosim run --coupling jacobi`` of each case (the Python class)."""
    return {
        (sid, c): simulate(s.with_overrides(coupling=c), "drtc")
        for sid, (s, _) in ssps.items()
        for c in ("gauss-seidel", "jacobi")
    }


@pytest.mark.parametrize("sid", CASES)
@pytest.mark.parametrize("engine, coupling", list(TOLERANCE))
def test_engine_agrees_with_our_master_of_the_same_coupling(
    ssps, references, sid, engine, coupling
):
    res = run_system(ssps[sid][1], engine, coupling=coupling)
    ref = references[(sid, coupling)]
    assert res.meta["coupling"] == coupling and res.end_reason == "t_end" and res.steps == 1000
    assert res.names == ref.names  # same columns as her-cosim run --out
    np.testing.assert_array_equal(res["time"], ref["time"])
    for s in SIGNALS:
        a, b = ref[s], res[s]
        assert np.array_equal(np.isnan(a), np.isnan(b)), s  # the final row has no command in both
        ok = np.isfinite(a)
        err = np.max(np.abs(a[ok] - b[ok])) / np.max(np.abs(a[ok]))
        assert err <= TOLERANCE[(engine, coupling)], f"{engine} {coupling} {s}: {err:.3g}"
    # The run is a closed loop that moved: DRTC accelerates the robot towards Vd.
    assert res["x"][-1] > 0.1 and res["V_L"][-1] > 0.5 * ssps[sid][0].Vd


#: Metrics that do not read the final row's torque-dependent outputs (the rows with a command only).
SAME_METRICS = (
    "t95",
    "V_end",
    "V_rms_err",
    "P_ss",
    "P_mean",
    "E",
    "N1_ss",
    "N2_ss",
    "slip_fraction",
    "t_first_contact_loss",
    "flipped",
    "end_reason",
    "x_end",
    "t_end",
    "steps",
)


def test_cosim_writes_the_csv_and_json_of_run(ssps, tmp_path, capsys):
    assert (
        main(
            [
                "cosim",
                str(ssps["rough"][1]),
                "--engine",
                "ecos",
                "--out",
                str(tmp_path / "ecos.csv"),
                "--json",
            ]
        )
        == 0
    )
    cosim = json.loads(capsys.readouterr().out)
    assert (
        main(
            [
                "run",
                "rough",
                "--set",
                "t_end=1",
                "--coupling",
                "jacobi",
                "--out",
                str(tmp_path / "run.csv"),
                "--json",
            ]
        )
        == 0
    )
    run = json.loads(capsys.readouterr().out)
    assert list(cosim) == list(run) == list(METRIC_KEYS)
    assert {k: cosim[k] for k in SAME_METRICS} == {k: run[k] for k in SAME_METRICS}
    a, b = (RunResult.from_csv(tmp_path / f) for f in ("run.csv", "ecos.csv"))
    assert a.names == b.names and a.names[0] == "time"
    for name in a.names:  # bit for bit, but for the final row's torque-dependent outputs
        rows = slice(None, -1) if name in FEEDTHROUGH else slice(None)
        np.testing.assert_array_equal(a[name][rows], b[name][rows], err_msg=name)


def test_torque_dependent_outputs_are_read_before_the_next_torques(ssps):
    """fmpy's SSP master and the container read the plant after doStep: the same values, bit for
    bit, and
    not our master's y(x_k, u_k) (the command changes between steps)."""
    fm, co = (run_system(ssps["rough"][1], e, coupling="jacobi") for e in ("fmpy", "container"))
    for name in FEEDTHROUGH:
        np.testing.assert_array_equal(fm[name], co[name], err_msg=name)
    assert (
        np.max(
            np.abs(
                fm["wheel1.N"]
                - simulate(ssps["rough"][0].with_overrides(coupling="jacobi"), "drtc")["wheel1.N"]
            )
        )
        > 1e-3
    )


def test_unknown_engine_is_one_line(ssps, capsys):
    ssp = str(ssps["flat"][1])
    assert main(["cosim", ssp, "--engine", "openmodelica"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "invalid choice: 'openmodelica'" in err
    assert all(name in err for name in ENGINES), err
    with pytest.raises(EngineError, match="unknown engine 'x'"):
        run_system(ssp, "x")


def test_a_coupling_the_engine_does_not_implement_is_one_line(ssps, capsys):
    assert (
        main(["cosim", str(ssps["flat"][1]), "--engine", "libcosim", "--coupling", "gauss-seidel"])
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--engine libcosim implements --coupling jacobi" in err


def test_ssp_without_step_size_is_one_line_in_every_native_engine(ssps, tmp_path, capsys):
    """libcosim segfaulted on an SSP without a step size or the OSP annotation: refused first."""
    src = ssps["flat"][1]
    bad = tmp_path / "no_step.ssp"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "SystemStructure.ssd":
                data = data.replace(b"FixedStepAlgorithm", b"VariableStepAlgorithm")
            zout.writestr(info, data)
    for name in ("libcosim", "ecos"):
        assert main(["cosim", str(bad), "--engine", name]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "no step size" in err and str(bad) in err, err
        assert err.startswith(f"her-cosim: error: {bad}: "), err  # the child's line, as it wrote it


def test_a_controller_fmu_from_another_controllers_version_is_one_line(ssps, tmp_path, capsys):
    """The controller FMU refuses to run under another ``controllers`` package than the one bundled
    in it, and pythonfmu crashed its host on that refusal (a segfault in our master's process):
    refused before any engine
    instantiates it."""
    bad = tmp_path / "stale.ssp"
    with zipfile.ZipFile(ssps["flat"][1]) as zin, zipfile.ZipFile(bad, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "resources/DRTC.fmu":
                buf = io.BytesIO()
                with zipfile.ZipFile(io.BytesIO(data)) as fin, zipfile.ZipFile(buf, "w") as fout:
                    for m in fin.infolist():
                        body = fin.read(m)
                        if m.filename == "resources/her_controller.json":
                            cfg = json.loads(body)
                            cfg["controllers_sha256"] = "0" * 64
                            body = json.dumps(cfg).encode()
                        fout.writestr(m, body)
                data = buf.getvalue()
            zout.writestr(info, data)
    for name in ("her", "libcosim"):
        assert main(["cosim", str(bad), "--engine", name]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "built from another version of controllers/" in err, err
    # Our master in its own process (``run FILE.ssp``) is refused before fmi2Instantiate too; run in
    # a child so that a regression (the segfault) fails this test instead of killing the session.
    child = subprocess.run(
        [sys.executable, "-m", "her_cosim", "run", str(bad)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert child.returncode == 2, (child.returncode, child.stderr)
    assert child.stderr.count("\n") == 1, child.stderr
    assert "built from another version of controllers/" in child.stderr, child.stderr


def test_missing_ssp_file_is_one_line(tmp_path, capsys):
    assert main(["cosim", str(tmp_path / "nope.ssp"), "--engine", "ecos"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such file" in err


def test_engine_versions_are_known():
    for e in ENGINES.values():
        assert e.version() != "not installed", e.package


def test_the_stability_analysis_predicts_what_one_sample_of_delay_does():
    """Jacobi is Gauss-Seidel with one more sample of delay (the report's delay section): on the 0.2
    slope DRTC keeps both wheels in grip, so the sampled loop of the stability analysis at the trim,
    answering the Vd step
    from rest with and without the extra sample, gives the runs' V_L(Jacobi) - V_L(GS). Measured:
    2.4e-6 of
    the difference's peak (0.9 mm/s) over 1 s; the tolerance is about 100x that."""
    from her_cosim.engines.report import step_from_rest
    from her_cosim.stability import analyse

    s = get_scenario("flat").with_overrides(t_end=1.0)
    model = analyse(s, ["drtc"], hs=[s.h], kps=[2.45], delays=(0, 1)).models["drtc"][0]
    gs, jac = simulate(s, "drtc"), simulate(s.with_overrides(coupling="jacobi"), "drtc")
    runs = jac["V_L"] - gs["V_L"]
    predicted = step_from_rest(model.loop(2.45, s.h, 1), len(runs), s.Vd) - step_from_rest(
        model.loop(2.45, s.h, 0), len(runs), s.Vd
    )
    assert 5e-4 < np.max(np.abs(runs)) < 2e-3
    assert np.max(np.abs(predicted - runs)) <= 2.5e-4 * np.max(np.abs(runs))


def test_a_crashing_child_is_one_error_line(tmp_path):
    """A native engine that aborts (as pythonfmu 0.7's double release did at exit: free(): corrupted
    unsorted chunks) kills only the worker process; the parent reports the signal and the child's
    last line."""
    import subprocess
    import sys

    from her_cosim.engines.worker import check_child

    code = (
        "import os, sys; print('free(): corrupted unsorted chunks', file=sys.stderr, flush=True); "
        "os.abort()"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert proc.returncode < 0
    with pytest.raises(EngineError) as exc:
        check_child("ecos", tmp_path / "loop.ssp", proc)
    msg = str(exc.value)
    assert (
        "\n" not in msg and "engine ecos crashed (SIGABRT)" in msg and "free(): corrupted" in msg
    ), msg
