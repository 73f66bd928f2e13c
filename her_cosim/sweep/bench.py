"""``make bench``'s sweep section: study (1)'s spec, reduced, run three ways in the same bench run —
the Python controllers as they were when the sweep speed work started (the packages at a baseline
revision), today's Python controllers, and the native laws on her-hil — one worker each.

:func:`sweep_section` measures, :func:`render` writes the report's markdown lines and
:func:`targets` the rows of its targets table (her_cosim.bench calls the three).
"""

from __future__ import annotations

import json
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

__all__ = ["STUDY", "SIDES", "reduced_spec_text", "sweep_section", "compare_rows", "render",
           "targets"]

_ROOT = Path(__file__).resolve().parent.parent.parent
#: Study (1)'s spec (200 rough terrains x 3 speeds x DRTC, TVC).
STUDY = _ROOT / "studies" / "rough_terrains.toml"
#: Columns that differ by construction between two rows of the same point.
OWN_COLUMNS = ("run_id", "key", "controller", "wall_s")
#: The measured sides: key, label, controllers native?, packages of the baseline revision?
SIDES = (("baseline", "drtc, tvc (Python, baseline {rev})", False, True),
         ("python", "drtc, tvc (Python, today)", False, False),
         ("native", "drtc-native, tvc-native (her-hil)", True, False))

#: One sweep in a fresh interpreter: wall and CPU time (its own and its children's: the worker
#: process and her-hil) around ``run_sweep`` only, then the rows, as JSON on stdout.
_CHILD = """\
import json, resource, sys, time
from pathlib import Path


def cpu():
    s = resource.getrusage(resource.RUSAGE_SELF)
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


if __name__ == "__main__":
    import her_cosim
    from her_cosim.sweep import load_spec, run_sweep

    spec_file, out, fmu = sys.argv[1:4]
    spec = load_spec(text=Path(spec_file).read_text(encoding="utf-8"))
    c0, w0 = cpu(), time.perf_counter()
    res = run_sweep(spec, out=out, workers=1, progress=False, fmu=fmu, report=False)
    wall, used = time.perf_counter() - w0, cpu() - c0
    print(json.dumps({"wall_s": wall, "cpu_s": used, "ran": res.ran, "rows": res.rows,
                      "package": str(Path(her_cosim.__file__).parent)}))
"""


def reduced_spec_text(terrains: int, native: bool, path: Path = STUDY) -> str:
    """Study (1)'s spec with seeds 0 to ``terrains - 1``, the native or the Python controllers."""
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


def _sweep_child(packages: Path, spec_file: Path, out: Path, fmu: Path) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": str(packages), "HER_FMU": str(fmu)}
    proc = subprocess.run([sys.executable, str(spec_file.parent / "sweep_child.py"),
                           str(spec_file), str(out), str(fmu)],
                          capture_output=True, text=True, env=env, cwd=str(out.parent))
    if proc.returncode != 0:
        lines = proc.stderr.strip().splitlines() or ["(no message)"]
        raise RuntimeError(f"exit status {proc.returncode}: {lines[-1]}")
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    if Path(res["package"]).resolve() != (packages / "her_cosim").resolve():
        raise RuntimeError(f"ran {res['package']}, not {packages / 'her_cosim'}")
    return res


