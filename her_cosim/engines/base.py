"""The common "run this system" interface: an :class:`Engine` per master, the recording buffer every
adapter fills, and the result in :class:`her_cosim.master.RunResult` form.

Row ``k`` of a result is the communication point ``t_k = k h``: the plant's outputs as the engine
exposes them there, the torques ``T1``, ``T2`` (N.m) the plant gets over ``[t_k, t_k+1)`` and the
controller outputs ``ctrl.*`` of the same controller evaluation. The last row is the final state
(no command: NaN torques and diagnostics), as in ``her-cosim run``.
"""

from __future__ import annotations

import importlib
import importlib.metadata
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..master import CTRL_PREFIX, RunResult
from .system import EngineError, System

__all__ = ["Engine", "Recording", "package_version"]


@dataclass(frozen=True)
class Engine:
    """One co-simulation master behind :func:`her_cosim.engines.run_system`.

    Attributes
    ----------
    name : str
        ``--engine`` value.
    couplings : tuple of str
        The couplings it implements (``gauss-seidel``, ``jacobi``), its default first.
    package : str
        The distribution that provides it (for its version).
    module : str
        The adapter module in :mod:`her_cosim.engines`; it has ``simulate(system, coupling,
        n_steps)``.
    isolated : bool
        Run in a child process (a native engine that may crash must not take ours with it).
    summary : str
        One line for the help and the report.
    """

    name: str
    couplings: tuple[str, ...]
    package: str
    module: str
    isolated: bool
    summary: str

    def version(self) -> str:
        """The installed version of the engine's package (``"not installed"`` when missing).

        Returns
        -------
        str
        """
        return package_version(self.package)

    def adapter(self) -> Any:
        """The engine's adapter module (imported on first use).

        Every adapter module has ``simulate(system, coupling, n_steps) -> RunResult``:
        ``system`` the closed loop read from an SSP (:func:`~her_cosim.engines.system.load_system`),
        ``coupling`` ``"gauss-seidel"`` or ``"jacobi"`` (one the engine implements,
        :meth:`check_coupling`), ``n_steps`` communication steps of ``system.step`` s from t = 0;
        the result has rows at ``t_k = k h``, the columns :meth:`System.columns` and ``meta``
        naming the engine and coupling. A failing engine is an :class:`EngineError`.

        Returns
        -------
        module
        """
        return importlib.import_module(f"{__package__}.{self.module}")

    def check_coupling(self, coupling: str | None) -> str:
        """The coupling to use.

        Parameters
        ----------
        coupling : {"gauss-seidel", "jacobi"} or None
            The requested coupling; None: the engine's own (the first of :attr:`couplings`).

        Returns
        -------
        str
            ``coupling``, or the default.

        Raises
        ------
        EngineError
            The engine does not implement ``coupling``.
        """
        if coupling is None:
            return self.couplings[0]
        if coupling not in self.couplings:
            raise EngineError(
                f"engine {self.name!r} implements {' and '.join(self.couplings)} coupling only, "
                f"not {coupling!r}"
            )
        return coupling


def package_version(dist: str) -> str:
    """Installed version of a distribution.

    Parameters
    ----------
    dist : str
        The distribution's name (``libcosimpy``...).

    Returns
    -------
    str
        Its version, or ``"not installed"``.
    """
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


class Recording:
    """Rows ``0..n_steps`` of one run, in :meth:`System.columns` order, filled by an adapter.

    Adapters look up column indices once (:meth:`index`) and write whole rows or slices of
    :attr:`data`; :meth:`result` fixes the time column and the final row.
    """

    def __init__(self, system: System, n_steps: int) -> None:
        self.system = system
        self.n_steps = n_steps
        self.names = system.columns()
        self.col = {n: i for i, n in enumerate(self.names)}
        self.data = np.full((n_steps + 1, len(self.names)), np.nan)
        self.rows = 0  # rows written so far

    def index(self, names: list[str]) -> np.ndarray:
        """Column indices of ``names``.

        Parameters
        ----------
        names : list of str
            Recorded column names.

        Returns
        -------
        numpy.ndarray
            Their indices into :attr:`data`'s columns (intp).
        """
        return np.array([self.col[n] for n in names], dtype=np.intp)

    def result(self, end_reason: str, steps: int, wall_s: float, meta: dict[str, Any]) -> RunResult:
        """The recorded rows as a RunResult: ``time = k h``; no command in the final row.

        Parameters
        ----------
        end_reason : str
            Why the run ended (``t_end``, ``flipped``, ``end_of_terrain``, ``engine_error: ...``).
        steps : int
            Steps made.
        wall_s : float
            Wall time of the run (s).
        meta : dict
            Engine, coupling and what else the adapter records.

        Returns
        -------
        RunResult
        """
        n = self.rows
        data = self.data[:n].copy()
        data[:, 0] = np.arange(n) * self.system.step
        if n and n - 1 == steps:  # the final state: nothing was commanded there
            command = [
                i
                for name, i in self.col.items()
                if name in ("T1", "T2") or name.startswith(CTRL_PREFIX)
            ]
            data[n - 1, command] = np.nan
        rec = (
            np.rec.fromarrays(data.T, names=self.names)
            if n
            else np.zeros(0, [(c, "f8") for c in self.names])
        )
        return RunResult(
            data=np.asarray(rec), end_reason=end_reason, steps=steps, wall_s=wall_s, meta=meta
        )


def end_reason_of(rec: Recording) -> str | None:
    """The end reason the plant's flags in the last recorded row give.

    Parameters
    ----------
    rec : Recording
        A recording with ``rec.rows`` rows written.

    Returns
    -------
    str or None
        ``flipped`` / ``end_of_terrain`` when the last row's plant flag says so, else None.
    """
    if not rec.rows:
        return None
    row = rec.data[rec.rows - 1]
    for flag in ("flipped", "end_of_terrain"):
        if flag in rec.col and row[rec.col[flag]] > 0.5:
            return flag
    return None
