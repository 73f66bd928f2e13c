"""Sampled speed-loop analysis: margins of a textbook loop through the same code path, DRTC's speed
pole and
largest stable gain against theory, and the linear loop against the nonlinear co-simulation."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import control
import numpy as np
import pytest

from her_cosim import stability as S
from her_cosim.master import run
from her_cosim.plant import Plant
from her_cosim.scenarios import get_scenario
from her_cosim.simulate import make_controller

KP = 2.45


def _integrator_loop(k: float, h: float, delay: int) -> control.StateSpace:
    """L(z) = k h / (z^delay (z - 1)): the ideal sampled speed loop (a_L = u held over the step)."""
    return control.ss(control.tf([k * h], np.polymul([1, -1], [1] + [0] * delay), h))


@pytest.mark.parametrize("kh", [0.049, 0.5, 1.5])
def test_textbook_loop_margins_match_analytic_values(kh):
    h = 0.02
    k = kh / h
    m = S.loop_margins(_integrator_loop(k, h, 0))
    th = 2 * math.asin(kh / 2)  # gain crossover: |L| = kh / (2 sin(wh/2)) = 1
    # The -180 deg point is z = -1 (the Nyquist frequency): python-control alone reports no gain
    # margin here.
    assert m.gm == pytest.approx(2 / kh, rel=1e-9) and m.wpc == pytest.approx(math.pi / h)
    assert m.pm == pytest.approx(math.degrees(math.pi / 2 - th / 2), abs=1e-6)
    assert m.wgc == pytest.approx(th / h, rel=1e-9)
    # seconds, not samples
    assert m.dm == pytest.approx((math.pi / 2 - th / 2) / (th / h), rel=1e-6)
    assert m.ms == pytest.approx(2 / (2 - kh), rel=1e-9)
    alpha = 2 * (2 - kh) / (2 + kh)  # 1 / max |S - 1/2|, reached at z = -1
    assert m.disk == pytest.approx(alpha, rel=1e-9)
    assert m.disk_pm == pytest.approx(math.degrees(2 * math.atan(alpha / 2)), rel=1e-9)
    grid = np.geomspace(1e-6 * math.pi / h, math.pi / h, 1500)
    dm, _, dpm = control.disk_margins(_integrator_loop(k, h, 0), grid)
    assert m.disk == pytest.approx(float(dm), rel=1e-9)
    assert m.disk_pm == pytest.approx(float(dpm), rel=1e-9)


@pytest.mark.parametrize("kh", [0.049, 0.5])
def test_textbook_loop_with_one_sample_of_delay(kh):
    h = 0.01
    m = S.loop_margins(_integrator_loop(kh / h, h, 1))
    th = 2 * math.asin(kh / 2)
    # L(e^{jwh}) = kh e^{-j 3wh/2} / (2j sin(wh/2)): -180 deg at wh = pi/3, where |L| = kh; no
    # spurious w = 0 one
    assert m.gm == pytest.approx(1 / kh, rel=1e-9)
    assert m.wpc == pytest.approx(math.pi / (3 * h), rel=1e-9)
    assert m.gm_lower == 0.0
    assert m.pm == pytest.approx(math.degrees(math.pi / 2 - 1.5 * th), abs=1e-6)
    assert m.dm == pytest.approx((math.pi / 2 - 1.5 * th) / (th / h), rel=1e-6)


def test_max_stable_kp_of_the_textbook_loops():
    for delay, theory in ((0, 2.0), (1, 1.0), (2, 2 * math.sin(math.pi / 10))):
        h = 0.01

        def stable(k, d=delay):
            L = _integrator_loop(k, h, d)
            return bool(np.max(np.abs(np.linalg.eigvals(np.asarray(L.A)
                                                        - np.asarray(L.B) @ np.asarray(L.C)))) < 1)

        assert S.max_stable_kp(stable, h) * h == pytest.approx(theory, rel=2e-3)


@pytest.fixture(scope="module")
def flat_models(her_fmu):
    sc = get_scenario("flat")
    return {c: S.operating_points(sc, c, fmu=her_fmu)[0] for c in ("drtc", "tvc")}


@pytest.mark.parametrize("h", [0.001, 0.01, 0.02])
def test_drtc_dominant_speed_pole_is_one_minus_kp_h(flat_models, h):
    z = flat_models["drtc"].loop(KP, h, 0).dominant_speed_pole()
    assert abs(z.imag) < 1e-9
    # measured 1.4e-6 to 1.5e-6 relative (the suspension and pitch modes couple in slightly)
    assert (1 - z.real) == pytest.approx(KP * h, rel=2e-4)


@pytest.mark.parametrize("h", [0.001, 0.01, 0.02])
def test_drtc_largest_stable_kp_is_two_over_h_and_shrinks_with_delay(flat_models, h):
    m = flat_models["drtc"]
    k0 = S.max_stable_kp(lambda k: m.loop(k, h, 0).stable, h)
    k1 = S.max_stable_kp(lambda k: m.loop(k, h, 1).stable, h)
    # z^(n+1) - z^n + k h = 0 is stable for k h < 2 sin(pi / (2 (2 n + 1))): 2 without delay, 1 with
    # one sample measured within 5.7e-4 (below): max_stable_kp bisects to rtol 1e-3 and returns the
    # stable end
    assert k0 * h == pytest.approx(2.0, rel=2e-3) and k0 * h <= 2.0
    assert k1 * h == pytest.approx(1.0, rel=2e-3)


def test_loop_at_the_nominal_gain_is_stable_with_margins(flat_models):
    for c, m in flat_models.items():
        lp = m.loop(KP, 0.001, 0)
        assert lp.stable, c
        mg = S.loop_margins(lp.open_loops["V_L"])
        assert mg.gm > 100 and 80 < mg.pm <= 90 and mg.ms < 1.1, (c, mg)


def _cosim(controller, h, t_switch, t_end, dv, kp_after=None, fmu=None):
    """Flat scenario from rest at the nominal gain; at t_switch the desired speed steps by dv and
    (optionally)
    the controller's gain becomes kp_after. Returns (times, V_L) from t_switch on."""
    before = make_controller(controller, 1.0)
    after = make_controller(controller, 1.0 + dv, {"Kp": kp_after} if kp_after else {})

    class Switch:
        diag_names = ()

        def __call__(self, t, meas):
            c = before(t, meas) if t < t_switch - 1e-9 else after(t, meas)
            return type(c)(c.T1, c.T2, {})

    with Plant(get_scenario("flat").fmu_parameters(), fmu=fmu) as p:
        res = run(p, Switch(), t_end, h)
    assert res.end_reason == "t_end"
    k0 = int(np.argmin(np.abs(res["time"] - t_switch)))
    return res["time"][k0:], res["V_L"][k0:]


