"""The Windows DLLs of ``make win64`` under Wine: the C host tests/c_host/fmi2_loop_host.c, built
natively and with MinGW-w64, runs the same closed loop (HER.fmu + HERControl.fmu, DRTC on rough) on
the Linux .so files and, under Wine, on the DLLs of the same archives (build/fmu/win64/, which carry
binaries/linux64 and binaries/win64); every recorded plant output is compared step by step.

Run by ``make win64-test`` (which sets HER_WIN64_FMU_DIR); skipped without it.

Both binaries come from the same sources with GCC 12 and -ffp-contract=off, and x86-64 has SSE2
double arithmetic on both, so +, -, *, / and sqrt round the same. The C library's maths does not:
glibc's libm on Linux and the MinGW-w64 runtime's (linked into the DLL) return different last bits
for some arguments of sin, cos, atan, atan2, hypot, exp, log, tanh and pow (checked on 200,000
random arguments each; sqrt agrees on all). The first such difference reaches the loop's outputs at
step 40 of the rough run; from there the runs differ by a few ulps: measured, relative to each
column's largest magnitude, at most 1.1e-12 (a_L, a difference quotient of velocities), 4e-13 in the
torques and 7e-16 in x at 2 s. Not bit for bit, then, but within 1e-10 (about 100x the measured).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

from her_cosim.scenarios import get_scenario

WIN64 = os.environ.get("HER_WIN64_FMU_DIR")
pytestmark = pytest.mark.skipif(not WIN64, reason="make win64-test runs this (HER_WIN64_FMU_DIR)")
HOST = Path(__file__).parent / "c_host" / "fmi2_loop_host.c"
FMI2_HEADERS = Path(__file__).parent.parent / "fmu" / "include" / "fmi2"
#: The closed loop: rough, DRTC, 2 s at h = 1 ms.
T_END, H = 2.0, 1e-3


def _wine() -> str:
    wine = shutil.which("wine64") or shutil.which("wine")
    if wine is None:
        pytest.fail("make win64-test needs wine (make win64-deps installs wine64)")
    return wine


def _wine_env() -> dict[str, str]:
    """Quiet Wine with the prefix of build/win64 (created once, ~7 s) unless WINEPREFIX is set."""
    prefix = Path(WIN64).parent.parent / "win64" / "wineprefix"
    return {**os.environ, "WINEDEBUG": "-all",
            "WINEPREFIX": os.environ.get("WINEPREFIX", str(prefix))}


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("hosts")
    cmds = {
        "linux64": (["gcc", "-O1", "-std=c11", "-D_GNU_SOURCE"], out / "host", ["-ldl"]),
        "win64": (["x86_64-w64-mingw32-gcc-posix", "-O1", "-std=c11", "-static"],
                  out / "host.exe", []),
    }
    for cc, exe, libs in cmds.values():
        subprocess.run([*cc, f"-I{FMI2_HEADERS}", str(HOST), "-o", str(exe), *libs], check=True)
    return {k: v[1] for k, v in cmds.items()}


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, tuple[Path, object]]:
    out = tmp_path_factory.mktemp("fmus")
    result = {}
    for name in ("HER", "HERControl"):
        fmu = Path(WIN64) / f"{name}.fmu"
        with zipfile.ZipFile(fmu) as z:
            names = z.namelist()
            assert f"binaries/win64/{name}.dll" in names and f"binaries/linux64/{name}.so" in names
            z.extractall(out / name)
        result[name] = (out / name, fmpy.read_model_description(str(fmu)))
    return result


def _arguments(fmus) -> tuple[list[str], list[str]]:
    """Start values, links and recorded outputs of the closed loop, and the outputs' names."""
    (_, plant), (_, ctrl) = fmus["HER"], fmus["HERControl"]
    pv = {v.name: v for v in plant.modelVariables}
    cv = {v.name: v for v in ctrl.modelVariables}
    sc = get_scenario("rough").with_overrides(t_end=T_END)
    starts = []
    kinds = {"Real": "r", "Integer": "i", "String": "s"}
    for prefix, values, variables in (
        ("p", sc.fmu_parameters(), pv),
        ("c", {**sc.control, "Vd": float(sc.Vd), "law": "drtc"}, cv),
    ):
        for name, value in values.items():
            v = variables[name]
            starts.append(f"{prefix}{kinds[v.type]}:{v.valueReference}={value!r}".replace("'", ""))
    def link(src, dst) -> str:
        assert src.type == dst.type in ("Real", "Boolean"), (src.name, src.type, dst.type)
        return f"{'b' if src.type == 'Boolean' else ''}{src.valueReference}:{dst.valueReference}"

    to_ctrl = [link(pv[n], v) for n, v in cv.items()
               if v.causality == "input" and n in pv and pv[n].causality == "output"]
    to_plant = [link(v, pv[n]) for n, v in cv.items()
                if v.causality == "output" and n in pv and pv[n].causality == "input"]
    assert len(to_ctrl) >= 8 and len(to_plant) == 2
    outs = [v for v in plant.modelVariables if v.causality == "output" and v.type == "Real"]
    args = [*starts, "--", *to_ctrl, "--", *to_plant, "--", *[str(v.valueReference) for v in outs]]
    return args, [v.name for v in outs]


