"""Fixed-step master algorithm: the Python controller and the plant FMU exchange signals at the
communication points ``t_k = k h`` with zero-order hold (MODEL.md, "Plant semantics").

Gauss-Seidel (the default), at ``t_k``: read the FMU outputs ``y_k``, call the controller, set the
torques, ``doStep(t_k, h)``: the torques applied over ``[t_k, t_k+1)`` are ``u_k = C(t_k, y_k)``.

Options (:func:`run`):

* ``controller_period = n h``: the controller is called at ``k = 0, n, 2n, ...`` only and its
  command is held in between: ``z_k = C(t_j, y_j)`` with ``j = n floor(k / n)``.
* ``delay = N`` (master steps): the command reaches the plant ``N h`` later.
* ``coupling = "jacobi"``: every unit steps from the values at ``t_k``. The plant's input at ``t_k``
  is the controller's output at ``t_k``, i.e. the command computed from ``y`` at the previous
  communication point (a direct-feedthrough controller FMU whose inputs are set at ``t_k`` after its
  outputs were read): one more master step of delay.

Together: ``u_k = z_max(k - d, 0)`` with ``d = delay + (1 if jacobi else 0)``. Before the first
command arrives (``k < d``) the plant gets the first command ``z_0``: the robot is at rest before
``t = 0``, so ``z_0`` is what its controller had been issuing (libcosim's initialisation iterations
give the same start). Hence ``jacobi`` equals ``gauss-seidel`` with one more step of ``delay``, bit
for bit. Each recorded row holds the applied torques ``u_k`` and the diagnostics of the controller
call that produced them.
"""

from __future__ import annotations

import collections
import csv
import ctypes
import math
import operator
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Protocol, Sequence

import numpy as np

from controllers.base import ControllerBase

from .errors import HerError
from .names import COUPLINGS
from .recording import ResultWriter, open_writer, write_csv_rows
from .timegrid import check_steps

__all__ = [
    "Controller",
    "RunResult",
    "run",
    "INPUT_COLUMNS",
    "CTRL_PREFIX",
    "COUPLINGS",
    "controller_steps",
    "check_steps",
    "check_delay",
    "check_coupling",
]

#: Columns recording the torques the controller commanded (N.m).
INPUT_COLUMNS = ("T1", "T2")
#: Prefix of controller-diagnostic columns (``ctrl.a_des`` ...).
CTRL_PREFIX = "ctrl."


def check_coupling(coupling: Any) -> str:
    """Check a coupling name.

    Parameters
    ----------
    coupling : str
        ``"gauss-seidel"`` or ``"jacobi"`` (:data:`COUPLINGS`).

    Returns
    -------
    str
        ``coupling``.

    Raises
    ------
    HerError
        Another value.
    """
    if coupling not in COUPLINGS:
        raise HerError(f"coupling must be one of {', '.join(COUPLINGS)}, not {coupling!r}")
    return coupling


def check_delay(delay: Any) -> int:
    """Check an actuation delay.

    Parameters
    ----------
    delay : int
        Master steps (a float with an integer value is accepted).

    Returns
    -------
    int
        The delay, >= 0.

    Raises
    ------
    HerError
        A negative, fractional or non-numeric delay.
    """
    if (
        isinstance(delay, bool)
        or not isinstance(delay, (int, float))
        or delay < 0
        or delay != int(delay)
    ):
        raise HerError(f"delay must be a whole number of master steps >= 0, not {delay!r}")
    return int(delay)


def controller_steps(controller_period: float | None, h: float) -> int:
    """Master steps per controller call.

    Parameters
    ----------
    controller_period : float or None
        Controller period (s); None: every master step.
    h : float
        Master step (s).

    Returns
    -------
    int
        ``controller_period / h`` (1 for None).

    Raises
    ------
    HerError
        ``controller_period`` is not a positive finite multiple of ``h`` (within 1e-9 relative).
    """
    if controller_period is None:
        return 1
    p = controller_period
    if isinstance(p, bool) or not isinstance(p, (int, float)) or not (p > 0 and math.isfinite(p)):
        raise HerError(f"controller_period must be a positive number of seconds, not {p!r}")
    n = round(p / h)
    if n < 1 or abs(n * h - p) > 1e-9 * p:
        raise HerError(
            f"controller_period {p!r} s is not a multiple of the master step h = {h!r} s"
        )
    return int(n)


