"""Benchmarks: ``make bench`` = ``her-cosim bench --out reports/performance``.

:func:`run_all` measures every section side by side on one frozen FMU copy (medians over
``--repeat`` runs) and writes ``README.md`` and ``results.json`` (:mod:`her_cosim.bench_report`);
the native bench loop her-hil and the sweeps run beside the Python master
(:mod:`her_cosim.native.bench`, :mod:`her_cosim.sweep.bench`). Speed is measured only here, never
asserted in tests.
"""

from __future__ import annotations

import datetime
import json
import math
import os
import platform
import shutil
import statistics
import struct
import subprocess
import sys
import tempfile
import textwrap
import time
import zipfile
from pathlib import Path
from typing import Any, Callable, Sequence

from controllers.base import Command, ControllerBase

from . import bench_cli, variant_bench
from .bench_report import render, targets
from .errors import HerError
from .names import BASELINE_REV, BENCH_SECTIONS
from .native import bench as native_bench
from .sweep import bench as sweep_bench

__all__ = ["run_all", "revision_packages", "BASELINE_REV"]

_ROOT = Path(__file__).resolve().parent.parent
_NS = 1e-9


def _q(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q * (len(s) - 1))))] if s else math.nan


def _per_call_ns(fn: Callable[[], Any], n: int) -> list[float]:
    clock = time.perf_counter_ns
    out = []
    for _ in range(n):
        t0 = clock()
        fn()
        out.append(clock() - t0)
    return out


def _stats_us(ns: list[float]) -> dict[str, float]:
    return {"n": len(ns), "median_us": _q(ns, 0.5) / 1e3, "p99_us": _q(ns, 0.99) / 1e3,
            "max_us": max(ns) / 1e3}


def _machine() -> dict[str, Any]:
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import fmpy
    import numpy

    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "fmpy": fmpy.__version__,
            "numpy": numpy.__version__, "os": platform.platform(),
            "load_avg_start": os.getloadavg(),
            "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds")}


# --------------------------------------------------------------------------------------------------
# The plant's step


def native(fmu_dir: Path, build_dir: Path, steps: int, repeat: int) -> dict[str, Any]:
    """Build and run fmu/bench/bench_plant ``repeat`` times; per kind and layer, the median of each
    statistic.

    Parameters
    ----------
    fmu_dir : Path
        The unpacked FMU (binary and resources).
    build_dir : Path
        The CMake build folder of fmu/bench.
    steps : int
        Steps per terrain kind and layer.
    repeat : int
        Repeats; the median is reported.

    Returns
    -------
    dict
        The figures of this section of ``results.json``.
    """
    cmake = shutil.which("cmake")
    if cmake is None:
        return {"error": "cmake not found"}
    subprocess.run([cmake, "-S", str(_ROOT / "fmu" / "bench"), "-B", str(build_dir),
                    "-DCMAKE_BUILD_TYPE=Release"],
                   check=True, stdout=subprocess.DEVNULL)
    subprocess.run([cmake, "--build", str(build_dir), "-j2"], check=True, stdout=subprocess.DEVNULL)
    exe = build_dir / "bench_plant"
    binary = next((fmu_dir / "binaries").glob("*/HER.*"))
    runs = []
    for _ in range(repeat):
        out = subprocess.run([str(exe), "--fmu-binary", str(binary), "--resources",
                              str(fmu_dir / "resources"),
                              "--steps", str(steps)], check=True, capture_output=True,
                             text=True).stdout
        runs.append(json.loads(out))

    def medians(section: str) -> dict[str, Any]:
        first = runs[0][section]
        return {kind: {layer: {key: statistics.median(r[section][kind][layer][key] for r in runs)
                               for key in first[kind][layer]}
                       for layer in first[kind]} for kind in first}

    return {"steps": steps, "repeat": repeat, "kinds": medians("kinds"),
            "variants": medians("variants")}


_KINDS = {
    "slope": {"terrain.kind": 1, "terrain.slope": 0.2},
    "sine": {"terrain.kind": 2, "terrain.amplitude": 0.35, "terrain.wavelength": 3.0},
    "table": {"terrain.kind": 3, "terrain.file": "rough_seed6.csv"},
}


