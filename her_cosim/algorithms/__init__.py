"""Master algorithms (:func:`her_cosim.master.run`'s ``algorithm``): one module each.

* ``fixed`` (default): fixed steps, zero-order hold, Gauss-Seidel or Jacobi (:mod:`.fixed`);
* ``adaptive-doubling``, ``adaptive-energy``: adaptive steps with rollback, estimated by step
  doubling or by the energy residual at the torque port (:mod:`.adaptive`);
* ``extrapolated``: polynomial extrapolation of the torques, order 1 by default
  (:mod:`.extrapolated`);
* ``iterative``: fixed-point iteration of each step with rollback (:mod:`.iterative`).

The interface is :class:`.base.Algorithm`; the variable-step driver is :mod:`.driver`.
"""

from __future__ import annotations

import math
from typing import Any

from ..errors import HerError
from .adaptive import EnergyResidual, StepDoubling
from .base import Algorithm, Units
from .extrapolated import Extrapolated
from .fixed import FixedStep
from .iterative import Iterative

__all__ = ["ALGORITHMS", "Algorithm", "Units", "check_algorithm", "make_algorithm",
           "DEFAULT_TOLERANCE"]

#: Algorithm classes by name, the default first.
ALGORITHMS: dict[str, type[Algorithm]] = {
    c.name: c for c in (FixedStep, StepDoubling, EnergyResidual, Extrapolated, Iterative)
}

#: Default tolerance per algorithm: relative state error (doubling), relative energy residual
#: (energy), torque change in N.m (iterative).
DEFAULT_TOLERANCE = {"adaptive-doubling": 1e-4, "adaptive-energy": 1e-2, "iterative": 1e-6}


def check_algorithm(name: Any) -> str:
    """Check an algorithm name.

    Raises
    ------
    HerError
        Not one of :data:`ALGORITHMS`.
    """
    if name not in ALGORITHMS:
        raise HerError(f"algorithm must be one of {', '.join(ALGORITHMS)}, not {name!r}")
    return name


def make_algorithm(name: str) -> Algorithm:
    """A new instance of the algorithm ``name`` (checked)."""
    return ALGORITHMS[check_algorithm(name)]()


def check_options(name: str, tolerance: Any, h_min: Any, h_max: Any, order: Any,
                  h: float) -> dict[str, Any]:
    """The driver options of algorithm ``name``, checked: ``tolerance`` (default
    :data:`DEFAULT_TOLERANCE`), ``h_min``/``h_max`` (s, adaptive only; default h/1000 and 10 h),
    ``order`` (extrapolation only, 0..3, default 1).

    Raises
    ------
    HerError
        An option the algorithm does not take, or a bad value (one line naming it).
    """
    cls = ALGORITHMS[check_algorithm(name)]
    given = {k: v for k, v in (("tolerance", tolerance), ("h_min", h_min), ("h_max", h_max),
                               ("order", order)) if v is not None}
    takes = set()
    if name in DEFAULT_TOLERANCE:
        takes.add("tolerance")
    if cls.adaptive:
        takes |= {"h_min", "h_max"}
    if name == "extrapolated":
        takes.add("order")
    extra = sorted(set(given) - takes)
    if extra:
        raise HerError(f"algorithm {name!r} takes no {', '.join(extra)} option")
    opts: dict[str, Any] = {}
    for key in ("tolerance", "h_min", "h_max"):
        if key in given:
            v = given[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    v > 0 and math.isfinite(v)):
                raise HerError(f"{key} must be a positive number, not {v!r}")
            opts[key] = float(v)
    if "tolerance" in takes:
        opts.setdefault("tolerance", DEFAULT_TOLERANCE[name])
    if cls.adaptive:
        opts.setdefault("h_min", h / 10.0)
        opts.setdefault("h_max", 10.0 * h)
        if opts["h_min"] > opts["h_max"]:
            raise HerError(f"h_min = {opts['h_min']!r} s is larger than "
                           f"h_max = {opts['h_max']!r} s")
    if "order" in takes:
        k = given.get("order", 1)
        if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k <= 3:
            raise HerError(f"order must be a whole number from 0 to 3, not {k!r}")
        opts["order"] = k
    return opts
