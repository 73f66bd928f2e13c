"""The paper's claims on today's runs: the verdicts (a physics change that flips a claim fails
here), the quantities against the committed ones, and the physics each verdict rests on."""

from __future__ import annotations

import json
import math

import pytest
from reference_runs import RTOL_ELSEWHERE, exact_platform
from test_claims import EXPECTED, PARAMS, committed, verdicts


def _differences(ref, new, rtol: float, where: str = "") -> list[str]:
    """Paths where two JSON-like trees differ (floats within rtol |ref|)."""
    if isinstance(ref, dict) and isinstance(new, dict):
        if set(ref) != set(new):
            return [f"{where}: keys {sorted(set(ref) ^ set(new))}"]
        return [d for k in ref for d in _differences(ref[k], new[k], rtol, f"{where}/{k}")]
    if isinstance(ref, float) and isinstance(new, float):
        return (
            []
            if abs(new - ref) <= rtol * abs(ref)
            else [f"{where}: reference {ref!r}, now {new!r}"]
        )
    return [] if ref == new else [f"{where}: reference {ref!r}, now {new!r}"]


def test_claim_outcomes_of_todays_runs(paper_quantities_now):
    assert verdicts(paper_quantities_now) == EXPECTED


def test_todays_quantities_equal_the_committed_ones(paper_quantities_now):
    """Bit for bit on x86_64 Linux (JSON keeps repr() of each float), 1e-12 relative elsewhere."""
    rtol = 0.0 if exact_platform() else RTOL_ELSEWHERE
    now = json.loads(json.dumps(paper_quantities_now))
    diffs = _differences(committed(), now, rtol)
    assert not diffs, (
        f"{len(diffs)} quantities changed, first {diffs[0]} (regenerate: make reference)"
    )


def test_outcomes_behind_the_verdicts(paper_quantities_now):
    """The physics the verdicts rest on, asserted directly."""
    R = paper_quantities_now
    g, m = PARAMS["g"], PARAMS["m"]
    # flat: steady climbing power is the weight's slope component times Vd (both controllers)
    for c in ("drtc", "tvc"):
        assert R["flat"][c]["P_ss"] == pytest.approx(m * g * math.sin(math.atan(0.2)), rel=5e-3)
    # sine: DRTC recovers to Vd, TVC ends at rest, holding on the slope with equal forces
    assert R["sine"]["drtc"]["V_end"] == pytest.approx(1.0, abs=0.01)
    tvc = R["sine"]["tvc"]
    assert abs(tvc["V_end"]) < 1e-3 and 3.0 < tvc["t_stall"] < 3.6
    assert tvc["F1_cmd_end"] == tvc["F2_cmd_end"] < 0  # TVC: F1 = F2, braking against the slope
    # steep: nothing flips or loses contact, from rest DRTC stays in the valley (x_max < 0)
    for case in ("steep", "steep_rest"):
        for c in ("drtc", "tvc"):
            assert not R[case][c]["flipped"] and R[case][c]["t_first_contact_loss"] is None, (
                case,
                c,
            )
    assert R["steep_rest"]["drtc"]["x_max"] < 0 < R["steep"]["drtc"]["x_end"]
    # rough: DRTC never exceeds mu or Fsat; TVC stalls on the first bumps
    d, v = R["rough"]["drtc"], R["rough"]["tvc"]
    assert d["ratio_max"] <= PARAMS["mu"] * (1 + 1e-12) and d["F_cmd_max"] <= PARAMS["Fsat1"] * (
        1 + 1e-12
    )
    assert v["t_stall"] is not None and v["x_end"] < 1.0 and d["x_end"] > 3.5
    # rough at 2 m/s: both lose contact, DRTC first, its rear wheel above the ballistic crest speed
    f = R["rough_fast"]
    assert f["drtc"]["t_first_contact_loss"] < f["tvc"]["t_first_contact_loss"]
    assert (
        f["drtc"]["unload_wheel"] == 1 and f["drtc"]["unload_V"] > f["drtc"]["unload_V_ballistic"]
    )