class Controller(Protocol):
    """What the master calls: ``ctrl(t, meas) -> Command`` (``.T1``, ``.T2`` in N.m, ``.diag``)."""

    diag_names: tuple[str, ...]

    def __call__(self, t: float, meas: dict[str, float]) -> Any: ...


@dataclass
class RunResult:
    """Recorded signals of one run.

    Attributes
    ----------
    data : numpy.ndarray
        Structured array: ``time`` (s), every FMU output by its FMU name (booleans as 0/1)
        evaluated with that row's torques ``T1``, ``T2`` (N.m, held from that row's time), and
        the controller diagnostics ``ctrl.*``. The last row is the final state (no command: NaN
        torques).
    end_reason : str
        ``"t_end"``, ``"flipped"``, ``"end_of_terrain"``, ``"diverged"`` or
        ``"controller_error: ..."``.
    steps : int
        Communication steps completed.
    wall_s : float
        Wall-clock duration of the run loop (s).
    cpu_s : float
        CPU time of this process during the run loop (s): on a shared machine, the wall time
        also holds the time spent waiting for a core.
    meta : dict
        Free-form run information (scenario id, controller, h, Vd).
    """

    data: np.ndarray
    end_reason: str
    steps: int = 0
    wall_s: float = 0.0
    cpu_s: float = 0.0
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def names(self) -> tuple[str, ...]:
        """The recorded signal names, ``time`` first."""
        return tuple(self.data.dtype.names or ())

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    def to_csv(self, path: str | Path) -> Path:
        """Write ``time`` then one column per signal, full precision (``repr`` of each float).

        Parameters
        ----------
        path : str or Path
            The CSV file.

        Returns
        -------
        Path
            ``path``.

        Raises
        ------
        HerError
            The file cannot be written.
        """
        path = Path(path)
        try:
            with path.open("w", newline="", encoding="utf-8") as fh:
                csv.writer(fh).writerow(self.names)
                write_csv_rows(fh, self.data.tolist())
        except OSError as exc:
            raise HerError(
                f"cannot write results to {str(path)!r}: {exc.strerror or exc}"
            ) from None
        return path

    @classmethod
    def from_csv(cls, path: str | Path, end_reason: str = "") -> "RunResult":
        """Read a CSV written by :meth:`to_csv`.

        Parameters
        ----------
        path : str or Path
            The CSV file.
        end_reason : str
            Why the run ended (not stored in the file).

        Returns
        -------
        RunResult
            The result.

        Raises
        ------
        HerError
            The file cannot be read or is not a results CSV.
        """
        path = Path(path)
        try:
            with path.open(newline="", encoding="utf-8") as fh:
                rows = list(csv.reader(fh))
        except OSError as exc:
            raise HerError(
                f"cannot read results from {str(path)!r}: {exc.strerror or exc}"
            ) from None
        if not rows or rows[0][:1] != ["time"]:
            raise HerError(f"{str(path)!r} is not a her-cosim result (first column must be 'time')")
        dtype = [(n, "f8") for n in rows[0]]
        data = np.array([tuple(float(v) for v in r) for r in rows[1:]], dtype=dtype)
        return cls(data=data, end_reason=end_reason, steps=max(len(data) - 1, 0))

    @classmethod
    def from_parquet(cls, path: str | Path, end_reason: str = "") -> "RunResult":
        """Read a Parquet file streamed by :func:`run` (``out="....parquet"``; needs pyarrow).

        Parameters
        ----------
        path : str or Path
            The Parquet file.
        end_reason : str
            Why the run ended (not stored in the file).

        Returns
        -------
        RunResult
            The result.

        Raises
        ------
        HerError
            pyarrow is missing or the file cannot be read.
        """
        try:
            import pyarrow.parquet as pq
        except ImportError:
            raise HerError(
                "reading Parquet results needs pyarrow: pip install 'her-cosim[parquet]'"
            ) from None
        try:
            table = pq.read_table(str(path))
        except (OSError, ValueError) as exc:
            raise HerError(f"cannot read results from {str(path)!r}: {exc}") from None
        names = table.column_names
        if names[:1] != ["time"]:
            raise HerError(f"{str(path)!r} is not a her-cosim result (first column must be 'time')")
        data = np.zeros(table.num_rows, dtype=[(n, "f8") for n in names])
        for n in names:
            data[n] = table.column(n).to_numpy()
        return cls(data=data, end_reason=end_reason, steps=max(len(data) - 1, 0))


