"""``make bench``'s sweep section: study (1)'s spec, reduced, with the Python controllers and with
the native ones (her-hil), one worker each, in the same run.

:func:`sweep_section` measures, :func:`render` writes the report's markdown lines and
:func:`targets` the row of its targets table (her_cosim.bench calls the three).
"""

from __future__ import annotations

import os
import re
import resource
import time
from pathlib import Path
from typing import Any

__all__ = ["STUDY", "reduced_spec_text", "sweep_section", "render", "targets"]

_ROOT = Path(__file__).resolve().parent.parent.parent
#: Study (1)'s spec (200 rough terrains x 3 speeds x DRTC, TVC).
STUDY = _ROOT / "studies" / "rough_terrains.toml"
#: Columns that differ by construction between a Python and a native row of the same point.
OWN_COLUMNS = ("run_id", "key", "controller", "wall_s")


def reduced_spec_text(terrains: int, native: bool, path: Path = STUDY) -> str:
    """Study (1)'s spec with seeds ``0 .. terrains-1``, and the native or the Python controllers."""
    text = path.read_text(encoding="utf-8")
    text, n = re.subn(r"terrain_seed = \{start = 0, stop = \d+\}",
                      f"terrain_seed = {{start = 0, stop = {terrains}}}", text)
    if n != 1:
        raise ValueError(f"{path}: no 'terrain_seed = {{start = 0, stop = N}}' line to reduce")
    controllers = '["drtc-native", "tvc-native"]' if native else '["drtc", "tvc"]'
    text, n = re.subn(r"^controllers = .*$", f"controllers = {controllers}", text, flags=re.M)
    if n != 1:
        raise ValueError(f"{path}: no 'controllers = [...]' line")
    return text.replace('name = "rough_terrains"', 'name = "rough_terrains_' +
                        ("native" if native else "python") + '"')


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def sweep_section(fmu: Path, work: Path, terrains: int = 20) -> dict[str, Any]:
    """Run the reduced study with ``drtc``/``tvc`` and with ``drtc-native``/``tvc-native``, one
    worker process each, and compare the tables.

    Returns
    -------
    dict
        Per kind (``python``, ``native``): ``runs``, ``wall_s``, ``runs_per_s`` (one worker: per
        core), ``cpu_s`` (the worker's and her-hil's CPU time, from ``RUSAGE_CHILDREN``) and
        ``runs_per_cpu_s``; ``ratio_wall`` and ``ratio_cpu`` (native over Python);
        ``equal_flags`` (success, stalled, reached_end, flipped, contact_lost identical at every
        point) and ``max_rel_diff`` over every numeric column.
    """
    from .run import run_sweep
    from .spec import load_spec

    out: dict[str, Any] = {"terrains": terrains, "spec": str(STUDY.relative_to(_ROOT)),
                           "when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                           "load_avg_start": os.getloadavg()}
    rows: dict[str, list[dict[str, Any]]] = {}
    for kind in ("python", "native"):
        spec = load_spec(text=reduced_spec_text(terrains, kind == "native"))
        cpu0, wall0 = _children_cpu(), time.perf_counter()
        res = run_sweep(spec, out=work / f"sweep-{kind}", workers=1, progress=False, fmu=fmu,
                        report=False)
        wall, cpu = time.perf_counter() - wall0, _children_cpu() - cpu0
        rows[kind] = res.rows
        out[kind] = {"runs": res.ran, "errors": res.errors, "wall_s": wall, "runs_per_s": res.ran
                     / wall,
                     "cpu_s": cpu, "runs_per_cpu_s": res.ran / cpu if cpu > 0 else None}
    out["load_avg_end"] = os.getloadavg()
    py, nat = out["python"], out["native"]
    out["ratio_wall"] = nat["runs_per_s"] / py["runs_per_s"]
    out["ratio_cpu"] = (nat["runs_per_cpu_s"] / py["runs_per_cpu_s"]
                        if nat["runs_per_cpu_s"] and py["runs_per_cpu_s"] else None)
    out.update(compare_rows(rows["python"], rows["native"]))
    return out


def compare_rows(python: list[dict[str, Any]], native: list[dict[str, Any]]) -> dict[str, Any]:
    """How a native sweep's rows differ from the Python sweep's of the same points.

    Returns
    -------
    dict
        ``points``, ``equal_flags`` (every Boolean column identical), ``max_rel_diff`` (largest
        ``|a - b| / max(|a|, |b|)`` over every numeric column), ``other_differences`` (columns of
        another kind, e.g. ``end_reason``, that differ somewhere).
    """
    if len(python) != len(native):
        raise ValueError(f"{len(python)} Python rows but {len(native)} native rows")
    flags, worst, other = True, 0.0, set()
    for a, b in zip(python, native):
        if b["controller"] != a["controller"] + "-native":
            raise ValueError(f"row {a['run_id']}: {a['controller']} beside {b['controller']}")
        for col, va in a.items():
            if col in OWN_COLUMNS:
                continue
            vb = b.get(col)
            if isinstance(va, bool) or isinstance(vb, bool):
                flags = flags and va == vb
            elif isinstance(va, (int, float)) and isinstance(vb, (int, float)):
                if va != vb:
                    worst = max(worst, abs(va - vb) / max(abs(va), abs(vb)))
            elif va != vb:
                other.add(col)
    return {"points": len(python), "equal_flags": flags, "max_rel_diff": worst,
            "other_differences": sorted(other)}


def render(s: dict[str, Any]) -> list[str]:
    """The report's sweep section (markdown lines)."""
    L = ["## Sweeps: Python controllers against the native loop", ""]
    if "ratio_wall" not in s:
        return L + [f"Not measured: {s.get('error')}", ""]
    py = s["python"]
    L += [f"Study (1)'s spec (`{s['spec']}`) reduced to {s['terrains']} terrains × 3 speeds × 2 "
          "laws "
          f"({py['runs']} runs), run by `her-cosim sweep` with one worker process, first with "
          "`drtc`/`tvc` "
          "(our master in Python), then with `drtc-native`/`tvc-native` (the C++ laws on her-hil "
          "in batch "
          "mode: one her-hil process per worker, FMUs extracted once). CPU time is the worker's "
          "and "
          f"her-hil's (RUSAGE_CHILDREN). Measured {s['when']}, load average "
          f"{s['load_avg_start'][0]:.1f} "
          f"at the start and {s['load_avg_end'][0]:.1f} at the end (2 cores).", "",
          "| controllers | runs | wall (s) | runs/s per core (wall) | CPU (s) | runs per CPU-s |",
          "|---|---|---|---|---|---|"]
    for kind, label in (("python", "drtc, tvc (Python)"),
                        ("native", "drtc-native, tvc-native (her-hil)")):
        v = s[kind]
        rate = f"{v['runs_per_cpu_s']:.2f}" if v["runs_per_cpu_s"] else "–"
        L.append(f"| {label} | {v['runs']} | {v['wall_s']:.1f} | {v['runs_per_s']:.2f} | "
                 f"{v['cpu_s']:.1f} | "
                 f"{rate} |")
    ratio_cpu = f"{s['ratio_cpu']:.1f}×" if s["ratio_cpu"] else "–"
    L += ["",
          f"Native over Python: {s['ratio_wall']:.1f}× runs per second (wall), {ratio_cpu} per CPU "
          f"second. The {s['points']} points agree: the success/stall/flip/contact flags are "
          f"{'identical' if s['equal_flags'] else 'NOT identical'}, the largest relative "
          "difference of a "
          f"metric is {s['max_rel_diff']:.3g}"
          + (f", and {', '.join(s['other_differences'])} differ" if s["other_differences"] else "")
          + ".",
          "",
          "What bounds the ratio: a native run still pays for its loop (the plant's step, which is "
          "most of "
          "her-hil's per-step time: *Native bench loop*), and both kinds pay the same per-run "
          "costs (the "
          "plant's instantiation and initial equilibrium, the terrain table, the metrics in "
          "Python, the "
          "worker's start), so the sweep ratio stays below the per-step ratio of the two loops.",
          ""]
    return L


def targets(s: dict[str, Any]) -> list[dict[str, Any]]:
    """The sweep row of the report's targets table."""
    if "ratio_wall" not in s:
        return []
    return [{"target": "native sweep ≥ 10× the runs per second per core of the Python sweep (study "
                       "(1) "
                       "reduced, same run), same results",
             "measured": f"{s['ratio_wall']:.1f}× wall"
             + (f", {s['ratio_cpu']:.1f}× CPU" if s["ratio_cpu"] else "")
             + f"; flags {'identical' if s['equal_flags'] else 'differ'}, max rel. diff "
               f"{s['max_rel_diff']:.2g}",
             "met": s["ratio_wall"] >= 10.0 and s["equal_flags"] and s["max_rel_diff"] <= 1e-6}]
