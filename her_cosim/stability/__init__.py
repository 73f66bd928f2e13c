"""Stability and gain analysis of the sampled speed loops (TVC, DRTC) with python-control.

The plant is the FMU's own linearization (:mod:`her_cosim.linearize`); each controller is linearized
numerically by calling its code at the operating point. :mod:`.loops` builds one sampled loop and
its margins, :mod:`.analysis` runs a scenario's analysis (:func:`analyze`), :mod:`.report` writes
the tables, figures and ``index.html``. The public names of all three are importable from here.
"""

from __future__ import annotations

from .analysis import Analysis, KpLimit, PointModel, analyze, kp_limit, operating_points
from .loops import (
    DEFAULT_H,
    ControllerGains,
    Margins,
    SampledLoop,
    StabilityError,
    controller_gains,
    loop_margins,
    max_stable_kp,
    sampled_loop,
)
from .report import (
    figures,
    kp_rows,
    limit_rows,
    summary_rows,
    summary_text,
    write_report,
)

__all__ = ["ControllerGains", "SampledLoop", "Margins", "controller_gains", "sampled_loop",
           "loop_margins", "max_stable_kp", "kp_limit", "KpLimit", "PointModel", "Analysis",
           "operating_points", "analyze", "analyse", "write_report", "summary_text", "summary_rows",
           "kp_rows", "limit_rows", "figures", "DEFAULT_H", "StabilityError"]

#: The British spelling of :func:`analyze`, kept for existing callers.
analyse = analyze
