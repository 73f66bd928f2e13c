"""Parameter sweeps and Monte Carlo studies: many co-simulation runs on a ``concurrent.futures``
executor.

The spec format is in ``docs/sweeps.md``. :mod:`.spec` parses a spec, :mod:`.plan` turns it into
runs and runs one, :mod:`.storage` keeps the table and the log, :mod:`.run` drives a sweep and
:mod:`.report` writes its report; their public names are importable from here.
"""

from __future__ import annotations

from .plan import (
           REACH_FRACTION,
           STALL_FRACTION,
           RunTask,
           ideal_distance,
           plan,
           run_task,
)
from .report import write_report, write_studies_report
from .run import SweepResult, run_sweep
from .spec import AXES, COLUMNS, DEFAULT_OUT, MAX_RUNS, SweepSpec, load_spec, on_native
from .storage import read_rows

__all__ = ["AXES", "SweepSpec", "RunTask", "SweepResult", "load_spec", "plan", "run_task",
           "run_sweep", "on_native", "read_rows", "write_report", "write_studies_report", "COLUMNS",
           "ideal_distance", "DEFAULT_OUT", "MAX_RUNS", "REACH_FRACTION", "STALL_FRACTION"]