def _tvc_torque(V_L: float, alpha: float) -> float:
    """The law bench_plant.cpp steps with: TVC, default robot, Vd = 0.3 m/s."""
    return 0.3 * 0.5 * 120.0 * (5.0 * (0.3 - V_L) + 9.8 * math.sin(alpha))


def python_steps(fmu: Path, steps: int) -> dict[str, Any]:
    """fmi2DoStep per call through fmpy's FMU2Slave.doStep and through our Plant.step, per terrain
    kind.

    Parameters
    ----------
    fmu : Path
        The frozen FMU copy every measurement uses.
    steps : int
        Steps per kind.

    Returns
    -------
    dict
        The figures of this section of ``results.json``.
    """
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    from .plant import Plant

    out: dict[str, Any] = {}
    for kind, params in _KINDS.items():
        row: dict[str, Any] = {}
        # fmpy's documented API: FMU2Slave with setReal / doStep / getReal
        with Plant(params, fmu=fmu) as ref:
            unzip = _unpacked_dir(ref)
        md = read_model_description(str(unzip), validate=False)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        slave = FMU2Slave(guid=md.guid, unzipDirectory=str(unzip),
                          modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName="bench")
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        for name, value in params.items():
            if isinstance(value, str):
                slave.setString([vr[name]], [value])
            elif isinstance(value, int):
                slave.setInteger([vr[name]], [value])
            else:
                slave.setReal([vr[name]], [value])
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        ns = []
        t = 0.0
        clock = time.perf_counter_ns
        vin = [vr["V_L"], vr["alpha"]]
        vT = [vr["T1"], vr["T2"]]
        state = slave.getFMUstate()
        for _ in range(steps):
            V_L, alpha = slave.getReal(vin)
            T = _tvc_torque(V_L, alpha)
            slave.setReal(vT, [T, T])
            t0 = clock()
            status = slave.fmi2DoStep(slave.component, t, 1e-3, 1)
            ns.append(clock() - t0)
            if status != 0:
                slave.setFMUstate(state)
                t = 0.0
                ns.pop()
            else:
                t += 1e-3
        slave.freeFMUstate(state)
        slave.terminate()
        slave.freeInstance()
        row["fmpy_doStep"] = _stats_us(ns)
        # our Plant (raw prototypes)
        with Plant(params, fmu=fmu) as p:
            start = p.get_state()
            ns = []
            for _ in range(steps):
                o = p.outputs()
                T = _tvc_torque(o["V_L"], o["alpha"])
                p.set_torques(T, T)
                t0 = clock()
                ok = p.step(1e-3)
                dt = clock() - t0
                if ok:
                    ns.append(dt)
                else:
                    p.set_state(start)
                    p.terminated, p.end_reason = False, None
            p.free_state(start)
        row["plant_step"] = _stats_us(ns)
        out[kind] = row
    return {"steps": steps, "kinds": out}


def _unpacked_dir(plant: Any) -> Path:
    from .fmu import unpack

    return unpack(plant.fmu_file).directory


# --------------------------------------------------------------------------------------------------
# Controllers


def controllers(fmu: Path, passes: int) -> dict[str, Any]:
    """DRTC and TVC per call on the measurements of a rough run, replayed ``passes`` times.

    Parameters
    ----------
    fmu : Path
        The frozen FMU copy every measurement uses.
    passes : int
        Replays of the recorded measurements.

    Returns
    -------
    dict
        The figures of this section of ``results.json``.
    """
    from .master import run
    from .plant import Plant
    from .scenarios import BUILTIN
    from .simulate import make_controller

    s = BUILTIN["rough"]
    recorded: list[tuple[float, dict[str, float]]] = []
    drtc = make_controller("drtc", s.Vd, s.control)

    class Recorder:
        diag_names = drtc.diag_names

        def __call__(self, t: float, meas: dict[str, float]) -> Any:
            recorded.append((t, meas))
            return drtc(t, meas)

    with Plant(s.fmu_parameters(), fmu=fmu) as plant:
        run(plant, Recorder(), s.t_end, s.h)
    out: dict[str, Any] = {"scenario": "rough", "calls_per_pass": len(recorded), "passes": passes}
    clock = time.perf_counter_ns
    for name in ("drtc", "tvc"):
        ctrl = make_controller(name, s.Vd, s.control)
        ns = []
        for _ in range(passes):
            for t, meas in recorded:
                t0 = clock()
                ctrl(t, meas)
                ns.append(clock() - t0)
        out[name] = _stats_us(ns)
    return out


