"""DRTC and TVC as FMI 2.0 co-simulation FMUs, packaged with pythonfmu from ``controllers/``.

:func:`build_controller_fmu` writes ``DRTC.fmu`` / ``TVC.fmu``; :func:`controller_fmu_path` returns
the
default ``build/fmu/`` file, building it when missing or stale.
"""

from .build import build_controller_fmu, controller_fmu_path, default_controller_fmu
from .interface import LAWS, MODEL_IDENTIFIERS, controller_interface

__all__ = [
    "LAWS",
    "MODEL_IDENTIFIERS",
    "build_controller_fmu",
    "controller_fmu_path",
    "controller_interface",
    "default_controller_fmu",
]
