"""Parameter sweeps and Monte Carlo studies: many co-simulation runs on a ``concurrent.futures`` executor.

A sweep spec (TOML) names a base scenario, the controllers and the axes; every combination of the axes
is one run per controller::

    name = "rough-terrains"              # default: the file name
    description = "200 rough terrains at three speeds"
    base = "rough"                       # built-in scenario id, or a scenario .toml (relative to this file)
    controllers = ["drtc", "tvc"]        # default: both
    seed = 0                             # seeds the random draws and the measurement noise
    samples = 0                          # Monte Carlo: joint draws of the [random] axes (crossed with [axes])
    patch = [2.0, 3.0]                   # x range (m) where ``patch_mu`` applies (a slippery patch)

    [axes]                               # Cartesian product; each value is one of:
    terrain_seed = {start = 0, stop = 200}          # a range (stop excluded; ``step`` optional)
    terrain_amplitude = 0.2                         # a scalar (a constant)
    mu_true = [0.3, 0.5, 0.8]                       # a list
    sf = {linspace = [1.0, 1.5, 3]}                 # start, stop, count
    mass_error = {uniform = [-0.1, 0.1], n = 8}     # n seeded draws (also ``normal = [mean, std]``,
                                                    #   ``integers = [low, high]``, ``choice = [...]``)
    speed = [{Vd = 0.5, t_end = 8.0}, {Vd = 2.0, t_end = 5.0}]   # a group: axes that change together

    [random]                             # with samples = N: N joint draws, same forms without ``n``
    noise_gamma = {uniform = [0.0, 0.02]}

The axes (:data:`AXES`; a run's table row holds all of them, with the base scenario's value where a spec
does not set one):

- ``terrain_seed``, ``terrain_amplitude`` (m): a rough terrain ``her_cosim.terrain.rough_profile(seed,
  amplitude)`` generated into ``OUT/terrains/`` (the base terrain when no seed is given);
- ``Vd`` (m/s), ``t_end`` (s), ``h`` (master step, s), ``x0`` (m): the scenario;
- ``mu_true``: the plant's friction; ``patch_mu``: the plant's friction on ``patch`` (a ``mu`` column in
  the terrain table); the controller does not see either;
- ``mu_est``, ``sf``, ``Kp`` (1/s): the controller's friction estimate, safety factor and speed gain;
- ``mass_error``, ``inertia_error``, ``stiffness_error``: relative error of the controller's m, I, K
  (controller value = plant value x (1 + error));
- ``noise_gamma`` (rad), ``noise_xi`` (m): standard deviations of the measurement noise on γ_i, ξ_i
  (:class:`her_cosim.noise.NoisyMeasurements`, seeded per run).

Output folder ``OUT`` (default ``build/sweeps/NAME``): ``runs.jsonl`` (one line per finished run, appended
as runs finish: an interrupted sweep resumes without redoing them), ``runs.csv`` (the table, one row
per run sorted by run id, the same whatever the executor and worker count), ``README.md`` with figures,
``spec.toml`` (a copy) and ``terrains/``. A run is identified by a hash of its inputs (``key``), so a
spec can also be extended and re-run: only the new runs are computed.

Derived columns (besides the ``her-cosim run --json`` metrics, :data:`her_cosim.metrics.METRIC_KEYS`
without ``wall_s``, and with ``t_end`` renamed ``t_stop``: when the run stopped): ``reached_end`` (not
flipped, not stopped early, and covered at least :data:`REACH_FRACTION` of :func:`ideal_distance`, the
distance of a perfect speed loop from rest), ``stalled`` (mean V_L over the last second below
:data:`STALL_FRACTION` ``Vd``), ``success`` (reached the end and did not stall), ``contact_lost`` (a
wheel left the ground, or carried no load, at some time), ``progress`` (x_end - x0, m),
``energy_per_m`` (J/m), ``slip_time_fraction``, ``N_min`` (least normal force over both wheels, N) and
``N_margin`` (``N_min`` over the static load per wheel m g / 2).
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import hashlib
import json
import math
import multiprocessing
import os
import sys
import time
import tomllib
import zlib
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from .errors import HerError, ScenarioError
from .scenarios import BUILTIN, CONTROLLERS, Scenario, Terrain, load_toml

__all__ = ["AXES", "SweepSpec", "RunTask", "SweepResult", "load_spec", "plan", "run_task", "run_sweep",
           "read_rows", "write_report", "write_studies_report", "COLUMNS"]

_ROOT = Path(__file__).resolve().parent.parent
#: Default parent of a sweep's output folder.
DEFAULT_OUT = _ROOT / "build" / "sweeps"
#: A run "reached the end" when it covered at least this fraction of :func:`ideal_distance`.
REACH_FRACTION = 0.8
#: A run "stalled" when its mean V_L over the last second is below this fraction of Vd.
STALL_FRACTION = 0.25
#: Sweeps larger than this are refused (a typo in a range, most likely).
MAX_RUNS = 1_000_000


def _int_ge0(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def _real(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


# name -> (check, requirement in words, unit)
_CHECKS: dict[str, tuple[Callable[[Any], bool], str, str]] = {
    "terrain_seed": (_int_ge0, "an integer >= 0", ""),
    "terrain_amplitude": (lambda v: _real(v) and v >= 0, "a finite number >= 0", "m"),
    "Vd": (_real, "a finite number", "m/s"),
    "t_end": (lambda v: _real(v) and v > 0, "a finite number > 0", "s"),
    "h": (lambda v: _real(v) and v > 0, "a finite number > 0", "s"),
    "x0": (_real, "a finite number", "m"),
    "mu_true": (lambda v: _real(v) and v > 0, "a finite number > 0", ""),
    "patch_mu": (lambda v: _real(v) and v > 0, "a finite number > 0", ""),
    "mu_est": (lambda v: _real(v) and v > 0, "a finite number > 0", ""),
    "sf": (lambda v: _real(v) and v > 0, "a finite number > 0", ""),
    "Kp": (lambda v: _real(v) and v >= 0, "a finite number >= 0", "1/s"),
    "mass_error": (lambda v: _real(v) and v > -1, "a finite number > -1", ""),
    "inertia_error": (lambda v: _real(v) and v > -1, "a finite number > -1", ""),
    "stiffness_error": (lambda v: _real(v) and v > -1, "a finite number > -1", ""),
    "noise_gamma": (lambda v: _real(v) and v >= 0, "a finite number >= 0", "rad"),
    "noise_xi": (lambda v: _real(v) and v >= 0, "a finite number >= 0", "m"),
}
#: Every axis a spec may set, in the order of the table's columns and of the run enumeration.
AXES = tuple(_CHECKS)
_INT_AXES = {"terrain_seed"}
_DERIVED = ("success", "reached_end", "stalled", "contact_lost", "progress", "energy_per_m",
            "slip_time_fraction", "N_min", "N_margin")
_TOP_KEYS = {"name", "description", "base", "controllers", "seed", "samples", "patch", "axes", "random"}


#: Metric keys renamed in the table where they would clash with an axis (``t_end``: when the run stopped).
_METRIC_RENAME = {"t_end": "t_stop"}


def _metric_keys() -> tuple[str, ...]:
    from .metrics import METRIC_KEYS

    return tuple(k for k in METRIC_KEYS if k != "wall_s")


#: Columns of ``runs.csv``.
COLUMNS = ("run_id", "key", "controller", *AXES, *_DERIVED, *(_METRIC_RENAME.get(k, k) for k in _metric_keys()),
           "error")


# ---- spec ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep spec (see the module docstring for the file format).

    Attributes
    ----------
    name, description : str
        Label and one-line description.
    path : Path | None
        The spec file, if any (relative paths in it are taken from its folder).
    base : Scenario
        The scenario every run starts from.
    controllers : tuple[str, ...]
        Controllers to run at each point.
    seed : int
        Seeds the random draws and the per-run measurement noise.
    dimensions : tuple
        One tuple of assignments (``{axis: value}``) per product dimension, drawn and validated.
    patch : tuple[float, float] | None
        x range (m) of the ``patch_mu`` stretch.
    text : str
        The spec as written (copied to ``OUT/spec.toml``).
    """

    name: str
    description: str
    base: Scenario
    controllers: tuple[str, ...]
    seed: int = 0
    dimensions: tuple[tuple[dict[str, Any], ...], ...] = ()
    patch: tuple[float, float] | None = None
    path: Path | None = None
    text: str = ""

    @property
    def n_runs(self) -> int:
        return len(self.controllers) * math.prod(len(d) for d in self.dimensions)