def _run(cmd: list[str], env: dict[str, str] | None = None) -> np.ndarray:
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return np.loadtxt(proc.stdout.splitlines(), delimiter=",", ndmin=2)


def test_win64_closed_loop_under_wine_reproduces_linux(hosts, fmus, tmp_path):
    args, names = _arguments(fmus)
    (plant_dir, plant), (ctrl_dir, ctrl) = fmus["HER"], fmus["HERControl"]
    steps = str(int(round(T_END / H)))

    def command(host: Path, platform: str, drive: str) -> list[str]:
        return [str(host), platform, steps, repr(H),
                f"{drive}{plant_dir}", "HER", plant.guid, f"{drive}{ctrl_dir}", "HERControl",
                ctrl.guid, *args]

    linux = _run(command(hosts["linux64"], "linux64", ""))
    env = _wine_env()
    win = _run([_wine(), *command(hosts["win64"], "win64", "Z:")], env)
    assert linux.shape == win.shape == (2000, len(names) + 1)
    x = names.index("x") + 1
    assert linux[-1, x] > 0.5  # the robot drove (DRTC at Vd = 0.5 m/s for 2 s)
    assert np.all(np.isfinite(linux[:, 1:x + 1]))
    scale = np.nanmax(np.abs(linux), axis=0)
    scale[scale == 0] = 1.0
    rel = np.nanmax(np.abs(win - linux), axis=0) / scale
    worst = names[int(np.argmax(rel[1:]))]
    # Measured 1.1e-12 (a_L; torques 4e-13, x 7e-16): libm's last bits (module docstring); 1e-10 is
    # ~100x that and far below any modelling or build difference (>1e-6).
    assert np.array_equal(np.isnan(win), np.isnan(linux))
    assert rel.max() <= 1e-10, f"largest relative difference {rel.max():.3g} in {worst}"
    first = int(np.argmax(np.any(win != linux, axis=1)))
    print(f"win64 vs linux64: {len(names)} outputs x {len(linux)} steps, max relative difference "
          f"{rel.max():.3g} ({worst}), first difference at step {first}, x(2 s) relative "
          f"{abs(win[-1, x] - linux[-1, x]) / abs(linux[-1, x]):.2g}")


LOAD_CHECK = r"""
#include <stdio.h>
#include <windows.h>
int main(int argc, char** argv) {
    HMODULE lib = LoadLibraryA(argv[1]);
    if (!lib) { printf("cannot load %s\n", argv[1]); return 4; }
    int missing = 0;
    for (int i = 2; i < argc; ++i)
        if (!GetProcAddress(lib, argv[i])) { printf("missing %s\n", argv[i]); ++missing; }
    FreeLibrary(lib);
    return missing != 0;
}
"""


def test_fmi3_dll_loads_under_wine_with_every_fmi3_function(tmp_path):
    """The FMI 3.0 archive's x86_64-windows/HER.dll loads in Windows (Wine) and exports every
    function of fmi3FunctionTypes.h; its closed loop is not run here (the C host is FMI 2.0)."""
    fmu = Path(WIN64) / "fmi3" / "HER.fmu"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path / "HER3")
    types = (FMI2_HEADERS.parent / "fmi3" / "fmi3FunctionTypes.h").read_text()
    names = sorted(set(re.findall(r"typedef\s+\w+\s+fmi3(\w+)TYPE\s*\(", types)))
    assert len(names) > 60
    src = tmp_path / "load_check.c"
    src.write_text(LOAD_CHECK)
    exe = tmp_path / "load_check.exe"
    subprocess.run(["x86_64-w64-mingw32-gcc-posix", "-static", str(src), "-o", str(exe)],
                   check=True)
    dll = f"Z:{tmp_path / 'HER3' / 'binaries' / 'x86_64-windows' / 'HER.dll'}"
    proc = subprocess.run([_wine(), str(exe), dll, *[f"fmi3{n}" for n in names]],
                          capture_output=True, text=True, env=_wine_env())
    assert proc.returncode == 0, proc.stdout + proc.stderr[-1000:]
