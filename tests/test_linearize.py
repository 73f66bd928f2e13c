"""Linear plant models from the FMU: the rest modes against hand-derived ones, trims on the
slope."""

from __future__ import annotations

import math

import numpy as np
import pytest

from her_cosim.linearize import along_terrain, linearize, rest_point, trim_slope
from her_cosim.simulate import make_controller

M, I, K, C, L = 120.0, 15.22, 1e5, 4800.0, 0.7


def _roots(a: float, b: float, c: float) -> np.ndarray:
    return np.roots([a, b, c]).astype(complex)


def test_rest_modes_on_level_ground_match_hand_derived(her_fmu):
    # Bounce: m s^2 + 2 c s + 2 K = 0; pitch: I s^2 + 2 c L^2 s + 2 K L^2 = 0 (two suspensions,
    # lever L).
    sys = linearize(rest_point({"terrain.slope": 0.0}, her_fmu), fmu=her_fmu)
    eig = np.linalg.eigvals(np.asarray(sys.A))
    bounce = _roots(M, 2 * C, 2 * K)
    pitch = _roots(I, 2 * C * L**2, 2 * K * L**2)
    for s in (*bounce, *pitch):
        nearest = eig[np.argmin(np.abs(eig - s))]
        assert abs(nearest - s) <= 0.05 * abs(s), (s, nearest)
    assert np.sum(np.abs(eig) < 1e-6) == 2  # x and vx: free rolling on level ground
    assert sys.input_labels == ["T1", "T2"] and sys.state_labels[:3] == ["x", "y", "alpha"]
    assert "wheel1_N" in sys.output_labels


@pytest.mark.parametrize("controller", ["drtc", "tvc"])
def test_trim_on_the_slope_is_steady_and_x_decouples(her_fmu, controller):
    p = trim_slope(0.2, 1.0, make_controller(controller, 1.0), fmu=her_fmu)
    assert p.residual < 1e-8
    assert p.q[5] == 0.0 and math.isclose(p.q[4] / p.q[3], 0.2, rel_tol=1e-12)
    if controller == "drtc":  # DRTC's model is exact on a slope: no steady-state error
        assert p.meas["V_L"] == pytest.approx(1.0, abs=1e-9)
    else:  # TVC compensates g sin(alpha), and alpha is not the slope angle: a small offset
        assert 1.0 < p.meas["V_L"] < 1.01
    full = linearize(p, fmu=her_fmu)
    # sliding along the slope changes nothing
    d = np.asarray(full.A) @ np.array([1.0, 0.2, 0, 0, 0, 0])
    assert np.max(np.abs(d)) < 1e-6 * np.max(np.abs(np.asarray(full.A)))
    red = along_terrain(full, p.slope)
    assert red.nstates == 5 and red.state_labels[0] == "y_rel"
