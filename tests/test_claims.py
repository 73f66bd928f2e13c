"""The claims table evaluated from the committed quantities, and each check's thresholds (no FMU).

``tests/reference/paper_quantities.json`` and ``paper_claims.json`` are made by ``make reference``
from the same runs as ``her-cosim report``; ``test_claims_runs.py`` checks today's runs against them.
"""

from __future__ import annotations

import copy
import json
import math

import pytest
from reference_runs import CLAIM_ROWS, QUANTITIES

from her_cosim import claims as C
from her_cosim.report import plant_params

#: What our reconstruction reproduces of the paper (MODEL.md, "What the paper reports"). A change of a
#: verdict is a change of the project's findings: it must be made here, on purpose.
EXPECTED = {
    "flat-speed": "reproduced",
    "flat-power": "reproduced",
    "flat-tvc-ratio": "partly",  # 0.602 with lever h, 0.748 with h + r; the paper's 0.64 lies between
    "flat-drtc-ratio": "reproduced",
    "flat-normal": "reproduced",
    "sine-speed": "reproduced",
    "sine-recover": "reproduced",
    "sine-drtc-power": "not",  # our sine is steeper where DRTC climbs at speed: 1404 W
    "sine-tvc-power": "not",  # TVC stalls at 3.3 s before the steep climbs
    "sine-tvc-ratio": "partly",
    "sine-normal": "not",
    "steep-quasi-static": "not",  # 38.7 deg < the 44.0 deg tip-over angle
    "steep-tvc-flip": "not",  # mu = 0.5 cannot lift the front (needs mu > 0.97 even with lever h + r)
    "steep-drtc": "partly",  # only with the run-up
    "rough-drtc-speed": "reproduced",
    "rough-tvc-speed": "reproduced",
    "rough-power": "not",  # TVC stalls and spends almost nothing
    "rough-ratio": "partly",
    "rough-fsat": "reproduced",
    "rough-motor-off": "reproduced",
    "rough-n2min": "reproduced",
    "rough-fast-contact": "partly",  # DRTC's rear wheel goes ballistic over a crest too
}
PARAMS = plant_params()


def committed() -> dict:
    return json.loads(QUANTITIES.read_text(encoding="utf-8"))


def verdicts(R) -> dict[str, str]:
    return {r.id: r.verdict for r in C.evaluate(R, PARAMS)}


# ---- the claims table from the committed quantities (no FMU) --------------------------------------------


def test_committed_quantities_give_the_committed_table():
    rows = [r.as_dict() for r in C.evaluate(committed(), PARAMS)]
    assert rows == json.loads(CLAIM_ROWS.read_text(encoding="utf-8"))
    assert {r["id"]: r["verdict"] for r in rows} == EXPECTED
    assert [c.id for c in C.CLAIMS] == list(EXPECTED)