def _getter(names: Sequence[str]) -> Callable[[dict[str, float]], tuple[Any, ...]]:
    """``d -> (d[n] for n in names)`` as a tuple, fast (itemgetter: a bare value for one name)."""
    if not names:
        return lambda d: ()
    if len(names) == 1:
        name = names[0]
        return lambda d: (d[name],)
    return operator.itemgetter(*names)


def run(
    plant: Any,
    controller: Controller,
    t_end: float,
    h: float = 1e-3,
    output_every: int = 1,
    progress: Callable[[float], None] | None = None,
    meta: dict[str, Any] | None = None,
    pacer: Any = None,
    coupling: str = "gauss-seidel",
    controller_period: float | None = None,
    delay: int = 0,
    diagnostics: bool = True,
    out: str | Path | None = None,
    keep: bool = True,
    chunk_rows: int = 4096,
) -> RunResult:
    """Co-simulate ``plant`` (a :class:`her_cosim.plant.Plant`) with ``controller`` to ``t_end``.

    Parameters
    ----------
    plant : Plant
        An initialised plant instance at its start time.
    controller : Controller
        Called with the time (s) and the FMU outputs by name: the ones it lists in
        ``controller.inputs`` when it has that attribute, all of them otherwise. A
        :class:`controllers.base.ControllerBase` is called through its ``solve`` (the same command
        without a :class:`~controllers.base.Command`).
    t_end : float
        Stop time (s); the run also stops when the FMU reports termination.
    h : float
        Communication step (s), > 0.
    output_every : int
        Record every n-th communication point (the last point is always recorded).
    progress : callable, optional
        Called with the simulated time every 0.1 s of simulated time.
    meta : dict, optional
        Stored in the result.
    pacer : her_cosim.realtime.Pacer, optional
        Paces the loop to the wall clock: ``pacer.start(h)`` before the first step,
        ``pacer.wait(k)`` at the start of step k (before the outputs are read), ``pacer.stop()``
        after the last.
    coupling : {"gauss-seidel", "jacobi"}
        Gauss-Seidel: the command from ``y(t_k)`` is applied from ``t_k``. Jacobi: every unit steps
        from the values at ``t_k``, so it is applied from ``t_k+1`` (module docstring).
    controller_period : float, optional
        Controller period (s), a multiple of ``h``; the command is held between calls (default h).
    delay : int
        Actuation delay in master steps (``delay h`` s); the first command fills the delay line.
    diagnostics : bool
        Record the controller's diagnostics (``ctrl.*`` columns).
    out : path, optional
        Stream the recorded rows to this file in chunks of ``chunk_rows`` while the run goes:
        Parquet for a ``.parquet`` suffix (needs pyarrow), CSV otherwise (the bytes of
        :meth:`RunResult.to_csv`).
    keep : bool
        Keep every recorded row in memory (``RunResult.data``). False: memory stays flat whatever
        the run length, and ``data`` holds only the last recorded row (the rows are in ``out``).
    chunk_rows : int
        Rows per chunk written to ``out`` (and held in memory when ``keep`` is False).

    Returns
    -------
    RunResult
        The recorded signals and why the run ended. A controller that raises or returns a non-finite
        torque ends the run; what was computed up to then is kept.

    Raises
    ------
    HerError
        Bad master options (step, end time, coupling, period, delay, output_every, chunk_rows)
        or an output that cannot be written.
    """
    if not (h > 0 and math.isfinite(h)):
        raise HerError(f"master step h must be positive and finite, not {h!r}")
    if not (t_end > 0 and math.isfinite(t_end)):
        raise HerError(f"t_end must be positive and finite, not {t_end!r}")
    if not (isinstance(output_every, int) and output_every >= 1):
        raise HerError(f"output_every must be a positive integer, not {output_every!r}")
    if isinstance(chunk_rows, bool) or not (isinstance(chunk_rows, int) and chunk_rows >= 1):
        raise HerError(f"chunk_rows must be a positive integer, not {chunk_rows!r}")
    n_steps = check_steps(t_end, h)
    n_ctrl = controller_steps(controller_period, h)
    lag = check_delay(delay) + (check_coupling(coupling) == "jacobi")
    out_names: Sequence[str] = plant.output_names
    all_diag: tuple[str, ...] = tuple(getattr(controller, "diag_names", ()))
    diag_names = all_diag if diagnostics else ()
    n_diag = len(diag_names)
    columns = ["time", *out_names, *INPUT_COLUMNS, *(CTRL_PREFIX + n for n in diag_names)]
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
