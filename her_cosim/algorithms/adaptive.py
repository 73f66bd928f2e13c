"""Adaptive communication steps: step doubling and an energy residual at the torque port.

Both hold the command over a step (zero-order hold, Gauss-Seidel) and let the driver
(:mod:`.driver`) reject a step whose estimate exceeds the tolerance and choose the next size.
"""

from __future__ import annotations

from typing import Any

from .base import HoldStep, state_error

__all__ = ["StepDoubling", "EnergyResidual", "wheel_speeds"]


class StepDoubling(HoldStep):
    """Step doubling: one step of h and two of h/2 (the controller called in the middle) from the
    same saved state; the two-half-step result is kept. With zero-order hold the local error is
    O(h^2), so the difference of the two estimates the kept one's error; it is measured on the
    plant's states (:func:`.base.state_error`: ``tolerance (1 + |x|)`` in SI units) per unit step
    (divided by h / 1 s), so that the errors of a run add up to about ``tolerance`` per second
    whatever the steps (``order = 1``). Cost: three plant steps per attempt."""

    name = "adaptive-doubling"
    rollback = True
    adaptive = True
    order = 1.0

    def __init__(self) -> None:
        self._err = 0.0

    def step(self, loop: Any, t: float, h: float) -> bool:
        T1, T2, _ = loop.z
        if not loop.advance(T1, T2, h):
            return False
        big = loop.plant.outputs()
        loop.restore()
        half = 0.5 * h
        if not loop.advance(T1, T2, half):
            return False
        mid = loop.command_at(t + half)
        if not loop.advance(mid[0], mid[1], half):
            return False
        self._err = state_error(big, loop.plant.outputs(), loop.tolerance) / h
        loop.z_next = loop.command_at(t + h)
        return True

    def estimate(self, loop: Any) -> float:
        return self._err


def wheel_speeds(plant: Any) -> Any:
    """A reader of the wheels' spin rates (rad/s): the ``wheelI.omega`` outputs of a plant with
    inertial wheels, else ``wheelI.V / r`` (massless wheels roll without an inertia of their own:
    the centre speed over the radius)."""
    names = getattr(plant, "output_names", ())
    if "wheel1.omega" in names and "wheel2.omega" in names:
        read = plant.reader(["wheel1.omega", "wheel2.omega"])
        return lambda: (read()["wheel1.omega"], read()["wheel2.omega"])
    read = plant.reader(["wheel1.V", "wheel2.V"])
    r = float(plant.get("r"))
    return lambda: tuple(v / r for v in read().values())


class EnergyResidual(HoldStep):
    """ECCO-style energy residual at the torque port (Sadjina et al. 2017).

    Over a step the plant receives the held torques ``T_i(t)``; the controller's continuous law
    would have delivered ``T_i(t) -> T_i(t + h)``. The energy the port loses that way is estimated
    with the trapezoid ``dE = h/2 sum_i |(T_i(t+h) - T_i(t)) omega_i(t+h)|`` (J), ``omega_i`` the
    wheel spin rate (:func:`wheel_speeds`). The estimate is ``dE / (tolerance (E + h * 1 W))``,
    ``E = h sum_i |T_i(t) omega_i(t+h)|`` the energy through the port in the step: a relative
    tolerance with a 1 W floor. ``dE / h`` is O(h), so ``order = 1``. Cost: one plant step per
    attempt."""

    name = "adaptive-energy"
    rollback = True
    adaptive = True
    order = 1.0

    def __init__(self) -> None:
        self._err = 0.0
        self._omega: Any = None

    def step(self, loop: Any, t: float, h: float) -> bool:
        if self._omega is None:
            self._omega = wheel_speeds(loop.plant)
        T1, T2, _ = loop.z
        if not loop.advance(T1, T2, h):
            return False
        w1, w2 = self._omega()
        z = loop.z_next = loop.command_at(t + h)
        residual = 0.5 * h * (abs((z[0] - T1) * w1) + abs((z[1] - T2) * w2))
        energy = h * (abs(T1 * w1) + abs(T2 * w2))
        self._err = residual / (loop.tolerance * (energy + h))
        return True

    def estimate(self, loop: Any) -> float:
        return self._err