# --------------------------------------------------------------------------------------------------
# The whole co-simulation


def cosim(fmu: Path, repeat: int) -> dict[str, Any]:
    """Steps/s and real-time factor per scenario and controller (the scenario's h, 1 ms built-in).

    Parameters
    ----------
    fmu : Path
        The frozen FMU copy every measurement uses.
    repeat : int
        Repeats; the median is reported.

    Returns
    -------
    dict
        The figures of this section of ``results.json``.
    """
    from .scenarios import BUILTIN
    from .simulate import simulate

    out: dict[str, Any] = {}
    for sid, s in BUILTIN.items():
        for ctrl in ("drtc", "tvc"):
            walls, cpus, steps = [], [], 0
            for _ in range(repeat):
                r = simulate(s, ctrl, fmu=fmu)
                walls.append(r.wall_s)
                cpus.append(r.cpu_s)
                steps = r.steps
            w, c = statistics.median(walls), statistics.median(cpus)
            out[f"{sid}/{ctrl}"] = {"steps": steps, "h_s": s.h, "wall_s": w, "steps_per_s": steps
                                    / w,
                                    "real_time_factor": steps * s.h / w, "per_step_us": w / steps
                                    * 1e6,
                                    "cpu_per_step_us": c / steps * 1e6,
                                    "real_time_factor_cpu": steps * s.h / c,
                                    "walls_s": walls, "cpus_s": cpus}
    return out


class _Constant(ControllerBase):
    """Constant torques through the master's hot path (``ControllerBase.solve``): the master's own
    cost."""

    inputs = ("V_L", "alpha")
    diag_names = ("sensor_fault",)

    def __init__(self, T: float) -> None:
        super().__init__(0.0)
        self._T = T

    def _command(self, vd: float, values: tuple[Any, ...]) -> Any:
        return Command(self._T, self._T, {"sensor_fault": 0.0})

    def _solve(self, vd: float, values: Any) -> tuple[float, float, tuple[float, ...]]:
        return self._T, self._T, (0.0,)


def master_vs_fmpy(fmu: Path, repeat: int, t_short: float = 2.0, t_long: float = 10.0,
                   T: float = 0.0) -> dict[str, Any]:
    """Per-step cost of our master and of fmpy.simulate_fmu with the same constant inputs.

    Same FMU, same terrain, h = output interval = 1 ms; each cost from the difference of a short and
    a long run (so that start-up cancels).

    Parameters
    ----------
    fmu : Path
        The frozen FMU copy every measurement uses.
    repeat : int
        Repeats; the median is reported.
    t_short, t_long : float
        The two durations (s).
    T : float
        The constant torques T1 = T2 (N.m).

    Returns
    -------
    dict
        The figures of this section of ``results.json``.
    """
    import fmpy

    from .master import run
    from .plant import Plant

    params = dict(_KINDS["table"])
    with Plant(params, fmu=fmu) as ref:
        unzip = _unpacked_dir(ref)
    md = fmpy.read_model_description(str(unzip), validate=False)

    def ours(t_end: float) -> float:
        t0 = time.perf_counter()
        with Plant(params, fmu=fmu) as plant:
            res = run(plant, _Constant(T), t_end, 1e-3, diagnostics=False)
        assert res.end_reason == "t_end", res.end_reason
        return time.perf_counter() - t0

    def theirs(t_end: float) -> float:
        t0 = time.perf_counter()
        res = fmpy.simulate_fmu(str(unzip), validate=False, stop_time=t_end, step_size=1e-3,
                                output_interval=1e-3,
                                fmi_type="CoSimulation", model_description=md,
                                start_values={**params, "T1": T, "T2": T})
        assert len(res) == int(round(t_end / 1e-3)) + 1, len(res)
        return time.perf_counter() - t0

    samples: dict[str, list[float]] = {"ours": [], "fmpy": []}
    for _ in range(repeat):  # interleaved
        for name, fn in (("ours", ours), ("fmpy", theirs)):
            short, long_ = fn(t_short), fn(t_long)
            samples[name].append((long_ - short) / ((t_long - t_short) / 1e-3))
    ours_us = statistics.median(samples["ours"]) * 1e6
    fmpy_us = statistics.median(samples["fmpy"]) * 1e6
    return {"terrain": "table rough_seed6.csv", "T1=T2": T, "t_short_s": t_short,
            "t_long_s": t_long,
            "ours_per_step_us": ours_us, "fmpy_per_step_us": fmpy_us,
            "ratio_ours_over_fmpy": ours_us / fmpy_us,
            "samples_us": {k: [v * 1e6 for v in vs] for k, vs in samples.items()},
            "note": "both record every step; ours reads the controller's inputs (V_L, alpha) "
                    "before the "
                    "controller and every output after the torques are set, fmpy every output once"}


