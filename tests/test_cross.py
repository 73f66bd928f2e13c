"""The aarch64 cross build's bad inputs: a missing cross compiler gets one line saying what to
install.

`make cross-test` (CI) builds and runs the aarch64 binaries under qemu; these tests only check the
failure paths, fast.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOLCHAIN = ROOT / "fmu" / "cmake" / "aarch64-linux-gnu.cmake"


@pytest.mark.skipif(shutil.which("cmake") is None, reason="needs cmake")
def test_toolchain_without_the_cross_compiler_says_what_to_install(tmp_path):
    out = subprocess.run(["cmake", "-S", str(ROOT / "fmu"), "-B", str(tmp_path / "b"),
                          f"-DCMAKE_TOOLCHAIN_FILE={TOOLCHAIN}",
                          "-DHER_CROSS_CXX=/nonexistent/aarch64-linux-gnu-g++"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode != 0
    assert "apt-get install g++-aarch64-linux-gnu" in out.stderr


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_make_cross_without_toolchain_and_apt_says_what_to_install():
    # A compiler name that does not exist and an apt-get that fails: make stops with one line.
    out = subprocess.run(["make", "-s", "-C", str(ROOT), "cross-deps",
                          "CROSS_CXX=no-such-aarch64-g++",
                          "CROSS_QEMU=no-such-qemu", "APT=false"], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode != 0
    lines = [ln for ln in out.stderr.splitlines() if ln.startswith("make cross:")]
    assert lines == ["make cross: the aarch64 cross toolchain is missing; install it with: "
                     "apt-get install g++-aarch64-linux-gnu qemu-user"]
