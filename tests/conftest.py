"""Shared fixtures: the plant FMU is built (or found) once per test session."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from her_cosim.fmu import fmu_path
from her_cosim.plant import Plant

#: Communication step of the tests (s).
H = 1e-3
#: A step that is a power of 2 (~1 ms): t = n H2 is exact, so every importer passes exactly H2.
H2 = 2.0**-10


@pytest.fixture(scope="session")
def her_fmu() -> Path:
    """``build/fmu/HER.fmu`` (or ``$HER_FMU``), built with CMake when missing or older than fmu/."""
    return fmu_path()


@pytest.fixture
def make_plant(her_fmu):
    """Factory ``make_plant(params=None, **kw) -> Plant``; every plant made is closed after the
    test."""
    made: list[Plant] = []

    def make(params=None, **kw) -> Plant:
        p = Plant(params, fmu=her_fmu, **kw)
        made.append(p)
        return p

    yield make
    for p in made:
        p.close()


def drive(plant: Plant, t_end: float, T1: float = 0.0, T2: float = 0.0, h: float = H) -> np.ndarray:
    """Hold the torques, step to ``plant.time + t_end`` and return the outputs after every step (n x
    m)."""
    n = int(round(t_end / h))
    rows = []
    plant.set_torques(T1, T2)
    for _ in range(n):
        if not plant.step(h):
            break
        rows.append(plant.output_values())
    return np.array(rows)


@pytest.fixture(scope="session")
def paper_quantities_now(her_fmu) -> dict:
    """The paper report's quantities ``{case: {controller: ...}}`` from today's runs (~3 s)."""
    from reference_runs import paper_quantities

    return paper_quantities(her_fmu)
