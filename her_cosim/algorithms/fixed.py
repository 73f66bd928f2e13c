"""The fixed-step algorithm: Gauss-Seidel or Jacobi at ``t_k = k h`` with zero-order hold, a
controller period and an actuation delay (:mod:`her_cosim.master`'s docstring gives the semantics).

Its whole run is one loop (:meth:`FixedStep.run`), the master's hot path: the plant's
``stepper``, the controller's ``solve`` and the rows packed as C doubles. Its :meth:`FixedStep.step`
is one Gauss-Seidel step of the same loop for the variable-step driver (:mod:`.driver`), which gives
the same results with ``h_min = h_max = h``.
"""

from __future__ import annotations

import collections
import ctypes
import math
import operator
import struct
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from controllers.base import ControllerBase

from ..master import CTRL_PREFIX, INPUT_COLUMNS, RunResult, check_steps
from ..recording import ResultWriter, open_writer
from .base import HoldStep

__all__ = ["FixedStep", "run_fixed"]


class FixedStep(HoldStep):
    """Fixed steps, zero-order hold (the default algorithm): today's master, bit for bit."""

    name = "fixed"
    rollback = False

    def run(self, plant: Any, controller: Any, t_end: float, h: float, **options: Any) -> RunResult:
        """The whole run in the hot loop (:func:`run_fixed`; options as
        :func:`her_cosim.master.run`)."""
        return run_fixed(plant, controller, t_end, h, **options)