def sweep_section(fmu: Path, work: Path, terrains: int = 20, baseline: str | None = None,
                  repeat: int = 1) -> dict[str, Any]:
    """Run the reduced study with the baseline's Python controllers (``baseline``: a git revision;
    None skips it), with today's and with ``drtc-native``/``tvc-native``, one worker process each,
    interleaved ``repeat`` times, and compare the tables.

    Each sweep runs in a fresh interpreter (``PYTHONPATH`` selects the packages; the baseline's come
    from ``git archive``) on the same FMU, and times ``run_sweep`` only.

    Returns
    -------
    dict
        Per side (``baseline``, ``python``, ``native``): ``runs``, ``errors``, ``steps`` (of
        every run), ``wall_s`` and
        ``cpu_s`` (medians; CPU is the sweep process's, its worker's and her-hil's),
        ``runs_per_s`` (one worker: per core) and ``runs_per_cpu_s``; ``ratio_wall``,
        ``ratio_cpu`` (native over today's Python), ``ratio_wall_baseline``,
        ``ratio_cpu_baseline`` (native over the baseline); :func:`compare_rows` of today's Python
        and the native rows (``points``, ``equal_flags``, ``max_rel_diff``,
        ``other_differences``), and ``baseline_vs_python`` (the same between the baseline and
        today's Python rows).
    """
    from ..bench import revision_packages
    from ..errors import HerError

    out: dict[str, Any] = {"terrains": terrains, "spec": str(STUDY.relative_to(_ROOT)),
                           "when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                           "load_avg_start": os.getloadavg(), "repeat": repeat,
                           "baseline_rev": baseline}
    folder = work / "sweep-bench"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "sweep_child.py").write_text(_CHILD, encoding="utf-8")
    packages = {"python": _ROOT, "native": _ROOT}
    if baseline:
        try:
            packages["baseline"] = revision_packages(baseline, work)
        except HerError as exc:
            out["baseline"] = {"error": str(exc)}
    specs = {}
    for kind in ("python", "native"):
        specs[kind] = folder / f"spec-{kind}.toml"
        specs[kind].write_text(reduced_spec_text(terrains, kind == "native"), encoding="utf-8")
    specs["baseline"] = specs["python"]
    samples: dict[str, list[dict[str, Any]]] = {k: [] for k in packages}
    rows: dict[str, list[dict[str, Any]]] = {}
    for i in range(repeat):
        for kind, *_ in SIDES:  # interleaved: a change of load hits every side alike
            if kind not in packages or "error" in out.get(kind, {}):
                continue
            try:
                res = _sweep_child(packages[kind], specs[kind], folder / f"{kind}-{i}", fmu)
            except (RuntimeError, ValueError, OSError) as exc:
                out[kind] = {"error": f"{kind} sweep failed: {exc}"}
                continue
            samples[kind].append(res)
            rows[kind] = res["rows"]
    out["load_avg_end"] = os.getloadavg()
    for kind, got in samples.items():
        if not got:
            continue
        wall = statistics.median(r["wall_s"] for r in got)
        cpu = statistics.median(r["cpu_s"] for r in got)
        ran = got[-1]["ran"]
        out[kind] = {"runs": ran, "errors": sum(1 for r in rows[kind] if r.get("error")),
                     "steps": sum(r.get("steps") or 0 for r in rows[kind]), "wall_s": wall,
                     "runs_per_s": ran / wall, "cpu_s": cpu,
                     "runs_per_cpu_s": ran / cpu if cpu > 0 else None,
                     "wall_samples": [r["wall_s"] for r in got],
                     "cpu_samples": [r["cpu_s"] for r in got]}
    nat = out.get("native", {})
    for ref, suffix in (("python", ""), ("baseline", "_baseline")):
        base = out.get(ref, {})
        if "runs_per_s" in nat and "runs_per_s" in base:
            out["ratio_wall" + suffix] = nat["runs_per_s"] / base["runs_per_s"]
            out["ratio_cpu" + suffix] = (nat["runs_per_cpu_s"] / base["runs_per_cpu_s"]
                                         if nat["runs_per_cpu_s"] and base["runs_per_cpu_s"]
                                         else None)
    if "python" in rows and "native" in rows:
        out.update(compare_rows(rows["python"], rows["native"]))
    if "python" in rows and "baseline" in rows:
        out["baseline_vs_python"] = compare_rows(rows["baseline"], rows["python"], suffix="")
    if "ratio_wall" not in out:
        out["error"] = "; ".join(v["error"] for v in out.values()
                                 if isinstance(v, dict) and "error" in v) or "not measured"
    return out


