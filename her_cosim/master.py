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

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Protocol

import numpy as np

from .errors import HerError
from .names import COUPLINGS
from .recording import write_csv_rows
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
    algorithm: str = "fixed",
    tolerance: float | None = None,
    h_min: float | None = None,
    h_max: float | None = None,
    order: int | None = None,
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
    algorithm : str
        :data:`her_cosim.algorithms.ALGORITHMS`: ``"fixed"`` (default, the loop above), or one
        that runs on the variable-step driver (:mod:`her_cosim.algorithms.driver`, Gauss-Seidel, no
        delay or pacer): ``"adaptive-doubling"``, ``"adaptive-energy"``, ``"extrapolated"``,
        ``"iterative"``. ``h`` is then the first step (adaptive) or every step.
    tolerance : float, optional
        The algorithm's tolerance (:data:`her_cosim.algorithms.DEFAULT_TOLERANCE`).
    h_min, h_max : float, optional
        Bounds on an adaptive algorithm's steps (s; default ``h / 10`` and ``10 h``).
    order : int, optional
        Degree of the extrapolation polynomial (``"extrapolated"``, 0..3, default 1).

    Returns
    -------
    RunResult
        The recorded signals and why the run ended. A controller that raises or returns a non-finite
        torque ends the run; what was computed up to then is kept.

    Raises
    ------
    HerError
        Bad master options (step, end time, coupling, period, delay, output_every, chunk_rows,
        algorithm and its options), a unit that cannot save its state for an algorithm that rolls
        back, or an output that cannot be written.
    """
    if not (h > 0 and math.isfinite(h)):
        raise HerError(f"master step h must be positive and finite, not {h!r}")
    if not (t_end > 0 and math.isfinite(t_end)):
        raise HerError(f"t_end must be positive and finite, not {t_end!r}")
    if not (isinstance(output_every, int) and output_every >= 1):
        raise HerError(f"output_every must be a positive integer, not {output_every!r}")
    if isinstance(chunk_rows, bool) or not (isinstance(chunk_rows, int) and chunk_rows >= 1):
        raise HerError(f"chunk_rows must be a positive integer, not {chunk_rows!r}")

    from .algorithms import check_options, make_algorithm

    alg = make_algorithm(algorithm)
    if not alg.adaptive:
        check_steps(t_end, h)
    n_ctrl = controller_steps(controller_period, h)
    lag = check_delay(delay) + (check_coupling(coupling) == "jacobi")
    opts = check_options(algorithm, tolerance, h_min, h_max, order, h)
    common = dict(output_every=output_every, progress=progress, meta=meta,
                  diagnostics=diagnostics, out=out, keep=keep)
    if alg.name == "fixed":
        return alg.run(plant, controller, t_end, h, n_ctrl=n_ctrl, lag=lag, pacer=pacer,
                       chunk_rows=chunk_rows, **common)
    if lag or pacer is not None:
        raise HerError(f"algorithm {alg.name!r} runs Gauss-Seidel without delay or pacing "
                       "(coupling jacobi, delay and realtime belong to the fixed algorithm)")
    return alg.run(plant, controller, t_end, h, controller_period=controller_period, **opts,
                   **common)
