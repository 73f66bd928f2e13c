"""The wheel outside the checkout: install it into a fresh venv under /tmp and compare bounded runs
there with the checkout's, bit for bit (``make wheel-test``).

usage: python tools/wheel_check.py WHEEL --checkout CHECKOUT_HER_COSIM [--t-end SECONDS] [--keep]

In the new venv (``pip install WHEEL``, dependencies from the configured index), from a folder
outside the checkout and without any ``HER_*`` variable: the plant FMU must be the wheel's own
(``her_cosim/data/fmu/HER.fmu`` in site-packages), and ``her-cosim run rough`` (Python master,
FMI 2.0 and 3.0, DRTC) and ``her-cosim hil rough --controller drtc-native`` (her-hil with HER.so and
HERControl.so) must write CSV files identical to the checkout's runs of the same commands.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path


def _run(cmd: list[str], cwd: Path, env: dict[str, str]) -> str:
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"wheel_check: {' '.join(cmd)} exited with {proc.returncode}:\n"
                 f"{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    return proc.stdout


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("wheel", type=Path)
    ap.add_argument("--checkout", type=Path, required=True,
                    help="the checkout's her-cosim (e.g. .venv/bin/her-cosim)")
    ap.add_argument("--t-end", type=float, default=2.0, help="run length (s, default 2)")
    ap.add_argument("--keep", action="store_true", help="keep the venv and the runs")
    args = ap.parse_args(argv)
    wheel, checkout = args.wheel.resolve(), args.checkout.resolve()
    env = {k: v for k, v in os.environ.items() if not k.startswith("HER_")}
    tmp = Path(tempfile.mkdtemp(prefix="her-wheel-"))
    try:
        venv = tmp / "venv"
        _run(["python3", "-m", "venv", str(venv)], tmp, env)
        _run([str(venv / "bin" / "pip"), "install", "-q", "--progress-bar", "off", str(wheel)],
             tmp, env)
        where = _run([str(venv / "bin" / "python"), "-c",
                      "from her_cosim.fmu import fmu_path, installed; "
                      "from her_cosim.native.hil import hil_path; "
                      "print(installed(), fmu_path(), fmu_path(fmi=3), hil_path())"], tmp, env)
        installed, *paths = where.split()
        site = venv / "lib"
        if installed != "True" or not all(Path(p).is_relative_to(site) for p in paths):
            sys.exit(f"wheel_check: the wheel's her_cosim does not use its own binaries: {where}")
        t = f"t_end={args.t_end:g}"
        runs = {
            "run.csv": ["run", "rough", "--set", t],
            "run3.csv": ["run", "rough", "--fmi", "3", "--set", t],
            "hil.csv": ["hil", "rough", "--controller", "drtc-native", "--set", t],
        }
        for name, cmd in runs.items():
            files = []
            for label, exe in (("wheel", venv / "bin" / "her-cosim"), ("checkout", checkout)):
                cwd = tmp / label
                cwd.mkdir(exist_ok=True)
                _run([str(exe), *cmd, "--out", name], cwd, env)
                files.append((cwd / name).read_bytes())
            if files[0] != files[1]:
                sys.exit(f"wheel_check: her-cosim {' '.join(cmd)}: the wheel's {name} differs "
                         f"from the checkout's")
            rows = files[0].count(b"\n") - 1
            print(f"wheel_check: her-cosim {' '.join(cmd)}: {rows} rows, wheel == checkout bit "
                  f"for bit")
        print(f"wheel_check: {wheel.name} in a fresh venv uses {paths[0]}")
    finally:
        if args.keep:
            print(f"wheel_check: kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
