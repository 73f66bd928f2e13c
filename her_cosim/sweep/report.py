"""A sweep's report (README.md with tables and figures) and the summary of several sweeps."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from ..errors import HerError
from ..tables import fmt_sig, md_table
from .plan import REACH_FRACTION, STALL_FRACTION
from .spec import AXES, AXIS_CHECKS, SweepSpec, load_spec
from .storage import read_rows

if TYPE_CHECKING:
    from .run import SweepResult


_CTRL_STYLE = {"drtc": ("tab:blue", "DRTC"), "tvc": ("tab:red", "TVC"),
               "drtc-native": ("tab:cyan", "DRTC (native)"),
               "tvc-native": ("tab:orange", "TVC (native)")}


#: Axes TVC does not read (it knows nothing of friction): its results are pooled over them.
_TVC_IGNORES = ("mu_est", "sf")


def _fmt(v: Any, digits: int = 3) -> str:
    return fmt_sig(v, digits, missing="–")


def _median(vals: Iterable[Any]) -> float:
    a = [float(v) for v in vals if v is not None and math.isfinite(float(v))]
    return float(np.median(a)) if a else math.nan


def _rate(rows: Sequence[Mapping[str, Any]], key: str) -> float:
    return sum(1 for r in rows if r.get(key)) / len(rows) if rows else math.nan


def _varied(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Axes with more than one value among the rows, without those that are a function of an earlier
    one."""
    out: list[str] = []
    for a in AXES:
        vals = {r[a] for r in rows}
        if len(vals) < 2:
            continue
        tied = any(len({(r[b], r[a]) for r in rows}) == len({r[b] for r in rows}) == len(vals)
                   for b in out)
        if not tied:
            out.append(a)
    return out


def _summary_table(rows: Sequence[Mapping[str, Any]], controllers: Sequence[str],
                   by: str | None) -> list[str]:
    head = ["controller"] + ([by] if by else []) + ["runs", "success", "flipped", "stalled",
                                                    "contact lost",
                                                   "E per m [J/m] (median)", "slip time (median)",
                                                   "N_min [N] (median)", "errors"]
    table: list[list[str]] = []
    groups = sorted({r[by] for r in rows}, key=lambda v: (v is None, v)) if by else [None]
    for c in controllers:
        for g in groups:
            sel = [r for r in rows if r["controller"] == c and (by is None or r[by] == g)]
            if not sel:
                continue
            cells = [_CTRL_STYLE.get(c, (None, c))[1]] + ([_fmt(g)] if by else []) + [
                str(len(sel)), f"{100 * _rate(sel, 'success'):.1f} %",
                f"{100 * _rate(sel, 'flipped'):.1f} %",
                f"{100 * _rate(sel, 'stalled'):.1f} %", f"{100 * _rate(sel, 'contact_lost'):.1f} %",
                _fmt(_median(r["energy_per_m"] for r in sel), 4),
                _fmt(_median(r["slip_time_fraction"] for r in sel)),
                _fmt(_median(r["N_min"] for r in sel), 4),
                str(sum(1 for r in sel if r.get("error")))]
            table.append(cells)
    return md_table(head, table).split("\n")


def _pivot(rows: Sequence[Mapping[str, Any]], controllers: Sequence[str], a: str, b: str, key: str,
           fmt: Callable[[Sequence[Mapping[str, Any]]], str]) -> list[str]:
    """A table with one line per value of ``a`` and one column per controller and value of ``b``."""
    cols: list[tuple[str, Any]] = []
    for c in controllers:
        if c in ("tvc", "tvc-native") and b in _TVC_IGNORES:
            cols.append((c, None))
        else:
            cols += [(c, v) for v in sorted({r[b] for r in rows})]
    head = [a] + [_CTRL_STYLE.get(c, (None, c))[1] + (f" {b} = {_fmt(v)}" if v is not None else "")
                  for c, v in cols]
    table: list[list[str]] = []
    for x in sorted({r[a] for r in rows}):
        cells = [_fmt(x)]
        for c, v in cols:
            sel = [r for r in rows if r["controller"] == c and r[a] == x
                   and (v is None or r[b] == v)]
            cells.append(fmt(sel) if sel else "–")
        table.append(cells)
    return [f"{key}:", "", *md_table(head, table).split("\n"), ""]


