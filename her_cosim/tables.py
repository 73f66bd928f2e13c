"""Markdown and HTML tables and the number formats of the generated reports.

One helper for :mod:`her_cosim.report`, :mod:`her_cosim.stability` and :mod:`her_cosim.sweep`:
cells are strings by the time they reach a table.
"""

from __future__ import annotations

import html
import math
import re
from collections.abc import Iterable, Sequence
from typing import Any

__all__ = ["md_table", "html_table", "fmt_sig", "fmt_metric"]

_NUMERIC = re.compile(r"[-+]?[0-9.]+(e[-+]?[0-9]+)?%?")


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def md_table(head: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    """A Markdown (GitHub) table.

    Parameters
    ----------
    head : sequence of str
        Column titles.
    rows : iterable of sequences of str
        The cells, one sequence per row; ``|`` and newlines in a cell are escaped.

    Returns
    -------
    str
        The table's lines joined by newlines, without a trailing newline.
    """
    lines = ["| " + " | ".join(map(_md_cell, head)) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(_md_cell(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def html_table(head: Sequence[str], rows: Iterable[Sequence[str]],
               classes: Iterable[str | None] | None = None) -> str:
    """An HTML ``<table>``; numeric cells get ``class="num"`` (right-aligned by the report's CSS).

    Parameters
    ----------
    head : sequence of str
        Column titles.
    rows : iterable of sequences of str
        The cells, one sequence per row (escaped here).
    classes : iterable of str or None, optional
        One CSS class per row (or None), set on the row's next-to-last cell instead of ``num``
        (the claims table's verdict).

    Returns
    -------
    str
        The table, one ``<tr>`` per line.
    """
    out = ["<table>", "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>"]
    cls_rows = list(classes) if classes is not None else None
    for i, r in enumerate(rows):
        cells = []
        for j, v in enumerate(r):
            cls = cls_rows[i] if cls_rows and j == len(r) - 2 and cls_rows[i] else None
            num = bool(_NUMERIC.fullmatch(v))
            attr = f' class="{cls}"' if cls else (' class="num"' if num else "")
            cells.append(f"<td{attr}>{html.escape(v)}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def fmt_sig(v: Any, digits: int = 3, unit: str = "", missing: str = "-",
            show_inf: bool = False) -> str:
    """A number to ``digits`` significant digits (``format(v, ".3g")``) with a unit suffix.

    Parameters
    ----------
    v : float, int, str or None
        The value; anything but a float is shown with ``str``.
    digits : int
        Significant digits of a float.
    unit : str
        Appended to the number (``" ms"``, ``"°"``).
    missing : str
        Shown for None, NaN and (unless ``show_inf``) an infinite value.
    show_inf : bool
        Show an infinite value as ``inf`` (a gain margin with no phase crossover).

    Returns
    -------
    str
        The cell text.
    """
    if v is None:
        return missing
    if isinstance(v, float) and not math.isfinite(v):
        return "inf" if show_inf and math.isinf(v) else missing
    if isinstance(v, float):
        return f"{v:.{digits}g}{unit}"
    return f"{v}{unit}"


def fmt_metric(v: Any, percent: bool = False) -> str:
    """A run metric for the paper report: three decimals, none from 100 up, 2 significant below
    0.01.

    Parameters
    ----------
    v : float, int, bool, str or None
        The value.
    percent : bool
        A fraction shown as a percentage with one decimal.

    Returns
    -------
    str
        ``—`` for None, ``yes``/``no`` for a bool, strings and ints as they are.
    """
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, str):
        return v
    if isinstance(v, int):
        return str(v)
    if percent:
        return f"{v:.1%}"
    if abs(v) >= 100:
        return f"{v:.0f}"
    return f"{v:.3f}" if abs(v) >= 0.01 or v == 0 else f"{v:.2e}"
