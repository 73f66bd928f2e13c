"""The claims table evaluated from the committed quantities, and each check's thresholds (no FMU).

``tests/reference/paper_quantities.json`` and ``paper_claims.json`` are made by ``make reference``
from the same runs as ``her-cosim report``; ``test_claims_runs.py`` checks today's runs against
them.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from her_cosim import claims as C
from her_cosim.report import plant_params

from reference_runs import BRANCH_ROWS, CLAIM_ROWS, QUANTITIES

#: What our reconstruction reproduces of the paper (MODEL.md, "What the paper reports"). A change of
#: a
#: verdict is a change of the project's findings: it must be made here, on purpose.
EXPECTED = {
    "flat-speed": "reproduced",
    "flat-power": "reproduced",
    # 0.602 with lever h, 0.748 with h + r: the paper's 0.64 lies between
    "flat-tvc-ratio": "partly",
    "flat-drtc-ratio": "reproduced",
    "flat-normal": "reproduced",
    "sine-speed": "reproduced",
    "sine-recover": "reproduced",
    "sine-drtc-power": "not",  # our sine is steeper where DRTC climbs at speed: 1404 W
    "sine-tvc-power": "not",  # TVC stalls at 3.3 s before the steep climbs
    "sine-tvc-ratio": "partly",
    "sine-normal": "not",
    "steep-quasi-static": "not",  # 38.7 deg < the 44.0 deg tip-over angle
    # mu = 0.5 cannot lift the front (needs mu > 0.97 even with lever h + r)
    "steep-tvc-flip": "not",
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


# ---- the claims table from the committed quantities (no FMU) -------------------------------------


def test_committed_quantities_give_the_committed_table():
    rows = [r.as_dict() for r in C.evaluate(committed(), PARAMS)]
    assert rows == json.loads(CLAIM_ROWS.read_text(encoding="utf-8"))
    assert {r["id"]: r["verdict"] for r in rows} == EXPECTED
    assert [c.id for c in C.CLAIMS] == list(EXPECTED)


# ---- each check's branches and thresholds --------------------------------------------------------

#: (label, claim id, {(case, controller, key): value}, parameter changes, expected verdict). Values
#: sit on
#: a check's threshold where it can be hit exactly (t99 = 2.5 s, ratio = mu (1 + 1e-6), ...); a
#: tuple
#: value copies another quantity (an exact tie).
BRANCHES = [
    (
        "flat-speed at 2.5 s",
        "flat-speed",
        {("flat", "drtc", "t99"): 2.5, ("flat", "tvc", "t99"): 2.5},
        {},
        "reproduced",
    ),
    ("flat-speed one late", "flat-speed", {("flat", "drtc", "t99"): 2.5000001}, {}, "partly"),
    (
        "flat-speed none",
        "flat-speed",
        {("flat", "drtc", "t99"): None, ("flat", "tvc", "t99"): None},
        {},
        "not",
    ),
    (
        "flat-power both high",
        "flat-power",
        {("flat", "drtc", "P_ss"): 240.0, ("flat", "tvc", "P_ss"): 240.0},
        {},
        "partly",
    ),
    (
        "flat-power apart",
        "flat-power",
        {("flat", "drtc", "P_ss"): 231.0, ("flat", "tvc", "P_ss"): 260.0},
        {},
        "partly",
    ),
    (
        "flat-power far",
        "flat-power",
        {("flat", "drtc", "P_ss"): 150.0, ("flat", "tvc", "P_ss"): 300.0},
        {},
        "not",
    ),
    (
        "flat-tvc-ratio paper",
        "flat-tvc-ratio",
        {("flat", "tvc", "ratio2_max_1s"): 0.625},
        {},
        "reproduced",
    ),
    (
        "flat-tvc-ratio low",
        "flat-tvc-ratio",
        {("flat", "tvc", "ratio2_max_1s"): 0.655},
        {},
        "reproduced",
    ),
    (
        "flat-tvc-ratio both above",
        "flat-tvc-ratio",
        {("flat", "tvc", "ratio2_max_1s"): 0.7},
        {},
        "partly",
    ),
    (
        "flat-tvc-ratio below mu",
        "flat-tvc-ratio",
        {("flat", "tvc", "ratio2_max_1s"): 0.5},
        {},
        "not",
    ),
    (
        "flat-drtc-ratio on the bound",
        "flat-drtc-ratio",
        {("flat", "drtc", "ratio_max"): 0.5 * (1 + 1e-6)},
        {},
        "reproduced",
    ),
    (
        "flat-drtc-ratio above",
        "flat-drtc-ratio",
        {("flat", "drtc", "ratio_max"): 0.5000006},
        {},
        "not",
    ),
    ("flat-normal apart", "flat-normal", {("flat", "tvc", "N1_ss"): 700.0}, {}, "partly"),
    ("flat-normal order", "flat-normal", {("flat", "tvc", "N2_ss"): 646.0}, {}, "not"),
    (
        "flat-normal equal",
        "flat-normal",
        {("flat", "drtc", "N2_ss"): ("flat", "drtc", "N1_ss")},
        {},
        "not",
    ),
    (
        "sine-speed at 2.5 s",
        "sine-speed",
        {("sine", "drtc", "t95"): 2.5, ("sine", "tvc", "t95"): 2.5},
        {},
        "reproduced",
    ),
    ("sine-speed one", "sine-speed", {("sine", "drtc", "t95"): None}, {}, "partly"),
    (
        "sine-speed none",
        "sine-speed",
        {("sine", "drtc", "t95"): 3.0, ("sine", "tvc", "t95"): None},
        {},
        "not",
    ),
    (
        "sine-recover edges",
        "sine-recover",
        {
            ("sine", "drtc", "V_end"): 1.04,
            ("sine", "tvc", "V_end"): 0.4999,
            ("sine", "tvc", "t_stall"): None,
        },
        {},
        "reproduced",
    ),
    ("sine-recover tvc too", "sine-recover", {("sine", "tvc", "V_end"): 0.5}, {}, "partly"),
    ("sine-recover drtc not", "sine-recover", {("sine", "drtc", "V_end"): 0.9}, {}, "partly"),
    (
        "sine-recover neither",
        "sine-recover",
        {("sine", "drtc", "V_end"): 0.9, ("sine", "tvc", "V_end"): 1.0},
        {},
        "not",
    ),
    (
        "sine-drtc-power below",
        "sine-drtc-power",
        {("sine", "drtc", "P_peak"): 999.9},
        {},
        "reproduced",
    ),
    (
        "sine-drtc-power at 1000 W",
        "sine-drtc-power",
        {("sine", "drtc", "P_peak"): 1000.0},
        {},
        "not",
    ),
    (
        "sine-tvc-power near",
        "sine-tvc-power",
        {("sine", "tvc", "P_peak"): 2750.0},
        {},
        "reproduced",
    ),
    (
        "sine-tvc-power low edge",
        "sine-tvc-power",
        {("sine", "tvc", "P_peak"): 1650.0},
        {},
        "reproduced",
    ),
    (
        "sine-tvc-power above drtc",
        "sine-tvc-power",
        {("sine", "tvc", "P_peak"): 1500.0},
        {},
        "partly",
    ),
    ("sine-tvc-power no stall", "sine-tvc-power", {("sine", "tvc", "t_stall"): None}, {}, "not"),
    (
        "sine-tvc-power equal",
        "sine-tvc-power",
        {("sine", "tvc", "P_peak"): ("sine", "drtc", "P_peak")},
        {},
        "not",
    ),
    (
        "sine-tvc-ratio mostly",
        "sine-tvc-ratio",
        {("sine", "tvc", "frac_ratio_above_mu"): 0.5000001},
        {},
        "reproduced",
    ),
    (
        "sine-tvc-ratio half",
        "sine-tvc-ratio",
        {("sine", "tvc", "frac_ratio_above_mu"): 0.5, ("sine", "tvc", "t_stall"): None},
        {},
        "partly",
    ),
    (
        "sine-tvc-ratio never",
        "sine-tvc-ratio",
        {("sine", "tvc", "frac_ratio_above_mu"): 0.0},
        {},
        "not",
    ),
    (
        "sine-normal higher",
        "sine-normal",
        {("sine", "drtc", "N1_min"): 400.0, ("sine", "drtc", "N2_min"): 340.0},
        {},
        "reproduced",
    ),
    (
        "sine-normal equal",
        "sine-normal",
        {
            ("sine", "drtc", "N1_min"): 339.0,
            ("sine", "drtc", "N2_min"): 400.0,
            ("sine", "tvc", "N1_min"): 339.0,
            ("sine", "tvc", "t_stall"): None,
        },
        {},
        "not",
    ),
    ("steep-quasi-static tips", "steep-quasi-static", {}, {"L1": 0.5}, "reproduced"),
    ("steep-quasi-static just short", "steep-quasi-static", {}, {"L1": 0.59}, "not"),
    (
        "steep-tvc-flip flips",
        "steep-tvc-flip",
        {("steep", "tvc", "flipped"): True, ("steep", "tvc", "t_first_contact_loss"): 1.3},
        {},
        "reproduced",
    ),
    (
        "steep-tvc-flip loses only",
        "steep-tvc-flip",
        {("steep", "tvc", "t_first_contact_loss"): 1.3},
        {},
        "partly",
    ),
    (
        "steep-tvc-flip flips only",
        "steep-tvc-flip",
        {("steep", "tvc", "flipped"): True},
        {},
        "partly",
    ),
    (
        "steep-tvc-flip strong robot",
        "steep-tvc-flip",
        {},
        {"mu": 1.2, "Fsat1": 400.0, "Fsat2": 400.0, "L1": 0.5},
        "not",
    ),
    # mu exactly at L / (h + r) and 2 Fsat exactly m g sin(theta_max): neither part of the argument
    # holds
    (
        "steep-tvc-flip on the limits",
        "steep-tvc-flip",
        {},
        {
            "mu": 0.7 / (0.425 + 0.3),
            "Fsat1": 120.0 * 9.8 * math.sin(math.atan(2.0 * 0.4)) / 2,
            "Fsat2": 120.0 * 9.8 * math.sin(math.atan(2.0 * 0.4)) / 2,
        },
        "not",
    ),
    ("steep-drtc both", "steep-drtc", {("steep_rest", "drtc", "x_max"): 0.5}, {}, "reproduced"),
    ("steep-drtc rest at 0", "steep-drtc", {("steep_rest", "drtc", "x_max"): 0.0}, {}, "partly"),
    (
        "steep-drtc rest loses",
        "steep-drtc",
        {("steep_rest", "drtc", "x_max"): 0.5, ("steep_rest", "drtc", "t_first_contact_loss"): 2.0},
        {},
        "partly",
    ),
    (
        "steep-drtc end of terrain",
        "steep-drtc",
        {("steep", "drtc", "end_reason"): "end_of_terrain"},
        {},
        "partly",
    ),
    ("steep-drtc flipped", "steep-drtc", {("steep", "drtc", "flipped"): True}, {}, "not"),
    ("steep-drtc loses", "steep-drtc", {("steep", "drtc", "t_first_contact_loss"): 1.0}, {}, "not"),
    ("steep-drtc stopped", "steep-drtc", {("steep", "drtc", "end_reason"): "diverged"}, {}, "not"),
    (
        "rough-drtc-speed edges",
        "rough-drtc-speed",
        {("rough", "drtc", "t95"): 1.5, ("rough", "drtc", "V_rms_err"): 0.025},
        {},
        "reproduced",
    ),
    (
        "rough-drtc-speed slow",
        "rough-drtc-speed",
        {("rough", "drtc", "t95"): 1.5000001},
        {},
        "partly",
    ),
    (
        "rough-drtc-speed shaky",
        "rough-drtc-speed",
        {("rough", "drtc", "V_rms_err"): 0.0250001},
        {},
        "partly",
    ),
    ("rough-drtc-speed never", "rough-drtc-speed", {("rough", "drtc", "t95"): None}, {}, "not"),
    (
        "rough-tvc-speed no stall",
        "rough-tvc-speed",
        {("rough", "tvc", "t_stall"): None},
        {},
        "reproduced",
    ),
    ("rough-tvc-speed holds", "rough-tvc-speed", {("rough", "tvc", "V_rms_err"): 0.1}, {}, "not"),
    (
        "rough-power low edge",
        "rough-power",
        {("rough", "tvc", "P_mean"): 0.75 * 128.0, ("rough", "drtc", "P_mean"): 128.0},
        {},
        "reproduced",
    ),
    (
        "rough-power high edge",
        "rough-power",
        {("rough", "tvc", "P_mean"): 1.33 * 128.0, ("rough", "drtc", "P_mean"): 128.0},
        {},
        "reproduced",
    ),
    (
        "rough-power above",
        "rough-power",
        {
            ("rough", "tvc", "P_mean"): 1.34 * 128.0,
            ("rough", "drtc", "P_mean"): 128.0,
            ("rough", "tvc", "t_stall"): None,
        },
        {},
        "not",
    ),
    ("rough-power drtc none", "rough-power", {("rough", "drtc", "P_mean"): 0.0}, {}, "not"),
    (
        "rough-ratio both",
        "rough-ratio",
        {
            ("rough", "tvc", "ratio_max"): 0.5000001,
            ("rough", "drtc", "ratio_max"): 0.5 * (1 + 1e-6),
        },
        {},
        "reproduced",
    ),
    (
        "rough-ratio tvc at mu",
        "rough-ratio",
        {("rough", "tvc", "ratio_max"): 0.5, ("rough", "tvc", "t_stall"): None},
        {},
        "partly",
    ),
    (
        "rough-ratio drtc over",
        "rough-ratio",
        {("rough", "drtc", "ratio_max"): 0.5000006},
        {},
        "not",
    ),
    (
        "rough-fsat on the bound",
        "rough-fsat",
        {("rough", "drtc", "F_cmd_max"): 320.0 * (1 + 1e-9)},
        {},
        "reproduced",
    ),
    ("rough-fsat above", "rough-fsat", {("rough", "drtc", "F_cmd_max"): 320.000001}, {}, "not"),
    (
        "rough-motor-off twice",
        "rough-motor-off",
        {("rough", "drtc", "motor_off_events"): 2},
        {},
        "reproduced",
    ),
    (
        "rough-motor-off once",
        "rough-motor-off",
        {("rough", "drtc", "motor_off_events"): 1},
        {},
        "partly",
    ),
    (
        "rough-motor-off never",
        "rough-motor-off",
        {("rough", "drtc", "motor_off_events"): 0},
        {},
        "not",
    ),
    (
        "rough-n2min edges",
        "rough-n2min",
        {("rough", "drtc", "N2_min"): 450.0, ("rough", "tvc", "N2_min"): 225.0},
        {},
        "reproduced",
    ),
    (
        "rough-n2min low edges",
        "rough-n2min",
        {("rough", "drtc", "N2_min"): 270.0, ("rough", "tvc", "N2_min"): 135.0},
        {},
        "reproduced",
    ),
    ("rough-n2min drtc far", "rough-n2min", {("rough", "drtc", "N2_min"): 451.0}, {}, "partly"),
    ("rough-n2min tvc far", "rough-n2min", {("rough", "tvc", "N2_min"): 226.0}, {}, "partly"),
    (
        "rough-n2min equal",
        "rough-n2min",
        {("rough", "tvc", "N2_min"): ("rough", "drtc", "N2_min")},
        {},
        "not",
    ),
    (
        "flat-power 2.9 % low",
        "flat-power",
        {("flat", "drtc", "P_ss"): 224.3, ("flat", "tvc", "P_ss"): 224.3},
        {},
        "reproduced",
    ),
    (
        "flat-tvc-ratio on mu",
        "flat-tvc-ratio",
        {("flat", "tvc", "ratio2_max_1s"): 0.64},
        {"mu": 0.64},
        "not",
    ),
    (
        "flat-tvc-ratio h + r at 0.64",
        "flat-tvc-ratio",
        {("flat", "tvc", "ratio2_max_1s"): 0.7, ("flat_hr", "tvc", "ratio2_max_1s"): 0.64},
        {},
        "partly",
    ),
    (
        "flat-tvc-ratio h + r up to 0.64",
        "flat-tvc-ratio",
        {("flat", "tvc", "ratio2_max_1s"): 0.6, ("flat_hr", "tvc", "ratio2_max_1s"): 0.64},
        {},
        "partly",
    ),
    (
        "flat-normal tvc tie",
        "flat-normal",
        {("flat", "tvc", "N2_ss"): ("flat", "tvc", "N1_ss")},
        {},
        "not",
    ),
    # L1 such that atan(L1 / (h1 + r)) is exactly the steepest slope's angle (found by search)
    ("steep-quasi-static tie", "steep-quasi-static", {}, {"L1": 0.5800000000000001}, "not"),
    ("steep-tvc-flip tip tie", "steep-tvc-flip", {}, {"L1": 0.5800000000000001}, "not"),
    (
        "steep-tvc-flip from rest loses",
        "steep-tvc-flip",
        {("steep_rest", "tvc", "t_first_contact_loss"): 2.0},
        {},
        "not",
    ),
    (
        "steep-drtc tvc loses",
        "steep-drtc",
        {("steep", "tvc", "t_first_contact_loss"): 1.5},
        {},
        "partly",
    ),
    (
        "rough-tvc-speed 0.2 m/s rms",
        "rough-tvc-speed",
        {("rough", "tvc", "V_rms_err"): 0.2},
        {},
        "reproduced",
    ),
    (
        "rough-fast at the ballistic limit",
        "rough-fast-contact",
        {("rough_fast", "drtc", "unload_V"): ("rough_fast", "drtc", "unload_V_ballistic")},
        {},
        "partly",
    ),
    (
        "flat-speed fast",
        "flat-speed",
        {("flat", "drtc", "t95"): 0.5, ("flat", "tvc", "t95"): 0.5},
        {},
        "reproduced",
    ),
    (
        "rough-fast paper",
        "rough-fast-contact",
        {("rough_fast", "drtc", "t_first_contact_loss"): None},
        {},
        "reproduced",
    ),
    (
        "rough-fast below ballistic",
        "rough-fast-contact",
        {("rough_fast", "drtc", "unload_V"): 2.0, ("rough_fast", "drtc", "unload_wheel"): 2},
        {},
        "partly",
    ),
    (
        "rough-fast no crest",
        "rough-fast-contact",
        {("rough_fast", "drtc", "unload_V_ballistic"): None},
        {},
        "partly",
    ),
    (
        "rough-fast tvc keeps",
        "rough-fast-contact",
        {
            ("rough_fast", "tvc", "t_first_contact_loss"): None,
            ("rough_fast", "drtc", "t_first_contact_loss"): None,
        },
        {},
        "partly",
    ),
    (
        "rough-fast both keep lost",
        "rough-fast-contact",
        {("rough_fast", "tvc", "t_first_contact_loss"): None},
        {},
        "not",
    ),
]


def perturbed(changes: dict, params: dict) -> tuple[dict, dict]:
    R = committed()
    for (case, ctrl, key), value in changes.items():
        assert key in R[case][ctrl], (case, ctrl, key)
        R[case][ctrl][key] = R[value[0]][value[1]][value[2]] if isinstance(value, tuple) else value
    return R, {**PARAMS, **params}


def branch_rows() -> dict[str, list[str]]:
    """``{label: [ours, verdict, reason]}`` of every BRANCHES entry (written by make reference)."""
    out = {}
    for label, cid, changes, params, _ in BRANCHES:
        check = next(c for c in C.CLAIMS if c.id == cid).check
        out[label] = list(check(*perturbed(changes, params)))
    return out


def test_branch_labels_are_unique_and_cover_every_claim():
    labels = [b[0] for b in BRANCHES]
    assert len(set(labels)) == len(labels)
    assert {b[1] for b in BRANCHES} == set(EXPECTED)


@pytest.mark.parametrize(
    "label, cid, changes, params, verdict", BRANCHES, ids=[b[0] for b in BRANCHES]
)
def test_check_branches(label, cid, changes, params, verdict):
    check = next(c for c in C.CLAIMS if c.id == cid).check
    ours, got, reason = check(*perturbed(changes, params))
    assert got == verdict, (ours, reason)
    assert [ours, got, reason] == json.loads(BRANCH_ROWS.read_text(encoding="utf-8"))[label]


def test_evaluate_refuses_an_unknown_verdict(monkeypatch):
    bad = C.Claim("x", "flat", "0", "text", "paper", lambda R, P: ("ours", "maybe", "why"))
    monkeypatch.setattr(C, "CLAIMS", (bad,))
    with pytest.raises(AssertionError, match="maybe"):
        C.evaluate(committed(), PARAMS)


# ---- run_quantities on made-up runs --------------------------------------------------------------

H = 1e-3
_RUN_COLUMNS = (
    "time",
    "x",
    "V_L",
    "power",
    "alpha",
    "T1",
    "T2",
    *(f"wheel{i}.{n}" for i in (1, 2) for n in ("F_cmd", "N", "contact", "gamma", "x", "y", "V")),
)


def run_array(n: int, **cols) -> np.ndarray:
    """n + 1 rows at H, the last without a command (NaN torques).

    Defaults: both wheels pressing with N = 500 N, torques 30 N.m (F_cmd 100 N), V_L = 1 m/s,
    everything else 0.
    """
    base = {
        "time": np.arange(n + 1) * H,
        "V_L": 1.0,
        "T1": 30.0,
        "T2": 30.0,
        "wheel1.contact": 1.0,
        "wheel2.contact": 1.0,
        "wheel1.N": 500.0,
        "wheel2.N": 500.0,
        "wheel1.F_cmd": 100.0,
        "wheel2.F_cmd": 100.0,
    }
    base.update(cols)
    d = np.zeros(n + 1, dtype=[(c, "f8") for c in _RUN_COLUMNS])
    for c in _RUN_COLUMNS:
        d[c] = base.get(c, 0.0)
    d["T1"][-1] = d["T2"][-1] = math.nan
    return d


def quantities(d: np.ndarray, Vd: float = 1.0) -> dict:
    return C.run_quantities(d, Vd, {"r": 0.3, "mu": 0.5, "g": 9.8})


def test_speed_times_and_peak_power():
    n = 3000
    V = 1.0 - (1.0 - 2.45 * H) ** np.arange(n + 1)
    P = np.zeros(n + 1)
    P[1234] = 7.0
    q = quantities(run_array(n, V_L=V, power=P, x=np.linspace(0, 1, n + 1) ** 2 * 3.0))
    assert q["t99"] == pytest.approx(
        math.ceil(math.log(0.01) / math.log(1 - 2.45 * H)) * H, abs=1e-12
    )
    assert q["t_P_peak"] == pytest.approx(1.234, abs=1e-12)
    assert q["x_max"] == 3.0
    assert quantities(run_array(10, V_L=-1.0), Vd=-1.0)["t99"] is None  # only for Vd > 0
    assert quantities(run_array(10, V_L=0.98))["t99"] is None


def test_share_of_command_rows_above_mu_and_largest_force():
    n = 1000
    k = np.arange(n + 1)
    F2 = np.where(k % 5 == 0, 300.0, 250.0)  # 300 / 500 = 0.6 > mu on a fifth of the rows
    F2[-1] = 1e4  # the final row: no command, not counted
    T1 = np.where(k == 10, -120.0, 30.0)  # |T1| / r = 400 N once
    q = quantities(run_array(n, **{"wheel2.F_cmd": F2, "T1": T1}))
    assert q["frac_ratio_above_mu"] == pytest.approx(200 / 1000, rel=1e-12)
    assert q["F_cmd_max"] == pytest.approx(400.0, rel=1e-12)
    # exactly on mu (0.5 = 250 / 500) is not above it
    assert quantities(run_array(n, **{"wheel1.F_cmd": 250.0}))["frac_ratio_above_mu"] == 0.0


def test_motor_off_events_count_long_one_sided_intervals():
    n = 1000
    T1 = np.full(n + 1, 30.0)
    T2 = np.full(n + 1, 30.0)
    T1[100:121] = 0.0  # 21 rows = 20 ms: counts
    T1[200:220] = 0.2  # 20 rows = 19 ms (|F| = 0.67 N < 1 N): too short
    T1[300:330] = T2[300:330] = 0.0  # both off: not one motor
    T2[400:430] = 0.0  # one off, but the front wheel is in the air: not counted
    T2[500:560] = -0.29  # |F| = 0.97 N: counts
    T1[980:] = 0.0  # to the end (the last row has no command, 20 command rows = 19 ms): too short
    contact2 = np.where((np.arange(n + 1) >= 400) & (np.arange(n + 1) < 430), 0.0, 1.0)
    q = quantities(run_array(n, T1=T1, T2=T2, **{"wheel2.contact": contact2}))
    assert q["motor_off_events"] == 2
    assert quantities(run_array(n))["motor_off_events"] == 0


def test_stall_time_and_end_state():
    n = 2000
    t = np.arange(n + 1) * H
    V = np.where(t < 1.5, 1.0, 0.05)  # below 0.1 Vd from t = 1.5 s to the end
    alpha = np.full(n + 1, math.radians(10.0))
    alpha[-1] = 3.0  # the final row does not count: the state at the last command does
    q = quantities(
        run_array(
            n,
            V_L=V,
            alpha=alpha,
            T1=-36.0,
            T2=12.0,
            **{"wheel1.gamma": math.radians(-20.0), "wheel2.gamma": math.radians(5.0)},
        )
    )
    assert q["t_stall"] == pytest.approx(1.5, abs=1e-12)
    assert q["alpha_end"] == pytest.approx(10.0, rel=1e-12)
    assert (q["gamma1_end"], q["gamma2_end"]) == pytest.approx((-20.0, 5.0), rel=1e-12)
    assert (q["F1_cmd_end"], q["F2_cmd_end"]) == pytest.approx((-120.0, 40.0), rel=1e-12)
    assert quantities(run_array(n))["t_stall"] is None  # moving at the end
    assert quantities(run_array(n, V_L=0.0))["t_stall"] == 0.0  # never moved
    assert quantities(run_array(n, V_L=np.where(t < 1.999, 1.0, 0.0)))["t_stall"] == pytest.approx(
        1.999
    )


def test_unload_over_a_crest_gives_the_ballistic_speed():
    """The front wheel centre runs over a circular crest of radius 0.5 m at 2 m/s and lifts off at
    phi = 20 deg: kappa = -1 / 0.5 m, V_ballistic = sqrt(g R cos(gamma))."""
    n, R0, V0 = 400, 0.5, 2.0
    t = np.arange(n + 1) * H
    phi = (V0 * t - 0.6) / R0  # arc length from the top of the crest
    k_off = int(np.searchsorted(phi, math.radians(20.0)))
    contact2 = np.where(np.arange(n + 1) >= k_off, 0.0, 1.0)
    d = run_array(
        n,
        **{
            "wheel2.x": R0 * np.sin(phi),
            "wheel2.y": R0 * np.cos(phi),
            "wheel2.gamma": -phi,
            "wheel2.V": V0,
            "wheel2.contact": contact2,
        },
    )
    q = quantities(d)
    assert q["unload_wheel"] == 2 and q["unload_t"] == pytest.approx(t[k_off], abs=1e-12)
    assert q["unload_x"] == pytest.approx(R0 * math.sin(phi[k_off]), rel=1e-12)
    assert q["unload_V"] == V0
    # the chord length of the 20 ms window differs from the arc by (V0 H)^2 / (24 R0^2): 7e-7
    # relative
    assert q["unload_R"] == pytest.approx(-R0, rel=1e-5)
    assert q["unload_V_ballistic"] == pytest.approx(
        math.sqrt(9.8 * R0 * math.cos(phi[k_off - 1])), rel=1e-5
    )
    # a wheel that unloads earlier (N <= 0 while touching) is the first; on a straight line no crest
    N1 = np.where(np.arange(n + 1) >= 50, 0.0, 500.0)
    q1 = quantities(
        run_array(n, **{"wheel1.N": N1, "wheel1.x": V0 * t, "wheel2.contact": contact2})
    )
    assert q1["unload_wheel"] == 1 and q1["unload_t"] == pytest.approx(0.05)
    assert (
        q1["unload_x"] == pytest.approx(0.1)
        and q1["unload_R"] is None
        and q1["unload_V_ballistic"] is None
    )
    q2 = quantities(run_array(n, **{"wheel1.N": N1, "wheel1.x": V0 * t, "wheel1.gamma": 0.01 * t}))
    assert (
        q2["unload_R"] == pytest.approx(V0 / 0.01, rel=1e-9) and q2["unload_V_ballistic"] is None
    )  # sag
    none = quantities(run_array(n))
    assert all(
        none[k] is None
        for k in (
            "unload_t",
            "unload_wheel",
            "unload_x",
            "unload_V",
            "unload_R",
            "unload_V_ballistic",
        )
    )


def test_intervals_count_the_minimum_length_itself():
    t = np.array([0.0, 0.02 - 1e-12, 1.0, 1.01, 1.03])
    assert C._intervals(np.array([True, True, False, True, True]), t, 0.02) == 2
    assert C._intervals(np.array([True, True, False, True, False]), t, 0.02) == 1
    assert C._intervals(np.zeros(5, dtype=bool), t, 0.02) == 0


def test_ratio_share_edges():
    n = 1000
    k = np.arange(n + 1)
    F1 = np.where(k % 4 == 0, 300.0, 100.0)  # wheel 1 above mu on a quarter of the rows
    F1[k % 4 == 1] = 250.00000025000003  # exactly mu (1 + 1e-9): not above
    off = (k % 4 == 2).astype(float)  # both wheels in the air: no ratio, not above
    q = quantities(
        run_array(n, **{"wheel1.F_cmd": F1, "wheel1.contact": 1 - off, "wheel2.contact": 1 - off})
    )
    assert q["frac_ratio_above_mu"] == pytest.approx(250 / 1000, rel=1e-12)


def test_motor_off_threshold_and_stall_edges():
    n = 1000
    T1 = np.full(n + 1, 30.0)
    T1[100:140] = 0.3  # |F1| = 0.3 / 0.3 = 1 N exactly: not below MOTOR_OFF_N
    assert quantities(run_array(n, T1=T1))["motor_off_events"] == 0
    t = np.arange(n + 1) * H
    # exactly 0.1 Vd counts as moving; so does 0.1 m/s for Vd = 0.5 m/s
    assert quantities(run_array(n, V_L=np.where(t < 0.5, 1.0, 0.1)))["t_stall"] is None
    assert quantities(run_array(n, V_L=np.where(t < 0.5, 1.0, 0.1)), Vd=0.5)["t_stall"] is None
    V = np.ones(n + 1)
    V[-1] = 0.0  # only the final row at rest
    assert quantities(run_array(n, V_L=V))["t_stall"] == pytest.approx(1.0)


def test_t99_edges():
    n = 100
    V = np.where(np.arange(n + 1) >= 30, 0.99, 0.0)  # exactly 0.99 Vd from row 30
    assert quantities(run_array(n, V_L=V))["t99"] == pytest.approx(0.03)
    assert quantities(run_array(n, V_L=V / 2), Vd=0.5)["t99"] == pytest.approx(0.03)
    assert quantities(run_array(n, V_L=0.0), Vd=-1.0)["t99"] is None
    assert quantities(run_array(n, V_L=0.0), Vd=0.0)["t99"] is None


def test_end_state_is_the_last_command_row_or_the_last_row():
    n = 5
    alpha = np.radians(np.arange(n + 1.0))
    q = quantities(run_array(n, alpha=alpha, T1=np.arange(n + 1.0)))
    assert q["alpha_end"] == pytest.approx(4.0) and q["F1_cmd_end"] == pytest.approx(4.0 / 0.3)
    d = run_array(n, alpha=alpha)
    d["T1"] = d["T2"] = np.nan  # no command at all
    q = quantities(d)
    assert q["alpha_end"] == pytest.approx(5.0) and q["F1_cmd_end"] is None
    assert q["frac_ratio_above_mu"] == 0.0 and q["F_cmd_max"] is None


def test_unload_window_thresholds_and_ties():
    n, V0 = 400, 2.0
    t = np.arange(n + 1) * H
    k = np.arange(n + 1)
    # gamma flat until 0.03 s before the unload at row 200, then falling 0.5 rad/s: only the last
    # 0.02 s count, so kappa = -0.5 / V0 as over that window
    gam = np.where(t < 0.17, 0.0, -0.5 * (t - 0.17))
    off = (k >= 200).astype(float)
    V = np.full(n + 1, V0)
    V[199], V[198], V[201] = 2.5, 3.0, 3.5
    d = run_array(
        n, **{"wheel2.x": V0 * t, "wheel2.gamma": gam, "wheel2.V": V, "wheel2.contact": 1 - off}
    )
    q = C.run_quantities(d, 1.0, {"r": 0.3, "mu": 0.5, "g": 5.0})
    assert q["unload_R"] == pytest.approx(-V0 / 0.5, rel=1e-9) and q["unload_V"] == 2.5
    assert q["unload_V_ballistic"] == pytest.approx(math.sqrt(5.0 * 4.0 * math.cos(gam[199])))
    q = C.run_quantities(d, 1.0, {"r": 0.3, "mu": 0.5})  # g defaults to 9.8 m/s2
    assert q["unload_V_ballistic"] == pytest.approx(math.sqrt(9.8 * 4.0 * math.cos(gam[199])))
    # a small positive N while touching is not an unload; an isolated early row is
    N2 = np.where(k == 50, 0.5, 500.0)
    c2 = np.where(k == 40, 0.0, 1.0) * (1 - off)
    N1 = np.where(k >= 100, 0.0, 500.0)
    q = quantities(run_array(n, **{"wheel2.N": N2, "wheel2.contact": c2, "wheel1.N": N1}))
    assert q["unload_wheel"] == 2 and q["unload_t"] == pytest.approx(0.04)
    # a tie keeps the rear wheel
    tie = quantities(run_array(n, **{"wheel1.contact": 1 - off, "wheel2.contact": 1 - off}))
    assert tie["unload_wheel"] == 1
    # unloading at the first rows: no window for the curvature (row 1), a window of one row (row 2)
    for row, expect_v in ((1, None), (2, 3.0)):
        c = (k < row).astype(float) + (k > row + 5)
        q = quantities(run_array(n, **{"wheel2.contact": c, "wheel2.V": 3.0}))
        assert q["unload_t"] == pytest.approx(row * H) and q["unload_V"] == expect_v
    # a wheel at rest in the window: no distance, no curvature
    q = quantities(run_array(n, **{"wheel2.contact": 1 - off, "wheel2.gamma": gam}))
    assert q["unload_R"] is None and q["unload_V_ballistic"] is None


def test_steep_argument_from_the_parameters():
    a = C.steep_argument(PARAMS)
    assert a["slope_max"] == pytest.approx(0.8) and a["mu"] == 0.5
    assert a["theta_max_deg"] == pytest.approx(math.degrees(math.atan(0.8)))
    assert a["mu_lift_h"] == pytest.approx(0.7 / 0.425)
    assert a["mu_lift_hr"] == pytest.approx(0.7 / 0.725)
    assert a["climb_force"] == pytest.approx(120 * 9.8 * math.sin(math.atan(0.8)))
    assert a["sat_force"] == 640.0
    assert a["theta_friction_deg"] == pytest.approx(math.degrees(math.atan(0.5)))
    assert a["theta_sat_deg"] == pytest.approx(math.degrees(math.asin(640 / (120 * 9.8))))
    assert a["theta_tip_deg"] == pytest.approx(math.degrees(math.atan(0.7 / 0.725)))
    # motors stronger than the weight: any slope, asin clipped at 1
    strong = C.steep_argument({**PARAMS, "Fsat1": 1000.0, "Fsat2": 1000.0})
    assert strong["theta_sat_deg"] == 90.0


def test_small_positive_normal_force_and_front_motor_threshold():
    n = 400
    k = np.arange(n + 1)
    q = quantities(run_array(n, **{"wheel2.N": np.where(k == 50, 0.5, 500.0)}))
    assert q["unload_t"] is None  # 0.5 N still presses
    T2 = np.full(n + 1, 30.0)
    T2[100:140] = 0.3  # |F2| = 1 N exactly: not below MOTOR_OFF_N
    assert quantities(run_array(n, T2=T2))["motor_off_events"] == 0
