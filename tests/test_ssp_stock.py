"""An exported SSP runs its scenario in a stock importer: ``fmpy.ssp.simulation.simulate_ssp``
without our adapter ignores the ParameterBindings, so the scenario must be in the FMU copies'
start values, and (the FMI contract) a declared start value must be what the binary uses.

Before, on an exported ``flat`` it ran the default terrain (level ground): x = 5.591 m and
T1 = 1.7e-5 N.m at the end instead of 5.48 m and 38.6 N.m.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from her_cosim.cli import main
from her_cosim.errors import FMUError
from her_cosim.plant import Plant

#: simulate_ssp as it comes, and our master with Jacobi coupling (what fmpy does) on the same
#: archive, in a child process (a pythonfmu host may crash: see README, Other masters).
_STOCK = """
import json, sys
from fmpy.ssp.simulation import simulate_ssp
from her_cosim.ssp import load_ssp, run_ssp
path = sys.argv[1]
system = load_ssp(path); sc = system.scenario()
ours = run_ssp(system, coupling="jacobi"); system.close()
r = simulate_ssp(path, stop_time=sc.t_end, step_size=sc.h)
# fmpy's last row is at t_end - h (it records before each step); ours is that row's neighbour
print(json.dumps({"stock": {n: float(r["plant." + n][-1]) for n in ("x", "T1", "T2")},
                  "ours": {n: float(ours[n][-2]) for n in ("x", "T1", "T2")}}))
"""

CASES = {"flat-drtc": ["flat", "--controller", "drtc"],
         "rough-tvc-overrides": ["rough", "--controller", "tvc", "--set", "plant.mu=0.4",
                                 "--set", "control.sf=1.2", "--set", "control.mu=0.45"]}


@pytest.fixture(scope="module", params=sorted(CASES))
def exported(request, tmp_path_factory):
    path = tmp_path_factory.mktemp("stock") / f"{request.param}.ssp"
    assert main(["export-ssp", *CASES[request.param], "--out", str(path)]) == 0
    return path


def test_a_stock_importer_runs_the_exported_scenario(exported):
    proc = subprocess.run([sys.executable, "-c", _STOCK, str(exported)], capture_output=True,
                          text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    s, o = r["stock"], r["ours"]
    # fmpy starts every connector at 0, so its first command acts a few steps late: measured
    # 2.6 mm behind on flat at 1 m/s, 0.15 mm on rough (the wrong scenario was 0.11 m away)
    assert abs(s["x"] - o["x"]) < 0.01, r
    # the end torques, in steady state: measured 3.5e-9 (flat) and 1.5e-6 (rough) relative
    # (T1 = 1.7e-5 N.m against 38.6 N.m before)
    for t in ("T1", "T2"):
        assert abs(s[t] - o[t]) <= 2e-4 * abs(o[t]), r


def test_the_plant_copy_declares_the_start_values_its_binary_uses(exported, tmp_path):
    """Instantiated and read back without any value set: every parameter is its declared start."""
    with zipfile.ZipFile(exported) as z:
        (tmp_path / "HER.fmu").write_bytes(z.read("resources/HER.fmu"))
    fmu = tmp_path / "HER.fmu"
    md = read_model_description(str(fmu))
    params = [v for v in md.modelVariables if v.causality == "parameter"]
    unzipped = tmp_path / "HER"
    zipfile.ZipFile(fmu).extractall(unzipped)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipped),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="starts")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()  # parameters are read here, none was set
    try:
        for v in params:
            get = {"Real": slave.getReal, "Integer": slave.getInteger,
                   "Boolean": slave.getBoolean, "String": slave.getString}[v.type]
            value = get([v.valueReference])[0]
            declared = {"Real": float, "Integer": int, "Boolean": lambda t: t in ("true", "1"),
                        "String": str}[v.type](v.start if v.start is not None else "")
            value = value.decode() if isinstance(value, bytes) else value
            assert value == declared, (v.name, value, v.start)
    finally:
        slave.freeInstance()
    with zipfile.ZipFile(fmu) as z:
        assert b"terrain.kind" in z.read("resources/start_values.txt")


def test_a_bad_start_values_file_is_refused_at_instantiation(tmp_path):
    """One message naming the file's line; the FMU the build makes has no such file."""
    from her_cosim.fmu import fmu_path

    src = fmu_path()
    with zipfile.ZipFile(src) as z:
        assert "resources/start_values.txt" not in z.namelist()
    out = io.BytesIO()
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(out, "w") as zout:
        for info in zin.infolist():
            zout.writestr(info, zin.read(info))
        zout.writestr("resources/start_values.txt", "mu = 0.4\nspeed = 3\n")
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(out.getvalue())
    with pytest.raises(FMUError, match="start_values.txt line 2: 'speed' is not a parameter"):
        Plant(fmu=bad)
