"""The controller protocol: ``ctrl(t, meas) -> Command``, plus the shared sensor-fault guard.

A controller is a callable object. The master calls it once per communication step with the
simulation time and a mapping of FMU outputs by name (docs/signals.md); the controller reads
the names in its class attribute ``inputs`` and ignores every other entry. It returns the two
motor torques and a diagnostics dict whose keys are always the class attribute ``diag_names``,
so a master can preallocate a record array.
"""

from __future__ import annotations

import abc
import math
import operator
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

from controllers.params import RobotModel

__all__ = ["Command", "Controller", "ControllerBase", "DesiredSpeed"]

DesiredSpeed = float | Callable[[float], float]
"""Desired longitudinal speed Vd (m/s): a constant or a function of time t (s)."""


@dataclass(frozen=True, slots=True)
class Command:
    """One control step's output.

    Parameters
    ----------
    T1, T2 : float
        Rear (1) / front (2) motor torque, N m; positive drives forward (T_i = r F_i).
    diag : dict of str to float
        Diagnostics; its keys are exactly the issuing controller class's ``diag_names``.
    """

    T1: float
    T2: float
    diag: dict[str, float]


@runtime_checkable
class Controller(Protocol):
    """What a master needs from a controller."""

    diag_names: tuple[str, ...]

    def __call__(self, t: float, meas: Mapping[str, Any]) -> Command:
        """Return the torques for time ``t`` (s) from the FMU outputs ``meas`` (by name)."""
        ...

    def reset(self) -> None:
        """Forget any internal state, ready for a new run."""
        ...


class ControllerBase(abc.ABC):
    """Common machinery: desired speed, reading the inputs, and the sensor-fault guard.

    If any measurement listed in ``inputs`` is NaN or infinite, the controller commands zero
    torque for that step and reports ``sensor_fault = 1.0``; then ``F1`` and ``F2`` are 0.0 and
    every other diagnostic is nan (not computed). Otherwise ``sensor_fault = 0.0``.

    Parameters
    ----------
    vd : float or callable
        Desired longitudinal speed Vd, m/s, or a function ``vd(t)`` of time in s returning it.
    model : RobotModel, optional
        The controller's own robot parameters (default: MODEL.md's).

    Raises
    ------
    ValueError
        If a constant ``vd`` is not finite.
    """

    inputs: ClassVar[tuple[str, ...]]
    """FMU output names the controller reads (at least two), in the order ``_command`` takes."""

    diag_names: ClassVar[tuple[str, ...]]
    """Keys of ``Command.diag``; always includes ``"sensor_fault"``."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if len(cls.inputs) < 2 or "sensor_fault" not in cls.diag_names:
            raise TypeError(f"{cls.__name__}: needs >= 2 inputs and a 'sensor_fault' diag")

    def __init__(self, vd: DesiredSpeed, model: RobotModel | None = None) -> None:
        self.model = RobotModel() if model is None else model
        if callable(vd):
            self._vd_of_t: Callable[[float], float] | None = vd
            self._vd = math.nan
        else:
            if not math.isfinite(vd):
                raise ValueError(f"desired speed vd must be finite, got {vd!r}")
            self._vd_of_t = None
            self._vd = float(vd)
        self._read = operator.itemgetter(*self.inputs)
        overrides = {"F1": 0.0, "F2": 0.0, "sensor_fault": 1.0}
        self._fault_diag = {k: overrides.get(k, math.nan) for k in self.diag_names}
        self._fault_values = tuple(self._fault_diag.values())

    def desired_speed(self, t: float) -> float:
        """Desired speed Vd at time ``t`` (s), m/s.

        Raises
        ------
        ValueError
            If a time-dependent Vd returns a non-finite value.

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        float
            Vd (m/s).
        """
        if self._vd_of_t is None:
            return self._vd
        vd = float(self._vd_of_t(t))
        if not math.isfinite(vd):
            raise ValueError(f"desired speed vd({t!r}) is not finite: {vd!r}")
        return vd

    def __call__(self, t: float, meas: Mapping[str, Any]) -> Command:
        """Torques for time ``t`` (s) from the FMU outputs ``meas`` (by name, SI).

        Raises
        ------
        KeyError
            If ``meas`` lacks one of ``inputs``.
        """
        values = self._read(meas)
        for value in values:
            if not math.isfinite(value):
                return Command(0.0, 0.0, dict(self._fault_diag))
        return self._command(self.desired_speed(t), values)

    def solve(self, t: float, values: Sequence[Any]) -> tuple[float, float, tuple[float, ...]]:
        """The same command as ``self(t, meas)`` without building a :class:`Command` (the master's
        hot path).

        Parameters
        ----------
        t : float
            Time, s.
        values : sequence
            The measurements of ``inputs``, in that order (SI; contact flags as 0/1).

        Returns
        -------
        tuple
            ``(T1, T2, diag)``: torques (N m) and the diagnostics as a tuple in ``diag_names``
            order.
        """
        # A finite sum means every value is finite (an inf or nan makes the sum inf or nan); only a
        # non-finite sum needs the value-by-value check (an overflow of finite values is not a
        # fault).
        if not math.isfinite(sum(values)):
            for value in values:
                if not math.isfinite(value):
                    return 0.0, 0.0, self._fault_values
        return self._solve(self._vd if self._vd_of_t is None else self.desired_speed(t), values)

    def _solve(self, vd: float, values: Sequence[Any]) -> tuple[float, float, tuple[float, ...]]:
        """:meth:`_command` as ``(T1, T2, diag tuple)``; subclasses override it when they can skip
        the dict."""
        cmd = self._command(vd, tuple(values))
        return cmd.T1, cmd.T2, tuple(cmd.diag[n] for n in self.diag_names)

    def reset(self) -> None:
        """Forget internal state. DRTC and TVC are memoryless, so there is nothing to forget."""

    @abc.abstractmethod
    def _command(self, vd: float, values: tuple[Any, ...]) -> Command:
        """Compute the command from Vd (m/s) and the finite ``inputs`` values, in order."""