def _plot_axis(path: Path, rows: Sequence[Mapping[str, Any]], axis: str, controllers: Sequence[str],
               lines_by: str | None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    unit = AXIS_CHECKS[axis][2]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    styles = ["-", "--", ":", "-.", (0, (5, 1, 1, 1, 1, 1))]
    markers = ["o", "s", "^", "v", "D", "P"]
    for c in controllers:
        color, label = _CTRL_STYLE.get(c, ("tab:gray", c))
        sub_vals: list[Any] = [None]
        if lines_by and not (c in ("tvc", "tvc-native") and lines_by in _TVC_IGNORES):
            sub_vals = sorted({r[lines_by] for r in rows})
        for j, sv in enumerate(sub_vals):
            sel = [r for r in rows if r["controller"] == c and (sv is None or r[lines_by] == sv)]
            xs = sorted({r[axis] for r in sel})
            succ = [100 * _rate([r for r in sel if r[axis] == x], "success") for x in xs]
            e = [[float(r["energy_per_m"]) for r in sel if r[axis] == x and r["success"]
                  and r["energy_per_m"] is not None] for x in xs]
            med = [float(np.median(v)) if v else math.nan for v in e]
            q1 = [float(np.percentile(v, 25)) if v else math.nan for v in e]
            q3 = [float(np.percentile(v, 75)) if v else math.nan for v in e]
            lab = label + (f", {lines_by} = {sv:g}" if sv is not None else "")
            ls, mk = styles[j % len(styles)], markers[j % len(markers)]
            ax1.plot(xs, succ, ls=ls, marker=mk, color=color, label=lab)
            ax2.plot(xs, med, ls=ls, marker=mk, color=color, label=lab)
            if len(sub_vals) == 1:
                ax2.fill_between(xs, q1, q3, color=color, alpha=0.15, linewidth=0)
    xl = f"{axis} [{unit}]" if unit else axis
    ax1.set(xlabel=xl, ylabel="success rate [%]", ylim=(-3, 103),
            title="success rate\n(reached the end without stalling)")
    ax2.set(xlabel=xl, ylabel="energy per metre [J/m]",
            title="energy per metre, successful runs\n(median"
            + (", IQR band)" if not lines_by else ")"))
    if any(r["energy_per_m"] for r in rows):
        ax2.set_yscale("log")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    ax1.legend(fontsize=7, ncol=2 if len(ax1.lines) > 5 else 1)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_terrains(path: Path, rows: Sequence[Mapping[str, Any]], controllers: Sequence[str],
                   by: str | None) -> None:
    """Distributions over terrains: ECDFs of energy per metre, least normal force, slip time,
    progress."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("energy_per_m", "energy per metre [J/m]", True),
              ("N_min", "least normal force N_min [N]", False),
              ("slip_time_fraction", "slip time fraction", False),
              ("progress", "distance covered [m]", False)]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), constrained_layout=True)
    groups = sorted({r[by] for r in rows}) if by else [None]
    styles = ["-", "--", ":", "-."]
    for ax, (key, label, logx) in zip(axes.flat, panels):
        for c in controllers:
            color, name = _CTRL_STYLE.get(c, ("tab:gray", c))
            for j, g in enumerate(groups):
                v = np.sort([float(r[key]) for r in rows if r["controller"] == c
                             and (g is None or r[by] == g)
                             and r[key] is not None])
                if not len(v):
                    continue
                if logx:
                    v = v[v > 0]
                    if not len(v):
                        continue
                ax.step(np.r_[v[0], v], np.arange(len(v) + 1) / len(v), where="post", color=color,
                        ls=styles[j % 4], label=name + (f", {by} = {g:g}" if g is not None else ""))
        ax.set(xlabel=label, ylabel="fraction of runs ≤ x", ylim=(-0.02, 1.02))
        if logx and ax.has_data():
            ax.set_xscale("log")
        ax.grid(True, alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    fig.suptitle("distributions over terrains")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _paired(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """DRTC vs TVC at the same inputs: who succeeds where the other does not."""
    by_inputs: dict[tuple, dict[str, Mapping[str, Any]]] = {}
    for r in rows:  # drtc-native pairs with tvc-native
        law, native = r["controller"].removesuffix("-native"), r["controller"].endswith("-native")
        by_inputs.setdefault((native, *(r[a] for a in AXES)), {})[law] = r
    pairs = [v for v in by_inputs.values() if "drtc" in v and "tvc" in v]
    if not pairs:
        return []
    both = sum(1 for p in pairs if p["drtc"]["success"] and p["tvc"]["success"])
    only_d = sum(1 for p in pairs if p["drtc"]["success"] and not p["tvc"]["success"])
    only_t = sum(1 for p in pairs if p["tvc"]["success"] and not p["drtc"]["success"])
    ratios = [p["drtc"]["energy_per_m"] / p["tvc"]["energy_per_m"] for p in pairs
              if p["drtc"]["success"] and p["tvc"]["success"] and p["drtc"]["energy_per_m"]
              and p["tvc"]["energy_per_m"]]
    nmin = [p["drtc"]["N_min"] - p["tvc"]["N_min"] for p in pairs
            if p["drtc"]["N_min"] is not None and p["tvc"]["N_min"] is not None]
    lines = [f"Paired comparison over the {len(pairs)} input points run with both controllers: "
             "both succeed at "
             f"{both}, only DRTC at {only_d}, only TVC at {only_t}, neither at "
             f"{len(pairs) - both - only_d - only_t}."]
    if ratios:
        lines.append("Where both succeed, DRTC's energy per metre is "
                     f"{_fmt(float(np.median(ratios)))} × TVC's "
                     f"(median of the ratios; quartiles {_fmt(float(np.percentile(ratios, 25)))}–"
                     f"{_fmt(float(np.percentile(ratios, 75)))}).")
    if nmin:
        lines.append("DRTC's least normal force is higher than TVC's at "
                     f"{sum(1 for d in nmin if d > 0)} of "
                     f"{len(nmin)} points (median difference {_fmt(float(np.median(nmin)), 4)} N).")
    return lines


def _study_body(out_fig: Path, prefix: str, rows: Sequence[Mapping[str, Any]], spec_name: str,
                controllers: Sequence[str], fig_ref: str) -> list[str]:
    """Markdown sections and figures of one sweep (figures written to ``out_fig`` as
    ``prefix*.png``)."""
    varied = _varied(rows)
    line_axes = [a for a in varied if a != "terrain_seed"]
    first = line_axes[0] if line_axes else None
    md = ["### Outcome per controller", ""] + _summary_table(rows, controllers, None) + [""]
    if first:
        md += [f"### By {first}", ""] + _summary_table(rows, controllers, first) + [""]
    if len(line_axes) == 2:
        a, b = line_axes
        md += [f"### {a} × {b}", ""]
        md += _pivot(rows, controllers, a, b, "Success rate",
                     lambda sel: f"{100 * _rate(sel, 'success'):.0f} %")
        md += _pivot(rows, controllers, a, b, "Slip time fraction (median)",
                     lambda sel: _fmt(_median(r["slip_time_fraction"] for r in sel), 2))
        md += _pivot(rows, controllers, a, b,
                     "Energy per metre of the successful runs (median, J/m)",
                     lambda sel: _fmt(_median(r["energy_per_m"] for r in sel if r["success"]), 3))
    paired = _paired(rows)
    if paired:
        md += [" ".join(paired), ""]
    for a in line_axes:
        others = [b for b in line_axes if b != a and len({r[b] for r in rows}) <= 6]
        name = f"{prefix}{a}.png"
        _plot_axis(out_fig / name, rows, a, controllers, others[0] if len(others) == 1 else None)
        md += [f"![success rate and energy per metre against {a}]({fig_ref}{name})", ""]
    if "terrain_seed" in varied:
        name = f"{prefix}terrains.png"
        _plot_terrains(out_fig / name, rows, controllers, first if first
                       and len({r[first] for r in rows}) <= 4
                       else None)
        n_terr = len({r["terrain_seed"] for r in rows})
        md += [f"Distributions over the {n_terr} terrains (empirical CDFs; energy per metre only "
               "for runs that "
               f"covered more than 0.1 m):", "", f"![distributions over terrains]({fig_ref}{name})",
               ""]
    errs = [r for r in rows if r.get("error")]
    if errs:
        md += [f"{len(errs)} run(s) could not start; first: run {errs[0]['run_id']}: "
               f"{errs[0]['error']}", ""]
    return md


_DEFINITIONS = [
    "Definitions: *success* = reached the end (not flipped, not stopped early, covered at least "
    f"{REACH_FRACTION:g} × the distance of a perfect speed loop from rest, Vd (t_end − (1 − e^(−Kp "
    "t_end))/Kp)) "
    f"and did not stall (mean V_L over the last second ≥ {STALL_FRACTION:g} × Vd); "
    "*contact lost* = a wheel left the ground or carried no load (N_i ≤ 0) at some time; "
    "*E per m* = energy Σ|F_i V_ci| integrated, over the distance covered; "
    "*slip time* = fraction of control steps with a wheel at its friction limit; *N_min* = "
    "least normal force over both wheels and the run.",
]


def write_report(out: str | Path, rows: Sequence[Mapping[str, Any]], spec: SweepSpec,
                 timing: SweepResult | None = None) -> Path:
    """Write a sweep's ``OUT/README.md`` and its figures (``OUT/fig_*.png``) from its rows.

    Parameters
    ----------
    out : str or Path
        The sweep's output folder.
    rows : sequence of dict
        The table (:func:`her_cosim.sweep.read_rows`).
    spec : SweepSpec
        The spec that made it.
    timing : SweepResult, optional
        This invocation's counts and wall time (said in the report).

    Returns
    -------
    Path
        The README.
    """
    out = Path(out)
    for old in out.glob("fig_*.png"):
        old.unlink()
    md = [f"# Sweep {spec.name}", ""]
    if spec.description:
        md += [spec.description, ""]
    md += [f"Base scenario `{spec.base.id}` ({spec.base.description}); controllers "
           f"{', '.join(c.upper() for c in spec.controllers)}; {len(rows)} runs. Table: `runs.csv` "
           "(one row per "
           "run); spec: `spec.toml`.", ""]
    if timing is not None and timing.ran:
        md += [f"This invocation ran {timing.ran} runs in {timing.wall_s:.1f} s on "
               f"{timing.executor} "
               f"({timing.reused} reused from an earlier one).", ""]
    md += _DEFINITIONS + [""]
    md += _study_body(out, "fig_", rows, spec.name, spec.controllers, "")
    path = out / "README.md"
    path.write_text("\n".join(md), encoding="utf-8")
    return path


def write_studies_report(sweep_dirs: Sequence[str | Path], out: str | Path,
                         intro: str = "") -> Path:
    """Summarise finished sweeps in one ``OUT/README.md`` with figures ``OUT/<name>_*.png``.

    The text depends only on the tables (no wall times), so the same tables give the same report.

    Parameters
    ----------
    sweep_dirs : sequence of str or Path
        Sweep output folders (each with ``runs.csv`` and ``spec.toml``).
    out : str or Path
        The report folder.
    intro : str
        A paragraph under the title.

    Returns
    -------
    Path
        The README.

    Raises
    ------
    HerError
        A folder without a table or spec.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob("*.png"):
        old.unlink()
    md = ["# Robustness studies", ""]
    md += [intro or "Generated by `make studies` from `studies/*.toml` (the tables are in "
           "`build/studies/NAME/runs.csv`, not committed); regenerate rather than edit. Each study "
           "crosses "
           "its axes with both controllers; every run starts at rest in static equilibrium at x0 = "
           "0 and is "
           "co-simulated at h = 1 ms.", ""]
    md += _DEFINITIONS + [""]
    for d in map(Path, sweep_dirs):
        table = d / "runs.csv"
        if not table.exists():
            raise HerError(f"{str(table)!r} not found: run the sweep first")
        spec = load_spec(d / "spec.toml")
        rows = read_rows(table)
        md += [f"## {spec.name}", ""]
        if spec.description:
            md += [spec.description, ""]
        controllers = tuple(dict.fromkeys(r["controller"] for r in rows))  # as run (e.g. --native)
        native = all(c.endswith("-native") for c in controllers)
        how = ("the C++ laws on the native loop her-hil (`her-cosim sweep --native`)" if native
               else "the Python controllers in our master")
        md += [f"Base scenario `{spec.base.id}`, {len(rows)} runs with {how}; "
               f"spec: `{spec.name}.toml`.", ""]
        md += _study_body(out, f"{spec.name}_", rows, spec.name, controllers, "")
    path = out / "README.md"
    path.write_text("\n".join(md), encoding="utf-8")
    return path