# --------------------------------------------------------------------------------------------------
# Scaling, memory


def scaling(fmu: Path, repeat: int) -> dict[str, Any]:
    """Wall time against simulated time (flat, 1/10/100 s) and terrain length (flat, 4 s, 10 m..10
    km).

    Parameters
    ----------
    fmu : Path
        The frozen FMU copy every measurement uses.
    repeat : int
        Repeats; the median is reported.

    Returns
    -------
    dict
        The figures of this section of ``results.json``.
    """
    from .scenarios import BUILTIN, Terrain
    from .simulate import simulate

    flat = BUILTIN["flat"]
    t_rows = []
    for t_end in (1.0, 10.0, 100.0):
        walls = [simulate(flat.with_overrides(t_end=t_end), fmu=fmu).wall_s for _ in range(repeat)]
        w = statistics.median(walls)
        t_rows.append({"t_end_s": t_end, "wall_s": w, "per_step_us": w / (t_end / flat.h) * 1e6})
    l_rows = []
    for length in (10.0, 100.0, 1000.0, 10000.0):
        s = flat.with_overrides(t_end=4.0, Vd=0.5,
                                terrain=Terrain(kind="slope", slope=0.2, x_min=-2.0, x_max=length
                                                - 2.0))
        walls, totals = [], []
        for _ in range(repeat):
            t0 = time.perf_counter()
            r = simulate(s, fmu=fmu)
            totals.append(time.perf_counter() - t0)
            walls.append(r.wall_s)
            assert r.end_reason == "t_end", r.end_reason
        w = statistics.median(walls)
        l_rows.append({"length_m": length, "samples": int(round(length / 0.005)) + 1,
                       "loop_wall_s": w,
                       "per_step_us": w / r.steps * 1e6, "setup_s": statistics.median(totals) - w})
    return {"simulated_time": t_rows, "terrain_length": l_rows}


_MEM_CHILD = textwrap.dedent("""
    import json, resource, sys, time
    from pathlib import Path
    from her_cosim.scenarios import BUILTIN
    from her_cosim.simulate import simulate
    def status(key):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024
    t_end, fmu, mode, out = float(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4]
    # flat at 0.1 m/s: 1000 s stays on the default 220 m terrain (the same set-up for every length)
    s = BUILTIN["flat"].with_overrides(Vd=0.1)
    simulate(s.with_overrides(t_end=0.01), fmu=fmu)  # imports, FMU extraction, first load
    before = status("VmRSS")
    try:
        Path("/proc/self/clear_refs").write_text("5")  # reset the peak (VmHWM) to the current RSS
    except OSError:
        pass
    t0 = time.perf_counter()
    if mode == "stream":
        r = simulate(s.with_overrides(t_end=t_end), fmu=fmu, out=out, keep=False)
    else:
        r = simulate(s.with_overrides(t_end=t_end), fmu=fmu)
    total = time.perf_counter() - t0
    maxrss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    file_mib = Path(out).stat().st_size / 2**20 if mode == "stream" else 0.0
    print(json.dumps({"t_end_s": t_end, "mode": mode, "steps": r.steps,
                      "rows_in_memory": len(r.data), "data_MiB": r.data.nbytes / 2**20,
                      "rss_before_MiB": before, "peak_rss_MiB": status("VmHWM"),
                      "ru_maxrss_MiB": maxrss, "file_MiB": file_mib, "loop_s": r.wall_s,
                      "total_s": total}))
""")


