"""The master-algorithm interface and the units' state for rollback.

An algorithm moves the plant and the controller from one communication point ``t`` to the next.
The variable-step driver (:func:`her_cosim.algorithms.driver.drive`) calls, per step of size ``h``:

* :meth:`Algorithm.step` ``(loop, t, h)``: advance every unit from ``t`` to ``t + h`` and leave the
  controller's command at ``t + h`` in ``loop.z_next``; False when the plant discarded the step;
* :meth:`Algorithm.estimate` ``(loop)``: the error estimate of that step relative to the tolerance
  (the step is accepted when it is <= 1);
* :meth:`Algorithm.reject` ``(loop)``: undo the step (the units get back their state at ``t``);
  :meth:`Algorithm.retry` gives the size of the step that redoes it.

An algorithm may instead run the whole loop itself (:meth:`Algorithm.run`): the fixed-step one
does, for speed. Algorithms that roll back (``rollback = True``) need every unit's FMU state:
:class:`Units` refuses, with one line, a unit that cannot save it.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

from controllers.base import ControllerBase

from ..errors import HerError

__all__ = ["Algorithm", "HoldStep", "Units", "state_error"]

#: The plant's continuous states (Model Exchange states), the signals the error estimates compare.
STATES = ("x", "y", "alpha", "vx", "vy", "omega")


class Algorithm:
    """One master algorithm (module docstring): ``step``, ``estimate``, ``reject``, or ``run``."""

    name: ClassVar[str] = ""
    rollback: ClassVar[bool] = False
    """True when the algorithm restores unit states (needs ``canGetAndSetFMUstate``)."""
    adaptive: ClassVar[bool] = False
    """True when it chooses its steps (``tolerance``, ``h_min``, ``h_max`` apply)."""
    order: ClassVar[float] = 1.0
    """Local error order in h of one step (the step-size rule's exponent is ``1 / order``)."""

    def run(self, plant: Any, controller: Any, t_end: float, h: float, **options: Any) -> Any:
        """The whole run: the variable-step driver over :meth:`step` (options as
        :func:`her_cosim.master.run`)."""
        from .driver import drive

        return drive(self, plant, controller, t_end, h, **options)

    def step(self, loop: Any, t: float, h: float) -> bool:
        """Advance every unit from ``t`` by ``h``; set ``loop.z_next``; False on a discard."""
        raise NotImplementedError

    def estimate(self, loop: Any) -> float:
        """Error estimate of the last step relative to the tolerance (<= 1: accept)."""
        return 0.0

    def reject(self, loop: Any) -> None:
        """Undo the last step: every unit back to its state at the step's start."""
        loop.restore()

    def retry(self, h: float, err: float, h_min: float) -> float:
        """The size of the step that redoes a rejected one of size ``h`` (s), >= ``h_min``."""
        from .driver import factor

        return max(h_min, h * factor(err, self.order, 0.5))


class HoldStep(Algorithm):
    """One Gauss-Seidel step with zero-order hold: the command at ``t`` over ``[t, t + h)``, then
    the controller at ``t + h`` (at a tick only, with a controller period)."""

    def step(self, loop: Any, t: float, h: float) -> bool:
        T1, T2, _ = loop.z
        if not loop.advance(T1, T2, h):
            return False
        loop.z_next = loop.command_at(t + h)
        return True


def state_error(a: dict[str, float], b: dict[str, float], tolerance: float) -> float:
    """``max_i |a_i - b_i| / (tolerance (1 + |b_i|))`` over the plant's states (SI units: m, rad,
    m/s, rad/s): a mixed absolute/relative error with unit scales."""
    worst = 0.0
    for n in STATES:
        d = abs(a[n] - b[n]) / (tolerance * (1.0 + abs(b[n])))
        if not d <= worst:  # nan propagates as inf
            worst = d if math.isfinite(d) else math.inf
    return worst


class Units:
    """The plant and the controller as units whose state can be saved and restored.

    The plant saves its FMU state (fmi2GetFMUstate); a controller FMU
    (:class:`her_cosim.controller_fmu.unit.ControllerFMU`) its own; a Python law
    (:class:`controllers.base.ControllerBase`) is memoryless and has nothing to save. Another
    controller must have ``get_state``, ``set_state`` and ``free_state``.

    Raises
    ------
    HerError
        A unit that cannot save its state (one line naming the unit and the algorithm).
    """

    def __init__(self, plant: Any, controller: Any, algorithm: str) -> None:
        self.plant, self.controller = plant, controller
        for unit, what in ((plant, "the plant"), (controller, "the controller")):
            if what == "the controller" and isinstance(controller, ControllerBase):
                continue
            can = getattr(unit, "can_save_state", None)
            has = all(callable(getattr(unit, m, None)) for m in ("get_state", "set_state",
                                                                  "free_state"))
            if not has or can is False:
                name = getattr(unit, "fmu", None) or type(unit).__name__
                raise HerError(
                    f"algorithm {algorithm!r} rolls steps back, but {what} ({name}) cannot save "
                    "its state (canGetAndSetFMUstate is false); use --algorithm fixed"
                )
        self._ctrl = not isinstance(controller, ControllerBase)

    def save(self) -> tuple[Any, Any]:
        """Every unit's current state."""
        return (self.plant.get_state(), self.controller.get_state() if self._ctrl else None)

    def restore(self, saved: tuple[Any, Any]) -> None:
        """Put every unit back into ``saved`` (kept: it can be restored again)."""
        self.plant.set_state(saved[0])
        if self._ctrl:
            self.controller.set_state(saved[1])

    def free(self, saved: tuple[Any, Any]) -> None:
        """Release ``saved``."""
        self.plant.free_state(saved[0])
        if self._ctrl:
            self.controller.free_state(saved[1])