def compare_rows(python: list[dict[str, Any]], native: list[dict[str, Any]],
                 suffix: str = "-native") -> dict[str, Any]:
    """How one sweep's rows differ from another's of the same points (by default a native sweep's
    from the Python sweep's: controller ``drtc`` beside ``drtc-native``; ``suffix=""``: the same
    controller names).

    Returns
    -------
    dict
        ``points``, ``equal_flags`` (every Boolean column identical), ``max_rel_diff`` (largest
        ``|a - b| / max(|a|, |b|)`` over every numeric column), ``other_differences`` (columns of
        another kind, e.g. ``end_reason``, that differ somewhere, or that one side lacks).
    """
    if len(python) != len(native):
        raise ValueError(f"{len(python)} rows beside {len(native)} rows")
    flags, worst, other = True, 0.0, set()
    for a, b in zip(python, native):
        if b["controller"] != a["controller"] + suffix:
            raise ValueError(f"row {a['run_id']}: {a['controller']} beside {b['controller']}")
        for col in dict.fromkeys([*a, *b]):
            if col in OWN_COLUMNS:
                continue
            va, vb = a.get(col), b.get(col)
            if isinstance(va, bool) or isinstance(vb, bool):
                flags = flags and va == vb
            elif isinstance(va, (int, float)) and isinstance(vb, (int, float)):
                if va != vb:
                    worst = max(worst, abs(va - vb) / max(abs(va), abs(vb)))
            elif va != vb:
                other.add(col)
    return {"points": len(python), "equal_flags": flags, "max_rel_diff": worst,
            "other_differences": sorted(other)}


def _agreement(c: dict[str, Any]) -> str:
    return (f"the success/stall/flip/contact flags are "
            f"{'identical' if c['equal_flags'] else 'NOT identical'} and the largest relative "
            f"difference of a metric is {c['max_rel_diff']:.3g}"
            + (f" ({', '.join(c['other_differences'])} differ)" if c["other_differences"] else ""))


def _ratio(v: float | None) -> str:
    return f"{v:.1f}×" if v else "–"


def _loop_bound(s: dict[str, Any], loop: dict[str, Any] | None) -> str:
    """The share of the native side's CPU time that is her-hil's loop, from the steps it ran and
    the loop's CPU time per step on rough (the bench's *Native bench loop* section, recording every
    output), and the ratios a native sweep of nothing but that loop would reach."""
    per_step = [loop[k]["rec_cpu_per_step_us"] for k in ("rough/drtc", "rough/tvc")
                if k in (loop or {}) and "rec_cpu_per_step_us" in loop[k]]
    nat = s["native"]
    if not per_step or not nat.get("steps"):
        return ""
    us = sum(per_step) / len(per_step)
    loop_s = nat["steps"] * us * 1e-6
    bound = [f"{s[kind]['cpu_s'] / loop_s:.1f}× {label}"
             for kind, label in (("python", "today's Python"), ("baseline", "the baseline"))
             if "cpu_s" in s.get(kind, {})]
    return (f"Of the native side's {nat['cpu_s']:.1f} s of CPU, her-hil's loop is about "
            f"{loop_s:.1f} s ({nat['steps']} steps at {us:.2f} µs, the CPU time per step on rough "
            f"in *Native bench loop*); the rest is the per-sweep start (the worker process and its "
            f"imports, her-hil, the FMUs' extraction), the terrain tables generated in Python, and "
            f"per run the configuration, the `.npy` hand-over and the metrics in Python. A native "
            f"sweep of nothing but its loop would reach {' and '.join(bound)} per CPU second.")


