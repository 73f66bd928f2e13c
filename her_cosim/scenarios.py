"""The paper's scenarios (MODEL.md, "The paper's scenarios") and user scenarios from TOML files.

A :class:`Scenario` is plain data: the terrain, the start abscissa, the desired speed, the run
length, the master step, the controller and parameter overrides for the plant FMU and for the
controller.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Mapping

from .errors import HerError, ScenarioError
from .master import check_coupling, check_delay, check_steps, controller_steps
from .names import CONTROLLERS, PLANT_VARIANT_NAMES, RUNNABLE_CONTROLLERS
from .terrain import ROUGH_TABLE

__all__ = ["Terrain", "Scenario", "BUILTIN", "get_scenario", "load_toml", "CONTROLLERS",
           "RUNNABLE_CONTROLLERS"]



@dataclass(frozen=True)
class Terrain:
    """Terrain of a scenario: ``y = slope x + amplitude sin(2 pi x / wavelength + phase)`` or a
    table.

    Attributes
    ----------
    kind : str
        ``"slope"``, ``"sine"`` or ``"table"``.
    slope : float
        dy/dx of the linear part (1).
    amplitude, wavelength : float
        Sine amplitude and wavelength (m).
    phase : float
        Sine phase (rad).
    file : str
        CSV table ``x,y`` (m) at constant spacing; relative paths are taken from the FMU's resources
        folder (built-in tables) or from the TOML file's folder (user tables).
    x_min, x_max : float
        Sampled range of a slope or sine (m).
    """

    kind: str = "slope"
    slope: float = 0.0
    amplitude: float = 0.0
    wavelength: float = 1.0
    phase: float = 0.0
    file: str = ""
    x_min: float = -20.0
    x_max: float = 200.0

    def fmu_parameters(self) -> dict[str, Any]:
        """The FMU's ``terrain.*`` parameters for this terrain.

        Returns
        -------
        dict
            Parameter name -> value.

        Raises
        ------
        ScenarioError
            An unknown terrain kind.
        """
        kinds = {"slope": 1, "sine": 2, "table": 3}
        if self.kind not in kinds:
            raise ScenarioError(
                f"terrain kind must be one of {', '.join(kinds)}, not {self.kind!r}")
        p: dict[str, Any] = {"terrain.kind": kinds[self.kind], "terrain.slope": self.slope,
                             "terrain.x_min": self.x_min, "terrain.x_max": self.x_max}
        if self.kind == "sine":
            p.update({"terrain.amplitude": self.amplitude, "terrain.wavelength": self.wavelength,
                      "terrain.phase": self.phase})
        if self.kind == "table":
            if not self.file:
                raise ScenarioError("terrain kind 'table' needs a file")
            p["terrain.file"] = self.file
        return p


@dataclass(frozen=True)
class Scenario:
    """One co-simulation run, as data.

    Attributes
    ----------
    id : str
        Short name.
    description : str
        One line for listings and reports.
    terrain : Terrain
        The terrain profile.
    x0 : float
        Initial CM abscissa (m); the robot starts at rest in static equilibrium.
    Vd : float
        Desired longitudinal speed (m/s).
    t_end : float
        Run length (s).
    h : float
        Master (communication) step (s).
    controller : str
        Default controller, ``"drtc"`` or ``"tvc"`` (or their C++ laws ``"drtc-native"``,
        ``"tvc-native"``).
    plant : Mapping[str, Any]
        Overrides of FMU parameters by name (``m``, ``mu``, ``motor_reaction_torque``, ...).
    control : Mapping[str, Any]
        Overrides of the controller's model (``mu``, ``sf``, ``Kp``, ``m``, ...).
    coupling : str
        Master coupling, ``"gauss-seidel"`` (default) or ``"jacobi"`` (:mod:`her_cosim.master`).
    controller_period : float or None
        Controller period (s), a multiple of ``h``; None: every master step.
    delay : int
        Actuation delay (master steps).
    plant_variant : str
        A named set of plant options (:data:`PLANT_VARIANTS`) applied before ``plant``:
        ``"paper"`` (default: the paper's massless wheels and ideal motors), ``"inertial"`` or
        ``"extended"`` (docs/model.md).
    algorithm : str
        Master algorithm (:data:`her_cosim.algorithms.ALGORITHMS`, default ``"fixed"``).
    tolerance, h_min, h_max : float or None
        The algorithm's tolerance and adaptive step bounds (s); None: its defaults.
    order : int or None
        Degree of the torque extrapolation (``"extrapolated"``).
    """

    id: str
    description: str
    terrain: Terrain
    x0: float = 0.0
    Vd: float = 1.0
    t_end: float = 6.0
    h: float = 1e-3
    controller: str = "drtc"
    plant: Mapping[str, Any] = field(default_factory=dict)
    control: Mapping[str, Any] = field(default_factory=dict)
    coupling: str = "gauss-seidel"
    controller_period: float | None = None
    delay: int = 0
    plant_variant: str = "paper"
    algorithm: str = "fixed"
    tolerance: float | None = None
    h_min: float | None = None
    h_max: float | None = None
    order: int | None = None

    def __post_init__(self) -> None:
        for name in ("x0", "Vd", "t_end", "h"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ScenarioError(f"scenario {self.id!r}: {name} must be a finite number, not "
                                    f"{v!r}")
        if not self.t_end > 0 or not self.h > 0:
            raise ScenarioError(f"scenario {self.id!r}: t_end and h must be positive "
                                f"(t_end={self.t_end}, h={self.h})")
        if self.controller not in RUNNABLE_CONTROLLERS:
            raise ScenarioError(f"scenario {self.id!r}: controller must be one of "
                                f"{', '.join(RUNNABLE_CONTROLLERS)}, "
                                f"not {self.controller!r}")
        if self.plant_variant not in PLANT_VARIANTS:
            raise ScenarioError(f"scenario {self.id!r}: plant_variant must be one of "
                                f"{', '.join(PLANT_VARIANTS)}, not {self.plant_variant!r}")
        try:
            check_coupling(self.coupling)
            check_delay(self.delay)
            check_steps(self.t_end, self.h)
            controller_steps(self.controller_period, self.h)
            from .algorithms import check_options

            check_options(self.algorithm, self.tolerance, self.h_min, self.h_max, self.order,
                          self.h)
        except HerError as exc:
            raise ScenarioError(f"scenario {self.id!r}: {exc}") from None

    @property
    def master_options(self) -> dict[str, Any]:
        """The master options of :func:`her_cosim.master.run`: coupling, controller_period,
        delay, and the algorithm's when it is not the default (``fixed``)."""
        options: dict[str, Any] = {"coupling": self.coupling,
                                   "controller_period": self.controller_period,
                                   "delay": int(self.delay)}
        if self.algorithm != "fixed":
            options["algorithm"] = self.algorithm
            options.update({k: getattr(self, k) for k in ("tolerance", "h_min", "h_max", "order")
                            if getattr(self, k) is not None})
        return options

    def fmu_parameters(self) -> dict[str, Any]:
        """All FMU parameters this scenario sets: terrain, x0, the plant variant's options, then
        the plant overrides.

        Returns
        -------
        dict
            Parameter name -> value.
        """
        p = self.terrain.fmu_parameters()
        p["x0"] = float(self.x0)
        p.update(PLANT_VARIANTS[self.plant_variant])
        p.update(self.plant)
        return p

    def with_overrides(self, **changes: Any) -> "Scenario":
        """A copy with some fields replaced (``plant``/``control`` dictionaries are merged).

        Parameters
        ----------
        **changes
            Scenario fields and their new values.

        Returns
        -------
        Scenario
            The copy.

        Raises
        ------
        ScenarioError
            An unknown field.
        """
        known = {f.name for f in fields(self)}
        unknown = set(changes) - known
        if unknown:
            raise ScenarioError(f"unknown scenario field(s): {', '.join(sorted(unknown))}")
        if "plant" in changes:
            changes["plant"] = {**self.plant, **changes["plant"]}
        if "control" in changes:
            changes["control"] = {**self.control, **changes["control"]}
        return replace(self, **changes)


#: Named plant options (docs/model.md): the paper's robot, inertial wheels on ideal motors, and
#: inertial wheels on DC drives (both with the regularised Coulomb law, mu_k = mu).
PLANT_VARIANTS: dict[str, dict[str, Any]] = dict(zip(PLANT_VARIANT_NAMES, (
    {},
    {"wheel.model": "inertial"},
    {"wheel.model": "inertial", "motor.model": "dc"},
)))

_SLOPE = Terrain(kind="slope", slope=0.2)
BUILTIN: dict[str, Scenario] = {s.id: s for s in (
    Scenario("flat", "constant 0.2 slope (11.3 deg), the paper's 'flat' case", _SLOPE, x0=0.0,
             Vd=1.0, t_end=6.0),
    Scenario("sine", "y = 0.35 sin(2 pi x / 3)",
             Terrain(kind="sine", amplitude=0.35, wavelength=3.0),
             x0=0.0, Vd=1.0, t_end=10.0),
    Scenario("steep", "y = 2 sin(0.4 x), run-up from x0 = -10 m at 4 m/s",
             Terrain(kind="sine", amplitude=2.0, wavelength=2.0 * math.pi / 0.4, x_min=-30.0,
                     x_max=60.0),
             x0=-10.0, Vd=4.0, t_end=8.0),
    Scenario("rough", "rough terrain (seed 6) at 0.5 m/s",
             Terrain(kind="table", file=ROUGH_TABLE.name),
             x0=0.0, Vd=0.5, t_end=8.0),
    Scenario("rough_fast", "rough terrain (seed 6) at 2 m/s",
             Terrain(kind="table", file=ROUGH_TABLE.name),
             x0=0.0, Vd=2.0, t_end=5.0),
)}


def get_scenario(name: str | Path) -> Scenario:
    """A built-in scenario by id, or a user scenario from a TOML file.

    Parameters
    ----------
    name : str or Path
        A :data:`BUILTIN` id or a ``.toml`` path.

    Returns
    -------
    Scenario
        The scenario.

    Raises
    ------
    ScenarioError
        Neither a built-in id nor a readable, valid scenario file.
    """
    if isinstance(name, str) and name in BUILTIN:
        return BUILTIN[name]
    path = Path(name)
    if path.suffix == ".toml" or path.exists():
        return load_toml(path)
    raise ScenarioError(f"unknown scenario {str(name)!r}: use one of {', '.join(BUILTIN)} or a "
                        ".toml file")


def load_toml(path: str | Path) -> Scenario:
    """Read a user scenario.

    The file may name a built-in ``base`` and override any field::

        base = "flat"            # optional
        id = "my-slope"
        Vd = 0.8
        t_end = 4.0
        h = 0.002
        controller = "tvc"
        coupling = "jacobi"      # or "gauss-seidel" (default)
        controller_period = 0.01 # s, a multiple of h (default: h)
        delay = 2                # actuation delay, master steps (default 0)
        algorithm = "adaptive-doubling"  # master algorithm (default "fixed")
        tolerance = 1e-4         # the algorithm's tolerance; h_min, h_max (s); order
        [terrain]                # kind = "slope" | "sine" | "table"; file relative to this file
        kind = "sine"
        amplitude = 0.2
        wavelength = 2.0
        [plant]                  # FMU parameters by name
        mu = 0.4
        [control]                # controller model overrides
        mu = 0.35
        sf = 1.2

    Parameters
    ----------
    path : str or Path
        The TOML file; a table terrain file is relative to it.

    Returns
    -------
    Scenario
        The scenario.

    Raises
    ------
    ScenarioError
        An unreadable file, malformed TOML, or a bad field or value (one line naming it).
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(f"scenario file {str(path)!r} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"scenario file {str(path)!r} cannot be read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario file {str(path)!r} is not valid TOML: {exc}") from None
    base_id = data.pop("base", None)
    if base_id is not None and base_id not in BUILTIN:
        raise ScenarioError(f"{path}: base {base_id!r} is not a built-in scenario "
                            f"({', '.join(BUILTIN)})")
    base = BUILTIN[base_id] if base_id else None
    terrain_data = data.pop("terrain", None)
    known = {f.name for f in fields(Scenario)} - {"terrain"}
    unknown = set(data) - known
    if unknown:
        raise ScenarioError(f"{path}: unknown key(s) {', '.join(sorted(unknown))} (allowed: base, "
                            "terrain, "
                            f"{', '.join(sorted(known))})")
    for key in ("plant", "control"):
        if key in data and not isinstance(data[key], dict):
            raise ScenarioError(f"{path}: [{key}] must be a table of name = value")
    if terrain_data is not None:
        if not isinstance(terrain_data, dict):
            raise ScenarioError(f"{path}: [terrain] must be a table")
        tkeys = {f.name for f in fields(Terrain)}
        bad = set(terrain_data) - tkeys
        if bad:
            raise ScenarioError(f"{path}: unknown [terrain] key(s) {', '.join(sorted(bad))} "
                                f"(allowed: {', '.join(sorted(tkeys))})")
        if terrain_data.get("file"):
            f = Path(terrain_data["file"])
            terrain_data["file"] = str(f if f.is_absolute() else (path.parent / f).resolve())
        try:
            terrain = Terrain(**terrain_data)
            terrain.fmu_parameters()
        except TypeError as exc:
            raise ScenarioError(f"{path}: bad [terrain]: {exc}") from None
    else:
        terrain = base.terrain if base else None
    if terrain is None:
        raise ScenarioError(f"{path}: needs a [terrain] table or a base scenario")
    data.setdefault("id", path.stem)
    data.setdefault("description", f"user scenario {path.name}")
    try:
        if base is not None:
            return base.with_overrides(terrain=terrain, **data)
        return Scenario(terrain=terrain, **data)
    except TypeError as exc:
        raise ScenarioError(f"{path}: {exc}") from None