def run_fixed(
    plant: Any,
    controller: Any,
    t_end: float,
    h: float,
    n_ctrl: int = 1,
    lag: int = 0,
    output_every: int = 1,
    progress: Callable[[float], None] | None = None,
    meta: dict[str, Any] | None = None,
    pacer: Any = None,
    diagnostics: bool = True,
    out: str | Path | None = None,
    keep: bool = True,
    chunk_rows: int = 4096,
) -> RunResult:
    """The fixed-step run of :func:`her_cosim.master.run` (arguments checked there): ``n_ctrl``
    master steps per controller call, ``lag`` steps from a command to the plant (delay, plus one for
    Jacobi)."""
    out_names: Sequence[str] = plant.output_names
    all_diag: tuple[str, ...] = tuple(getattr(controller, "diag_names", ()))
    diag_names = all_diag if diagnostics else ()
    n_diag = len(diag_names)
    columns = ["time", *out_names, *INPUT_COLUMNS, *(CTRL_PREFIX + n for n in diag_names)]
    n_steps = check_steps(t_end, h)
    n_rows = n_steps // output_every + 2
    cap = n_rows if keep else min(n_rows, chunk_rows)

    # The plant's hot path (a Plant: values_reader, stepper): the FMU writes the Real outputs of a
    # recorded row straight into buf and the Boolean ones into flags; time, torques and diagnostics
    # are packed per row, copied into buf's columns when a chunk is complete. Other plants go
    # through an adapter.
    kind = type(plant)
    fast = all(callable(getattr(kind, a, None)) for a in ("values_reader", "stepper")) and hasattr(
        kind, "output_counts"
    )
    n_real, n_bool = plant.output_counts if fast else (len(out_names), 0)
    buf = np.empty((cap, len(columns)))  # every cell of a row is written before the row is used
    flags = np.zeros((cap, n_bool), dtype=np.intc)
    real_p, real_stride = buf.ctypes.data + buf.strides[1], buf.strides[0]
    flag_p, flag_stride = flags.ctypes.data, flags.strides[0]
    bool_names = out_names[n_real:]
    advance = plant.stepper() if fast else _Adapter(plant, n_real).advance

    # The controller: a ControllerBase with a plain __call__ through solve(t, values) on the plant's
    # value reader; anything else through ctrl(t, meas) with its diagnostics checked here (a missing
    # or non-numeric one ended the run with a traceback and lost the results).
    wanted = getattr(controller, "inputs", None)
    partial = [
        math.nan,
        math.nan,
    ]  # torques of a command whose diagnostics were bad (kept in its row)
    solver = bool(fast and wanted and type(controller).__call__ is ControllerBase.__call__)
    if solver:
        measure = plant.values_reader(wanted)
        compute = controller.solve
    else:
        measure = (
            plant.reader(wanted)
            if wanted and callable(getattr(plant, "reader", None))
            else plant.outputs
        )
        get_diag = _getter(all_diag)

        def compute(t: float, meas: dict[str, float]) -> tuple[float, float, tuple[float, ...]]:
            partial[0] = partial[1] = math.nan
            cmd = controller(t, meas)
            partial[0], partial[1] = T1, T2 = float(cmd.T1), float(cmd.T2)
            return T1, T2, tuple(map(float, get_diag(cmd.diag)))

    writer: ResultWriter | None = open_writer(out, columns) if out is not None else None
    # Per recorded row, time, torques and diagnostics packed as C doubles (bytes: no object the
    # garbage collector tracks, and a chunk becomes an array in one join).
    n_pack = 3 + n_diag
    if n_diag == len(all_diag):
        pack_row = struct.Struct(f"{n_pack}d").pack
    else:
        pack_head = struct.Struct("3d").pack

        def pack_row(t: float, T1: float, T2: float, *diag: float) -> bytes:
            return pack_head(t, T1, T2)

    packed: list[bytes] = []
    record = packed.append
    no_diag = tuple(math.nan for _ in all_diag)
    row = start = 0  # next row of buf; first row of the chunk not yet completed
    flush_at = min(cap, chunk_rows)
    last: np.ndarray | None = None

    def flush() -> None:
        """Complete rows [start, row) from packed and flags; write; free them unless kept."""
        nonlocal row, start, flush_at, last
        n = row - start
        if n:
            block = buf[start:row]
            head = np.frombuffer(b"".join(packed), dtype=float).reshape(n, n_pack)
            block[:, 0] = head[:, 0]
            if n_bool:
                block[:, 1 + n_real : 1 + n_real + n_bool] = flags[start:row] != 0
            block[:, 1 + n_real + n_bool :] = head[:, 1:]
            if writer is not None:
                writer.write(block)
            packed.clear()
            last = block[-1:].copy()
        if keep:
            start = row
            flush_at = min(row + chunk_rows, cap)
        else:
            row = start = 0

    def put(t: float, meas: dict[str, float], T1: float, T2: float) -> None:
        """A row from an outputs dictionary, without diagnostics (the final rows)."""
        nonlocal row
        buf[row, 1 : 1 + n_real] = [float(meas[n]) for n in out_names[:n_real]]
        record(pack_row(t, T1, T2, *no_diag))
        if n_bool:
            flags[row] = [1 if meas[n] else 0 for n in bool_names]
        row += 1
        if row == flush_at:
            flush()

    def controller_stop(t: float, T1: float, T2: float, exc: Exception | None) -> str:
        """Record the final row of a run the controller ended (``exc`` raised, or a non-finite
        torque); the end reason."""
        put(t, plant.outputs(), T1, T2)
        if exc is not None:
            return f"controller_error: {type(exc).__name__}: {exc}"
        return f"controller_error: non-finite torque (T1={T1}, T2={T2}) at t={t:.6g} s"

    def plant_stop() -> str:
        """Record the final row of a run the plant ended; the end reason."""
        put(plant.time, plant.outputs(), math.nan, math.nan)
        return plant.end_reason or "terminated"

    # The common case in a loop of its own: the plant's and the controller's hot paths, the
    # controller every step, no delay, every step recorded, no pacer or progress callback. Each
    # step does what the general loop below does for these options, in the same order.
    hot = (
        solver and n_ctrl == 1 and not lag and output_every == 1
        and pacer is None and progress is None
    )
    pacer_wait = pacer.wait if pacer is not None else None
    # Commands on their way to the plant (delay line of ``lag`` steps), each (T1, T2, diagnostics).
    line: collections.deque[tuple[float, float, tuple[float, ...]]] = collections.deque()
    isfinite = math.isfinite
    T1 = T2 = math.nan
    diag: tuple[float, ...] = ()
    reason = "t_end"
    t0 = plant.time
    every_progress = max(1, int(round(0.1 / h)))
    to_call = to_record = 0  # steps until the next controller call / recorded row
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    if pacer is not None:
        pacer.start(h)
    k = 0
    try:
        if hot:
            # the plant reads the controller's inputs at the end of each step: one call fewer
            step_read = plant.stepper(wanted)
            values = measure() if n_steps else ()
            for k in range(n_steps):
                t = t0 + k * h
                try:
                    T1, T2, diag = compute(t, values)
                except Exception as exc:  # as in the general loop
                    reason = controller_stop(t, *partial, exc)
                    break
                if not isfinite(T1 + T2) and not (isfinite(T1) and isfinite(T2)):
                    reason = controller_stop(t, T1, T2, None)
                    break
                values = step_read(
                    T1, T2, h, real_p + row * real_stride, flag_p + row * flag_stride
                )
                record(pack_row(t, T1, T2, *diag))
                row += 1
                if row == flush_at:
                    flush()
                if values is None:
                    k += 1
                    reason = plant_stop()
                    break
            else:
                k = n_steps
                put(t0 + k * h, plant.outputs(), math.nan, math.nan)
        while not hot:
            t = t0 + k * h  # communication points from the step count: no drift
            if pacer_wait is not None:
                pacer_wait(k)
            if k >= n_steps:
                put(t, plant.outputs(), math.nan, math.nan)
                break
            if not to_call:
                to_call = n_ctrl
                meas = measure()
                try:
                    T1, T2, diag = compute(t, meas)
                except Exception as exc:  # a user controller may raise anything: stop, keep results
                    reason = controller_stop(t, *partial, exc)
                    break
                if not (isfinite(T1) and isfinite(T2)):
                    reason = controller_stop(t, T1, T2, None)
                    break
            to_call -= 1
            if lag:
                if k == 0:
                    line.extend([(T1, T2, diag)] * lag)
                line.append((T1, T2, diag))
                uT1, uT2, udiag = line.popleft()
            else:
                uT1, uT2, udiag = T1, T2, diag
            if to_record:
                ok = advance(uT1, uT2, h)
            else:
                # Recorded after the torques are set: the row holds y(x_k, u_k), consistent with
                # T1, T2.
                ok = advance(uT1, uT2, h, real_p + row * real_stride, flag_p + row * flag_stride)
                record(pack_row(t, uT1, uT2, *udiag))
                row += 1
                if row == flush_at:
                    flush()
                to_record = output_every
            to_record -= 1
            k += 1
            if not ok:
                reason = plant_stop()
                break
            if progress is not None and k % every_progress == 0:
                progress(t + h)
        wall = time.perf_counter() - wall0
        cpu = time.process_time() - cpu0
        if pacer is not None:
            pacer.stop()
        flush()
    finally:
        if writer is not None:
            writer.close()
    rec = np.dtype((np.record, [(c, "f8") for c in columns]))
    if keep:
        data = buf[:row].view(rec)[:, 0]
    else:
        data = last.view(rec)[:, 0] if last is not None else np.zeros(0, dtype=rec)
    return RunResult(
        data=data, end_reason=reason, steps=k, wall_s=wall, cpu_s=cpu, meta=dict(meta or {})
    )


def _getter(names: Sequence[str]) -> Callable[[dict[str, float]], tuple[Any, ...]]:
    """``d -> (d[n] for n in names)`` as a tuple, fast (itemgetter: a bare value for one name)."""
    if not names:
        return lambda d: ()
    if len(names) == 1:
        name = names[0]
        return lambda d: (d[name],)
    return operator.itemgetter(*names)


class _Adapter:
    """The plant hot-path interface (:meth:`her_cosim.plant.Plant.stepper`) over any object with
    ``set_torques``, ``outputs`` and ``step``: the row's outputs are written as C doubles at the
    address."""

    def __init__(self, plant: Any, n_out: int) -> None:
        self.plant = plant
        self.row = ctypes.c_double * n_out
        self.names = plant.output_names

    def advance(
        self, T1: float, T2: float, h: float, real_address: int = 0, bool_address: int = 0
    ) -> bool:
        p = self.plant
        p.set_torques(T1, T2)
        if real_address:
            out = p.outputs()
            self.row.from_address(real_address)[:] = [float(out[n]) for n in self.names]
        return p.step(h)
