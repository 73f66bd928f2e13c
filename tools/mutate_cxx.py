"""Hand-written mutants of the C++ plant (fmu/src/plant/*.cpp), each built and tested on a copy.

The source tree is never written: ``fmu/`` is copied to ``build/mutate-cxx/fmu``, each mutant is
applied to the copy (one textual replacement), the FMU is rebuilt in ``build/mutate-cxx/cmake`` and
the tests the mutant concerns run against it (``HER_FMU``). The copy is restored after every
mutant. A mutant is *killed* when a test fails (or the FMU no longer builds); the results go to a
JSON file that ``tools/mutate_report.py`` tabulates.

Usage::

    .venv/bin/python tools/mutate_cxx.py --out build/mutate-cxx/results.json [--only NAME ...]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "build" / "mutate-cxx"

#: Tests every plant mutant runs: the physics pins and the committed reference results.
PHYSICS = ("tests/test_plant_physics.py",)
REFERENCE = ("tests/test_reference.py",)
TERRAIN = ("tests/test_fmu_terrain_table.py", "tests/test_fmu_terrain_mu.py")


@dataclass(frozen=True)
class Mutant:
    """Replace ``old`` (it must occur exactly once) by ``new`` in ``fmu/src/plant/<file>``."""

    name: str
    file: str
    old: str
    new: str
    what: str
    tests: tuple[str, ...] = PHYSICS + REFERENCE


MUTANTS = (
    Mutant(
        "damper-sign",
        "plant.cpp",
        "std::max(0.0, -K * xi - c * xi_dot)",
        "std::max(0.0, -K * xi + c * xi_dot)",
        "damper force sign flipped (the damper feeds energy in)",
    ),
    Mutant(
        "sat-index",
        "plant.cpp",
        "std::clamp(T_Nm_[i] / r, -Fsat[i], Fsat[i])",
        "std::clamp(T_Nm_[i] / r, -Fsat[i], Fsat[1])",
        "upper saturation of both wheels uses Fsat2",
    ),
    Mutant(
        "sat-factor",
        "plant.cpp",
        "std::clamp(T_Nm_[i] / r, -Fsat[i], Fsat[i])",
        "std::clamp(T_Nm_[i] / r, -2.0 * Fsat[i], 2.0 * Fsat[i])",
        "motor saturation at twice Fsat",
    ),
    Mutant(
        "friction-bound-sign",
        "plant.cpp",
        "const double dp = cd + mu * sd",
        "const double dp = cd - mu * sd",
        "upper friction bound with the wrong contact-angle sign",
    ),
    Mutant(
        "normal-force-sign",
        "plant.cpp",
        "const double N = (Fs - F * sd) / cd;",
        "const double N = (Fs + F * sd) / cd;",
        "normal force (7) with the traction term's sign flipped",
    ),
    Mutant(
        "energy-g",
        "plant.cpp",
        "p_.mass_kg * p_.gravity_m_per_s2 * s.q[1]",
        "p_.mass_kg * 1.001 * p_.gravity_m_per_s2 * s.q[1]",
        "potential energy output with g 0.1 % too large",
    ),
    Mutant(
        "reaction-torque-sign",
        "plant.cpp",
        "(p_.motor_reaction_torque ? r * F : 0.0)",
        "(p_.motor_reaction_torque ? -r * F : 0.0)",
        "motor reaction torque on the chassis with the wrong sign",
    ),
    Mutant(
        "power-commanded",
        "plant.cpp",
        "e.power_W += std::fabs(F * w.V_m_per_s);",
        "e.power_W += std::fabs(w.F_cmd_N * w.V_m_per_s);",
        "power output from the commanded, not the transmitted, force",
    ),
    Mutant(
        "moment-arm-nominal",
        "plant.cpp",
        "M += si * Fs + d * A",
        "M += si * Fs + (d - w.xi_m) * A",
        "traction moment arm: nominal leg length h_i instead of h_i + xi_i",
    ),
    Mutant(
        "rk4-energy-weight",
        "plant.cpp",
        "s.energy_J += dt / 6.0 * (e1.power_W + 2.0 * e2.power_W",
        "s.energy_J += dt / 6.0 * (e1.power_W + 1.0 * e2.power_W",
        "RK4 weight of the 2nd stage wrong in the energy integral",
    ),
    Mutant(
        "flip-threshold",
        "plant.cpp",
        "if (std::fabs(s.q[2]) > kHalfPi) { dirty_ = true; return StepStatus::Flipped; }",
        "if (std::fabs(s.q[2]) > 2.0 * kHalfPi) { dirty_ = true; return StepStatus::Flipped; }",
        "flip-over detected at 180 deg instead of 90 deg",
    ),
    Mutant(
        "hold-guess",
        "plant.cpp",
        "Eigen::Vector3d u(yc0, a0, 0.5 * p_.mass_kg * p_.gravity_m_per_s2 * std::sin(a0));",
        "Eigen::Vector3d u(yc0, a0, 0.0);",
        "initial guess of the holding force zero (Newton still converges)",
    ),
    Mutant(
        "terrain-slope-factor",
        "terrain.cpp",
        "dg_[k] = (g_[k + 1] - g_[k - 1]) / (2.0 * dx_);",
        "dg_[k] = (g_[k + 1] - g_[k - 1]) / dx_;",
        "centres-curve slope twice too large (central difference)",
        PHYSICS + REFERENCE + TERRAIN,
    ),
    Mutant(
        "terrain-lookup-round",
        "terrain.cpp",
        "auto k = static_cast<std::size_t>(u);\n    if (k + 1 >= g_.size())",
        "auto k = static_cast<std::size_t>(u + 0.5);\n    if (k + 1 >= g_.size())",
        "centres-curve lookup: the nearest sample, not the interval's left end (off by one)",
        PHYSICS + REFERENCE + TERRAIN,
    ),
    Mutant(
        "terrain-window",
        "terrain.cpp",
        "for (std::size_t j = k - m; j <= k + m; ++j)",
        "for (std::size_t j = k - m; j < k + m; ++j)",
        "envelope window misses its last sample (off by one)",
        PHYSICS + REFERENCE + TERRAIN,
    ),
    Mutant(
        "friction-interp",
        "terrain.cpp",
        "return (1.0 - t) * mu_[k] + t * mu_[k + 1];",
        "return t * mu_[k] + (1.0 - t) * mu_[k + 1];",
        "mu column interpolated with swapped weights",
        PHYSICS + REFERENCE + TERRAIN,
    ),
)


def _run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


def prepare(jobs: int) -> Path:
    """Copy fmu/ to the scratch folder and build the unmutated FMU there; return the FMU's path."""
    src = WORK / "fmu"
    if src.exists():
        shutil.rmtree(src)
    shutil.copytree(ROOT / "fmu", src, ignore=shutil.ignore_patterns("build*"))
    out = WORK / "out"
    cfg = _run(
        [
            "cmake",
            "-S",
            str(src),
            "-B",
            str(WORK / "cmake"),
            "-DCMAKE_BUILD_TYPE=Release",
            "-DHER_BUILD_TESTS=OFF",
            f"-DHER_FMU_DIR={out}",
        ]
    )
    if cfg.returncode:
        sys.exit("cmake configure failed:\n" + cfg.stderr[-2000:])
    _build(jobs)
    return out / "HER.fmu"