def memory(fmu: Path, work: Path) -> dict[str, Any]:
    """Peak RSS of a run of flat for 1 s and for 100 s (DRTC, every step recorded).

    In a fresh process each (Linux /proc: the peak is reset after a warm-up run, so it is the run's
    own).

    Parameters
    ----------
    fmu : Path
        The frozen FMU copy every measurement uses.
    work : Path
        A scratch folder.

    Returns
    -------
    dict
        The figures of this section of ``results.json``.
    """
    def child(t_end: float, mode: str) -> dict[str, Any]:
        proc = subprocess.run([sys.executable, "-c", _MEM_CHILD, str(t_end), str(fmu), mode,
                               str(work / f"stream-{t_end:g}.csv")], capture_output=True, text=True,
                              check=True,
                              cwd=_ROOT)
        (work / f"stream-{t_end:g}.csv").unlink(missing_ok=True)
        return json.loads(proc.stdout)

    kept = [child(t, "keep") for t in (1.0, 100.0)]
    streamed = [child(t, "stream") for t in (10.0, 100.0, 1000.0)]
    return {"runs": kept, "growth_MiB": kept[1]["peak_rss_MiB"] - kept[0]["peak_rss_MiB"],
            "streamed": streamed,
            "streamed_growth_MiB": streamed[-1]["peak_rss_MiB"] - streamed[0]["peak_rss_MiB"]}


# --------------------------------------------------------------------------------------------------
# Where a master step goes; pacing; before/after


def breakdown(fmu: Path, n: int) -> dict[str, Any]:
    """Median cost of each part of a master step on rough with DRTC (each part timed alone).

    Parameters
    ----------
    fmu : Path
        The frozen FMU copy every measurement uses.
    n : int
        Calls per part.

    Returns
    -------
    dict
        The figures of this section of ``results.json``.
    """
    import numpy as np

    from .plant import Plant
    from .scenarios import BUILTIN
    from .simulate import make_controller

    s = BUILTIN["rough"]
    ctrl = make_controller("drtc", s.Vd, s.control)
    with Plant(s.fmu_parameters(), fmu=fmu) as p:
        nr, nb = p.output_counts
        buf = np.zeros((4, 1 + nr + nb + 2 + len(ctrl.diag_names)))
        flags = np.zeros((4, nb), dtype=np.intc)
        measure = p.values_reader(ctrl.inputs)
        values = measure()
        T1, T2, diag = ctrl.solve(0.0, values)
        pack_row = struct.Struct(f"{3 + len(diag)}d").pack
        packed: list[bytes] = []

        def rows() -> None:
            packed.append(pack_row(0.0, T1, T2, *diag))
            if len(packed) > 4096:
                packed.clear()

        parts = {
            "values_reader(DRTC.inputs) (controller input: 2 FMI calls, one unpack; in the loop "
            "the stepper makes them after the step)": measure,
            "DRTC.solve": lambda: ctrl.solve(0.0, values),
            "time, torques, diagnostics of the row (one struct pack, one append)": rows,
        }
        out = {name: _q(_per_call_ns(fn, n), 0.5) / 1e3 for name, fn in parts.items()}
        advance = p.stepper()
        start = p.get_state()
        ns = []
        real_p, flag_p = buf.ctypes.data + 8, flags.ctypes.data
        for _ in range(n):
            t0 = time.perf_counter_ns()
            ok = advance(T1, T2, 1e-3, real_p, flag_p)
            ns.append(time.perf_counter_ns() - t0)
            if not ok:
                p.set_state(start)
                p.terminated = False
        p.free_state(start)
        out["stepper: set torques, record row (2 FMI calls), fmi2DoStep"] = _q(ns, 0.5) / 1e3
    return {"median_us": out, "sum_us": sum(out.values())}


