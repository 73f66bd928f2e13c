"""A sweep's files: ``runs.csv`` (the table) and ``runs.jsonl`` (finished runs, appended as they
finish)."""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

from .spec import COLUMNS


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "True" if v else "False"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def write_csv(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """Write ``runs.csv`` atomically (a temporary file, then a rename).

    Parameters
    ----------
    path : Path
        The table.
    rows : sequence of dict
        Rows with the :data:`COLUMNS` keys (missing ones are empty cells).
    """
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(COLUMNS)
        for r in rows:
            w.writerow([_cell(r.get(c)) for c in COLUMNS])
    os.replace(tmp, path)


def _parse_cell(v: str) -> Any:
    if v == "":
        return None
    if v in ("True", "False"):
        return v == "True"
    try:
        return int(v)
    except ValueError:
        pass
    try:
        return float(v)
    except ValueError:
        return v


def read_rows(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a ``runs.csv`` table.

    Parameters
    ----------
    path : str or Path
        The table.

    Returns
    -------
    list of dict
        Empty cells as None, True/False as bool, numbers as int/float; run ids and keys as strings.
    """
    with Path(path).open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    out = [{k: _parse_cell(v) for k, v in r.items()} for r in rows]
    for r, raw in zip(out, rows):  # run ids and keys stay strings
        r["run_id"], r["key"] = raw["run_id"], raw["key"]
    return out


def read_log(path: Path) -> dict[str, dict[str, Any]]:
    """Finished runs by key from ``runs.jsonl``; a line cut by an interruption is skipped.

    Parameters
    ----------
    path : Path
        The log (missing: nothing finished).

    Returns
    -------
    dict
        ``key -> row``.
    """
    done: dict[str, dict[str, Any]] = {}
    if not path.exists():
        return done
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict) and isinstance(row.get("key"), str):
            done[row["key"]] = row
    return done
