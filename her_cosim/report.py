"""The paper-reproduction report: ``her-cosim report [--out DIR] [TOML]``.

Runs every paper scenario with DRTC and TVC (plus two extra cases: the steep terrain from rest and
the flat slope with the motor reaction torque), in parallel processes, then writes ``index.html``
and ``README.md`` with PNG figures (:mod:`her_cosim.figures`), the claims table
(:mod:`her_cosim.claims`), the steep-terrain argument and the lever-arm comparison. With a TOML
scenario it writes the same figures and metrics for that scenario alone.

Everything in ``index.html``, ``README.md``, ``metrics.json`` and ``claims.json`` is a function of
the runs, which are deterministic: two builds give the same bytes. Wall-clock times go to
``timings.json`` only.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import html
import json
import math
import multiprocessing
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from controllers.params import RobotModel

from .claims import VERDICTS, ClaimRow, evaluate, run_quantities, steep_argument
from .power_claim import power_lines
from .scenarios import BUILTIN, CONTROLLERS, Scenario, get_scenario
from .tables import fmt_metric, html_table, md_table

__all__ = ["Case", "CaseResult", "Report", "paper_cases", "user_cases", "plant_params", "run_case",
           "build_report", "DEFAULT_OUT", "TABLE_KEYS"]

#: Default output folder of the paper report.
DEFAULT_OUT = Path("reports/paper")
#: Metrics shown per scenario (wall time and step count excluded: the tables must not change between
#: builds).
TABLE_KEYS = ("t95", "t99", "V_end", "V_rms_err", "P_ss", "P_peak", "P_mean", "E", "ratio_max",
              "ratio2_max_1s",
              "frac_ratio_above_mu", "N1_min", "N2_min", "N1_ss", "N2_ss", "slip_fraction",
              "t_first_contact_loss",
              "flipped", "end_reason", "x_end", "x_max", "t_end")
_UNITS = {"t95": "s", "t99": "s", "V_end": "m/s", "V_rms_err": "m/s", "P_ss": "W", "P_peak": "W",
          "P_mean": "W",
          "E": "J", "N1_min": "N", "N2_min": "N", "N1_ss": "N", "N2_ss": "N",
          "t_first_contact_loss": "s",
          "x_end": "m", "x_max": "m", "t_end": "s"}
_KEY_TEXT = {"t95": "95 % of Vd at", "t99": "99 % of Vd at", "V_end": "final speed",
             "V_rms_err": "rms speed error after 2 s",
             "P_ss": "power, last 2 s", "P_peak": "peak power", "P_mean": "mean power",
             "E": "energy",
             "ratio_max": "max desired |F|/N", "ratio2_max_1s": "max desired |F2|/N2, first 1 s",
             "frac_ratio_above_mu": "share of time desired |F|/N > µ", "N1_min": "min N1",
             "N2_min": "min N2",
             "N1_ss": "N1, last 2 s", "N2_ss": "N2, last 2 s",
             "slip_fraction": "share of time slipping",
             "t_first_contact_loss": "first contact loss", "flipped": "flipped",
             "end_reason": "end reason",
             "x_end": "final x", "x_max": "max x", "t_end": "final time"}
#: The paper's figures that each of our figures mirrors, by scenario and figure kind.
PAPER_FIGS = {
    "flat": {"robot": "10a", "speed_power": "11", "ratios": "12", "traction": "13", "normal": "14"},
    "sine": {"robot": "10b", "speed_power": "15", "ratios": "16", "traction": "17", "normal": "18"},
    "steep": {"robot": "10c", "speed_power": "19", "normal": "19, 20"},
    "rough": {"robot": "10d", "speed_power": "21", "ratios": "22", "traction": "23"},
}
_PARAM_NAMES = ("m", "I", "r", "L1", "L2", "h1", "h2", "K", "c", "Fsat1", "Fsat2", "mu", "g")


@dataclass(frozen=True)
class Case:
    """One unit of work: a scenario run with some controllers, with or without figures."""

    key: str
    scenario: Scenario
    controllers: tuple[str, ...] = CONTROLLERS
    figures: bool = True
    #: Also return TVC's |F2|/N2 over the first 2 s (the lever-arm figure).
    series: bool = False


@dataclass
class CaseResult:
    """What a worker sends back: quantities per controller, figure file names, wall times."""

    key: str
    quantities: dict[str, dict[str, Any]]
    figures: list[str] = field(default_factory=list)
    series: dict[str, tuple[list[float], list[float]]] = field(default_factory=dict)
    wall_s: dict[str, float] = field(default_factory=dict)


@dataclass
class Report:
    """A built report: where it is, its tables, and how long it took."""

    out: Path
    index: Path
    readme: Path
    figures: list[Path]
    results: dict[str, dict[str, dict[str, Any]]]
    claims: list[ClaimRow]
    wall_s: float
    #: The claims on the compared plant variant (the paper report's second column), by variant.
    compared: dict[str, list[ClaimRow]] = field(default_factory=dict)


def plant_params(scenario: Scenario | None = None) -> dict[str, float]:
    """The plant's physical parameters, with the scenario's ``plant`` overrides.

    Parameters
    ----------
    scenario : Scenario, optional
        Its ``plant`` table overrides the defaults.

    Returns
    -------
    dict[str, float]
        The :class:`controllers.params.RobotModel` fields (the FMU's defaults agree with them), SI.
    """
    base = dataclasses.asdict(RobotModel())
    p = {k: float(base[k]) for k in _PARAM_NAMES}
    if scenario is not None:
        for k, v in scenario.plant.items():
            if k in p and isinstance(v, (int, float)) and not isinstance(v, bool):
                p[k] = float(v)
    return p


def paper_cases() -> list[Case]:
    """The paper report's cases.

    Returns
    -------
    list of Case
        The built-in scenarios, the steep terrain from rest in its valley and the flat slope with
        lever h + r (``motor_reaction_torque``).
    """
    cases = [Case(sid, sc, series=(sid == "flat")) for sid, sc in BUILTIN.items()]
    steep = BUILTIN["steep"]
    valley = -math.pi / 2 / (2 * math.pi / steep.terrain.wavelength)
    cases.append(Case("steep_rest", steep.with_overrides(
        id="steep_rest",
        description=f"y = 2 sin(0.4 x) from rest in the valley (x0 = {valley:.3f} m) at 1 m/s",
        x0=valley, Vd=1.0, t_end=10.0)))
    cases.append(Case("flat_hr", BUILTIN["flat"].with_overrides(
        id="flat_hr", description="the flat slope with the motor reaction torque (lever h + r)",
        plant={"motor_reaction_torque": True}), figures=False, series=True))
    return cases


def variant_cases(cases: list[Case], variant: str) -> list[Case]:
    """The paper cases again on another plant variant (the claims table's second column), and the
    sine terrain on inertial wheels with ideal motors and with DC drives (the 2,200 W section).

    Parameters
    ----------
    cases : list of Case
        :func:`paper_cases`.
    variant : str
        A name of :data:`her_cosim.scenarios.PLANT_VARIANTS`.

    Returns
    -------
    list of Case
        Keys ``"<variant>/<case>"`` without figures, then ``"power/inertial"`` (with figures,
        id ``sine_inertial``) and ``"power/extended"``.
    """
    sine = BUILTIN["sine"]
    return [Case(f"{variant}/{c.key}", c.scenario.with_overrides(plant_variant=variant),
                 figures=False) for c in cases] + [
        Case("power/inertial", sine.with_overrides(id="sine_inertial", plant_variant="inertial")),
        Case("power/extended", sine.with_overrides(plant_variant="extended"), figures=False)]


def _variant_text(variant: str) -> str:
    from .scenarios import PLANT_VARIANTS

    opts = PLANT_VARIANTS[variant]
    return ", ".join(f"{k} = {v}" for k, v in opts.items()) or "the paper's model"


def _drive_params(fmu: Path) -> dict[str, float]:
    """The FMU's DC drive parameters (start values of ``motor.*``)."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    return {v.name: float(v.start) for v in md.modelVariables
            if v.name.startswith("motor.") and v.type == "Real"}


def user_cases(scenario: Scenario) -> list[Case]:
    """The cases of a user scenario's report.

    Parameters
    ----------
    scenario : Scenario
        The scenario (run with both controllers, with figures).

    Returns
    -------
    list of Case
        One case.
    """
    return [Case(scenario.id, scenario)]


def run_case(case: Case, out: Path, fmu: Path | None = None) -> CaseResult:
    """Run one case (both controllers in turn), compute its quantities and draw its figures.

    Runs in a worker process; everything returned is small and picklable.

    Parameters
    ----------
    case : Case
        The case.
    out : Path
        The report folder (figures are written there).
    fmu : Path, optional
        The FMU file (default :func:`her_cosim.fmu.fmu_path`).

    Returns
    -------
    CaseResult
        Metrics and quantities per controller, the figure files and the wall time.
    """
    from .metrics import desired_ratio, metrics
    from .power_claim import spin_quantities
    from .simulate import simulate

    sc = case.scenario
    params = plant_params(sc)
    runs, quantities, wall, series = {}, {}, {}, {}
    for ctrl in case.controllers:
        res = simulate(sc, ctrl, fmu=fmu)
        m = metrics(res, sc.Vd)
        wall[ctrl] = m.pop("wall_s")
        m.pop("steps")
        m.update(run_quantities(res.data, sc.Vd, params))
        m.update(spin_quantities(res.data))
        quantities[ctrl] = m
        runs[ctrl] = res.data
        if case.series:
            t = res["time"]
            keep = t <= 2.0
            r2 = desired_ratio(res, 2)[keep]
            series[ctrl] = ([float(v) for v in t[keep][::5]], [float(v) for v in r2[::5]])
    figs: list[str] = []
    if case.figures:
        from .figures import scenario_figures

        figs = scenario_figures(runs, sc.terrain, sc.Vd, params, out, sc.id,
                                f"{sc.id} ({sc.description})")
    return CaseResult(case.key, quantities, figs, series, wall)


def _run_all(cases: list[Case], out: Path, fmu: Path, jobs: int,
             progress: bool) -> dict[str, CaseResult]:
    from tqdm import tqdm

    done: dict[str, CaseResult] = {}
    bar = tqdm(total=len(cases), desc="her-cosim report", unit="case", disable=not progress)
    try:
        if jobs <= 1:
            for c in cases:
                done[c.key] = run_case(c, out, fmu)
                bar.set_postfix_str(c.key)
                bar.update()
        else:
            # no fork of a process that holds FMU handles or threads
            ctx = multiprocessing.get_context("spawn")
            with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
                futs = {pool.submit(run_case, c, out, fmu): c.key for c in cases}
                for fut in cf.as_completed(futs):
                    res = fut.result()
                    done[res.key] = res
                    bar.set_postfix_str(res.key)
                    bar.update()
    finally:
        bar.close()
    return {c.key: done[c.key] for c in cases}  # case order, whatever the completion order


# --------------------------------------------------------------------------------------------------
# Formatting


def _is_fraction(key: str) -> bool:
    return key.startswith("frac") or key == "slip_fraction"


def _metric_rows(q: Mapping[str, Mapping[str, Any]]) -> list[list[str]]:
    rows = []
    for k in TABLE_KEYS:
        unit = _UNITS.get(k, "")
        rows.append([f"{_KEY_TEXT.get(k, k)}" + (f" [{unit}]" if unit else ""), k,
                     *(fmt_metric(q[c].get(k), _is_fraction(k)) for c in q)])
    return rows


def _steep_lines(a: Mapping[str, float],
                 R: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> list[str]:
    rest = R.get("steep_rest", {})
    lines = [
        f"Steepest slope of y = 2 sin(0.4 x): dy/dx = {a['slope_max']:.2f}, θ_max = "
        f"{a['theta_max_deg']:.1f}°.",
        f"Front lift-off by traction needs µ·lever > L: µ > L/h = {a['mu_lift_h']:.2f} (lever h, "
        "the default) or "
        f"µ > L/(h + r) = {a['mu_lift_hr']:.2f} (lever h + r); the plant has µ = {a['mu']:g}.",
        f"Climbing force m g sin θ_max = {a['climb_force']:.0f} N > 2 Fsat = {a['sat_force']:.0f} "
        "N: the motors can "
        f"hold the robot only up to {a['theta_sat_deg']:.1f}°, friction only up to atan µ = "
        f"{a['theta_friction_deg']:.1f}°.",
        f"At rest the robot tips over only beyond atan(L1/(h1 + r)) = {a['theta_tip_deg']:.1f}° > "
        f"{a['theta_max_deg']:.1f}°: "
        f"no quasi-static flip either.",
    ]
    for c, q in rest.items():
        lines.append(f"Check, from rest in the valley at 1 m/s, {c.upper()}: max x = "
                     f"{q['x_max']:.2f} m (the steepest point "
                     f"is x = 0), final x = {q['x_end']:.2f} m, final speed {q['V_end']:.2f} m/s, "
                     "contact loss "
                     f"{fmt_metric(q['t_first_contact_loss'])}, flipped "
                     f"{fmt_metric(q['flipped'])}, slipping "
                     f"{fmt_metric(q['slip_fraction'], True)} of the time.")
    return lines


def _lever_rows(R: Mapping[str, Mapping[str, Mapping[str, Any]]],
                params: Mapping[str, float]) -> list[list[str]]:
    h, r = params["h1"], params["r"]
    return [
        ["lever h (default, the paper's)", f"{h:.3f}", f"{R['flat']['tvc']['ratio2_max_1s']:.3f}",
         f"{R['flat']['drtc']['ratio_max']:.3f}", "0.64"],
        ["lever h + r (motor_reaction_torque = true)", f"{h + r:.3f}",
         f"{R['flat_hr']['tvc']['ratio2_max_1s']:.3f}",
         f"{R['flat_hr']['drtc']['ratio_max']:.3f}", "—"],
    ]


_CSS = ("body{font-family:system-ui,sans-serif;max-width:1180px;margin:1em auto;padding:0 1em;"
        "color:#222}\n"
        "table{border-collapse:collapse;margin:.6em 0;font-size:.9em}"
        "th,td{border:1px solid #bbb;padding:.25em .5em;\n"
        "vertical-align:top}th{background:#eee}"
        "td.num{text-align:right;font-variant-numeric:tabular-nums}\n"
        ".reproduced{background:#d8f0d8}.partly{background:#f7ecc4}"
        ".not{background:#f4d0d0}\n"
        "img{max-width:100%;border:1px solid #ddd;margin:.3em 0}figure{margin:.8em 0}"
        "figcaption{font-size:.9em;color:#444}\n"
        "code{background:#f3f3f3;padding:0 .2em}")


class _Doc:
    """Writes the same content as HTML and as Markdown."""

    def __init__(self, title: str) -> None:
        self.h = ["<!DOCTYPE html>\n<html lang=\"en\"><head><meta "
                  f"charset=\"utf-8\"><title>{html.escape(title)}</title>"
                  f"<style>{_CSS}</style></head><body>", f"<h1>{html.escape(title)}</h1>"]
        self.m = [f"# {title}", ""]

    def heading(self, text: str, level: int = 2, anchor: str = "") -> None:
        a = f' id="{anchor}"' if anchor else ""
        self.h.append(f"<h{level}{a}>{html.escape(text)}</h{level}>")
        self.m += ["#" * level + " " + text, ""]

    def para(self, text: str) -> None:
        self.h.append(f"<p>{html.escape(text)}</p>")
        self.m += [text, ""]

    def bullets(self, items: list[str]) -> None:
        self.h.append("<ul>" + "".join(f"<li>{html.escape(i)}</li>" for i in items) + "</ul>")
        self.m += [f"- {i}" for i in items] + [""]

    def code(self, text: str) -> None:
        self.h.append(f"<pre><code>{html.escape(text)}</code></pre>")
        self.m += ["```sh", text, "```", ""]

    def table(self, head: list[str], rows: list[list[str]],
              classes: list[str | None] | None = None) -> None:
        self.h.append(html_table(head, rows, classes))
        self.m += [md_table(head, rows), ""]

    def figure(self, src: str, caption: str) -> None:
        self.h.append(f'<figure><img src="{html.escape(src)}" alt="{html.escape(caption)}">'
                      f"<figcaption>{html.escape(caption)}</figcaption></figure>")
        self.m += [f"![{caption}]({src})", "", f"*{caption}*", ""]

    def html(self) -> str:
        return "\n".join(self.h + ["</body></html>", ""])

    def markdown(self) -> str:
        return "\n".join(self.m).rstrip() + "\n"


def _scenario_section(doc: _Doc, case: Case, res: CaseResult) -> None:
    from .figures import FIGURE_KINDS

    sc = case.scenario
    doc.heading(f"{sc.id}: {sc.description}", 2, anchor=sc.id)
    t = sc.terrain
    terrain = {"slope": f"y = {t.slope:g} x",
               "sine": f"y = {t.slope:g} x + {t.amplitude:g} sin(2π x / {t.wavelength:g}"
               f" + {t.phase:g})", "table": f"table {Path(t.file).name}"}.get(t.kind, t.kind)
    over = ", ".join(f"{k} = {v}" for k,
                     v in {**sc.plant,
                           **{f"control.{k}": v for k, v in sc.control.items()}}.items())
    doc.para(f"Terrain {terrain}; start at rest at x0 = {sc.x0:g} m; Vd = {sc.Vd:g} m/s; t_end = "
             f"{sc.t_end:g} s; "
             f"master step h = {sc.h:g} s" + (f"; overrides: {over}" if over else "") + ".")
    doc.table(["quantity", "key", *(c.upper() for c in res.quantities)],
              _metric_rows(res.quantities))
    paper = PAPER_FIGS.get(sc.id, {})
    for name in res.figures:
        kind = name[len(sc.id) + 1:-len(".png")]
        what = FIGURE_KINDS.get(kind, (kind, ""))[0]
        cf_ = f" (cf. the paper's Fig. {paper[kind]})" if kind in paper else ""
        doc.figure(name, f"{sc.id}: {what}, DRTC beside TVC{cf_}.")


def _write(path: Path, text: str) -> Path:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
    return path


def build_report(out: str | Path | None = None, scenario: str | Path | Scenario | None = None,
                 jobs: int = 2,
                 progress: bool = True, fmu: Path | None = None,
                 plant: str | None = None) -> Report:
    """Run the cases and write ``index.html``, ``README.md``, ``metrics.json``, ``claims.json`` and
    the PNGs.

    Parameters
    ----------
    out : str or Path, optional
        Output folder; default ``reports/paper`` for the paper report, ``reports/<id>`` for a user
        scenario.
    scenario : str, Path or Scenario, optional
        A user scenario (TOML file, built-in id or :class:`Scenario`); default: the paper report.
    jobs : int
        Worker processes (1: run in this process).
    progress : bool
        Show a tqdm progress bar on stderr.
    fmu : Path, optional
        The plant FMU (default: :func:`her_cosim.fmu.fmu_path`, resolved once here, not in the
        workers).
    plant : str, optional
        A plant variant (:data:`her_cosim.scenarios.PLANT_VARIANTS`). A user scenario runs on it
        (default: the scenario's); the paper report sets its claims beside those of the paper's
        robot on it (default ``"extended"``).

    Returns
    -------
    Report
    """
    from .fmu import fmu_path

    t0 = time.perf_counter()
    user = scenario is not None
    sc = (scenario if isinstance(scenario, Scenario) else get_scenario(scenario)) if user else None
    out = Path(out) if out is not None else (Path("reports") / sc.id if sc is not None
                                             else DEFAULT_OUT)
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob("*.png"):
        old.unlink()
    fmu = Path(fmu) if fmu is not None else fmu_path()
    if sc is not None and plant is not None:
        sc = sc.with_overrides(plant_variant=plant)
    compare = plant or "extended"
    cases = user_cases(sc) if sc is not None else paper_cases()
    extra = [] if sc is not None else variant_cases(cases, compare)
    done = _run_all(cases + extra, out, fmu, jobs, progress)
    results = {c.key: done[c.key].quantities for c in cases}
    params = plant_params(sc)

    title = (f"her-cosim report: {sc.id}" if sc is not None
             else "her-cosim: reproducing the paper's simulation results")
    doc = _Doc(title)
    claims: list[ClaimRow] = []
    compared: dict[str, list[ClaimRow]] = {}
    figures: list[str] = []
    cmd = "her-cosim report" + ("" if sc is None
                                else f" {scenario if isinstance(scenario, (str, Path)) else sc.id}")
    doc.para(f"Generated by `{cmd}` from co-simulations of the plant FMU (fixed-step master, h = 1 "
             "ms, "
             "controller at 1 kHz) with DRTC and TVC. Every number below is computed from those "
             "runs.")
    doc.table(["parameter", *_PARAM_NAMES], [["value", *(f"{params[k]:g}" for k in _PARAM_NAMES)]])
    if sc is None:
        claims = evaluate(results, params)
        other = evaluate({c.key: done[f"{compare}/{c.key}"].quantities for c in cases}, params)
        compared[compare] = other
        counts = {v: sum(r.verdict == v for r in claims) for v in VERDICTS}
        counts2 = {v: sum(r.verdict == v for r in other) for v in VERDICTS}
        doc.heading("Claims of the paper", 2, anchor="claims")
        doc.para(f"{len(claims)} claims. The paper's robot (massless wheels, ideal torque "
                 f"motors): {counts['reproduced']} reproduced, {counts['partly']} partly, "
                 f"{counts['not']} not. The {compare} robot ({_variant_text(compare)}, "
                 f"docs/model.md): {counts2['reproduced']} reproduced, {counts2['partly']} "
                 f"partly, {counts2['not']} not. The paper's column is the paper's; ours and the "
                 "verdicts are computed.")
        doc.table(["#", "scenario", "paper fig.", "claim (paper)", "paper", "ours: paper's robot",
                   "verdict", f"ours: {compare}", "verdict", "reason (paper's robot)",
                   f"reason ({compare})"],
                  [[str(i + 1), r.scenario, r.figure, r.claim, r.paper, r.ours, r.verdict, o.ours,
                    o.verdict, r.reason, o.reason]
                   for i, (r, o) in enumerate(zip(claims, other))], [r.verdict for r in claims])
        doc.heading("TVC's 2,200 W on the sine terrain", 2, anchor="power")
        tvc = {v: done[k].quantities["tvc"] for v, k in
               (("paper", "sine"), ("inertial", "power/inertial"), ("extended", "power/extended"))}
        doc.bullets(power_lines(tvc, params, _drive_params(fmu)))
        from .figures import FIGURE_KINDS

        for name in done["power/inertial"].figures:
            kind = name.removeprefix("sine_inertial_").removesuffix(".png")
            doc.figure(name, "the sine terrain with inertial wheels on ideal torque motors: "
                             f"{FIGURE_KINDS[kind][0]}, DRTC and TVC.")
        doc.heading("The steep terrain: why nothing flips", 2, anchor="steep-argument")
        doc.bullets(_steep_lines(steep_argument(params), results))
        for kind in ("robot", "speed_power", "normal"):
            name = f"steep_rest_{kind}.png"
            if name in done["steep_rest"].figures:
                doc.figure(name,
                           "steep terrain from rest in the valley at 1 m/s: "
                           f"{FIGURE_KINDS[kind][0]}, DRTC and TVC.")
        doc.heading("Lever arm of the traction force", 2, anchor="lever")
        doc.para("The paper's TVC peak |F2|/N2 = 0.64 on the slope lies between the two ways of "
                 "passing the traction "
                 "to the chassis: at the wheel centre with no motor reaction torque (lever h, our "
                 "default), or with "
                 "the reaction torque r F_i of the exact massless-wheel free body (lever h + r, "
                 "the FMU parameter "
                 "motor_reaction_torque = true).")
        doc.table(["variant", "lever [m]", "TVC max |F2|/N2, first 1 s", "DRTC max |F|/N", "paper"],
                  _lever_rows(results, params))
        from .figures import lever_figure

        series = {"lever h": done["flat"].series["tvc"],
                  "lever h + r": done["flat_hr"].series["tvc"]}
        lever_figure({k: tuple(map(_np_array, v)) for k, v in series.items()}, params["mu"], out
                     / "lever_arm.png",
                     "flat slope, TVC: desired |F2|/N2 by lever-arm variant")
        figures.append("lever_arm.png")
        doc.figure("lever_arm.png",
                   "TVC's desired |F2|/N2 on the flat slope, lever h vs h + r (cf. the paper's "
                   "Fig. 12).")
    for case in cases + extra:
        res = done[case.key]
        figures += res.figures
        if case.key.startswith(f"{compare}/") or case.key.startswith("power/"):
            continue
        if case.figures and case.key != "steep_rest":
            _scenario_section(doc, case, res)

    index = _write(out / "index.html", doc.html())
    readme = _write(out / "README.md", doc.markdown())
    _write(out / "metrics.json", json.dumps(results, indent=1, sort_keys=True) + "\n")
    _write(out / "claims.json",
           json.dumps([r.as_dict() for r in claims], indent=1, ensure_ascii=False) + "\n")
    for variant, rows in compared.items():
        _write(out / f"claims_{variant}.json",
               json.dumps([r.as_dict() for r in rows], indent=1, ensure_ascii=False) + "\n")
    wall = time.perf_counter() - t0
    _write(out / "timings.json",
           json.dumps({"total_s": wall, "runs_s": {k: r.wall_s for k, r in done.items()}},
                                            indent=1, sort_keys=True) + "\n")
    return Report(out, index, readme, [out / f for f in figures], results, claims, wall, compared)


def _np_array(v: list[float]):
    import numpy as np

    return np.asarray(v, dtype=float)
