"""Master algorithms (her_cosim.algorithms): the driver against the fixed loop, rollback restoring
every unit exactly, refusals, extrapolation exactness, and each algorithm's accuracy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.base import Command
from her_cosim.algorithms import ALGORITHMS, check_options
from her_cosim.algorithms.base import HoldStep
from her_cosim.algorithms.driver import drive
from her_cosim.algorithms.extrapolated import taylor_coefficients
from her_cosim.errors import HerError
from her_cosim.master import run
from her_cosim.scenarios import get_scenario
from her_cosim.simulate import make_controller


def _array(res):
    return res.data.view((float, len(res.names)))


def _run(make_plant, sid, t_end, algorithm, controller=None, **kw):
    s = get_scenario(sid)
    ctrl = controller or make_controller(s.controller, s.Vd, s.control)
    with make_plant(s.fmu_parameters()) as plant:
        if isinstance(algorithm, str):
            return run(plant, ctrl, t_end, kw.pop("h", s.h), algorithm=algorithm, **kw)
        return drive(algorithm, plant, ctrl, t_end, kw.pop("h", s.h), **kw)


class _Hold(HoldStep):
    name = "hold"


@pytest.mark.parametrize("sid", ["flat", "rough"])
def test_hold_step_on_the_driver_equals_the_fixed_loop(make_plant, sid):
    """The interface's Gauss-Seidel step, run by the variable-step driver at fixed h, is the fixed
    algorithm's hot loop bit for bit (every column, the final row included)."""
    fixed = _run(make_plant, sid, 1.0, "fixed")
    driven = _run(make_plant, sid, 1.0, _Hold())
    assert driven.names == fixed.names and driven.steps == fixed.steps == 1000
    np.testing.assert_array_equal(_array(driven), _array(fixed))
    assert driven.meta["plant_steps"] == 1000 and driven.meta["rejected"] == 0


class _RejectOnce(HoldStep):
    """At the first step from ``at`` on: a wrong step (other torques, the controller called at its
    end), rejected; then the step redone at the same h. ``restore=False`` skips the rollback."""

    name = "reject-once"
    rollback = True
    adaptive = True

    def __init__(self, at: float, restore: bool = True) -> None:
        self.at, self.restore, self.bad = at, restore, False

    def step(self, loop, t, h):
        self.bad = not self.bad and t >= self.at and self.at >= 0
        if self.bad:
            T1, T2, _ = loop.z
            loop.advance(T1 + 40.0, T2 - 40.0, h)
            loop.command(t + h)
            self.at = -1.0
            return True
        return super().step(loop, t, h)

    def estimate(self, loop):
        return math.inf if self.bad else 0.0

    def reject(self, loop):
        if self.restore:
            loop.restore()

    def retry(self, h, err, h_min):
        return h


@pytest.mark.parametrize("sid", ["flat", "rough"])
def test_forced_rejection_restores_every_unit_exactly(make_plant, sid):
    """A step taken with other torques and rejected leaves no trace: the run equals the run that
    never took it, bit for bit; without the rollback it differs (so the comparison can fail)."""
    opts = dict(h_min=5e-4, h_max=1e-3, tolerance=1.0)
    never = _run(make_plant, sid, 1.0, _RejectOnce(math.inf), **opts)
    rejected = _run(make_plant, sid, 1.0, _RejectOnce(0.4), **opts)
    assert rejected.meta["rejected"] == 1 and never.meta["rejected"] == 0
    assert rejected.meta["plant_steps"] == never.meta["plant_steps"] + 1
    np.testing.assert_array_equal(_array(rejected), _array(never))
    kept = _run(make_plant, sid, 1.0, _RejectOnce(0.4, restore=False), **opts)
    assert not np.array_equal(_array(kept), _array(never))


def test_forced_rejection_restores_a_controller_fmu(tmp_path, her_fmu):
    """The same on an SSP whose controller is HERControl.fmu (the C++ laws, now with FMU state):
    the controller FMU's time and inputs come back too."""
    from her_cosim.controller_fmu.unit import ControllerFMU
    from her_cosim.plant import Plant
    from her_cosim.ssp import export_ssp, load_ssp
    from her_cosim.ssp.model import CONTROLLER, PLANT

    scenario = get_scenario("rough").with_overrides(t_end=0.6, controller="drtc-native")
    results = []
    with load_ssp(export_ssp(scenario, tmp_path / "n.ssp")) as system:
        plant_c, ctrl_c = system.components[PLANT], system.components[CONTROLLER]
        params = dict(ctrl_c.parameters)
        vd = params.pop("Vd", None)
        for at in (math.inf, 0.3):
            from controllers.drtc import DRTC

            with ControllerFMU(ctrl_c.fmu, parameters=params, vd=vd, inputs=DRTC.inputs,
                               diag_names=DRTC.diag_names) as unit, \
                    Plant(plant_c.parameters, fmu=plant_c.fmu) as plant:
                assert unit.can_save_state
                saved = unit.get_state()
                unit(0.25, {n: 0.0 for n in unit.inputs})
                assert unit._t == 0.25
                unit.set_state(saved)
                assert unit._t == 0.0
                unit.free_state(saved)
                results.append(drive(_RejectOnce(at), plant, unit, 0.6, scenario.h, h_min=5e-4,
                                     tolerance=1.0))
    assert results[1].meta["rejected"] == 1
    np.testing.assert_array_equal(_array(results[1]), _array(results[0]))