def _draw(where: str, desc: Mapping[str, Any], rng: np.random.Generator, n: int) -> list[Any]:
    """``n`` draws from a distribution table (uniform / normal / integers / choice)."""
    kinds = [k for k in ("uniform", "normal", "integers", "choice") if k in desc]
    if len(kinds) != 1:
        raise ScenarioError(f"{where}: a random axis needs exactly one of uniform, normal, integers, choice")
    kind = kinds[0]
    arg = desc[kind]
    if kind == "choice":
        if not isinstance(arg, list) or not arg:
            raise ScenarioError(f"{where}: choice must be a non-empty list")
        return [arg[int(i)] for i in rng.integers(0, len(arg), n)]
    if not (isinstance(arg, list) and len(arg) == 2 and all(_real(v) for v in arg)):
        raise ScenarioError(f"{where}: {kind} must be a list of two finite numbers")
    a, b = float(arg[0]), float(arg[1])
    if kind == "uniform":
        if not b >= a:
            raise ScenarioError(f"{where}: uniform = [low, high] needs high >= low")
        return rng.uniform(a, b, n).tolist()
    if kind == "normal":
        if not b >= 0:
            raise ScenarioError(f"{where}: normal = [mean, std] needs std >= 0")
        return rng.normal(a, b, n).tolist()
    if not (float(a).is_integer() and float(b).is_integer() and b > a):
        raise ScenarioError(f"{where}: integers = [low, high] needs integers with high > low (high excluded)")
    return [int(v) for v in rng.integers(int(a), int(b), n)]


