"""The C++ laws (fmu/control through HERControl.fmu) against the Python classes.

Measured: on every built-in scenario's recorded measurements and on random states the torques, the
``case`` and every diagnostic are bit-identical (``her-cosim native-equality`` prints the
tables). The C++ code repeats the Python operations in the same order, calls the same libm, and is
built with -ffp-contract=off (no fused multiply-add), so the checks are exact: the issue's 1e-9
bound would hide a reordered expression, which is exactly what these tests must catch.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controllers.drtc import DRTC
from controllers.params import RobotModel
from controllers.tvc import TVC
from her_cosim.errors import FMUError
from her_cosim.native import NativeController
from her_cosim.native.equality import compare_closed_loop, compare_on_records, rel_diff
from her_cosim.scenarios import BUILTIN

SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


@pytest.fixture(scope="module")
def loops():
    """The closed loop of every built-in scenario with each Python law and its native twin."""
    return {
        (s, law): compare_closed_loop(BUILTIN[s], law) for s in BUILTIN for law in ("drtc", "tvc")
    }


@pytest.mark.parametrize("scenario", list(BUILTIN))
def test_recorded_measurements_give_identical_torques_and_case(loops, scenario):
    s = BUILTIN[scenario]
    for law, tie_breaks in (("drtc", ("utilisation", "paper")), ("tvc", (None,))):
        res = loops[(scenario, law)]["python_result"]
        for tb in tie_breaks:
            control = {**s.control, **({"tie_break": tb} if tb else {})}
            r = compare_on_records(res, s, law, control)
            assert r["steps"] == len(res["time"]) - 1
            assert r["max_rel_T"] == 0.0, (law, tb, r)
            assert r["case_mismatch"] == 0 and r["ties_differ"] == 0, (law, tb, r)
    if (
        scenario == "flat"
    ):  # level ground ties P1 and P2 at nearly every step: the tie-break is exercised
        assert (
            compare_on_records(loops[("flat", "drtc")]["python_result"], s, "drtc")["tie_steps"]
            > 1000
        )


@pytest.mark.parametrize("scenario", list(BUILTIN))
@pytest.mark.parametrize("law", ["drtc", "tvc"])
def test_closed_loop_with_the_native_law_is_bit_identical(loops, scenario, law):
    loop = loops[(scenario, law)]
    assert loop["same_end"] and loop["bit_identical"], loop["worst_metric"]
    assert loop["max_rel_metric"] == 0.0


# ---- random states -------------------------------------------------------------------------------


def real(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


#: delta_i offsets that reach the singular contact (cos delta <= COS_MIN) and its boundary, and
# level ground.
SPECIAL_DELTA = st.sampled_from(
    [0.0, math.pi / 2, -math.pi / 2, math.acos(1e-3), math.acos(1e-3) + 1e-12, 2.0]
)


@st.composite
def states(draw):
    alpha = draw(st.just(0.0) | real(-1.2, 1.2))
    level = draw(st.booleans())  # both wheels alike: least-power ties between the ends of Gamma
    meas = {
        "V_L": draw(real(-3.0, 3.0)),
        "alpha": alpha,
        "omega": 0.0 if level else draw(real(-4.0, 4.0)),
    }
    xi = draw(real(-0.05, 0.01))
    for i in (1, 2):
        delta = 0.0 if level else draw(SPECIAL_DELTA | real(-1.6, 1.6))
        meas[f"wheel{i}.xi"] = xi if level else draw(real(-0.05, 0.01))
        meas[f"wheel{i}.xi_dot"] = 0.0 if level else draw(real(-0.5, 0.5))
        meas[f"wheel{i}.gamma"] = alpha + delta
        meas[f"wheel{i}.contact"] = 1.0 if level else float(draw(st.booleans() | st.just(True)))
    vd = draw(st.just(0.0) | real(-2.0, 4.0))
    if (
        draw(st.integers(0, 9)) == 0
    ):  # the sensor-fault guard (a Boolean contact cannot carry a NaN over FMI)
        meas[draw(st.sampled_from(sorted(n for n in meas if not n.endswith("contact"))))] = draw(
            st.sampled_from([math.nan, math.inf, -math.inf])
        )
    return vd, meas


@st.composite
def models(draw):
    return RobotModel(
        m=draw(real(30.0, 300.0)),
        r=draw(real(0.1, 0.5)),
        h1=draw(real(0.2, 0.6)),
        h2=draw(real(0.2, 0.6)),
        K=draw(real(2e4, 3e5)),
        c=draw(st.just(0.0) | real(10.0, 1e4)),
        Fsat1=draw(real(20.0, 800.0)),
        Fsat2=draw(real(20.0, 800.0)),
        g=draw(st.just(9.8) | real(0.0, 20.0)),
        mu=draw(real(0.05, 2.0)),
        sf=draw(real(1.0, 3.0)),
        Kp=draw(st.just(2.45) | real(0.0, 10.0)),
    )


@pytest.fixture(scope="module")
def native():
    """One native controller per (law, tie_break, model), reused across examples."""
    made: dict = {}
    yield lambda law, vd, model, tb: made.setdefault(
        (law, vd, model, tb), NativeController(law, vd, model, tie_break=tb)
    )
    for c in made.values():
        c.close()


@SETTINGS
@given(
    state=states(),
    model=st.just(RobotModel()) | models(),
    tie_break=st.sampled_from(["utilisation", "paper"]),
)
def test_random_states_give_identical_commands(native, state, model, tie_break):
    vd, meas = state
    for law in ("drtc", "tvc"):
        py = DRTC(vd, model, tie_break=tie_break) if law == "drtc" else TVC(vd, model)
        a = py(0.0, meas)
        b = native(law, vd, model, tie_break)(0.0, meas)
        assert same(a.T1, b.T1) and same(a.T2, b.T2), (law, a, b)
        assert set(a.diag) == set(b.diag)
        bad = {k: (a.diag[k], b.diag[k]) for k in a.diag if not same(a.diag[k], b.diag[k])}
        assert not bad, (law, bad)


def test_rel_diff():
    assert rel_diff(1.0, 1.0) == 0.0 and rel_diff(math.nan, math.nan) == 0.0
    assert rel_diff(1.0, 1.0 + 2e-9) == pytest.approx(2e-9, rel=1e-3)
    assert rel_diff(math.nan, 0.0) == math.inf


# ---- the FMU itself ------------------------------------------------------------------------------


def test_control_fmu_validates():
    from fmpy.validation import validate_fmu

    from her_cosim.native import control_fmu_path

    assert validate_fmu(str(control_fmu_path())) == []


def test_control_fmu_declares_direct_feedthrough():
    from fmpy import read_model_description

    from her_cosim.native import control_fmu_path

    md = read_model_description(str(control_fmu_path()))
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    assert inputs == set(DRTC.inputs) | set(TVC.inputs) | {"Vd"}
    assert {v.name: v.type for v in md.modelVariables}["wheel1.contact"] == "Boolean"
    for unknown in md.outputs:
        assert {v.name for v in unknown.dependencies} == inputs, unknown.variable.name
    params = {v.name for v in md.modelVariables if v.causality == "parameter"}
    assert params == {
        "m",
        "I",
        "r",
        "L1",
        "L2",
        "h1",
        "h2",
        "K",
        "c",
        "Fsat1",
        "Fsat2",
        "g",
        "mu",
        "sf",
        "Kp",
        "tie_break",
        "law",
    }
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert outputs == {"T1", "T2", *("ctrl." + n for n in DRTC.diag_names)}


def test_fmpy_simulate_fmu_runs_the_controller_alone():
    """A second importer (fmpy.simulate_fmu): level ground at rest, Vd = 1 -> 44.1 N m per wheel
    (hand value)."""
    import fmpy

    from her_cosim.native import control_fmu_path

    start = {
        "Vd": 1.0,
        "wheel1.contact": True,
        "wheel2.contact": True,
        "wheel1.xi": -0.005,
        "wheel2.xi": -0.005,
    }
    res = fmpy.simulate_fmu(
        str(control_fmu_path()),
        stop_time=0.01,
        step_size=1e-3,
        start_values=start,
        output=["T1", "T2", "ctrl.case"],
    )
    assert np.allclose(res["T1"], 44.1, rtol=1e-12) and np.allclose(res["T2"], 44.1, rtol=1e-12)
    assert np.all(res["ctrl.case"] == 0.0)


def test_bad_parameter_and_missing_fmu_are_one_clear_error(tmp_path):
    with pytest.raises(FMUError, match="cannot read the FMU"):
        NativeController("drtc", 1.0, fmu=tmp_path / "missing.fmu")
    with pytest.raises(ValueError, match="law must be"):
        NativeController("pid", 1.0)
    with pytest.raises(ValueError, match="contact flag"):
        with NativeController("drtc", 1.0) as c:
            c(0.0, {n: math.nan if n.endswith("contact") else 0.0 for n in DRTC.inputs})


def _edge_cases():
    """The hand-computed corner states of tests/test_controllers_edges.py: ``(vd, model, state)``
    (friction-cone edge on the chassis normal, singular and unloaded contacts, exact ties, the
    cheaper end of Gamma, S through a corner of D, barely loaded wheels, valleys, Vd = 0)."""
    from test_controllers_edges import TAN_HALF, meas

    from controllers import traction_model as tm

    pi2 = math.pi / 2
    cases = [(1.0, RobotModel(mu=2.0), meas(V_L=0.5, delta=(-s * TAN_HALF, s * TAN_HALF)))
             for s in (1.0, -1.0)]
    cases.append((1.0, RobotModel(), meas(V_L=1.0, delta=(pi2, -pi2))))
    cases += [(1.0, RobotModel(), meas(V_L=v, delta=(0.0, pi2))) for v in (1.0, 0.5, 1.5)]
    for delta in (0.0, 1.2, -1.2):
        cases.append((1.0, RobotModel(), meas(V_L=0.5, Fs=(0.0, 588.0), delta=(delta, 0.0))))
        cases.append((1.0, RobotModel(), meas(V_L=0.5, Fs=(588.0, 0.0), delta=(0.0, -delta))))
    cases.append((1.0, RobotModel(Kp=2.0), meas(V_L=0.5)))
    cases += [(1.0, RobotModel(), meas(V_L=-0.36, omega=w, Fs=(400.0, 600.0))) for w in (1.0, -1.0)]
    cases.append((1.0, RobotModel(), meas(V_L=-0.0017)))
    cases += [(1.0, RobotModel(), meas(V_L=1.0, omega=w)) for w in (0.0, 0.5)]
    cases += [(0.0, RobotModel(), meas(V_L=v)) for v in (0.2, -0.2, 0.0)]
    cases += [(1.0, RobotModel(), meas(V_L=v, delta=(0.1, -0.1))) for v in (0.8, 1.2, 0.99)]
    cases += [(1.0, RobotModel(), meas(V_L=v, Fs=fs)) for v in (0.8, 1.2)
              for fs in ((0.02, 588.0), (588.0, 0.02))]
    model = RobotModel()
    for d1 in (0.0, 0.1, -0.35, 0.7, pi2):
        for d2 in (0.0, -0.1, 0.45, -0.36364760900080606, -pi2, 1.1, -1.3):
            for corner in (1, -1):
                Fs = (400.0, 520.0)
                lo1, hi1 = tm.traction_interval(Fs[0], d1, model.mu_eff, model.Fsat1_eff)
                lo2, hi2 = tm.traction_interval(Fs[1], d2, model.mu_eff, model.Fsat2_eff)
                c1, c2 = (hi1, hi2) if corner > 0 else (lo1, lo2)
                a0 = tm.drift_acceleration(Fs[0], d1, Fs[1], d2, 0.1, model.m, model.g)
                b = tm.eta(d1, model.m) * c1 + tm.eta(d2, model.m) * c2
                cases.append((1.0, model, meas(V_L=1.0 - (b + a0) / model.Kp, omega=-1.7, Fs=Fs,
                                               delta=(d1, d2), alpha=0.1)))
    return cases


def test_edge_states_give_identical_commands(native):
    """The C++ laws on the Python laws' hand-computed corner cases (exact ties, S through a corner
    of D, singular and unloaded contacts, a friction-cone edge on the chassis normal): every torque
    and diagnostic is bit-identical, both tie-breaks (module docstring: exact)."""
    cases = _edge_cases()
    for vd, model, meas in cases:
        for law, tb in (("drtc", "utilisation"), ("drtc", "paper"), ("tvc", "utilisation")):
            py = DRTC(vd, model, tie_break=tb) if law == "drtc" else TVC(vd, model)
            a = py(0.0, meas)
            b = native(law, vd, model, tb)(0.0, meas)
            assert same(a.T1, b.T1) and same(a.T2, b.T2), (law, tb, meas, a, b)
            bad = {k: (a.diag[k], b.diag[k]) for k in a.diag if not same(a.diag[k], b.diag[k])}
            assert not bad, (law, tb, meas, bad)
    assert len(cases) == 98
