"""The paper's rough terrain and terrain tables (CSV ``x,y`` or ``x,y,mu`` at constant spacing).

The rough terrain (MODEL.md, "The paper's scenarios") is

    y(x) = sum_{k=1..12} a_k sin(2 pi x / l_k + p_k)

with ``rng = numpy.random.default_rng(6)`` drawn in this order::

    l = exp(rng.uniform(ln 0.6, ln 6, 12))
    p = rng.uniform(0, 2 pi, 12)
    a = 0.2 (l / 6) rng.uniform(0.5, 1, 12)

``her-cosim terrain`` regenerates ``fmu/resources/rough_seed6.csv``, which ships inside the FMU.
Transcendental functions are evaluated with :mod:`math` (the C library), not numpy's SIMD loops, so
the table is the same bytes on every machine.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

__all__ = ["rough_coefficients", "rough_profile", "friction_patches", "write_table", "read_table",
           "read_friction",
           "ROUGH_TABLE", "resources_dir"]

#: Where the rough terrain table ships (inside the FMU's resources folder).
ROUGH_TABLE = Path(__file__).resolve().parent.parent / "fmu" / "resources" / "rough_seed6.csv"
_N_MODES = 12


def resources_dir() -> Path:
    """The plant FMU's resources folder, where relative terrain table names are looked up.

    Returns
    -------
    Path
        ``fmu/resources`` in a checkout; in an installed wheel (no ``fmu/``), the ``resources/`` of
        the extracted HER.fmu.
    """
    from .fmu import fmu_path, installed, unpack

    if installed():
        return unpack(fmu_path()).directory / "resources"
    return ROUGH_TABLE.parent


def rough_coefficients(seed: int = 6,
                       amplitude: float = 0.2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wavelengths, phases and amplitudes of the rough terrain's 12 sines.

    Parameters
    ----------
    seed : int
        Seed of ``numpy.random.default_rng``.
    amplitude : float
        The 0.2 factor of ``a = 0.2 (l/6) U(0.5, 1)`` (m).

    Returns
    -------
    l, p, a : numpy.ndarray
        Wavelengths (m), phases (rad), amplitudes (m), each of length 12, in draw order.
    """
    rng = np.random.default_rng(seed)
    u_l = rng.uniform(math.log(0.6), math.log(6.0), _N_MODES)
    wavelength = np.array([math.exp(v) for v in u_l])
    phase = rng.uniform(0.0, 2.0 * math.pi, _N_MODES)
    amp = amplitude * (wavelength / 6.0) * rng.uniform(0.5, 1.0, _N_MODES)
    return wavelength, phase, amp


def rough_profile(seed: int = 6, amplitude: float = 0.2, x_min: float = -5.0, x_max: float = 40.0,
                  dx: float = 0.005) -> tuple[np.ndarray, np.ndarray]:
    """Sample the rough terrain on ``x = x_min + k dx``, ``k`` from 0 to
    ``round((x_max - x_min)/dx)``.

    Parameters
    ----------
    seed : int
        Random seed (the paper's terrain: 6).
    amplitude : float
        Scale of the sine amplitudes (m); 0.2 is the paper's terrain.
    x_min, x_max : float
        Sampled range (m).
    dx : float
        Grid spacing (m), > 0.

    Returns
    -------
    x, y : numpy.ndarray
        Abscissae and heights (m).

    Raises
    ------
    ValueError
        ``dx`` is not positive or the range is empty.
    """
    if not dx > 0 or not x_max > x_min:
        raise ValueError(f"rough_profile: need dx > 0 and x_max > x_min (dx={dx}, x_min={x_min}, "
                         f"x_max={x_max})")
    n = int(round((x_max - x_min) / dx)) + 1
    x = x_min + np.arange(n, dtype=np.float64) * dx
    wavelength, phase, amp = rough_coefficients(seed, amplitude)
    y = np.zeros(n)
    for lk, pk, ak in zip(wavelength, phase, amp):
        arg = (2.0 * math.pi) * x / lk + pk
        y += ak * np.array([math.sin(v) for v in arg.tolist()])
    return x, y


def friction_patches(x: np.ndarray, mu: float,
                     patches: list[tuple[float, float, float]] | tuple = ()) -> np.ndarray:
    """A friction column: ``mu`` everywhere except on patches ``(x_start, x_end, mu_patch)`` (m, m,
    1).

    Parameters
    ----------
    x : numpy.ndarray
        Abscissae of the table (m).
    mu : float
        Friction coefficient outside the patches (> 0).
    patches : sequence of (float, float, float)
        Slippery (or grippy) stretches ``x_start <= x < x_end`` with their coefficient; later ones
        win.

    Returns
    -------
    numpy.ndarray
        One coefficient per sample.

    Raises
    ------
    ValueError
        A friction coefficient that is not finite and > 0.
    """
    out = np.full(np.shape(x), float(mu))
    for x0, x1, m in patches:
        out[(x >= x0) & (x < x1)] = float(m)
    if not np.all(np.isfinite(out) & (out > 0)):
        raise ValueError("friction_patches: every friction coefficient must be finite and > 0")
    return out


def write_table(path: str | Path, x: np.ndarray, y: np.ndarray,
                mu: np.ndarray | None = None) -> Path:
    """Write a terrain table: header ``x,y`` (``x,y,mu`` with friction) then one ``%.17g`` row per
    sample.

    Parameters
    ----------
    path : str | Path
        Output file (parent folders are created). Written to a temporary file and renamed, so that
        concurrent writers of the same table never leave a partial file.
    x, y : numpy.ndarray
        Abscissae (m, constant spacing) and heights (m), same length.
    mu : numpy.ndarray, optional
        True friction coefficient per sample (finite, > 0); the FMU interpolates it at the contact
        point and uses it instead of its scalar ``mu`` parameter.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ValueError
        x and y not 1-D of equal length, mu of another shape, or a mu not finite and > 0.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"write_table: x and y must be 1-D of equal length (got {x.shape} and "
                         f"{y.shape})")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if mu is None:
        lines = ["x,y"] + ["%.17g,%.17g" % (xi, yi) for xi, yi in zip(x.tolist(), y.tolist())]
    else:
        mu = np.asarray(mu, dtype=np.float64)
        if mu.shape != x.shape:
            raise ValueError(f"write_table: mu must have the shape of x (got {mu.shape} and "
                             f"{x.shape})")
        if not np.all(np.isfinite(mu) & (mu > 0)):
            raise ValueError("write_table: every mu must be finite and > 0")
        lines = ["x,y,mu"] + ["%.17g,%.17g,%.17g" % row
                              for row in zip(x.tolist(), y.tolist(), mu.tolist())]
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(("\n".join(lines) + "\n").encode("ascii"))
    os.replace(tmp, path)
    return path


def read_table(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a terrain table written by :func:`write_table`.

    Parameters
    ----------
    path : str or Path
        The CSV (header line, then ``x,y`` or ``x,y,mu`` rows).

    Returns
    -------
    x, y : numpy.ndarray
        Abscissae and heights (m).
    """
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 0].copy(), data[:, 1].copy()


def read_friction(path: str | Path) -> np.ndarray | None:
    """The ``mu`` column of a terrain table.

    Parameters
    ----------
    path : str or Path
        The CSV.

    Returns
    -------
    numpy.ndarray or None
        The friction coefficient per sample, or None when the table has only ``x,y``.
    """
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 2].copy() if data.shape[1] >= 3 else None
