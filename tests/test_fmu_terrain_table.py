"""The rough terrain table shipped in fmu/resources is exactly what her_cosim.terrain generates."""

from __future__ import annotations

import math

import numpy as np

from her_cosim import cli, terrain


def test_regenerating_rough_table_gives_identical_bytes(tmp_path):
    out = tmp_path / "rough.csv"
    assert cli.main(["terrain", "--out", str(out)]) == 0
    assert out.read_bytes() == terrain.ROUGH_TABLE.read_bytes()


def test_rough_coefficients_follow_the_draw_order():
    rng = np.random.default_rng(6)
    u_l = rng.uniform(math.log(0.6), math.log(6), 12)
    p = rng.uniform(0, 2 * math.pi, 12)
    u_a = rng.uniform(0.5, 1, 12)
    wavelength, phase, amp = terrain.rough_coefficients(6)
    np.testing.assert_allclose(wavelength, np.exp(u_l), rtol=1e-15)
    np.testing.assert_array_equal(phase, p)
    np.testing.assert_allclose(amp, 0.2 * (wavelength / 6) * u_a, rtol=1e-15)
    assert np.all((wavelength >= 0.6) & (wavelength <= 6))


def test_rough_profile_grid_and_amplitude_scale():
    x, y = terrain.rough_profile()
    k = np.arange(len(x))
    assert len(x) == 9001
    np.testing.assert_array_equal(x, -5.0 + k * 0.005)
    _, _, amp = terrain.rough_coefficients()
    assert np.max(np.abs(y)) <= amp.sum()
    x2, y2 = terrain.rough_profile(amplitude=0.1)
    np.testing.assert_allclose(y2, 0.5 * y, rtol=1e-12, atol=1e-15)


def test_table_reads_back(tmp_path):
    x, y = terrain.rough_profile(x_min=0.0, x_max=1.0, dx=0.01)
    path = terrain.write_table(tmp_path / "t.csv", x, y)
    assert path.read_text().splitlines()[0] == "x,y"
    xr, yr = terrain.read_table(path)
    np.testing.assert_array_equal(xr, x)
    np.testing.assert_array_equal(yr, y)