def paced(fmu: Path, t_end: float) -> dict[str, Any]:
    """A paced run of rough with DRTC: step-start jitter, overruns, achieved real-time factor.

    Parameters
    ----------
    fmu : Path
        The frozen FMU copy every measurement uses.
    t_end : float
        Simulated (= wall) seconds.

    Returns
    -------
    dict
        The figures of this section of ``results.json``.
    """
    from .realtime import Pacer
    from .scenarios import BUILTIN
    from .simulate import simulate

    pacer = Pacer()
    r = simulate(BUILTIN["rough"].with_overrides(t_end=t_end), fmu=fmu, pacer=pacer)
    return {"scenario": "rough", "controller": "drtc", "end_reason": r.end_reason,
            **pacer.report().as_dict()}


_BASE_CHILD = textwrap.dedent("""
    import json, sys, time
    from her_cosim.scenarios import BUILTIN
    from her_cosim.simulate import simulate
    out = {}
    for sid in sys.argv[2].split(","):
        sid, ctrl = sid.split("/")
        c0 = time.process_time()
        r = simulate(BUILTIN[sid], ctrl, fmu=sys.argv[1])
        out[sid + "/" + ctrl] = {"steps": r.steps, "wall_s": r.wall_s,
                                 "cpu_s": time.process_time() - c0}
    print(json.dumps(out))
""")


