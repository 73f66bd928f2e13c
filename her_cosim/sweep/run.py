"""Running a sweep on a ``concurrent.futures`` executor (local processes or dask.distributed),
resuming from ``runs.jsonl``, then writing the table and the report.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from ..errors import HerError
from .plan import NATIVE, plan, run_task
from .report import write_report
from .spec import DEFAULT_OUT, SweepSpec, load_spec
from .storage import read_log, write_csv


@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    out : Path
        The output folder.
    table, report : Path
        ``runs.csv`` and ``README.md``.
    rows : list[dict]
        The table's rows, sorted by run id.
    ran, reused : int
        Runs computed now, and runs taken from an earlier (interrupted) invocation.
    wall_s : float
        Wall time of this invocation (s), runs only.
    executor : str
        ``"processes (N workers)"`` or ``"dask.distributed (ADDRESS, N workers)"``.
    """

    out: Path
    table: Path
    report: Path
    rows: list[dict[str, Any]] = field(default_factory=list)
    ran: int = 0
    reused: int = 0
    wall_s: float = 0.0
    executor: str = ""

    @property
    def errors(self) -> int:
        """Runs that could not start (their row has an ``error``)."""
        return sum(1 for r in self.rows if r.get("error"))


def _make_executor(workers: int | None, scheduler: str | None,
                   n_todo: int) -> tuple[cf.Executor, Any, str]:
    if scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise HerError("a scheduler address needs dask.distributed: "
                           "pip install 'her-cosim[dask]'") from None
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise HerError(
                f"cannot connect to the Dask scheduler at {scheduler!r}: {exc}") from None
        n = len(client.scheduler_info().get("workers", {}))
        return (client.get_executor(pure=False), client,
                f"dask.distributed ({scheduler}, {n} workers)")
    n = workers or os.cpu_count() or 1
    if n < 1:
        raise HerError(f"workers must be >= 1, not {workers}")
    n = max(1, min(n, n_todo))
    # no fork of a process that may hold threads or an FMU
    ctx = multiprocessing.get_context("spawn")
    return cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx), None, f"processes ({n} workers)"


def run_sweep(spec: SweepSpec | str | Path, out: str | Path | None = None,
              workers: int | None = None, scheduler: str | None = None, progress: bool = True,
              fmu: str | Path | None = None,
              on_result: Callable[[dict[str, Any]], None] | None = None,
              report: bool = True) -> SweepResult:
    """Run (or resume) a sweep and write its table and report.

    Parameters
    ----------
    spec : SweepSpec or path
        The spec, or its TOML file.
    out : path, optional
        Output folder (default ``build/sweeps/NAME``).
    workers : int, optional
        Local worker processes (default: the CPU count); ignored with ``scheduler``.
    scheduler : str, optional
        Address of a ``dask.distributed`` scheduler (``tcp://host:8786``); its workers must import
        her_cosim and reach the FMU and ``OUT/terrains`` at the same paths (native controllers:
        also ``build/hil/her-hil`` and ``build/fmu/HERControl.fmu``).
    progress : bool
        Show a tqdm progress bar with ETA on stderr.
    fmu : path, optional
        The FMU (default: :func:`her_cosim.fmu.fmu_path`, built when missing).
    on_result : callable, optional
        Called in this process with each finished row, after it is appended to ``runs.jsonl``.
    report : bool
        Write ``README.md`` and the figures.

    Returns
    -------
    SweepResult

    Raises
    ------
    HerError
        A bad spec, ``workers`` < 1, an unreachable scheduler or an output folder that cannot be
        created.
    """
    from ..fmu import fmu_path

    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec)
    out = Path(out) if out is not None else DEFAULT_OUT / spec.name
    try:
        (out / "terrains").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HerError(
            f"cannot create the output folder {str(out)!r}: {exc.strerror or exc}") from None
    fmu_file = Path(fmu) if fmu else fmu_path()
    hil = control_fmu = None
    if any(c in NATIVE for c in spec.controllers):
        from ..native import control_fmu_path, hil_path

        hil, control_fmu = hil_path(), control_fmu_path()  # built here once, not by each worker
    tasks = plan(spec, terrain_dir=(out / "terrains").resolve(), fmu=fmu_file.resolve(), hil=hil,
                 control_fmu=control_fmu)
    log_path = out / "runs.jsonl"
    done = read_log(log_path)
    # Rewrite the log without a line an interruption may have cut, so that appends start on a fresh
    # line.
    if log_path.exists():
        tmp = log_path.with_name(log_path.name + ".tmp")
        tmp.write_text("".join(json.dumps(r) + "\n" for r in done.values()), encoding="utf-8")
        os.replace(tmp, log_path)
    (out / "spec.toml").write_text(spec.text, encoding="utf-8")
    todo = [t for t in tasks if t.key not in done]
    result = SweepResult(out=out, table=out / "runs.csv", report=out / "README.md",
                         reused=len(tasks) - len(todo))
    wall0 = time.perf_counter()
    if todo:
        executor, client, result.executor = _make_executor(workers, scheduler, len(todo))
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(tasks), initial=result.reused, desc=spec.name, unit="run",
                       mininterval=0.5,
                       file=sys.stderr, dynamic_ncols=True)
        try:
            with log_path.open("a", encoding="utf-8") as log:
                futures = [executor.submit(run_task, t) for t in todo]
                for fut in cf.as_completed(futures):
                    row = fut.result()
                    log.write(json.dumps(row) + "\n")
                    log.flush()
                    done[row["key"]] = row
                    result.ran += 1
                    if bar is not None:
                        bar.update(1)
                    if on_result is not None:
                        on_result(row)
        except BaseException:
            for f in futures if "futures" in locals() else ():
                f.cancel()
            raise
        finally:
            if bar is not None:
                bar.close()
            executor.shutdown(wait=True)
            if client is not None:
                client.close()
    result.wall_s = time.perf_counter() - wall0
    result.rows = []
    for t in tasks:  # the plan's order is the run-id order
        r = dict(done[t.key])
        r["run_id"] = t.run_id  # an extended spec renumbers the runs
        result.rows.append(r)
    write_csv(result.table, result.rows)
    if report:
        write_report(out, result.rows, spec, timing=result)
    return result
