"""DRTC.fmu / TVC.fmu in a C host (tests/c_host/fmi2_cs_host.c: dlopen + the FMI 2.0 C API, like
fmuCheck or
a C++ master): libpython 3.11 must be loaded first (LD_PRELOAD); then the outputs are the Python
class's
bit for bit, errors come through the logger, and the process exits cleanly (pythonfmu starts and
finalizes
its own interpreter)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sysconfig
import zipfile
from pathlib import Path

import fmpy
import pytest

from controllers import TVC
from her_cosim.controller_fmu import controller_fmu_path

HOST_SOURCE = Path(__file__).parent / "c_host" / "fmi2_cs_host.c"
FMI2_HEADERS = Path(__file__).parent.parent / "fmu" / "include" / "fmi2"
#: The libpython of this interpreter: what a C host must preload (README, "Controller FMUs").
LIBPYTHON = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (make deps installs g++/gcc)")
    exe = tmp_path_factory.mktemp("c_host") / "fmi2_cs_host"
    subprocess.run(
        [
            cc,
            "-O1",
            "-std=c11",
            "-D_GNU_SOURCE",
            f"-I{FMI2_HEADERS}",
            str(HOST_SOURCE),
            "-o",
            str(exe),
            "-ldl",
        ],
        check=True,
        capture_output=True,
    )
    return exe


def _unzipped(law: str, tmp_path: Path) -> tuple[Path, dict[str, int], str]:
    fmu = controller_fmu_path(law)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path / law)
    md = fmpy.read_model_description(str(fmu))
    return tmp_path / law, {v.name: v.valueReference for v in md.modelVariables}, md.guid


def _run(
    host: Path,
    law: str,
    tmp_path: Path,
    sets: dict[str, float],
    outs: list[str],
    preload: bool,
    logging: bool = False,
):
    folder, vr, guid = _unzipped(law, tmp_path)
    env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
    if preload:
        env["LD_PRELOAD"] = str(LIBPYTHON)
    if logging:
        env["HOST_LOGGING"] = "1"  # fmi2Instantiate(..., loggingOn = fmi2True)
    args = [
        str(host),
        str(folder),
        law.upper(),
        guid,
        "10",
        *(f"{vr[n]}={v!r}" for n, v in sets.items()),
        "--",
        *(str(vr[n]) for n in outs),
    ]
    proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=60)
    values = {}
    for line in proc.stdout.splitlines():
        ref, value = line.split()
        values[next(n for n, r in vr.items() if r == int(ref))] = float(value)
    return proc, values


def test_libpython_is_required(host, tmp_path):
    proc, _ = _run(host, "tvc", tmp_path, {}, ["T1"], preload=False)
    assert proc.returncode == 4 and "undefined symbol: _Py" in proc.stderr, proc.stderr


def test_preloaded_libpython_gives_the_class_torques_and_a_clean_exit(host, tmp_path):
    meas = {"V_L": 0.3, "alpha": 0.1, "Vd": 0.7}
    proc, values = _run(host, "tvc", tmp_path, meas, ["T1", "T2", "ctrl.a_des"], preload=True)
    assert proc.returncode == 0, proc.stderr
    want = TVC(0.7)(0.0, meas)
    assert (values["T1"], values["T2"], values["ctrl.a_des"]) == (
        want.T1,
        want.T2,
        want.diag["a_des"],
    )
    assert "corrupted" not in proc.stderr


@pytest.mark.parametrize("logging", [False, True])
def test_bad_parameter_is_logged_and_the_step_discarded_without_a_crash(host, tmp_path, logging):
    proc, _ = _run(host, "drtc", tmp_path, {"sf": -2.0}, ["T1"], preload=True, logging=logging)
    assert proc.returncode == 8, (proc.returncode, proc.stderr)  # fmi2DoStep returned fmi2Discard
    # pythonfmu passes messages to the logger only with loggingOn, even those of fmi2Error status
    assert ("RobotModel.sf must be > 0" in proc.stderr) == logging, proc.stderr
