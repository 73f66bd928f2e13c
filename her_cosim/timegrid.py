"""The master's time grid: how many steps of h make t_end (no heavy imports: the CLI checks it
while parsing)."""

from __future__ import annotations

from .errors import HerError

__all__ = ["check_steps"]


def check_steps(t_end: float, h: float) -> int:
    """Master steps of a run: ``t_end / h``, which must be a whole number >= 1.

    Parameters
    ----------
    t_end : float
        Stop time (s), > 0.
    h : float
        Master step (s), > 0.

    Returns
    -------
    int
        The number of steps.

    Raises
    ------
    HerError
        ``h`` does not divide ``t_end`` (within 1e-9 relative) or is longer than ``t_end``: the run
        would stop at another time than asked (refused, not rounded: a silently moved stop time
        changes every end-of-run metric).
    """
    n = round(t_end / h)
    if n < 1 or abs(n * h - t_end) > 1e-9 * t_end:
        near = max(n, 1)
        raise HerError(f"h = {h!r} s does not divide t_end = {t_end!r} s into whole steps "
                       f"(t_end / h = {t_end / h:.6g}); use h = t_end / n, e.g. {t_end / near:.6g}")
    return int(n)
