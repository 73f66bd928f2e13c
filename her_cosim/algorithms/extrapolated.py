"""Input extrapolation: the torques over a step follow the polynomial through the last commands.

Gauss-Seidel with polynomial extrapolation of order k: over ``[t, t + h]`` the plant receives the
polynomial of degree k through the commands at the last k + 1 communication points (the one at
``t`` included): order 0 is zero-order hold, order 1 a first-order hold (a ramp). A plant that
interpolates its inputs (FMI 2.0 ``canInterpolateInputs``, fmi2SetRealInputDerivatives) gets the
value and the derivatives at ``t``, so it applies the polynomial itself; another (the FMI 3.0
plant: the standard has no input derivatives) gets the polynomial's mean over the step, held (the
same integral, a local difference of O(h^3)). The first step has no past command and holds its
torque (a local error of O(h^2)), so the global order on a smooth loop is 2 for every k >= 1
(measured: k = 1, 2, 3 within 1e-6 of each other on flat with TVC). No rollback.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from .base import Algorithm

__all__ = ["Extrapolated", "taylor_coefficients"]


def taylor_coefficients(times: Sequence[float], values: Sequence[float], t: float) -> np.ndarray:
    """The derivatives at ``t`` of the polynomial through ``(times, values)``.

    Parameters
    ----------
    times, values : sequence of float
        n distinct sample times (s) and values.
    t : float
        The expansion point (s).

    Returns
    -------
    numpy.ndarray
        ``d[j] = p^(j)(t)``, j = 0 .. n-1 (the polynomial of degree n-1 through the samples): it
        reproduces any polynomial of degree <= n-1 up to rounding.
    """
    n = len(times)
    if n == 2:  # the common case (a ramp) without numpy
        slope = (values[1] - values[0]) / (times[1] - times[0])
        return np.array([values[1] + slope * (t - times[1]), slope])
    tau = np.asarray(times, dtype=float) - t
    vander = tau[:, None] ** np.arange(n)[None, :]
    c = np.linalg.solve(vander, np.asarray(values, dtype=float))
    return c * np.array([math.factorial(j) for j in range(n)], dtype=float)


class Extrapolated(Algorithm):
    """Gauss-Seidel with polynomial extrapolation of the torques (module docstring); ``order`` is
    the polynomial's degree (``loop.order``), lower at the start while fewer points exist."""

    name = "extrapolated"

    def step(self, loop: Any, t: float, h: float) -> bool:
        T1, T2, _ = loop.z
        pts = loop.history[-(loop.order + 1):] if loop.period is None else loop.history[-1:]
        if len(pts) > 1:
            times = [p[0] for p in pts]
            d1 = taylor_coefficients(times, [p[1] for p in pts], t)
            d2 = taylor_coefficients(times, [p[2] for p in pts], t)
            if loop.ramps:
                ok = loop.advance(T1, T2, h, tuple(zip(map(float, d1[1:]), map(float, d2[1:]))))
            else:  # the mean over [t, t + h] of sum_j d_j tau^j / j!
                w = [h ** j / math.factorial(j + 1) for j in range(len(d1))]
                ok = loop.advance(float(np.dot(d1, w)), float(np.dot(d2, w)), h)
        else:
            ok = loop.advance(T1, T2, h)
        if not ok:
            return False
        loop.z_next = loop.command_at(t + h)
        return True
