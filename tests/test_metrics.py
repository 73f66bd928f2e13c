"""``metrics()`` and ``desired_ratio()`` on made-up runs whose every metric is known by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from her_cosim.master import RunResult
from her_cosim.metrics import METRIC_KEYS, desired_ratio, metrics

H = 1e-3
_COLUMNS = (
    "time",
    "x",
    "V_L",
    "power",
    "energy",
    "flipped",
    "T1",
    "T2",
    *(f"wheel{i}.{n}" for i in (1, 2) for n in ("F_cmd", "N", "contact", "slip")),
)


def synthetic(n: int, end_reason: str = "t_end", **cols: np.ndarray | float) -> RunResult:
    """A run of ``n`` steps of H (n + 1 rows, the last without a command, as the master records it).

    Unset columns: contact 1, N 500 N, F_cmd 100 N, everything else 0.
    """
    t = np.arange(n + 1) * H
    base = {
        "time": t,
        "wheel1.contact": 1.0,
        "wheel2.contact": 1.0,
        "wheel1.N": 500.0,
        "wheel2.N": 500.0,
        "wheel1.F_cmd": 100.0,
        "wheel2.F_cmd": 100.0,
        "T1": 30.0,
        "T2": 30.0,
    }
    base.update(cols)
    data = np.zeros(n + 1, dtype=[(c, "f8") for c in _COLUMNS])
    for c in _COLUMNS:
        data[c] = base.get(c, 0.0)
    data["T1"][-1] = data["T2"][-1] = math.nan  # the final row: no command
    return RunResult(data, end_reason, steps=n, wall_s=0.25)


def first_order(n: int, Vd: float, k: float) -> np.ndarray:
    """V_k = Vd (1 - (1 - k H)^k): DRTC's sampled speed loop a = k (Vd - V) held over each step."""
    return Vd * (1.0 - (1.0 - k * H) ** np.arange(n + 1))


def test_t95_of_a_sampled_first_order_response():
    Kp, Vd = 2.45, 1.0
    m = metrics(synthetic(3000, V_L=first_order(3000, Vd, Kp)), Vd)
    # first k with (1 - Kp H)^k <= 0.05, next to the continuous ln 20 / Kp = 1.2227 s
    k95 = math.ceil(math.log(0.05) / math.log(1 - Kp * H))
    assert m["t95"] == pytest.approx(k95 * H, abs=1e-12)
    assert abs(m["t95"] - math.log(20) / Kp) < H
    # the 0.95 threshold itself: a response that stops just below 0.95 Vd never reaches it
    assert metrics(synthetic(100, V_L=0.95 * Vd * (1 - 1e-12)), Vd)["t95"] is None
    assert (
        metrics(synthetic(100, V_L=np.where(np.arange(101) >= 40, 0.95 * Vd, 0.0)), Vd)["t95"]
        == 0.04
    )


def test_t95_for_a_negative_desired_speed():
    V = first_order(3000, -0.5, 2.0)
    m = metrics(synthetic(3000, V_L=V), -0.5)
    assert m["t95"] == pytest.approx(
        math.ceil(math.log(0.05) / math.log(1 - 2.0 * H)) * H, abs=1e-12
    )
    # positive speeds never count as reaching a negative Vd
    assert metrics(synthetic(100, V_L=1.0), -0.5)["t95"] is None


def test_speed_error_counts_from_two_seconds():
    n = 4000
    t = np.arange(n + 1) * H
    # before 2 s a large error (ignored); from 2 s on +-0.1 alternating around Vd: rms exactly 0.1
    V = np.where(t < 2.0, 5.0, 1.0 + 0.1 * (-1.0) ** np.arange(n + 1))
    m = metrics(synthetic(n, V_L=V), 1.0)
    assert m["V_rms_err"] == pytest.approx(0.1, rel=1e-12)
    assert m["V_end"] == V[-1]
    assert metrics(synthetic(1000, V_L=1.0), 1.0)["V_rms_err"] is None  # the run ends before 2 s


