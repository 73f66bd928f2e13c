"""The variable-step driver: runs an :class:`~.base.Algorithm` step by step, rejecting and redoing
steps, choosing the next step size, recording one row per accepted communication point.

Step-size rule (adaptive algorithms): after a step of size h with error estimate e (relative to the
tolerance), the next step is ``h * clip(0.9 e^(-1/p), 0.2, 2)`` with ``p`` the estimate's order in
h; a rejected step (e > 1, or a plant discard that does not end the run) is redone with
``h * clip(0.9 e^(-1/p), 0.2, 0.5)``. Steps stay within ``[h_min, h_max]``; a step at ``h_min`` is
accepted whatever its estimate (counted in ``meta["at_h_min"]``).

Controller-period rule: with ``controller_period = P`` the law is discrete. It is called at
``t = 0, P, 2P, ...`` only and its command is held in between (zero-order hold is then exact: no
coupling error), and the plant's steps nest inside the period: a step never crosses a tick and
``h_max <= P``. Without a period the law is continuous and called at every communication point.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import HerError
from ..master import CTRL_PREFIX, INPUT_COLUMNS, RunResult
from ..recording import open_writer
from .base import Algorithm, Units

__all__ = ["drive", "factor", "Loop"]

#: Discard reasons that end the run (not redone with a smaller step).
ENDING = ("flipped", "end_of_terrain")


class _Stop(Exception):
    """The controller ended the run (an exception or a non-finite torque): the end reason."""


class Loop:
    """What an algorithm's step works with: the plant, the controller, the units' saved state, the
    current command ``z`` (T1, T2 in N.m, diagnostics) and the counters.

    Attributes
    ----------
    z, z_next : tuple
        ``(T1, T2, diag)`` at the step's start / end (``z_next`` set by ``Algorithm.step``).
    tolerance : float
        The algorithm's tolerance.
    plant_steps, rejected, controller_calls : int
        fmi2DoStep calls (rejected and estimate steps included), rejected steps, controller calls.
    iterations : list of int
        Iterations per accepted step (iterative coupling).
    history : list
        ``(t, T1, T2)`` of the accepted communication points (newest last; extrapolation).
    """

    def __init__(self, algorithm: Algorithm, plant: Any, controller: Any, tolerance: float,
                 period: float | None, diagnostics: bool, max_iterations: int, order: int) -> None:
        self.plant, self.controller = plant, controller
        self.tolerance, self.period = tolerance, period
        self.max_iterations, self.order = max_iterations, order
        self.units = Units(plant, controller, algorithm.name) if algorithm.rollback else None
        wanted = getattr(controller, "inputs", None)
        self.measure = (plant.reader(wanted) if wanted and callable(getattr(plant, "reader", None))
                        else plant.outputs)
        self.all_diag = tuple(getattr(controller, "diag_names", ()))
        self.diag_names = self.all_diag if diagnostics else ()
        self.z: tuple[float, float, tuple[float, ...]] = (math.nan, math.nan, ())
        self.z_next = self.z
        self.saved: Any = None
        self.t0 = plant.time
        self.plant_steps = self.rejected = self.controller_calls = 0
        self.iterations: list[int] = []
        self.ramps = bool(getattr(plant, "can_interpolate_inputs", False))
        """The plant takes torque derivatives (fmi2SetRealInputDerivatives)."""
        self.unconverged = 0
        self.history: list[tuple[float, float, float]] = []

    def command(self, t: float) -> tuple[float, float, tuple[float, ...]]:
        """The controller's command at ``t`` from the plant's current outputs.

        Raises
        ------
        _Stop
            The controller raised or returned a non-finite torque.
        """
        self.controller_calls += 1
        try:
            cmd = self.controller(t, self.measure())
            T1, T2 = float(cmd.T1), float(cmd.T2)
            diag = tuple(float(cmd.diag[n]) for n in self.diag_names)
        except Exception as exc:  # a user controller may raise anything: stop, keep results
            raise _Stop(f"controller_error: {type(exc).__name__}: {exc}") from None
        if not (math.isfinite(T1) and math.isfinite(T2)):
            raise _Stop(f"controller_error: non-finite torque (T1={T1}, T2={T2}) at t={t:.6g} s")
        return T1, T2, diag

    def is_tick(self, t: float) -> bool:
        """Whether a discrete law is called at ``t`` (always without a controller period)."""
        if self.period is None:
            return True
        j = round((t - self.t0) / self.period)
        return abs(t - self.t0 - j * self.period) <= 1e-9 * self.period

    def command_at(self, t: float) -> tuple[float, float, tuple[float, ...]]:
        """The command at ``t``: a new one at a tick, the held one in between."""
        return self.command(t) if self.is_tick(t) else self.z

    def advance(self, T1: float, T2: float, h: float,
                derivatives: tuple[tuple[float, float], ...] = ()) -> bool:
        """Set the torques (N.m) and, when given (``ramps`` only), their time derivatives at the
        step's start (order 1, 2, ...: N.m/s^k; setting the torques resets them), then step the
        plant by ``h`` (s)."""
        self.plant.set_torques(T1, T2)
        if derivatives:
            self.plant.set_torque_derivatives(derivatives)
        self.plant_steps += 1
        return self.plant.step(h)

    def restore(self) -> None:
        """Every unit back to the state saved at the step's start."""
        self.units.restore(self.saved)


def factor(err: float, order: float, high: float) -> float:
    """The step-size factor for an estimate ``err`` of order ``order`` (module docstring), at most
    ``high``."""
    if err <= 0.0:
        return high
    if not math.isfinite(err):
        return 0.2
    return min(high, max(0.2, 0.9 * err ** (-1.0 / order)))


