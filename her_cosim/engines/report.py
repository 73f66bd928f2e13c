"""The cross-master report (``make masters``): flat and rough with DRTC and TVC, exported as SSP and
run in every engine; agreement per signal, the cost of a step, and the stability analysis's
prediction for the one sample of delay that separates Jacobi from Gauss-Seidel.

``her-cosim masters-report --out reports/masters`` writes ``README.md``, ``results.json``
and the PNG figures; every number in them comes from the runs of that invocation.
"""

from __future__ import annotations

import json
import math
import platform
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..master import RunResult
from . import ENGINES, run_system

__all__ = ["CASES", "RUNS", "Case", "run_case", "step_from_rest", "write_report"]

#: (scenario, controller) pairs of the report.
CASES = (("flat", "drtc"), ("flat", "tvc"), ("rough", "drtc"), ("rough", "tvc"))
#: (engine, coupling) runs of each case; the first is the reference of the cost ratios.
RUNS = (
    ("her", "gauss-seidel"),
    ("her", "jacobi"),
    ("libcosim", "jacobi"),
    ("fmpy", "jacobi"),
    ("ecos", "jacobi"),
    ("container", "jacobi"),
    ("container", "gauss-seidel"),
)
#: Cost per step: rounds of every run, interleaved, of this many seconds; the fastest round of each
# run counts.
COST_ROUNDS, COST_T_END = 3, 1.0
#: Signals compared in the tables (states, the command, and outputs that depend on the torques).
SIGNALS = (
    "x",
    "V_L",
    "alpha",
    "omega",
    "wheel1.xi",
    "wheel2.xi",
    "T1",
    "T2",
    "energy",
    "wheel1.N",
    "wheel2.N",
    "power",
)
#: Plant outputs that depend on the torques at the same instant (direct feedthrough). Our master
# records them after setting the torques, y(x_k, u_k); so does Ecos, except in the final row, where
# it has already set the next command; fmpy's SSP master, libcosim and the container read them
# after doStep, before the next torques: y(x_k, u_k-1).
FEEDTHROUGH = (
    "a_L",
    "wheel1.N",
    "wheel1.F",
    "wheel1.F_cmd",
    "wheel2.N",
    "wheel2.F",
    "wheel2.F_cmd",
    "power",
    "power_cmd",
    "wheel1.slip",
    "wheel2.slip",
    # the extended plant's (docs/model.md): the shaft torque follows the command at once for the
    # ideal motor and massless wheels, and so do the powers made of it
    "wheel1.T",
    "wheel2.T",
    "wheel1.P_mech",
    "wheel2.P_mech",
    "motor1.P_el",
    "motor2.P_el",
    "power_shaft",
    "power_el",
)


def label(engine: str, coupling: str) -> str:
    """The report's label of one run, e.g. ``"libcosim (GS)"``.

    Parameters
    ----------
    engine : str
        The engine's name.
    coupling : {"gauss-seidel", "jacobi"}
        The coupling.

    Returns
    -------
    str
    """
    return f"{engine} ({'GS' if coupling == 'gauss-seidel' else 'Jacobi'})"


@dataclass
class Case:
    """One scenario x controller: its runs by (engine, coupling) and the stability prediction."""

    scenario: str
    law: str
    runs: dict[tuple[str, str], RunResult]
    stability: dict[str, Any]
    step_s: dict[tuple[str, str], float]

    @property
    def name(self) -> str:
        """The case's name, ``SCENARIO_LAW``."""
        return f"{self.scenario}_{self.law}"


def rel_diff(a: np.ndarray, b: np.ndarray) -> float:
    """Largest relative difference of two signals.

    Parameters
    ----------
    a, b : numpy.ndarray
        The same signal from two runs (``a`` the reference), same length.

    Returns
    -------
    float
        max |a - b| over the rows where both are finite, over max |a| (the absolute difference when
        ``a`` is all zero; nan when no row is finite in both).
    """
    ok = np.isfinite(a) & np.isfinite(b)
    if not ok.any():
        return math.nan
    scale = float(np.max(np.abs(a[ok])))
    d = float(np.max(np.abs(a[ok] - b[ok])))
    return d / scale if scale > 0 else d


