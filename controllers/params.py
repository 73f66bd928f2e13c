"""The controllers' own copy of the robot parameters (``RobotModel``).

The plant FMU has its own parameters (docs/signals.md); a controller never reads them. Keeping a
separate, validated copy here lets a study perturb what the controller *believes* (mass, friction
estimate, safety factor, ...) while the plant keeps the truth. Defaults are MODEL.md's table.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

__all__ = ["RobotModel"]

# name -> (lower bound, whether the bound itself is allowed); every field must also be finite.
_LOWER_BOUNDS: dict[str, tuple[float, bool]] = {
    "m": (0.0, False),
    "I": (0.0, False),
    "r": (0.0, False),
    "L1": (0.0, False),
    "L2": (0.0, False),
    "h1": (0.0, False),
    "h2": (0.0, False),
    "K": (0.0, False),
    "c": (0.0, True),
    "Fsat1": (0.0, False),
    "Fsat2": (0.0, False),
    "g": (0.0, True),
    "mu": (0.0, False),
    "sf": (0.0, False),
    "Kp": (0.0, True),
}


@dataclass(frozen=True, slots=True)
class RobotModel:
    """Robot parameters as the controller knows them (SI units).

    Parameters
    ----------
    m : float
        Chassis mass, kg (> 0).
    I : float
        Chassis pitch inertia about the CM, kg m^2 (> 0). Not used by DRTC or TVC; kept so the
        controller's model is a complete copy of the plant's parameter set.
    r : float
        Wheel radius, m (> 0); motor torque T_i = r F_i.
    L1, L2 : float
        Distance CM -> rear (1) / front (2) wheel centre along the chassis axis t, m (> 0).
    h1, h2 : float
        Unloaded distance CM -> wheel centre along -n (normal to the chassis bottom), m (> 0).
    K : float
        Suspension stiffness, N/m (> 0).
    c : float
        Suspension damping, N s/m (>= 0).
    Fsat1, Fsat2 : float
        Motor saturation expressed as traction force, N (> 0).
    g : float
        Gravity, m/s^2 (>= 0).
    mu : float
        The controller's estimate of the wheel-terrain static friction coefficient (> 0).
    sf : float
        Safety factor (> 0): the controller uses ``mu / sf`` and ``Fsat_i / sf``.
    Kp : float
        Speed-loop proportional gain, 1/s (>= 0).

    Raises
    ------
    TypeError
        If a value is not a real number.
    ValueError
        If a value is not finite or is outside its range.
    """

    m: float = 120.0
    I: float = 15.22
    r: float = 0.3
    L1: float = 0.7
    L2: float = 0.7
    h1: float = 0.425
    h2: float = 0.425
    K: float = 1e5
    c: float = 4.8e3
    Fsat1: float = 320.0
    Fsat2: float = 320.0
    g: float = 9.8
    mu: float = 0.5
    sf: float = 1.0
    Kp: float = 2.45

    def __post_init__(self) -> None:
        for name, (low, inclusive) in _LOWER_BOUNDS.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise TypeError(f"RobotModel.{name} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"RobotModel.{name} must be finite, got {value!r}")
            if value < low or (value == low and not inclusive):
                relation = ">=" if inclusive else ">"
                raise ValueError(f"RobotModel.{name} must be {relation} {low:g}, got {value!r}")
            object.__setattr__(self, name, float(value))

    @property
    def mu_eff(self) -> float:
        """Friction coefficient the controller designs with, ``mu / sf`` (1)."""
        return self.mu / self.sf

    @property
    def Fsat1_eff(self) -> float:
        """Rear saturation the controller designs with, ``Fsat1 / sf`` (N)."""
        return self.Fsat1 / self.sf

    @property
    def Fsat2_eff(self) -> float:
        """Front saturation the controller designs with, ``Fsat2 / sf`` (N)."""
        return self.Fsat2 / self.sf

    def replace(self, **overrides: float) -> RobotModel:
        """Return a copy with some parameters changed (e.g. for a model-mismatch study).

        Parameters
        ----------
        **overrides : float
            New values by field name (``m``, ``mu``, ``sf``, ...), validated like the constructor.

        Returns
        -------
        RobotModel
            The new, validated model; ``self`` is unchanged.

        Raises
        ------
        ValueError
            If a name is not a RobotModel parameter, or a value is out of range.
        TypeError
            If a value is not a real number.
        """
        unknown = sorted(set(overrides) - set(_LOWER_BOUNDS))
        if unknown:
            raise ValueError(
                f"unknown RobotModel parameter(s) {', '.join(map(repr, unknown))}; "
                f"known: {', '.join(_LOWER_BOUNDS)}"
            )
        return dataclasses.replace(self, **overrides)
