"""The report's figures (matplotlib, Agg): the paper's Figs. 10-23 for one scenario, DRTC beside
TVC.

Every function takes the recorded runs by controller name (``{"drtc": data, "tvc": data}``,
structured arrays as in :class:`her_cosim.master.RunResult`), writes one PNG and returns its path.
Colours are the
same in every figure: rear wheel (1) blue, front wheel (2) orange; limits (µ, ±Fsat) dashed black.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from .metrics import desired_ratio, shaft_power  # noqa: E402
from .scenarios import Terrain  # noqa: E402
from .terrain import read_table, resources_dir  # noqa: E402

__all__ = ["terrain_profile", "robot_figure", "speed_power_figure", "ratio_figure",
           "traction_figure",
           "normal_figure", "lever_figure", "scenario_figures", "FIGURE_KINDS", "DPI"]

#: Resolution of every PNG (dots per inch).
DPI = 100
#: Wheel colours: rear (1), front (2).
C1, C2 = "tab:blue", "tab:orange"
#: Figure kinds of :func:`scenario_figures`, in page order, with the paper's figure numbers they
#: mirror.
FIGURE_KINDS = {
    "robot": ("terrain and robot at a few instants", "Fig. 10"),
    "speed_power": ("longitudinal speed V_L and power", "Figs. 11, 15, 19, 21"),
    "ratios": ("desired |F_i|/N_i and the friction coefficient µ", "Figs. 12, 16, 22"),
    "traction": ("traction forces F1, F2 and ±Fsat", "Figs. 13, 17, 23"),
    "normal": ("normal forces N1, N2", "Figs. 14, 18, 20"),
}
_LABEL = {"drtc": "DRTC", "tvc": "TVC"}
_PNG_META = {"Software": None}  # no version string: the same runs give the same bytes


def terrain_profile(terrain: Terrain, x_lo: float, x_hi: float,
                    dx: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """The terrain height on an interval (tables: their own samples).

    Parameters
    ----------
    terrain : Terrain
        The scenario's terrain.
    x_lo, x_hi : float
        The interval (m).
    dx : float
        Sample spacing of analytic terrains (m).

    Returns
    -------
    x, y : numpy.ndarray
        Abscissae and heights (m).
    """
    if terrain.kind == "table":
        path = Path(terrain.file)
        if not path.is_absolute():
            path = resources_dir() / path
        x, y = read_table(path)
        keep = (x >= x_lo) & (x <= x_hi)
        return x[keep], y[keep]
    x = np.arange(x_lo, x_hi + dx / 2, dx)
    y = terrain.slope * x
    if terrain.kind == "sine":
        y = y + terrain.amplitude * np.sin(2.0 * math.pi * x / terrain.wavelength + terrain.phase)
    return x, y


def _cmd_rows(d: np.ndarray) -> np.ndarray:
    """Rows with a command (the final termination row has NaN torques)."""
    return np.isfinite(d["T1"])


def _legend_below(fig, ax, ncol: int = 6) -> None:
    """One legend for the whole figure, below the panels (the panels' curves stay uncovered)."""
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(ncol, len(labels)), fontsize=8,
               frameon=False)


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI, metadata=_PNG_META)
    plt.close(fig)
    return path


def _columns(runs: Mapping[str, np.ndarray], title: str, rows: int = 1, height: float = 3.6):
    """A figure with one column per controller (shared axes); returns (fig, axes[row][col],
    names)."""
    names = list(runs)
    fig, axes = plt.subplots(rows, len(names), figsize=(5.6 * len(names), height * rows + 0.6),
                             sharex="col",
                             sharey="row", squeeze=False, layout="constrained")
    fig.suptitle(title)
    for j, name in enumerate(names):
        axes[0][j].set_title(_LABEL.get(name, name))
        axes[-1][j].set_xlabel("time t [s]")
    return fig, axes, names


