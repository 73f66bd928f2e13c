"""``--set NAME=VALUE`` overrides: parsing one item (no heavy imports; the CLI checks them while
parsing, :func:`her_cosim.simulate.apply_sets` applies them)."""

from __future__ import annotations

import math
from typing import Any

from .errors import ScenarioError

__all__ = ["SCENARIO_FIELDS", "parse_set"]

#: Scenario fields that ``--set NAME=VALUE`` changes (besides ``plant.NAME`` and ``control.NAME``).
SCENARIO_FIELDS = ("x0", "Vd", "t_end", "h", "controller")


def parse_set(item: str, error: type[Exception] = ScenarioError) -> tuple[str, Any]:
    """Parse one ``NAME=VALUE`` override.

    Parameters
    ----------
    item : str
        ``NAME=VALUE``.
    error : exception class
        What to raise (default :class:`ScenarioError`; the CLI's argparse types pass
        ``ArgumentTypeError``).

    Returns
    -------
    name : str
        The name.
    value : bool, int, float or str
        The value, converted when it reads as a bool or a finite number.

    Raises
    ------
    error
        No ``=``, an empty name, or a non-finite number.
    """
    name, sep, text = item.partition("=")
    name = name.strip()
    if not sep or not name:
        raise error(f"--set expects NAME=VALUE, got {item!r}")
    text = text.strip()
    low = text.lower()
    if low in ("true", "false"):
        return name, low == "true"
    for conv in (int, float):
        try:
            value = conv(text)
        except ValueError:
            continue
        if isinstance(value, float) and not math.isfinite(value):
            raise error(f"--set {name}: value must be finite, got {text!r}")
        return name, value
    return name, text
