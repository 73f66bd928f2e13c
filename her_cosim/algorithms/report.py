"""``reports/master-algorithms``: each master algorithm against a converged reference.

* The reference of a scenario is the fixed-step Gauss-Seidel closed loop at ``h = 1 ms / 2^j``,
  halved until the largest change of a compared signal between two halvings falls below
  ``bound`` (or ``max_halvings``): the finest run; with first-order convergence its error is about
  that last change, which the report states as its bound.
* Errors are the largest difference over the run of ``V_L`` (m/s) and of the plant's states (m, rad,
  m/s, rad/s, at the run's communication points, the reference interpolated linearly).
* Cost: plant steps (fmi2DoStep calls, rejected and estimate steps included) and wall time, from
  the same run as the error.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..master import RunResult, run
from .base import STATES

__all__ = ["write_report", "reference", "errors"]

#: Fixed-step cases: label, theoretical global order on a smooth loop, master options.
FIXED = (
    ("gauss-seidel", 1, {}),
    ("jacobi", 1, {"coupling": "jacobi"}),
    ("extrapolated k=1", 2, {"algorithm": "extrapolated", "order": 1}),
    ("extrapolated k=2", 2, {"algorithm": "extrapolated", "order": 2}),  # start-up step held
    ("iterative", 2, {"algorithm": "iterative"}),
)
STEPS = (4e-3, 2e-3, 1e-3, 5e-4)
ADAPTIVE = (("adaptive-doubling", (1e-2, 1e-3, 1e-4)),
            ("adaptive-energy", (1e-1, 1e-2, 1e-3, 1e-4)))
COMPARED = ("V_L", *STATES)
SIGNALS = ("x", "V_L", "alpha", "omega", "wheel1.N", "wheel2.N", "wheel1.xi", "wheel2.xi")


def one_run(scenario: Any, h: float, fmu: Path | None = None, **options: Any) -> RunResult:
    """The scenario's closed loop with its controller at step ``h`` (s) and master ``options``."""
    from ..plant import Plant
    from ..simulate import make_controller

    ctrl = make_controller(scenario.controller, scenario.Vd, scenario.control)
    with Plant(scenario.fmu_parameters(), fmu=fmu) as plant:
        return run(plant, ctrl, scenario.t_end, h, diagnostics=False, **options)


def errors(res: RunResult, ref: RunResult, names: tuple[str, ...] = COMPARED) -> dict[str, float]:
    """Largest ``|res - ref|`` per signal over ``res``'s points (``ref`` interpolated); inf when
    ``res`` ended before ``ref``."""
    t = res["time"]
    if res.end_reason != ref.end_reason or t[-1] < ref["time"][-1] - 1e-9:
        return {n: math.inf for n in names}
    return {n: float(np.max(np.abs(res[n] - np.interp(t, ref["time"], ref[n])))) for n in names}


def _richardson(fine: RunResult, coarse: RunResult) -> RunResult:
    """``2 y(h) - y(2h)`` on ``fine``'s points for the compared signals (first order -> second)."""
    data = fine.data.copy()
    for n in dict.fromkeys((*COMPARED, *SIGNALS)):
        data[n] = 2 * fine[n] - np.interp(fine["time"], coarse["time"], coarse[n])
    return RunResult(data=data, end_reason=fine.end_reason, steps=fine.steps, meta=fine.meta)


def reference(scenario: Any, bound: float = 1e-5, max_halvings: int = 8,
              fmu: Path | None = None,
              richardson: bool = False) -> tuple[RunResult, list[dict[str, Any]]]:
    """The converged reference (module docstring) and the halving table (h, change per signal).

    With ``richardson`` (a smooth loop only), the reference is ``2 y(h) - y(2h)`` of the two finest
    runs after one more halving, and the table's last entry its change from the previous
    extrapolation (its bound)."""
    h = 1e-3
    runs = [one_run(scenario, h, fmu)]
    table: list[dict[str, Any]] = [{"h": h, "change": None}]
    for _ in range(max_halvings):
        h /= 2
        runs = [runs[-1], one_run(scenario, h, fmu)]
        change = errors(*runs)
        table.append({"h": h, "change": change, "max": max(change.values())})
        if table[-1]["max"] < bound:
            break
    if not richardson or len(runs) < 2:
        return runs[-1], table
    coarse, fine = runs
    finer = one_run(scenario, h / 2, fmu)
    r1, r2 = _richardson(fine, coarse), _richardson(finer, fine)
    change = errors(r1, r2)
    table.append({"h": h / 2, "richardson": True, "change": change, "max": max(change.values())})
    return r2, table