def _axis_values(where: str, name: str, value: Any, seed: int) -> list[Any]:
    """The list of values of one axis from its spec form (scalar, list, range, linspace, draw)."""
    if isinstance(value, list):
        if not value:
            raise ScenarioError(f"{where}: the list of values is empty")
        return list(value)
    if isinstance(value, dict):
        keys = set(value)
        if keys <= {"start", "stop", "step"} and {"start", "stop"} <= keys:
            start, stop, step = value["start"], value["stop"], value.get("step", 1)
            if not all(_real(v) for v in (start, stop, step)) or step == 0:
                raise ScenarioError(f"{where}: range needs finite start, stop and a non-zero step")
            if all(isinstance(v, int) for v in (start, stop, step)):
                out: list[Any] = list(range(start, stop, step))
            else:
                n = int(math.floor((stop - start) / step - 1e-9)) + 1
                out = [start + k * step for k in range(max(n, 0))]
            if not out:
                raise ScenarioError(f"{where}: range {start}..{stop} (step {step}) is empty")
            return out
        if keys == {"linspace"}:
            arg = value["linspace"]
            if not (isinstance(arg, list) and len(arg) == 3 and _real(arg[0]) and _real(arg[1])
                    and isinstance(arg[2], int) and not isinstance(arg[2], bool) and arg[2] >= 1):
                raise ScenarioError(f"{where}: linspace must be [start, stop, count] with count >= 1")
            return np.linspace(arg[0], arg[1], arg[2]).tolist()
        if "n" in value:
            n = value["n"]
            if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
                raise ScenarioError(f"{where}: n must be an integer >= 1")
            rng = np.random.default_rng([seed, zlib.crc32(name.encode())])
            return _draw(where, {k: v for k, v in value.items() if k != "n"}, rng, n)
        raise ScenarioError(f"{where}: expected a value, a list, {{start, stop[, step]}}, {{linspace = [a, b, n]}} "
                            f"or a random draw {{uniform|normal|integers|choice = ..., n = N}}, got {value!r}")
    return [value]


def _check_value(where: str, name: str, v: Any) -> Any:
    check, words, _unit = _CHECKS[name]
    if name in _INT_AXES and isinstance(v, float) and v.is_integer():
        v = int(v)
    if not check(v):
        raise ScenarioError(f"{where}: {name} must be {words}, got {v!r}")
    return v if name in _INT_AXES else float(v)


def load_spec(path: str | Path | None = None, text: str | None = None) -> SweepSpec:
    """Read and check a sweep spec from a TOML file (or from ``text``, with relative paths from cwd).

    Raises
    ------
    ScenarioError
        With one line naming the file, the key and what is wrong.
    """
    if text is None:
        if path is None:
            raise ScenarioError("load_spec needs a path or a text")
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise ScenarioError(f"sweep spec {str(path)!r} not found") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"sweep spec {str(path)!r} cannot be read: {exc}") from None
    where = str(path) if path is not None else "sweep spec"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where} is not valid TOML: {exc}") from None
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {', '.join(sorted(unknown))} "
                            f"(allowed: {', '.join(sorted(_TOP_KEYS))})")
    folder = Path(path).parent if path is not None else Path.cwd()
    name = data.get("name", Path(path).stem if path is not None else "sweep")
    if not isinstance(name, str) or not name or any(c in name for c in "/\\") or name.startswith("."):
        raise ScenarioError(f"{where}: name must be a non-empty string usable as a folder name, got {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError(f"{where}: description must be a string")
    base_name = data.get("base", "flat")
    if not isinstance(base_name, str):
        raise ScenarioError(f"{where}: base must be a built-in scenario id ({', '.join(BUILTIN)}) or a .toml path")
    if base_name in BUILTIN:
        base = BUILTIN[base_name]
    else:
        bpath = Path(base_name) if Path(base_name).is_absolute() else folder / base_name
        if bpath.suffix != ".toml" and not bpath.exists():
            raise ScenarioError(f"{where}: base {base_name!r} is neither a built-in scenario "
                                f"({', '.join(BUILTIN)}) nor a scenario file")
        base = load_toml(bpath)
    controllers = data.get("controllers", list(CONTROLLERS))
    if isinstance(controllers, str):
        controllers = [controllers]
    if (not isinstance(controllers, list) or not controllers
            or any(c not in CONTROLLERS for c in controllers) or len(set(controllers)) != len(controllers)):
        raise ScenarioError(f"{where}: controllers must be a non-empty list of distinct names among "
                            f"{', '.join(CONTROLLERS)}, got {controllers!r}")
    seed = data.get("seed", 0)
    if not _int_ge0(seed):
        raise ScenarioError(f"{where}: seed must be an integer >= 0, got {seed!r}")
    samples = data.get("samples", 0)
    if not _int_ge0(samples):
        raise ScenarioError(f"{where}: samples must be an integer >= 0, got {samples!r}")
    patch = data.get("patch")
    if patch is not None:
        if not (isinstance(patch, list) and len(patch) == 2 and all(_real(v) for v in patch)
                and patch[1] > patch[0]):
            raise ScenarioError(f"{where}: patch must be [x_start, x_end] in m with x_end > x_start, got {patch!r}")
        patch = (float(patch[0]), float(patch[1]))

    axes = data.get("axes", {})
    rand = data.get("random", {})
    for key, tbl in (("axes", axes), ("random", rand)):
        if not isinstance(tbl, dict):
            raise ScenarioError(f"{where}: [{key}] must be a table of axis = values")
    dimensions: list[tuple[dict[str, Any], ...]] = []
    seen: dict[str, str] = {}

    def claim(axis: str, by: str) -> None:
        if axis not in _CHECKS:
            raise ScenarioError(f"{where}: unknown axis {axis!r} in {by} (known: {', '.join(AXES)})")
        if axis in seen:
            raise ScenarioError(f"{where}: axis {axis!r} is set twice ({seen[axis]} and {by})")
        seen[axis] = by

    for key, value in axes.items():
        loc = f"{where}: [axes] {key}"
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):  # a group
            names = set(value[0])
            if any(set(v) != names for v in value) or not names:
                raise ScenarioError(f"{loc}: every table of a group must set the same axes")
            for a in sorted(names, key=AXES.index if names <= set(AXES) else str):
                claim(a, f"group {key!r}")
            dimensions.append(tuple({a: _check_value(loc, a, v[a]) for a in AXES if a in v} for v in value))
            continue
        claim(key, "[axes]")
        dimensions.append(tuple({key: _check_value(loc, key, v)} for v in _axis_values(loc, key, value, seed)))
    if rand:
        if samples < 1:
            raise ScenarioError(f"{where}: [random] needs samples = N >= 1")
        rng = np.random.default_rng([seed, 0x5EED])
        draws: dict[str, list[Any]] = {}
        for key in sorted(rand, key=lambda k: (AXES.index(k) if k in _CHECKS else -1, k)):
            claim(key, "[random]")
            desc = rand[key]
            if not isinstance(desc, dict) or "n" in desc:
                raise ScenarioError(f"{where}: [random] {key} must be a distribution table without n "
                                    f"(uniform|normal|integers|choice = ...)")
            draws[key] = [_check_value(f"{where}: [random] {key}", key, v)
                          for v in _draw(f"{where}: [random] {key}", desc, rng, samples)]
        dimensions.append(tuple({k: draws[k][i] for k in draws} for i in range(samples)))
    elif samples:
        raise ScenarioError(f"{where}: samples = {samples} but there is no [random] table")
    if "patch_mu" in seen and patch is None:
        raise ScenarioError(f"{where}: axis patch_mu needs patch = [x_start, x_end]")
    # Sort the dimensions by their first axis so that the enumeration does not depend on the file's order.
    dimensions.sort(key=lambda d: min(AXES.index(a) for a in d[0]))
    spec = SweepSpec(name=name, description=description, base=base, controllers=tuple(controllers), seed=seed,
                     dimensions=tuple(dimensions), patch=patch, path=Path(path) if path is not None else None,
                     text=text)
    if spec.n_runs > MAX_RUNS:
        raise ScenarioError(f"{where}: {spec.n_runs} runs is more than {MAX_RUNS}; check the ranges")
    return spec