def test_powers_energy_and_the_steady_window():
    n = 6000
    t = np.arange(n + 1) * H
    P = t.copy()  # P = t W
    P[-1] = 1e6  # the final row has no command: it counts for the peak, not for the averages
    m = metrics(synthetic(n, power=P, energy=0.5 * t**2), 1.0)
    # steady state: rows with a command in the last 2 s, t = 4.000 ... 5.999 s
    assert m["P_ss"] == pytest.approx((4.0 + 5.999) / 2, rel=1e-12)
    assert m["P_mean"] == pytest.approx(5.999 / 2, rel=1e-12)
    assert m["P_peak"] == 1e6
    assert m["E"] == pytest.approx(18.0, rel=1e-12)
    assert metrics(synthetic(n, power=P), 1.0, window=1.0)["P_ss"] == pytest.approx(
        (5.0 + 5.999) / 2, rel=1e-12
    )


def test_normal_forces_and_their_steady_values():
    n = 3000
    t = np.arange(n + 1) * H
    N1 = 600.0 + 10.0 * np.sin(2 * math.pi * t)
    N2 = np.where(t < 0.5, 100.0, 400.0)
    m = metrics(synthetic(n, **{"wheel1.N": N1, "wheel2.N": N2}), 1.0)
    assert m["N1_min"] == pytest.approx(590.0, abs=1e-6) and m["N2_min"] == 100.0
    # steady state over t = 1.000 ... 2.999 s (whole periods of the sine: its mean is 600 N)
    assert m["N1_ss"] == pytest.approx(600.0, rel=1e-12) and m["N2_ss"] == 400.0