@pytest.mark.parametrize("controller", ["drtc", "tvc"])
def test_linear_step_response_matches_cosimulation(flat_models, her_fmu, controller):
    h, dv = 0.01, 0.02
    t, V = _cosim(controller, h, 4.0, 6.0, dv, fmu=her_fmu)
    lin = flat_models[controller].loop(KP, h, 0).step(len(V), dv)["V_L"]
    err = np.max(np.abs((V - V[0]) - lin))
    assert err <= 0.05 * dv, f"linear vs co-simulated step differ by {err / dv:.1%} of the step"
    assert (V[-1] - V[0]) == pytest.approx(dv, rel=0.05)


@pytest.mark.parametrize("controller", ["drtc", "tvc"])
def test_largest_stable_kp_at_20_ms_is_confirmed_by_cosimulation(flat_models, her_fmu, controller):
    h = 0.02
    m = flat_models[controller]
    k_max = S.max_stable_kp(lambda k: m.loop(k, h, 0).stable, h)
    amp = {}
    for f in (0.9, 1.1):
        _, V = _cosim(controller, h, 4.0, 5.5, 0.002, kp_after=f * k_max, fmu=her_fmu)
        dV = np.abs(np.diff(V))  # the unstable mode alternates at the Nyquist frequency
        amp[f] = (float(np.max(dV[:5])), float(np.max(dV[50:])))
    early, late = amp[0.9]
    assert late < 0.05 * early, f"Kp = 0.9 x {k_max:.4g}: not decaying {amp[0.9]}"
    early, late = amp[1.1]
    # above the limit the oscillation never decays: it grows into saturation (TVC) or a limit cycle
    # (DRTC)
    assert late > 0.5 * early, f"Kp = 1.1 x {k_max:.4g}: decays {amp[1.1]}"


