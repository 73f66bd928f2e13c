"""Measurement noise between the plant and a controller: a wrapper, so the controllers stay
noise-free.

:class:`NoisyMeasurements` adds seeded Gaussian noise to the contact angles ``wheelI.gamma`` (rad)
and the suspension deflections ``wheelI.xi`` (m) before the wrapped controller sees them; every
other output passes unchanged, and the master still records the true outputs.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

__all__ = ["NoisyMeasurements", "NOISY_SIGNALS"]

#: The measurements that get noise, in the order of the four normal draws made per call.
NOISY_SIGNALS = ("wheel1.gamma", "wheel1.xi", "wheel2.gamma", "wheel2.xi")


class NoisyMeasurements:
    """``ctrl(t, meas)`` with ``N(0, sigma_gamma^2)`` added to each γ_i and ``N(0, sigma_xi^2)`` to
    each ξ_i.

    Parameters
    ----------
    controller : callable
        The wrapped controller (``controllers.base.Controller``).
    sigma_gamma : float
        Standard deviation of the contact-angle noise (rad, >= 0).
    sigma_xi : float
        Standard deviation of the suspension-deflection noise (m, >= 0).
    seed : int
        Seed of ``numpy.random.default_rng``: four standard normals are drawn per call, in
        :data:`NOISY_SIGNALS` order, so a run is reproducible.
    """

    def __init__(self, controller: Any, sigma_gamma: float, sigma_xi: float, seed: int) -> None:
        if not (sigma_gamma >= 0 and sigma_xi >= 0):
            raise ValueError(f"noise standard deviations must be >= 0 (sigma_gamma={sigma_gamma}, "
                             f"sigma_xi={sigma_xi})")
        self.controller = controller
        self.diag_names = tuple(getattr(controller, "diag_names", ()))
        self._scale = np.array([sigma_gamma, sigma_xi, sigma_gamma, sigma_xi], dtype=np.float64)
        self._seed = seed
        self._rng = np.random.default_rng(seed)

    def __call__(self, t: float, meas: Mapping[str, Any]) -> Any:
        noisy = dict(meas)
        draw = (self._scale * self._rng.standard_normal(4)).tolist()
        for name, e in zip(NOISY_SIGNALS, draw):
            noisy[name] = float(noisy[name]) + e
        return self.controller(t, noisy)

    def reset(self) -> None:
        """Restart the noise sequence and reset the wrapped controller."""
        self._rng = np.random.default_rng(self._seed)
        reset = getattr(self.controller, "reset", None)
        if reset is not None:
            reset()