def revision_packages(rev: str, work: Path) -> Path:
    """The packages ``her_cosim`` and ``controllers`` of git revision ``rev``, extracted once into
    ``work`` (put the returned folder first on ``PYTHONPATH`` to run them).

    Raises
    ------
    HerError
        The revision cannot be read (no git, a shallow clone without it).
    """
    base = work / f"packages-{rev}"
    if (base / "her_cosim").is_dir():
        return base
    try:
        archive = subprocess.run(["git", "-C", str(_ROOT), "archive", rev, "her_cosim",
                                  "controllers"],
                                 check=True, capture_output=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        raise HerError(f"cannot read revision {rev}: {exc}") from None
    base.mkdir(parents=True, exist_ok=True)
    subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
    return base


def before_after(fmu: Path, repeat: int, rev: str, work: Path) -> dict[str, Any]:
    """Co-simulation wall time of the packages at ``rev`` and of the current ones.

    Each in a fresh subprocess (interleaved ``repeat`` times), on the same FMU.

    Parameters
    ----------
    fmu : Path
        The frozen FMU copy every measurement uses.
    repeat : int
        Repeats; the median is reported.
    rev : str
        The git revision of the baseline.
    work : Path
        A scratch folder (the baseline's packages are extracted there).

    Returns
    -------
    dict
        The figures of this section of ``results.json``.
    """
    try:
        base = revision_packages(rev, work)
    except HerError as exc:
        return {"error": str(exc)}
    cases = "rough/drtc,rough/tvc,flat/drtc,sine/drtc"
    env_base = {**os.environ, "PYTHONPATH": str(base), "HER_FMU": str(fmu)}
    env_now = {**os.environ, "PYTHONPATH": str(_ROOT), "HER_FMU": str(fmu)}
    samples: dict[str, dict[str, list[float]]] = {"before": {}, "after": {}}
    cpus: dict[str, dict[str, list[float]]] = {"before": {}, "after": {}}
    steps: dict[str, int] = {}
    for _ in range(repeat):
        for label, env in (("before", env_base), ("after", env_now)):
            proc = subprocess.run([sys.executable, "-c", _BASE_CHILD, str(fmu), cases],
                                  capture_output=True,
                                  text=True, check=True, env=env, cwd=str(work))
            for case, v in json.loads(proc.stdout).items():
                samples[label].setdefault(case, []).append(v["wall_s"])
                cpus[label].setdefault(case, []).append(v["cpu_s"])
                steps[case] = v["steps"]
    rows = {}
    for case in samples["after"]:
        b, a = statistics.median(samples["before"][case]), statistics.median(samples["after"][case])
        cb, ca = statistics.median(cpus["before"][case]), statistics.median(cpus["after"][case])
        rows[case] = {"steps": steps[case], "before_per_step_us": b / steps[case] * 1e6,
                      "before_cpu_per_step_us": cb / steps[case] * 1e6, "after_cpu_per_step_us": ca
                      / steps[case] * 1e6,
                      "cpu_speedup": cb / ca,
                      "after_per_step_us": a / steps[case] * 1e6, "speedup": b / a,
                      "before_rtf": steps[case] * 1e-3 / b, "after_rtf": steps[case] * 1e-3 / a}
    return {"baseline_rev": rev, "cases": rows}


def run_all(out_dir: Path, fmu: Path, repeat: int = 3, native_steps: int = 100_000,
            py_steps: int = 100_000,
            baseline: str | None = BASELINE_REV, paced_s: float = 5.0,
            log: Callable[[str], None] = print,
            sweep_terrains: int = 20, only: Sequence[str] | None = None) -> dict:
    """Run every benchmark and write ``README.md`` and ``results.json`` into ``out_dir``.

    Parameters
    ----------
    out_dir : Path
        The report folder.
    fmu : Path
        The FMU (copied once; every measurement uses the copy).
    repeat : int
        Repeats of each measurement (median reported).
    native_steps, py_steps : int
        Steps of the C++ and of the fmpy plant benchmarks.
    baseline : str, optional
        Git revision of the before/after comparison (None: skipped).
    paced_s : float
        Simulated (= wall) seconds of the paced run.
    log : callable
        Progress messages.

    Returns
    -------
    dict
        Everything measured (what ``results.json`` holds).

    Raises
    ------
    HerError
        An unknown section in ``only``, or a ``results.json`` that cannot be updated.
    """
    r: dict[str, Any] = {"repeat": repeat, "machine": _machine()}
    if not only:
        out_dir.mkdir(parents=True, exist_ok=True)
    else:
        try:
            r = json.loads((out_dir / "results.json").read_text())
        except (OSError, ValueError) as exc:
            raise HerError(f"cannot update {out_dir / 'results.json'}: {exc}") from None
    with tempfile.TemporaryDirectory(prefix="her-bench-") as tmp:
        work = Path(tmp)
        # a copy: parallel rebuilds of build/fmu/HER.fmu cannot change it mid-run
        frozen = work / "HER.fmu"
        shutil.copyfile(fmu, frozen)
        unz = work / "fmu"
        with zipfile.ZipFile(frozen) as z:
            z.extractall(unz)
        steps: list[tuple[str, Callable[[], Any]]] = [
            ("native", lambda: native(unz, _ROOT / "build" / "bench", native_steps, repeat)),
            ("variant_accuracy", lambda: variant_bench.accuracy(frozen)),
            ("python_steps", lambda: python_steps(frozen, py_steps)),
            ("controllers", lambda: controllers(frozen, 5)),
            ("cosim", lambda: cosim(frozen, repeat)),
            ("master_vs_fmpy", lambda: master_vs_fmpy(frozen, repeat)),
            ("scaling", lambda: scaling(frozen, repeat)),
            ("memory", lambda: memory(frozen, work)),
            ("breakdown", lambda: breakdown(frozen, 20_000)),
            ("paced", lambda: paced(frozen, paced_s)),
            ("native_loop", lambda: native_bench.native_section(frozen, repeat, work, paced_s)),
            ("sweep", lambda: sweep_bench.sweep_section(frozen, work, sweep_terrains,
                                                        baseline=baseline, repeat=repeat)),
            ("before_after", lambda: before_after(frozen, repeat, baseline, work) if baseline
             else {"error": "skipped"}),
            ("cli", lambda: bench_cli.cli_section(work, repeat, _ROOT)),
        ]
        assert tuple(name for name, _ in steps) == BENCH_SECTIONS  # --only's choices
        unknown = set(only or ()) - {name for name, _ in steps}
        if unknown:
            raise HerError(f"unknown bench section(s) {', '.join(sorted(unknown))} "
                           f"(known: {', '.join(name for name, _ in steps)})")
        for name, fn in steps:
            if only and name not in only:
                continue
            t0 = time.perf_counter()
            r[name] = fn()
            log(f"bench: {name} done in {time.perf_counter() - t0:.1f} s")
    if not only:
        r["machine"]["load_avg_end"] = os.getloadavg()
    r["targets"] = (targets(r) + native_bench.targets(r["native_loop"])
                    + sweep_bench.targets(r["sweep"]) + bench_cli.targets(r.get("cli")))
    (out_dir / "results.json").write_text(json.dumps(r, indent=1) + "\n")
    (out_dir / "README.md").write_text(render(r))
    return r
