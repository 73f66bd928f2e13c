"""Outcome records of the robustness tests, for ``reports/robustness/README.md``.

Each robustness test calls :func:`record` with a fault class, the number of cases it tried and the
outcome. When ``HER_ROBUSTNESS_LOG`` names a file, one JSON object per line is appended to it;
``tools/robustness_report.py`` runs the tests with it set and turns the lines into the report table.
Without the variable, :func:`record` does nothing.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

__all__ = ["record"]


def record(fault_class: str, cases: int, outcome: str, **extra: int | float | str) -> None:
    """Append ``{"class", "cases", "outcome", ...extra}`` to ``$HER_ROBUSTNESS_LOG`` (if set).

    Parameters
    ----------
    fault_class : str
        What was injected ("FMI call sequences (fuzz)", "malformed TOML", ...).
    cases : int
        How many cases were tried.
    outcome : str
        What happened, in a few words ("fmi2Error with a logged reason", "one stderr line, exit 2").
    """
    path = os.environ.get("HER_ROBUSTNESS_LOG")
    if not path:
        return
    line = json.dumps({"class": fault_class, "cases": int(cases), "outcome": outcome, **extra},
                      sort_keys=True)
    with Path(path).open("a", encoding="utf-8") as fh:
        fh.write(line + "\n")
