"""Traditional velocity control with gravity compensation (TVC), MODEL.md (37)-(38).

TVC assumes flat terrain under the wheels (gamma_1 = gamma_2 = alpha) and splits the force
equally: F1 = F2 = (m/2) (Kp (Vd - V_L) + g sin alpha). The forces are applied as computed;
TVC knows nothing of the rectangle D, contact loss, slip or saturation (the plant saturates).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar

from controllers.base import Command, ControllerBase, DesiredSpeed
from controllers.params import RobotModel

__all__ = ["TVC"]


class TVC(ControllerBase):
    """Traditional velocity control, ``ctrl(t, meas) -> Command``.

    Parameters
    ----------
    vd : float or callable
        Desired longitudinal speed Vd, m/s, or ``vd(t)``.
    model : RobotModel, optional
        Uses ``m`` (kg), ``g`` (m/s^2), ``Kp`` (1/s) and ``r`` (m); not ``mu``, ``Fsat`` or ``sf``.

    Notes
    -----
    Reads ``V_L`` (m/s, along the chassis axis) and ``alpha`` (rad, nose up > 0). Diagnostics:
    ``a_des`` = Kp (Vd - V_L) (m/s^2), ``F1`` = ``F2`` the commanded traction (N),
    ``sensor_fault``.
    """

    inputs: ClassVar[tuple[str, ...]] = ("V_L", "alpha")
    diag_names: ClassVar[tuple[str, ...]] = ("a_des", "F1", "F2", "sensor_fault")

    def __init__(self, vd: DesiredSpeed, model: RobotModel | None = None) -> None:
        super().__init__(vd, model)
        self._half_m = 0.5 * self.model.m
        self._g = self.model.g
        self._Kp = self.model.Kp
        self._r = self.model.r

    def _command(self, vd: float, values: tuple[Any, ...]) -> Command:
        T1, T2, diag = self._solve(vd, values)
        return Command(T1, T2, dict(zip(self.diag_names, diag)))

    def _solve(self, vd: float, values: Sequence[Any]) -> tuple[float, float, tuple[float, ...]]:
        V_L, alpha = values
        a_des = self._Kp * (vd - V_L)
        force = self._half_m * (a_des + self._g * math.sin(alpha))
        torque = self._r * force
        return torque, torque, (a_des, force, force, 0.0)