# ---- plan ------------------------------------------------------------------------------------------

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
        ``"drtc"`` or ``"tvc"``.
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
    """

    run_id: str
    key: str
    controller: str
    inputs: dict[str, Any]
    base: Scenario
    patch: tuple[float, float] | None
    terrain_dir: str
    fmu: str | None = None


def _defaults(base: Scenario) -> dict[str, Any]:
    from controllers.params import RobotModel

    nominal = RobotModel()
    return {
        "terrain_seed": None, "terrain_amplitude": 0.2, "Vd": float(base.Vd), "t_end": float(base.t_end),
        "h": float(base.h), "x0": float(base.x0), "mu_true": float(base.plant.get("mu", 0.5)), "patch_mu": None,
        "mu_est": float(base.control.get("mu", nominal.mu)), "sf": float(base.control.get("sf", nominal.sf)),
        "Kp": float(base.control.get("Kp", nominal.Kp)), "mass_error": 0.0, "inertia_error": 0.0,
        "stiffness_error": 0.0, "noise_gamma": 0.0, "noise_xi": 0.0,
    }


def _run_key(spec: SweepSpec, controller: str, inputs: Mapping[str, Any]) -> str:
    ident = {"base": _scenario_ident(spec.base), "controller": controller, "inputs": dict(inputs),
             "patch": spec.patch, "seed": spec.seed}
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:16]


def _scenario_ident(s: Scenario) -> dict[str, Any]:
    t = s.terrain
    terrain = {"kind": t.kind, "slope": t.slope, "amplitude": t.amplitude, "wavelength": t.wavelength,
               "phase": t.phase, "file": Path(t.file).name, "x_min": t.x_min, "x_max": t.x_max}
    return {"id": s.id, "terrain": terrain, "plant": dict(s.plant), "control": dict(s.control)}


def plan(spec: SweepSpec, terrain_dir: str | Path = "", fmu: str | Path | None = None) -> list[RunTask]:
    """Every run of ``spec``, in enumeration order (product of the dimensions, controllers innermost)."""
    defaults = _defaults(spec.base)
    tasks: list[RunTask] = []
    width = max(5, len(str(spec.n_runs - 1)))
    for combo in product(*spec.dimensions):
        inputs = dict(defaults)
        for assignment in combo:
            inputs.update(assignment)
        if inputs["terrain_seed"] is None and "terrain_amplitude" not in {a for d in combo for a in d}:
            inputs["terrain_amplitude"] = None  # the base terrain: no amplitude to speak of
        elif inputs["terrain_seed"] is None:
            inputs["terrain_seed"] = 6  # an amplitude alone scales the paper's terrain
        for c in spec.controllers:
            tasks.append(RunTask(run_id=f"{len(tasks):0{width}d}", key=_run_key(spec, c, inputs), controller=c,
                                 inputs=dict(inputs), base=spec.base, patch=spec.patch,
                                 terrain_dir=str(terrain_dir), fmu=str(fmu) if fmu else None))
    return tasks


# ---- one run ---------------------------------------------------------------------------------------

def _terrain_xy(t: Terrain) -> tuple[np.ndarray, np.ndarray]:
    """Samples of a scenario terrain (table, slope or sine) at the FMU's default 5 mm spacing."""
    from .terrain import ROUGH_TABLE, read_table

    if t.kind == "table":
        f = Path(t.file)
        return read_table(f if f.is_absolute() else ROUGH_TABLE.parent / f)
    n = int(round((t.x_max - t.x_min) / 0.005)) + 1
    x = t.x_min + np.arange(n) * 0.005
    y = t.slope * x
    if t.kind == "sine":
        y = y + t.amplitude * np.sin(2.0 * math.pi * x / t.wavelength + t.phase)
    return x, y


