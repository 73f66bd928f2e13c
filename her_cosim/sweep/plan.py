"""From a spec to runs: :func:`plan` enumerates the :class:`RunTask` of every combination of the
axes and controllers; :func:`run_task` runs one (in a worker process) and returns its table row.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass
from itertools import product
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import HerError
from ..scenarios import CONTROLLERS, RUNNABLE_CONTROLLERS, Scenario, Terrain
from .spec import COLUMNS, DEFAULT_OUT, METRIC_RENAME, SweepSpec, metric_keys

#: The controllers that run on the native loop her-hil (C++ laws, no Python per step).
NATIVE = tuple(c for c in RUNNABLE_CONTROLLERS if c not in CONTROLLERS)

#: A run "reached the end" when it covered at least this fraction of :func:`ideal_distance`.
REACH_FRACTION = 0.8


#: A run "stalled" when its mean V_L over the last second is below this fraction of Vd.
STALL_FRACTION = 0.25


@dataclass(frozen=True)
class RunTask:
    """One run: everything a worker needs, picklable.

    Attributes
    ----------
    run_id : str
        Zero-padded position in the enumeration (the table's sort key).
    key : str
        Hash of the run's inputs (what resume matches on).
    controller : str
        ``"drtc"``, ``"tvc"`` (our master) or ``"drtc-native"``, ``"tvc-native"`` (her-hil).
    inputs : dict
        Every axis of :data:`AXES` with its value (``terrain_seed``/``patch_mu`` None when unused).
    base : Scenario
        The base scenario.
    patch : tuple | None
        The spec's patch range.
    terrain_dir : str
        Folder for generated terrain tables.
    fmu : str | None
        The FMU file.
    hil, control_fmu : str | None
        Native controllers: the her-hil executable and HERControl.fmu (default: ``build/``'s).
    """

    run_id: str
    key: str
    controller: str
    inputs: dict[str, Any]
    base: Scenario
    patch: tuple[float, float] | None
    terrain_dir: str
    fmu: str | None = None
    hil: str | None = None
    control_fmu: str | None = None


def _defaults(base: Scenario) -> dict[str, Any]:
    from controllers.params import RobotModel

    nominal = RobotModel()
    return {
        "terrain_seed": None, "terrain_amplitude": 0.2, "Vd": float(base.Vd),
        "t_end": float(base.t_end),
        "h": float(base.h), "x0": float(base.x0), "mu_true": float(base.plant.get("mu", 0.5)),
        "patch_mu": None,
        "mu_est": float(base.control.get("mu", nominal.mu)),
        "sf": float(base.control.get("sf", nominal.sf)),
        "Kp": float(base.control.get("Kp", nominal.Kp)), "mass_error": 0.0, "inertia_error": 0.0,
        "stiffness_error": 0.0, "noise_gamma": 0.0, "noise_xi": 0.0,
    }


def _run_key(spec: SweepSpec, controller: str, inputs: Mapping[str, Any]) -> str:
    ident = {"base": _scenario_ident(spec.base), "controller": controller, "inputs": dict(inputs),
             "patch": spec.patch, "seed": spec.seed}
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:16]


def _scenario_ident(s: Scenario) -> dict[str, Any]:
    t = s.terrain
    terrain = {"kind": t.kind, "slope": t.slope, "amplitude": t.amplitude,
               "wavelength": t.wavelength,
               "phase": t.phase, "file": Path(t.file).name, "x_min": t.x_min, "x_max": t.x_max}
    return {"id": s.id, "terrain": terrain, "plant": dict(s.plant), "control": dict(s.control)}


def plan(spec: SweepSpec, terrain_dir: str | Path = "", fmu: str | Path | None = None,
         hil: str | Path | None = None, control_fmu: str | Path | None = None) -> list[RunTask]:
    """Every run of a spec, in enumeration order (product of the dimensions, controllers innermost).

    Parameters
    ----------
    spec : SweepSpec
        The parsed spec.
    terrain_dir : str or Path
        Where generated terrain tables go (default: ``build/sweeps/terrains``).
    fmu : str or Path, optional
        The FMU file the workers load.
    hil, control_fmu : str or Path, optional
        The her-hil executable and HERControl.fmu, for the native runs (``drtc-native``,
        ``tvc-native``).

    Returns
    -------
    list of RunTask
        One picklable task per run, with its run id and input hash (``key``).
    """
    defaults = _defaults(spec.base)
    tasks: list[RunTask] = []
    width = max(5, len(str(spec.n_runs - 1)))
    for combo in product(*spec.dimensions):
        inputs = dict(defaults)
        for assignment in combo:
            inputs.update(assignment)
        names = {a for d in combo for a in d}
        if inputs["terrain_seed"] is None and "terrain_amplitude" not in names:
            inputs["terrain_amplitude"] = None  # the base terrain: no amplitude to speak of
        elif inputs["terrain_seed"] is None:
            inputs["terrain_seed"] = 6  # an amplitude alone scales the paper's terrain
        for c in spec.controllers:
            tasks.append(RunTask(run_id=f"{len(tasks):0{width}d}", key=_run_key(spec, c, inputs),
                                 controller=c,
                                 inputs=dict(inputs), base=spec.base, patch=spec.patch,
                                 terrain_dir=str(terrain_dir), fmu=str(fmu) if fmu else None,
                                 hil=str(hil) if hil and c in NATIVE else None,
                                 control_fmu=str(control_fmu) if control_fmu and c in NATIVE
                                 else None))
    return tasks


def _terrain_xy(t: Terrain) -> tuple[np.ndarray, np.ndarray]:
    """Samples of a scenario terrain (table, slope or sine) at the FMU's default 5 mm spacing."""
    from ..terrain import read_table, resources_dir

    if t.kind == "table":
        f = Path(t.file)
        return read_table(f if f.is_absolute() else resources_dir() / f)
    n = int(round((t.x_max - t.x_min) / 0.005)) + 1
    x = t.x_min + np.arange(n) * 0.005
    y = t.slope * x
    if t.kind == "sine":
        y = y + t.amplitude * np.sin(2.0 * math.pi * x / t.wavelength + t.phase)
    return x, y


def _terrain_for(task: RunTask) -> Terrain:
    """The run's terrain: the base one, or a generated table (rough seed, friction patch) in
    terrain_dir."""
    from ..terrain import friction_patches, rough_profile, write_table

    inp = task.inputs
    seed, amp, patch_mu = inp["terrain_seed"], inp["terrain_amplitude"], inp["patch_mu"]
    if seed is None and patch_mu is None:
        return task.base.terrain
    base_terrain = None if seed is not None else _scenario_ident(task.base)["terrain"]
    ident = {"seed": seed, "amplitude": amp, "base": base_terrain,
             "patch": None if patch_mu is None else [*task.patch, patch_mu, inp["mu_true"]]}
    digest = hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:12]
    label = f"rough_s{seed}_a{amp:g}" if seed is not None else "base"
    path = Path(task.terrain_dir or (DEFAULT_OUT / "terrains")) / f"{label}_{digest}.csv"
    if not path.exists():
        if seed is not None:
            x, y = rough_profile(int(seed), float(amp))
        else:
            x, y = _terrain_xy(task.base.terrain)
        mu = None
        if patch_mu is not None:
            mu = friction_patches(x, inp["mu_true"], [(task.patch[0], task.patch[1], patch_mu)])
        write_table(path, x, y, mu)  # atomic: concurrent workers may write the same table
    return Terrain(kind="table", file=str(path.resolve()))


def _scenario_for(task: RunTask) -> Scenario:
    from controllers.params import RobotModel

    inp = task.inputs
    base = task.base
    nominal = RobotModel()
    m = float(base.plant.get("m", nominal.m))
    inertia = float(base.plant.get("I", nominal.I))
    stiffness = float(base.plant.get("K", nominal.K))
    control = {"mu": inp["mu_est"], "sf": inp["sf"], "Kp": inp["Kp"], "m": m
               * (1.0 + inp["mass_error"]),
               "I": inertia * (1.0 + inp["inertia_error"]), "K": stiffness
               * (1.0 + inp["stiffness_error"])}
    return base.with_overrides(terrain=_terrain_for(task), Vd=inp["Vd"], t_end=inp["t_end"],
                               h=inp["h"],
                               x0=inp["x0"], plant={"mu": inp["mu_true"]}, control=control,
                               controller=task.controller)


def ideal_distance(Vd: float, t_end: float, Kp: float) -> float:
    """Distance covered from rest by a perfect speed loop ``dV/dt = Kp (Vd - V)``.

    Parameters
    ----------
    Vd : float
        Desired speed (m/s).
    t_end : float
        Duration (s).
    Kp : float
        Speed gain (1/s); 0 or less: no motion.

    Returns
    -------
    float
        The distance (m).
    """
    if Kp <= 0:
        return 0.0
    return Vd * (t_end - (1.0 - math.exp(-Kp * t_end)) / Kp)


def _derived(task: RunTask, res: Any, met: Mapping[str, Any]) -> dict[str, Any]:
    inp = task.inputs
    Vd, t_end = inp["Vd"], inp["t_end"]
    t = res["time"]
    V = res["V_L"]
    last = t >= (t[-1] - 1.0) if len(t) else np.zeros(0, bool)
    v_late = float(np.mean(V[last])) if np.any(last) else math.nan
    progress = (met["x_end"] - inp["x0"]) if met["x_end"] is not None else None
    flipped = bool(met["flipped"])
    ran_out = met["end_reason"] in ("t_end", "end_of_terrain")
    stalled = (not flipped) and math.isfinite(v_late) and abs(v_late) < STALL_FRACTION * abs(Vd)
    reached = (not flipped) and ran_out and progress is not None and \
        np.sign(Vd) * progress >= REACH_FRACTION * abs(ideal_distance(Vd, t_end, inp["Kp"]))
    m = float(task.base.plant.get("m", 120.0))
    g = float(task.base.plant.get("g", 9.8))
    n_mins = [v for v in (met["N1_min"], met["N2_min"]) if v is not None]
    n_min = min(n_mins) if n_mins else None
    return {
        "success": bool(reached and not stalled),
        "reached_end": bool(reached),
        "stalled": bool(stalled),
        "contact_lost": met["t_first_contact_loss"] is not None
        or (n_min is not None and n_min <= 0.0),
        "progress": progress,
        "energy_per_m": (met["E"] / abs(progress))
        if (met["E"] is not None and progress and abs(progress) > 0.1)
        else None,
        "slip_time_fraction": met["slip_fraction"],
        "N_min": n_min,
        "N_margin": (n_min / (0.5 * m * g)) if n_min is not None else None,
    }


def _run_native(task: RunTask, scen: Scenario) -> tuple[Any, dict[str, Any]]:
    """The run on this thread's ``her-hil --batch`` process: the signals the metrics read, and the
    metrics."""
    from ..metrics import SIGNALS
    from ..native.batch import batch

    # Like the Python path (our master at every step, Gauss-Seidel), whatever the base's master
    # options.
    scen = scen.with_overrides(coupling="gauss-seidel", controller_period=None, delay=0)
    hil = batch(task.hil).run(scen, task.controller, fmu=task.fmu, control_fmu=task.control_fmu,
                              record=SIGNALS, timing=False)
    return hil.result, hil.metrics


def run_task(task: RunTask) -> dict[str, Any]:
    """Run one task in this process and return its table row.

    A run that cannot start (e.g. no static equilibrium on a generated terrain) gives a row with its
    ``error`` and ``success`` False; the sweep goes on.

    Parameters
    ----------
    task : RunTask
        From :func:`plan`.

    Returns
    -------
    dict
        Every column of :data:`COLUMNS`, plus ``wall_s``.
    """
    from ..master import run as master_run
    from ..metrics import metrics
    from ..noise import NoisyMeasurements
    from ..plant import Plant
    from ..simulate import make_controller

    wall0 = time.perf_counter()
    row: dict[str, Any] = {c: None for c in COLUMNS}
    row.update({"run_id": task.run_id, "key": task.key, "controller": task.controller,
                **task.inputs})
    try:
        scen = _scenario_for(task)
        if task.controller in NATIVE:
            res, met = _run_native(task, scen)
            row.update({METRIC_RENAME.get(k, k): met[k] for k in metric_keys()})
            row.update(_derived(task, res, met))
            row["wall_s"] = time.perf_counter() - wall0
            return row
        ctrl = make_controller(task.controller, scen.Vd, scen.control)
        inp = task.inputs
        if inp["noise_gamma"] > 0 or inp["noise_xi"] > 0:
            ctrl = NoisyMeasurements(ctrl, inp["noise_gamma"], inp["noise_xi"],
                                     seed=int(task.key, 16))
        meta = {"scenario": scen.id, "controller": task.controller, "Vd": scen.Vd, "h": scen.h,
                "t_end": scen.t_end}
        with Plant(scen.fmu_parameters(), fmu=Path(task.fmu) if task.fmu else None,
                   instance_name=f"sweep-{task.run_id}") as plant:
            res = master_run(plant, ctrl, scen.t_end, scen.h, meta=meta)
        met = metrics(res, scen.Vd)
        row.update({METRIC_RENAME.get(k, k): met[k] for k in metric_keys()})
        row.update(_derived(task, res, met))
    except (HerError, ValueError, OSError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        row.update({"error": f"{type(exc).__name__}: {first}", "success": False,
                    "reached_end": False,
                    "stalled": False, "flipped": False, "contact_lost": False})
    row["wall_s"] = time.perf_counter() - wall0
    return row
