"""Committed reference results (``tests/reference/``), like Reference-FMUs' BouncingBall_out.csv.

Each case is a short built-in scenario run, recorded every ``output_every`` steps: flat DRTC and TVC
(the start on the 0.2 slope: DRTC's least-power split, TVC's front wheel slipping) and rough DRTC
(contact and suspension on the seed-6 terrain). ``test_reference.py`` compares today's run with the
CSV: bit for bit on x86_64 Linux (the platform and the Release compiler flags they were made with),
to 1e-12 relative elsewhere. ``paper_quantities.json`` holds the paper report's metrics and claims
quantities of every case and ``paper_claims.json`` the claims table evaluated from them; the claims
tests evaluate the quantities without running anything.

Regenerate after an intended change of results (then review the diff)::

    make reference          # or: .venv/bin/python tests/reference_runs.py --out tests/reference
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from her_cosim.master import RunResult
from her_cosim.scenarios import BUILTIN
from her_cosim.simulate import simulate

__all__ = [
    "CASES",
    "REFERENCE_DIR",
    "QUANTITIES",
    "CLAIM_ROWS",
    "BRANCH_ROWS",
    "RefCase",
    "run_case",
    "paper_quantities",
    "first_difference",
    "exact_platform",
]

#: Where the committed CSVs live.
REFERENCE_DIR = Path(__file__).resolve().parent / "reference"
#: The paper report's quantities per case and controller (metrics + claims quantities, no wall
#: times).
QUANTITIES = REFERENCE_DIR / "paper_quantities.json"
#: The claims table evaluated from them (id, ours, verdict, reason ... per claim).
CLAIM_ROWS = REFERENCE_DIR / "paper_claims.json"
#: Each claim check on perturbed quantities (test_claims.BRANCHES): ours, verdict, reason per label.
BRANCH_ROWS = REFERENCE_DIR / "claim_branches.json"
#: Relative tolerance off the reference platform (libm and compilers may round differently there).
RTOL_ELSEWHERE = 1e-12


@dataclass(frozen=True)
class RefCase:
    """One reference run: built-in scenario, controller, short ``t_end`` (s), recording interval."""

    scenario: str
    controller: str
    t_end: float
    output_every: int

    @property
    def name(self) -> str:
        return f"{self.scenario}_{self.controller}"

    @property
    def path(self) -> Path:
        return REFERENCE_DIR / f"{self.name}_out.csv"


CASES = (
    RefCase(
        "flat", "drtc", 2.0, 10
    ),  # 201 rows: the speed transient (t95 = 1.22 s) and steady climb
    RefCase("flat", "tvc", 2.0, 10),  # 201 rows: TVC's front wheel slips while it accelerates
    RefCase("rough", "drtc", 4.0, 20),  # 201 rows: 2 m of rough terrain, suspension and contact
)


def run_case(case: RefCase, fmu: Path | None = None) -> RunResult:
    """Today's run of ``case`` (the FMU at ``fmu``, default :func:`her_cosim.fmu.fmu_path`)."""
    sc = BUILTIN[case.scenario].with_overrides(t_end=case.t_end)
    return simulate(sc, case.controller, output_every=case.output_every, fmu=fmu)


def paper_quantities(fmu: Path | None = None) -> dict[str, dict[str, dict]]:
    """``{case: {controller: quantities}}`` of the paper report's cases, run without figures."""
    from her_cosim.report import paper_cases
    from her_cosim.report import run_case as report_case

    out = {}
    for c in paper_cases():
        c = dataclasses.replace(c, figures=False, series=False)
        out[c.key] = report_case(c, REFERENCE_DIR, fmu).quantities
    return out


def exact_platform() -> bool:
    """True where the references were made (x86_64 Linux): there results must match bit for bit."""
    return sys.platform.startswith("linux") and platform.machine() == "x86_64"


def first_difference(ref: RunResult, new: RunResult, rtol: float = 0.0) -> str | None:
    """The first row (in time) and signal where ``new`` differs from ``ref``, as a sentence.

    None if none. Values agree when both are NaN, or when ``|new - ref| <= rtol |ref|``
    (``rtol = 0``: bit for bit).
    """
    gone = [n for n in ref.names if n not in new.names]
    if gone:
        return f"signals differ: missing {gone}"
    # New outputs may add columns (the extended plant's, docs/model.md); the reference's keep their
    # values.
    if [n for n in new.names if n in ref.names] != list(ref.names):
        return "signal order differs"
    if len(ref.data) != len(new.data):
        return f"{len(new.data)} rows, the reference has {len(ref.data)}"
    if new.names != ref.names:
        new = RunResult(new.data[list(ref.names)], new.end_reason)
    for k, (a_row, b_row) in enumerate(zip(ref.data.tolist(), new.data.tolist())):
        for name, a, b in zip(ref.names, a_row, b_row):
            if np.isnan(a) and np.isnan(b):
                continue
            if not abs(b - a) <= rtol * abs(a):
                rel = abs(b - a) / abs(a) if a else float("inf")
                return (
                    f"row {k} (t = {a_row[0]!r} s), signal {name!r}: reference {a!r}, now {b!r} "
                    f"(relative difference {rel:.3g})"
                )
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description="Write the reference results tests/reference/*_out.csv."
    )
    ap.add_argument(
        "--out", type=Path, default=REFERENCE_DIR, help="output folder (default tests/reference)"
    )
    args = ap.parse_args(argv)
    if not exact_platform():
        print(
            "warning: references are made on x86_64 Linux; this is " + platform.machine(),
            file=sys.stderr,
        )
    args.out.mkdir(parents=True, exist_ok=True)
    for case in CASES:
        res = run_case(case)
        path = res.to_csv(args.out / case.path.name)
        print(f"wrote {path} ({len(res.data)} rows, {len(res.names)} signals, {res.end_reason})")
    from her_cosim.claims import evaluate
    from her_cosim.report import plant_params

    quantities = paper_quantities()
    rows = [r.as_dict() for r in evaluate(quantities, plant_params())]
    from test_claims import branch_rows

    q = args.out / QUANTITIES.name
    q.write_text(json.dumps(quantities, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
    for path, obj in (
        (q, quantities),
        (args.out / CLAIM_ROWS.name, rows),
        (args.out / BRANCH_ROWS.name, branch_rows()),
    ):
        path.write_text(json.dumps(obj, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())


#: The extended plant's outputs (docs/model.md), recorded after the pinned and reference runs were
#: made.
EXTENDED_OUTPUTS = frozenset(
    [f"wheel{i}.{n}" for i in (1, 2) for n in ("omega", "slip_ratio", "v_slip", "T", "P_mech")]
    + [f"motor{i}.{n}" for i in (1, 2) for n in ("i", "V", "P_el", "P_joule")]
    + ["power_shaft", "power_el", "power_joule"]
    + [f"energy_{n}" for n in ("shaft", "el", "joule", "friction", "gear", "spin", "magnetic")]
)


def paper_data(res: RunResult) -> np.ndarray:
    """``res.data`` without :data:`EXTENDED_OUTPUTS`, packed: the bytes a run had before them."""
    from numpy.lib import recfunctions

    keep = [n for n in res.names if n not in EXTENDED_OUTPUTS]
    return recfunctions.repack_fields(res.data[keep])
