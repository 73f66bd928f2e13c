"""libcosim (Open Simulation Platform) through libcosimpy: ``CosimExecution.from_ssp_file`` and its
fixed-step algorithm, a Jacobi master (every slave steps from the values exchanged at ``t_k``).

Quirks handled here:

* ``from_ssp_file`` takes the step size as an integer number of **nanoseconds** (``int(0.001)`` is
  0) and, given none, needs the OSP ``FixedStepAlgorithm`` annotation: it crashed without either.
  The step always comes from :class:`~her_cosim.engines.system.System` and is passed in ns.
* libcosim logs every FMU message at trace level by default: the log level is set to ``error``.
* The first ``step()`` also initialises, and the last-value observer holds zeros before it, so row 0
  (the values after initialisation) comes from observers that record from step 0: a time-series
  observer for the Real variables (full precision), a file observer restricted by a LogConfig.xml to
  the plant's Boolean outputs (written as 0/1). libcosimpy does not wrap the LogConfig form, and its
  sample reader drops the last sample when reading from step 0 (it counts step numbers equal to 0),
  so both are called through the C API here.
* The observers record a slave's inputs as it last used them (one step late): the torques of row k
  are the controller's outputs ``T1``, ``T2`` observed at step k, the ones libcosim transfers to the
  plant for the step from ``t_k``.
* A C++ exception inside libcosim (e.g. ``fmi2GetReal`` on a Boolean) ends in ``std::terminate``:
  the engine runs in a child process (:mod:`her_cosim.engines.worker`).
"""

from __future__ import annotations

import csv
import ctypes
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from .base import Recording, end_reason_of
from .system import CONTROLLER, PLANT, EngineError, System

__all__ = ["simulate"]


def _log_config(path: Path, names: list[str]) -> Path:
    body = "".join(f'<variable name="{n}"/>' for n in names)
    path.write_text(
        f'<?xml version="1.0" encoding="utf-8"?>\n<simulators><simulator name="{PLANT}" '
        f'decimationFactor="1">{body}</simulator></simulators>\n',
        encoding="utf-8",
    )
    return path


def simulate(system: System, coupling: str, n_steps: int) -> Any:
    """Run ``system`` in libcosim (libcosimpy), the step in integer nanoseconds: a RunResult.

    The adapter interface: :meth:`~her_cosim.engines.base.Engine.adapter`.

    Raises
    ------
    EngineError
        libcosim refused the system or failed during the run.
    """
    from libcosimpy._internal import libcosimc, wrap_function
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    step_ns = round(system.step * 1e9)
    if step_ns < 1 or abs(step_ns * 1e-9 - system.step) > 1e-12 * system.step:
        raise EngineError(
            f"{system.ssp}: libcosim needs a step size that is a whole number of ns, not "
            f"{system.step!r} s"
        )
    try:
        ex = CosimExecution.from_ssp_file(str(system.ssp), step_size=step_ns)
    except AssertionError as exc:
        raise EngineError(f"libcosim could not load {system.ssp}: {exc}") from None
    rec = Recording(system, n_steps)
    plant_i = ex.slave_index_from_instance_name(PLANT)
    ctrl_i = ex.slave_index_from_instance_name(CONTROLLER)
    vref = {
        PLANT: {v.name.decode(): v.reference for v in ex.slave_variables(plant_i)},
        CONTROLLER: {v.name.decode(): v.reference for v in ex.slave_variables(ctrl_i)},
    }
    p_real = [v.name for v in system.plant.variables("output", "Real")]
    p_bool = [v.name for v in system.plant.variables("output", "Boolean")]
    c_real = [v.name for v in system.controller.variables("output", "Real")]  # T1, T2, ctrl.*
    series = [(plant_i, PLANT, n) for n in p_real] + [(ctrl_i, CONTROLLER, n) for n in c_real]

    ts = CosimObserver.create_time_series()
    ex.add_observer(ts)
    for slave, comp, name in series:
        if not ts.start_time_series(slave, vref[comp][name], CosimVariableType.REAL):
            raise EngineError(f"libcosim: cannot observe {comp}.{name}")
    with tempfile.TemporaryDirectory(prefix="her-libcosim-") as tmp:
        log_dir = Path(tmp) / "log"
        create = wrap_function(
            lib=libcosimc(),
            funcname="cosim_file_observer_create_from_cfg",
            argtypes=[ctypes.c_char_p, ctypes.c_char_p],
            restype=ctypes.POINTER(CosimObserver),
        )
        fo_ptr = create(
            str(log_dir).encode(), str(_log_config(Path(tmp) / "LogConfig.xml", p_bool)).encode()
        )
        if not fo_ptr:
            raise EngineError("libcosim: cannot create its file observer")
        fo = CosimObserver(CosimObserver._CosimObserver__create_key, fo_ptr)
        ex.add_observer(fo)

        wall0 = time.perf_counter()
        ok = ex.step(n_steps)
        wall = time.perf_counter() - wall0
        done = round(ex.status().current_time / step_ns)
        reason = (
            "t_end"
            if ok and done == n_steps
            else (f"engine_error: libcosim stopped at t = {done * system.step:.6g} s")
        )

        get = wrap_function(
            lib=libcosimc(),
            funcname="cosim_observer_slave_get_real_samples",
            argtypes=[
                ctypes.POINTER(CosimObserver),
                ctypes.c_int,
                ctypes.c_uint32,
                ctypes.c_int64,
                ctypes.c_size_t,
                ctypes.POINTER(ctypes.c_double),
                ctypes.POINTER(ctypes.c_int64),
                ctypes.POINTER(ctypes.c_int64),
            ],
            restype=ctypes.c_int64,
        )
        n = done + 1
        values = np.empty(n)
        steps = np.empty(n, dtype=np.int64)
        times = np.empty(n, dtype=np.int64)
        ts_ptr = ts._CosimObserver__ptr
        col = rec.col
        for slave, comp, name in series:
            got = get(
                ts_ptr,
                slave,
                vref[comp][name],
                0,
                n,
                values.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
                steps.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)),
                times.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)),
            )
            if got != n or not np.array_equal(steps, np.arange(n)):
                raise EngineError(f"libcosim: {got} samples of {comp}.{name}, expected {n}")
            rec.data[:n, col[name]] = values
        del ex, fo, ts  # closes the observers' files
        rows = _read_log(log_dir, p_bool)
    if len(rows) < n:
        raise EngineError(f"libcosim: its file observer wrote {len(rows)} rows, expected {n}")
    rec.data[:n, rec.index(p_bool)] = rows[:n]
    rec.rows = n
    reason = end_reason_of(rec) or reason
    return rec.result(reason, done, wall, {"engine": "libcosim", "coupling": coupling})


def _read_log(log_dir: Path, names: list[str]) -> np.ndarray:
    """The plant's Boolean columns from libcosim's file observer CSV, a row per step from step 0."""
    files = sorted(f for f in log_dir.glob(f"{PLANT}_*.csv"))
    if len(files) != 1:
        raise EngineError(f"libcosim: expected one {PLANT} log in {log_dir}, found {len(files)}")
    with files[0].open(newline="") as fh:
        reader = csv.reader(fh)
        head = [h.strip() for h in next(reader)]
        idx = [head.index(n) for n in names]
        return np.array([[float(r[i]) for i in idx] for r in reader if r], dtype=float).reshape(
            -1, len(names)
        )
