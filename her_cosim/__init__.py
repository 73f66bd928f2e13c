"""her-cosim: FMI 2.0 co-simulation toolkit for the Hybrid Environmental Robot (HER).

Public entry points
-------------------
fmu_path
    Locate (and build when needed) the plant FMU ``build/fmu/HER.fmu``.
Plant
    One instance of the plant FMU driven through fmpy's ``FMU2Slave``.
rough_profile, write_table
    The paper's rough terrain (seed 6) and its CSV table.
"""

from __future__ import annotations

from .errors import FMUBuildError, FMUError, HerError

__all__ = ["HerError", "FMUError", "FMUBuildError", "fmu_path", "Plant", "rough_profile",
           "write_table"]
__version__ = "0.1.0"


def __getattr__(name: str):  # lazy: importing the package must not need fmpy or a build
    if name == "fmu_path":
        from .fmu import fmu_path

        return fmu_path
    if name == "Plant":
        from .plant import Plant

        return Plant
    if name in ("rough_profile", "write_table"):
        from . import terrain

        return getattr(terrain, name)
    raise AttributeError(f"module 'her_cosim' has no attribute {name!r}")