def test_a_unit_without_state_makes_rollback_algorithms_refuse(make_plant):
    """A controller that cannot save its state: every rollback algorithm refuses with one line
    naming the algorithm and the unit; the others run."""

    class Stateful:  # a user controller with memory and no get_state/set_state
        diag_names = ()

        def __call__(self, t, meas):
            return Command(40.0, 40.0, {})

    for name, cls in ALGORITHMS.items():
        if cls.rollback:
            with pytest.raises(HerError) as err:
                _run(make_plant, "flat", 0.01, name, controller=Stateful())
            msg = str(err.value)
            assert "\n" not in msg and name in msg and "Stateful" in msg and "state" in msg
        else:
            assert _run(make_plant, "flat", 0.01, name, controller=Stateful()).steps == 10


@pytest.mark.parametrize("k", [0, 1, 2, 3])
def test_extrapolation_of_order_k_reproduces_a_polynomial_exactly(k):
    """The polynomial through k + 1 past samples of a degree-<=k polynomial is that polynomial:
    its derivatives at the step's start, as their terms over a step (d_j h^j / j!, N.m), and its
    value at the step's end match to rounding (1e-9 of the polynomial's size: the Vandermonde
    solve on steps of 1 ms loses about 1e-12)."""
    rng = np.random.default_rng(k)
    for degree in range(k + 1):
        coef = rng.normal(size=degree + 1) * 50.0  # N.m, N.m/s, ...
        p = np.polynomial.Polynomial(coef)
        times = [0.5 - 1e-3 * (k - i) for i in range(k + 1)]
        d = taylor_coefficients(times, [p(t) for t in times], 0.5)
        want = [p.deriv(j)(0.5) for j in range(k + 1)]
        scale = np.array([1e-3 ** j / math.factorial(j) for j in range(k + 1)])
        np.testing.assert_allclose(d * scale, np.array(want) * scale, rtol=0,
                                   atol=1e-9 * np.abs(coef).max())
        end = sum(d[j] * 1e-3 ** j / math.factorial(j) for j in range(k + 1))
        assert end == pytest.approx(p(0.501), rel=1e-12, abs=1e-9)


@pytest.mark.parametrize(("name", "given", "needle"), [
    ("fixed", {"tolerance": 1e-3}, "takes no tolerance"),
    ("iterative", {"h_max": 0.01}, "takes no h_max"),
    ("adaptive-doubling", {"tolerance": -1.0}, "tolerance must be a positive number"),
    ("adaptive-energy", {"h_min": 0.01, "h_max": 0.001}, "larger than"),
    ("extrapolated", {"order": 5}, "order must be a whole number from 0 to 3"),
    ("rk45", {}, "algorithm must be one of"),
])
def test_bad_algorithm_options_are_one_line(name, given, needle):
    args = {k: given.get(k) for k in ("tolerance", "h_min", "h_max", "order")}
    with pytest.raises(HerError, match=needle) as err:
        check_options(name, h=1e-3, **args)
    assert "\n" not in str(err.value)


def _richardson_reference(scenario, h):
    """Gauss-Seidel at h and h/2 (first order): ``2 y(h/2) - y(h)`` on V_L, second order on a smooth
    loop."""
    from her_cosim.algorithms.report import one_run

    coarse, fine = one_run(scenario, h), one_run(scenario, h / 2)
    data = fine.data.copy()
    data["V_L"] = 2 * fine["V_L"] - np.interp(fine["time"], coarse["time"], coarse["V_L"])
    fine.data = data
    return fine


@pytest.mark.parametrize(("label", "options", "theory"), [
    ("gauss-seidel", {}, 1.0),
    ("jacobi", {"coupling": "jacobi"}, 1.0),
    ("extrapolated k=1", {"algorithm": "extrapolated", "order": 1}, 2.0),
    ("iterative", {"algorithm": "iterative"}, 2.0),
])
def test_measured_orders_match_theory_on_the_smooth_case(label, options, theory):
    """flat with TVC (its torque is smooth: no contact, case or saturation switch) at Vd = 0.3 m/s,
    0.5 s: the V_L error against a Richardson reference (h = 1/64 and 1/128 ms) halves (order 1)
    or quarters (order 2) from h = 2 to 1 to 0.5 ms. Measured 1.00, 1.00, 1.99-2.00 and
    2.00-2.01; margin 0.15 (the reference's own error is below 1e-9 m/s, the smallest error
    compared 1.4e-8)."""
    from her_cosim.algorithms.report import errors, one_run

    s = get_scenario("flat").with_overrides(t_end=0.5, Vd=0.3, controller="tvc")
    ref = _richardson_reference(s, 1e-3 / 64)
    e = [errors(one_run(s, h, **options), ref, ("V_L",))["V_L"] for h in (2e-3, 1e-3, 5e-4)]
    measured = [math.log2(a / b) for a, b in zip(e, e[1:])]
    assert measured == pytest.approx([theory, theory], abs=0.15), (label, e)


