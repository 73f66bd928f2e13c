"""Names and defaults that the command line needs before any heavy package is imported.

The modules that own these values (:mod:`.scenarios`, :mod:`.master`, :mod:`.native.controller`,
:mod:`.stability.loops`, :mod:`.bench`, :mod:`.bus.bench`, :mod:`.engines`) import them from here,
so ``her-cosim --help``, ``--version`` and an argument error answer without numpy, fmpy or
python-control (``make bench``: *Command line*).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["CONTROLLERS", "RUNNABLE_CONTROLLERS", "NATIVE_CONTROLLERS", "COUPLINGS", "DEFAULT_H",
           "BASELINE_REV", "SPIN_US", "BUS_TIMEOUT", "ENGINE_TABLE", "SCENARIO_IDS", "STUDIES",
           "BENCH_SECTIONS", "ALGORITHM_NAMES",
           "PLANT_VARIANT_NAMES"]

#: The controllers (Python classes) that reports, studies and comparisons use by default.
CONTROLLERS = ("drtc", "tvc")
#: The C++ laws of fmu/control through HERControl.fmu, by name -> the law they implement.
NATIVE_CONTROLLERS = {"drtc-native": "drtc", "tvc-native": "tvc"}
#: Every controller name a scenario or ``run --controller`` may ask for.
RUNNABLE_CONTROLLERS = (*CONTROLLERS, *NATIVE_CONTROLLERS)
#: Values of the master's ``coupling``: the default first.
COUPLINGS = ("gauss-seidel", "jacobi")
#: Master steps (s) of the stability analysis; the first is used for the margins.
DEFAULT_H = (0.001, 0.005, 0.01, 0.02, 0.05)
#: The git revision ``make bench`` compares with: the commit before the Python path's second round
#: (Command/dict per step, typed ctypes prototypes, a Python call per FMI call, rows converted at
#: the end of the run).
BASELINE_REV = "6c8b0a4"
#: Paced runs (``run --realtime``, ``hil --realtime``): spin this long before each step's due time
#: instead of sleeping (us); the OS wakes a sleeping thread up to a few hundred us late.
SPIN_US = 300.0
#: Bus periods without a frame before the ECU (and the drive) command zero torque.
BUS_TIMEOUT = 20
#: The names of :data:`her_cosim.scenarios.PLANT_VARIANTS`, the paper's robot first.
PLANT_VARIANT_NAMES = ("paper", "inertial", "extended")
#: The built-in scenario ids (:data:`her_cosim.scenarios.BUILTIN`, same order).
SCENARIO_IDS = ("flat", "sine", "steep", "rough", "rough_fast")
#: The master algorithms (:data:`her_cosim.algorithms.ALGORITHMS`, same order), the default first.
ALGORITHM_NAMES = ("fixed", "adaptive-doubling", "adaptive-energy", "extrapolated", "iterative")
#: The built-in sweep studies (``make studies``), which ``her-cosim sweep NAME`` finds by name.
STUDIES = Path(__file__).resolve().parent.parent / "studies"
#: The sections of ``make bench`` (``her-cosim bench --only``), in the order they run.
BENCH_SECTIONS = ("native", "variant_accuracy", "python_steps", "controllers", "cosim",
                  "master_vs_fmpy", "scaling", "memory", "breakdown", "paced", "native_loop",
                  "sweep", "before_after", "cli")
#: The co-simulation engines of ``her-cosim cosim``: (name, couplings with the default first,
#: package, adapter module in :mod:`her_cosim.engines`, run in a child process, summary).
ENGINE_TABLE = (
    ("her", ("gauss-seidel", "jacobi"), "her-cosim", "her", True,
     "our master (her_cosim.master.run) with the Python controller the SSP parameterises"),
    ("libcosim", ("jacobi",), "libcosimpy", "libcosim", True,
     "libcosim's fixed-step algorithm (CosimExecution.from_ssp_file)"),
    ("fmpy", ("jacobi",), "fmpy", "fmpy_ssp", True, "fmpy.ssp.simulation.simulate_ssp"),
    ("ecos", ("jacobi",), "ecospy", "ecos", True, "Ecos (EcosSimulation from the SSP)"),
    ("container", ("jacobi", "gauss-seidel"), "fmu_manipulation_toolbox", "container", True,
     "an fmu_manipulation_toolbox FMU container of both FMUs (parallel, or sequential mode), "
     "run by fmpy"),
)
