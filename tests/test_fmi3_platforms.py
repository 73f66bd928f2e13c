"""The FMI 3.0 archive with two platforms (``make fmu3-multi``): binaries/x86_64-linux/HER.so from
the host build and binaries/aarch64-linux/HER.so from the cross build (whose C++ tests,
test_fmi3_glue among them, ``make cross-test`` runs under qemu-user). Skipped unless
``HER_FMU3_MULTI`` names the archive, which ``make fmu3-multi`` does after packing it."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from her_cosim.fmu import repo_root

MULTI = os.environ.get("HER_FMU3_MULTI")
pytestmark = pytest.mark.skipif(not MULTI, reason="set HER_FMU3_MULTI (make fmu3-multi does)")
TOOL = repo_root() / "tools" / "fmu_platforms.py"


def test_archive_holds_both_platforms_and_validates():
    with zipfile.ZipFile(MULTI) as z:
        names = set(z.namelist())
        x86, arm = z.read("binaries/x86_64-linux/HER.so"), z.read("binaries/aarch64-linux/HER.so")
    assert {
        "binaries/x86_64-linux/HER.so",
        "binaries/aarch64-linux/HER.so",
        "modelDescription.xml",
    } <= names
    sys.path.insert(0, str(TOOL.parent))
    from fmu_platforms import elf_machine

    assert elf_machine(x86) == 62 and elf_machine(arm) == 183
    cross = repo_root() / "build" / "cross" / "aarch64" / "fmi3" / "HER.so"
    assert arm == cross.read_bytes()  # the binary the cross ctest ran under qemu
    assert validate_fmu(MULTI) == []


def test_the_host_binary_of_the_archive_runs_as_the_single_platform_fmu():
    kw = dict(
        stop_time=1.0,
        output_interval=0.01,
        start_values={"T1": 25.0, "T2": 20.0},
        output=["x", "alpha"],
    )
    single = repo_root() / "build" / "fmu" / "fmi3" / "HER.fmu"
    a = fmpy.simulate_fmu(str(single), fmi_type="CoSimulation", **kw)
    b = fmpy.simulate_fmu(MULTI, fmi_type="CoSimulation", **kw)
    assert np.array_equal(a, b)


def test_tool_refuses_a_binary_of_the_wrong_architecture(tmp_path):
    single = repo_root() / "build" / "fmu" / "fmi3" / "HER.fmu"
    host_so = repo_root() / "build" / "cmake" / "fmi3" / "HER.so"
    r = subprocess.run(
        [
            sys.executable,
            str(TOOL),
            str(single),
            str(tmp_path / "x.fmu"),
            f"aarch64-linux={host_so}",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "not an aarch64 shared object" in r.stderr
    assert not (tmp_path / "x.fmu").exists()
