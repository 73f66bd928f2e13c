"""The native C++ control laws and the native bench loop, seen from Python.

- :class:`NativeController`: ``HERControl.fmu`` (DRTC or TVC in C++, ``fmu/control``) behind the
  controller protocol of :mod:`controllers.base`, so that ``her-cosim run --controller drtc-native``
  closes the loop through the C++ law while our master stays in Python;
- :func:`run_hil`: the native bench loop ``build/hil/her-hil`` (plant and controller FMU binaries
  driven through the FMI 2.0 C API, no Python per step), with the same metrics as ``run``.
"""

from .controller import NATIVE_CONTROLLERS, NativeController, control_fmu_path
from .hil import HilResult, hil_config, hil_path, run_hil, write_bundle

__all__ = [
    "NATIVE_CONTROLLERS",
    "HilResult",
    "NativeController",
    "control_fmu_path",
    "hil_config",
    "hil_path",
    "run_hil",
    "write_bundle",
]
