"""Python laws against C++ laws: the torques and ``case`` on recorded measurements, and closed-loop
metrics.

``her-cosim native-equality`` prints both tables
(markdown) for every built-in scenario:

- on the measurements a Python-controlled run recorded, the Python class and HERControl.fmu (same
  law, same model, both tie-breaks for DRTC) are called with the same inputs at every step: the
  largest relative torque difference, the steps whose ``case`` differs, and the steps where the
  tie-break chose a point of more than the least power (``P_pred > P_min``: a tie within TIE_RTOL
  that the rule resolved);
- the closed loop with the Python class and with the native law: the largest relative difference
  over the ``--json`` metrics (timing excluded), whether the runs ended the same way, and whether
  the native bench loop her-hil recorded the same signals as the Python master.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..master import RunResult
from ..metrics import metrics
from ..scenarios import BUILTIN, Scenario
from ..simulate import make_controller, simulate

__all__ = ["compare_on_records", "compare_closed_loop", "recorded_measurements", "rel_diff",
           "print_tables"]

_TIMING = ("wall_s",)


def rel_diff(a: float, b: float) -> float:
    """Relative difference of two numbers.

    Parameters
    ----------
    a, b : float
        The Python and the native value.

    Returns
    -------
    float
        ``|a - b| / max(|a|, |b|)``; 0 when both are equal (nan == nan included), inf for nan
        against a number.
    """
    if a == b or (math.isnan(a) and math.isnan(b)):
        return 0.0
    if math.isnan(a) or math.isnan(b):
        return math.inf
    return abs(a - b) / max(abs(a), abs(b))


def recorded_measurements(
    res: RunResult, names: Sequence[str]
) -> Iterator[tuple[float, dict[str, float]]]:
    """The measurements of every recorded row that carried a command (the final row is skipped).

    Parameters
    ----------
    res : RunResult
        A recorded run.
    names : sequence of str
        The controller's inputs.

    Yields
    ------
    tuple of (float, dict)
        ``(t, {name: value})``, t in s.
    """
    cols = [res[n] for n in names]
    has_cmd = np.isfinite(res["T1"])
    for k in np.nonzero(has_cmd)[0]:
        yield float(res["time"][k]), {n: float(c[k]) for n, c in zip(names, cols)}


def compare_on_records(
    res: RunResult, scenario: Scenario, law: str, control: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """Call the Python ``law`` and its native twin on every measurement recorded in ``res``.

    Parameters
    ----------
    res : RunResult
        A recorded run (its inputs at every step are replayed).
    scenario : Scenario
        The run's scenario (Vd, controller model).
    law : {"drtc", "tvc"}
        The law.
    control : mapping, optional
        Controller options (``tie_break``, model fields); default the scenario's.

    Returns
    -------
    dict
        ``steps``, ``max_rel_T`` (largest relative difference of T1 or T2), ``case_mismatch`` (steps
        whose ``case`` differs; DRTC only), ``tie_steps`` (steps where P_pred > P_min in the Python
        law), ``ties_differ`` (tie steps whose torques differ at all).
    """
    control = dict(scenario.control if control is None else control)
    py = make_controller(law, scenario.Vd, control)
    native = make_controller(f"{law}-native", scenario.Vd, control)
    try:
        steps = mismatch = ties = ties_differ = 0
        worst = 0.0
        for t, meas in recorded_measurements(res, py.inputs):
            a, b = py(t, meas), native(t, meas)
            d = max(rel_diff(a.T1, b.T1), rel_diff(a.T2, b.T2))
            worst = max(worst, d)
            steps += 1
            if "case" in a.diag:
                if rel_diff(a.diag["case"], b.diag["case"]) != 0.0:
                    mismatch += 1
                if a.diag["P_pred"] > a.diag["P_min"]:
                    ties += 1
                    ties_differ += d > 0.0
        return {
            "steps": steps,
            "max_rel_T": worst,
            "case_mismatch": mismatch,
            "tie_steps": ties,
            "ties_differ": ties_differ,
        }
    finally:
        native.close()


def compare_closed_loop(scenario: Scenario, law: str) -> dict[str, Any]:
    """The closed loop with the Python ``law`` and with ``<law>-native``: metrics side by side.

    Parameters
    ----------
    scenario : Scenario
        The run.
    law : {"drtc", "tvc"}
        The law.

    Returns
    -------
    dict
        ``python`` and ``native`` (the metrics), ``max_rel_metric`` (over the numeric metrics but
        timing), ``worst_metric`` (its name), ``same_end`` (end_reason and steps equal),
        ``python_result`` (the run).
    """
    res_py = simulate(scenario, law)
    res_nat = simulate(scenario, f"{law}-native")
    m_py, m_nat = metrics(res_py, scenario.Vd), metrics(res_nat, scenario.Vd)
    worst, worst_name = 0.0, ""
    for k, v in m_py.items():
        if k in _TIMING or isinstance(v, (str, bool)) or v is None:
            if k not in _TIMING and v != m_nat[k]:
                worst, worst_name = math.inf, k
            continue
        w = m_nat[k]
        d = math.inf if w is None else rel_diff(float(v), float(w))
        if d > worst:
            worst, worst_name = d, k
    same_data = _same_data(res_py, res_nat)
    return {
        "python": m_py,
        "native": m_nat,
        "max_rel_metric": worst,
        "worst_metric": worst_name,
        "same_end": m_py["end_reason"] == m_nat["end_reason"] and m_py["steps"] == m_nat["steps"],
        "bit_identical": same_data,
        "python_result": res_py,
    }


def _same_data(a: RunResult, b: RunResult) -> bool:
    return a.names == b.names and bool(
        np.array_equal(a.data.view(np.float64), b.data.view(np.float64), equal_nan=True)
    )


def print_tables(names: Sequence[str] = ()) -> int:
    """Print the equality tables (``her-cosim native-equality``).

    Parameters
    ----------
    names : sequence of str
        Built-in scenario ids (default: every built-in scenario).

    Returns
    -------
    int
        0.

    Raises
    ------
    ScenarioError
        An unknown scenario id.
    """
    names = list(names) or list(BUILTIN)
    unknown = [n for n in names if n not in BUILTIN]
    if unknown:
        raise ScenarioError(f"unknown scenario(s) {', '.join(unknown)}: use {', '.join(BUILTIN)}")
    print("On recorded measurements (the Python-controlled run's inputs at every step):\n")
    print(
        "| scenario | law | tie_break | steps | max rel. diff T1/T2 | case mismatches | tie-break "
        "steps "
        "(P_pred > P_min) | ties resolved differently |"
    )
    print("|---|---|---|---|---|---|---|---|")
    loops = []
    for name in names:
        s = BUILTIN[name]
        for law in ("drtc", "tvc"):
            loop = compare_closed_loop(s, law)
            loops.append((name, law, loop))
            variants = ("utilisation", "paper") if law == "drtc" else ("-",)
            for tb in variants:
                control = dict(s.control)
                if law == "drtc":
                    control["tie_break"] = tb
                r = compare_on_records(loop["python_result"], s, law, control)
                case = r["case_mismatch"] if law == "drtc" else "-"
                ties = r["tie_steps"] if law == "drtc" else "-"
                differ = r["ties_differ"] if law == "drtc" else "-"
                print(
                    f"| {name} | {law} | {tb} | {r['steps']} | {r['max_rel_T']:.3g} | {case} | "
                    f"{ties} | {differ} |"
                )
    print(
        "\nClosed loop, Python class against the native law (`her-cosim run S --controller L` and "
        "`L-native`):\n"
    )
    print(
        "| scenario | law | end (python / native) | steps | max rel. diff of the metrics | "
        "recorded signals "
        "bit-identical | her-hil (`her-cosim hil`): signals bit-identical to the Python master |"
    )
    print("|---|---|---|---|---|---|---|")
    from .hil import run_hil

    for name, law, loop in loops:
        ends = f"{loop['python']['end_reason']} / {loop['native']['end_reason']}"
        hil = run_hil(BUILTIN[name], f"{law}-native").result
        print(
            f"| {name} | {law} | {ends} | {loop['python']['steps']} | "
            f"{loop['max_rel_metric']:.3g} | "
            f"{'yes' if loop['bit_identical'] else 'no'} | "
            f"{'yes' if _same_data(loop['python_result'], hil) else 'no'} |"
        )
    return 0