def _terrain_for(task: RunTask) -> Terrain:
    """The run's terrain: the base one, or a generated table (rough seed, friction patch) in terrain_dir."""
    from .terrain import friction_patches, rough_profile, write_table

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
    control = {"mu": inp["mu_est"], "sf": inp["sf"], "Kp": inp["Kp"], "m": m * (1.0 + inp["mass_error"]),
               "I": inertia * (1.0 + inp["inertia_error"]), "K": stiffness * (1.0 + inp["stiffness_error"])}
    return base.with_overrides(terrain=_terrain_for(task), Vd=inp["Vd"], t_end=inp["t_end"], h=inp["h"],
                               x0=inp["x0"], plant={"mu": inp["mu_true"]}, control=control,
                               controller=task.controller)


def ideal_distance(Vd: float, t_end: float, Kp: float) -> float:
    """Distance (m) covered from rest in ``t_end`` by a perfect speed loop ``dV/dt = Kp (Vd - V)``."""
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
        "contact_lost": met["t_first_contact_loss"] is not None or (n_min is not None and n_min <= 0.0),
        "progress": progress,
        "energy_per_m": (met["E"] / abs(progress)) if (met["E"] is not None and progress and abs(progress) > 0.1)
        else None,
        "slip_time_fraction": met["slip_fraction"],
        "N_min": n_min,
        "N_margin": (n_min / (0.5 * m * g)) if n_min is not None else None,
    }


