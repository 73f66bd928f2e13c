"""The sweep spec: parsing and checking a TOML spec (the format is in docs/sweeps.md) into a
:class:`SweepSpec`, the axes (:data:`AXES`) and the table's columns (:data:`COLUMNS`).
"""

from __future__ import annotations

import math
import tomllib
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from ..errors import ScenarioError
from ..names import STUDIES
from ..scenarios import BUILTIN, CONTROLLERS, RUNNABLE_CONTROLLERS, Scenario, load_toml

#: Default parent of a sweep's output folder, under the current folder.
DEFAULT_OUT = Path("build") / "sweeps"

#: Sweeps larger than this are refused (a typo in a range, most likely).
MAX_RUNS = 1_000_000


def _int_ge0(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def _real(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


# name -> (check, requirement in words, unit)
AXIS_CHECKS: dict[str, tuple[Callable[[Any], bool], str, str]] = {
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
AXES = tuple(AXIS_CHECKS)


_INT_AXES = {"terrain_seed"}


_DERIVED = ("success", "reached_end", "stalled", "contact_lost", "progress", "energy_per_m",
            "slip_time_fraction", "N_min", "N_margin")


_TOP_KEYS = {"name", "description", "base", "controllers", "seed", "samples", "patch", "axes",
             "random"}


#: Metric keys renamed in the table where they would clash with an axis (``t_end``: when the run
#: stopped).
METRIC_RENAME = {"t_end": "t_stop"}


def metric_keys() -> tuple[str, ...]:
    """The metric columns of the table.

    Returns
    -------
    tuple of str
        :data:`her_cosim.metrics.METRIC_KEYS` without ``wall_s``.
    """
    from ..metrics import METRIC_KEYS

    return tuple(k for k in METRIC_KEYS if k != "wall_s")


#: Columns of ``runs.csv``.
#: Axes the native loop (her-hil, controllers ``drtc-native``/``tvc-native``) cannot express:
#: measurement noise is added in Python between the plant and the controller.
NATIVE_REFUSED = ("noise_gamma", "noise_xi")

COLUMNS = ("run_id", "key", "controller", *AXES, *_DERIVED,
           *(METRIC_RENAME.get(k, k) for k in metric_keys()),
           "error")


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
        Controllers to run at each point: ``drtc``, ``tvc`` (Python, in our master) or
        ``drtc-native``, ``tvc-native`` (the C++ laws on the native loop her-hil).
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
        """Number of runs: controllers times the product of the dimensions' lengths."""
        return len(self.controllers) * math.prod(len(d) for d in self.dimensions)


def _draw(where: str, desc: Mapping[str, Any], rng: np.random.Generator, n: int) -> list[Any]:
    """``n`` draws from a distribution table (uniform / normal / integers / choice)."""
    kinds = [k for k in ("uniform", "normal", "integers", "choice") if k in desc]
    if len(kinds) != 1:
        raise ScenarioError(f"{where}: a random axis needs exactly one of uniform, normal, "
                            "integers, choice")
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
        raise ScenarioError(f"{where}: integers = [low, high] needs integers with high > low (high "
                            "excluded)")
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
                raise ScenarioError(f"{where}: linspace must be [start, stop, count] with count >= "
                                    "1")
            return np.linspace(arg[0], arg[1], arg[2]).tolist()
        if "n" in value:
            n = value["n"]
            if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
                raise ScenarioError(f"{where}: n must be an integer >= 1")
            rng = np.random.default_rng([seed, zlib.crc32(name.encode())])
            return _draw(where, {k: v for k, v in value.items() if k != "n"}, rng, n)
        raise ScenarioError(
            f"{where}: expected a value, a list, {{start, stop[, step]}}, {{linspace = [a, b, n]}} "
            f"or a random draw {{uniform|normal|integers|choice = ..., n = N}}, got {value!r}")
    return [value]


def _check_value(where: str, name: str, v: Any) -> Any:
    check, words, _unit = AXIS_CHECKS[name]
    if name in _INT_AXES and isinstance(v, float) and v.is_integer():
        v = int(v)
    if not check(v):
        raise ScenarioError(f"{where}: {name} must be {words}, got {v!r}")
    return v if name in _INT_AXES else float(v)


def _check_native(where: str, controllers: Any, dimensions: Any) -> None:
    native = [c for c in controllers if c not in CONTROLLERS]
    noisy = [a for a in NATIVE_REFUSED if any(v.get(a, 0) for d in dimensions for v in d)]
    if native and noisy:
        raise ScenarioError(f"{where}: {', '.join(native)} run on the native loop her-hil, which "
                            f"has no measurement noise: axis {', '.join(noisy)} needs the Python "
                            f"controllers ({', '.join(CONTROLLERS)})")


def on_native(spec: SweepSpec) -> SweepSpec:
    """``spec`` with ``drtc``/``tvc`` replaced by ``drtc-native``/``tvc-native`` (the same laws in
    C++ on her-hil: the same table, faster).

    Raises
    ------
    ScenarioError
        The spec has a measurement-noise axis, which the native loop cannot express.

    Parameters
    ----------
    spec : SweepSpec
        A parsed spec.

    Returns
    -------
    SweepSpec
        The spec on the native controllers.
    """
    from dataclasses import replace

    controllers = tuple(c if c not in CONTROLLERS else f"{c}-native" for c in spec.controllers)
    _check_native(str(spec.path or spec.name), controllers, spec.dimensions)
    return replace(spec, controllers=controllers)


def load_spec(path: str | Path | None = None, text: str | None = None) -> SweepSpec:
    """Read and check a sweep spec (the format: docs/sweeps.md).

    Parameters
    ----------
    path : str or Path, optional
        The TOML file; relative paths in it are relative to its folder. A bare name that is no
        file is a built-in study (``studies/NAME.toml``: ``mu_mismatch``, ``rough_terrains``).
    text : str, optional
        The TOML text instead of a file (relative paths from the working directory).

    Returns
    -------
    SweepSpec
        The parsed spec.

    Raises
    ------
    ScenarioError
        With one line naming the file, the key and what is wrong.
    """
    if text is None:
        if path is None:
            raise ScenarioError("load_spec needs a path or a text")
        path = Path(path)
        study = STUDIES / f"{path}.toml"
        if not path.exists() and path.name == str(path) and not path.suffix and study.is_file():
            path = study
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            names = ", ".join(sorted(p.stem for p in STUDIES.glob("*.toml")))
            raise ScenarioError(f"sweep spec {str(path)!r} not found (built-in studies by name: "
                                f"{names})") from None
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
    bad_name = not isinstance(name, str) or not name or any(c in name for c in "/\\")
    if bad_name or name.startswith("."):
        raise ScenarioError(f"{where}: name must be a non-empty string usable as a folder name, "
                            f"got {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError(f"{where}: description must be a string")
    base_name = data.get("base", "flat")
    if not isinstance(base_name, str):
        raise ScenarioError(f"{where}: base must be a built-in scenario id ({', '.join(BUILTIN)}) "
                            "or a .toml path")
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
            or any(c not in RUNNABLE_CONTROLLERS for c in controllers)
            or len(set(controllers)) != len(controllers)):
        raise ScenarioError(f"{where}: controllers must be a non-empty list of distinct names "
                            "among "
                            f"{', '.join(RUNNABLE_CONTROLLERS)}, got {controllers!r}")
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
            raise ScenarioError(f"{where}: patch must be [x_start, x_end] in m with x_end > "
                                f"x_start, got {patch!r}")
        patch = (float(patch[0]), float(patch[1]))

    axes = data.get("axes", {})
    rand = data.get("random", {})
    for key, tbl in (("axes", axes), ("random", rand)):
        if not isinstance(tbl, dict):
            raise ScenarioError(f"{where}: [{key}] must be a table of axis = values")
    dimensions: list[tuple[dict[str, Any], ...]] = []
    seen: dict[str, str] = {}

    def claim(axis: str, by: str) -> None:
        if axis not in AXIS_CHECKS:
            raise ScenarioError(
                f"{where}: unknown axis {axis!r} in {by} (known: {', '.join(AXES)})")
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
            dimensions.append(tuple({a: _check_value(loc, a, v[a]) for a in AXES if a in v}
                                    for v in value))
            continue
        claim(key, "[axes]")
        dimensions.append(tuple({key: _check_value(loc, key, v)}
                                for v in _axis_values(loc, key, value, seed)))
    if rand:
        if samples < 1:
            raise ScenarioError(f"{where}: [random] needs samples = N >= 1")
        rng = np.random.default_rng([seed, 0x5EED])
        draws: dict[str, list[Any]] = {}
        for key in sorted(rand, key=lambda k: (AXES.index(k) if k in AXIS_CHECKS else -1, k)):
            claim(key, "[random]")
            desc = rand[key]
            if not isinstance(desc, dict) or "n" in desc:
                raise ScenarioError(f"{where}: [random] {key} must be a distribution table without "
                                    "n "
                                    f"(uniform|normal|integers|choice = ...)")
            draws[key] = [_check_value(f"{where}: [random] {key}", key, v)
                          for v in _draw(f"{where}: [random] {key}", desc, rng, samples)]
        dimensions.append(tuple({k: draws[k][i] for k in draws} for i in range(samples)))
    elif samples:
        raise ScenarioError(f"{where}: samples = {samples} but there is no [random] table")
    _check_native(where, controllers, dimensions)
    if "patch_mu" in seen and patch is None:
        raise ScenarioError(f"{where}: axis patch_mu needs patch = [x_start, x_end]")
    # Sort the dimensions by their first axis so that the enumeration does not depend on the file's
    # order.
    dimensions.sort(key=lambda d: min(AXES.index(a) for a in d[0]))
    spec = SweepSpec(name=name, description=description, base=base, controllers=tuple(controllers),
                     seed=seed,
                     dimensions=tuple(dimensions), patch=patch, path=Path(path) if path is not None
                     else None,
                     text=text)
    if spec.n_runs > MAX_RUNS:
        raise ScenarioError(
            f"{where}: {spec.n_runs} runs is more than {MAX_RUNS}; check the ranges")
    return spec