def drive(
    algorithm: Algorithm,
    plant: Any,
    controller: Any,
    t_end: float,
    h: float,
    tolerance: float = 1e-3,
    h_min: float | None = None,
    h_max: float | None = None,
    controller_period: float | None = None,
    max_iterations: int = 20,
    order: int = 1,
    output_every: int = 1,
    progress: Callable[[float], None] | None = None,
    meta: dict[str, Any] | None = None,
    diagnostics: bool = True,
    out: str | Path | None = None,
    keep: bool = True,
) -> RunResult:
    """Run ``algorithm`` from the plant's time to ``t_end`` (arguments checked by
    :func:`her_cosim.master.run`); ``h`` is the first (or, not adaptive, every) step.

    Returns
    -------
    RunResult
        One row per accepted communication point (``output_every``-th); ``meta`` gains
        ``algorithm``, ``plant_steps``, ``rejected``, ``controller_calls``, ``h_min_used``,
        ``h_max_used``, ``at_h_min`` and, for iterative coupling, ``iterations`` (total, max, mean)
        and ``unconverged``.
    """
    loop = Loop(algorithm, plant, controller, tolerance, controller_period, diagnostics,
                max_iterations, order)
    adaptive = algorithm.adaptive
    if h_max is None or not adaptive:
        h_max = h
    if controller_period is not None:
        h_max = min(h_max, controller_period)
    h_min = min(h if h_min is None else h_min, h_max)
    n_diag = len(loop.diag_names)
    no_diag = (math.nan,) * n_diag
    rows: list[tuple[float, ...]] = []
    t0 = t = plant.time
    reason = "t_end"
    h_cur = min(max(h, h_min), h_max)
    n_steps = None if adaptive else round((t_end - t0) / h)
    used: list[float] = []
    at_h_min = 0
    k = 0
    next_progress = 0.1
    wall0, cpu0 = time.perf_counter(), time.process_time()

    def final() -> None:
        rows.append((plant.time if plant.terminated else t, *plant.output_values(),
                     math.nan, math.nan, *no_diag))

    try:
        loop.z = loop.command(t)
        loop.history.append((t, loop.z[0], loop.z[1]))
        while True:
            if (k >= n_steps) if n_steps is not None else (
                    t_end - t <= 1e-9 * max(1.0, abs(t_end))):
                final()
                break
            T1, T2, diag = loop.z
            plant.set_torques(T1, T2)
            if k % output_every == 0:
                rows.append((t, *plant.output_values(), T1, T2, *diag[:n_diag]))
            end = t_end
            if controller_period is not None:
                j = math.floor((t - t0) / controller_period + 1e-9) + 1
                end = min(end, t0 + j * controller_period)
            hk = min(h_cur, h_max)
            if n_steps is not None:  # fixed steps: t_k = t0 + k h, as the fixed loop
                hk, t_next = h, t0 + (k + 1) * h
            elif end - t <= hk * (1 + 1e-9):
                hk, t_next = end - t, end
            else:
                t_next = t + hk
            while True:  # attempts at this step
                if loop.units is not None:
                    loop.saved = loop.units.save()
                ok = algorithm.step(loop, t, hk)
                err = algorithm.estimate(loop) if ok else math.inf
                smallest = hk <= h_min * (1 + 1e-9)
                if ok and (err <= 1.0 or not adaptive or smallest):
                    at_h_min += bool(err > 1.0 and adaptive)
                    break
                if not ok and (plant.end_reason in ENDING or loop.units is None or smallest):
                    if loop.units is not None:
                        loop.units.free(loop.saved)
                    raise _Stop(plant.end_reason or "terminated")
                algorithm.reject(loop)
                loop.units.free(loop.saved)
                loop.rejected += 1
                hk = algorithm.retry(hk, err, h_min)
                t_next = t + hk
            if loop.units is not None:
                loop.units.free(loop.saved)
            loop.saved = None
            used.append(hk)
            t = t_next
            k += 1
            loop.z = loop.z_next
            loop.history.append((t, loop.z[0], loop.z[1]))
            del loop.history[:-8]
            if adaptive:
                h_cur = min(h_max, max(h_min, hk * factor(err, algorithm.order, 2.0)))
            if progress is not None and t - t0 >= next_progress:
                progress(t)
                next_progress += 0.1
    except _Stop as stop:
        reason = str(stop)
        final()
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    columns = ["time", *plant.output_names, *INPUT_COLUMNS,
               *(CTRL_PREFIX + n for n in loop.diag_names)]
    rec = np.dtype((np.record, [(c, "f8") for c in columns]))
    data = np.array(rows, dtype=float).reshape(len(rows), len(columns))
    if out is not None:
        writer = open_writer(out, columns)
        try:
            writer.write(data)
        finally:
            writer.close()
    if not keep:
        data = data[-1:]
    info = dict(meta or {})
    info.update(algorithm=algorithm.name, plant_steps=loop.plant_steps, rejected=loop.rejected,
                controller_calls=loop.controller_calls, at_h_min=at_h_min,
                h_min_used=min(used) if used else math.nan,
                h_max_used=max(used) if used else math.nan)
    if loop.iterations:
        its = loop.iterations
        info.update(iterations=sum(its), iterations_max=max(its),
                    iterations_mean=sum(its) / len(its),
                    unconverged=loop.unconverged)
    return RunResult(data=np.ascontiguousarray(data).view(rec)[:, 0], end_reason=reason, steps=k,
                     wall_s=wall, cpu_s=cpu, meta=info)


def check_positive(name: str, value: Any) -> float:
    """``value`` as a positive finite float.

    Raises
    ------
    HerError
        Anything else (one line naming ``name``).
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            value > 0 and math.isfinite(value)):
        raise HerError(f"{name} must be a positive number, not {value!r}")
    return float(value)