def abs_diff(a: np.ndarray, b: np.ndarray) -> float:
    """Largest absolute difference of two signals.

    Parameters
    ----------
    a, b : numpy.ndarray
        The same signal from two runs, same length.

    Returns
    -------
    float
        max |a - b| over the rows where both are finite, in the signal's unit (nan when none is).
    """
    ok = np.isfinite(a) & np.isfinite(b)
    return float(np.max(np.abs(a[ok] - b[ok]))) if ok.any() else math.nan


def run_case(scenario_id: str, law: str, folder: Path, t_end: float | None = None) -> Case:
    """Export ``scenario_id`` with ``law`` as SSP and run it in every engine of :data:`RUNS`.

    Parameters
    ----------
    scenario_id : str
        A built-in scenario.
    law : {"drtc", "tvc"}
        The controller.
    folder : Path
        Where the SSP is written.
    t_end : float, optional
        Stop time (s); default the scenario's.

    Returns
    -------
    Case
        The full-length runs, the cost per step of each (fastest of :data:`COST_ROUNDS` interleaved
        rounds) and the stability prediction.
    """
    from ..scenarios import get_scenario
    from ..ssp import export_ssp

    scenario = get_scenario(scenario_id)
    if t_end is not None:
        scenario = scenario.with_overrides(t_end=t_end)
    ssp = export_ssp(scenario, folder / f"{scenario_id}_{law}.ssp", controller=law)
    runs = {(e, c): run_system(ssp, e, coupling=c) for e, c in RUNS}
    step_s = {run: math.inf for run in RUNS}
    for _ in range(
        COST_ROUNDS
    ):  # interleaved, so that a burst of load on the shared cores hits every engine
        for e, c in RUNS:
            r = run_system(ssp, e, coupling=c, t_end=min(COST_T_END, scenario.t_end))
            step_s[(e, c)] = min(step_s[(e, c)], r.wall_s / max(r.steps, 1))
    return Case(scenario_id, law, runs, stability_prediction(scenario, law, runs), step_s)


def stability_prediction(
    scenario: Any, law: str, runs: dict[tuple[str, str], RunResult]
) -> dict[str, Any]:
    """The stability analysis at the scenario's h and Kp with 0 and 1 sample of delay.

    The linear step response of the first operating point's loop (a Vd step from rest, as the runs
    start) with and without the extra sample gives a predicted largest |V_L(Jacobi) - V_L(GS)|.

    Parameters
    ----------
    scenario : Scenario
        The scenario run.
    law : {"drtc", "tvc"}
        The controller.
    runs : dict
        The case's runs by (engine, coupling); our master's two are compared.

    Returns
    -------
    dict
        Margins (deg, s), spectral radius, largest stable Kp per delay; the predicted and the run
        largest ΔV_L (m/s); until when a wheel slipped (s) and the operating point.
    """
    from ..stability import analyse

    h = scenario.h
    kp = float(scenario.control.get("Kp", 2.45))
    an = analyse(scenario, [law], hs=[h], kps=[kp], delays=(0, 1))
    out: dict[str, Any] = {"h": h, "Kp": kp, "points": len(an.models[law]), "delay": {}}
    for d in (0, 1):
        rows = [r for r in an.rows if r["delay"] == d]
        finite = [r for r in rows if math.isfinite(r["V_L.pm"])]
        out["delay"][d] = {
            "stable": all(r["stable"] for r in rows),
            "pm_V_L_deg": min(r["V_L.pm"] for r in finite) if finite else math.inf,
            "dm_V_L_s": min(r["V_L.dm"] for r in finite) if finite else math.inf,
            "max_abs_z": max(r["spectral_radius"] for r in rows),
            "speed_pole": rows[0]["speed_pole"],
            "max_stable_kp": an.max_kp[law][h][d],
        }
    model = an.models[law][0]
    gs, jac = runs[("her", "gauss-seidel")], runs[("her", "jacobi")]
    n = min(len(gs.data), len(jac.data))
    resp = [step_from_rest(model.loop(kp, h, d), n, scenario.Vd) for d in (0, 1)]
    out["predicted_dV_L"] = (resp[1] - resp[0]).tolist()
    out["predicted_max_dV_L"] = float(np.max(np.abs(resp[1] - resp[0])))
    # At a frozen point where the command sits at a bound of DRTC's rectangle, it does not depend on
    # Vd.
    out["responds_to_Vd"] = bool(np.any(model.loop(kp, h, 0).B != 0.0))
    out["runs_max_dV_L"] = abs_diff(gs["V_L"][:n], jac["V_L"][:n])
    slip = (gs["wheel1.slip"] > 0.5) | (gs["wheel2.slip"] > 0.5)
    out["runs_slip_until_s"] = float(gs["time"][np.flatnonzero(slip)[-1]]) if slip.any() else None
    out["point"] = model.point.label
    return out