def _cost(res: RunResult) -> dict[str, Any]:
    return {"plant_steps": int(res.meta.get("plant_steps", res.steps)), "wall_s": res.wall_s,
            "cpu_s": res.cpu_s, "rejected": int(res.meta.get("rejected", 0)),
            "iterations_mean": res.meta.get("iterations_mean")}


def campaign(scenarios: tuple[str, ...] = ("flat", "rough"), bound: float = 1e-5,
             max_halvings: int = 8, engines: bool = True,
             log: Any = print) -> dict[str, Any]:
    """Every case on every scenario and on ``flat-tvc`` (flat with TVC, a smooth loop) against its
    reference, plus the default runs of every built-in scenario against theirs; returns what
    ``results.json`` holds."""
    from ..scenarios import BUILTIN

    out: dict[str, Any] = {"bound": bound, "scenarios": {}, "defaults": {}}
    # flat with DRTC switches (case changes: a 42 N.m jump at 0.13 s); with TVC its torque is smooth
    smooth = BUILTIN["flat"].with_overrides(id="flat-tvc", controller="tvc",
                                            description="flat with TVC: a smooth loop")
    for sid, scenario in [*BUILTIN.items(), (smooth.id, smooth)]:
        t0 = time.perf_counter()
        ref, table = reference(scenario, bound, max_halvings, richardson=sid == smooth.id)
        default = one_run(scenario, scenario.h)
        out["defaults"][sid] = {"reference_h": float(ref["time"][1] - ref["time"][0]),
                                "halvings": table,
                                "bound": table[-1]["max"] if len(table) > 1 else math.nan,
                                "distance": errors(default, ref, SIGNALS)}
        log(f"{sid}: reference at h = {out['defaults'][sid]['reference_h']:.3g} s, last change "
            f"{out['defaults'][sid]['bound']:.2g} ({time.perf_counter() - t0:.0f} s)")
        if sid not in (*scenarios, smooth.id):
            continue
        cases: list[dict[str, Any]] = []
        for label, theory, opts in FIXED:
            for h in STEPS:
                res = one_run(scenario, h, **opts)
                cases.append({"algorithm": label, "theory": theory, "h": h,
                              "error": errors(res, ref), **_cost(res)})
        for name, tols in ADAPTIVE:
            for tol in tols:
                res = one_run(scenario, scenario.h, algorithm=name, tolerance=tol)
                cases.append({"algorithm": name, "tolerance": tol, "h": None,
                              "error": errors(res, ref), **_cost(res),
                              "h_min_used": res.meta["h_min_used"],
                              "h_max_used": res.meta["h_max_used"]})
        gs = one_run(scenario, scenario.h)
        jac = one_run(scenario, scenario.h, coupling="jacobi")
        from ..engines.report import stability_prediction

        stab = stability_prediction(scenario, scenario.controller,
                                    {("her", "gauss-seidel"): gs, ("her", "jacobi"): jac})
        out["scenarios"][sid] = {
            "reference_bound": out["defaults"][sid]["bound"], "cases": cases,
            "engines": _engines(scenario, ref, log) if engines else {},
            "stability": {k: v for k, v in stab.items() if k != "predicted_dV_L"},
        }
        log(f"{sid}: {len(cases)} runs ({time.perf_counter() - t0:.0f} s)")
    return out


