"""``make bench``'s native section: her-hil beside the Python master in the same run, the paced
native loop, and one C++ control-law call (``fmu/control/bench_control``).

:func:`native_section` measures, :func:`render` writes the report's markdown lines and
:func:`targets` the rows of its targets table (her_cosim.bench calls the three).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import time
from pathlib import Path
from typing import Any

__all__ = ["native_section", "render", "targets"]

_ROOT = Path(__file__).resolve().parent.parent.parent


def _control_call(states_csv: Path) -> dict[str, Any]:
    exe = _ROOT / "build" / "cmake" / "control" / "bench_control"
    if not exe.is_file():
        return {"error": f"{exe} not built (make fmu)"}
    proc = subprocess.run(
        [str(exe), "--states", str(states_csv)], capture_output=True, text=True, timeout=300
    )
    if proc.returncode != 0:
        return {"error": proc.stderr.strip()[:200]}
    return json.loads(proc.stdout)


def native_section(fmu: Path, repeat: int, work: Path, paced_s: float = 5.0) -> dict[str, Any]:
    """her-hil and the Python master on every built-in scenario, interleaved, ``repeat`` times each.

    Returns
    -------
    dict
        ``loop``: per ``scenario/law`` the medians of her-hil's per-step execution time (p50, p99,
        p99.9, max, with and without recording), its wall and CPU-time real-time factors, and the
        Python master's per-step wall time with the Python class in the same rounds
        (``ratio_python_over_native``); ``paced``: her-hil's paced run of rough with DRTC (jitter,
        overruns); ``control_call``: one DRTC/TVC call in C++ on rough's recorded measurements.
    """
    from ..fmu import unpack
    from ..master import run
    from ..plant import Plant
    from ..scenarios import BUILTIN
    from ..simulate import make_controller, simulate
    from .hil import hil_config, hil_path, run_hil

    exe = hil_path()
    out: dict[str, Any] = {"repeat": repeat, "loop": {}}
    for sid, s in BUILTIN.items():
        for law in ("drtc", "tvc"):
            cfg = work / f"{sid}-{law}.cfg"
            cfg.write_text(
                hil_config(s, f"{law}-native", plant_dir=unpack(fmu).directory), encoding="utf-8"
            )
            rows: dict[str, list[float]] = {
                k: []
                for k in (
                    "rec_p50",
                    "rec_p99",
                    "rec_p999",
                    "rec_max",
                    "rec_wall",
                    "rec_cpu",
                    "p50",
                    "p99",
                    "p999",
                    "max",
                    "wall",
                    "cpu",
                    "py_wall",
                    "py_cpu",
                )
            }
            steps = 0
            for _ in range(repeat):
                ctrl = make_controller(law, s.Vd, s.control)
                with Plant(s.fmu_parameters(), fmu=fmu) as plant:
                    c0 = time.thread_time()
                    py = run(plant, ctrl, s.t_end, s.h)
                    rows["py_cpu"].append((time.thread_time() - c0) / py.steps)
                rows["py_wall"].append(py.wall_s / py.steps)
                rec = run_hil(s, f"{law}-native", fmu=fmu).report
                t = rec["timing"]
                for k in ("p50", "p99", "p999", "max"):
                    rows[f"rec_{k}"].append(t[f"exec_{k}_us"])
                rows["rec_wall"].append(rec["wall_s"] / rec["steps"])
                rows["rec_cpu"].append(rec["cpu_s"] / rec["steps"])
                proc = subprocess.run(
                    [str(exe), str(cfg)], capture_output=True, text=True, timeout=300
                )
                bare = json.loads(proc.stdout)
                t = bare["timing"]
                for k in ("p50", "p99", "p999", "max"):
                    rows[k].append(t[f"exec_{k}_us"])
                rows["wall"].append(bare["wall_s"] / bare["steps"])
                rows["cpu"].append(bare["cpu_s"] / bare["steps"])
                steps = bare["steps"]
            med = {k: statistics.median(v) for k, v in rows.items()}
            out["loop"][f"{sid}/{law}"] = {
                "steps": steps,
                "h_s": s.h,
                "exec_p50_us": med["p50"],
                "exec_p99_us": med["p99"],
                "exec_p999_us": med["p999"],
                "exec_max_us": med["max"],
                "rec_exec_p50_us": med["rec_p50"],
                "rec_exec_p99_us": med["rec_p99"],
                "rec_exec_p999_us": med["rec_p999"],
                "rec_exec_max_us": med["rec_max"],
                "wall_per_step_us": med["wall"] * 1e6,
                "cpu_per_step_us": med["cpu"] * 1e6,
                "rec_wall_per_step_us": med["rec_wall"] * 1e6,
                "real_time_factor": s.h / med["wall"],
                "real_time_factor_cpu": s.h / med["cpu"],
                "rec_cpu_per_step_us": med["rec_cpu"] * 1e6,
                "python_per_step_us": med["py_wall"] * 1e6,
                "python_cpu_per_step_us": med["py_cpu"] * 1e6,
                "ratio_python_over_native": med["py_cpu"] / med["rec_cpu"],
                "ratio_python_over_native_wall": med["py_wall"] / med["rec_wall"],
            }
    paced = run_hil(
        BUILTIN["rough"].with_overrides(t_end=paced_s), "drtc-native", realtime=True, fmu=fmu
    )
    out["paced"] = {
        "scenario": "rough",
        "controller": "drtc-native",
        "t_end": paced_s,
        **paced.report["timing"],
        "rt": paced.report["rt"],
        "notices": paced.notices,
        "wall_s": paced.report["wall_s"],
        "real_time_factor": paced.report["real_time_factor"],
    }
    res = simulate(BUILTIN["rough"], "drtc", fmu=fmu)
    states = work / "rough_states.csv"
    from controllers.drtc import DRTC

    cols = [res[n] for n in DRTC.inputs]
    with states.open("w") as fh:
        fh.write(",".join((*DRTC.inputs, "Vd")) + "\n")
        for k in range(len(res["time"]) - 1):
            fh.write(",".join(repr(float(c[k])) for c in cols) + f",{BUILTIN['rough'].Vd!r}\n")
    out["control_call"] = _control_call(states)
    return out


def render(n: dict[str, Any], python_paced: dict[str, Any] | None) -> list[str]:
    """Markdown lines of the native section."""
    if "loop" not in n:
        return ["## Native bench loop (her-hil)", "", f"Not measured: {n.get('error')}", ""]
    L = [
        "## Native bench loop (her-hil) beside the Python master",
        "",
        "`build/hil/her-hil` (fmu/hil): HER.so and HERControl.so through `dlopen` and the FMI "
        "2.0 C API, "
        "Gauss-Seidel at every step like `her-cosim run`; the Python master with the Python "
        "class of the same "
        f"law in the same rounds, interleaved, median of {n['repeat']}. *exec*: her-hil's "
        "per-step execution "
        "time (outputs read, controller set and read, torques set, fmi2DoStep of both; *rec* "
        "also records "
        "every output, as `her-cosim hil` does for its metrics); *RTF*: simulated over wall time "
        "of the "
        "unrecorded loop, and over its CPU time (the loop without the time the OS gave to other "
        "processes). "
        "The Python master's cost per step is its loop's wall time and its thread's CPU time "
        "over the steps; "
        "the ratio compares CPU time per step, both loops recording every step (the wall-time "
        "ratio, "
        f"dominated by preemption on a loaded host, is in results.json). µs per 1 ms step:",
        "",
        "| scenario / law | exec p50 | p99 | p99.9 | max | rec exec p50 | rec p99 | RTF wall | "
        "RTF CPU | "
        "Python master µs/step wall | CPU | native rec CPU µs/step | Python / native |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for case, v in n["loop"].items():
        L.append(
            f"| {case} | {v['exec_p50_us']:.2f} | {v['exec_p99_us']:.2f} | "
            f"{v['exec_p999_us']:.1f} | "
            f"{v['exec_max_us']:.0f} | {v['rec_exec_p50_us']:.2f} | {v['rec_exec_p99_us']:.2f} | "
            f"{v['real_time_factor']:.0f}× | {v['real_time_factor_cpu']:.0f}× | "
            f"{v['python_per_step_us']:.1f} | "
            f"{v['python_cpu_per_step_us']:.1f} | {v['rec_cpu_per_step_us']:.2f} | "
            f"{v['ratio_python_over_native']:.1f}× |"
        )
    L.append("")
    p = n["paced"]
    L += [
        "### Paced, her-hil against the Python master",
        "",
        f"`rough` for {p['t_end']:g} s at 1 ms, each step start paced with "
        "`clock_nanosleep(TIMER_ABSTIME)` on "
        f"CLOCK_MONOTONIC (her-hil; mlockall {'granted' if p['rt']['mlockall'] else 'refused'}, "
        "SCHED_FIFO "
        f"{'granted' if p['rt']['sched_fifo'] else 'refused'}) and by `her_cosim.realtime.Pacer` "
        "(Python "
        f"master, sleep then spin). Step-start lateness (jitter) and execution time, µs:",
        "",
        "| loop | jitter p50 | p99 | p99.9 | max | overruns | exec p50 | exec p99 | exec max |",
        "|---|---|---|---|---|---|---|---|---|",
        f"| her-hil | {p['jitter_p50_us']:.1f} | {p['jitter_p99_us']:.1f} | "
        f"{p['jitter_p999_us']:.1f} | "
        f"{p['jitter_max_us']:.0f} | {p['overruns']} | {p['exec_p50_us']:.2f} | "
        f"{p['exec_p99_us']:.2f} | "
        f"{p['exec_max_us']:.0f} |",
    ]
    if python_paced:
        q = python_paced
        L.append(
            f"| Python master | {q['jitter_p50_us']:.1f} | {q['jitter_p99_us']:.1f} | - | "
            f"{q['jitter_max_us']:.0f} | {q['overruns']} | - | {q['work_p99_us']:.1f} | "
            f"{q['work_max_us']:.0f} |"
        )
    L.append("")
    c = n["control_call"]
    L += ["### One control-law call in C++", ""]
    if "drtc" in c:
        L += [
            f"`build/cmake/control/bench_control` on the {c['states']:,} measurements of a "
            "`rough` run "
            f"(`her::control::Drtc::step`, `Tvc::step`, batches of 256 calls, 2000 batches): DRTC "
            f"{c['drtc']['median_ns']:.0f} ns median (p99 {c['drtc']['p99_ns']:.0f} ns), TVC "
            f"{c['tvc']['median_ns']:.0f} ns (p99 {c['tvc']['p99_ns']:.0f} ns).",
            "",
        ]
    else:
        L += [f"Not measured: {c.get('error')}", ""]
    return L


def targets(n: dict[str, Any]) -> list[dict[str, Any]]:
    """The native rows of the report's targets table."""
    if "loop" not in n:
        return []
    v = n["loop"]["rough/drtc"]
    rows = [
        {
            "target": "native closed loop (plant + DRTC, her-hil) ≤ 3 µs median per 1 ms step on "
            "rough",
            "measured": f"{v['exec_p50_us']:.2f} µs ({v['rec_exec_p50_us']:.2f} µs recording "
            "every output)",
            "met": v["exec_p50_us"] <= 3.0,
        },
        {
            "target": "native loop ≥ 300× real time unpaced on rough",
            "measured": f"{v['real_time_factor']:.0f}× wall, {v['real_time_factor_cpu']:.0f}× CPU "
            "time",
            "met": v["real_time_factor"] >= 300.0,
        },
        {
            "target": "native loop ≥ 5× faster per step than the Python master (rough, DRTC, same "
            "run, CPU time)",
            "measured": f"{v['ratio_python_over_native']:.1f}× (wall time "
            f"{v['ratio_python_over_native_wall']:.1f}×)",
            "met": v["ratio_python_over_native"] >= 5.0,
        },
    ]
    c = n["control_call"]
    if "drtc" in c:
        rows.append(
            {
                "target": "native DRTC call ≤ 0.5 µs median",
                "measured": f"{c['drtc']['median_ns']:.0f} ns",
                "met": c["drtc"]["median_ns"] <= 500.0,
            }
        )
    return rows
