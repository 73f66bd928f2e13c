"""Many runs through one her-hil process: ``her-hil --batch`` for sweeps.

A :class:`HilBatch` keeps one ``her-hil --batch`` process. Each run writes a configuration into a
private folder, sends its path on the process's stdin and reads one JSON line back. The process
starts once, the FMU folders are extracted once per Python process (:func:`her_cosim.fmu.unpack`),
and her-hil dlopens each binary once; a run with the plant configuration of one of the last four
(the same terrain and plant parameters) restores that plant's initialized FMU state instead of
instantiating it again, so such a run costs its loop plus the controller's set-up. :func:`batch`
gives each thread of a process its own :class:`HilBatch`, which suits ``ProcessPoolExecutor``
workers and ``dask.distributed`` worker threads alike. The working folder is in ``/dev/shm`` where
there is one (the per-run files never touch a disk).
"""

from __future__ import annotations

import atexit
import json
import os
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..errors import HerError
from ..fmu import fmu_path, unpack
from ..scenarios import Scenario
from .controller import control_fmu_path
from .hil import HilResult, hil_config, hil_path, hil_result

__all__ = ["HilBatch", "batch"]


class HilBatch:
    """One ``her-hil --batch`` process and its working folder.

    Parameters
    ----------
    exe : path, optional
        The her-hil executable (default :func:`her_cosim.native.hil_path`).
    """

    def __init__(self, exe: Path | str | None = None) -> None:
        self.exe = Path(exe) if exe else hil_path()
        shm = Path("/dev/shm")
        self._dir = Path(tempfile.mkdtemp(prefix="her-hil-batch-",
                                          dir=shm if shm.is_dir() and os.access(shm, os.W_OK)
                                          else None))
        self._proc: subprocess.Popen[str] | None = None
        self._n = 0
        self._dirs: dict[tuple[Any, Any], tuple[Path, Path]] = {}

    def _process(self) -> subprocess.Popen[str]:
        if self._proc is None or self._proc.poll() is not None:
            try:
                self._proc = subprocess.Popen(
                    [str(self.exe), "--batch"],
                    stdin=subprocess.PIPE,
                    stdout=subprocess.PIPE,
                    text=True,
                    bufsize=1,
                )
            except OSError as exc:
                raise HerError(f"cannot start {self.exe}: {exc.strerror or exc}") from None
        return self._proc

    def run(
        self,
        scenario: Scenario,
        controller: str,
        *,
        fmu: Path | str | None = None,
        control_fmu: Path | str | None = None,
        diag: bool = False,
        record: Sequence[str] | None = None,
        timing: bool = True,
    ) -> HilResult:
        """Run ``scenario`` with the native ``controller`` (``"drtc-native"`` or
        ``"tvc-native"``) in this batch's her-hil process.

        Parameters
        ----------
        fmu, control_fmu : path, optional
            The plant FMU and HERControl.fmu (default: ``build/fmu``'s).
        diag : bool
            Record the ``ctrl.*`` columns too (the metrics need none).
        record : sequence of str, optional
            The plant outputs to record (default: every one); ``time``, ``T1`` and ``T2`` are always
            recorded. :data:`her_cosim.metrics.SIGNALS` is what the metrics read.
        timing : bool
            Measure each step's execution time (``report["timing"]["exec_*"]``).

        Raises
        ------
        HerError
            The run failed (her-hil's one-line message), or the process died.
        """
        dirs = self._dirs.get((fmu, control_fmu))
        if dirs is None:  # resolved once per pair of FMU arguments
            dirs = self._dirs[fmu, control_fmu] = (
                unpack(fmu or fmu_path()).directory,
                unpack(control_fmu or control_fmu_path()).directory)
        plant_dir, control_dir = dirs
        self._n += 1
        cfg = self._dir / f"run{self._n}.cfg"
        npy = self._dir / f"run{self._n}.npy"
        text = hil_config(
            scenario, controller, plant_dir=plant_dir, control_dir=control_dir, diag=diag,
            record=record, timing=timing,
        )
        cfg.write_text(text + f"out_npy = {npy}\n", encoding="utf-8")
        proc = self._process()
        try:
            proc.stdin.write(f"{cfg}\n")
            proc.stdin.flush()
            line = proc.stdout.readline()
        except OSError:
            line = ""
        if not line:
            status = proc.wait()
            for pipe in (proc.stdin, proc.stdout):
                try:
                    pipe.close()
                except OSError:
                    pass
            self._proc = None
            raise HerError(f"her-hil --batch stopped (exit status {status})")
        try:
            report = json.loads(line)
            if "error" in report:
                raise HerError(f"her-hil: error: {report['error']}")
            table = np.load(npy)
        finally:
            cfg.unlink(missing_ok=True)
            npy.unlink(missing_ok=True)
        return hil_result(report, table, scenario, controller)

    def close(self) -> None:
        """End the process (EOF on its stdin) and remove the working folder."""
        if self._proc is not None:
            try:
                self._proc.stdin.close()
                self._proc.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                self._proc.kill()
                self._proc.wait()
            self._proc.stdout.close()
            self._proc = None
        shutil.rmtree(self._dir, ignore_errors=True)


_local = threading.local()
_all: list[HilBatch] = []
_all_lock = threading.Lock()


def batch(exe: Path | str | None = None) -> HilBatch:
    """This thread's :class:`HilBatch` for ``exe`` (started on first use, closed at exit)."""
    exe = Path(exe) if exe else hil_path()
    cache = getattr(_local, "batches", None)
    if cache is None:
        cache = _local.batches = {}
    b = cache.get(exe)
    if b is None:
        b = cache[exe] = HilBatch(exe)
        with _all_lock:
            _all.append(b)
    return b


@atexit.register
def _close_all() -> None:
    with _all_lock:
        for b in _all:
            b.close()
        _all.clear()