def render(s: dict[str, Any], loop: dict[str, Any] | None = None) -> list[str]:
    """The report's sweep section (markdown lines); ``loop`` is the bench's native-loop
    figures per scenario/law (its ``rec_cpu_per_step_us`` bounds the ratio)."""
    L = ["## Sweeps: Python controllers against the native loop", ""]
    if "ratio_wall" not in s:
        return L + [f"Not measured: {s.get('error')}", ""]
    rev = s.get("baseline_rev") or "–"
    n = s["python"]["runs"]
    L += [f"Study (1)'s spec (`{s['spec']}`) reduced to {s['terrains']} terrains × 3 speeds × 2 "
          f"laws ({n} runs), run by `her-cosim sweep` with one worker process, three ways in "
          "this bench run: the Python controllers as they were when the sweep speed work started "
          f"(the packages `her_cosim` and `controllers` at `{rev}`, from `git archive`), today's "
          "Python controllers, and `drtc-native`/`tvc-native` (the C++ laws on her-hil in batch "
          "mode: one her-hil process per worker, FMUs extracted once, the plant instance kept "
          "across runs on the same terrain and plant parameters, only the signals the metrics "
          "read recorded). Each sweep runs in a fresh interpreter on the same FMU and times "
          "`run_sweep` only; CPU time is the sweep process's, its worker's and her-hil's. "
          "Medians of "
          f"{s.get('repeat', 1)} interleaved rounds, measured {s['when']}, load average "
          f"{s['load_avg_start'][0]:.1f} at the start and {s['load_avg_end'][0]:.1f} at the end "
          "(2 cores).", "",
          "| controllers | runs | wall (s) | runs/s per core (wall) | CPU (s) | runs per CPU-s |",
          "|---|---|---|---|---|---|"]
    for kind, label, *_ in SIDES:
        v = s.get(kind)
        if not v:
            continue
        label = label.format(rev=f"`{rev}`")
        if "error" in v:
            L.append(f"| {label} | – | – | – | – | not measured: {v['error']} |")
            continue
        rate = f"{v['runs_per_cpu_s']:.2f}" if v["runs_per_cpu_s"] else "–"
        L.append(f"| {label} | {v['runs']} | {v['wall_s']:.1f} | {v['runs_per_s']:.2f} | "
                 f"{v['cpu_s']:.1f} | {rate} |")
    L.append("")
    if "ratio_wall_baseline" in s:
        L.append(f"Native over the baseline's Python controllers: "
                 f"**{s['ratio_wall_baseline']:.1f}× runs per second (wall), "
                 f"{_ratio(s['ratio_cpu_baseline'])} per CPU second**.")
    L += [f"Native over today's Python controllers: **{s['ratio_wall']:.1f}× wall, "
          f"{_ratio(s['ratio_cpu'])} per CPU second**.", "",
          f"Native against today's Python, {s['points']} points: {_agreement(s)}."
          + (f" Baseline against today's Python: {_agreement(s['baseline_vs_python'])}."
             if "baseline_vs_python" in s else ""), "",
          "What bounds the ratio: a native run is now mostly its loop, and most of the loop is "
          "the plant's step (*Native bench loop*: her-hil's time per step against the Python "
          "master's). " + _loop_bound(s, loop), ""]
    return L


def targets(s: dict[str, Any]) -> list[dict[str, Any]]:
    """The sweep rows of the report's targets table: against the baseline (the target) and against
    today's Python controllers."""
    if "ratio_wall" not in s:
        return []
    same = s["equal_flags"] and s["max_rel_diff"] <= 1e-6
    agree = (f"; flags {'identical' if s['equal_flags'] else 'differ'}, max rel. diff "
             f"{s['max_rel_diff']:.2g}")
    rows = []
    for suffix, what in (("_baseline", f"the Python sweep at `{s.get('baseline_rev')}`"),
                         ("", "today's Python sweep")):
        if "ratio_wall" + suffix not in s:
            continue
        cpu = s["ratio_cpu" + suffix]
        rows.append({"target": f"native sweep ≥ 10× the runs per second per core of {what} "
                               "(study (1) reduced, same run), same results",
                     "measured": f"{s['ratio_wall' + suffix]:.1f}× wall"
                     + (f", {cpu:.1f}× CPU" if cpu else "") + agree,
                     "met": s["ratio_wall" + suffix] >= 10.0 and same})
    return rows