def _engines(scenario: Any, ref: RunResult, log: Any) -> dict[str, Any]:
    """The other engines' fixed-step runs of the scenario's SSP (its controller's FMU)."""
    import tempfile

    from ..engines import ENGINES, run_system
    from ..ssp import export_ssp

    found: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="her-alg-") as tmp:
        ssp = export_ssp(scenario, Path(tmp) / f"{scenario.id}.ssp",
                         controller=scenario.controller)
        for name, engine in ENGINES.items():
            if name == "her":
                continue
            try:
                res = run_system(ssp, name)
            except Exception as exc:  # an engine missing here: recorded, not fatal
                found[name] = {"skipped": f"{type(exc).__name__}: {exc}".splitlines()[0]}
                continue
            found[name] = {"coupling": res.meta.get("coupling"), "h": scenario.h,
                           "error": errors(res, ref), "plant_steps": res.steps,
                           "wall_s": res.wall_s}
            log(f"  {name}: V_L error {found[name]['error']['V_L']:.3g} m/s")
    return found


def orders(cases: list[dict[str, Any]], label: str, floor: float) -> list[float | None]:
    """Measured order between successive halvings of h for ``label`` (V_L error), None where either
    error is below ``floor`` (the reference's bound times 3) or not finite."""
    e = [c["error"]["V_L"] for c in cases if c["algorithm"] == label and c["h"] is not None]
    return [None] + [math.log2(a / b) if (math.isfinite(a) and math.isfinite(b) and b > floor
                                           and a > floor) else None for a, b in zip(e, e[1:])]


def _g(v: Any, digits: int = 2) -> str:
    if v is None:
        return "–"
    if isinstance(v, float) and not math.isfinite(v):
        return "ended early"
    return f"{v:.{digits}g}" if isinstance(v, float) else str(v)


