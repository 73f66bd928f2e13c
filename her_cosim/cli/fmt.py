"""Numbers in the CLI's one-line summaries: rounded to meaningful digits (``--json`` keeps full
precision)."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["num"]


def num(value: Any, spec: str = ".3f", unit: str = "") -> str:
    """``value`` formatted with ``spec`` and followed by `` unit``; ``none`` for a missing value.

    Parameters
    ----------
    value : float, int or None
        The number (None or nan: the metric is undefined, e.g. a t95 the run never reached).
    spec : str
        A format spec (``.3f``: millisecond / milli-unit resolution, the metrics' tolerance).
    unit : str
        Appended after a space when given.

    Returns
    -------
    str
    """
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "none"
    return format(value, spec) + (f" {unit}" if unit else "")