def step_from_rest(loop: Any, n: int, dv: float) -> np.ndarray:
    """V_L of a sampled loop answering a Vd step ``dv`` from sample 0.

    The delay line is filled with the first command, as :func:`her_cosim.master.run` fills it (the
    robot was at rest, issuing that command, before t = 0).

    Parameters
    ----------
    loop : SampledLoop
        The stability analysis's sampled loop (matrices A, B, C, D; ``delay`` samples).
    n : int
        Samples.
    dv : float
        The Vd step (m/s).

    Returns
    -------
    numpy.ndarray
        V_L deviation (m/s) at samples 0..n-1.
    """
    X = np.zeros(loop.A.shape[0])
    nz = np.flatnonzero(
        np.any(loop.B != 0.0, axis=1)
    )  # with a delay, the commands enter its first stage
    if loop.delay and nz.size:  # (no row: the command does not depend on Vd at this point)
        first = np.array([loop.D["T1"], loop.D["T2"]]) * dv
        for i in range(loop.delay):  # stage i sits 2 i rows after the first
            X[nz[0] + 2 * i : nz[0] + 2 * i + 2] = first
    out = np.empty(n)
    for k in range(n):
        out[k] = float(loop.C["V_L"] @ X)
        X = loop.A @ X + loop.B.ravel() * dv
    return out


def agreement(case: Case) -> dict[str, dict[str, float]]:
    """How closely the engines agree, per recorded signal.

    Parameters
    ----------
    case : Case
        The case's runs.

    Returns
    -------
    dict
        Signal -> ``{"jacobi", "gauss-seidel", "gs_vs_jacobi"}``: the largest relative difference
        within the Jacobi engines, within the Gauss-Seidel engines (each against our master), and
        between our master's two couplings.
    """
    jac = [r for (e, c), r in case.runs.items() if c == "jacobi"]
    gs = [r for (e, c), r in case.runs.items() if c == "gauss-seidel"]
    ref_j, ref_g = case.runs[("her", "jacobi")], case.runs[("her", "gauss-seidel")]
    out = {}
    for s in ref_g.names[1:]:
        out[s] = {
            "jacobi": max(rel_diff(ref_j[s], r[s]) for r in jac),
            "gauss-seidel": max(rel_diff(ref_g[s], r[s]) for r in gs),
            "gs_vs_jacobi": rel_diff(ref_g[s], ref_j[s]),
        }
    return out


def costs(case: Case) -> dict[str, float]:
    """Wall time per step of each run over our master's (Gauss-Seidel), fastest of the rounds.

    Parameters
    ----------
    case : Case
        The case's runs and costs.

    Returns
    -------
    dict
        :func:`label` -> ratio (1 for our master).
    """
    per = case.step_s[RUNS[0]]
    return {label(e, c): v / per for (e, c), v in case.step_s.items()}


# --------------------------------------------------------------------------------------------------
# Figures and README


