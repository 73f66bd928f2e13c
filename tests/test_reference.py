"""Today's runs against the committed reference results (tests/reference/*_out.csv, made by
``make reference``): bit for bit on x86_64 Linux, 1e-12 relative elsewhere. A change of results must
show up here and be reviewed as a change of the CSVs."""

from __future__ import annotations

import numpy as np
import pytest
from reference_runs import CASES, RTOL_ELSEWHERE, exact_platform, first_difference, run_case

from her_cosim.master import RunResult

RTOL = 0.0 if exact_platform() else RTOL_ELSEWHERE


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_run_matches_committed_reference(her_fmu, case):
    ref = RunResult.from_csv(case.path)
    new = run_case(case, fmu=her_fmu)
    assert new.end_reason == "t_end"
    # The CSV holds repr() of each double, so the reference reads back exactly.
    diff = first_difference(ref, new, RTOL)
    assert diff is None, f"{case.path.name}: {diff} (regenerate with `make reference` if intended)"


def test_first_difference_names_the_row_and_signal(tmp_path):
    case = CASES[0]
    ref = RunResult.from_csv(case.path)
    assert first_difference(ref, ref) is None
    data = ref.data.copy()
    data["wheel2.N"][37] = np.nextafter(data["wheel2.N"][37], np.inf)  # one ulp
    data["V_L"][120] += 1.0
    msg = first_difference(ref, RunResult(data, ""))
    assert msg is not None and msg.startswith("row 37 (t = 0.37") and "'wheel2.N'" in msg
    assert first_difference(ref, RunResult(data, ""), rtol=1e-12).startswith("row 120 ")
    assert "rows" in first_difference(ref, RunResult(data[:-1], ""))
