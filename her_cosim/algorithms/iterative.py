"""Iterative (strong) coupling: each step is redone from its saved state until the controller's
command at its end stops changing (fixed-point iteration, Gauss-Seidel waveform)."""

from __future__ import annotations

from typing import Any

from .base import Algorithm

__all__ = ["Iterative"]


class Iterative(Algorithm):
    """Fixed-point iteration of one step of h on the torques at its end.

    Iteration i applies the ramp from ``z(t)`` to ``z_i(t+h)`` (on a plant that interpolates its
    inputs, else the ramp's mean held: the same integral), steps, and calls the controller at
    ``t + h``: ``z_{i+1}(t+h)``. It stops when ``max |z_{i+1} - z_i| <= tolerance`` (N.m) or after
    ``max_iterations`` (counted as unconverged); the first guess is the linear extrapolation of the
    last two commands. The input is then trapezoidal in time: second order where the loop is
    smooth, and no Jacobi delay. Cost: one plant step per iteration. With a controller period the
    law is discrete and its held command is exact: one iteration per step.
    """

    name = "iterative"
    rollback = True

    def step(self, loop: Any, t: float, h: float) -> bool:
        T1, T2, _ = loop.z
        if not loop.is_tick(t + h):
            loop.iterations.append(1)
            if not loop.advance(T1, T2, h):
                return False
            loop.z_next = loop.z
            return True
        past = loop.history[-2] if len(loop.history) > 1 else loop.history[-1]
        dt = t - past[0]
        g1, g2 = (T1 + (T1 - past[1]) * h / dt, T2 + (T2 - past[2]) * h / dt) if dt > 0 else (T1,
                                                                                            T2)
        for i in range(1, loop.max_iterations + 1):
            if i > 1:
                loop.restore()
            if loop.ramps:
                ok = loop.advance(T1, T2, h, (((g1 - T1) / h, (g2 - T2) / h),))
            else:
                ok = loop.advance(0.5 * (T1 + g1), 0.5 * (T2 + g2), h)
            if not ok:
                return False
            z = loop.command(t + h)
            change = max(abs(z[0] - g1), abs(z[1] - g2))
            g1, g2 = z[0], z[1]
            if change <= loop.tolerance:
                break
        else:
            loop.unconverged += 1
        loop.iterations.append(i)
        loop.z_next = z
        return True