def _figure(case: Case, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    styles = {
        "her": ("k", "-", 2.6),
        "libcosim": ("tab:blue", "--", 1.6),
        "fmpy": ("tab:orange", ":", 1.6),
        "ecos": ("tab:green", "-.", 1.4),
        "container": ("tab:red", (0, (1, 3)), 1.4),
    }
    fig, axes = plt.subplots(4, 1, figsize=(9, 10.5), sharex=True)
    refs = {c: case.runs[("her", c)] for c in ("gauss-seidel", "jacobi")}
    exact = []
    for (e, c), r in case.runs.items():
        color, ls, lw = styles[e]
        if c == "gauss-seidel":
            lw = lw + 0.8
        kw = {
            "color": color,
            "ls": ls,
            "lw": lw,
            "alpha": 0.85 if c == "jacobi" else 0.45,
            "label": label(e, c),
        }
        for ax, s in zip(axes[:3], ("V_L", "T1", "T2")):
            ax.plot(r["time"], r[s], **kw)
        if e != "her":
            d = np.abs(r["V_L"] - refs[c]["V_L"])
            if np.nanmax(d) > 0:
                axes[3].semilogy(r["time"], np.where(d > 0, d, np.nan), **kw)
            else:
                exact.append(label(e, c))
    d = np.abs(refs["jacobi"]["V_L"] - refs["gauss-seidel"]["V_L"])
    axes[3].semilogy(
        refs["jacobi"]["time"],
        np.where(d > 0, d, np.nan),
        color="k",
        lw=1.6,
        label="her (Jacobi) vs her (GS): one sample of delay",
    )
    axes[3].legend(
        fontsize=8,
        loc="center right",
        title="equal bit for bit to her of the same coupling: "
        + (", ".join(exact) if exact else "none"),
        title_fontsize=7,
    )
    for ax, s, unit in zip(axes, ("V_L", "T1", "T2"), ("m/s", "N·m", "N·m")):
        ax.set_ylabel(f"{s} [{unit}]")
        ax.grid(alpha=0.3)
    axes[3].set_ylabel("|ΔV_L| vs her, same coupling [m/s]")
    axes[3].grid(alpha=0.3, which="both")
    axes[3].set_xlabel("time [s]")
    axes[0].legend(ncol=3, fontsize=8, loc="lower right")
    axes[0].set_title(f"{case.scenario} / {case.law.upper()}: every engine overlaid")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _delay_figure(cases: list[Case], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(cases), 1, figsize=(9, 2.4 * len(cases)), sharex=False)
    for ax, case in zip(np.atleast_1d(axes), cases):
        gs, jac = case.runs[("her", "gauss-seidel")], case.runs[("her", "jacobi")]
        n = min(len(gs.data), len(jac.data))
        t = gs["time"][:n]
        ax.plot(t, jac["V_L"][:n] - gs["V_L"][:n], "k", lw=1.2, label="runs: Jacobi − GS (her)")
        ax.plot(
            t,
            case.stability["predicted_dV_L"][:n],
            "tab:red",
            ls="--",
            lw=1.2,
            label=f"linear loop at {case.stability['point']}: delay 1 − delay 0",
        )
        ax.set_ylabel("ΔV_L [m/s]")
        ax.set_title(f"{case.scenario} / {case.law.upper()}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _g(v: float, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return "0" if v == 0 else f"{v:.{digits}e}"


def write_report(
    out: str | Path, t_end: float | None = None, cases: tuple[tuple[str, str], ...] = CASES
) -> Path:
    """Run every case in every engine and write the report folder ``out``.

    Parameters
    ----------
    out : path
        The folder (README.md, results.json, one figure per case).
    t_end : float, optional
        Stop time of every run (s); default each scenario's.
    cases : tuple of (str, str)
        (scenario, law) pairs; default :data:`CASES`.

    Returns
    -------
    Path
        The README written.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    done: list[Case] = []
    with tempfile.TemporaryDirectory(prefix="her-masters-") as tmp:
        for s, law in cases:
            done.append(run_case(s, law, Path(tmp), t_end))
    results = {
        "date": started,
        "machine": platform.platform(),
        "python": platform.python_version(),
        "versions": {e.name: f"{e.package} {e.version()}" for e in ENGINES.values()},
        "cases": {},
    }
    md = [
        "# Cross-master report",
        "",
        "Generated by `make masters` (`her-cosim masters-report --out reports/masters`) "
        "on "
        f"{started}, {platform.machine()}, Python {platform.python_version()}. Each case is the "
        "built-in "
        "scenario exported as SSP (`her_cosim.ssp.export_ssp`, as `her-cosim export-ssp`) and run "
        "in every "
        "engine by `her_cosim.engines.run_system` (what `her-cosim cosim FILE.ssp --engine E "
        "--coupling C` "
        "runs); every number and figure here comes from those runs.",
        "",
        "| engine | package | couplings |",
        "|---|---|---|",
        *[
            f"| {e.name} | {e.package} {e.version()} | {', '.join(e.couplings)} |"
            for e in ENGINES.values()
        ],
        "",
        "Row k of every result is t_k = k h: the plant's outputs as the engine exposes them, the "
        "torques the "
        "plant holds over [t_k, t_k+1) and the controller outputs of the same evaluation. Every "
        "engine runs "
        "the SSP's two FMUs; `her` is our master on the SSP (`her-cosim run FILE.ssp`, bit for bit "
        "`her-cosim run` with the Python class). The Jacobi runs must agree with `her (Jacobi)`, "
        "the "
        "Gauss-Seidel runs with `her (GS)`.",
        "",
    ]
    for case in done:
        ag = agreement(case)
        cost = costs(case)
        fig = _figure(case, out / f"{case.name}.png")
        ref = case.runs[("her", "gauss-seidel")]
        results["cases"][case.name] = {
            "steps": ref.steps,
            "h": case.stability["h"],
            "agreement": ag,
            "cost_ratio": cost,
            "wall_s_per_step": {label(e, c): v for (e, c), v in case.step_s.items()},
            "end_reason": {label(e, c): r.end_reason for (e, c), r in case.runs.items()},
            "stability": {k: v for k, v in case.stability.items() if k != "predicted_dV_L"},
        }
        md += [
            f"## {case.scenario} / {case.law.upper()} ({ref.steps} steps of "
            f"{case.stability['h'] * 1e3:g} ms)",
            "",
            f"![{case.name}]({fig.name})",
            "",
            "Largest difference per signal, relative to the signal's largest magnitude, over every "
            "recorded "
            "point (`*`: an output that depends on the torques of the same instant, see below):",
            "",
            "| signal | within Jacobi engines | within Gauss-Seidel engines | GS vs Jacobi (her) |",
            "|---|---|---|---|",
        ]
        for s in SIGNALS:
            a = ag[s]
            star = " *" if s in FEEDTHROUGH else ""
            md.append(
                f"| {s}{star} | {_g(a['jacobi'])} | {_g(a['gauss-seidel'])} | "
                f"{_g(a['gs_vs_jacobi'])} |"
            )
        md += [
            "",
            "Cost per step as a ratio to our master (GS) in this run: "
            + ", ".join(f"{k} {v:.2f}" for k, v in cost.items())
            + ".",
            "",
        ]
    md += _stability_section(done, out)
    md += _cost_section(done)
    md += _notes()
    (out / "README.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    (out / "results.json").write_text(
        json.dumps(results, indent=1, default=float) + "\n", encoding="utf-8"
    )
    return out


def _stability_section(cases: list[Case], out: Path) -> list[str]:
    fig = _delay_figure(cases, out / "delay.png")
    md = [
        "## One sample of delay: the stability analysis next to the runs",
        "",
        "Jacobi coupling is Gauss-Seidel with one more sample of actuation delay "
        "(`her_cosim.master`). The "
        "stability analysis (`her-cosim stability SCENARIO --h H --kp KP --delay 1`) at the case's "
        "h and Kp, "
        "worst case over its operating points:",
        "",
        "| case | delay | stable | PM V_L | delay margin V_L | max abs(z) | largest stable Kp | "
        "predicted max ΔV_L "
        "| runs: max ΔV_L | runs: a wheel at its friction limit until |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in cases:
        st = c.stability
        for d in (0, 1):
            x = st["delay"][d]
            pred = (
                ""
                if d == 0
                else (
                    f"{st['predicted_max_dV_L']:.3g} m/s"
                    if st["responds_to_Vd"]
                    else "none: no Vd path at that point"
                )
            )
            runs = f"{st['runs_max_dV_L']:.3g} m/s" if d == 1 else ""
            slip = (
                ""
                if d == 0
                else (
                    "never"
                    if st["runs_slip_until_s"] is None
                    else f"{st['runs_slip_until_s']:.3g} s"
                )
            )
            md.append(
                f"| {c.scenario} / {c.law.upper()} | {d} | {'yes' if x['stable'] else 'NO'} | "
                f"{x['pm_V_L_deg']:.4g}° | {x['dm_V_L_s'] * 1e3:.4g} ms | {x['max_abs_z']:.6f} | "
                f"{x['max_stable_kp']:.4g} | {pred} | {runs} | {slip} |"
            )
    md += [
        "",
        f"![delay]({fig.name})",
        "",
        "The predicted ΔV_L is the sampled loop of the stability analysis at its first operating "
        "point (the "
        "trim on flat, the first frozen point on rough) answering a Vd step from rest with and "
        "without the "
        "extra sample, the delay line filled with the first command as our master fills it; the "
        "runs start "
        "from rest too. On a constant slope the linear loop is the run's loop as long as no wheel "
        "is at "
        "its friction limit (the last column: TVC drives the front wheel at its limit at the "
        "start, "
        "where the "
        "linear loop, which assumes grip, over-predicts the difference); on rough terrain one "
        "frozen point stands for a loop whose operating point "
        "moves with the terrain, so only the size of the difference is comparable, and where "
        "DRTC's "
        "command "
        "sits at a bound of its rectangle the linearised command does not depend on Vd at all (no "
        "prediction).",
        "",
    ]
    return md


def _cost_section(cases: list[Case]) -> list[str]:
    labels = [label(e, c) for e, c in RUNS]
    md = [
        "## Cost per step",
        "",
        "Wall time of each engine's stepping loop (without loading and initialisation) per step, "
        "over that of "
        f"our master with Gauss-Seidel, in the same case of the same invocation: {COST_ROUNDS} "
        "interleaved "
        f"rounds of every run for {COST_T_END:g} s each, the fastest round of each run counting "
        "(the 2 "
        "cores of this machine are shared with other work, which only ever slows a round down). "
        "Absolute "
        "times are in `results.json`.",
        "",
        "| case | " + " | ".join(labels) + " |",
        "|---|" + "---|" * len(labels),
    ]
    for c in cases:
        cost = costs(c)
        md.append(
            f"| {c.scenario} / {c.law.upper()} | "
            + " | ".join(f"{cost[k]:.2f}" for k in labels)
            + " |"
        )
    med = {k: float(np.median([costs(c)[k] for c in cases])) for k in labels}
    md += ["| median | " + " | ".join(f"{med[k]:.2f}" for k in labels) + " |", ""]
    return md


def _notes() -> list[str]:
    return [
        "## Reading the tables",
        "",
        "* The engines do not all expose the plant's outputs that depend on the torques of the "
        "same "
        "instant "
        "(`a_L`, `wheel.N`, `wheel.F`, `wheel.F_cmd`, `power`, `power_cmd`, `wheel.slip`, marked "
        "`*`) at the "
        "same moment: our master records them after setting the new torques, y(x_k, u_k), and so "
        "does Ecos "
        "(it copies outputs to inputs before its values are read), except in the final row, where "
        "Ecos has "
        "already set the next command; libcosim, fmpy's SSP master and the container read them "
        "right after "
        "`fmi2DoStep`, before the new torques are set: y(x_k, u_k-1). That difference is the "
        "change "
        "of "
        "command over one step, not a difference of the trajectories: the states (x, V_L, alpha, "
        "xi...) and "
        "the torques agree.",
        "* Gauss-Seidel against Jacobi is one sample of delay (next section). Where DRTC's command "
        "jumps "
        "between corners of its rectangle of admissible forces (rough terrain), the delay moves a "
        "jump by one "
        "step, so at that instant the torques differ by the whole jump (relative difference near "
        "1) "
        "while the "
        "states stay close.",
        "* Between engines of one coupling, what remains is rounding from the time each master "
        "passes to "
        "`fmi2DoStep` (k h, nanosecond ticks, or a running sum) and from the FMU's own "
        "arithmetic; the tests (`tests/test_engines.py`) hold the Jacobi engines to 1e-9 relative "
        "on x, V_L, "
        "T1 and T2 against `her-cosim run --coupling jacobi` and the sequential container to "
        "`her-cosim run`.",
        "",
    ]