@pytest.mark.parametrize("sid", ["flat", "sine", "steep", "rough", "rough_fast"])
def test_adaptive_master_meets_its_tolerance_against_the_reference(sid):
    """adaptive-doubling at tolerance 1e-3 (per second of run) on the first second of every
    built-in scenario: the largest V_L error against Gauss-Seidel at h = 1/64 ms is within the
    tolerance (measured 0.9e-4 to 4.5e-4), and every state's within the tolerance plus 3x the
    reference's own bound (its change from h = 1/32 ms: 7e-6 on flat to 1.7e-3 on rough_fast, where
    steps at h_min meet switches; measured 1.05e-4 to 3.8e-3)."""
    from her_cosim.algorithms.report import errors, one_run

    s = get_scenario(sid).with_overrides(t_end=1.0)
    ref = one_run(s, 1e-3 / 64)
    bound = max(errors(one_run(s, 1e-3 / 32), ref).values())
    res = one_run(s, 1e-3, algorithm="adaptive-doubling", tolerance=1e-3)
    err = errors(res, ref)
    assert err["V_L"] <= 1e-3
    assert max(err.values()) <= 1e-3 + 3 * bound
    assert res.meta["plant_steps"] >= 3 * res.steps  # three plant steps per attempt


def test_cli_runs_an_algorithm_on_an_ssp_and_refuses_bad_options_in_one_line(tmp_path, her_fmu):
    """``run FILE.ssp --algorithm ...`` drives the archive's FMUs (HERControl.fmu here) and reports
    the algorithm's counts; a misplaced option is one line on stderr with exit status 2."""
    import json
    import subprocess
    import sys

    from her_cosim.ssp import export_ssp

    ssp = export_ssp(get_scenario("rough").with_overrides(t_end=0.2, controller="drtc-native"),
                     tmp_path / "r.ssp")
    cli = [sys.executable, "-m", "her_cosim", "run"]
    done = subprocess.run([*cli, str(ssp), "--algorithm", "iterative", "--json"],
                          capture_output=True, text=True, check=True)
    out = json.loads(done.stdout)
    assert out["algorithm"] == "iterative" and out["end_reason"] == "t_end"
    assert out["plant_steps"] == out["iterations"] >= out["steps"] == 200
    bad = subprocess.run([*cli, "flat", "--h-max", "0.01"], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1
    assert "algorithm 'fixed' takes no h_max option" in bad.stderr


def test_the_plant_applies_torque_derivatives(make_plant):
    """fmi2SetRealInputDerivatives: a ramp over one 1 ms step matches 32 held sub-steps at the
    ramp's midpoint values (measured 1.3e-12 m/s on vx; 3.7e-8 rad/s on the pitch rate, the one
    RK4 step's own error: 512 sub-steps give 3.9e-8), differs from the held step (1.4e-5 m/s,
    4.1e-5 rad/s), and set_torques resets it (the held step bit for bit)."""
    s = get_scenario("flat")
    ramped, fine, held, reset = (make_plant(s.fmu_parameters()) for _ in range(4))
    assert ramped.can_interpolate_inputs
    ramp = ((2000.0, -1000.0),)  # N.m/s
    ramped.set_torques(40.0, 40.0)
    ramped.set_torque_derivatives(ramp)
    ramped.step(1e-3)
    for j in range(32):
        tau = (j + 0.5) * 1e-3 / 32
        fine.set_torques(40.0 + 2000.0 * tau, 40.0 - 1000.0 * tau)
        fine.step(1e-3 / 32)
    held.set_torques(40.0, 40.0)
    held.step(1e-3)
    reset.set_torques(40.0, 40.0)
    reset.set_torque_derivatives(ramp)
    reset.set_torques(40.0, 40.0)
    reset.step(1e-3)
    a, b, c, d = (p.outputs() for p in (ramped, fine, held, reset))
    assert abs(a["vx"] - b["vx"]) < 1e-10 and abs(a["omega"] - b["omega"]) < 1e-6
    assert abs(a["vx"] - c["vx"]) > 1e-6 and abs(a["omega"] - c["omega"]) > 4e-6
    assert d == c