def run_task(task: RunTask) -> dict[str, Any]:
    """Run one task in this process and return its row (all :data:`COLUMNS`, plus ``wall_s``).

    A run that cannot start (e.g. no static equilibrium on a generated terrain) gives a row with its
    ``error`` and ``success`` False; the sweep goes on.
    """
    from .master import run as master_run
    from .metrics import metrics
    from .noise import NoisyMeasurements
    from .plant import Plant
    from .simulate import make_controller

    wall0 = time.perf_counter()
    row: dict[str, Any] = {c: None for c in COLUMNS}
    row.update({"run_id": task.run_id, "key": task.key, "controller": task.controller, **task.inputs})
    try:
        scen = _scenario_for(task)
        ctrl = make_controller(task.controller, scen.Vd, scen.control)
        inp = task.inputs
        if inp["noise_gamma"] > 0 or inp["noise_xi"] > 0:
            ctrl = NoisyMeasurements(ctrl, inp["noise_gamma"], inp["noise_xi"], seed=int(task.key, 16))
        meta = {"scenario": scen.id, "controller": task.controller, "Vd": scen.Vd, "h": scen.h, "t_end": scen.t_end}
        with Plant(scen.fmu_parameters(), fmu=Path(task.fmu) if task.fmu else None,
                   instance_name=f"sweep-{task.run_id}") as plant:
            res = master_run(plant, ctrl, scen.t_end, scen.h, meta=meta)
        met = metrics(res, scen.Vd)
        row.update({_METRIC_RENAME.get(k, k): met[k] for k in _metric_keys()})
        row.update(_derived(task, res, met))
    except (HerError, ValueError, OSError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        row.update({"error": f"{type(exc).__name__}: {first}", "success": False, "reached_end": False,
                    "stalled": False, "flipped": False, "contact_lost": False})
    row["wall_s"] = time.perf_counter() - wall0
    return row


# ---- storage ---------------------------------------------------------------------------------------

def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "True" if v else "False"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def _write_csv(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(COLUMNS)
        for r in rows:
            w.writerow([_cell(r.get(c)) for c in COLUMNS])
    os.replace(tmp, path)


def _parse_cell(v: str) -> Any:
    if v == "":
        return None
    if v in ("True", "False"):
        return v == "True"
    try:
        return int(v)
    except ValueError:
        pass
    try:
        return float(v)
    except ValueError:
        return v


def read_rows(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a ``runs.csv`` table (empty cells as None, True/False as bool, numbers as int/float)."""
    with Path(path).open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    out = [{k: _parse_cell(v) for k, v in r.items()} for r in rows]
    for r, raw in zip(out, rows):  # run ids and keys stay strings
        r["run_id"], r["key"] = raw["run_id"], raw["key"]
    return out


def _read_log(path: Path) -> dict[str, dict[str, Any]]:
    """Finished runs by key from ``runs.jsonl``; a line cut by an interruption is skipped."""
    done: dict[str, dict[str, Any]] = {}
    if not path.exists():
        return done
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict) and isinstance(row.get("key"), str):
            done[row["key"]] = row
    return done


# ---- the sweep ---------------------------------------------------------------------------------------

@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    out : Path
        The output folder.
    table, report : Path
        ``runs.csv`` and ``README.md``.
    rows : list[dict]
        The table's rows, sorted by run id.
    ran, reused : int
        Runs computed now, and runs taken from an earlier (interrupted) invocation.
    wall_s : float
        Wall time of this invocation (s), runs only.
    executor : str
        ``"processes (N workers)"`` or ``"dask.distributed (ADDRESS, N workers)"``.
    """

    out: Path
    table: Path
    report: Path
    rows: list[dict[str, Any]] = field(default_factory=list)
    ran: int = 0
    reused: int = 0
    wall_s: float = 0.0
    executor: str = ""

    @property
    def errors(self) -> int:
        return sum(1 for r in self.rows if r.get("error"))


def _make_executor(workers: int | None, scheduler: str | None, n_todo: int) -> tuple[cf.Executor, Any, str]:
    if scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise HerError("--scheduler needs dask.distributed: pip install 'her-cosim[dask]'") from None
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise HerError(f"cannot connect to the Dask scheduler at {scheduler!r}: {exc}") from None
        n = len(client.scheduler_info().get("workers", {}))
        return client.get_executor(pure=False), client, f"dask.distributed ({scheduler}, {n} workers)"
    n = workers or os.cpu_count() or 1
    if n < 1:
        raise HerError(f"--workers must be >= 1, not {workers}")
    n = max(1, min(n, n_todo))
    ctx = multiprocessing.get_context("spawn")  # no fork of a process that may hold threads or an FMU
    return cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx), None, f"processes ({n} workers)"


def run_sweep(spec: SweepSpec | str | Path, out: str | Path | None = None, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True, fmu: str | Path | None = None,
              on_result: Callable[[dict[str, Any]], None] | None = None, report: bool = True) -> SweepResult:
    """Run (or resume) a sweep and write its table and report.

    Parameters
    ----------
    spec : SweepSpec or path
        The spec, or its TOML file.
    out : path, optional
        Output folder (default ``build/sweeps/NAME``).
    workers : int, optional
        Local worker processes (default: the CPU count); ignored with ``scheduler``.
    scheduler : str, optional
        Address of a ``dask.distributed`` scheduler (``tcp://host:8786``); its workers must import
        her_cosim and reach the FMU and ``OUT/terrains`` at the same paths.
    progress : bool
        Show a tqdm progress bar with ETA on stderr.
    fmu : path, optional
        The FMU (default: :func:`her_cosim.fmu.fmu_path`, built when missing).
    on_result : callable, optional
        Called in this process with each finished row, after it is appended to ``runs.jsonl``.
    report : bool
        Write ``README.md`` and the figures.

    Returns
    -------
    SweepResult
    """
    from .fmu import fmu_path

    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec)
    out = Path(out) if out is not None else DEFAULT_OUT / spec.name
    try:
        (out / "terrains").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HerError(f"cannot create the output folder {str(out)!r}: {exc.strerror or exc}") from None
    fmu_file = Path(fmu) if fmu else fmu_path()
    tasks = plan(spec, terrain_dir=(out / "terrains").resolve(), fmu=fmu_file.resolve())
    log_path = out / "runs.jsonl"
    done = _read_log(log_path)
    # Rewrite the log without a line an interruption may have cut, so that appends start on a fresh line.
    if log_path.exists():
        tmp = log_path.with_name(log_path.name + ".tmp")
        tmp.write_text("".join(json.dumps(r) + "\n" for r in done.values()), encoding="utf-8")
        os.replace(tmp, log_path)
    (out / "spec.toml").write_text(spec.text, encoding="utf-8")
    todo = [t for t in tasks if t.key not in done]
    result = SweepResult(out=out, table=out / "runs.csv", report=out / "README.md",
                         reused=len(tasks) - len(todo))
    wall0 = time.perf_counter()
    if todo:
        executor, client, result.executor = _make_executor(workers, scheduler, len(todo))
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(tasks), initial=result.reused, desc=spec.name, unit="run", mininterval=0.5,
                       file=sys.stderr, dynamic_ncols=True)
        try:
            with log_path.open("a", encoding="utf-8") as log:
                futures = [executor.submit(run_task, t) for t in todo]
                for fut in cf.as_completed(futures):
                    row = fut.result()
                    log.write(json.dumps(row) + "\n")
                    log.flush()
                    done[row["key"]] = row
                    result.ran += 1
                    if bar is not None:
                        bar.update(1)
                    if on_result is not None:
                        on_result(row)
        except BaseException:
            for f in futures if "futures" in locals() else ():
                f.cancel()
            raise
        finally:
            if bar is not None:
                bar.close()
            executor.shutdown(wait=True)
            if client is not None:
                client.close()
    result.wall_s = time.perf_counter() - wall0
    result.rows = []
    for t in tasks:  # the plan's order is the run-id order
        r = dict(done[t.key])
        r["run_id"] = t.run_id  # an extended spec renumbers the runs
        result.rows.append(r)
    _write_csv(result.table, result.rows)
    if report:
        write_report(out, result.rows, spec, timing=result)
    return result