def test_cli_json_has_max_stable_kp_per_controller_and_h(her_fmu, tmp_path, monkeypatch):
    monkeypatch.setenv("HER_FMU", str(her_fmu))
    out = subprocess.run([sys.executable, "-m", "her_cosim", "stability", "flat", "--h", "0.02",
                          "0.05",
                          "--json", "--out", str(tmp_path / "rep")], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    kmax = data["flat"]["controllers"]["drtc"]["max_stable_kp"]
    assert set(kmax) == {"0.02", "0.05"} and set(kmax["0.02"]) == {"0", "1"}
    assert kmax["0.02"]["0"] == pytest.approx(100, rel=0.02)
    assert "max_stable_kp" in data["flat"]["controllers"]["tvc"]
    for f in ("index.html", "README.md", "bode_flat.png", "nyquist_flat.png", "rootlocus_flat.png"):
        assert (tmp_path / "rep" / f).is_file(), f


def test_cli_bad_option_is_one_line_exit_2(her_fmu, monkeypatch):
    monkeypatch.setenv("HER_FMU", str(her_fmu))
    out = subprocess.run([sys.executable, "-m", "her_cosim", "stability", "flat", "--h", "-1",
                          "--json"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    err = out.stderr
    assert err.strip().count("\n") == 0 and "argument --h: must be a finite number > 0" in err


@pytest.fixture(scope="module")
def rough_drtc(her_fmu):
    return S.operating_points(get_scenario("rough"), "drtc", fmu=her_fmu)


def test_rough_drtc_limit_at_1_ms_is_the_switch_to_a_vertex_not_a_sampled_pole(rough_drtc):
    """On rough terrain DRTC's largest stable Kp at h = 1 ms (~550 1/s, with and without delay, far
    below 2/h and 1/h) is set by the frozen point t = 2 s, where V_L > Vd: Kp (Vd - V_L) leaves the
    admissible range there, the chosen point moves from the segment to the vertex (lo1, lo2) of D,
    dT/dV_L drops to 0 and the open loop's
    slightly unstable speed (vx) drift mode is left (z = 1 + 1.8e-5)."""
    h = 0.001
    m = rough_drtc[1]
    assert m.point.label == "t = 2 s"
    for d in (0, 1):
        kmax = S.max_stable_kp(lambda k: m.loop(k, h, d).stable, h)
        lim = S.kp_limit(m, 1, kmax, h, d)
        assert kmax == pytest.approx(lim.kp_vertex, rel=2e-3) and 500 < kmax < 600
        assert lim.jump and lim.case_above.startswith("vertex")
        assert lim.case_below.startswith("segment")
        assert lim.dTdV_below > 1e3 and lim.dTdV_above == 0.0
        assert lim.state == "vx" and abs(lim.z.imag) < 1e-12 and 1.0 < lim.z.real < 1.0001
        assert lim.radius_below < 0.99
        assert lim.plant_mode.real > 0  # the plant alone (torques frozen) drifts away in speed
    # t = 1 s: on the vertex of D already at the nominal gain, the loop never closes on V_L and
    # stays stable
    m1 = rough_drtc[0]
    g = S.controller_gains("drtc", KP, m1.point.meas, m1.point.Vd, m1.overrides)
    assert np.all(g.Ky[:, g.inputs.index("V_L")] == 0.0)
    assert math.isinf(S.max_stable_kp(lambda k: m1.loop(k, h, 0).stable, h))