def robot_figure(runs: Mapping[str, np.ndarray], terrain: Terrain, params: Mapping[str, float],
                 path: Path,
                 title: str, n_snap: int = 6) -> Path:
    """Terrain with the robot at up to ``n_snap`` instants, one row per controller.

    The chassis line, the suspension lines and the wheels of radius r.

    Parameters
    ----------
    runs : Mapping[str, numpy.ndarray]
        Recorded runs by controller name (structured arrays, the ``her-cosim run --out`` columns).
    terrain : Terrain
        The terrain drawn under the robot.
    params : Mapping[str, float]
        ``r``, ``L1``, ``L2`` (m).
    path : Path
        The PNG file.
    title : str
        The figure's title.
    n_snap : int
        Instants drawn per run.

    Returns
    -------
    Path
        ``path``.
    """
    r, L1, L2 = params["r"], params["L1"], params["L2"]
    x_lo = min(float(np.min(d["wheel1.x"])) for d in runs.values()) - r - 0.4
    x_hi = max(float(np.max(d["wheel2.x"])) for d in runs.values()) + r + 0.4
    tx, ty = terrain_profile(terrain, x_lo, x_hi)
    width = 11.2
    y_lo = float(np.min(ty)) - 0.2
    y_hi = max(max(float(np.max(d["y"])) for d in runs.values()) + 0.5, float(np.max(ty)) + 0.3)
    # The panel keeps the true aspect ratio; its height follows from the spans (bounded for
    # readability).
    panel_h = float(np.clip(width * (y_hi - y_lo) / (x_hi - x_lo), 1.4, 3.4))
    names = list(runs)
    fig, axes = plt.subplots(len(names), 1, figsize=(width, panel_h * len(names) + 1.0),
                             squeeze=False,
                             layout="constrained")
    fig.suptitle(title)
    cmap = plt.get_cmap("viridis")
    for ax, name in zip(axes[:, 0], names):
        d = runs[name]
        ax.fill_between(tx, ty, y_lo, color="#c8b48a", lw=0)
        ax.plot(tx, ty, color="#6b5a35", lw=1.0, label="terrain")
        ax.plot(d["x"], d["y"], color="0.55", lw=0.8, ls=":", label="CM path")
        t = d["time"]
        # Instants equally spaced along the distance travelled, at least 3/4 of a robot length
        # apart, so that snapshots overlap only where the robot stands still.
        travel = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(d["x"]), np.diff(d["y"])))))
        n = int(np.clip(travel[-1] // (0.75 * (L1 + L2 + 2 * r)) + 1, 2, n_snap))
        idx = np.unique(np.searchsorted(travel,
                                        np.linspace(0.0, travel[-1], n)).clip(0, len(t) - 1))
        for k, i in enumerate(idx):
            col = cmap(0.9 * k / max(len(idx) - 1, 1))
            xc, yc, a = float(d["x"][i]), float(d["y"][i]), float(d["alpha"][i])
            tvec = np.array([math.cos(a), math.sin(a)])
            rear = np.array([xc, yc]) - L1 * tvec
            front = np.array([xc, yc]) + L2 * tvec
            ax.plot([rear[0], front[0]], [rear[1], front[1]], color=col, lw=3,
                    solid_capstyle="round",
                    label=f"t = {t[i]:.2f} s")
            for top, w in ((rear, 1), (front, 2)):
                wc = (float(d[f"wheel{w}.x"][i]), float(d[f"wheel{w}.y"][i]))
                ax.plot([top[0], wc[0]], [top[1], wc[1]], color=col, lw=1.2)
                ax.add_patch(Circle(wc, r, fill=False, ec=col, lw=1.5))
            ax.plot([xc], [yc], "o", color=col, ms=3)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlim(x_lo, x_hi)
        ax.set_ylim(y_lo, y_hi)
        ax.set_ylabel("y [m]")
        ax.set_title(f"{_LABEL.get(name, name)} (end: {_end_text(d)})", fontsize=10)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    axes[-1, 0].set_xlabel("x [m]")
    return _save(fig, path)


def _end_text(d: np.ndarray) -> str:
    flags = []
    if float(d["flipped"][-1]) > 0.5:
        flags.append("flipped")
    if float(d["end_of_terrain"][-1]) > 0.5:
        flags.append("end of terrain")
    tail = ", " + ", ".join(flags) if flags else ""
    return f"t = {float(d['time'][-1]):.2f} s, x = {float(d['x'][-1]):.2f} m" + tail


def speed_power_figure(runs: Mapping[str, np.ndarray], Vd: float, path: Path, title: str) -> Path:
    """V_L with Vd (top row) and the power Σ|F_i V_i| (bottom row), one column per controller.

    Parameters
    ----------
    runs : Mapping[str, numpy.ndarray]
        Recorded runs by controller name (structured arrays, the ``her-cosim run --out`` columns).
    Vd : float
        Desired speed (m/s).
    path : Path
        The PNG file.
    title : str
        The figure's title.

    Returns
    -------
    Path
        ``path``.
    """
    fig, axes, names = _columns(runs, title, rows=2, height=2.6)
    for j, name in enumerate(names):
        d = runs[name]
        ax = axes[0][j]
        ax.plot(d["time"], d["V_L"], color="tab:green", lw=1.3, label="V_L")
        ax.axhline(Vd, color="k", ls="--", lw=1, label=f"Vd = {Vd:g} m/s")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
        ax = axes[1][j]
        ax.plot(d["time"], shaft_power(d), color="tab:red", lw=1.1, label="power Σ|T_i ω_i|")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[0][0].set_ylabel("V_L [m/s]")
    axes[1][0].set_ylabel("power [W]")
    return _save(fig, path)


def ratio_figure(runs: Mapping[str, np.ndarray], mu: float, path: Path, title: str) -> Path:
    """Desired ratios |F_cmd,i|/N_i with the µ line; the axis is clipped at 3 µ.

    Parameters
    ----------
    runs : Mapping[str, numpy.ndarray]
        Recorded runs by controller name (structured arrays, the ``her-cosim run --out`` columns).
    mu : float
        The plant's friction coefficient.
    path : Path
        The PNG file.
    title : str
        The figure's title.

    Returns
    -------
    Path
        ``path``.
    """
    fig, axes, names = _columns(runs, title)
    peak = max((float(np.nanmax(np.fmax(desired_ratio_arr(d, 1), desired_ratio_arr(d, 2))))
                for d in runs.values() if np.any(np.isfinite(desired_ratio_arr(d, 1)))), default=mu)
    top = float(np.clip(peak * 1.08, 1.4 * mu, 3.0 * mu))
    for j, name in enumerate(names):
        d = runs[name]
        ax = axes[0][j]
        r1, r2 = desired_ratio_arr(d, 1), desired_ratio_arr(d, 2)
        ax.plot(d["time"], r1, color=C1, lw=1.8, label="|F1|/N1 (rear)")
        ax.plot(d["time"], r2, color=C2, lw=1.1, label="|F2|/N2 (front)")
        ax.axhline(mu, color="k", ls="--", lw=1, label=f"µ = {mu:g}")
        own = np.fmax(r1, r2)
        if np.any(np.isfinite(own)) and float(np.nanmax(own)) > top:
            ax.text(0.5, 0.97, f"off scale: peak {float(np.nanmax(own)):.3g}",
                    transform=ax.transAxes,
                    ha="center", va="top", fontsize=8, color="tab:red")
        ax.set_ylim(0, top)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("desired |F_i| / N_i [-]")
    _legend_below(fig, axes[0][0])
    return _save(fig, path)


def desired_ratio_arr(d: np.ndarray, i: int) -> np.ndarray:
    """:func:`her_cosim.metrics.desired_ratio` on a bare structured array.

    Parameters
    ----------
    d : numpy.ndarray
        A recorded run.
    i : int
        Wheel (1 rear, 2 front).

    Returns
    -------
    numpy.ndarray
        ``|F_cmd,i| / N_i`` per row (NaN off the ground).
    """
    return desired_ratio(d, i)  # type: ignore[arg-type]


def traction_figure(runs: Mapping[str, np.ndarray], params: Mapping[str, float], path: Path,
                    title: str) -> Path:
    """Commanded traction T_i/r (solid) and transmitted F_i (dotted) with ±Fsat.

    Parameters
    ----------
    runs : Mapping[str, numpy.ndarray]
        Recorded runs by controller name (structured arrays, the ``her-cosim run --out`` columns).
    params : Mapping[str, float]
        ``Fsat1``, ``Fsat2`` (N).
    path : Path
        The PNG file.
    title : str
        The figure's title.

    Returns
    -------
    Path
        ``path``.
    """
    fig, axes, names = _columns(runs, title)
    r = params["r"]
    for j, name in enumerate(names):
        d = runs[name]
        ok = _cmd_rows(d)
        ax = axes[0][j]
        t = d["time"][ok]
        ax.plot(t, d["T1"][ok] / r, color=C1, lw=2.2, label="F1 commanded (T1/r)")
        ax.plot(t, d["T2"][ok] / r, color=C2, lw=1.2, label="F2 commanded (T2/r)")
        ax.plot(t, d["wheel1.F"][ok], color=C1, lw=0.8, ls=":", label="F1 transmitted")
        ax.plot(t, d["wheel2.F"][ok], color=C2, lw=0.8, ls=":", label="F2 transmitted")
        for s in (1, -1):
            ax.axhline(s * params["Fsat1"], color="k", ls="--", lw=1, label="±Fsat" if s > 0
                       else None)
            if params["Fsat2"] != params["Fsat1"]:
                ax.axhline(s * params["Fsat2"], color="0.4", ls="--", lw=1)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("traction force [N]")
    _legend_below(fig, axes[0][0])
    return _save(fig, path)


def normal_figure(runs: Mapping[str, np.ndarray], path: Path, title: str) -> Path:
    """Normal forces N1, N2 (0 where a wheel is off the ground).

    Parameters
    ----------
    runs : Mapping[str, numpy.ndarray]
        Recorded runs by controller name (structured arrays, the ``her-cosim run --out`` columns).
    path : Path
        The PNG file.
    title : str
        The figure's title.

    Returns
    -------
    Path
        ``path``.
    """
    fig, axes, names = _columns(runs, title)
    for j, name in enumerate(names):
        d = runs[name]
        ax = axes[0][j]
        ax.plot(d["time"], d["wheel1.N"], color=C1, lw=2.0, label="N1 (rear)")
        ax.plot(d["time"], d["wheel2.N"], color=C2, lw=1.1, label="N2 (front)")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("normal force [N]")
    _legend_below(fig, axes[0][0])
    return _save(fig, path)


def lever_figure(series: Mapping[str, tuple[np.ndarray, np.ndarray]], mu: float, path: Path,
                 title: str) -> Path:
    """TVC's desired |F2|/N2 over the first seconds of the flat slope for each lever-arm variant.

    Parameters
    ----------
    series : Mapping[str, tuple of numpy.ndarray]
        A label -> ``(t, ratio)`` (s, 1).
    mu : float
        The friction coefficient (drawn as a line).
    path : Path
        The PNG file.
    title : str
        The figure's title.

    Returns
    -------
    Path
        ``path``.
    """
    fig, ax = plt.subplots(figsize=(7.5, 3.6), layout="constrained")
    for (label, (t, y)), col in zip(series.items(), ("tab:purple", "tab:brown", "tab:gray")):
        ax.plot(t, y, color=col, lw=1.3, label=f"{label}: peak {float(np.nanmax(y)):.3f}")
    ax.axhline(0.64, color="tab:red", ls=":", lw=1, label="paper's peak 0.64")
    ax.axhline(mu, color="k", ls="--", lw=1, label=f"µ = {mu:g}")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("TVC desired |F2| / N2 [-]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def scenario_figures(runs: Mapping[str, np.ndarray], terrain: Terrain, Vd: float,
                     params: Mapping[str, float],
                     out: Path, prefix: str, label: str) -> list[str]:
    """All :data:`FIGURE_KINDS` of one scenario as ``<out>/<prefix>_<kind>.png``.

    Parameters
    ----------
    runs : Mapping[str, numpy.ndarray]
        Recorded runs by controller name (structured arrays, the ``her-cosim run --out`` columns).
    terrain : Terrain
        The scenario's terrain.
    Vd : float
        Desired speed (m/s).
    params : Mapping[str, float]
        The plant's parameters.
    out : Path
        The report folder.
    prefix : str
        File name prefix.
    label : str
        Scenario label in the titles.

    Returns
    -------
    list of str
        The file names.
    """
    out.mkdir(parents=True, exist_ok=True)
    made = []
    for kind, (what, _fig) in FIGURE_KINDS.items():
        path = out / f"{prefix}_{kind}.png"
        title = f"{label}: {what}"
        if kind == "robot":
            robot_figure(runs, terrain, params, path, title)
        elif kind == "speed_power":
            speed_power_figure(runs, Vd, path, title)
        elif kind == "ratios":
            ratio_figure(runs, params["mu"], path, title)
        elif kind == "traction":
            traction_figure(runs, params, path, title)
        else:
            normal_figure(runs, path, title)
        made.append(path.name)
    return made