# ---- report ----------------------------------------------------------------------------------------

_CTRL_STYLE = {"drtc": ("tab:blue", "DRTC"), "tvc": ("tab:red", "TVC")}
#: Axes TVC does not read (it knows nothing of friction): its results are pooled over them.
_TVC_IGNORES = ("mu_est", "sf")


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def _median(vals: Iterable[Any]) -> float:
    a = [float(v) for v in vals if v is not None and math.isfinite(float(v))]
    return float(np.median(a)) if a else math.nan


def _rate(rows: Sequence[Mapping[str, Any]], key: str) -> float:
    return sum(1 for r in rows if r.get(key)) / len(rows) if rows else math.nan


def _varied(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Axes with more than one value among the rows, without those that are a function of an earlier one."""
    out: list[str] = []
    for a in AXES:
        vals = {r[a] for r in rows}
        if len(vals) < 2:
            continue
        tied = any(len({(r[b], r[a]) for r in rows}) == len({r[b] for r in rows}) == len(vals) for b in out)
        if not tied:
            out.append(a)
    return out


def _summary_table(rows: Sequence[Mapping[str, Any]], controllers: Sequence[str], by: str | None) -> list[str]:
    head = ["controller"] + ([by] if by else []) + ["runs", "success", "flipped", "stalled", "contact lost",
                                                   "E per m [J/m] (median)", "slip time (median)",
                                                   "N_min [N] (median)", "errors"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    groups = sorted({r[by] for r in rows}, key=lambda v: (v is None, v)) if by else [None]
    for c in controllers:
        for g in groups:
            sel = [r for r in rows if r["controller"] == c and (by is None or r[by] == g)]
            if not sel:
                continue
            cells = [_CTRL_STYLE.get(c, (None, c))[1]] + ([_fmt(g)] if by else []) + [
                str(len(sel)), f"{100 * _rate(sel, 'success'):.1f} %", f"{100 * _rate(sel, 'flipped'):.1f} %",
                f"{100 * _rate(sel, 'stalled'):.1f} %", f"{100 * _rate(sel, 'contact_lost'):.1f} %",
                _fmt(_median(r["energy_per_m"] for r in sel), 4), _fmt(_median(r["slip_time_fraction"] for r in sel)),
                _fmt(_median(r["N_min"] for r in sel), 4), str(sum(1 for r in sel if r.get("error")))]
            lines.append("| " + " | ".join(cells) + " |")
    return lines


def _pivot(rows: Sequence[Mapping[str, Any]], controllers: Sequence[str], a: str, b: str, key: str,
           fmt: Callable[[Sequence[Mapping[str, Any]]], str]) -> list[str]:
    """A table with one line per value of ``a`` and one column per controller and value of ``b``."""
    cols: list[tuple[str, Any]] = []
    for c in controllers:
        if c == "tvc" and b in _TVC_IGNORES:
            cols.append((c, None))
        else:
            cols += [(c, v) for v in sorted({r[b] for r in rows})]
    head = [a] + [_CTRL_STYLE.get(c, (None, c))[1] + (f" {b} = {_fmt(v)}" if v is not None else "")
                  for c, v in cols]
    lines = [f"{key}:", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for x in sorted({r[a] for r in rows}):
        cells = [_fmt(x)]
        for c, v in cols:
            sel = [r for r in rows if r["controller"] == c and r[a] == x and (v is None or r[b] == v)]
            cells.append(fmt(sel) if sel else "–")
        lines.append("| " + " | ".join(cells) + " |")
    return lines + [""]


def _plot_axis(path: Path, rows: Sequence[Mapping[str, Any]], axis: str, controllers: Sequence[str],
               lines_by: str | None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    unit = _CHECKS[axis][2]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    styles = ["-", "--", ":", "-.", (0, (5, 1, 1, 1, 1, 1))]
    markers = ["o", "s", "^", "v", "D", "P"]
    for c in controllers:
        color, label = _CTRL_STYLE.get(c, ("tab:gray", c))
        sub_vals: list[Any] = [None]
        if lines_by and not (c == "tvc" and lines_by in _TVC_IGNORES):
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
    ax1.set(xlabel=xl, ylabel="success rate [%]", ylim=(-3, 103), title="success rate\n(reached the end without stalling)")
    ax2.set(xlabel=xl, ylabel="energy per metre [J/m]",
            title="energy per metre, successful runs\n(median" + (", IQR band)" if not lines_by else ")"))
    if any(r["energy_per_m"] for r in rows):
        ax2.set_yscale("log")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    ax1.legend(fontsize=7, ncol=2 if len(ax1.lines) > 5 else 1)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_terrains(path: Path, rows: Sequence[Mapping[str, Any]], controllers: Sequence[str], by: str | None) -> None:
    """Distributions over terrains: ECDFs of energy per metre, least normal force, slip time, progress."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("energy_per_m", "energy per metre [J/m]", True), ("N_min", "least normal force N_min [N]", False),
              ("slip_time_fraction", "slip time fraction", False), ("progress", "distance covered [m]", False)]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), constrained_layout=True)
    groups = sorted({r[by] for r in rows}) if by else [None]
    styles = ["-", "--", ":", "-."]
    for ax, (key, label, logx) in zip(axes.flat, panels):
        for c in controllers:
            color, name = _CTRL_STYLE.get(c, ("tab:gray", c))
            for j, g in enumerate(groups):
                v = np.sort([float(r[key]) for r in rows if r["controller"] == c and (g is None or r[by] == g)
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
    for r in rows:
        by_inputs.setdefault(tuple(r[a] for a in AXES), {})[r["controller"]] = r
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
    lines = [f"Paired comparison over the {len(pairs)} input points run with both controllers: both succeed at "
             f"{both}, only DRTC at {only_d}, only TVC at {only_t}, neither at {len(pairs) - both - only_d - only_t}."]
    if ratios:
        lines.append(f"Where both succeed, DRTC's energy per metre is {_fmt(float(np.median(ratios)))} × TVC's "
                     f"(median of the ratios; quartiles {_fmt(float(np.percentile(ratios, 25)))}–"
                     f"{_fmt(float(np.percentile(ratios, 75)))}).")
    if nmin:
        lines.append(f"DRTC's least normal force is higher than TVC's at {sum(1 for d in nmin if d > 0)} of "
                     f"{len(nmin)} points (median difference {_fmt(float(np.median(nmin)), 4)} N).")
    return lines


def _study_body(out_fig: Path, prefix: str, rows: Sequence[Mapping[str, Any]], spec_name: str,
                controllers: Sequence[str], fig_ref: str) -> list[str]:
    """Markdown sections and figures of one sweep (figures written to ``out_fig`` as ``prefix*.png``)."""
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
        md += _pivot(rows, controllers, a, b, "Energy per metre of the successful runs (median, J/m)",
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
        _plot_terrains(out_fig / name, rows, controllers, first if first and len({r[first] for r in rows}) <= 4
                       else None)
        n_terr = len({r["terrain_seed"] for r in rows})
        md += [f"Distributions over the {n_terr} terrains (empirical CDFs; energy per metre only for runs that "
               f"covered more than 0.1 m):", "", f"![distributions over terrains]({fig_ref}{name})", ""]
    errs = [r for r in rows if r.get("error")]
    if errs:
        md += [f"{len(errs)} run(s) could not start; first: run {errs[0]['run_id']}: {errs[0]['error']}", ""]
    return md


_DEFINITIONS = [
    "Definitions: *success* = reached the end (not flipped, not stopped early, covered at least "
    f"{REACH_FRACTION:g} × the distance of a perfect speed loop from rest, Vd (t_end − (1 − e^(−Kp t_end))/Kp)) "
    f"and did not stall (mean V_L over the last second ≥ {STALL_FRACTION:g} × Vd); "
    "*contact lost* = a wheel left the ground or carried no load (N_i ≤ 0) at some time; "
    "*E per m* = energy Σ|F_i V_ci| integrated, over the distance covered; "
    "*slip time* = fraction of control steps with a wheel at its friction limit; *N_min* = "
    "least normal force over both wheels and the run.",
]


def write_report(out: str | Path, rows: Sequence[Mapping[str, Any]], spec: SweepSpec,
                 timing: SweepResult | None = None) -> Path:
    """Write ``OUT/README.md`` and its figures (``OUT/fig_*.png``) from the table's rows."""
    out = Path(out)
    for old in out.glob("fig_*.png"):
        old.unlink()
    md = [f"# Sweep {spec.name}", ""]
    if spec.description:
        md += [spec.description, ""]
    md += [f"Base scenario `{spec.base.id}` ({spec.base.description}); controllers "
           f"{', '.join(c.upper() for c in spec.controllers)}; {len(rows)} runs. Table: `runs.csv` (one row per "
           "run); spec: `spec.toml`.", ""]
    if timing is not None and timing.ran:
        md += [f"This invocation ran {timing.ran} runs in {timing.wall_s:.1f} s on {timing.executor} "
               f"({timing.reused} reused from an earlier one).", ""]
    md += _DEFINITIONS + [""]
    md += _study_body(out, "fig_", rows, spec.name, spec.controllers, "")
    path = out / "README.md"
    path.write_text("\n".join(md), encoding="utf-8")
    return path


def write_studies_report(sweep_dirs: Sequence[str | Path], out: str | Path, intro: str = "") -> Path:
    """Summarise finished sweeps in one ``OUT/README.md`` with figures ``OUT/<name>_*.png``.

    The text depends only on the tables (no wall times), so the same tables give the same report.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob("*.png"):
        old.unlink()
    md = ["# Robustness studies", ""]
    md += [intro or "Generated by `make studies` from `studies/*.toml` (the tables are in "
           "`build/studies/NAME/runs.csv`, not committed); regenerate rather than edit. Each study crosses "
           "its axes with both controllers; every run starts at rest in static equilibrium at x0 = 0 and is "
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
        md += [f"Base scenario `{spec.base.id}`, {len(rows)} runs; spec: `{spec.name}.toml`.", ""]
        md += _study_body(out, f"{spec.name}_", rows, spec.name, spec.controllers, "")
    path = out / "README.md"
    path.write_text("\n".join(md), encoding="utf-8")
    return path