def _figure(results: dict[str, Any], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sids = list(results["scenarios"])
    fig, axes = plt.subplots(1, len(sids), figsize=(6.5 * len(sids), 5), squeeze=False)
    for ax, sid in zip(axes[0], sids):
        sc = results["scenarios"][sid]
        labels = dict.fromkeys(c["algorithm"] for c in sc["cases"])
        for label in labels:
            pts = [(c["plant_steps"], c["error"]["V_L"]) for c in sc["cases"]
                   if c["algorithm"] == label and math.isfinite(c["error"]["V_L"])]
            if pts:
                x, y = zip(*pts)
                ax.loglog(x, y, "o-" if "adaptive" not in label else "s--", label=label)
        points: dict[tuple[int, str], list[str]] = {}  # engines on the same point: one label
        for name, e in sc["engines"].items():
            if "error" in e and math.isfinite(e["error"]["V_L"]):
                points.setdefault((e["plant_steps"], f"{e['error']['V_L']:.3g}"), []).append(
                    f"{name} ({e['coupling']})")
        for (steps, err), names in points.items():
            ax.loglog(steps, float(err), "k*", ms=11)
            ax.annotate(", ".join(names), (steps, float(err)), fontsize=8, xytext=(4, 4),
                        textcoords="offset points")
        ax.axhline(sc["reference_bound"], color="grey", lw=0.8, ls=":",
                   label="reference's bound")
        ax.set_xlabel("plant steps (fmi2DoStep calls)")
        ax.set_ylabel("max |V_L − V_L,ref| (m/s)")
        ax.set_title(f"{sid}: error against the converged reference")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(out: Path, results: dict[str, Any]) -> Path:
    """``README.md``, ``results.json`` and ``cost_accuracy.png`` in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=1, default=float) + "\n",
                                      encoding="utf-8")
    _figure(results, out / "cost_accuracy.png")
    lines = [
        "# Master algorithms against a converged reference",
        "",
        f"Generated by `make master-algorithms` ({results['date']}, {results['host']}). Module: "
        "`her_cosim/algorithms/report.py`; algorithms: `docs/master-algorithms.md`.",
        "",
        "## The converged references and today's default results",
        "",
        "Reference: the fixed-step Gauss-Seidel loop at h = 1 ms / 2^j, halved until the largest "
        f"change of V_L and the states between two halvings is below {results['bound']:g} (or "
        f"{results.get('halvings', 8)} halvings); the last change is the reference's bound "
        "(first order: about its error). For flat-tvc (smooth) the reference is Richardson's "
        "2 y(h) − y(2h) of the two finest runs after one more halving, its bound the change of "
        "that extrapolation from the previous one. "
        "Distance: the default run (h = 1 ms, fixed, Gauss-Seidel) against the reference, largest "
        "difference over the run per signal (SI units).",
        "",
        "| scenario | reference h (s) | bound | " + " | ".join(SIGNALS) + " |",
        "|---|---|---|" + "---|" * len(SIGNALS),
    ]
    for sid, d in results["defaults"].items():
        lines.append(f"| {sid} | {d['reference_h']:.3g} | {_g(d['bound'])} | "
                     + " | ".join(_g(d["distance"][n]) for n in SIGNALS) + " |")
    for sid, sc in results["scenarios"].items():
        floor = 3 * sc["reference_bound"]
        lines += ["", f"## {sid}: error and measured order per algorithm and step", "",
                  "Error: largest |V_L − V_L,ref| (m/s) and largest state error; order: "
                  "log2 of the error ratio between h and h/2 (– where an error is within 3x the "
                  "reference's bound). Cost from the same run.", "",
                  "| algorithm | theory | h (s) | V_L error | state error | order | plant steps "
                  "| wall (s) | rejected | iterations/step |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        labels = dict.fromkeys(c["algorithm"] for c in sc["cases"] if c["h"] is not None)
        for label in labels:
            rows = [c for c in sc["cases"] if c["algorithm"] == label]
            for c, o in zip(rows, orders(sc["cases"], label, floor)):
                lines.append(
                    f"| {label} | {c['theory']} | {c['h']:g} | {_g(c['error']['V_L'])} | "
                    f"{_g(max(c['error'][n] for n in STATES))} | {_g(o)} | {c['plant_steps']} "
                    f"| {c['wall_s']:.2f} | {c['rejected']} | {_g(c['iterations_mean'], 3)} |")
        lines += ["", "| adaptive | tolerance | V_L error | state error | plant steps | wall (s) "
                  "| rejected | h used (s) |", "|---|---|---|---|---|---|---|---|"]
        for c in sc["cases"]:
            if c["h"] is None:
                lines.append(
                    f"| {c['algorithm']} | {c['tolerance']:g} | {_g(c['error']['V_L'])} | "
                    f"{_g(max(c['error'][n] for n in STATES))} | {c['plant_steps']} | "
                    f"{c['wall_s']:.2f} | {c['rejected']} | {_g(c['h_min_used'])} – "
                    f"{_g(c['h_max_used'])} |")
        if sc["engines"]:
            lines += ["", "Other engines, fixed step h = 1 ms, the scenario's controller FMU in "
                      "the SSP (DRTC.fmu or TVC.fmu):", "",
                      "| engine | coupling | V_L error | plant steps | wall (s) |",
                      "|---|---|---|---|---|"]
            for name, e in sc["engines"].items():
                if "error" in e:
                    lines.append(f"| {name} | {e['coupling']} | {_g(e['error']['V_L'])} | "
                                 f"{e['plant_steps']} | {e['wall_s']:.2f} |")
                else:
                    lines.append(f"| {name} | not run: {e['skipped']} | | | |")
        st = sc["stability"]
        lines += ["", f"Stability analysis at h = {st['h']:g} s, Kp = {st['Kp']:g} "
                  f"({st['point']}): one sample of delay predicts a largest "
                  f"|V_L(Jacobi) − V_L(GS)| of {_g(st['predicted_max_dV_L'])} m/s; the runs "
                  f"differ by {_g(st['runs_max_dV_L'])} m/s."]
    lines += ["", "## Cost against accuracy", "", "![cost-accuracy](cost_accuracy.png)", ""]
    (out / "README.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return out / "README.md"