def test_desired_ratio_only_where_the_wheel_presses():
    n = 10
    F1 = np.full(n + 1, -200.0)
    N1 = np.array([400.0, 400.0, 0.0, -5.0, 400.0, 400.0, 400.0, 400.0, 400.0, 400.0, 400.0])
    c1 = np.array([1.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    res = synthetic(n, **{"wheel1.F_cmd": F1, "wheel1.N": N1, "wheel1.contact": c1})
    r = desired_ratio(res, 1)
    assert r[0] == 0.5 and np.all(np.isnan(r[1:4])) and np.all(r[4:] == 0.5)
    np.testing.assert_array_equal(desired_ratio(res, 2), np.full(n + 1, 0.2))


def test_ratio_maxima():
    n = 2000
    t = np.arange(n + 1) * H
    F2 = np.where(t <= 1.0, 300.0, 450.0)  # 0.6 in the first second, 0.9 after it
    F1 = np.where(np.abs(t - 1.5) < 1e-9, 475.0, 100.0)  # 0.95 once, at t = 1.5 s
    m = metrics(synthetic(n, **{"wheel1.F_cmd": F1, "wheel2.F_cmd": F2}), 1.0)
    assert m["ratio2_max_1s"] == pytest.approx(0.6, rel=1e-12)
    assert m["ratio_max"] == pytest.approx(0.95, rel=1e-12)
    # no wheel ever pressing: no ratio at all
    off = synthetic(10, **{"wheel1.contact": 0.0, "wheel2.contact": 0.0})
    assert metrics(off, 1.0)["ratio_max"] is None and metrics(off, 1.0)["ratio2_max_1s"] is None


def test_slip_fraction_and_first_contact_loss():
    n = 1000
    k = np.arange(n + 1)
    slip1 = (k % 4 == 0).astype(float)  # a quarter of the rows
    slip2 = ((k % 4 == 1) & (k < 500)).astype(float)  # an eighth, partly overlapping nothing
    contact2 = np.where((k >= 300) & (k < 310), 0.0, 1.0)
    contact1 = np.where(k >= 700, 0.0, 1.0)
    m = metrics(
        synthetic(
            n,
            **{
                "wheel1.slip": slip1,
                "wheel2.slip": slip2,
                "wheel2.contact": contact2,
                "wheel1.contact": contact1,
            },
        ),
        1.0,
    )
    assert m["slip_fraction"] == pytest.approx(
        (250 + 125) / 1000, rel=1e-12
    )  # over the 1000 command rows
    assert m["t_first_contact_loss"] == pytest.approx(0.3, abs=1e-12)
    assert metrics(synthetic(n), 1.0)["t_first_contact_loss"] is None


def test_end_state_and_run_facts():
    n = 500
    x = np.linspace(0.0, 2.5, n + 1)
    m = metrics(synthetic(n, x=x), 1.0)
    assert m["x_end"] == 2.5 and m["t_end"] == pytest.approx(0.5, abs=1e-12)
    assert m["steps"] == 500 and m["wall_s"] == 0.25 and m["end_reason"] == "t_end"
    assert m["flipped"] is False
    assert metrics(synthetic(n, end_reason="flipped"), 1.0)["flipped"] is True
    flips = np.zeros(n + 1)
    flips[-1] = 1.0
    assert metrics(synthetic(n, flipped=flips, end_reason="t_end"), 1.0)["flipped"] is True
    flips[-1], flips[-2] = 0.0, 1.0  # only the last row counts
    assert metrics(synthetic(n, flipped=flips), 1.0)["flipped"] is False
    assert tuple(m) == METRIC_KEYS


def test_an_empty_run_has_no_values():
    data = np.zeros(0, dtype=[(c, "f8") for c in _COLUMNS])
    m = metrics(RunResult(data, "controller_error: x", steps=0), 1.0)
    assert m["flipped"] is False and m["steps"] == 0 and m["t_end"] == 0.0
    assert m["end_reason"] == "controller_error: x"
    for key in set(METRIC_KEYS) - {"flipped", "steps", "t_end", "wall_s", "end_reason"}:
        assert m[key] is None, key


def test_non_finite_values_become_none():
    n = 3000
    m = metrics(synthetic(n, power=math.inf, energy=math.nan), 1.0)
    assert m["P_peak"] is None and m["E"] is None and m["P_ss"] is None


def test_t95_thresholds_scale_with_vd_and_its_sign():
    k = np.arange(1001)
    V = np.where(k >= 300, 0.475, 0.0)  # 0.95 x 0.5 m/s from t = 0.3 s
    assert metrics(synthetic(1000, V_L=V), 0.5)["t95"] == pytest.approx(0.3, abs=1e-12)
    # exactly 0.95 Vd counts for a negative Vd too
    assert metrics(synthetic(1000, V_L=-V), -0.5)["t95"] == pytest.approx(0.3, abs=1e-12)
    # Vd = 0 takes the "V <= 0.95 Vd" branch: a run moving forwards never reaches it
    assert metrics(synthetic(100, V_L=0.1), 0.0)["t95"] is None
    assert metrics(synthetic(100, V_L=-0.1), 0.0)["t95"] == 0.0


def test_windows_include_their_edges():
    n = 4000
    t = np.arange(n + 1) * H
    k = np.arange(n + 1)
    # error +-0.1 on [2, 3) s (1000 rows), 0.3 on [3, 4] s (1001 rows); the row at exactly 2 s
    # counts
    err = np.where(t < 3.0, 0.1 * (-1.0) ** k, 0.3)
    V = np.where(t < 2.0, 5.0, 1.0 + err)
    expect = math.sqrt((1000 * 0.01 + 1001 * 0.09) / 2001)
    assert metrics(synthetic(n, V_L=V), 1.0)["V_rms_err"] == pytest.approx(expect, rel=1e-12)
    V[2000] = 2.0  # the row at t = 2.0 s exactly
    expect = math.sqrt((999 * 0.01 + 1.0 + 1001 * 0.09) / 2001)
    assert metrics(synthetic(n, V_L=V), 1.0)["V_rms_err"] == pytest.approx(expect, rel=1e-12)
    # the first-second ratio includes t = 1.0 s exactly
    F2 = np.full(n + 1, 100.0)
    F2[1000] = 400.0
    assert metrics(synthetic(n, **{"wheel2.F_cmd": F2}), 1.0)["ratio2_max_1s"] == pytest.approx(0.8)


def test_desired_ratio_counts_any_positive_normal_force():
    res = synthetic(2, **{"wheel1.N": np.array([0.5, 1.0, 2.0]), "wheel1.F_cmd": 0.25})
    np.testing.assert_array_equal(desired_ratio(res, 1), [0.5, 0.25, 0.125])