def _build(jobs: int) -> subprocess.CompletedProcess:
    return _run(["cmake", "--build", str(WORK / "cmake"), f"-j{jobs}"])


def _failed_tests(output: str) -> list[str]:
    return sorted(set(re.findall(r"^(?:FAILED|ERROR) (\S+)", output, flags=re.M)))


def run_mutant(m: Mutant, fmu: Path, jobs: int) -> dict:
    """Apply ``m`` to the copy, rebuild, run its tests, restore the copy; the outcome as a dict."""
    path = WORK / "fmu" / "src" / "plant" / m.file
    pristine = path.read_text(encoding="utf-8")  # the copy made by prepare(), unmutated
    if pristine.count(m.old) != 1:
        return {
            "name": m.name,
            "status": "stale",
            "detail": f"{m.file}: the text to mutate occurs "
            f"{pristine.count(m.old)} times (the source changed: update the mutant)",
        }
    t0 = time.perf_counter()
    try:
        path.write_text(pristine.replace(m.old, m.new), encoding="utf-8")
        build = _build(jobs)
        if build.returncode:  # not a kill: a mutant must be a valid program (the build has -Werror)
            return {"name": m.name, "status": "build-failed", "detail": build.stdout[-1500:]}
        env = dict(os.environ, HER_FMU=str(fmu))
        test = _run(
            [sys.executable, "-m", "pytest", "-q", "-rfE", "-p", "no:cacheprovider", *m.tests],
            cwd=ROOT,
            env=env,
        )
        failed = _failed_tests(test.stdout)
        status = "killed" if test.returncode else "survived"
        return {
            "name": m.name,
            "status": status,
            "by": failed,
            "seconds": round(time.perf_counter() - t0, 1),
        }
    finally:
        path.write_text(pristine, encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description="Build and test hand-written mutants of the C++ plant."
    )
    ap.add_argument("--out", type=Path, default=WORK / "results.json")
    ap.add_argument("--only", nargs="*", help="mutant names (default: all)")
    ap.add_argument("--jobs", type=int, default=1, help="build parallelism")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.only or m.name in args.only]
    unknown = set(args.only or ()) - {m.name for m in MUTANTS}
    if unknown:
        print(f"unknown mutant(s): {', '.join(sorted(unknown))}", file=sys.stderr)
        return 2
    fmu = prepare(args.jobs)
    results = []
    try:
        for m in chosen:
            r = run_mutant(m, fmu, args.jobs)
            r.update(file=f"fmu/src/plant/{m.file}", what=m.what, tests=list(m.tests))
            results.append(r)
            print(f"{m.name:24s} {r['status']:9s} {', '.join(r.get('by', [])[:3])}", flush=True)
    finally:
        _build(args.jobs)  # leave the scratch FMU unmutated
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    killed = sum(r["status"] == "killed" for r in results)
    print(f"{killed}/{len(results)} C++ mutants killed -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
